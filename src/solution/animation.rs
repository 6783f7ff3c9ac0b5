//! The motion of a solution as per-frame stick figures ([`crate::biomech::figure`]), drawn by
//! the report's animation: bones, muscle paths coloured by activation, the recorded motion of
//! a tracking problem as a ghost, and the scenery.

use super::{PhaseSolution, TrackingError};
use crate::biomech::figure::Figure;
use crate::problem::Problem;
use serde::{Deserialize, Serialize};

/// The most frames stored (longer solutions are thinned evenly).
pub const MAX_FRAMES: usize = 400;

/// One frame of the animation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Frame {
    /// Time (s).
    pub t: f64,
    /// The phase it belongs to.
    pub phase: usize,
    /// The model at the solution's coordinates.
    pub figure: Figure,
    /// Every muscle's activation (its excitation when the phase has no activation states).
    pub activation: Vec<f64>,
    /// The bones at the recorded motion's coordinates (tracking problems).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ghost: Option<Vec<[[f64; 3]; 2]>>,
}

/// The motion of a solution.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Animation {
    /// The model moves in the x–y plane only.
    pub planar: bool,
    /// The phase names.
    pub phases: Vec<String>,
    /// The muscle names.
    pub muscles: Vec<String>,
    /// Still lines behind the figure (the floor, the thorax ellipsoid).
    pub scenery: Vec<Vec<[f64; 3]>>,
    /// The frames, in time order.
    pub frames: Vec<Frame>,
}

/// The column of `name` in `names`.
fn column<'a>(names: &[String], values: &'a [Vec<f64>], name: &str) -> Option<&'a [f64]> {
    names
        .iter()
        .position(|n| n == name)
        .map(|k| values[k].as_slice())
}

/// The recorded coordinates of phase `phase` at time `t` (radians), for the tracked states.
fn ghost_q(q: &[f64], coords: &[&str], tracking: &[&TrackingError], t: f64) -> Option<Vec<f64>> {
    let mut g = q.to_vec();
    let mut any = false;
    for e in tracking {
        let Some(j) = coords.iter().position(|c| *c == e.variable) else {
            continue;
        };
        if e.time.len() < 2 || e.time.len() != e.reference.len() {
            continue;
        }
        let r = super::lerp(&e.time, &e.reference, t);
        g[j] = if e.unit == "deg" { r.to_radians() } else { r };
        any = true;
    }
    any.then_some(g)
}

/// The animation of the solution `phases` of `problem`, or None when no phase has a model.
pub fn build(
    problem: &Problem,
    phases: &[PhaseSolution],
    tracking: &[TrackingError],
) -> Option<Animation> {
    let first = problem.phases.iter().find_map(|p| p.model.as_ref())?;
    let muscles: Vec<String> = first.muscle_names().iter().map(|s| s.to_string()).collect();
    let mut frames = Vec::new();
    for (k, (pp, ps)) in problem.phases.iter().zip(phases).enumerate() {
        let Some(model) = &pp.model else { continue };
        let coords = model.coordinate_names();
        let tracked: Vec<&TrackingError> = tracking
            .iter()
            .filter(|e| e.phase == ps.name && e.kind == crate::spec::TrackKind::State)
            .collect();
        let q_cols: Option<Vec<&[f64]>> = coords
            .iter()
            .map(|c| column(&ps.state_names, &ps.states, c))
            .collect();
        let Some(q_cols) = q_cols else { continue };
        let act: Vec<Option<&[f64]>> = muscles
            .iter()
            .map(|m| {
                column(&ps.state_names, &ps.states, &format!("a_{m}"))
                    .or_else(|| column(&ps.control_names, &ps.controls, &format!("e_{m}")))
            })
            .collect();
        for (i, &t) in ps.time.iter().enumerate() {
            // a phase's first point is the previous phase's last
            if i == 0
                && frames
                    .last()
                    .is_some_and(|f: &Frame| (f.t - t).abs() < 1e-12)
            {
                continue;
            }
            let q: Vec<f64> = q_cols.iter().map(|c| c[i]).collect();
            if q.iter().any(|v| !v.is_finite()) {
                continue;
            }
            let ghost = ghost_q(&q, &coords, &tracked, t).map(|g| model.figure(&g).bones);
            let activation = act
                .iter()
                .map(|a| a.map_or(0.0, |a| a[i]).clamp(0.0, 1.0))
                .map(|a| if a.is_finite() { a } else { 0.0 })
                .collect();
            frames.push(Frame {
                t,
                phase: k,
                figure: model.figure(&q),
                activation,
                ghost,
            });
        }
    }
    let f0 = frames.first()?;
    let scenery = first.scenery(&f0.figure);
    if frames.len() > MAX_FRAMES {
        let n = frames.len();
        frames = (0..MAX_FRAMES)
            .map(|j| frames[j * (n - 1) / (MAX_FRAMES - 1)].clone())
            .collect();
    }
    Some(Animation {
        planar: first.is_planar(),
        phases: phases.iter().map(|p| p.name.clone()).collect(),
        muscles,
        scenery,
        frames,
    })
}
