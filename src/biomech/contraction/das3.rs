//! `das3`: the DAS3 real-time Hill model (Chadwick et al. 2014, the `das3_mex_template.c` of
//! the DAS3 repository, constants in `model_constants.csv`): state s = L_ce cos(p) / L_ce,opt
//! (the projected contractile length, pennation by constant width), active force–length
//! F1 = exp(−((L̃ce − 1)/0.56)²), Hill force–velocity F2 with A = 0.25 and an eccentric
//! branch up to gmax = 1.5 (C¹ at zero velocity), parallel element F3 = k₁x + kPEE x² above
//! `pee_slack` (kPEE = 1/0.56²), series element F4 quadratic above the tendon slack length
//! with strain 0.04 at Fmax, 10 N/m linear terms in both, and 0.001 damping F5. Its implicit
//! contraction dynamics is the force imbalance f = F4 − (a F1 F2 + F3) cos p − F5 = 0 (Fmax
//! units). Its rigid-tendon form takes s = (L − L_slack)/L_ce,opt and drops F4 and F5.

use super::Contraction;
use crate::biomech::shoulder::Element;
use num_dual::DualNum;

/// DAS3's model (compliant tendon, CE length state).
#[derive(Debug, Clone, Copy)]
pub struct Das3;

/// DAS3 constants shared by every element (`model_constants.csv`).
const WIDTH: f64 = 0.56;
const GMAX: f64 = 1.5;
const HILL_A: f64 = 0.25;
const UMAX: f64 = 0.04;
const KREL: f64 = 1.0;
const LINEAR: f64 = 10.0; // N/m
const DAMPING: f64 = 0.001; // Fmax per L_ce,opt/s

/// The DAS3 force terms at one instant (Fmax units unless noted).
#[derive(Debug, Clone, Copy)]
pub struct Das3Forces<D> {
    /// Force imbalance f (zero on the contraction dynamics).
    pub imbalance: D,
    /// Series-element (tendon = line) force, N.
    pub force: D,
    /// Normalised CE length L̃ce.
    pub fiber_length: D,
    /// cos of the pennation angle.
    pub cos_pennation: D,
}

impl Element {
    fn das3_ce<D: DualNum<Primitive = f64> + Copy>(&self, s: D) -> (D, D) {
        if self.pennation < 0.01 {
            (s, D::one())
        } else {
            let b = self.pennation.sin();
            let l = (s * s + b * b).sqrt();
            (l, s / l)
        }
    }

    fn das3_f2<D: DualNum<Primitive = f64> + Copy>(&self, v: D) -> D {
        let vmax = self.vmax;
        if v.re() < 0.0 {
            (v + vmax) / (-v / HILL_A + vmax)
        } else {
            let c3 = vmax * HILL_A * (GMAX - 1.0) / (HILL_A + 1.0);
            (v * GMAX + c3) / (v + c3)
        }
    }

    fn das3_f3<D: DualNum<Primitive = f64> + Copy>(&self, lce: D) -> D {
        let k1 = LINEAR / self.max_isometric_force * self.optimal_fiber_length;
        let x = lce - self.pee_slack;
        let kpee = KREL / (WIDTH * WIDTH);
        if x.re() > 0.0 {
            x * k1 + x * x * kpee
        } else {
            x * k1
        }
    }

    /// DAS3's contraction dynamics at activation `a`, state `s` (L_ce cos p / L_ce,opt), its
    /// rate `sdot` (1/s) and path length `length` (m).
    pub fn das3<D: DualNum<Primitive = f64> + Copy>(
        &self,
        a: D,
        s: D,
        sdot: D,
        length: D,
    ) -> Das3Forces<D> {
        let (lce, cosp) = self.das3_ce(s);
        let x = (lce - 1.0) / WIDTH;
        let f1 = (-(x * x)).exp();
        let f2 = self.das3_f2(sdot * cosp);
        let f3 = self.das3_f3(lce);
        let slack = self.tendon_slack_length;
        let ksee = 1.0 / (UMAX * UMAX * slack * slack);
        let e = length - s * self.optimal_fiber_length - slack;
        let k1 = LINEAR / self.max_isometric_force;
        let f4 = if e.re() > 0.0 {
            e * k1 + e * e * ksee
        } else {
            e * k1
        };
        let f5 = sdot * DAMPING;
        Das3Forces {
            imbalance: f4 - (a * f1 * f2 + f3) * cosp - f5,
            force: f4 * self.max_isometric_force,
            fiber_length: lce,
            cos_pennation: cosp,
        }
    }

