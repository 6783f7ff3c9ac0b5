//! The squat (problems/squat.yaml) against the independent CasADi optima of
//! ../shared/models/squat.md §10 (20 × 3 Radau IIA intervals per phase).

use ocp::driver;
use ocp::nlp::Status;
use ocp::solution::Solution;
use ocp::spec::{self, Bounds};
use std::path::Path;

fn squat_file() -> spec::SpecFile {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("problems/squat.yaml");
    spec::load(&path).unwrap()
}

fn set_final(f: &mut spec::SpecFile, state: &str, v: f64) {
    let s = f.spec.phases[0]
        .states
        .iter_mut()
        .find(|s| s.name == state)
        .expect("state listed in squat.yaml");
    s.final_ = Bounds::fixed(v);
}

fn solve(f: &spec::SpecFile) -> Solution {
    let problem = ocp::problem::resolve(f).unwrap();
    let (_, sol) = driver::solve(&problem, None).unwrap();
    assert_eq!(sol.status, Status::Solved, "{}", sol.message);
    sol
}

fn via(q1_deg: f64, q2_deg: f64) -> Solution {
    let mut f = squat_file();
    set_final(&mut f, "q1", q1_deg.to_radians());
    set_final(&mut f, "q2", q2_deg.to_radians());
    solve(&f)
}

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * b.abs()
}

#[test]
fn squat_reaches_the_reference_optimum_through_the_cli_path() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("problems/squat.yaml");
    let (_, sol) = driver::solve_file(&path, &Default::default()).unwrap();
    assert_eq!(sol.status, Status::Solved);
    assert!(close(sol.objective, 0.10862, 1e-3), "{}", sol.objective);
    // squat.md §10.2: TA starts fully active, BFSH and VAS at about 0.26 (a(0) free)
    let p = &sol.phases[0];
    let a = |name: &str| {
        let i = p.state_names.iter().position(|n| n == name).unwrap();
        p.states[i][0]
    };
    assert!((a("a_TA") - 1.0).abs() < 0.01, "{}", a("a_TA"));
    assert!((a("a_BFSH") - 0.257).abs() < 0.01);
    assert!((a("a_VAS") - 0.264).abs() < 0.01);
    // the via posture is held at rest at t = 0.5 s
    let n = p.time.len();
    assert!((p.time[n - 1] - 0.5).abs() < 1e-12);
    assert!((p.states[0][n - 1] - 30f64.to_radians()).abs() < 1e-9);
    assert!(p.states[2][n - 1].abs() < 1e-9);
    // muscle outputs are there and physical
    let f_vas = &p.outputs.iter().find(|(n, _)| n == "F_VAS").unwrap().1;
    assert!(f_vas.iter().all(|f| f.is_finite() && *f >= 0.0));
    assert!(f_vas.iter().cloned().fold(0.0, f64::max) > 1000.0);
}

#[test]
fn via_grid_points_match_the_reference_table() {
    for (q1, q2, j) in [
        (30.0, 65.0, 0.1671),
        (35.0, 60.0, 0.2273),
        (40.0, 70.0, 0.3092),
    ] {
        let sol = via(q1, q2);
        assert!(
            close(sol.objective, j, 1e-3),
            "via ({q1}, {q2}): {} vs {j}",
            sol.objective
        );
    }
}

#[test]
fn zero_initial_activation_variant() {
    // squat.md §10.1 variant B: a(0) = 0 for every muscle gives 0.1275.
    let mut f = squat_file();
    for m in ["SOL", "TA", "BFSH", "VAS", "GAS"] {
        let text = format!("{{name: a_{m}, initial: 0.0}}");
        f.spec.phases[0]
            .states
            .push(serde_yaml::from_str(&text).unwrap());
    }
    let sol = solve(&f);
    assert!(close(sol.objective, 0.1275, 1e-3), "{}", sol.objective);
}

