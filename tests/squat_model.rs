//! The squat model `models/squat2d.yaml` against the closed forms of
//! `shared/models/squat.md` (the specification the model file was built from):
//!
//! 1. equations of motion (§3: Mhat, rhs) from the RNEA, at random states;
//! 2. static holding torques (§3 table);
//! 3. musculotendon lengths and moment arms (§5 closed forms and table);
//! 4. De Groote curves and the muscle force (§6);
//! 5. activation dynamics (§7);
//! 6. energy conservation of the passive skeleton (§3);
//! 7. exact derivatives of the model (dual numbers against finite differences) and the
//!    bias + per-muscle split of the accelerations;
//! 8. errors for malformed model files (`tests/models_malformed/`).
//!
//! Every expected value is computed here from the formulas of squat.md with the parameters of
//! its tables (typed in below, not read from the model file), or copied from its tables.

// Small fixed-size arrays indexed in lockstep, as in the library (src/lib.rs).
#![allow(clippy::needless_range_loop)]

use nalgebra::{Const, U1};
use num_dual::DualSVec64;
use ocp::biomech::multibody::Planar;
use ocp::biomech::muscle::{
    active_force_length, force_velocity, passive_force_length, MuscleParams,
};
use ocp::biomech::{load_model, Model, ModelSettings};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

// ---------------------------------------------------------------------------------------
// squat.md §2 (segments), §4 (muscles), §5 (geometry), §6 (curves), §7 (activation)
// ---------------------------------------------------------------------------------------

const G: f64 = 9.81;
const M_C: f64 = 7.5;
const D_C: f64 = 0.200;
const I_C: f64 = 0.065;
const L_C: f64 = 0.435;
const M_D: f64 = 15.15;
const D_D: f64 = 0.200;
const I_D: f64 = 0.126;
const L_D: f64 = 0.400;
const M_H: f64 = 51.22;
/// Ankle height above the floor (squat.md §1, default HB).
const H_B: f64 = 0.08;
/// Insertion offsets r1..r5 (§5 default geometry).
const R: [f64; 5] = [0.050, 0.040, 0.030, 0.050, 0.050];

/// §4: name, F0, l0, l_ts, α0, v_max.
const MUSCLES: [(&str, f64, f64, f64, f64, f64); 5] = [
    ("SOL", 18000.0, 0.1287, 0.1118, 0.4939, 1.2865),
    ("TA", 3000.0, 0.1400, 0.0866, 0.1676, 1.4004),
    ("BFSH", 8700.0, 0.1699, 0.0701, 0.2025, 1.6993),
    ("VAS", 18900.0, 0.1890, 0.1197, 0.5166, 1.8899),
    ("GAS", 7700.0, 0.3536, 0.2840, 0.1728, 3.5364),
];

/// The §2 constants a, b, c, M11, M22.
fn abc() -> (f64, f64, f64, f64, f64) {
    let a = (M_D * D_D + M_H * L_D) * L_C;
    let b = G * (M_C * D_C + (M_D + M_H) * L_C);
    let c = G * (M_D * D_D + M_H * L_D);
    let m11 = I_C + M_C * D_C * D_C + (M_D + M_H) * L_C * L_C;
    let m22 = I_D + M_D * D_D * D_D + M_H * L_D * L_D;
    (a, b, c, m11, m22)
}

/// §3: Mhat(q).
fn mhat(q: [f64; 2]) -> [[f64; 2]; 2] {
    let (a, _, _, m11, m22) = abc();
    let c2 = q[1].cos();
    [
        [m11 + m22 + 2.0 * a * c2, -(m22 + a * c2)],
        [-(m22 + a * c2), m22],
    ]
}

/// §3: rhs(q, u) with T_A = T_K = 0.
fn rhs0(q: [f64; 2], u: [f64; 2]) -> [f64; 2] {
    let (a, b, c, _, _) = abc();
    let s2 = q[1].sin();
    [
        a * s2 * (2.0 * u[0] * u[1] - u[1] * u[1]) + b * q[0].sin() + c * (q[0] - q[1]).sin(),
        -a * s2 * u[0] * u[0] - c * (q[0] - q[1]).sin(),
    ]
}

/// §3: E = ½ uᵀ Mhat u + b cos q1 + c cos(q1 − q2) (potential zero at ankle height).
fn energy_closed_form(q: [f64; 2], u: [f64; 2]) -> f64 {
    let (_, b, c, _, _) = abc();
    let m = mhat(q);
    let kin = 0.5 * (m[0][0] * u[0] * u[0] + 2.0 * m[0][1] * u[0] * u[1] + m[1][1] * u[1] * u[1]);
    kin + b * q[0].cos() + c * (q[0] - q[1]).cos()
}

