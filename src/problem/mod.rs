//! The resolved multi-phase optimal control problem: names turned into indices, expressions
//! compiled, bounds checked. Built from a [`crate::spec::SpecFile`] by [`resolve`]; it never
//! mutates the spec.
//!
//! Expressions of a phase (dynamics, path constraints, integrands, auxiliaries) see the
//! *phase slots*: states `0..nx`, controls `nx..nx+nu`, parameters after them, then `t`.
//! Events and the objective see *endpoint slots* ([`EndpointSlot`]).

mod data;
mod tracking;

pub use data::{load_table, parse_table, Table};

use crate::biomech::shoulder::ocp::ShoulderOcp;
use crate::biomech::{Model, ModelSettings};
use crate::expr::{self, Ast, ExprError, Resolved, Resolver, Tape};
use crate::nlp::IpoptOptions;
use crate::spec::{
    nearest, Bounds, CostKind, GuessSpec, MeshSpec, ProblemSpec, ScalingSpec, SpecError, SpecFile,
    TrackKind,
};
use crate::spec::{ControlSpec, PhaseSpec, StateSpec};
use indexmap::IndexMap;
use std::collections::HashMap;
use std::sync::Arc;

/// Minimise or maximise.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sense {
    /// Minimise.
    Minimize,
    /// Maximise.
    Maximize,
}

/// A state or control after resolution.
#[derive(Debug, Clone)]
pub struct Variable {
    /// Name.
    pub name: String,
    /// Unit (may be empty).
    pub unit: String,
    /// Bounds over the phase.
    pub bounds: Bounds,
    /// Bounds at the start (states only).
    pub initial: Bounds,
    /// Bounds at the end (states only).
    pub final_: Bounds,
    /// Guess.
    pub guess: Option<GuessSpec>,
}

/// A constraint `lower <= tape <= upper`.
#[derive(Debug, Clone)]
pub struct Constraint {
    /// Name.
    pub name: String,
    /// Compiled expression.
    pub tape: Tape,
    /// Bounds.
    pub bounds: Bounds,
}

/// One phase.
#[derive(Debug, Clone)]
pub struct Phase {
    /// Name.
    pub name: String,
    /// States.
    pub states: Vec<Variable>,
    /// Controls.
    pub controls: Vec<Variable>,
    /// Initial-time bounds.
    pub t0: Bounds,
    /// Final-time bounds.
    pub tf: Bounds,
    /// Bounds on tf − t0.
    pub duration: Option<Bounds>,
    /// ẋ, one per state.
    pub dynamics: Vec<Dyn>,
    /// The musculoskeletal model whose dynamics this phase uses, if any. Its states are
    /// `q` (coordinates), `u` (speeds), then `a_<muscle>`; its controls `e_<muscle>`, first.
    pub model: Option<Arc<Model>>,
    /// The closed-chain shoulder whose implicit dynamics this phase uses, if any. Its states
    /// are the coordinates, the speeds `u_<q>` and `a_<element>`; its controls `e_<element>`,
    /// `udot_<q>`, the chain forces `F_TS`, `F_AI`, `F_conoid` and the reserves `r_<q>`.
    pub shoulder: Option<Arc<ShoulderOcp>>,
    /// Implicit skeletal dynamics: the tapes `udot_<q>` (one per coordinate) that the u-state
    /// defects use; the transcription adds the inverse-dynamics residual rows.
    pub implicit_udot: Option<Vec<Tape>>,
    /// Path constraints.
    pub path: Vec<Constraint>,
    /// Integrals (their bounds are on the integral's value).
    pub integrals: Vec<Constraint>,
    /// Mesh settings.
    pub mesh: MeshSpec,
}

impl Phase {
    /// Number of phase slots (states, controls, parameters, t).
    pub fn num_slots(&self, num_params: usize) -> usize {
        self.states.len() + self.controls.len() + num_params + 1
    }
    /// Slot of `t`.
    pub fn time_slot(&self, num_params: usize) -> usize {
        self.states.len() + self.controls.len() + num_params
    }
}

/// Where a state's derivative comes from.
#[derive(Debug, Clone)]
pub enum Dyn {
    /// An expression over the phase slots.
    Expr(Tape),
    /// u̇_j from the model's skeleton and muscles.
    ModelAcceleration(usize),
    /// ȧ_i from the model's activation dynamics.
    ModelActivation(usize),
}

impl Phase {
    /// ẋ at one instant; `slots` are the phase slots (states, controls, parameters, t), on
    /// any dual number (the forward simulation's Jacobian) or f64.
    pub fn state_derivative<D: num_dual::DualNum<Primitive = f64> + Copy>(
        &self,
        slots: &[D],
        out: &mut [D],
    ) {
        let nx = self.states.len();
        let mut ws: Vec<D> = Vec::new();
        let mut acc: Option<Vec<D>> = None;
        for (s, d) in self.dynamics.iter().enumerate() {
            out[s] = match d {
                Dyn::Expr(t) => t.eval(slots, &mut ws),
                Dyn::ModelAcceleration(j) => {
                    let m = self.model.as_ref().expect("model phase");
                    let a = acc.get_or_insert_with(|| {
                        let nd = m.ndof();
                        let nm = m.muscles.len();
                        let mut udot = vec![D::zero(); nd];
                        m.accelerations(
                            &slots[..nd],
                            &slots[nd..2 * nd],
                            &slots[2 * nd..2 * nd + nm],
                            &mut udot,
                        );
                        udot
                    });
                    a[*j]
                }
                Dyn::ModelActivation(i) => {
                    let m = self.model.as_ref().expect("model phase");
                    let nd = m.ndof();
                    m.activation.derivative(slots[nx + i], slots[2 * nd + i])
                }
            };
        }
    }
}

/// What an endpoint slot of an event or objective tape stands for.
#[derive(Debug, Clone, PartialEq)]
pub enum EndpointSlot {
    /// State at the phase start.
    Initial {
        /// phase
        phase: usize,
        /// state
        state: usize,
    },
    /// State at the phase end.
    Final {
        /// phase
        phase: usize,
        /// state
        state: usize,
    },
    /// Phase start time.
    T0(usize),
    /// Phase end time.
    Tf(usize),
    /// The value of a phase integral.
    Integral {
        /// phase
        phase: usize,
        /// integral
        index: usize,
    },
    /// A static parameter.
    Parameter(usize),
    /// A state at a fixed time inside a fixed-time phase, from the collocation polynomial.
    Sample {
        /// phase
        phase: usize,
        /// state
        state: usize,
        /// time
        time: f64,
    },
}

/// A named, weighted objective term over endpoint slots.
#[derive(Debug, Clone)]
pub struct ObjectiveTerm {
    /// Name.
    pub name: String,
    /// Weight applied to the tape (the sense is already in it for `minimize`/`maximize`).
    pub weight: f64,
    /// Compiled expression.
    pub tape: Tape,
}

/// A static parameter.
#[derive(Debug, Clone)]
pub struct Parameter {
    /// Name.
    pub name: String,
    /// Bounds.
    pub bounds: Bounds,
    /// Guess.
    pub guess: f64,
}

/// An equality between endpoint values of two phases: `from.end - to.start = 0`.
#[derive(Debug, Clone, PartialEq)]
pub struct Link {
    /// Left-hand slot.
    pub a: EndpointSlot,
    /// Right-hand slot.
    pub b: EndpointSlot,
}

/// The resolved problem.
#[derive(Debug, Clone)]
pub struct Problem {
    /// Name.
    pub name: String,
    /// Reference optimum (value, relative tolerance).
    pub reference: Option<(f64, f64)>,
    /// Static parameters.
    pub parameters: Vec<Parameter>,
    /// Phases.
    pub phases: Vec<Phase>,
    /// The meaning of each endpoint slot used by events and objective terms.
    pub endpoint_slots: Vec<EndpointSlot>,
    /// Event constraints over endpoint slots.
    pub events: Vec<Constraint>,
    /// Linkage equalities.
    pub links: Vec<Link>,
    /// Minimise or maximise (reported objective = the user's expression; Ipopt minimises).
    pub sense: Sense,
    /// Objective terms; their weighted sum is minimised (a maximised expression has weight −1).
    pub objective: Vec<ObjectiveTerm>,
    /// Ipopt options.
    pub solver: IpoptOptions,
    /// Scaling mode.
    pub scaling: ScalingSpec,
    /// Mesh refinement, if on.
    pub refine: Option<crate::transcription::refine::RefineSettings>,
    /// A table to take the initial guess from.
    pub guess: Option<Table>,
    /// Build the initial guess of the model phases by IFDO.
    pub ifdo_guess: bool,
    /// The variables of `tracking` cost terms, with their references (for outputs and plots).
    pub tracking: Vec<Tracked>,
}

