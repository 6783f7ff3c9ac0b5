//! Model outputs in constraints and costs: a bound on the vasti's force holds at every
//! collocation point and is active where the free squat exceeds it, the fibre-length limits
//! hold, and the min-max criterion gives the analytic load sharing of two muscles that differ
//! only in strength (equal activations, against activations ∝ F0 for Σa²). Derivatives of
//! every output and output cost are checked against finite differences in
//! tests/derivatives.rs.

use ocp::driver;
use ocp::nlp::Status;
use ocp::solution::{PhaseSolution, Solution};
use ocp::spec;
use std::path::{Path, PathBuf};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// problems/squat.yaml with `edit` applied to its text, parsed as if it were in problems/.
fn squat_with(edit: impl Fn(String) -> String) -> spec::SpecFile {
    let path = root().join("problems/squat.yaml");
    let src = edit(std::fs::read_to_string(&path).unwrap());
    spec::parse_str(&src, &root().join("problems/squat_edited.yaml")).unwrap()
}

fn solve(f: &spec::SpecFile) -> Solution {
    let problem = ocp::problem::resolve(f).unwrap_or_else(|e| panic!("{e}"));
    let (_, sol) = driver::solve(&problem, None).unwrap();
    assert_eq!(sol.status, Status::Solved, "{}", sol.message);
    sol
}

fn output<'p>(p: &'p PhaseSolution, name: &str) -> &'p [f64] {
    &p.outputs
        .iter()
        .find(|(n, _)| n == name)
        .unwrap_or_else(|| panic!("no output {name}"))
        .1
}

fn path<'p>(p: &'p PhaseSolution, name: &str) -> &'p [f64] {
    &p.path.iter().find(|(n, _)| n == name).expect(name).1
}

/// Adds `block` (YAML lines at phase-key indentation) after the `u2` state of both phases.
fn in_both_phases(src: String, block: &str) -> String {
    let mut out = String::new();
    for line in src.lines() {
        out.push_str(line);
        out.push('\n');
        if line.trim_start().starts_with("- {name: u2,") {
            out.push_str(block);
        }
    }
    out
}

#[test]
fn a_bound_on_the_vasti_force_holds_everywhere_and_is_active_at_the_bottom() {
    let free = solve(&squat_with(|s| s));
    let peak = |sol: &Solution| {
        sol.phases
            .iter()
            .flat_map(|p| output(p, "F_VAS").iter().copied())
            .filter(|v| v.is_finite())
            .fold(f64::MIN, f64::max)
    };
    let free_peak = peak(&free);
    assert!(
        free_peak > 7000.0,
        "the free squat's vasti peak at {free_peak} N"
    );
    let bounded = solve(&squat_with(|s| {
        in_both_phases(
            s,
            "    path:\n      - {name: vas_force, expr: \"F_VAS\", upper: 5000}\n",
        )
    }));
    for p in &bounded.phases {
        let g = path(p, "vas_force");
        let f = output(p, "F_VAS");
        let mut checked = 0;
        for (k, v) in g.iter().enumerate() {
            if v.is_finite() {
                // the constraint row is the model's own force at the point
                assert!(
                    (v - f[k]).abs() < 1e-6 * f[k].abs().max(1.0),
                    "{v} vs {}",
                    f[k]
                );
                assert!(
                    *v <= 5000.0 * (1.0 + 1e-6),
                    "{}: F_VAS = {v} > 5000",
                    p.name
                );
                checked += 1;
            }
        }
        assert!(checked >= 60, "{} collocation points checked", checked);
    }
    let bounded_peak = peak(&bounded);
    assert!(
        (bounded_peak - 5000.0).abs() < 1.0,
        "active at the bottom: peak {bounded_peak}"
    );
    assert!(
        bounded.objective > free.objective * 1.05,
        "J rises: {} against {}",
        bounded.objective,
        free.objective
    );
}

/// The range of the outputs starting with `prefix` over the points where they are finite.
fn range(sol: &Solution, prefix: &str) -> (f64, f64) {
    let mut lo = f64::MAX;
    let mut hi = f64::MIN;
    for p in &sol.phases {
        for (n, v) in &p.outputs {
            if n.starts_with(prefix) {
                for x in v.iter().filter(|x| x.is_finite()) {
                    lo = lo.min(*x);
                    hi = hi.max(*x);
                }
            }
        }
    }
    (lo, hi)
}

