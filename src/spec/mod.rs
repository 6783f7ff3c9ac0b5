//! The problem file: serde structs of the YAML, with defaults, `deny_unknown_fields` and errors
//! that name the file, line, column and field path.
//!
//! This is pure data, exactly what the user wrote. `problem::resolve` turns it into a
//! resolved problem (names to indices, expressions compiled).

pub mod build;
pub mod costs;
pub mod messages;

pub use crate::io::{read_limited, Locator, SpecError, MAX_FILE_SIZE};
pub use costs::CostKind;

use crate::nlp::HessianMode;
use indexmap::IndexMap;
use serde::de::{self, Deserializer, MapAccess, Visitor};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::{Path, PathBuf};

/// A lower/upper pair. In YAML: a number (fixed), or `{lower, upper}` where a missing or
/// `null` side is unbounded.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct Bounds {
    /// Lower bound (`None`: −∞).
    pub lower: Option<f64>,
    /// Upper bound (`None`: +∞).
    pub upper: Option<f64>,
    /// A guess, where the quantity has one (times, parameters, integrals).
    pub guess: Option<f64>,
}

impl Bounds {
    /// Both sides equal.
    pub fn fixed(v: f64) -> Bounds {
        Bounds {
            lower: Some(v),
            upper: Some(v),
            guess: None,
        }
    }
    /// Lower bound or −∞.
    pub fn lo(&self) -> f64 {
        self.lower.unwrap_or(f64::NEG_INFINITY)
    }
    /// Upper bound or +∞.
    pub fn hi(&self) -> f64 {
        self.upper.unwrap_or(f64::INFINITY)
    }
    /// The fixed value, if lower == upper.
    pub fn fixed_value(&self) -> Option<f64> {
        match (self.lower, self.upper) {
            (Some(a), Some(b)) if a == b => Some(a),
            _ => None,
        }
    }
}

impl<'de> Deserialize<'de> for Bounds {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Bounds, D::Error> {
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct Range {
            #[serde(default)]
            lower: Option<f64>,
            #[serde(default)]
            upper: Option<f64>,
            #[serde(default)]
            guess: Option<f64>,
        }
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Bounds;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a number (fixed value) or a map {lower, upper}")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<Bounds, E> {
                Ok(Bounds::fixed(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<Bounds, E> {
                Ok(Bounds::fixed(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<Bounds, E> {
                Ok(Bounds::fixed(v as f64))
            }
            fn visit_unit<E: de::Error>(self) -> Result<Bounds, E> {
                Ok(Bounds::default())
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<Bounds, A::Error> {
                let r = Range::deserialize(de::value::MapAccessDeserializer::new(map))?;
                Ok(Bounds {
                    lower: r.lower,
                    upper: r.upper,
                    guess: r.guess,
                })
            }
        }
        d.deserialize_any(V)
    }
}

/// A guess for a state or control: a constant, or values spread uniformly over the phase
/// (two values: linear from the first to the second).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum GuessSpec {
    /// The same value everywhere.
    Constant(f64),
    /// Values at uniformly spaced times across the phase, linearly interpolated.
    Profile(Vec<f64>),
}

/// The whole problem file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProblemSpec {
    /// Problem name.
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: Option<String>,
    /// A published optimum, used by tests and shown in reports.
    #[serde(default)]
    pub reference: Option<ReferenceSpec>,
    /// Named numbers usable in every expression.
    #[serde(default)]
    pub constants: IndexMap<String, f64>,
    /// Named data tables (inline columns or a CSV/.mot/.sto file relative to the problem file).
    #[serde(default)]
    pub data: IndexMap<String, DataSpec>,
    /// Static parameters (decision variables constant in time, shared by all phases).
    #[serde(default)]
    pub parameters: Vec<ParameterSpec>,
    /// The phases, in time order.
    pub phases: Vec<PhaseSpec>,
    /// Boundary constraints between any phases.
    #[serde(default)]
    pub events: Vec<EventSpec>,
    /// Continuity between phases.
    #[serde(default)]
    pub linkage: Vec<LinkageSpec>,
    /// Named expressions of endpoint values (`p1.final(x)`, times, integrals, parameters,
    /// constants), usable in events and the objective by name.
    #[serde(default)]
    pub aux: IndexMap<String, String>,
    /// What to minimise or maximise.
    pub objective: ObjectiveSpec,
    /// Ipopt settings.
    #[serde(default)]
    pub solver: SolverSpec,
    /// Default mesh of every phase.
    #[serde(default)]
    pub mesh: MeshSpec,
    /// Variable and constraint scaling.
    #[serde(default)]
    pub scaling: ScalingSpec,
    /// A musculoskeletal model whose dynamics the phases use.
    #[serde(default)]
    pub model: Option<ModelUseSpec>,
    /// Where the initial guess comes from (default: the per-variable guesses).
    #[serde(default)]
    pub guess: Option<GuessFileSpec>,
    /// The recording that `tracking` cost terms without their own `track` follow.
    #[serde(default)]
    pub track: Option<TrackSpec>,
}

/// Where the initial guess comes from: `{method: ifdo}` (default for model problems: the IFDO
/// inverse path along a minimum-jerk motion through the boundary and via postures),
/// `{method: linear}` (the per-variable guesses), or `{file: ...}`: a `solution.csv` of an
/// earlier solve (its `phase` column assigns rows to phases), or any CSV/.sto/.mot with a `time`
/// column; columns named like a state or control are interpolated linearly in time onto the
/// mesh, others are ignored.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GuessFileSpec {
    /// The file, relative to the problem file.
    #[serde(default)]
    pub file: Option<PathBuf>,
    /// `ifdo` or `linear` (default: `ifdo` for model problems without a file, else `linear`).
    #[serde(default)]
    pub method: Option<GuessMethod>,
}

/// See [`GuessFileSpec::method`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GuessMethod {
    /// The IFDO inverse path (model problems).
    Ifdo,
    /// Linear between boundary values / the per-variable guesses.
    Linear,
}

/// Activation dynamics constants (of a model file, or a problem's override).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActivationSpec {
    /// Activation time constant (s).
    pub tau_a: f64,
    /// Deactivation time constant (s).
    pub tau_d: f64,
    /// Smoothing constant.
    #[serde(default = "default_activation_b")]
    pub b: f64,
}