/// §5: MT lengths l1..l5 and [∂l/∂q1, ∂l/∂q2] of each muscle.
fn lengths_closed_form(q: [f64; 2]) -> ([f64; 5], [[f64; 2]; 5]) {
    let (q1, q2) = (q[0], q[1]);
    let [r1, r2, r3, r4, r5] = R;
    let l1 = (D_C * D_C + r1 * r1 + 2.0 * D_C * r1 * q1.sin()).sqrt();
    let l2 = (D_C * D_C + r2 * r2 - 2.0 * D_C * r2 * q1.sin()).sqrt();
    let l3 = (D_D * D_D + r3 * r3 - 2.0 * D_D * r3 * q2.sin()).sqrt();
    let l4 = (D_D * D_D + r4 * r4 + 2.0 * D_D * r4 * q2.sin()).sqrt();
    let l5 = (L_C * L_C
        + D_D * D_D
        + r5 * r5
        + 2.0 * L_C * D_D * q2.cos()
        + 2.0 * r5 * (L_C * q1.sin() + D_D * (q1 - q2).sin()))
    .sqrt();
    let arms = [
        [D_C * r1 * q1.cos() / l1, 0.0],
        [-D_C * r2 * q1.cos() / l2, 0.0],
        [0.0, -D_D * r3 * q2.cos() / l3],
        [0.0, D_D * r4 * q2.cos() / l4],
        [
            r5 * (L_C * q1.cos() + D_D * (q1 - q2).cos()) / l5,
            -D_D * (L_C * q2.sin() + r5 * (q1 - q2).cos()) / l5,
        ],
    ];
    ([l1, l2, l3, l4, l5], arms)
}

/// §6 fL, written out from the table of constants.
fn fl_hand(l: f64) -> f64 {
    let b = [
        [
            0.8150671134243542,
            1.055033428970575,
            0.162384573599574,
            0.063303448465465,
        ],
        [
            0.433004984392647,
            0.716775413397760,
            -0.029947116970696,
            0.200356847296188,
        ],
        [0.1, 1.0, 0.353553390593274, 0.0],
    ];
    b.iter()
        .map(|[b1, b2, b3, b4]| b1 * (-0.5 * (l - b2).powi(2) / (b3 + b4 * l).powi(2)).exp())
        .sum()
}

/// §6 fV.
fn fv_hand(v: f64) -> f64 {
    let (d1, d2, d3, d4) = (-0.3211346127989808, -8.149, -0.374, 0.8825327733249912);
    let z = d2 * v + d3;
    d1 * (z + (z * z + 1.0).sqrt()).ln() + d4
}

/// §6 fPE.
fn fpe_hand(l: f64) -> f64 {
    let (k, e0) = (4.0f64, 0.6f64);
    let off = (k * (0.2 - 1.0) / e0).exp();
    ((k * (l - 1.0) / e0).exp() - off) / (k.exp() - off)
}

/// §6: tendon force F0 (a fL fV + fPE) cos α and the normalised fibre length, by hand.
fn force_hand(m: usize, a: f64, l_mt: f64, v_mt: f64) -> (f64, f64) {
    let (_, f0, l0, lts, alpha0, vmax) = MUSCLES[m];
    let w = l0 * alpha0.sin();
    let lm = ((l_mt - lts).powi(2) + w * w).sqrt();
    let cos_a = (l_mt - lts) / lm;
    let lmt = lm / l0;
    let vmt = v_mt * cos_a / vmax;
    let f = f0 * (a * fl_hand(lmt) * fv_hand(vmt) + fpe_hand(lmt)) * cos_a;
    (f, lmt)
}

/// §7 da/dt with b_s = 0.1, tau_a = 0.015 s, tau_d = 0.060 s.
fn activation_hand(e: f64, a: f64) -> f64 {
    let (bs, tau_a, tau_d) = (0.1, 0.015, 0.060);
    let f = 0.5 * (bs * (e - a)).tanh();
    ((f + 0.5) / (tau_a * (0.5 + 1.5 * a)) + (0.5 + 1.5 * a) * (0.5 - f) / tau_d) * (e - a)
}

// ---------------------------------------------------------------------------------------
// helpers
// ---------------------------------------------------------------------------------------

/// xorshift64, uniform in [lo, hi).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        let mut x = self.0;
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        self.0 = x;
        (x >> 11) as f64 / (1u64 << 53) as f64
    }

    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }

    /// q1 ∈ [−0.5, 1.5], q2 ∈ [0, 2.5] (the model's joint bounds).
    fn posture(&mut self) -> [f64; 2] {
        [self.uniform(-0.5, 1.5), self.uniform(0.0, 2.5)]
    }

    fn pair(&mut self, lo: f64, hi: f64) -> [f64; 2] {
        [self.uniform(lo, hi), self.uniform(lo, hi)]
    }
}

fn squat() -> Model {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/squat2d.yaml");
    load_model(&path, &ModelSettings::default()).expect("models/squat2d.yaml loads")
}

/// |x − y| ≤ tol · max(1, |y|).
fn assert_close(x: f64, y: f64, tol: f64, what: &str) {
    assert!(
        (x - y).abs() <= tol * y.abs().max(1.0),
        "{what}: got {x:.15e}, expected {y:.15e} (difference {:.3e}, tolerance {tol:e})",
        x - y
    );
}

/// `x` agrees with a value printed as `printed` with `decimals` decimals.
fn assert_printed(x: f64, printed: f64, decimals: i32, what: &str) {
    let half = 0.5 * 10f64.powi(-decimals) + 1e-12;
    assert!(
        (x - printed).abs() <= half,
        "{what}: got {x:.6}, squat.md prints {printed} (tolerance ±{half:.1e})"
    );
}

fn deg(d: f64) -> f64 {
    d.to_radians()
}

// ---------------------------------------------------------------------------------------
// 1. equations of motion
// ---------------------------------------------------------------------------------------

