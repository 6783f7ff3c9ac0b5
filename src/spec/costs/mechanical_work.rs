//! `type: mechanical_work`: ∫ Σ |P_i| over a phase's muscles, |·| smoothed.

use super::{check_positive, Integrand, IntegrandTerm, TermError, TermPhase};
use serde::{Deserialize, Serialize};

/// ∫ Σ_i smooth_abs(P_i, ε) (W) over the listed muscles (default: all) of a model phase
/// (every model phase if `phase` is absent): the positive and negative work of the muscles,
/// with |x| smoothed to √(x² + ε²).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MechanicalWork {
    /// Phase name.
    #[serde(default)]
    pub phase: Option<String>,
    /// Muscle names (`*` wildcards).
    #[serde(default)]
    pub muscles: Option<Vec<String>>,
    /// The smoothing ε (W, default 1).
    #[serde(default)]
    pub smoothing: Option<f64>,
}

impl IntegrandTerm for MechanicalWork {
    fn phase(&self) -> Option<&str> {
        self.phase.as_deref()
    }

    fn integrand(&self, ph: &TermPhase<'_>) -> Result<Integrand, TermError> {
        let eps = check_positive("smoothing", "the smoothing (W)", self.smoothing.unwrap_or(1.0))?;
        let src: Vec<String> = ph
            .muscles(self.muscles.as_deref())?
            .iter()
            .map(|m| format!("smooth_abs(P_{}, {eps:e})", m.name))
            .collect();
        Ok(Integrand {
            src: src.join(" + "),
            field: "",
            nonnegative: true,
        })
    }
}
