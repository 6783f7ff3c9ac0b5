//! `tracking` cost terms: the recordings they follow are read, mapped, resampled and filtered
//! ([`crate::motion`]) and registered as hidden data tables `__track<k>` (columns `__t`, every
//! signal, and `<signal>__d`, its derivative); each term becomes a hidden integral
//! `__cost_<name>` of its phases with the integrand Σ ((interp1(__track<k>, signal, t) − v)/s)².

use super::check::{check_name, phase_index};
use super::{Sources, Table, Tracked};
use crate::biomech::Model;
use crate::expr::{self, Resolved, Resolver};
use crate::motion::{self, ColumnMap, Processing, Recording, Signals};
use crate::spec::{
    ControlSpec, CostKind, NumExpr, SpecError, SpecFile, StateSpec, TrackKind, TrackSpec,
    TrackedVar, TrackedVars,
};
use std::collections::HashMap;
use std::path::PathBuf;

/// A tracking term with its processed recording.
pub(super) struct Track {
    /// Index of the cost term.
    pub ci: usize,
    /// Field path of the track spec (`objective.costs[k].track` or `track`).
    pub at: String,
    pub spec: TrackSpec,
    pub path: PathBuf,
    pub rec: Recording,
    pub signals: Signals,
    /// Name of the hidden table.
    pub table: String,
    pub hidden: Table,
    /// The phases the term integrates over.
    pub phases: Vec<usize>,
    pub kind: TrackKind,
}

/// One tracked variable of a term.
pub(super) struct Var {
    pub name: String,
    pub signal: String,
    /// The hidden table's column.
    pub column: String,
    pub scale: f64,
    pub control: bool,
    /// The RMS error above which a solve warns (model units; None: the unit's default).
    pub warn_rms: Option<f64>,
}

/// Loads and processes the recordings of every tracking term.
pub(super) fn load_tracks(
    file: &SpecFile,
    phase_names: &[String],
    sources: &dyn Sources,
) -> Result<Vec<Track>, SpecError> {
    let spec = &file.spec;
    let mut out = Vec::new();
    for (ci, c) in spec.objective.costs.iter().enumerate() {
        let CostKind::Tracking {
            phase, track, kind, ..
        } = &c.kind
        else {
            continue;
        };
        let cp = format!("objective.costs[{ci}]");
        let phases: Vec<usize> = match phase {
            None => (0..phase_names.len()).collect(),
            Some(ph) => match phase_index(phase_names, ph) {
                Some(p) => vec![p],
                None => {
                    return Err(file.error_at(&format!("{cp}.phase"), format!("no phase '{ph}'")))
                }
            },
        };
        let (ts, at) = match (track, &spec.track) {
            (Some(t), _) => (t.clone(), format!("{cp}.track")),
            (None, Some(t)) => (t.clone(), "track".to_string()),
            (None, None) => {
                return Err(file.error_at(
                    &cp,
                    "a tracking term needs a recording: give it a `track`, or give the problem a top-level `track`",
                ))
            }
        };
        if ts.columns.is_empty() {
            return Err(file.error_at(
                &format!("{at}.columns"),
                "map at least one signal to a column",
            ));
        }
        for k in ts.columns.keys() {
            check_name(file, &format!("{at}.columns.{k}"), k)?;
        }
        let path = file.dir.join(&ts.file);
        let located = |e: motion::MotionError| file.error_at(&format!("{at}.file"), e.to_string());
        let rec = if sources.provides(&path) {
            // e.g. a shoulder inverse task: its prescribed (corrected) motion
            sources
                .recording(&path)
                .map_err(|m| file.error_at(&format!("{at}.file"), m))?
        } else {
            motion::read(&path, ts.time.as_deref()).map_err(located)?
        };
        let maps: Vec<ColumnMap> = ts
            .columns
            .iter()
            .map(|(sig, m)| ColumnMap {
                signal: sig.clone(),
                column: m.column.clone(),
                sign: m.sign,
                scale: m.scale,
                offset: m.offset,
                unit: m.unit.clone(),
            })
            .collect();
        let processing = Processing {
            cutoff: ts.filter.then_some(ts.cutoff),
            rate: ts.rate,
            window: ts.window.map(|[a, b]| (a, b)),
        };
        let signals = motion::process(&rec, &maps, &processing).map_err(located)?;
        let table = format!("__track{ci}");
        let mut columns = vec![(
            "__t".to_string(),
            signals.time.iter().map(|t| t + ts.shift).collect(),
        )];
        for (sig, v, d) in &signals.signals {
            columns.push((sig.clone(), v.clone()));
            columns.push((format!("{sig}__d"), d.clone()));
        }
        out.push(Track {
            ci,
            at,
            spec: ts,
            path,
            rec,
            signals,
            table,
            hidden: Table { columns },
            phases,
            kind: *kind,
        });
    }
    Ok(out)
}

