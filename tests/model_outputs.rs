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
use ocp::spec::costs::TermMuscle;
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
        (
            "{name: e, type: metabolic, slow_twitch_ratio: 1.5}",
            "objective.costs[0].slow_twitch_ratio",
            "within [0, 1]",
        ),
        (
            "{name: e, type: metabolic, smoothing: 0}",
            "objective.costs[0].smoothing",
            "positive",
        ),
    ];
    // an unknown energy model is a parse error, located at its line
    let src = std::fs::read_to_string(root().join("problems/squat.yaml"))
        .unwrap()
        .replace(
            "    - {name: effort, type: effort}",
            "    - {name: e, type: metabolic, model: margaria}",
        );
    let e = spec::parse_str(&src, &root().join("problems/squat_edited.yaml")).unwrap_err();
    let text = e.to_string();
    assert!(
        text.contains("expected `umberger2010` or `bhargava2004`") && e.line > 0,
        "{text}"
    );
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

/// Umberger (2010) for one muscle, as OpenSim's `Umberger2010MuscleMetabolicsProbe` writes it
/// (its defaults: aerobic factor 1.5, negative work included, heat ≥ 1 W/kg; a constant
/// slow-twitch ratio; total power ≥ 0 when `forbid`), branch by branch: W.
fn umberger_by_hand(s: &MuscleAt, m: &TermMuscle, r: f64, forbid: bool) -> f64 {
    let mass = 1059.7 * m.max_isometric_force / 0.25e6 * m.optimal_fiber_length;
    let vmax_l0 = m.max_contraction_velocity / m.optimal_fiber_length;
    let v = s.v * m.max_contraction_velocity; // m/s
    let vn = v / m.optimal_fiber_length; // l0/s
    let big_a = if s.e > s.a { s.e } else { (s.e + s.a) / 2.0 };
    let unscaled_am = 128.0 * (1.0 - r) + 25.0;
    let am = if s.l <= 1.0 {
        1.5 * big_a.powf(0.6) * unscaled_am
    } else {
        1.5 * big_a.powf(0.6) * (0.4 * unscaled_am + 0.6 * unscaled_am * s.fl)
    };
    let (alpha_f, alpha_s) = (153.0 / vmax_l0, 100.0 / (vmax_l0 / 2.5));
    let mut sdot = if vn <= 0.0 {
        let slow = (-alpha_s * vn).min(100.0);
        let fast = alpha_f * vn * (1.0 - r);
        1.5 * big_a.powi(2) * (slow * r - fast)
    } else {
        1.5 * big_a * 4.0 * alpha_s * vn
    };
    if s.l > 1.0 {
        sdot *= s.fl;
    }
    let w = -s.fact * v / mass;
    if forbid && am + sdot + w < 0.0 {
        sdot -= am + sdot + w;
    }
    let heat = (am + sdot).max(1.0);
    mass * (heat + w)
}

/// Bhargava (2004) for one muscle, as OpenSim's `Bhargava2004SmoothedMuscleMetabolics` writes
/// it without smoothing (its defaults: negative work included, heat ≥ 1 W/kg of muscle;
/// total power ≥ 0 when `forbid`), branch by branch: W.
fn bhargava_by_hand(s: &MuscleAt, m: &TermMuscle, r: f64, forbid: bool) -> f64 {
    let mass = 1059.7 * m.max_isometric_force / 0.25e6 * m.optimal_fiber_length;
    let v = s.v * m.max_contraction_velocity; // m/s
    let half_pi = std::f64::consts::FRAC_PI_2;
    let slow = r * (half_pi * s.e).sin();
    let fast = (1.0 - r) * (1.0 - (half_pi * s.e).cos());
    let activation = mass * (40.0 * slow + 133.0 * fast);
    // OpenSim's PiecewiseLinearFunction through (0, 0.5) (0.5, 0.5) (1, 1) (1.5, 0) (10, 0)
    let g = match s.l {
        l if l <= 0.5 => 0.5,
        l if l <= 1.0 => 0.5 + (l - 0.5),
        l if l <= 1.5 => 1.0 - 2.0 * (l - 1.0),
        _ => 0.0,
    };
    let maintenance = mass * g * (74.0 * slow + 111.0 * fast);
    let alpha = if v <= 0.0 {
        0.25 * (s.fact + s.fpas)
    } else {
        0.0
    };
    let mut shortening = -alpha * v;
    let w = -s.fact * v;
    let total = activation + maintenance + shortening + w;
    if forbid && total < 0.0 {
        shortening -= total;
    }
    let heat = (activation + maintenance + shortening).max(mass);
    heat + w
}

