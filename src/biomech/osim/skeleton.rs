//! The skeleton of an OpenSim model as our [`Multibody`]: bodies, frames, joints and
//! coordinates.
//!
//! Every OpenSim joint relates its parent frame F (an offset frame on the parent body) to its
//! child frame M (an offset frame on the child body) by X_FM(q). A `CustomJoint` is Simbody's
//! function-based mobilizer: X_FM = (R₁(f₁) R₂(f₂) R₃(f₃), Σ f_k t_k) — a body-fixed
//! sequence of three rotations about its rotation axes, after a translation along its three
//! translation axes in F, each amount a function of a coordinate. The other joints are the
//! same with fixed axes (`PinJoint`: z; `SliderJoint`: x; `UniversalJoint`: x then y;
//! `GimbalJoint`: x, y, z; `PlanarJoint`: translations x, y, then z).
//!
//! A joint becomes a chain of our elementary joints (prismatic and revolute, each on one
//! coordinate with its function as the [`Motion`]) through massless bodies; constant offsets
//! (the offset frames, constant transform axes) are pushed along the chain into the next
//! joint's location and axis, and what is left ends as a fixed rotation of the OpenSim body.
//! The tree is grown from the ground: a joint whose child body is already placed is reversed
//! (OpenSim does the same; the joint keeps its meaning X_FM(q)).

use super::xml::{child, child_text, elements, name, set_objects, El, Xml};
use crate::biomech::function::Function;
pub use crate::biomech::geometry::{FrameRef, Transform};
use crate::biomech::multibody::{Body, Joint, Motion, Multibody, Spatial};
use crate::biomech::vec3;
use crate::spec::SpecError;
use std::collections::HashMap;
use std::sync::Arc;

/// A coordinate of the model.
#[derive(Debug, Clone, PartialEq)]
pub struct Coordinate {
    /// Name.
    pub name: String,
    /// The joint it belongs to.
    pub joint: String,
    /// Rotational (rad), translational (m) or coupled, by OpenSim's rule.
    pub motion_type: MotionType,
    /// Range.
    pub range: [f64; 2],
    /// Default value.
    pub default_value: f64,
    /// Locked at its value.
    pub locked: bool,
    /// Clamped to its range.
    pub clamped: bool,
}

/// OpenSim's motion type of a coordinate: rotational or translational when some axis moves by
/// ±q exactly (the last such axis decides), coupled when it only enters other functions.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MotionType {
    /// An angle (rad).
    Rotational,
    /// A length (m).
    Translational,
    /// Moves axes through other functions (an angle in every model seen).
    Coupled,
}

impl MotionType {
    /// OpenSim's lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            MotionType::Rotational => "rotational",
            MotionType::Translational => "translational",
            MotionType::Coupled => "coupled",
        }
    }
}

/// q_dependent = scale · f(q_independent) (a `CoordinateCouplerConstraint`).
#[derive(Debug, Clone, PartialEq)]
pub struct Coupler {
    /// Name of the constraint.
    pub name: String,
    /// Dependent coordinate (index).
    pub dependent: usize,
    /// Independent coordinate (index).
    pub independent: usize,
    /// scale · f.
    pub function: Function,
}

/// The skeleton read from a model file.
#[derive(Debug, Clone)]
pub struct Skeleton {
    /// Multibody with one coordinate per OpenSim coordinate (dependent ones included).
    pub multibody: Multibody,
    /// Coordinates in the model's order (joints in file order, coordinates in joint order).
    pub coordinates: Vec<Coordinate>,
    /// Coupler constraints.
    pub couplers: Vec<Coupler>,
    /// OpenSim bodies: name and index of its body in the multibody.
    pub bodies: Vec<(String, usize)>,
    /// Every named frame (bodies, offset frames), by the names a socket may use.
    pub frames: HashMap<String, FrameRef>,
}

/// A step of a joint's X_FM(q).
#[derive(Debug, Clone)]
enum Step {
    Offset(Transform),
    Slide([f64; 3], usize, Motion),
    Turn([f64; 3], usize, Motion),
}

