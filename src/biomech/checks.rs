//! Checks of a resolved model at a reference posture that `ocp check` can make before any
//! solve: every muscle path segment has a length (a zero-length segment has no direction, so
//! its moment arms are NaN and load sharing fails), and every coordinate moves some mass or
//! inertia (else the mass matrix is singular and forward dynamics undefined).

use super::{CoordinateSpec, Model};
use crate::io::SpecError;

/// Shorter than this (m), a path segment counts as zero length.
const MIN_SEGMENT: f64 = 1e-9;

/// The reference posture: each coordinate at the middle of its bounds, or at 0 moved into
/// them.
pub(super) fn reference_posture(coordinates: &[CoordinateSpec]) -> Vec<f64> {
    coordinates
        .iter()
        .map(|c| match (c.lower, c.upper) {
            (Some(lo), Some(hi)) => 0.5 * (lo + hi),
            (lo, hi) => 0.0f64
                .max(lo.unwrap_or(0.0))
                .min(hi.unwrap_or(0.0).max(0.0)),
        })
        .collect()
}

/// Every segment of every muscle path has a length at the reference posture.
pub(super) fn check_paths(
    model: &Model,
    q: &[f64],
    e: &dyn Fn(&str, String) -> SpecError,
) -> Result<(), SpecError> {
    let zero = vec![0.0; q.len()];
    let k = model
        .multibody
        .kinematics::<f64, super::multibody::Spatial>(q, &zero);
    for (i, m) in model.muscles.iter().enumerate() {
        for (s, w) in m.path.windows(2).enumerate() {
            let at = |p: &super::geometry::PathPoint| {
                let body_point = p.frame.pose.point(p.location);
                model.multibody.position(&k, p.frame.body, body_point)
            };
            let len = super::vec3::norm(super::vec3::sub(at(&w[1]), at(&w[0])));
            if len.is_nan() || len < MIN_SEGMENT {
                return Err(e(
                    &format!("muscles[{i}].path[{}]", s + 1),
                    format!(
                        "muscle '{}': path points {s} and {} coincide ({} m apart at the \
                         reference posture {}), so the path has no direction there; move one \
                         of them",
                        m.name,
                        s + 1,
                        len,
                        posture_text(model, q)
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// The mass matrix at the reference posture is positive definite: the first coordinate
/// whose Cholesky pivot vanishes moves no mass or inertia of its own.
pub(super) fn check_inertia(
    model: &Model,
    q: &[f64],
    e: &dyn Fn(&str, String) -> SpecError,
) -> Result<(), SpecError> {
    let n = model.ndof();
    let mut m = model.mass_matrix(q);
    let scale = (0..n).map(|i| m[i * n + i].abs()).fold(0.0, f64::max);
    for j in 0..n {
        let pivot = m[j * n + j] - (0..j).map(|k| m[j * n + k].powi(2)).sum::<f64>();
        if pivot.is_nan() || pivot <= 1e-12 * scale.max(f64::MIN_POSITIVE) {
            return Err(e(
                &format!("coordinates[{j}]"),
                format!(
                    "coordinate '{}' moves no mass or inertia at the reference posture {} \
                     (the bodies it moves are massless and inertia-less, or their mass lies \
                     on its axis), so its acceleration is undefined; give them mass or inertia",
                    model.coordinates[j].name,
                    posture_text(model, q)
                ),
            ));
        }
        let d = pivot.sqrt();
        m[j * n + j] = d;
        for i in j + 1..n {
            let s = m[i * n + j] - (0..j).map(|k| m[i * n + k] * m[j * n + k]).sum::<f64>();
            m[i * n + j] = s / d;
        }
    }
    Ok(())
}

/// `(hip = 0.5, knee = -1)`.
fn posture_text(model: &Model, q: &[f64]) -> String {
    let parts: Vec<String> = model
        .coordinates
        .iter()
        .zip(q)
        .map(|(c, v)| format!("{} = {v}", c.name))
        .collect();
    format!("({})", parts.join(", "))
}
