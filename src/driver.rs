//! The library path behind `ocp solve` and `ocp check`: load, resolve, transcribe, solve.
//! Tests call these functions so that they exercise exactly what the CLI runs.

use crate::nlp::{Ipopt, IterInfo, NlpError};
use crate::problem::{resolve, Problem};
use crate::solution::{MeshIteration, Solution};
use crate::spec::{self, SchemeSpec, SpecError, SpecFile};
use crate::transcription::initial_meshes;
use crate::transcription::refine::{interpolate, interval_errors, refine_mesh};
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
}

impl Error {
    /// True when the user's input is at fault (exit code 2).
    pub fn is_input_error(&self) -> bool {
        matches!(
            self,
            Error::Spec(_) | Error::Transcription(_) | Error::Nlp(NlpError::InvalidOption(_))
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
    /// Take the initial guess from this file (e.g. an earlier `solution.csv`).
    pub guess: Option<std::path::PathBuf>,
}

/// Loads and resolves a problem file, applying overrides.
pub fn load(path: &Path, o: &Overrides) -> Result<(SpecFile, Problem), Error> {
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
        if let Some(g) = &o.guess {
            let abs = std::env::current_dir()
                .map(|d| d.join(g))
                .unwrap_or_else(|_| g.clone());
            s.guess = Some(spec::GuessFileSpec { file: abs });
        }
    }
    let problem = resolve(&file)?;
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
    if let Some(table) = &problem.guess {
        apply_guess(problem, &mut tr, table);
    }
    let mut setup = t.elapsed().as_secs_f64();
    let mut history: Vec<MeshIteration> = Vec::new();
    let mut total_timing = crate::nlp::Timing::default();
    let mut total_iters = 0;
    let mut iteration = 0;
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
        if let Some(o) = observer.as_mut() {
            let it = iteration;
            ip.add_observer(move |info| o(it, info));
        }
        let mut res = ip.solve(&mut tr)?;
        drop(ip);
        if iteration > 0 && !res.status.is_success() && problem.solver.mu_init.is_none() {
            // the small barrier start did not work here: retry from Ipopt's default
            let mut ip = Ipopt::new(problem.solver.clone());
            if let Some(o) = observer.as_mut() {
                let it = iteration;
                ip.add_observer(move |info| o(it, info));
            }
            let first = res.iterations;
            res = ip.solve(&mut tr)?;
            res.iterations += first;
        }
        total_timing.callbacks += res.timing.callbacks;
        total_timing.ipopt += res.timing.ipopt;
        total_timing.total += res.timing.total;
        total_iters += res.iterations;
        let errors = match (&problem.refine, res.status.is_success()) {
            (Some(_), true) => interval_errors(problem, &tr, &res.x),
            _ => vec![],
        };
        let max_error = errors.iter().flatten().cloned().fold(0.0, f64::max);
        history.push(MeshIteration {
            iteration,
            intervals: tr.phases.iter().map(|l| l.mesh.intervals()).collect(),
            points: tr.phases.iter().map(|l| l.mesh.total_points()).collect(),
            max_error: (!errors.is_empty()).then_some(max_error),
            ipopt_iterations: res.iterations,
            status: res.status,
            objective: res.objective,
            time_s: t_it.elapsed().as_secs_f64(),
        });
        let done =
            |tr: &mut Transcription, res: &crate::nlp::SolveResult, h: Vec<MeshIteration>| {
                let mut timing = total_timing;
                timing.total = total_timing.total;
                let mut res = res.clone();
                res.timing = timing;
                res.iterations = total_iters;
                let mut sol = Solution::new(problem, tr, &res, setup);
                sol.mesh_history = h;
                sol
            };
        let Some(settings) = &problem.refine else {
            let sol = done(&mut tr, &res, history);
            return Ok((tr, sol));
        };
        if !res.status.is_success()
            || max_error <= settings.tolerance
            || iteration >= settings.max_iterations
        {
            let sol = done(&mut tr, &res, history);
            return Ok((tr, sol));
        }
        let new: Vec<Option<crate::transcription::scheme::Mesh>> = meshes
            .iter()
            .zip(&errors)
            .map(|(m, e)| refine_mesh(m, e, settings))
            .collect();
        if new.iter().all(|m| m.is_none()) {
            // every phase is within tolerance, or a phase hit max_intervals
            let sol = done(&mut tr, &res, history);
            return Ok((tr, sol));
        }
        let t_setup = Instant::now();
        meshes = meshes
            .into_iter()
            .zip(new)
            .map(|(old, n)| n.unwrap_or(old))
            .collect();
        let mut next = Transcription::with_meshes(problem, &meshes)?;
        next.x0 = interpolate(&tr, &res.x, &next);
        tr = next;
        setup += t_setup.elapsed().as_secs_f64();
        iteration += 1;
    }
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