/// A muscle's excitation, activation and outputs at one instant.
#[derive(Debug, Clone, Copy)]
struct MuscleAt {
    e: f64,
    a: f64,
    /// l̃_M
    l: f64,
    /// ṽ_M (of v_max, lengthening +)
    v: f64,
    fl: f64,
    fact: f64,
    fpas: f64,
}

fn muscle_at(e: f64, a: f64, l: f64, v: f64, fl: f64, fact: f64, fpas: f64) -> MuscleAt {
    MuscleAt {
        e,
        a,
        l,
        v,
        fl,
        fact,
        fpas,
    }
}

/// A metabolic model's rate expression for one muscle, compiled over its inputs.
fn rate_tape(src: &str) -> ocp::expr::Tape {
    use ocp::expr::{self, Resolved, Resolver};
    struct R;
    impl Resolver for R {
        fn ident(&self, name: &str) -> Option<Resolved<'_>> {
            let k = [
                "e_VAS", "a_VAS", "lM_VAS", "vM_VAS", "fl_VAS", "Fact_VAS", "Fpas_VAS",
            ]
            .iter()
            .position(|n| *n == name)?;
            Some(Resolved::Input(k))
        }
    }
    expr::compile(&expr::parse(src).unwrap(), &R).unwrap()
}

/// The squat's vasti.
fn vasti() -> TermMuscle {
    TermMuscle {
        name: "VAS".into(),
        activation: "a_VAS".into(),
        max_isometric_force: 18900.0,
        optimal_fiber_length: 0.189,
        max_contraction_velocity: 1.8899,
    }
}

/// States that reach the models' branches, each a few smoothing widths from every switch:
/// shortening short fibres with e > a; lengthening long fibres with e < a; shortening fast
/// (Umberger's slow-twitch rate at its 100 W/kg cap); idle (the heat at its 1 W/kg floor);
/// lengthening under a large active force (the negative work exceeds the heat: the total is
/// held at 0); moderately active at l̃ below 0.5 (Bhargava's flat g).
fn metabolic_states() -> Vec<MuscleAt> {
    vec![
        muscle_at(0.6, 0.4, 0.8, -0.2, 0.93, 9000.0, 0.0),
        muscle_at(0.3, 0.5, 1.25, 0.3, 0.91, 7000.0, 800.0),
        muscle_at(0.8, 0.8, 0.8, -0.6, 0.98, 4000.0, 0.0),
        muscle_at(0.0, 0.0, 0.8, -0.3, 0.98, 0.0, 0.0),
        muscle_at(0.2, 0.2, 1.25, 0.3, 0.97, 15000.0, 900.0),
        muscle_at(0.5, 0.35, 0.45, -0.3, 0.3, 1500.0, 0.0),
    ]
}

/// Slow-twitch ratio `r`, OpenSim's clamp of the total rate when `forbid`.
fn options(r: f64, forbid: bool) -> ocp::spec::costs::metabolic::Options {
    ocp::spec::costs::metabolic::Options {
        slow_twitch_ratio: r,
        forbid_negative_total_power: forbid,
        ..Default::default()
    }
}