/// The phase times that recordings with `timing: true` set, after checking that every tracked
/// phase lies inside its recording's window.
pub(super) fn phase_times(
    file: &SpecFile,
    phase_names: &[String],
    tracks: &[Track],
) -> Result<HashMap<usize, (f64, f64)>, SpecError> {
    let spec = &file.spec;
    let mut times: HashMap<usize, (f64, f64)> = HashMap::new();
    for tr in tracks.iter().filter(|t| t.spec.timing) {
        let (w0, w1) = tr.signals.window;
        let (a, b) = (w0 + tr.spec.shift, w1 + tr.spec.shift);
        let [p] = tr.phases[..] else {
            return Err(file.error_at(
                &format!("{}.timing", tr.at),
                format!(
                    "`timing: true` sets the times of one phase, but objective.costs[{}] tracks {} phases; give the term a `phase`",
                    tr.ci,
                    tr.phases.len()
                ),
            ));
        };
        let ps = &spec.phases[p];
        for (which, v, bnd) in [("t0", a, ps.t0), ("tf", b, ps.tf)] {
            if v < bnd.lo() || v > bnd.hi() {
                return Err(file.error_at(
                    &format!("phases[{p}].{which}"),
                    format!(
                        "the recording sets {which} = {v} (`timing: true`), outside these bounds [{}, {}]; write `{which}: {{}}` to take it from the recording",
                        bnd.lo(),
                        bnd.hi()
                    ),
                ));
            }
        }
        if let Some(&old) = times.get(&p) {
            if old != (a, b) {
                return Err(file.error_at(
                    &format!("{}.timing", tr.at),
                    format!(
                        "recordings with `timing: true` set different times for phase '{}'",
                        phase_names[p]
                    ),
                ));
            }
        }
        times.insert(p, (a, b));
    }
    for tr in tracks {
        for &p in &tr.phases {
            let ps = &spec.phases[p];
            let (t0, tf) = times.get(&p).copied().unwrap_or((ps.t0.lo(), ps.tf.hi()));
            check_covers(file, tr, &phase_names[p], p, t0, tf)?;
        }
    }
    Ok(times)
}

/// The tracked phase [t0, tf] must lie inside the recording's window (in problem time).
fn check_covers(
    file: &SpecFile,
    tr: &Track,
    name: &str,
    p: usize,
    t0: f64,
    tf: f64,
) -> Result<(), SpecError> {
    let (w0, w1) = tr.signals.window;
    let shift = tr.spec.shift;
    let (a, b) = (w0 + shift, w1 + shift);
    let tol = 1e-9 * (1.0 + a.abs().max(b.abs()));
    for (which, v) in [("t0", t0), ("tf", tf)] {
        if !v.is_finite() {
            return Err(file.error_at(
                &format!("phases[{p}].{which}"),
                format!(
                    "phase '{name}' is tracked (objective.costs[{}]), so its {which} needs finite bounds inside the recording ([{a}, {b}] s)",
                    tr.ci
                ),
            ));
        }
    }
    let rec = &tr.rec;
    let whole = (w0, w1) == (rec.time[0], rec.time[rec.time.len() - 1]);
    let what = if whole { "recording" } else { "window" };
    let shifted = |t: f64| {
        if shift == 0.0 {
            String::new()
        } else {
            format!(" (problem time {} s)", t + shift)
        }
    };
    if t0 < a - tol {
        let row = rec
            .time
            .partition_point(|&t| t < w0)
            .min(rec.time.len() - 1);
        let e = rec.error(
            rec.lines[row],
            format!(
                "the {what} starts at t = {w0} s{}, after phase '{name}' starts (t0 = {t0} s)",
                shifted(w0)
            ),
        );
        return Err(file.error_at(&format!("{}.file", tr.at), e.to_string()));
    }
    if tf > b + tol {
        let row = rec.time.partition_point(|&t| t <= w1).saturating_sub(1);
        let e = rec.error(
            rec.lines[row],
            format!(
                "the {what} ends at t = {w1} s{}, before phase '{name}' ends (tf = {tf} s): the recording is shorter than the problem",
                shifted(w1)
            ),
        );
        return Err(file.error_at(&format!("{}.file", tr.at), e.to_string()));
    }
    Ok(())
}

