//! Bhargava, Pandy & Anderson (2004), as OpenSim's `Bhargava2004SmoothedMuscleMetabolics`
//! (Moco's metabolic model) computes it with its defaults and `use_smoothing` on (tanh
//! smoothing, negative work included, heat at least 1 W/kg of muscle), except that the total
//! is not held at 0 or above unless `forbid_negative_total_power` asks (see
//! [`super::Options`]).
//!
//! Per muscle, in W, m its mass, r the slow-twitch ratio, v the fibre velocity (m/s,
//! lengthening positive):
//!
//! * recruitment: e_s = r sin(π e/2), e_f = (1 − r)(1 − cos(π e/2));
//! * activation heat Ȧ = m (40 e_s + 133 e_f);
//! * maintenance heat Ṁ = m g(l̃_M) (74 e_s + 111 e_f), g piecewise linear through
//!   (0, 0.5), (0.5, 0.5), (1, 1), (1.5, 0) and 0 beyond;
//! * shortening heat Ṡ = −α v with α = 0.25 (F_active + F_passive) while shortening, 0 while
//!   lengthening;
//! * work rate Ẇ = −F_active v;
//! * (with `forbid_negative_total_power`) Ṡ is raised so that Ȧ + Ṁ + Ṡ + Ẇ ≥ 0;
//! * the heat Ȧ + Ṁ + Ṡ is at least 1 W/kg × m;
//! * Ė = heat + Ẇ.
//!
//! Smoothing as OpenSim's: a switch at x = 0 is ½ (1 + tanh(b x)) with b = 10 (velocity in
//! m/s), and max(x, 0) is x · ½ (1 + tanh(x/δ)); the clamps' δ is wider than OpenSim's
//! (see [`super::CLAMP_WIDTH`]). OpenSim keeps g piecewise
//! linear, whose corners are kinks in the gradient; here each corner is rounded by the same
//! ramp over δ = 0.02 l0 (g is exact a few δ from a corner).

use super::{clamped_heat, muscle_mass, ramp, step, Options};
use crate::spec::costs::TermMuscle;

/// The smoothing widths of the Bhargava model.
pub struct Smoothing {
    /// δ = 1/b of the switch at v = 0 (m/s).
    pub velocity: f64,
    /// δ of the corners of g(l̃_M).
    pub length: f64,
}

/// OpenSim's defaults (b = 10), and the corners of g rounded over 0.02.
pub const SMOOTHING: Smoothing = Smoothing {
    velocity: 0.1,
    length: 0.02,
};

impl Smoothing {
    /// Every width times `k`.
    pub fn scaled(&self, k: f64) -> Smoothing {
        Smoothing {
            velocity: self.velocity * k,
            length: self.length * k,
        }
    }
}

/// Ė of one muscle (W) as an expression over its excitation `e_<m>` and its outputs `lM_<m>`,
/// `vM_<m>`, `Fact_<m>`, `Fpas_<m>`; `o.smoothing` scales every
/// width of [`SMOOTHING`].
pub fn rate(m: &TermMuscle, o: &Options) -> String {
    let c = SMOOTHING.scaled(o.smoothing);
    let r = o.slow_twitch_ratio;
    let n = &m.name;
    let mass = muscle_mass(m);
    let half_pi = std::f64::consts::FRAC_PI_2;
    let slow = format!("{r:e}*sin({half_pi:e}*e_{n})");
    let fast = format!("{:e}*(1 - cos({half_pi:e}*e_{n}))", 1.0 - r);
    let activation = format!("{mass:e}*(40*{slow} + 133*{fast})");
    let l = format!("lM_{n}");
    let g = format!(
        "(0.5 + {} - 3*{} + 2*{})",
        ramp(&format!("{l} - 0.5"), c.length),
        ramp(&format!("{l} - 1"), c.length),
        ramp(&format!("{l} - 1.5"), c.length)
    );
    let maintenance = format!("{mass:e}*{g}*(74*{slow} + 111*{fast})");
    let v = format!("(vM_{n}*{:e})", m.max_contraction_velocity);
    let shortening = format!(
        "(-0.25*(Fact_{n} + Fpas_{n})*(1 - {})*{v})",
        step(&v, c.velocity)
    );
    let w = format!("(-Fact_{n}*{v})");
    let raw = format!("({activation} + {maintenance} + {shortening})");
    let heat = clamped_heat(&raw, &w, mass, o);
    format!("({heat} + {w})")
}