fn default_activation_b() -> f64 {
    0.1
}

/// The model of a problem and the settings the problem changes on it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelUseSpec {
    /// The model file, relative to the problem file.
    pub file: PathBuf,
    /// Multiplies every body mass and inertia (default 1).
    #[serde(default)]
    pub mass_scale: Option<f64>,
    /// Replaces the model's activation time constants.
    #[serde(default)]
    pub activation: Option<ActivationSpec>,
    /// How the skeletal dynamics enter the NLP: `implicit` (default: joint accelerations
    /// `udot_<q>` become controls and M(q)·u̇ + h(q, u) = Σ Q_i(q, u, a_i) is a constraint at
    /// every collocation point; no mass-matrix inverse inside the muscle terms) or `explicit`
    /// (u̇ = M⁻¹(Q − h) in the defects).
    #[serde(default)]
    pub dynamics: ModelDynamicsSpec,
    /// Tree models: whether the muscles have activation dynamics (default true: states
    /// `a_<muscle>` with ȧ = f(e, a)). `false` is OpenSim Moco's `ModOpIgnoreActivationDynamics`:
    /// no activation states, the excitation controls `e_<muscle>` are the activations.
    #[serde(default)]
    pub activation_dynamics: Option<bool>,
    /// Shoulder models: reserve actuators, the moment (N·m) of a reserve control `r_<q>` at 1
    /// (default: none).
    #[serde(default)]
    pub reserve: Option<f64>,
    /// Whether the muscles' passive fibre forces act. Tree models (the squat): every muscle
    /// on or off (default: as the model file says per muscle, `passive_fiber_force`, itself
    /// default true); "no passive fibre force" is a common sensitivity. Shoulder models: the
    /// elements' parallel-element forces (default false, as in the shoulder's inverse path).
    #[serde(default)]
    pub passive_muscle_forces: Option<bool>,
    /// Shoulder models: the subject's body mass (kg) for forces in % body weight (default 75;
    /// DAS3 models the arm only).
    #[serde(default)]
    pub body_mass_kg: Option<f64>,
    /// Shoulder models: keep the GH joint force (controls `GH_n`, `GH_ap`, `GH_si`) inside
    /// the glenoid stability cone at every collocation point (default true, as the inverse
    /// path does).
    #[serde(default)]
    pub gh_stability: Option<bool>,
    /// Multiplies every muscle's maximum isometric force (default 1).
    #[serde(default)]
    pub max_isometric_force_scale: Option<f64>,
    /// Every muscle's active force–length curve width scale (default 1: the published curve).
    #[serde(default)]
    pub active_force_width_scale: Option<f64>,
    /// Every muscle's fibre damping: F0 · d · ṽ along the fibre (default: the model's; an
    /// OpenSim Millard muscle's `fiber_damping`, 0 for our model files).
    #[serde(default)]
    pub fiber_damping: Option<f64>,
    /// How muscle paths pass their wrap objects: `exact` (default: the shortest path over
    /// each, smooth, moment arms = −∂l/∂q) or `opensim` (OpenSim 4.6's tangent points, length
    /// and moment arms, artefacts included: to reproduce OpenSim's and Moco's numbers).
    #[serde(default)]
    pub wrapping: Option<WrappingSpec>,
    /// OpenSim models: coordinates locked at values (rad, or m for translations); their
    /// joints become fixed.
    #[serde(default)]
    pub lock: Option<std::collections::BTreeMap<String, f64>>,
    /// OpenSim models: lock every coordinate whose joint axes leave the sagittal (x-y) plane,
    /// at its default value.
    #[serde(default)]
    pub sagittal: Option<bool>,
    /// OpenSim models: the muscles kept, by name with `*` wildcards (default: all).
    #[serde(default)]
    pub muscles: Option<Vec<String>>,
    /// OpenSim models: re-root the tree at this body, welded to the ground where the default
    /// posture puts it (e.g. `calcn_r`: the foot fixed to the floor). The joint that held the
    /// body's branch to the ground (a free pelvis) goes with its coordinates; the joints on the
    /// way are reversed.
    #[serde(default)]
    pub root: Option<String>,
    /// OpenSim models: follower → leader coordinates; the follower equals its leader (e.g.
    /// the left leg follows the right one in a symmetric squat).
    #[serde(default)]
    pub follow: Option<IndexMap<String, String>>,
    /// Tree models: every muscle's normalised fibre length `lM_<muscle>` kept within
    /// [lower, upper] (e.g. `[0.5, 1.5]`) at every collocation point of the model's phases.
    #[serde(default)]
    pub fiber_length_limits: Option<[f64; 2]>,
    /// Tree models: every muscle's normalised fibre velocity kept within ±this (`1`: the
    /// maximum contraction velocity) at every collocation point.
    #[serde(default)]
    pub fiber_velocity_limit: Option<f64>,
}

/// See [`ModelUseSpec::wrapping`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WrappingSpec {
    /// The shortest path over each wrap object.
    Exact,
    /// OpenSim 4.6's wrapping, lengths and moment arms.
    Opensim,
}

/// See [`ModelUseSpec::dynamics`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ModelDynamicsSpec {
    /// Accelerations as variables, inverse dynamics as constraints.
    #[default]
    Implicit,
    /// Forward dynamics inside the defects.
    Explicit,
}

/// A published optimum.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceSpec {
    /// The objective value.
    pub objective: f64,
    /// Relative tolerance of the comparison.
    pub tolerance_rel: f64,
    /// Where it comes from.
    #[serde(default)]
    pub source: Option<String>,
}

/// A data table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DataSpec {
    /// A CSV (header row) or OpenSim .mot/.sto file, relative to the problem file.
    #[serde(default)]
    pub file: Option<PathBuf>,
    /// Inline columns of equal length.
    #[serde(default)]
    pub columns: IndexMap<String, Vec<f64>>,
}

