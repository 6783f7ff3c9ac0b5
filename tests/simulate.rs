//! Forward simulation: orders of convergence, stiffness, energy conservation, re-simulation
//! of the optimal squat and IFDOC.

use num_dual::DualNum;
use ocp::simulate::model::{self as sm, ModelSystem};
use ocp::simulate::{integrate, Method, Options, SimError, System};
use std::path::Path;
use std::process::Command;

/// x'' = −x: x = cos t, v = −sin t.
struct Oscillator;
impl System for Oscillator {
    fn dim(&self) -> usize {
        2
    }
    fn rhs<D: DualNum<Primitive = f64> + Copy>(&self, _t: f64, x: &[D], out: &mut [D]) {
        out[0] = x[1];
        out[1] = -x[0];
    }
    fn pattern(&self) -> Vec<(usize, usize)> {
        vec![(0, 1), (1, 0)]
    }
}

fn fixed(method: Method, step: f64) -> Options {
    Options {
        method,
        step,
        adaptive: false,
        ..Options::default()
    }
}

fn oscillator_error(method: Method, step: f64) -> f64 {
    let t = 2.0;
    let tr = integrate(&Oscillator, 0.0, &[1.0, 0.0], &[t], &fixed(method, step)).unwrap();
    let x = &tr.states[0];
    (x[0] - t.cos()).hypot(x[1] + t.sin())
}

/// Halving the step divides the error by 2^p for each method's order p.
#[test]
fn every_integrator_shows_its_order_on_the_harmonic_oscillator() {
    for (m, h) in [
        (Method::Euler, 0.01),
        (Method::Rk4, 0.1),
        (Method::Rk45, 0.2),
        (Method::Radau, 0.2),
    ] {
        let (e1, e2, e3) = (
            oscillator_error(m, h),
            oscillator_error(m, h / 2.0),
            oscillator_error(m, h / 4.0),
        );
        let p1 = (e1 / e2).log2();
        let p2 = (e2 / e3).log2();
        println!("{m:?}: errors {e1:.3e} {e2:.3e} {e3:.3e}, observed orders {p1:.3} {p2:.3}");
        let p = m.order() as f64;
        assert!(
            (p2 - p).abs() < 0.15,
            "{m:?}: observed order {p2}, expected {p}"
        );
        assert!(
            (p1 - p).abs() < 0.3,
            "{m:?}: observed order {p1}, expected {p}"
        );
    }
}

/// x' = A x with eigenvalues −1 and −10⁶ (x₂ relaxes in a microsecond onto x₁): the shoulder's
/// time constants. Radau IIA with a step of 0.05 s (50 000 times the fast time constant) stays
/// accurate; RK4 with the same step blows up; adaptive Radau needs far fewer steps than RK45.
struct Stiff;
const LAMBDA: f64 = -1.0e6;
impl System for Stiff {
    fn dim(&self) -> usize {
        2
    }
    fn rhs<D: DualNum<Primitive = f64> + Copy>(&self, _t: f64, x: &[D], out: &mut [D]) {
        // x1' = −x1, x2' = λ (x2 − x1) − x1
        out[0] = -x[0];
        out[1] = (x[1] - x[0]) * LAMBDA - x[0];
    }
    fn pattern(&self) -> Vec<(usize, usize)> {
        vec![(0, 0), (1, 0), (1, 1)]
    }
}

fn stiff_exact(t: f64) -> [f64; 2] {
    // x1 = e^{−t}; x2 = x1 + c e^{λt} with x2(0) = 2 → c = 1 − 1/(λ+1)·... solve exactly:
    // x2' = λ x2 − (λ + 1) x1, x2 = A e^{−t} + B e^{λt}: −A = λA − (λ+1) → A = 1, B = 2 − 1 = 1.
    [(-t).exp(), (-t).exp() + (LAMBDA * t).exp()]
}

