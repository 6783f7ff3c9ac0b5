//! Warnings of solves that end "solved" but would mislead (issue 22): a tracked angle whose
//! RMS error exceeds its threshold (5° by default, `warn_rms` in the problem file), and a
//! muscle at full activation over at least 5 % of a phase. Each is in `summary.json`
//! (`warnings`, always present), in the report's header and on stderr (`warning: ...`); the
//! messages are checked against the solution's own trajectories and RMS errors.

use ocp::driver::{self, Overrides};
use ocp::nlp::Status;
use ocp::solution::warnings::{SATURATION_LEVEL, SATURATION_MIN_FRACTION};
use ocp::solution::Solution;
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("warnings_{name}"));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("scratch dir");
    d
}

/// A problem of `problems/` with `edit` applied, written into `dir` (paths made absolute).
fn variant(dir: &Path, name: &str, edit: impl Fn(String) -> String) -> PathBuf {
    let text = std::fs::read_to_string(root().join("problems").join(name)).expect("problem");
    let text = text
        .replace("../models/", &format!("{}/models/", root().display()))
        .replace("../data/", &format!("{}/data/", root().display()));
    let path = dir.join(name);
    std::fs::write(&path, edit(text)).expect("write problem");
    path
}

/// `ocp solve -o OUT PROBLEM` (not quiet: warnings go to stderr): exit code, stderr, summary.
fn solve_cli(out: &Path, problem: &Path) -> (i32, String, serde_json::Value) {
    let o = Command::new(env!("CARGO_BIN_EXE_ocp"))
        .env_remove("OCP_LOG")
        .args(["solve", "-o"])
        .arg(out)
        .arg(problem)
        .output()
        .expect("run ocp");
    let stderr = String::from_utf8_lossy(&o.stderr).into_owned();
    let text = std::fs::read_to_string(out.join("summary.json")).expect("summary.json");
    let summary = serde_json::from_str(&text).expect("summary.json parses");
    (o.status.code().unwrap_or(-1), stderr, summary)
}

fn warnings_of(summary: &serde_json::Value) -> Vec<String> {
    summary["warnings"]
        .as_array()
        .expect("`warnings` is always an array")
        .iter()
        .map(|w| w.as_str().expect("a string").to_string())
        .collect()
}

/// The `warning: ` lines of stderr, without the prefix.
fn stderr_warnings(stderr: &str) -> Vec<String> {
    stderr
        .lines()
        .filter_map(|l| l.strip_prefix("warning: "))
        .map(str::to_string)
        .collect()
}

/// The number after `word` in `text` (up to a space or a degree sign).
fn number_after(text: &str, word: &str) -> f64 {
    let rest = &text[text
        .find(word)
        .unwrap_or_else(|| panic!("{word} in {text}"))
        + word.len()..];
    let num: String = rest
        .trim_start()
        .chars()
        .take_while(|c| c.is_ascii_digit() || *c == '.' || *c == '-')
        .collect();
    num.parse()
        .unwrap_or_else(|_| panic!("a number after {word} in {text}"))
}

#[test]
fn an_unreachable_tracked_angle_warns_and_a_tracked_one_does_not() {
    let dir = scratch("tracking");
    // the recorded knee flexes to 72°; a bound at 0.6 rad (34°) keeps the model from following
    let bounded = variant(&dir, "squat_tracking.yaml", |t| {
        t.replace(
            "      - {name: u1, initial: 0.0, final: 0.0}",
            "      - {name: q2, upper: 0.6}\n      - {name: u1, initial: 0.0, final: 0.0}",
        )
    });
    let out = dir.join("bounded");
    let (code, stderr, summary) = solve_cli(&out, &bounded);
    assert_eq!(code, 0, "{stderr}");
    assert_eq!(summary["status"], "solved");
    let rows = summary["tracking"].as_array().unwrap();
    let rms = |v: &str| {
        let r = rows.iter().find(|r| r["variable"] == v).unwrap();
        assert_eq!(
            r["warn_rms"], 5.0,
            "the default threshold for angles, in degrees"
        );
        r["rms"].as_f64().unwrap()
    };
    let (rms1, rms2) = (rms("q1"), rms("q2"));
    eprintln!("bounded knee: RMS q1 {rms1:.2}°, q2 {rms2:.2}°");
    assert!(rms2 > 5.0 && rms1 < 5.0, "{rms1} {rms2}");
    let w: Vec<String> = warnings_of(&summary)
        .into_iter()
        .filter(|w| w.starts_with("tracking:"))
        .collect();
    assert_eq!(w.len(), 1, "{w:?}");
    assert!(w[0].starts_with("tracking: q2 RMS error "), "{w:?}");
    assert!(w[0].ends_with("° exceeds 5°"), "{w:?}");
    // the message's RMS is the summary's, to its three significant digits
    let shown = number_after(&w[0], "RMS error");
    assert!((shown - rms2).abs() <= 0.005 * rms2, "{shown} vs {rms2}");
    // the same lines on stderr, and in the report's header
    assert_eq!(stderr_warnings(&stderr), warnings_of(&summary), "{stderr}");
    let report = std::fs::read_to_string(out.join("report.html")).unwrap();
    let block = &report[report.find("<div id=\"warnings\"").expect("warnings block")..];
    assert!(block[..block.find("</div>").unwrap()].contains(&w[0]));
    assert!(
        report.find("<div id=\"warnings\"").unwrap() < report.find("<table").unwrap(),
        "in the header, before the tables"
    );
    // the recording as it is: tracked within 5°, no tracking warning
    let free = variant(&dir, "squat_tracking.yaml", |t| t);
    let (code, stderr, summary) = solve_cli(&dir.join("free"), &free);
    assert_eq!(code, 0, "{stderr}");
    for r in summary["tracking"].as_array().unwrap() {
        assert!(r["rms"].as_f64().unwrap() < 5.0, "{r}");
    }
    let w = warnings_of(&summary);
    assert!(!w.iter().any(|w| w.starts_with("tracking")), "{w:?}");
    assert_eq!(stderr_warnings(&stderr), w);
}

