//! The layers of src/ are imported in one direction only: a top-level module may name (as
//! `crate::<module>`, in code or in doc comments) only the modules before it in the layer order
//! that README.md writes down. The order is read from the README, so the two cannot drift apart.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The layer order, lowest first, from the README line `Layer order: a → b → …`.
fn layer_order() -> Vec<String> {
    let readme = std::fs::read_to_string("README.md").expect("README.md");
    let line = readme
        .lines()
        .find_map(|l| l.trim().strip_prefix("Layer order:"))
        .expect("README.md has a line starting with `Layer order:`");
    line.split('→')
        .map(|m| m.trim().trim_matches('`').trim_end_matches('.').to_string())
        .filter(|m| !m.is_empty())
        .collect()
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).expect("src/") {
        let p = e.expect("entry").path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The top-level module a file of src/ belongs to (`None`: lib.rs and the binaries).
fn top_module(path: &Path) -> Option<String> {
    let rel = path.strip_prefix("src").ok()?;
    let first = rel.components().next()?.as_os_str().to_str()?.to_string();
    let name = first.trim_end_matches(".rs").to_string();
    (name != "lib" && name != "main" && name != "bin").then_some(name)
}

/// Every `crate::<name>` in a file's text before its first `#[cfg(test)]` (unit tests may
/// reach anywhere), with the line it is on.
fn crate_paths(text: &str) -> Vec<(usize, String)> {
    let body = text.split("#[cfg(test)]").next().unwrap_or("");
    let mut out = Vec::new();
    for (k, line) in body.lines().enumerate() {
        let mut rest = line;
        while let Some(i) = rest.find("crate::") {
            let before = rest[..i].chars().last();
            rest = &rest[i + "crate::".len()..];
            if before.is_some_and(|c| c.is_alphanumeric() || c == '_' || c == '$') {
                continue; // e.g. `$crate::` or `mycrate::`
            }
            let name: String = rest
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                .collect();
            if !name.is_empty() {
                out.push((k + 1, name));
            }
        }
    }
    out
}

#[test]
fn the_readme_lists_every_top_level_module_once() {
    let order = layer_order();
    let mut files = Vec::new();
    rust_files(Path::new("src"), &mut files);
    let mut modules: Vec<String> = files.iter().filter_map(|p| top_module(p)).collect();
    modules.sort();
    modules.dedup();
    let mut listed = order.clone();
    listed.sort();
    assert_eq!(
        listed.len(),
        order.len(),
        "a module is listed twice: {order:?}"
    );
    assert_eq!(
        listed, modules,
        "README's layer order must list exactly the top-level modules of src/"
    );
}

#[test]
fn no_module_imports_a_later_layer() {
    let order = layer_order();
    let rank: BTreeMap<&str, usize> = order
        .iter()
        .enumerate()
        .map(|(i, m)| (m.as_str(), i))
        .collect();
    let mut files = Vec::new();
    rust_files(Path::new("src"), &mut files);
    files.sort();
    let mut wrong = Vec::new();
    for f in &files {
        let Some(m) = top_module(f) else { continue };
        let Some(&mine) = rank.get(m.as_str()) else {
            continue; // reported by the other test
        };
        let text = std::fs::read_to_string(f).expect("source file");
        for (line, target) in crate_paths(&text) {
            match rank.get(target.as_str()) {
                Some(&theirs) if theirs > mine => wrong.push(format!(
                    "{}:{line}: `{m}` uses `crate::{target}`, a later layer",
                    f.display()
                )),
                _ => {}
            }
        }
    }
    assert!(
        wrong.is_empty(),
        "imports against the layer order of README.md:\n{}",
        wrong.join("\n")
    );
}

#[test]
fn the_checker_finds_an_upward_import() {
    // the parser itself: a doc link and a path in code are both found, `$crate::` is not
    let text = "//! see [`crate::solution::Solution`]\nuse crate::spec::Bounds;\n\
                macro_rules! m { () => { $crate::io::x } }\n#[cfg(test)]\nuse crate::sweep;";
    let found: Vec<String> = crate_paths(text).into_iter().map(|(_, m)| m).collect();
    assert_eq!(found, ["solution", "spec"]);
}