#[test]
fn radau_handles_a_stiff_system_where_explicit_methods_cannot() {
    let t = 1.0;
    let mut last = f64::INFINITY;
    for h in [0.1, 0.05, 0.025] {
        let tr = integrate(&Stiff, 0.0, &[1.0, 2.0], &[t], &fixed(Method::Radau, h)).unwrap();
        let ex = stiff_exact(t);
        let e = (tr.states[0][0] - ex[0])
            .abs()
            .max((tr.states[0][1] - ex[1]).abs());
        println!("radau h = {h}: error {e:.3e}, {:?}", tr.stats);
        assert!(e < 1e-6, "h = {h}: error {e}");
        // the fast mode is resolved away, the smooth one converges at order 5
        if last.is_finite() {
            let p = (last / e).log2();
            assert!(p > 4.5, "observed order {p}");
        }
        last = e;
    }
    let blown = integrate(&Stiff, 0.0, &[1.0, 2.0], &[t], &fixed(Method::Rk4, 0.05));
    assert!(
        matches!(blown, Err(SimError::NotFinite { .. })),
        "{blown:?}"
    );
    let adaptive = |m| Options {
        method: m,
        rtol: 1e-8,
        atol: 1e-10,
        step: 1e-3,
        ..Options::default()
    };
    let rad = integrate(&Stiff, 0.0, &[1.0, 2.0], &[t], &adaptive(Method::Radau)).unwrap();
    let dp = integrate(&Stiff, 0.0, &[1.0, 2.0], &[t], &adaptive(Method::Rk45)).unwrap();
    let ex = stiff_exact(t);
    for tr in [&rad, &dp] {
        assert!((tr.states[0][0] - ex[0]).abs() < 1e-6);
        assert!((tr.states[0][1] - ex[1]).abs() < 1e-6);
    }
    println!("adaptive: radau {:?}; rk45 {:?}", rad.stats, dp.stats);
    assert!(
        rad.stats.steps * 100 < dp.stats.steps,
        "radau {} steps, rk45 {}",
        rad.stats.steps,
        dp.stats.steps
    );
}

/// The Jacobian from dual numbers equals central differences, entry by entry, on the squat.
#[test]
fn exact_jacobian_of_the_squat_matches_finite_differences() {
    let m = squat_model();
    let e = [0.3, 0.1, 0.5, 0.9, 0.2];
    let sys = ModelSystem { model: &m, e: &e };
    let n = sys.dim();
    let x = [0.4, 0.8, 1.0, -2.0, 0.2, 0.05, 0.1, 0.6, 0.3];
    let mut jac = vec![0.0; n * n];
    ocp::simulate::jacobian(&sys, 0.0, &x, &vec![true; n], &mut jac);
    let mut pattern = vec![false; n * n];
    for (r, c) in sys.pattern() {
        pattern[r * n + c] = true;
    }
    let diff = central_differences(&sys, 0.0, &x);
    for j in 0..n {
        for i in 0..n {
            let fd = diff[i * n + j];
            let ad = jac[i * n + j];
            assert!(
                (fd - ad).abs() <= 1e-5 * (1.0 + ad.abs()),
                "∂f{i}/∂x{j}: {ad} vs {fd}"
            );
            // the structural pattern covers every nonzero
            if ad != 0.0 {
                assert!(pattern[i * n + j], "({i}, {j}) missing from the pattern");
            }
        }
    }
}

/// ∂f/∂x of `sys` at (t, x) by central differences (row-major), steps 1e-6 · max(|x_j|, 1).
fn central_differences<S: System>(sys: &S, t: f64, x: &[f64]) -> Vec<f64> {
    let n = sys.dim();
    let mut d = vec![0.0; n * n];
    for j in 0..n {
        let h = 1e-6 * x[j].abs().max(1.0);
        let (mut xp, mut xm) = (x.to_vec(), x.to_vec());
        xp[j] += h;
        xm[j] -= h;
        let (mut fp, mut fm) = (vec![0.0; n], vec![0.0; n]);
        sys.rhs(t, &xp, &mut fp);
        sys.rhs(t, &xm, &mut fm);
        for i in 0..n {
            d[i * n + j] = (fp[i] - fm[i]) / (2.0 * h);
        }
    }
    d
}

fn squat_model() -> ocp::biomech::Model {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/squat2d.yaml");
    ocp::biomech::load_model(&path, &Default::default()).unwrap()
}