    /// The isometric DAS3 state (ṡ = 0) at activation `a` and path length `length`: the root
    /// of the force imbalance in s, by bisection safeguarded Newton (the imbalance falls
    /// monotonically in s). Returns (s, line force N).
    pub fn das3_isometric(&self, a: f64, length: f64) -> (f64, f64) {
        let l0 = self.optimal_fiber_length;
        let f = |s: f64| {
            let d = self.das3(
                num_dual::Dual64::from(a),
                num_dual::Dual64::new(s, 1.0),
                num_dual::Dual64::from(0.0),
                num_dual::Dual64::from(length),
            );
            (d.imbalance.re, d.imbalance.eps)
        };
        // bracket: the tendon is slack at s_hi (imbalance < 0), strongly stretched at s_lo
        let mut hi = ((length - self.tendon_slack_length) / l0).max(0.05) + 0.5;
        let mut lo = 0.01;
        while f(hi).0 > 0.0 && hi < 100.0 {
            hi *= 2.0;
        }
        while f(lo).0 < 0.0 && lo > 1e-9 {
            lo *= 0.5;
        }
        let mut s = 0.5 * (lo + hi);
        for _ in 0..100 {
            let (v, d) = f(s);
            if v.abs() < 1e-13 {
                break;
            }
            if v > 0.0 {
                lo = s;
            } else {
                hi = s;
            }
            let newton = s - v / d;
            s = if d < 0.0 && newton > lo && newton < hi {
                newton
            } else {
                0.5 * (lo + hi)
            };
            if hi - lo < 1e-15 {
                break;
            }
        }
        let d = self.das3(a, s, 0.0, length);
        (s, d.force)
    }
}

impl Contraction for Das3 {
    fn line_force<D: DualNum<Primitive = f64> + Copy>(
        &self,
        e: &Element,
        a: D,
        length: D,
        velocity: D,
    ) -> D {
        let l0 = e.optimal_fiber_length;
        let s = (length - e.tendon_slack_length) / l0;
        let (lce, cosp) = e.das3_ce(s);
        let x = (lce - 1.0) / WIDTH;
        let f1 = (-(x * x)).exp();
        let f2 = e.das3_f2(velocity / l0 * cosp);
        let f3 = e.das3_f3(lce);
        (a * f1 * f2 + f3) * cosp * e.max_isometric_force
    }
}

#[cfg(test)]
mod tests {
    use crate::biomech::shoulder::muscles::test_element as element;

    #[test]
    fn das3_isometric_is_a_root_and_matches_the_closed_form_at_full_activation() {
        for pen in [0.0, 0.3] {
            let e = element(pen);
            // at L = slack + l0 cos p0 with a = 1 the CE is near optimal; the root is exact
            let length = 0.05 + 0.1 * pen.cos() + 0.002;
            let (s, f) = e.das3_isometric(1.0, length);
            let d = e.das3(1.0, s, 0.0, length);
            assert!(d.imbalance.abs() < 1e-10, "imbalance {}", d.imbalance);
            // tendon force from its own law
            let ext = length - s * 0.1 - 0.05;
            let ksee = 1.0 / (0.04f64 * 0.04 * 0.05 * 0.05);
            let f4 = 10.0 / 500.0 * ext + ksee * ext * ext;
            assert!((f - 500.0 * f4).abs() < 1e-9 * f.abs().max(1.0));
            // the force is below Fmax·cos p and above zero
            assert!(f > 0.0 && f < 500.0 * 1.01, "force {f}");
        }
    }

    #[test]
    fn das3_force_velocity_is_c1_at_zero_and_bounded() {
        let e = element(0.0);
        let h = 1e-7;
        let left = (e.das3_f2(0.0f64) - e.das3_f2(-h)) / h;
        let right = (e.das3_f2(h) - e.das3_f2(0.0f64)) / h;
        assert!((e.das3_f2(0.0f64) - 1.0).abs() < 1e-15);
        assert!((left - right).abs() < 1e-5 * left, "{left} vs {right}");
        assert!((left - 5.0 / 10.0).abs() < 1e-5); // (1 + 1/A)/vmax
        assert!(e.das3_f2(-10.0f64).abs() < 1e-12); // zero at −vmax
        assert!((e.das3_f2(1e6f64) - 1.5).abs() < 1e-3); // gmax
    }
}
