//! Solutions: trajectories at the mesh points, costates from the multipliers, the summary, and
//! output files (OpenSim `.sto`, CSV, JSON).

use crate::nlp::{IterInfo, SolveResult, Status, Timing};
use crate::plot::{Plot, Series};
use crate::problem::{Phase, PhaseModel, Problem};
use crate::transcription::scheme::{barycentric_weights, SchemeKind};
use crate::transcription::{PhaseLayout, Transcription};
use serde::{Deserialize, Serialize};
use std::path::Path;

pub mod animation;
pub mod verification;
pub mod warnings;
pub use verification::Verification;

/// Output errors.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SolutionError {
    /// Writing a file failed.
    #[error("cannot write {path}: {cause}")]
    Io {
        /// the file
        path: String,
        /// the cause (not a `source`: the message says it once)
        cause: std::io::Error,
    },
    /// Reading a solution back failed.
    #[error("cannot read {path}: {message}")]
    Read {
        /// the file
        path: String,
        /// what went wrong
        message: String,
    },
}

/// One phase of a solution.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PhaseSolution {
    /// Phase name.
    pub name: String,
    /// State names.
    pub state_names: Vec<String>,
    /// Control names.
    pub control_names: Vec<String>,
    /// Time of every mesh point (N_tot + 1).
    pub time: Vec<f64>,
    /// `states[s][p]`.
    #[serde(with = "nan_json::nested")]
    pub states: Vec<Vec<f64>>,
    /// `controls[c][p]`; at the non-collocated end point the interval's control polynomial is
    /// extrapolated.
    #[serde(with = "nan_json::nested")]
    pub controls: Vec<Vec<f64>>,
    /// `costates[s][p]` (Garg et al. 2011): −μ/w at collocation points, and at the phase's
    /// non-collocated end point −Σ_i D_{i,N} μ_i (LGR) or start point Σ_i D_{i,0} μ_i
    /// (flipped LGR).
    #[serde(with = "nan_json::nested")]
    pub costates: Vec<Vec<f64>>,
    /// Start time.
    pub t0: f64,
    /// End time.
    pub tf: f64,
    /// Mesh intervals.
    pub intervals: usize,
    /// Collocation points per interval.
    pub points: Vec<usize>,
    /// Interval boundaries on the normalised phase time [−1, 1].
    pub breaks: Vec<f64>,
    /// The collocation scheme.
    pub scheme: SchemeKind,
    /// Integral values (name, value).
    pub integrals: Vec<(String, f64)>,
    /// Model outputs at every point (name with unit, values): muscle forces `F_<m>` (N),
    /// normalised fibre lengths `lM_<m>` and velocities `vM_<m>`, and the muscles' generalised
    /// forces `tau_<q>` (N m, positive in the direction of +q).
    #[serde(with = "nan_json::named")]
    pub outputs: Vec<(String, Vec<f64>)>,
    /// Path constraint values at every point (NaN at points without controls, where path
    /// constraints are not imposed).
    #[serde(default, with = "nan_json::named")]
    pub path: Vec<(String, Vec<f64>)>,
}

/// Outputs of a shoulder phase at every point: element forces `F_<element>` (N), the
/// humerothoracic elevation `elevation` (deg), and the glenohumeral joint force of the humerus
/// on the glenoid `GH_force` (N; `GH_force_BW` in % body weight) with its stability value `GH_stability` (≤ 0 inside the
/// glenoid cone). The GH values need the accelerations and the GH force controls: at a phase's
/// non-collocated end point they come from the controls shown there, the interval's
/// extrapolated polynomial (the cone is a constraint at the collocation points only).
fn shoulder_outputs(
    sh: &crate::biomech::shoulder::ocp::ShoulderOcp,
    states: &[Vec<f64>],
    controls: &[Vec<f64>],
) -> Vec<(String, Vec<f64>)> {
    let m = &sh.model;
    let (n, ne) = (m.ndof(), m.elements.len());
    let np = states.first().map(|s| s.len()).unwrap_or(0);
    let mut forces = vec![vec![0.0; np]; ne];
    let (mut elevation, mut gh, mut stab) = (vec![0.0; np], vec![f64::NAN; np], vec![f64::NAN; np]);
    for p in 0..np {
        let q: Vec<f64> = (0..n).map(|j| states[j][p]).collect();
        let u: Vec<f64> = (0..n).map(|j| states[n + j][p]).collect();
        let (lengths, arms) = m.lengths_and_moment_arms(&q);
        for i in 0..ne {
            let v = -(0..n).map(|j| arms[i][j] * u[j]).sum::<f64>();
            forces[i][p] = sh.element_force(i, states[2 * n + i][p], lengths[i], v);
        }
        elevation[p] = m.humerothoracic(&q)[1];
        let udot: Vec<f64> = (0..n).map(|j| controls[ne + j][p]).collect();
        if udot.iter().all(|v| v.is_finite()) {
            if let Some((base, per)) = m.gh_reaction_terms(&q, &u, &udot, &[]) {
                // the humerus's force on the scapula: −(base − Σ F_i d_i), in scapula axes
                let world: [f64; 3] = std::array::from_fn(|r| {
                    -(base[r] - (0..ne).map(|i| forces[i][p] * per[i][r]).sum::<f64>())
                });
                let f = crate::biomech::vec3::mul_t(&m.scapula_rotation(&q), world);
                gh[p] = (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt();
                stab[p] = m.glenoid.stability(f);
            }
        }
    }
    let mut out: Vec<(String, Vec<f64>)> = m
        .elements
        .iter()
        .zip(forces)
        .map(|(e, f)| (format!("F_{}", e.name), f))
        .collect();
    out.push(("elevation".into(), elevation));
    let bw = sh.body_mass_kg * crate::biomech::shoulder::ocp::GRAVITY;
    out.push((
        "GH_force_BW".into(),
        gh.iter().map(|f| 100.0 * f / bw).collect(),
    ));
    out.push(("GH_force".into(), gh));
    out.push(("GH_stability".into(), stab));
    out
}

/// The names that start with `prefix`.
fn prefixed(names: &[String], prefix: &str) -> Vec<String> {
    names
        .iter()
        .filter(|n| n.starts_with(prefix))
        .cloned()
        .collect()
}

/// The outputs of a tree model's phase (see [`PhaseSolution::outputs`]): every output of
/// [`PhaseModel::outputs`] at every point, from the states and controls.
fn model_outputs(
    pm: &PhaseModel,
    states: &[Vec<f64>],
    controls: &[Vec<f64>],
) -> Vec<(String, Vec<f64>)> {
    let catalogue = pm.outputs();
    let kinds: Vec<_> = catalogue.iter().map(|o| o.kind).collect();
    let np = states.first().map(|s| s.len()).unwrap_or(0);
    let nx = states.len();
    let mut out: Vec<(String, Vec<f64>)> = catalogue
        .into_iter()
        .map(|o| (o.name, vec![0.0; np]))
        .collect();
    let mut slots = vec![0.0; nx + controls.len()];
    let mut values = vec![0.0; kinds.len()];
    for p in 0..np {
        for (s, col) in slots.iter_mut().zip(states.iter().chain(controls)) {
            *s = col[p];
        }
        pm.eval_outputs(&slots, nx, &kinds, &mut values);
        for (o, v) in out.iter_mut().zip(&values) {
            o.1[p] = *v;
        }
    }
    out
}

impl PhaseSolution {
    /// The states at any time `t` in the phase, from the collocation polynomials (the state
    /// polynomial of the interval containing `t`; clamped to the phase).
    pub fn states_at(&self, t: f64) -> Vec<f64> {
        let span = self.tf - self.t0;
        let tau = if span > 0.0 {
            (2.0 * (t - self.t0) / span - 1.0).clamp(-1.0, 1.0)
        } else {
            -1.0
        };
        let k = self
            .breaks
            .windows(2)
            .position(|w| tau <= w[1])
            .unwrap_or(self.points.len() - 1);
        let (a, b) = (self.breaks[k], self.breaks[k + 1]);
        let xi = (2.0 * (tau - a) / (b - a) - 1.0).clamp(-1.0, 1.0);
        let n = self.points[k];
        let el = crate::transcription::scheme::Element::new(self.scheme, n);
        let mut basis = vec![0.0; n + 1];
        el.basis(xi, &mut basis);
        let start: usize = self.points[..k].iter().sum();
        self.states
            .iter()
            .map(|s| (0..=n).map(|j| basis[j] * s[start + j]).sum())
            .collect()
    }
}

/// JSON has no NaN: write it as `null` and read `null` back as NaN.
mod nan_json {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    fn to_opt(v: &[f64]) -> Vec<Option<f64>> {
        v.iter().map(|x| x.is_finite().then_some(*x)).collect()
    }
    fn from_opt(v: Vec<Option<f64>>) -> Vec<f64> {
        v.into_iter().map(|x| x.unwrap_or(f64::NAN)).collect()
    }

    pub mod nested {
        use super::*;
        pub fn serialize<S: Serializer>(v: &[Vec<f64>], s: S) -> Result<S::Ok, S::Error> {
            v.iter().map(|r| to_opt(r)).collect::<Vec<_>>().serialize(s)
        }
        pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<Vec<f64>>, D::Error> {
            Ok(Vec::<Vec<Option<f64>>>::deserialize(d)?
                .into_iter()
                .map(from_opt)
                .collect())
        }
    }

    pub mod named {
        use super::*;
        pub fn serialize<S: Serializer>(v: &[(String, Vec<f64>)], s: S) -> Result<S::Ok, S::Error> {
            v.iter()
                .map(|(n, r)| (n, to_opt(r)))
                .collect::<Vec<_>>()
                .serialize(s)
        }
        pub fn deserialize<'de, D: Deserializer<'de>>(
            d: D,
        ) -> Result<Vec<(String, Vec<f64>)>, D::Error> {
            Ok(Vec::<(String, Vec<Option<f64>>)>::deserialize(d)?
                .into_iter()
                .map(|(n, r)| (n, from_opt(r)))
                .collect())
        }
    }
}

/// NLP sizes.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct NlpSize {
    /// Variables.
    pub variables: usize,
    /// Constraints.
    pub constraints: usize,
    /// Jacobian nonzeros.
    pub jacobian_nonzeros: usize,
    /// Hessian nonzeros (lower triangle).
    pub hessian_nonzeros: usize,
}

