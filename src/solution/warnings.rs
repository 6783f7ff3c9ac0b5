//! Warnings of a solve that would mislead its user even when it ends "solved": a tracked
//! variable whose RMS error against its recording exceeds its threshold (the motion was not
//! reproduced), and a muscle held at its activation bound over a stretch of a phase (the model
//! cannot make the motion without saturating). They go into `summary.json` (`warnings`), the
//! report's header and, from `ocp solve`, stderr.

use super::{PhaseSolution, TrackingError};
use crate::problem::Problem;

/// RMS tracking error (degrees) above which a tracked angle (a `rad` variable) warns when its
/// term sets no `warn_rms`.
pub const DEFAULT_TRACKING_RMS_DEG: f64 = 5.0;

/// An activation at or above this fraction of its upper bound counts as saturated.
pub const SATURATION_LEVEL: f64 = 0.99;

/// A saturated stretch warns when it lasts at least this fraction of its phase's duration.
/// An effort-optimal solution touches the bound for an instant where the demand peaks (the
/// squat's tibialis anterior at t = 0, from the free initial activation); a twentieth of the
/// phase — one interval of a 20-interval mesh — is a plateau, not a touch.
pub const SATURATION_MIN_FRACTION: f64 = 0.05;

/// Every warning of a solution: tracking first (in the order of the summary's `tracking`),
/// then saturation (by phase, then muscle).
pub fn warnings(
    problem: &Problem,
    phases: &[PhaseSolution],
    tracking: &[TrackingError],
) -> Vec<String> {
    let mut out = tracking_warnings(tracking, problem.phases.len() > 1);
    out.extend(saturation_warnings(problem, phases));
    out
}

/// `tracking: q2 RMS error 25.3° exceeds 5°` for every tracked variable above its threshold
/// (with the phase when the problem has several).
fn tracking_warnings(tracking: &[TrackingError], name_phase: bool) -> Vec<String> {
    tracking
        .iter()
        .filter_map(|t| {
            let limit = t.warn_rms?;
            (t.rms > limit).then(|| {
                let unit = unit_suffix(&t.unit);
                let speed = if t.kind == crate::spec::TrackKind::Speed {
                    " (speed)"
                } else {
                    ""
                };
                let phase = if name_phase {
                    format!(" (phase {})", t.phase)
                } else {
                    String::new()
                };
                format!(
                    "tracking: {}{speed} RMS error {}{unit} exceeds {}{unit}{phase}",
                    t.variable,
                    significant(t.rms),
                    significant(limit)
                )
            })
        })
        .collect()
}

/// `°` for degrees, `°/s`, or a space and the unit.
fn unit_suffix(unit: &str) -> String {
    match unit {
        "deg" => "°".into(),
        "deg/s" => "°/s".into(),
        "" => String::new(),
        u => format!(" {u}"),
    }
}

