//! The problem's settings: Ipopt's options and the initial guess (a table, or IFDO).

use super::{data, Sources, Table};
use crate::biomech::shoulder::ocp::ShoulderOcp;
use crate::nlp::{IpoptOptions, NlpError, ScalingMethod};
use crate::spec::{GuessMethod, ScalingSpec, SpecError, SpecFile};

/// Ipopt's options from `solver:` and `scaling:`, validated.
pub(super) fn solver_options(file: &SpecFile) -> Result<IpoptOptions, SpecError> {
    let spec = &file.spec;
    let solver = IpoptOptions {
        tolerance: spec.solver.tolerance,
        acceptable_tolerance: spec.solver.acceptable_tolerance,
        constraint_tolerance: spec.solver.constraint_tolerance,
        max_iterations: spec.solver.max_iterations,
        max_wall_time: spec.solver.max_wall_time,
        print_level: spec.solver.print_level,
        // the shoulder's terms have exact first derivatives only
        hessian: spec.solver.hessian,
        scaling: match spec.scaling {
            ScalingSpec::Gradient => ScalingMethod::GradientBased,
            ScalingSpec::Bounds => ScalingMethod::User,
            ScalingSpec::None => ScalingMethod::None,
        },
        linear_solver: spec
            .solver
            .linear_solver
            .parse()
            .map_err(|e: NlpError| file.error_at("solver.linear_solver", e.to_string()))?,
        mu_init: spec.solver.mu_init,
        ..IpoptOptions::default()
    };
    solver
        .validate()
        .map_err(|e| file.error_at("solver", e.to_string()))?;
    Ok(solver)
}

/// A shoulder problem's IFDO guess must come from a shoulder inverse task (a `guess.file`
/// that `sources` provides).
pub(super) fn check_shoulder_guess(
    file: &SpecFile,
    shoulder: Option<&ShoulderOcp>,
    sources: &dyn Sources,
) -> Result<(), SpecError> {
    if shoulder.is_none() {
        return Ok(());
    }
    let g = file.spec.guess.as_ref();
    let ifdo_asked = g.is_some_and(|g| g.method == Some(GuessMethod::Ifdo));
    let task = g
        .and_then(|g| g.file.as_ref())
        .is_some_and(|f| sources.provides(&file.dir.join(f)));
    if ifdo_asked && !task {
        return Err(file.error_at(
            "guess.method",
            "the shoulder's IFDO path comes from a shoulder inverse task: give it as \
             `guess: {file: <task>.yaml}`",
        ));
    }
    Ok(())
}

/// The table of `guess.file`, if given: from `sources` (a shoulder inverse task's IFDO path),
/// or read from the file, which must have a `time` column.
pub(super) fn guess_table(
    file: &SpecFile,
    shoulder: Option<&ShoulderOcp>,
    sources: &dyn Sources,
) -> Result<Option<Table>, SpecError> {
    let Some(g) = file.spec.guess.as_ref().and_then(|g| g.file.as_ref()) else {
        return Ok(None);
    };
    let path = file.dir.join(g);
    if sources.provides(&path) {
        return sources
            .guess_table(&path, shoulder.map_or(0.0, |s| s.reserve))
            .map(Some)
            .map_err(|m| file.error_at("guess.file", m));
    }
    let t = data::read_file(&path).map_err(|m| file.error_at("guess.file", m))?;
    let Some(time) = t.column("time") else {
        return Err(file.error_at(
            "guess.file",
            format!("{} has no `time` column", g.display()),
        ));
    };
    // a NaN time would become a phase's initial or final time in the guess
    if let Some(i) = time.iter().position(|x| !x.is_finite()) {
        return Err(file.error_at(
            "guess.file",
            format!(
                "{}: column `time` has {} at row {}; the times must be finite numbers",
                path.display(),
                time[i],
                i + 1
            ),
        ));
    }
    Ok(Some(t))
}

/// Whether the model phases' initial guess is built by IFDO: for a planar model, unless a
/// guess file or `method: linear` is given.
pub(super) fn ifdo_guess(file: &SpecFile, planar_model: bool) -> bool {
    planar_model
        && match file.spec.guess.as_ref() {
            None => true,
            Some(g) => match g.method {
                Some(GuessMethod::Ifdo) => true,
                Some(GuessMethod::Linear) => false,
                None => g.file.is_none(),
            },
        }
}
