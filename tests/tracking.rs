//! Tracking recorded motion (issue 8): the zero-lag Butterworth filter against its analytic
//! response, the readers and the column mapping, bad recordings (each error names the
//! recording and the line), the predictive squat recovered by tracking its own `.mot`, and the
//! real recording of `problems/squat_tracking.yaml`.

use ocp::driver::{self, Overrides};
use ocp::motion::{self, ColumnMap, Processing};
use ocp::nlp::Status;
use ocp::solution::Solution;
use std::f64::consts::PI;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn tmp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("ocp_tracking_{}_{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Gain and phase of `y` against sin(2π f t) over whole periods of `[a, b)`.
fn gain_phase(t: &[f64], y: &[f64], f: f64, a: f64, b: f64) -> (f64, f64) {
    let (mut s, mut c, mut n) = (0.0, 0.0, 0.0);
    for (&ti, &yi) in t.iter().zip(y) {
        if ti >= a && ti < b {
            s += yi * (2.0 * PI * f * ti).sin();
            c += yi * (2.0 * PI * f * ti).cos();
            n += 1.0;
        }
    }
    let (s, c) = (2.0 * s / n, 2.0 * c / n);
    ((s * s + c * c).sqrt(), c.atan2(s))
}

#[test]
fn filter_matches_the_analytic_zero_lag_butterworth_response() {
    let (fs, fc) = (1000.0, 10.0);
    // one pass: |H| = 1/√2 at the cut-off, from the coefficients
    let (b, a) = motion::butterworth2(fs, fc);
    let w = 2.0 * PI * fc / fs;
    let z = |k: f64| (k * w).cos();
    let zs = |k: f64| -(k * w).sin();
    let num = (
        b[0] + b[1] * z(1.0) + b[2] * z(2.0),
        b[1] * zs(1.0) + b[2] * zs(2.0),
    );
    let den = (
        a[0] + a[1] * z(1.0) + a[2] * z(2.0),
        a[1] * zs(1.0) + a[2] * zs(2.0),
    );
    let one_pass = (num.0.hypot(num.1)) / (den.0.hypot(den.1));
    assert!((one_pass - 0.5f64.sqrt()).abs() < 1e-12, "{one_pass}");
    // forward-backward on sines: gain |H|², zero phase
    let t: Vec<f64> = (0..10_000).map(|k| k as f64 / fs).collect();
    for f in [0.5, 1.0, 5.0, 10.0, 20.0, 40.0] {
        let x: Vec<f64> = t.iter().map(|&ti| (2.0 * PI * f * ti).sin()).collect();
        let y = motion::filtfilt(&x, fs, fc);
        let (g, ph) = gain_phase(&t, &y, f, 2.0, 8.0);
        let expected = motion::filtfilt_gain(fs, fc, f);
        assert!(
            (g - expected).abs() < 1e-4,
            "{f} Hz: gain {g}, expected {expected}"
        );
        assert!(
            ph.abs() < 1e-4,
            "{f} Hz: phase {ph} rad (zero lag expected)"
        );
        if f == fc {
            assert!((g - 0.5).abs() < 1e-4, "gain at the cut-off {g}");
        }
        if f <= 1.0 {
            // well below the cut-off the sine passes unchanged, ends included
            let err = x
                .iter()
                .zip(&y)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(err < 2e-3, "{f} Hz: max change {err}");
            let mid = x[1000..9000]
                .iter()
                .zip(&y[1000..9000])
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(mid < 2e-4, "{f} Hz: max change {mid} inside");
        }
    }
}

fn map(signal: &str, column: &str) -> ColumnMap {
    ColumnMap {
        signal: signal.into(),
        column: column.into(),
        sign: 1.0,
        scale: 1.0,
        offset: 0.0,
        unit: None,
    }
}

#[test]
fn readers_and_the_column_mapping() {
    let d = tmp_dir("readers");
    // .mot in degrees: converted to radians; sign, scale and offset applied in that order
    let mot = d.join("a.mot");
    let mut text =
        "x\nversion=1\nnRows=101\nnColumns=3\ninDegrees=yes\nendheader\ntime\tknee\tpelvis_tx\n"
            .to_string();
    for k in 0..=100 {
        let t = k as f64 * 0.01;
        text.push_str(&format!("{t}\t{}\t{}\n", 30.0 + 10.0 * t, 0.5 * t));
    }
    std::fs::write(&mot, text).unwrap();
    let rec = motion::read(&mot, None).unwrap();
    assert!(rec.in_degrees);
    assert_eq!(rec.header_line, 7);
    let maps = [
        ColumnMap {
            sign: -1.0,
            scale: 2.0,
            offset: 0.1,
            ..map("q2", "knee")
        },
        ColumnMap {
            unit: Some("m".into()),
            ..map("x", "pelvis_tx")
        },
    ];
    let p = Processing {
        cutoff: None,
        rate: Some(200.0),
        window: Some((0.2, 0.8)),
    };
    let s = motion::process(&rec, &maps, &p).unwrap();
    let (q2, dq2) = s.signal("q2").unwrap();
    let (x, dx) = s.signal("x").unwrap();
    assert!(s.time[0] < 0.2 + 1e-12 && *s.time.last().unwrap() > 0.8 - 1e-12);
    assert!(
        (s.time[1] - s.time[0] - 0.005).abs() < 1e-12,
        "resampled at 200 Hz"
    );
    for (k, &t) in s.time.iter().enumerate() {
        let want = -2.0 * (30.0 + 10.0 * t).to_radians() + 0.1;
        assert!((q2[k] - want).abs() < 1e-12, "{t}: {} vs {want}", q2[k]);
        assert!(
            (dq2[k] + 20f64.to_radians()).abs() < 1e-9,
            "{t}: {}",
            dq2[k]
        );
        assert!((x[k] - 0.5 * t).abs() < 1e-12 && (dx[k] - 0.5).abs() < 1e-9);
    }
    // a filtered straight line stays a straight line
    let s = motion::process(
        &rec,
        &maps,
        &Processing {
            cutoff: Some(6.0),
            ..p
        },
    )
    .unwrap();
    let (q2f, _) = s.signal("q2").unwrap();
    for (k, &t) in s.time.iter().enumerate() {
        let want = -2.0 * (30.0 + 10.0 * t).to_radians() + 0.1;
        assert!((q2f[k] - want).abs() < 1e-9, "{t}: {} vs {want}", q2f[k]);
    }
    // CSV with a time column; .trc markers in mm become m
    let csv = d.join("b.csv");
    std::fs::write(&csv, "Time,q1\n0,1\n0.5,2\n1,3\n1.5,4\n").unwrap();
    let rec = motion::read(&csv, None).unwrap();
    assert_eq!(rec.column("q1").unwrap(), &[1.0, 2.0, 3.0, 4.0]);
    let trc = d.join("c.trc");
    std::fs::write(
        &trc,
        "PathFileType\t4\t(X/Y/Z)\tc.trc\nDataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\n100\t100\t4\t1\tmm\nFrame#\tTime\tKNE\t\t\n\t\tX1\tY1\tZ1\n\n1\t0.00\t10\t500\t0\n2\t0.01\t11\t501\t0\n3\t0.02\t12\t502\t0\n4\t0.03\t13\t503\t0\n",
    )
    .unwrap();
    let rec = motion::read(&trc, None).unwrap();
    let s = motion::process(
        &rec,
        &[map("y", "KNE_Y")],
        &Processing {
            cutoff: None,
            rate: None,
            window: None,
        },
    )
    .unwrap();
    let (y, _) = s.signal("y").unwrap();
    assert!(
        (y[0] - 0.5).abs() < 1e-12 && (y[3] - 0.503).abs() < 1e-12,
        "{y:?}"
    );
}

/// A problem tracking `file` (in tests/motion_malformed/) over [0, 1] s.
fn malformed_problem(file: &str, columns: &str) -> String {
    format!(
        "name: bad_recording
phases:
  - t0: 0
    tf: 1
    states:
      - {{name: x, lower: -10, upper: 10}}
    controls:
      - {{name: u, lower: -10, upper: 10}}
    dynamics: {{x: u}}
track:
  file: {file}
  columns: {columns}
  cutoff: 2         # Hz: these recordings are sampled at 10 Hz
objective:
  costs:
    - {{name: effort, type: effort, weight: 0.01}}
    - {{name: fit, type: tracking, states: {{x: {{signal: q1}}}}}}
"
    )
}

/// The error of resolving a problem that tracks `file`: it must name the problem file's
/// `track.file` field, and the recording with the line.
fn resolve_error(file: &str, columns: &str) -> String {
    let dir = root().join("tests/motion_malformed");
    let path = dir.join("problem.yaml");
    let f = ocp::spec::parse_str(&malformed_problem(file, columns), &path).unwrap();
    let e = ocp::problem::resolve(&f).expect_err("a bad recording");
    assert_eq!(e.path, "track.file", "{e}");
    assert_eq!(e.line, 11, "{e}");
    e.to_string()
}

#[test]
fn bad_recordings_give_errors_naming_file_and_line() {
    let dir = root().join("tests/motion_malformed");
    let cases: &[(&str, &str, usize, &str)] = &[
        (
            "missing_column.mot",
            "{q1: ankle_angle_r, q2: knee_angle_r}",
            7,
            "no column `knee_angle_r` (mapped to `q2`)",
        ),
        (
            "time_not_increasing.mot",
            "{q1: ankle_angle_r}",
            12,
            "time is not increasing: 0.3 follows 0.35 (line 11)",
        ),
        (
            "nan_gap.mot",
            "{q1: ankle_angle_r, q2: knee_angle_r}",
            10,
            "column `knee_angle_r` has a gap: no finite value from t = 0.2 s (line 10) to t = 0.4 s (line 12)",
        ),
        (
            "too_short.mot",
            "{q1: ankle_angle_r}",
            13,
            "the recording ends at t = 0.5 s, before phase 'p1' ends (tf = 1 s): the recording is shorter than the problem",
        ),
        (
            "lying_nrows.mot",
            "{q1: ankle_angle_r}",
            3,
            "the header says nRows=20 but the file has 6 data rows",
        ),
        (
            "lying_ncolumns.mot",
            "{q1: ankle_angle_r}",
            4,
            "the header says nColumns=4 but the column-name row (line 7) has 3 columns",
        ),
        (
            "marker_gap.trc",
            "{q1: KNE_X}",
            9,
            "column `KNE_X` has a gap: no finite value from t = 0.02 s (line 9) to t = 0.03 s (line 10)",
        ),
        (
            "csv_no_time.csv",
            "{q1: q1}",
            1,
            "no time column `time` among the columns `frame`, `q1`, `q2`",
        ),
        (
            "not_a_number.mot",
            "{q1: ankle_angle_r}",
            9,
            "'abc' in column 'knee_angle_r' is not a number",
        ),
    ];
    for &(file, columns, line, message) in cases {
        let msg = resolve_error(file, columns);
        let want = format!("{}:{line}: {message}", dir.join(file).display());
        assert!(msg.contains(&want), "{file}:\n  got  {msg}\n  want …{want}");
    }
    // the same through the reader alone: a MotionError with file and line
    let e = motion::read(&dir.join("lying_nrows.mot"), None).unwrap_err();
    assert_eq!((e.file.clone(), e.line), (dir.join("lying_nrows.mot"), 3));
    // every file of the corpus is a case
    let mut files: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    files.sort();
    let mut listed: Vec<String> = cases.iter().map(|c| c.0.to_string()).collect();
    listed.sort();
    assert_eq!(files, listed);
}

fn state(p: &ocp::solution::PhaseSolution, name: &str) -> Vec<f64> {
    let i = p.state_names.iter().position(|n| n == name).unwrap();
    p.states[i].clone()
}

/// Writes the joint angles of a solution as an OpenSim .mot in degrees (OpenSim column names).
fn write_mot(sol: &Solution, path: &Path) {
    let mut rows: Vec<(f64, f64, f64)> = Vec::new();
    for p in &sol.phases {
        let (q1, q2) = (state(p, "q1"), state(p, "q2"));
        for k in 0..p.time.len() {
            if rows.last().is_some_and(|r| p.time[k] <= r.0) {
                continue; // the junction point of two phases
            }
            rows.push((p.time[k], q1[k].to_degrees(), q2[k].to_degrees()));
        }
    }
    let mut text = format!(
        "predictive squat\nversion=1\nnRows={}\nnColumns=3\ninDegrees=yes\nendheader\ntime\tankle_angle_r\tknee_angle_r\n",
        rows.len()
    );
    for (t, a, b) in rows {
        text.push_str(&format!("{t:.15e}\t{a:.15e}\t{b:.15e}\n"));
    }
    std::fs::write(path, text).unwrap();
}

#[test]
fn tracking_the_predictive_squat_recovers_its_states() {
    let (_, pred) =
        driver::solve_file(&root().join("problems/squat.yaml"), &Overrides::default()).unwrap();
    assert_eq!(pred.status, Status::Solved);
    let dir = tmp_dir("self");
    let mot = dir.join("predictive.mot");
    write_mot(&pred, &mot);
    let model = root().join("models/squat2d.yaml");
    let problem = format!(
        "name: self_tracking
model: {{file: {}}}
track:
  file: predictive.mot
  columns: {{q1: ankle_angle_r, q2: knee_angle_r}}   # inDegrees=yes: degrees to radians
  rate: 200
  cutoff: 20
  timing: true
phases:
  - name: squat
    t0: {{}}
    tf: {{}}
    states:     # the predictive problem's boundary conditions, not its via posture at 0.5 s
      - {{name: q1, initial: 0, final: 0}}
      - {{name: q2, initial: 0, final: 0}}
      - {{name: u1, initial: 0, final: 0}}
      - {{name: u2, initial: 0, final: 0}}
objective:
  costs:
    - {{name: effort, type: effort, weight: 1.0e-4}}
    - {{name: tracking, type: tracking, weight: 1, scale: pi/2}}
mesh: {{intervals: 40, points: 3, scheme: flipped_lgr, refine: false}}
",
        model.display()
    );
    let path = dir.join("self.yaml");
    std::fs::write(&path, problem).unwrap();
    let (_, sol) = driver::solve_file(&path, &Overrides::default()).unwrap();
    assert_eq!(sol.status, Status::Solved, "{}", sol.message);
    let tp = &sol.phases[0];
    assert_eq!((tp.t0, tp.tf), (0.0, 1.0), "phase times from the recording");
    // compare at every mesh point of the predictive solution
    let mut worst = [0.0f64; 4];
    for p in &pred.phases {
        for (k, &t) in p.time.iter().enumerate() {
            let x = tp.states_at(t);
            for (j, name) in ["q1", "q2", "u1", "u2"].iter().enumerate() {
                let i = p.state_names.iter().position(|n| n == name).unwrap();
                let e = (x[i] - p.states[i][k]).abs().to_degrees();
                worst[j] = worst[j].max(e);
            }
        }
    }
    eprintln!("max |Δq1|, |Δq2| (deg), |Δu1|, |Δu2| (deg/s): {worst:?}");
    // Tolerances: 0.1° on the angles (range 0-60°), 3°/s on the speeds (peaks above 200°/s).
    // Measured: 0.06° and 0.05°, 1.3°/s and 2.2°/s, largest at the via posture (t = 0.5 s,
    // where the predictive solution's controls may jump between its phases) and near the end.
    // The tiny effort weight trades a little tracking for effort; the 20 Hz cut-off keeps
    // the filter's own error below that (at 10 Hz it is 0.27° at the fast end of the motion).
    assert!(worst[0] < 0.1 && worst[1] < 0.1, "angles: {worst:?}");
    assert!(worst[2] < 3.0 && worst[3] < 3.0, "speeds: {worst:?}");
    // the summary's RMS errors, in degrees, agree
    assert_eq!(sol.tracking.len(), 2);
    for t in &sol.tracking {
        assert_eq!(t.unit, "deg");
        assert!(t.rms < 0.05, "{}: {} deg", t.variable, t.rms);
    }
    // the report's animation shows the recording as a ghost: its joints follow the solution's
    // as closely as the angles do (0.1° on 0.4 m is 0.7 mm), not exactly (it is the recording)
    let a = sol.animation.as_ref().expect("an animation");
    let mut worst_mm = 0.0f64;
    for f in &a.frames {
        let g = f
            .ghost
            .as_ref()
            .expect("every frame has the recorded motion");
        for (gb, b) in g.iter().zip(&f.figure.bones) {
            let d: f64 = (0..3)
                .map(|i| (gb[1][i] - b[1][i]).powi(2))
                .sum::<f64>()
                .sqrt();
            worst_mm = worst_mm.max(1e3 * d);
        }
    }
    assert!(
        worst_mm < 2.0 && worst_mm > 1e-6,
        "ghost off by {worst_mm} mm"
    );
}

#[test]
fn tracking_the_recorded_squat_converges_and_reports_rms_errors() {
    let path = root().join("problems/squat_tracking.yaml");
    let (problem, sol) = driver::solve_file(&path, &Overrides::default()).unwrap();
    assert_eq!(sol.status, Status::Solved, "{}", sol.message);
    // the phase spans the recording (146 rows at 100 Hz)
    assert_eq!((sol.phases[0].t0, sol.phases[0].tf), (0.0, 1.45));
    // costs: each term weighted and unweighted
    let cost = |n: &str| sol.costs.iter().find(|c| c.name == n).unwrap().clone();
    let (effort, track) = (cost("effort"), cost("tracking"));
    assert_eq!(track.weight, 1000.0);
    assert!((track.weighted - 1000.0 * track.value).abs() <= 1e-12 * track.weighted);
    assert!((sol.objective - effort.weighted - track.weighted).abs() < 1e-9);
    // the tracking term is ∫ Σ ((q_ref − q)/(π/2))² dt: recompute it from the samples
    let mut integral = 0.0;
    for t in &sol.tracking {
        let e: Vec<f64> = t
            .solution
            .iter()
            .zip(&t.reference)
            .map(|(a, b)| ((a - b).to_radians() / (PI / 2.0)).powi(2))
            .collect();
        for k in 1..e.len() {
            integral += 0.5 * (e[k] + e[k - 1]) * (t.time[k] - t.time[k - 1]);
        }
    }
    assert!(
        (integral - track.value).abs() < 0.01 * track.value,
        "{integral} vs {}",
        track.value
    );
    // the RMS tracking errors are in the summary, in degrees
    let json = sol.summary_json();
    let rows = json["tracking"].as_array().unwrap();
    assert_eq!(rows.len(), 2);
    for (r, (name, limit)) in rows.iter().zip([("q1", 2.5), ("q2", 3.5)]) {
        assert_eq!(r["variable"], name);
        assert_eq!(r["unit"], "deg");
        let rms = r["rms"].as_f64().unwrap();
        eprintln!(
            "RMS tracking error of {name}: {rms:.3} deg (max {:.3})",
            r["max_abs"]
        );
        assert!(rms > 0.0 && rms < limit, "{name}: {rms} deg");
        assert!(r["rms_measured"].as_f64().unwrap() < limit);
        assert_eq!(r["samples"], 146);
    }
    assert_eq!(problem.tracking.len(), 2);
    // the plots: tracked against measured angles, and the excitations
    let out = tmp_dir("real");
    sol.write(&out).unwrap();
    let svg = std::fs::read_to_string(out.join("tracking.svg")).unwrap();
    assert!(svg.contains("q2 measured") && svg.contains("q1 (squat)"));
    let overview = std::fs::read_to_string(out.join("tracking_overview.svg")).unwrap();
    assert!(overview.contains("e_VAS"));
}

#[test]
fn speed_and_control_tracking_and_effort_on_states() {
    // x = sin(πt) recorded with its second derivative; a double integrator can follow it
    // exactly: x tracks x, v tracks dx/dt (the derivative of the filtered signal), u tracks
    // the recorded acceleration.
    let d = tmp_dir("kinds");
    let mut csv = "time,x_mm,acc\n".to_string();
    for k in 0..=200 {
        let t = k as f64 * 0.01;
        let x = (PI * t).sin();
        csv.push_str(&format!("{t},{},{}\n", 1000.0 * x, -PI * PI * x));
    }
    std::fs::write(d.join("rec.csv"), csv).unwrap();
    let problem = "name: kinds
track:
  file: rec.csv
  columns: {x: {column: x_mm, unit: mm}, acc: acc}
  timing: true
phases:
  - t0: {}
    tf: {}
    states:
      - {name: x, lower: -2, upper: 2}
      - {name: v, lower: -10, upper: 10}
    controls:
      - {name: u, lower: -20, upper: 20}
    dynamics: {x: v, v: u}
objective:
  costs:
    - {name: position, type: tracking, states: [x], weight: 100}
    - {name: speed, type: tracking, kind: speed, states: {v: {signal: x, scale: 3}}, weight: 100}
    - {name: acceleration, type: tracking, kind: control, states: {u: {signal: acc}}, scale: 10}
    - {name: kinetic, type: effort, states: ['v*'], weight: 1.0e-9}
mesh: {intervals: 20, points: 4, refine: false}
";
    let path = d.join("kinds.yaml");
    std::fs::write(&path, problem).unwrap();
    let (problem, sol) = driver::solve_file(&path, &Overrides::default()).unwrap();
    assert_eq!(sol.status, Status::Solved, "{}", sol.message);
    assert_eq!((sol.phases[0].t0, sol.phases[0].tf), (0.0, 2.0));
    assert_eq!(problem.tracking.len(), 3);
    // within 1e-3 of each signal's amplitude (measured: 6e-8, 2e-7 and 7e-3 on π²)
    for (t, amplitude) in sol.tracking.iter().zip([1.0, PI, PI * PI]) {
        eprintln!("{} {}: rms {:.2e}", t.cost, t.variable, t.rms);
        assert!(
            t.rms < 1e-3 * amplitude,
            "{} {}: rms {}",
            t.cost,
            t.variable,
            t.rms
        );
    }
    // ∫ v² dt = ∫ π² cos²(πt) dt over [0, 2] = π²
    let kinetic = sol.costs.iter().find(|c| c.name == "kinetic").unwrap();
    assert!(
        (kinetic.value - PI * PI).abs() < 1e-3 * PI * PI,
        "{}",
        kinetic.value
    );
    assert!((kinetic.weighted - 1e-9 * kinetic.value).abs() < 1e-20);
}

#[test]
fn tracking_terms_in_the_problem_file_are_checked() {
    let dir = tmp_dir("checked");
    let mut mot = "ok\nversion=1\nnRows=13\nnColumns=3\ninDegrees=yes\nendheader\ntime\tankle_angle_r\tknee_angle_r\n".to_string();
    for k in 0..=12 {
        mot.push_str(&format!("{}\t{k}\t{k}\n", k as f64 / 10.0));
    }
    std::fs::write(dir.join("ok.mot"), mot).unwrap();
    let path = dir.join("problem.yaml");
    let err = |src: String| {
        let f = ocp::spec::parse_str(&src, &path).unwrap();
        ocp::problem::resolve(&f).expect_err("invalid")
    };
    let good = malformed_problem("ok.mot", "{q1: ankle_angle_r}");
    let f = ocp::spec::parse_str(&good, &path).unwrap();
    ocp::problem::resolve(&f).unwrap();
    // an unknown state, with a suggestion
    let e = err(good.replace("states: {x: {signal: q1}}", "states: {y: {signal: q1}}"));
    assert_eq!(e.path, "objective.costs[1].states.y", "{e}");
    assert!(
        e.message.contains("phase 'p1' has no state 'y' to track"),
        "{e}"
    );
    // a signal the recording does not map
    let e = err(good.replace("{signal: q1}", "{signal: q9}"));
    assert!(e.message.contains("no signal 'q9'"), "{e}");
    // a normalisation that is not positive
    let e = err(good.replace("{signal: q1}", "{signal: q1, scale: -pi}"));
    assert!(e.message.contains("must be positive"), "{e}");
    // no recording at all
    let no_track = good
        .lines()
        .filter(|l| {
            !["track:", "  file:", "  columns:", "  cutoff:"]
                .iter()
                .any(|p| l.starts_with(p))
        })
        .collect::<Vec<_>>()
        .join("\n");
    let e = err(no_track);
    assert!(e.message.contains("needs a recording"), "{e}");
    // `timing: true` against a fixed tf that disagrees with the recording (0 … 1.2 s)
    let e = err(good.replace("  cutoff: 2", "  cutoff: 2\n  timing: true"));
    assert_eq!(e.path, "phases[0].tf", "{e}");
    assert!(e.message.contains("sets tf = 1.2"), "{e}");
}