#[test]
fn model_parameters_match_the_specification() {
    // Guards the independence of the tests below: the model file uses the §2/§4 values.
    let m = squat();
    assert_eq!(m.ndof(), 2);
    assert_eq!(m.multibody.gravity, [0.0, -G, 0.0]);
    let names: Vec<&str> = m.muscles.iter().map(|x| x.name.as_str()).collect();
    assert_eq!(names, ["SOL", "TA", "BFSH", "VAS", "GAS"]);
    for (mu, &(name, f0, l0, lts, alpha0, vmax)) in m.muscles.iter().zip(&MUSCLES) {
        let expected = MuscleParams {
            max_isometric_force: f0,
            optimal_fiber_length: l0,
            tendon_slack_length: lts,
            pennation_angle: alpha0,
            max_contraction_velocity: vmax,
            passive_fiber_force: true,
            ..MuscleParams::default()
        };
        assert_eq!(mu.params, expected, "{name}");
    }
}

#[test]
fn equations_of_motion_match_the_closed_form() {
    let m = squat();
    let mut rng = Rng(0x5eed_1234_abcd_0001);
    for n in 0..100 {
        let q = rng.posture();
        let u = rng.pair(-5.0, 5.0);
        let ud = rng.pair(-5.0, 5.0);
        let mh = mhat(q);
        let r = rhs0(q, u);
        // Mhat u̇ = rhs0 − (T_A, T_K) and Q = −(T_A, T_K): Q = Mhat u̇ − rhs0.
        let expected = [
            mh[0][0] * ud[0] + mh[0][1] * ud[1] - r[0],
            mh[1][0] * ud[0] + mh[1][1] * ud[1] - r[1],
        ];
        let mut tau = [0.0; 2];
        m.inverse_dynamics(&q, &u, &ud, &mut tau);
        for j in 0..2 {
            assert_close(
                tau[j],
                expected[j],
                1e-10,
                &format!("state {n} q={q:?} u={u:?} u̇={ud:?}: Q{}", j + 1),
            );
        }
        let mm = m.mass_matrix(&q);
        for i in 0..2 {
            for j in 0..2 {
                assert_close(
                    mm[i * 2 + j],
                    mh[i][j],
                    1e-10,
                    &format!("state {n} q={q:?}: M{}{}", i + 1, j + 1),
                );
            }
        }
        // forward dynamics inverts it: u̇ = Mhat⁻¹ (rhs0 + Q) with Q = 0 here
        let mut acc = [0.0; 2];
        m.forward_dynamics(&q, &u, &[0.0, 0.0], &mut acc);
        let det = mh[0][0] * mh[1][1] - mh[0][1] * mh[1][0];
        let fd = [
            (mh[1][1] * r[0] - mh[0][1] * r[1]) / det,
            (-mh[1][0] * r[0] + mh[0][0] * r[1]) / det,
        ];
        for j in 0..2 {
            assert_close(
                acc[j],
                fd[j],
                1e-10,
                &format!("state {n}: passive u̇{}", j + 1),
            );
        }
    }
}

// ---------------------------------------------------------------------------------------
// 2. static holding torques
// ---------------------------------------------------------------------------------------

#[test]
fn static_holding_torques_match_the_table() {
    let m = squat();
    // squat.md §3 table: q1, q2 (deg), T_A (+plantarflexion), T_K (+extension), in N m
    let table = [
        (0.0, 0.0, 0.0, 0.0),
        (30.0, 60.0, 33.61, 115.36),
        (30.0, 65.0, 16.64, 132.33),
        (30.0, 70.0, 0.67, 148.30),
        (35.0, 60.0, 73.39, 97.50),
        (35.0, 65.0, 55.54, 115.36),
        (35.0, 70.0, 38.56, 132.33),
        (40.0, 60.0, 112.60, 78.91),
        (40.0, 65.0, 94.01, 97.50),
        (40.0, 70.0, 76.16, 115.36),
        (5.8121, 11.7060, 6.48, 23.69),
    ];
    let torques = |q1: f64, q2: f64| {
        let mut tau = [0.0; 2];
        m.inverse_dynamics(&[deg(q1), deg(q2)], &[0.0; 2], &[0.0; 2], &mut tau);
        // Q1 = −T_A, Q2 = −T_K
        (-tau[0], -tau[1])
    };
    for (q1, q2, ta, tk) in table {
        let (t_a, t_k) = torques(q1, q2);
        assert_printed(t_a, ta, 2, &format!("T_A at ({q1}°, {q2}°)"));
        assert_printed(t_k, tk, 2, &format!("T_K at ({q1}°, {q2}°)"));
    }
    // §12 item 4 prints one more digit
    let (t_a, t_k) = torques(30.0, 60.0);
    assert_printed(t_a, 33.614, 3, "T_A at (30°, 60°)");
    assert_printed(t_k, 115.356, 3, "T_K at (30°, 60°)");
}

// ---------------------------------------------------------------------------------------
// 3. muscle geometry
// ---------------------------------------------------------------------------------------

#[test]
fn muscle_lengths_and_moment_arms_match_the_closed_forms() {
    let m = squat();
    let mut rng = Rng(0x5eed_1234_abcd_0003);
    for n in 0..100 {
        let q = rng.posture();
        let u = rng.pair(-5.0, 5.0);
        let paths = m.muscle_paths(&q, &u);
        let (l, arms) = lengths_closed_form(q);
        assert_eq!(paths.len(), 5);
        for (i, p) in paths.iter().enumerate() {
            let name = MUSCLES[i].0;
            assert_close(
                p.length,
                l[i],
                1e-12,
                &format!("{n}: {name} length at {q:?}"),
            );
            assert_eq!(p.moment_arms.len(), 2);
            for j in 0..2 {
                assert_close(
                    p.moment_arms[j],
                    arms[i][j],
                    1e-12,
                    &format!("{n}: {name} dl/dq{} at {q:?}", j + 1),
                );
            }
            // §5: v = (∂l/∂q1) u1 + (∂l/∂q2) u2
            let v = arms[i][0] * u[0] + arms[i][1] * u[1];
            assert_close(p.velocity, v, 1e-12, &format!("{n}: {name} velocity"));
        }
    }
}

