//! Systems from problem phases, re-simulation of solutions, and IFDOC.
//!
//! - [`PhaseSystem`]: ẋ = f(x, u(t), t, p) of one phase, with controls from a function of time.
//!   For a model phase the skeleton's forward dynamics give u̇ even when the problem was solved
//!   with implicit dynamics (the collocation's `udot_<q>` controls are not used).
//! - [`resimulate`]: each phase integrated from its collocation state at the phase start,
//!   driven by the collocation's own control polynomials (interval by interval, so that a
//!   control never jumps inside a step); the largest deviation of every state is reported.
//! - [`simulate_recorded`]: controls from a table (CSV, .sto, .mot), linearly interpolated.
//! - [`ifdoc`]: forward simulation under feedback: at every control step a PD law on the
//!   joint angles and speeds gives the wanted accelerations, inverse dynamics the moments,
//!   load sharing within the activations reachable in one step (the IFDO bounds) the target
//!   activations, and the inverse activation map the excitations held over the step.

use super::plant::Plant;
use super::{integrate, Options, SimError, Stats, System};
use crate::biomech::Model;
use crate::inverse::{Criterion, Motion};
use crate::problem::{Dyn, Phase, PhaseModel, Problem};
use crate::solution::{PhaseSolution, Solution};
use crate::transcription::scheme::{barycentric_weights, Element};
use num_dual::DualNum;
use serde::{Deserialize, Serialize};

pub use crate::solution::verification::{PhaseVerification, StateDeviation, Verification};

/// One phase as an ODE, with controls `controls(t, out)`.
pub struct PhaseSystem<'a> {
    phase: &'a Phase,
    params: &'a [f64],
    controls: &'a dyn Fn(f64, &mut [f64]),
}

impl<'a> PhaseSystem<'a> {
    /// The phase slots at (t, x): the states, the controls at t, the parameters, t.
    fn slots<D: DualNum<Primitive = f64> + Copy>(&self, t: f64, x: &[D]) -> Vec<D> {
        let ph = self.phase;
        let nx = ph.states.len();
        let nu = ph.controls.len();
        let mut u = vec![0.0; nu];
        (self.controls)(t, &mut u);
        let mut slots: Vec<D> = Vec::with_capacity(nx + nu + self.params.len() + 1);
        slots.extend_from_slice(&x[..nx]);
        slots.extend(u.iter().map(|&v| D::from(v)));
        slots.extend(self.params.iter().map(|&v| D::from(v)));
        slots.push(D::from(t));
        slots
    }

    /// The system of `phase` with parameter values `params` and the given controls.
    pub fn new(phase: &'a Phase, params: &'a [f64], controls: &'a dyn Fn(f64, &mut [f64])) -> Self {
        PhaseSystem {
            phase,
            params,
            controls,
        }
    }
}

impl System for PhaseSystem<'_> {
    fn dim(&self) -> usize {
        self.phase.states.len()
    }

    fn rhs<D: DualNum<Primitive = f64> + Copy>(&self, t: f64, x: &[D], out: &mut [D]) {
        self.phase.state_derivative(&self.slots(t, x), out);
    }

    /// The generic dual passes for the columns of q, u and whatever else; for the activations'
    /// columns the model's closed form in the u̇ rows ([`PhaseModel::activation_jacobian`]) and
    /// one-direction duals of the other rows that read them (the activation dynamics): with
    /// 138 DAS3 elements those are 138 of the shoulder's 160 columns, which dual passes would
    /// carry through every muscle path.
    fn jacobian(&self, t: f64, x: &[f64], cols: &[bool], jac: &mut [f64]) -> usize {
        type D1 = num_dual::Dual64;
        let ph = self.phase;
        let nx = ph.states.len();
        let slots = self.slots(t, x);
        let closed = ph
            .model
            .as_ref()
            .filter(|m| m.has_activation_dynamics())
            .and_then(|m| Some((m, m.activation_jacobian(&slots, nx)?)));
        let Some((m, da)) = closed else {
            super::jacobian(self, t, x, cols, jac);
            return super::jacobian_passes(cols);
        };
        let mut act = vec![false; nx];
        m.activation_slots(nx).for_each(|c| act[c] = cols[c]);
        let rest: Vec<bool> = cols.iter().zip(&act).map(|(&c, &a)| c && !a).collect();
        super::jacobian(self, t, x, &rest, jac);
        let mut dual: Vec<D1> = slots.iter().map(|&v| D1::from_re(v)).collect();
        let mut ws = Vec::new();
        // row s's derivative in activation column c, on a one-direction dual
        let mut seeded = |c: usize, eval: &mut dyn FnMut(&[D1], &mut Vec<D1>) -> D1| {
            dual[c] = D1::from_re(slots[c]).derivative();
            let d = eval(&dual, &mut ws).eps;
            dual[c] = D1::from_re(slots[c]);
            d
        };
        let first = m.activation_slots(nx).start;
        for (s, d) in ph.dynamics.iter().enumerate() {
            match d {
                Dyn::ModelAcceleration(j) => {
                    for c in (0..nx).filter(|&c| act[c]) {
                        jac[s * nx + c] = da[*j][c - first];
                    }
                }
                Dyn::ModelActivation(i) => {
                    let c = m.activation(*i).slot(nx);
                    if act[c] {
                        jac[s * nx + c] =
                            seeded(c, &mut |v, _| m.activation_derivative(*i, v[nx + i], v[c]));
                    }
                }
                Dyn::Expr(tape) => {
                    for &c in tape.inputs().iter().filter(|&&c| c < nx && act[c]) {
                        jac[s * nx + c] = seeded(c, &mut |v, w| tape.eval(v, w));
                    }
                }
            }
        }
        super::jacobian_passes(&rest) + 1
    }

    fn pattern(&self) -> Vec<(usize, usize)> {
        let ph = self.phase;
        let nx = ph.states.len();
        let mut p = Vec::new();
        for (s, d) in ph.dynamics.iter().enumerate() {
            match d {
                Dyn::Expr(tape) => {
                    p.extend(tape.inputs().iter().filter(|&&i| i < nx).map(|&i| (s, i)))
                }
                Dyn::ModelAcceleration(_) => {
                    let m = ph.model.as_ref().expect("model phase");
                    p.extend((0..m.num_states()).map(|i| (s, i)));
                }
                Dyn::ModelActivation(i) => {
                    let m = ph.model.as_ref().expect("model phase");
                    p.push((s, m.activation(*i).slot(nx)));
                }
            }
        }
        p
    }
}