/// A variable of a `tracking` cost term and its reference.
#[derive(Debug, Clone)]
pub struct Tracked {
    /// The cost term.
    pub cost: String,
    /// The phase.
    pub phase: usize,
    /// The tracked state or control.
    pub variable: String,
    /// True for a control.
    pub control: bool,
    /// The recording's signal.
    pub signal: String,
    /// What is compared.
    pub kind: TrackKind,
    /// The normalisation s.
    pub scale: f64,
    /// The recording.
    pub file: std::path::PathBuf,
    /// Problem times of the reference samples (the window, uniformly resampled).
    pub time: Vec<f64>,
    /// The reference (filtered; for `speed` its derivative) at `time`.
    pub reference: Vec<f64>,
    /// The mapped recording before resampling and filtering, in problem time (empty for
    /// `speed` terms).
    pub measured: (Vec<f64>, Vec<f64>),
}

/// A compiled expression must not hold a NaN or infinite constant: it would make every
/// evaluation fail.
fn finite_tape(file: &SpecFile, path: &str, src: &str, tape: Tape) -> Result<Tape, SpecError> {
    match tape.non_finite_constant() {
        None => Ok(tape),
        Some(c) => Err(expr_error(
            file,
            path,
            src,
            &ExprError::new(
                expr::ExprErrorKind::Other,
                expr::Span::new(0, src.len()),
                format!("the expression has the constant {c} (from a division by zero, a logarithm or root of a negative number, or an overflow)"),
            ),
        )),
    }
}

fn expr_error(file: &SpecFile, path: &str, src: &str, e: &ExprError) -> SpecError {
    let mut err = file.error_at(path, format!("{e} (in `{src}`)"));
    // Point inside the expression when the scalar is on one line.
    err.column += file.scalar_offset(path) + e.span.start;
    err
}

struct PhaseResolver<'a> {
    names: HashMap<&'a str, usize>,
    consts: HashMap<&'a str, f64>,
    aux: &'a IndexMap<String, Ast>,
    tables: &'a IndexMap<String, Table>,
}

impl Resolver for PhaseResolver<'_> {
    fn ident(&self, name: &str) -> Option<Resolved<'_>> {
        if let Some(&i) = self.names.get(name) {
            return Some(Resolved::Input(i));
        }
        if let Some(a) = self.aux.get(name) {
            return Some(Resolved::Inline {
                name: name.to_string(),
                ast: a,
            });
        }
        self.consts.get(name).map(|&c| Resolved::Constant(c))
    }
    fn table(&self, table: &str, column: &str) -> Option<(Vec<f64>, Vec<f64>)> {
        let t = self.tables.get(table)?;
        let y = t.column(column)?;
        Some((t.columns[0].1.clone(), y.to_vec()))
    }
}

struct EndpointResolver<'a> {
    spec: &'a ProblemSpec,
    phase_names: Vec<String>,
    consts: HashMap<&'a str, f64>,
    params: HashMap<&'a str, usize>,
    slots: std::cell::RefCell<Vec<EndpointSlot>>,
}

impl EndpointResolver<'_> {
    fn slot(&self, s: EndpointSlot) -> usize {
        let mut v = self.slots.borrow_mut();
        if let Some(i) = v.iter().position(|x| *x == s) {
            return i;
        }
        v.push(s);
        v.len() - 1
    }
    fn phase_index(&self, name: &str) -> Option<usize> {
        if let Some(i) = self.phase_names.iter().position(|n| n == name) {
            return Some(i);
        }
        let k: usize = name.strip_prefix('p')?.parse().ok()?;
        (k >= 1 && k <= self.phase_names.len()).then(|| k - 1)
    }
    /// Splits `p1.final` into (phase, "final"); bare names refer to the only phase.
    fn split<'n>(&self, name: &'n str) -> Option<(usize, &'n str)> {
        match name.rsplit_once('.') {
            Some((p, rest)) => Some((self.phase_index(p)?, rest)),
            None if self.phase_names.len() == 1 => Some((0, name)),
            None => None,
        }
    }
    fn state_index(&self, phase: usize, name: &str) -> Option<usize> {
        self.spec.phases[phase]
            .states
            .iter()
            .position(|s| s.name == name)
    }
}

impl Resolver for EndpointResolver<'_> {
    fn ident(&self, name: &str) -> Option<Resolved<'_>> {
        if let Some(&k) = self.params.get(name) {
            return Some(Resolved::Input(self.slot(EndpointSlot::Parameter(k))));
        }
        if let Some((p, rest)) = self.split(name) {
            let ph = &self.spec.phases[p];
            match rest {
                "t0" => return Some(Resolved::Input(self.slot(EndpointSlot::T0(p)))),
                "tf" => return Some(Resolved::Input(self.slot(EndpointSlot::Tf(p)))),
                _ => {}
            }
            if let Some(k) = ph.integrals.iter().position(|i| i.name == rest) {
                return Some(Resolved::Input(
                    self.slot(EndpointSlot::Integral { phase: p, index: k }),
                ));
            }
        }
        self.consts.get(name).map(|&c| Resolved::Constant(c))
    }
    fn call(&self, name: &str, args: &[Ast]) -> Result<Option<Resolved<'_>>, String> {
        let Some((p, what)) = self.split(name) else {
            if let Some((ph, "initial" | "final")) = name.rsplit_once('.') {
                return Err(format!(
                    "no phase '{ph}'; the phases are {}",
                    self.phase_names
                        .iter()
                        .map(|n| format!("'{n}'"))
                        .collect::<Vec<_>>()
                        .join(", ")
                ));
            }
            return Ok(None);
        };
        if what != "initial" && what != "final" {
            return Ok(None);
        }
        let [Ast::Ident { name: sname, .. }] = args else {
            return Err(format!("{name}() takes one state name"));
        };
        let Some(s) = self.state_index(p, sname) else {
            let names = self.spec.phases[p].states.iter().map(|s| s.name.as_str());
            let hint = nearest(sname, names)
                .map(|n| format!("; did you mean `{n}`?"))
                .unwrap_or_default();
            return Err(format!(
                "phase '{}' has no state '{sname}'{hint}",
                self.phase_names[p]
            ));
        };
        let slot = if what == "initial" {
            EndpointSlot::Initial { phase: p, state: s }
        } else {
            EndpointSlot::Final { phase: p, state: s }
        };
        Ok(Some(Resolved::Input(self.slot(slot))))
    }
}

fn check_bounds(file: &SpecFile, path: &str, b: &Bounds) -> Result<(), SpecError> {
    for (v, side) in [(b.lower, "lower"), (b.upper, "upper"), (b.guess, "guess")] {
        if let Some(v) = v {
            if v.is_nan() {
                return Err(file.error_at(&format!("{path}.{side}"), "NaN is not a valid bound"));
            }
        }
    }
    if b.lower == Some(f64::INFINITY) || b.upper == Some(f64::NEG_INFINITY) {
        let (side, v) = if b.lower == Some(f64::INFINITY) {
            ("lower", "inf")
        } else {
            ("upper", "-inf")
        };
        return Err(file.error_at(
            &format!("{path}.{side}"),
            format!("{side} bound {v} admits no value (leave the side out for no bound)"),
        ));
    }
    if let Some(g) = b.guess {
        check_guess(file, &format!("{path}.guess"), g)?;
    }
    if b.lo() > b.hi() {
        return Err(file.error_at(
            path,
            format!("lower bound {} is above upper bound {}", b.lo(), b.hi()),
        ));
    }
    Ok(())
}

