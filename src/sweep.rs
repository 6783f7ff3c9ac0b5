//! Parameter sweeps: one problem file solved on a grid of settings, in worker processes.
//!
//! A sweep edits the problem file's YAML tree: every `--set PATH=VALUES` names a numeric setting
//! by a path (dots for maps, `[k]` for list indices, list items also by their `name`, e.g.
//! `phases.down.states.q1.final` or `phases[0].tf`; `model.<field>` reaches into the model file
//! when the problem's `model:` map has no such field, e.g. `model.muscles.SOL.max_isometric_force`)
//! and a list of values (`0.1,0.2`, `start:stop:step` inclusive, `30deg` in radians). Several
//! settings make a Cartesian grid (the first varies slowest), or are paired with `zip`.
//!
//! [`Plan::new`] resolves the paths; [`prepare`] writes one problem file per point into
//! `DIR/problems/` (relative file paths made absolute) and validates every point with
//! [`crate::driver::load`] before anything is solved. [`run`] then solves the points in worker
//! processes (Ipopt with sequential MUMPS is not thread-safe), each running [`worker_main`]:
//! it solves into `DIR/points/.tmp-<index>-<pid>/`, retries once from a cold start if the solve
//! did not converge, and renames the directory to `DIR/points/<index>/`. A point is finished iff
//! that directory exists (with `summary.json` and `point.json`), so killing a sweep at any
//! moment loses only the points in flight. Finally `DIR/summary.csv`, `DIR/summary.json` and
//! `DIR/objective.svg` (objective against the parameter, or a heat map for a 2-D grid) are
//! written. [`merge`] joins the result directories of shards into one summary.

pub mod report;

use crate::driver::{self, Overrides};
use crate::plot::{esc, Plot, Series};
use crate::solution::atomic_write;
use indexmap::IndexMap;
use serde::{Deserialize, Serialize};
use serde_yaml::Value;
use std::fmt::Write as _;
use std::io::Read as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// What can go wrong in a sweep.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// Bad arguments, problem file or settings (exit code 2).
    #[error("{0}")]
    Input(String),
    /// Files could not be written, a worker could not start, … (exit code 3).
    #[error("{0}")]
    Internal(String),
}

impl SweepError {
    /// True when the user's input is at fault.
    pub fn is_input_error(&self) -> bool {
        matches!(self, SweepError::Input(_))
    }
}

fn internal(what: impl std::fmt::Display) -> impl FnOnce(std::io::Error) -> SweepError {
    let what = what.to_string();
    move |e| SweepError::Internal(format!("{what}: {e}"))
}

/// One `--set PATH=VALUES`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Setting {
    /// The path as given.
    pub path: String,
    /// The path with list items as indices (`phases[0].states[0].final`), prefixed by `model.`
    /// for settings of the model file.
    pub canonical: String,
    /// True when the path is a setting of the model file.
    pub in_model: bool,
    /// The values (radians for `deg` values).
    pub values: Vec<f64>,
    /// The values as typed (`30deg`, or the number of a range).
    pub labels: Vec<String>,
    /// Every value was given in degrees (plots show degrees).
    pub deg: bool,
}

impl Setting {
    /// `PATH=VALUES` as given.
    pub fn arg(&self) -> String {
        format!("{}={}", self.path, self.labels.join(","))
    }
    /// The value shown in plots: degrees if given in degrees.
    pub fn display(&self, k: usize) -> f64 {
        if self.deg {
            self.values[k].to_degrees()
        } else {
            self.values[k]
        }
    }
    /// Axis label of this setting.
    pub fn axis_label(&self) -> String {
        if self.deg {
            format!("{} (deg)", self.path)
        } else {
            self.path.clone()
        }
    }
}

/// Parses `PATH=VALUES` (the path is resolved later, by [`Plan::new`]).
pub fn parse_set(arg: &str) -> Result<Setting, SweepError> {
    let bad = |m: String| SweepError::Input(format!("--set {arg}: {m}"));
    let (path, values) = arg
        .split_once('=')
        .ok_or_else(|| bad("expected PATH=VALUES, e.g. phases[0].tf=1,2,3".into()))?;
    let path = path.trim();
    parse_path(path).map_err(bad)?;
    let (values, labels, deg) = parse_values(values.trim()).map_err(bad)?;
    Ok(Setting {
        path: path.to_string(),
        canonical: String::new(),
        in_model: false,
        values,
        labels,
        deg,
    })
}

/// One number, possibly with a `deg` suffix; returns (value in radians if deg, deg).
fn parse_number(s: &str) -> Result<(f64, bool), String> {
    let s = s.trim();
    let (num, deg) = match s.strip_suffix("deg") {
        Some(n) => (n.trim(), true),
        None => (s, false),
    };
    let v: f64 = num
        .parse()
        .map_err(|_| format!("`{s}` is not a number (e.g. 0.5, 1e-3, 30deg)"))?;
    if !v.is_finite() {
        return Err(format!("`{s}` is not a finite number"));
    }
    Ok((if deg { v.to_radians() } else { v }, deg))
}

/// The most values one setting may take.
pub const MAX_VALUES: usize = 100_000;

/// Parses `a,b,c` or `start:stop:step` (inclusive; `deg` on any part makes all parts degrees).
/// Returns the values, their labels and whether all were in degrees.
pub fn parse_values(s: &str) -> Result<(Vec<f64>, Vec<String>, bool), String> {
    if s.is_empty() {
        return Err("no values after `=`".into());
    }
    if s.contains(':') {
        let parts: Vec<&str> = s.split(':').map(str::trim).collect();
        if parts.len() != 3 || s.contains(',') {
            return Err(format!(
                "`{s}`: a range is start:stop:step, e.g. 0.8:1.2:0.1"
            ));
        }
        let deg = parts.iter().any(|p| p.ends_with("deg"));
        let mut nums = [0.0; 3];
        for (n, p) in nums.iter_mut().zip(&parts) {
            let (v, _) = parse_number(p.strip_suffix("deg").unwrap_or(p))?;
            *n = v;
        }
        let [a, b, h] = nums;
        if h == 0.0 || (b - a) * h < 0.0 {
            return Err(format!(
                "`{s}`: the step must be non-zero and go from start towards stop"
            ));
        }
        let n = ((b - a) / h + 1e-9).floor() + 1.0;
        if n > MAX_VALUES as f64 {
            return Err(format!("`{s}` has more than {MAX_VALUES} values"));
        }
        // round away the accumulated binary error (0.8 + 2·0.1 = 1.0000000000000002)
        let clean = |v: f64| -> f64 { format!("{v:.12e}").parse().unwrap_or(v) };
        let shown: Vec<f64> = (0..n as usize).map(|k| clean(a + k as f64 * h)).collect();
        let labels = shown
            .iter()
            .map(|v| {
                if deg {
                    format!("{v}deg")
                } else {
                    format!("{v}")
                }
            })
            .collect();
        let values = shown
            .iter()
            .map(|v| if deg { v.to_radians() } else { *v })
            .collect();
        return Ok((values, labels, deg));
    }
    let mut values = Vec::new();
    let mut labels = Vec::new();
    let mut all_deg = true;
    for item in s.split(',') {
        let item = item.trim();
        if item.is_empty() {
            return Err(format!("`{s}` has an empty value"));
        }
        let (v, deg) = parse_number(item)?;
        all_deg &= deg;
        values.push(v);
        labels.push(item.to_string());
    }
    Ok((values, labels, all_deg))
}

/// A step of a path: a map key or list item name, or a list index.
#[derive(Debug, Clone, PartialEq)]
enum Seg {
    Key(String),
    Index(usize),
}

/// `a.b[2].c` → segments; `[name]` is accepted for a list item by name.
fn parse_path(s: &str) -> Result<Vec<Seg>, String> {
    let bad = |m: &str| format!("bad path `{s}`: {m}");
    let mut segs = Vec::new();
    let mut cur = String::new();
    let mut chars = s.chars().peekable();
    let mut after_bracket = false;
    while let Some(c) = chars.next() {
        match c {
            '.' => {
                if cur.is_empty() && !after_bracket {
                    return Err(bad("empty field name"));
                }
                if !cur.is_empty() {
                    segs.push(Seg::Key(std::mem::take(&mut cur)));
                }
                after_bracket = false;
                if chars.peek().is_none() {
                    return Err(bad("ends with `.`"));
                }
            }
            '[' => {
                if !cur.is_empty() {
                    segs.push(Seg::Key(std::mem::take(&mut cur)));
                } else if segs.is_empty() {
                    return Err(bad("starts with `[`"));
                }
                let mut inner = String::new();
                loop {
                    match chars.next() {
                        Some(']') => break,
                        Some(c) => inner.push(c),
                        None => return Err(bad("unclosed `[`")),
                    }
                }
                let inner = inner.trim().to_string();
                if inner.is_empty() {
                    return Err(bad("empty `[]`"));
                }
                segs.push(match inner.parse::<usize>() {
                    Ok(k) => Seg::Index(k),
                    Err(_) => Seg::Key(inner),
                });
                after_bracket = true;
                if !matches!(chars.peek(), None | Some('.') | Some('[')) {
                    return Err(bad("expected `.` or `[` after `]`"));
                }
            }
            ']' => return Err(bad("unmatched `]`")),
            c if c.is_whitespace() => return Err(bad("contains a space")),
            c => cur.push(c),
        }
    }
    if !cur.is_empty() {
        segs.push(Seg::Key(cur));
    }
    if segs.is_empty() {
        return Err("empty path".into());
    }
    Ok(segs)
}