/// The control polynomial of mesh interval `k` of a phase solution (degree n − 1 through its
/// n collocated points), evaluable anywhere (extrapolated outside the interval).
pub struct IntervalControls {
    nodes: Vec<f64>,
    weights: Vec<f64>,
    values: Vec<Vec<f64>>,
    t0: f64,
    span: f64,
}

impl IntervalControls {
    /// The controls of interval `k` of `p`.
    pub fn new(p: &PhaseSolution, k: usize) -> IntervalControls {
        let n = p.points[k];
        let el = Element::new(p.scheme, n);
        let start: usize = p.points[..k].iter().sum();
        let (a, b) = (p.breaks[k], p.breaks[k + 1]);
        // the collocated support points, as normalised phase times
        let cols: Vec<usize> = el.collocated.clone();
        let nodes: Vec<f64> = cols
            .iter()
            .map(|&s| a + (el.support[s] + 1.0) * 0.5 * (b - a))
            .collect();
        let values = p
            .controls
            .iter()
            .map(|c| cols.iter().map(|&s| c[start + s]).collect())
            .collect();
        IntervalControls {
            weights: barycentric_weights(&nodes),
            nodes,
            values,
            t0: p.t0,
            span: p.tf - p.t0,
        }
    }

    /// The controls at time `t`.
    pub fn eval(&self, t: f64, out: &mut [f64]) {
        let tau = if self.span > 0.0 {
            2.0 * (t - self.t0) / self.span - 1.0
        } else {
            -1.0
        };
        // Lagrange basis at tau (exact at a node)
        let n = self.nodes.len();
        let mut basis = vec![0.0; n];
        if let Some(i) = self.nodes.iter().position(|&x| x == tau) {
            basis[i] = 1.0;
        } else {
            let l: f64 = self.nodes.iter().map(|&x| tau - x).product();
            for j in 0..n {
                basis[j] = l * self.weights[j] / (tau - self.nodes[j]);
            }
        }
        for (o, v) in out.iter_mut().zip(&self.values) {
            *o = v.iter().zip(&basis).map(|(a, b)| a * b).sum();
        }
    }
}

/// One simulated phase.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SimPhase {
    /// Phase name.
    pub name: String,
    /// State names.
    pub state_names: Vec<String>,
    /// Output times.
    pub time: Vec<f64>,
    /// `states[s][k]`.
    pub states: Vec<Vec<f64>>,
    /// The collocation states at the same times (re-simulations), `reference[s][k]`.
    pub reference: Option<Vec<Vec<f64>>>,
    /// Largest |simulated − collocation| of every state (re-simulations).
    pub deviation: Vec<StateDeviation>,
}

/// A forward simulation.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Simulation {
    /// The problem.
    pub problem: String,
    /// Integrator settings.
    pub options: Options,
    /// Phases.
    pub phases: Vec<SimPhase>,
    /// Work done.
    pub stats: Stats,
    /// Wall time (s).
    pub time_s: f64,
}

impl Simulation {
    /// The largest deviation over all states of a phase (None for plain simulations).
    pub fn max_deviation(&self, phase: usize) -> Option<&StateDeviation> {
        self.phases[phase]
            .deviation
            .iter()
            .max_by(|a, b| a.max_abs.total_cmp(&b.max_abs))
    }
}

/// Appends states given point by point (`rows[k][s]`) to per-state columns (`cols[s]`).
fn push_columns(cols: &mut [Vec<f64>], rows: &[Vec<f64>]) {
    for row in rows {
        for (c, v) in cols.iter_mut().zip(row) {
            c.push(*v);
        }
    }
}

fn param_values(sol: &Solution) -> Vec<f64> {
    sol.parameters.iter().map(|(_, v)| *v).collect()
}

