//! The library path behind `ocp solve` and `ocp check`: load, resolve, transcribe, solve.
//! Tests call these functions so that they exercise exactly what the CLI runs.

use crate::nlp::{Ipopt, IterInfo, NlpError};
use crate::problem::{resolve, Problem};
use crate::solution::Solution;
use crate::spec::{self, SchemeSpec, SpecError, SpecFile};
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
    }
    let problem = resolve(&file)?;
    Ok((file, problem))
}

/// Transcribes and solves. `observer` sees every iteration and may stop the solve.
pub fn solve(
    problem: &Problem,
    observer: Option<&mut dyn FnMut(&IterInfo) -> bool>,
) -> Result<(Transcription, Solution), Error> {
    let t = Instant::now();
    let mut tr = Transcription::new(problem)?;
    let setup = t.elapsed().as_secs_f64();
    let mut ip = Ipopt::new(problem.solver.clone());
    if let Some(o) = observer {
        ip.add_observer(o);
    }
    let res = ip.solve(&mut tr)?;
    let sol = Solution::new(problem, &mut tr, &res, setup);
    Ok((tr, sol))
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
