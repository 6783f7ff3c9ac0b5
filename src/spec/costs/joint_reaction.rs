//! `type: joint_reaction`: ∫ Σ (|R_j| / s)² over named joints (Moco's joint-reaction goal).

use super::{check_positive, Integrand, IntegrandTerm, TermError, TermPhase};
use serde::{Deserialize, Serialize};

/// ∫ Σ_j (|R_j| / s)² over the listed joints (default: all) of a model phase (every model
/// phase if `phase` is absent): R_j the force the parent exerts on the joint's child body,
/// muscles pressing across it included; s the normalisation (N, default: body weight).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointReaction {
    /// Phase name.
    #[serde(default)]
    pub phase: Option<String>,
    /// Joint names (`*` wildcards).
    #[serde(default)]
    pub joints: Option<Vec<String>>,
    /// The normalisation s (N, default: the model's body weight).
    #[serde(default)]
    pub scale: Option<f64>,
}

impl IntegrandTerm for JointReaction {
    fn phase(&self) -> Option<&str> {
        self.phase.as_deref()
    }

    fn integrand(&self, ph: &TermPhase<'_>) -> Result<Integrand, TermError> {
        let joints = ph.chosen(self.joints.as_deref(), &ph.joints, "joints", "joint")?;
        let s = check_positive("scale", "the scale (N)", self.scale.unwrap_or(ph.body_weight))?;
        // |R|² from its components (the magnitude's square root would be singular at 0)
        let z = |j: &str| {
            if ph.planar {
                String::new()
            } else {
                format!(" + R_{j}_z^2")
            }
        };
        let src: Vec<String> = joints
            .iter()
            .map(|j| format!("(R_{j}_x^2 + R_{j}_y^2{})/{:e}", z(j), s * s))
            .collect();
        Ok(Integrand {
            src: src.join(" + "),
            field: "",
            nonnegative: true,
        })
    }
}
