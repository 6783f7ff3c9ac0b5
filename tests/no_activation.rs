//! Model phases without activation dynamics (`model: {activation_dynamics: false}`, OpenSim
//! Moco's `ModOpIgnoreActivationDynamics`): the excitations are the activations. The squat
//! solves without `a_` states; its muscle forces are the De Groote forces at the solution's
//! excitations and kinematics, its acceleration controls the forward dynamics under them, its
//! optimum the limit of the squat with ever faster activation dynamics, and its re-simulation
//! follows the collocation; the setting is refused (located) where it has no meaning.

#![allow(clippy::needless_range_loop)]

use ocp::driver;
use ocp::nlp::Status;
use ocp::problem::{ActivationVar, Dyn};
use ocp::solution::{PhaseSolution, Solution};
use ocp::spec::{self, ActivationSpec};
use std::path::Path;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// problems/squat.yaml on `intervals` × 3 points per phase.
fn squat(intervals: usize) -> spec::SpecFile {
    let mut f = spec::load(&root().join("problems/squat.yaml")).unwrap();
    f.spec.mesh.intervals = intervals;
    f
}

fn no_activation(mut f: spec::SpecFile) -> spec::SpecFile {
    f.spec.model.as_mut().unwrap().activation_dynamics = Some(false);
    f
}

fn solve(f: &spec::SpecFile) -> (ocp::problem::Problem, Solution) {
    let problem = ocp::problem::resolve(f).unwrap();
    let (_, sol) = driver::solve(&problem, None).unwrap();
    assert_eq!(sol.status, Status::Solved, "{}", sol.message);
    (problem, sol)
}

fn column<'p>(names: &[String], values: &'p [Vec<f64>], name: &str) -> &'p [f64] {
    let i = names.iter().position(|n| n == name).unwrap_or_else(|| {
        panic!("no column {name} in {names:?}");
    });
    &values[i]
}

fn output<'p>(p: &'p PhaseSolution, name: &str) -> &'p [f64] {
    &p.outputs.iter().find(|(n, _)| n == name).expect(name).1
}

#[test]
fn squat_without_activation_dynamics_drives_the_muscles_by_the_excitations() {
    let f = no_activation(squat(10));
    let (problem, sol) = solve(&f);
    let m = problem.phases[0].musculoskeletal().unwrap().clone();
    let (nd, nm) = (m.ndof(), m.muscles.len());
    for ph in &problem.phases {
        // q and u only; no activation defects
        assert_eq!(ph.states.len(), 2 * nd);
        assert!(ph.states.iter().all(|s| !s.name.starts_with("a_")));
        assert!(!ph
            .dynamics
            .iter()
            .any(|d| matches!(d, Dyn::ModelActivation(_))));
        let pm = ph.model.as_ref().unwrap();
        assert!(!pm.has_activation_dynamics());
        for i in 0..nm {
            assert_eq!(pm.activation(i), ActivationVar::Control(i));
            assert_eq!(ph.controls[i].name, format!("e_{}", m.muscles[i].name));
        }
    }
    let mut worst_force: f64 = 0.0;
    let mut worst_udot: f64 = 0.0;
    let mut largest_force: f64 = 0.0;
    for p in &sol.phases {
        assert!(p.state_names.iter().all(|n| !n.starts_with("a_")));
        for k in 0..p.time.len() {
            let q: Vec<f64> = (0..nd).map(|j| p.states[j][k]).collect();
            let u: Vec<f64> = (0..nd).map(|j| p.states[nd + j][k]).collect();
            let mut gf = vec![0.0; nd];
            for (i, mu) in m.muscles.iter().enumerate() {
                let e = column(&p.control_names, &p.controls, &format!("e_{}", mu.name))[k];
                let path = m.muscle_path(&q, &u, i);
                let f = mu.params.state(e, path.length, path.velocity).force;
                let f_out = output(p, &format!("F_{}", mu.name))[k];
                worst_force = worst_force.max((f - f_out).abs());
                largest_force = largest_force.max(f.abs());
                for j in 0..nd {
                    gf[j] -= f * path.moment_arms[j];
                }
            }
            // the phase's first point has no controls (Radau IIA): its controls are
            // extrapolated and its dynamics not imposed
            if k == 0 {
                continue;
            }
            let mut udot = vec![0.0; nd];
            m.forward_dynamics(&q, &u, &gf, &mut udot);
            for (j, c) in m.coordinates.iter().enumerate() {
                let want = column(&p.control_names, &p.controls, &format!("udot_{}", c.name))[k];
                worst_udot = worst_udot.max((udot[j] - want).abs() / (1.0 + want.abs()));
            }
        }
    }
    assert!(largest_force > 100.0, "the muscles work: {largest_force} N");
    assert!(
        worst_force <= 1e-9 * largest_force,
        "forces off by {worst_force} N"
    );
    assert!(worst_udot < 1e-6, "u̇ off by {worst_udot} (relative)");
}

