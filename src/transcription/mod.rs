//! Multi-phase LGR collocation (differentiation form, as in GPOPS-II) of a resolved
//! [`Problem`] into a sparse [`Nlp`] with exact derivatives.
//!
//! Per phase, the mesh −1 = T_0 < … < T_K = +1 has N_k points in interval k. Decision variables
//! are ordered by time point (states, then controls if the point is collocated), then the
//! phase's integrals q, then t0 and tf when they are free; static parameters come last. The
//! end point of interval k is the start point of interval k+1, so state continuity needs no
//! constraint. Rows per interval and collocation point: the defects
//! `Σ_j D_ij X_j − α_k f(X_i, U_i, t_i, p)` (α_k = (tf − t0)(T_k − T_{k−1})/4), then the path
//! constraints; after the intervals the integral rows `q − Σ α_k w_i g_i`, then the duration
//! row. Events and linkage rows come after all phases.
//!
//! Every nonlinear piece is an *element*: `weight · scale(z) · tape(slots(z))`, where `z` are
//! the few decision variables the element touches, the slots (state, control, time, …) are
//! affine in `z` and `scale` is affine too (α_k depends on t0 and tf). The sparsity of the
//! Jacobian and of the Hessian comes from the structure: which variables each slot depends on
//! and which slot pairs the expression couples nonlinearly ([`Tape::hessian_pairs`]). It is never
//! detected numerically. Jacobians use forward duals in one pass of N directions (N ≤ 16,
//! chunks of 8 beyond); constraint elements affine by their ops are folded into constant
//! Jacobian entries when the NLP is built. Hessians use one `Dual2SVec64<N>` pass per element
//! (N ≤ 16; beyond, one hyper-dual pass per structural pair), or a model term's closed form.
//!
//! Building the NLP goes in the order of its parts: `layout` numbers the variables of each
//! phase (and holds the builder), `rows` adds each phase's rows, `endpoint` the events,
//! linkage rows and objective, `sparsity` works out the Jacobian and Hessian structure and
//! `scaling` the Ipopt user scaling. The evaluation (the kernels, the Jacobian and Hessian
//! scatter) is in this file.

mod endpoint;
mod guess;
mod layout;
pub mod refine;
mod rows;
mod scaling;
pub mod scheme;
mod scratch;
mod sparsity;

use crate::expr::Tape;
use crate::nlp::{EvalError, EvalResult, Nlp};
use crate::problem::terms::ModelTerm;
use crate::problem::Problem;
use crate::spec::{SchemeSpec, SpacingSpec};
use layout::Builder;
use num_dual::{Dual2SVec64, DualNum, DualSVec64, HyperDual64};
use scheme::{Element as RefElement, Mesh, SchemeKind};
use scratch::{Bufs, Scratch};
use sparsity::Structure;

/// Errors of building the NLP.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TranscriptionError {
    /// The mesh settings are unusable.
    #[error("phase '{phase}': {message}")]
    Mesh {
        /// phase name
        phase: String,
        /// what is wrong
        message: String,
    },
    /// Two fixed quantities that must be equal are not.
    #[error("linkage cannot hold: {0}")]
    Linkage(String),
    /// The initial guess is unusable.
    #[error("initial guess: {0}")]
    Guess(String),
}

/// An affine function of decision variables: `c0 + Σ c·x[var]`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Affine {
    /// Constant part.
    pub c0: f64,
    /// (variable, coefficient).
    pub terms: Vec<(usize, f64)>,
}

impl Affine {
    fn constant(c: f64) -> Affine {
        Affine {
            c0: c,
            terms: Vec::new(),
        }
    }
    fn var(v: usize) -> Affine {
        Affine {
            c0: 0.0,
            terms: vec![(v, 1.0)],
        }
    }
    fn scaled_sum(a: &Affine, ca: f64, b: &Affine, cb: f64) -> Affine {
        let mut terms: Vec<(usize, f64)> = Vec::new();
        for &(v, c) in a.terms.iter() {
            terms.push((v, ca * c));
        }
        for &(v, c) in b.terms.iter() {
            match terms.iter_mut().find(|(w, _)| *w == v) {
                Some(t) => t.1 += cb * c,
                None => terms.push((v, cb * c)),
            }
        }
        terms.retain(|t| t.1 != 0.0);
        Affine {
            c0: ca * a.c0 + cb * b.c0,
            terms,
        }
    }
}

/// Where an element's value goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Target {
    Row(usize),
    Objective,
}

/// What an element evaluates.
#[derive(Debug, Clone)]
enum Kernel {
    /// One expression tape (one output).
    Expr(usize),
    /// A term of the phase's model (see [`ModelTerm`]).
    Model(ModelTerm),
}

impl Kernel {
    /// Whether one evaluation is expensive (the threads share such elements out evenly).
    fn is_heavy(&self) -> bool {
        matches!(self, Kernel::Model(t) if t.is_heavy())
    }
}

#[derive(Debug, Clone)]
struct Element {
    kernel: Kernel,
    /// one target per output
    targets: Vec<Target>,
    weight: f64,
    nslots: usize,
    /// (slot, constant, [(local var, coefficient)])
    slots: Vec<(usize, f64, Vec<(usize, f64)>)>,
    scale: (f64, Vec<(usize, f64)>),
    /// global variable of each local variable
    vars: Vec<usize>,
    /// per output: Jacobian nonzero (Row target; `sparsity::NO_ENTRY` where the output does
    /// not read the variable) or gradient index (Objective) of each local variable
    jac: Vec<Vec<usize>>,
    /// (local a, local b, Hessian nonzero)
    hess: Vec<(usize, usize, usize)>,
}

