//! A small model from a big one: coordinates locked at values (their joints become fixed
//! offsets), the sagittal shortcut that locks every coordinate whose joint axes leave the
//! x-y plane, and the muscles kept by name (`*` wildcards).

use super::paths::PointKind;
use super::skeleton::{Coordinate, Coupler};
use super::OsimModel;
use crate::biomech::multibody::{Joint, Motion, Spatial};
use crate::biomech::vec3;

/// What to keep of a model.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Reduction {
    /// Coordinates locked at values (rad, or m for translations).
    pub lock: Vec<(String, f64)>,
    /// Lock every coordinate whose joint axes (those it moves by ±q directly) are more than
    /// [`SAGITTAL_TOLERANCE_DEG`] out of the sagittal plane (rotation axes off z,
    /// translations off the x-y plane) at the default posture, at its default value.
    pub sagittal: bool,
    /// Muscles kept, by name with `*` wildcards (None: all).
    pub muscles: Option<Vec<String>>,
    /// (follower, leader): the follower coordinate equals the leader (a coupler added to the
    /// model's), e.g. the left leg following the right one in a symmetric squat.
    pub follow: Vec<(String, String)>,
}

/// How far (degrees) a joint axis may lean out of the sagittal plane in a `sagittal` model
/// (OpenSim's gait models tilt their ankle axes by about 12°, subtalar joints by 50° or more).
pub const SAGITTAL_TOLERANCE_DEG: f64 = 25.0;

/// Whether `name` matches `pattern` (`*` any run of characters).
pub fn matches(pattern: &str, name: &str) -> bool {
    match pattern.split_once('*') {
        None => pattern == name,
        Some((head, rest)) => {
            let Some(tail) = name.strip_prefix(head) else {
                return false;
            };
            (0..=tail.len()).any(|k| tail.is_char_boundary(k) && matches(rest, &tail[k..]))
        }
    }
}

/// Whether a joint moves by ±q + c.
fn direct(m: &Motion) -> bool {
    match m {
        Motion::Identity => true,
        Motion::Linear { scale, .. } => scale.abs() == 1.0,
        Motion::Function(_) => false,
    }
}

impl OsimModel {
    /// Coordinates whose every joint axis moved directly (by ±q + c) lies within [`SAGITTAL_TOLERANCE_DEG`] of the
    /// sagittal plane at the default posture.
    pub fn sagittal_coordinates(&self) -> Vec<bool> {
        let mb = &self.skeleton.multibody;
        let q = self.default_posture();
        let k = mb.kinematics::<f64, Spatial>(&q, &vec![0.0; q.len()]);
        let cos_tol = SAGITTAL_TOLERANCE_DEG.to_radians().cos();
        let sin_tol = SAGITTAL_TOLERANCE_DEG.to_radians().sin();
        let mut ok = vec![true; q.len()];
        for b in &mb.bodies {
            let r = b.parent.map(|p| k.rot[p]);
            let world = |a: [f64; 3]| match r {
                Some(r) => [0, 1, 2].map(|i| r[i][0] * a[0] + r[i][1] * a[1] + r[i][2] * a[2]),
                None => a,
            };
            // the axes a coordinate moves along directly; those it moves through other
            // functions (a walker knee's small ab- and adduction) follow it
            match &b.joint {
                Joint::Revolute {
                    coordinate,
                    axis,
                    motion,
                } if direct(motion) => {
                    ok[*coordinate] &= world(*axis)[2].abs() >= cos_tol;
                }
                Joint::Prismatic {
                    coordinate,
                    axis,
                    motion,
                } if direct(motion) => {
                    ok[*coordinate] &= world(*axis)[2].abs() <= sin_tol;
                }
                _ => {}
            }
        }
        ok
    }

    /// The model with its couplers extended by `follow` (see [`Reduction::follow`]): a
    /// coupler that led from a follower now leads from the follower's leader.
    fn followed(&self, follow: &[(String, String)]) -> Result<OsimModel, String> {
        let mut out = self.clone();
        let coords = &self.skeleton.coordinates;
        let find = |name: &str| {
            coords.iter().position(|c| c.name == name).ok_or_else(|| {
                let hint = crate::spec::nearest(name, coords.iter().map(|c| c.name.as_str()))
                    .map(|n| format!("; did you mean `{n}`?"))
                    .unwrap_or_default();
                format!("follow: the model has no coordinate {name}{hint}")
            })
        };
        for (f, l) in follow {
            let (fi, li) = (find(f)?, find(l)?);
            let couplers = &mut out.skeleton.couplers;
            if let Some(k) = couplers
                .iter()
                .find(|k| k.dependent == fi || k.dependent == li)
            {
                return Err(format!(
                    "follow: {} already follows {} (coupler {}): it cannot follow or lead",
                    coords[k.dependent].name, coords[k.independent].name, k.name
                ));
            }
            if fi == li || follow.iter().any(|(_, l2)| l2 == f) {
                return Err(format!(
                    "follow: {f} leads another coordinate, or itself: only one level of \
                     following"
                ));
            }
            for k in couplers.iter_mut().filter(|k| k.independent == fi) {
                k.independent = li;
            }
            couplers.push(Coupler {
                name: format!("follow_{f}"),
                dependent: fi,
                independent: li,
                function: crate::biomech::function::Function::identity(),
            });
        }
        Ok(out)
    }

