//! The bad-input corpus, through the `ocp` binary: every problem file of `tests/malformed/`
//! and `tests/corpus/cases/` (the latter also reach the broken model files of
//! `tests/corpus/models/` and recordings and data tables of `tests/corpus/recordings/`) must
//! make `ocp check` exit with code 2, print nothing on stdout, and print exactly the message
//! recorded for it in `tests/corpus/expected.txt` on stderr, which names the file, line and
//! column (the problem file's field for a broken recording) and never a panic.
//!
//! `expected.txt` has one line per case: the case's path, a tab, and the whole stderr (newlines
//! written as `\n`). To add a case, add the file and its line (`OCP_BLESS=1 cargo test --test
//! corpus` writes the file from what the binary prints now; review the diff).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn expected_file() -> PathBuf {
    root().join("tests/corpus/expected.txt")
}

/// Every case, as a path relative to the crate root (what `ocp check` is given, so that the
/// messages do not depend on where the repository is).
fn cases() -> Vec<String> {
    let mut out = Vec::new();
    for dir in ["tests/malformed", "tests/corpus/cases"] {
        for e in std::fs::read_dir(root().join(dir)).expect("corpus folder") {
            let name = e.expect("entry").file_name().to_string_lossy().into_owned();
            out.push(format!("{dir}/{name}"));
        }
    }
    out.sort();
    out
}

fn read_expected() -> BTreeMap<String, String> {
    let text = std::fs::read_to_string(expected_file()).unwrap_or_default();
    text.lines()
        .filter(|l| !l.is_empty())
        .map(|l| {
            let (k, v) = l.split_once('\t').expect("path TAB message");
            (k.to_string(), v.to_string())
        })
        .collect()
}

/// `ocp check FILE` from the crate root: (exit code, stdout, stderr with `\n` escaped).
fn check(file: &str) -> (Option<i32>, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_ocp"))
        .arg("check")
        .arg(file)
        .current_dir(root())
        // the memory the mesh-size check plans with: fixed, so that its message is too
        .env("OCP_MEMORY_LIMIT", "8G")
        .env_remove("OCP_LOG")
        .output()
        .expect("run ocp");
    let stderr = String::from_utf8_lossy(&out.stderr);
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr.trim_end().replace('\n', "\\n"),
    )
}

#[test]
fn every_bad_input_exits_with_code_2_and_its_exact_message() {
    let bless = std::env::var_os("OCP_BLESS").is_some();
    let expected = read_expected();
    let cases = cases();
    assert!(cases.len() >= 100, "only {} cases", cases.len());
    let mut bad = Vec::new();
    let mut got = BTreeMap::new();
    for c in &cases {
        let (code, stdout, stderr) = check(c);
        if code != Some(2) {
            bad.push(format!("{c}: exit code {code:?}, stderr {stderr}"));
        }
        if !stdout.is_empty() {
            bad.push(format!("{c}: stdout {stdout:?}"));
        }
        if stderr.contains("panicked") || !stderr.starts_with("error: ") {
            bad.push(format!("{c}: {stderr}"));
        }
        // the message names the file with line and column (or a file it refers to)
        if !stderr.contains(".yaml:") && !stderr.contains(".mot:") && !stderr.contains(".csv") {
            bad.push(format!("{c}: no file named in {stderr}"));
        }
        if !bless {
            match expected.get(c) {
                None => bad.push(format!("{c}: no line in expected.txt; got\n    {stderr}")),
                Some(e) if *e != stderr => {
                    bad.push(format!("{c}:\n  expected {e}\n  got      {stderr}"))
                }
                Some(_) => {}
            }
        }
        got.insert(c.clone(), stderr);
    }
    if bless {
        let text: String = got.iter().map(|(k, v)| format!("{k}\t{v}\n")).collect();
        std::fs::write(expected_file(), text).expect("write expected.txt");
    }
    let stale: Vec<_> = expected.keys().filter(|k| !got.contains_key(*k)).collect();
    assert!(
        stale.is_empty(),
        "expected.txt has cases without a file: {stale:?}"
    );
    assert!(
        bad.is_empty(),
        "{} mismatches:\n{}",
        bad.len(),
        bad.join("\n")
    );
}

/// Every broken model file and recording of the corpus is used by a case.
#[test]
fn every_model_and_recording_of_the_corpus_is_used() {
    let mut used = BTreeSet::new();
    for c in cases() {
        let text =
            String::from_utf8_lossy(&std::fs::read(root().join(&c)).expect("read")).into_owned();
        for dir in ["models", "recordings"] {
            let mut rest = text.as_str();
            while let Some(i) = rest.find(&format!("../{dir}/")) {
                let tail = &rest[i + 4 + dir.len()..];
                let end = tail.find(['}', '\n', ' ', ',']).unwrap_or(tail.len());
                used.insert(format!("{dir}/{}", &tail[..end]));
                rest = &tail[end..];
            }
        }
    }
    let mut unused = Vec::new();
    for dir in ["models", "recordings"] {
        for e in std::fs::read_dir(root().join("tests/corpus").join(dir)).expect("folder") {
            let name = format!("{dir}/{}", e.expect("entry").file_name().to_string_lossy());
            if !name.contains("/base.") && !used.contains(&name) {
                unused.push(name);
            }
        }
    }
    assert!(unused.is_empty(), "corpus files no case uses: {unused:?}");
}

/// A fresh directory under the target dir.
fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("corpus_{name}"));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("scratch dir");
    d
}

/// Files too large to keep in the repository, made sparse on the spot: a problem file and a
/// recording over their size limits are refused before they are read.
#[test]
fn huge_files_are_refused_before_reading() {
    let dir = scratch("huge");
    let problem = dir.join("huge.yaml");
    let f = std::fs::File::create(&problem).expect("create");
    f.set_len(17 << 20).expect("sparse file");
    let out = Command::new(env!("CARGO_BIN_EXE_ocp"))
        .arg("check")
        .arg(&problem)
        .output()
        .expect("run ocp");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert_eq!(
        stderr.trim_end(),
        format!(
            "error: {}:1:1: the file is 17825792 bytes; at most 16777216 bytes are allowed",
            problem.display()
        )
    );

    let rec = dir.join("huge.mot");
    std::fs::File::create(&rec)
        .expect("create")
        .set_len(65 << 20)
        .expect("sparse file");
    let p = dir.join("track_huge.yaml");
    std::fs::write(
        &p,
        "name: m\nphases:\n  - t0: 0\n    tf: 1\n    states:\n      - {name: x}\n    controls:\n      \
         - {name: u}\n    dynamics: {x: u}\ntrack:\n  file: huge.mot\n  columns: {x: q1}\n\
         objective:\n  costs:\n    - {name: fit, type: tracking}\n",
    )
    .expect("write");
    let out = Command::new(env!("CARGO_BIN_EXE_ocp"))
        .arg("check")
        .arg(&p)
        .output()
        .expect("run ocp");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains(&format!("{}:11:9: track.file: ", p.display()))
            && stderr.contains("the file is 68157440 bytes; at most 67108864 bytes are allowed"),
        "{stderr}"
    );
}
