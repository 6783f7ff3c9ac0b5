//! `type: activation`: ∫ Σ a_i^p over a phase's muscles (p = 2 by default; p = 3 is the
//! fatigue-like criterion of the load-sharing seed).

use super::{check_exponent, power, Integrand, IntegrandTerm, TermError, TermPhase};
use serde::{Deserialize, Serialize};

/// ∫ Σ_i a_i^p over the listed muscles (default: all) of a model phase (every model phase
/// if `phase` is absent). Without activation dynamics a_i is the excitation.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Activation {
    /// Phase name.
    #[serde(default)]
    pub phase: Option<String>,
    /// Muscle names (`*` wildcards).
    #[serde(default)]
    pub muscles: Option<Vec<String>>,
    /// The exponent p (default 2).
    #[serde(default)]
    pub exponent: Option<f64>,
}

impl IntegrandTerm for Activation {
    fn phase(&self) -> Option<&str> {
        self.phase.as_deref()
    }

    fn integrand(&self, ph: &TermPhase<'_>) -> Result<Integrand, TermError> {
        let p = check_exponent(self.exponent.unwrap_or(2.0))?;
        let src: Vec<String> = ph
            .muscles(self.muscles.as_deref())?
            .iter()
            .map(|m| power(&m.activation, p))
            .collect();
        Ok(Integrand {
            src: src.join(" + "),
            field: "",
            nonnegative: true,
        })
    }
}
