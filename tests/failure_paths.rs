//! Failure paths keep work: the iteration limit, a time limit, an Ipopt failure and Ctrl-C
//! each write the last iterate with a summary that says why the solve stopped (exit code 1);
//! SIGKILL at any moment leaves every output file either as it was or complete; a NaN inside
//! the dynamics in part of the domain is a failed evaluation that the solve recovers from, and
//! when it cannot, the status names the function and the phase.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("failure_{name}"));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("scratch dir");
    d
}

fn ocp() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_ocp"));
    c.env_remove("OCP_LOG");
    c
}

fn summary(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("summary.json")).expect("summary.json");
    serde_json::from_str(&text).expect("summary.json parses")
}

/// The rows of `solution.csv`: all of the header's width, all numbers.
fn csv_rows(dir: &Path) -> usize {
    let text = std::fs::read_to_string(dir.join("solution.csv")).expect("solution.csv");
    check_csv(&text).expect("solution.csv is complete")
}

fn check_csv(text: &str) -> Result<usize, String> {
    if !text.ends_with('\n') {
        return Err("no final newline".into());
    }
    let mut lines = text.lines();
    let header = lines.next().ok_or("empty")?;
    let width = header.split(',').count();
    let mut rows = 0;
    for l in lines {
        let cells: Vec<&str> = l.split(',').collect();
        if cells.len() != width {
            return Err(format!("a row of {} cells, header {width}", cells.len()));
        }
        for c in cells {
            c.parse::<f64>()
                .map_err(|_| format!("cell {c:?} is not a number"))?;
        }
        rows += 1;
    }
    if rows == 0 {
        return Err("no rows".into());
    }
    Ok(rows)
}

fn check_sto(text: &str) -> Result<(), String> {
    let n: usize = text
        .lines()
        .find_map(|l| l.strip_prefix("nRows="))
        .ok_or("no nRows")?
        .parse()
        .map_err(|_| "bad nRows")?;
    let body = text.split_once("endheader\n").ok_or("no endheader")?.1;
    let rows = body.lines().count().saturating_sub(1);
    if rows != n || !text.ends_with('\n') {
        return Err(format!("nRows={n} but {rows} rows"));
    }
    Ok(())
}

/// Whether `text`, the content of output file `name`, is a complete file of its kind.
fn complete(name: &str, text: &str) -> Result<(), String> {
    match name.rsplit_once('.').map(|(_, e)| e) {
        Some("json") => serde_json::from_str::<serde_json::Value>(text)
            .map(|_| ())
            .map_err(|e| e.to_string()),
        Some("csv") => check_csv(text).map(|_| ()),
        Some("sto") => check_sto(text),
        Some("svg") => text
            .trim_end()
            .ends_with("</svg>")
            .then_some(())
            .ok_or_else(|| "no </svg>".into()),
        Some("html") => text
            .trim_end()
            .ends_with("</html>")
            .then_some(())
            .ok_or_else(|| "no </html>".into()),
        _ => Ok(()),
    }
}

const LIMITED: &str = "problems/benchmarks/goddard_rocket_cops.yaml";

#[test]
fn the_iteration_limit_writes_the_last_iterate_and_says_so() {
    let dir = scratch("iterations");
    let out = ocp()
        .args(["solve", LIMITED, "-q", "--max-iterations", "3", "-o"])
        .arg(&dir)
        .current_dir(root())
        .output()
        .expect("run ocp");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("the iteration limit was reached (max_iterations)")
            && stderr.contains("the last iterate was written to"),
        "{stderr}"
    );
    let s = summary(&dir);
    assert_eq!(s["status"], "max_iterations", "{s}");
    assert_eq!(s["message"], "the iteration limit was reached", "{s}");
    assert_eq!(s["iterations"], 3, "{s}");
    assert!(csv_rows(&dir) > 10);
    for f in ["solution.sto", "solution.json", "report.html"] {
        let text = std::fs::read_to_string(dir.join(f)).expect(f);
        complete(f, &text).unwrap_or_else(|e| panic!("{f}: {e}"));
    }
}

#[test]
fn a_time_limit_writes_the_last_iterate_and_says_so() {
    let dir = scratch("time");
    let problem = dir.join("timed.yaml");
    let text = std::fs::read_to_string(root().join(LIMITED)).expect("read");
    // a limit every solve exceeds at its first iteration
    let text = text.replacen("solver:\n", "solver:\n  max_wall_time: 1.0e-6\n", 1);
    assert!(
        text.contains("max_wall_time"),
        "the benchmark has no solver section"
    );
    std::fs::write(&problem, text).expect("write");
    let out = ocp()
        .args(["solve", "-q", "-o"])
        .arg(dir.join("out"))
        .arg(&problem)
        .output()
        .expect("run ocp");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    let s = summary(&dir.join("out"));
    assert_eq!(s["status"], "wall_time_exceeded", "{s}");
    assert_eq!(s["message"], "the wall-time limit was reached", "{s}");
    assert!(csv_rows(&dir.join("out")) > 10);
}