#[test]
fn fibre_limits_hold_at_every_collocation_point() {
    let free = solve(&squat_with(|s| s));
    // the fibre lengths' extremes are at the prescribed postures (upright, the via point), so
    // limits just outside them hold without changing the optimum ...
    let (lo, hi) = range(&free, "lM_");
    let (a, b) = (lo - 0.01, hi + 0.01);
    let limited = solve(&squat_with(|s| {
        s.replace(
            "  mass_scale: 1.0\n",
            &format!("  mass_scale: 1.0\n  fiber_length_limits: [{a}, {b}]\n"),
        )
    }));
    let (lo2, hi2) = range(&limited, "lM_");
    assert!(
        lo2 >= a - 1e-9 && hi2 <= b + 1e-9,
        "[{lo2}, {hi2}] not in [{a}, {b}]"
    );
    assert!((limited.objective - free.objective).abs() < 1e-6 * free.objective);
    // ... while the fibre velocities are free: a limit at 80 % of the free peak is active
    let (vlo, vhi) = range(&free, "vM_");
    let peak = vlo.abs().max(vhi.abs());
    let v = 0.8 * peak;
    let slow = solve(&squat_with(|s| {
        s.replace(
            "  mass_scale: 1.0\n",
            &format!("  mass_scale: 1.0\n  fiber_velocity_limit: {v}\n"),
        )
    }));
    let (slo, shi) = range(&slow, "vM_");
    let speak = slo.abs().max(shi.abs());
    assert!(speak <= v * (1.0 + 1e-6), "|vM| {speak} > {v}");
    assert!(
        speak >= v * (1.0 - 1e-4),
        "the limit is active: {speak} < {v}"
    );
    assert!(
        slow.objective > free.objective,
        "{} vs {}",
        slow.objective,
        free.objective
    );
}

/// A one-joint arm held horizontal by two muscles on the same path, one twice as strong, no
/// passive fibre force: moment balance Σ F0_i a_i c = M with the same c for both.
const ARM: &str = r#"
name: arm2
gravity: [0.0, -9.81]
coordinates:
  - {name: q, speed: u, lower: -1.0, upper: 1.0}
bodies:
  - name: arm
    parent: ground
    joint: {coordinate: q, axis: 1}
    joint_name: shoulder
    location: [0.0, 0.0]
    mass: 2.0
    com: [0.3, 0.0]
    inertia: 0.05
activation: {tau_a: 0.015, tau_d: 0.060, b: 0.1}
muscles:
  - name: weak
    max_isometric_force: 1000
    optimal_fiber_length: 0.08
    tendon_slack_length: 0.03
    pennation_angle: 0.0
    max_contraction_velocity: 0.8
    passive_fiber_force: false
    path:
      - {body: ground, point: [0.0, 0.1]}
      - {body: arm, point: [0.05, 0.0]}
  - name: strong
    max_isometric_force: 2000
    optimal_fiber_length: 0.08
    tendon_slack_length: 0.03
    pennation_angle: 0.0
    max_contraction_velocity: 0.8
    passive_fiber_force: false
    path:
      - {body: ground, point: [0.0, 0.1]}
      - {body: arm, point: [0.05, 0.0]}
"#;

/// Holding the arm still for 0.2 s under cost `cost` (a YAML flow mapping).
fn hold(cost: &str) -> (spec::SpecFile, PathBuf) {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("minmax");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("arm2.yaml"), ARM).unwrap();
    let src = format!(
        r#"
name: hold
model: {{file: arm2.yaml, activation_dynamics: false}}
phases:
  - name: hold
    t0: 0.0
    tf: 0.2
    states:
      - {{name: q, lower: 0.0, upper: 0.0}}
      - {{name: u, lower: 0.0, upper: 0.0}}
objective:
  costs:
    - {cost}
mesh: {{intervals: 4, points: 3, refine: false}}
# the objective is about 1e-3: a tight tolerance for the shares' ratios
solver: {{tolerance: 1.0e-10}}
"#
    );
    let path = dir.join("hold.yaml");
    (spec::parse_str(&src, &path).unwrap(), path)
}

