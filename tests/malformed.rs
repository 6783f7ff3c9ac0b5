use std::path::Path;
#[test]
fn dump() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/malformed");
    let mut v: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    v.sort();
    for p in v {
        let name = p.file_name().unwrap().to_str().unwrap().to_string();
        let r =
            std::panic::catch_unwind(|| ocp::driver::load(&p, &ocp::driver::Overrides::default()));
        match r {
            Err(_) => println!("{name}: PANIC"),
            Ok(Ok(_)) => println!("{name}: OK!!"),
            Ok(Err(ocp::driver::Error::Spec(e))) => println!(
                "{name}\t{}\t{}\t{}\t{}",
                e.line, e.column, e.path, e.message
            ),
            Ok(Err(e)) => println!("{name}: other {e}"),
        }
    }
}