/// A cost term in the summary.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CostValue {
    /// Name.
    pub name: String,
    /// Weight.
    pub weight: f64,
    /// Unweighted value.
    pub value: f64,
    /// Weighted value.
    pub weighted: f64,
}

/// The solution of one solve.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Solution {
    /// Problem name.
    pub problem: String,
    /// `solved` on success; otherwise how Ipopt ended.
    pub status: Status,
    /// The status in words.
    pub message: String,
    /// Objective in the user's sense (a maximised expression is reported as itself).
    pub objective: f64,
    /// Ipopt iterations.
    pub iterations: usize,
    /// Failed evaluations.
    pub eval_failures: usize,
    /// The first failed evaluation, `callback: what failed in which phase`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub first_eval_failure: Option<String>,
    /// The last failed evaluation, in the same form.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub last_eval_failure: Option<String>,
    /// Largest constraint or bound violation at the returned point.
    pub max_violation: f64,
    /// Objective terms.
    pub costs: Vec<CostValue>,
    /// Static parameters.
    pub parameters: Vec<(String, f64)>,
    /// Phases.
    pub phases: Vec<PhaseSolution>,
    /// NLP sizes.
    pub nlp: NlpSize,
    /// Timing (s): setup (resolve + transcription), callbacks, ipopt, total.
    pub timing_s: TimingSummary,
    /// Per-iteration history.
    #[serde(default)]
    pub history: Vec<IterInfo>,
    /// Reference optimum, if the problem gives one, and the relative error against it.
    pub reference: Option<ReferenceCheck>,
    /// The mesh iterations.
    pub mesh_history: Vec<MeshIteration>,
    /// Every variable of a `tracking` cost term: its error against the reference.
    pub tracking: Vec<TrackingError>,
    /// How close every inequality constraint and bounded variable came to its limits.
    #[serde(default)]
    pub margins: Vec<Margin>,
    /// Body weight of the model (N), for model-based problems.
    #[serde(default)]
    pub body_weight: Option<f64>,
    /// Forward re-simulation of the solution with its own controls (`ocp solve --verify`).
    #[serde(default)]
    pub verification: Option<Verification>,
    /// The accuracy check between the collocation points (`mesh.accuracy`), when it ran.
    #[serde(default)]
    pub accuracy: Option<AccuracyCheck>,
    /// What would mislead in this solution even when it is `solved` ([`warnings`]): tracked
    /// variables above their RMS threshold, muscles saturated over a stretch. Empty when none.
    #[serde(default)]
    pub warnings: Vec<String>,
    /// The motion as stick figures over time, for the report (model problems).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub animation: Option<animation::Animation>,
}

/// How close one inequality constraint, or the bounds of one variable, came to its limits.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Margin {
    /// `path`, `event`, `state` or `control`.
    pub kind: String,
    /// The phase (none for events).
    pub phase: Option<String>,
    /// The constraint's or variable's name.
    pub name: String,
    /// Lower limit (none = unbounded).
    pub lower: Option<f64>,
    /// Upper limit (none = unbounded).
    pub upper: Option<f64>,
    /// Smallest distance to a limit over the points, min(value − lower, upper − value);
    /// negative = violated.
    pub min_margin: f64,
    /// Time of the smallest margin (none for events).
    pub at_time: Option<f64>,
    /// The limit nearest there: `lower` or `upper`.
    pub nearest: String,
    /// Fraction of the points at which it is active (margin below [`ACTIVE_TOL`] times
    /// max(1, |limit|)).
    pub active_fraction: f64,
}

/// A constraint counts as active where its margin is below this times max(1, |limit|).
pub const ACTIVE_TOL: f64 = 1e-6;

fn finite(v: f64) -> Option<f64> {
    (v.is_finite() && v.abs() < 1e19).then_some(v)
}

/// The margin of values `v` (with their times) against limits: None when unbounded or an
/// equality.
fn margin_of(
    kind: &str,
    phase: Option<&str>,
    name: &str,
    points: impl Iterator<Item = (Option<f64>, f64, f64, f64)>,
) -> Option<Margin> {
    // points: (time, value, lower, upper)
    let mut best: Option<(f64, Option<f64>, &'static str)> = None;
    let (mut n, mut active) = (0usize, 0usize);
    let (mut lo_seen, mut hi_seen) = (None, None);
    for (t, v, lo, hi) in points {
        let (lo, hi) = (finite(lo), finite(hi));
        if lo.is_none() && hi.is_none() || lo == hi || !v.is_finite() {
            continue;
        }
        lo_seen = lo_seen.or(lo);
        hi_seen = hi_seen.or(hi);
        let ml = lo.map(|l| (v - l, l, "lower"));
        let mu = hi.map(|h| (h - v, h, "upper"));
        let (m, lim, which) = match (ml, mu) {
            (Some(a), Some(b)) => {
                if a.0 <= b.0 {
                    a
                } else {
                    b
                }
            }
            (Some(a), None) | (None, Some(a)) => a,
            (None, None) => unreachable!("skipped above"),
        };
        n += 1;
        if m <= ACTIVE_TOL * lim.abs().max(1.0) {
            active += 1;
        }
        if best.is_none_or(|b| m < b.0) {
            best = Some((m, t, which));
        }
    }
    let (m, t, which) = best?;
    Some(Margin {
        kind: kind.into(),
        phase: phase.map(str::to_string),
        name: name.into(),
        lower: lo_seen,
        upper: hi_seen,
        min_margin: m,
        at_time: t,
        nearest: which.into(),
        active_fraction: active as f64 / n as f64,
    })
}

/// How well one variable follows its recorded reference (degrees for angles, degrees per
/// second for angular speeds).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TrackingError {
    /// The cost term.
    pub cost: String,
    /// The phase.
    pub phase: String,
    /// The tracked state or control.
    pub variable: String,
    /// The recording's signal.
    pub signal: String,
    /// `state`, `speed` or `control`.
    pub kind: crate::spec::TrackKind,
    /// Unit of the errors (`deg`, `deg/s`, or the variable's own).
    pub unit: String,
    /// RMS of (solution − reference) over the reference samples inside the phase.
    pub rms: f64,
    /// Largest |solution − reference| there.
    pub max_abs: f64,
    /// The RMS above which the solve warns (in `unit`; the term's `warn_rms`, by default
    /// [`warnings::DEFAULT_TRACKING_RMS_DEG`] for angles; none: never).
    #[serde(default)]
    pub warn_rms: Option<f64>,
    /// RMS against the recording before resampling and filtering (`state`, `control`).
    pub rms_measured: Option<f64>,
    /// Number of reference samples compared.
    pub samples: usize,
    /// Times of the reference samples.
    #[serde(default)]
    pub time: Vec<f64>,
    /// The reference there (in `unit`).
    #[serde(default)]
    pub reference: Vec<f64>,
    /// The solution there (in `unit`).
    #[serde(default)]
    pub solution: Vec<f64>,
}

