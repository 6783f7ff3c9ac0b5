//! The record of a forward re-simulation of a solution (`ocp solve --verify`), as plain data:
//! the integrator settings, the work done and the deviations. The integrators that fill it are
//! in the `simulate` module, which re-exports these types.

use serde::{Deserialize, Serialize};

/// The integration method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Explicit Euler, fixed step (order 1).
    Euler,
    /// Classical Runge–Kutta, fixed step (order 4).
    Rk4,
    /// Dormand–Prince 5(4), adaptive (order 5).
    Rk45,
    /// Radau IIA, 3 stages, implicit (order 5), for stiff models.
    Radau,
}

/// Integrator settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Options {
    /// The method.
    pub method: Method,
    /// The step (fixed-step methods, or `adaptive: false`), or the first step (adaptive).
    pub step: f64,
    /// Adaptive step control (Rk45 and Radau only).
    pub adaptive: bool,
    /// Relative tolerance of the error control.
    pub rtol: f64,
    /// Absolute tolerance of the error control.
    pub atol: f64,
    /// Most steps (accepted and rejected).
    pub max_steps: usize,
}

/// Work counters of a run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Stats {
    /// Accepted steps.
    pub steps: usize,
    /// Rejected steps (error too large, or Newton failed).
    pub rejected: usize,
    /// Evaluations of f.
    pub rhs_evals: usize,
    /// Evaluations of the Jacobian.
    pub jacobian_evals: usize,
    /// Numeric LU factorisations.
    pub lu_factorizations: usize,
    /// Newton iterations.
    pub newton_iterations: usize,
}

/// The largest deviation of one state.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct StateDeviation {
    /// State.
    pub state: String,
    /// max |x_sim − x_col|.
    pub max_abs: f64,
    /// Where.
    pub at_time: f64,
}

/// What `ocp solve --verify` adds to the summary: each phase re-simulated from its
/// collocation start with the solution's own controls.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Verification {
    /// Integrator settings.
    pub options: Options,
    /// Per phase: the state that deviated most, and every state's largest deviation.
    pub phases: Vec<PhaseVerification>,
    /// Work of the integrator.
    pub stats: Stats,
    /// Wall time (s).
    pub time_s: f64,
}

/// The deviations of one phase.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PhaseVerification {
    /// Phase.
    pub phase: String,
    /// The largest deviation over the states.
    pub worst: StateDeviation,
    /// Every state's largest deviation.
    pub states: Vec<StateDeviation>,
}
