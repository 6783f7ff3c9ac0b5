//! `type: metabolic`: ∫ Ė dt, the muscles' metabolic power of Umberger (2010) as OpenSim's
//! `Umberger2010MuscleMetabolicsProbe` computes it (its defaults), with its switches smoothed
//! so that the NLP stays twice differentiable.
//!
//! Per muscle i (rates in W/kg of muscle mass m_i = ρ (F0_i / σ) l0_i, ρ = 1059.7 kg/m³,
//! σ = 0.25 MPa; slow-twitch ratio r; aerobic factor S = 1.5; v̂ the fibre velocity in
//! l0/s, V its maximum, lengthening positive):
//!
//! * A = e when e > a, else (e + a)/2;
//! * activation–maintenance heat Ḣ_AM = S A^0.6 (128 (1 − r) + 25), times 0.4 + 0.6 f_L when
//!   l̃_M > 1;
//! * shortening heat, v̂ ≤ 0: Ḣ_S = S A² (r min(100, −α_s v̂) − α_f v̂ (1 − r)), α_s = 250/V,
//!   α_f = 153/V; v̂ > 0: Ḣ_S = 4 S A α_s v̂; times f_L when l̃_M > 1;
//! * work rate Ẇ = −F_active v / m_i (negative work included);
//! * Ḣ_S is raised so that Ḣ_AM + Ḣ_S + Ẇ ≥ 0, and the heat Ḣ_AM + Ḣ_S is at least 1 W/kg;
//! * Ė = Σ_i m_i (heat_i + Ẇ_i), plus the basal rate 1.2 W/kg × body mass.
//!
//! Smoothing: a branch at x = 0 is blended by ½(1 + tanh(x/δ)) (δ = 0.1 l0/s for the
//! velocity, 0.01 for l̃_M − 1; both branches agree at the switch); max/min by `smooth_max`
//! /`smooth_min` (ε = 1e-3); A^0.6 as (A² + ε²)^0.3 (ε = 1e-4). OpenSim's default Bhargava recruitment (an
//! excitation-dependent r) is left out: r is constant.

use super::{Integrand, IntegrandTerm, TermError, TermMuscle, TermPhase};
use serde::{Deserialize, Serialize};

/// ∫ Ė dt (J) over the listed muscles (default: all) of a model phase (every model phase if
/// `phase` is absent): Umberger (2010), see the module documentation.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Metabolic {
    /// Phase name.
    #[serde(default)]
    pub phase: Option<String>,
    /// Muscle names (`*` wildcards).
    #[serde(default)]
    pub muscles: Option<Vec<String>>,
    /// Ratio of slow-twitch fibres, every muscle (default 0.5).
    #[serde(default)]
    pub slow_twitch_ratio: Option<f64>,
    /// Whether the basal rate 1.2 W/kg × body mass is added (default true, as OpenSim).
    #[serde(default)]
    pub basal: Option<bool>,
}

/// Umberger's constants and the smoothing widths.
pub struct UmbergerConstants {
    /// Muscle density (kg/m³).
    pub density: f64,
    /// Specific tension (Pa).
    pub specific_tension: f64,
    /// Aerobic factor S.
    pub aerobic: f64,
    /// Basal rate (W/kg of body mass).
    pub basal: f64,
    /// Width δ of the tanh step between shortening and lengthening (l0/s).
    pub step_velocity: f64,
    /// Width δ of the tanh step at l̃_M = 1.
    pub step_length: f64,
    /// ε of the smoothed max/min.
    pub eps: f64,
    /// ε of A^0.6 ≈ (A² + ε²)^0.3 (small enough that the idle heat stays below the 1 W/kg
    /// floor: 0.65 W/kg at A = 0).
    pub eps_activation: f64,
}

/// OpenSim's defaults and our smoothing.
pub const UMBERGER: UmbergerConstants = UmbergerConstants {
    density: 1059.7,
    specific_tension: 0.25e6,
    aerobic: 1.5,
    basal: 1.2,
    step_velocity: 0.1,
    step_length: 0.01,
    eps: 1e-3,
    eps_activation: 1e-4,
};