/// Linear interpolation in increasing `t` (clamped).
fn lerp(t: &[f64], y: &[f64], x: f64) -> f64 {
    let n = t.len();
    if x <= t[0] {
        return y[0];
    }
    if x >= t[n - 1] {
        return y[n - 1];
    }
    let k = t.partition_point(|&v| v <= x).clamp(1, n - 1);
    let (a, b) = (t[k - 1], t[k]);
    if b == a {
        return y[k];
    }
    y[k - 1] + (y[k] - y[k - 1]) * (x - a) / (b - a)
}

fn tracking_errors(problem: &Problem, phases: &[PhaseSolution]) -> Vec<TrackingError> {
    let mut out = Vec::new();
    for tk in &problem.tracking {
        let (ph, p) = (&problem.phases[tk.phase], &phases[tk.phase]);
        let vars = if tk.control { &ph.controls } else { &ph.states };
        let Some(i) = vars.iter().position(|v| v.name == tk.variable) else {
            continue;
        };
        let (unit, f) = match vars[i].unit.as_str() {
            "rad" => ("deg".to_string(), 180.0 / std::f64::consts::PI),
            "rad/s" => ("deg/s".to_string(), 180.0 / std::f64::consts::PI),
            u => (u.to_string(), 1.0),
        };
        let default_warn =
            (vars[i].unit == "rad").then(|| warnings::DEFAULT_TRACKING_RMS_DEG.to_radians());
        let warn_rms = tk
            .warn_rms
            .or(default_warn)
            .filter(|w| w.is_finite())
            .map(|w| f * w);
        let value = |t: f64| {
            if tk.control {
                lerp(&p.time, &p.controls[i], t)
            } else {
                p.states_at(t)[i]
            }
        };
        let tol = 1e-9 * (1.0 + p.tf.abs());
        let inside = |t: f64| t >= p.t0 - tol && t <= p.tf + tol;
        let (mut time, mut reference, mut solution) = (Vec::new(), Vec::new(), Vec::new());
        for (&t, &r) in tk.time.iter().zip(&tk.reference) {
            if inside(t) {
                time.push(t);
                reference.push(f * r);
                solution.push(f * value(t));
            }
        }
        let rms_of =
            |e: &[f64]| (e.iter().map(|x| x * x).sum::<f64>() / e.len().max(1) as f64).sqrt();
        let err: Vec<f64> = solution
            .iter()
            .zip(&reference)
            .map(|(a, b)| a - b)
            .collect();
        let measured: Vec<f64> = tk
            .measured
            .0
            .iter()
            .zip(&tk.measured.1)
            .filter(|(t, _)| inside(**t))
            .map(|(&t, &m)| f * (value(t) - m))
            .collect();
        out.push(TrackingError {
            cost: tk.cost.clone(),
            phase: ph.name.clone(),
            variable: tk.variable.clone(),
            signal: tk.signal.clone(),
            kind: tk.kind,
            unit,
            rms: rms_of(&err),
            max_abs: err.iter().fold(0.0, |m: f64, e| m.max(e.abs())),
            warn_rms,
            rms_measured: (!measured.is_empty()).then(|| rms_of(&measured)),
            samples: err.len(),
            time,
            reference,
            solution,
        });
    }
    out
}

/// One mesh iteration of a solve.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct MeshIteration {
    /// 0 = the initial mesh.
    pub iteration: usize,
    /// Intervals per phase.
    pub intervals: Vec<usize>,
    /// Collocation points per phase.
    pub points: Vec<usize>,
    /// Largest relative state error over all intervals (when refinement is on).
    pub max_error: Option<f64>,
    /// Ipopt iterations on this mesh.
    pub ipopt_iterations: usize,
    /// Ipopt's status on this mesh.
    pub status: Status,
    /// Objective (as Ipopt minimised it).
    pub objective: f64,
    /// Wall time of this mesh iteration (s).
    pub time_s: f64,
}

/// The accuracy check of a solution: every mesh interval re-integrated on its own from its
/// collocated start with its own controls, against the collocated states (issue 21).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AccuracyCheck {
    /// The largest relative deviation allowed (`mesh.accuracy`).
    pub tolerance: f64,
    /// The largest relative deviation of any interval (scale: 1 + the state's largest
    /// magnitude in the interval).
    pub max_deviation: f64,
    /// The phase of the worst interval.
    pub phase: String,
    /// The worst interval (0-based) and the phase's number of intervals.
    pub interval: usize,
    /// Intervals of that phase.
    pub intervals: usize,
    /// The worst interval's start and end times.
    pub time: [f64; 2],
    /// `max_deviation <= tolerance`.
    pub ok: bool,
    /// The state of the worst interval that departs most, when the check failed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub state: Option<String>,
}

impl AccuracyCheck {
    /// The check of `sol` from per-phase, per-interval deviations (`None` without intervals).
    pub fn new(sol: &Solution, deviations: &[Vec<f64>], tolerance: f64) -> Option<AccuracyCheck> {
        let (pi, k, d) = deviations
            .iter()
            .enumerate()
            .flat_map(|(pi, ds)| ds.iter().enumerate().map(move |(k, &d)| (pi, k, d)))
            .fold(None, |best: Option<(usize, usize, f64)>, c| match best {
                Some(b) if b.2 >= c.2 => Some(b),
                _ => Some(c),
            })?;
        let p = &sol.phases[pi];
        let at = |tau: f64| p.t0 + (p.tf - p.t0) * (tau + 1.0) / 2.0;
        Some(AccuracyCheck {
            tolerance,
            max_deviation: d,
            phase: p.name.clone(),
            interval: k,
            intervals: deviations[pi].len(),
            time: [at(p.breaks[k]), at(p.breaks[k + 1])],
            ok: d <= tolerance,
            state: None,
        })
    }

    /// What a failed check tells the user; `lgr` (the phase is on LGR) adds the advice to use
    /// flipped LGR.
    pub fn describe(&self, lgr: bool) -> String {
        format!(
            "phase {}, interval {} of {} (t = {:.6}..{:.6}): re-integrated with its own \
             controls, the states depart from the collocated ones by {:.3e} (relative{}) > \
             mesh.accuracy {:.1e}; the collocation equations hold but the trajectory is not \
             one of the dynamics: refine the mesh (mesh.refine){}",
            self.phase,
            self.interval + 1,
            self.intervals,
            self.time[0],
            self.time[1],
            self.max_deviation,
            self.state
                .as_ref()
                .map_or(String::new(), |s| format!(", most in {s}")),
            self.tolerance,
            if lgr {
                ", use more points per interval, or scheme: flipped_lgr (whose collocation \
                 does not add energy to oscillations)"
            } else {
                " or use more points per interval"
            }
        )
    }
}

/// Comparison with the problem's reference optimum.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct ReferenceCheck {
    /// Reference objective.
    pub objective: f64,
    /// Allowed relative error.
    pub tolerance_rel: f64,
    /// Achieved relative error.
    pub error_rel: f64,
    /// Within tolerance.
    pub ok: bool,
}

/// Timing of a whole `ocp solve`.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
pub struct TimingSummary {
    /// Resolution and transcription.
    pub setup: f64,
    /// Inside our NLP callbacks.
    pub callbacks: f64,
    /// Inside Ipopt (excluding callbacks).
    pub ipopt: f64,
    /// Everything.
    pub total: f64,
}