/// A static parameter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParameterSpec {
    /// Name.
    pub name: String,
    /// Lower bound (default −∞).
    #[serde(default)]
    pub lower: Option<f64>,
    /// Upper bound (default +∞).
    #[serde(default)]
    pub upper: Option<f64>,
    /// Initial guess (default: the midpoint of finite bounds, else a finite bound, else 0).
    #[serde(default)]
    pub guess: Option<f64>,
}

/// A state variable.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StateSpec {
    /// Name.
    pub name: String,
    /// Unit, for output headers.
    #[serde(default)]
    pub unit: Option<String>,
    /// Lower bound over the whole phase.
    #[serde(default)]
    pub lower: Option<f64>,
    /// Upper bound over the whole phase.
    #[serde(default)]
    pub upper: Option<f64>,
    /// Bounds at the phase start (a number fixes it).
    #[serde(default)]
    pub initial: Bounds,
    /// Bounds at the phase end.
    #[serde(default, rename = "final")]
    pub final_: Bounds,
    /// Guess (default: linear from the initial to the final bounds' midpoints).
    #[serde(default)]
    pub guess: Option<GuessSpec>,
}

/// A control variable.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControlSpec {
    /// Name.
    pub name: String,
    /// Unit.
    #[serde(default)]
    pub unit: Option<String>,
    /// Lower bound.
    #[serde(default)]
    pub lower: Option<f64>,
    /// Upper bound.
    #[serde(default)]
    pub upper: Option<f64>,
    /// Guess (default: the midpoint of finite bounds, else 0).
    #[serde(default)]
    pub guess: Option<GuessSpec>,
}

/// A path constraint `lower <= expr <= upper` at every collocation point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PathSpec {
    /// Name (for output).
    #[serde(default)]
    pub name: Option<String>,
    /// The expression.
    pub expr: String,
    /// Lower bound.
    #[serde(default)]
    pub lower: Option<f64>,
    /// Upper bound.
    #[serde(default)]
    pub upper: Option<f64>,
}

/// An integral over the phase, usable in events and the objective by name.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntegralSpec {
    /// Name.
    pub name: String,
    /// The integrand.
    pub integrand: String,
    /// Lower bound on the integral.
    #[serde(default)]
    pub lower: Option<f64>,
    /// Upper bound on the integral.
    #[serde(default)]
    pub upper: Option<f64>,
}

/// One phase.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhaseSpec {
    /// Name (default `p1`, `p2`, ...). `p<k>` always works too.
    #[serde(default)]
    pub name: Option<String>,
    /// Initial time (a number fixes it).
    pub t0: Bounds,
    /// Final time.
    pub tf: Bounds,
    /// Bounds on tf − t0.
    #[serde(default)]
    pub duration: Option<Bounds>,
    /// Phase-local constants (override the global ones).
    #[serde(default)]
    pub constants: IndexMap<String, f64>,
    /// States (in a model phase: overrides of the model's states, by name).
    #[serde(default)]
    pub states: Vec<StateSpec>,
    /// Controls.
    #[serde(default)]
    pub controls: Vec<ControlSpec>,
    /// Named auxiliary expressions, usable in all expressions of the phase.
    #[serde(default)]
    pub aux: IndexMap<String, String>,
    /// ẋ for every state, by state name (absent in a model phase).
    #[serde(default)]
    pub dynamics: IndexMap<String, String>,
    /// Path constraints.
    #[serde(default)]
    pub path: Vec<PathSpec>,
    /// Integrals.
    #[serde(default)]
    pub integrals: Vec<IntegralSpec>,
    /// This phase's mesh (overrides the top-level one).
    #[serde(default)]
    pub mesh: Option<MeshSpec>,
}

/// A boundary constraint: `expr == equals`, or `lower <= expr <= upper`. In YAML either a map
/// `{name, expr, equals}` / `{name, expr, lower, upper}`, or one string such as
/// `"p1.final(m) - p2.initial(m) == 13680"`, `"0.5 <= p1.tf - p1.t0 <= 2"` or `"p1.tf >= 1"`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EventSpec {
    /// Name.
    pub name: Option<String>,
    /// Expression of endpoint values: `p1.final(x)`, `p2.initial(x)`, `p1.t0`, `p1.tf`,
    /// `p1.<integral>`, parameters, constants.
    pub expr: String,
    /// Equality value.
    pub equals: Option<f64>,
    /// Lower bound.
    pub lower: Option<f64>,
    /// Upper bound.
    pub upper: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct EventFields {
    #[serde(default)]
    name: Option<String>,
    expr: String,
    #[serde(default)]
    equals: Option<f64>,
    #[serde(default)]
    lower: Option<f64>,
    #[serde(default)]
    upper: Option<f64>,
}

impl EventSpec {
    /// Parses the one-string form.
    pub fn parse(text: &str) -> Result<EventSpec, String> {
        let num = |s: &str| s.trim().parse::<f64>().ok();
        let ev = |expr: &str, equals, lower, upper| EventSpec {
            name: None,
            expr: expr.trim().to_string(),
            equals,
            lower,
            upper,
        };
        let bad = || {
            format!(
                "cannot read the event `{text}`: write `EXPR == VALUE`, `LOWER <= EXPR <= UPPER`, `EXPR <= UPPER` or `EXPR >= LOWER` (bounds are numbers)"
            )
        };
        if let Some((l, r)) = text.split_once("==") {
            if r.contains("==") || text.contains("<=") || text.contains(">=") {
                return Err(bad());
            }
            return match (num(l), num(r)) {
                (_, Some(v)) => Ok(ev(l, Some(v), None, None)),
                (Some(v), None) => Ok(ev(r, Some(v), None, None)),
                (None, None) => Ok(ev(
                    &format!("({}) - ({})", l.trim(), r.trim()),
                    Some(0.0),
                    None,
                    None,
                )),
            };
        }
        let parts: Vec<&str> = text.split("<=").collect();
        if parts.len() == 3 && !text.contains(">=") {
            let (Some(lo), Some(hi)) = (num(parts[0]), num(parts[2])) else {
                return Err(bad());
            };
            return Ok(ev(parts[1], None, Some(lo), Some(hi)));
        }
        if parts.len() == 2 && !text.contains(">=") {
            return match (num(parts[0]), num(parts[1])) {
                (_, Some(hi)) => Ok(ev(parts[0], None, None, Some(hi))),
                (Some(lo), None) => Ok(ev(parts[1], None, Some(lo), None)),
                _ => Err(bad()),
            };
        }
        let parts: Vec<&str> = text.split(">=").collect();
        if parts.len() == 2 && !text.contains("<=") {
            return match (num(parts[0]), num(parts[1])) {
                (_, Some(lo)) => Ok(ev(parts[0], None, Some(lo), None)),
                (Some(hi), None) => Ok(ev(parts[1], None, None, Some(hi))),
                _ => Err(bad()),
            };
        }
        Err(bad())
    }
}