/// Re-simulates a solution: every phase from its collocation state at the phase start, driven
/// by the solution's control polynomials, with the states compared at every mesh point.
pub fn resimulate(problem: &Problem, sol: &Solution, o: &Options) -> Result<Simulation, SimError> {
    let start = std::time::Instant::now();
    if sol.phases.len() != problem.phases.len() {
        return Err(SimError::Input(format!(
            "the solution has {} phases, the problem {}",
            sol.phases.len(),
            problem.phases.len()
        )));
    }
    let params = param_values(sol);
    let mut stats = Stats::default();
    let mut phases = Vec::new();
    for (ph, ps) in problem.phases.iter().zip(&sol.phases) {
        let names: Vec<String> = ph.states.iter().map(|s| s.name.clone()).collect();
        if names != ps.state_names {
            return Err(SimError::Input(format!(
                "phase {}: the solution's states {:?} are not the problem's {:?}",
                ph.name, ps.state_names, names
            )));
        }
        let nx = names.len();
        let mut x: Vec<f64> = ps.states.iter().map(|s| s[0]).collect();
        let mut sim: Vec<Vec<f64>> = x.iter().map(|&v| vec![v]).collect();
        let mut start_pt = 0;
        for k in 0..ps.points.len() {
            let ctl = IntervalControls::new(ps, k);
            let f = |t: f64, out: &mut [f64]| ctl.eval(t, out);
            let sys = PhaseSystem::new(ph, &params, &f);
            let n = ps.points[k];
            let times: Vec<f64> = ps.time[start_pt + 1..=start_pt + n].to_vec();
            let tr = integrate(&sys, ps.time[start_pt], &x, &times, o)?;
            stats.add(&tr.stats);
            push_columns(&mut sim, &tr.states);
            x = tr.states.last().cloned().unwrap_or(x);
            start_pt += n;
        }
        let deviation = (0..nx)
            .map(|s| {
                let (k, d) = sim[s]
                    .iter()
                    .zip(&ps.states[s])
                    .map(|(a, b)| (a - b).abs())
                    .enumerate()
                    .fold((0, 0.0), |acc, (k, d)| if d > acc.1 { (k, d) } else { acc });
                StateDeviation {
                    state: names[s].clone(),
                    max_abs: d,
                    at_time: ps.time[k],
                }
            })
            .collect();
        phases.push(SimPhase {
            name: ph.name.clone(),
            state_names: names,
            time: ps.time.clone(),
            states: sim,
            reference: Some(ps.states.clone()),
            deviation,
        });
    }
    Ok(Simulation {
        problem: problem.name.clone(),
        options: *o,
        phases,
        stats,
        time_s: start.elapsed().as_secs_f64(),
    })
}

/// The accuracy check between collocation points (issue 21): every mesh interval of every
/// phase re-integrated on its own, from the collocation state at its start and with its own
/// control polynomial, to each of its support points. Returns, per phase and interval, the
/// largest deviation from the collocation states relative to 1 + the state's largest
/// magnitude in the interval (the scale of the refinement's error estimate). An interval the
/// integrator cannot cross counts as infinitely off. Unlike a re-simulation of the whole
/// phase this stays meaningful for unstable dynamics, and unlike the error estimate it
/// integrates the true dynamics between the points, where a spurious discrete optimum
/// (a control oscillating inside intervals, energy a scheme adds) is not a solution.
pub fn interval_deviations(problem: &Problem, sol: &Solution, o: &Options) -> Vec<Vec<f64>> {
    let params = param_values(sol);
    // every interval is its own integration: dealt to the evaluation threads in turn
    let jobs: Vec<(usize, usize)> = sol
        .phases
        .iter()
        .enumerate()
        .flat_map(|(p, ps)| (0..ps.points.len()).map(move |k| (p, k)))
        .collect();
    let next = std::sync::atomic::AtomicUsize::new(0);
    let worker = || {
        let mut done = Vec::new();
        loop {
            let j = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            let Some(&(p, k)) = jobs.get(j) else {
                return done;
            };
            let d = state_deviations(&problem.phases[p], &sol.phases[p], &params, k, o)
                .map_or(f64::INFINITY, |d| d.into_iter().fold(0.0, f64::max));
            done.push((p, k, d));
        }
    };
    let threads = crate::transcription::evaluation_threads().min(jobs.len().max(1));
    let results: Vec<(usize, usize, f64)> = if threads <= 1 {
        worker()
    } else {
        std::thread::scope(|s| {
            let hs: Vec<_> = (0..threads).map(|_| s.spawn(worker)).collect();
            hs.into_iter()
                .flat_map(|h| h.join().expect("an accuracy-check thread panicked"))
                .collect()
        })
    };
    let mut out: Vec<Vec<f64>> = sol
        .phases
        .iter()
        .map(|ps| vec![0.0; ps.points.len()])
        .collect();
    for (p, k, d) in results {
        out[p][k] = d;
    }
    out
}

/// The state of phase `phase`'s interval `k` that departs most from its re-integration (see
/// [`interval_deviations`]), with its deviation; None for an interval the integrator cannot
/// cross or a phase without states.
pub fn worst_state(
    problem: &Problem,
    sol: &Solution,
    phase: usize,
    k: usize,
    o: &Options,
) -> Option<(String, f64)> {
    let ps = &sol.phases[phase];
    let d = state_deviations(&problem.phases[phase], ps, &param_values(sol), k, o)?;
    let (s, &v) = d.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1))?;
    v.is_finite().then(|| (ps.state_names[s].clone(), v))
}

