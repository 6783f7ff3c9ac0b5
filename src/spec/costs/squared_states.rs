//! `type: squared_states`: ∫ Σ x² over a phase's states (a toy term that shows a new cost
//! term is one file plus one registry line).

use super::{expand_names, Integrand, IntegrandTerm, TermError, TermPhase};
use serde::{Deserialize, Serialize};

/// ∫ Σ x² over the listed states (default: every state) of a phase (every phase if `phase`
/// is absent).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SquaredStates {
    /// Phase name.
    #[serde(default)]
    pub phase: Option<String>,
    /// State names (a trailing `*` matches every name with that prefix).
    #[serde(default)]
    pub states: Option<Vec<String>>,
}

impl IntegrandTerm for SquaredStates {
    fn phase(&self) -> Option<&str> {
        self.phase.as_deref()
    }

    fn integrand(&self, ph: &TermPhase<'_>) -> Result<Integrand, TermError> {
        let names: Vec<&str> = ph.states.iter().map(|s| s.name.as_str()).collect();
        let list = match &self.states {
            Some(w) => expand_names(w, &names),
            None => names.iter().map(|n| n.to_string()).collect(),
        };
        for (k, n) in list.iter().enumerate() {
            if !names.contains(&n.as_str()) {
                let msg = format!("phase '{}' has no state '{n}'", ph.name);
                return Err((format!(".states[{k}]"), msg));
            }
        }
        if list.is_empty() {
            return Err((String::new(), format!("phase '{}' has no states", ph.name)));
        }
        let src: Vec<String> = list.iter().map(|n| format!("{n}^2")).collect();
        Ok(Integrand {
            src: src.join(" + "),
            field: "",
            nonnegative: true,
        })
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    /// The optimal objective of a small problem with cost term `cost`.
    fn objective(cost: &str) -> f64 {
        let src = format!(
            "name: m\nphases:\n  - t0: 0\n    tf: 1\n    states:\n      - {{name: x, initial: 1}}\n      \
             - {{name: v, initial: 0}}\n    controls:\n      - {{name: u, lower: -5, upper: 5}}\n    \
             dynamics:\n      x: v\n      v: u\nobjective:\n  costs:\n    - {cost}\n    \
             - {{name: u, type: effort, controls: [u], weight: 0.1}}\n"
        );
        let file = crate::spec::parse_str(&src, Path::new("toy.yaml")).expect("parses");
        let p = crate::problem::resolve(&file).expect("resolves");
        crate::driver::solve(&p, None).expect("solves").1.objective
    }

    #[test]
    fn squared_states_equals_effort_over_the_states() {
        let toy = objective("{name: x2, type: squared_states, states: [x, v]}");
        let effort = objective("{name: x2, type: effort, states: [x, v]}");
        assert!(toy > 0.0);
        assert_eq!(toy, effort);
    }
}