fn kind(v: &Value) -> &'static str {
    match v {
        Value::Null => "empty",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Sequence(_) => "a list",
        Value::Mapping(_) => "a map",
        Value::Tagged(_) => "a tagged value",
    }
}

fn keys(m: &serde_yaml::Mapping) -> String {
    let k: Vec<String> = m
        .keys()
        .filter_map(|k| k.as_str().map(|s| format!("`{s}`")))
        .collect();
    if k.is_empty() {
        "none".into()
    } else {
        k.join(", ")
    }
}

/// What [`walk`] may add to the tree.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Create {
    /// Nothing: the path must exist.
    No,
    /// A missing last map key (not a constant: a typo there would change nothing).
    Field,
    /// Also a missing `states`/`controls` item by name (model phases override the model's
    /// variables by name).
    Items,
}

/// Walks `segs` from `node`; `done` accumulates the canonical path. What is created (see
/// [`Create`]) is left to the problem's validation to judge.
fn walk<'a>(
    node: &'a mut Value,
    segs: &[Seg],
    done: &mut String,
    create: Create,
) -> Result<&'a mut Value, String> {
    let Some((first, rest)) = segs.split_first() else {
        return Ok(node);
    };
    let here = if done.is_empty() {
        "the top level".to_string()
    } else {
        format!("`{done}`")
    };
    let next: &'a mut Value = match (node, first) {
        (Value::Mapping(m), Seg::Key(k)) => {
            if !m.contains_key(k.as_str()) {
                let constant = done == "constants" || done.ends_with(".constants");
                if create != Create::No && rest.is_empty() && !constant {
                    m.insert(Value::String(k.clone()), Value::Null);
                } else {
                    return Err(format!(
                        "{here} has no field `{k}` (its fields: {})",
                        keys(m)
                    ));
                }
            }
            if !done.is_empty() {
                done.push('.');
            }
            done.push_str(k);
            m.get_mut(k.as_str()).expect("present")
        }
        (Value::Mapping(_), Seg::Index(i)) => {
            return Err(format!("{here} is a map, not a list (no item [{i}])"));
        }
        (Value::Sequence(s), seg) => {
            let name_of = |it: &Value| it.get("name").and_then(|n| n.as_str()).map(str::to_string);
            let i = match seg {
                Seg::Index(i) => *i,
                Seg::Key(k) => {
                    let by_name = s.iter().position(|it| name_of(it).as_deref() == Some(k));
                    // unnamed phases are p1, p2, …
                    let by_default = (done == "phases")
                        .then(|| k.strip_prefix('p').and_then(|n| n.parse::<usize>().ok()))
                        .flatten()
                        .filter(|&n| n >= 1 && n <= s.len() && name_of(&s[n - 1]).is_none())
                        .map(|n| n - 1);
                    match by_name.or(by_default) {
                        Some(i) => i,
                        None if create == Create::Items
                            && rest.len() == 1
                            && (done.ends_with(".states") || done.ends_with(".controls")) =>
                        {
                            let mut m = serde_yaml::Mapping::new();
                            m.insert("name".into(), Value::String(k.clone()));
                            s.push(Value::Mapping(m));
                            s.len() - 1
                        }
                        None => {
                            let names: Vec<String> = s
                                .iter()
                                .filter_map(|it| name_of(it).map(|n| format!("`{n}`")))
                                .collect();
                            return Err(format!(
                                "{here} has no item named `{k}` ({})",
                                if names.is_empty() {
                                    match s.len() {
                                        0 => "it is empty".to_string(),
                                        1 => "its item is unnamed; use [0]".to_string(),
                                        n => format!("its items are unnamed; use [0]..[{}]", n - 1),
                                    }
                                } else {
                                    format!("names: {}", names.join(", "))
                                }
                            ));
                        }
                    }
                }
            };
            if i >= s.len() {
                return Err(format!(
                    "{here} has {} item{}; [{i}] is out of range",
                    s.len(),
                    if s.len() == 1 { "" } else { "s" }
                ));
            }
            let _ = write!(done, "[{i}]");
            &mut s[i]
        }
        (other, seg) => {
            let what = match seg {
                Seg::Key(k) => format!("field `{k}`"),
                Seg::Index(i) => format!("item [{i}]"),
            };
            return Err(format!("{here} is {} and has no {what}", kind(other)));
        }
    };
    walk(next, rest, done, create)
}

/// Checks that the node at the end of a path can take a number.
fn check_numeric(v: &Value, canonical: &str) -> Result<(), String> {
    match v {
        Value::Null | Value::Number(_) => Ok(()),
        // bounds {lower, upper, guess}: a number fixes the value
        Value::Mapping(m)
            if m.keys()
                .all(|k| matches!(k.as_str(), Some("lower" | "upper" | "guess"))) =>
        {
            Ok(())
        }
        Value::Mapping(m) => Err(format!(
            "`{canonical}` is a map; name one of its fields: {}",
            keys(m)
        )),
        other => Err(format!("`{canonical}` is {}, not a number", kind(other))),
    }
}

/// A number as YAML: integral values as integers (so that counts such as `mesh.intervals` work).
fn yaml_number(v: f64, deg: bool) -> Value {
    if !deg && v.fract() == 0.0 && v.abs() < 9.0e15 {
        Value::Number((v as i64).into())
    } else {
        Value::Number(v.into())
    }
}

/// A point: its position in the grid and the index of each setting's value.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanPoint {
    /// The point's number (its directory is `points/<index>`).
    pub index: usize,
    /// Index into each setting's values.
    pub coords: Vec<usize>,
}

/// A resolved sweep: the problem file, the settings and the points.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    /// The problem file (absolute).
    pub problem: PathBuf,
    /// The problem's name.
    pub name: String,
    /// The settings, in `--set` order.
    pub settings: Vec<Setting>,
    /// Pair the settings' values instead of a Cartesian grid.
    pub zip: bool,
    /// The points, in order.
    pub points: Vec<PlanPoint>,
}

/// The most points a sweep may have.
pub const MAX_POINTS: usize = 1_000_000;

fn read_yaml(path: &Path, what: &str) -> Result<Value, SweepError> {
    let src = std::fs::read_to_string(path).map_err(|e| {
        SweepError::Input(format!("{}: cannot read the {what}: {e}", path.display()))
    })?;
    serde_yaml::from_str(&src).map_err(|e| SweepError::Input(format!("{}: {e}", path.display())))
}

fn absolute(p: &Path) -> PathBuf {
    let p = if p.is_absolute() {
        p.to_path_buf()
    } else {
        std::env::current_dir()
            .map(|d| d.join(p))
            .unwrap_or_else(|_| p.to_path_buf())
    };
    std::fs::canonicalize(&p).unwrap_or(p)
}