#[test]
fn positive_velocity_variant_is_inactive_at_the_optimum() {
    // squat.md §10.1: u ≥ 0 in phase 1 does not change the optimum (0.1086).
    let mut f = squat_file();
    for s in f.spec.phases[0].states.iter_mut() {
        if s.name == "u1" || s.name == "u2" {
            s.lower = Some(0.0);
        }
    }
    let sol = solve(&f);
    assert!(close(sol.objective, 0.10862, 1e-3), "{}", sol.objective);
}

#[test]
fn explicit_and_implicit_skeletal_dynamics_reach_the_same_optimum() {
    let implicit = solve(&squat_file());
    let mut f = squat_file();
    f.spec.model.as_mut().unwrap().dynamics = spec::ModelDynamicsSpec::Explicit;
    let explicit = solve(&f);
    assert!(
        close(explicit.objective, implicit.objective, 1e-6),
        "explicit {} vs implicit {}",
        explicit.objective,
        implicit.objective
    );
}

/// Exact Jacobian and Hessian of the squat NLP (both dynamics forms) against central
/// differences on a small mesh, at a perturbed guess.
#[test]
fn squat_nlp_derivatives_match_finite_differences() {
    use ocp::nlp::Nlp;
    for dynamics in [
        spec::ModelDynamicsSpec::Implicit,
        spec::ModelDynamicsSpec::Explicit,
    ] {
        let mut f = squat_file();
        f.spec.model.as_mut().unwrap().dynamics = dynamics;
        f.spec.mesh.intervals = 2;
        f.spec.mesh.points = 2;
        let problem = ocp::problem::resolve(&f).unwrap();
        let mut tr = ocp::transcription::Transcription::new(&problem).unwrap();
        let (n, m) = (tr.num_variables(), tr.num_constraints());
        let (lo, hi) = {
            let (l, h) = tr.variable_bounds_vec();
            (l.to_vec(), h.to_vec())
        };
        // a deterministic point inside the bounds, away from the guess
        let mut x = tr.x0.clone();
        for (i, v) in x.iter_mut().enumerate() {
            let w = ((i * 7919 % 97) as f64 / 97.0 - 0.5) * 0.2;
            *v += w;
            if lo[i] <= hi[i] {
                *v = v.clamp(
                    lo[i] + 1e-3 * (hi[i] - lo[i]).min(1.0),
                    hi[i] - 1e-3 * (hi[i] - lo[i]).min(1.0),
                );
            }
            if lo[i] == hi[i] {
                *v = lo[i];
            }
        }
        let nnz = tr.jacobian_nonzeros();
        let (mut jr, mut jc) = (vec![0; nnz], vec![0; nnz]);
        tr.jacobian_structure(&mut jr, &mut jc);
        let mut jv = vec![0.0; nnz];
        tr.jacobian_values(&x, true, &mut jv).unwrap();
        let mut dense = vec![0.0; m * n];
        for k in 0..nnz {
            dense[jr[k] * n + jc[k]] += jv[k];
        }
        let h = 1e-6;
        let (mut gp, mut gm) = (vec![0.0; m], vec![0.0; m]);
        for j in 0..n {
            let mut xp = x.clone();
            let mut xm = x.clone();
            xp[j] += h;
            xm[j] -= h;
            tr.constraints(&xp, true, &mut gp).unwrap();
            tr.constraints(&xm, true, &mut gm).unwrap();
            for i in 0..m {
                let fd = (gp[i] - gm[i]) / (2.0 * h);
                let ex = dense[i * n + j];
                assert!(
                    (fd - ex).abs() <= 1e-5 * fd.abs().max(ex.abs()).max(1.0),
                    "{dynamics:?}: J[{}][{j}] exact {ex} fd {fd}",
                    tr.row_names[i]
                );
            }
        }
        // Hessian of σ f + λᵀ g against differences of the exact gradient of the Lagrangian
        let lambda: Vec<f64> = (0..m).map(|i| 0.5 + (i % 5) as f64 * 0.25).collect();
        let sigma = 0.7;
        let grad_l = |tr: &mut ocp::transcription::Transcription, x: &[f64]| -> Vec<f64> {
            let mut g = vec![0.0; n];
            tr.gradient(x, true, &mut g).unwrap();
            let mut v = vec![0.0; nnz];
            tr.jacobian_values(x, true, &mut v).unwrap();
            for gi in g.iter_mut() {
                *gi *= sigma;
            }
            for k in 0..nnz {
                g[jc[k]] += lambda[jr[k]] * v[k];
            }
            g
        };
        let hn = tr.hessian_nonzeros();
        let (mut hr, mut hc) = (vec![0; hn], vec![0; hn]);
        tr.hessian_structure(&mut hr, &mut hc);
        let mut hv = vec![0.0; hn];
        tr.hessian_values(&x, true, sigma, &lambda, &mut hv)
            .unwrap();
        let mut hd = vec![0.0; n * n];
        for k in 0..hn {
            hd[hr[k] * n + hc[k]] += hv[k];
            if hr[k] != hc[k] {
                hd[hc[k] * n + hr[k]] += hv[k];
            }
        }
        for j in 0..n {
            let mut xp = x.clone();
            let mut xm = x.clone();
            xp[j] += h;
            xm[j] -= h;
            let (a, b) = (grad_l(&mut tr, &xp), grad_l(&mut tr, &xm));
            for i in 0..n {
                let fd = (a[i] - b[i]) / (2.0 * h);
                let ex = hd[i * n + j];
                assert!(
                    (fd - ex).abs() <= 1e-4 * fd.abs().max(ex.abs()).max(1.0),
                    "{dynamics:?}: H[{i}][{j}] exact {ex} fd {fd}"
                );
            }
        }
    }
}