/// Three significant digits, trailing zeros dropped (25.3, 5, 0.0123, 1234).
fn significant(v: f64) -> String {
    if !v.is_finite() || v == 0.0 {
        return format!("{v}");
    }
    let decimals = (2 - v.abs().log10().floor() as i32).max(0) as usize;
    let s = format!("{v:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// The muscles of model phases whose activation (state `a_<muscle>`, or the excitation
/// `e_<muscle>` without activation dynamics) stays at or above [`SATURATION_LEVEL`] of its
/// upper bound for at least [`SATURATION_MIN_FRACTION`] of the phase.
fn saturation_warnings(problem: &Problem, phases: &[PhaseSolution]) -> Vec<String> {
    let mut out = Vec::new();
    for (ph, p) in problem.phases.iter().zip(phases) {
        let duration = p.tf - p.t0;
        let Some(model) = &ph.model else {
            continue;
        };
        if duration.is_nan() || duration <= 0.0 {
            continue;
        }
        let decimals = (-(duration / 100.0).log10()).ceil().clamp(2.0, 6.0) as usize;
        for (i, muscle) in model.muscle_names().into_iter().enumerate() {
            let at = model.activation(i);
            let (var, values) = (
                at.column(&ph.states, &ph.controls),
                at.column(&p.states, &p.controls),
            );
            let hi = var.bounds.hi();
            if !(hi.is_finite() && hi > 0.0) {
                continue;
            }
            let long: Vec<(f64, f64)> = saturated_stretches(&p.time, values, SATURATION_LEVEL * hi)
                .into_iter()
                .filter(|(a, b)| b - a >= SATURATION_MIN_FRACTION * duration)
                .collect();
            if long.is_empty() {
                continue;
            }
            let spans: Vec<String> = long
                .iter()
                .map(|(a, b)| format!("from t = {a:.decimals$} s to {b:.decimals$} s"))
                .collect();
            let what = if hi == 1.0 {
                "fully activated".to_string()
            } else {
                format!("at its activation bound {}", significant(hi))
            };
            out.push(format!(
                "muscle {muscle} {what} {} (phase {})",
                spans.join(" and "),
                p.name
            ));
        }
    }
    out
}

/// The stretches `[start, end]` of time over which `values` (at increasing `time`) are at or
/// above `level`, each end where the straight line between two neighbouring points crosses
/// the level (or the first or last time). NaN values count as below.
pub fn saturated_stretches(time: &[f64], values: &[f64], level: f64) -> Vec<(f64, f64)> {
    let cross = |i: usize| {
        // between points i and i + 1, one at or above the level and one below
        let (a, b) = (values[i], values[i + 1]);
        let s = (level - a) / (b - a);
        if s.is_nan() {
            // next to a NaN the stretch ends (or starts) at the finite point
            return if a >= level { time[i] } else { time[i + 1] };
        }
        time[i] + s.clamp(0.0, 1.0) * (time[i + 1] - time[i])
    };
    let mut out = Vec::new();
    let mut start: Option<f64> = None;
    for (k, &v) in values.iter().enumerate().take(time.len()) {
        let above = v >= level;
        match (above, start) {
            (true, None) => start = Some(if k == 0 { time[0] } else { cross(k - 1) }),
            (false, Some(s)) => {
                out.push((s, cross(k - 1)));
                start = None;
            }
            _ => {}
        }
    }
    if let Some(s) = start {
        out.push((s, time[values.len().min(time.len()) - 1]));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stretches_end_where_the_line_crosses_the_level() {
        let t = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0];
        // up through 0.99 between 0 and 1 (a quarter of the way), down between 3 and 4 (half)
        let v = [0.95, 1.11, 1.0, 0.995, 0.985, 0.9];
        let s = saturated_stretches(&t, &v, 0.99);
        assert_eq!(s.len(), 1);
        assert!((s[0].0 - 0.25).abs() < 1e-12, "{s:?}");
        assert!((s[0].1 - 3.5).abs() < 1e-12, "{s:?}");
        // saturated at both ends, and a NaN breaks a stretch
        let v = [1.0, 0.5, 1.0, f64::NAN, 1.0, 1.0];
        let s = saturated_stretches(&t, &v, 0.99);
        assert_eq!(s.len(), 3, "{s:?}");
        assert_eq!(s[0].0, 0.0);
        assert!((s[0].1 - 0.02).abs() < 1e-12, "{s:?}");
        assert!((s[1].0 - 1.98).abs() < 1e-12, "{s:?}");
        assert_eq!(s[1].1, 2.0);
        assert_eq!(s[2], (4.0, 5.0));
        assert!(saturated_stretches(&t, &[0.0; 6], 0.99).is_empty());
    }

    #[test]
    fn numbers_with_three_significant_digits() {
        assert_eq!(significant(25.3149), "25.3");
        assert_eq!(significant(5.0), "5");
        assert_eq!(significant(0.012345), "0.0123");
        assert_eq!(significant(1234.4), "1234");
        assert_eq!(significant(2.649), "2.65");
    }
}
