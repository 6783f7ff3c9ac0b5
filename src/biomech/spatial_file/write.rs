//! [`Model`] → the 3-D form of the model file, and its YAML text (numbers in their shortest
//! round-trip form, short lists of numbers on one line).

use super::*;
use crate::biomech::function::Function;
use crate::biomech::geometry::{FrameRef, PathPoint, PointKind, Transform, WrapShape};
use crate::biomech::model::Model;
use crate::biomech::multibody::{Body, Joint, Motion};
use crate::biomech::wrap::{PlaneMethod, Quadrant};
use serde_yaml::Value;

/// The spec of `model`. `path_names` names its path coordinates (an OpenSim model's
/// coordinate names); without them, a path coordinate that is a solved coordinate itself takes
/// its name, the others `path_coordinate_<i>`. Fails when two bodies or two wrap objects share
/// a name, or a body is called `ground` (the file refers to them by name).
pub fn to_spec(model: &Model, path_names: Option<&[String]>) -> Result<SpatialModelSpec, String> {
    let mb = &model.multibody;
    unique(mb.bodies.iter().map(|b| b.name.as_str()), "body")?;
    if mb.bodies.iter().any(|b| b.name == "ground") {
        return Err("a body is called `ground`, the name of the world frame".into());
    }
    unique(
        model.wrap_objects.iter().map(|w| w.name.as_str()),
        "wrap object",
    )?;
    let solved: Vec<&str> = model.coordinates.iter().map(|c| c.name.as_str()).collect();
    let pc_names = path_coordinate_names(model, path_names)?;
    let coord_name = |c: usize| -> String {
        if model.path_coordinates.is_empty() {
            solved[c].to_string()
        } else {
            pc_names[c].clone()
        }
    };
    let body_name = |b: Option<usize>| match b {
        None => "ground".to_string(),
        Some(b) => mb.bodies[b].name.clone(),
    };
    let path_coordinates = model
        .path_coordinates
        .iter()
        .zip(&pc_names)
        .map(|(pc, name)| PathCoordinateSpec {
            name: name.clone(),
            follows: solved[pc.solved].to_string(),
            function: pc.function.as_ref().map(function_spec),
            range: pc.range,
        })
        .collect();
    let bodies = mb
        .bodies
        .iter()
        .map(|b| body_spec(b, &body_name, &solved))
        .collect();
    let wrap_objects = model
        .wrap_objects
        .iter()
        .map(|w| WrapObjectSpec {
            name: w.name.clone(),
            body: body_name(w.frame.body),
            frame: frame_spec(&w.frame),
            cylinder: match w.shape {
                WrapShape::Cylinder { radius, length } => Some(CylinderSpec { radius, length }),
                _ => None,
            },
            sphere: match w.shape {
                WrapShape::Sphere { radius } => Some(SphereSpec { radius }),
                _ => None,
            },
            ellipsoid: match w.shape {
                WrapShape::Ellipsoid { dimensions } => Some(EllipsoidSpec { dimensions }),
                _ => None,
            },
            quadrant: quadrant_name(&w.quadrant),
            active: w.active,
        })
        .collect();
    let muscles = model
        .muscles
        .iter()
        .map(|m| {
            let p = &m.params;
            SpatialMuscleSpec {
                name: m.name.clone(),
                max_isometric_force: p.max_isometric_force,
                optimal_fiber_length: p.optimal_fiber_length,
                tendon_slack_length: p.tendon_slack_length,
                pennation_angle: p.pennation_angle,
                max_contraction_velocity: p.max_contraction_velocity,
                passive_fiber_force: p.passive_fiber_force,
                active_force_width_scale: p.active_force_width_scale,
                fiber_damping: p.fiber_damping,
                path: m
                    .path
                    .iter()
                    .map(|pt| point_spec(pt, &body_name, &coord_name))
                    .collect(),
                wraps: m
                    .wraps
                    .iter()
                    .map(|w| PathWrapSpec {
                        object: model.wrap_objects[w.object].name.clone(),
                        range: w.range,
                        method: match w.method {
                            PlaneMethod::Hybrid => MethodSpec::Hybrid,
                            PlaneMethod::Midpoint => MethodSpec::Midpoint,
                            PlaneMethod::Axial => MethodSpec::Axial,
                        },
                    })
                    .collect(),
            }
        })
        .collect();
    let a = model.activation;
    Ok(SpatialModelSpec {
        dimensions: 3,
        name: model.name.clone(),
        description: None,
        gravity: mb.gravity,
        coordinates: model.coordinates.clone(),
        path_coordinates,
        bodies,
        activation: ActivationSpec {
            tau_a: a.tau_a,
            tau_d: a.tau_d,
            b: a.b,
        },
        wrap_objects,
        muscles,
    })
}