/// (weak, strong) excitations at the collocation points.
fn shares(sol: &Solution) -> Vec<(f64, f64)> {
    let p = &sol.phases[0];
    let col = |n: &str| {
        let i = p.control_names.iter().position(|c| c == n).unwrap();
        &p.controls[i]
    };
    col("e_weak")
        .iter()
        .zip(col("e_strong"))
        .filter(|(a, b)| a.is_finite() && b.is_finite())
        .map(|(a, b)| (*a, *b))
        .collect()
}

#[test]
fn minmax_shares_a_moment_equally_where_squared_activations_share_it_by_strength() {
    let (f, _) = hold("{name: peak, type: minmax}");
    let minmax = solve(&f);
    let (f, _) = hold("{name: fatigue, type: activation}");
    let squared = solve(&f);
    let mm = shares(&minmax);
    let sq = shares(&squared);
    assert!(mm.len() >= 12 && sq.len() == mm.len());
    // the bound: the objective, equal to both activations
    let s = minmax.objective;
    for &(w, st) in &mm {
        assert!(
            (w - s).abs() < 1e-5 && (st - s).abs() < 1e-5,
            "minmax: {w}, {st}, s = {s}"
        );
    }
    // Σa²: a_i = K F0_i / Σ F0² (K = M/c); min-max: a = K / Σ F0; so a_weak = 3/5 s
    for &(w, st) in &sq {
        assert!((st / w - 2.0).abs() < 1e-5, "Σa²: strong/weak = {}", st / w);
        assert!(
            (w - 0.6 * s).abs() < 1e-5 * s.max(1e-3),
            "Σa²: weak {w}, 3/5 s = {}",
            0.6 * s
        );
    }
    // and the moment needs a real effort (m g x_com = 5.9 N·m on a 4.5 cm moment arm)
    assert!(s > 0.01 && s < 0.2, "s = {s}");
}

#[test]
fn output_costs_refuse_unknown_names_at_their_field() {
    let cases = [
        (
            "{name: s, type: stress, muscles: [VASS]}",
            "objective.costs[0].muscles[0]",
            "did you mean `VAS`",
        ),
        (
            "{name: j, type: joint_reaction, joints: [elbow]}",
            "objective.costs[0].joints[0]",
            "no joint 'elbow'",
        ),
        (
            "{name: t, type: torque, coordinates: [q3]}",
            "objective.costs[0].coordinates[0]",
            "no coordinate 'q3'",
        ),
        (
            "{name: a, type: activation, exponent: -1}",
            "objective.costs[0].exponent",
            "positive",
        ),
        (
            "{name: m, type: minmax, muscles: [XYZ]}",
            "objective.costs[0].muscles[0]",
            "no muscle 'XYZ'",
        ),
    ];
    for (cost, field, msg) in cases {
        let f = squat_with(|s| {
            s.replace(
                "    - {name: effort, type: effort}",
                &format!("    - {cost}"),
            )
        });
        let e = ocp::problem::resolve(&f).expect_err(cost);
        let text = e.to_string();
        assert!(text.contains(field) && text.contains(msg), "{cost}: {text}");
        assert!(e.line > 0, "{cost}: located: {text}");
    }
    let f = squat_with(|s| {
        s.replace(
            "  mass_scale: 1.0\n",
            "  mass_scale: 1.0\n  fiber_length_limits: [1.2, 0.8]\n",
        )
    });
    let text = ocp::problem::resolve(&f).unwrap_err().to_string();
    assert!(text.contains("model.fiber_length_limits"), "{text}");
    let f = squat_with(|s| {
        in_both_phases(
            s,
            "    path:\n      - {name: x, expr: \"F_VASS\", upper: 1}\n",
        )
    });
    let text = ocp::problem::resolve(&f).unwrap_err().to_string();
    assert!(
        text.contains("phases[0].path[0].expr") && text.contains("F_VASS"),
        "{text}"
    );
}
