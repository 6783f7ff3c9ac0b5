//! The model that problems solve with, built from an OpenSim model (`OsimModel::to_model`):
//! couplers eliminated, muscles on their OpenSim paths over exact (shortest-path) wraps.
//! Its lengths against OpenSim 4.6's own (tests/osim_reference), its moment arms and
//! lengthening speeds against the derivatives of its own lengths, and its skeleton against
//! the energy it must conserve. With `wrapping: opensim`, its muscles against OpenSim's at
//! Moco's optimal squat-to-stand, and that problem's optimum against Moco's.

mod common;

use ocp::biomech::geometry::Wrapping;
use ocp::biomech::osim::{OsimModel, WrapShape};
use ocp::biomech::Model;
use serde_json::Value;
use std::path::Path;

use common::{floats, OSIM_MODELS as MODELS};

fn load(name: &str) -> (OsimModel, Model, Value) {
    let (o, r) = common::osim_and_reference(name);
    let m = o.to_model(&Default::default());
    (o, m, r)
}

/// The solved coordinates' values of a reference state's `key` (`q` or `u`).
fn solved(m: &Model, r: &Value, s: &Value, key: &str) -> Vec<f64> {
    let names: Vec<&str> = r["coordinates"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["name"].as_str().unwrap())
        .collect();
    let v = floats(&s[key]);
    m.coordinates
        .iter()
        .map(|c| v[names.iter().position(|n| *n == c.name).expect("coordinate")])
        .collect()
}

#[test]
fn the_solving_models_lengths_are_opensims() {
    // exact wraps (shortest paths) instead of OpenSim's tangent-point methods: most lengths
    // agree within 0.1 mm; the rest are OpenSim's artefacts (tests/osim_wrap.rs) and its
    // ellipsoid plane method
    let mut report = Vec::new();
    for name in MODELS {
        let (_, m, r) = load(name);
        let (mut beyond, mut n, mut worst_unwrapped) = (0, 0, 0.0_f64);
        let mut errors = Vec::new();
        for s in r["states"].as_array().unwrap() {
            let (q, u) = (solved(&m, &r, s, "q"), solved(&m, &r, s, "u"));
            let lengths = floats(&s["muscle_length"]);
            let names: Vec<&str> = r["muscles"]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_str().or_else(|| x["name"].as_str()).unwrap())
                .collect();
            for (i, p) in m.muscle_paths(&q, &u).iter().enumerate() {
                let k = names
                    .iter()
                    .position(|x| *x == m.muscles[i].name)
                    .expect("muscle");
                let d = (p.length - lengths[k]).abs();
                if m.muscles[i].wraps.is_empty() {
                    worst_unwrapped = worst_unwrapped.max(d);
                }
                if d > 1e-4 {
                    beyond += 1;
                }
                errors.push(d);
                n += 1;
            }
        }
        errors.sort_by(f64::total_cmp);
        assert!(
            beyond * 10 <= n,
            "{name}: {beyond} of {n} lengths off by > 0.1 mm"
        );
        assert!(
            worst_unwrapped < 1e-9,
            "{name}: unwrapped lengths off by {worst_unwrapped:e} m"
        );
        report.push(format!(
            "{name}: {beyond} of {n} lengths differ from OpenSim's by > 0.1 mm (median {:.1e} m, \
             max {:.1e} m)",
            errors[n / 2],
            errors[n - 1]
        ));
    }
    println!("{}", report.join("\n"));
}

