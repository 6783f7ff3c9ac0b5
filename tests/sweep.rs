//! `ocp sweep`: grids, the squat via grid, kill and resume, shards and merge, bad settings,
//! failed points. Every sweep runs the real binary, whose workers are processes of it.

use ocp::driver::{self, Overrides};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

const LQR: &str = "problems/benchmarks/lqr_integrator.yaml";

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A fresh, empty scratch directory for one test.
fn scratch(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("sweep-{name}"));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn ocp(args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_ocp"));
    c.current_dir(root()).args(args).arg("-q");
    c
}

fn run(args: &[&str]) -> Output {
    ocp(args).output().expect("run ocp")
}

fn summary(dir: &Path) -> Value {
    let text = std::fs::read_to_string(dir.join("summary.json")).expect("summary.json");
    serde_json::from_str(&text).unwrap()
}

/// The rows of a summary without what may differ between equivalent runs (times, guesses).
fn rows(s: &Value) -> Vec<(u64, String, String, bool, f64, u64, u64)> {
    s["points"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            (
                p["index"].as_u64().unwrap(),
                p["settings"].to_string(),
                p["status"].as_str().unwrap().to_string(),
                p["converged"].as_bool().unwrap(),
                p["objective"].as_f64().unwrap_or(f64::NAN),
                p["iterations"].as_u64().unwrap(),
                p["attempts"].as_u64().unwrap(),
            )
        })
        .collect()
}

fn assert_same_rows(a: &Value, b: &Value) {
    let (ra, rb) = (rows(a), rows(b));
    assert_eq!(ra.len(), rb.len());
    for (x, y) in ra.iter().zip(&rb) {
        assert_eq!(
            (x.0, &x.1, &x.2, x.3, x.5, x.6),
            (y.0, &y.1, &y.2, y.3, y.5, y.6)
        );
        assert!(
            (x.4 - y.4).abs() <= 1e-12 * x.4.abs(),
            "point {}: objective {} vs {}",
            x.0,
            x.4,
            y.4
        );
    }
}