struct Consts<'a>(&'a HashMap<&'a str, f64>);

impl Resolver for Consts<'_> {
    fn ident(&self, name: &str) -> Option<Resolved<'_>> {
        self.0.get(name).map(|&c| Resolved::Constant(c))
    }
}

/// A number or a constant expression.
fn eval_const(
    file: &SpecFile,
    path: &str,
    e: &NumExpr,
    consts: &HashMap<&str, f64>,
) -> Result<f64, SpecError> {
    match e {
        NumExpr::Number(v) => Ok(*v),
        NumExpr::Expr(src) => {
            let ast =
                expr::parse(src).map_err(|e| file.error_at(path, format!("{e} (in `{src}`)")))?;
            let tape = expr::compile(&ast, &Consts(consts))
                .map_err(|e| file.error_at(path, format!("{e} (in `{src}`; only constants)")))?;
            Ok(tape.eval_f64(&[]))
        }
    }
}

/// A warning threshold: a number, a constant expression, or degrees (`5deg`, `2.5 deg`,
/// `(1 + 2) deg`), converted to radians; positive (`.inf`: never warn).
fn eval_threshold(
    file: &SpecFile,
    path: &str,
    e: &NumExpr,
    consts: &HashMap<&str, f64>,
) -> Result<f64, SpecError> {
    let degrees = match e {
        NumExpr::Expr(src) => src.trim().strip_suffix("deg").and_then(|rest| {
            let rest = rest.trim_end();
            rest.ends_with(|c: char| c.is_ascii_digit() || c == '.' || c == ')')
                .then(|| NumExpr::Expr(rest.to_string()))
        }),
        NumExpr::Number(_) => None,
    };
    let v = match &degrees {
        Some(rest) => eval_const(file, path, rest, consts)?.to_radians(),
        None => eval_const(file, path, e, consts)?,
    };
    if v.is_nan() || v <= 0.0 {
        return Err(file.error_at(
            path,
            format!("the RMS error that warns must be positive (`.inf`: never), got {v}"),
        ));
    }
    Ok(v)
}