/// Solves the recorded squat with `costs` replacing its tracking term.
fn tracked_with(dir: &Path, name: &str, term: &str) -> Solution {
    let path = variant(dir, "squat_tracking.yaml", |t| {
        let old = "    - {name: tracking, type: tracking, weight: 1000.0, scale: pi/2}";
        assert!(t.contains(old));
        t.replace(old, term)
    });
    let path = {
        let p = dir.join(format!("{name}.yaml"));
        std::fs::rename(&path, &p).unwrap();
        p
    };
    let (_, sol) = driver::solve_file(&path, &Overrides::default()).unwrap();
    assert_eq!(sol.status, Status::Solved, "{}", sol.message);
    sol
}

#[test]
fn the_threshold_is_set_on_the_term_and_per_variable() {
    let dir = scratch("threshold");
    // the term's threshold, in degrees: a variable warns exactly when its RMS exceeds it
    let sol = tracked_with(
        &dir,
        "term",
        "    - {name: tracking, type: tracking, weight: 1000.0, scale: pi/2, warn_rms: 2deg}",
    );
    let tracking: Vec<String> = sol
        .warnings
        .iter()
        .filter(|w| w.starts_with("tracking:"))
        .cloned()
        .collect();
    let mut expected = Vec::new();
    for t in &sol.tracking {
        assert!(
            (t.warn_rms.unwrap() - 2.0).abs() < 1e-12,
            "{:?}",
            t.warn_rms
        );
        eprintln!("{}: RMS {:.3}°", t.variable, t.rms);
        if t.rms > 2.0 {
            expected.push(t.variable.clone());
        }
    }
    // measured 1.5° (q1) and 2.6° (q2): one above 2°, one below, so both cases are seen
    assert_eq!(expected, ["q2"]);
    assert_eq!(tracking.len(), 1, "{tracking:?}");
    assert!(tracking[0].starts_with("tracking: q2 RMS error"));
    assert!(tracking[0].ends_with("exceeds 2°"), "{tracking:?}");
    // per variable, in radians (0.02 rad = 1.146°) and never (`.inf`)
    let sol = tracked_with(
        &dir,
        "per_variable",
        "    - {name: tracking, type: tracking, weight: 1000.0, scale: pi/2, warn_rms: 1deg,\n       states: {q1: {warn_rms: 0.02}, q2: {warn_rms: .inf}}}",
    );
    let q1 = sol.tracking.iter().find(|t| t.variable == "q1").unwrap();
    assert!((q1.warn_rms.unwrap() - 0.02f64.to_degrees()).abs() < 1e-12);
    assert!(q1.rms > 0.02f64.to_degrees(), "{}", q1.rms);
    let q2 = sol.tracking.iter().find(|t| t.variable == "q2").unwrap();
    assert_eq!(q2.warn_rms, None);
    let tracking: Vec<&String> = sol
        .warnings
        .iter()
        .filter(|w| w.starts_with("tracking:"))
        .collect();
    assert_eq!(tracking.len(), 1, "{tracking:?}");
    assert!(tracking[0].starts_with("tracking: q1 RMS error"));
    assert!(tracking[0].ends_with("exceeds 1.15°"), "{tracking:?}");
}