impl<'de> Deserialize<'de> for EventSpec {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<EventSpec, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = EventSpec;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("an event: a string like \"p1.tf - p2.t0 == 0\" or a map {name, expr, equals | lower, upper}")
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<EventSpec, E> {
                EventSpec::parse(v).map_err(E::custom)
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<EventSpec, A::Error> {
                let f = EventFields::deserialize(de::value::MapAccessDeserializer::new(map))?;
                Ok(EventSpec {
                    name: f.name,
                    expr: f.expr,
                    equals: f.equals,
                    lower: f.lower,
                    upper: f.upper,
                })
            }
        }
        d.deserialize_any(V)
    }
}

/// Continuity of states (and time) from the end of one phase to the start of another.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkageSpec {
    /// `[from, to]`: the end of `from` is linked to the start of `to` (any two phases).
    pub phases: [String; 2],
    /// State names, or `["*"]` for every state the two phases share (default `["*"]`).
    #[serde(default = "all_states")]
    pub states: Vec<String>,
    /// Also link `from.tf = to.t0` (default true).
    #[serde(default = "yes")]
    pub time: bool,
}

fn all_states() -> Vec<String> {
    vec!["*".into()]
}
/// `true`, for serde defaults.
pub(crate) fn yes() -> bool {
    true
}

/// The objective: an endpoint expression and/or weighted cost terms.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectiveSpec {
    /// Expression to minimise.
    #[serde(default)]
    pub minimize: Option<String>,
    /// Expression to maximise.
    #[serde(default)]
    pub maximize: Option<String>,
    /// Weighted cost terms, added to the minimised objective.
    #[serde(default)]
    pub costs: Vec<CostSpec>,
}

/// A named, weighted cost term.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CostSpec {
    /// Name (shown in the summary).
    pub name: String,
    /// Weight (default 1).
    #[serde(default = "one")]
    pub weight: f64,
    /// What the term computes.
    #[serde(flatten)]
    pub kind: CostKind,
}

fn one() -> f64 {
    1.0
}

/// What a tracking term compares.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrackKind {
    /// States against the filtered signal.
    #[default]
    State,
    /// Speeds against the derivative of the filtered signal.
    Speed,
    /// Controls against the filtered signal.
    Control,
}

/// A number, or a constant expression (`pi/2`, `2*deg`) over the problem's constants.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum NumExpr {
    /// A number.
    Number(f64),
    /// An expression.
    Expr(String),
}

/// The variables of a tracking term.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum TrackedVars {
    /// Names; each tracks the signal of the same name.
    List(Vec<String>),
    /// Name → which signal and which normalisation.
    Map(IndexMap<String, TrackedVar>),
}

/// One tracked variable.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackedVar {
    /// The signal (a key of the recording's `columns`; default: the variable's name, or for a
    /// speed in a model phase, its coordinate's).
    #[serde(default)]
    pub signal: Option<String>,
    /// The normalisation s (default: the term's `scale`, else 1).
    #[serde(default)]
    pub scale: Option<NumExpr>,
    /// The RMS error above which a solve warns (default: the term's `warn_rms`).
    #[serde(default)]
    pub warn_rms: Option<NumExpr>,
}

/// A recording to track: a motion file, which of its columns become which model signals, and
/// how it is processed (resampled onto a uniform grid by cubic spline, low-passed by a
/// zero-lag 2nd-order Butterworth, cut to a window, shifted in time).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackSpec {
    /// OpenSim `.mot`/`.sto`, `.trc` or CSV, relative to the problem file.
    pub file: PathBuf,
    /// The time column (default `time`, any case).
    #[serde(default)]
    pub time: Option<String>,
    /// Signal name (usually a model coordinate) → file column: a column name, or
    /// `{column, sign, scale, offset, unit}`.
    pub columns: IndexMap<String, ColumnMapSpec>,
    /// Low-pass the resampled signals (default true).
    #[serde(default = "yes")]
    pub filter: bool,
    /// Cut-off of the low-pass (Hz, default 10); the forward-backward gain there is 1/2.
    #[serde(default = "ten")]
    pub cutoff: f64,
    /// Rate of the uniform resampling grid (Hz; default the recording's mean rate).
    #[serde(default)]
    pub rate: Option<f64>,
    /// `[start, end]` of the recording to use (recording time; default all of it).
    #[serde(default)]
    pub window: Option<[f64; 2]>,
    /// Added to recording times to give problem times (default 0).
    #[serde(default)]
    pub shift: f64,
    /// Fix the tracked phase's t0 and tf to the window (plus `shift`), default false. The
    /// phase's own t0/tf must then allow those values (e.g. `t0: {}`, `tf: {}`).
    #[serde(default)]
    pub timing: bool,
}

fn ten() -> f64 {
    10.0
}

/// How a file column maps to a signal: `value = sign · scale · unit(x) + offset`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ColumnMapSpec {
    /// The file column.
    pub column: String,
    /// +1 (default) or −1.
    pub sign: f64,
    /// Factor (default 1).
    pub scale: f64,
    /// Offset in model units (default 0).
    pub offset: f64,
    /// The file's unit: `deg`, `rad`, `mm`, `cm`, `m` (default: degrees if an OpenSim header
    /// says `inDegrees=yes`, a `.trc` file's `Units`, else none).
    pub unit: Option<String>,
}