struct JointXml<'a> {
    el: El<'a>,
    name: String,
    parent: FrameRef,
    child: FrameRef,
    /// X_FM steps (no offsets at the ends).
    steps: Vec<Step>,
}

/// Reads bodies, frames, joints, coordinates and couplers of `model`; with `root`, the tree
/// is re-rooted at that body ([`reroot`]).
pub(super) fn read(x: &Xml<'_>, model: El<'_>, root: Option<&str>) -> Result<Skeleton, SpecError> {
    let body_els = set_objects(model, "BodySet");
    let mut names: HashMap<String, usize> = HashMap::new();
    for (i, b) in body_els.iter().enumerate() {
        if names.insert(name(*b).to_string(), i).is_some() {
            return Err(x.err(*b, format!("a second body named {}", name(*b))));
        }
    }
    let frames = read_frames(x, model, &names)?;
    let mut coordinates = Vec::new();
    let mut joints = Vec::new();
    for j in set_objects(model, "JointSet") {
        joints.push(read_joint(x, j, &frames, &mut coordinates)?);
    }
    let gravity = x.array::<3>(model, "gravity", Some([0.0, -9.80665, 0.0]))?;
    let (mut multibody, mut bodies) = grow_tree(x, &body_els, &joints, coordinates.len(), gravity)?;
    if let Some(root) = root {
        let couplers = read_couplers(x, model, &coordinates)?;
        let tree = Tree {
            body_els: &body_els,
            names: &names,
            multibody: &multibody,
            bodies: &bodies,
            gravity,
        };
        (multibody, bodies) = reroot(x, model, root, &tree, joints, &mut coordinates, &couplers)?;
    }
    let couplers = read_couplers(x, model, &coordinates)?;
    // frames on multibody bodies from now on
    let frames = frames
        .into_iter()
        .map(|(k, f)| {
            let body = f.body.map(|b| bodies[b].1);
            (k, FrameRef { body, ..f })
        })
        .collect();
    Ok(Skeleton {
        multibody,
        coordinates,
        couplers,
        bodies,
        frames,
    })
}

/// Bodies, the ground and every `PhysicalOffsetFrame`, by `name`, `/bodyset/name`,
/// `/jointset/joint/name` and `joint/name`.
fn read_frames(
    x: &Xml<'_>,
    model: El<'_>,
    bodies: &HashMap<String, usize>,
) -> Result<HashMap<String, FrameRef>, SpecError> {
    let mut frames = HashMap::new();
    let pose = Transform::IDENTITY;
    frames.insert("ground".to_string(), FrameRef { body: None, pose });
    for (nm, &i) in bodies {
        let f = FrameRef {
            body: Some(i),
            pose: Transform::IDENTITY,
        };
        frames.insert(nm.clone(), f);
        frames.insert(format!("bodyset/{nm}"), f);
    }
    // offset frames, which may sit on one another: resolve until nothing changes
    let offsets: Vec<El<'_>> = model
        .descendants()
        .filter(|n| n.is_element() && n.tag_name().name() == "PhysicalOffsetFrame")
        .collect();
    let mut left = offsets;
    while !left.is_empty() {
        let mut rest = Vec::new();
        for f in &left {
            let parent = child_text(*f, "socket_parent")
                .ok_or_else(|| x.err(*f, "an offset frame without <socket_parent>"))?;
            let owner = owner_name(*f);
            match lookup(&frames, parent, owner.as_deref()) {
                Some(p) => {
                    let t = Transform::from_xyz(
                        x.array::<3>(*f, "translation", Some([0.0; 3]))?,
                        x.array::<3>(*f, "orientation", Some([0.0; 3]))?,
                    );
                    let r = FrameRef {
                        body: p.body,
                        pose: p.pose.then(&t),
                    };
                    let nm = name(*f);
                    if let Some(o) = &owner {
                        frames.insert(format!("{o}/{nm}"), r);
                        frames.insert(format!("jointset/{o}/{nm}"), r);
                        frames.insert(format!("bodyset/{o}/{nm}"), r);
                    }
                    frames.entry(nm.to_string()).or_insert(r);
                }
                None => rest.push(*f),
            }
        }
        if rest.len() == left.len() {
            let f = rest[0];
            let p = child_text(f, "socket_parent").unwrap_or("");
            return Err(x.err(
                f,
                format!("socket_parent `{p}` names no frame of the model"),
            ));
        }
        left = rest;
    }
    Ok(frames)
}

