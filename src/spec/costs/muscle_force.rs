//! `type: muscle_force`: ∫ Σ F_i over a phase's muscles (the ΣF criterion of the
//! load-sharing seed, made dynamic).

use super::{Integrand, IntegrandTerm, TermError, TermPhase};
use serde::{Deserialize, Serialize};

/// ∫ Σ_i F_i (N) over the listed muscles (default: all) of a model phase (every model
/// phase if `phase` is absent).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MuscleForce {
    /// Phase name.
    #[serde(default)]
    pub phase: Option<String>,
    /// Muscle names (`*` wildcards).
    #[serde(default)]
    pub muscles: Option<Vec<String>>,
}

impl IntegrandTerm for MuscleForce {
    fn phase(&self) -> Option<&str> {
        self.phase.as_deref()
    }

    fn integrand(&self, ph: &TermPhase<'_>) -> Result<Integrand, TermError> {
        let src: Vec<String> = ph
            .muscles(self.muscles.as_deref())?
            .iter()
            .map(|m| format!("F_{}", m.name))
            .collect();
        Ok(Integrand {
            src: src.join(" + "),
            field: "",
            // a damped fibre can push while it shortens
            nonnegative: false,
        })
    }
}
