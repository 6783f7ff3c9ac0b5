//! The registry of integrand cost terms: terms whose objective is ∫ integrand dt over their
//! phases (all phases, or the one they name), each in its own file with its serde struct and
//! its [`IntegrandTerm`] implementation.
//!
//! A new term is its file here plus one line in the `cost_terms!` list at the end of this
//! file: the line declares the file's module and adds a variant `type: <module>` to
//! [`CostKind`] (in list order, after `expression`, before `data_fit` and `tracking`, which is
//! also the order of serde's "expected one of" listing), and `problem` resolves every
//! registered term the same way: a hidden integral of its integrand in each of its phases,
//! their sum in the objective, times the term's weight (applied to every term in one place,
//! `problem::endpoint`).

use super::{ControlSpec, NumExpr, StateSpec, TrackKind, TrackSpec, TrackedVars};
use indexmap::IndexMap;
use serde::{Deserialize, Serialize};

/// A phase as an integrand term sees it.
pub struct TermPhase<'a> {
    /// The phase's name.
    pub name: &'a str,
    /// Its effective states (a model's with the phase's overrides, or the phase's own).
    pub states: &'a [StateSpec],
    /// Its effective controls.
    pub controls: &'a [ControlSpec],
    /// Whether the phase is a model's (its controls are the muscle excitations `e_*` and the
    /// implicit dynamics' `udot_*`).
    pub model: bool,
    /// The model's muscles (empty without a model).
    pub muscles: Vec<TermMuscle>,
    /// The model's coordinates.
    pub coordinates: Vec<String>,
    /// The joints whose reactions `R_<joint>` the model computes.
    pub joints: Vec<String>,
    /// The model's body weight (N; 0 without a model).
    pub body_weight: f64,
    /// The model's body mass (kg; 0 without a model).
    pub body_mass: f64,
    /// Whether the model is planar (its joint reactions have no `_z` component).
    pub planar: bool,
    /// Whether the model is a tree model (its muscles have fibre lengths and velocities, and
    /// it has forward dynamics for `udot_`, `jerk_` and `R_`).
    pub tree: bool,
    /// Whether the model's activations are states with dynamics ȧ = f(e, a).
    pub activation_dynamics: bool,
}

/// A muscle as a cost term sees it.
#[derive(Debug, Clone, PartialEq)]
pub struct TermMuscle {
    /// Name (its outputs are `F_<name>`, `lM_<name>`, ...).
    pub name: String,
    /// The variable holding its activation (`a_<name>`, or `e_<name>` without activation
    /// dynamics).
    pub activation: String,
    /// Maximum isometric force F0 (N).
    pub max_isometric_force: f64,
    /// Optimal fibre length l0 (m).
    pub optimal_fiber_length: f64,
    /// Maximum contraction velocity (m/s); 0 when the model has no fibre outputs (the
    /// shoulder's elements).
    pub max_contraction_velocity: f64,
}

impl TermPhase<'_> {
    /// The muscles named by `list` (all when `None`; `*` wildcards), or the error at
    /// `.muscles[k]`.
    pub fn muscles(&self, list: Option<&[String]>) -> Result<Vec<&TermMuscle>, TermError> {
        if self.muscles.is_empty() {
            return Err((
                String::new(),
                format!("phase '{}' has no model muscles for this cost", self.name),
            ));
        }
        let Some(list) = list else {
            return Ok(self.muscles.iter().collect());
        };
        let names: Vec<&str> = self.muscles.iter().map(|m| m.name.as_str()).collect();
        expand_names(list, &names)
            .iter()
            .enumerate()
            .map(|(k, n)| {
                self.muscles.iter().find(|m| &m.name == n).ok_or_else(|| {
                    let hint = crate::spec::nearest(n, names.iter().copied())
                        .map(|s| format!("; did you mean `{s}`?"))
                        .unwrap_or_default();
                    (
                        format!(".muscles[{k}]"),
                        format!("phase '{}' has no muscle '{n}'{hint}", self.name),
                    )
                })
            })
            .collect()
    }

    /// The model coordinates chosen by `list` (all when `None`; `*` wildcards).
    pub fn chosen_coordinates(&self, list: Option<&[String]>) -> Result<Vec<&str>, TermError> {
        self.chosen(list, &self.coordinates, "coordinates", "coordinate")
    }

    /// The names among `all` chosen by `list` (all when `None`; `*` wildcards), or the
    /// error at `.{field}[k]` naming what they are (`what`).
    pub fn chosen<'n>(
        &self,
        list: Option<&[String]>,
        all: &'n [String],
        field: &str,
        what: &str,
    ) -> Result<Vec<&'n str>, TermError> {
        if all.is_empty() {
            return Err((
                String::new(),
                format!("phase '{}' has no model {what}s for this cost", self.name),
            ));
        }
        let Some(list) = list else {
            return Ok(all.iter().map(|s| s.as_str()).collect());
        };
        let names: Vec<&str> = all.iter().map(|s| s.as_str()).collect();
        expand_names(list, &names)
            .iter()
            .enumerate()
            .map(|(k, n)| {
                all.iter()
                    .find(|m| *m == n)
                    .map(|s| s.as_str())
                    .ok_or_else(|| {
                        let hint = crate::spec::nearest(n, names.iter().copied())
                            .map(|s| format!("; did you mean `{s}`?"))
                            .unwrap_or_default();
                        (
                            format!(".{field}[{k}]"),
                            format!("phase '{}' has no {what} '{n}'{hint}", self.name),
                        )
                    })
            })
            .collect()
    }
}