/// The squat's skeleton without muscles and without damping is conservative: total energy
/// stays constant over 10 s of chaotic double-pendulum motion.
#[test]
fn passive_squat_skeleton_conserves_energy() {
    let mut m = squat_model();
    m.muscles.clear();
    let sys = ModelSystem { model: &m, e: &[] };
    let x0 = [0.3, 0.6, 0.0, 0.0];
    let energy = |x: &[f64]| m.energy(&x[..2], &x[2..4]);
    let e0 = energy(&x0);
    let times: Vec<f64> = (1..=100).map(|k| 0.1 * k as f64).collect();
    // the scale of the energy exchanged: the largest kinetic energy on the way
    for (m_, o, tol) in [
        (
            Method::Rk45,
            Options {
                method: Method::Rk45,
                rtol: 1e-11,
                atol: 1e-12,
                ..Options::default()
            },
            1e-7,
        ),
        (
            Method::Radau,
            Options {
                method: Method::Radau,
                rtol: 1e-10,
                atol: 1e-12,
                ..Options::default()
            },
            1e-6,
        ),
        (Method::Rk4, fixed(Method::Rk4, 1e-4), 1e-6),
    ] {
        let tr = integrate(&sys, 0.0, &x0, &times, &o).unwrap();
        let ke_max = tr
            .states
            .iter()
            .map(|x| (energy(x) - m.energy(&x[..2], &[0.0, 0.0])).abs())
            .fold(0.0, f64::max);
        let drift = tr
            .states
            .iter()
            .map(|x| (energy(x) - e0).abs())
            .fold(0.0, f64::max)
            / ke_max;
        println!(
            "{m_:?}: energy drift {drift:.3e} of the peak kinetic energy {ke_max:.1} J, {:?}",
            tr.stats
        );
        assert!(
            ke_max > 100.0,
            "the skeleton should fall and swing: {ke_max}"
        );
        assert!(drift < tol, "{m_:?}: drift {drift}");
    }
}

fn solve_squat(intervals: usize) -> (ocp::problem::Problem, ocp::solution::Solution) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("problems/squat.yaml");
    let o = ocp::driver::Overrides {
        intervals: Some(intervals),
        ..Default::default()
    };
    let (_, problem) = ocp::driver::load(&path, &o).unwrap();
    let (_, sol) = ocp::driver::solve(&problem, None).unwrap();
    assert!(sol.status.is_success());
    (problem, sol)
}

/// The optimal squat driven by its own excitations: the forward model moves as the
/// collocation says, within 0.2° on the reference mesh (20 × 3), and the deviation shrinks
/// as the mesh is refined.
#[test]
fn resimulated_optimal_squat_stays_on_the_collocation_states() {
    let mut worst = Vec::new();
    for intervals in [20, 40] {
        let (problem, sol) = solve_squat(intervals);
        for method in [Method::Rk45, Method::Radau] {
            let o = Options {
                method,
                ..sm::verify_options()
            };
            let v = sm::verify(&problem, &sol, &o).unwrap();
            let q = v
                .phases
                .iter()
                .flat_map(|p| p.states.iter().filter(|s| s.state.starts_with('q')))
                .map(|s| s.max_abs)
                .fold(0.0, f64::max);
            println!(
                "{intervals} intervals, {method:?}: max |Δq| = {:.4}°, worst state {:?}, {:?}",
                q.to_degrees(),
                v.phases.iter().map(|p| &p.worst).collect::<Vec<_>>(),
                v.stats
            );
            worst.push(q);
        }
    }
    // both integrators agree (the deviation is the collocation's, not the integrator's)
    assert!((worst[0] - worst[1]).abs() < 1e-3 * worst[0].max(1e-9) + 1e-7);
    assert!(worst[0].to_degrees() < 0.2, "{}", worst[0].to_degrees());
    // measured: 0.142° on 20 intervals, 0.068° on 40 (the optimal excitations have kinks
    // where they leave their bounds, so the collocation error falls about linearly)
    assert!(worst[2] < 0.7 * worst[0], "{worst:?}");
}