impl<'de> Deserialize<'de> for ColumnMapSpec {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<ColumnMapSpec, D::Error> {
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct Full {
            column: String,
            #[serde(default = "one")]
            sign: f64,
            #[serde(default = "one")]
            scale: f64,
            #[serde(default)]
            offset: f64,
            #[serde(default)]
            unit: Option<String>,
        }
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = ColumnMapSpec;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a column name or a map {column, sign, scale, offset, unit}")
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<ColumnMapSpec, E> {
                Ok(ColumnMapSpec {
                    column: v.to_string(),
                    sign: 1.0,
                    scale: 1.0,
                    offset: 0.0,
                    unit: None,
                })
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<ColumnMapSpec, A::Error> {
                let f = Full::deserialize(de::value::MapAccessDeserializer::new(map))?;
                if f.sign != 1.0 && f.sign != -1.0 {
                    return Err(de::Error::custom(format!(
                        "sign must be 1 or -1, got {}",
                        f.sign
                    )));
                }
                Ok(ColumnMapSpec {
                    column: f.column,
                    sign: f.sign,
                    scale: f.scale,
                    offset: f.offset,
                    unit: f.unit,
                })
            }
        }
        d.deserialize_any(V)
    }
}

/// Solver settings (Ipopt).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SolverSpec {
    /// Convergence tolerance. Default 1e-8.
    pub tolerance: f64,
    /// Acceptable tolerance. Default Ipopt's.
    pub acceptable_tolerance: Option<f64>,
    /// Constraint violation tolerance. Default 1e-8 (scaled problem).
    pub constraint_tolerance: Option<f64>,
    /// Iteration limit. Default 3000.
    pub max_iterations: usize,
    /// Wall-clock limit, seconds.
    pub max_wall_time: Option<f64>,
    /// Ipopt's print level. Default 0.
    pub print_level: i32,
    /// `exact` (default) or `limited_memory`.
    pub hessian: HessianMode,
    /// `mumps` (only choice).
    pub linear_solver: String,
    /// Ipopt's initial barrier parameter (`mu_init`). Default: Ipopt's (0.1).
    pub mu_init: Option<f64>,
}

impl Default for SolverSpec {
    fn default() -> Self {
        SolverSpec {
            tolerance: 1e-8,
            acceptable_tolerance: None,
            constraint_tolerance: None,
            max_iterations: 3000,
            max_wall_time: None,
            print_level: 0,
            hessian: HessianMode::Exact,
            linear_solver: "mumps".into(),
            mu_init: None,
        }
    }
}

/// Collocation scheme. The default is flipped LGR (Radau IIA): its stability function is
/// bounded by 1 on the left half-plane, where LGR's exceeds 1 on the whole imaginary axis and
/// lets the optimiser harvest energy from lightly damped oscillations (issue 21; the choice
/// measured on every benchmark in docs/scheme_study.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SchemeSpec {
    /// Legendre-Gauss-Radau (GPOPS-II): the start of every interval collocated.
    Lgr,
    /// Flipped LGR = Radau IIA (CasADi, Moco): the end of every interval collocated.
    #[default]
    FlippedLgr,
}

/// Interval spacing: `uniform`, `{clustered: β}` (tanh clustering at both ends) or
/// `{fractions: [..]}` (interval lengths as fractions of the phase, summing to 1).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(try_from = "SpacingRepr", into = "SpacingRepr")]
pub enum SpacingSpec {
    /// Equal intervals.
    #[default]
    Uniform,
    /// Intervals clustered at both ends (tanh map with this β).
    Clustered(f64),
    /// Interval lengths as fractions of the phase (sum 1).
    Fractions(Vec<f64>),
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(untagged)]
enum SpacingRepr {
    Name(String),
    Clustered { clustered: f64 },
    Fractions { fractions: Vec<f64> },
}

impl TryFrom<SpacingRepr> for SpacingSpec {
    type Error = String;
    fn try_from(r: SpacingRepr) -> Result<Self, String> {
        match r {
            SpacingRepr::Name(n) if n == "uniform" => Ok(SpacingSpec::Uniform),
            SpacingRepr::Name(n) => Err(format!(
                "unknown spacing `{n}`, expected `uniform`, `{{clustered: beta}}` or `{{fractions: [...]}}`"
            )),
            SpacingRepr::Clustered { clustered } => Ok(SpacingSpec::Clustered(clustered)),
            SpacingRepr::Fractions { fractions } => Ok(SpacingSpec::Fractions(fractions)),
        }
    }
}

impl From<SpacingSpec> for SpacingRepr {
    fn from(s: SpacingSpec) -> SpacingRepr {
        match s {
            SpacingSpec::Uniform => SpacingRepr::Name("uniform".into()),
            SpacingSpec::Clustered(b) => SpacingRepr::Clustered { clustered: b },
            SpacingSpec::Fractions(f) => SpacingRepr::Fractions { fractions: f },
        }
    }
}

/// The mesh of a phase, and (top level only) the refinement settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MeshSpec {
    /// Number of intervals of the initial mesh. Default 10.
    pub intervals: usize,
    /// Collocation points per interval of the initial mesh. Default 4.
    pub points: usize,
    /// Collocation scheme. Default `flipped_lgr`.
    pub scheme: SchemeSpec,
    /// Interval spacing. Default uniform.
    pub spacing: SpacingSpec,
    /// Refine the mesh until every interval meets `tolerance`. Default true.
    pub refine: bool,
    /// Maximum relative state error per interval. Default 1e-6.
    pub tolerance: f64,
    /// Mesh iterations after the first solve. Default 10.
    pub max_iterations: usize,
    /// Fewest points per interval (and the points of split intervals). Default 3.
    pub min_points: usize,
    /// Most points per interval before an interval is split. Default 10.
    pub max_points: usize,
    /// Most intervals per phase. Default 500.
    pub max_intervals: usize,
    /// The accuracy check (issue 21): every interval re-integrated from its collocated start
    /// with its own controls must stay within this relative deviation of the collocated
    /// states, or the solve ends `inaccurate` (exit 1). With refinement on, the refinement
    /// also goes on until the deviation meets `tolerance`. Default 5e-2 (5 % of a state's
    /// scale in one interval: coarse but genuine meshes of our problems stay below 2e-2, the
    /// spurious optima of issue 21 are at 0.6–2); `.inf` turns the check off.
    pub accuracy: f64,
}