fn check_guess(file: &SpecFile, path: &str, g: f64) -> Result<(), SpecError> {
    if g.is_finite() {
        Ok(())
    } else {
        Err(file.error_at(path, format!("a guess must be finite, got {g}")))
    }
}

fn check_profile(
    file: &SpecFile,
    path: &str,
    g: &Option<crate::spec::GuessSpec>,
) -> Result<(), SpecError> {
    match g {
        Some(crate::spec::GuessSpec::Constant(v)) => check_guess(file, path, *v),
        Some(crate::spec::GuessSpec::Profile(vs)) => {
            for (k, v) in vs.iter().enumerate() {
                check_guess(file, &format!("{path}[{k}]"), *v)?;
            }
            Ok(())
        }
        None => Ok(()),
    }
}

fn opt_bounds(lower: Option<f64>, upper: Option<f64>) -> Bounds {
    Bounds {
        lower,
        upper,
        guess: None,
    }
}

fn check_name(file: &SpecFile, path: &str, name: &str) -> Result<(), SpecError> {
    let ok = !name.is_empty()
        && name
            .chars()
            .next()
            .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
    if !ok {
        return Err(file.error_at(
            path,
            format!(
                "'{name}' is not a valid name (letters, digits and _, not starting with a digit)"
            ),
        ));
    }
    if ["t", "pi"].contains(&name) {
        return Err(file.error_at(path, format!("'{name}' is reserved")));
    }
    Ok(())
}

