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