#[test]
fn faster_activation_dynamics_approach_the_squat_without_them() {
    // on one mesh, ȧ = f(e, a) with τ → 0 forces a = e at the collocation points: the optimum
    // tends to the one without activation dynamics (the free a(0) matters less and less)
    let j_none = solve(&no_activation(squat(10))).1.objective;
    let with = |tau_a: f64| {
        let mut f = squat(10);
        // τ down to 0.5 ms on 50 ms intervals: stiff between the points by design, which the
        // accuracy check (issue 21) rightly calls inaccurate; the objectives are compared here
        f.spec.mesh.accuracy = f64::INFINITY;
        f.spec.model.as_mut().unwrap().activation = Some(ActivationSpec {
            tau_a,
            tau_d: 4.0 * tau_a,
            b: 0.1,
        });
        solve(&f).1.objective
    };
    let gaps: Vec<f64> = [0.01, 0.002, 0.0005]
        .iter()
        .map(|&t| (with(t) - j_none).abs() / j_none)
        .collect();
    assert!(
        gaps.windows(2).all(|w| w[1] < w[0]),
        "the gaps shrink as τ falls: {gaps:?}"
    );
    assert!(gaps[2] < 1e-2, "τ_a = 0.5 ms: {gaps:?}");
}

/// The largest deviation of a re-simulation from the collocation, relative to the largest
/// value of that state.
fn resimulation_error(intervals: usize) -> f64 {
    let (problem, sol) = solve(&no_activation(squat(intervals)));
    let o = ocp::simulate::model::verify_options();
    let v = ocp::simulate::model::verify(&problem, &sol, &o).unwrap();
    let mut worst: f64 = 0.0;
    for (p, ps) in v.phases.iter().zip(&sol.phases) {
        assert_eq!(p.states.len(), 4, "q and u: {:?}", p.states);
        for d in &p.states {
            let x = column(&ps.state_names, &ps.states, &d.state);
            let size = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            worst = worst.max(d.max_abs / size);
        }
    }
    worst
}

#[test]
fn the_squat_without_activation_dynamics_resimulates() {
    // driven by the collocation's excitation polynomials, the forward simulation of q and u
    // follows the collocation, the closer the finer the mesh (the standing-up is open-loop
    // unstable: the errors grow towards each phase's end, to 18 % of u2's range on 10
    // intervals, 1 % on 20; the squat with activation dynamics does alike)
    let (coarse, fine) = (resimulation_error(10), resimulation_error(20));
    assert!(fine < 2e-2, "20 intervals: {fine}");
    assert!(fine < 0.25 * coarse, "20 intervals: {fine}, 10: {coarse}");
}

#[test]
fn activation_dynamics_is_refused_for_the_shoulder_with_its_place() {
    // and the other settings of tree models the shoulder has no use for
    let path = root().join("tests/shoulder_ocp/problem.yaml");
    let src = std::fs::read_to_string(&path).unwrap();
    for (field, value) in [("activation_dynamics", "false"), ("wrapping", "opensim")] {
        let src = src.replacen(
            "  reserve: 10\n",
            &format!("  reserve: 10\n  {field}: {value}\n"),
            1,
        );
        let line = src
            .lines()
            .position(|l| l.starts_with(&format!("  {field}:")))
            .unwrap()
            + 1;
        let f = spec::parse_str(&src, &path).unwrap();
        let e = ocp::problem::resolve(&f).unwrap_err();
        assert_eq!(e.path, format!("model.{field}"), "{e:?}");
        assert_eq!((e.line, e.column), (line, 3), "{e:?}");
        assert!(
            e.message.contains(&format!("`{field}` is a setting of"))
                && e.message.contains("is the shoulder"),
            "{}",
            e.message
        );
    }
}

#[test]
fn activation_time_constants_without_activation_dynamics_are_refused() {
    let path = root().join("problems/squat.yaml");
    let src = std::fs::read_to_string(&path).unwrap();
    let src = src.replacen(
        "  mass_scale: 1.0\n",
        "  mass_scale: 1.0\n  activation_dynamics: false\n  activation: {tau_a: 0.01, tau_d: 0.04}\n",
        1,
    );
    let f = spec::parse_str(&src, &path).unwrap();
    let e = ocp::problem::resolve(&f).unwrap_err();
    assert_eq!(e.path, "model.activation", "{e:?}");
    assert!(e.message.contains("there are none"), "{}", e.message);
    // and a typo is an unknown field, with the right suggestion
    let src = std::fs::read_to_string(&path).unwrap().replacen(
        "  mass_scale: 1.0\n",
        "  mass_scale: 1.0\n  activation_dynamic: false\n",
        1,
    );
    let e = spec::parse_str(&src, &path).unwrap_err();
    assert!(
        e.message.contains("did you mean `activation_dynamics`?"),
        "{}",
        e.message
    );
}