/// The model file text of `model` (see [`to_spec`]): `header` as comment lines (each
/// prefixed with `# `), then the spec.
pub fn to_yaml(
    model: &Model,
    path_names: Option<&[String]>,
    header: &str,
) -> Result<String, String> {
    let spec = to_spec(model, path_names)?;
    let value = serde_yaml::to_value(&spec).map_err(|e| e.to_string())?;
    let mut out = String::new();
    for line in header.lines() {
        out.push_str(if line.is_empty() { "#" } else { "# " });
        out.push_str(line);
        out.push('\n');
    }
    match &value {
        Value::Mapping(m) => emit_mapping(m, 0, false, &mut out),
        _ => unreachable!("a struct serialises to a mapping"),
    }
    Ok(out)
}

fn unique<'a>(names: impl Iterator<Item = &'a str>, what: &str) -> Result<(), String> {
    let mut seen = std::collections::HashSet::new();
    for n in names {
        if !seen.insert(n) {
            return Err(format!(
                "two {what}s are called `{n}`; the model file refers to them by name"
            ));
        }
    }
    Ok(())
}

/// The names of the path coordinates (see [`to_spec`]).
fn path_coordinate_names(model: &Model, names: Option<&[String]>) -> Result<Vec<String>, String> {
    let pcs = &model.path_coordinates;
    let names: Vec<String> = match names {
        Some(n) if n.len() == pcs.len() => n.to_vec(),
        Some(n) => {
            return Err(format!(
                "{} path coordinate names for {} path coordinates",
                n.len(),
                pcs.len()
            ))
        }
        None => {
            let mut named = vec![false; model.coordinates.len()];
            pcs.iter()
                .enumerate()
                .map(|(i, pc)| {
                    if pc.function.is_none() && !named[pc.solved] {
                        named[pc.solved] = true;
                        model.coordinates[pc.solved].name.clone()
                    } else {
                        format!("path_coordinate_{i}")
                    }
                })
                .collect()
        }
    };
    unique(names.iter().map(String::as_str), "path coordinate")?;
    Ok(names)
}

fn body_spec(
    b: &Body,
    body_name: &dyn Fn(Option<usize>) -> String,
    solved: &[&str],
) -> SpatialBodySpec {
    let moving = |kind, coordinate: usize, axis: [f64; 3], motion: &Motion| {
        let (scale, offset, motion) = match motion {
            Motion::Identity => (None, None, None),
            Motion::Linear { scale, offset } => (Some(*scale), Some(*offset), None),
            Motion::Function(f) => (None, None, Some(function_spec(f))),
        };
        SpatialJointSpec {
            kind,
            coordinate: Some(solved[coordinate].to_string()),
            axis: Some(axis),
            scale,
            offset,
            motion,
            rotation: None,
        }
    };
    let joint = match &b.joint {
        Joint::Revolute {
            coordinate,
            axis,
            motion,
        } => Some(moving(JointType::Revolute, *coordinate, *axis, motion)),
        Joint::Prismatic {
            coordinate,
            axis,
            motion,
        } => Some(moving(JointType::Prismatic, *coordinate, *axis, motion)),
        Joint::Fixed { rotation } => Some(SpatialJointSpec {
            kind: JointType::Fixed,
            coordinate: None,
            axis: None,
            scale: None,
            offset: None,
            motion: None,
            rotation: Some(*rotation),
        }),
        Joint::Weld => None,
    };
    SpatialBodySpec {
        name: b.name.clone(),
        parent: body_name(b.parent),
        joint_name: Some(b.joint_name.clone()),
        location: b.location,
        mass: b.mass,
        com: b.com,
        inertia: b.inertia,
        joint,
    }
}