#[test]
fn moment_arms_and_speeds_are_the_derivatives_of_the_lengths() {
    // ∂l/∂q from the envelope theorem (tangent points held on their wrap objects) and
    // l̇ = Σ ∂l/∂q_j u_j, against central differences of the lengths
    for name in MODELS {
        let (_, m, r) = load(name);
        let h = 1e-6;
        let (mut worst, mut worst_speed, mut n) = (0.0_f64, 0.0_f64, 0);
        let mut worst_ellipsoid = 0.0_f64;
        // the geodesic over an ellipsoid is found iteratively (to about a micrometre of
        // moment arm); the other wraps are closed forms
        let on_ellipsoid: Vec<bool> = m
            .muscles
            .iter()
            .map(|mu| {
                mu.wraps
                    .iter()
                    .any(|w| matches!(m.wrap_objects[w.object].shape, WrapShape::Ellipsoid { .. }))
            })
            .collect();
        for s in r["states"].as_array().unwrap().iter().take(3) {
            let (q, u) = (solved(&m, &r, s, "q"), solved(&m, &r, s, "u"));
            let paths = m.muscle_paths(&q, &u);
            for (i, p) in paths.iter().enumerate() {
                // one muscle's path alone (its bodies' kinematics only) is the same
                let alone = m.muscle_path(&q, &u, i);
                assert_eq!(alone.length, p.length, "{name} muscle {i}");
                assert_eq!(alone.moment_arms, p.moment_arms, "{name} muscle {i}");
            }
            let at = |dq: &dyn Fn(usize) -> f64| -> Vec<f64> {
                let qq: Vec<f64> = (0..q.len()).map(|j| q[j] + dq(j)).collect();
                m.muscle_paths(&qq, &u).iter().map(|p| p.length).collect()
            };
            for j in 0..q.len() {
                let (lp, lm) = (
                    at(&|c| if c == j { h } else { 0.0 }),
                    at(&|c| if c == j { -h } else { 0.0 }),
                );
                for (i, p) in paths.iter().enumerate() {
                    let fd = (lp[i] - lm[i]) / (2.0 * h);

                    let e = (p.moment_arms[j] - fd).abs();
                    if on_ellipsoid[i] {
                        worst_ellipsoid = worst_ellipsoid.max(e);
                    } else {
                        worst = worst.max(e);
                    }
                    n += 1;
                }
            }
            let (lp, lm) = (at(&|c| h * u[c]), at(&|c| -h * u[c]));
            for (i, p) in paths.iter().enumerate() {
                if !on_ellipsoid[i] {
                    worst_speed = worst_speed.max((p.velocity - (lp[i] - lm[i]) / (2.0 * h)).abs());
                }
            }
        }
        println!(
            "{name}: {n} moment arms, worst {worst:e} m ({worst_ellipsoid:e} m over ellipsoids); \
             speeds worst {worst_speed:e} m/s"
        );
        assert!(worst < 1e-7, "{name}: moment arms off by {worst:e} m");
        assert!(
            worst_ellipsoid < 2e-5,
            "{name}: moment arms over ellipsoids off by {worst_ellipsoid:e} m"
        );
        assert!(
            worst_speed < 1e-7,
            "{name}: speeds off by {worst_speed:e} m/s"
        );
    }
}

/// `ocp solve problems/squat_to_stand.yaml` on `intervals` mesh intervals: the summary.
fn solve_squat_to_stand(intervals: usize) -> Value {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    // coarse meshes for the test's speed: on 10 intervals the last one departs by 0.14
    // (relative) when re-integrated, which the accuracy check rightly calls inaccurate;
    // what is compared here is the optimum's convergence with the mesh
    let n = intervals.to_string();
    let args = ["--intervals", n.as_str(), "--accuracy", "inf"];
    solve(&root.join("problems/squat_to_stand.yaml"), &args)
}

/// `ocp solve -q ARGS PROBLEM`: the summary.
fn solve(problem: &Path, args: &[&str]) -> Value {
    let stem = problem.file_stem().unwrap().to_string_lossy();
    let tag = format!(
        "ocp_osim_model_{}_{stem}_{}",
        std::process::id(),
        args.join("_")
    );
    let out = std::env::temp_dir().join(tag);
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_ocp"))
        .args(["solve", "-q"])
        .args(args)
        .arg("-o")
        .arg(&out)
        .arg(problem)
        .status()
        .expect("runs");
    assert!(
        status.success(),
        "ocp solve {args:?} {} failed",
        problem.display()
    );
    let text = std::fs::read_to_string(out.join("summary.json")).expect("summary");
    let _ = std::fs::remove_dir_all(&out);
    serde_json::from_str(&text).expect("json")
}