fn finished_points(dir: &Path) -> Vec<usize> {
    let mut v: Vec<usize> = std::fs::read_dir(dir.join("points"))
        .map(|rd| {
            rd.flatten()
                .filter_map(|e| e.file_name().to_str()?.parse().ok())
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

/// The LQR problem with tf and x(tf) changed, edited as text: the independent solve.
fn lqr_alone(dir: &Path, tf: f64, xf: f64) -> f64 {
    let src = std::fs::read_to_string(root().join(LQR)).unwrap();
    assert!(src.contains("    tf: 2.0\n") && src.contains("final: 0.5}"));
    let src = src
        .replace("    tf: 2.0\n", &format!("    tf: {tf:?}\n"))
        .replace("final: 0.5}", &format!("final: {xf:?}}}"));
    let f = dir.join(format!("alone-{tf}-{xf}.yaml"));
    std::fs::write(&f, src).unwrap();
    let (_, sol) = driver::solve_file(&f, &Overrides::default()).unwrap();
    assert!(sol.status.is_success());
    sol.objective
}

#[test]
fn grid_objectives_equal_the_problems_solved_alone() {
    let d = scratch("grid");
    let out = d.join("out");
    let o = run(&[
        "sweep",
        LQR,
        "--set",
        "phases[0].tf=1.5:2.5:0.5",
        "--set",
        "phases.p1.states.x.final=0.5,0.8",
        "-j",
        "2",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = summary(&out);
    assert_eq!(s["shape"], serde_json::json!([3, 2]));
    let pts = s["points"].as_array().unwrap();
    assert_eq!(pts.len(), 6);
    // the first --set varies slowest
    let expect = [
        (1.5, 0.5),
        (1.5, 0.8),
        (2.0, 0.5),
        (2.0, 0.8),
        (2.5, 0.5),
        (2.5, 0.8),
    ];
    for (p, &(tf, xf)) in pts.iter().zip(&expect) {
        let set = &p["settings"];
        assert_eq!(set["phases[0].tf"].as_f64(), Some(tf));
        assert_eq!(set["phases.p1.states.x.final"].as_f64(), Some(xf));
        assert_eq!(p["status"], "solved");
        let j = p["objective"].as_f64().unwrap();
        let alone = lqr_alone(&d, tf, xf);
        assert!(
            (j - alone).abs() <= 1e-6 * alone.abs(),
            "tf {tf}, x(tf) {xf}: sweep {j}, alone {alone}"
        );
        let i = p["index"].as_u64().unwrap();
        let pd = out.join("points").join(i.to_string());
        for f in [
            "summary.json",
            "point.json",
            "solution.csv",
            "problem.yaml",
            "solves",
        ] {
            assert!(pd.join(f).is_file(), "{}/{f}", pd.display());
        }
        assert_eq!(
            std::fs::read_to_string(pd.join("solves")).unwrap().trim(),
            "1"
        );
    }
    // the unchanged point is the benchmark itself
    let j0 = pts[2]["objective"].as_f64().unwrap();
    assert!((j0 - 0.510461418068826).abs() < 1e-8, "{j0}");
    let csv = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    assert_eq!(csv.lines().count(), 7);
    assert!(csv.starts_with("index,phases[0].tf,phases.p1.states.x.final,status,"));
    let svg = std::fs::read_to_string(out.join("objective.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.matches("class=\"cell\"").count() == 6);
    // no temporary directories left
    assert_eq!(finished_points(&out), (0..6).collect::<Vec<_>>());
    assert_eq!(std::fs::read_dir(out.join("points")).unwrap().count(), 6);
}

#[test]
fn one_dimensional_sweep_plots_objective_against_the_parameter() {
    let d = scratch("line");
    let out = d.join("out");
    let o = run(&[
        "sweep",
        "problems/benchmarks/brachistochrone.yaml",
        "--set",
        "constants.g=9.8,19.6,39.2",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = summary(&out);
    let j: Vec<f64> = rows(&s).iter().map(|r| r.4).collect();
    // tf scales with 1/sqrt(g)
    let base = 0.824759143156625;
    for (g, j) in [9.8f64, 19.6, 39.2].iter().zip(&j) {
        let expect = base * (9.8 / g).sqrt();
        assert!((j - expect).abs() < 1e-6 * expect, "g {g}: {j} vs {expect}");
    }
    let svg = std::fs::read_to_string(out.join("objective.svg")).unwrap();
    assert!(svg.contains("constants.g") && svg.contains("data-series=\"objective\""));
    // the sweep's report: every point with a working link to its own report, the objective
    // plot, and each state overlaid for the three points
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.contains("3 of 3 points converged"));
    for i in 0..3 {
        let link = format!("<a href=\"points/{i}/report.html\">open</a>");
        assert!(html.contains(&link), "{link}");
        assert!(out.join(format!("points/{i}/report.html")).exists());
    }
    assert!(html.contains("data-name=\"objective\""));
    for state in ["x", "y", "v"] {
        assert!(
            html.contains(&format!("data-name=\"state_{state}\"")),
            "{state}"
        );
    }
    for g in ["constants.g=9.8", "constants.g=19.6", "constants.g=39.2"] {
        assert!(html.contains(&format!("data-series=\"{g}\"")), "{g}");
    }
    for bad in ["src=\"http", "href=\"http", "<link "] {
        assert!(!html.contains(bad), "{bad}");
    }
    // `ocp report DIR` rebuilds it from the points
    std::fs::remove_file(out.join("report.html")).unwrap();
    let o = run(&["report", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        std::fs::read_to_string(out.join("report.html")).unwrap(),
        html
    );
}

/// About 3 s in the dev profile with two workers (four squat solves of about 0.8 s each).
#[test]
fn squat_via_grid_matches_the_reference_table() {
    let d = scratch("squat");
    let out = d.join("out");
    let o = run(&[
        "sweep",
        "problems/squat.yaml",
        "--set",
        "phases.down.states.q1.final=30deg,35deg",
        "--set",
        "phases.down.states.q2.final=60deg,65deg",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = summary(&out);
    // shared/models/squat.md §10.1, a(0) free
    let reference = [0.1086, 0.1671, 0.2273, 0.1850];
    for (r, j_ref) in rows(&s).iter().zip(reference) {
        assert!(r.3, "point {} did not converge", r.0);
        assert!(
            (r.4 - j_ref).abs() <= 1e-3 * j_ref,
            "point {} ({}): {} vs {j_ref}",
            r.0,
            r.1,
            r.4
        );
    }
    let q1 = s["points"][2]["settings"]["phases.down.states.q1.final"]
        .as_f64()
        .unwrap();
    assert!((q1 - 35f64.to_radians()).abs() < 1e-15);
    // the point's problem file still finds the model (relative path made absolute)
    let p = std::fs::read_to_string(out.join("points/3/problem.yaml")).unwrap();
    assert!(p.contains("squat2d.yaml"));
    let svg = std::fs::read_to_string(out.join("objective.svg")).unwrap();
    assert!(svg.contains("35°") && svg.contains("65°"));
}

const RESUME_ARGS: [&str; 6] = [
    "--set",
    "phases[0].tf=1:3:0.1",
    "--set",
    "phases[0].states.x.final=0.5,0.8",
    "-j",
    "2",
];

#[test]
fn killed_sweep_resumes_to_the_same_summary_without_solving_a_point_twice() {
    let d = scratch("resume");
    let (full, part) = (d.join("full"), d.join("part"));
    let args = |out: &Path, extra: &[&str]| -> Vec<String> {
        let mut v: Vec<String> = ["sweep", LQR].iter().map(|s| s.to_string()).collect();
        v.extend(RESUME_ARGS.iter().map(|s| s.to_string()));
        v.extend(["-o".to_string(), out.to_str().unwrap().to_string()]);
        v.extend(extra.iter().map(|s| s.to_string()));
        v
    };
    let a = args(&full, &[]);
    let o = run(&a.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let total = rows(&summary(&full)).len();
    assert_eq!(total, 42);

    // start, and SIGKILL the sweep once a few points are finished
    let a = args(&part, &[]);
    let mut child = ocp(&a.iter().map(String::as_str).collect::<Vec<_>>())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let t = Instant::now();
    loop {
        if finished_points(&part).len() >= 4 {
            break;
        }
        assert!(t.elapsed() < Duration::from_secs(60), "no progress");
        std::thread::sleep(Duration::from_millis(2));
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    // the orphaned workers notice and exit without finishing their points
    std::thread::sleep(Duration::from_millis(300));
    let before = finished_points(&part);
    assert!(
        before.len() < total,
        "the sweep finished before it was killed"
    );
    let snapshot: Vec<(usize, String)> = before
        .iter()
        .map(|&i| {
            let f = part.join("points").join(i.to_string()).join("point.json");
            (i, std::fs::read_to_string(f).unwrap())
        })
        .collect();
    std::thread::sleep(Duration::from_millis(200));
    assert_eq!(finished_points(&part), before, "a killed worker finished");

    // without --resume the directory is refused
    let o = run(&a.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--resume"));

    let a = args(&part, &["--resume"]);
    let o = run(&a.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = summary(&part);
    assert_same_rows(&s, &summary(&full));
    assert_eq!(
        s["solved_now"].as_u64().unwrap() as usize,
        total - before.len()
    );
    // finished points were not touched
    for (i, text) in snapshot {
        let f = part.join("points").join(i.to_string()).join("point.json");
        assert_eq!(
            std::fs::read_to_string(f).unwrap(),
            text,
            "point {i} changed"
        );
    }
    // every point completed exactly once, with one solve
    let log = std::fs::read_to_string(part.join("completed.log")).unwrap();
    let mut count = vec![0; total];
    for l in log.lines() {
        count[l.trim().parse::<usize>().unwrap()] += 1;
    }
    assert!(count.iter().all(|&c| c == 1), "{count:?}");
    for i in 0..total {
        let solves = part.join("points").join(i.to_string()).join("solves");
        assert_eq!(std::fs::read_to_string(solves).unwrap().trim(), "1");
    }
    // nothing temporary left
    assert_eq!(
        std::fs::read_dir(part.join("points")).unwrap().count(),
        total
    );

    // resuming a finished sweep solves nothing
    let o = run(&a.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(o.status.success());
    assert_eq!(summary(&part)["solved_now"], 0);
    // a different sweep in the same directory is refused
    let o = run(&[
        "sweep",
        LQR,
        "--set",
        "phases[0].tf=1,2",
        "--resume",
        "-o",
        part.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn shards_merged_equal_the_unsharded_sweep() {
    let d = scratch("shards");
    let dirs: Vec<PathBuf> = ["all", "s1", "s2", "merged"]
        .iter()
        .map(|n| d.join(n))
        .collect();
    let base = [
        "sweep",
        LQR,
        "--set",
        "phases[0].tf=1:2:0.25",
        "--set",
        "phases[0].states.x.final=0.5,0.7",
        "-j",
        "1",
        "-o",
    ];
    let mut a = base.to_vec();
    a.push(dirs[0].to_str().unwrap());
    assert!(run(&a).status.success());
    for (k, shard) in ["1/2", "2/2"].iter().enumerate() {
        let mut a = base.to_vec();
        a.extend([dirs[k + 1].to_str().unwrap(), "--shard", shard]);
        let o = run(&a);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let expect: Vec<usize> = (0..10).filter(|i| i % 2 == k).collect();
        assert_eq!(finished_points(&dirs[k + 1]), expect);
        assert_eq!(summary(&dirs[k + 1])["shard"], *shard);
    }
    let o = run(&[
        "sweep",
        "merge",
        dirs[1].to_str().unwrap(),
        dirs[2].to_str().unwrap(),
        "-o",
        dirs[3].to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (m, all) = (summary(&dirs[3]), summary(&dirs[0]));
    assert_same_rows(&m, &all);
    assert_eq!(m["converged"], 10);
    let csv = |d: &Path| -> Vec<String> {
        // the CSV without the time column
        std::fs::read_to_string(d.join("summary.csv"))
            .unwrap()
            .lines()
            .map(|l| {
                let mut f: Vec<&str> = l.split(',').collect();
                f.remove(9);
                f.join(",")
            })
            .collect()
    };
    assert_eq!(csv(&dirs[3]), csv(&dirs[0]));
    // one shard alone: the other half is missing (exit 1)
    let o = run(&[
        "sweep",
        "merge",
        dirs[1].to_str().unwrap(),
        "-o",
        d.join("half").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert_eq!(summary(&d.join("half"))["failed"], 5);
}

#[test]
fn bad_settings_are_refused_before_any_solve() {
    let d = scratch("bad");
    let out = d.join("out");
    let cases: [(&[&str], &str); 8] = [
        (&["phases[0].tff=1"], "unknown field `tff`"),
        (&["phases[0].states.z.final=1"], "no item named `z`"),
        (&["constants.k=1"], "no field `constants`"),
        (&["phases[0].tf=abc"], "`abc` is not a number"),
        (&["phases[0].tf=2:1:0.5"], "step"),
        // the second point is invalid: nothing is solved, not even the first
        (&["phases[0].tf=2,-1"], "point 1"),
        (&["mesh.intervals=4,4.5"], "mesh.intervals"),
        (&["name=1"], "not a number"),
    ];
    for (sets, needle) in cases {
        let mut a = vec!["sweep", LQR];
        for s in sets {
            a.extend(["--set", s]);
        }
        a.extend(["-o", out.to_str().unwrap()]);
        let o = run(&a);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{sets:?}: {err}");
        assert!(
            err.contains(&format!("--set {}", sets[0])) && err.contains(needle),
            "{sets:?}: {err}"
        );
        assert!(!out.join("points").exists(), "{sets:?}: points/ written");
        assert!(!out.exists(), "{sets:?}: {} written", out.display());
    }
    let o = run(&[
        "sweep",
        LQR,
        "--set",
        "phases[0].tf=1,2",
        "--set",
        "phases[0].states.x.final=1,2,3",
        "--zip",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("equal length"));
    let o = run(&[
        "sweep",
        LQR,
        "--set",
        "phases[0].tf=1,2",
        "--shard",
        "3/2",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(!out.exists());
}

#[test]
fn failed_points_are_retried_cold_reported_and_do_not_stop_the_sweep() {
    let d = scratch("failed");
    let out = d.join("out");
    let o = run(&[
        "sweep",
        "problems/benchmarks/brachistochrone.yaml",
        "--set",
        "solver.max_iterations=3,200",
        "--set",
        "constants.g=9.8,4.9",
        "--zip",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("point 0 failed"));
    let s = summary(&out);
    assert_eq!(
        (s["converged"].as_u64(), s["failed"].as_u64()),
        (Some(1), Some(1))
    );
    let p0 = &s["points"][0];
    assert_eq!(p0["status"], "max_iterations");
    assert_eq!(p0["attempts"], 2);
    assert_eq!(
        std::fs::read_to_string(out.join("points/0/solves"))
            .unwrap()
            .trim(),
        "2"
    );
    assert_eq!(s["points"][1]["status"], "solved");
    let csv = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    assert!(csv.lines().nth(1).unwrap().contains("max_iterations,false"));
    // a failed point is finished: --resume does not solve it again
    let o = run(&[
        "sweep",
        "problems/benchmarks/brachistochrone.yaml",
        "--set",
        "solver.max_iterations=3,200",
        "--set",
        "constants.g=9.8,4.9",
        "--zip",
        "--resume",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert_eq!(summary(&out)["solved_now"], 0);
}

#[test]
fn warm_start_uses_a_solved_neighbour_and_reaches_the_same_optima() {
    let d = scratch("warm");
    let (cold, warm) = (d.join("cold"), d.join("warm"));
    for (out, extra) in [(&cold, None), (&warm, Some("--warm-start"))] {
        let mut a = vec![
            "sweep",
            LQR,
            "--set",
            "phases[0].tf=1.8:2.2:0.1",
            "-j",
            "1",
            "-o",
            out.to_str().unwrap(),
        ];
        a.extend(extra);
        let o = run(&a);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let (c, w) = (summary(&cold), summary(&warm));
    for (k, (a, b)) in rows(&c).iter().zip(rows(&w)).enumerate() {
        assert!((a.4 - b.4).abs() <= 1e-8 * a.4.abs(), "{a:?} {b:?}");
        let guess = &w["points"][k]["guess"];
        // with one worker, every point after the first starts from its predecessor
        if k == 0 {
            assert!(guess.is_null());
        } else {
            assert_eq!(guess.as_u64(), Some(k as u64 - 1));
        }
    }
}