/// Per state, the largest deviation of interval `k` of phase `ps` from its re-integration,
/// relative to 1 + the state's largest magnitude in the interval (a NaN counts as infinite);
/// None when the integrator cannot cross the interval.
fn state_deviations(
    ph: &Phase,
    ps: &PhaseSolution,
    params: &[f64],
    k: usize,
    o: &Options,
) -> Option<Vec<f64>> {
    let nx = ps.states.len();
    let start: usize = ps.points[..k].iter().sum();
    let n = ps.points[k];
    let ctl = IntervalControls::new(ps, k);
    let f = |t: f64, out: &mut [f64]| ctl.eval(t, out);
    let sys = PhaseSystem::new(ph, params, &f);
    let x0: Vec<f64> = ps.states.iter().map(|s| s[start]).collect();
    let times = &ps.time[start + 1..=start + n];
    // f64::max drops a NaN, so a NaN deviation is infinite before any max
    let off = |d: f64| if d.is_nan() { f64::INFINITY } else { d };
    let tr = integrate(&sys, ps.time[start], &x0, times, o).ok()?;
    Some(
        (0..nx)
            .map(|s| {
                let pts = &ps.states[s][start..=start + n];
                let scale = 1.0 + pts.iter().fold(0.0, |m: f64, v| m.max(v.abs()));
                tr.states
                    .iter()
                    .zip(&pts[1..])
                    .map(|(x, c)| off((x[s] - c).abs() / scale))
                    .fold(0.0, f64::max)
            })
            .collect(),
    )
}

/// The integrator of the accuracy check for a relative tolerance `tol`: Radau IIA (stiff-safe),
/// adaptive, two orders of magnitude tighter than the tolerance it checks and at most 1e-6
/// (the shoulder's 5 % check: the same deviations to 5 digits as at 1e-8, in a third of the
/// time; session 24).
pub fn check_options(tol: f64) -> Options {
    let rtol = (tol * 1e-2).clamp(1e-12, 1e-6);
    Options {
        method: super::Method::Radau,
        step: 1e-3,
        adaptive: true,
        rtol,
        atol: rtol * 1e-2,
        max_steps: 200_000,
    }
}

/// Simulates a problem with controls from a recording (columns named like the controls,
/// linearly interpolated; a missing control column is an error). Each phase starts from its
/// fixed initial state (or, for the states not fixed there, the recording's column at the
/// phase start, or the previous phase's final state); `outputs` points per phase.
pub fn simulate_recorded(
    problem: &Problem,
    rec: &crate::motion::Recording,
    o: &Options,
    outputs: usize,
) -> Result<Simulation, SimError> {
    let start = std::time::Instant::now();
    let params: Vec<f64> = problem.parameters.iter().map(|p| p.guess).collect();
    let lerp = |col: &[f64], t: f64| -> f64 {
        let ts = &rec.time;
        match ts.iter().position(|&x| x >= t) {
            Some(0) => col[0],
            None => col[col.len() - 1],
            Some(i) => {
                let w = (t - ts[i - 1]) / (ts[i] - ts[i - 1]);
                col[i - 1] * (1.0 - w) + col[i] * w
            }
        }
    };
    let mut stats = Stats::default();
    let mut phases = Vec::new();
    let mut prev: Option<Vec<f64>> = None;
    for ph in &problem.phases {
        let (t0, tf) = (ph.t0.lo(), ph.tf.lo());
        if t0 != ph.t0.hi() || tf != ph.tf.hi() {
            return Err(SimError::Input(format!(
                "phase {}: simulating with recorded controls needs fixed t0 and tf",
                ph.name
            )));
        }
        let cols: Vec<&[f64]> = ph
            .controls
            .iter()
            .filter(|c| !c.name.starts_with("udot_"))
            .map(|c| {
                rec.column(&c.name).ok_or_else(|| {
                    SimError::Input(format!(
                        "{}: no column '{}' for control {} of phase {}",
                        rec.file.display(),
                        c.name,
                        c.name,
                        ph.name
                    ))
                })
            })
            .collect::<Result<_, _>>()?;
        let f = |t: f64, out: &mut [f64]| {
            for (o, c) in out.iter_mut().zip(&cols) {
                *o = lerp(c, t);
            }
        };
        let x0: Vec<f64> = ph
            .states
            .iter()
            .enumerate()
            .map(|(s, st)| {
                if st.initial.lo() == st.initial.hi() && st.initial.lo().is_finite() {
                    Ok(st.initial.lo())
                } else if let Some(c) = rec.column(&st.name) {
                    Ok(lerp(c, t0))
                } else if let Some(p) = &prev {
                    Ok(p[s])
                } else {
                    Err(SimError::Input(format!(
                        "phase {}: state {} has no fixed initial value; fix it in the problem \
                         (`initial:`) or give a column '{}' in {}",
                        ph.name,
                        st.name,
                        st.name,
                        rec.file.display()
                    )))
                }
            })
            .collect::<Result<_, _>>()?;
        let sys = PhaseSystem::new(ph, &params, &f);
        let times: Vec<f64> = (1..=outputs)
            .map(|k| t0 + (tf - t0) * k as f64 / outputs as f64)
            .collect();
        let tr = integrate(&sys, t0, &x0, &times, o)?;
        stats.add(&tr.stats);
        let nx = x0.len();
        let mut states: Vec<Vec<f64>> = (0..nx).map(|s| vec![x0[s]]).collect();
        push_columns(&mut states, &tr.states);
        prev = tr.states.last().cloned();
        let mut time = vec![t0];
        time.extend(times);
        phases.push(SimPhase {
            name: ph.name.clone(),
            state_names: ph.states.iter().map(|s| s.name.clone()).collect(),
            time,
            states,
            reference: None,
            deviation: Vec::new(),
        });
    }
    Ok(Simulation {
        problem: problem.name.clone(),
        options: *o,
        phases,
        stats,
        time_s: start.elapsed().as_secs_f64(),
    })
}

