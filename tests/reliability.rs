//! Reliability against hostile input (issue 25): a problem `name` cannot put the default output
//! directory outside `results/`; the `phase` column of `solution.csv` is an integer and reads
//! back as a guess; a CSV that starts with a UTF-8 byte order mark reads like one without.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("reliability_{name}"));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("scratch dir");
    d
}

fn ocp() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_ocp"));
    c.env_remove("OCP_LOG");
    c
}

/// Runs `ocp ARGS` in `cwd`: the output and its stderr as text.
fn run(cwd: &Path, args: &[&str]) -> (Output, String) {
    let o = ocp().current_dir(cwd).args(args).output().expect("run ocp");
    let stderr = String::from_utf8_lossy(&o.stderr).into_owned();
    (o, stderr)
}

/// A small problem (a double integrator, minimum effort) with the given `name:` line.
fn problem(name_line: &str) -> String {
    format!(
        "{name_line}
phases:
  - t0: 0
    tf: 1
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
"
    )
}

/// Every file and directory below `dir`, as sorted paths.
fn tree(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                todo.push(p.clone());
            }
            out.push(p);
        }
    }
    out.sort();
    out
}

#[test]
fn names_that_are_not_plain_file_names_are_input_errors() {
    let base = scratch("names");
    let abs = base.join("abs_escape");
    let cases: Vec<(&str, String)> = vec![
        ("relative", "name: \"../../escaped\"".to_string()),
        ("absolute", format!("name: \"{}\"", abs.display())),
        ("empty", "name: \"\"".to_string()),
    ];
    for (case, line) in &cases {
        // the run's directory is two levels deep, so `../../escaped` would land in `base`
        let cwd = base.join(case).join("a").join("b");
        std::fs::create_dir_all(&cwd).unwrap();
        std::fs::write(cwd.join("p.yaml"), problem(line)).unwrap();
        let before = tree(&base);
        for cmd in ["check", "solve"] {
            let args: Vec<&str> = if cmd == "solve" {
                vec!["solve", "-q", "p.yaml"]
            } else {
                vec!["check", "p.yaml"]
            };
            let (o, err) = run(&cwd, &args);
            assert_eq!(o.status.code(), Some(2), "{case}, ocp {cmd}: {err}");
            assert!(
                err.contains("p.yaml:1:7: name: ") && err.contains("plain file name"),
                "{case}, ocp {cmd}: the error names file, line, column and field: {err}"
            );
            assert_eq!(tree(&base), before, "{case}, ocp {cmd} wrote something");
        }
        assert!(!cwd.join("results").exists(), "{case}");
        assert!(!base.join(case).join("escaped").exists(), "{case}");
        assert!(!abs.exists(), "{case}");
    }
}

#[test]
fn names_are_checked_at_resolution() {
    let path = root().join("tests/problem.yaml");
    for (name, why) in [
        ("\".\"", "starts with '.'"),
        ("\"..\"", "starts with '.'"),
        ("\".hidden\"", "starts with '.'"),
        ("\"a/b\"", "path separator"),
        ("'a\\b'", "path separator"),
        ("\"  \"", "is empty"),
    ] {
        let f = ocp::spec::parse_str(&problem(&format!("name: {name}")), &path).unwrap();
        let e = ocp::problem::resolve(&f).expect_err(name);
        assert_eq!((e.path.as_str(), e.line, e.column), ("name", 1, 7), "{e}");
        assert!(e.message.contains(why), "{name}: {e}");
    }
    // plain names, also with dots and dashes inside, still resolve
    for name in ["m", "squat_tracking", "run-2.v1"] {
        let f = ocp::spec::parse_str(&problem(&format!("name: {name}")), &path).unwrap();
        ocp::problem::resolve(&f).unwrap_or_else(|e| panic!("{name}: {e}"));
    }
}

#[test]
fn sweeps_refuse_a_bad_name_before_writing() {
    let base = scratch("sweep_name");
    std::fs::write(base.join("p.yaml"), problem("name: \"../../escaped\"")).unwrap();
    let (o, err) = run(
        &base,
        &["sweep", "p.yaml", "--set", "phases[0].tf=1,2", "-o", "sw"],
    );
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("name: "), "{err}");
    assert!(!base.join("sw").exists(), "{err}");
}