/// The time variables of a phase.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TimeVar {
    /// A decision variable.
    Free(usize),
    /// A constant.
    Fixed(f64),
}

impl TimeVar {
    fn affine(self) -> Affine {
        match self {
            TimeVar::Free(v) => Affine::var(v),
            TimeVar::Fixed(c) => Affine::constant(c),
        }
    }
    /// Value at `x`.
    pub fn value(self, x: &[f64]) -> f64 {
        match self {
            TimeVar::Free(v) => x[v],
            TimeVar::Fixed(c) => c,
        }
    }
}

/// Variable layout and mesh of one phase.
#[derive(Debug, Clone)]
pub struct PhaseLayout {
    /// Mesh on [−1, 1].
    pub mesh: Mesh,
    /// Scheme.
    pub kind: SchemeKind,
    /// Global point index of each interval's first support point.
    pub interval_start: Vec<usize>,
    /// Normalised phase time τ of each point.
    pub tau: Vec<f64>,
    /// Index of the point's first state variable.
    pub point_offset: Vec<usize>,
    /// Whether the point carries controls (collocation points).
    pub has_control: Vec<bool>,
    /// For each interval and collocation point: (global point, quadrature weight index).
    pub colloc: Vec<Vec<usize>>,
    /// Index of the first integral variable.
    pub q_offset: usize,
    /// Number of integral variables.
    pub nq: usize,
    /// t0.
    pub t0: TimeVar,
    /// tf.
    pub tf: TimeVar,
    /// Number of states.
    pub nx: usize,
    /// Number of controls.
    pub nu: usize,
    /// First defect row of each (interval, collocation point).
    pub defect_rows: Vec<Vec<usize>>,
    /// For each path constraint: (point, row) at every collocation point.
    pub path_rows: Vec<Vec<(usize, usize)>>,
    /// Reference elements by interval.
    pub elements: Vec<RefElement>,
}

impl PhaseLayout {
    /// Number of points (N_tot + 1).
    pub fn num_points(&self) -> usize {
        self.tau.len()
    }
    /// Variable of state `s` at point `p`.
    pub fn state_var(&self, p: usize, s: usize) -> usize {
        self.point_offset[p] + s
    }
    /// Variable of control `c` at point `p` (a collocation point).
    pub fn control_var(&self, p: usize, c: usize) -> Option<usize> {
        self.has_control[p].then(|| self.point_offset[p] + self.nx + c)
    }
    /// Time of point `p` at `x`.
    pub fn time(&self, x: &[f64], p: usize) -> f64 {
        let (t0, tf) = (self.t0.value(x), self.tf.value(x));
        t0 + (tf - t0) * (1.0 + self.tau[p]) / 2.0
    }
}

/// The transcribed NLP.
#[derive(Debug, Clone)]
pub struct Transcription {
    /// Per phase.
    pub phases: Vec<PhaseLayout>,
    /// First parameter variable.
    pub param_offset: usize,
    n: usize,
    m: usize,
    tapes: Vec<Tape>,
    elements: Vec<Element>,
    /// constant part of each row
    row_const: Vec<f64>,
    /// (row, nonzero index, coefficient) of constant Jacobian entries
    linear: Vec<(usize, usize, f64)>,
    jac_rows: Vec<usize>,
    jac_cols: Vec<usize>,
    hess_rows: Vec<usize>,
    hess_cols: Vec<usize>,
    x_lower: Vec<f64>,
    x_upper: Vec<f64>,
    g_lower: Vec<f64>,
    g_upper: Vec<f64>,
    /// The starting point.
    pub x0: Vec<f64>,
    /// Ipopt user-scaling factors (variables, constraints), or none.
    pub scales: Option<(Vec<f64>, Vec<f64>)>,
    /// Multipliers for a warm start (λ, z_L, z_U).
    pub warm: Option<(Vec<f64>, Vec<f64>, Vec<f64>)>,
    /// Row names, for diagnostics.
    pub row_names: Vec<String>,
    /// The row of every event constraint.
    pub event_rows: Vec<usize>,
    /// Whether some elements are expensive (then the derivatives run on all cores).
    heavy: bool,
    /// Reused buffers of the evaluations, one per thread (the first also for the f64 ones).
    scratch: Vec<Scratch>,
    /// Number of objective elements per objective term (for the cost breakdown).
    term_elements: Vec<(String, f64, Vec<usize>)>,
    /// Phase names with their state, control and integral names, for diagnostics.
    phase_names: Vec<(String, Vec<String>, Vec<String>, Vec<String>)>,
    /// Parameter names, for diagnostics.
    param_names: Vec<String>,
}

/// The scheme of a phase.
pub fn scheme_kind(s: SchemeSpec) -> SchemeKind {
    match s {
        SchemeSpec::Lgr => SchemeKind::Lgr,
        SchemeSpec::FlippedLgr => SchemeKind::FlippedLgr,
    }
}