#[test]
fn a_bad_threshold_is_an_input_error_at_its_field() {
    let dir = scratch("bad_threshold");
    let check = |name: &str, term: &str| -> String {
        let path = variant(&dir, "squat_tracking.yaml", |t| {
            t.replace(
                "    - {name: tracking, type: tracking, weight: 1000.0, scale: pi/2}",
                term,
            )
        });
        let p = dir.join(format!("{name}.yaml"));
        std::fs::rename(&path, &p).unwrap();
        let o = Command::new(env!("CARGO_BIN_EXE_ocp"))
            .arg("check")
            .arg(&p)
            .output()
            .expect("run ocp");
        assert_eq!(o.status.code(), Some(2), "an input error");
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    let e = check(
        "negative",
        "    - {name: tracking, type: tracking, warn_rms: -2deg}",
    );
    assert!(
        e.contains("negative.yaml:32:")
            && e.contains("objective.costs[1].warn_rms: the RMS error that warns must be positive"),
        "{e}"
    );
    let e = check(
        "unknown",
        "    - {name: tracking, type: tracking, states: {q1: {warn_rm: 2}}}",
    );
    assert!(
        e.contains("unknown.yaml:32:7: objective.costs[1]: expected a list of names or a map of name to `{signal, scale, warn_rms}`"),
        "{e}"
    );
    let e = check(
        "not_constant",
        "    - {name: tracking, type: tracking, states: {q1: {warn_rms: q1 deg}}}",
    );
    assert!(e.contains("objective.costs[1].states.q1.warn_rms"), "{e}");
}

/// The stretches of a warning `... from t = A s to B s [and from t = C s to D s] (phase P)`.
fn stretches(w: &str) -> Vec<(f64, f64)> {
    w.split("from t = ")
        .skip(1)
        .map(|s| {
            let a: f64 = s.split(' ').next().unwrap().parse().unwrap();
            let b = number_after(s, " s to ");
            (a, b)
        })
        .collect()
}

#[test]
fn a_heavy_squat_saturates_its_vasti_and_the_default_squat_does_not() {
    let dir = scratch("saturation");
    // twice the body mass: the vasti hold the squat's bottom at full activation
    let heavy = variant(&dir, "squat.yaml", |t| {
        t.replace("mass_scale: 1.0", "mass_scale: 2.0")
    });
    let out = dir.join("heavy");
    let (code, stderr, summary) = solve_cli(&out, &heavy);
    assert_eq!(code, 0, "{stderr}");
    let w = warnings_of(&summary);
    eprintln!("{w:?}");
    assert_eq!(stderr_warnings(&stderr), w, "{stderr}");
    let report = std::fs::read_to_string(out.join("report.html")).unwrap();
    let sol = Solution::read(&out).unwrap();
    assert_eq!(sol.warnings, w);
    // every warning against the trajectory: inside its stretches the activation is at or
    // above 0.99 at every mesh point, outside below, and each stretch lasts ≥ 5 % of the phase
    let mut seen = 0;
    for p in &sol.phases {
        for (name, a) in p.state_names.iter().zip(&p.states) {
            let Some(m) = name.strip_prefix("a_") else {
                continue;
            };
            let head = format!("muscle {m} fully activated from");
            let mine: Vec<&String> = w
                .iter()
                .filter(|x| x.starts_with(&head) && x.ends_with(&format!("(phase {})", p.name)))
                .collect();
            assert!(mine.len() <= 1, "{mine:?}");
            let Some(msg) = mine.first() else {
                continue;
            };
            assert!(report.contains(msg.as_str()), "{msg} in the report");
            seen += 1;
            let st = stretches(msg);
            assert!(!st.is_empty(), "{msg}");
            let tol = 1e-3; // the message's rounding
            for &(s, e) in &st {
                assert!(
                    e - s >= SATURATION_MIN_FRACTION * (p.tf - p.t0) - 2.0 * tol,
                    "{msg}"
                );
            }
            for (&t, &v) in p.time.iter().zip(a) {
                if st.iter().any(|&(s, e)| t > s + tol && t < e - tol) {
                    assert!(v >= SATURATION_LEVEL, "{m} at t = {t}: {v} ({msg})");
                }
            }
            // and the mesh points just outside each stretch are below the level
            for &(s, e) in &st {
                let before = p.time.iter().rposition(|&t| t < s - tol);
                let after = p.time.iter().position(|&t| t > e + tol);
                for k in before.into_iter().chain(after) {
                    assert!(
                        a[k] < SATURATION_LEVEL,
                        "{m} at t = {}: {} ({msg})",
                        p.time[k],
                        a[k]
                    );
                }
            }
        }
    }
    assert!(seen >= 1, "a saturation warning: {w:?}");
    assert!(
        w.iter()
            .any(|x| x.starts_with("muscle VAS fully activated")),
        "{w:?}"
    );

    // the squat as given: its tibialis touches full activation at t = 0 (the free initial
    // activation), for an instant, which is no warning
    let plain = variant(&dir, "squat.yaml", |t| t);
    let out = dir.join("plain");
    let (code, stderr, summary) = solve_cli(&out, &plain);
    assert_eq!(code, 0, "{stderr}");
    assert_eq!(
        summary["warnings"],
        serde_json::json!([]),
        "present and empty"
    );
    assert!(stderr_warnings(&stderr).is_empty(), "{stderr}");
    let sol = Solution::read(&out).unwrap();
    let ta = sol.phases[0]
        .state_names
        .iter()
        .position(|n| n == "a_TA")
        .unwrap();
    let peak = sol.phases[0].states[ta]
        .iter()
        .fold(0.0f64, |m, &v| m.max(v));
    assert!(
        peak >= SATURATION_LEVEL,
        "the touch the rule ignores: {peak}"
    );
    let report = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(!report.contains("<div id=\"warnings\""));
}