/// The named component (joint, body) an offset frame belongs to.
fn owner_name(f: El<'_>) -> Option<String> {
    f.ancestors()
        .skip(1)
        .find(|a| a.is_element() && a.attribute("name").is_some())
        .map(|a| name(a).to_string())
}

/// A frame by socket path (absolute `/bodyset/b`, relative `../../bodyset/b`, or a name),
/// relative to `owner` (a joint's own frames first).
pub(super) fn lookup(
    frames: &HashMap<String, FrameRef>,
    path: &str,
    owner: Option<&str>,
) -> Option<FrameRef> {
    let mut p = path.trim();
    loop {
        let q = p
            .trim_start_matches("../")
            .trim_start_matches("./")
            .trim_start_matches('/');
        if q == p {
            break;
        }
        p = q;
    }
    if p == ".." || p == "." {
        p = "";
    }
    if let Some(o) = owner {
        let own = if p.is_empty() {
            frames.get(o)
        } else {
            frames.get(&format!("{o}/{p}"))
        };
        if let Some(f) = own {
            return Some(*f);
        }
    }
    frames.get(p).copied()
}

fn read_joint<'a>(
    x: &Xml<'a>,
    j: El<'a>,
    frames: &HashMap<String, FrameRef>,
    coordinates: &mut Vec<Coordinate>,
) -> Result<JointXml<'a>, SpecError> {
    let jname = name(j).to_string();
    let frame = |tag: &str| -> Result<FrameRef, SpecError> {
        let s = child_text(j, tag).ok_or_else(|| x.err(j, format!("missing <{tag}>")))?;
        lookup(frames, s, Some(&jname))
            .ok_or_else(|| x.err(j, format!("{tag} `{s}` names no frame of the model")))
    };
    let (parent, childf) = (frame("socket_parent_frame")?, frame("socket_child_frame")?);
    // the joint's coordinates, indexed in the model's order: a CustomJoint's in the order
    // its transform axes name them (as OpenSim reorders them)
    let first = coordinates.len();
    let mut read: Vec<(El<'a>, Coordinate)> = Vec::new();
    if let Some(cs) = child(j, "coordinates") {
        for c in elements(cs).filter(|c| c.tag_name().name() == "Coordinate") {
            let cname = name(c).to_string();
            if coordinates
                .iter()
                .chain(read.iter().map(|r| &r.1))
                .any(|o| o.name == cname)
            {
                return Err(x.err(c, format!("a second coordinate named {cname}")));
            }
            let pi = std::f64::consts::PI;
            read.push((
                c,
                Coordinate {
                    name: cname,
                    joint: jname.clone(),
                    motion_type: MotionType::Rotational,
                    range: x.array::<2>(c, "range", Some([-pi, pi]))?,
                    default_value: x.number(c, "default_value", Some(0.0))?,
                    locked: x.flag(c, "locked", false)?,
                    clamped: x.flag(c, "clamped", true)?,
                },
            ));
        }
    }
    if j.tag_name().name() == "CustomJoint" {
        let order = transform_axes(x, j)?
            .iter()
            .flat_map(|a| {
                child_text(*a, "coordinates")
                    .unwrap_or("")
                    .split_whitespace()
            })
            .fold(Vec::<&str>::new(), |mut v, n| {
                if !v.contains(&n) {
                    v.push(n);
                }
                v
            });
        let rank = |c: &Coordinate| {
            order
                .iter()
                .position(|n| *n == c.name)
                .unwrap_or(usize::MAX)
        };
        read.sort_by_key(|(_, c)| rank(c));
    }
    let mut local: HashMap<String, usize> = HashMap::new();
    for (_, c) in read {
        local.insert(c.name.clone(), coordinates.len());
        coordinates.push(c);
    }
    let n_local = coordinates.len() - first;
    let fixed_axes = |axes: &[(usize, [f64; 3], bool)]| -> Result<Vec<Step>, SpecError> {
        if n_local != axes.len() {
            return Err(x.err(
                j,
                format!(
                    "a {} has {} coordinates, not {n_local}",
                    j.tag_name().name(),
                    axes.len()
                ),
            ));
        }
        Ok(axes
            .iter()
            .map(|&(k, a, turn)| {
                if turn {
                    Step::Turn(a, first + k, Motion::Identity)
                } else {
                    Step::Slide(a, first + k, Motion::Identity)
                }
            })
            .collect())
    };
    const X: [f64; 3] = [1.0, 0.0, 0.0];
    const Y: [f64; 3] = [0.0, 1.0, 0.0];
    const Z: [f64; 3] = [0.0, 0.0, 1.0];
    let steps = match j.tag_name().name() {
        "CustomJoint" => custom_steps(x, j, &local)?,
        "WeldJoint" => fixed_axes(&[])?,
        "PinJoint" => fixed_axes(&[(0, Z, true)])?,
        "SliderJoint" => fixed_axes(&[(0, X, false)])?,
        "UniversalJoint" => fixed_axes(&[(0, X, true), (1, Y, true)])?,
        "GimbalJoint" => fixed_axes(&[(0, X, true), (1, Y, true), (2, Z, true)])?,
        "PlanarJoint" => fixed_axes(&[(1, X, false), (2, Y, false), (0, Z, true)])?,
        other => {
            return Err(x.err(
                j,
                format!(
                    "joint class {other} is not supported yet (CustomJoint, PinJoint, WeldJoint, \
                     SliderJoint, UniversalJoint, GimbalJoint and PlanarJoint are; a FreeJoint \
                     or BallJoint can be written as a CustomJoint)"
                ),
            ))
        }
    };
    for c in first..coordinates.len() {
        coordinates[c].motion_type = motion_type(&steps, c);
    }
    Ok(JointXml {
        el: j,
        name: jname,
        parent,
        child: childf,
        steps,
    })
}

