//! `type: minmax`: the largest activation over a phase's muscles and times, minimised through
//! an auxiliary bound (the min-max criterion of the load-sharing seed, in an OCP).

use serde::{Deserialize, Serialize};

/// min s subject to a_i(t) ≤ s at every collocation point of its phases (every model phase
/// if `phase` is absent) for the listed muscles (default: all), with s ∈ [0, 1] a hidden
/// static parameter `minmax_<term name>`. Without activation dynamics a_i is the excitation.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Minmax {
    /// Phase name.
    #[serde(default)]
    pub phase: Option<String>,
    /// Muscle names (`*` wildcards).
    #[serde(default)]
    pub muscles: Option<Vec<String>>,
}