#[test]
fn muscle_lengths_and_moment_arms_match_the_table() {
    let m = squat();
    // squat.md §5 table, columns SOL TA BFSH VAS GAS
    struct Row {
        q: [f64; 2],
        length: Option<[f64; 5]>,
        fiber: Option<[f64; 5]>,
        arm_q1: Option<[f64; 5]>,
        arm_q2: [f64; 5],
    }
    let rows = [
        Row {
            q: [0.0, 0.0],
            length: Some([0.2062, 0.2040, 0.2022, 0.2062, 0.6370]),
            fiber: Some([0.873, 0.855, 0.803, 0.673, 1.013]),
            arm_q1: Some([0.0485, -0.0392, 0.0, 0.0, 0.0498]),
            arm_q2: [0.0, 0.0, -0.0297, 0.0485, -0.0157],
        },
        Row {
            q: [30.0, 60.0],
            length: Some([0.2291, 0.1833, 0.1747, 0.2446, 0.5749]),
            fiber: Some([1.028, 0.711, 0.647, 0.825, 0.840]),
            arm_q1: Some([0.0378, -0.0378, 0.0, 0.0, 0.0478]),
            arm_q2: [0.0, 0.0, -0.0172, 0.0204, -0.1461],
        },
        Row {
            q: [30.0, 70.0],
            length: None,
            fiber: None,
            arm_q1: None,
            arm_q2: [0.0, 0.0, -0.0119, 0.0138, -0.1632],
        },
    ];
    for row in rows {
        let q = [deg(row.q[0]), deg(row.q[1])];
        let paths = m.muscle_paths(&q, &[0.0; 2]);
        for (i, p) in paths.iter().enumerate() {
            let at = format!("{} at ({}°, {}°)", MUSCLES[i].0, row.q[0], row.q[1]);
            if let Some(l) = row.length {
                assert_printed(p.length, l[i], 4, &format!("l_MT of {at}"));
            }
            if let Some(f) = row.fiber {
                // l̃M of the muscle model (rigid tendon, §6) at this length
                let s = m.muscles[i].params.state(0.0, p.length, 0.0);
                assert_printed(s.fiber_length, f[i], 3, &format!("l̃M of {at}"));
            }
            if let Some(a) = row.arm_q1 {
                assert_printed(p.moment_arms[0], a[i], 4, &format!("dl/dq1 of {at}"));
            }
            assert_printed(
                p.moment_arms[1],
                row.arm_q2[i],
                4,
                &format!("dl/dq2 of {at}"),
            );
        }
    }
}

// ---------------------------------------------------------------------------------------
// 4. curves and muscle force
// ---------------------------------------------------------------------------------------

#[test]
fn curve_anchor_points() {
    assert!(
        (active_force_length(1.0f64) - 1.0).abs() < 1e-6,
        "fL(1) = 1"
    );
    assert!((force_velocity(0.0f64) - 1.0).abs() < 1e-12, "fV(0) = 1");
    assert!(force_velocity(-1.0f64).abs() < 1e-12, "fV(−1) = 0");
    assert_printed(force_velocity(1.0f64), 1.794, 3, "fV(1)");
    assert!(passive_force_length(0.2f64).abs() < 1e-15, "fPE(0.2) = 0");
    // fPE reaches 1 at a strain e0 = 0.6 above optimum
    assert!(
        (passive_force_length(1.6f64) - 1.0).abs() < 1e-12,
        "fPE(1.6) = 1"
    );
}

#[test]
fn curves_match_the_formulas() {
    let mut rng = Rng(0x5eed_1234_abcd_0004);
    for _ in 0..200 {
        let l = rng.uniform(0.2, 1.8);
        let v = rng.uniform(-1.0, 1.0);
        assert_close(
            active_force_length(l),
            fl_hand(l),
            1e-13,
            &format!("fL({l})"),
        );
        assert_close(force_velocity(v), fv_hand(v), 1e-13, &format!("fV({v})"));
        assert_close(
            passive_force_length(l),
            fpe_hand(l),
            1e-13,
            &format!("fPE({l})"),
        );
    }
}

#[test]
fn muscle_force_matches_the_hand_computed_force() {
    let m = squat();
    let mut rng = Rng(0x5eed_1234_abcd_0005);
    for (i, mu) in m.muscles.iter().enumerate() {
        let (name, _, l0, lts, alpha0, vmax) = MUSCLES[i];
        let w = l0 * alpha0.sin();
        for n in 0..100 {
            let a = rng.next();
            // fibre lengths 0.4..1.6 l0 and fibre velocities within ±v_max
            let lm = rng.uniform(0.4, 1.6) * l0;
            let l_mt = lts + (lm * lm - w * w).max(0.0).sqrt();
            let v_mt = rng.uniform(-1.0, 1.0) * vmax;
            let s = mu.params.state(a, l_mt, v_mt);
            let (f, lmt) = force_hand(i, a, l_mt, v_mt);
            let at = format!("{name} #{n}: a={a}, l_MT={l_mt}, v_MT={v_mt}");
            assert_close(s.force / MUSCLES[i].1, f / MUSCLES[i].1, 1e-12, &at);
            assert_close(s.fiber_length, lmt, 1e-12, &at);
        }
    }
}

