//! Messages of bad input given on the command line or found beside the problem file, through
//! the `ocp` binary: a bad flag value names the flag (not the problem file), a missing model
//! file names the path that was tried, and a guess file with a NaN time names that file, its
//! column and row. Every one exits with code 2.

use std::path::{Path, PathBuf};
use std::process::Command;

/// A fresh directory under the target dir for the files of a test.
fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("messages_{name}"));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("scratch dir");
    d
}

/// The double integrator with a free final time; `extra` is appended.
fn problem(extra: &str) -> String {
    format!(
        "name: di
phases:
  - t0: 0
    tf: {{lower: 0.5, upper: 2}}
    states:
      - {{name: x, initial: 0, final: 1}}
      - {{name: v, initial: 0, final: 0}}
    controls:
      - {{name: u, lower: -10, upper: 10}}
    dynamics: {{x: v, v: u}}
    integrals:
      - {{name: J, integrand: \"u^2\"}}
objective:
  minimize: J
mesh:
  intervals: 4
  points: 3
{extra}"
    )
}

/// `ocp ARGS` in `dir`: (exit code, stderr without its trailing newline).
fn run(dir: &Path, args: &[&str]) -> (Option<i32>, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_ocp"))
        .args(args)
        .current_dir(dir)
        .env_remove("OCP_LOG")
        .output()
        .expect("run ocp");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).trim_end().to_string(),
    )
}

#[test]
fn a_bad_flag_value_names_the_flag_not_the_problem_file() {
    let dir = scratch("flags");
    std::fs::write(dir.join("ok.yaml"), problem("")).expect("write");
    for (flag, value, message) in [
        (
            "--tolerance",
            "nan",
            "error: --tolerance: must be a positive number, got NaN",
        ),
        (
            "--tolerance",
            "-1",
            "error: --tolerance: must be a positive number, got -1",
        ),
        (
            "--points",
            "0",
            "error: --points: points per interval must be in 1..=30, got 0",
        ),
        (
            "--points",
            "31",
            "error: --points: points per interval must be in 1..=30, got 31",
        ),
        (
            "--intervals",
            "0",
            "error: --intervals: intervals per phase must be in 1..=100000, got 0",
        ),
        (
            "--mesh-tolerance",
            "0",
            "error: --mesh-tolerance: must be a positive number, got 0",
        ),
        (
            "--max-iterations",
            "99999999999",
            "error: --max-iterations: must be at most 2147483647, got 99999999999",
        ),
    ] {
        let arg = format!("{flag}={value}");
        let (code, stderr) = run(&dir, &["solve", "ok.yaml", "-o", "out", &arg]);
        assert_eq!(code, Some(2), "{arg}: {stderr}");
        assert_eq!(stderr, message, "{arg}");
    }
    // `check` takes the mesh flags too
    let (code, stderr) = run(&dir, &["check", "ok.yaml", "--points", "0"]);
    assert_eq!(code, Some(2), "{stderr}");
    assert_eq!(
        stderr,
        "error: --points: points per interval must be in 1..=30, got 0"
    );
    assert!(!dir.join("out").exists(), "nothing is written");
}

#[test]
fn a_problem_copied_without_its_model_names_the_path_tried() {
    let dir = scratch("model");
    std::fs::create_dir_all(dir.join("problems")).expect("mkdir");
    let text = format!("model: {{file: ../models/squat2d.yaml}}\n{}", problem(""));
    std::fs::write(dir.join("problems/p.yaml"), text).expect("write");
    let (code, stderr) = run(&dir, &["check", "problems/p.yaml"]);
    assert_eq!(code, Some(2), "{stderr}");
    assert_eq!(
        stderr,
        "error: problems/p.yaml:1:15: model.file: cannot read the model file \
         problems/../models/squat2d.yaml: No such file or directory (os error 2) (the path is \
         relative to the problem file's folder)"
    );
}

/// A guess table whose time column has a NaN in its last row: with a `phase` column, that
/// time would be the phase's final time in the initial guess.
const NAN_TIME_GUESS: &str = "phase,time,x,v,u\n1,0,0,0,6\n1,0.5,0.5,1,0\n1,nan,1,0,-6\n";

#[test]
fn a_nan_time_in_the_guess_flag_file_names_that_file() {
    let dir = scratch("guess_flag");
    std::fs::write(dir.join("ok.yaml"), problem("")).expect("write");
    std::fs::write(dir.join("g.csv"), NAN_TIME_GUESS).expect("write");
    let (code, stderr) = run(&dir, &["solve", "ok.yaml", "-o", "out", "--guess", "g.csv"]);
    assert_eq!(code, Some(2), "{stderr}");
    let csv = dir.join("g.csv");
    assert_eq!(
        stderr,
        format!(
            "error: --guess: {}:4: 'nan' in column 'time' is not a finite number; every cell \
             of a table must be one",
            csv.display()
        )
    );
    // a guess file that cannot be read is the flag's too
    let (code, stderr) = run(
        &dir,
        &["solve", "ok.yaml", "-o", "out", "--guess", "no.csv"],
    );
    assert_eq!(code, Some(2), "{stderr}");
    assert!(
        stderr.starts_with("error: --guess: cannot read the data file: ")
            && stderr.ends_with(&format!("({})", dir.join("no.csv").display())),
        "{stderr}"
    );
}