/// Settings of IFDOC.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct IfdocSettings {
    /// Control step (s): excitations are held constant over it.
    pub step: f64,
    /// Natural frequency of the PD law (rad/s): Kp = ω², Kd = 2ζω.
    pub omega: f64,
    /// Damping ratio ζ.
    pub zeta: f64,
    /// Load-sharing criterion.
    pub criterion: Criterion,
    /// Substeps of the activation map.
    pub substeps: usize,
}

impl Default for IfdocSettings {
    fn default() -> Self {
        IfdocSettings {
            step: 0.0025,
            omega: 20.0,
            zeta: 1.0,
            criterion: Criterion::SquaredActivation,
            substeps: 8,
        }
    }
}

/// The result of IFDOC.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Ifdoc {
    /// Control-step times.
    pub time: Vec<f64>,
    /// Simulated coordinates `q[j][k]`.
    pub q: Vec<Vec<f64>>,
    /// Reference coordinates.
    pub q_ref: Vec<Vec<f64>>,
    /// Activations `a[i][k]`.
    pub a: Vec<Vec<f64>>,
    /// Excitations held from `time[k]` (`e[i][k]`).
    pub e: Vec<Vec<f64>>,
    /// RMS tracking error of every coordinate (deg).
    pub rms_deg: Vec<f64>,
    /// Largest tracking error over all coordinates (deg).
    pub max_deg: f64,
    /// Largest load-sharing residual moment (N m): what the muscles could not deliver.
    pub max_residual: f64,
    /// The start of the first run of at least 50 ms in which the muscles could not deliver
    /// the wanted moments (residual above 1 N m at every step): from there the model cannot
    /// follow the motion as asked.
    pub saturated_from: Option<f64>,
    /// Control steps with a residual above 1 N m.
    pub saturated_steps: usize,
    /// Work of the forward integration.
    pub stats: Stats,
}

/// Drives `model` with IFDOC to follow `motion` over [t0, tf] from the state (q0, u0, a0):
/// any phase model ([`Plant`]) with activation dynamics, the closed-chain shoulder included.
#[allow(clippy::too_many_arguments)]
pub fn ifdoc(
    model: &PhaseModel,
    motion: &dyn Motion,
    t0: f64,
    tf: f64,
    x0: &[f64],
    s: &IfdocSettings,
    o: &Options,
) -> Result<Ifdoc, SimError> {
    if !model.has_activation_dynamics() {
        return Err(SimError::Input(
            "IFDOC (`ocp simulate --follow`) drives the excitations of a model with activation \
             dynamics; this problem's model has `activation_dynamics: false`"
                .into(),
        ));
    }
    let plant = Plant::new(model, s.criterion, s.substeps);
    let (nd, nm) = plant.dims();
    if x0.len() != 2 * nd + nm {
        return Err(SimError::Input(format!(
            "IFDOC needs {} initial states (q, u, a), got {}",
            2 * nd + nm,
            x0.len()
        )));
    }
    if !(tf > t0 && s.step > 0.0) {
        return Err(SimError::Input(format!(
            "empty time span [{t0}, {tf}] or step {}",
            s.step
        )));
    }
    let kp = s.omega * s.omega;
    let kd = 2.0 * s.zeta * s.omega;
    let steps = ((tf - t0) / s.step).round().max(1.0) as usize;
    let h = (tf - t0) / steps as f64;
    let mut x = x0.to_vec();
    let mut out = Ifdoc {
        time: Vec::with_capacity(steps + 1),
        q: vec![Vec::new(); nd],
        q_ref: vec![Vec::new(); nd],
        a: vec![Vec::new(); nm],
        e: vec![Vec::new(); nm],
        rms_deg: vec![0.0; nd],
        max_deg: 0.0,
        max_residual: 0.0,
        saturated_from: None,
        saturated_steps: 0,
        stats: Stats::default(),
    };
    let mut run: Option<(f64, usize)> = None;
    let run_needed = (0.05 / h).ceil() as usize;
    let (mut qr, mut ur, mut udr) = (vec![0.0; nd], vec![0.0; nd], vec![0.0; nd]);
    motion.eval(t0, &mut qr, &mut ur, &mut udr);
    out.record(t0, &x, &qr);
    for k in 0..steps {
        let t = t0 + h * k as f64;
        let t1 = t0 + h * (k + 1) as f64;
        let (q, u, a) = (&x[..nd], &x[nd..2 * nd], &x[2 * nd..]);
        // PD on the error against the reference at the end of the step
        motion.eval(t1, &mut qr, &mut ur, &mut udr);
        let want: Vec<f64> = (0..nd)
            .map(|j| udr[j] + kp * (qr[j] - q[j]) + kd * (ur[j] - u[j]))
            .collect();
        // the moments wanted at the end of the step, at the state predicted there (the
        // activations reached at t1 act with the muscle geometry of t1)
        let qp: Vec<f64> = (0..nd)
            .map(|j| q[j] + h * u[j] + 0.5 * h * h * want[j])
            .collect();
        let up: Vec<f64> = (0..nd).map(|j| u[j] + h * want[j]).collect();
        let (lo, hi) = plant.reachable(a, h);
        let shared = plant.share(t, (&qp, &up, &want), &lo, &hi)?;
        let worst = shared.worst_residual;
        out.max_residual = out.max_residual.max(worst);
        if worst > 1.0 {
            out.saturated_steps += 1;
            let (start, len) = run.unwrap_or((t, 0));
            run = Some((start, len + 1));
            if len + 1 >= run_needed && out.saturated_from.is_none() {
                out.saturated_from = Some(start);
            }
        } else {
            run = None;
        }
        let e = plant.excitations(a, &shared.activations, h);
        for i in 0..nm {
            out.e[i].push(e[i]);
        }
        let tr = plant.step(t, &x, &e, t1, o)?;
        out.stats.add(&tr.stats);
        x = tr.states.into_iter().next_back().expect("one output");
        motion.eval(t1, &mut qr, &mut ur, &mut udr);
        out.record(t1, &x, &qr);
    }
    out.finish();
    Ok(out)
}

