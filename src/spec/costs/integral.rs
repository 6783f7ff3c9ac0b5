//! `type: integral`: the integral of an expression over one phase.

use super::{Integrand, IntegrandTerm, TermError, TermPhase};
use serde::{Deserialize, Serialize};

/// ∫ integrand dt over a phase.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Integral {
    /// Phase name.
    pub phase: String,
    /// Integrand.
    pub integrand: String,
}

impl IntegrandTerm for Integral {
    fn phase(&self) -> Option<&str> {
        Some(&self.phase)
    }

    fn integrand(&self, _: &TermPhase<'_>) -> Result<Integrand, TermError> {
        Ok(Integrand {
            src: self.integrand.clone(),
            field: ".integrand",
            nonnegative: false,
        })
    }
}
