//! The checks shared by every part of resolution: names, bounds, guesses and compiled
//! expressions, each reported at its field of the problem file.

use crate::expr::{self, ExprError, Resolver, Tape};
use crate::spec::{Bounds, DataSpec, GuessSpec, SpecError, SpecFile};

/// Parses and compiles `src` (the expression at `path`) against `resolver`, and checks its
/// constants.
pub(super) fn compile_at(
    file: &SpecFile,
    resolver: &dyn Resolver,
    path: &str,
    src: &str,
) -> Result<Tape, SpecError> {
    let ast = expr::parse(src).map_err(|e| expr_error(file, path, src, &e))?;
    let tape = expr::compile(&ast, resolver).map_err(|e| expr_error(file, path, src, &e))?;
    finite_tape(file, path, src, tape)
}

/// A compiled expression must not hold a NaN or infinite constant: it would make every
/// evaluation fail.
pub(super) fn finite_tape(
    file: &SpecFile,
    path: &str,
    src: &str,
    tape: Tape,
) -> Result<Tape, SpecError> {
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

pub(super) fn expr_error(file: &SpecFile, path: &str, src: &str, e: &ExprError) -> SpecError {
    let mut err = file.error_at(path, format!("{e} (in `{src}`)"));
    // Point inside the expression when the scalar is on one line.
    err.column += file.scalar_offset(path) + e.span.start;
    err
}

pub(super) fn check_bounds(file: &SpecFile, path: &str, b: &Bounds) -> Result<(), SpecError> {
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

pub(super) fn check_guess(file: &SpecFile, path: &str, g: f64) -> Result<(), SpecError> {
    if g.is_finite() {
        Ok(())
    } else {
        Err(file.error_at(path, format!("a guess must be finite, got {g}")))
    }
}

pub(super) fn check_profile(
    file: &SpecFile,
    path: &str,
    g: &Option<GuessSpec>,
) -> Result<(), SpecError> {
    match g {
        Some(GuessSpec::Constant(v)) => check_guess(file, path, *v),
        Some(GuessSpec::Profile(vs)) => {
            for (k, v) in vs.iter().enumerate() {
                check_guess(file, &format!("{path}[{k}]"), *v)?;
            }
            Ok(())
        }
        None => Ok(()),
    }
}

pub(super) fn opt_bounds(lower: Option<f64>, upper: Option<f64>) -> Bounds {
    Bounds {
        lower,
        upper,
        guess: None,
    }
}

pub(super) fn check_name(file: &SpecFile, path: &str, name: &str) -> Result<(), SpecError> {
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

/// What is wrong with `name` as the output directory `results/<name>`, if anything: it must be
/// one plain file-name component, not empty, without `/` or `\\`, not `.` or `..` and not
/// starting with `.` (which would also hide the directory).
pub(crate) fn name_defect(name: &str) -> Option<&'static str> {
    if name.trim().is_empty() {
        Some("is empty")
    } else if name.contains('/') || name.contains('\\') {
        Some("contains a path separator (/ or \\)")
    } else if name.starts_with('.') {
        Some("starts with '.'")
    } else if name.contains('\0') {
        Some("contains a NUL character")
    } else {
        None
    }
}

/// The message for a `name` that [`name_defect`] refuses.
pub(crate) fn name_message(name: &str, why: &str) -> String {
    format!(
        "the name {name:?} {why}; it names the output directory results/<name>, so it must be a \
         plain file name such as `squat_tracking`"
    )
}

/// The problem's `name` names the default output directory: see [`name_defect`].
pub(super) fn check_problem_name(file: &SpecFile, name: &str) -> Result<(), SpecError> {
    match name_defect(name) {
        Some(why) => Err(file.error_at("name", name_message(name, why))),
        None => Ok(()),
    }
}

pub(super) fn phase_index(names: &[String], name: &str) -> Option<usize> {
    if let Some(i) = names.iter().position(|n| n == name) {
        return Some(i);
    }
    let k: usize = name.strip_prefix('p')?.parse().ok()?;
    (k >= 1 && k <= names.len()).then(|| k - 1)
}

/// The checks of [`load_table`](super::load_table) on inline columns, with the offending column or value located
/// (same messages).
pub(super) fn check_inline_columns(
    file: &SpecFile,
    path: &str,
    d: &DataSpec,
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