/// The variables of a tracking term in one phase, checked.
pub(super) fn variables(
    file: &SpecFile,
    tr: &Track,
    phase: &str,
    states: &[StateSpec],
    controls: &[ControlSpec],
    model: Option<&Model>,
    consts: &HashMap<&str, f64>,
) -> Result<Vec<Var>, SpecError> {
    let cp = format!("objective.costs[{}]", tr.ci);
    let CostKind::Tracking {
        states: which,
        scale,
        warn_rms,
        ..
    } = &file.spec.objective.costs[tr.ci].kind
    else {
        unreachable!("a tracking term")
    };
    let default_scale = match scale {
        Some(e) => eval_const(file, &format!("{cp}.scale"), e, consts)?,
        None => 1.0,
    };
    let default_warn = match warn_rms {
        Some(e) => Some(eval_threshold(file, &format!("{cp}.warn_rms"), e, consts)?),
        None => None,
    };
    let entries: Vec<(String, String, TrackedVar)> = match which {
        None => tr
            .spec
            .columns
            .keys()
            .map(|k| (k.clone(), cp.clone(), TrackedVar::default()))
            .collect(),
        Some(TrackedVars::List(v)) => v
            .iter()
            .enumerate()
            .map(|(i, k)| {
                (
                    k.clone(),
                    format!("{cp}.states[{i}]"),
                    TrackedVar::default(),
                )
            })
            .collect(),
        Some(TrackedVars::Map(m)) => m
            .iter()
            .map(|(k, v)| (k.clone(), format!("{cp}.states.{k}"), v.clone()))
            .collect(),
    };
    let is_state = |n: &str| states.iter().any(|s| s.name == n);
    let is_control = |n: &str| controls.iter().any(|c| c.name == n);
    let mut out = Vec::new();
    for (key, path, tv) in entries {
        let (name, default_signal, control) = match tr.kind {
            TrackKind::State => {
                if !is_state(&key) {
                    let hint = nearest_hint(&key, states.iter().map(|s| s.name.as_str()));
                    return Err(file.error_at(
                        &path,
                        format!("phase '{phase}' has no state '{key}' to track{hint}"),
                    ));
                }
                (key.clone(), key.clone(), false)
            }
            TrackKind::Speed => {
                let coord = model.and_then(|m| {
                    m.coordinates
                        .iter()
                        .find(|c| c.name == key || c.speed == key)
                });
                match coord {
                    // a coordinate (or its speed): the speed tracks the coordinate's derivative
                    Some(c) => (c.speed.clone(), c.name.clone(), false),
                    None if is_state(&key) => (key.clone(), key.clone(), false),
                    None => {
                        return Err(file.error_at(
                            &path,
                            format!(
                                "phase '{phase}' has no state or model coordinate '{key}' whose speed to track"
                            ),
                        ))
                    }
                }
            }
            TrackKind::Control => {
                if !is_control(&key) {
                    let hint = nearest_hint(&key, controls.iter().map(|c| c.name.as_str()));
                    return Err(file.error_at(
                        &path,
                        format!("phase '{phase}' has no control '{key}' to track{hint}"),
                    ));
                }
                (key.clone(), key.clone(), true)
            }
        };
        let signal = tv.signal.clone().unwrap_or(default_signal);
        if !tr.spec.columns.contains_key(&signal) {
            let keys: Vec<String> = tr.spec.columns.keys().map(|k| format!("`{k}`")).collect();
            return Err(file.error_at(
                &path,
                format!(
                    "the recording has no signal '{signal}' (its `columns` map {})",
                    keys.join(", ")
                ),
            ));
        }
        let s = match &tv.scale {
            Some(e) => eval_const(file, &format!("{path}.scale"), e, consts)?,
            None => default_scale,
        };
        if !(s.is_finite() && s > 0.0) {
            return Err(file.error_at(
                &path,
                format!("the normalisation (scale) must be positive and finite, got {s}"),
            ));
        }
        let warn_rms = match &tv.warn_rms {
            Some(e) => Some(eval_threshold(
                file,
                &format!("{path}.warn_rms"),
                e,
                consts,
            )?),
            None => default_warn,
        };
        let column = match tr.kind {
            TrackKind::Speed => format!("{signal}__d"),
            _ => signal.clone(),
        };
        out.push(Var {
            name,
            signal,
            column,
            scale: s,
            control,
            warn_rms,
        });
    }
    Ok(out)
}

fn nearest_hint<'a>(name: &str, names: impl IntoIterator<Item = &'a str>) -> String {
    crate::spec::nearest(name, names)
        .map(|n| format!("; did you mean `{n}`?"))
        .unwrap_or_default()
}

/// Σ ((interp1(table, column, t) − v)/s)².
pub(super) fn integrand(tr: &Track, vars: &[Var]) -> String {
    vars.iter()
        .map(|v| {
            format!(
                "(interp1({}, {}, t) - {})^2 * {:e}",
                tr.table,
                v.column,
                v.name,
                1.0 / (v.scale * v.scale)
            )
        })
        .collect::<Vec<_>>()
        .join(" + ")
}

/// The tracked variables with their references, for the solution.
pub(super) fn tracked(tr: &Track, phase: usize, cost: &str, vars: Vec<Var>) -> Vec<Tracked> {
    let shift = tr.spec.shift;
    vars.into_iter()
        .map(|v| {
            let k = tr
                .signals
                .signals
                .iter()
                .position(|x| x.0 == v.signal)
                .expect("checked");
            let (_, values, deriv) = &tr.signals.signals[k];
            let (reference, measured) = match tr.kind {
                TrackKind::Speed => (deriv.clone(), (Vec::new(), Vec::new())),
                _ => {
                    let (mt, mv) = &tr.signals.measured[k];
                    (
                        values.clone(),
                        (mt.iter().map(|t| t + shift).collect(), mv.clone()),
                    )
                }
            };
            Tracked {
                cost: cost.to_string(),
                phase,
                variable: v.name,
                control: v.control,
                signal: v.signal,
                kind: tr.kind,
                scale: v.scale,
                warn_rms: v.warn_rms,
                file: tr.path.clone(),
                time: tr.signals.time.iter().map(|t| t + shift).collect(),
                reference,
                measured,
            }
        })
        .collect()
}
