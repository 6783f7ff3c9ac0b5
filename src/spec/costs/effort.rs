//! `type: effort`: ∫ Σ u² over a phase's controls (and optionally states).

use super::{expand_names, Integrand, IntegrandTerm, TermError, TermPhase};
use serde::{Deserialize, Serialize};

/// ∫ Σ u² over the phase (all phases if `phase` is absent), over the listed controls
/// (default: every control, i.e. the muscle excitations of a model phase).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Effort {
    /// Phase name.
    #[serde(default)]
    pub phase: Option<String>,
    /// Control names (a trailing `*` matches every name with that prefix, e.g. `e_*`).
    #[serde(default)]
    pub controls: Option<Vec<String>>,
    /// State names whose squares are added too (e.g. `[a_*]` for Σ a²). When `states` is
    /// given and `controls` is not, only the states count.
    #[serde(default)]
    pub states: Option<Vec<String>>,
}

impl IntegrandTerm for Effort {
    fn phase(&self) -> Option<&str> {
        self.phase.as_deref()
    }

    /// Σ v² over its controls (by default the muscle excitations of a model phase, every
    /// control otherwise) and states.
    fn integrand(&self, ph: &TermPhase<'_>) -> Result<Integrand, TermError> {
        let phase_name = ph.name;
        let names: Vec<&str> = ph.controls.iter().map(|c| c.name.as_str()).collect();
        let mut list: Vec<String> = match &self.controls {
            Some(w) => expand_names(w, &names),
            None if self.states.is_some() => Vec::new(),
            // in a model phase: the muscle excitations (not the implicit udot_*)
            None => ph
                .controls
                .iter()
                .filter(|c| !ph.model || c.name.starts_with("e_"))
                .map(|c| c.name.clone())
                .collect(),
        };
        for (k, n) in list.iter().enumerate() {
            if !names.contains(&n.as_str()) {
                return Err((
                    format!(".controls[{k}]"),
                    format!("phase '{phase_name}' has no control '{n}'"),
                ));
            }
        }
        if let Some(w) = &self.states {
            let names: Vec<&str> = ph.states.iter().map(|s| s.name.as_str()).collect();
            let more = expand_names(w, &names);
            for (k, n) in more.iter().enumerate() {
                if !names.contains(&n.as_str()) {
                    return Err((
                        format!(".states[{k}]"),
                        format!("phase '{phase_name}' has no state '{n}'"),
                    ));
                }
            }
            list.extend(more);
        }
        if list.is_empty() {
            return Err((
                String::new(),
                format!("phase '{phase_name}' has no controls for an effort cost"),
            ));
        }
        let src: Vec<String> = list.iter().map(|n| format!("{n}^2")).collect();
        Ok(Integrand {
            src: src.join(" + "),
            field: "",
            nonnegative: true,
        })
    }
}