/// The meshes the problem file asks for.
pub fn initial_meshes(problem: &Problem) -> Result<Vec<Mesh>, TranscriptionError> {
    problem
        .phases
        .iter()
        .map(|ph| {
            let k = ph.mesh.intervals;
            Ok(match &ph.mesh.spacing {
                SpacingSpec::Uniform => Mesh::uniform(k, ph.mesh.points),
                SpacingSpec::Clustered(beta) => {
                    if !(beta.is_finite() && *beta > 0.0 && *beta < 50.0) {
                        return Err(TranscriptionError::Mesh {
                            phase: ph.name.clone(),
                            message: format!("clustering β must be in (0, 50), got {beta}"),
                        });
                    }
                    Mesh::clustered(k, ph.mesh.points, *beta)
                }
                SpacingSpec::Fractions(f) => Mesh::from_fractions(f, vec![ph.mesh.points; f.len()])
                    .map_err(|m| TranscriptionError::Mesh {
                        phase: ph.name.clone(),
                        message: m,
                    })?,
            })
        })
        .collect()
}

/// Runs `f` on every element, accumulating into `vals`. When `heavy` (heavy model terms, such
/// as the shoulder's muscles, take milliseconds each), the elements are dealt round-robin into
/// [`CHUNKS`] chunks, each summed into its own buffer in element order, the chunks spread over
/// the cores and their buffers added in chunk order: the result is bit-identical whatever the
/// number of cores (issue 21, determinism). `scratch` holds one [`Scratch`] per thread, kept
/// between calls.
fn for_elements<F>(
    elements: &[Element],
    heavy: bool,
    vals: &mut [f64],
    scratch: &mut Vec<Scratch>,
    f: F,
) where
    F: Fn(&Element, &mut [f64], &mut Scratch) + Sync,
{
    if !heavy {
        scratch.resize_with(1, Scratch::default);
        let sc = &mut scratch[0];
        for el in elements {
            f(el, vals, sc);
        }
        return;
    }
    let threads = evaluation_threads();
    scratch.resize_with(threads, Scratch::default);
    // the chunk of every element: the heavy terms round-robin, the light ones too
    let (mut heavy_k, mut light_k) = (0usize, 0usize);
    let chunk_of: Vec<usize> = elements
        .iter()
        .map(|el| {
            let k = if el.kernel.is_heavy() {
                &mut heavy_k
            } else {
                &mut light_k
            };
            *k += 1;
            *k % CHUNKS
        })
        .collect();
    let n = vals.len();
    // chunk c is summed into scratch[c % threads].chunks[c / threads], buffers kept between
    // calls (a callback allocates nothing)
    let run = |t: usize, sc: &mut Scratch| {
        let mut chunks = std::mem::take(&mut sc.chunks);
        let mine = (t..CHUNKS).step_by(threads);
        chunks.resize_with(mine.len(), Vec::new);
        for (buf, c) in chunks.iter_mut().zip(mine) {
            buf.clear();
            buf.resize(n, 0.0);
            for (el, _) in elements.iter().zip(&chunk_of).filter(|(_, &k)| k == c) {
                f(el, buf, sc);
            }
        }
        sc.chunks = chunks;
    };
    if threads <= 1 {
        run(0, &mut scratch[0]);
    } else {
        std::thread::scope(|s| {
            let handles: Vec<_> = scratch
                .iter_mut()
                .enumerate()
                .map(|(t, sc)| {
                    let run = &run;
                    s.spawn(move || run(t, sc))
                })
                .collect();
            for h in handles {
                h.join().expect("an evaluation thread panicked");
            }
        });
    }
    for c in 0..CHUNKS {
        for (v, p) in vals
            .iter_mut()
            .zip(&scratch[c % threads].chunks[c / threads])
        {
            *v += p;
        }
    }
}

/// The fixed number of chunks the heavy elements are dealt into ([`for_elements`]): the most
/// threads an evaluation uses, and what makes its sums independent of the machine.
const CHUNKS: usize = 8;

/// Threads for heavy evaluations: the cores, at most [`CHUNKS`]; `OCP_THREADS` overrides
/// (1 = serial). The results do not depend on it.
pub(crate) fn evaluation_threads() -> usize {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    std::env::var("OCP_THREADS")
        .ok()
        .and_then(|v| v.parse::<usize>().ok())
        .unwrap_or(cores)
        .clamp(1, CHUNKS)
}

impl Transcription {
    /// Builds the NLP from a resolved problem.
    pub fn new(problem: &Problem) -> Result<Transcription, TranscriptionError> {
        let meshes = initial_meshes(problem)?;
        Transcription::with_meshes(problem, &meshes)
    }