impl Default for MeshSpec {
    fn default() -> Self {
        MeshSpec {
            intervals: 10,
            points: 4,
            scheme: SchemeSpec::FlippedLgr,
            spacing: SpacingSpec::Uniform,
            refine: true,
            tolerance: 1e-6,
            max_iterations: 10,
            min_points: 3,
            max_points: 10,
            max_intervals: 500,
            accuracy: 5e-2,
        }
    }
}

/// Scaling of variables and constraints.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ScalingSpec {
    /// Ipopt's gradient-based scaling of the objective and constraints from their gradients at
    /// the starting point (default: on the 13 benchmarks it beat bounds scaling, which sent the
    /// brachistochrone to a worse local optimum and broke hyper_sensitive).
    #[default]
    Gradient,
    /// Variables scaled by 1/(upper − lower) where both bounds are finite, defects like their
    /// states (GPOPS-II/pycollo "bounds"), through Ipopt's user scaling.
    Bounds,
    /// No scaling.
    None,
}

/// A parsed problem file with its source (for locating errors).
#[derive(Debug, Clone)]
pub struct SpecFile {
    /// The problem.
    pub spec: ProblemSpec,
    /// The file it came from.
    pub path: PathBuf,
    /// Its directory (data files are relative to it).
    pub dir: PathBuf,
    /// Field locations.
    pub locator: Locator,
    /// The source text.
    pub src: String,
}

impl SpecFile {
    /// An error at a field path.
    pub fn error_at(&self, path: &str, message: impl Into<String>) -> SpecError {
        let (line, column) = self.locator.find(path);
        SpecError {
            file: self.path.clone(),
            line,
            column,
            path: path.to_string(),
            message: message.into(),
        }
    }
    /// 1 if the scalar at `path` is quoted (its text starts one column later), else 0.
    pub fn scalar_offset(&self, path: &str) -> usize {
        let (line, col) = self.locator.find(path);
        let c = self
            .src
            .lines()
            .nth(line.saturating_sub(1))
            .and_then(|l| l.chars().nth(col.saturating_sub(1)));
        usize::from(matches!(c, Some('"') | Some('\'')))
    }
    /// An error at a field's key (for "unknown name" errors of map keys).
    pub fn error_at_key(&self, path: &str, message: impl Into<String>) -> SpecError {
        let (line, column) = self.locator.find_key(path);
        SpecError {
            file: self.path.clone(),
            line,
            column,
            path: path.to_string(),
            message: message.into(),
        }
    }
}

/// Reads and parses a problem file.
pub fn load(path: &Path) -> Result<SpecFile, SpecError> {
    let err = |m: String| SpecError {
        file: path.to_path_buf(),
        line: 1,
        column: 1,
        path: String::new(),
        message: m,
    };
    let bytes = read_limited(path, MAX_FILE_SIZE as u64, "file").map_err(err)?;
    parse_bytes(&bytes, path)
}

/// Parses the bytes of a problem file (checking UTF-8 first); `path` is used in messages and
/// for relative data files.
pub fn parse_bytes(bytes: &[u8], path: &Path) -> Result<SpecFile, SpecError> {
    parse_str(utf8(bytes, path)?, path)
}

/// The bytes of file `path` as text, or an error at the line and column of the first byte that
/// is not UTF-8.
pub fn utf8<'a>(bytes: &'a [u8], path: &Path) -> Result<&'a str, SpecError> {
    std::str::from_utf8(bytes).map_err(|e| {
        let upto = &bytes[..e.valid_up_to()];
        let line = upto.iter().filter(|&&b| b == b'\n').count() + 1;
        let col = upto.iter().rev().take_while(|&&b| b != b'\n').count() + 1;
        SpecError {
            file: path.to_path_buf(),
            line,
            column: col,
            path: String::new(),
            message: "the file is not valid UTF-8".into(),
        }
    })
}

/// Parses problem-file text; `path` is used in messages and for relative data files.
pub fn parse_str(src: &str, path: &Path) -> Result<SpecFile, SpecError> {
    let locator = Locator::new(src);
    check_depth(&locator, path)?;
    let spec: ProblemSpec =
        serde_yaml::from_str(src).map_err(|e| yaml_error(&e, src, path, &locator))?;
    if let Some((key, (line, column))) = locator.duplicate_key() {
        let first = locator.repeated_key(key).map_or(line, |(_, (l, _))| l);
        return Err(SpecError {
            file: path.to_path_buf(),
            line,
            column,
            path: key.to_string(),
            message: twice(first),
        });
    }
    let dir = path
        .parent()
        .map(|p| p.to_path_buf())
        .unwrap_or_else(|| PathBuf::from("."));
    Ok(SpecFile {
        spec,
        path: path.to_path_buf(),
        dir,
        locator,
        src: src.to_string(),
    })
}

/// The error of YAML nested deeper than [`crate::io::MAX_DEPTH`] at (line, column).
pub fn too_deep_error(path: &Path, (line, column): (usize, usize)) -> SpecError {
    SpecError {
        file: path.to_path_buf(),
        line,
        column,
        path: String::new(),
        message: format!(
            "the YAML is nested too deeply here (at most {} levels)",
            crate::io::MAX_DEPTH
        ),
    }
}

/// Refuses YAML nested deeper than [`crate::io::MAX_DEPTH`] (see there).
pub fn check_depth(locator: &Locator, path: &Path) -> Result<(), SpecError> {
    match locator.too_deep() {
        None => Ok(()),
        Some(at) => Err(too_deep_error(path, at)),
    }
}

/// The message of a key that occurs twice in one map, the first time on line `first`.
fn twice(first: usize) -> String {
    format!("this key appears twice in the same map (first at line {first}); give it once")
}