impl TimingSummary {
    /// From the setup time and Ipopt's timing.
    pub fn new(setup: f64, t: &Timing) -> TimingSummary {
        TimingSummary {
            setup,
            callbacks: t.callbacks,
            ipopt: t.ipopt,
            total: setup + t.total,
        }
    }
}

fn extrapolate_control(values: &[f64], nodes: &[f64], x: f64) -> f64 {
    if values.len() == 1 {
        return values[0];
    }
    let w = barycentric_weights(nodes);
    let (mut num, mut den) = (0.0, 0.0);
    for j in 0..nodes.len() {
        let d = x - nodes[j];
        if d == 0.0 {
            return values[j];
        }
        num += w[j] / d * values[j];
        den += w[j] / d;
    }
    num / den
}

/// The NLP at Ipopt's returned point: the variables with their bounds, the constraint values
/// and the multipliers, as the phases of a [`Solution`] read them.
struct Point<'a> {
    x: &'a [f64],
    xl: &'a [f64],
    xu: &'a [f64],
    g: &'a [f64],
    lambda: &'a [f64],
}

/// The controls and costates of one phase at all its points: the controls at the collocation
/// points, extrapolated to each interval's non-collocated support point; the costates from the
/// defect multipliers (with the non-collocated interval end of LGR, and the phase start of
/// flipped LGR, from the differentiation matrix).
fn controls_and_costates(lay: &PhaseLayout, pt: &Point) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let (x, lambda) = (pt.x, pt.lambda);
    let np = lay.num_points();
    let mut controls = vec![vec![f64::NAN; np]; lay.nu];
    let mut costates = vec![vec![f64::NAN; np]; lay.nx];
    for (ki, el) in lay.elements.iter().enumerate() {
        let start = lay.interval_start[ki];
        let cn: Vec<f64> = el.collocated.iter().map(|&s| el.support[s]).collect();
        for c in 0..lay.nu {
            let vals: Vec<f64> = lay.colloc[ki]
                .iter()
                .map(|&p| x[lay.control_var(p, c).expect("collocated")])
                .collect();
            for (i, &p) in lay.colloc[ki].iter().enumerate() {
                controls[c][p] = vals[i];
            }
            // the interval's non-collocated support point: the control polynomial
            // extrapolated, within the control's bounds (it is no variable there, and an
            // excitation below 0 at t0 is no excitation)
            let nc = el.noncollocated();
            let p = start + nc;
            if controls[c][p].is_nan() {
                let v = lay.control_var(lay.colloc[ki][0], c).expect("collocated");
                controls[c][p] = extrapolate_control(&vals, &cn, el.support[nc])
                    .max(pt.xl[v])
                    .min(pt.xu[v]);
            }
        }
        for s in 0..lay.nx {
            let mut mu = Vec::with_capacity(el.n);
            for (i, &p) in lay.colloc[ki].iter().enumerate() {
                let m = lambda[lay.defect_rows[ki][i] + s];
                mu.push(m);
                costates[s][p] = -m / el.weights[i];
            }
            if el.kind == SchemeKind::Lgr {
                let p = start + el.n;
                let end: f64 = (0..el.n).map(|i| -el.d(i, el.n) * mu[i]).sum();
                if p == np - 1 || costates[s][p].is_nan() {
                    costates[s][p] = end;
                }
            } else if costates[s][start].is_nan() {
                // flipped LGR's non-collocated start (the phase's t0; inside the phase it is
                // the previous interval's collocated end): the time reversal of LGR's end,
                // from ∂L/∂X(−1) = Σ μ_i D_{i,0} + ∂Φ/∂x(t0) = 0 and λ(t0) = −∂Φ/∂x(t0)
                costates[s][start] = (0..el.n).map(|i| el.d(i, 0) * mu[i]).sum();
            }
        }
    }
    (controls, costates)
}

/// The margins of one phase's path constraints (from their values `path`), states and
/// controls, in that order.
fn phase_margins(
    ph: &Phase,
    lay: &PhaseLayout,
    pt: &Point,
    time: &[f64],
    path: &[(String, Vec<f64>)],
) -> Vec<Margin> {
    let (x, xl, xu) = (pt.x, pt.xl, pt.xu);
    let np = lay.num_points();
    let mut margins = Vec::new();
    for (c, (_, v)) in ph.path.iter().zip(path) {
        margins.extend(margin_of(
            "path",
            Some(&ph.name),
            &c.name,
            v.iter()
                .enumerate()
                .map(|(p, &v)| (Some(time[p]), v, c.bounds.lo(), c.bounds.hi())),
        ));
    }
    for (si, st) in ph.states.iter().enumerate() {
        margins.extend(margin_of(
            "state",
            Some(&ph.name),
            &st.name,
            (0..np).map(|p| {
                let v = lay.state_var(p, si);
                (Some(time[p]), x[v], xl[v], xu[v])
            }),
        ));
    }
    for (ci, co) in ph.controls.iter().enumerate() {
        margins.extend(margin_of(
            "control",
            Some(&ph.name),
            &co.name,
            (0..np).filter_map(|p| {
                let v = lay.control_var(p, ci)?;
                Some((Some(time[p]), x[v], xl[v], xu[v]))
            }),
        ));
    }
    margins
}

/// One phase of the solution at `pt`, with the margins of its constraints and variables.
fn phase_solution(ph: &Phase, lay: &PhaseLayout, pt: &Point) -> (PhaseSolution, Vec<Margin>) {
    let x = pt.x;
    let np = lay.num_points();
    let time: Vec<f64> = (0..np).map(|p| lay.time(x, p)).collect();
    let states: Vec<Vec<f64>> = (0..lay.nx)
        .map(|s| (0..np).map(|p| x[lay.state_var(p, s)]).collect())
        .collect();
    let (controls, costates) = controls_and_costates(lay, pt);
    let outputs = match &ph.model {
        Some(pm @ PhaseModel::Musculoskeletal { .. }) => {
            let mut v = model_outputs(pm, &states, &controls);
            // u̇ is a control already with implicit dynamics
            v.retain(|(n, _)| !ph.controls.iter().any(|c| &c.name == n));
            v
        }
        Some(PhaseModel::Shoulder(sh)) => shoulder_outputs(sh, &states, &controls),
        None => Vec::new(),
    };
    let path: Vec<(String, Vec<f64>)> = ph
        .path
        .iter()
        .zip(&lay.path_rows)
        .map(|(c, rows)| {
            let mut v = vec![f64::NAN; np];
            for &(p, r) in rows {
                v[p] = pt.g[r];
            }
            (c.name.clone(), v)
        })
        .collect();
    let margins = phase_margins(ph, lay, pt, &time, &path);
    let phase = PhaseSolution {
        path,
        name: ph.name.clone(),
        state_names: ph.states.iter().map(|s| s.name.clone()).collect(),
        control_names: ph.controls.iter().map(|c| c.name.clone()).collect(),
        t0: time[0],
        tf: time[np - 1],
        time,
        states,
        controls,
        costates,
        intervals: lay.elements.len(),
        points: lay.mesh.points.clone(),
        breaks: lay.mesh.breaks.clone(),
        scheme: lay.kind,
        outputs,
        integrals: ph
            .integrals
            .iter()
            .enumerate()
            .filter(|(_, q)| !q.name.starts_with("__"))
            .map(|(m, q)| (q.name.clone(), x[lay.q_offset + m]))
            .collect(),
    };
    (phase, margins)
}

/// The largest constraint or bound violation at `pt` (0 when feasible).
fn max_violation(pt: &Point, gl: &[f64], gu: &[f64]) -> f64 {
    let viol = |v: f64, l: f64, u: f64| (l - v).max(v - u).max(0.0);
    pt.g.iter()
        .zip(gl.iter().zip(gu))
        .map(|(&v, (&l, &u))| viol(v, l, u))
        .chain(
            pt.x.iter()
                .zip(pt.xl.iter().zip(pt.xu))
                .map(|(&v, (&l, &u))| viol(v, l, u)),
        )
        .fold(0.0, f64::max)
}

/// The body weight of the first phase with a model (N).
fn body_weight(problem: &Problem) -> Option<f64> {
    problem
        .phases
        .iter()
        .find_map(|p| p.model.as_ref().map(|m| m.body_weight()))
}