/// Resolves a parsed problem file.
pub fn resolve(file: &SpecFile) -> Result<Problem, SpecError> {
    let spec = &file.spec;
    if spec.phases.is_empty() {
        return Err(file.error_at("phases", "a problem needs at least one phase"));
    }
    // the model
    let (model, shoulder) = load_models(file)?;
    // data tables
    let mut tables = IndexMap::new();
    for (name, d) in &spec.data {
        let path = format!("data.{name}");
        if d.file.is_none() {
            check_inline_columns(file, &path, d)?;
        }
        // errors of a file point at `file`, the rest at the table
        let at = match (&d.file, d.columns.is_empty()) {
            (Some(_), true) => format!("{path}.file"),
            _ => path,
        };
        let t = load_table(&file.dir, d).map_err(|m| file.error_at(&at, m))?;
        tables.insert(name.clone(), t);
    }
    // constants
    let mut consts: HashMap<&str, f64> = HashMap::new();
    for (k, v) in &spec.constants {
        check_name(file, &format!("constants.{k}"), k)?;
        if !v.is_finite() {
            return Err(file.error_at(&format!("constants.{k}"), "constants must be finite"));
        }
        consts.insert(k, *v);
    }
    // parameters
    let mut parameters = Vec::new();
    let mut params: HashMap<&str, usize> = HashMap::new();
    for (i, p) in spec.parameters.iter().enumerate() {
        let path = format!("parameters[{i}]");
        check_name(file, &format!("{path}.name"), &p.name)?;
        let b = opt_bounds(p.lower, p.upper);
        check_bounds(file, &path, &b)?;
        if let Some(g) = p.guess {
            check_guess(file, &format!("{path}.guess"), g)?;
        }
        if params.insert(&p.name, i).is_some() {
            return Err(file.error_at(
                &format!("{path}.name"),
                format!("duplicate parameter '{}'", p.name),
            ));
        }
        let guess = p.guess.unwrap_or(match (p.lower, p.upper) {
            (Some(a), Some(b)) => 0.5 * (a + b),
            (Some(a), None) => a.max(0.0).max(a),
            (None, Some(b)) => b.min(0.0),
            (None, None) => 0.0,
        });
        parameters.push(Parameter {
            name: p.name.clone(),
            bounds: b,
            guess,
        });
    }
    let np = parameters.len();
    let phase_names: Vec<String> = spec
        .phases
        .iter()
        .enumerate()
        .map(|(i, p)| p.name.clone().unwrap_or_else(|| format!("p{}", i + 1)))
        .collect();
    for (i, n) in phase_names.iter().enumerate() {
        if phase_names[..i].contains(n) {
            return Err(file.error_at(
                &format!("phases[{i}].name"),
                format!("duplicate phase name '{n}'"),
            ));
        }
    }

    // tracking terms: recordings loaded and processed, registered as hidden tables
    let tracks = tracking::load_tracks(file, &phase_names)?;
    for tr in &tracks {
        tables.insert(tr.table.clone(), tr.hidden.clone());
    }
    let phase_times = tracking::phase_times(file, &phase_names, &tracks)?;
    let mut cost_integrals: HashMap<(usize, usize), usize> = HashMap::new();
    let mut tracking: Vec<Tracked> = Vec::new();

    let mut phases = Vec::new();
    let mut nlp_bytes = 0.0;
    for (pi, ps) in spec.phases.iter().enumerate() {
        let pp = format!("phases[{pi}]");
        check_bounds(file, &format!("{pp}.t0"), &ps.t0)?;
        check_bounds(file, &format!("{pp}.tf"), &ps.tf)?;
        if let Some(d) = &ps.duration {
            check_bounds(file, &format!("{pp}.duration"), d)?;
        }
        if ps.t0.lo() > ps.tf.hi() {
            return Err(file.error_at(
                &format!("{pp}.tf"),
                "the initial time's lower bound exceeds the final time's upper bound",
            ));
        }
        let (eff_states, eff_controls) = match (&model, &shoulder) {
            (Some(m), _) => model_variables(
                file,
                &pp,
                ps,
                m,
                spec.model.as_ref().map(|u| u.dynamics)
                    == Some(crate::spec::ModelDynamicsSpec::Implicit),
            )?,
            (None, Some(sh)) => shoulder_variables(file, &pp, ps, sh)?,
            (None, None) => (ps.states.clone(), ps.controls.clone()),
        };
        if eff_states.is_empty() {
            return Err(file.error_at(&format!("{pp}.states"), "a phase needs at least one state"));
        }
        let mut names: HashMap<&str, usize> = HashMap::new();
        let mut states = Vec::new();
        for (i, s) in eff_states.iter().enumerate() {
            let sp = format!("{pp}.states[{i}]");
            check_name(file, &format!("{sp}.name"), &s.name)?;
            let b = opt_bounds(s.lower, s.upper);
            check_bounds(file, &sp, &b)?;
            check_bounds(file, &format!("{sp}.initial"), &s.initial)?;
            check_bounds(file, &format!("{sp}.final"), &s.final_)?;
            check_profile(file, &format!("{sp}.guess"), &s.guess)?;
            for (which, eb) in [("initial", &s.initial), ("final", &s.final_)] {
                if eb.lo().max(b.lo()) > eb.hi().min(b.hi()) {
                    return Err(file.error_at(
                        &format!("{sp}.{which}"),
                        format!(
                            "the {which} bounds [{}, {}] lie outside the state bounds [{}, {}]",
                            eb.lo(),
                            eb.hi(),
                            b.lo(),
                            b.hi()
                        ),
                    ));
                }
            }
            if names.insert(&s.name, i).is_some() {
                return Err(file.error_at(
                    &format!("{sp}.name"),
                    format!("duplicate name '{}'", s.name),
                ));
            }
            states.push(Variable {
                name: s.name.clone(),
                unit: s.unit.clone().unwrap_or_default(),
                bounds: b,
                initial: s.initial,
                final_: s.final_,
                guess: s.guess.clone(),
            });
        }
        let nx = states.len();
        let mut controls = Vec::new();
        for (i, c) in eff_controls.iter().enumerate() {
            let cp = format!("{pp}.controls[{i}]");
            check_name(file, &format!("{cp}.name"), &c.name)?;
            let b = opt_bounds(c.lower, c.upper);
            check_bounds(file, &cp, &b)?;
            check_profile(file, &format!("{cp}.guess"), &c.guess)?;
            if names.insert(&c.name, nx + i).is_some() {
                return Err(file.error_at(
                    &format!("{cp}.name"),
                    format!("duplicate name '{}'", c.name),
                ));
            }
            controls.push(Variable {
                name: c.name.clone(),
                unit: c.unit.clone().unwrap_or_default(),
                bounds: b,
                initial: Bounds::default(),
                final_: Bounds::default(),
                guess: c.guess.clone(),
            });
        }
        let nu = controls.len();
        for (k, p) in spec.parameters.iter().enumerate() {
            if names.contains_key(p.name.as_str()) {
                return Err(file.error_at(
                    &format!("parameters[{k}].name"),
                    format!(
                        "parameter '{}' has the name of a state or control of phase '{}'",
                        p.name, phase_names[pi]
                    ),
                ));
            }
            names.insert(&p.name, nx + nu + k);
        }
        names.insert("t", nx + nu + np);
        let mut pconsts = consts.clone();
        for (k, v) in &ps.constants {
            check_name(file, &format!("{pp}.constants.{k}"), k)?;
            pconsts.insert(k, *v);
        }
        // aux: parse all first; cycles are found while compiling
        let mut aux = IndexMap::new();
        for (k, src) in &ps.aux {
            let path = format!("{pp}.aux.{k}");
            check_name(file, &path, k)?;
            if names.contains_key(k.as_str()) {
                return Err(
                    file.error_at_key(&path, format!("auxiliary '{k}' has the name of a variable"))
                );
            }
            let ast = expr::parse(src).map_err(|e| expr_error(file, &path, src, &e))?;
            aux.insert(k.clone(), ast);
        }
        let resolver = PhaseResolver {
            names: names.clone(),
            consts: pconsts,
            aux: &aux,
            tables: &tables,
        };
        let compile = |path: &str, src: &str| -> Result<Tape, SpecError> {
            let ast = expr::parse(src).map_err(|e| expr_error(file, path, src, &e))?;
            let tape =
                expr::compile(&ast, &resolver).map_err(|e| expr_error(file, path, src, &e))?;
            finite_tape(file, path, src, tape)
        };
        // every aux must compile on its own (reports cycles at the definition)
        for (k, src) in &ps.aux {
            compile(&format!("{pp}.aux.{k}"), src)?;
        }
        // dynamics: one per state, keyed by name, or from the model
        let mut dynamics = Vec::new();
        if model.is_some() || shoulder.is_some() {
            if let Some(k) = ps.dynamics.keys().next() {
                return Err(file.error_at_key(
                    &format!("{pp}.dynamics.{k}"),
                    "the dynamics of this phase come from the model; remove `dynamics`",
                ));
            }
        }
        if let Some(sh) = &shoulder {
            let m = &sh.model;
            for c in &m.coordinates {
                dynamics.push(Dyn::Expr(compile(
                    &format!("{pp}.states"),
                    &format!("u_{}", c.name),
                )?));
            }
            for c in &m.coordinates {
                dynamics.push(Dyn::Expr(compile(
                    &format!("{pp}.states"),
                    &format!("udot_{}", c.name),
                )?));
            }
            for (i, e) in m.elements.iter().enumerate() {
                let src = sh.activation_expr(i, &format!("e_{}", e.name), &format!("a_{}", e.name));
                dynamics.push(Dyn::Expr(compile(&format!("{pp}.states"), &src)?));
            }
        } else if let Some(m) = &model {
            if let Some(k) = ps.dynamics.keys().next() {
                return Err(file.error_at_key(
                    &format!("{pp}.dynamics.{k}"),
                    "the dynamics of this phase come from the model; remove `dynamics`",
                ));
            }
            let nd = m.ndof();
            for (j, c) in m.coordinates.iter().enumerate() {
                let _ = j;
                dynamics.push(Dyn::Expr(compile(&format!("{pp}.states"), &c.speed)?));
            }
            for j in 0..nd {
                dynamics.push(Dyn::ModelAcceleration(j));
            }
            for i in 0..m.muscles.len() {
                dynamics.push(Dyn::ModelActivation(i));
            }
        } else {
            for k in ps.dynamics.keys() {
                if !eff_states.iter().any(|s| &s.name == k) {
                    let hint = nearest(k, eff_states.iter().map(|s| s.name.as_str()))
                        .map(|n| format!("; did you mean `{n}`?"))
                        .unwrap_or_default();
                    return Err(file.error_at_key(
                        &format!("{pp}.dynamics.{k}"),
                        format!("'{k}' is not a state of this phase{hint}"),
                    ));
                }
            }
            for s in &eff_states {
                let Some(src) = ps.dynamics.get(&s.name) else {
                    return Err(file.error_at(
                        &format!("{pp}.dynamics"),
                        format!(
                            "no dynamics for state '{}': {} states but {} dynamics",
                            s.name,
                            eff_states.len(),
                            ps.dynamics.len()
                        ),
                    ));
                };
                dynamics.push(Dyn::Expr(compile(
                    &format!("{pp}.dynamics.{}", s.name),
                    src,
                )?));
            }
        }
        let mut path = Vec::new();
        for (i, c) in ps.path.iter().enumerate() {
            let cp = format!("{pp}.path[{i}]");
            let b = opt_bounds(c.lower, c.upper);
            check_bounds(file, &cp, &b)?;
            path.push(Constraint {
                name: c.name.clone().unwrap_or_else(|| format!("path{i}")),
                tape: compile(&format!("{cp}.expr"), &c.expr)?,
                bounds: b,
            });
        }
        let mut integrals = Vec::new();
        for (i, q) in ps.integrals.iter().enumerate() {
            let qp = format!("{pp}.integrals[{i}]");
            check_name(file, &format!("{qp}.name"), &q.name)?;
            let b = opt_bounds(q.lower, q.upper);
            check_bounds(file, &qp, &b)?;
            integrals.push(Constraint {
                name: q.name.clone(),
                tape: compile(&format!("{qp}.integrand"), &q.integrand)?,
                bounds: b,
            });
        }
        // integral cost terms become hidden integrals of their phase
        for (ci, c) in spec.objective.costs.iter().enumerate() {
            if let CostKind::Effort {
                phase,
                controls: which,
                states: effort_states,
            } = &c.kind
            {
                let mine = match phase {
                    None => true,
                    Some(ph) => phase_index(&phase_names, ph) == Some(pi),
                };
                if mine {
                    let names: Vec<&str> = eff_controls.iter().map(|c| c.name.as_str()).collect();
                    let mut list: Vec<String> = match which {
                        Some(v) => tracking::expand_names(v, &names),
                        None if effort_states.is_some() => Vec::new(),
                        // in a model phase: the muscle excitations (not the implicit udot_*)
                        None => eff_controls
                            .iter()
                            .filter(|c| {
                                (model.is_none() && shoulder.is_none()) || c.name.starts_with("e_")
                            })
                            .map(|c| c.name.clone())
                            .collect(),
                    };
                    for (k, n) in list.iter().enumerate() {
                        if !eff_controls.iter().any(|c| &c.name == n) {
                            return Err(file.error_at(
                                &format!("objective.costs[{ci}].controls[{k}]"),
                                format!("phase '{}' has no control '{n}'", phase_names[pi]),
                            ));
                        }
                    }
                    if let Some(v) = effort_states {
                        let names: Vec<&str> = eff_states.iter().map(|s| s.name.as_str()).collect();
                        let more = tracking::expand_names(v, &names);
                        for (k, n) in more.iter().enumerate() {
                            if !names.contains(&n.as_str()) {
                                return Err(file.error_at(
                                    &format!("objective.costs[{ci}].states[{k}]"),
                                    format!("phase '{}' has no state '{n}'", phase_names[pi]),
                                ));
                            }
                        }
                        list.extend(more);
                    }
                    if list.is_empty() {
                        return Err(file.error_at(
                            &format!("objective.costs[{ci}]"),
                            format!(
                                "phase '{}' has no controls for an effort cost",
                                phase_names[pi]
                            ),
                        ));
                    }
                    let src: Vec<String> = list.iter().map(|n| format!("{n}^2")).collect();
                    cost_integrals.insert((ci, pi), integrals.len());
                    integrals.push(Constraint {
                        name: format!("__cost_{}", c.name),
                        tape: compile(&format!("objective.costs[{ci}]"), &src.join(" + "))?,
                        // a sum of squares: its integral cannot be negative (keeps the
                        // solver's iterates from trading a negative cost for infeasibility)
                        bounds: opt_bounds(Some(0.0), None),
                    });
                }
            }
            if let CostKind::Integral { phase, integrand } = &c.kind {
                let Some(idx) = phase_index(&phase_names, phase) else {
                    continue;
                };
                if idx == pi {
                    cost_integrals.insert((ci, pi), integrals.len());
                    integrals.push(Constraint {
                        name: format!("__cost_{}", c.name),
                        tape: compile(&format!("objective.costs[{ci}].integrand"), integrand)?,
                        bounds: Bounds::default(),
                    });
                }
            }
        }
        // tracking terms too, over the hidden tables of their recordings
        for tr in tracks.iter().filter(|t| t.phases.contains(&pi)) {
            let vars = tracking::variables(
                file,
                tr,
                &phase_names[pi],
                &eff_states,
                &eff_controls,
                model.as_deref(),
                &consts,
            )?;
            cost_integrals.insert((tr.ci, pi), integrals.len());
            integrals.push(Constraint {
                name: format!("__cost_{}", spec.objective.costs[tr.ci].name),
                tape: compile(
                    &format!("objective.costs[{}]", tr.ci),
                    &tracking::integrand(tr, &vars),
                )?,
                bounds: opt_bounds(Some(0.0), None),
            });
            tracking.extend(tracking::tracked(
                tr,
                pi,
                &spec.objective.costs[tr.ci].name,
                vars,
            ));
        }
        let mesh = ps.mesh.clone().unwrap_or_else(|| spec.mesh.clone());
        // point at the mesh the phase uses: its own, or the top-level one
        let mesh_path = match ps.mesh {
            Some(_) => format!("{pp}.mesh"),
            None => "mesh".to_string(),
        };
        check_mesh(file, &mesh_path, &mesh)?;
        phases.push(Phase {
            name: phase_names[pi].clone(),
            states,
            controls,
            t0: phase_times
                .get(&pi)
                .map_or(ps.t0, |&(a, _)| Bounds::fixed(a)),
            tf: phase_times
                .get(&pi)
                .map_or(ps.tf, |&(_, b)| Bounds::fixed(b)),
            duration: ps.duration,
            implicit_udot: match (&model, spec.model.as_ref().map(|u| u.dynamics)) {
                (Some(m), Some(crate::spec::ModelDynamicsSpec::Implicit)) => Some(
                    m.coordinates
                        .iter()
                        .map(|c| compile(&format!("{pp}.states"), &format!("udot_{}", c.name)))
                        .collect::<Result<Vec<_>, _>>()?,
                ),
                _ => None,
            },
            dynamics,
            model: model.clone(),
            shoulder: shoulder.clone(),
            path,
            integrals,
            mesh,
        });
        let ph = phases.last().expect("just pushed");
        nlp_bytes += mesh_bytes(ph);
        check_mesh_size(file, &mesh_path, ph, nlp_bytes)?;
    }

    // events and objective over endpoint slots
    let er = EndpointResolver {
        spec,
        phase_names: phase_names.clone(),
        consts: consts.clone(),
        params,
        slots: std::cell::RefCell::new(Vec::new()),
    };
    let compile_ep = |path: &str, src: &str| -> Result<Tape, SpecError> {
        let ast = expr::parse(src).map_err(|e| expr_error(file, path, src, &e))?;
        let tape = expr::compile(&ast, &er).map_err(|e| expr_error(file, path, src, &e))?;
        finite_tape(file, path, src, tape)
    };
    let mut events = Vec::new();
    for (i, e) in spec.events.iter().enumerate() {
        let ep = format!("events[{i}]");
        let b = match e.equals {
            Some(v) => {
                if e.lower.is_some() || e.upper.is_some() {
                    return Err(
                        file.error_at(&ep, "give either `equals` or `lower`/`upper`, not both")
                    );
                }
                if !v.is_finite() {
                    return Err(file.error_at(
                        &format!("{ep}.equals"),
                        format!("`equals` must be finite, got {v}"),
                    ));
                }
                Bounds::fixed(v)
            }
            None => opt_bounds(e.lower, e.upper),
        };
        check_bounds(file, &ep, &b)?;
        events.push(Constraint {
            name: e.name.clone().unwrap_or_else(|| format!("event{i}")),
            tape: compile_ep(&format!("{ep}.expr"), &e.expr)?,
            bounds: b,
        });
    }
    let mut objective = Vec::new();
    let sense = match (&spec.objective.minimize, &spec.objective.maximize) {
        (Some(_), Some(_)) => {
            return Err(file.error_at("objective", "give `minimize` or `maximize`, not both"))
        }
        (None, Some(src)) => {
            objective.push(ObjectiveTerm {
                name: "maximize".into(),
                weight: -1.0,
                tape: compile_ep("objective.maximize", src)?,
            });
            Sense::Maximize
        }
        (Some(src), None) => {
            objective.push(ObjectiveTerm {
                name: "minimize".into(),
                weight: 1.0,
                tape: compile_ep("objective.minimize", src)?,
            });
            Sense::Minimize
        }
        (None, None) => {
            if spec.objective.costs.is_empty() {
                return Err(file.error_at(
                    "objective",
                    "the objective needs `minimize`, `maximize` or `costs`",
                ));
            }
            Sense::Minimize
        }
    };
    for (ci, c) in spec.objective.costs.iter().enumerate() {
        let cp = format!("objective.costs[{ci}]");
        if !c.weight.is_finite() {
            return Err(file.error_at(&format!("{cp}.weight"), "weights must be finite"));
        }
        match &c.kind {
            CostKind::Expression { expr } => objective.push(ObjectiveTerm {
                name: c.name.clone(),
                weight: c.weight,
                tape: compile_ep(&format!("{cp}.expr"), expr)?,
            }),
            CostKind::Effort { phase, .. } => {
                let ps_: Vec<usize> = match phase {
                    None => (0..phases.len()).collect(),
                    Some(ph) => match phase_index(&phase_names, ph) {
                        Some(p) => vec![p],
                        None => {
                            return Err(
                                file.error_at(&format!("{cp}.phase"), format!("no phase '{ph}'"))
                            )
                        }
                    },
                };
                let mut slots = Vec::new();
                for p in ps_ {
                    let index = cost_integrals[&(ci, p)];
                    slots.push(er.slot(EndpointSlot::Integral { phase: p, index }));
                }
                objective.push(ObjectiveTerm {
                    name: c.name.clone(),
                    weight: c.weight,
                    tape: sum_tape(&slots),
                });
            }
            CostKind::Integral { phase, .. } => {
                let Some(p) = phase_index(&phase_names, phase) else {
                    return Err(
                        file.error_at(&format!("{cp}.phase"), format!("no phase '{phase}'"))
                    );
                };
                let index = cost_integrals[&(ci, p)];
                let slot = er.slot(EndpointSlot::Integral { phase: p, index });
                objective.push(ObjectiveTerm {
                    name: c.name.clone(),
                    weight: c.weight,
                    tape: linear_slot_tape(slot),
                });
            }
            CostKind::Tracking { .. } => {
                let tr = tracks.iter().find(|t| t.ci == ci).expect("loaded above");
                let slots: Vec<usize> = tr
                    .phases
                    .iter()
                    .map(|&p| {
                        er.slot(EndpointSlot::Integral {
                            phase: p,
                            index: cost_integrals[&(ci, p)],
                        })
                    })
                    .collect();
                objective.push(ObjectiveTerm {
                    name: c.name.clone(),
                    weight: c.weight,
                    tape: sum_tape(&slots),
                });
            }
            CostKind::DataFit {
                phase,
                data,
                time,
                states,
            } => {
                let Some(p) = phase_index(&phase_names, phase) else {
                    return Err(
                        file.error_at(&format!("{cp}.phase"), format!("no phase '{phase}'"))
                    );
                };
                let (Some(t0), Some(tf)) = (phases[p].t0.fixed_value(), phases[p].tf.fixed_value())
                else {
                    return Err(file.error_at(
                        &format!("{cp}.phase"),
                        "data_fit needs a phase with fixed t0 and tf",
                    ));
                };
                let Some(table) = tables.get(data) else {
                    return Err(
                        file.error_at(&format!("{cp}.data"), format!("no data table '{data}'"))
                    );
                };
                let Some(times) = table.column(time) else {
                    return Err(file.error_at(
                        &format!("{cp}.time"),
                        format!("table '{data}' has no column '{time}'"),
                    ));
                };
                let mut cols = Vec::new();
                for (sname, col) in states {
                    let Some(si) = phases[p].states.iter().position(|s| &s.name == sname) else {
                        return Err(file.error_at_key(
                            &format!("{cp}.states.{sname}"),
                            format!("no state '{sname}' in phase '{phase}'"),
                        ));
                    };
                    let Some(y) = table.column(col) else {
                        return Err(file.error_at(
                            &format!("{cp}.states.{sname}"),
                            format!("table '{data}' has no column '{col}'"),
                        ));
                    };
                    cols.push((si, y));
                }
                for (j, &tj) in times.iter().enumerate() {
                    if !(t0 - 1e-12..=tf + 1e-12).contains(&tj) {
                        return Err(file.error_at(
                            &format!("{cp}.time"),
                            format!("measurement time {tj} lies outside the phase [{t0}, {tf}]"),
                        ));
                    }
                    // Σ_s (slot_s − y_sj)²
                    let terms: Vec<(usize, f64)> = cols
                        .iter()
                        .map(|&(si, y)| {
                            (
                                er.slot(EndpointSlot::Sample {
                                    phase: p,
                                    state: si,
                                    time: tj,
                                }),
                                y[j],
                            )
                        })
                        .collect();
                    objective.push(ObjectiveTerm {
                        name: c.name.clone(),
                        weight: c.weight,
                        tape: squares_tape(&terms),
                    });
                }
            }
        }
    }
    // linkage
    let mut links = Vec::new();
    for (i, l) in spec.linkage.iter().enumerate() {
        let lp = format!("linkage[{i}]");
        let mut idx = [0usize; 2];
        for k in 0..2 {
            idx[k] = phase_index(&phase_names, &l.phases[k]).ok_or_else(|| {
                file.error_at(
                    &format!("{lp}.phases[{k}]"),
                    format!("no phase '{}'", l.phases[k]),
                )
            })?;
        }
        let (a, b) = (idx[0], idx[1]);
        if a == b {
            return Err(file.error_at(
                &format!("{lp}.phases"),
                "a phase cannot be linked to itself",
            ));
        }
        let names: Vec<String> = if l.states.len() == 1 && l.states[0] == "*" {
            phases[a]
                .states
                .iter()
                .map(|s| s.name.clone())
                .filter(|n| phases[b].states.iter().any(|s| &s.name == n))
                .collect()
        } else {
            l.states.clone()
        };
        for (k, n) in names.iter().enumerate() {
            let sa = phases[a].states.iter().position(|s| &s.name == n);
            let sb = phases[b].states.iter().position(|s| &s.name == n);
            let (Some(sa), Some(sb)) = (sa, sb) else {
                return Err(file.error_at(
                    &format!("{lp}.states[{k}]"),
                    format!("state '{n}' is not in both phases"),
                ));
            };
            links.push(Link {
                a: EndpointSlot::Final {
                    phase: a,
                    state: sa,
                },
                b: EndpointSlot::Initial {
                    phase: b,
                    state: sb,
                },
            });
        }
        if l.time {
            links.push(Link {
                a: EndpointSlot::Tf(a),
                b: EndpointSlot::T0(b),
            });
        }
    }
    if shoulder.is_some() {
        let g = spec.guess.as_ref();
        let ifdo_asked = g.is_some_and(|g| g.method == Some(crate::spec::GuessMethod::Ifdo));
        let task = g
            .and_then(|g| g.file.as_ref())
            .is_some_and(|f| crate::inverse::shoulder::is_task(&file.dir.join(f)));
        if ifdo_asked && !task {
            return Err(file.error_at(
                "guess.method",
                "the shoulder's IFDO path comes from a shoulder inverse task: give it as \
                 `guess: {file: <task>.yaml}`",
            ));
        }
    }
    let solver =
        IpoptOptions {
            tolerance: spec.solver.tolerance,
            acceptable_tolerance: spec.solver.acceptable_tolerance,
            constraint_tolerance: spec.solver.constraint_tolerance,
            max_iterations: spec.solver.max_iterations,
            max_wall_time: spec.solver.max_wall_time,
            print_level: spec.solver.print_level,
            // the shoulder's terms have exact first derivatives only
            hessian: spec.solver.hessian,
            scaling: match spec.scaling {
                ScalingSpec::Gradient => crate::nlp::ScalingMethod::GradientBased,
                ScalingSpec::Bounds => crate::nlp::ScalingMethod::User,
                ScalingSpec::None => crate::nlp::ScalingMethod::None,
            },
            linear_solver: spec.solver.linear_solver.parse().map_err(
                |e: crate::nlp::NlpError| file.error_at("solver.linear_solver", e.to_string()),
            )?,
            mu_init: spec.solver.mu_init,
            ..IpoptOptions::default()
        };
    solver
        .validate()
        .map_err(|e| file.error_at("solver", e.to_string()))?;
    let endpoint_slots = er.slots.into_inner();
    Ok(Problem {
        name: spec.name.clone(),
        reference: spec
            .reference
            .as_ref()
            .map(|r| (r.objective, r.tolerance_rel)),
        parameters,
        phases,
        endpoint_slots,
        events,
        links,
        sense,
        objective,
        solver,
        scaling: spec.scaling,
        refine: refine_settings(file, &spec.mesh)?,
        guess: match spec.guess.as_ref().and_then(|g| g.file.as_ref()) {
            None => None,
            Some(g) if crate::inverse::shoulder::is_task(&file.dir.join(g)) => {
                // a shoulder inverse task: its IFDO path
                let inv = crate::inverse::shoulder::run_task_file(&file.dir.join(g))
                    .map_err(|m| file.error_at("guess.file", m))?;
                Some(inv.guess_table(shoulder.as_ref().map_or(0.0, |s| s.reserve)))
            }
            Some(g) => {
                let t = data::read_file(&file.dir.join(g))
                    .map_err(|m| file.error_at("guess.file", m))?;
                if t.column("time").is_none() {
                    return Err(file.error_at(
                        "guess.file",
                        format!("{} has no `time` column", g.display()),
                    ));
                }
                Some(t)
            }
        },
        ifdo_guess: model.is_some()
            && match spec.guess.as_ref() {
                None => true,
                Some(g) => match g.method {
                    Some(crate::spec::GuessMethod::Ifdo) => true,
                    Some(crate::spec::GuessMethod::Linear) => false,
                    None => g.file.is_none(),
                },
            },
        tracking,
    })
}