/// The located error of serde_yaml's error `e` on file `path` (text `src`): syntax errors and
/// serde's in plain words, at their field. Used for problem files and shoulder task files.
pub fn yaml_error(e: &serde_yaml::Error, src: &str, path: &Path, locator: &Locator) -> SpecError {
    if src
        .lines()
        .all(|l| l.trim().is_empty() || l.trim_start().starts_with('#'))
    {
        let (line, column) = e.location().map_or((1, 1), |l| (l.line(), l.column()));
        return SpecError {
            file: path.to_path_buf(),
            line,
            column,
            path: String::new(),
            message: "the file is empty; a problem file needs at least `name`, `phases` and \
                      `objective`"
                .into(),
        };
    }
    // serde_yaml reports the first error it meets while deserializing, so a type error
    // before a syntax error (e.g. in an unclosed flow map, where the following lines are
    // read as part of a scalar) would hide the syntax error: report that one first.
    match serde_yaml::from_str::<de::IgnoredAny>(src) {
        Err(syntax) => syntax_error(&syntax, src, path, locator),
        Ok(_) => data_error(e, src, path, locator),
    }
}

/// A YAML syntax error (or a limit of the reader): at the reader's position (for a quoted
/// text that is never closed: where it opens), in the field whose key is on that line.
fn syntax_error(e: &serde_yaml::Error, src: &str, path: &Path, locator: &Locator) -> SpecError {
    let raw = e.to_string();
    let mut at = position_in(src, &raw)
        .or_else(|| e.location().map(|l| (l.line(), l.column())))
        .unwrap_or((1, 1));
    if let Some(open) = raw
        .split_once("while scanning a quoted scalar")
        .and_then(|(_, ctx)| line_column_in(ctx))
    {
        at = open;
    }
    let (line, column) = at;
    let text = strip_marks(&raw);
    let at_char = char_at(src, line, column);
    let message =
        limit_message(&text).unwrap_or_else(|| messages::plain_syntax_message(&text, at_char));
    // a badly indented line is not in the field before it: name a field only when its key
    // is on that line
    let indentation = text.contains("did not find expected key")
        || text.contains("did not find expected '-' indicator")
        || text.contains("tab character")
        || at_char == Some('\t');
    let field = locator
        .key_before(line, column)
        .filter(|k| !indentation || locator.find_key(k).0 == line);
    SpecError {
        file: path.to_path_buf(),
        line,
        column,
        path: field.unwrap_or_default().to_string(),
        message,
    }
}

/// A well-formed file that does not fit the problem's fields: serde's message in plain
/// words, at its field (a repeated key: at its second occurrence).
fn data_error(e: &serde_yaml::Error, src: &str, path: &Path, locator: &Locator) -> SpecError {
    let raw = e.to_string();
    let (mut line, mut column) = position_in(src, &raw)
        .or_else(|| e.location().map(|l| (l.line(), l.column())))
        .unwrap_or((1, 1));
    // serde_yaml prefixes the field path: "phases[0].states[1]: unknown field ..."
    let (mut fpath, msg) = split_path(&raw);
    let msg = strip_location(&msg);
    let mut msg = if is_cost_path(&fpath) && msg.starts_with("unknown field `") {
        // Cost terms are flattened: serde lists only the fields of the term's type.
        format!("{msg}, or one of `name`, `weight`, `type`")
    } else {
        limit_message(&msg).unwrap_or_else(|| messages::plain_serde_message(&msg))
    };
    // serde names a repeated field at its map: point at the second occurrence
    if let Some(name) = msg
        .strip_prefix("duplicate field `")
        .and_then(|r| r.strip_suffix('`'))
    {
        let key = if fpath.is_empty() {
            name.to_string()
        } else {
            format!("{fpath}.{name}")
        };
        if let Some(((l, c), (first, _))) = locator.repeated_key(&key) {
            (line, column) = (l, c);
            fpath = key;
            msg = twice(first);
        }
    }
    let mut msg = add_suggestion(&msg);
    if char_at(src, line, column) == Some('\t') {
        msg.push_str(" (a tab: YAML indentation must use spaces)");
    }
    SpecError {
        file: path.to_path_buf(),
        line,
        column,
        path: fpath,
        message: msg,
    }
}

/// The reader's limits in words.
fn limit_message(text: &str) -> Option<String> {
    match text {
        "repetition limit exceeded" => Some(
            "the aliases expand to too many nodes (repetition limit exceeded): is this an \
             alias bomb?"
                .into(),
        ),
        "recursion limit exceeded" => {
            Some("the YAML is nested too deeply (recursion limit exceeded)".into())
        }
        _ => None,
    }
}

/// The character at 1-based `line` and `column` of `src`.
fn char_at(src: &str, line: usize, column: usize) -> Option<char> {
    src.lines()
        .nth(line.saturating_sub(1))
        .and_then(|l| l.chars().nth(column.saturating_sub(1)))
}

/// The first `line A column B` of the reader's text `s`.
fn line_column_in(s: &str) -> Option<(usize, usize)> {
    let (_, rest) = s.split_once("line ")?;
    let (l, rest) = rest.split_once(" column ")?;
    let c: String = rest.chars().take_while(|c| c.is_ascii_digit()).collect();
    Some((l.trim().parse().ok()?, c.parse().ok()?))
}

/// The reader's text without its ` at line A column B` and ` at position N` marks.
fn strip_marks(msg: &str) -> String {
    let mut out = msg.to_string();
    for mark in [" at line ", " at position "] {
        while let Some(i) = out.find(mark) {
            let rest = &out[i + mark.len()..];
            // `A column B` or `N`: digits, optionally " column " and digits
            let mut end = rest.chars().take_while(|c| c.is_ascii_digit()).count();
            if let Some(r) = rest[end..].strip_prefix(" column ") {
                end += " column ".len() + r.chars().take_while(|c| c.is_ascii_digit()).count();
            }
            out.replace_range(i..i + mark.len() + end, "");
        }
    }
    out
}