#[test]
fn the_phase_column_is_an_integer_and_reads_back_as_a_guess() {
    let base = scratch("phase_column");
    std::fs::write(base.join("p.yaml"), problem("name: phase_column")).unwrap();
    let (o, err) = run(&base, &["solve", "-q", "-o", "first", "p.yaml"]);
    assert_eq!(o.status.code(), Some(0), "{err}");
    let csv = std::fs::read_to_string(base.join("first/solution.csv")).unwrap();
    let mut lines = csv.lines();
    assert!(lines.next().unwrap().starts_with("phase,time,"), "{csv}");
    for l in lines {
        assert_eq!(l.split(',').next(), Some("1"), "{l}");
    }
    // the written file is a guess for the same problem
    let (o, err) = run(
        &base,
        &[
            "solve",
            "-q",
            "--guess",
            "first/solution.csv",
            "-o",
            "second",
            "p.yaml",
        ],
    );
    assert_eq!(o.status.code(), Some(0), "{err}");
    let objective = |d: &str| {
        let s: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(base.join(d).join("summary.json")).unwrap(),
        )
        .unwrap();
        s["objective"].as_f64().unwrap()
    };
    assert!((objective("first") - objective("second")).abs() < 1e-8);
    // and parses as a table with an integer-valued phase column
    let t = ocp::problem::parse_table(&csv, Path::new("solution.csv")).unwrap();
    assert!(t.column("phase").unwrap().iter().all(|&p| p == 1.0));
}

const BOM: &str = "\u{feff}";

#[test]
fn a_byte_order_mark_is_not_part_of_the_first_column_name() {
    // data tables and guess files
    let t =
        ocp::problem::parse_table(&format!("{BOM}time,x\n0,1\n1,2\n"), Path::new("g.csv")).unwrap();
    assert_eq!(t.column("time"), Some(&[0.0, 1.0][..]));
    // recordings
    let r = ocp::motion::read_str(
        &format!("{BOM}time,q1\n0,0\n0.5,0.5\n1,1\n"),
        Path::new("rec.csv"),
        None,
    )
    .unwrap();
    assert_eq!(r.time, [0.0, 0.5, 1.0]);
}

#[test]
fn a_guess_csv_with_a_byte_order_mark_is_used() {
    let base = scratch("bom_guess");
    std::fs::write(base.join("p.yaml"), problem("name: bom_guess")).unwrap();
    let mut guess = String::from(BOM);
    guess.push_str("time,x,v,u\n");
    for k in 0..=10 {
        let t = k as f64 / 10.0;
        guess.push_str(&format!("{t},{},{},{}\n", t * t, 2.0 * t, 2.0));
    }
    std::fs::write(base.join("guess.csv"), guess).unwrap();
    let (o, err) = run(
        &base,
        &["solve", "-q", "--guess", "guess.csv", "-o", "out", "p.yaml"],
    );
    assert_eq!(o.status.code(), Some(0), "{err}");
}

#[test]
fn a_tracked_recording_with_a_byte_order_mark_resolves() {
    let base = scratch("bom_track");
    let mut rec = String::from(BOM);
    rec.push_str("time,q1\n");
    for k in 0..=100 {
        let t = k as f64 / 100.0;
        rec.push_str(&format!("{t},{}\n", t * t));
    }
    std::fs::write(base.join("rec.csv"), rec).unwrap();
    let p = "name: bom_track
phases:
  - t0: 0
    tf: 1
    states:
      - {name: x, lower: -10, upper: 10}
    controls:
      - {name: u, lower: -10, upper: 10}
    dynamics: {x: u}
track:
  file: rec.csv
  columns: {q1: q1}
objective:
  costs:
    - {name: effort, type: effort, weight: 0.01}
    - {name: fit, type: tracking, states: {x: {signal: q1}}}
";
    std::fs::write(base.join("p.yaml"), p).unwrap();
    let (o, err) = run(&base, &["check", "p.yaml"]);
    assert_eq!(o.status.code(), Some(0), "{err}");
}

#[test]
fn shoulder_tables_with_a_byte_order_mark_load() {
    let base = scratch("bom_shoulder");
    let tables = base.join("das3");
    std::fs::create_dir_all(&tables).unwrap();
    for e in std::fs::read_dir(root().join("models/das3")).unwrap() {
        let p = e.unwrap().path();
        let text = std::fs::read_to_string(&p).unwrap();
        let text = if p.extension().is_some_and(|x| x == "csv") {
            format!("{BOM}{text}")
        } else {
            text
        };
        std::fs::write(tables.join(p.file_name().unwrap()), text).unwrap();
    }
    let model = base.join("shoulder_das3.yaml");
    std::fs::copy(root().join("models/shoulder_das3.yaml"), &model).unwrap();
    match ocp::biomech::load(&model, &Default::default()) {
        Ok(ocp::biomech::AnyModel::Shoulder(s)) => assert!(!s.coordinates.is_empty()),
        Ok(_) => panic!("not a shoulder"),
        Err(e) => panic!("{e}"),
    }
}

