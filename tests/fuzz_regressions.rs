//! Regression tests of the fuzz findings (see fuzz/README.md): every input of
//! `tests/fuzz_regressions/<target>/` goes through what the fuzz target `<target>` runs, and
//! must give the outcome recorded in `CASES` (no panic, no hang, the expected error).

use num_dual::Dual2_64;
use std::path::{Path, PathBuf};

/// (target, file, expected error substring; "" = must load without error)
const CASES: &[(&str, &str, &str)] = &[
    // libyaml's scanner took 80 s for 100 000 nested `[` (quadratic in the flow depth);
    // refused by the nesting check before the deserializer runs
    (
        "problem",
        "deep_flow_nesting.yaml",
        "2:269: the YAML is nested too deeply here (at most 100 levels)",
    ),
    (
        "model",
        "deep_flow_nesting.yaml",
        "2:265: the YAML is nested too deeply here (at most 100 levels)",
    ),
    // `y^111111111` compiled to powi, whose second derivative n(n−1) overflowed i32 in
    // num-dual (a panic with overflow checks, a wrong Hessian without); 86 crashes of the
    // first `expr` run, all this one
    ("expr", "powi_overflow.txt", ""),
    // a model without coordinates loaded, then made the transcription index an empty vector
    (
        "model",
        "no_coordinates.yaml",
        "4:14: coordinates: a model needs at least one coordinate",
    ),
];

fn dir(target: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fuzz_regressions")
        .join(target)
}

/// What the fuzz target does with `data`, as Ok or the error's text.
fn run(target: &str, data: &[u8]) -> Result<(), String> {
    let fake = Path::new("/nonexistent-ocp-fuzz");
    match target {
        "problem" => {
            let problem = ocp::spec::parse_bytes(data, &fake.join("problem.yaml"))
                .and_then(|f| ocp::problem::resolve(&f))
                .map_err(|e| e.to_string())?;
            ocp::transcription::Transcription::new(&problem).map_err(|e| e.to_string())?;
            Ok(())
        }
        "model" => {
            let src = std::str::from_utf8(data).map_err(|e| e.to_string())?;
            let m = ocp::biomech::load_model_str(
                src,
                &fake.join("model.yaml"),
                &ocp::biomech::ModelSettings::default(),
            )
            .map_err(|e| e.to_string())?;
            let n = m.ndof();
            let mut udot = vec![0.0; n];
            m.accelerations::<f64>(
                &vec![0.1; n],
                &vec![0.2; n],
                &vec![0.5; m.muscles.len()],
                &mut udot,
            );
            Ok(())
        }
        "motion" => {
            let (&sel, rest) = data.split_first().ok_or("empty input")?;
            let text = std::str::from_utf8(rest).map_err(|e| e.to_string())?;
            let name = ["rec.mot", "rec.sto", "rec.trc", "rec.csv"][usize::from(sel % 4)];
            let time = (sel & 0x10 != 0).then_some("t");
            let r = ocp::motion::read_str(text, &fake.join(name), time).map_err(|e| e.to_string());
            ocp::problem::parse_table(text, &fake.join(name))?;
            r.map(|_| ())
        }
        "expr" => {
            let src = std::str::from_utf8(data).map_err(|e| e.to_string())?;
            let ast = ocp::expr::parse(src.split('\n').next().unwrap_or(""))
                .map_err(|e| e.to_string())?;
            struct R;
            impl ocp::expr::Resolver for R {
                fn ident(&self, name: &str) -> Option<ocp::expr::Resolved<'_>> {
                    match name {
                        "x" => Some(ocp::expr::Resolved::Input(0)),
                        "y" => Some(ocp::expr::Resolved::Input(1)),
                        "u" => Some(ocp::expr::Resolved::Input(2)),
                        "c" => Some(ocp::expr::Resolved::Constant(2.5)),
                        _ => None,
                    }
                }
            }
            let tape = ocp::expr::compile(&ast, &R).map_err(|e| e.to_string())?;
            let inputs = [0.3, -1.7, 2.0];
            tape.eval_f64(&inputs);
            let mut ws = Vec::new();
            for k in 0..3 {
                let d: Vec<Dual2_64> = (0..3)
                    .map(|i| {
                        let v = Dual2_64::from_re(inputs[i]);
                        if i == k {
                            v.derivative()
                        } else {
                            v
                        }
                    })
                    .collect();
                tape.eval(&d, &mut ws);
            }
            Ok(())
        }
        other => panic!("unknown fuzz target {other}"),
    }
}

#[test]
fn every_fuzz_finding_gives_its_recorded_outcome() {
    let mut bad = Vec::new();
    for &(target, file, expected) in CASES {
        let data = std::fs::read(dir(target).join(file)).expect("regression input");
        let got = std::panic::catch_unwind(|| run(target, &data));
        match (got, expected) {
            (Err(_), _) => bad.push(format!("{target}/{file}: panicked")),
            (Ok(Ok(())), "") => {}
            (Ok(Ok(())), e) => bad.push(format!("{target}/{file}: no error, expected {e}")),
            (Ok(Err(m)), "") => bad.push(format!("{target}/{file}: {m}")),
            (Ok(Err(m)), e) if !m.contains(e) => {
                bad.push(format!("{target}/{file}: expected {e}, got {m}"))
            }
            _ => {}
        }
    }
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

#[test]
fn every_regression_input_has_a_case() {
    for target in ["problem", "model", "motion", "expr"] {
        for e in std::fs::read_dir(dir(target)).expect("folder") {
            let name = e.expect("entry").file_name().to_string_lossy().into_owned();
            if name == ".gitkeep" {
                continue;
            }
            assert!(
                CASES.iter().any(|&(t, f, _)| t == target && f == name),
                "{target}/{name} has no case in CASES"
            );
        }
    }
}