fn frame_spec(f: &FrameRef) -> Option<FrameSpec> {
    (f.pose != Transform::IDENTITY).then_some(FrameSpec {
        rotation: f.pose.r,
        translation: f.pose.p,
    })
}

fn point_spec(
    p: &PathPoint,
    body_name: &dyn Fn(Option<usize>) -> String,
    coord_name: &dyn Fn(usize) -> String,
) -> SpatialPointSpec {
    let (conditional, moving) = match &p.kind {
        PointKind::Fixed => (None, None),
        PointKind::Conditional { coordinate, range } => (
            Some(ConditionalSpec {
                coordinate: coord_name(*coordinate),
                range: *range,
            }),
            None,
        ),
        PointKind::Moving(c) => {
            let comp = |k: usize| {
                c[k].as_ref().map(|(ci, f)| MovingComponentSpec {
                    coordinate: coord_name(*ci),
                    function: function_spec(f),
                })
            };
            let moving = MovingSpec {
                x: comp(0),
                y: comp(1),
                z: comp(2),
            };
            (None, Some(moving))
        }
    };
    SpatialPointSpec {
        name: p.name.clone(),
        body: body_name(p.frame.body),
        frame: frame_spec(&p.frame),
        location: p.location,
        conditional,
        moving,
    }
}

/// A [`Function`] as its spec.
pub(super) fn function_spec(f: &Function) -> FunctionSpec {
    let mut s = FunctionSpec::default();
    match f {
        Function::Constant(c) => s.constant = Some(*c),
        Function::Linear { slope, intercept } => {
            s.linear = Some(LinearSpec {
                slope: *slope,
                intercept: *intercept,
            })
        }
        Function::Spline(sp) => {
            let (x, y) = sp.knots();
            s.spline = Some(KnotsSpec {
                x: x.to_vec(),
                y: y.to_vec(),
            })
        }
        Function::PiecewiseLinear { x, y } => {
            s.piecewise_linear = Some(KnotsSpec {
                x: x.clone(),
                y: y.clone(),
            })
        }
        Function::Polynomial(c) => s.polynomial = Some(c.clone()),
        Function::Multiplier { scale, inner } => {
            s.multiplier = Some(Box::new(MultiplierSpec {
                scale: *scale,
                function: function_spec(inner),
            }))
        }
        Function::Compose { outer, inner } => {
            s.compose = Some(Box::new(ComposeSpec {
                outer: function_spec(outer),
                inner: function_spec(inner),
            }))
        }
    }
    s
}

fn quadrant_name(q: &Quadrant) -> String {
    match q {
        Quadrant::All => "all".into(),
        Quadrant::Side { axis, sign } => {
            let a = ["x", "y", "z"][*axis];
            if *sign < 0.0 {
                format!("-{a}")
            } else {
                a.to_string()
            }
        }
    }
}

/// YAML text of a value in the block style, with sequences of scalars (and of such
/// sequences: a 3×3 matrix) and empty collections in the flow style; null fields are left out
/// (they are the absent optional fields).
fn emit_mapping(m: &serde_yaml::Mapping, indent: usize, inline_first: bool, out: &mut String) {
    let entries: Vec<(&Value, &Value)> = m.iter().filter(|(_, v)| !v.is_null()).collect();
    for (i, (k, v)) in entries.into_iter().enumerate() {
        if i > 0 || !inline_first {
            out.push_str(&" ".repeat(indent));
        }
        out.push_str(&scalar(k));
        out.push(':');
        emit_value(v, indent, out);
    }
}