#[test]
fn an_infeasible_problem_writes_the_last_iterate_and_says_so() {
    let dir = scratch("infeasible");
    let problem = dir.join("infeasible.yaml");
    // x' = u with |u| <= 1 cannot reach x = 5 in one second
    std::fs::write(
        &problem,
        "name: infeasible\nphases:\n  - t0: 0\n    tf: 1\n    states:\n      - {name: x, initial: 0, \
         final: 5}\n    controls:\n      - {name: u, lower: -1, upper: 1}\n    dynamics:\n      \
         x: \"u\"\nobjective:\n  minimize: \"p1.final(x)\"\nmesh: {intervals: 5, points: 3}\n",
    )
    .expect("write");
    let out = ocp()
        .args(["solve", "-q", "-o"])
        .arg(dir.join("out"))
        .arg(&problem)
        .output()
        .expect("run ocp");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    let s = summary(&dir.join("out"));
    assert_eq!(s["status"], "infeasible", "{s}");
    assert!(
        s["message"]
            .as_str()
            .is_some_and(|m| m.starts_with("the problem is locally infeasible")),
        "{s}"
    );
    assert!(csv_rows(&dir.join("out")) > 5);
}

/// Ctrl-C (SIGINT) during the iterations: Ipopt's own output on stdout (print level 5) shows
/// when it iterates; then SIGINT stops the solve, which writes the last iterate.
#[test]
fn ctrl_c_writes_the_last_iterate_and_says_so() {
    let dir = scratch("sigint");
    let problem = dir.join("long.yaml");
    let text = std::fs::read_to_string(root().join(LIMITED)).expect("read");
    let text = text.replacen("solver:\n", "solver:\n  print_level: 5\n", 1);
    std::fs::write(&problem, text).expect("write");
    let mut child = ocp()
        .args(["solve", "--intervals", "400", "-o"])
        .arg(dir.join("out"))
        .arg(&problem)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn ocp");
    let stdout = child.stdout.take().expect("stdout");
    let mut lines = BufReader::new(stdout).lines();
    // the iteration table's header line, printed before iteration 0
    let seen = lines
        .by_ref()
        .map_while(Result::ok)
        .any(|l| l.starts_with("iter") && l.contains("objective"));
    assert!(seen, "Ipopt printed no iterations");
    let kill = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .expect("kill -INT");
    assert!(kill.success());
    // drain stdout so that the child never blocks on a full pipe
    for _ in lines {}
    let out = child.wait_with_output().expect("wait");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("interrupted by the user"), "{stderr}");
    let s = summary(&dir.join("out"));
    assert_eq!(s["status"], "interrupted", "{s}");
    assert!(csv_rows(&dir.join("out")) > 400);
}

/// SIGKILL at many moments of `ocp solve`, the output folder holding an earlier complete
/// result: afterwards every output file is either the earlier one or a complete new one.
#[test]
fn sigkill_at_any_moment_leaves_no_truncated_file() {
    let dir = scratch("sigkill");
    let out = dir.join("out");
    let run = || {
        let mut c = ocp();
        c.args(["solve", LIMITED, "-q", "--intervals", "300", "-o"])
            .arg(&out)
            .current_dir(root())
            .stdout(Stdio::null())
            .stderr(Stdio::null());
        c
    };
    // a first, complete result, and how long a run takes
    let t = std::time::Instant::now();
    let status = run().status().expect("run ocp");
    let full = t.elapsed();
    assert!(status.success());
    let files: Vec<String> = std::fs::read_dir(&out)
        .expect("out")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    for f in [
        "solution.csv",
        "solution.sto",
        "summary.json",
        "solution.json",
        "report.html",
    ] {
        assert!(files.iter().any(|g| g == f), "{f} missing from {files:?}");
    }
    let old: Vec<(String, Vec<u8>)> = files
        .iter()
        .map(|f| (f.clone(), std::fs::read(out.join(f)).expect("read")))
        .collect();
    let kills = 40;
    let mut changed_runs = 0;
    for k in 0..kills {
        // spread over the whole run, the writing at its end included
        let delay = full.mul_f64(0.3 + 0.75 * k as f64 / kills as f64);
        let mut child = run().spawn().expect("spawn");
        std::thread::sleep(delay);
        let _ = child.kill(); // SIGKILL
        let _ = child.wait();
        let mut changed = false;
        for (f, before) in &old {
            let now = std::fs::read(out.join(f)).unwrap_or_else(|e| panic!("{f} gone: {e}"));
            if now != *before {
                changed = true;
                let text = String::from_utf8(now).expect("UTF-8");
                if let Err(e) = complete(f, &text) {
                    panic!("kill {k} after {delay:?}: {f} is incomplete: {e}");
                }
            }
        }
        changed_runs += usize::from(changed);
        // no file other than the outputs and temporaries
        for e in std::fs::read_dir(&out).expect("out") {
            let name = e.expect("entry").file_name().to_string_lossy().into_owned();
            assert!(
                files.contains(&name) || name.contains(".tmp"),
                "unexpected file {name}"
            );
        }
    }
    eprintln!("{changed_runs} of {kills} killed runs had replaced some files");
}
