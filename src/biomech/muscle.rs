//! De Groote et al. (2016) Hill-type muscle with a rigid tendon, and their activation dynamics.
//!
//! Constants are opensim-core's `DeGrooteFregly2016Muscle` values, adjusted so that
//! fL(1) = 1, fV(−1) = 0, fV(0) = 1 and fPE(0.2) = 0 (models/squat.md §6).

use num_dual::{Dual2_64, DualNum};

const FL_B: [[f64; 4]; 3] = [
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
const FV_D: [f64; 4] = [-0.3211346127989808, -8.149, -0.374, 0.8825327733249912];
const K_PE: f64 = 4.0;
const E0_PE: f64 = 0.6;

/// `f(x)` for a function of one variable, from f, f′ and f″ at x's value in plain numbers and
/// one second-order Taylor step on `x`'s derivative part: exact for every number type that
/// carries derivatives up to the second order (`D::NDERIV` ≤ 2: first- and second-order duals,
/// hyper-duals, vectors of them), where the curve's own arithmetic on a many-direction dual
/// costs several times more (issue 24: the force–length curve's three Gaussians on 3-slot
/// second-order duals were 7 % of the squat's Hessian callback). Other types (f64, third order)
/// evaluate `direct`.
pub fn univariate<D: DualNum<Primitive = f64> + Copy>(
    x: D,
    on_dual2: fn(Dual2_64) -> Dual2_64,
    direct: fn(D) -> D,
) -> D {
    if D::NDERIV == 0 || D::NDERIV > 2 {
        return direct(x);
    }
    let x0 = x.re();
    let y = on_dual2(Dual2_64::new(x0, 1.0, 0.0));
    let d = x - x0;
    if D::NDERIV == 1 {
        d * y.v1 + y.re
    } else {
        d * d * (0.5 * y.v2) + d * y.v1 + y.re
    }
}

/// Active force–length curve of the normalised fibre length.
pub fn active_force_length<D: DualNum<Primitive = f64> + Copy>(l: D) -> D {
    univariate(l, active_force_length_of, active_force_length_of)
}

fn active_force_length_of<D: DualNum<Primitive = f64> + Copy>(l: D) -> D {
    let mut f = D::zero();
    for b in FL_B {
        let w = l * b[3] + b[2];
        let d = l - b[1];
        f += (d * d / (w * w) * -0.5).exp() * b[0];
    }
    f
}

/// Force–velocity curve of the normalised fibre velocity (positive = lengthening).
pub fn force_velocity<D: DualNum<Primitive = f64> + Copy>(v: D) -> D {
    univariate(v, force_velocity_of, force_velocity_of)
}

fn force_velocity_of<D: DualNum<Primitive = f64> + Copy>(v: D) -> D {
    let [d1, d2, d3, d4] = FV_D;
    let z = v * d2 + d3;
    (z + (z * z + 1.0).sqrt()).ln() * d1 + d4
}

/// Passive force–length curve (zero at l = 0.2).
pub fn passive_force_length<D: DualNum<Primitive = f64> + Copy>(l: D) -> D {
    univariate(l, passive_force_length_of, passive_force_length_of)
}

fn passive_force_length_of<D: DualNum<Primitive = f64> + Copy>(l: D) -> D {
    let off = (K_PE * (0.2 - 1.0) / E0_PE).exp();
    let den = K_PE.exp() - off;
    (((l - 1.0) * (K_PE / E0_PE)).exp() - off) / den
}

/// Parameters of one muscle.
#[derive(Debug, Clone, PartialEq)]
pub struct MuscleParams {
    /// Maximum isometric force F0 (N).
    pub max_isometric_force: f64,
    /// Optimal fibre length l0 (m).
    pub optimal_fiber_length: f64,
    /// Tendon slack length (m).
    pub tendon_slack_length: f64,
    /// Pennation angle at optimal fibre length (rad).
    pub pennation_angle: f64,
    /// Maximum contraction velocity (m/s).
    pub max_contraction_velocity: f64,
    /// Whether the passive fibre force acts (off: a common sensitivity of a model's results).
    pub passive_fiber_force: bool,
    /// Widens the active force–length curve about l̃ = 1 (OpenSim's
    /// `active_force_width_scale`: f_L((l̃ − 1)/s + 1)); 1 = the published curve.
    pub active_force_width_scale: f64,
    /// Fibre damping d: a force F0 · d · ṽ along the fibre (OpenSim's `fiber_damping`); 0 =
    /// none.
    pub fiber_damping: f64,
}

impl Default for MuscleParams {
    /// A muscle with unit F0, l0 and tendon slack length, no pennation, v_max 10 l0/s.
    fn default() -> Self {
        MuscleParams {
            max_isometric_force: 1.0,
            optimal_fiber_length: 1.0,
            tendon_slack_length: 1.0,
            pennation_angle: 0.0,
            max_contraction_velocity: 10.0,
            passive_fiber_force: true,
            active_force_width_scale: 1.0,
            fiber_damping: 0.0,
        }
    }
}

/// The muscle's state at one instant.
#[derive(Debug, Clone, Copy)]
pub struct MuscleState<D> {
    /// Tendon (= musculotendon-line) force, N.
    pub force: D,
    /// Normalised fibre length.
    pub fiber_length: D,
    /// Normalised fibre velocity (positive = lengthening).
    pub fiber_velocity: D,
    /// Active fibre force (normalised, before pennation): a · f_L · f_V.
    pub active: D,
    /// The active force–length multiplier f_L(l̃_M).
    pub force_length: D,
    /// Passive fibre force (normalised; with the fibre damping, when there is one).
    pub passive: D,
}

impl MuscleParams {
    /// Rigid-tendon equilibrium: force along the line for activation `a`, musculotendon
    /// length `l_mt` and lengthening velocity `v_mt` (constant fibre width).
    pub fn state<D: DualNum<Primitive = f64> + Copy>(
        &self,
        a: D,
        l_mt: D,
        v_mt: D,
    ) -> MuscleState<D> {
        let l0 = self.optimal_fiber_length;
        let w = l0 * self.pennation_angle.sin();
        let x = l_mt - self.tendon_slack_length;
        let lm = (x * x + w * w).sqrt();
        let cos_a = x / lm;
        let lmt = lm / l0;
        let vmt = v_mt * cos_a / self.max_contraction_velocity;
        let fl = if self.active_force_width_scale == 1.0 {
            active_force_length(lmt)
        } else {
            active_force_length((lmt - 1.0) / self.active_force_width_scale + 1.0)
        };
        let active = a * fl * force_velocity(vmt);
        let mut passive = if self.passive_fiber_force {
            passive_force_length(lmt)
        } else {
            D::zero()
        };
        if self.fiber_damping != 0.0 {
            passive += vmt * self.fiber_damping;
        }
        MuscleState {
            force: (active + passive) * cos_a * self.max_isometric_force,
            fiber_length: lmt,
            fiber_velocity: vmt,
            active,
            force_length: fl,
            passive,
        }
    }
}

/// De Groote 2016 activation dynamics parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Activation {
    /// Activation time constant (s).
    pub tau_a: f64,
    /// Deactivation time constant (s).
    pub tau_d: f64,
    /// Smoothing of the switch between the two.
    pub b: f64,
}