impl Plan {
    /// Resolves the settings' paths against the problem file (and its model file) and builds the
    /// grid (or the zipped list) of points.
    pub fn new(problem: &Path, mut settings: Vec<Setting>, zip: bool) -> Result<Plan, SweepError> {
        if settings.is_empty() {
            return Err(SweepError::Input(
                "a sweep needs at least one --set PATH=VALUES".into(),
            ));
        }
        let problem = absolute(problem);
        // the problem must be valid as it is
        driver::load(&problem, &Overrides::default())
            .map_err(|e| SweepError::Input(e.to_string()))?;
        let tree = read_yaml(&problem, "problem file")?;
        let name = tree
            .get("name")
            .and_then(|n| n.as_str())
            .unwrap_or("problem")
            .to_string();
        let model_tree = match model_file(&tree, &problem) {
            Some(f) => Some(read_yaml(&f, "model file")?),
            None => None,
        };
        for (k, s) in settings.iter().enumerate() {
            if let Some(j) = settings[..k].iter().position(|o| o.path == s.path) {
                return Err(SweepError::Input(format!(
                    "--set {}: the path is already set by --set {}",
                    s.arg(),
                    settings[j].arg()
                )));
            }
        }
        let create = if model_tree.is_some() {
            Create::Items
        } else {
            Create::Field
        };
        for s in settings.iter_mut() {
            let segs = parse_path(&s.path)
                .map_err(|m| SweepError::Input(format!("--set {}: {m}", s.arg())))?;
            let bad = |m: String| SweepError::Input(format!("--set {}: {m}", s.arg()));
            let try_in = |root: &Value, segs: &[Seg], create: Create| -> Result<String, String> {
                let mut t = root.clone();
                let mut done = String::new();
                let v = walk(&mut t, segs, &mut done, create)?;
                check_numeric(v, &done)?;
                Ok(done)
            };
            let (canonical, in_model) = if segs[0] == Seg::Key("model".into()) && segs.len() > 1 {
                match try_in(&tree, &segs, Create::No) {
                    Ok(c) => (c, false),
                    Err(in_problem) => match &model_tree {
                        None => (try_in(&tree, &segs, create).map_err(bad)?, false),
                        Some(mt) => match try_in(mt, &segs[1..], Create::No) {
                            Ok(c) => (format!("model.{c}"), true),
                            Err(in_model) => match try_in(&tree, &segs, create) {
                                Ok(c) => (c, false),
                                Err(_) => {
                                    return Err(bad(format!(
                                        "in the problem file: {in_problem}; in the model file: {in_model}"
                                    )))
                                }
                            },
                        },
                    },
                }
            } else {
                (try_in(&tree, &segs, create).map_err(bad)?, false)
            };
            s.canonical = canonical;
            s.in_model = in_model;
        }
        let points: Vec<PlanPoint> = if zip {
            let n = settings[0].values.len();
            if let Some(s) = settings.iter().find(|s| s.values.len() != n) {
                return Err(SweepError::Input(format!(
                    "--zip needs lists of equal length: --set {} has {} values, --set {} has {}",
                    settings[0].arg(),
                    n,
                    s.arg(),
                    s.values.len()
                )));
            }
            (0..n)
                .map(|k| PlanPoint {
                    index: k,
                    coords: vec![k; settings.len()],
                })
                .collect()
        } else {
            let total = settings
                .iter()
                .try_fold(1usize, |acc, s| acc.checked_mul(s.values.len()))
                .filter(|&t| t <= MAX_POINTS)
                .ok_or_else(|| {
                    SweepError::Input(format!("the grid has more than {MAX_POINTS} points"))
                })?;
            (0..total)
                .map(|index| {
                    let mut coords = vec![0; settings.len()];
                    let mut r = index;
                    for (c, s) in coords.iter_mut().zip(&settings).rev() {
                        *c = r % s.values.len();
                        r /= s.values.len();
                    }
                    PlanPoint { index, coords }
                })
                .collect()
        };
        Ok(Plan {
            problem,
            name,
            settings,
            zip,
            points,
        })
    }

    /// The grid's shape (one entry per setting; for `zip`, the number of points).
    pub fn shape(&self) -> Vec<usize> {
        if self.zip {
            vec![self.points.len()]
        } else {
            self.settings.iter().map(|s| s.values.len()).collect()
        }
    }

    /// The settings of point `i` as `path → value`.
    pub fn settings_of(&self, i: usize) -> IndexMap<String, f64> {
        self.settings
            .iter()
            .zip(&self.points[i].coords)
            .map(|(s, &c)| (s.path.clone(), s.values[c]))
            .collect()
    }

