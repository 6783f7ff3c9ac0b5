//! Muscles of an OpenSim model and their geometry paths: path points fixed on a body
//! (`PathPoint`), active only while a coordinate lies in a range (`ConditionalPathPoint`,
//! OpenSim's 1e-5 tolerance included), or moving with coordinates on their body
//! (`MovingPathPoint`: each location component a function of its coordinate, clamped to that
//! coordinate's range as OpenSim clamps it), and the wrap objects they pass
//! (`WrapCylinder`, `WrapSphere`, `WrapEllipsoid`, with `quadrant`, and `PathWrap` `range`).
//!
//! Muscle parameters are read for every muscle class that has them (`max_isometric_force`,
//! `optimal_fiber_length`, `tendon_slack_length`, `pennation_angle_at_optimal`,
//! `max_contraction_velocity`); what a class adds beyond them (tendon and fibre curves) is not
//! read.

use super::skeleton::{FrameRef, Skeleton, Transform};
use super::xml::{child, child_text, elements, name, set_objects, El, Xml};
use crate::biomech::function::Function;
pub use crate::biomech::geometry::{PathPoint, PathWrap, PointKind, WrapObject, WrapShape};
use crate::biomech::muscle::MuscleParams;
use crate::biomech::wrap::{PlaneMethod, Quadrant};
use crate::spec::SpecError;

/// A muscle.
#[derive(Debug, Clone, PartialEq)]
pub struct OsimMuscle {
    /// Name.
    pub name: String,
    /// OpenSim class.
    pub class: String,
    /// F0 (N).
    pub max_isometric_force: f64,
    /// l0 (m).
    pub optimal_fiber_length: f64,
    /// Tendon slack length (m).
    pub tendon_slack_length: f64,
    /// Pennation angle at l0 (rad).
    pub pennation_angle: f64,
    /// v_max (l0/s).
    pub max_contraction_velocity: f64,
    /// The lowest activation the class allows (Millard2012Equilibrium: `minimum_activation`,
    /// default 0.01; the others 0). Moco keeps it as the control's lower bound.
    pub minimum_activation: f64,
    /// Fibre damping (Millard2012Equilibrium and DeGrooteFregly2016: `fiber_damping`, default
    /// 0.1 and 0; the others none), which Moco's replacement by De Groote muscles keeps.
    pub fiber_damping: f64,
    /// Path points.
    pub points: Vec<PathPoint>,
    /// Wraps, in path order.
    pub wraps: Vec<PathWrap>,
}

/// Reads the wrap objects and the muscles (force-set elements with a `GeometryPath` and a
/// maximum isometric force). Other forces are listed in the warnings.
pub(super) fn read(
    x: &Xml<'_>,
    model: El<'_>,
    sk: &Skeleton,
) -> Result<(Vec<OsimMuscle>, Vec<WrapObject>, Vec<String>), SpecError> {
    let wraps = read_wrap_objects(x, model, sk)?;
    let mut muscles = Vec::new();
    let mut warnings = Vec::new();
    for f in set_objects(model, "ForceSet") {
        let path = elements(f).find(|c| c.tag_name().name() == "GeometryPath");
        match path {
            Some(p) if child(f, "max_isometric_force").is_some() => {
                muscles.push(read_muscle(x, f, p, sk, &wraps)?)
            }
            _ => {
                let pos = x.doc.text_pos_at(f.range().start);
                warnings.push(format!(
                    "line {}: force {} ({}) is not read",
                    pos.row,
                    name(f),
                    f.tag_name().name()
                ));
            }
        }
    }
    Ok((muscles, wraps, warnings))
}

fn read_wrap_objects(
    x: &Xml<'_>,
    model: El<'_>,
    sk: &Skeleton,
) -> Result<Vec<WrapObject>, SpecError> {
    let mut out = Vec::new();
    let owners = set_objects(model, "BodySet")
        .into_iter()
        .chain(child(model, "Ground"));
    for b in owners {
        let body = if b.tag_name().name() == "Ground" {
            None
        } else {
            Some(sk.body(name(b)).expect("every body is placed"))
        };
        for w in set_objects(b, "WrapObjectSet") {
            let shape = match w.tag_name().name() {
                "WrapCylinder" => WrapShape::Cylinder {
                    radius: x.number(w, "radius", None)?,
                    length: x.number(w, "length", Some(1.0))?,
                },
                "WrapSphere" => WrapShape::Sphere {
                    radius: x.number(w, "radius", None)?,
                },
                "WrapEllipsoid" => WrapShape::Ellipsoid {
                    dimensions: x.array::<3>(w, "dimensions", None)?,
                },
                other => {
                    return Err(x.err(
                        w,
                        format!(
                            "wrap object class {other} is not supported (WrapCylinder, \
                             WrapSphere and WrapEllipsoid are)"
                        ),
                    ))
                }
            };
            let pose = Transform::from_xyz(
                x.array::<3>(w, "translation", Some([0.0; 3]))?,
                x.array::<3>(w, "xyz_body_rotation", Some([0.0; 3]))?,
            );
            out.push(WrapObject {
                name: name(w).to_string(),
                frame: FrameRef { body, pose },
                shape,
                quadrant: {
                    let t = child_text(w, "quadrant").unwrap_or("all");
                    Quadrant::parse(t).ok_or_else(|| {
                        x.err(w, format!("quadrant `{t}` (all, x, -x, y, -y, z or -z)"))
                    })?
                },
                active: x.flag(w, "active", true)?,
            });
        }
    }
    Ok(out)
}