// ---------------------------------------------------------------------------------------
// 5. activation dynamics
// ---------------------------------------------------------------------------------------

#[test]
fn activation_dynamics_match_the_formula() {
    let m = squat();
    let act = m.activation;
    for a in [0.0, 0.01, 0.3, 0.5, 0.99, 1.0] {
        assert_eq!(act.derivative(a, a), 0.0, "da/dt at e = a = {a}");
    }
    let mut rng = Rng(0x5eed_1234_abcd_0006);
    for _ in 0..200 {
        let (e, a) = (rng.next(), rng.next());
        assert_close(
            act.derivative(e, a),
            activation_hand(e, a),
            1e-12,
            &format!("da/dt at e={e}, a={a}"),
        );
    }
}

// ---------------------------------------------------------------------------------------
// 6. energy
// ---------------------------------------------------------------------------------------

/// Largest energy changes over a 1 s passive fall from q = (10°, 25°), u = (0.3, −0.5) rad/s,
/// integrated by classical RK4 with step `dt` on `multibody.forward_dynamics` (Q = 0):
/// (max |E − E0| of `multibody.energy`, the same for the §3 closed form, the largest
/// difference of the two changes, the largest potential energy released).
fn passive_fall(m: &Model, dt: f64) -> (f64, f64, f64, f64) {
    let f = |x: [f64; 4]| -> [f64; 4] {
        let mut ud = [0.0; 2];
        m.forward_dynamics(&[x[0], x[1]], &[x[2], x[3]], &[0.0, 0.0], &mut ud);
        [x[2], x[3], ud[0], ud[1]]
    };
    let axpy =
        |x: [f64; 4], h: f64, k: [f64; 4]| -> [f64; 4] { std::array::from_fn(|i| x[i] + h * k[i]) };
    let energies = |x: [f64; 4]| {
        let (q, u) = ([x[0], x[1]], [x[2], x[3]]);
        (m.energy(&q, &u), energy_closed_form(q, u))
    };
    let mut x = [deg(10.0), deg(25.0), 0.3, -0.5];
    let (e0, c0) = energies(x);
    let (mut max_code, mut max_cf, mut max_diff, mut released) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let steps = (1.0 / dt).round() as usize;
    for _ in 0..steps {
        let k1 = f(x);
        let k2 = f(axpy(x, 0.5 * dt, k1));
        let k3 = f(axpy(x, 0.5 * dt, k2));
        let k4 = f(axpy(x, dt, k3));
        for i in 0..4 {
            x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        let (e, c) = energies(x);
        max_code = max_code.max((e - e0).abs());
        max_cf = max_cf.max((c - c0).abs());
        max_diff = max_diff.max(((e - e0) - (c - c0)).abs());
        released = released.max(c0 - energy_closed_form([x[0], x[1]], [0.0; 2]));
    }
    (max_code, max_cf, max_diff, released)
}

#[test]
fn passive_skeleton_conserves_energy() {
    let m = squat();
    let (q, u) = ([deg(10.0), deg(25.0)], [0.3, -0.5]);
    // squat.md §3: E0 = 521.93 J with the potential zero at ankle height; the model's zero
    // is at the floor, HB below the ankle.
    let moving_mass = M_C + M_D + M_H;
    assert_printed(energy_closed_form(q, u), 521.93, 2, "closed-form E0");
    assert_printed(
        m.energy(&q, &u) - moving_mass * G * H_B,
        521.93,
        2,
        "model E0 (zero at ankle)",
    );
    // The fall is violent (about 1 kJ of potential energy becomes kinetic energy, |u| ≈ 20
    // rad/s after 1 s), so RK4 with dt = 1e-4 itself drifts by about 8e-6 J. That drift is
    // the integrator's: it falls as dt⁴, and the model's and the closed form's energies
    // change identically along the computed path. A force inconsistent with the energy
    // (wrong Coriolis or gravity term) would give a drift that does not vanish with dt.
    let (code1, cf1, diff1, released) = passive_fall(&m, 1e-4);
    assert!(
        released > 100.0,
        "the passive fall releases {released} J only"
    );
    assert!(
        code1 < 2e-5,
        "dt = 1e-4: max |E − E0| = {code1:e} J (multibody.energy)"
    );
    assert!(
        cf1 < 2e-5,
        "dt = 1e-4: max |E − E0| = {cf1:e} J (closed form §3)"
    );
    assert!(
        diff1 < 1e-9,
        "dt = 1e-4: energy changes differ by {diff1:e} J"
    );
    let (code2, cf2, diff2, _) = passive_fall(&m, 2.5e-5);
    assert!(
        code2 < 1e-7,
        "dt = 2.5e-5: max |E − E0| = {code2:e} J (multibody.energy)"
    );
    assert!(
        cf2 < 1e-7,
        "dt = 2.5e-5: max |E − E0| = {cf2:e} J (closed form §3)"
    );
    assert!(
        diff2 < 1e-9,
        "dt = 2.5e-5: energy changes differ by {diff2:e} J"
    );
    // fourth order: 4× smaller steps, 256× smaller drift (allow 128×)
    assert!(
        code1 / code2 > 128.0,
        "drift ratio {} for a 4× smaller step",
        code1 / code2
    );
}

#[test]
fn model_energy_equals_the_closed_form_up_to_a_constant() {
    let m = squat();
    let mut rng = Rng(0x5eed_1234_abcd_0007);
    let (q0, u0) = ([0.0; 2], [0.0; 2]);
    let offset = m.energy(&q0, &u0) - energy_closed_form(q0, u0);
    // the constant is the potential of the moving mass at ankle height HB
    assert_close(offset, (M_C + M_D + M_H) * G * H_B, 1e-12, "energy offset");
    for n in 0..100 {
        let q = rng.posture();
        let u = rng.pair(-5.0, 5.0);
        assert_close(
            m.energy(&q, &u) - offset,
            energy_closed_form(q, u),
            1e-12,
            &format!("{n}: energy at q={q:?}, u={u:?}"),
        );
    }
}

// ---------------------------------------------------------------------------------------
// 7. derivatives
// ---------------------------------------------------------------------------------------

/// x = (q1, q2, u1, u2, a1..a5) → u̇.
fn accelerations_f64(m: &Model, x: &[f64; 9]) -> [f64; 2] {
    let mut ud = [0.0; 2];
    m.accelerations(&x[0..2], &x[2..4], &x[4..9], &mut ud);
    ud
}

fn seeded(x: &[f64; 9]) -> Vec<DualSVec64<9>> {
    x.iter()
        .enumerate()
        .map(|(i, &v)| DualSVec64::<9>::from_re(v).derivative(i))
        .collect()
}

fn gradient(d: &DualSVec64<9>) -> [f64; 9] {
    let g = d.eps.unwrap_generic(Const::<9>, U1);
    std::array::from_fn(|i| g[i])
}

fn random_input(rng: &mut Rng) -> [f64; 9] {
    let q = rng.posture();
    let u = rng.pair(-5.0, 5.0);
    let mut x = [0.0; 9];
    x[0..2].copy_from_slice(&q);
    x[2..4].copy_from_slice(&u);
    for v in &mut x[4..9] {
        *v = rng.next();
    }
    x
}

#[test]
fn acceleration_jacobian_matches_finite_differences() {
    let m = squat();
    let mut rng = Rng(0x5eed_1234_abcd_0008);
    for n in 0..20 {
        let x = random_input(&mut rng);
        let xd = seeded(&x);
        let mut ud = vec![DualSVec64::<9>::from_re(0.0); 2];
        m.accelerations(&xd[0..2], &xd[2..4], &xd[4..9], &mut ud);
        let plain = accelerations_f64(&m, &x);
        for r in 0..2 {
            assert_close(
                ud[r].re,
                plain[r],
                1e-12,
                "real part of the dual evaluation",
            );
        }
        // central differences, Richardson-extrapolated (error O(h⁴))
        let h = 1e-3;
        let cd = |j: usize, h: f64| -> [f64; 2] {
            let (mut xp, mut xm) = (x, x);
            xp[j] += h;
            xm[j] -= h;
            let (fp, fm) = (accelerations_f64(&m, &xp), accelerations_f64(&m, &xm));
            [(fp[0] - fm[0]) / (2.0 * h), (fp[1] - fm[1]) / (2.0 * h)]
        };
        for r in 0..2 {
            let g = gradient(&ud[r]);
            let scale = g.iter().fold(0.0f64, |s, v| s.max(v.abs()));
            for j in 0..9 {
                let (c1, c2) = (cd(j, h), cd(j, 0.5 * h));
                let fd = (4.0 * c2[r] - c1[r]) / 3.0;
                assert!(
                    (g[j] - fd).abs() <= 1e-6 * g[j].abs().max(1e-3 * scale),
                    "state {n} x={x:?}: ∂u̇{}/∂x{j}: dual {:.12e}, finite differences {fd:.12e}",
                    r + 1,
                    g[j]
                );
            }
        }
    }
}

#[test]
fn accelerations_split_into_bias_and_muscle_parts() {
    let m = squat();
    let mut rng = Rng(0x5eed_1234_abcd_0009);
    for n in 0..50 {
        let x = random_input(&mut rng);
        let xd = seeded(&x);
        let zero = DualSVec64::<9>::from_re(0.0);
        let mut total = vec![zero; 2];
        m.accelerations(&xd[0..2], &xd[2..4], &xd[4..9], &mut total);
        let mut sum = vec![zero; 2];
        m.bias_accelerations(&xd[0..2], &xd[2..4], &mut sum);
        for i in 0..5 {
            let mut part = vec![zero; 2];
            m.muscle_accelerations(&xd[0..2], &xd[2..4], xd[4 + i], i, &mut part);
            sum[0] += part[0];
            sum[1] += part[1];
        }
        for r in 0..2 {
            assert_close(sum[r].re, total[r].re, 1e-12, &format!("{n}: u̇{}", r + 1));
            let (gs, gt) = (gradient(&sum[r]), gradient(&total[r]));
            for j in 0..9 {
                assert_close(gs[j], gt[j], 1e-12, &format!("{n}: ∂u̇{}/∂x{j}", r + 1));
            }
        }
    }
}

// ---------------------------------------------------------------------------------------
// 8. malformed model files
// ---------------------------------------------------------------------------------------

/// file in tests/models_malformed/, line, column, field path, message substring
const MALFORMED: &[(&str, usize, usize, &str, &str)] = &[
    (
        "unknown_path_body.yaml",
        62,
        16,
        "muscles[2].path[1].body",
        "unknown body 'shnak'; did you mean `shank`?",
    ),
    (
        "negative_mass.yaml",
        27,
        11,
        "bodies[1].mass",
        "mass must be finite and not negative, got -15.15",
    ),
    (
        "missing_muscle_parameter.yaml",
        63,
        5,
        "muscles[3]",
        "missing field `tendon_slack_length`",
    ),
    (
        "unknown_parent.yaml",
        31,
        13,
        "bodies[2].parent",
        "unknown parent 'thihg' (parents must come first); did you mean `thigh`?",
    ),
    (
        "unknown_joint_coordinate.yaml",
        25,
        25,
        "bodies[1].joint.coordinate",
        "unknown coordinate 'q3'",
    ),
    (
        "passive_not_a_bool.yaml",
        67,
        26,
        "muscles[3].passive_fiber_force",
        "got the text \"sometimes\", expected true or false",
    ),
];

fn malformed_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/models_malformed")
}