fn phase_index(names: &[String], name: &str) -> Option<usize> {
    if let Some(i) = names.iter().position(|n| n == name) {
        return Some(i);
    }
    let k: usize = name.strip_prefix('p')?.parse().ok()?;
    (k >= 1 && k <= names.len()).then(|| k - 1)
}

/// The checks of [`load_table`] on inline columns, with the offending column or value located
/// (same messages).
fn check_inline_columns(
    file: &SpecFile,
    path: &str,
    d: &crate::spec::DataSpec,
) -> Result<(), SpecError> {
    // an empty first column is reported by `load_table` ("no rows")
    let Some(n) = d.columns.values().next().map(Vec::len).filter(|&n| n > 0) else {
        return Ok(());
    };
    for (name, v) in &d.columns {
        let cp = format!("{path}.columns.{name}");
        if v.len() != n {
            return Err(file.error_at(
                &cp,
                format!(
                    "column '{name}' has {} values but the first column has {n}",
                    v.len()
                ),
            ));
        }
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(file.error_at(
                &format!("{cp}[{i}]"),
                format!("column '{name}' has a non-finite value at row {}", i + 1),
            ));
        }
    }
    Ok(())
}

fn refine_settings(
    file: &SpecFile,
    m: &MeshSpec,
) -> Result<Option<crate::transcription::refine::RefineSettings>, SpecError> {
    if !m.refine {
        return Ok(None);
    }
    if !(m.tolerance.is_finite() && m.tolerance > 0.0) {
        return Err(file.error_at(
            "mesh.tolerance",
            format!("the mesh tolerance must be positive, got {}", m.tolerance),
        ));
    }
    if m.min_points == 0 || m.min_points > m.max_points || m.max_points > 30 {
        return Err(file.error_at(
            "mesh.min_points",
            format!(
                "need 1 <= min_points <= max_points <= 30, got {} and {}",
                m.min_points, m.max_points
            ),
        ));
    }
    if m.max_intervals == 0 {
        return Err(file.error_at("mesh.max_intervals", "max_intervals must be positive"));
    }
    Ok(Some(crate::transcription::refine::RefineSettings {
        tolerance: m.tolerance,
        max_iterations: m.max_iterations,
        min_points: m.min_points,
        max_points: m.max_points,
        max_intervals: m.max_intervals,
    }))
}