/// The steps of a CustomJoint's SpatialTransform: translations (in F), then the body-fixed
/// rotations.
fn custom_steps(
    x: &Xml<'_>,
    j: El<'_>,
    local: &HashMap<String, usize>,
) -> Result<Vec<Step>, SpecError> {
    let axes = transform_axes(x, j)?;
    let mut translations = Vec::new();
    let mut rotations = Vec::new();
    for a in axes {
        let turn = name(a).starts_with("rotation");
        let coords: Vec<&str> = child_text(a, "coordinates")
            .map(|t| t.split_whitespace().collect())
            .unwrap_or_default();
        let axis = x.array::<3>(a, "axis", None)?;
        let norm = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
        if norm < 1e-12 {
            return Err(x.err(a, "a zero axis"));
        }
        let axis = axis.map(|v| v / norm);
        let f = match x.function_in(a, &["coordinates", "axis"])? {
            Some(f) => f,
            None if coords.len() == 1 => Function::identity(),
            None => Function::Constant(0.0),
        };
        let step = match (coords.as_slice(), f.constant()) {
            (_, Some(c)) => {
                if c == 0.0 {
                    continue;
                }
                if turn {
                    Step::Offset(Transform {
                        r: vec3::axis_angle(axis, c),
                        p: [0.0; 3],
                    })
                } else {
                    Step::Offset(Transform {
                        r: Transform::IDENTITY.r,
                        p: axis.map(|v| v * c),
                    })
                }
            }
            ([c], None) => {
                let k = *local.get(*c).ok_or_else(|| {
                    x.err(
                        a,
                        format!("coordinate `{c}` is not one of joint {}'s", name(j)),
                    )
                })?;
                let m = motion(f);
                if turn {
                    Step::Turn(axis, k, m)
                } else {
                    Step::Slide(axis, k, m)
                }
            }
            _ => {
                return Err(x.err(
                    a,
                    format!(
                        "a transform axis of {} coordinates: only functions of one coordinate \
                         are supported",
                        coords.len()
                    ),
                ))
            }
        };
        if turn {
            rotations.push(step);
        } else {
            translations.push(step);
        }
    }
    translations.extend(rotations);
    Ok(translations)
}