    /// `path=label, …` of point `i`.
    pub fn describe(&self, i: usize) -> String {
        self.settings
            .iter()
            .zip(&self.points[i].coords)
            .map(|(s, &c)| format!("{}={}", s.path, s.labels[c]))
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// The problem file (and, when a setting is in the model file, the model file) of point `i`,
    /// with relative file paths made absolute. `model_path` is where the model file will be.
    fn point_yaml(
        &self,
        i: usize,
        model_path: &Path,
    ) -> Result<(String, Option<String>), SweepError> {
        let mut tree = read_yaml(&self.problem, "problem file")?;
        let dir = self
            .problem
            .parent()
            .unwrap_or(Path::new("/"))
            .to_path_buf();
        let model = model_file(&tree, &self.problem);
        let mut model_tree = match (&model, self.settings.iter().any(|s| s.in_model)) {
            (Some(f), true) => Some(read_yaml(f, "model file")?),
            _ => None,
        };
        for (s, &c) in self.settings.iter().zip(&self.points[i].coords) {
            let segs = parse_path(&s.path).map_err(SweepError::Input)?;
            let mut done = String::new();
            let v = if s.in_model {
                let mt = model_tree.as_mut().expect("model tree");
                walk(mt, &segs[1..], &mut done, Create::No)
            } else {
                walk(&mut tree, &segs, &mut done, Create::Items)
            }
            .map_err(|m| SweepError::Input(format!("--set {}: {m}", s.arg())))?;
            *v = yaml_number(s.values[c], s.deg);
        }
        // the reference optimum is the original problem's, not this point's
        if let Value::Mapping(m) = &mut tree {
            m.remove("reference");
        }
        // relative paths are relative to the original problem file
        let abs = |v: &mut Value| {
            if let Some(p) = v.as_str() {
                let p = Path::new(p);
                if p.is_relative() {
                    *v = Value::String(dir.join(p).to_string_lossy().into_owned());
                }
            }
        };
        if let Some(f) = tree.get_mut("model").and_then(|m| m.get_mut("file")) {
            if model_tree.is_some() {
                *f = Value::String(model_path.to_string_lossy().into_owned());
            } else {
                abs(f);
            }
        }
        if let Some(f) = tree.get_mut("guess").and_then(|m| m.get_mut("file")) {
            abs(f);
        }
        if let Some(Value::Mapping(data)) = tree.get_mut("data") {
            for (_, d) in data.iter_mut() {
                if let Some(f) = d.get_mut("file") {
                    abs(f);
                }
            }
        }
        let header = format!(
            "# point {i} of the sweep of {}: {}\n",
            self.problem.display(),
            self.describe(i)
        );
        let text = serde_yaml::to_string(&tree)
            .map_err(|e| SweepError::Internal(format!("writing YAML: {e}")))?;
        let model_text = match model_tree {
            Some(m) => Some(
                serde_yaml::to_string(&m)
                    .map_err(|e| SweepError::Internal(format!("writing YAML: {e}")))?,
            ),
            None => None,
        };
        Ok((header + &text, model_text))
    }

    /// The settings blamed for an error at field path `field` of point `i`.
    fn blame(&self, field: &str) -> Vec<&Setting> {
        let related = |a: &str, b: &str| {
            a == b || (a.starts_with(b) && matches!(a.as_bytes().get(b.len()), Some(b'.' | b'[')))
        };
        let hit: Vec<&Setting> = self
            .settings
            .iter()
            .filter(|s| {
                related(field, &s.canonical)
                    || related(&s.canonical, field)
                    || (s.in_model && field.starts_with("model"))
            })
            .collect();
        if hit.is_empty() {
            self.settings.iter().collect()
        } else {
            hit
        }
    }
}

/// The problem file `problem` with each `PATH=VALUE` of `settings` applied (one value each, as
/// `--set` takes them: `phases.down.states.q1.final=0.6`, `model.body_mass=70`, `…=30deg`),
/// written into `dir` as `problem.yaml` (and `problem.model.yaml` when a setting is in the model
/// file). Returns the new problem file. Paths in it are absolute, so it can be solved anywhere.
pub fn write_variant(
    problem: &Path,
    settings: &[String],
    dir: &Path,
) -> Result<PathBuf, SweepError> {
    let parsed = settings
        .iter()
        .map(|s| parse_set(s))
        .collect::<Result<Vec<_>, _>>()?;
    if let Some(s) = parsed.iter().find(|s| s.values.len() != 1) {
        return Err(SweepError::Input(format!(
            "{}: one value per setting here ({} given); a list of values is a sweep",
            s.arg(),
            s.values.len()
        )));
    }
    let plan = Plan::new(problem, parsed, false)?;
    std::fs::create_dir_all(dir).map_err(internal(format!("creating {}", dir.display())))?;
    let dir = absolute(dir);
    let (file, mfile) = (dir.join("problem.yaml"), dir.join("problem.model.yaml"));
    let (text, model) = plan.point_yaml(0, &mfile)?;
    let write = |f: &Path, t: &str| {
        atomic_write(f, t.as_bytes()).map_err(internal(format!("writing {}", f.display())))
    };
    if let Some(m) = model {
        write(&mfile, &m)?;
    }
    write(&file, &text)?;
    Ok(file)
}

/// The model file named by a problem tree, resolved against the problem file's directory.
fn model_file(tree: &Value, problem: &Path) -> Option<PathBuf> {
    let f = tree.get("model")?.get("file")?.as_str()?;
    Some(problem.parent().unwrap_or(Path::new("/")).join(f))
}

/// The problem file of point `i` in sweep directory `dir`.
pub fn point_problem(dir: &Path, i: usize) -> PathBuf {
    dir.join("problems").join(format!("{i}.yaml"))
}

/// The result directory of point `i`.
pub fn point_dir(dir: &Path, i: usize) -> PathBuf {
    dir.join("points").join(i.to_string())
}

/// True when point `i` is finished (its directory exists with `summary.json` and `point.json`).
pub fn is_finished(dir: &Path, i: usize) -> bool {
    let d = point_dir(dir, i);
    d.join("summary.json").is_file() && d.join("point.json").is_file()
}

/// The plan of a sweep in its directory (what `ocp report DIR` looks for).
pub const SWEEP_FILE: &str = "sweep.json";

/// Reads `DIR/sweep.json`.
pub fn read_plan(dir: &Path) -> Result<Plan, SweepError> {
    let f = dir.join(SWEEP_FILE);
    let text = std::fs::read_to_string(&f).map_err(|e| {
        SweepError::Input(format!(
            "{}: cannot read {} (not a sweep directory?): {e}",
            dir.display(),
            SWEEP_FILE
        ))
    })?;
    serde_json::from_str(&text).map_err(|e| SweepError::Input(format!("{}: {e}", f.display())))
}

/// Writes every point's problem file into `DIR/problems/` and validates each with
/// [`driver::load`]; checks that an existing sweep in `dir` is the same sweep (and refuses to
/// continue one without `resume`). Nothing is solved. On an invalid point, the files written
/// are removed and the error names the offending `--set`.
pub fn prepare(plan: &Plan, dir: &Path, resume: bool) -> Result<(), SweepError> {
    let existing = dir.join(SWEEP_FILE);
    if existing.exists() {
        if !resume {
            return Err(SweepError::Input(format!(
                "{} already holds a sweep: pass --resume to continue it, or choose another -o",
                dir.display()
            )));
        }
        let old = read_plan(dir)?;
        if old.settings != plan.settings || old.zip != plan.zip || old.name != plan.name {
            return Err(SweepError::Input(format!(
                "{} holds a different sweep ({}); --resume needs the same problem and --set arguments",
                dir.display(),
                old.settings.iter().map(|s| format!("--set {}", s.arg())).collect::<Vec<_>>().join(" ")
            )));
        }
    } else if dir.join("points").exists() {
        return Err(SweepError::Input(format!(
            "{} has a points/ directory but no {SWEEP_FILE}; choose another -o",
            dir.display()
        )));
    }
    let created_dir = !dir.exists();
    let pdir = dir.join("problems");
    let created_pdir = !pdir.exists();
    std::fs::create_dir_all(&pdir).map_err(internal(format!("creating {}", pdir.display())))?;
    let pdir = absolute(&pdir);
    let cleanup = |written: &[PathBuf]| {
        for f in written {
            let _ = std::fs::remove_file(f);
        }
        if created_pdir {
            let _ = std::fs::remove_dir(&pdir);
        }
        if created_dir {
            let _ = std::fs::remove_dir(dir);
        }
    };
    let mut written: Vec<PathBuf> = Vec::new();
    for p in &plan.points {
        let i = p.index;
        let file = pdir.join(format!("{i}.yaml"));
        let mfile = pdir.join(format!("{i}.model.yaml"));
        let (text, model) = match plan.point_yaml(i, &mfile) {
            Ok(t) => t,
            Err(e) => {
                cleanup(&written);
                return Err(e);
            }
        };
        if resume
            && file.exists()
            && std::fs::read_to_string(&file).ok().as_deref() != Some(text.as_str())
        {
            cleanup(&written);
            return Err(SweepError::Input(format!(
                "{}: point {i} differs from the one of the sweep in {} (was the problem or model file edited?); start a new sweep",
                plan.problem.display(),
                dir.display()
            )));
        }
        let mut write = |f: &Path, t: &str| -> Result<(), SweepError> {
            let r =
                atomic_write(f, t.as_bytes()).map_err(internal(format!("writing {}", f.display())));
            if !written.contains(&f.to_path_buf()) {
                written.push(f.to_path_buf());
            }
            r
        };
        if let Err(e) = write(&file, &text).and_then(|_| match &model {
            Some(m) => write(&mfile, m),
            None => Ok(()),
        }) {
            cleanup(&written);
            return Err(e);
        }
        if let Err(e) = driver::load(&file, &Overrides::default()) {
            // the point file is removed: name the field, not the file's line
            let (field, what) = match &e {
                driver::Error::Spec(s) if !s.path.is_empty() => {
                    (s.path.clone(), format!("{}: {}", s.path, s.message))
                }
                _ => (String::new(), e.to_string()),
            };
            let sets: Vec<String> = plan
                .blame(&field)
                .iter()
                .map(|s| format!("--set {}", s.arg()))
                .collect();
            cleanup(&written);
            return Err(SweepError::Input(format!(
                "{}: point {i} ({}) is invalid: {what}",
                sets.join(" "),
                plan.describe(i)
            )));
        }
    }
    let json = serde_json::to_string_pretty(plan).expect("serialisable");
    atomic_write(&existing, json.as_bytes())
        .map_err(internal(format!("writing {}", existing.display())))?;
    Ok(())
}

/// The result of one point, as `points/<index>/point.json` holds it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PointResult {
    /// The point's number.
    pub index: usize,
    /// `path → value` (radians for degrees).
    pub settings: IndexMap<String, f64>,
    /// Ipopt's status of the final attempt (`missing`: not solved yet; `error`: the solve could
    /// not run; `crashed`: the worker process died).
    pub status: String,
    /// The final attempt converged.
    pub converged: bool,
    /// The objective of the final attempt.
    pub objective: Option<f64>,
    /// Ipopt iterations of the final attempt.
    pub iterations: usize,
    /// Ipopt iterations of all attempts.
    pub total_iterations: usize,
    /// Solves run (2 when the first did not converge and was retried from a cold start).
    pub attempts: usize,
    /// Wall time of all attempts (s).
    pub time_s: f64,
    /// The neighbour whose solution was the initial guess of the first attempt.
    pub guess: Option<usize>,
    /// A message for failed points.
    #[serde(default)]
    pub message: String,
}

impl PointResult {
    fn missing(plan: &Plan, i: usize, status: &str, message: String) -> PointResult {
        PointResult {
            index: i,
            settings: plan.settings_of(i),
            status: status.into(),
            converged: false,
            objective: None,
            iterations: 0,
            total_iterations: 0,
            attempts: 0,
            time_s: 0.0,
            guess: None,
            message,
        }
    }
}

/// Reads `points/<i>/point.json` of a finished point.
pub fn read_point(dir: &Path, i: usize) -> Option<PointResult> {
    let text = std::fs::read_to_string(point_dir(dir, i).join("point.json")).ok()?;
    serde_json::from_str(&text).ok()
}

/// Set once a worker starts renaming its result into place: from then on the watchdog lets it
/// finish.
static COMMITTING: AtomicBool = AtomicBool::new(false);