    /// Builds the NLP on the given per-phase meshes.
    pub fn with_meshes(
        problem: &Problem,
        meshes: &[Mesh],
    ) -> Result<Transcription, TranscriptionError> {
        let mut b = Builder::default();
        // variables of all phases first, then parameters: but parameters are referenced by
        // phase elements, so reserve their indices after laying out the phases.
        let mut layouts: Vec<PhaseLayout> = problem
            .phases
            .iter()
            .zip(meshes)
            .map(|(ph, mesh)| layout::lay_out_phase(&mut b, ph, mesh))
            .collect();
        let param_offset = b.n;
        for p in &problem.parameters {
            b.var(p.bounds.lo(), p.bounds.hi(), p.guess);
        }
        for pi in 0..problem.phases.len() {
            rows::push_phase_rows(&mut b, problem, &mut layouts, pi, param_offset);
        }
        let (event_rows, term_elements) =
            endpoint::push_endpoint_rows(&mut b, problem, &layouts, param_offset)?;
        let mut tr =
            Transcription::assemble(problem, b, layouts, param_offset, event_rows, term_elements);
        tr.init_integral_guesses();
        if let Some(i) = tr.x0.iter().position(|v| !v.is_finite()) {
            return Err(TranscriptionError::Guess(format!(
                "the {} is {} at the initial guess",
                tr.describe_var(i),
                tr.x0[i]
            )));
        }
        Ok(tr)
    }

    /// The transcription of the finished builder: the sparsity structure of its elements,
    /// the scaling, the names for diagnostics.
    fn assemble(
        problem: &Problem,
        mut b: Builder,
        layouts: Vec<PhaseLayout>,
        param_offset: usize,
        event_rows: Vec<usize>,
        term_elements: endpoint::TermElements,
    ) -> Transcription {
        let (n, m) = (b.n, b.g_lower.len());
        let scales = scaling::user_scales(problem, &b);
        let raw = std::mem::take(&mut b.raw_elements);
        let (raw, index) = sparsity::fold_affine(raw, &b.tapes, &mut b.linear, &mut b.row_const);
        let term_elements = term_elements
            .into_iter()
            .map(|(name, w, els)| {
                let els = els
                    .into_iter()
                    .map(|e| index[e].expect("objective elements are never folded"))
                    .collect();
                (name, w, els)
            })
            .collect();
        let st = Structure::build(&b.linear, raw, &b.tapes);
        let names =
            |v: &[crate::problem::Variable]| v.iter().map(|x| x.name.clone()).collect::<Vec<_>>();
        let phase_names = problem
            .phases
            .iter()
            .map(|p| {
                (
                    p.name.clone(),
                    names(&p.states),
                    names(&p.controls),
                    p.integrals.iter().map(|q| q.name.clone()).collect(),
                )
            })
            .collect();
        let heavy = st.elements.iter().any(|e| e.kernel.is_heavy());
        Transcription {
            phases: layouts,
            param_offset,
            n,
            m,
            tapes: b.tapes,
            elements: st.elements,
            row_const: b.row_const,
            linear: st.linear,
            jac_rows: st.jac_rows,
            jac_cols: st.jac_cols,
            hess_rows: st.hess_rows,
            hess_cols: st.hess_cols,
            x_lower: b.x_lower,
            x_upper: b.x_upper,
            g_lower: b.g_lower,
            g_upper: b.g_upper,
            scales,
            x0: b.x0,
            warm: None,
            row_names: b.row_names,
            event_rows,
            heavy,
            scratch: vec![Scratch::default()],
            term_elements,
            phase_names,
            param_names: problem.parameters.iter().map(|p| p.name.clone()).collect(),
        }
    }

    /// Sets each integral variable's guess to its quadrature at the current guess.
    pub fn init_integral_guesses(&mut self) {
        let x = self.x0.clone();
        let mut g = vec![0.0; self.m];
        if self.eval_constraints(&x, &mut g).is_err() {
            return;
        }
        // integral rows are q − Σ(...) = 0: setting q −= g makes them hold
        // (an integral row's constant entries may hold folded affine integrands too)
        let is_integral = |v: usize| {
            self.phases
                .iter()
                .any(|l| (l.q_offset..l.q_offset + l.nq).contains(&v))
        };
        let qvars: Vec<(usize, usize)> = self
            .linear
            .iter()
            .filter(|(r, k, c)| {
                *c == 1.0
                    && is_integral(self.jac_cols[*k])
                    && self.row_names[*r].contains(": integral ")
            })
            .map(|&(r, k, _)| (r, self.jac_cols[k]))
            .collect();
        for (r, v) in qvars {
            self.x0[v] -= g[r];
        }
    }

    /// The problem's objective terms (name, weight) with their unweighted values at `x`.
    pub fn objective_terms(&mut self, x: &[f64]) -> Vec<(String, f64, f64)> {
        let terms = self.term_elements.clone();
        let Bufs { z, out, slots, ws } = self.scratch[0].pools.bufs::<f64>();
        out.clear();
        out.push(0.0);
        terms
            .into_iter()
            .map(|(name, w, idx)| {
                let v: f64 = idx
                    .iter()
                    .map(|&e| {
                        let el = &self.elements[e];
                        z.clear();
                        z.extend(el.vars.iter().map(|&v| x[v]));
                        let ctx = Ctx { tapes: &self.tapes };
                        // the unweighted value: evaluate with weight 1 (a weight may be 0)
                        let mut unit = el.clone();
                        unit.weight = 1.0;
                        ctx.eval(&unit, z, slots, ws, out);
                        out[0]
                    })
                    .sum();
                (name, w, v)
            })
            .collect()
    }

    /// Number of variables.
    pub fn n(&self) -> usize {
        self.n
    }
    /// Number of constraints.
    pub fn m(&self) -> usize {
        self.m
    }

