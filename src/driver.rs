//! The library path behind `ocp solve` and `ocp check`: load, resolve, transcribe, solve.
//! Tests call these functions so that they exercise exactly what the CLI runs.

use crate::nlp::{Ipopt, IterInfo, NlpError};
use crate::problem::{ActivationVar, Problem, Sources, Table};
use crate::solution::{MeshIteration, Solution};
use crate::spec::{self, SchemeSpec, SpecError, SpecFile};
use crate::transcription::initial_meshes;
use crate::transcription::refine::{
    interpolate, interval_errors, interval_violations, refine_mesh_split, split_mesh,
};
use crate::transcription::scheme::Mesh;
use crate::transcription::{Transcription, TranscriptionError};
use std::path::Path;
use std::time::Instant;

/// Everything that can stop a solve before Ipopt's status is known.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The problem file is invalid.
    #[error(transparent)]
    Spec(#[from] SpecError),
    /// The NLP could not be built.
    #[error(transparent)]
    Transcription(#[from] TranscriptionError),
    /// Ipopt could not run.
    #[error(transparent)]
    Nlp(#[from] NlpError),
    /// A command-line value is invalid (the problem file is not at fault).
    #[error("{flag}: {message}")]
    Flag {
        /// The flag, e.g. `--tolerance`.
        flag: &'static str,
        /// What is wrong and what is expected.
        message: String,
    },
}

impl Error {
    /// True when the user's input is at fault (exit code 2).
    pub fn is_input_error(&self) -> bool {
        matches!(
            self,
            Error::Spec(_)
                | Error::Transcription(_)
                | Error::Nlp(NlpError::InvalidOption(_))
                | Error::Flag { .. }
        )
    }
}

/// Command-line overrides of the problem file's settings.
#[derive(Debug, Clone, Default)]
pub struct Overrides {
    /// Intervals per phase.
    pub intervals: Option<usize>,
    /// Collocation points per interval.
    pub points: Option<usize>,
    /// Collocation scheme.
    pub scheme: Option<SchemeSpec>,
    /// Ipopt tolerance.
    pub tolerance: Option<f64>,
    /// Iteration limit.
    pub max_iterations: Option<usize>,
    /// Ipopt print level.
    pub print_level: Option<i32>,
    /// Mesh tolerance (turns refinement on).
    pub mesh_tolerance: Option<f64>,
    /// Turn refinement off.
    pub no_refine: bool,
    /// The accuracy check's tolerance (`mesh.accuracy`; infinite turns the check off).
    pub accuracy: Option<f64>,
    /// Take the initial guess from this file (e.g. an earlier `solution.csv`).
    pub guess: Option<std::path::PathBuf>,
}

impl Overrides {
    /// Checks the values before they replace the problem file's, so that a bad value is blamed
    /// on its flag (`--points: ...`), not on the problem file. The ranges are those the problem
    /// file's settings are checked against (`problem::mesh`, `IpoptOptions::validate`).
    pub fn validate(&self) -> Result<(), Error> {
        let bad = |flag: &'static str, message: String| Err(Error::Flag { flag, message });
        let positive = |x: f64| x.is_finite() && x > 0.0;
        use crate::problem::{MAX_INTERVALS, MAX_POINTS};
        if let Some(k) = self.intervals.filter(|k| !(1..=MAX_INTERVALS).contains(k)) {
            return bad(
                "--intervals",
                format!("intervals per phase must be in 1..={MAX_INTERVALS}, got {k}"),
            );
        }
        if let Some(n) = self.points.filter(|n| !(1..=MAX_POINTS).contains(n)) {
            return bad(
                "--points",
                format!("points per interval must be in 1..={MAX_POINTS}, got {n}"),
            );
        }
        if let Some(t) = self.tolerance.filter(|&t| !positive(t)) {
            return bad("--tolerance", format!("must be a positive number, got {t}"));
        }
        if let Some(t) = self.mesh_tolerance.filter(|&t| !positive(t)) {
            return bad(
                "--mesh-tolerance",
                format!("must be a positive number, got {t}"),
            );
        }
        if let Some(a) = self.accuracy.filter(|&a| a.is_nan() || a <= 0.0) {
            return bad(
                "--accuracy",
                format!("must be positive (inf turns the check off), got {a}"),
            );
        }
        if let Some(k) = self.max_iterations.filter(|&k| k > i32::MAX as usize) {
            return bad(
                "--max-iterations",
                format!("must be at most {}, got {k}", i32::MAX),
            );
        }
        Ok(())
    }
}

/// The shoulder's inverse tasks as sources of a problem: a `track.file` or `guess.file` that
/// is a task is run (once per process) for its corrected motion or its IFDO path.
struct ShoulderTasks;

impl Sources for ShoulderTasks {
    fn provides(&self, path: &Path) -> bool {
        crate::inverse::shoulder::is_task(path)
    }
    fn recording(&self, path: &Path) -> Result<crate::motion::Recording, String> {
        Ok(crate::inverse::shoulder::run_task_file(path)?.motion_recording(path))
    }
    fn guess_table(&self, path: &Path, reserve: f64) -> Result<Table, String> {
        Ok(crate::inverse::shoulder::run_task_file(path)?.guess_table(reserve))
    }
}

/// Resolves a parsed problem file as `ocp solve` does: [`crate::problem::resolve_with`] with
/// the shoulder's inverse tasks as sources.
pub fn resolve(file: &SpecFile) -> Result<Problem, SpecError> {
    crate::problem::resolve_with(file, &ShoulderTasks)
}

/// Loads and resolves a problem file, applying overrides.
pub fn load(path: &Path, o: &Overrides) -> Result<(SpecFile, Problem), Error> {
    o.validate()?;
    let mut file = spec::load(path)?;
    {
        let s = &mut file.spec;
        let meshes =
            std::iter::once(&mut s.mesh).chain(s.phases.iter_mut().filter_map(|p| p.mesh.as_mut()));
        for m in meshes {
            if let Some(k) = o.intervals {
                m.intervals = k;
                if !matches!(m.spacing, spec::SpacingSpec::Clustered(_)) {
                    m.spacing = spec::SpacingSpec::Uniform;
                }
            }
            if let Some(n) = o.points {
                m.points = n;
            }
            if let Some(sc) = o.scheme {
                m.scheme = sc;
            }
        }
        if let Some(t) = o.tolerance {
            s.solver.tolerance = t;
        }
        if let Some(k) = o.max_iterations {
            s.solver.max_iterations = k;
        }
        if let Some(p) = o.print_level {
            s.solver.print_level = p;
        }
        if let Some(t) = o.mesh_tolerance {
            s.mesh.tolerance = t;
            s.mesh.refine = true;
        }
        if o.no_refine {
            s.mesh.refine = false;
        }
        if let Some(a) = o.accuracy {
            s.mesh.accuracy = a;
        }
        if let Some(g) = &o.guess {
            let abs = std::env::current_dir()
                .map(|d| d.join(g))
                .unwrap_or_else(|_| g.clone());
            s.guess = Some(spec::GuessFileSpec {
                file: Some(abs),
                method: None,
            });
        }
    }
    let problem = resolve(&file).map_err(|e| match &o.guess {
        // `--guess` replaced the problem's `guess:`: its errors are the flag's file's
        Some(_) if e.path.starts_with("guess") => Error::Flag {
            flag: "--guess",
            message: e.message,
        },
        _ => e.into(),
    })?;
    Ok((file, problem))
}

/// What an observer of a solve sees: the mesh iteration (0 = the initial mesh) and Ipopt's
/// iteration.
pub type SolveObserver<'a> = &'a mut dyn FnMut(usize, &IterInfo) -> bool;

/// Transcribes and solves, refining the mesh if the problem asks for it. `observer` sees every
/// Ipopt iteration of every mesh and may stop the solve.
pub fn solve(
    problem: &Problem,
    mut observer: Option<SolveObserver<'_>>,
) -> Result<(Transcription, Solution), Error> {
    let t = Instant::now();
    let mut meshes = initial_meshes(problem)?;
    let mut tr = Transcription::with_meshes(problem, &meshes)?;
    if problem.ifdo_guess {
        ifdo_guess(problem, &mut tr)?;
    }
    if let Some(table) = &problem.guess {
        apply_guess(problem, &mut tr, table);
    }
    consistent_guess(problem, &mut tr);
    nudge_flat_controls(&mut tr);
    let mut setup = t.elapsed().as_secs_f64();
    let mut history: Vec<MeshIteration> = Vec::new();
    let mut total_timing = crate::nlp::Timing::default();
    let mut total_iters = 0;
    let mut iteration = 0;
    let mut good: Option<GoodMesh> = None;
    let mut fallbacks = 0;
    loop {
        let t_it = Instant::now();
        let mut opts = problem.solver.clone();
        if iteration > 0 && opts.mu_init.is_none() {
            // The interpolated previous solution is close to the new optimum: a small initial
            // barrier parameter saves Ipopt's first iterations (squat: 164 instead of 281
            // iterations over its meshes; moon_landing 48 instead of 73).
            opts.mu_init = Some(1e-5);
        }
        let mut ip = Ipopt::new(opts);
        let sense = problem.sense;
        // observers see the objective as written (Ipopt minimises −J for maximize)
        let written = move |info: &crate::nlp::IterInfo| crate::nlp::IterInfo {
            objective: sense.as_written(info.objective),
            ..*info
        };
        if let Some(o) = observer.as_mut() {
            let it = iteration;
            ip.add_observer(move |info| o(it, &written(info)));
        }
        let mut res = ip.solve(&mut tr)?;
        drop(ip);
        if iteration > 0 && !res.status.is_success() && problem.solver.mu_init.is_none() {
            // the small barrier start did not work here: retry from Ipopt's default
            let mut ip = Ipopt::new(problem.solver.clone());
            if let Some(o) = observer.as_mut() {
                let it = iteration;
                ip.add_observer(move |info| o(it, &written(info)));
            }
            let first = res.iterations;
            res = ip.solve(&mut tr)?;
            res.iterations += first;
        }
        total_timing.callbacks += res.timing.callbacks;
        total_timing.ipopt += res.timing.ipopt;
        total_timing.total += res.timing.total;
        total_iters += res.iterations;
        let MeshErrors {
            errors,
            corners,
            max_error,
            checked,
        } = mesh_errors(problem, &mut tr, &res);
        history.push(MeshIteration {
            iteration,
            intervals: tr.phases.iter().map(|l| l.mesh.intervals()).collect(),
            points: tr.phases.iter().map(|l| l.mesh.total_points()).collect(),
            max_error: (!errors.is_empty()).then_some(max_error),
            ipopt_iterations: res.iterations,
            status: res.status,
            objective: sense.as_written(res.objective),
            time_s: t_it.elapsed().as_secs_f64(),
        });
        let done = |tr: &mut Transcription,
                    res: &crate::nlp::SolveResult,
                    h: Vec<MeshIteration>,
                    checked: Option<Vec<Vec<f64>>>| {
            let mut timing = total_timing;
            timing.total = total_timing.total;
            let mut res = res.clone();
            res.timing = timing;
            res.iterations = total_iters;
            let mut sol = Solution::new(problem, tr, &res, setup);
            sol.mesh_history = h;
            check_accuracy(problem, &mut sol, checked);
            sol
        };
        let Some(settings) = &problem.refine else {
            let sol = done(&mut tr, &res, history, None);
            return Ok((tr, sol));
        };
        // a refined mesh that failed or came out worse is not the start of the next one: back
        // to the last good mesh, refined the cautious way (issue 28)
        let worse = good
            .as_ref()
            .is_some_and(|g| !res.status.is_success() || max_error >= g.max_error);
        if worse && fallbacks < MAX_FALLBACKS && iteration < settings.max_iterations {
            let g = good.as_ref().expect("worse than a good mesh");
            let split: Vec<_> = g
                .meshes
                .iter()
                .zip(&g.errors)
                .map(|(m, e)| split_mesh(m, e, settings))
                .collect();
            if split.iter().any(Option::is_some) {
                fallbacks += 1;
                tracing::warn!(
                    "mesh {iteration} {} (largest error {max_error:.2e} after {:.2e}): \
                     refining mesh {} again by halving its intervals above tolerance",
                    if res.status.is_success() {
                        "came out worse"
                    } else {
                        "failed"
                    },
                    g.max_error,
                    g.iteration
                );
                (meshes, tr) = refined(problem, &g.meshes, split, &g.tr, &g.x)?;
                iteration += 1;
                continue;
            }
        }
        if !res.status.is_success()
            || max_error <= settings.tolerance
            || iteration >= settings.max_iterations
        {
            let sol = done(&mut tr, &res, history, checked);
            return Ok((tr, sol));
        }
        let new: Vec<Option<Mesh>> = meshes
            .iter()
            .zip(errors.iter().zip(&corners))
            .map(|(m, (e, c))| refine_mesh_split(m, e, c, settings))
            .collect();
        if new.iter().all(|m| m.is_none()) {
            // every phase is within tolerance, or a phase hit max_intervals
            let sol = done(&mut tr, &res, history, checked);
            return Ok((tr, sol));
        }
        // a refined mesh whose NLP would not fit into memory ends the refinement here, with
        // the solution of the current mesh
        let planned: f64 = problem
            .phases
            .iter()
            .zip(meshes.iter().zip(&new))
            .map(|(ph, (old, n))| {
                let m = n.as_ref().unwrap_or(old);
                let most = m.points.iter().copied().max().unwrap_or(1);
                crate::problem::nlp_bytes(ph, m.total_points(), most)
            })
            .sum();
        if planned > crate::problem::memory_limit() {
            tracing::warn!(
                "mesh refinement stopped: the refined mesh would need about {:.1} GiB",
                planned / f64::from(1u32 << 30)
            );
            let sol = done(&mut tr, &res, history, checked);
            return Ok((tr, sol));
        }
        let t_setup = Instant::now();
        let (next_meshes, next) = refined(problem, &meshes, new, &tr, &res.x)?;
        let old_meshes = std::mem::replace(&mut meshes, next_meshes);
        let prev = std::mem::replace(&mut tr, next);
        if good.as_ref().is_none_or(|g| max_error < g.max_error) {
            good = Some(GoodMesh {
                tr: prev,
                x: res.x.clone(),
                meshes: old_meshes,
                errors,
                max_error,
                iteration,
            });
        }
        setup += t_setup.elapsed().as_secs_f64();
        iteration += 1;
    }
}

/// What the stopping test of one solved mesh found ([`mesh_errors`]).
struct MeshErrors {
    /// Per phase and interval: the error estimate, raised to the violation between the nodes
    /// and, where the accuracy check ran, to the re-integrated deviation.
    errors: Vec<Vec<f64>>,
    /// The intervals whose violation between the nodes decides their error (to be split).
    corners: Vec<Vec<bool>>,
    /// The largest of `errors`.
    max_error: f64,
    /// The accuracy check's deviations, when it ran on this mesh.
    checked: Option<Vec<Vec<f64>>>,
}

/// The stopping test of a solved mesh: the error estimate, the bounds and path constraints
/// between the nodes, and, where those say done, the accuracy check (issue 21). Empty without
/// refinement or a converged solve.
fn mesh_errors(
    problem: &Problem,
    tr: &mut Transcription,
    res: &crate::nlp::SolveResult,
) -> MeshErrors {
    let mut errors = match (&problem.refine, res.status.is_success()) {
        (Some(_), true) => interval_errors(problem, tr, &res.x),
        _ => vec![],
    };
    // the stopping test includes the bounds and path constraints between the nodes; an
    // interval that violates them has a corner, and is split rather than raised in degree
    let mut corners: Vec<Vec<bool>> = errors.iter().map(|e| vec![false; e.len()]).collect();
    if let (Some(s), false) = (&problem.refine, errors.is_empty()) {
        let v = interval_violations(problem, tr, &res.x);
        for ((e, c), vp) in errors.iter_mut().zip(&mut corners).zip(&v) {
            for ((a, flag), &b) in e.iter_mut().zip(c.iter_mut()).zip(vp) {
                *flag = b > s.tolerance && b > *a;
                *a = a.max(b);
            }
        }
    }
    let mut max_error = errors.iter().flatten().cloned().fold(0.0, f64::max);
    // The stopping test includes the accuracy check: where the error estimate says done,
    // every interval is re-integrated, and intervals whose true trajectory departs from
    // the collocated one count with that deviation (issue 21: a spurious LGR optimum meets
    // the estimate).
    let mut checked: Option<Vec<Vec<f64>>> = None;
    if let (Some(s), true) = (&problem.refine, res.status.is_success()) {
        if max_error <= s.tolerance && problem.accuracy.is_finite() {
            let d = deviations(problem, tr, res, s.tolerance);
            for (e, dp) in errors.iter_mut().zip(&d) {
                for (a, b) in e.iter_mut().zip(dp) {
                    *a = a.max(*b);
                }
            }
            max_error = errors.iter().flatten().cloned().fold(0.0, f64::max);
            checked = Some(d);
        }
    }
    MeshErrors {
        errors,
        corners,
        max_error,
        checked,
    }
}

/// The next mesh iteration: each phase's mesh of `base` replaced by its refinement in `new`
/// (where there is one), transcribed, and started from the solution `x` of `from`.
fn refined(
    problem: &Problem,
    base: &[Mesh],
    new: Vec<Option<Mesh>>,
    from: &Transcription,
    x: &[f64],
) -> Result<(Vec<Mesh>, Transcription), Error> {
    let meshes: Vec<_> = base
        .iter()
        .cloned()
        .zip(new)
        .map(|(old, n)| n.unwrap_or(old))
        .collect();
    let mut next = Transcription::with_meshes(problem, &meshes)?;
    next.x0 = interpolate(from, x, &next);
    Ok((meshes, next))
}

/// The accuracy check's deviations of the solution `res` on `tr`
/// ([`crate::simulate::model::interval_deviations`]), integrated tightly enough for `tol`.
fn deviations(
    problem: &Problem,
    tr: &mut Transcription,
    res: &crate::nlp::SolveResult,
    tol: f64,
) -> Vec<Vec<f64>> {
    let sol = Solution::new(problem, tr, res, 0.0);
    let o = crate::simulate::model::check_options(tol);
    crate::simulate::model::interval_deviations(problem, &sol, &o)
}

/// The accuracy check of a finished solve: a converged solution whose re-integrated
/// intervals depart from it by more than `mesh.accuracy` ends `inaccurate` (exit 1), with the
/// worst interval named. `checked` are the deviations already computed on this mesh.
fn check_accuracy(problem: &Problem, sol: &mut Solution, checked: Option<Vec<Vec<f64>>>) {
    if !sol.status.is_success() || !problem.accuracy.is_finite() {
        return;
    }
    let tol = problem
        .refine
        .as_ref()
        .map_or(problem.accuracy, |r| r.tolerance);
    let o = crate::simulate::model::check_options(tol.min(problem.accuracy));
    let d =
        checked.unwrap_or_else(|| crate::simulate::model::interval_deviations(problem, sol, &o));
    if crate::nlp::interrupt_flag().load(std::sync::atomic::Ordering::SeqCst) {
        // Ctrl-C or SIGTERM during the re-integration: the solution stands, unchecked
        sol.warnings
            .push("the accuracy check was interrupted: the solution is not checked".into());
        return;
    }
    sol.accuracy = crate::solution::AccuracyCheck::new(sol, &d, problem.accuracy);
    // a failed check names its state: the worst interval once more, per state
    let worst = sol.accuracy.as_ref().filter(|a| !a.ok).and_then(|a| {
        let pi = sol.phases.iter().position(|p| p.name == a.phase)?;
        crate::simulate::model::worst_state(problem, sol, pi, a.interval, &o)
    });
    if let (Some(a), Some((s, _))) = (sol.accuracy.as_mut(), worst) {
        a.state = Some(s);
    }
    if let Some(a) = sol.accuracy.as_ref().filter(|a| !a.ok) {
        let lgr = sol.phases.iter().any(|p| {
            p.name == a.phase && p.scheme == crate::transcription::scheme::SchemeKind::Lgr
        });
        sol.message = a.describe(lgr);
        sol.status = crate::nlp::Status::Inaccurate;
    }
}

/// How many times one solve goes back to its last good mesh (see [`GoodMesh`]).
const MAX_FALLBACKS: usize = 2;

/// The last mesh iteration that solved with the smallest error so far: where refinement goes
/// back to when a refined mesh fails or comes out worse.
struct GoodMesh {
    tr: Transcription,
    x: Vec<f64>,
    meshes: Vec<Mesh>,
    errors: Vec<Vec<f64>>,
    max_error: f64,
    iteration: usize,
}

/// Fits the controls that have no guess of their own (no `guess` in the problem file, no column
/// in the guess table) to the guessed states, so that the start satisfies the dynamics where
/// the controls can make it ([`Transcription::consistent_controls`]). Model phases get theirs
/// from the inverse path instead.
fn consistent_guess(problem: &Problem, tr: &mut Transcription) {
    let free: Vec<Vec<bool>> = problem
        .phases
        .iter()
        .map(|ph| {
            ph.controls
                .iter()
                .map(|c| {
                    ph.model.is_none()
                        && c.guess.is_none()
                        && problem
                            .guess
                            .as_ref()
                            .is_none_or(|t| t.column(&c.name).is_none())
                })
                .collect()
        })
        .collect();
    if let Some((before, after)) = tr.consistent_controls(&free) {
        tracing::debug!(
            "guess: controls fitted to the states, largest defect {before:.3e} → {after:.3e}"
        );
    }
}

/// The IFDO path of every model phase (None for other phases), along a minimum-jerk motion from
/// each phase's initial to its final posture (boundary values, or the previous phase's end when
/// the start is free); activations start from the problem's fixed a(0), else from static
/// optimisation, and continue across phases. Times come from the starting point `x0` of `tr`.
pub fn ifdo_paths(
    problem: &Problem,
    tr: &Transcription,
) -> Result<Vec<Option<(crate::inverse::MinimumJerk, Vec<crate::inverse::Frame>)>>, Error> {
    use crate::inverse::{ifdo, IfdoSettings, MinimumJerk};
    let settings = IfdoSettings::default();
    let mut prev_q: Option<Vec<f64>> = None;
    let mut prev_a: Option<Vec<f64>> = None;
    let mut out = Vec::new();
    for (pi, ph) in problem.phases.iter().enumerate() {
        let Some(m) = ph.musculoskeletal() else {
            prev_q = None;
            prev_a = None;
            out.push(None);
            continue;
        };
        let nd = m.ndof();
        let nm = m.muscles.len();
        let lay = &tr.phases[pi];
        let (t0, tf) = (lay.t0.value(&tr.x0), lay.tf.value(&tr.x0));
        let fixed = |b: &crate::spec::Bounds| b.fixed_value();
        let q0: Vec<f64> = (0..nd)
            .map(|j| {
                fixed(&ph.states[j].initial)
                    .or_else(|| prev_q.as_ref().map(|p| p[j]))
                    .unwrap_or(tr.x0[lay.state_var(0, j)])
            })
            .collect();
        let q1: Vec<f64> = (0..nd)
            .map(|j| fixed(&ph.states[j].final_).unwrap_or(q0[j]))
            .collect();
        let pm = ph.model.as_ref().expect("a model phase");
        // a fixed a(0) (an excitation control has no initial bounds)
        let fixed_a: Vec<Option<f64>> = (0..nm)
            .map(|i| fixed(&pm.activation(i).column(&ph.states, &ph.controls).initial))
            .collect();
        let a0: Option<Vec<f64>> = if fixed_a.iter().all(|v| v.is_some()) {
            Some(fixed_a.into_iter().map(|v| v.unwrap_or(0.0)).collect())
        } else {
            prev_a.clone()
        };
        let motion = MinimumJerk {
            t0,
            tf,
            q0,
            q1: q1.clone(),
        };
        let frames = ifdo(m, &motion, t0, tf, a0.as_deref(), &settings).map_err(|e| {
            Error::Transcription(crate::transcription::TranscriptionError::Guess(
                e.to_string(),
            ))
        })?;
        prev_q = Some(q1);
        prev_a = frames.last().map(|f| f.a.clone());
        out.push(Some((motion, frames)));
    }
    Ok(out)
}

/// Fills the model phases of the starting point from their IFDO paths ([`ifdo_paths`]): q, u
/// and u̇ from the motion, a from the within-step solution of activation dynamics, e held
/// (without activation dynamics the excitations take IFDO's activations).
pub fn ifdo_guess(problem: &Problem, tr: &mut Transcription) -> Result<(), Error> {
    let substeps = crate::inverse::IfdoSettings::default().substeps;
    let paths = ifdo_paths(problem, tr)?;
    for (pi, ph) in problem.phases.iter().enumerate() {
        let (Some(m), Some((motion, frames))) = (ph.musculoskeletal(), &paths[pi]) else {
            continue;
        };
        let nd = m.ndof();
        let nm = m.muscles.len();
        let pm = ph.model.as_ref().expect("a model phase");
        let lay = tr.phases[pi].clone();
        let (mut q, mut u, mut ud) = (vec![0.0; nd], vec![0.0; nd], vec![0.0; nd]);
        for p in 0..lay.num_points() {
            let t = lay.time(&tr.x0, p);
            crate::inverse::Motion::eval(motion, t, &mut q, &mut u, &mut ud);
            let (a, e) = crate::inverse::sample(m, frames, t, substeps);
            for j in 0..nd {
                tr.x0[lay.state_var(p, j)] = q[j];
                tr.x0[lay.state_var(p, nd + j)] = u[j];
            }
            for i in 0..nm {
                if let ActivationVar::State(s) = pm.activation(i) {
                    tr.x0[lay.state_var(p, s)] = a[i];
                }
            }
            for (c, ctl) in ph.controls.iter().enumerate() {
                let Some(v) = lay.control_var(p, c) else {
                    continue;
                };
                if let Some(i) = ctl
                    .name
                    .strip_prefix("e_")
                    .and_then(|n| m.muscles.iter().position(|mu| mu.name == n))
                {
                    // without activation dynamics the excitation is the activation
                    let is_a = pm.activation(i) == ActivationVar::Control(c);
                    tr.x0[v] = if is_a { a[i] } else { e[i] };
                } else if let Some(j) = ctl
                    .name
                    .strip_prefix("udot_")
                    .and_then(|n| m.coordinates.iter().position(|c| c.name == n))
                {
                    tr.x0[v] = ud[j];
                }
            }
        }
    }
    let (lo, hi) = {
        let (l, h) = tr.variable_bounds_vec();
        (l.to_vec(), h.to_vec())
    };
    for (i, v) in tr.x0.iter_mut().enumerate() {
        if lo[i] <= hi[i] {
            *v = v.clamp(lo[i], hi[i]);
        }
    }
    tr.init_integral_guesses();
    Ok(())
}

/// Runs the inverse path of a problem's model phases and writes `inverse.csv`, `inverse.sto`,
/// `summary.json` and plots into `dir`.
pub fn write_inverse(problem: &Problem, dir: &Path) -> Result<serde_json::Value, Error> {
    let tr = Transcription::new(problem)?;
    let paths: Vec<Option<Vec<crate::inverse::Frame>>> = ifdo_paths(problem, &tr)?
        .into_iter()
        .map(|p| p.map(|(_, f)| f))
        .collect();
    write_frames(problem, &paths, dir)
}

/// Like [`write_inverse`], along a recorded motion (`ocp inverse --motion`): the recording's
/// columns named like the model's coordinates, filtered at `cutoff` Hz, over its whole span;
/// a(0) from static optimisation. Single-phase model problems only.
pub fn write_inverse_recorded(
    problem: &Problem,
    motion: &Path,
    cutoff: f64,
    dir: &Path,
) -> Result<serde_json::Value, Error> {
    let guess =
        |m: String| Error::Transcription(crate::transcription::TranscriptionError::Guess(m));
    let models: Vec<_> = problem
        .phases
        .iter()
        .filter_map(|p| p.musculoskeletal().cloned())
        .collect();
    if problem.phases.len() != 1 || models.len() != 1 {
        return Err(guess(
            "`--motion` needs a problem with one model phase".into(),
        ));
    }
    let m = &models[0];
    let rec = crate::inverse::RecordedMotion::read(m, motion, cutoff)
        .map_err(|e| guess(format!("{}: {e}", motion.display())))?;
    let (t0, tf) = rec.span;
    let frames = crate::inverse::ifdo(
        m,
        &rec,
        t0,
        tf,
        None,
        &crate::inverse::IfdoSettings::default(),
    )
    .map_err(|e| guess(e.to_string()))?;
    write_frames(problem, &[Some(frames)], dir)
}

fn write_frames(
    problem: &Problem,
    paths: &[Option<Vec<crate::inverse::Frame>>],
    dir: &Path,
) -> Result<serde_json::Value, Error> {
    std::fs::create_dir_all(dir).map_err(|e| {
        Error::Transcription(crate::transcription::TranscriptionError::Guess(format!(
            "cannot create {}: {e}",
            dir.display()
        )))
    })?;
    let io = |e: std::io::Error| {
        Error::Transcription(crate::transcription::TranscriptionError::Guess(format!(
            "cannot write into {}: {e}",
            dir.display()
        )))
    };
    let mut header: Vec<String> = Vec::new();
    let mut rows: Vec<Vec<f64>> = Vec::new();
    let mut summary = Vec::new();
    let mut plots = Vec::new();
    for (pi, ph) in problem.phases.iter().enumerate() {
        let (Some(m), Some(frames)) = (ph.musculoskeletal(), &paths[pi]) else {
            continue;
        };
        if header.is_empty() {
            header.push("time".into());
            for c in &m.coordinates {
                header.push(c.name.clone());
            }
            for c in &m.coordinates {
                header.push(c.speed.clone());
            }
            for c in &m.coordinates {
                header.push(format!("udot_{}", c.name));
            }
            for c in &m.coordinates {
                header.push(format!("M_{}", c.name));
            }
            for p in ["a_", "e_", "F_"] {
                for mu in &m.muscles {
                    header.push(format!("{p}{}", mu.name));
                }
            }
            for c in &m.coordinates {
                header.push(format!("residual_{}", c.name));
            }
        }
        let mut worst: f64 = 0.0;
        for f in frames {
            if let Some(last) = rows.last() {
                if f.t <= last[0] {
                    continue;
                }
            }
            let mut r = vec![f.t];
            r.extend(&f.q);
            r.extend(&f.u);
            r.extend(&f.udot);
            r.extend(&f.moments);
            r.extend(&f.a);
            r.extend(&f.e);
            r.extend(&f.forces);
            r.extend(&f.residuals);
            worst = f.residuals.iter().fold(worst, |w, r| w.max(r.abs()));
            rows.push(r);
        }
        let t: Vec<f64> = frames.iter().map(|f| f.t).collect();
        let series = |get: &dyn Fn(&crate::inverse::Frame) -> &Vec<f64>, names: Vec<String>| {
            names
                .into_iter()
                .enumerate()
                .map(|(k, n)| crate::plot::Series {
                    name: n,
                    x: t.clone(),
                    y: frames.iter().map(|f| get(f)[k]).collect(),
                    dashed: false,
                    color: Some(k),
                })
                .collect::<Vec<_>>()
        };
        let muscles: Vec<String> = m.muscles.iter().map(|mu| mu.name.clone()).collect();
        let coords: Vec<String> = m.coordinates.iter().map(|c| c.name.clone()).collect();
        let mut act = series(
            &|f| &f.a,
            muscles.iter().map(|n| format!("a_{n}")).collect(),
        );
        let mut exc = series(
            &|f| &f.e,
            muscles.iter().map(|n| format!("e_{n}")).collect(),
        );
        for s in exc.iter_mut() {
            s.dashed = true;
        }
        act.append(&mut exc);
        let mk = |title: String, y: &str, s: Vec<crate::plot::Series>| crate::plot::Plot {
            title,
            x_label: "time (s)".into(),
            y_label: y.into(),
            series: s,
            markers: vec![],
            y_range: None,
        };
        plots.push(mk(
            format!("{}: joint moments (inverse dynamics)", ph.name),
            "moment (N m)",
            series(&|f| &f.moments, coords.clone()),
        ));
        plots.push(mk(
            format!(
                "{}: IFDO activations (solid) and excitations (dashed)",
                ph.name
            ),
            "activation, excitation (0-1)",
            act,
        ));
        plots.push(mk(
            format!("{}: IFDO muscle forces", ph.name),
            "force (N)",
            series(&|f| &f.forces, muscles.clone()),
        ));
        plots.push(mk(
            format!("{}: residual generalised forces", ph.name),
            "residual (N m)",
            series(&|f| &f.residuals, coords.clone()),
        ));
        // where the muscles could not produce the moments: the first frames, per coordinate
        let mut gaps = Vec::new();
        let mut count = 0usize;
        for f in frames.iter() {
            for (j, r) in f.residuals.iter().enumerate() {
                if r.abs() > 1e-6 * f.moments[j].abs().max(1.0) {
                    count += 1;
                    if gaps.len() < 20 {
                        gaps.push(serde_json::json!({
                            "t": f.t,
                            "coordinate": m.coordinates[j].name,
                            "residual": r,
                            "moment": f.moments[j],
                        }));
                    }
                }
            }
        }
        summary.push(serde_json::json!({
            "phase": ph.name,
            "frames": frames.len(),
            "max_abs_residual": worst,
            "frames_with_residuals": count,
            "first_residuals": gaps,
        }));
    }
    let mut csv = header.join(",");
    csv.push('\n');
    let mut sto = format!(
        "{}_inverse\nversion=1\nnRows={}\nnColumns={}\ninDegrees=no\nendheader\n{}\n",
        problem.name,
        rows.len(),
        header.len(),
        header.join("\t")
    );
    for r in &rows {
        let cells: Vec<String> = r.iter().map(|v| format!("{v:.10e}")).collect();
        csv.push_str(&cells.join(","));
        csv.push('\n');
        sto.push_str(&cells.join("\t"));
        sto.push('\n');
    }
    crate::solution::atomic_write(&dir.join("inverse.csv"), csv.as_bytes()).map_err(io)?;
    crate::solution::atomic_write(&dir.join("inverse.sto"), sto.as_bytes()).map_err(io)?;
    crate::solution::atomic_write(
        &dir.join("inverse.svg"),
        crate::plot::panel_svg(&plots, 2).as_bytes(),
    )
    .map_err(io)?;
    let summary = serde_json::json!({ "problem": problem.name, "phases": summary });
    crate::solution::atomic_write(
        &dir.join("summary.json"),
        serde_json::to_string_pretty(&summary)
            .expect("json")
            .as_bytes(),
    )
    .map_err(io)?;
    Ok(summary)
}

/// Linear interpolation of (t, y) at `x` (clamped at the ends); NaN values are skipped.
fn interp(t: &[f64], y: &[f64], x: f64) -> Option<f64> {
    let pts: Vec<(f64, f64)> = t
        .iter()
        .zip(y)
        .filter(|(a, b)| a.is_finite() && b.is_finite())
        .map(|(a, b)| (*a, *b))
        .collect();
    let (first, last) = (pts.first()?, pts.last()?);
    if x <= first.0 {
        return Some(first.1);
    }
    if x >= last.0 {
        return Some(last.1);
    }
    let k = pts.windows(2).position(|w| x <= w[1].0)?;
    let (a, b) = (pts[k], pts[k + 1]);
    if b.0 == a.0 {
        return Some(b.1);
    }
    Some(a.1 + (b.1 - a.1) * (x - a.0) / (b.0 - a.0))
}

/// Overwrites the starting point with values interpolated from `table` (see
/// [`crate::spec::GuessFileSpec`]).
pub fn apply_guess(problem: &Problem, tr: &mut Transcription, table: &crate::problem::Table) {
    let time = table
        .column("time")
        .expect("checked at resolution")
        .to_vec();
    let phase_col = table.column("phase").map(|c| c.to_vec());
    let (lo, hi) = {
        let (l, h) = tr.variable_bounds_vec();
        (l.to_vec(), h.to_vec())
    };
    for (pi, ph) in problem.phases.iter().enumerate() {
        let rows: Vec<usize> = match &phase_col {
            Some(pc) => (0..time.len())
                .filter(|&r| pc[r] as usize == pi + 1)
                .collect(),
            None => (0..time.len()).collect(),
        };
        if rows.is_empty() {
            continue;
        }
        let t: Vec<f64> = rows.iter().map(|&r| time[r]).collect();
        let lay = tr.phases[pi].clone();
        if phase_col.is_some() {
            let (t0, tf) = (t[0], t[t.len() - 1]);
            if let crate::transcription::TimeVar::Free(v) = lay.t0 {
                tr.x0[v] = t0;
            }
            if let crate::transcription::TimeVar::Free(v) = lay.tf {
                tr.x0[v] = tf;
            }
        }
        let col = |name: &str| -> Option<Vec<f64>> {
            table
                .column(name)
                .map(|c| rows.iter().map(|&r| c[r]).collect())
        };
        let states: Vec<Option<Vec<f64>>> = ph.states.iter().map(|s| col(&s.name)).collect();
        let controls: Vec<Option<Vec<f64>>> = ph.controls.iter().map(|c| col(&c.name)).collect();
        for p in 0..lay.num_points() {
            let tp = lay.time(&tr.x0, p);
            for (s, c) in states.iter().enumerate() {
                if let Some(y) = c.as_ref().and_then(|c| interp(&t, c, tp)) {
                    tr.x0[lay.state_var(p, s)] = y;
                }
            }
            for (k, c) in controls.iter().enumerate() {
                if let (Some(v), Some(y)) = (
                    lay.control_var(p, k),
                    c.as_ref().and_then(|c| interp(&t, c, tp)),
                ) {
                    tr.x0[v] = y;
                }
            }
        }
    }
    for (i, v) in tr.x0.iter_mut().enumerate() {
        if lo[i] <= hi[i] {
            *v = v.clamp(lo[i], hi[i]);
        }
    }
    tr.init_integral_guesses();
}

/// Loads, resolves, transcribes and solves a problem file.
pub fn solve_file(path: &Path, o: &Overrides) -> Result<(Problem, Solution), Error> {
    let t = Instant::now();
    let (_, problem) = load(path, o)?;
    let load_s = t.elapsed().as_secs_f64();
    let (_, mut sol) = solve(&problem, None)?;
    sol.timing_s.setup += load_s;
    sol.timing_s.total += load_s;
    Ok((problem, sol))
}

/// What `ocp check` prints: the problem's phases, variables and NLP size, from transcribing it
/// (nothing is solved).
pub fn check(p: &Problem) -> Result<serde_json::Value, Error> {
    let mut tr = Transcription::new(p)?;
    if let Some(table) = &p.guess {
        apply_guess(p, &mut tr, table);
    }
    consistent_guess(p, &mut tr);
    nudge_flat_controls(&mut tr);
    let mut summary = check_summary(p, &tr);
    summary["warnings"] = serde_json::json!(guess_warnings(&mut tr));
    Ok(summary)
}

/// The constraints and the Jacobian (`None` where it cannot be evaluated) at the start.
struct Start {
    g: Vec<f64>,
    jr: Vec<usize>,
    jc: Vec<usize>,
    vals: Option<Vec<f64>>,
}

impl Start {
    /// The rows that Ipopt cannot move from the start: path constraints that must move (an
    /// equality, or an inequality the start violates; an inactive one may be flat) with every
    /// Jacobian entry 0. Without a Jacobian, none.
    fn flat_path_rows(&self, tr: &Transcription) -> Vec<bool> {
        let Some(vals) = &self.vals else {
            return vec![false; self.g.len()];
        };
        let (gl, gu) = tr.constraint_bounds_vec();
        let g = &self.g;
        let mut flat: Vec<bool> = (0..g.len())
            .map(|r| {
                (gl[r] == gu[r] || g[r] < gl[r] || g[r] > gu[r])
                    && tr.row_names[r].contains(": path ")
            })
            .collect();
        for (&r, v) in self.jr.iter().zip(vals) {
            if *v != 0.0 {
                flat[r] = false;
            }
        }
        flat
    }
}

/// [`Start`] of `tr.x0`, or the failed evaluation's message.
fn at_start(tr: &mut Transcription) -> Result<Start, String> {
    use crate::nlp::Nlp;
    let x = tr.x0.clone();
    let mut g = vec![0.0; tr.num_constraints()];
    tr.constraints(&x, true, &mut g).map_err(|e| e.0)?;
    let nnz = tr.jacobian_nonzeros();
    let (mut jr, mut jc) = (vec![0; nnz], vec![0; nnz]);
    tr.jacobian_structure(&mut jr, &mut jc);
    let mut vals = vec![0.0; nnz];
    let vals = tr
        .jacobian_values(&x, false, &mut vals)
        .is_ok()
        .then_some(vals);
    Ok(Start { g, jr, jc, vals })
}

/// The documented nudge of the default guess (issue 21 item 4): where a path constraint's
/// gradient vanishes at the start (a unit-vector pair `ux^2 + uy^2 = 1` with both controls at
/// 0, the middle of unbounded controls), every control it depends on there is moved by a
/// tenth of its bound range (0.1 when unbounded), towards the inside of its bounds. Ipopt
/// cannot move a constraint with a zero gradient and reports a feasible problem locally
/// infeasible; elsewhere the start is left as it is.
pub fn nudge_flat_controls(tr: &mut Transcription) {
    let Ok(start) = at_start(tr) else {
        return;
    };
    let flat = start.flat_path_rows(tr);
    let x = tr.x0.clone();
    let mut control = vec![false; x.len()];
    for lay in &tr.phases {
        for p in 0..lay.num_points() {
            for c in 0..lay.nu {
                if let Some(v) = lay.control_var(p, c) {
                    control[v] = true;
                }
            }
        }
    }
    let (lo, hi) = {
        let (l, h) = tr.variable_bounds_vec();
        (l.to_vec(), h.to_vec())
    };
    let mut moved = vec![false; x.len()];
    for (&r, &v) in start.jr.iter().zip(&start.jc) {
        if !(flat[r] && control[v]) || moved[v] {
            continue;
        }
        let range = hi[v] - lo[v];
        let step = if range.is_finite() { 0.1 * range } else { 0.1 };
        let up = x[v] + step;
        tr.x0[v] = if up <= hi[v] {
            up
        } else {
            (x[v] - step).max(lo[v])
        };
        moved[v] = true;
    }
}

/// What about the starting point of a solve would stop Ipopt (issue 21 item 4), one sentence
/// per constraint and kind, with how many points: a dynamics or path function that is NaN or
/// infinite there (a singular model, √ of a negative number), and a path constraint whose
/// gradient vanishes there (a unit-vector pair `ux^2 + uy^2 = 1` guessed at (0, 0): Ipopt then
/// reports a feasible problem locally infeasible) and that [`nudge_flat_controls`] could not
/// fix, because it depends on states only. The start is the one `solve` uses, but for IFDO's
/// guesses of model phases.
pub fn guess_warnings(tr: &mut Transcription) -> Vec<String> {
    let start = match at_start(tr) {
        Ok(s) => s,
        Err(e) => return vec![format!("at the initial guess, {e}")],
    };
    let flat = start.flat_path_rows(tr);
    let g = &start.g;
    let mut finite = vec![true; g.len()];
    for (&r, v) in start.jr.iter().zip(start.vals.iter().flatten()) {
        if !v.is_finite() {
            finite[r] = false;
        }
    }
    // (the row's name without its point, the kind) → (first row, points)
    let mut found: Vec<(String, &str, usize, usize)> = Vec::new();
    for r in 0..g.len() {
        let name = &tr.row_names[r];
        let kind = if !g[r].is_finite() || !finite[r] {
            "is not finite (NaN or infinite) at the initial guess"
        } else if flat[r] {
            "has a zero gradient at the initial guess, where Ipopt cannot move it: give its \
             variables a guess away from that point"
        } else {
            continue;
        };
        let key = name
            .rsplit_once(" at point ")
            .map_or(name.as_str(), |(a, _)| a);
        match found.iter_mut().find(|f| f.0 == key && f.1 == kind) {
            Some(f) => f.3 += 1,
            None => found.push((key.to_string(), kind, r, 1)),
        }
    }
    found
        .into_iter()
        .map(|(_, kind, r, n)| {
            let points = if n == 1 { "point" } else { "points" };
            format!("{} {kind} ({n} {points})", tr.describe_row(r))
        })
        .collect()
}

fn check_summary(p: &Problem, tr: &Transcription) -> serde_json::Value {
    use crate::nlp::Nlp;
    let phases: Vec<serde_json::Value> = p
        .phases
        .iter()
        .zip(&tr.phases)
        .map(|(ph, l)| {
            serde_json::json!({
                "name": ph.name,
                "states": ph.states.iter().map(|s| s.name.clone()).collect::<Vec<_>>(),
                "controls": ph.controls.iter().map(|s| s.name.clone()).collect::<Vec<_>>(),
                "path_constraints": ph.path.len(),
                "integrals": ph.integrals.len(),
                "intervals": l.mesh.intervals(),
                "points": l.mesh.points,
            })
        })
        .collect();
    serde_json::json!({
        "problem": p.name,
        "phases": phases,
        "parameters": p.parameters.iter().map(|q| q.name.clone()).collect::<Vec<_>>(),
        "events": p.events.len(),
        "linkage": p.links.len(),
        "objective_terms": p.objective.len(),
        "nlp": {
            "variables": tr.num_variables(),
            "constraints": tr.num_constraints(),
            "jacobian_nonzeros": tr.jacobian_nonzeros(),
            "hessian_nonzeros": tr.hessian_nonzeros(),
        }
    })
}
