//! Umberger (2010), as OpenSim's `Umberger2010MuscleMetabolicsProbe` computes it with its
//! defaults (aerobic factor S = 1.5, negative work included, heat at least 1 W/kg; a constant
//! slow-twitch ratio r), except that the total is not held at 0 or above unless
//! `forbid_negative_total_power` asks (see [`super::Options`]).
//!
//! Per muscle, rates in W per kg of muscle mass m, v̂ the fibre velocity in l0/s (lengthening
//! positive), V = v_max / l0:
//!
//! * A = e when e > a, else (e + a)/2;
//! * activation–maintenance heat Ḣ_AM = S A^0.6 (128 (1 − r) + 25), times 0.4 + 0.6 f_L when
//!   l̃_M > 1;
//! * shortening heat, v̂ ≤ 0: Ḣ_S = S A² (r min(100, −α_s v̂) − α_f v̂ (1 − r)) with
//!   α_s = 250/V and α_f = 153/V; v̂ > 0: Ḣ_S = 4 S A α_s v̂; times f_L when l̃_M > 1;
//! * work rate Ẇ = −F_active v / m (negative work included);
//! * (with `forbid_negative_total_power`) Ḣ_S is raised so that Ḣ_AM + Ḣ_S + Ẇ ≥ 0;
//! * the heat Ḣ_AM + Ḣ_S is at least 1 W/kg;
//! * Ė = m (heat + Ẇ).
//!
//! Smoothing (every switch is continuous, so a smoothed step only rounds a corner): the
//! branches at e = a, v̂ = 0 and l̃_M = 1 are blended by ½ (1 + tanh(x/δ)); max(x, 0) is
//! x · ½ (1 + tanh(x/δ)), exact at 0 and away from it; A^0.6 is A (A² + ε_A²)^−0.2, exact at
//! A = 0 (an idle muscle's heat is the 1 W/kg floor) with a finite slope there, 1.5 % low at
//! A = 0.01 and 0.1 % at A = 0.05. The widths are in [`SMOOTHING`].

use super::{clamped_heat, muscle_mass, ramp, step, Options};
use crate::spec::costs::TermMuscle;

/// The smoothing widths of the Umberger model.
pub struct Smoothing {
    /// δ of the switch at e = a (excitation units).
    pub excitation: f64,
    /// δ of the switch at v̂ = 0 (l0/s).
    pub velocity: f64,
    /// δ of the switch at l̃_M = 1.
    pub length: f64,
    /// δ of the 100 W/kg cap of the slow-twitch shortening heat (W/kg).
    pub cap: f64,
    /// ε_A of A^0.6 ≈ A (A² + ε_A²)^−0.2.
    pub activation: f64,
}

/// The widths used (`smoothing: 1`), chosen by iterations on the squat with the metabolic
/// term at weight 1e-3: a third of these did not converge in 600 iterations, these take 196.
pub const SMOOTHING: Smoothing = Smoothing {
    excitation: 0.03,
    velocity: 0.3,
    length: 0.06,
    cap: 3.0,
    activation: 3e-3,
};

impl Smoothing {
    /// Every width times `k`.
    pub fn scaled(&self, k: f64) -> Smoothing {
        Smoothing {
            excitation: self.excitation * k,
            velocity: self.velocity * k,
            length: self.length * k,
            cap: self.cap * k,
            activation: self.activation * k,
        }
    }
}

/// Ė of one muscle (W) as an expression over its excitation `e_<m>`, its activation and its
/// outputs `lM_<m>`, `vM_<m>`, `fl_<m>`, `Fact_<m>`; `o.smoothing` scales every
/// width of [`SMOOTHING`].
pub fn rate(m: &TermMuscle, o: &Options) -> String {
    let c = SMOOTHING.scaled(o.smoothing);
    let r = o.slow_twitch_ratio;
    let n = &m.name;
    let (e, a) = (format!("e_{n}"), m.activation.clone());
    let v_l0 = m.max_contraction_velocity / m.optimal_fiber_length; // V (l0/s)
    let mass = muscle_mass(m);
    let aerobic = 1.5;
    // A = (e + a)/2 + (e − a)/2 · H(e − a)
    let d = format!("({e} - {a})");
    let act = format!(
        "(0.5*({e} + {a}) + 0.5*{d}*{})",
        step(&d, c.excitation)
    );
    let long = step(&format!("lM_{n} - 1"), c.length);
    // length factors 1 − H(l̃ − 1)(1 − g): g = 0.4 + 0.6 f_L (maintenance), f_L (shortening)
    let am = format!(
        "{:e}*{act}*({act}^2 + {:e})^(-0.2)*(1 - {long}*0.6*(1 - fl_{n}))",
        aerobic * (128.0 * (1.0 - r) + 25.0),
        c.activation * c.activation
    );
    let vhat = format!("(vM_{n}*{v_l0:e})");
    let (alpha_s, alpha_f) = (250.0 / v_l0, 153.0 / v_l0);
    // min(100, −α_s v̂) = 100 − max(100 + α_s v̂, 0)
    let slow = format!(
        "(100 - {})",
        ramp(&format!("100 + {alpha_s:e}*{vhat}"), c.cap)
    );
    let shortening = format!(
        "{act}^2*({r:e}*{slow} - {k:e}*{vhat})",
        k = alpha_f * (1.0 - r)
    );
    let lengthening = format!("{act}*{:e}*{vhat}", 4.0 * alpha_s);
    let on = step(&vhat, c.velocity);
    let sdot = format!(
        "{aerobic:e}*((1 - {on})*{shortening} + {on}*{lengthening})*(1 - {long}*(1 - fl_{n}))"
    );
    // Ẇ per kg: −F_active v / m, v = ṽ v_max (m/s)
    let w = format!("(-Fact_{n}*vM_{n}*{:e})", m.max_contraction_velocity / mass);
    // raise the heat so that the total is not negative, then floor it at 1 W/kg
    let heat = clamped_heat(&format!("({am} + {sdot})"), &w, 1.0, o);
    format!("{mass:e}*({heat} + {w})")
}