impl Ifdoc {
    /// Appends the state `x` (q, u, a) and the reference `qr` at `t`.
    fn record(&mut self, t: f64, x: &[f64], qr: &[f64]) {
        let (nd, nm) = (self.q.len(), self.a.len());
        self.time.push(t);
        for j in 0..nd {
            self.q[j].push(x[j]);
            self.q_ref[j].push(qr[j]);
        }
        for i in 0..nm {
            self.a[i].push(x[2 * nd + i]);
        }
    }

    /// The last excitations held to the end, and the tracking errors.
    fn finish(&mut self) {
        for e in &mut self.e {
            let last = *e.last().unwrap_or(&0.0);
            e.push(last);
        }
        for j in 0..self.q.len() {
            let errs: Vec<f64> = self.q[j]
                .iter()
                .zip(&self.q_ref[j])
                .map(|(a, b)| (a - b).to_degrees())
                .collect();
            self.rms_deg[j] = (errs.iter().map(|e| e * e).sum::<f64>() / errs.len() as f64).sqrt();
            self.max_deg = errs.iter().fold(self.max_deg, |m, e| m.max(e.abs()));
        }
    }
}

/// The model's own ODE (q̇ = u, u̇ from forward dynamics, ȧ from activation dynamics) for
/// excitations held constant.
pub struct ModelSystem<'a> {
    /// The model.
    pub model: &'a Model,
    /// Excitations.
    pub e: &'a [f64],
}

impl System for ModelSystem<'_> {
    fn dim(&self) -> usize {
        2 * self.model.ndof() + self.model.muscles.len()
    }
    fn rhs<D: DualNum<Primitive = f64> + Copy>(&self, _t: f64, x: &[D], out: &mut [D]) {
        let m = self.model;
        let nd = m.ndof();
        let nm = m.muscles.len();
        let (q, u, a) = (&x[..nd], &x[nd..2 * nd], &x[2 * nd..2 * nd + nm]);
        out[..nd].copy_from_slice(u);
        m.accelerations(q, u, a, &mut out[nd..2 * nd]);
        for i in 0..nm {
            out[2 * nd + i] = m.activation.derivative(D::from(self.e[i]), a[i]);
        }
    }
    fn pattern(&self) -> Vec<(usize, usize)> {
        let nd = self.model.ndof();
        let nm = self.model.muscles.len();
        let n = 2 * nd + nm;
        let mut p: Vec<(usize, usize)> = (0..nd).map(|j| (j, nd + j)).collect();
        for r in nd..2 * nd {
            p.extend((0..n).map(|c| (r, c)));
        }
        p.extend((0..nm).map(|i| (2 * nd + i, 2 * nd + i)));
        p
    }
}

/// A collocation solution as a motion to follow: q and u from the state polynomials, u̇ by
/// central differences of u (the polynomials are smooth inside an interval).
pub struct SolutionMotion<'a> {
    /// The phases, in time order.
    pub phases: &'a [PhaseSolution],
    /// Number of coordinates.
    pub ndof: usize,
}

impl SolutionMotion<'_> {
    fn states(&self, t: f64) -> Vec<f64> {
        let p = self
            .phases
            .iter()
            .find(|p| t <= p.tf)
            .unwrap_or_else(|| self.phases.last().expect("a phase"));
        p.states_at(t)
    }
}

impl Motion for SolutionMotion<'_> {
    fn eval(&self, t: f64, q: &mut [f64], u: &mut [f64], udot: &mut [f64]) {
        let x = self.states(t);
        let nd = self.ndof;
        q.copy_from_slice(&x[..nd]);
        u.copy_from_slice(&x[nd..2 * nd]);
        let d = 1e-5;
        let (xp, xm) = (self.states(t + d), self.states(t - d));
        for j in 0..nd {
            udot[j] = (xp[nd + j] - xm[nd + j]) / (2.0 * d);
        }
    }
}