/// Issue 25 item 9: flipped LGR has no control point at a phase's start, so the value written
/// there is the control polynomial extrapolated; it stays within the control's bounds (the
/// squat's e_VAS was −3.97e-3 at t = 0), and every other value is the solver's, within them.
#[test]
fn controls_at_non_collocated_points_stay_within_their_bounds() {
    let (problem, sol) =
        ocp::driver::solve_file(&root().join("problems/squat.yaml"), &Default::default())
            .expect("solves");
    assert!(sol.status.is_success(), "{}", sol.message);
    for (ph, ps) in problem.phases.iter().zip(&sol.phases) {
        for (c, var) in ph.controls.iter().enumerate() {
            let (lo, hi) = (var.bounds.lo(), var.bounds.hi());
            for (k, &v) in ps.controls[c].iter().enumerate() {
                assert!(
                    v >= lo - 1e-9 && v <= hi + 1e-9,
                    "{} {} = {v} at t = {} outside [{lo}, {hi}]",
                    ph.name,
                    var.name,
                    ps.time[k]
                );
            }
        }
    }
}

/// The names of the files directly in `dir`.
fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .map(|rd| {
            rd.flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

/// Every file `dir/summary.json` lists is in `dir`: the summary and its list.
fn committed(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("summary.json")).expect("summary.json");
    let v: serde_json::Value = serde_json::from_str(&text).expect("summary parses");
    for f in v["files"].as_array().expect("files listed") {
        let f = f.as_str().expect("a name");
        assert!(dir.join(f).is_file(), "{f} listed, missing from {dir:?}");
    }
    v
}

/// A write that fails after the solve (here `solution.sto` cannot replace the directory of that
/// name; a full disk fails the same way): exit 2 with the path and the cause said once, no
/// temporary file left, no summary claiming the run (the earlier one is removed first), and
/// the solution written into a fresh directory the message names.
#[test]
fn a_write_failing_after_the_solve_names_the_file_and_rescues_the_solution() {
    let dir = scratch("write_fails");
    let tmp = dir.join("tmp");
    std::fs::create_dir_all(&tmp).unwrap();
    std::fs::write(dir.join("p.yaml"), problem("name: blocked")).unwrap();
    let out = dir.join("out");
    std::fs::create_dir_all(out.join("solution.sto")).unwrap();
    let earlier = r#"{"status": "solved", "files": ["solution.csv"]}"#;
    std::fs::write(out.join("summary.json"), earlier).unwrap();
    let o = ocp()
        .current_dir(&dir)
        .env("TMPDIR", &tmp)
        .args(["solve", "p.yaml", "-q", "-o", "out"])
        .output()
        .expect("run ocp");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("out/solution.sto"), "{err}");
    assert_eq!(err.matches("Is a directory").count(), 1, "{err}");
    assert!(!err.contains("internal error"), "{err}");
    let left = names(&out);
    assert!(!left.iter().any(|f| f.contains(".tmp")), "{left:?}");
    assert!(!left.contains(&"summary.json".to_string()), "{left:?}");
    let rescued: Vec<String> = names(&tmp)
        .into_iter()
        .filter(|n| n.starts_with("ocp-rescue-blocked-"))
        .collect();
    assert_eq!(rescued.len(), 1, "{:?}", names(&tmp));
    let rescue = tmp.join(&rescued[0]);
    assert!(err.contains(&rescue.display().to_string()), "{err}");
    let summary = committed(&rescue);
    assert_eq!(summary["status"], "solved");
    assert!(rescue.join("solution.json").is_file());
}

/// At the next run into a directory: temporary files of processes that are gone are removed
/// (those of live ones kept), the plots the previous run's summary listed and this run does not
/// write are removed (files ocp did not write are kept), and the new summary lists its files.
#[test]
fn a_run_cleans_what_earlier_runs_left_and_lists_what_it_wrote() {
    let dir = scratch("cleans");
    std::fs::write(dir.join("p.yaml"), problem("name: clean")).unwrap();
    let out = dir.join("out");
    std::fs::create_dir_all(&out).unwrap();
    // 4999999 is above the largest process id Linux gives (2^22)
    let dead = "solution.csv.tmp4999999";
    let live = format!("plots.svg.tmp{}", std::process::id());
    for f in [dead, &live, "tracking_hip.svg", "my_figure.svg"] {
        std::fs::write(out.join(f), "x").unwrap();
    }
    let earlier = r#"{"status": "solved", "files": ["tracking_hip.svg", "solution.csv"]}"#;
    std::fs::write(out.join("summary.json"), earlier).unwrap();
    let (o, err) = run(&dir, &["solve", "p.yaml", "-q", "-o", "out"]);
    assert!(o.status.success(), "{err}");
    let left = names(&out);
    assert!(!left.contains(&dead.to_string()), "{left:?}");
    assert!(left.contains(&live), "{left:?}");
    assert!(!left.contains(&"tracking_hip.svg".to_string()), "{left:?}");
    assert!(left.contains(&"my_figure.svg".to_string()), "{left:?}");
    let summary = committed(&out);
    let files = summary["files"].as_array().unwrap();
    for f in ["solution.csv", "solution.json", "report.html", "plots.svg"] {
        assert!(files.iter().any(|g| g == f), "{f} not listed: {files:?}");
    }
}