/// A rough upper estimate of the memory (bytes) the NLP of a phase needs, Ipopt's and MUMPS's
/// copies and fill-in included: every collocation point has its states, controls and path rows,
/// and each defect row couples the interval's points with the point's states and controls.
fn mesh_bytes(ph: &Phase) -> f64 {
    nlp_bytes(ph, ph.mesh.intervals * ph.mesh.points, ph.mesh.points)
}

/// [`mesh_bytes`] for a mesh of `points` collocation points with at most `per_interval` per
/// interval (the refined meshes of a solve).
pub fn nlp_bytes(ph: &Phase, points: usize, per_interval: usize) -> f64 {
    let ns = ph.states.len() as f64;
    let nudot = ph.implicit_udot.as_ref().map_or(0, |u| u.len()) as f64;
    let nc = ph.controls.len() as f64 + nudot;
    let rows = ns + ph.path.len() as f64 + nudot;
    let vars = ns + nc;
    let nonzeros = rows * (per_interval as f64 + 1.0 + vars);
    // ~30 doubles and indices per nonzero (Jacobian, Hessian, KKT matrix, factor fill-in)
    points as f64 * (30.0 * 8.0 * nonzeros + 200.0 * (vars + rows))
}

/// The memory a solve may plan to use: `OCP_MEMORY_LIMIT` (bytes, or with a `K`/`M`/`G`
/// suffix) if set, else the `MemAvailable` of /proc/meminfo, else 4 GiB.
pub fn memory_limit() -> f64 {
    if let Ok(v) = std::env::var("OCP_MEMORY_LIMIT") {
        let v = v.trim();
        let (num, mult) = match v.char_indices().last() {
            Some((i, 'K' | 'k')) => (&v[..i], 1024.0),
            Some((i, 'M' | 'm')) => (&v[..i], 1024.0 * 1024.0),
            Some((i, 'G' | 'g')) => (&v[..i], 1024.0 * 1024.0 * 1024.0),
            _ => (v, 1.0),
        };
        if let Ok(x) = num.trim().parse::<f64>() {
            if x.is_finite() && x > 0.0 {
                return x * mult;
            }
        }
    }
    std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find_map(|l| l.strip_prefix("MemAvailable:"))
                .and_then(|r| r.trim().trim_end_matches("kB").trim().parse::<f64>().ok())
        })
        .map(|kb| kb * 1024.0)
        .unwrap_or(4.0 * 1024.0 * 1024.0 * 1024.0)
}