/// The status in words, with the last failed evaluation when the solve failed.
fn status_message(res: &SolveResult) -> String {
    match (&res.last_eval_failure, res.status.is_success()) {
        (Some(f), false) => format!(
            "{}; the last of {} failed evaluations: {f}",
            res.status.describe(),
            res.eval_failures
        ),
        _ => res.status.describe().to_string(),
    }
}

impl Solution {
    /// Builds the solution from Ipopt's result.
    pub fn new(
        problem: &Problem,
        tr: &mut Transcription,
        res: &SolveResult,
        setup_s: f64,
    ) -> Solution {
        let x = &res.x;
        let g = tr.constraint_values(x);
        let (gl, gu) = tr.constraint_bounds_vec();
        let (gl, gu) = (gl.to_vec(), gu.to_vec());
        let (xl, xu) = tr.variable_bounds_vec();
        let (xl, xu) = (xl.to_vec(), xu.to_vec());
        let pt = Point {
            x,
            xl: &xl,
            xu: &xu,
            g: &g,
            lambda: &res.lambda,
        };
        let mut margins = Vec::new();
        let mut phases = Vec::new();
        for (pi, ph) in problem.phases.iter().enumerate() {
            let (phase, m) = phase_solution(ph, &tr.phases[pi], &pt);
            margins.extend(m);
            phases.push(phase);
        }
        let parameters = problem
            .parameters
            .iter()
            .enumerate()
            .map(|(k, p)| (p.name.clone(), x[tr.param_offset + k]))
            .collect();
        let costs: Vec<CostValue> = tr
            .objective_terms(x)
            .into_iter()
            .map(|(name, weight, value)| CostValue {
                name,
                weight,
                value,
                weighted: weight * value,
            })
            .collect();
        let total: f64 = costs.iter().map(|c| c.weighted).sum();
        let objective = problem.sense.as_written(total);
        for (ev, &r) in problem.events.iter().zip(&tr.event_rows) {
            margins.extend(margin_of(
                "event",
                None,
                &ev.name,
                std::iter::once((None, g[r], gl[r], gu[r])),
            ));
        }
        let max_violation = max_violation(&pt, &gl, &gu);
        let reference = problem.reference.map(|(r, tol)| {
            let err = (objective - r).abs() / r.abs().max(1e-300);
            ReferenceCheck {
                objective: r,
                tolerance_rel: tol,
                error_rel: err,
                ok: err <= tol,
            }
        });
        let tracking = tracking_errors(problem, &phases);
        let warnings = warnings::warnings(problem, &phases, &tracking);
        let animation = animation::build(problem, &phases, &tracking);
        Solution {
            tracking,
            warnings,
            animation,
            margins,
            body_weight: body_weight(problem),
            verification: None,
            accuracy: None,
            problem: problem.name.clone(),
            status: res.status,
            message: status_message(res),
            objective,
            iterations: res.iterations,
            eval_failures: res.eval_failures,
            first_eval_failure: res.first_eval_failure.clone(),
            last_eval_failure: res.last_eval_failure.clone(),
            max_violation,
            costs,
            parameters,
            phases,
            nlp: NlpSize {
                variables: tr.n(),
                constraints: tr.m(),
                jacobian_nonzeros: crate::nlp::Nlp::jacobian_nonzeros(tr),
                hessian_nonzeros: crate::nlp::Nlp::hessian_nonzeros(tr),
            },
            timing_s: TimingSummary::new(setup_s, &res.timing),
            // Ipopt's per-iteration objective is −J for maximize: as written here too
            history: res
                .history
                .iter()
                .map(|h| IterInfo {
                    objective: problem.sense.as_written(h.objective),
                    ..*h
                })
                .collect(),
            reference,
            mesh_history: Vec::new(),
        }
    }

    /// The summary as JSON (what `ocp solve --json` prints).
    pub fn summary_json(&self) -> serde_json::Value {
        let mut v = serde_json::to_value(self).expect("serialisable");
        // the summary keeps trajectories out; they are in the .sto/.csv files
        if let Some(ps) = v.get_mut("phases").and_then(|p| p.as_array_mut()) {
            for p in ps {
                if let Some(o) = p.as_object_mut() {
                    for k in ["time", "states", "controls", "costates", "outputs", "path"] {
                        o.remove(k);
                    }
                }
            }
        }
        if let Some(ts) = v.get_mut("tracking").and_then(|p| p.as_array_mut()) {
            for t in ts {
                if let Some(o) = t.as_object_mut() {
                    for k in ["time", "reference", "solution"] {
                        o.remove(k);
                    }
                }
            }
        }
        v["history"] = serde_json::to_value(&self.history).expect("serialisable");
        v
    }

    /// Column names and rows of all phases, concatenated in time (shared columns by name).
    fn table(&self) -> (Vec<String>, Vec<Vec<f64>>) {
        let mut cols: Vec<String> = Vec::new();
        for p in &self.phases {
            for n in p.state_names.iter().chain(&p.control_names) {
                if !cols.contains(n) {
                    cols.push(n.clone());
                }
            }
        }
        let mut outs: Vec<String> = Vec::new();
        for p in &self.phases {
            for (n, _) in &p.outputs {
                if !outs.contains(n) {
                    outs.push(n.clone());
                }
            }
        }
        let mut lam: Vec<String> = Vec::new();
        for p in &self.phases {
            for n in &p.state_names {
                let l = format!("lambda_{n}");
                if !lam.contains(&l) {
                    lam.push(l);
                }
            }
        }
        let mut rows = Vec::new();
        for (pi, p) in self.phases.iter().enumerate() {
            for k in 0..p.time.len() {
                let mut r = vec![pi as f64 + 1.0, p.time[k]];
                for c in &cols {
                    let v = if let Some(s) = p.state_names.iter().position(|n| n == c) {
                        p.states[s][k]
                    } else if let Some(u) = p.control_names.iter().position(|n| n == c) {
                        p.controls[u][k]
                    } else {
                        f64::NAN
                    };
                    r.push(v);
                }
                for o in &outs {
                    let v = p
                        .outputs
                        .iter()
                        .find(|(n, _)| n == o)
                        .map(|(_, v)| v[k])
                        .unwrap_or(f64::NAN);
                    r.push(v);
                }
                for l in &lam {
                    let v = p
                        .state_names
                        .iter()
                        .position(|n| format!("lambda_{n}") == *l)
                        .map(|s| p.costates[s][k])
                        .unwrap_or(f64::NAN);
                    r.push(v);
                }
                rows.push(r);
            }
        }
        let mut names = vec!["phase".to_string(), "time".to_string()];
        names.extend(cols);
        names.extend(outs);
        names.extend(lam);
        (names, rows)
    }

    /// Writes `solution.csv`, `solution.sto`, the plots (SVG), `solution.json` and, last,
    /// `summary.json` into `dir` (created if needed); see [`crate::io::begin_output`]. Files are
    /// written under a temporary name and renamed, so none is ever half-written, and the
    /// summary — the commit record — is removed first and written last, so it never claims
    /// files that are missing. The HTML report is written by the report module
    /// (`report::write_solution`) before the summary.
    pub fn write(&self, dir: &Path) -> Result<(), SolutionError> {
        let previous = self.begin_writing(dir)?;
        let files = self.write_files(dir)?;
        self.commit(dir, &previous, &files)
    }

    /// Opens writing into `dir`: the files the previous run's summary listed.
    pub fn begin_writing(&self, dir: &Path) -> Result<Vec<String>, SolutionError> {
        crate::io::begin_output(dir).map_err(|cause| SolutionError::Io {
            path: dir.join(crate::io::SUMMARY).display().to_string(),
            cause,
        })
    }

    /// Writes `summary.json`, listing `files`, and removes what `previous` listed and this
    /// run did not write again.
    pub fn commit(
        &self,
        dir: &Path,
        previous: &[String],
        files: &[String],
    ) -> Result<(), SolutionError> {
        crate::io::commit_output(dir, previous, files, self.summary_json()).map_err(|cause| {
            SolutionError::Io {
                path: dir.join(crate::io::SUMMARY).display().to_string(),
                cause,
            }
        })
    }