/// A CustomJoint's transform axes in OpenSim's order (rotation1..3, translation1..3).
fn transform_axes<'a>(x: &Xml<'a>, j: El<'a>) -> Result<Vec<El<'a>>, SpecError> {
    const SLOTS: [&str; 6] = [
        "rotation1",
        "rotation2",
        "rotation3",
        "translation1",
        "translation2",
        "translation3",
    ];
    let st = x.need(j, "SpatialTransform")?;
    let mut axes = Vec::new();
    for a in elements(st).filter(|a| a.tag_name().name() == "TransformAxis") {
        let slot = SLOTS.iter().position(|s| *s == name(a)).ok_or_else(|| {
            x.err(
                a,
                format!(
                    "a TransformAxis named `{}` (rotation1..3, translation1..3)",
                    name(a)
                ),
            )
        })?;
        axes.push((slot, a));
    }
    axes.sort_by_key(|(s, _)| *s);
    Ok(axes.into_iter().map(|(_, a)| a).collect())
}

/// OpenSim's motion type of coordinate `c` from the joint's steps: the last axis moved by
/// ±q decides; an axis moved otherwise makes it coupled if nothing else decided.
fn motion_type(steps: &[Step], c: usize) -> MotionType {
    let mut mt = None;
    for s in steps {
        let (turn, m) = match s {
            Step::Turn(_, k, m) if *k == c => (true, m),
            Step::Slide(_, k, m) if *k == c => (false, m),
            _ => continue,
        };
        let pure = match m {
            Motion::Identity => true,
            Motion::Linear { scale, .. } => scale.abs() == 1.0,
            Motion::Function(_) => false,
        };
        if pure {
            mt = Some(if turn {
                MotionType::Rotational
            } else {
                MotionType::Translational
            });
        } else if mt.is_none() {
            mt = Some(MotionType::Coupled);
        }
    }
    mt.unwrap_or(MotionType::Coupled)
}

/// A function as a joint motion (identity and linear without a table).
pub(super) fn motion(f: Function) -> Motion {
    match f {
        Function::Linear { slope, intercept } if slope == 1.0 && intercept == 0.0 => {
            Motion::Identity
        }
        Function::Linear { slope, intercept } => Motion::Linear {
            scale: slope,
            offset: intercept,
        },
        f => Motion::Function(Arc::new(f)),
    }
}

