//! `type: torque`: ∫ Σ (τ_q / τ_max)² over a phase's coordinates, τ_q the muscles'
//! generalised force `tau_<q>`.

use super::{check_positive, Integrand, IntegrandTerm, TermError, TermPhase};
use serde::{Deserialize, Serialize};

/// ∫ Σ_q (τ_q / τ_max)² over the listed coordinates (default: all) of a model phase (every
/// model phase if `phase` is absent), τ_q = −Σ_i F_i ∂l_i/∂q (N·m, or N for a translation).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Torque {
    /// Phase name.
    #[serde(default)]
    pub phase: Option<String>,
    /// Coordinate names (`*` wildcards).
    #[serde(default)]
    pub coordinates: Option<Vec<String>>,
    /// The normalisation τ_max (default 100 N·m).
    #[serde(default)]
    pub max_torque: Option<f64>,
}

impl IntegrandTerm for Torque {
    fn phase(&self) -> Option<&str> {
        self.phase.as_deref()
    }

    fn integrand(&self, ph: &TermPhase<'_>) -> Result<Integrand, TermError> {
        let coords = ph.chosen_coordinates(self.coordinates.as_deref())?;
        let t = check_positive("max_torque", "the maximum torque", self.max_torque.unwrap_or(100.0))?;
        let src: Vec<String> = coords.iter().map(|q| format!("(tau_{q}/{t:e})^2")).collect();
        Ok(Integrand {
            src: src.join(" + "),
            field: "",
            nonnegative: true,
        })
    }
}
