//! `type: acceleration`: ∫ Σ u̇_q² over a phase's coordinates (smoothness).

use super::{Integrand, IntegrandTerm, TermError, TermPhase};
use serde::{Deserialize, Serialize};

/// ∫ Σ_q u̇_q² over the listed coordinates (default: all) of a model phase (every model
/// phase if `phase` is absent): the acceleration controls `udot_<q>` with implicit dynamics,
/// the forward dynamics' u̇ otherwise.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Acceleration {
    /// Phase name.
    #[serde(default)]
    pub phase: Option<String>,
    /// Coordinate names (`*` wildcards).
    #[serde(default)]
    pub coordinates: Option<Vec<String>>,
}

impl IntegrandTerm for Acceleration {
    fn phase(&self) -> Option<&str> {
        self.phase.as_deref()
    }

    fn integrand(&self, ph: &TermPhase<'_>) -> Result<Integrand, TermError> {
        let coords = ph.chosen_coordinates(self.coordinates.as_deref())?;
        let src: Vec<String> = coords.iter().map(|q| format!("udot_{q}^2")).collect();
        Ok(Integrand {
            src: src.join(" + "),
            field: "",
            nonnegative: true,
        })
    }
}