/// Places the bodies from the ground outwards, each joint forwards or reversed.
fn grow_tree(
    x: &Xml<'_>,
    body_els: &[El<'_>],
    joints: &[JointXml<'_>],
    ndof: usize,
    gravity: [f64; 3],
) -> Result<(Multibody, Vec<(String, usize)>), SpecError> {
    let mut placed: Vec<Option<usize>> = vec![None; body_els.len()];
    let mut used = vec![false; joints.len()];
    let mut out: Vec<Body> = Vec::new();
    let is_placed =
        |placed: &[Option<usize>], b: Option<usize>| b.is_none_or(|i| placed[i].is_some());
    loop {
        let mut progress = false;
        for (ji, j) in joints.iter().enumerate() {
            if used[ji] {
                continue;
            }
            let (pp, cp) = (
                is_placed(&placed, j.parent.body),
                is_placed(&placed, j.child.body),
            );
            let (from, to, steps) = match (pp, cp) {
                (true, false) => (j.parent, j.child, j.steps.clone()),
                (false, true) => (j.child, j.parent, reversed(&j.steps)),
                (true, true) => {
                    return Err(x.err(
                        j.el,
                        format!(
                            "joint {} closes a kinematic loop (both of its bodies are already \
                             connected to the ground); loops are not supported",
                            j.name
                        ),
                    ))
                }
                (false, false) => continue,
            };
            let parent = from.body.map(|b| placed[b].expect("placed"));
            let mut chain = vec![Step::Offset(from.pose)];
            chain.extend(steps);
            chain.push(Step::Offset(to.pose.inverse()));
            let b = to.body.expect("the ground is always placed");
            let e = body_els[b];
            let mass = x.number(e, "mass", Some(0.0))?;
            let com = x.array::<3>(e, "mass_center", Some([0.0; 3]))?;
            let i6 = x.array::<6>(e, "inertia", Some([0.0; 6]))?;
            let inertia = [
                [i6[0], i6[3], i6[4]],
                [i6[3], i6[1], i6[5]],
                [i6[4], i6[5], i6[2]],
            ];
            let last = emit(&mut out, parent, &chain, &j.name, |location, joint| Body {
                name: name(e).to_string(),
                parent: None,
                joint,
                joint_name: j.name.clone(),
                location,
                mass,
                com,
                inertia,
            });
            placed[b] = Some(last);
            used[ji] = true;
            progress = true;
        }
        if !progress {
            break;
        }
    }
    if let Some(b) = placed.iter().position(|p| p.is_none()) {
        return Err(x.err(
            body_els[b],
            format!(
                "body {} is not connected to the ground by joints",
                name(body_els[b])
            ),
        ));
    }
    let bodies = body_els
        .iter()
        .zip(&placed)
        .map(|(e, p)| (name(*e).to_string(), p.expect("placed")))
        .collect();
    Ok((
        Multibody {
            bodies: out,
            ndof,
            gravity,
        },
        bodies,
    ))
}

/// A grown tree and what it was grown from.
struct Tree<'t, 'a> {
    body_els: &'t [El<'a>],
    names: &'t HashMap<String, usize>,
    multibody: &'t Multibody,
    bodies: &'t [(String, usize)],
    gravity: [f64; 3],
}

/// The tree grown again from `root`, welded to the ground where the default posture puts it:
/// the joint that held root's branch to the ground (a free pelvis) is dropped with its
/// coordinates, and the joints between root and that branch's old base are reversed (as
/// Moco's squat-to-stand model is built, the foot welded to the floor). `coordinates` loses
/// the dropped joint's coordinates.
fn reroot(
    x: &Xml<'_>,
    model: El<'_>,
    root: &str,
    tree: &Tree<'_, '_>,
    mut joints: Vec<JointXml<'_>>,
    coordinates: &mut Vec<Coordinate>,
    couplers: &[Coupler],
) -> Result<(Multibody, Vec<(String, usize)>), SpecError> {
    let Some(&rb) = tree.names.get(root) else {
        let hint = crate::spec::nearest(root, tree.names.keys().map(String::as_str))
            .map(|n| format!("; did you mean `{n}`?"))
            .unwrap_or_default();
        return Err(x.err(model, format!("root: the model has no body {root}{hint}")));
    };
    let mut q0: Vec<f64> = coordinates.iter().map(|c| c.default_value).collect();
    for k in couplers {
        q0[k.dependent] = k.function.value(q0[k.independent]);
    }
    let mb = tree.multibody;
    let k = mb.kinematics::<f64, Spatial>(&q0, &vec![0.0; q0.len()]);
    let i = tree.bodies[rb].1;
    let pose = Transform {
        r: k.rot[i],
        p: k.origin[i],
    };
    let mut top = i;
    while let Some(p) = mb.bodies[top].parent {
        top = p;
    }
    let dropped = mb.bodies[top].joint_name.clone();
    let ji = joints
        .iter()
        .position(|j| j.name == dropped)
        .expect("every body hangs on a joint of the file");
    let old = joints.remove(ji);
    joints.push(JointXml {
        el: old.el,
        name: format!("ground_{root}"),
        parent: FrameRef { body: None, pose },
        child: FrameRef {
            body: Some(rb),
            pose: Transform::IDENTITY,
        },
        steps: Vec::new(),
    });
    // the dropped joint's coordinates go; the others close up
    let mut index = vec![usize::MAX; coordinates.len()];
    let mut n = 0;
    for (c, coord) in coordinates.iter().enumerate() {
        if coord.joint != dropped {
            index[c] = n;
            n += 1;
        }
    }
    for j in &mut joints {
        for s in &mut j.steps {
            if let Step::Slide(_, c, _) | Step::Turn(_, c, _) = s {
                *c = index[*c];
            }
        }
    }
    coordinates.retain(|c| c.joint != dropped);
    grow_tree(x, tree.body_els, &joints, n, tree.gravity)
}

/// The steps of X_MF(q) = X_FM(q)⁻¹.
fn reversed(steps: &[Step]) -> Vec<Step> {
    steps
        .iter()
        .rev()
        .map(|s| match s {
            Step::Offset(t) => Step::Offset(t.inverse()),
            Step::Slide(a, c, m) => Step::Slide(a.map(|v| -v), *c, m.clone()),
            Step::Turn(a, c, m) => Step::Turn(a.map(|v| -v), *c, m.clone()),
        })
        .collect()
}

/// Appends the bodies of `chain` below `parent`: a massless body for every slide and turn,
/// then the body `last(location, joint)`. Returns the index of that body.
fn emit(
    out: &mut Vec<Body>,
    parent: Option<usize>,
    chain: &[Step],
    joint_name: &str,
    last: impl FnOnce([f64; 3], Joint) -> Body,
) -> usize {
    let mut pending = Transform::IDENTITY;
    let mut parent = parent;
    for s in chain {
        let (axis, c, m, turn) = match s {
            Step::Offset(t) => {
                pending = pending.then(t);
                continue;
            }
            Step::Slide(a, c, m) => (a, *c, m, false),
            Step::Turn(a, c, m) => (a, *c, m, true),
        };
        let axis = vec3::mul(&pending.r, *axis);
        let joint = if turn {
            Joint::Revolute {
                coordinate: c,
                axis,
                motion: m.clone(),
            }
        } else {
            Joint::Prismatic {
                coordinate: c,
                axis,
                motion: m.clone(),
            }
        };
        out.push(Body {
            name: format!("{joint_name}#{}", out.len()),
            parent,
            joint,
            joint_name: joint_name.to_string(),
            location: pending.p,
            mass: 0.0,
            com: [0.0; 3],
            inertia: [[0.0; 3]; 3],
        });
        parent = Some(out.len() - 1);
        pending.p = [0.0; 3];
    }
    let joint = if pending.r == Transform::IDENTITY.r {
        Joint::Weld
    } else {
        Joint::Fixed {
            rotation: pending.r,
        }
    };
    let mut b = last(pending.p, joint);
    b.parent = parent;
    out.push(b);
    out.len() - 1
}

/// The model's `CoordinateCouplerConstraint`s (other constraints are not read).
fn read_couplers(
    x: &Xml<'_>,
    model: El<'_>,
    coordinates: &[Coordinate],
) -> Result<Vec<Coupler>, SpecError> {
    let index = |e: El<'_>, tag: &str| -> Result<usize, SpecError> {
        let nm = child_text(e, tag).ok_or_else(|| x.err(e, format!("missing <{tag}>")))?;
        let names: Vec<&str> = nm.split_whitespace().collect();
        if names.len() != 1 {
            return Err(x.err(
                e,
                format!("{tag}: couplers of one independent coordinate only"),
            ));
        }
        coordinates
            .iter()
            .position(|c| c.name == names[0])
            .ok_or_else(|| x.err(e, format!("{tag}: no coordinate named {}", names[0])))
    };
    let mut out = Vec::new();
    for c in set_objects(model, "ConstraintSet") {
        if c.tag_name().name() != "CoordinateCouplerConstraint" || !x.flag(c, "isEnforced", true)? {
            continue;
        }
        let f = x.function(x.need(c, "coupled_coordinates_function")?)?;
        let scale = x.number(c, "scale_factor", Some(1.0))?;
        let dependent = index(c, "dependent_coordinate_name")?;
        let independent = index(c, "independent_coordinate_names")?;
        let chained = out.iter().any(|k: &Coupler| {
            k.dependent == dependent || k.dependent == independent || k.independent == dependent
        });
        if dependent == independent || chained {
            return Err(x.err(
                c,
                format!(
                    "coupler {}: {} would follow a coordinate that is itself coupled (or \
                     itself); only one level of couplers is supported",
                    name(c),
                    coordinates[dependent].name
                ),
            ));
        }
        out.push(Coupler {
            name: name(c).to_string(),
            dependent,
            independent,
            function: if scale == 1.0 {
                f
            } else {
                Function::Multiplier {
                    scale,
                    inner: Box::new(f),
                }
            },
        });
    }
    Ok(out)
}