/// `x^p` written for an expression (`x^2`, or `x^3`, or `x^p` for another exponent).
pub fn power(x: &str, p: f64) -> String {
    if p == 1.0 {
        x.to_string()
    } else {
        format!("{x}^{p}")
    }
}

/// A setting that must be a positive number: `value`, or the error at `.{field}` naming it
/// (`what`, e.g. "the smoothing (W)").
pub fn check_positive(field: &str, what: &str, value: f64) -> Result<f64, TermError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err((
            format!(".{field}"),
            format!("{what} must be a positive number, not {value}"),
        ))
    }
}

/// An exponent must be positive and finite.
pub fn check_exponent(p: f64) -> Result<f64, TermError> {
    check_positive("exponent", "the exponent", p)
}

/// What a term integrates over one phase.
pub struct Integrand {
    /// The integrand, an expression over the phase's names.
    pub src: String,
    /// The field (relative to the term, e.g. `.integrand`, or empty for the term itself) that
    /// the expression's compile errors are located at.
    pub field: &'static str,
    /// Whether the integrand is never negative (its hidden integral is then bounded below by
    /// 0, which keeps the solver's iterates from trading a negative cost for infeasibility).
    pub nonnegative: bool,
}

/// An error of a term: the field relative to the term (e.g. `.controls[1]`, or empty for the
/// term itself) and the message.
pub type TermError = (String, String);

/// A cost term whose objective is the integral of an expression over its phases.
pub trait IntegrandTerm {
    /// The phase the term names; `None`: every phase.
    fn phase(&self) -> Option<&str>;
    /// The integrand over `phase`, one of the term's phases.
    fn integrand(&self, phase: &TermPhase<'_>) -> Result<Integrand, TermError>;
}

/// Names with a trailing `*` expanded to every name with that prefix (kept as written when
/// none matches, for the caller to report).
pub fn expand_names(list: &[String], names: &[&str]) -> Vec<String> {
    let mut out = Vec::new();
    for n in list {
        match n.strip_suffix('*') {
            Some(prefix) => {
                let m: Vec<String> = names
                    .iter()
                    .filter(|x| x.starts_with(prefix))
                    .map(|x| x.to_string())
                    .collect();
                if m.is_empty() {
                    out.push(n.clone());
                } else {
                    out.extend(m);
                }
            }
            None => out.push(n.clone()),
        }
    }
    out
}

/// Declares the integrand terms' modules and generates [`CostKind`] with one newtype variant
/// per term (`type: <module>` in the file) and [`CostKind::integrand_term`].
macro_rules! cost_terms {
    ($($variant:ident => $module:ident,)*) => {
        $(pub mod $module;)*

        /// Kinds of cost term (`type:` in the file).
        #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
        #[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
        pub enum CostKind {
            /// An endpoint expression (like `minimize`).
            Expression {
                /// The expression.
                expr: String,
            },
            $(
                #[doc = concat!("A `", stringify!($module), "` term: [`", stringify!($module),
                    "::", stringify!($variant), "`].")]
                $variant($module::$variant),
            )*
            /// The largest activation, bounded by an auxiliary parameter: [`minmax::Minmax`].
            Minmax(minmax::Minmax),
            /// Σ_j Σ_s (s(t_j) − y_{s,j})² at measurement times t_j of a data table, with the
            /// state interpolated by the collocation polynomial (fixed-time phases).
            DataFit {
                /// Phase name.
                phase: String,
                /// Data table name.
                data: String,
                /// Column with the measurement times.
                time: String,
                /// state name → data column.
                states: IndexMap<String, String>,
            },
            /// ∫ Σ_v ((r_v(t) − v) / s_v)² over a phase (every phase if `phase` is absent),
            /// where the reference r_v is a recorded signal after filtering and resampling
            /// (`kind: state`), its time derivative (`kind: speed`, tracked by the
            /// coordinate's speed in a model phase), or a recorded control (`kind: control`).
            Tracking {
                /// Phase name.
                #[serde(default)]
                phase: Option<String>,
                /// The recording (default: the top-level `track`).
                #[serde(default)]
                track: Option<TrackSpec>,
                /// `state` (default), `speed` or `control`.
                #[serde(default)]
                kind: TrackKind,
                /// The tracked variables: a list of names, or a map name → `{signal, scale}`
                /// (default: every signal of the recording's `columns`).
                #[serde(default)]
                states: Option<TrackedVars>,
                /// The normalisation s of every variable without its own (a number or a
                /// constant expression such as `pi/2`; default 1).
                #[serde(default)]
                scale: Option<NumExpr>,
                /// The RMS error above which a solve warns that the variable is not tracked,
                /// for every variable without its own: in the variable's units (a number, a
                /// constant expression, or degrees as `5deg`; `.inf` never warns). Default
                /// 5° for angles (`rad`), none for other units.
                #[serde(default)]
                warn_rms: Option<NumExpr>,
            },
        }

        impl CostKind {
            /// The term as an integrand term, if it is one of the registered.
            pub fn integrand_term(&self) -> Option<&dyn IntegrandTerm> {
                match self {
                    $(CostKind::$variant(t) => Some(t),)*
                    _ => None,
                }
            }
        }
    };
}

pub mod minmax;

// The registered integrand terms, in the order `type:`'s "expected one of" lists them.
cost_terms! {
    Integral => integral,
    Effort => effort,
    Activation => activation,
    MuscleForce => muscle_force,
    Stress => stress,
    MechanicalWork => mechanical_work,
    JointReaction => joint_reaction,
    Torque => torque,
    Acceleration => acceleration,
    Jerk => jerk,
    Metabolic => metabolic,
}