    /// Writes every file of the solution but the summary into `dir`: their names.
    pub fn write_files(&self, dir: &Path) -> Result<Vec<String>, SolutionError> {
        let write = |name: &str, bytes: &[u8]| {
            let path = dir.join(name);
            atomic_write(&path, bytes).map_err(|cause| SolutionError::Io {
                path: path.display().to_string(),
                cause,
            })
        };
        let (names, rows) = self.table();
        write("solution.csv", csv_text(&names, &rows).as_bytes())?;
        write("solution.sto", self.sto_text(&names, &rows).as_bytes())?;
        let mut files = vec!["solution.csv".to_string(), "solution.sto".to_string()];
        files.extend(self.write_plots(dir)?);
        let full = serde_json::to_string(self).expect("serialisable");
        write("solution.json", full.as_bytes())?;
        files.push("solution.json".into());
        Ok(files)
    }

    /// The table as OpenSim storage: time first, no phase column, non-decreasing times
    /// (repeated junction points dropped).
    fn sto_text(&self, names: &[String], rows: &[Vec<f64>]) -> String {
        let mut sto_rows: Vec<&Vec<f64>> = Vec::new();
        for r in rows {
            if let Some(last) = sto_rows.last() {
                if r[1] <= last[1] {
                    continue;
                }
            }
            sto_rows.push(r);
        }
        let mut sto = String::new();
        sto.push_str(&format!(
            "{}\nversion=1\nnRows={}\nnColumns={}\ninDegrees=no\nendheader\n",
            self.problem,
            sto_rows.len(),
            names.len() - 1
        ));
        sto.push_str(&names[1..].join("\t"));
        sto.push('\n');
        for r in sto_rows {
            let line: Vec<String> = r[1..].iter().map(|v| fmt_num(*v)).collect();
            sto.push_str(&line.join("\t"));
            sto.push('\n');
        }
        sto
    }