/// Default integrator of `--verify`: Radau IIA (the stiff-safe choice), adaptive, rtol 1e-8.
pub fn verify_options() -> Options {
    Options {
        method: super::Method::Radau,
        step: 1e-3,
        adaptive: true,
        rtol: 1e-8,
        atol: 1e-10,
        max_steps: 2_000_000,
    }
}

/// Re-simulates `sol` (see [`resimulate`]) and sums up the deviations.
pub fn verify(problem: &Problem, sol: &Solution, o: &Options) -> Result<Verification, SimError> {
    let sim = resimulate(problem, sol, o)?;
    let phases = sim
        .phases
        .iter()
        .enumerate()
        .map(|(i, p)| PhaseVerification {
            phase: p.name.clone(),
            worst: sim.max_deviation(i).cloned().unwrap_or(StateDeviation {
                state: String::new(),
                max_abs: 0.0,
                at_time: p.time[0],
            }),
            states: p.deviation.clone(),
        })
        .collect();
    Ok(Verification {
        options: *o,
        phases,
        stats: sim.stats,
        time_s: sim.time_s,
    })
}

fn csv_num(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.12e}")
    } else {
        "NaN".into()
    }
}

fn write_file(dir: &std::path::Path, name: &str, text: &str) -> std::io::Result<()> {
    crate::solution::atomic_write(&dir.join(name), text.as_bytes())
}

/// A table (time + named columns) as CSV and as an OpenSim .sto.
fn write_table(
    dir: &std::path::Path,
    stem: &str,
    names: &[String],
    time: &[f64],
    cols: &[Vec<f64>],
) -> std::io::Result<()> {
    let mut csv = String::from("time");
    for n in names {
        csv.push(',');
        csv.push_str(n);
    }
    csv.push('\n');
    let mut sto = format!(
        "{stem}\nversion=1\nnRows={}\nnColumns={}\ninDegrees=no\nendheader\ntime",
        time.len(),
        names.len() + 1
    );
    for n in names {
        sto.push('\t');
        sto.push_str(n);
    }
    sto.push('\n');
    for (k, t) in time.iter().enumerate() {
        csv.push_str(&csv_num(*t));
        sto.push_str(&csv_num(*t));
        for c in cols {
            csv.push(',');
            csv.push_str(&csv_num(c[k]));
            sto.push('\t');
            sto.push_str(&csv_num(c[k]));
        }
        csv.push('\n');
        sto.push('\n');
    }
    write_file(dir, &format!("{stem}.csv"), &csv)?;
    write_file(dir, &format!("{stem}.sto"), &sto)
}

fn line(name: String, x: Vec<f64>, y: Vec<f64>, dashed: bool, color: usize) -> crate::plot::Series {
    crate::plot::Series {
        name,
        x,
        y,
        dashed,
        color: Some(color),
    }
}

fn plot(title: &str, y: &str, series: Vec<crate::plot::Series>) -> crate::plot::Plot {
    crate::plot::Plot {
        title: title.into(),
        x_label: "time (s)".into(),
        y_label: y.into(),
        series,
        markers: Vec::new(),
        y_range: None,
    }
}

/// Writes `simulation.csv`/`.sto` (states over all phases, with the collocation states as
/// `<state>_collocation` for re-simulations), `summary.json` and one SVG plot per state
/// (simulated solid, collocation dashed). Returns the summary.
pub fn write_simulation(
    sim: &Simulation,
    dir: &std::path::Path,
) -> std::io::Result<serde_json::Value> {
    std::fs::create_dir_all(dir)?;
    let mut names: Vec<String> = Vec::new();
    for p in &sim.phases {
        for n in &p.state_names {
            if !names.contains(n) {
                names.push(n.clone());
            }
        }
    }
    let has_ref = sim.phases.iter().any(|p| p.reference.is_some());
    let mut time = Vec::new();
    let mut cols: Vec<Vec<f64>> = vec![Vec::new(); names.len() * if has_ref { 2 } else { 1 }];
    for p in &sim.phases {
        time.extend_from_slice(&p.time);
        for (c, n) in names.iter().enumerate() {
            let s = p.state_names.iter().position(|m| m == n);
            for k in 0..p.time.len() {
                cols[c].push(s.map_or(f64::NAN, |s| p.states[s][k]));
                if has_ref {
                    let r = s.and_then(|s| p.reference.as_ref().map(|r| r[s][k]));
                    cols[names.len() + c].push(r.unwrap_or(f64::NAN));
                }
            }
        }
    }
    let mut header = names.clone();
    if has_ref {
        header.extend(names.iter().map(|n| format!("{n}_collocation")));
    }
    write_table(dir, "simulation", &header, &time, &cols)?;
    let mut plots = Vec::new();
    for (c, n) in names.iter().enumerate() {
        let deg = n.starts_with('q') || n.starts_with('u');
        let f = if deg {
            180.0 / std::f64::consts::PI
        } else {
            1.0
        };
        let y: Vec<f64> = cols[c].iter().map(|v| v * f).collect();
        let mut series = vec![line(format!("{n} simulated"), time.clone(), y, false, 0)];
        if has_ref {
            let r: Vec<f64> = cols[names.len() + c].iter().map(|v| v * f).collect();
            series.push(line(format!("{n} collocation"), time.clone(), r, true, 1));
        }
        let unit = if n.starts_with('q') {
            format!("{n} (deg)")
        } else if n.starts_with('u') && deg {
            format!("{n} (deg/s)")
        } else {
            n.clone()
        };
        let file = format!("sim_{n}.svg");
        write_file(
            dir,
            &file,
            &plot(&format!("{n}: forward simulation"), &unit, series).to_svg(),
        )?;
        plots.push(file);
    }
    let summary = serde_json::json!({
        "problem": sim.problem,
        "options": sim.options,
        "stats": sim.stats,
        "time_s": sim.time_s,
        "plots": plots,
        "phases": sim.phases.iter().map(|p| serde_json::json!({
            "phase": p.name,
            "t0": p.time.first(),
            "tf": p.time.last(),
            "final_state": p.state_names.iter().zip(&p.states).map(|(n, v)| (n.clone(), *v.last().unwrap_or(&f64::NAN))).collect::<indexmap::IndexMap<_, _>>(),
            "deviation": p.deviation,
        })).collect::<Vec<_>>(),
    });
    write_file(
        dir,
        "summary.json",
        &serde_json::to_string_pretty(&summary).expect("json"),
    )?;
    Ok(summary)
}