fn gib(b: f64) -> String {
    format!("{:.1} GiB", b / (1024.0 * 1024.0 * 1024.0))
}

/// Refuses a mesh whose NLP (all phases so far, `total` bytes) would not fit into memory,
/// before anything is allocated.
fn check_mesh_size(file: &SpecFile, path: &str, ph: &Phase, total: f64) -> Result<(), SpecError> {
    let limit = memory_limit();
    if total > limit {
        return Err(file.error_at(
            &format!("{path}.intervals"),
            format!(
                "the mesh is too large: {} intervals × {} points with {} states and {} controls in \
                 phase '{}' need about {} of memory for the NLP, more than the {} available \
                 (OCP_MEMORY_LIMIT overrides); use fewer intervals or points",
                ph.mesh.intervals,
                ph.mesh.points,
                ph.states.len(),
                ph.controls.len(),
                ph.name,
                gib(total),
                gib(limit)
            ),
        ));
    }
    Ok(())
}

fn check_mesh(file: &SpecFile, path: &str, m: &MeshSpec) -> Result<(), SpecError> {
    if m.intervals == 0 || m.intervals > 100_000 {
        return Err(file.error_at(
            &format!("{path}.intervals"),
            format!("intervals must be in 1..=100000, got {}", m.intervals),
        ));
    }
    if m.points == 0 || m.points > 30 {
        return Err(file.error_at(
            &format!("{path}.points"),
            format!("points per interval must be in 1..=30, got {}", m.points),
        ));
    }
    Ok(())
}

/// A tape that returns one input slot.
fn linear_slot_tape(slot: usize) -> Tape {
    struct R(usize);
    impl Resolver for R {
        fn ident(&self, _: &str) -> Option<Resolved<'_>> {
            Some(Resolved::Input(self.0))
        }
    }
    let ast = expr::parse("s").expect("valid");
    expr::compile(&ast, &R(slot)).expect("valid")
}

/// A tape Σ slot_k.
fn sum_tape(slots: &[usize]) -> Tape {
    struct R<'a>(&'a [usize]);
    impl Resolver for R<'_> {
        fn ident(&self, name: &str) -> Option<Resolved<'_>> {
            let k: usize = name.strip_prefix('s')?.parse().ok()?;
            Some(Resolved::Input(self.0[k]))
        }
    }
    let src: Vec<String> = (0..slots.len()).map(|k| format!("s{k}")).collect();
    let ast = expr::parse(&src.join(" + ")).expect("valid");
    expr::compile(&ast, &R(slots)).expect("valid")
}

/// The states and controls of a model phase: the model's, with the phase's entries overriding
/// bounds, boundary values and guesses by name.
fn model_variables(
    file: &SpecFile,
    pp: &str,
    ps: &PhaseSpec,
    m: &Model,
    implicit: bool,
) -> Result<(Vec<StateSpec>, Vec<ControlSpec>), SpecError> {
    let st = |name: &str,
              lower: Option<f64>,
              upper: Option<f64>,
              unit: &str,
              guess: Option<GuessSpec>| StateSpec {
        name: name.to_string(),
        unit: Some(unit.to_string()),
        lower,
        upper,
        initial: Bounds::default(),
        final_: Bounds::default(),
        guess,
    };
    let mut states: Vec<StateSpec> = Vec::new();
    for c in &m.coordinates {
        states.push(st(&c.name, c.lower, c.upper, "rad", None));
    }
    for c in &m.coordinates {
        states.push(st(
            &c.speed,
            c.speed_lower,
            c.speed_upper,
            "rad/s",
            Some(GuessSpec::Constant(0.0)),
        ));
    }
    for mu in &m.muscles {
        states.push(st(
            &format!("a_{}", mu.name),
            Some(0.0),
            Some(1.0),
            "",
            Some(GuessSpec::Constant(0.1)),
        ));
    }
    let mut controls: Vec<ControlSpec> = m
        .muscles
        .iter()
        .map(|mu| ControlSpec {
            name: format!("e_{}", mu.name),
            unit: None,
            lower: Some(0.0),
            upper: Some(1.0),
            guess: Some(GuessSpec::Constant(0.1)),
        })
        .collect();
    if implicit {
        for c in &m.coordinates {
            controls.push(ControlSpec {
                name: format!("udot_{}", c.name),
                unit: Some("rad/s^2".into()),
                lower: Some(-1000.0),
                upper: Some(1000.0),
                guess: Some(GuessSpec::Constant(0.0)),
            });
        }
    }
    apply_overrides(file, pp, ps, &m.name, &mut states, &mut controls)?;
    Ok((states, controls))
}