/// Muscle mass (kg): ρ (F0 / σ) l0.
pub fn muscle_mass(m: &TermMuscle) -> f64 {
    UMBERGER.density * m.max_isometric_force / UMBERGER.specific_tension * m.optimal_fiber_length
}

/// Ė of one muscle (W) as an expression over its outputs and controls: `e_<m>`, its
/// activation, `lM_<m>`, `vM_<m>`, `fl_<m>`, `Fact_<m>`.
pub fn muscle_rate(m: &TermMuscle, r: f64) -> String {
    let c = &UMBERGER;
    let n = &m.name;
    let (e, a) = (format!("e_{n}"), m.activation.clone());
    let v_l0 = m.max_contraction_velocity / m.optimal_fiber_length; // V (l0/s)
    let mass = muscle_mass(m);
    let step = |x: &str, d: f64| format!("(0.5 + 0.5*tanh(({x})/{d:e}))");
    // A = (e + a)/2 + max(e − a, 0)/2
    let act = format!(
        "(0.5*({e} + {a}) + 0.5*smooth_max({e} - {a}, 0, {:e}))",
        c.eps
    );
    let long = step(&format!("lM_{n} - 1"), c.step_length);
    // length factors: 1 − H(l̃ − 1)(1 − g) with g = 0.4 + 0.6 f_L (maintenance), f_L (shortening)
    let am_len = format!("(1 - {long}*0.6*(1 - fl_{n}))");
    let s_len = format!("(1 - {long}*(1 - fl_{n}))");
    let am = format!(
        "{:e}*(({act})^2 + {:e})^0.3*{am_len}",
        c.aerobic * (128.0 * (1.0 - r) + 25.0),
        c.eps_activation * c.eps_activation
    );
    let vhat = format!("(vM_{n}*{v_l0:e})");
    let (alpha_s, alpha_f) = (250.0 / v_l0, 153.0 / v_l0);
    let shortening = format!(
        "{act}^2*({r:e}*smooth_min(100, -{alpha_s:e}*{vhat}, {eps:e}) - {k:e}*{vhat})",
        eps = c.eps,
        k = alpha_f * (1.0 - r)
    );
    let lengthening = format!("{act}*{:e}*{vhat}", 4.0 * alpha_s);
    let on = step(&vhat, c.step_velocity);
    let sdot = format!(
        "{:e}*((1 - {on})*{shortening} + {on}*{lengthening})*{s_len}",
        c.aerobic
    );
    // Ẇ per kg: −F_active v / m, v = ṽ v_max (m/s)
    let w = format!("(-Fact_{n}*vM_{n}*{:e})", m.max_contraction_velocity / mass);
    // forbid negative total power, then at least 1 W/kg of heat
    let raw = format!("({am} + {sdot})");
    let heat = format!(
        "smooth_max({raw} + smooth_max(-({raw} + {w}), 0, {eps:e}), 1, {eps:e})",
        eps = c.eps
    );
    format!("{mass:e}*({heat} + {w})")
}

impl IntegrandTerm for Metabolic {
    fn phase(&self) -> Option<&str> {
        self.phase.as_deref()
    }

    fn integrand(&self, ph: &TermPhase<'_>) -> Result<Integrand, TermError> {
        let r = self.slow_twitch_ratio.unwrap_or(0.5);
        if !(0.0..=1.0).contains(&r) {
            return Err((
                ".slow_twitch_ratio".into(),
                format!("the slow-twitch ratio must be within [0, 1], not {r}"),
            ));
        }
        let muscles = ph.muscles(self.muscles.as_deref())?;
        if muscles.iter().any(|m| m.max_contraction_velocity <= 0.0) {
            return Err((
                String::new(),
                format!(
                    "phase '{}': the metabolic model needs fibre lengths and velocities, \
                     which only tree models compute",
                    ph.name
                ),
            ));
        }
        let mut terms: Vec<String> = muscles.iter().map(|m| muscle_rate(m, r)).collect();
        if self.basal.unwrap_or(true) {
            terms.push(format!(
                "{:e}",
                UMBERGER.basal * ph.body_mass
            ));
        }
        Ok(Integrand {
            src: terms.join(" + "),
            field: "",
            nonnegative: true,
        })
    }
}