fn read_muscle(
    x: &Xml<'_>,
    f: El<'_>,
    path: El<'_>,
    sk: &Skeleton,
    wraps: &[WrapObject],
) -> Result<OsimMuscle, SpecError> {
    let coordinate = |e: El<'_>, tag: &str| -> Result<Option<usize>, SpecError> {
        let Some(s) = child_text(e, tag) else {
            return Ok(None);
        };
        let last = s.rsplit('/').next().unwrap_or(s);
        sk.coordinates
            .iter()
            .position(|c| c.name == last)
            .map(Some)
            .ok_or_else(|| x.err(e, format!("{tag} `{s}` names no coordinate of the model")))
    };
    let mut points = Vec::new();
    for p in set_objects(path, "PathPointSet") {
        let frame_name = child_text(p, "socket_parent_frame")
            .ok_or_else(|| x.err(p, "a path point without <socket_parent_frame>"))?;
        let frame = super::skeleton::lookup(&sk.frames, frame_name, None).ok_or_else(|| {
            x.err(
                p,
                format!("socket_parent_frame `{frame_name}` names no frame"),
            )
        })?;
        let kind = match p.tag_name().name() {
            "PathPoint" => PointKind::Fixed,
            "ConditionalPathPoint" => PointKind::Conditional {
                coordinate: coordinate(p, "socket_coordinate")?
                    .ok_or_else(|| x.err(p, "missing <socket_coordinate>"))?,
                range: x.array::<2>(p, "range", None)?,
            },
            "MovingPathPoint" => {
                let mut comps: [Option<(usize, Function)>; 3] = [None, None, None];
                for (k, axis) in ["x", "y", "z"].iter().enumerate() {
                    let fe = child(p, &format!("{axis}_location"));
                    let c = coordinate(p, &format!("socket_{axis}_coordinate"))?;
                    if let (Some(fe), Some(c)) = (fe, c) {
                        if let Some(func) = x.function_in(fe, &[])? {
                            comps[k] = Some((c, func));
                        }
                    }
                }
                PointKind::Moving(Box::new(comps))
            }
            other => {
                return Err(x.err(p, format!("path point class {other} is not supported")));
            }
        };
        points.push(PathPoint {
            name: name(p).to_string(),
            frame,
            location: x.array::<3>(p, "location", Some([0.0; 3]))?,
            kind,
        });
    }
    if points.len() < 2 {
        return Err(x.err(path, format!("muscle {}: a path needs two points", name(f))));
    }
    let mut pw = Vec::new();
    for w in set_objects(path, "PathWrapSet") {
        let obj = child_text(w, "wrap_object").unwrap_or("");
        let object = wraps
            .iter()
            .position(|o| o.name == obj)
            .ok_or_else(|| x.err(w, format!("wrap_object `{obj}` names no wrap object")))?;
        let r = x.array::<2>(w, "range", Some([-1.0, -1.0]))?;
        pw.push(PathWrap {
            object,
            range: [r[0] as i32, r[1] as i32],
            method: {
                let t = child_text(w, "method").unwrap_or("hybrid");
                PlaneMethod::parse(t)
                    .ok_or_else(|| x.err(w, format!("method `{t}` (hybrid, midpoint or axial)")))?
            },
        });
    }
    let l0 = x.number(f, "optimal_fiber_length", None)?;
    Ok(OsimMuscle {
        name: name(f).to_string(),
        class: f.tag_name().name().to_string(),
        max_isometric_force: x.number(f, "max_isometric_force", None)?,
        optimal_fiber_length: l0,
        tendon_slack_length: x.number(f, "tendon_slack_length", None)?,
        pennation_angle: x.number(f, "pennation_angle_at_optimal", Some(0.0))?,
        max_contraction_velocity: x.number(f, "max_contraction_velocity", Some(10.0))?,
        minimum_activation: match f.tag_name().name() {
            "Millard2012EquilibriumMuscle" => x.number(f, "minimum_activation", Some(0.01))?,
            _ => x.number(f, "minimum_activation", Some(0.0))?,
        },
        fiber_damping: match f.tag_name().name() {
            "Millard2012EquilibriumMuscle" => x.number(f, "fiber_damping", Some(0.1))?,
            "DeGrooteFregly2016Muscle" => x.number(f, "fiber_damping", Some(0.0))?,
            _ => 0.0,
        },
        points,
        wraps: pw,
    })
}

impl OsimMuscle {
    /// The muscle as our De Groote 2016 muscle with a rigid tendon (what Moco's
    /// `ModOpReplaceMusclesWithDeGrooteFregly2016` keeps of a Millard or Thelen muscle: F0,
    /// l0, tendon slack length, pennation at l0, v_max converted from l0/s to m/s, and the
    /// fibre damping).
    pub fn de_groote(&self) -> MuscleParams {
        MuscleParams {
            max_isometric_force: self.max_isometric_force,
            optimal_fiber_length: self.optimal_fiber_length,
            tendon_slack_length: self.tendon_slack_length,
            pennation_angle: self.pennation_angle,
            max_contraction_velocity: self.max_contraction_velocity * self.optimal_fiber_length,
            passive_fiber_force: true,
            fiber_damping: self.fiber_damping,
            ..MuscleParams::default()
        }
    }
}
