//! The problem-wide declarations: data tables, constants, parameters and phase names.

use super::check::{check_bounds, check_guess, check_inline_columns, check_name, opt_bounds};
use super::{load_table, Parameter, Table};
use crate::spec::costs::minmax::Minmax;
use crate::spec::{CostKind, CostSpec, SpecError, SpecFile};
use indexmap::IndexMap;
use std::collections::HashMap;

/// The `data` tables, inline or read from their files.
pub(super) fn data_tables(file: &SpecFile) -> Result<IndexMap<String, Table>, SpecError> {
    let mut tables = IndexMap::new();
    for (name, d) in &file.spec.data {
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
    Ok(tables)
}

/// The top-level constants, checked.
pub(super) fn constants(file: &SpecFile) -> Result<HashMap<&str, f64>, SpecError> {
    let mut consts: HashMap<&str, f64> = HashMap::new();
    for (k, v) in &file.spec.constants {
        check_name(file, &format!("constants.{k}"), k)?;
        if !v.is_finite() {
            return Err(file.error_at(&format!("constants.{k}"), "constants must be finite"));
        }
        consts.insert(k, *v);
    }
    Ok(consts)
}

/// The static parameters with their guesses (by default the middle of the bounds, or the
/// bound nearest 0), and their indices by name.
pub(super) fn parameters(
    file: &SpecFile,
) -> Result<(Vec<Parameter>, HashMap<&str, usize>), SpecError> {
    let mut parameters = Vec::new();
    let mut params: HashMap<&str, usize> = HashMap::new();
    for (i, p) in file.spec.parameters.iter().enumerate() {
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
    // the hidden bounds of the min-max terms, after the file's parameters
    for (_, c, _) in minmax_terms(file) {
        parameters.push(Parameter {
            name: format!("minmax_{}", c.name),
            bounds: opt_bounds(Some(0.0), Some(1.0)),
            guess: 1.0,
        });
    }
    Ok((parameters, params))
}

/// The `minmax` cost terms: (index in `objective.costs`, term, its settings), in order; the
/// k-th one's bound is parameter `file.spec.parameters.len() + k`.
pub(super) fn minmax_terms(file: &SpecFile) -> Vec<(usize, &CostSpec, &Minmax)> {
    file.spec
        .objective
        .costs
        .iter()
        .enumerate()
        .filter_map(|(ci, c)| match &c.kind {
            CostKind::Minmax(m) => Some((ci, c, m)),
            _ => None,
        })
        .collect()
}

/// The phase names (`p<k>` for an unnamed phase k), distinct.
pub(super) fn phase_names(file: &SpecFile) -> Result<Vec<String>, SpecError> {
    let phase_names: Vec<String> = file
        .spec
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
    Ok(phase_names)
}