/// IFDOC follows the predictive squat from its own start with the default gains.
#[test]
fn ifdoc_follows_the_predictive_squat() {
    let (problem, sol) = solve_squat(20);
    let model = problem.phases[0].model.as_ref().unwrap();
    let nd = model.ndof();
    let motion = sm::SolutionMotion {
        phases: &sol.phases,
        ndof: nd,
    };
    let x0: Vec<f64> = sol.phases[0].states.iter().map(|v| v[0]).collect();
    let s = sm::IfdocSettings::default();
    let r = sm::ifdoc(model, &motion, 0.0, 1.0, &x0, &s, &Options::default()).unwrap();
    println!(
        "IFDOC: rms {:?} deg, max {:.3} deg, residual {:.3e} N m, {:?}",
        r.rms_deg, r.max_deg, r.max_residual, r.stats
    );
    // 2.5 ms control steps; measured: rms 0.17° (q1) and 0.35° (q2), max 0.56°
    assert_eq!(r.time.len(), 401);
    assert!(r.rms_deg.iter().all(|e| *e < 0.5), "{:?}", r.rms_deg);
    assert!(r.max_deg < 0.8, "{}", r.max_deg);
    assert_eq!(
        r.saturated_from, None,
        "the optimum is within the muscles' reach"
    );
    // started 3° off the motion, the feedback pulls the model back onto it (time constant
    // about 1/ω = 50 ms); without feedback (ω → 0) the error stays
    let mut off = x0.clone();
    off[0] += 3f64.to_radians();
    let last_err = |r: &sm::Ifdoc| {
        (0..nd)
            .map(|j| {
                (r.q[j].last().unwrap() - r.q_ref[j].last().unwrap())
                    .abs()
                    .to_degrees()
            })
            .fold(0.0, f64::max)
    };
    let fb = sm::ifdoc(model, &motion, 0.0, 1.0, &off, &s, &Options::default()).unwrap();
    let open = sm::IfdocSettings { omega: 1e-3, ..s };
    let r0 = sm::ifdoc(model, &motion, 0.0, 1.0, &off, &open, &Options::default()).unwrap();
    println!(
        "from 3° off: final error {:.3}° with feedback, {:.3}° without",
        last_err(&fb),
        last_err(&r0)
    );
    assert!(last_err(&fb) < 0.8, "{}", last_err(&fb));
    assert!(last_err(&r0) > 2.0, "{}", last_err(&r0));
}