/// The body of a worker process (`ocp sweep-worker`): solves point `index` of the sweep in
/// `dir` (from `guess`, a neighbour's `solution.csv`, if given), retries once from a cold start
/// if it did not converge, and moves the result into `points/<index>/`. With `watch_stdin`, a
/// thread exits the process as soon as stdin closes (the sweep that started it died), unless
/// the result is already being moved into place. Returns `Ok(None)` when interrupted (nothing
/// is kept).
pub fn worker_main(
    dir: &Path,
    index: usize,
    guess: Option<(usize, PathBuf)>,
    watch_stdin: bool,
) -> Result<Option<PointResult>, SweepError> {
    if watch_stdin {
        std::thread::spawn(|| {
            let mut buf = [0u8; 64];
            let mut stdin = std::io::stdin();
            loop {
                match stdin.read(&mut buf) {
                    Ok(0) | Err(_) => break,
                    Ok(_) => {}
                }
            }
            if !COMMITTING.load(Ordering::SeqCst) {
                std::process::exit(137);
            }
        });
    }
    let plan = read_plan(dir)?;
    if index >= plan.points.len() {
        return Err(SweepError::Input(format!(
            "the sweep in {} has {} points; there is no point {index}",
            dir.display(),
            plan.points.len()
        )));
    }
    let problem = point_problem(dir, index);
    let points = dir.join("points");
    std::fs::create_dir_all(&points).map_err(internal(format!("creating {}", points.display())))?;
    let tmp = points.join(format!(".tmp-{index}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    std::fs::create_dir_all(&tmp).map_err(internal(format!("creating {}", tmp.display())))?;
    std::fs::copy(&problem, tmp.join("problem.yaml"))
        .map_err(internal(format!("copying {}", problem.display())))?;
    let interrupted = || crate::nlp::interrupt_flag().load(Ordering::SeqCst);
    let t = Instant::now();
    let mut attempts = 0;
    let mut total_iterations = 0;
    let mut outcome = None;
    let starts: Vec<Option<&PathBuf>> = match &guess {
        Some((_, g)) => vec![Some(g), None],
        None => vec![None, None],
    };
    for g in starts {
        let o = Overrides {
            guess: g.cloned(),
            ..Overrides::default()
        };
        attempts += 1;
        let r = driver::solve_file(&problem, &o);
        if interrupted() {
            let _ = std::fs::remove_dir_all(&tmp);
            return Ok(None);
        }
        let ok = match &r {
            Ok((_, sol)) => {
                total_iterations += sol.iterations;
                sol.status.is_success()
            }
            Err(_) => false,
        };
        outcome = Some(r);
        if ok {
            break;
        }
    }
    let mut res = PointResult::missing(&plan, index, "error", String::new());
    res.attempts = attempts;
    res.total_iterations = total_iterations;
    res.guess = guess.as_ref().map(|g| g.0);
    match outcome.expect("one attempt") {
        Ok((_, sol)) => {
            crate::report::write_solution(&sol, &tmp)
                .map_err(|e| SweepError::Internal(format!("writing {}: {e}", tmp.display())))?;
            res.status = sol.status.to_string();
            res.converged = sol.status.is_success();
            res.objective = sol.objective.is_finite().then_some(sol.objective);
            res.iterations = sol.iterations;
            if !res.converged {
                res.message = sol.message.clone();
            }
        }
        Err(e) => {
            res.message = e.to_string();
            let j = serde_json::json!({"status": "error", "message": res.message});
            atomic_write(&tmp.join("summary.json"), j.to_string().as_bytes())
                .map_err(internal("writing summary.json"))?;
        }
    }
    res.time_s = t.elapsed().as_secs_f64();
    atomic_write(&tmp.join("solves"), format!("{attempts}\n").as_bytes())
        .map_err(internal("writing the solves counter"))?;
    let json = serde_json::to_string_pretty(&res).expect("serialisable");
    atomic_write(&tmp.join("point.json"), json.as_bytes())
        .map_err(internal("writing point.json"))?;
    COMMITTING.store(true, Ordering::SeqCst);
    let dest = point_dir(dir, index);
    if dest.exists() {
        let _ = std::fs::remove_dir_all(&tmp);
        return Err(SweepError::Internal(format!(
            "{} exists already: was the point solved by two sweeps at once?",
            dest.display()
        )));
    }
    std::fs::rename(&tmp, &dest)
        .map_err(internal(format!("moving the result to {}", dest.display())))?;
    // one line per completed point, for auditing (`--resume` must never solve a point twice)
    {
        use std::io::Write as _;
        if let Ok(mut f) = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(dir.join("completed.log"))
        {
            let _ = f.write_all(format!("{index}\n").as_bytes());
        }
    }
    Ok(Some(res))
}

/// How to run a sweep.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Worker processes at once.
    pub jobs: usize,
    /// Skip finished points of an earlier run in the same directory.
    pub resume: bool,
    /// Solve only the points with `index % n == i - 1` (`(i, n)`, 1-based).
    pub shard: Option<(usize, usize)>,
    /// Start each point from the nearest finished neighbour's solution.
    pub warm_start: bool,
    /// The executable that runs `sweep-worker DIR INDEX [--guess-from K --guess FILE]`.
    pub worker: PathBuf,
    /// Arguments before `sweep-worker` (`-m ocp._worker` when the worker is Python).
    pub worker_args: Vec<std::ffi::OsString>,
    /// Show a progress bar on stderr.
    pub progress: bool,
}

/// What a sweep did.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// The problem's name.
    pub problem: String,
    /// The problem file.
    pub file: PathBuf,
    /// Pairs instead of a grid.
    pub zip: bool,
    /// The grid's shape.
    pub shape: Vec<usize>,
    /// `i/n` of a sharded run.
    pub shard: Option<String>,
    /// The settings.
    pub settings: Vec<Setting>,
    /// One row per point (of the shard).
    pub points: Vec<PointResult>,
    /// Points solved by this run (not resumed or merged).
    pub solved_now: usize,
    /// Converged points.
    pub converged: usize,
    /// Points that did not converge, could not run or are missing.
    pub failed: usize,
    /// True when the run was interrupted.
    pub interrupted: bool,
}

impl Summary {
    /// True when every point converged.
    pub fn all_converged(&self) -> bool {
        self.failed == 0 && !self.interrupted
    }
}

fn in_shard(i: usize, shard: Option<(usize, usize)>) -> bool {
    shard.is_none_or(|(k, n)| i % n == k - 1)
}

/// Parses `I/N` (1 ≤ I ≤ N).
pub fn parse_shard(s: &str) -> Result<(usize, usize), String> {
    let bad = || format!("--shard {s}: expected I/N with 1 <= I <= N, e.g. 1/4");
    let (a, b) = s.split_once('/').ok_or_else(bad)?;
    let (i, n): (usize, usize) = (
        a.trim().parse().map_err(|_| bad())?,
        b.trim().parse().map_err(|_| bad())?,
    );
    if n == 0 || i == 0 || i > n {
        return Err(bad());
    }
    Ok((i, n))
}

fn nearest_solved(
    plan: &Plan,
    i: usize,
    done: &[Option<PointResult>],
    dir: &Path,
) -> Option<usize> {
    let c = &plan.points[i].coords;
    done.iter()
        .enumerate()
        .filter_map(|(j, r)| r.as_ref().filter(|r| r.converged).map(|_| j))
        .filter(|&j| point_dir(dir, j).join("solution.csv").is_file())
        .min_by_key(|&j| {
            let d: usize = plan.points[j]
                .coords
                .iter()
                .zip(c)
                .map(|(a, b)| a.abs_diff(*b))
                .sum();
            (d, j)
        })
}

/// Whether the user interrupted the sweep (Ctrl-C).
fn interrupted() -> bool {
    crate::nlp::interrupt_flag().load(Ordering::SeqCst)
}

/// Creates `DIR/points/` and removes the leftovers of workers killed mid-solve; returns the
/// points directory.
fn prepare_points_dir(dir: &Path) -> Result<PathBuf, SweepError> {
    let points_dir = dir.join("points");
    std::fs::create_dir_all(&points_dir)
        .map_err(internal(format!("creating {}", points_dir.display())))?;
    // leftovers of workers killed mid-solve
    if let Ok(rd) = std::fs::read_dir(&points_dir) {
        for e in rd.flatten() {
            if e.file_name().to_string_lossy().starts_with(".tmp-") {
                let _ = std::fs::remove_dir_all(e.path());
            }
        }
    }
    Ok(points_dir)
}

/// The points of this shard: the results of those already finished (read back; an error
/// unless `--resume`), and the indices of the rest, to solve.
type Pending = (Vec<Option<PointResult>>, std::collections::VecDeque<usize>);

/// Splits the points of this shard into finished and to solve (see [`Pending`]).
fn pending_points(plan: &Plan, dir: &Path, opts: &RunOptions) -> Result<Pending, SweepError> {
    let n = plan.points.len();
    let mut done: Vec<Option<PointResult>> = vec![None; n];
    let mut todo = std::collections::VecDeque::new();
    for p in &plan.points {
        let i = p.index;
        if !in_shard(i, opts.shard) {
            continue;
        }
        if is_finished(dir, i) {
            if !opts.resume {
                return Err(SweepError::Input(format!(
                    "{} exists: pass --resume to keep finished points",
                    point_dir(dir, i).display()
                )));
            }
            done[i] = read_point(dir, i);
            if done[i].is_none() {
                return Err(SweepError::Internal(format!(
                    "{}: unreadable point.json",
                    point_dir(dir, i).display()
                )));
            }
        } else {
            todo.push_back(i);
        }
    }
    Ok((done, todo))
}

/// The progress bar of `total` points on stderr (hidden without `show` or points).
fn progress_bar(show: bool, total: usize) -> indicatif::ProgressBar {
    if show && total > 0 {
        let b = indicatif::ProgressBar::new(total as u64).with_style(
            indicatif::ProgressStyle::with_template(
                "{bar:30} {pos}/{len} points  {elapsed} elapsed, ETA {eta}  {msg}",
            )
            .expect("template"),
        );
        b.set_draw_target(indicatif::ProgressDrawTarget::stderr());
        b
    } else {
        indicatif::ProgressBar::hidden()
    }
}

/// What the threads of [`run`] share: the points left, the results, and the first error.
struct RunState {
    todo: std::collections::VecDeque<usize>,
    done: Vec<Option<PointResult>>,
    failed_now: Vec<(usize, String)>,
    solved_now: usize,
    error: Option<SweepError>,
}