/// The phase's `states:` and `controls:` entries override the bounds, boundary values,
/// guesses and units of a model's generated variables (by name).
fn apply_overrides(
    file: &SpecFile,
    pp: &str,
    ps: &PhaseSpec,
    model_name: &str,
    states: &mut [StateSpec],
    controls: &mut [ControlSpec],
) -> Result<(), SpecError> {
    for (i, u) in ps.states.iter().enumerate() {
        let Some(s) = states.iter_mut().find(|s| s.name == u.name) else {
            let hint = nearest(&u.name, states.iter().map(|s| s.name.as_str()))
                .map(|n| format!("; did you mean `{n}`?"))
                .unwrap_or_default();
            return Err(file.error_at(
                &format!("{pp}.states[{i}].name"),
                format!("the model '{}' has no state '{}'{hint}", model_name, u.name),
            ));
        };
        if u.lower.is_some() {
            s.lower = u.lower;
        }
        if u.upper.is_some() {
            s.upper = u.upper;
        }
        if u.initial != Bounds::default() {
            s.initial = u.initial;
        }
        if u.final_ != Bounds::default() {
            s.final_ = u.final_;
        }
        if u.guess.is_some() {
            s.guess = u.guess.clone();
        }
        if u.unit.is_some() {
            s.unit = u.unit.clone();
        }
    }
    for (i, u) in ps.controls.iter().enumerate() {
        let Some(c) = controls.iter_mut().find(|c| c.name == u.name) else {
            return Err(file.error_at(
                &format!("{pp}.controls[{i}].name"),
                format!("the model '{}' has no control '{}'", model_name, u.name),
            ));
        };
        if u.lower.is_some() {
            c.lower = u.lower;
        }
        if u.upper.is_some() {
            c.upper = u.upper;
        }
        if u.guess.is_some() {
            c.guess = u.guess.clone();
        }
    }
    Ok(())
}

/// The model of a problem: a planar model, or the closed-chain shoulder with the problem's
/// settings.
fn load_models(
    file: &SpecFile,
) -> Result<(Option<Arc<Model>>, Option<Arc<ShoulderOcp>>), SpecError> {
    let Some(m) = &file.spec.model else {
        return Ok((None, None));
    };
    let settings = ModelSettings {
        mass_scale: m.mass_scale,
        activation: m.activation,
    };
    let located = |e: SpecError| {
        if e.line == 1 && e.column == 1 && e.path.is_empty() {
            file.error_at("model.file", e.message)
        } else {
            e
        }
    };
    match crate::biomech::load(&file.dir.join(&m.file), &settings).map_err(located)? {
        crate::biomech::AnyModel::Planar(p) => {
            reject_fields(
                file,
                &[
                    ("reserve", m.reserve.is_some()),
                    ("passive_muscle_forces", m.passive_muscle_forces.is_some()),
                    ("body_mass_kg", m.body_mass_kg.is_some()),
                ],
                &format!("a setting of the shoulder model; '{}' is planar", p.name),
            )?;
            Ok((Some(Arc::new(p)), None))
        }
        crate::biomech::AnyModel::Shoulder(s) => {
            reject_fields(
                file,
                &[
                    ("mass_scale", m.mass_scale.is_some()),
                    ("activation", m.activation.is_some()),
                ],
                &format!("a setting of planar models; '{}' is the shoulder", s.name),
            )?;
            if m.dynamics != crate::spec::ModelDynamicsSpec::Implicit {
                return Err(file.error_at_key(
                    "model.dynamics",
                    "the closed-chain shoulder has implicit dynamics only",
                ));
            }
            let reserve = m.reserve.unwrap_or(0.0);
            if !(reserve.is_finite() && reserve >= 0.0) {
                return Err(file.error_at(
                    "model.reserve",
                    format!("the reserve moment must be finite and ≥ 0 N·m, got {reserve}"),
                ));
            }
            let body_mass_kg = m.body_mass_kg.unwrap_or(75.0);
            if !(body_mass_kg.is_finite() && body_mass_kg > 0.0) {
                return Err(file.error_at(
                    "model.body_mass_kg",
                    format!("the body mass must be finite and > 0 kg, got {body_mass_kg}"),
                ));
            }
            Ok((
                None,
                Some(Arc::new(ShoulderOcp {
                    model: *s,
                    reserve,
                    passive: m.passive_muscle_forces.unwrap_or(false),
                    body_mass_kg,
                })),
            ))
        }
    }
}

/// The first given `model.<field>` of `fields` is an error: "`field` is <what>".
fn reject_fields(file: &SpecFile, fields: &[(&str, bool)], what: &str) -> Result<(), SpecError> {
    match fields.iter().find(|(_, given)| *given) {
        Some((field, _)) => {
            Err(file.error_at_key(&format!("model.{field}"), format!("`{field}` is {what}")))
        }
        None => Ok(()),
    }
}

/// The variables of a shoulder phase (see [`Phase::shoulder`]), with the phase's overrides.
fn shoulder_variables(
    file: &SpecFile,
    pp: &str,
    ps: &PhaseSpec,
    sh: &ShoulderOcp,
) -> Result<(Vec<StateSpec>, Vec<ControlSpec>), SpecError> {
    let m = &sh.model;
    let st = |name: String, lower: f64, upper: f64, unit: &str, guess: Option<f64>| StateSpec {
        name,
        unit: Some(unit.to_string()),
        lower: Some(lower),
        upper: Some(upper),
        initial: Bounds::default(),
        final_: Bounds::default(),
        guess: guess.map(GuessSpec::Constant),
    };
    let ctl = |name: String, lower: f64, upper: f64, unit: &str, guess: f64| ControlSpec {
        name,
        unit: Some(unit.to_string()),
        lower: Some(lower),
        upper: Some(upper),
        guess: Some(GuessSpec::Constant(guess)),
    };
    // the DAS3 ranges are soft (passive moments beyond them): bounds 30° wider
    let wide = 30f64.to_radians();
    let mut states: Vec<StateSpec> = m
        .coordinates
        .iter()
        .map(|c| {
            st(
                c.name.clone(),
                c.range.0 - wide,
                c.range.1 + wide,
                "rad",
                None,
            )
        })
        .collect();
    for c in &m.coordinates {
        states.push(st(format!("u_{}", c.name), -50.0, 50.0, "rad/s", Some(0.0)));
    }
    for e in &m.elements {
        states.push(st(format!("a_{}", e.name), 0.0, 1.0, "", Some(0.05)));
    }
    let mut controls: Vec<ControlSpec> = m
        .elements
        .iter()
        .map(|e| ctl(format!("e_{}", e.name), 0.0, 1.0, "", 0.05))
        .collect();
    for c in &m.coordinates {
        controls.push(ctl(
            format!("udot_{}", c.name),
            -2000.0,
            2000.0,
            "rad/s^2",
            0.0,
        ));
    }
    for name in SHOULDER_CHAIN_FORCES {
        controls.push(ctl(name.to_string(), 0.0, 1e4, "N", 100.0));
    }
    if sh.reserve > 0.0 {
        for c in &m.coordinates {
            controls.push(ctl(format!("r_{}", c.name), -1.0, 1.0, "", 0.0));
        }
    }
    apply_overrides(file, pp, ps, &m.name, &mut states, &mut controls)?;
    Ok((states, controls))
}

/// The chain-force controls of a shoulder phase: TS and AI contact (compressive ≥ 0), conoid
/// (tensile ≥ 0), N.
pub const SHOULDER_CHAIN_FORCES: [&str; 3] = ["F_TS", "F_AI", "F_conoid"];

/// A tape Σ (slot_k − y_k)².
fn squares_tape(terms: &[(usize, f64)]) -> Tape {
    struct R<'a>(&'a [(usize, f64)]);
    impl Resolver for R<'_> {
        fn ident(&self, name: &str) -> Option<Resolved<'_>> {
            let k: usize = name.strip_prefix('s')?.parse().ok()?;
            Some(Resolved::Input(self.0[k].0))
        }
    }
    let src: Vec<String> = terms
        .iter()
        .enumerate()
        .map(|(k, (_, y))| format!("(s{k} - ({y:e}))^2"))
        .collect();
    let ast = expr::parse(&src.join(" + ")).expect("valid");
    expr::compile(&ast, &R(terms)).expect("valid")
}