fn ocp(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_ocp"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn simulate_and_verify_from_the_command_line() {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join("simulate-cli");
    let _ = std::fs::remove_dir_all(&d);
    let sol = d.join("sol");
    let o = ocp(&[
        "solve",
        "problems/squat.yaml",
        "--verify",
        "-q",
        "-o",
        sol.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(sol.join("summary.json")).unwrap()).unwrap();
    let v = &summary["verification"]["phases"];
    assert_eq!(v.as_array().unwrap().len(), 2);
    for p in v.as_array().unwrap() {
        let d = p["worst"]["max_abs"].as_f64().unwrap();
        assert!(d > 0.0 && d < 0.05, "{d}");
    }
    let html = std::fs::read_to_string(sol.join("report.html")).unwrap();
    assert!(html.contains("<table id=\"verification-table\">"));
    // ocp simulate with the solution's controls, then IFDOC following it
    let out = d.join("sim");
    let o = ocp(&[
        "simulate",
        "problems/squat.yaml",
        "--controls",
        sol.to_str().unwrap(),
        "--method",
        "radau",
        "-q",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(out.join("simulation.csv")).unwrap();
    assert!(csv.starts_with("time,q1,q2,u1,u2,a_SOL"));
    assert!(csv.contains("q1_collocation"));
    assert!(out.join("sim_q1.svg").exists() && out.join("simulation.sto").exists());
    let ifd = d.join("ifdoc");
    let o = ocp(&[
        "simulate",
        "problems/squat.yaml",
        "--follow",
        sol.to_str().unwrap(),
        "-q",
        "-o",
        ifd.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(ifd.join("summary.json")).unwrap()).unwrap();
    assert!(s["max_deg"].as_f64().unwrap() < 0.8);
    assert!(ifd.join("ifdoc_angles.svg").exists());
    // a table without the controls is an input error naming the column
    let bad = d.join("bad.csv");
    std::fs::write(&bad, "time,e_SOL\n0,0.1\n1,0.1\n").unwrap();
    let o = ocp(&[
        "simulate",
        "problems/squat.yaml",
        "--controls",
        bad.to_str().unwrap(),
        "-q",
        "-o",
        d.join("x").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("no column 'e_TA'"), "{err}");
    // neither --controls nor --follow
    let o = ocp(&["simulate", "problems/squat.yaml"]);
    assert_eq!(o.status.code(), Some(2));
}

/// Controls from a table on a problem with a closed-form answer: Bryson–Denham's double
/// integrator (x' = v, v' = u, x(0) = 0, v(0) = 1) with u = 1 − 2t tabulated (linear, so the
/// interpolation is exact): v = 1 + t − t², x = t + t²/2 − t³/3.
#[test]
fn table_controls_drive_the_double_integrator_exactly() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("problems/benchmarks/bryson_denham.yaml");
    let (_, problem) = ocp::driver::load(&path, &Default::default()).unwrap();
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("table-controls");
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("u.csv");
    std::fs::write(&f, "time,u\n0,1\n0.25,0.5\n1,-1\n").unwrap();
    let rec = ocp::motion::read(&f, None).unwrap();
    for m in [Method::Rk45, Method::Radau, Method::Rk4] {
        let o = Options {
            method: m,
            step: 1e-2,
            ..Options::default()
        };
        let sim = sm::simulate_recorded(&problem, &rec, &o, 10).unwrap();
        let p = &sim.phases[0];
        assert_eq!(p.time.len(), 11);
        for (k, t) in p.time.iter().enumerate() {
            let (x, v) = (t + t * t / 2.0 - t * t * t / 3.0, 1.0 + t - t * t);
            assert!((p.states[0][k] - x).abs() < 1e-9, "{m:?} x({t})");
            assert!((p.states[1][k] - v).abs() < 1e-9, "{m:?} v({t})");
        }
    }
    // a table that lacks the control is refused
    std::fs::write(&f, "time,w\n0,1\n1,1\n").unwrap();
    let rec = ocp::motion::read(&f, None).unwrap();
    let e = sm::simulate_recorded(&problem, &rec, &Options::default(), 10).unwrap_err();
    assert!(e.to_string().contains("no column 'u'"), "{e}");
}

/// A model phase's own Jacobian (`PhaseSystem::jacobian`: dual passes for q and u, the
/// model's closed form ∂u̇/∂a and one-direction duals of the activation dynamics for the
/// activations) equals dual passes through the whole right-hand side, and central
/// differences, on the squat problem's first phase.
#[test]
fn a_model_phase_jacobian_equals_dual_passes_and_differences() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("problems/squat.yaml");
    let (_, problem) = ocp::driver::load(&path, &Default::default()).unwrap();
    let ph = &problem.phases[0];
    let controls = |_t: f64, out: &mut [f64]| {
        for (k, o) in out.iter_mut().enumerate() {
            *o = 0.2 + 0.1 * k as f64;
        }
    };
    let params = vec![0.0; problem.parameters.len()];
    let sys = sm::PhaseSystem::new(ph, &params, &controls);
    let n = sys.dim();
    assert!(n > 4, "{n} states");
    let x: Vec<f64> = (0..n)
        .map(|i| 0.3 + 0.4 * ((i as f64) * 1.3).sin())
        .collect();
    let cols = vec![true; n];
    let (mut own, mut dual) = (vec![0.0; n * n], vec![0.0; n * n]);
    let evals = sys.jacobian(0.1, &x, &cols, &mut own);
    ocp::simulate::jacobian(&sys, 0.1, &x, &cols, &mut dual);
    let nd = ph.model.as_ref().expect("a model phase").ndof();
    let qu: Vec<bool> = (0..n).map(|j| j < 2 * nd).collect();
    assert_eq!(
        evals,
        ocp::simulate::jacobian_passes(&qu) + 1,
        "the activations' columns from the closed form"
    );
    for i in 0..n {
        for j in 0..n {
            let (a, b) = (own[i * n + j], dual[i * n + j]);
            assert!(
                (a - b).abs() <= 1e-12 * (1.0 + b.abs()),
                "∂f{i}/∂x{j}: {a} against dual passes {b}"
            );
        }
    }
    let diff = central_differences(&sys, 0.1, &x);
    for j in 0..n {
        for i in 0..n {
            let fd = diff[i * n + j];
            let ad = own[i * n + j];
            assert!(
                (fd - ad).abs() <= 1e-5 * (1.0 + ad.abs()),
                "∂f{i}/∂x{j}: {ad} against differences {fd}"
            );
        }
    }
    // the activation columns are there: muscles move the squat
    let act = (2 * nd..n).map(|j| (0..nd).map(|r| own[(nd + r) * n + j].abs()).sum::<f64>());
    assert!(act.fold(0.0, f64::max) > 1e-3, "∂u̇/∂a is zero");
}
