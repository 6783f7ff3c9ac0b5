//! The inverse path: inverse dynamics, load sharing with clarabel, IFDO and the IFDO guess.

use ocp::biomech::{load_model, Model, ModelSettings};
use ocp::inverse::{
    activation_step, ifdo, invert_activation, load_sharing, Criterion, IfdoSettings, MinimumJerk,
};
use std::path::Path;

fn squat_model() -> Model {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/squat2d.yaml");
    load_model(&p, &ModelSettings::default()).unwrap()
}

#[test]
fn inverse_dynamics_recovers_the_moments_of_a_forward_simulation() {
    // drive the skeleton with known generalised forces, integrate with RK4, and recover them
    let m = squat_model();
    let mb = &m;
    let tau = |t: f64| {
        [
            300.0 * (3.0 * t).sin() + 250.0,
            120.0 * (2.0 * t).cos() - 200.0,
        ]
    };
    let f = |t: f64, x: &[f64; 4]| -> [f64; 4] {
        let mut ud = [0.0; 2];
        mb.forward_dynamics(&x[..2], &x[2..], &tau(t), &mut ud);
        [x[2], x[3], ud[0], ud[1]]
    };
    let (mut x, dt) = ([0.2, 0.4, 0.0, 0.0], 1e-3);
    for k in 0..300 {
        let t = k as f64 * dt;
        let k1 = f(t, &x);
        let add = |a: &[f64; 4], b: &[f64; 4], s: f64| {
            [
                a[0] + s * b[0],
                a[1] + s * b[1],
                a[2] + s * b[2],
                a[3] + s * b[3],
            ]
        };
        let k2 = f(t + dt / 2.0, &add(&x, &k1, dt / 2.0));
        let k3 = f(t + dt / 2.0, &add(&x, &k2, dt / 2.0));
        let k4 = f(t + dt, &add(&x, &k3, dt));
        for i in 0..4 {
            x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        // at the new state, the accelerations of the forward model give back the moments
        let tn = t + dt;
        let d = f(tn, &x);
        let mut m_id = [0.0; 2];
        mb.inverse_dynamics(&x[..2], &x[2..], &d[2..], &mut m_id);
        let want = tau(tn);
        for j in 0..2 {
            assert!(
                (m_id[j] - want[j]).abs() < 1e-6 * want[j].abs().max(1.0),
                "{m_id:?} vs {want:?}"
            );
        }
    }
}

/// A 1-DOF, 2-muscle model for hand-checkable load sharing.
fn two_muscle_model() -> Model {
    let dir = std::env::temp_dir().join(format!("ocp-inv-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("two.yaml");
    std::fs::write(
        &f,
        "name: two\ngravity: [0, -9.81]\ncoordinates: [{name: q, speed: u}]\nbodies:\n  - {name: arm, parent: ground, joint: {coordinate: q}, location: [0, 0], mass: 2, com: [0.2, 0], inertia: 0.02}\nactivation: {tau_a: 0.015, tau_d: 0.06}\nmuscles:\n  - {name: m1, max_isometric_force: 1000, optimal_fiber_length: 0.1, tendon_slack_length: 0.2, pennation_angle: 0, max_contraction_velocity: 1, path: [{body: ground, point: [0, 0.3]}, {body: arm, point: [0.1, 0]}]}\n  - {name: m2, max_isometric_force: 400, optimal_fiber_length: 0.1, tendon_slack_length: 0.2, pennation_angle: 0, max_contraction_velocity: 1, path: [{body: ground, point: [0, 0.3]}, {body: arm, point: [0.3, 0]}]}\n",
    )
    .unwrap();
    load_model(&f, &ModelSettings::default()).unwrap()
}

#[test]
fn load_sharing_matches_brute_force_on_two_muscles() {
    let m = two_muscle_model();
    // B F = M with B = [b1, b2] (N m per N), F = A a + P
    let b = [0.08, 0.15];
    let (a_coef, p_coef) = ([900.0, 380.0], [20.0, 5.0]);
    let moment = 40.0;
    let (lo, hi) = ([0.0, 0.0], [1.0, 1.0]);
    let f0 = [1000.0, 400.0];
    for crit in [
        Criterion::SquaredActivation,
        Criterion::SquaredStress,
        Criterion::SumStress,
        Criterion::MinMaxStress,
        Criterion::CubedStress,
    ] {
        let (a, r) =
            load_sharing(&m, &b, &a_coef, &p_coef, &[moment], &lo, &hi, crit, 1e4).unwrap();
        let f: Vec<f64> = (0..2).map(|i| a_coef[i] * a[i] + p_coef[i]).collect();
        let achieved = b[0] * f[0] + b[1] * f[1];
        assert!(
            (achieved - moment).abs() < 1e-8 * moment,
            "{crit:?}: {achieved}"
        );
        assert!(r[0].abs() < 1e-8, "{crit:?}: residual {}", r[0]);
        // brute force over the feasible line a2(a1)
        let cost = |a1: f64, a2: f64| {
            let (g1, g2) = (
                (a_coef[0] * a1 + p_coef[0]) / f0[0],
                (a_coef[1] * a2 + p_coef[1]) / f0[1],
            );
            match crit {
                Criterion::SquaredActivation => a1 * a1 + a2 * a2,
                Criterion::SquaredStress => g1 * g1 + g2 * g2,
                Criterion::SumStress => g1 + g2,
                Criterion::MinMaxStress => g1.max(g2),
                Criterion::CubedStress => g1.powi(3) + g2.powi(3),
            }
        };
        let rest = moment - b[0] * p_coef[0] - b[1] * p_coef[1];
        let (mut best, mut best_a1) = (f64::INFINITY, 0.0);
        let n = 200_000;
        for k in 0..=n {
            let a1 = k as f64 / n as f64;
            let a2 = (rest - b[0] * a_coef[0] * a1) / (b[1] * a_coef[1]);
            if (0.0..=1.0).contains(&a2) && cost(a1, a2) < best {
                best = cost(a1, a2);
                best_a1 = a1;
            }
        }
        // the grid (step 5e-6) resolves smooth minima to 1e-6; the kink of min-max less well
        let tol = if crit == Criterion::MinMaxStress {
            1e-4
        } else {
            1e-6
        };
        let c = cost(a[0], a[1]);
        assert!(
            c <= best * (1.0 + 1e-9) + 1e-12,
            "{crit:?}: {c} above the brute-force {best}"
        );
        assert!(
            (c - best).abs() < tol * best.max(1e-3),
            "{crit:?}: {c} vs {best}"
        );
        assert!(
            (a[0] - best_a1).abs() < 1e-3,
            "{crit:?}: a1 {} vs {best_a1}",
            a[0]
        );
    }
    // too large a moment: the residual takes the rest, and says how much
    let (_, r) = load_sharing(
        &m,
        &b,
        &a_coef,
        &p_coef,
        &[1000.0],
        &lo,
        &hi,
        Criterion::SquaredActivation,
        1e4,
    )
    .unwrap();
    let max = b[0] * (a_coef[0] + p_coef[0]) + b[1] * (a_coef[1] + p_coef[1]);
    assert!((r[0] - (1000.0 - max)).abs() < 1e-6, "{}", r[0]);
}

#[test]
fn activation_map_inversion_is_exact() {
    let m = squat_model();
    for &(a, e) in &[(0.0, 0.3), (0.5, 0.1), (0.9, 1.0), (0.2, 0.2)] {
        let target = activation_step(&m, a, e, 0.01, 8);
        let e2 = invert_activation(&m, a, target, 0.01, 8);
        assert!((activation_step(&m, a, e2, 0.01, 8) - target).abs() < 1e-10);
    }
}

#[test]
fn ifdo_is_consistent_with_activation_dynamics_and_meets_the_moments() {
    let m = squat_model();
    let motion = MinimumJerk {
        t0: 0.0,
        tf: 0.5,
        q0: vec![0.0, 0.0],
        q1: vec![30f64.to_radians(), 60f64.to_radians()],
    };
    let s = IfdoSettings::default();
    let t = std::time::Instant::now();
    let frames = ifdo(&m, &motion, 0.0, 0.5, Some(&[0.0; 5]), &s).unwrap();
    let el = t.elapsed().as_secs_f64();
    eprintln!(
        "IFDO: {} frames in {:.3} s ({:.0} frames/s)",
        frames.len(),
        el,
        frames.len() as f64 / el
    );
    for w in frames.windows(2) {
        for i in 0..5 {
            let e = w[0].e[i];
            assert!((0.0..=1.0).contains(&e));
            // integrating activation dynamics forward from the excitations reproduces IFDO's a
            let a = activation_step(&m, w[0].a[i], e, w[1].t - w[0].t, s.substeps);
            assert!((a - w[1].a[i]).abs() < 1e-12);
        }
    }
    // the muscles can hold this squat: residuals vanish after the first frames (IFDO cannot
    // pre-activate from a(0) = 0, so the start may need a little help)
    let late = frames.iter().filter(|f| f.t > 0.1);
    for f in late {
        for (j, r) in f.residuals.iter().enumerate() {
            assert!(
                r.abs() < 1e-6 * f.moments[j].abs().max(1.0),
                "t = {}: residual {r}",
                f.t
            );
        }
    }
}

#[test]
fn the_squat_from_the_ifdo_guess_reaches_the_same_optimum() {
    use ocp::spec::{GuessFileSpec, GuessMethod};
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("problems/squat.yaml");
    let mut objectives = Vec::new();
    for method in [GuessMethod::Ifdo, GuessMethod::Linear] {
        let mut f = ocp::spec::load(&path).unwrap();
        f.spec.guess = Some(GuessFileSpec {
            file: None,
            method: Some(method),
        });
        let p = ocp::problem::resolve(&f).unwrap();
        assert_eq!(p.ifdo_guess, method == GuessMethod::Ifdo);
        let (_, sol) = ocp::driver::solve(&p, None).unwrap();
        assert!(sol.status.is_success());
        eprintln!(
            "{method:?}: {} iterations, J = {}",
            sol.iterations, sol.objective
        );
        objectives.push(sol.objective);
    }
    assert!((objectives[0] - objectives[1]).abs() < 1e-6 * objectives[1]);
}

#[test]
fn inverse_outputs_for_the_squat() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("problems/squat.yaml");
    let (_, p) = ocp::driver::load(&path, &Default::default()).unwrap();
    let dir = std::env::temp_dir().join(format!("ocp-inverse-out-{}", std::process::id()));
    let summary = ocp::driver::write_inverse(&p, &dir).unwrap();
    assert_eq!(summary["phases"].as_array().unwrap().len(), 2);
    let csv = std::fs::read_to_string(dir.join("inverse.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    for col in [
        "time",
        "q1",
        "M_q2",
        "a_VAS",
        "e_SOL",
        "F_TA",
        "residual_q1",
    ] {
        assert!(header.contains(&col), "{col} in {header:?}");
    }
    // times strictly increase across the two phases (the junction is not repeated)
    let times: Vec<f64> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    assert!(times.windows(2).all(|w| w[1] > w[0]));
    assert!((times[times.len() - 1] - 1.0).abs() < 1e-12);
    assert!(std::fs::read_to_string(dir.join("inverse.svg"))
        .unwrap()
        .contains("IFDO muscle forces"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn inverse_and_report_commands() {
    let exe = env!("CARGO_BIN_EXE_ocp");
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = std::env::temp_dir().join(format!("ocp-inverse-cli-{}", std::process::id()));
    let out = std::process::Command::new(exe)
        .args(["inverse", "-q", "-o"])
        .arg(&dir)
        .arg(root.join("problems/squat.yaml"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for f in ["inverse.csv", "inverse.sto", "inverse.svg", "summary.json"] {
        assert!(dir.join(f).exists(), "{f}");
    }
    // a recorded motion (columns q1, q2 in degrees) drives the same path
    let out = std::process::Command::new(exe)
        .args(["inverse", "-q", "--motion"])
        .arg(root.join("data/squat_recordings/labval_video_squat.mot"))
        .arg("-o")
        .arg(dir.join("recorded"))
        .arg(root.join("problems/squat_tracking.yaml"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("recorded/summary.json")).unwrap())
            .unwrap();
    assert!(s["phases"][0]["frames"].as_u64().unwrap() > 100);
    // a problem without a model is refused with exit code 2
    let out = std::process::Command::new(exe)
        .args(["inverse", "-q"])
        .arg(root.join("problems/benchmarks/lqr_integrator.yaml"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    // `ocp report` on a directory without a solution: exit 2 and a clear message
    let out = std::process::Command::new(exe)
        .args(["report"])
        .arg(&dir)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("holds no solution"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn min_max_stress_takes_the_least_activation_of_its_optima() {
    // Two coordinates. Muscle 2 is held at a ≥ 0.8 (an IFDO lower bound) and sets the maximum
    // stress 0.8 on its own; on coordinate 1, 2 a₀ − a₁ = 1 has min-max optima for every
    // a₀ ∈ [0.5, 0.8] (a₁ = 2 a₀ − 1: co-contraction up to a₁ = 0.6). The secondary step,
    // min a₀² + a₁² with the stresses ≤ 0.8, gives a₀ = 0.5, a₁ = 0 (the unconstrained
    // minimum a₁ = −0.2 is cut at the bound).
    let b = [2.0, -1.0, 0.0, 0.0, 0.0, 1.0];
    let ones = [1.0; 3];
    let s = ocp::inverse::Sharing {
        b: &b,
        a_coef: &ones,
        p_coef: &[0.0; 3],
        f0: &ones,
        moments: &[1.0, 0.8],
        lo: &[0.0, 0.0, 0.8],
        hi: &ones,
        criterion: Criterion::MinMaxStress,
        residual_weight: 1e3,
        extra: &[],
        cones: &[],
    }
    .solve()
    .unwrap();
    assert!(s.unconverged.is_none());
    let want = [0.5, 0.0, 0.8];
    for i in 0..3 {
        assert!(
            (s.activations[i] - want[i]).abs() < 1e-5,
            "{:?} vs {want:?}",
            s.activations
        );
    }
    assert!(
        s.residuals.iter().all(|r| r.abs() < 1e-6),
        "{:?}",
        s.residuals
    );
    // the maximum is still the min-max optimum: an answer over 0.8 fails
    let max = s.activations.iter().fold(0.0f64, |m, &a| m.max(a));
    assert!((max - 0.8).abs() < 1e-5, "{max}");
}