#[test]
fn a_nan_time_in_the_problems_guess_file_names_that_file_and_the_field() {
    let dir = scratch("guess_file");
    std::fs::write(dir.join("p.yaml"), problem("guess: {file: g.csv}\n")).expect("write");
    std::fs::write(dir.join("g.csv"), NAN_TIME_GUESS).expect("write");
    let (code, stderr) = run(&dir, &["check", "p.yaml"]);
    assert_eq!(code, Some(2), "{stderr}");
    assert_eq!(
        stderr,
        "error: p.yaml:18:15: guess.file: g.csv:4: 'nan' in column 'time' is not a finite \
         number; every cell of a table must be one"
    );
}

#[test]
fn a_problem_on_an_opensim_model_gets_located_errors_for_its_settings() {
    let dir = scratch("osim_model");
    let osim = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/osim/arm26.osim");
    std::fs::copy(&osim, dir.join("arm26.osim")).expect("copy");
    let with = |model: &str| {
        format!(
            "name: a\nmodel: {model}\nphases:\n  - {{t0: 0, tf: 1}}\nobjective:\n  costs:\n    \
             - {{name: effort, type: effort}}\nmesh: {{intervals: 4, points: 3}}\n"
        )
    };
    for (model, expected) in [
        (
            "{file: arm26.osim, lock: {r_elbow_flx: 0.5}}",
            "error: p.yaml:2:33: model.lock: the model has no coordinate r_elbow_flx; did you mean \
             `r_elbow_flex`?",
        ),
        (
            "{file: arm26.osim, muscles: [BIC*, XYZ]}",
            "error: p.yaml:2:36: model.muscles: `XYZ` matches no muscle of the model",
        ),
        (
            "{file: arm26.osim, root: r_humeros}",
            "error: p.yaml:2:33: model.root: the model has no body r_humeros; did you mean \
             `r_humerus`?",
        ),
        (
            "{file: arm26.osim, follow: {r_elbow_flex: r_shoulder}}",
            "error: p.yaml:2:35: model.follow: the model has no coordinate r_shoulder; did you \
             mean `r_shoulder_elev`?",
        ),
        (
            "{file: arm26.osim, fiber_damping: -1}",
            "error: p.yaml:2:42: model.fiber_damping: fiber_damping must be finite and ≥ 0, \
             got -1",
        ),
        (
            "{file: arm26.osim, wrapping: opensimm}",
            "error: p.yaml:2:37: model.wrapping: unknown variant `opensimm`, expected `exact` or \
             `opensim`; did you mean `opensim`?",
        ),
    ] {
        std::fs::write(dir.join("p.yaml"), with(model)).expect("write");
        let (code, stderr) = run(&dir, &["check", "p.yaml"]);
        assert_eq!(code, Some(2), "{stderr}");
        assert_eq!(stderr, expected);
    }
    // the model's own settings work: the elbow alone, with its six muscles
    std::fs::write(dir.join("p.yaml"), with("{file: arm26.osim}")).expect("write");
    let (code, stderr) = run(&dir, &["check", "p.yaml"]);
    assert_eq!(code, Some(0), "{stderr}");
    // OpenSim settings on a model of ours are refused
    std::fs::copy(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("models/squat2d.yaml"),
        dir.join("squat2d.yaml"),
    )
    .expect("copy");
    std::fs::write(
        dir.join("p.yaml"),
        with("{file: squat2d.yaml, sagittal: true}"),
    )
    .expect("write");
    let (code, stderr) = run(&dir, &["check", "p.yaml"]);
    assert_eq!(code, Some(2), "{stderr}");
    assert_eq!(
        stderr,
        "error: p.yaml:2:29: model.sagittal: `sagittal` is a setting of OpenSim models (.osim)"
    );
    std::fs::write(dir.join("p.yaml"), with("{file: arm26.osim}")).expect("write");
    // a broken .osim gets its own located error
    std::fs::write(
        dir.join("arm26.osim"),
        "<OpenSimDocument Version=\"40000\">",
    )
    .expect("write");
    let (code, stderr) = run(&dir, &["check", "p.yaml"]);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(stderr.contains("arm26.osim:1:"), "{stderr}");
    assert!(stderr.contains("not well-formed XML"), "{stderr}");
    // a missing one names the path tried
    std::fs::remove_file(dir.join("arm26.osim")).expect("rm");
    let (code, stderr) = run(&dir, &["check", "p.yaml"]);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(
        stderr.starts_with("error: p.yaml:2:15: model.file: cannot read the model file ")
            && stderr.contains("arm26.osim: No such file"),
        "{stderr}"
    );
}
