//! Ipopt user scaling from the bounds (pycollo's and GPOPS-II's "bounds" scaling, without
//! the shift): a variable by 1/(upper − lower), a defect row like its state, other rows by 1.

use super::layout::Builder;
use crate::problem::Problem;
use crate::spec::{Bounds, ScalingSpec};

/// Scale factor of a variable from its bounds: 1/(upper − lower) when both are finite and
/// apart, else 1 (pycollo's and GPOPS-II's "bounds" scaling, without the shift).
pub(super) fn bounds_scale(lo: f64, hi: f64) -> f64 {
    let v = hi - lo;
    if lo.is_finite() && hi.is_finite() && v > 1e-12 && v < 1e12 {
        1.0 / v
    } else {
        1.0
    }
}

/// The scale of a state's defect row (a defect has the units of its state): the state's
/// phase-bounds scale, or the scale of the state variable at the point if smaller.
pub(super) fn defect_scale(state: &Bounds, var_lo: f64, var_hi: f64) -> f64 {
    bounds_scale(state.lo(), state.hi()).min(bounds_scale(var_lo, var_hi).max(1e-300))
}

/// The Ipopt user-scaling factors (variables, rows) when the problem asks for bounds scaling.
pub(super) fn user_scales(problem: &Problem, b: &Builder) -> Option<(Vec<f64>, Vec<f64>)> {
    (problem.scaling == ScalingSpec::Bounds).then(|| {
        let xs = b
            .x_lower
            .iter()
            .zip(&b.x_upper)
            .map(|(&l, &h)| bounds_scale(l, h))
            .collect();
        (xs, b.g_scale.clone())
    })
}
