//! `ocp simulate` as a library call: what to simulate ([`Request`]) and [`run`], which
//! simulates and writes the result files. The command line and the Python package both call it.

use super::model as sm;
use super::{Options, SimError};
use crate::problem::Problem;
use std::path::{Path, PathBuf};

/// What `ocp simulate` was asked to do.
#[derive(Debug, Clone)]
pub struct Request {
    /// Controls: the output directory of an earlier `ocp solve`, or a table with a time column
    /// and one column per control (linearly interpolated).
    pub controls: Option<PathBuf>,
    /// IFDOC: follow a motion under feedback: the output directory of an earlier `ocp solve`,
    /// or a recording with one column per coordinate. Exactly one of the two is set.
    pub follow: Option<PathBuf>,
    /// The integrator and its tolerances.
    pub options: Options,
    /// IFDOC's control step and feedback frequency.
    pub ifdoc: sm::IfdocSettings,
    /// Low-pass cut-off for a recording followed by IFDOC (Hz).
    pub cutoff: f64,
    /// Points per phase written for table controls.
    pub outputs: usize,
}

impl Default for Request {
    fn default() -> Self {
        Request {
            controls: None,
            follow: None,
            options: Options::default(),
            ifdoc: sm::IfdocSettings::default(),
            cutoff: 10.0,
            outputs: 200,
        }
    }
}

fn input(m: String) -> SimError {
    SimError::Input(m)
}

fn read_solution(p: &Path) -> Result<crate::solution::Solution, SimError> {
    crate::solution::Solution::read(p).map_err(|e| {
        input(format!(
            "{} holds no solution of `ocp solve`: {e}",
            p.display()
        ))
    })
}

fn written(dir: &Path) -> impl FnOnce(std::io::Error) -> SimError + '_ {
    move |e| SimError::Write {
        dir: dir.to_path_buf(),
        message: e.to_string(),
    }
}

/// Simulates `problem` as `r` asks and writes the result files into `dir`; returns the summary
/// (as written to `dir/summary.json`).
pub fn run(problem: &Problem, r: &Request, dir: &Path) -> Result<serde_json::Value, SimError> {
    let o = &r.options;
    if !(o.step > 0.0 && o.rtol > 0.0 && o.atol > 0.0 && r.ifdoc.step > 0.0) {
        return Err(input(
            "--step, --rtol, --atol and --control-step must be positive".into(),
        ));
    }
    match (&r.controls, &r.follow) {
        (Some(src), None) => run_controls(problem, src, r, dir),
        (None, Some(src)) => run_follow(problem, src, r, dir),
        _ => Err(input(
            "give either controls (--controls) or a motion to follow (--follow)".into(),
        )),
    }
}

/// The controls of a solution or a table, integrated forward.
fn run_controls(
    problem: &Problem,
    src: &Path,
    r: &Request,
    dir: &Path,
) -> Result<serde_json::Value, SimError> {
    let sim = if src.is_dir() {
        let sol = read_solution(src)?;
        sm::resimulate(problem, &sol, &r.options)?
    } else {
        let rec = crate::motion::read(src, None).map_err(|e| input(e.to_string()))?;
        sm::simulate_recorded(problem, &rec, &r.options, r.outputs.max(1))?
    };
    sm::write_simulation(&sim, dir).map_err(written(dir))
}

/// IFDOC along a solution's motion or a recording.
fn run_follow(
    problem: &Problem,
    src: &Path,
    r: &Request,
    dir: &Path,
) -> Result<serde_json::Value, SimError> {
    let phase = match problem.phases.as_slice() {
        [p] if p.model.is_some() => p,
        _ if problem.phases.iter().all(|p| p.model.is_some()) => &problem.phases[0],
        _ => return Err(input("--follow needs a model problem".into())),
    };
    let model = phase.model.as_ref().expect("model phase");
    let (s, o, nd) = (&r.ifdoc, &r.options, model.ndof());
    let (res, note) = if src.is_dir() {
        let sol = read_solution(src)?;
        let motion = sm::SolutionMotion {
            phases: &sol.phases,
            ndof: nd,
        };
        let first = &sol.phases[0];
        let x0: Vec<f64> = first
            .states
            .iter()
            .map(|v| v[0])
            .take(2 * nd + model.num_muscles())
            .collect();
        let tf = sol.phases.last().expect("a phase").tf;
        let res = sm::ifdoc(model, &motion, first.t0, tf, &x0, s, o)?;
        (res, format!("the solution in {}", src.display()))
    } else {
        let Some(tree) = model.musculoskeletal() else {
            return Err(input(format!(
                "--follow {}: a recording can be followed with a tree model; for the \
                 shoulder, follow the output directory of an `ocp solve`",
                src.display()
            )));
        };
        let rec = crate::inverse::RecordedMotion::read(tree, src, r.cutoff)
            .map_err(|e| input(format!("{}: {e}", src.display())))?;
        let (t0, tf) = rec.span;
        let a0 = sm::initial_activations(model, &rec, t0, s.criterion)?;
        let (mut q, mut u, mut ud) = (vec![0.0; nd], vec![0.0; nd], vec![0.0; nd]);
        crate::inverse::Motion::eval(&rec, t0, &mut q, &mut u, &mut ud);
        let x0: Vec<f64> = q.into_iter().chain(u).chain(a0).collect();
        let res = sm::ifdoc(model, &rec, t0, tf, &x0, s, o)?;
        (res, format!("the recording {}", src.display()))
    };
    let mut j = sm::write_ifdoc(&res, model, s, dir).map_err(written(dir))?;
    j["followed"] = serde_json::json!(note);
    Ok(j)
}