    fn eval_constraints(&mut self, x: &[f64], g: &mut [f64]) -> EvalResult {
        g.copy_from_slice(&self.row_const);
        for &(r, k, c) in &self.linear {
            g[r] += c * x[self.jac_cols[k]];
        }
        let Bufs { z, out, slots, ws } = self.scratch[0].pools.bufs::<f64>();
        let ctx = Ctx { tapes: &self.tapes };
        for el in &self.elements {
            if el.targets[0] == Target::Objective {
                continue;
            }
            z.clear();
            z.extend(el.vars.iter().map(|&v| x[v]));
            out.clear();
            out.resize(el.targets.len(), 0.0);
            ctx.eval(el, z, slots, ws, out);
            for (t, v) in el.targets.iter().zip(out.iter()) {
                if let Target::Row(r) = t {
                    g[*r] += v;
                }
            }
        }
        Ok(())
    }

    /// What row `r` is, in words, for messages about failed evaluations: `the dynamics of
    /// state 'v' in phase 'p1' (collocation point 3)`.
    pub fn describe_row(&self, r: usize) -> String {
        let Some(name) = self.row_names.get(r) else {
            return format!("constraint {r}");
        };
        let Some((phase, rest)) = name.split_once(": ") else {
            return name.clone();
        };
        let words = |kind: &str, what: &str| -> Option<String> {
            let rest = rest.strip_prefix(kind)?;
            let (item, point) = rest.rsplit_once(" at point ")?;
            Some(format!(
                "{what} '{item}' in phase '{phase}' (collocation point {point})"
            ))
        };
        words("defect ", "the dynamics of state")
            .or_else(|| words("path ", "the path constraint"))
            .or_else(|| words("dynamics residual ", "the skeletal dynamics of coordinate"))
            .unwrap_or_else(|| format!("{rest} in phase '{phase}'"))
    }

    /// The phase whose variable `v` is, if any.
    fn phase_of_var(&self, v: usize) -> Option<&str> {
        self.phases
            .iter()
            .zip(&self.phase_names)
            .find_map(|(l, (name, ..))| {
                let first = *l.point_offset.first()?;
                let last = *l.point_offset.last()? + l.nx + l.nu;
                let q = l.q_offset..l.q_offset + l.nq;
                let time = [l.t0, l.tf]
                    .iter()
                    .any(|t| matches!(t, TimeVar::Free(i) if *i == v));
                ((first..last).contains(&v) || q.contains(&v) || time).then_some(name.as_str())
            })
    }

    /// What objective element `e` belongs to, in words.
    fn describe_objective_element(&self, e: usize) -> String {
        let term = self
            .term_elements
            .iter()
            .find(|(_, _, idx)| idx.contains(&e))
            .map(|(name, _, _)| name.as_str());
        let phase = self.elements[e]
            .vars
            .iter()
            .find_map(|&v| self.phase_of_var(v));
        match (term, phase) {
            (Some(t), Some(p)) => format!("the cost term '{t}' in phase '{p}'"),
            (Some(t), None) => format!("the cost term '{t}'"),
            (None, Some(p)) => format!("the objective in phase '{p}'"),
            (None, None) => "the objective".into(),
        }
    }

    /// What variable `v` is, in words: `control 'u' at point 3 of phase 'p1'`.
    pub fn describe_var(&self, v: usize) -> String {
        for (l, (phase, states, controls, integrals)) in self.phases.iter().zip(&self.phase_names) {
            for (p, &off) in l.point_offset.iter().enumerate() {
                if (off..off + l.nx).contains(&v) {
                    let s = states.get(v - off).map_or("?", String::as_str);
                    return format!("state '{s}' at point {p} of phase '{phase}'");
                }
                if l.has_control[p] && (off + l.nx..off + l.nx + l.nu).contains(&v) {
                    let c = controls.get(v - off - l.nx).map_or("?", String::as_str);
                    return format!("control '{c}' at point {p} of phase '{phase}'");
                }
            }
            if (l.q_offset..l.q_offset + l.nq).contains(&v) {
                let q = integrals.get(v - l.q_offset).map_or("?", String::as_str);
                return format!("integral '{q}' of phase '{phase}'");
            }
            for (t, which) in [(l.t0, "t0"), (l.tf, "tf")] {
                if matches!(t, TimeVar::Free(i) if i == v) {
                    return format!("{which} of phase '{phase}'");
                }
            }
        }
        if let Some(name) = v
            .checked_sub(self.param_offset)
            .and_then(|k| self.param_names.get(k))
        {
            return format!("parameter '{name}'");
        }
        format!("variable {v}")
    }

    /// Constraint values at `x` (for reports).
    pub fn constraint_values(&mut self, x: &[f64]) -> Vec<f64> {
        let mut g = vec![0.0; self.m];
        let _ = self.eval_constraints(x, &mut g);
        g
    }
    /// Constraint bounds.
    pub fn constraint_bounds_vec(&self) -> (&[f64], &[f64]) {
        (&self.g_lower, &self.g_upper)
    }
    /// Variable bounds.
    pub fn variable_bounds_vec(&self) -> (&[f64], &[f64]) {
        (&self.x_lower, &self.x_upper)
    }
}

/// Read-only evaluation context.
struct Ctx<'a> {
    tapes: &'a [Tape],
}