#[test]
fn muscle_power_and_moment_arm_outputs_are_consistent() {
    // P = −F·v_MT with v_MT = Σ_j (∂l/∂q_j) u_j, and the SOL moment arm about the ankle is
    // dC r1 cos q1 / l1 (squat.md §5)
    let sol = solve(&squat_file());
    let p = &sol.phases[0];
    let out = |n: &str| {
        &p.outputs
            .iter()
            .find(|(m, _)| m == n)
            .unwrap_or_else(|| panic!("{n}"))
            .1
    };
    let u = |j: usize| &p.states[2 + j];
    for m in ["SOL", "TA", "BFSH", "VAS", "GAS"] {
        let (f, pw) = (out(&format!("F_{m}")), out(&format!("P_{m}")));
        let (r1, r2) = (out(&format!("r_{m}_q1")), out(&format!("r_{m}_q2")));
        for k in 0..p.time.len() {
            let v = r1[k] * u(0)[k] + r2[k] * u(1)[k];
            assert!(
                (pw[k] + f[k] * v).abs() <= 1e-9 * (1.0 + pw[k].abs()),
                "{m} at {k}"
            );
        }
    }
    let r = out("r_SOL_q1");
    let (dc, r1) = (0.2, 0.05);
    for (rk, &q1) in r.iter().zip(&p.states[0]) {
        let l1 = (dc * dc + r1 * r1 + 2.0 * dc * r1 * q1.sin()).sqrt();
        assert!((rk - dc * r1 * q1.cos() / l1).abs() < 1e-12);
    }
}

/// "No passive fibre force" as a problem setting: it reaches every muscle of the planar
/// model (it used to be refused as a shoulder-only setting) and changes the optimum, since
/// the fibres of the squat carry passive force wherever they are longer than 0.2 l0.
#[test]
fn squat_without_passive_fibre_forces_solves_to_another_optimum() {
    let mut f = squat_file();
    f.spec.model.as_mut().unwrap().passive_muscle_forces = Some(false);
    let problem = ocp::problem::resolve(&f).unwrap();
    let m = problem.phases[0].model.as_ref().unwrap();
    let tree = m.musculoskeletal().expect("the squat is a tree model");
    assert!(tree.muscles.iter().all(|mu| !mu.params.passive_fiber_force));
    let (_, off) = driver::solve(&problem, None).unwrap();
    assert_eq!(off.status, Status::Solved, "{}", off.message);
    let on = solve(&squat_file());
    let rel = (off.objective - on.objective).abs() / on.objective;
    assert!(
        rel > 1e-4,
        "J without passive forces {} vs with {}",
        off.objective,
        on.objective
    );
}
