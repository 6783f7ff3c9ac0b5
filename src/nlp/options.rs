//! Typed Ipopt options.

use super::NlpError;
use serde::{Deserialize, Serialize};

/// Exact or limited-memory (L-BFGS) Hessian.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HessianMode {
    /// The NLP's exact Hessian of the Lagrangian (default).
    #[default]
    Exact,
    /// Ipopt's quasi-Newton approximation; the NLP's Hessian is never called.
    LimitedMemory,
}

/// Ipopt's own NLP scaling (`nlp_scaling_method`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ScalingMethod {
    /// Ipopt's gradient-based scaling (Ipopt's default).
    #[default]
    GradientBased,
    /// No scaling by Ipopt.
    None,
    /// The NLP's own factors ([`super::Nlp::scaling`]); gradient-based if it has none.
    User,
}

/// Linear solvers. Only MUMPS works with Debian's Ipopt: the HSL solvers are absent, and asking
/// for `ma97` makes Ipopt 3.11 kill the whole process, so nothing else is accepted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LinearSolver {
    /// MUMPS (sequential), Debian's build.
    #[default]
    Mumps,
}

impl std::str::FromStr for LinearSolver {
    type Err = NlpError;
    fn from_str(s: &str) -> Result<Self, NlpError> {
        match s.to_ascii_lowercase().as_str() {
            "mumps" => Ok(LinearSolver::Mumps),
            other => Err(NlpError::InvalidOption(format!(
                "linear_solver '{other}' is not available with Debian's Ipopt; only 'mumps' is"
            ))),
        }
    }
}

/// Ipopt settings. Defaults are listed per field.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IpoptOptions {
    /// Convergence tolerance (`tol`). Default 1e-8.
    pub tolerance: f64,
    /// Acceptable tolerance (`acceptable_tol`). Default: Ipopt's (1e-6).
    pub acceptable_tolerance: Option<f64>,
    /// Constraint violation tolerance (`constr_viol_tol`). Default: Ipopt's (1e-4).
    pub constraint_tolerance: Option<f64>,
    /// Iteration limit (`max_iter`). Default 3000.
    pub max_iterations: usize,
    /// Wall-clock limit in seconds, checked once per iteration. Default none.
    pub max_wall_time: Option<f64>,
    /// Ipopt's own print level, 0..=12. Default 0 (silent).
    pub print_level: i32,
    /// Exact or limited-memory Hessian. Default exact.
    pub hessian: HessianMode,
    /// Start from the multipliers the NLP provides (`warm_start_init_point`). Default false.
    pub warm_start: bool,
    /// Ipopt's NLP scaling. Default gradient-based.
    pub scaling: ScalingMethod,
    /// Linear solver. Default (and only choice) MUMPS.
    pub linear_solver: LinearSolver,
    /// Initial barrier parameter (`mu_init`). Default: Ipopt's (0.1), 1e-6 with warm start.
    pub mu_init: Option<f64>,
    /// How far Ipopt pushes the starting point into the interior (`bound_push` and
    /// `bound_frac`). Default: Ipopt's (0.01); small values keep a good guess where it is.
    pub bound_push: Option<f64>,
    /// Run Ipopt's derivative checker first: "first-order" or "second-order". Default none.
    pub derivative_test: Option<String>,
    /// Write Ipopt's output to this file at `file_print_level` (default 5).
    pub output_file: Option<std::path::PathBuf>,
    /// Print level for `output_file`. Default 5.
    pub file_print_level: i32,
}

impl Default for IpoptOptions {
    fn default() -> Self {
        IpoptOptions {
            tolerance: 1e-8,
            acceptable_tolerance: None,
            constraint_tolerance: None,
            max_iterations: 3000,
            max_wall_time: None,
            print_level: 0,
            hessian: HessianMode::Exact,
            warm_start: false,
            scaling: ScalingMethod::GradientBased,
            linear_solver: LinearSolver::Mumps,
            mu_init: None,
            bound_push: None,
            derivative_test: None,
            output_file: None,
            file_print_level: 5,
        }
    }
}