impl Ctx<'_> {
    /// Evaluates an element: `out[k] = weight · scale(z) · kernel_k(slots(z))`.
    fn eval<D: DualNum<Primitive = f64> + Copy>(
        &self,
        el: &Element,
        z: &[D],
        slot_buf: &mut Vec<D>,
        ws: &mut Vec<D>,
        out: &mut [D],
    ) {
        slot_buf.clear();
        slot_buf.resize(el.nslots, D::zero());
        for (s, c0, terms) in &el.slots {
            let mut v = D::from(*c0);
            for &(l, c) in terms {
                v += z[l] * c;
            }
            slot_buf[*s] = v;
        }
        match &el.kernel {
            Kernel::Expr(t) => out[0] = self.tapes[*t].eval(slot_buf, ws),
            Kernel::Model(term) => term.eval(slot_buf, out),
        }
        let mut sc = D::from(el.scale.0 * el.weight);
        for &(l, c) in &el.scale.1 {
            sc += z[l] * (c * el.weight);
        }
        for o in out.iter_mut() {
            *o *= sc;
        }
    }

    /// Value and gradient (with respect to the local variables) of every output, into
    /// `sc.values` and `sc.grads` (`grads[k * n + j]` = ∂out_k/∂z_j): one pass of exactly N
    /// forward directions up to 16 variables, chunks of 8 beyond.
    fn gradients(&self, el: &Element, x: &[f64], sc: &mut Scratch) {
        if self.structured_gradients(el, x, sc) {
            return;
        }
        macro_rules! dispatch {
            ($($n:literal),*) => {
                match el.vars.len() {
                    $($n => return self.gradients_static::<$n>(el, x, sc),)*
                    _ => {}
                }
            };
        }
        dispatch!(1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16);
        let n = el.vars.len();
        let no = el.targets.len();
        let Scratch {
            pools,
            grads,
            values,
            ..
        } = sc;
        grads.clear();
        grads.resize(n * no, 0.0);
        values.clear();
        values.resize(no, 0.0);
        let Bufs { z, out, slots, ws } = pools.bufs::<DualSVec64<8>>();
        out.clear();
        out.resize(no, DualSVec64::<8>::from_re(0.0));
        let mut c = 0;
        loop {
            z.clear();
            for (k, &v) in el.vars.iter().enumerate() {
                let d = DualSVec64::<8>::from_re(x[v]);
                z.push(if k >= c && k < c + 8 {
                    d.derivative(k - c)
                } else {
                    d
                });
            }
            self.eval(el, z, slots, ws, out);
            for (k, o) in out.iter().enumerate() {
                values[k] = o.re;
                let eps = o.eps.unwrap_generic(nalgebra::Const::<8>, nalgebra::U1);
                for j in c..(c + 8).min(n) {
                    grads[k * n + j] = eps[j - c];
                }
            }
            c += 8;
            if c >= n {
                break;
            }
        }
    }

    /// [`Ctx::gradients`] in one pass of N forward directions (N = the element's variables).
    fn gradients_static<const N: usize>(&self, el: &Element, x: &[f64], sc: &mut Scratch) {
        let no = el.targets.len();
        let Scratch {
            pools,
            grads,
            values,
            ..
        } = sc;
        let Bufs { z, out, slots, ws } = pools.bufs::<DualSVec64<N>>();
        z.clear();
        z.extend(
            el.vars
                .iter()
                .enumerate()
                .map(|(k, &v)| DualSVec64::<N>::from_re(x[v]).derivative(k)),
        );
        out.clear();
        out.resize(no, DualSVec64::<N>::from_re(0.0));
        self.eval(el, z, slots, ws, out);
        grads.clear();
        values.clear();
        for o in out.iter() {
            values.push(o.re);
            let eps = o.eps.unwrap_generic(nalgebra::Const::<N>, nalgebra::U1);
            grads.extend((0..N).map(|j| eps[j]));
        }
    }

    /// The slot values of `el` at `x` into `slot`.
    fn slot_values(el: &Element, x: &[f64], slot: &mut Vec<f64>) {
        slot.clear();
        slot.resize(el.nslots, 0.0);
        for (s, c0, terms) in &el.slots {
            slot[*s] = *c0 + terms.iter().map(|&(l, c)| c * x[el.vars[l]]).sum::<f64>();
        }
    }

    /// A model term's closed-form Jacobian ([`ModelTerm::slot_jacobian`]) instead of forward
    /// duals: false when the element has none (or an affine scale).
    fn structured_gradients(&self, el: &Element, x: &[f64], sc: &mut Scratch) -> bool {
        let Kernel::Model(term) = &el.kernel else {
            return false;
        };
        if !term.has_closed_form_derivatives() || !el.scale.1.is_empty() {
            return false;
        }
        Self::slot_values(el, x, &mut sc.slot);
        let Some(j) = term.slot_jacobian(&sc.slot, &mut sc.ws) else {
            return false;
        };
        let n = el.vars.len();
        let no = el.targets.len();
        let w = el.weight * el.scale.0;
        let (grads, values) = (&mut sc.grads, &mut sc.values);
        grads.clear();
        grads.resize(n * no, 0.0);
        values.clear();
        values.extend(j.value.iter().map(|v| v * w));
        for (s, _, terms) in &el.slots {
            for k in 0..no {
                let d = (j.d)(k, *s) * w;
                for &(l, c) in terms {
                    grads[k * n + l] += d * c;
                }
            }
        }
        true
    }

    /// A model term's closed-form Hessian ([`ModelTerm::slot_hessian`]): false when the
    /// element has none (or an affine scale, or a slot of several variables).
    fn structured_hessian(
        &self,
        el: &Element,
        x: &[f64],
        sc: &mut Scratch,
        vals: &mut [f64],
    ) -> bool {
        let Kernel::Model(term) = &el.kernel else {
            return false;
        };
        if !term.has_closed_form_derivatives() || !el.scale.1.is_empty() {
            return false;
        }
        if el.slots.iter().any(|(_, _, terms)| terms.len() != 1) {
            return false;
        }
        Self::slot_values(el, x, &mut sc.slot);
        let w = el.weight * el.scale.0;
        sc.nu.clear();
        sc.nu.extend(sc.mult.iter().map(|m| m * w));
        let Some(block) = term.slot_hessian(&sc.slot, &sc.nu, &mut sc.ws) else {
            return false;
        };
        // local variable → (slot, coefficient): every slot is one variable here
        let of_local = |l: usize| {
            el.slots
                .iter()
                .find(|(_, _, t)| t[0].0 == l)
                .map(|(s, _, t)| (*s, t[0].1))
        };
        for &(la, lb, nz) in &el.hess {
            if let (Some((sa, ca)), Some((sb, cb))) = (of_local(la), of_local(lb)) {
                vals[nz] += block(sa, sb) * ca * cb;
            }
        }
        true
    }

    /// Adds `Σ_k mult_k ∂²out_k/∂z_a∂z_b` into `vals` at the element's Hessian nonzeros
    /// (`sc.mult` holds the multipliers).
    fn hessian(&self, el: &Element, x: &[f64], sc: &mut Scratch, vals: &mut [f64]) {
        if self.structured_hessian(el, x, sc, vals) {
            return;
        }
        macro_rules! dispatch {
            ($($n:literal),*) => {
                match el.vars.len() {
                    $($n => self.hessian_static::<$n>(el, x, sc, vals),)*
                    _ => self.hessian_pairs(el, x, sc, vals),
                }
            };
        }
        dispatch!(1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16)
    }

    fn hessian_static<const N: usize>(
        &self,
        el: &Element,
        x: &[f64],
        sc: &mut Scratch,
        vals: &mut [f64],
    ) {
        let Scratch { pools, mult, .. } = sc;
        let Bufs { z, out, slots, ws } = pools.bufs::<Dual2SVec64<N>>();
        z.clear();
        z.extend(
            el.vars
                .iter()
                .enumerate()
                .map(|(k, &v)| Dual2SVec64::<N>::from_re(x[v]).derivative(k)),
        );
        out.clear();
        out.resize(el.targets.len(), Dual2SVec64::<N>::from_re(0.0));
        self.eval(el, z, slots, ws, out);
        let mut h = nalgebra::SMatrix::<f64, N, N>::zeros();
        for (o, &m) in out.iter().zip(mult.iter()) {
            if m != 0.0 {
                h +=
                    o.v2.unwrap_generic(nalgebra::Const::<N>, nalgebra::Const::<N>) * m;
            }
        }
        for &(a, b, nz) in &el.hess {
            vals[nz] += h[(a, b)];
        }
    }

    fn hessian_pairs(&self, el: &Element, x: &[f64], sc: &mut Scratch, vals: &mut [f64]) {
        let Scratch { pools, mult, .. } = sc;
        let Bufs { z, out, slots, ws } = pools.bufs::<HyperDual64>();
        out.clear();
        out.resize(el.targets.len(), HyperDual64::from_re(0.0));
        for &(a, bb, nz) in &el.hess {
            z.clear();
            for (k, &v) in el.vars.iter().enumerate() {
                let e1 = if k == a { 1.0 } else { 0.0 };
                let e2 = if k == bb { 1.0 } else { 0.0 };
                z.push(HyperDual64::new(x[v], e1, e2, 0.0));
            }
            self.eval(el, z, slots, ws, out);
            vals[nz] += out
                .iter()
                .zip(mult.iter())
                .map(|(o, m)| m * o.eps1eps2)
                .sum::<f64>();
        }
    }
}