/// Where a sweep run keeps its points and logs, with its plan and options.
struct RunDirs<'a> {
    plan: &'a Plan,
    opts: &'a RunOptions,
    dir: &'a Path,
    points_dir: &'a Path,
    logs: &'a Path,
}

/// Starts the worker process of point `i` (warm-started from point `guess`), its stderr
/// into `log`.
fn spawn_worker(
    rd: &RunDirs,
    i: usize,
    guess: Option<usize>,
    log: &Path,
) -> std::io::Result<std::process::Child> {
    std::fs::File::create(log).and_then(|f| {
        let mut c = Command::new(&rd.opts.worker);
        c.args(&rd.opts.worker_args)
            .arg("sweep-worker")
            .arg(rd.dir)
            .arg(i.to_string());
        if let Some(g) = guess {
            c.arg("--guess-from")
                .arg(g.to_string())
                .arg("--guess")
                .arg(point_dir(rd.dir, g).join("solution.csv"));
        }
        c.stdin(Stdio::piped())
            .stdout(Stdio::null())
            .stderr(Stdio::from(f))
            .spawn()
    })
}

/// Waits for the worker of point `i`: its exit status (None if unknown), or None on an
/// interrupt, after killing it and removing its partial result.
fn wait_worker(
    child: &mut std::process::Child,
    points_dir: &Path,
    i: usize,
) -> Option<Option<std::process::ExitStatus>> {
    // stdin stays open while we wait: the worker exits if we die
    loop {
        match child.try_wait() {
            Ok(Some(s)) => return Some(Some(s)),
            Ok(None) => {}
            Err(_) => return Some(None),
        }
        if interrupted() {
            // the point in flight is lost, finished ones are safe (a result is
            // renamed into place in one step)
            let _ = child.kill();
            let _ = child.wait();
            let tmp = points_dir.join(format!(".tmp-{i}-{}", child.id()));
            let _ = std::fs::remove_dir_all(tmp);
            return None;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Why a worker left no result: its exit status, its log and the log's last three lines.
fn crash_message(status: Option<std::process::ExitStatus>, log: &Path, log_text: &str) -> String {
    let tail: String = log_text
        .lines()
        .rev()
        .take(3)
        .collect::<Vec<_>>()
        .into_iter()
        .rev()
        .collect::<Vec<_>>()
        .join(" | ");
    format!(
        "the worker exited with {} without a result (log {}){}",
        status
            .map(|s| s.to_string())
            .unwrap_or_else(|| "an unknown status".into()),
        log.display(),
        if tail.is_empty() {
            String::new()
        } else {
            format!(": {tail}")
        }
    )
}

/// Records the outcome of point `i`'s worker: its `result`, or a crash (with `status` and the
/// worker's log); an empty log is removed.
fn record_point(
    st: &mut RunState,
    plan: &Plan,
    i: usize,
    result: Option<PointResult>,
    status: Option<std::process::ExitStatus>,
    log: &Path,
    log_text: &str,
) {
    match result {
        Some(r) => {
            if !r.converged {
                st.failed_now
                    .push((i, format!("{} ({})", r.status, r.message)));
            }
            st.done[i] = Some(r);
            st.solved_now += 1;
            if log_text.trim().is_empty() {
                let _ = std::fs::remove_file(log);
            }
        }
        None => {
            let msg = crash_message(status, log, log_text);
            st.failed_now.push((i, msg.clone()));
            st.done[i] = Some(PointResult::missing(plan, i, "crashed", msg));
        }
    }
}

/// One thread of [`run`]: takes points off the list and solves each in a worker process
/// until none is left, the user interrupts, or a worker cannot be started.
fn worker_thread(rd: &RunDirs, state: &Mutex<RunState>, bar: &indicatif::ProgressBar) {
    loop {
        let (i, guess) = {
            let mut st = state.lock().expect("lock");
            if interrupted() || st.error.is_some() {
                return;
            }
            let Some(i) = st.todo.pop_front() else { return };
            let g = if rd.opts.warm_start {
                nearest_solved(rd.plan, i, &st.done, rd.dir)
            } else {
                None
            };
            (i, g)
        };
        let log = rd.logs.join(format!("{i}.log"));
        let mut child = match spawn_worker(rd, i, guess, &log) {
            Ok(c) => c,
            Err(e) => {
                state.lock().expect("lock").error = Some(SweepError::Internal(format!(
                    "starting the worker {}: {e}",
                    rd.opts.worker.display()
                )));
                return;
            }
        };
        let Some(status) = wait_worker(&mut child, rd.points_dir, i) else {
            return;
        };
        let log_text = std::fs::read_to_string(&log).unwrap_or_default();
        let result = read_point(rd.dir, i).filter(|_| is_finished(rd.dir, i));
        let mut st = state.lock().expect("lock");
        record_point(&mut st, rd.plan, i, result, status, &log, &log_text);
        bar.inc(1);
        let failed = st.failed_now.len();
        if failed > 0 {
            bar.set_message(format!("{failed} failed"));
        }
    }
}

/// Solves the points of a prepared sweep (see [`prepare`]) in worker processes and writes the
/// summary and its plot.
pub fn run(plan: &Plan, dir: &Path, opts: &RunOptions) -> Result<Summary, SweepError> {
    let dir = absolute(dir);
    // a directory in use, a file or an unwritable place: the user's to fix, before any solve
    let _lock = crate::io::lock_dir(&dir).map_err(|e| SweepError::Input(e.to_string()))?;
    let points_dir = prepare_points_dir(&dir)?;
    let (done, todo) = pending_points(plan, &dir, opts)?;
    let logs = dir.join("logs");
    std::fs::create_dir_all(&logs).map_err(internal(format!("creating {}", logs.display())))?;
    let total_todo = todo.len();
    let bar = progress_bar(opts.progress, total_todo);
    let state = Arc::new(Mutex::new(RunState {
        todo,
        done,
        failed_now: Vec::new(),
        solved_now: 0,
        error: None,
    }));
    let rd = RunDirs {
        plan,
        opts,
        dir: &dir,
        points_dir: &points_dir,
        logs: &logs,
    };
    let jobs = opts.jobs.max(1).min(total_todo.max(1));
    std::thread::scope(|scope| {
        for _ in 0..jobs {
            scope.spawn(|| worker_thread(&rd, &state, &bar));
        }
    });
    bar.finish_and_clear();
    let _ = std::fs::remove_dir(&logs); // only if empty
    let st = Arc::try_unwrap(state)
        .map_err(|_| SweepError::Internal("worker threads still running".into()))?
        .into_inner()
        .expect("lock");
    if let Some(e) = st.error {
        return Err(e);
    }
    let was_interrupted = interrupted();
    let rows: Vec<PointResult> = plan
        .points
        .iter()
        .filter(|p| in_shard(p.index, opts.shard))
        .map(|p| {
            st.done[p.index].clone().unwrap_or_else(|| {
                PointResult::missing(plan, p.index, "missing", "not solved (interrupted)".into())
            })
        })
        .collect();
    let summary = make_summary(
        plan,
        rows,
        opts.shard.map(|(i, n)| format!("{i}/{n}")),
        st.solved_now,
        was_interrupted,
    );
    write_summary(&summary, &dir)?;
    Ok(summary)
}

fn make_summary(
    plan: &Plan,
    points: Vec<PointResult>,
    shard: Option<String>,
    solved_now: usize,
    interrupted: bool,
) -> Summary {
    let converged = points.iter().filter(|p| p.converged).count();
    Summary {
        problem: plan.name.clone(),
        file: plan.problem.clone(),
        zip: plan.zip,
        shape: plan.shape(),
        shard,
        settings: plan.settings.clone(),
        failed: points.len() - converged,
        points,
        solved_now,
        converged,
        interrupted,
    }
}

fn csv_num(v: Option<f64>) -> String {
    match v {
        Some(v) if v.is_finite() => format!("{v}"),
        _ => String::new(),
    }
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// Writes `summary.csv`, `summary.json`, `objective.svg` and `report.html` into `dir`.
pub fn write_summary(s: &Summary, dir: &Path) -> Result<(), SweepError> {
    std::fs::create_dir_all(dir).map_err(internal(format!("creating {}", dir.display())))?;
    let mut csv = String::from("index");
    for set in &s.settings {
        csv.push(',');
        csv.push_str(&csv_field(&set.path));
    }
    csv.push_str(
        ",status,converged,objective,iterations,total_iterations,attempts,time_s,guess,message\n",
    );
    for p in &s.points {
        let _ = write!(csv, "{}", p.index);
        for set in &s.settings {
            let _ = write!(csv, ",{}", csv_num(p.settings.get(&set.path).copied()));
        }
        let _ = writeln!(
            csv,
            ",{},{},{},{},{},{},{:.3},{},{}",
            p.status,
            p.converged,
            csv_num(p.objective),
            p.iterations,
            p.total_iterations,
            p.attempts,
            p.time_s,
            p.guess.map(|g| g.to_string()).unwrap_or_default(),
            csv_field(&p.message)
        );
    }
    let f = dir.join("summary.csv");
    atomic_write(&f, csv.as_bytes()).map_err(internal(format!("writing {}", f.display())))?;
    let f = dir.join("summary.json");
    let json = serde_json::to_string_pretty(s).expect("serialisable");
    atomic_write(&f, json.as_bytes()).map_err(internal(format!("writing {}", f.display())))?;
    let f = dir.join("objective.svg");
    atomic_write(&f, summary_svg(s).as_bytes())
        .map_err(internal(format!("writing {}", f.display())))?;
    report::write_sweep(s, dir).map_err(internal(format!(
        "writing {}",
        dir.join("report.html").display()
    )))?;
    Ok(())
}

/// The plot of a sweep: objective against the parameter (one setting that varies, or `zip`),
/// a heat map (two settings that vary), or objective against the point index (more).
pub fn summary_svg(s: &Summary) -> String {
    let obj = |p: &PointResult| {
        if p.converged {
            p.objective.unwrap_or(f64::NAN)
        } else {
            f64::NAN
        }
    };
    let coords = |p: &PointResult, k: usize| -> usize {
        let set = &s.settings[k];
        let v = p.settings.get(&set.path).copied().unwrap_or(f64::NAN);
        set.values.iter().position(|&x| x == v).unwrap_or(0)
    };
    let varying: Vec<usize> = (0..s.settings.len())
        .filter(|&k| s.settings[k].values.len() > 1)
        .collect();
    let title = format!(
        "{}: objective over {} point{}{}",
        s.problem,
        s.points.len(),
        if s.points.len() == 1 { "" } else { "s" },
        s.shard
            .as_ref()
            .map(|x| format!(" (shard {x})"))
            .unwrap_or_default()
    );
    if !s.zip && varying.len() == 2 {
        let (ky, kx) = (varying[0], varying[1]);
        let (sy, sx) = (&s.settings[ky], &s.settings[kx]);
        let mut z = vec![vec![f64::NAN; sx.values.len()]; sy.values.len()];
        let mut have = vec![vec![false; sx.values.len()]; sy.values.len()];
        for p in &s.points {
            let (r, c) = (coords(p, ky), coords(p, kx));
            z[r][c] = obj(p);
            have[r][c] = p.status != "missing";
        }
        let label = |set: &Setting| -> Vec<String> {
            (0..set.values.len())
                .map(|k| {
                    if set.deg {
                        format!("{}°", trim_num(set.display(k)))
                    } else {
                        trim_num(set.values[k])
                    }
                })
                .collect()
        };
        return heatmap_svg(&HeatMap {
            title,
            x_label: sx.axis_label(),
            y_label: sy.axis_label(),
            x_ticks: label(sx),
            y_ticks: label(sy),
            z,
            present: have,
            z_label: "objective".into(),
        });
    }
    let (x_label, xs): (String, Vec<f64>) = if s.zip || varying.len() == 1 {
        let k = if s.zip { 0 } else { varying[0] };
        let set = &s.settings[k];
        (
            set.axis_label(),
            s.points.iter().map(|p| set.display(coords(p, k))).collect(),
        )
    } else {
        (
            "point".into(),
            s.points.iter().map(|p| p.index as f64).collect(),
        )
    };
    let mut order: Vec<usize> = (0..xs.len()).collect();
    order.sort_by(|&a, &b| xs[a].total_cmp(&xs[b]));
    let mut plot = Plot::new(title, x_label, "objective");
    plot.series.push(Series::new(
        "objective",
        order.iter().map(|&k| xs[k]).collect(),
        order.iter().map(|&k| obj(&s.points[k])).collect(),
    ));
    plot.to_svg()
}

fn trim_num(v: f64) -> String {
    let s = format!("{v:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".into()
    } else {
        s.into()
    }
}

/// A heat map: `z[row][column]`, rows along y (first row at the bottom), columns along x.
#[derive(Debug, Clone, PartialEq)]
pub struct HeatMap {
    /// Title.
    pub title: String,
    /// x axis label.
    pub x_label: String,
    /// y axis label.
    pub y_label: String,
    /// Labels of the columns.
    pub x_ticks: Vec<String>,
    /// Labels of the rows.
    pub y_ticks: Vec<String>,
    /// Values; NaN cells are drawn grey with a cross.
    pub z: Vec<Vec<f64>>,
    /// False for cells without a result (drawn white, "missing").
    pub present: Vec<Vec<bool>>,
    /// Label of the colour bar.
    pub z_label: String,
}

/// Viridis, sampled at 9 points and interpolated linearly.
fn viridis(t: f64) -> (u8, u8, u8) {
    const C: [(f64, f64, f64); 9] = [
        (68.0, 1.0, 84.0),
        (71.0, 44.0, 122.0),
        (59.0, 81.0, 139.0),
        (44.0, 113.0, 142.0),
        (33.0, 144.0, 141.0),
        (39.0, 173.0, 129.0),
        (92.0, 200.0, 99.0),
        (170.0, 220.0, 50.0),
        (253.0, 231.0, 37.0),
    ];
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = t * (C.len() - 1) as f64;
    let k = (x.floor() as usize).min(C.len() - 2);
    let f = x - k as f64;
    let mix = |a: f64, b: f64| (a + (b - a) * f).round() as u8;
    (
        mix(C[k].0, C[k + 1].0),
        mix(C[k].1, C[k + 1].1),
        mix(C[k].2, C[k + 1].2),
    )
}

fn fmt_value(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if v.abs() >= 1e-3 && v.abs() < 1e5 {
        let digits = (3 - v.abs().log10().floor() as i32).max(0) as usize;
        format!("{v:.digits$}")
    } else {
        format!("{v:.3e}")
    }
}

/// Renders a heat map as a standalone SVG of [`crate::plot::WIDTH`] × [`crate::plot::HEIGHT`]
/// pixels, with the value written in every cell (when the cells are large enough) and a colour
/// bar.
pub fn heatmap_svg(h: &HeatMap) -> String {
    let (w, ht) = (crate::plot::WIDTH, crate::plot::HEIGHT);
    let (left, right, top, bottom) = (120.0, 630.0, 62.0, ht - 70.0);
    let rows = h.z.len().max(1);
    let cols = h.z.first().map_or(1, |r| r.len()).max(1);
    let (cw, ch) = ((right - left) / cols as f64, (bottom - top) / rows as f64);
    let finite: Vec<f64> =
        h.z.iter()
            .flatten()
            .copied()
            .filter(|v| v.is_finite())
            .collect();
    let lo = finite.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = finite.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let t_of = |v: f64| if hi > lo { (v - lo) / (hi - lo) } else { 0.5 };
    let mut o = String::new();
    let _ = writeln!(
        o,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{ht}" viewBox="0 0 {w} {ht}" font-family="sans-serif">"#
    );
    let _ = writeln!(
        o,
        r##"<rect x="0" y="0" width="{w}" height="{ht}" fill="#ffffff"/>"##
    );
    let _ = writeln!(
        o,
        r##"<text x="{}" y="32" font-size="17" text-anchor="middle" fill="#222222">{}</text>"##,
        (left + right) / 2.0,
        esc(&h.title)
    );
    let show_text = cw >= 44.0 && ch >= 18.0;
    for (r, row) in h.z.iter().enumerate() {
        for (c, &v) in row.iter().enumerate() {
            let x = left + c as f64 * cw;
            let y = bottom - (r + 1) as f64 * ch;
            let present = h
                .present
                .get(r)
                .and_then(|p| p.get(c))
                .copied()
                .unwrap_or(true);
            let fill = if v.is_finite() {
                let (a, b, cc) = viridis(t_of(v));
                format!("#{a:02x}{b:02x}{cc:02x}")
            } else if present {
                "#bbbbbb".into()
            } else {
                "#ffffff".into()
            };
            let tip = format!(
                "{} = {}, {} = {}: {}",
                h.y_label,
                h.y_ticks.get(r).map(String::as_str).unwrap_or(""),
                h.x_label,
                h.x_ticks.get(c).map(String::as_str).unwrap_or(""),
                if v.is_finite() {
                    fmt_value(v)
                } else if present {
                    "failed".into()
                } else {
                    "missing".into()
                }
            );
            let _ = writeln!(
                o,
                r##"<rect class="cell" x="{x:.2}" y="{y:.2}" width="{cw:.2}" height="{ch:.2}" fill="{fill}" stroke="#ffffff" stroke-width="1"><title>{}</title></rect>"##,
                esc(&tip)
            );
            if show_text {
                let (tx, ty) = (x + cw / 2.0, y + ch / 2.0 + 4.0);
                let (text, color) = if v.is_finite() {
                    (
                        fmt_value(v),
                        if t_of(v) > 0.6 { "#000000" } else { "#ffffff" },
                    )
                } else if present {
                    ("×".to_string(), "#444444")
                } else {
                    ("missing".to_string(), "#888888")
                };
                let _ = writeln!(
                    o,
                    r#"<text x="{tx:.2}" y="{ty:.2}" font-size="12" text-anchor="middle" fill="{color}">{}</text>"#,
                    esc(&text)
                );
            }
        }
    }
    let _ = writeln!(
        o,
        r##"<rect x="{left}" y="{top}" width="{}" height="{}" fill="none" stroke="#444444"/>"##,
        right - left,
        bottom - top
    );
    let step = |n: usize, room: f64| ((n as f64 * 40.0 / room).ceil() as usize).max(1);
    let sx = step(cols, right - left);
    for (c, t) in h.x_ticks.iter().enumerate().step_by(sx) {
        let _ = writeln!(
            o,
            r##"<text x="{:.2}" y="{:.2}" font-size="12" text-anchor="middle" fill="#333333">{}</text>"##,
            left + (c as f64 + 0.5) * cw,
            bottom + 18.0,
            esc(t)
        );
    }
    let sy = step(rows, (bottom - top) * 0.5);
    for (r, t) in h.y_ticks.iter().enumerate().step_by(sy) {
        let _ = writeln!(
            o,
            r##"<text x="{:.2}" y="{:.2}" font-size="12" text-anchor="end" fill="#333333">{}</text>"##,
            left - 8.0,
            bottom - (r as f64 + 0.5) * ch + 4.0,
            esc(t)
        );
    }
    let _ = writeln!(
        o,
        r##"<text x="{:.2}" y="{:.2}" font-size="13" text-anchor="middle" fill="#222222">{}</text>"##,
        (left + right) / 2.0,
        bottom + 44.0,
        esc(&h.x_label)
    );
    let _ = writeln!(
        o,
        r##"<text x="0" y="0" font-size="13" text-anchor="middle" fill="#222222" transform="translate(30 {:.2}) rotate(-90)">{}</text>"##,
        (top + bottom) / 2.0,
        esc(&h.y_label)
    );
    // colour bar
    let (bx, bw) = (right + 40.0, 18.0);
    let n = 40;
    for k in 0..n {
        let t0 = k as f64 / n as f64;
        let (a, b, c) = viridis(t0 + 0.5 / n as f64);
        let y = bottom - (k + 1) as f64 * (bottom - top) / n as f64;
        let _ = writeln!(
            o,
            r##"<rect x="{bx}" y="{y:.2}" width="{bw}" height="{:.2}" fill="#{a:02x}{b:02x}{c:02x}"/>"##,
            (bottom - top) / n as f64 + 0.5
        );
    }
    let _ = writeln!(
        o,
        r##"<rect x="{bx}" y="{top}" width="{bw}" height="{}" fill="none" stroke="#444444"/>"##,
        bottom - top
    );
    if lo.is_finite() {
        let ticks: Vec<f64> = if hi > lo {
            crate::plot::nice_ticks(lo, hi, 5)
                .into_iter()
                .filter(|t| *t >= lo - 1e-12 * hi.abs() && *t <= hi + 1e-12 * hi.abs())
                .collect()
        } else {
            vec![lo]
        };
        for t in ticks {
            let y = bottom - t_of(t) * (bottom - top);
            let _ = writeln!(
                o,
                r##"<line x1="{}" y1="{y:.2}" x2="{}" y2="{y:.2}" stroke="#444444"/><text x="{}" y="{:.2}" font-size="12" fill="#333333">{}</text>"##,
                bx + bw,
                bx + bw + 4.0,
                bx + bw + 7.0,
                y + 4.0,
                esc(&trim_num(t))
            );
        }
    }
    let _ = writeln!(
        o,
        r##"<text x="{}" y="{}" font-size="13" text-anchor="middle" fill="#222222">{}</text>"##,
        bx + bw / 2.0,
        top - 10.0,
        esc(&h.z_label)
    );
    o.push_str("</svg>\n");
    o
}

/// Joins the result directories of the shards of one sweep (or of any runs of the same sweep)
/// into one summary in `out`. A point found in several directories is taken from the first.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<Summary, SweepError> {
    let Some(first) = dirs.first() else {
        return Err(SweepError::Input(
            "merge needs at least one sweep directory".into(),
        ));
    };
    let plan = read_plan(first)?;
    let mut plans = vec![plan.clone()];
    for d in &dirs[1..] {
        let p = read_plan(d)?;
        if p.settings != plan.settings || p.zip != plan.zip || p.name != plan.name {
            return Err(SweepError::Input(format!(
                "{} and {} hold different sweeps",
                first.display(),
                d.display()
            )));
        }
        plans.push(p);
    }
    let rows: Vec<PointResult> = plan
        .points
        .iter()
        .map(|p| {
            dirs.iter()
                .find(|d| is_finished(d, p.index))
                .and_then(|d| read_point(d, p.index))
                .unwrap_or_else(|| {
                    PointResult::missing(
                        &plan,
                        p.index,
                        "missing",
                        "in none of the directories".into(),
                    )
                })
        })
        .collect();
    let summary = make_summary(&plan, rows, None, 0, false);
    write_summary(&summary, out)?;
    let f = out.join(SWEEP_FILE);
    if !f.exists() {
        let json = serde_json::to_string_pretty(&plan).expect("serialisable");
        atomic_write(&f, json.as_bytes()).map_err(internal(format!("writing {}", f.display())))?;
    }
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values() {
        let (v, l, d) = parse_values("0.8:1.2:0.1").unwrap();
        assert_eq!(v, vec![0.8, 0.9, 1.0, 1.1, 1.2]);
        assert_eq!(l[2], "1");
        assert!(!d);
        let (v, _, d) = parse_values("30deg,35deg").unwrap();
        assert!(d);
        assert!((v[0] - std::f64::consts::PI / 6.0).abs() < 1e-15);
        let (v, _, d) = parse_values("30:40:5deg").unwrap();
        assert!(d && v.len() == 3);
        assert!(parse_values("1:0:1").is_err());
        assert!(parse_values("1,,2").is_err());
        assert!(parse_values("abc").is_err());
        assert!(parse_values("").is_err());
    }

    #[test]
    fn paths() {
        assert_eq!(
            parse_path("phases[0].states.q1.final").unwrap(),
            vec![
                Seg::Key("phases".into()),
                Seg::Index(0),
                Seg::Key("states".into()),
                Seg::Key("q1".into()),
                Seg::Key("final".into())
            ]
        );
        assert!(parse_path("a..b").is_err());
        assert!(parse_path("a[0").is_err());
        assert!(parse_path("a]").is_err());
        let mut v: Value = serde_yaml::from_str(
            "phases:\n  - name: down\n    states:\n      - {name: q1, final: 1}\n  - tf: 2\n",
        )
        .unwrap();
        let mut done = String::new();
        walk(
            &mut v,
            &parse_path("phases.down.states.q1.final").unwrap(),
            &mut done,
            Create::No,
        )
        .unwrap();
        assert_eq!(done, "phases[0].states[0].final");
        let mut done = String::new();
        walk(
            &mut v,
            &parse_path("phases.p2.tf").unwrap(),
            &mut done,
            Create::No,
        )
        .unwrap();
        assert_eq!(done, "phases[1].tf");
        let mut done = String::new();
        let e = walk(
            &mut v,
            &parse_path("phases.up.tf").unwrap(),
            &mut done,
            Create::No,
        )
        .unwrap_err();
        assert!(e.contains("no item named `up`"), "{e}");
    }

    #[test]
    fn shards() {
        assert_eq!(parse_shard("2/3").unwrap(), (2, 3));
        assert!(parse_shard("0/3").is_err());
        assert!(parse_shard("4/3").is_err());
        assert!(in_shard(4, Some((2, 3))) && !in_shard(4, Some((1, 3))));
    }

    #[test]
    fn heatmap_renders() {
        let svg = heatmap_svg(&HeatMap {
            title: "t".into(),
            x_label: "x".into(),
            y_label: "y".into(),
            x_ticks: vec!["1".into(), "2".into()],
            y_ticks: vec!["a".into(), "b".into()],
            z: vec![vec![1.0, 2.0], vec![f64::NAN, 4.0]],
            present: vec![vec![true, true], vec![true, true]],
            z_label: "J".into(),
        });
        assert!(svg.starts_with("<svg") && svg.ends_with("</svg>\n"));
        assert_eq!(svg.matches("class=\"cell\"").count(), 4);
        assert!(svg.contains('×'));
    }
}