#[test]
fn metabolic_rates_of_one_muscle_match_umberger_2010_and_bhargava_2004_by_hand() {
    use ocp::spec::costs::metabolic::{bhargava, umberger};
    type ByHand = fn(&MuscleAt, &TermMuscle, f64, bool) -> f64;
    let m = vasti();
    let mass = 1059.7 * 18900.0 / 0.25e6 * 0.189;
    for (r, forbid) in [(0.5, true), (0.8, true), (0.5, false)] {
        let o = options(r, forbid);
        let models: [(&str, String, ByHand); 2] = [
            ("Umberger 2010", umberger::rate(&m, &o), umberger_by_hand),
            ("Bhargava 2004", bhargava::rate(&m, &o), bhargava_by_hand),
        ];
        for (name, src, by_hand) in models {
            let tape = rate_tape(&src);
            let mut seen = Vec::new();
            for (k, s) in metabolic_states().into_iter().enumerate() {
                let want = by_hand(&s, &m, r, forbid);
                let got = tape.eval_f64(&[s.e, s.a, s.l, s.v, s.fl, s.fact, s.fpas]);
                // a few smoothing widths from every switch the smoothing costs 1e-4 (the
                // A^0.6 approximation of Umberger's most); the idle heat is 1.8 % below the
                // floor (clamps smoothed over 0.5 W/kg)
                let tol = if k == 3 {
                    0.02 * mass
                } else {
                    2e-4 * want.abs().max(mass)
                };
                assert!(
                    (got - want).abs() <= tol,
                    "{name}, r = {r}, forbid {forbid}, {s:?}: expression {got} W, by hand {want} W"
                );
                seen.push(want);
            }
            // the states reach the clamps: the idle heat at 1 W/kg × 15.1 kg (no work), and
            // a total held at 0 (negative without the clamp)
            assert!(
                (seen[3] - mass).abs() < 1e-9 * mass,
                "{name}: idle {} W",
                seen[3]
            );
            if forbid {
                assert!(
                    seen[4].abs() < 1e-9 * mass,
                    "{name}: total held at 0, {} W",
                    seen[4]
                );
            } else {
                assert!(
                    seen[4] < -mass,
                    "{name}: negative work exceeds the heat, {} W",
                    seen[4]
                );
            }
        }
    }
}

/// `jerk_<q>` is d(u̇)/dt along the motion: central differences of the forward dynamics' u̇
/// stepped along (q̇, u̇, ȧ) = (u, u̇, f(e, a)), excitations held.
#[test]
fn jerk_outputs_are_the_rate_of_change_of_the_forward_dynamics_acceleration() {
    let f = squat_with(|s| s);
    let problem = ocp::problem::resolve(&f).unwrap();
    let ph = &problem.phases[0];
    let pm = ph.model.as_ref().expect("a model phase");
    let nx = ph.states.len();
    let (nd, nm) = (2, 5);
    assert_eq!(nx, 2 * nd + nm, "activation dynamics");
    let catalogue = pm.outputs();
    let find = |name: &str| {
        catalogue
            .iter()
            .position(|o| o.name == name)
            .unwrap_or_else(|| panic!("no output {name}"))
    };
    let (udot, jerk) = (
        [find("udot_q1"), find("udot_q2")],
        [find("jerk_q1"), find("jerk_q2")],
    );
    let kinds: Vec<_> = catalogue.iter().map(|o| o.kind).collect();
    let eval = |slots: &[f64]| {
        let mut out = vec![0.0; kinds.len()];
        pm.eval_outputs(slots, nx, &kinds, &mut out);
        out
    };
    // a squatting posture at speed, muscles activating and deactivating
    let mut slots = vec![0.3, 0.7, 0.8, -1.2, 0.2, 0.05, 0.3, 0.6, 0.1];
    slots.extend([0.6, 0.0, 0.1, 0.9, 0.4]);
    slots.resize(ph.num_slots(problem.parameters.len()), 0.0);
    let out = eval(&slots);
    let mut dx = vec![0.0; nx];
    for k in 0..nd {
        dx[k] = slots[nd + k];
        dx[nd + k] = out[udot[k]];
    }
    for i in 0..nm {
        dx[2 * nd + i] = pm.activation_derivative(i, slots[nx + i], slots[2 * nd + i]);
    }
    let h = 1e-6;
    let step = |sign: f64| {
        let mut s = slots.clone();
        for k in 0..nx {
            s[k] += sign * h * dx[k];
        }
        eval(&s)
    };
    let (plus, minus) = (step(1.0), step(-1.0));
    for k in 0..nd {
        let fd = (plus[udot[k]] - minus[udot[k]]) / (2.0 * h);
        let got = out[jerk[k]];
        assert!(
            (got - fd).abs() <= 1e-5 * fd.abs().max(1.0),
            "jerk_q{}: {got} vs central differences {fd}",
            k + 1
        );
        assert!(
            fd.abs() > 1.0,
            "a moving, activating squat has a jerk: {fd}"
        );
    }
}