impl Nlp for Transcription {
    fn num_variables(&self) -> usize {
        self.n
    }
    fn num_constraints(&self) -> usize {
        self.m
    }
    fn variable_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        lower.copy_from_slice(&self.x_lower);
        upper.copy_from_slice(&self.x_upper);
    }
    fn constraint_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        lower.copy_from_slice(&self.g_lower);
        upper.copy_from_slice(&self.g_upper);
    }
    fn initial_point(&self, x: &mut [f64]) {
        x.copy_from_slice(&self.x0);
    }
    fn initial_multipliers(&self, lambda: &mut [f64], z_l: &mut [f64], z_u: &mut [f64]) -> bool {
        match &self.warm {
            Some((l, a, b)) if l.len() == lambda.len() && a.len() == z_l.len() => {
                lambda.copy_from_slice(l);
                z_l.copy_from_slice(a);
                z_u.copy_from_slice(b);
                true
            }
            _ => false,
        }
    }
    fn objective(&mut self, x: &[f64], _new_x: bool) -> EvalResult<f64> {
        let mut f = 0.0;
        let Bufs { z, out, slots, ws } = self.scratch[0].pools.bufs::<f64>();
        out.clear();
        out.push(0.0);
        let ctx = Ctx { tapes: &self.tapes };
        let mut bad = None;
        for (e, el) in self.elements.iter().enumerate() {
            if el.targets[0] == Target::Objective {
                z.clear();
                z.extend(el.vars.iter().map(|&v| x[v]));
                ctx.eval(el, z, slots, ws, out);
                if !out[0].is_finite() && bad.is_none() {
                    bad = Some((e, out[0]));
                }
                f += out[0];
            }
        }
        match bad {
            Some((e, v)) => Err(EvalError(format!(
                "{} is {v}",
                self.describe_objective_element(e)
            ))),
            None if f.is_finite() => Ok(f),
            None => Err(EvalError(format!("the objective is {f}"))),
        }
    }
    fn gradient(&mut self, x: &[f64], _new_x: bool, grad: &mut [f64]) -> EvalResult {
        grad.fill(0.0);
        let sc = &mut self.scratch[0];
        let ctx = Ctx { tapes: &self.tapes };
        for el in &self.elements {
            if el.targets[0] == Target::Objective {
                ctx.gradients(el, x, sc);
                for (k, &v) in el.jac[0].iter().enumerate() {
                    grad[v] += sc.grads[k];
                }
            }
        }
        match grad.iter().position(|g| !g.is_finite()) {
            Some(v) => Err(EvalError(format!(
                "the objective gradient with respect to {} is {}",
                self.describe_var(v),
                grad[v]
            ))),
            None => Ok(()),
        }
    }
    fn constraints(&mut self, x: &[f64], _new_x: bool, g: &mut [f64]) -> EvalResult {
        self.eval_constraints(x, g)?;
        match g.iter().position(|v| !v.is_finite()) {
            Some(r) => Err(EvalError(format!("{} is {}", self.describe_row(r), g[r]))),
            None => Ok(()),
        }
    }
    fn jacobian_nonzeros(&self) -> usize {
        self.jac_rows.len()
    }
    fn jacobian_structure(&self, rows: &mut [usize], cols: &mut [usize]) {
        rows.copy_from_slice(&self.jac_rows);
        cols.copy_from_slice(&self.jac_cols);
    }
    fn jacobian_values(&mut self, x: &[f64], _new_x: bool, vals: &mut [f64]) -> EvalResult {
        vals.fill(0.0);
        for &(_, k, c) in &self.linear {
            vals[k] += c;
        }
        let ctx = Ctx { tapes: &self.tapes };
        let heavy = self.heavy;
        let parts = &mut self.scratch;
        for_elements(&self.elements, heavy, vals, parts, |el, vals, sc| {
            if el.targets[0] == Target::Objective {
                return;
            }
            ctx.gradients(el, x, sc);
            let n = el.vars.len();
            for (k, jac) in el.jac.iter().enumerate() {
                for (j, &nz) in jac.iter().enumerate() {
                    if nz != sparsity::NO_ENTRY {
                        vals[nz] += sc.grads[k * n + j];
                    }
                }
            }
        });
        match vals.iter().position(|v| !v.is_finite()) {
            Some(k) => Err(EvalError(format!(
                "the derivative of {} with respect to {} is {}",
                self.describe_row(self.jac_rows[k]),
                self.describe_var(self.jac_cols[k]),
                vals[k]
            ))),
            None => Ok(()),
        }
    }
    fn scaling(&self, obj: &mut f64, x_scale: &mut [f64], g_scale: &mut [f64]) -> bool {
        match &self.scales {
            Some((xs, gs)) => {
                *obj = 1.0;
                x_scale.copy_from_slice(xs);
                g_scale.copy_from_slice(gs);
                true
            }
            None => false,
        }
    }
    fn has_hessian(&self) -> bool {
        true
    }
    fn hessian_nonzeros(&self) -> usize {
        self.hess_rows.len()
    }
    fn hessian_structure(&self, rows: &mut [usize], cols: &mut [usize]) {
        rows.copy_from_slice(&self.hess_rows);
        cols.copy_from_slice(&self.hess_cols);
    }
    fn hessian_values(
        &mut self,
        x: &[f64],
        _new_x: bool,
        obj_factor: f64,
        lambda: &[f64],
        vals: &mut [f64],
    ) -> EvalResult {
        vals.fill(0.0);
        let ctx = Ctx { tapes: &self.tapes };
        let heavy = self.heavy;
        let parts = &mut self.scratch;
        for_elements(&self.elements, heavy, vals, parts, |el, vals, sc| {
            if el.hess.is_empty() {
                return;
            }
            sc.mult.clear();
            sc.mult.extend(el.targets.iter().map(|t| match t {
                Target::Row(r) => lambda[*r],
                Target::Objective => obj_factor,
            }));
            if sc.mult.iter().all(|m| *m == 0.0) {
                return;
            }
            ctx.hessian(el, x, sc, vals);
        });
        match vals.iter().position(|v| !v.is_finite()) {
            Some(k) => Err(EvalError(format!(
                "the second derivative of the Lagrangian with respect to {} and {} is {}",
                self.describe_var(self.hess_rows[k]),
                self.describe_var(self.hess_cols[k]),
                vals[k]
            ))),
            None => Ok(()),
        }
    }
}