/// An output path that is a file, or lies below one: exit 2 before solving, the cause said once.
#[test]
fn an_output_path_that_is_not_a_directory_is_refused_once() {
    let dir = scratch("output_file");
    std::fs::write(dir.join("p.yaml"), problem("name: f")).unwrap();
    std::fs::write(dir.join("afile"), "x").unwrap();
    let (o, err) = run(&dir, &["solve", "p.yaml", "-o", "afile"]);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("afile is a file, not a directory"), "{err}");
    let (o, err) = run(&dir, &["solve", "p.yaml", "-o", "afile/sub"]);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("afile/sub"), "{err}");
    assert_eq!(err.matches("os error").count(), 1, "{err}");
    assert_eq!(std::fs::read_to_string(dir.join("afile")).unwrap(), "x");
}

/// A guess table with a NaN cell is an input error naming the file, its line and the column
/// (it used to solve with the NaN in the guess).
#[test]
fn a_guess_with_a_nan_cell_is_refused_with_its_place() {
    let dir = scratch("guess_nan");
    std::fs::write(dir.join("p.yaml"), problem("name: g")).unwrap();
    std::fs::write(dir.join("g.csv"), "time,x,v\n0,0,0\n0.5,nan,1\n1,1,0\n").unwrap();
    let (o, err) = run(&dir, &["solve", "p.yaml", "--guess", "g.csv", "-o", "out"]);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("g.csv:3: 'nan' in column 'x'"), "{err}");
    assert!(!dir.join("out/summary.json").exists());
}

/// `OCP_MEMORY_LIMIT` that is not a size is an input error naming the variable (it used to be
/// ignored); a valid one is taken.
#[test]
fn a_memory_limit_that_is_not_a_size_is_refused() {
    let dir = scratch("memory_limit");
    std::fs::write(dir.join("p.yaml"), problem("name: m")).unwrap();
    for bad in ["banana", "-2G", "0", "nanM"] {
        let o = ocp()
            .current_dir(&dir)
            .env("OCP_MEMORY_LIMIT", bad)
            .args(["check", "p.yaml"])
            .output()
            .expect("run ocp");
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{bad}: {err}");
        assert!(
            err.contains("OCP_MEMORY_LIMIT") && err.contains("not a memory size"),
            "{err}"
        );
    }
    // 1 KiB is too little for any NLP: the limit is used, at the mesh
    let o = ocp()
        .current_dir(&dir)
        .env("OCP_MEMORY_LIMIT", "1K")
        .args(["check", "p.yaml"])
        .output()
        .expect("run ocp");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("the mesh is too large"), "{err}");
}

/// `ocp check` on a shoulder task file checks it as `ocp inverse` reads it (it used to say
/// "unknown field `shoulder_inverse`"), and a bad field in it is located once, without the
/// reader's own "at line … column …".
#[test]
fn check_reads_a_shoulder_task_file_as_a_task() {
    let task = root().join("problems/shoulder_abduction_fast.yaml");
    let (o, err) = run(root(), &["check", task.to_str().unwrap()]);
    assert!(o.status.success(), "{err}");
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("a valid shoulder inverse task") && out.contains("ocp inverse"),
        "{out}"
    );
    let dir = scratch("task_check");
    let text = std::fs::read_to_string(&task).unwrap();
    let bad = text.replacen(
        "shoulder_inverse:\n",
        "shoulder_inverse:\n  bogus_field: 1\n",
        1,
    );
    let line = bad.lines().position(|l| l.contains("bogus_field")).unwrap() + 1;
    // keep the model path valid from the scratch folder
    let bad = bad.replace("../models/", &format!("{}/models/", root().display()));
    std::fs::write(dir.join("task.yaml"), bad).unwrap();
    let (o, err) = run(&dir, &["check", "task.yaml"]);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.starts_with(&format!("error: task.yaml:{line}:3: ")),
        "{err}"
    );
    assert!(
        err.contains("unknown field `bogus_field`") && !err.contains(" at line "),
        "{err}"
    );
}
