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

// The registered integrand terms, in the order `type:`'s "expected one of" lists them.
cost_terms! {
    Integral => integral,
    Effort => effort,
}