/// Writes `ifdoc.csv`/`.sto` (q, reference, activations, excitations), `summary.json` and two
/// plots: the joint angles against the reference, and activations with excitations.
pub fn write_ifdoc(
    r: &Ifdoc,
    model: &PhaseModel,
    s: &IfdocSettings,
    dir: &std::path::Path,
) -> std::io::Result<serde_json::Value> {
    std::fs::create_dir_all(dir)?;
    let coordinates = model.coordinate_names();
    let muscles = model.muscle_names();
    let mut names = Vec::new();
    let mut cols = Vec::new();
    for (j, c) in coordinates.iter().enumerate() {
        names.push(c.to_string());
        cols.push(r.q[j].clone());
        names.push(format!("{c}_reference"));
        cols.push(r.q_ref[j].clone());
    }
    for (i, m) in muscles.iter().enumerate() {
        names.push(format!("a_{m}"));
        cols.push(r.a[i].clone());
        names.push(format!("e_{m}"));
        cols.push(r.e[i].clone());
    }
    write_table(dir, "ifdoc", &names, &r.time, &cols)?;
    let mut sq = Vec::new();
    for (j, c) in coordinates.iter().enumerate() {
        let d = |v: &Vec<f64>| v.iter().map(|x| x.to_degrees()).collect();
        sq.push(line(c.to_string(), r.time.clone(), d(&r.q[j]), false, j));
        sq.push(line(
            format!("{c} reference"),
            r.time.clone(),
            d(&r.q_ref[j]),
            true,
            j,
        ));
    }
    write_file(
        dir,
        "ifdoc_angles.svg",
        &plot(
            "IFDOC: joint angles (solid) and the motion followed (dashed)",
            "angle (deg)",
            sq,
        )
        .to_svg(),
    )?;
    let mut sa = Vec::new();
    for (i, m) in muscles.iter().enumerate() {
        sa.push(line(
            format!("a_{m}"),
            r.time.clone(),
            r.a[i].clone(),
            false,
            i,
        ));
        sa.push(line(
            format!("e_{m}"),
            r.time.clone(),
            r.e[i].clone(),
            true,
            i,
        ));
    }
    write_file(
        dir,
        "ifdoc_activations.svg",
        &plot(
            "IFDOC: activations (solid) and excitations (dashed)",
            "activation, excitation (0-1)",
            sa,
        )
        .to_svg(),
    )?;
    let summary = serde_json::json!({
        "settings": s,
        "rms_deg": coordinates.iter().map(|c| c.to_string()).zip(r.rms_deg.iter().copied()).collect::<indexmap::IndexMap<_, _>>(),
        "max_deg": r.max_deg,
        "max_residual_Nm": r.max_residual,
        "saturated_from_s": r.saturated_from,
        "saturated_steps": r.saturated_steps,
        "steps": r.time.len() - 1,
        "stats": r.stats,
        "plots": ["ifdoc_angles.svg", "ifdoc_activations.svg"],
    });
    write_file(
        dir,
        "summary.json",
        &serde_json::to_string_pretty(&summary).expect("json"),
    )?;
    Ok(summary)
}

/// The initial activations for IFDOC along a motion: static optimisation at `t0`.
pub fn initial_activations(
    model: &PhaseModel,
    motion: &dyn Motion,
    t0: f64,
    criterion: Criterion,
) -> Result<Vec<f64>, SimError> {
    let plant = Plant::new(model, criterion, 1);
    let (nd, nm) = plant.dims();
    let (mut q, mut u, mut ud) = (vec![0.0; nd], vec![0.0; nd], vec![0.0; nd]);
    motion.eval(t0, &mut q, &mut u, &mut ud);
    plant
        .share(t0, (&q, &u, &ud), &vec![0.0; nm], &vec![1.0; nm])
        .map(|s| s.activations)
        .map_err(|e| SimError::Input(format!("static optimisation at t = {t0}: {e}")))
}