/// A mapping's value after its `key:`.
fn emit_value(v: &Value, indent: usize, out: &mut String) {
    if let Some(flow) = flow(v) {
        out.push(' ');
        out.push_str(&flow);
        out.push('\n');
        return;
    }
    out.push('\n');
    match v {
        Value::Mapping(m) => emit_mapping(m, indent + 2, false, out),
        Value::Sequence(s) => emit_sequence(s, indent + 2, out),
        Value::Tagged(t) => emit_value(&t.value, indent, out),
        _ => unreachable!("scalars are flow"),
    }
}

fn emit_sequence(s: &[Value], indent: usize, out: &mut String) {
    for item in s {
        out.push_str(&" ".repeat(indent));
        out.push('-');
        match (flow(item), item) {
            (Some(f), _) => {
                out.push(' ');
                out.push_str(&f);
                out.push('\n');
            }
            (None, Value::Mapping(m)) => {
                out.push(' ');
                emit_mapping(m, indent + 2, true, out);
            }
            (None, Value::Sequence(inner)) => {
                out.push('\n');
                emit_sequence(inner, indent + 2, out);
            }
            (None, _) => unreachable!("scalars are flow"),
        }
    }
}

/// The flow form of a scalar, of a sequence of scalars or of such sequences, of an empty
/// collection, or of a short mapping of such values; None for the rest.
fn flow(v: &Value) -> Option<String> {
    match v {
        Value::Sequence(s) if s.iter().all(|x| !is_collection(x)) => Some(format!(
            "[{}]",
            s.iter().map(flow_scalar).collect::<Vec<_>>().join(", ")
        )),
        Value::Sequence(s) if s.iter().all(|x| matches!(x, Value::Sequence(_))) => {
            let rows: Option<Vec<String>> = s.iter().map(flow).collect();
            rows.filter(|r| r.iter().all(|x| x.len() < 200))
                .map(|r| format!("[{}]", r.join(", ")))
        }
        Value::Mapping(m) => {
            let mut parts = Vec::new();
            for (k, v) in m.iter().filter(|(_, v)| !v.is_null()) {
                if matches!(v, Value::Mapping(_)) {
                    return None;
                }
                parts.push(format!("{}: {}", flow_scalar(k), flow(v)?));
            }
            let text = format!("{{{}}}", parts.join(", "));
            (text.len() <= FLOW_MAP_WIDTH).then_some(text)
        }
        Value::Sequence(_) | Value::Tagged(_) => None,
        _ => Some(scalar(v)),
    }
}

/// The longest mapping written on one line (characters).
const FLOW_MAP_WIDTH: usize = 100;

/// A scalar inside a flow collection: quoted also when it holds a flow indicator.
fn flow_scalar(v: &Value) -> String {
    match v {
        Value::String(s) if s.contains([',', '[', ']', '{', '}']) => {
            serde_json::to_string(s).expect("a string serialises")
        }
        _ => scalar(v),
    }
}

fn is_collection(v: &Value) -> bool {
    matches!(v, Value::Mapping(_) | Value::Sequence(_) | Value::Tagged(_))
}

/// A scalar's YAML text: numbers in their shortest round-trip form, strings quoted when plain
/// text would read as something else.
fn scalar(v: &Value) -> String {
    match v {
        Value::Null => "null".into(),
        Value::Bool(b) => b.to_string(),
        Value::Number(n) => n.to_string(),
        Value::String(s) => {
            let text = serde_yaml::to_string(v).unwrap_or_default();
            let text = text.strip_suffix('\n').unwrap_or(&text);
            if text.contains('\n') || s.is_empty() {
                serde_json::to_string(s).expect("a string serialises")
            } else {
                text.to_string()
            }
        }
        _ => unreachable!("not a scalar"),
    }
}