    /// Reads the `solution.json` that [`Solution::write`] put into `dir`.
    pub fn read(dir: &Path) -> Result<Solution, SolutionError> {
        let path = dir.join("solution.json");
        let text = std::fs::read_to_string(&path).map_err(|e| SolutionError::Read {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        serde_json::from_str(&text).map_err(|e| SolutionError::Read {
            path: path.display().to_string(),
            message: e.to_string(),
        })
    }
}

/// A quantity over all phases, concatenated in time.
fn series_over_phases(
    sol: &Solution,
    get: impl Fn(&PhaseSolution) -> Option<Vec<f64>>,
) -> (Vec<f64>, Vec<f64>) {
    let (mut t, mut y) = (Vec::new(), Vec::new());
    for p in &sol.phases {
        if let Some(v) = get(p) {
            t.extend_from_slice(&p.time);
            y.extend(v);
        } else {
            // break the line where a phase lacks the quantity
            t.push(p.t0);
            y.push(f64::NAN);
        }
    }
    (t, y)
}

impl Solution {
    fn markers(&self) -> Vec<(f64, String)> {
        if self.phases.len() < 2 {
            return Vec::new();
        }
        self.phases.iter().map(|p| (p.t0, p.name.clone())).collect()
    }

    fn names(&self, f: impl Fn(&PhaseSolution) -> &Vec<String>) -> Vec<String> {
        let mut v: Vec<String> = Vec::new();
        for p in &self.phases {
            for n in f(p) {
                if !v.contains(n) {
                    v.push(n.clone());
                }
            }
        }
        v
    }

    /// The names of a `(name, values)` list of every phase, in order of first appearance.
    fn pair_names(&self, f: impl Fn(&PhaseSolution) -> &Vec<(String, Vec<f64>)>) -> Vec<String> {
        let mut v: Vec<String> = Vec::new();
        for p in &self.phases {
            for (n, _) in f(p) {
                if !v.contains(n) {
                    v.push(n.clone());
                }
            }
        }
        v
    }

    /// One series per name; the k-th name gets palette colour k, so that lists of the same
    /// muscles (activations and excitations) share colours.
    fn series_of(
        &self,
        names: &[String],
        value: &dyn Fn(&PhaseSolution, &str) -> Option<Vec<f64>>,
        dashed: bool,
    ) -> Vec<Series> {
        names
            .iter()
            .enumerate()
            .map(|(k, n)| {
                let (x, y) = series_over_phases(self, |p| value(p, n));
                Series {
                    name: n.clone(),
                    x,
                    y,
                    dashed,
                    color: Some(k),
                }
            })
            .collect()
    }

    /// "; body weight … N" for plot titles, when the model has one.
    fn body_weight_label(&self) -> String {
        self.body_weight
            .map(|w| format!("; body weight {w:.0} N"))
            .unwrap_or_default()
    }

    /// A plot of states in degrees (angles, or speeds in deg/s).
    fn degrees_plot(
        &self,
        mk: &dyn Fn(&str, &str, Vec<Series>) -> Plot,
        state: &dyn Fn(&PhaseSolution, &str) -> Option<Vec<f64>>,
        names: &[String],
        title: &str,
        unit: &str,
    ) -> Plot {
        let deg = |p: &PhaseSolution, n: &str| {
            state(p, n).map(|v| v.iter().map(|x| x.to_degrees()).collect())
        };
        mk(title, unit, self.series_of(names, &deg, false))
    }

    /// Activations `a_*` (solid) and excitations `e_*` (dashed), on [0, 1].
    fn activations_plot(
        &self,
        mk: &dyn Fn(&str, &str, Vec<Series>) -> Plot,
        state: &dyn Fn(&PhaseSolution, &str) -> Option<Vec<f64>>,
        control: &dyn Fn(&PhaseSolution, &str) -> Option<Vec<f64>>,
    ) -> Plot {
        let a = prefixed(&self.names(|p| &p.state_names), "a_");
        let e = prefixed(&self.names(|p| &p.control_names), "e_");
        let mut series = self.series_of(&a, state, false);
        series.extend(self.series_of(&e, control, true));
        let mut p = mk(
            "Muscle activations (solid) and excitations (dashed)",
            "activation, excitation (0-1)",
            series,
        );
        p.y_range = Some((0.0, 1.0));
        p
    }

    /// The plots of a shoulder solution: coordinates, activations, the largest element forces,
    /// the chain forces, the GH joint force against time and against the elevation, its
    /// stability value and the reserves.
    fn shoulder_plots(
        &self,
        mk: &dyn Fn(&str, &str, Vec<Series>) -> Plot,
        state: &dyn Fn(&PhaseSolution, &str) -> Option<Vec<f64>>,
        control: &dyn Fn(&PhaseSolution, &str) -> Option<Vec<f64>>,
        output: &dyn Fn(&PhaseSolution, &str) -> Option<Vec<f64>>,
    ) -> Vec<(String, Plot)> {
        let mut out = Vec::new();
        let states = self.names(|p| &p.state_names);
        let controls = self.names(|p| &p.control_names);
        let coords: Vec<String> = states
            .iter()
            .filter(|n| states.contains(&format!("u_{n}")))
            .cloned()
            .collect();
        out.push((
            "joint_angles".into(),
            self.degrees_plot(mk, state, &coords, "Coordinates", "angle (deg)"),
        ));
        out.push((
            "activations".into(),
            self.activations_plot(mk, state, control),
        ));
        // the 12 elements with the largest peak force
        let peak = |n: &str| {
            self.phases
                .iter()
                .filter_map(|p| output(p, n))
                .flatten()
                .filter(|v| v.is_finite())
                .fold(0.0, f64::max)
        };
        let mut f: Vec<String> = states
            .iter()
            .filter_map(|n| n.strip_prefix("a_").map(|e| format!("F_{e}")))
            .collect();
        f.sort_by(|x, y| peak(y).total_cmp(&peak(x)));
        f.truncate(12);
        out.push((
            "muscle_forces".into(),
            mk(
                "Element forces (the 12 largest)",
                "force (N)",
                self.series_of(&f, output, false),
            ),
        ));
        let chain: Vec<String> = crate::problem::SHOULDER_CHAIN_FORCES
            .iter()
            .map(|s| s.to_string())
            .collect();
        out.push((
            "chain_forces".into(),
            mk(
                "Chain forces: TS, AI contact (> 0 presses), conoid (> 0 tension)",
                "force (N)",
                self.series_of(&chain, control, false),
            ),
        ));
        let bw = self.body_weight_label();
        out.push((
            "gh_force".into(),
            mk(
                &format!("Glenohumeral joint force (humerus on glenoid){bw}"),
                "force (N)",
                self.series_of(&["GH_force".to_string()], output, false),
            ),
        ));
        let mut against = self.series_of(&["GH_force_BW".to_string()], output, false);
        let (_, elevation) = series_over_phases(self, |p| output(p, "elevation"));
        if let Some(s) = against.first_mut() {
            s.x = elevation;
        }
        let mut p = mk(
            "Glenohumeral joint force against humerothoracic elevation",
            "force (% body weight)",
            against,
        );
        p.x_label = "elevation (deg)".into();
        out.push(("gh_force_elevation".into(), p));
        out.push((
            "gh_stability".into(),
            mk(
                "GH stability: ≤ 0 inside the glenoid cone",
                "stability value (-)",
                self.series_of(&["GH_stability".to_string()], output, false),
            ),
        ));
        let r = prefixed(&controls, "r_");
        if !r.is_empty() {
            out.push((
                "reserves".into(),
                mk(
                    "Reserve actuators (fraction of the reserve moment)",
                    "reserve (-)",
                    self.series_of(&r, control, false),
                ),
            ));
        }
        out
    }

    /// The plots of this solution: one per state and control (or, for a musculoskeletal
    /// model, joint angles, speeds, activations with excitations, muscle forces and torques),
    /// and Ipopt's convergence.
    pub fn plots(&self) -> Vec<(String, Plot)> {
        let mut out: Vec<(String, Plot)> = Vec::new();
        let markers = self.markers();
        let state = |p: &PhaseSolution, n: &str| {
            p.state_names
                .iter()
                .position(|s| s == n)
                .map(|i| p.states[i].clone())
        };
        let control = |p: &PhaseSolution, n: &str| {
            p.control_names
                .iter()
                .position(|s| s == n)
                .map(|i| p.controls[i].clone())
        };
        let output = |p: &PhaseSolution, n: &str| {
            p.outputs
                .iter()
                .find(|(m, _)| m == n)
                .map(|(_, v)| v.clone())
        };
        let mk = |title: &str, y: &str, series: Vec<Series>| Plot {
            title: title.to_string(),
            x_label: "time (s)".into(),
            y_label: y.to_string(),
            series,
            markers: markers.clone(),
            y_range: None,
        };
        let is_model = self.phases.iter().any(|p| !p.outputs.is_empty());
        let is_shoulder = self
            .phases
            .iter()
            .any(|p| p.outputs.iter().any(|(n, _)| n == "GH_force"));
        if is_shoulder {
            out.extend(self.shoulder_plots(&mk, &state, &control, &output));
        } else if is_model {
            out.extend(self.model_plots(&mk, &state, &control, &output));
        } else {
            out.extend(self.variable_plots(&mk, &state, &control));
        }
        out.extend(self.tracking_plots(&markers));
        out.extend(self.constraint_margins_plot(&mk));
        out.push(self.costates_plot(&mk));
        out.push(self.convergence_plot());
        out
    }

    /// The plots of a planar musculoskeletal solution: joint angles and speeds, activations
    /// with excitations, then the muscle outputs ([`Solution::muscle_plots`]).
    fn model_plots(
        &self,
        mk: &dyn Fn(&str, &str, Vec<Series>) -> Plot,
        state: &dyn Fn(&PhaseSolution, &str) -> Option<Vec<f64>>,
        control: &dyn Fn(&PhaseSolution, &str) -> Option<Vec<f64>>,
        output: &dyn Fn(&PhaseSolution, &str) -> Option<Vec<f64>>,
    ) -> Vec<(String, Plot)> {
        let mut out = Vec::new();
        let states = self.names(|p| &p.state_names);
        // the coordinates: the states with a generalised muscle force (`tau_<q>`), else the
        // states named q…
        let outputs = self.pair_names(|p| &p.outputs);
        let mut q: Vec<String> = states
            .iter()
            .filter(|n| {
                outputs
                    .iter()
                    .any(|o| o.strip_prefix("tau_") == Some(n.as_str()))
            })
            .cloned()
            .collect();
        if q.is_empty() {
            q = prefixed(&states, "q");
        }
        out.push((
            "joint_angles".into(),
            self.degrees_plot(mk, state, &q, "Joint angles", "angle (deg)"),
        ));
        let u = prefixed(&states, "u");
        out.push((
            "joint_speeds".into(),
            self.degrees_plot(
                mk,
                state,
                &u,
                "Joint angular velocities",
                "angular velocity (deg/s)",
            ),
        ));
        out.push((
            "activations".into(),
            self.activations_plot(mk, state, control),
        ));
        out.extend(self.muscle_plots(mk, output));
        out
    }

    /// The muscle outputs of a planar model, one plot each: forces, torques, fibre lengths,
    /// power, moment arms, fibre velocities, and the joint reaction forces when there are any.
    fn muscle_plots(
        &self,
        mk: &dyn Fn(&str, &str, Vec<Series>) -> Plot,
        output: &dyn Fn(&PhaseSolution, &str) -> Option<Vec<f64>>,
    ) -> Vec<(String, Plot)> {
        let mut out = Vec::new();
        let onames = self.pair_names(|p| &p.outputs);
        let with = |prefix: &str| -> Vec<String> {
            onames
                .iter()
                .filter(|n| n.starts_with(prefix))
                .cloned()
                .collect()
        };
        let mut push = |name: &str, title: &str, unit: &str, names: &[String]| {
            out.push((
                name.to_string(),
                mk(title, unit, self.series_of(names, output, false)),
            ));
        };
        push("muscle_forces", "Muscle forces", "force (N)", &with("F_"));
        push(
            "muscle_torques",
            "Joint torques from the muscles",
            "generalised force (N m)",
            &with("tau_"),
        );
        push(
            "fiber_lengths",
            "Normalised fibre lengths",
            "fibre length / optimal length (-)",
            &with("lM_"),
        );
        push(
            "muscle_power",
            "Muscle power (positive = shortening under tension)",
            "power (W)",
            &with("P_"),
        );
        // only the moment arms a muscle has (a one-joint muscle's other arm is zero)
        let ra: Vec<String> = with("r_")
            .into_iter()
            .filter(|n| {
                self.phases.iter().any(|p| {
                    p.outputs
                        .iter()
                        .any(|(m, v)| m == n && v.iter().any(|x| x.abs() > 1e-12))
                })
            })
            .collect();
        push(
            "moment_arms",
            "Moment arms ∂l/∂q (positive: lengthens as q grows)",
            "moment arm (m)",
            &ra,
        );
        push(
            "fiber_velocities",
            "Normalised fibre velocities (positive = lengthening)",
            "fibre velocity / maximum velocity (-)",
            &with("vM_"),
        );
        out.extend(self.joint_reactions_plot(mk, &onames, output));
        out
    }

    /// Joint reaction forces: magnitudes (solid) and their vertical components (dashed); none
    /// when the outputs `onames` have no `R_*`.
    fn joint_reactions_plot(
        &self,
        mk: &dyn Fn(&str, &str, Vec<Series>) -> Plot,
        onames: &[String],
        output: &dyn Fn(&PhaseSolution, &str) -> Option<Vec<f64>>,
    ) -> Option<(String, Plot)> {
        let rj: Vec<String> = onames
            .iter()
            .filter(|n| n.starts_with("R_") && !n.ends_with("_x") && !n.ends_with("_y"))
            .cloned()
            .collect();
        if rj.is_empty() {
            return None;
        }
        let mut series = self.series_of(&rj, output, false);
        let ry: Vec<String> = rj.iter().map(|n| format!("{n}_y")).collect();
        series.extend(self.series_of(&ry, output, true));
        let bw = self.body_weight_label();
        Some((
            "joint_reactions".into(),
            mk(
                &format!("Joint reaction forces: |R| (solid), vertical (dashed){bw}"),
                "force (N)",
                series,
            ),
        ))
    }

    /// The plots of a problem without a model: one per state and one per control.
    fn variable_plots(
        &self,
        mk: &dyn Fn(&str, &str, Vec<Series>) -> Plot,
        state: &dyn Fn(&PhaseSolution, &str) -> Option<Vec<f64>>,
        control: &dyn Fn(&PhaseSolution, &str) -> Option<Vec<f64>>,
    ) -> Vec<(String, Plot)> {
        let mut out = Vec::new();
        for n in &self.names(|p| &p.state_names) {
            out.push((
                format!("state_{n}"),
                mk(
                    &format!("State {n}"),
                    n,
                    self.series_of(std::slice::from_ref(n), state, false),
                ),
            ));
        }
        for n in &self.names(|p| &p.control_names) {
            out.push((
                format!("control_{n}"),
                mk(
                    &format!("Control {n}"),
                    n,
                    self.series_of(std::slice::from_ref(n), control, false),
                ),
            ));
        }
        out
    }

    /// Path constraints: distance to the nearest limit (negative = violated); none when no
    /// path constraint has a finite margin.
    fn constraint_margins_plot(
        &self,
        mk: &dyn Fn(&str, &str, Vec<Series>) -> Plot,
    ) -> Option<(String, Plot)> {
        let path_names = self.pair_names(|p| &p.path);
        let margin = |p: &PhaseSolution, n: &str| -> Option<Vec<f64>> {
            let (_, vals) = p.path.iter().find(|(m, _)| m == n)?;
            let lim = self.margins.iter().find(|m| {
                m.kind == "path" && m.name == n && m.phase.as_deref() == Some(p.name.as_str())
            })?;
            Some(
                vals.iter()
                    .map(|&v| {
                        let a = lim.lower.map_or(f64::INFINITY, |l| v - l);
                        let b = lim.upper.map_or(f64::INFINITY, |u| u - v);
                        a.min(b)
                    })
                    .collect(),
            )
        };
        let ms = self.series_of(&path_names, &margin, false);
        ms.iter()
            .any(|s| s.y.iter().any(|v| v.is_finite()))
            .then(|| {
                (
                    "constraint_margins".into(),
                    mk(
                        "Path constraint margins: distance to the nearest limit (0 = active, < 0 = violated)",
                        "margin (constraint units)",
                        ms,
                    ),
                )
            })
    }

    /// The costates of every state (from the defect multipliers).
    fn costates_plot(&self, mk: &dyn Fn(&str, &str, Vec<Series>) -> Plot) -> (String, Plot) {
        let costate = |p: &PhaseSolution, n: &str| {
            p.state_names
                .iter()
                .position(|s| s == n)
                .map(|i| p.costates[i].clone())
        };
        let lam: Vec<Series> = self
            .series_of(&self.names(|p| &p.state_names), &costate, false)
            .into_iter()
            .map(|mut s| {
                s.name = format!("λ_{}", s.name);
                s
            })
            .collect();
        (
            "costates".into(),
            mk("Costates (from the defect multipliers)", "costate", lam),
        )
    }

    /// Ipopt's convergence over all meshes: log10 of the infeasibilities and the barrier
    /// parameter per iteration.
    fn convergence_plot(&self) -> (String, Plot) {
        let it: Vec<f64> = (0..self.history.len()).map(|i| i as f64).collect();
        let lg = |f: &dyn Fn(&IterInfo) -> f64| -> Vec<f64> {
            self.history
                .iter()
                .map(|h| f(h).max(1e-300).log10())
                .collect()
        };
        (
            "convergence".into(),
            Plot {
                title: "Ipopt convergence (all meshes)".into(),
                x_label: "iteration".into(),
                y_label: "log10".into(),
                series: vec![
                    Series::new("primal infeasibility", it.clone(), lg(&|h| h.inf_pr)),
                    Series::new("dual infeasibility", it.clone(), lg(&|h| h.inf_du)),
                    Series::new("barrier parameter", it, lg(&|h| h.mu)),
                ],
                markers: Vec::new(),
                y_range: None,
            },
        )
    }

    /// Tracked variables (solid) against their references (dashed, same colour): one plot per
    /// kind of tracking term.
    fn tracking_plots(&self, markers: &[(f64, String)]) -> Vec<(String, Plot)> {
        use crate::spec::TrackKind;
        let mut out = Vec::new();
        for (kind, name, title) in [
            (
                TrackKind::State,
                "tracking",
                "Tracked (solid) and measured (dashed, filtered)",
            ),
            (
                TrackKind::Speed,
                "tracking_speed",
                "Tracked speeds (solid) and measured (dashed, derivative of the filtered signal)",
            ),
            (
                TrackKind::Control,
                "tracking_control",
                "Tracked controls (solid) and measured (dashed, filtered)",
            ),
        ] {
            let terms: Vec<&TrackingError> =
                self.tracking.iter().filter(|t| t.kind == kind).collect();
            if terms.is_empty() {
                continue;
            }
            let mut series = Vec::new();
            for (k, t) in terms.iter().enumerate() {
                let f = if t.unit.starts_with("deg") {
                    180.0 / std::f64::consts::PI
                } else {
                    1.0
                };
                if let Some(p) = self.phases.iter().find(|p| p.name == t.phase) {
                    let (names, values) = match kind {
                        TrackKind::Control => (&p.control_names, &p.controls),
                        _ => (&p.state_names, &p.states),
                    };
                    if let Some(i) = names.iter().position(|n| n == &t.variable) {
                        series.push(Series {
                            name: format!("{} ({})", t.variable, t.phase),
                            x: p.time.clone(),
                            y: values[i].iter().map(|v| f * v).collect(),
                            dashed: false,
                            color: Some(k),
                        });
                    }
                }
                series.push(Series {
                    name: format!("{} measured", t.signal),
                    x: t.time.clone(),
                    y: t.reference.clone(),
                    dashed: true,
                    color: Some(k),
                });
            }
            let unit = &terms[0].unit;
            out.push((
                name.to_string(),
                Plot {
                    title: title.to_string(),
                    x_label: "time (s)".into(),
                    y_label: if unit.is_empty() {
                        "value".into()
                    } else {
                        format!("value ({unit})")
                    },
                    series,
                    markers: markers.to_vec(),
                    y_range: None,
                },
            ));
        }
        out
    }

    /// Writes every plot as `NAME.svg` and all of them in `plots.svg`.
    pub fn write_plots(&self, dir: &Path) -> Result<Vec<String>, SolutionError> {
        let plots = self.plots();
        let mut names = Vec::new();
        for (name, p) in &plots {
            let path = dir.join(format!("{name}.svg"));
            atomic_write(&path, p.to_svg().as_bytes()).map_err(|cause| SolutionError::Io {
                path: path.display().to_string(),
                cause,
            })?;
            names.push(format!("{name}.svg"));
        }
        // the tracked variables first, then the excitations
        let overview: Vec<Plot> = plots
            .iter()
            .filter(|(n, _)| n.starts_with("tracking"))
            .chain(plots.iter().filter(|(n, _)| n == "activations"))
            .map(|(_, p)| p.clone())
            .collect();
        let all: Vec<Plot> = plots.into_iter().map(|(_, p)| p).collect();
        let path = dir.join("plots.svg");
        atomic_write(&path, crate::plot::panel_svg(&all, 2).as_bytes()).map_err(|cause| {
            SolutionError::Io {
                path: path.display().to_string(),
                cause,
            }
        })?;
        names.push("plots.svg".into());
        if !self.tracking.is_empty() {
            // the tracked variables and the excitations side by side
            let path = dir.join("tracking_overview.svg");
            atomic_write(&path, crate::plot::panel_svg(&overview, 2).as_bytes()).map_err(
                |cause| SolutionError::Io {
                    path: path.display().to_string(),
                    cause,
                },
            )?;
            names.push("tracking_overview.svg".into());
        }
        Ok(names)
    }
}

/// The table as CSV; the phase column is a 1-based index, written as an integer.
fn csv_text(names: &[String], rows: &[Vec<f64>]) -> String {
    let mut csv = names.join(",");
    csv.push('\n');
    for r in rows {
        let mut line = vec![format!("{}", r[0] as usize)];
        line.extend(r[1..].iter().map(|v| fmt_num(*v)));
        csv.push_str(&line.join(","));
        csv.push('\n');
    }
    csv
}

fn fmt_num(v: f64) -> String {
    if v.is_nan() {
        "NaN".into()
    } else if v == 0.0 {
        "0".into()
    } else {
        format!("{v:.12e}")
    }
}

pub use crate::io::atomic_write;