/// The line and column of a message's trailing `at position N` (a character offset, which
/// the YAML reader gives for control characters instead of a location).
fn position_in(src: &str, msg: &str) -> Option<(usize, usize)> {
    let (_, n) = msg.rsplit_once(" at position ")?;
    let n: usize = n.trim().parse().ok()?;
    let before: Vec<char> = src.chars().take(n).collect();
    let line = before.iter().filter(|&&c| c == '\n').count() + 1;
    let column = before.iter().rev().take_while(|&&c| c != '\n').count() + 1;
    Some((line, column))
}

/// `objective.costs[k]`.
fn is_cost_path(p: &str) -> bool {
    p.strip_prefix("objective.costs[")
        .and_then(|r| r.strip_suffix(']'))
        .is_some_and(|k| k.chars().all(|c| c.is_ascii_digit()))
}

fn split_path(raw: &str) -> (String, String) {
    if let Some(i) = raw.find(": ") {
        let head = &raw[..i];
        if !head.is_empty()
            && !head.contains(' ')
            && head
                .chars()
                .all(|c| c.is_alphanumeric() || "_.[]".contains(c))
        {
            return (head.to_string(), raw[i + 2..].to_string());
        }
    }
    (String::new(), raw.to_string())
}

fn strip_location(msg: &str) -> String {
    match msg
        .rfind(" at line ")
        .or_else(|| msg.rfind(" at position "))
    {
        Some(i) => msg[..i].to_string(),
        None => msg.to_string(),
    }
}

/// Levenshtein distance.
pub fn edit_distance(a: &str, b: &str) -> usize {
    let a: Vec<char> = a.chars().collect();
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for i in 1..=a.len() {
        let mut cur = vec![i; b.len() + 1];
        for j in 1..=b.len() {
            let sub = prev[j - 1] + usize::from(a[i - 1] != b[j - 1]);
            cur[j] = sub.min(prev[j] + 1).min(cur[j - 1] + 1);
        }
        prev = cur;
    }
    prev[b.len()]
}

/// The closest candidate within a small edit distance.
pub fn nearest<'a>(name: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    candidates
        .into_iter()
        .map(|c| (edit_distance(name, c), c))
        .filter(|(d, c)| *d <= 2.max(c.len() / 3))
        .min_by_key(|(d, _)| *d)
        .map(|(_, c)| c)
}

fn add_suggestion(msg: &str) -> String {
    // "unknown field `tfinal`, expected one of `a`, `b`" (or "unknown variant `x`, ...")
    let Some(rest) = msg
        .strip_prefix("unknown field `")
        .or_else(|| msg.strip_prefix("unknown variant `"))
    else {
        return msg.to_string();
    };
    let Some(end) = rest.find('`') else {
        return msg.to_string();
    };
    let name = &rest[..end];
    // rest[end..] is "`, expected one of `a`, `b`": the names are every other piece.
    let expected: Vec<&str> = rest[end..].split('`').skip(2).step_by(2).collect();
    // failing a close name, the longest expected name the unknown one starts with
    // (`tfinal` -> `tf`)
    let prefix = || {
        expected
            .iter()
            .copied()
            .filter(|c| c.len() >= 2 && name.len() > c.len() && name.starts_with(c))
            .max_by_key(|c| c.len())
    };
    match nearest(name, expected.iter().copied()).or_else(prefix) {
        Some(s) => format!("{msg}; did you mean `{s}`?"),
        None => msg.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn suggestion_for_unknown_field() {
        let m = add_suggestion("unknown field `tfinal`, expected one of `t0`, `tf`, `states`");
        assert!(m.ends_with("did you mean `tf`?"), "{m}");
        let m = add_suggestion("unknown field `uppr`, expected one of `lower`, `upper`");
        assert!(m.ends_with("did you mean `upper`?"), "{m}");
        let m = add_suggestion("unknown variant `integrl`, expected `expression` or `integral`");
        assert!(m.ends_with("did you mean `integral`?"), "{m}");
        let m = add_suggestion("unknown field `zzz`, expected one of `lower`, `upper`");
        assert!(!m.contains("did you mean"), "{m}");
    }

    #[test]
    fn event_strings() {
        let e = EventSpec::parse("p1.final(m) - p2.initial(m) == 13680").unwrap();
        assert_eq!(
            (e.expr.as_str(), e.equals),
            ("p1.final(m) - p2.initial(m)", Some(13680.0))
        );
        let e = EventSpec::parse("0.5 <= p1.tf - p1.t0 <= 2").unwrap();
        assert_eq!(
            (e.expr.as_str(), e.lower, e.upper),
            ("p1.tf - p1.t0", Some(0.5), Some(2.0))
        );
        let e = EventSpec::parse("p1.tf >= 1").unwrap();
        assert_eq!((e.lower, e.upper), (Some(1.0), None));
        let e = EventSpec::parse("2 >= p1.tf").unwrap();
        assert_eq!(
            (e.expr.as_str(), e.lower, e.upper),
            ("p1.tf", None, Some(2.0))
        );
        let e = EventSpec::parse("p1.tf == p2.t0").unwrap();
        assert_eq!(
            (e.expr.as_str(), e.equals),
            ("(p1.tf) - (p2.t0)", Some(0.0))
        );
        assert!(EventSpec::parse("p1.tf").is_err());
        assert!(EventSpec::parse("a <= b <= c").is_err());
        let y: Vec<EventSpec> =
            serde_yaml::from_str("- \"tf <= 3\"\n- {expr: tf, lower: 1}").unwrap();
        assert_eq!(y[0].upper, Some(3.0));
        assert_eq!(y[1].lower, Some(1.0));
    }

    #[test]
    fn bounds_forms() {
        let b: Bounds = serde_yaml::from_str("3").unwrap();
        assert_eq!(b.fixed_value(), Some(3.0));
        let b: Bounds = serde_yaml::from_str("{lower: 1}").unwrap();
        assert_eq!((b.lo(), b.hi()), (1.0, f64::INFINITY));
        let b: Bounds = serde_yaml::from_str("{lower: null, upper: 2, guess: 1}").unwrap();
        assert_eq!(
            (b.lo(), b.hi(), b.guess),
            (f64::NEG_INFINITY, 2.0, Some(1.0))
        );
        assert!(serde_yaml::from_str::<Bounds>("{lowr: 1}").is_err());
    }
}