impl Default for Activation {
    fn default() -> Self {
        Activation {
            tau_a: 0.015,
            tau_d: 0.060,
            b: 0.1,
        }
    }
}

impl Activation {
    /// da/dt for excitation `e` and activation `a`.
    pub fn derivative<D: DualNum<Primitive = f64> + Copy>(&self, e: D, a: D) -> D {
        let f = ((e - a) * self.b).tanh() * 0.5;
        let g = a * 1.5 + 0.5;
        ((f + 0.5) / (g * self.tau_a) + g * (-f + 0.5) / self.tau_d) * (e - a)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn curve_anchor_points() {
        assert!((active_force_length(1.0f64) - 1.0).abs() < 1e-6);
        assert!((force_velocity(0.0f64) - 1.0).abs() < 1e-12);
        assert!(force_velocity(-1.0f64).abs() < 1e-9);
        assert!((force_velocity(1.0f64) - 1.794).abs() < 1e-3);
        assert!(passive_force_length(0.2f64).abs() < 1e-15);
        assert!((passive_force_length(1.6f64) - 1.0).abs() < 1e-12);
    }

    /// The Taylor step of [`univariate`] against the curves' own arithmetic on the same
    /// numbers: a 3-direction second-order dual whose argument has a nonzero second part (a
    /// fibre length that is itself a curved function of the slots), a hyper-dual, a
    /// first-order vector dual and a third-order dual (which takes the direct path).
    #[test]
    fn the_taylor_step_equals_the_curves_arithmetic() {
        use num_dual::{Dual2SVec64, Dual3_64, DualSVec64, HyperDual64};
        type Curve<D> = (fn(D) -> D, fn(D) -> D);
        fn close(a: f64, b: f64) -> bool {
            (a - b).abs() <= 1e-12 * (1.0 + b.abs())
        }
        fn curves<D: DualNum<Primitive = f64> + Copy>() -> [Curve<D>; 3] {
            [
                (active_force_length, active_force_length_of),
                (force_velocity, force_velocity_of),
                (passive_force_length, passive_force_length_of),
            ]
        }
        for x0 in [0.45, 0.93, 1.0, 1.37] {
            let s: [Dual2SVec64<3>; 3] =
                std::array::from_fn(|k| Dual2SVec64::from_re(0.3 * k as f64 + 0.2).derivative(k));
            // curved in the slots (second parts nonzero), with the value x0
            let g = (s[0] * s[1]).sin() + s[2] * s[2];
            let x = g - g.re + x0;
            for (fast, slow) in curves::<Dual2SVec64<3>>() {
                let (a, b) = (fast(x), slow(x));
                assert!(close(a.re, b.re));
                let (g1, g2) = (
                    a.v1.unwrap_generic(nalgebra::U1, nalgebra::Const::<3>),
                    b.v1.unwrap_generic(nalgebra::U1, nalgebra::Const::<3>),
                );
                let (h1, h2) = (
                    a.v2.unwrap_generic(nalgebra::Const::<3>, nalgebra::Const::<3>),
                    b.v2.unwrap_generic(nalgebra::Const::<3>, nalgebra::Const::<3>),
                );
                for i in 0..3 {
                    assert!(close(g1[i], g2[i]), "gradient {i} at {x0}");
                    for j in 0..3 {
                        assert!(close(h1[(i, j)], h2[(i, j)]), "Hessian ({i}, {j}) at {x0}");
                    }
                }
                assert!(h2.norm() > 1e-6, "a Hessian to compare at {x0}");
            }
            let hd = HyperDual64::new(x0, 0.7, -1.3, 0.4);
            for (fast, slow) in curves::<HyperDual64>() {
                let (a, b) = (fast(hd), slow(hd));
                assert!(close(a.re, b.re) && close(a.eps1, b.eps1) && close(a.eps2, b.eps2));
                assert!(
                    close(a.eps1eps2, b.eps1eps2),
                    "{} against {}",
                    a.eps1eps2,
                    b.eps1eps2
                );
            }
            let dv = DualSVec64::<2>::from_re(x0).derivative(1) * 1.5;
            for (fast, slow) in curves::<DualSVec64<2>>() {
                let (a, b) = (fast(dv), slow(dv));
                let (e1, e2) = (
                    a.eps.unwrap_generic(nalgebra::Const::<2>, nalgebra::U1),
                    b.eps.unwrap_generic(nalgebra::Const::<2>, nalgebra::U1),
                );
                assert!(close(a.re, b.re) && close(e1[0], e2[0]) && close(e1[1], e2[1]));
            }
            let d3 = Dual3_64::new(x0, 1.0, 0.0, 0.0);
            for (fast, slow) in curves::<Dual3_64>() {
                let (a, b) = (fast(d3), slow(d3));
                assert_eq!((a.re, a.v1, a.v2, a.v3), (b.re, b.v1, b.v2, b.v3));
            }
        }
    }

    #[test]
    fn activation_is_at_rest_when_e_equals_a() {
        let act = Activation::default();
        for a in [0.0, 0.3, 1.0] {
            assert_eq!(act.derivative(a, a), 0.0);
        }
        // rising faster than falling
        assert!(act.derivative(1.0, 0.0) > -act.derivative(0.0, 1.0));
        let f = 0.5 * 0.1f64.tanh();
        let expected = (f + 0.5) / (0.5 * 0.015) + 0.5 * (0.5 - f) / 0.06;
        assert!((act.derivative(1.0, 0.0) - expected).abs() < 1e-9);
    }
}