    /// The model with `r` applied.
    pub fn reduced(&self, r: &Reduction) -> Result<OsimModel, String> {
        if !r.follow.is_empty() {
            let without = Reduction {
                follow: Vec::new(),
                ..r.clone()
            };
            return self.followed(&r.follow)?.reduced(&without);
        }
        let coords = &self.skeleton.coordinates;
        let n = coords.len();
        let mut value: Vec<Option<f64>> = vec![None; n];
        for (name, v) in &r.lock {
            let c = coords.iter().position(|c| &c.name == name).ok_or_else(|| {
                let hint = crate::spec::nearest(name, coords.iter().map(|c| c.name.as_str()))
                    .map(|n| format!("; did you mean `{n}`?"))
                    .unwrap_or_default();
                format!("lock: the model has no coordinate {name}{hint}")
            })?;
            value[c] = Some(*v);
        }
        if r.sagittal {
            for (c, ok) in self.sagittal_coordinates().into_iter().enumerate() {
                if !ok && value[c].is_none() {
                    value[c] = Some(coords[c].default_value);
                }
            }
        }
        // a coupled coordinate is locked with its independent one, and locked alone it
        // would fight its coupler
        for k in &self.skeleton.couplers {
            match (value[k.independent], value[k.dependent]) {
                (Some(v), _) => value[k.dependent] = Some(k.function.value(v)),
                (None, Some(_)) => {
                    return Err(format!(
                        "lock: {} follows {} (coupler {}): lock {} instead",
                        coords[k.dependent].name,
                        coords[k.independent].name,
                        k.name,
                        coords[k.independent].name
                    ))
                }
                (None, None) => {}
            }
        }
        let kept: Vec<usize> = (0..n).filter(|&c| value[c].is_none()).collect();
        let mut index = vec![usize::MAX; n];
        for (i, &c) in kept.iter().enumerate() {
            index[c] = i;
        }
        let mut out = self.clone();
        let mb = &mut out.skeleton.multibody;
        for b in &mut mb.bodies {
            let joint = match &b.joint {
                Joint::Revolute {
                    coordinate,
                    axis,
                    motion,
                } => match value[*coordinate] {
                    Some(v) => Joint::Fixed {
                        rotation: vec3::axis_angle(*axis, motion.at(v)),
                    },
                    None => Joint::Revolute {
                        coordinate: index[*coordinate],
                        axis: *axis,
                        motion: motion.clone(),
                    },
                },
                Joint::Prismatic {
                    coordinate,
                    axis,
                    motion,
                } => match value[*coordinate] {
                    Some(v) => {
                        let d = motion.at(v);
                        for i in 0..3 {
                            b.location[i] += axis[i] * d;
                        }
                        Joint::Weld
                    }
                    None => Joint::Prismatic {
                        coordinate: index[*coordinate],
                        axis: *axis,
                        motion: motion.clone(),
                    },
                },
                j => j.clone(),
            };
            b.joint = joint;
        }
        mb.ndof = kept.len();
        // path points on locked coordinates: moving ones fixed where they are, conditional
        // ones kept or dropped once and for all
        let full: Vec<f64> = (0..n)
            .map(|c| value[c].unwrap_or(coords[c].default_value))
            .collect();
        let ranges = self.ranges();
        for m in &mut out.muscles {
            m.points.retain(|p| match &p.kind {
                PointKind::Conditional { coordinate, .. } if value[*coordinate].is_some() => {
                    p.active(&full)
                }
                _ => true,
            });
            for p in &mut m.points {
                let fixed = match &mut p.kind {
                    PointKind::Conditional { coordinate, .. } => {
                        *coordinate = index[*coordinate];
                        false
                    }
                    PointKind::Moving(comps) => {
                        for (k, c) in comps.iter_mut().enumerate() {
                            if let Some((ci, f)) = c {
                                if value[*ci].is_some() {
                                    let [lo, hi] = ranges[*ci];
                                    p.location[k] = f.value(full[*ci].clamp(lo, hi));
                                    *c = None;
                                } else {
                                    *ci = index[*ci];
                                }
                            }
                        }
                        comps.iter().all(|c| c.is_none())
                    }
                    PointKind::Fixed => false,
                };
                if fixed {
                    p.kind = PointKind::Fixed;
                }
            }
        }
        if let Some(keep) = &r.muscles {
            for pat in keep {
                if !self.muscles.iter().any(|m| matches(pat, &m.name)) {
                    return Err(format!("muscles: `{pat}` matches no muscle of the model"));
                }
            }
            out.muscles
                .retain(|m| keep.iter().any(|pat| matches(pat, &m.name)));
        }
        out.skeleton.coordinates = kept
            .iter()
            .map(|&c| coords[c].clone())
            .collect::<Vec<Coordinate>>();
        out.skeleton.couplers = self
            .skeleton
            .couplers
            .iter()
            .filter(|k| value[k.dependent].is_none())
            .map(|k| Coupler {
                dependent: index[k.dependent],
                independent: index[k.independent],
                ..k.clone()
            })
            .collect();
        Ok(out)
    }
}
