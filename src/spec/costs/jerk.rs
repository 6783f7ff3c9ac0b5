//! `type: jerk`: ∫ Σ (d u̇_q/dt)² over a phase's coordinates (smoothness, as the minimum-jerk
//! criterion).

use super::{Integrand, IntegrandTerm, TermError, TermPhase};
use serde::{Deserialize, Serialize};

/// ∫ Σ_q jerk_q² over the listed coordinates (default: all) of a model phase (every model
/// phase if `phase` is absent), jerk_q = `jerk_<q>`, the forward dynamics' u̇_q differentiated
/// along the motion (it needs activation dynamics: ȧ = f(e, a) is part of that motion).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Jerk {
    /// Phase name.
    #[serde(default)]
    pub phase: Option<String>,
    /// Coordinate names (`*` wildcards).
    #[serde(default)]
    pub coordinates: Option<Vec<String>>,
}

impl IntegrandTerm for Jerk {
    fn phase(&self) -> Option<&str> {
        self.phase.as_deref()
    }

    fn integrand(&self, ph: &TermPhase<'_>) -> Result<Integrand, TermError> {
        let coords = ph.chosen_coordinates(self.coordinates.as_deref())?;
        if !ph.activation_dynamics && !ph.muscles.is_empty() {
            return Err((
                String::new(),
                format!(
                    "phase '{}': the jerk needs activation dynamics (its model's activations \
                     are its excitations, whose rate of change the problem does not know)",
                    ph.name
                ),
            ));
        }
        if !ph.tree {
            return Err((
                String::new(),
                format!("phase '{}': only tree models compute the jerk", ph.name),
            ));
        }
        let src: Vec<String> = coords.iter().map(|q| format!("jerk_{q}^2")).collect();
        Ok(Integrand {
            src: src.join(" + "),
            field: "",
            nonnegative: true,
        })
    }
}