#[test]
fn malformed_model_files_give_located_errors() {
    let mut failures = Vec::new();
    for &(file, line, column, path, message) in MALFORMED {
        let p = malformed_dir().join(file);
        let e = match load_model(&p, &ModelSettings::default()) {
            Ok(_) => {
                failures.push(format!("{file}: loaded without an error"));
                continue;
            }
            Err(e) => e,
        };
        let shown = e.to_string();
        let prefix = format!("{}:{line}:{column}: {path}: ", p.display());
        if (e.line, e.column, e.path.as_str()) != (line, column, path)
            || !e.message.contains(message)
            || !shown.starts_with(&prefix)
            || e.message.starts_with(path)
        {
            failures.push(format!(
                "{file}:\n  expected {prefix}…{message}…\n  got      {shown}\n  (line {}, column {}, path `{}`, message `{}`)",
                e.line, e.column, e.path, e.message
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn every_malformed_model_file_has_an_expectation() {
    let files: BTreeSet<String> = std::fs::read_dir(malformed_dir())
        .expect("tests/models_malformed exists")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    let cases: BTreeSet<String> = MALFORMED.iter().map(|c| c.0.to_string()).collect();
    assert_eq!(files, cases);
}

/// Joint reaction forces against Newton for each subtree, computed another way: the rate of
/// change of the subtree's linear momentum (central differences along the motion), minus its
/// weight, minus the forces of the muscles that cross into it from outside.
#[test]
fn joint_reactions_match_the_momentum_balance_of_each_subtree() {
    let m = squat();
    let mb = &m.multibody;
    let nb = mb.bodies.len();
    // the subtree of every body
    let in_subtree = |root: usize, j: usize| {
        let mut b = Some(j);
        while let Some(i) = b {
            if i == root {
                return true;
            }
            b = mb.bodies[i].parent;
        }
        false
    };
    let momentum = |q: &[f64], u: &[f64], root: usize| -> [f64; 2] {
        let k = m.multibody.kinematics::<f64, Planar>(q, u);
        let mut p = [0.0; 2];
        for j in (0..nb).filter(|&j| in_subtree(root, j)) {
            let (_, v) = mb.point(&k, Some(j), mb.bodies[j].com);
            p[0] += mb.bodies[j].mass * v[0];
            p[1] += mb.bodies[j].mass * v[1];
        }
        p
    };
    let cases = [
        ([0.0, 0.0], [0.0, 0.0], [0.0; 5]),
        ([0.3, 0.7], [1.0, -2.0], [0.2, 0.05, 0.1, 0.6, 0.3]),
        ([0.52, 1.05], [-0.5, 0.8], [0.9, 0.0, 0.4, 1.0, 0.7]),
    ];
    for (q, u, a) in cases {
        let r = m.joint_reactions(&q, &u, &a);
        let mut gf = [0.0; 2];
        let states = m.muscle_forces(&q, &u, &a, &mut gf);
        let mut udot = [0.0; 2];
        m.forward_dynamics(&q, &u, &gf, &mut udot);
        let k = m.multibody.kinematics::<f64, Planar>(&q, &u);
        let h = 1e-5;
        for root in 0..nb {
            let qp = [q[0] + h * u[0], q[1] + h * u[1]];
            let up = [u[0] + h * udot[0], u[1] + h * udot[1]];
            let qm = [q[0] - h * u[0], q[1] - h * u[1]];
            let um = [u[0] - h * udot[0], u[1] - h * udot[1]];
            let (pp, pm) = (momentum(&qp, &up, root), momentum(&qm, &um, root));
            let mass: f64 = (0..nb)
                .filter(|&j| in_subtree(root, j))
                .map(|j| mb.bodies[j].mass)
                .sum();
            // muscles: a segment with one end inside the subtree pulls that end outwards
            let mut fm = [0.0; 2];
            for (mu, s) in m.muscles.iter().zip(&states) {
                for w in mu.path.windows(2) {
                    let inside = |b: Option<usize>| b.is_some_and(|b| in_subtree(root, b));
                    let (ba, bb) = (w[0].frame.body, w[1].frame.body);
                    let (pa, _) = mb.point(&k, ba, w[0].location);
                    let (pb, _) = mb.point(&k, bb, w[1].location);
                    let d = [pb[0] - pa[0], pb[1] - pa[1]];
                    let l = d[0].hypot(d[1]);
                    let sign = match (inside(ba), inside(bb)) {
                        (true, false) => 1.0,
                        (false, true) => -1.0,
                        _ => 0.0,
                    };
                    fm[0] += sign * s.force * d[0] / l;
                    fm[1] += sign * s.force * d[1] / l;
                }
            }
            for c in 0..2 {
                let dp = (pp[c] - pm[c]) / (2.0 * h);
                let expected = dp - mass * mb.gravity[c] - fm[c];
                assert_close(
                    r[root][c],
                    expected,
                    1e-6 * (1.0 + expected.abs()),
                    &format!(
                        "reaction at {} ({c}) for q={q:?}",
                        mb.bodies[root].joint_name
                    ),
                );
            }
        }
        // standing still with no muscle force, the knee carries the thigh and the trunk
    }
    // the skeleton held still (by joint moments, no muscles): each joint carries the weight
    // above it
    let k = m
        .multibody
        .kinematics::<f64, Planar>(&[0.4, 0.9], &[0.0, 0.0]);
    let r = mb.joint_reactions(&k, &[0.0, 0.0], &[0.0, 0.0], &[]);
    let masses: Vec<f64> = mb.bodies.iter().map(|b| b.mass).collect();
    for (j, above) in [masses.iter().sum(), masses[1] + masses[2], masses[2]]
        .into_iter()
        .enumerate()
    {
        assert_close(r[j][1], above * 9.81, 1e-9, "static reaction");
        assert_close(r[j][0], 0.0, 1e-9, "static shear");
    }
    assert_eq!(
        mb.bodies
            .iter()
            .map(|b| b.joint_name.as_str())
            .collect::<Vec<_>>(),
        ["ankle", "knee", "hip"]
    );
}

/// squat.md §6's passive force–length curve, typed in: f_PE(l̃) with k_PE = 4, e0 = 0.6,
/// shifted and scaled so that f_PE(0.2) = 0 and f_PE(1.6) = 1.
fn passive_curve(l: f64) -> f64 {
    let (k, e0) = (4.0f64, 0.6f64);
    let off = (k * (0.2 - 1.0) / e0).exp();
    ((k * (l - 1.0) / e0).exp() - off) / (k.exp() - off)
}

/// The musculotendon length at which muscle `i` (§4 table) has normalised fibre length `l`.
fn length_at(i: usize, l: f64) -> f64 {
    let (_, _, l0, lts, alpha0, _) = MUSCLES[i];
    let w = l0 * alpha0.sin();
    lts + ((l * l0).powi(2) - w * w).sqrt()
}

#[test]
fn passive_fibre_force_switches_off_per_model_and_per_muscle() {
    // a stretched, inactive muscle pulls only through its passive fibre force:
    // F = f_PE(l̃) cos α F0 with it, 0 without it
    let l = 1.4;
    let on = squat();
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/squat2d.yaml");
    let off = load_model(
        &path,
        &ModelSettings {
            passive_muscle_forces: Some(false),
            ..Default::default()
        },
    )
    .expect("loads");
    for (i, &(name, f0, l0, _, alpha0, _)) in MUSCLES.iter().enumerate() {
        let lmt = length_at(i, l);
        let cos_a = (1.0 - (alpha0.sin() / l).powi(2)).sqrt();
        let expected = passive_curve(l) * cos_a * f0;
        assert!(
            expected > 0.01 * f0,
            "{name}: the test's stretch is too small"
        );
        let with = on.muscles[i].params.state(0.0, lmt, 0.0).force;
        assert_close(with, expected, 1e-9, &format!("{name} with passive force"));
        assert_eq!(
            off.muscles[i].params.state(0.0, lmt, 0.0).force,
            0.0,
            "{name}"
        );
        // the active part is unchanged: at a = 1 the difference is the passive force
        let a1 = on.muscles[i].params.state(1.0, lmt, 0.0).force;
        let a1_off = off.muscles[i].params.state(1.0, lmt, 0.0).force;
        assert_close(a1 - a1_off, expected, 1e-9, &format!("{name} active part"));
        let _ = l0;
    }
    // per muscle in the model file: only VAS loses it
    let text = std::fs::read_to_string(&path).expect("model file");
    let marked = text.replacen(
        "- name: VAS",
        "- name: VAS\n    passive_fiber_force: false",
        1,
    );
    assert_ne!(marked, text, "the model file lists VAS as `- name: VAS`");
    let dir = std::env::temp_dir().join(format!("ocp-passive-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let file = dir.join("squat2d.yaml");
    std::fs::write(&file, marked).expect("write");
    let m = load_model(&file, &ModelSettings::default()).expect("marked model loads");
    for (i, mu) in m.muscles.iter().enumerate() {
        assert_eq!(
            mu.params.passive_fiber_force,
            mu.name != "VAS",
            "{}",
            mu.name
        );
        let f = mu.params.state(0.0, length_at(i, l), 0.0).force;
        assert_eq!(f == 0.0, mu.name == "VAS", "{}: {f}", mu.name);
    }
    // and the problem file's setting wins over the model file's
    let all_on = load_model(
        &file,
        &ModelSettings {
            passive_muscle_forces: Some(true),
            ..Default::default()
        },
    )
    .expect("loads");
    assert!(all_on.muscles.iter().all(|m| m.params.passive_fiber_force));
    let _ = std::fs::remove_dir_all(&dir);
}
