//! `type: metabolic`: ∫ Ė dt, the muscles' metabolic power, by Umberger (2010) as OpenSim's
//! `Umberger2010MuscleMetabolicsProbe` computes it, or by Bhargava (2004) as OpenSim's
//! `Bhargava2004SmoothedMuscleMetabolics` (Moco's) computes it, each with OpenSim's defaults.
//! Their switches are smoothed so that the NLP stays twice differentiable; the formulas and
//! the smoothing are in [`umberger`] and [`bhargava`].
//!
//! Both read the muscle's outputs `lM_` (l̃_M), `vM_` (ṽ_M = v/v_max), `fl_` (f_L), `Fact_`
//! and, for Bhargava, `Fpas_`, its excitation `e_` and its activation. The muscle mass is
//! OpenSim's, ρ (F0 / σ) l0 with ρ = 1059.7 kg/m³ and σ = 0.25 MPa. The basal rate
//! 1.2 W/kg × body mass is added once per phase (as OpenSim's probes do; `basal: false` leaves
//! it out).

pub mod bhargava;
pub mod umberger;

use super::{Integrand, IntegrandTerm, TermError, TermMuscle, TermPhase};
use serde::{Deserialize, Serialize};

/// The muscle energy model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EnergyModel {
    /// Umberger, Gerritsen & Martin (2003), Umberger (2010).
    #[default]
    Umberger2010,
    /// Bhargava, Pandy & Anderson (2004).
    Bhargava2004,
}

/// ∫ Ė dt (J) over the listed muscles (default: all) of a model phase (every model phase if
/// `phase` is absent).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Metabolic {
    /// Phase name.
    #[serde(default)]
    pub phase: Option<String>,
    /// Muscle names (`*` wildcards).
    #[serde(default)]
    pub muscles: Option<Vec<String>>,
    /// `umberger2010` (default) or `bhargava2004`.
    #[serde(default)]
    pub model: EnergyModel,
    /// Ratio of slow-twitch fibres, every muscle (default 0.5, OpenSim's).
    #[serde(default)]
    pub slow_twitch_ratio: Option<f64>,
    /// Whether the basal rate 1.2 W/kg × body mass is added (default true, as OpenSim).
    #[serde(default)]
    pub basal: Option<bool>,
    /// A factor on every smoothing width of the model (default 1): larger is easier for the
    /// solver and further from the published model.
    #[serde(default)]
    pub smoothing: Option<f64>,
    /// OpenSim's `forbid_negative_total_power` (default false here, true in OpenSim): the
    /// shortening heat is raised so that a muscle's total rate is never negative. The clamp
    /// is a kink wherever eccentric work exceeds the heat (the squat's vasti on the way
    /// down), and Ipopt did not converge with it in 600 iterations on the squat at any width
    /// we tried (up to 10× the other smoothing widths).
    #[serde(default)]
    pub forbid_negative_total_power: Option<bool>,
    /// OpenSim's `enforce_minimum_heat_rate_per_muscle` (default true): a muscle's heat rate
    /// is at least 1 W/kg.
    #[serde(default)]
    pub minimum_heat_rate: Option<bool>,
}

/// What a muscle's rate expression is built with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    /// Ratio of slow-twitch fibres r.
    pub slow_twitch_ratio: f64,
    /// The factor on every smoothing width.
    pub smoothing: f64,
    /// Whether the total rate is held at 0 or above.
    pub forbid_negative_total_power: bool,
    /// Whether the heat rate is at least 1 W/kg.
    pub minimum_heat_rate: bool,
}

impl Default for Options {
    /// OpenSim's defaults, but the total rate may be negative (see
    /// [`Metabolic::forbid_negative_total_power`]).
    fn default() -> Options {
        Options {
            slow_twitch_ratio: 0.5,
            smoothing: 1.0,
            forbid_negative_total_power: false,
            minimum_heat_rate: true,
        }
    }
}

/// Muscle density ρ (kg/m³), OpenSim's default.
pub const DENSITY: f64 = 1059.7;
/// Specific tension σ (Pa), OpenSim's default.
pub const SPECIFIC_TENSION: f64 = 0.25e6;
/// Basal rate (W/kg of body mass), OpenSim's default.
pub const BASAL: f64 = 1.2;

/// Muscle mass (kg): ρ (F0 / σ) l0.
pub fn muscle_mass(m: &TermMuscle) -> f64 {
    DENSITY * m.max_isometric_force / SPECIFIC_TENSION * m.optimal_fiber_length
}

/// The smoothed unit step ½ (1 + tanh(x/δ)) as an expression.
pub(crate) fn step(x: &str, width: f64) -> String {
    format!("(0.5 + 0.5*tanh(({x})/{width:e}))")
}

/// The smoothed ramp max(x, 0) ≈ x · step(x, δ) as an expression (OpenSim's smoothed
/// conditional: exact at x = 0 and far from it, at least −0.28 δ in between).
pub(crate) fn ramp(x: &str, width: f64) -> String {
    format!("(({x})*{})", step(x, width))
}

/// The width of the two clamps as a fraction of the heat floor (1 W/kg): 0.5 W/kg times the
/// smoothing factor. OpenSim's smoothed Bhargava model uses 0.1 W per muscle, which leaves a
/// kink (from slope 0 to the full heat slope) exactly where idle muscles' optimal
/// excitations sit, and Ipopt crawls there: the squat with Bhargava's model took 600+
/// iterations at 0.1 W, 66 at this width (46 without the floor).
pub const CLAMP_WIDTH: f64 = 0.5;

/// The heat rate `raw` (an expression) raised so that `raw + work` is not negative, then at
/// least `floor` (the 1 W/kg floor in the expression's unit), as `o` asks; both clamps
/// smoothed over [`CLAMP_WIDTH`] × floor × the smoothing factor (an idle muscle's heat is
/// 3.6 % below the floor).
pub(crate) fn clamped_heat(raw: &str, work: &str, floor: f64, o: &Options) -> String {
    let w = CLAMP_WIDTH * floor * o.smoothing;
    let raised = if o.forbid_negative_total_power {
        format!("({raw} + {})", ramp(&format!("-({raw} + {work})"), w))
    } else {
        raw.to_string()
    };
    if o.minimum_heat_rate {
        format!("({floor:e} + {})", ramp(&format!("{raised} - {floor:e}"), w))
    } else {
        raised
    }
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
        if !ph.tree {
            return Err((
                String::new(),
                format!(
                    "phase '{}': the metabolic models need fibre lengths and velocities, \
                     which only tree models compute",
                    ph.name
                ),
            ));
        }
        let rate = match self.model {
            EnergyModel::Umberger2010 => umberger::rate,
            EnergyModel::Bhargava2004 => bhargava::rate,
        };
        let d = Options::default();
        let o = Options {
            slow_twitch_ratio: r,
            smoothing: match self.smoothing {
                Some(k) => super::check_positive("smoothing", "the smoothing factor", k)?,
                None => d.smoothing,
            },
            forbid_negative_total_power: self
                .forbid_negative_total_power
                .unwrap_or(d.forbid_negative_total_power),
            minimum_heat_rate: self.minimum_heat_rate.unwrap_or(d.minimum_heat_rate),
        };
        let mut terms: Vec<String> = muscles.iter().map(|m| rate(m, &o)).collect();
        if self.basal.unwrap_or(true) {
            terms.push(format!("{:e}", BASAL * ph.body_mass));
        }
        Ok(Integrand {
            src: terms.join(" + "),
            field: "",
            nonnegative: true,
        })
    }
}