/// One option as Ipopt takes it.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum OptValue {
    Num(f64),
    Int(i32),
    Str(String),
}

impl IpoptOptions {
    /// Checks values that Ipopt would reject late or not at all.
    pub fn validate(&self) -> Result<(), NlpError> {
        let bad = |m: String| Err(NlpError::InvalidOption(m));
        if !(self.tolerance.is_finite() && self.tolerance > 0.0) {
            return bad(format!(
                "tolerance must be positive, got {}",
                self.tolerance
            ));
        }
        if let Some(t) = self.acceptable_tolerance {
            if !(t.is_finite() && t > 0.0) {
                return bad(format!("acceptable_tolerance must be positive, got {t}"));
            }
        }
        if let Some(t) = self.constraint_tolerance {
            if !(t.is_finite() && t > 0.0) {
                return bad(format!("constraint_tolerance must be positive, got {t}"));
            }
        }
        if let Some(t) = self.max_wall_time {
            if t.is_nan() || t <= 0.0 {
                return bad(format!("max_wall_time must be positive, got {t}"));
            }
        }
        if !(0..=12).contains(&self.print_level) {
            return bad(format!(
                "print_level must be in 0..=12, got {}",
                self.print_level
            ));
        }
        if let Some(d) = &self.derivative_test {
            if !matches!(
                d.as_str(),
                "first-order" | "second-order" | "only-second-order"
            ) {
                return bad(format!(
                    "derivative_test must be first-order or second-order, got '{d}'"
                ));
            }
        }
        if let Some(b) = self.bound_push {
            if b.is_nan() || b <= 0.0 {
                return bad(format!("bound_push must be positive, got {b}"));
            }
        }
        if self.max_iterations > i32::MAX as usize {
            return bad("max_iterations is too large".into());
        }
        Ok(())
    }

    /// The options as Ipopt keywords.
    pub(crate) fn to_ipopt(&self) -> Vec<(&'static str, OptValue)> {
        use OptValue::*;
        let mut v = vec![
            ("tol", Num(self.tolerance)),
            ("max_iter", Int(self.max_iterations as i32)),
            ("print_level", Int(self.print_level)),
            ("sb", Str("yes".into())),
            ("linear_solver", Str("mumps".into())),
            (
                "hessian_approximation",
                Str(match self.hessian {
                    HessianMode::Exact => "exact".into(),
                    HessianMode::LimitedMemory => "limited-memory".into(),
                }),
            ),
            (
                "nlp_scaling_method",
                Str(match self.scaling {
                    ScalingMethod::GradientBased => "gradient-based".into(),
                    ScalingMethod::None => "none".into(),
                    ScalingMethod::User => "user-scaling".into(),
                }),
            ),
        ];
        if let Some(t) = self.acceptable_tolerance {
            v.push(("acceptable_tol", Num(t)));
        }
        if let Some(t) = self.constraint_tolerance {
            v.push(("constr_viol_tol", Num(t)));
        }
        if self.warm_start {
            v.push(("warm_start_init_point", Str("yes".into())));
            v.push(("warm_start_bound_push", Num(1e-9)));
            v.push(("warm_start_bound_frac", Num(1e-9)));
            v.push(("warm_start_slack_bound_push", Num(1e-9)));
            v.push(("warm_start_slack_bound_frac", Num(1e-9)));
            v.push(("warm_start_mult_bound_push", Num(1e-9)));
            v.push(("mu_init", Num(self.mu_init.unwrap_or(1e-6))));
        } else if let Some(mu) = self.mu_init {
            v.push(("mu_init", Num(mu)));
        }
        if let Some(b) = self.bound_push {
            v.push(("bound_push", Num(b)));
            v.push(("bound_frac", Num(b.min(0.5))));
        }
        if let Some(d) = &self.derivative_test {
            v.push(("derivative_test", Str(d.clone())));
            v.push(("derivative_test_tol", Num(1e-5)));
            v.push(("derivative_test_perturbation", Num(1e-7)));
        }
        v
    }
}
