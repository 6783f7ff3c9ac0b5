//! `type: stress`: ∫ Σ (F_i / PCSA_i)^p over a phase's muscles, with PCSA_i = F0_i / σ.

use super::{check_positive, check_exponent, power, Integrand, IntegrandTerm, TermError, TermPhase};
use serde::{Deserialize, Serialize};

/// ∫ Σ_i (F_i / PCSA_i)^p, stress in MPa, over the listed muscles (default: all) of a model
/// phase (every model phase if `phase` is absent). PCSA_i = F0_i / σ with σ the specific
/// tension (MPa, default 0.25), so F_i / PCSA_i = σ F_i / F0_i.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Stress {
    /// Phase name.
    #[serde(default)]
    pub phase: Option<String>,
    /// Muscle names (`*` wildcards).
    #[serde(default)]
    pub muscles: Option<Vec<String>>,
    /// The exponent p (default 2).
    #[serde(default)]
    pub exponent: Option<f64>,
    /// The specific tension σ (MPa, default 0.25).
    #[serde(default)]
    pub specific_tension: Option<f64>,
}

/// The default specific tension (MPa).
pub const DEFAULT_SPECIFIC_TENSION: f64 = 0.25;

impl IntegrandTerm for Stress {
    fn phase(&self) -> Option<&str> {
        self.phase.as_deref()
    }

    fn integrand(&self, ph: &TermPhase<'_>) -> Result<Integrand, TermError> {
        let p = check_exponent(self.exponent.unwrap_or(2.0))?;
        let sigma = check_positive(
            "specific_tension",
            "the specific tension (MPa)",
            self.specific_tension.unwrap_or(DEFAULT_SPECIFIC_TENSION),
        )?;
        let src: Vec<String> = ph
            .muscles(self.muscles.as_deref())?
            .iter()
            .map(|m| {
                let k = sigma / m.max_isometric_force;
                power(&format!("({k:e}*F_{})", m.name), p)
            })
            .collect();
        Ok(Integrand {
            src: src.join(" + "),
            field: "",
            nonnegative: p == 2.0,
        })
    }
}