#[test]
fn squat_to_stand_as_moco_poses_it_reaches_mocos_optimum() {
    // problems/squat_to_stand_moco.yaml (`wrapping: opensim`) on Moco's 25 intervals: the
    // optimum within 1e-3 of Moco 4.6's own (docs/peers/moco_squat_to_stand.json, made by
    // scripts/moco_squat_to_stand.py). With the exact wraps the same problem's optimum is
    // further than that above Moco's: the difference is OpenSim's wrapping, not the
    // transcription or the muscles.
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("docs/peers/moco_squat_to_stand.json")).unwrap();
    let moco = serde_json::from_str::<Value>(&text).unwrap()["objective"]
        .as_f64()
        .unwrap();
    let problem = root.join("problems/squat_to_stand_moco.yaml");
    let text = std::fs::read_to_string(&problem).unwrap();
    assert!(text.contains("wrapping: opensim"));
    let objective = |s: Value| -> f64 {
        assert_eq!(s["status"], "solved", "{}", s["message"]);
        s["objective"].as_f64().unwrap()
    };
    let j = objective(solve(&problem, &[]));
    let dir = std::env::temp_dir().join(format!("ocp_osim_model_exact_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let models = root.join("models/osim/");
    let exact = text
        .replace("wrapping: opensim", "wrapping: exact")
        .replace("../models/osim/", &models.to_string_lossy());
    let exact_file = dir.join("squat_to_stand_exact.yaml");
    std::fs::write(&exact_file, exact).unwrap();
    let j_exact = objective(solve(&exact_file, &[]));
    let _ = std::fs::remove_dir_all(&dir);
    let (rel, rel_exact) = ((j - moco) / moco, (j_exact - moco) / moco);
    println!("J = {j} (opensim wrapping), {j_exact} (exact); Moco {moco}: {rel:e}, {rel_exact:e}");
    assert!(rel.abs() < 1e-3, "J = {j} against Moco's {moco}: {rel:e}");
    assert!(
        rel_exact > 1e-3,
        "exact wraps: J = {j_exact} against Moco's {moco}"
    );
}

#[test]
fn moco_squat_to_stand_solves_on_the_opensim_model_and_converges_with_the_mesh() {
    // the OpenSim model in a problem file (wraps, the coupled patella, De Groote muscles):
    // solved on two meshes, the optimum settles (a transcription of the wrong dynamics, or
    // derivatives that disagree with the functions, would not)
    let (coarse, fine) = (solve_squat_to_stand(10), solve_squat_to_stand(20));
    for s in [&coarse, &fine] {
        assert_eq!(s["status"], "solved", "{}", s["message"]);
    }
    let (jc, jf) = (
        coarse["objective"].as_f64().unwrap(),
        fine["objective"].as_f64().unwrap(),
    );
    assert!(jf > 0.05 && jf < 1.0, "objective {jf}");
    assert!(
        ((jc - jf) / jf).abs() < 5e-3,
        "objective {jc} on 10 intervals, {jf} on 20"
    );
}

/// The squat-to-stand model as Moco's `ModelProcessor` makes it
/// (docs/peers/moco_squat_to_stand.md), its paths wrapped as `wrapping` says.
fn moco_model(wrapping: Wrapping) -> Model {
    use ocp::biomech::osim::load_osim;
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let o = load_osim(&root.join("models/osim/squatToStand_3dof9musc.osim")).unwrap();
    let settings = ocp::biomech::ModelSettings {
        max_isometric_force_scale: Some(2.0),
        passive_muscle_forces: Some(false),
        active_force_width_scale: Some(1.5),
        wrapping: Some(wrapping),
        ..Default::default()
    };
    o.to_model(&settings)
}

#[test]
fn opensim_wrapping_gives_opensims_muscles_and_accelerations_at_mocos_optimum() {
    // OpenSim 4.6's own numbers at the 51 points of Moco's optimal squat-to-stand
    // (tests/osim_reference/moco_squat_to_stand_states.json, scripts/osim_at_moco_solution.py):
    // with `wrapping: opensim` our lengths, OpenSim's moment arms (the generalised forces of
    // its point forces) and its forward dynamics at Moco's excitations; with the exact wraps,
    // the moment arms are the slopes of the length, which OpenSim's are not
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text =
        std::fs::read_to_string(root.join("tests/osim_reference/moco_squat_to_stand_states.json"))
            .unwrap();
    let doc: Value = serde_json::from_str(&text).unwrap();
    let points = doc["points"].as_array().unwrap();
    assert_eq!(points.len(), 51);
    let (m, exact) = (moco_model(Wrapping::Opensim), moco_model(Wrapping::Exact));
    let names: Vec<&str> = m.coordinates.iter().map(|c| c.name.as_str()).collect();
    let get = |v: &Value, n: &str| v[n].as_f64().unwrap_or_else(|| panic!("{n}"));
    let (mut length, mut arm, mut speed, mut force) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let (mut stale_speed, mut stale_arm) = (0.0f64, 0.0f64);
    let (mut slope, mut opensim_off_slope) = (0.0f64, 0.0f64);
    let mut accel = vec![(0.0f64, 0.0f64); names.len()];
    for p in points {
        let q: Vec<f64> = names.iter().map(|n| get(&p["q"], n)).collect();
        let u: Vec<f64> = names.iter().map(|n| get(&p["u"], n)).collect();
        let e: Vec<f64> = m
            .muscles
            .iter()
            .map(|mu| get(&p["muscles"][&mu.name], "excitation"))
            .collect();
        let paths = m.muscle_paths(&q, &u);
        let exact_paths = exact.muscle_paths(&q, &u);
        let mut gf = vec![0.0; q.len()];
        let states = m.muscle_forces(&q, &u, &e, &mut gf);
        for (i, mu) in m.muscles.iter().enumerate() {
            let r = &p["muscles"][&mu.name];
            length = length.max((paths[i].length - get(r, "length")).abs());
            let dv = (paths[i].velocity - get(r, "speed")).abs();
            let df = (states[i].force - get(r, "force")).abs() / mu.params.max_isometric_force;
            if mu.wraps.len() > 1 {
                // over two wrap objects OpenSim's lengthening speed is not Σ r_j u_j with its
                // own moment arms (its stale tangent points; the README)
                stale_speed = stale_speed.max(dv);
            } else {
                speed = speed.max(dv);
                force = force.max(df);
            }
            for (j, n) in names.iter().enumerate() {
                // ours are ∂l/∂q, OpenSim's −∂l/∂q
                let da = (paths[i].moment_arms[j] + get(&r["moment_arm"], n)).abs();
                if mu.wraps.len() > 1 {
                    stale_arm = stale_arm.max(da);
                } else {
                    arm = arm.max(da);
                }
                let s = get(&r["length_slope"], n);
                if mu.wraps.len() < 2 {
                    slope = slope.max((exact_paths[i].moment_arms[j] + s).abs());
                }
                if mu.name == "glut_max2_r" && *n == "hip_flexion_r" {
                    let off = (get(&r["moment_arm"], n) - s).abs() / s.abs();
                    opensim_off_slope = opensim_off_slope.max(off);
                }
            }
        }
        let mut udot = vec![0.0; q.len()];
        m.forward_dynamics(&q, &u, &gf, &mut udot);
        for (j, n) in names.iter().enumerate() {
            let o = get(&p["udot"], n);
            accel[j].0 = accel[j].0.max((udot[j] - o).abs());
            accel[j].1 = accel[j].1.max(o.abs());
        }
    }
    println!(
        "lengths {length:e} m, arms {arm:e} m ({stale_arm:e} over two wraps), speeds \
         {speed:e} m/s ({stale_speed:e} over two wraps), forces {force:e} F0; exact arms against OpenSim's slopes {slope:e} m; \
         OpenSim's gluteus arm off its slope by {opensim_off_slope:.4}; u̇ {accel:?}"
    );
    assert!(length < 1e-9, "lengths off by {length:e} m");
    assert!(arm < 1e-7, "moment arms off by {arm:e} m");
    assert!(speed < 1e-9, "speeds off by {speed:e} m/s");
    assert!(force < 1e-9, "forces off by {force:e} F0");
    assert!(
        stale_arm < 2e-5,
        "moment arms over two wraps off by {stale_arm:e} m"
    );
    assert!(
        stale_speed < 5e-3,
        "speeds over two wraps off by {stale_speed:e} m/s"
    );
    for (j, (err, max)) in accel.iter().enumerate() {
        assert!(*err < 1e-3 * max, "u̇ of {} off by {err} of {max}", names[j]);
    }
    // the artefact `wrapping: opensim` reproduces, and the exact wraps do not
    assert!(
        opensim_off_slope > 0.01,
        "OpenSim's glut_max2 moment arm is its length's slope to {opensim_off_slope}"
    );
    assert!(
        slope < 2e-4,
        "exact moment arms off OpenSim's slopes by {slope:e} m"
    );
}

#[test]
fn mocos_optimal_squat_to_stand_satisfies_ocps_dynamics() {
    // Moco 4.6's solution of its squat-to-stand (docs/peers/moco_squat_to_stand.sto, made by
    // scripts/moco_squat_to_stand.py), put into ocp's model of the same problem: at Moco's
    // knots (mesh points and midpoints), M u̇ + h − Σ Q_i(e) with u̇ by central differences
    // of Moco's speeds. A 7 % change of the force-length width alone gives 4-5 %.
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let m = moco_model(Wrapping::Exact);
    let text = std::fs::read_to_string(root.join("docs/peers/moco_squat_to_stand.sto")).unwrap();
    let mut lines = text.lines().skip_while(|l| *l != "endheader").skip(1);
    let cols: Vec<&str> = lines.next().unwrap().split('\t').collect();
    let rows: Vec<Vec<f64>> = lines
        .filter(|l| !l.trim().is_empty())
        .map(|l| l.split('\t').map(|x| x.parse().unwrap()).collect())
        .collect();
    let col = |name: String| cols.iter().position(|c| c.ends_with(&name)).unwrap();
    let qi: Vec<usize> = m
        .coordinates
        .iter()
        .map(|c| col(format!("/{}/value", c.name)))
        .collect();
    let ui: Vec<usize> = m
        .coordinates
        .iter()
        .map(|c| col(format!("/{}/speed", c.name)))
        .collect();
    let ei: Vec<usize> = m
        .muscles
        .iter()
        .map(|mu| col(format!("/forceset/{}", mu.name)))
        .collect();
    assert!(rows.len() > 40);
    let (mut residual, mut moment) = (0.0, 0.0);
    for k in 1..rows.len() - 1 {
        let r = &rows[k];
        let dt = rows[k + 1][0] - rows[k - 1][0];
        let pick = |ix: &[usize]| -> Vec<f64> { ix.iter().map(|&c| r[c]).collect() };
        let (q, u, e) = (pick(&qi), pick(&ui), pick(&ei));
        let udot: Vec<f64> = ui
            .iter()
            .map(|&c| (rows[k + 1][c] - rows[k - 1][c]) / dt)
            .collect();
        let mut tau = vec![0.0; q.len()];
        m.inverse_dynamics(&q, &u, &udot, &mut tau);
        let mut gf = vec![0.0; q.len()];
        m.muscle_forces(&q, &u, &e, &mut gf);
        for j in 0..q.len() {
            residual += (tau[j] - gf[j]).powi(2);
            moment += tau[j].powi(2);
        }
    }
    let rel = (residual / moment).sqrt();
    assert!(rel < 0.02, "RMS residual / RMS moment = {rel}");
}
