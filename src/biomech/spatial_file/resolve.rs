//! The 3-D form of the model file → [`Model`] (through [`Model::new`]), every error located
//! at its field.

use super::*;
use crate::biomech::function::{Function, Spline};
use crate::biomech::geometry::{
    FrameRef, PathCoordinate, PathPoint, PathWrap, PointKind, Transform, WrapObject, WrapShape,
};
use crate::biomech::model::{Model, Muscle};
use crate::biomech::multibody::{Body, Joint, Motion, Multibody};
use crate::biomech::muscle::{Activation, MuscleParams};
use crate::biomech::wrap::{PlaneMethod, Quadrant};
use crate::biomech::{checks, ModelSettings};
use crate::spec::{nearest, Locator, SpecError};
use std::path::Path;
use std::sync::Arc;

/// How far from unit length an axis, and from orthonormal a rotation, may be.
const UNIT_TOLERANCE: f64 = 1e-6;

/// Parses model-file text in the 3-D form and applies `settings`; `file` names it in
/// messages.
pub fn load_str(src: &str, file: &Path, settings: &ModelSettings) -> Result<Model, SpecError> {
    if let Some(at) = Locator::nesting_too_deep(src) {
        return Err(crate::spec::too_deep_error(file, at));
    }
    let spec: SpatialModelSpec =
        serde_yaml::from_str(src).map_err(|e| crate::biomech::yaml_error(e, file))?;
    let cx = Cx {
        file,
        src,
        loc: std::cell::OnceCell::new(),
    };
    let mut model = resolve(&spec, &cx)?;
    if let Err((field, m)) = settings.check() {
        return Err(cx.err(field, m));
    }
    settings.apply(&mut model);
    Ok(model)
}

/// Where errors go: the file, and the index of its fields, built for the first error (a
/// large file loads faster without it).
struct Cx<'a> {
    file: &'a Path,
    src: &'a str,
    loc: std::cell::OnceCell<Locator>,
}

impl Cx<'_> {
    fn err(&self, path: &str, msg: impl Into<String>) -> SpecError {
        let loc = self.loc.get_or_init(|| Locator::new(self.src));
        crate::biomech::err(self.file, loc, path, msg)
    }

    /// Every value finite.
    fn finite(&self, path: &str, values: &[f64]) -> Result<(), SpecError> {
        match values.iter().find(|v| !v.is_finite()) {
            Some(v) => Err(self.err(path, format!("must be finite, got {v}"))),
            None => Ok(()),
        }
    }

    /// A unit vector (within [`UNIT_TOLERANCE`]).
    fn unit(&self, path: &str, a: [f64; 3]) -> Result<(), SpecError> {
        self.finite(path, &a)?;
        let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
        if (n - 1.0).abs() > UNIT_TOLERANCE {
            return Err(self.err(
                path,
                format!("the axis must be a unit vector, its length is {n}"),
            ));
        }
        Ok(())
    }

    /// A rotation matrix (orthonormal rows within [`UNIT_TOLERANCE`], determinant +1).
    fn rotation(&self, path: &str, r: &[[f64; 3]; 3]) -> Result<(), SpecError> {
        self.finite(path, r.as_flattened())?;
        for i in 0..3 {
            for j in 0..3 {
                let d: f64 = (0..3).map(|k| r[i][k] * r[j][k]).sum();
                let want = if i == j { 1.0 } else { 0.0 };
                if (d - want).abs() > UNIT_TOLERANCE {
                    return Err(
                        self.err(path, "not a rotation matrix: its rows are not orthonormal")
                    );
                }
            }
        }
        let det = crate::biomech::vec3::dot(r[0], crate::biomech::vec3::cross(r[1], r[2]));
        if det < 0.0 {
            return Err(self.err(
                path,
                "not a rotation matrix: it is a reflection (determinant −1)",
            ));
        }
        Ok(())
    }

    fn frame(&self, path: &str, f: &Option<FrameSpec>) -> Result<Transform, SpecError> {
        match f {
            None => Ok(Transform::IDENTITY),
            Some(f) => {
                self.rotation(&format!("{path}.rotation"), &f.rotation)?;
                self.finite(&format!("{path}.translation"), &f.translation)?;
                Ok(Transform {
                    r: f.rotation,
                    p: f.translation,
                })
            }
        }
    }
}

/// `name`'s index in `names`, or a located error with a did-you-mean.
fn lookup<'a>(
    cx: &Cx,
    path: &str,
    what: &str,
    name: &str,
    names: impl Iterator<Item = &'a str> + Clone,
) -> Result<usize, SpecError> {
    names.clone().position(|n| n == name).ok_or_else(|| {
        let hint = nearest(name, names)
            .map(|n| format!("; did you mean `{n}`?"))
            .unwrap_or_default();
        cx.err(path, format!("unknown {what} '{name}'{hint}"))
    })
}

/// A body by name (`ground` = None).
fn body(cx: &Cx, path: &str, bodies: &[Body], name: &str) -> Result<Option<usize>, SpecError> {
    if name == "ground" {
        return Ok(None);
    }
    let names = bodies.iter().map(|b| b.name.as_str()).chain(["ground"]);
    lookup(cx, path, "body", name, names).map(Some)
}

fn resolve(spec: &SpatialModelSpec, cx: &Cx) -> Result<Model, SpecError> {
    if spec.dimensions != 3 {
        return Err(cx.err(
            "dimensions",
            format!(
                "dimensions must be 3 (the 3-D form; leave it out for the planar form), got {}",
                spec.dimensions
            ),
        ));
    }
    if spec.coordinates.is_empty() {
        return Err(cx.err("coordinates", "a model needs at least one coordinate"));
    }
    cx.finite("gravity", &spec.gravity)?;
    crate::biomech::check_coordinates(&spec.coordinates, &|p, m| cx.err(p, m))?;
    let path_coordinates = resolve_path_coordinates(spec, cx)?;
    let bodies = resolve_bodies(spec, cx)?;
    let wrap_objects = resolve_wrap_objects(spec, &bodies, cx)?;
    let muscles = resolve_muscles(spec, &bodies, &wrap_objects, cx)?;
    let a = spec.activation;
    crate::biomech::check_activation(&a, &|p, m| cx.err(p, m))?;
    let model = Model::new(
        spec.name.clone(),
        Multibody {
            bodies,
            ndof: spec.coordinates.len(),
            gravity: spec.gravity,
        },
        spec.coordinates.clone(),
        muscles,
        Activation {
            tau_a: a.tau_a,
            tau_d: a.tau_d,
            b: a.b,
        },
        wrap_objects,
        path_coordinates,
    );
    let q = checks::reference_posture(&spec.coordinates);
    checks::check_inertia(&model, &q, &|p, m| cx.err(p, m))?;
    Ok(model)
}

/// A function spec: exactly one kind, with valid knots.
fn resolve_function(cx: &Cx, path: &str, f: &FunctionSpec) -> Result<Function, SpecError> {
    let kinds = [
        f.constant.is_some(),
        f.linear.is_some(),
        f.spline.is_some(),
        f.piecewise_linear.is_some(),
        f.polynomial.is_some(),
        f.multiplier.is_some(),
        f.compose.is_some(),
    ];
    if kinds.iter().filter(|k| **k).count() != 1 {
        return Err(cx.err(
            path,
            "a function is exactly one of constant, linear, spline, piecewise_linear, \
             polynomial, multiplier, compose",
        ));
    }
    let knots = |k: &KnotsSpec, p: String, min: usize| -> Result<(), SpecError> {
        if k.x.len() != k.y.len() || k.x.len() < min {
            return Err(cx.err(
                &p,
                format!(
                    "x and y need the same number of knots, at least {min}; got {} and {}",
                    k.x.len(),
                    k.y.len()
                ),
            ));
        }
        cx.finite(&format!("{p}.x"), &k.x)?;
        cx.finite(&format!("{p}.y"), &k.y)?;
        if k.x.windows(2).any(|w| w[1] < w[0]) {
            return Err(cx.err(&format!("{p}.x"), "the knots must not decrease"));
        }
        Ok(())
    };
    if let Some(c) = f.constant {
        cx.finite(&format!("{path}.constant"), &[c])?;
        return Ok(Function::Constant(c));
    }
    if let Some(l) = &f.linear {
        cx.finite(&format!("{path}.linear"), &[l.slope, l.intercept])?;
        return Ok(Function::Linear {
            slope: l.slope,
            intercept: l.intercept,
        });
    }
    if let Some(k) = &f.spline {
        knots(k, format!("{path}.spline"), 2)?;
        let s = Spline::simm(k.x.clone(), k.y.clone()).expect("knots checked");
        return Ok(Function::Spline(s));
    }
    if let Some(k) = &f.piecewise_linear {
        knots(k, format!("{path}.piecewise_linear"), 1)?;
        return Ok(Function::PiecewiseLinear {
            x: k.x.clone(),
            y: k.y.clone(),
        });
    }
    if let Some(c) = &f.polynomial {
        cx.finite(&format!("{path}.polynomial"), c)?;
        return Ok(Function::Polynomial(c.clone()));
    }
    if let Some(m) = &f.multiplier {
        cx.finite(&format!("{path}.multiplier.scale"), &[m.scale])?;
        let inner = resolve_function(cx, &format!("{path}.multiplier.function"), &m.function)?;
        return Ok(Function::Multiplier {
            scale: m.scale,
            inner: Box::new(inner),
        });
    }
    let c = f.compose.as_ref().expect("one kind");
    Ok(Function::Compose {
        outer: Box::new(resolve_function(
            cx,
            &format!("{path}.compose.outer"),
            &c.outer,
        )?),
        inner: Box::new(resolve_function(
            cx,
            &format!("{path}.compose.inner"),
            &c.inner,
        )?),
    })
}

fn resolve_path_coordinates(
    spec: &SpatialModelSpec,
    cx: &Cx,
) -> Result<Vec<PathCoordinate>, SpecError> {
    let solved = || spec.coordinates.iter().map(|c| c.name.as_str());
    let mut out = Vec::new();
    for (i, pc) in spec.path_coordinates.iter().enumerate() {
        let p = format!("path_coordinates[{i}]");
        if spec.path_coordinates[..i].iter().any(|o| o.name == pc.name) {
            return Err(cx.err(
                &format!("{p}.name"),
                format!("duplicate path coordinate '{}'", pc.name),
            ));
        }
        let follows = lookup(
            cx,
            &format!("{p}.follows"),
            "coordinate",
            &pc.follows,
            solved(),
        )?;
        let function = match &pc.function {
            None => None,
            Some(f) => Some(resolve_function(cx, &format!("{p}.function"), f)?),
        };
        if pc.range.iter().any(|v| v.is_nan()) || pc.range[0] > pc.range[1] {
            return Err(cx.err(
                &format!("{p}.range"),
                format!("range must be [lower, upper], got {:?}", pc.range),
            ));
        }
        out.push(PathCoordinate {
            solved: follows,
            function,
            range: pc.range,
        });
    }
    Ok(out)
}

/// The bodies, parents first; every coordinate drives at least one joint.
fn resolve_bodies(spec: &SpatialModelSpec, cx: &Cx) -> Result<Vec<Body>, SpecError> {
    let mut bodies: Vec<Body> = Vec::new();
    let mut used = vec![false; spec.coordinates.len()];
    for (i, b) in spec.bodies.iter().enumerate() {
        let bp = format!("bodies[{i}]");
        if b.name == "ground" || bodies.iter().any(|x| x.name == b.name) {
            return Err(cx.err(
                &format!("{bp}.name"),
                format!("duplicate body name '{}'", b.name),
            ));
        }
        let parent =
            body(cx, &format!("{bp}.parent"), &bodies, &b.parent).map_err(|e| SpecError {
                message: format!("{} (parents must come first)", e.message),
                ..e
            })?;
        if !(b.mass.is_finite() && b.mass >= 0.0) {
            return Err(cx.err(
                &format!("{bp}.mass"),
                format!("mass must be finite and not negative, got {}", b.mass),
            ));
        }
        cx.finite(&format!("{bp}.location"), &b.location)?;
        cx.finite(&format!("{bp}.com"), &b.com)?;
        cx.finite(&format!("{bp}.inertia"), b.inertia.as_flattened())?;
        let joint = match &b.joint {
            None => Joint::Weld,
            Some(j) => resolve_joint(spec, cx, &format!("{bp}.joint"), j, &mut used)?,
        };
        bodies.push(Body {
            name: b.name.clone(),
            parent,
            joint,
            location: b.location,
            mass: b.mass,
            com: b.com,
            inertia: b.inertia,
            joint_name: b
                .joint_name
                .clone()
                .unwrap_or_else(|| format!("{}_{}", b.parent, b.name)),
        });
    }
    if let Some(c) = used.iter().position(|u| !u) {
        return Err(cx.err(
            &format!("coordinates[{c}]"),
            format!("coordinate '{}' drives no joint", spec.coordinates[c].name),
        ));
    }
    Ok(bodies)
}

fn resolve_joint(
    spec: &SpatialModelSpec,
    cx: &Cx,
    jp: &str,
    j: &SpatialJointSpec,
    used: &mut [bool],
) -> Result<Joint, SpecError> {
    let moving = matches!(j.kind, JointType::Revolute | JointType::Prismatic);
    let fields = [
        ("coordinate", j.coordinate.is_some(), moving),
        ("axis", j.axis.is_some(), moving),
        ("scale", j.scale.is_some(), moving),
        ("offset", j.offset.is_some(), moving),
        ("motion", j.motion.is_some(), moving),
        ("rotation", j.rotation.is_some(), j.kind == JointType::Fixed),
    ];
    let kind = serde_yaml::to_value(j.kind)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_default();
    for (f, present, allowed) in fields {
        if present && !allowed {
            return Err(cx.err(&format!("{jp}.{f}"), format!("a {kind} joint has no `{f}`")));
        }
    }
    match j.kind {
        JointType::Weld => Ok(Joint::Weld),
        JointType::Fixed => {
            let Some(r) = &j.rotation else {
                return Err(cx.err(jp, "a fixed joint needs `rotation`"));
            };
            cx.rotation(&format!("{jp}.rotation"), r)?;
            Ok(Joint::Fixed { rotation: *r })
        }
        JointType::Revolute | JointType::Prismatic => {
            let (Some(name), Some(axis)) = (&j.coordinate, j.axis) else {
                return Err(cx.err(jp, format!("a {kind} joint needs `coordinate` and `axis`")));
            };
            let names = spec.coordinates.iter().map(|c| c.name.as_str());
            let coordinate = lookup(cx, &format!("{jp}.coordinate"), "coordinate", name, names)?;
            used[coordinate] = true;
            cx.unit(&format!("{jp}.axis"), axis)?;
            let motion = match (j.scale, j.offset, &j.motion) {
                (None, None, None) => Motion::Identity,
                (_, _, Some(_)) if j.scale.is_some() || j.offset.is_some() => {
                    return Err(cx.err(
                        &format!("{jp}.motion"),
                        "give either `motion` or `scale` and `offset`",
                    ))
                }
                (_, _, Some(f)) => {
                    Motion::Function(Arc::new(resolve_function(cx, &format!("{jp}.motion"), f)?))
                }
                (scale, offset, None) => {
                    let (scale, offset) = (scale.unwrap_or(1.0), offset.unwrap_or(0.0));
                    cx.finite(&format!("{jp}.scale"), &[scale, offset])?;
                    Motion::Linear { scale, offset }
                }
            };
            Ok(if j.kind == JointType::Revolute {
                Joint::Revolute {
                    coordinate,
                    axis,
                    motion,
                }
            } else {
                Joint::Prismatic {
                    coordinate,
                    axis,
                    motion,
                }
            })
        }
    }
}

fn resolve_wrap_objects(
    spec: &SpatialModelSpec,
    bodies: &[Body],
    cx: &Cx,
) -> Result<Vec<WrapObject>, SpecError> {
    let mut out = Vec::new();
    for (i, w) in spec.wrap_objects.iter().enumerate() {
        let p = format!("wrap_objects[{i}]");
        if spec.wrap_objects[..i].iter().any(|o| o.name == w.name) {
            return Err(cx.err(
                &format!("{p}.name"),
                format!("duplicate wrap object '{}'", w.name),
            ));
        }
        let b = body(cx, &format!("{p}.body"), bodies, &w.body)?;
        let pose = cx.frame(&format!("{p}.frame"), &w.frame)?;
        let positive = |f: &str, v: &[f64]| -> Result<(), SpecError> {
            match v.iter().find(|v| !(v.is_finite() && **v > 0.0)) {
                Some(v) => Err(cx.err(&format!("{p}.{f}"), format!("must be positive, got {v}"))),
                None => Ok(()),
            }
        };
        let shape = match (&w.cylinder, &w.sphere, &w.ellipsoid) {
            (Some(c), None, None) => {
                positive("cylinder", &[c.radius, c.length])?;
                WrapShape::Cylinder {
                    radius: c.radius,
                    length: c.length,
                }
            }
            (None, Some(s), None) => {
                positive("sphere.radius", &[s.radius])?;
                WrapShape::Sphere { radius: s.radius }
            }
            (None, None, Some(e)) => {
                positive("ellipsoid.dimensions", &e.dimensions)?;
                WrapShape::Ellipsoid {
                    dimensions: e.dimensions,
                }
            }
            _ => {
                return Err(cx.err(
                    &p,
                    "a wrap object is exactly one of cylinder, sphere, ellipsoid",
                ))
            }
        };
        let quadrant = Quadrant::parse(&w.quadrant).ok_or_else(|| {
            cx.err(
                &format!("{p}.quadrant"),
                format!(
                    "quadrant must be all, x, -x, y, -y, z or -z, got '{}'",
                    w.quadrant
                ),
            )
        })?;
        out.push(WrapObject {
            name: w.name.clone(),
            frame: FrameRef { body: b, pose },
            shape,
            quadrant,
            active: w.active,
        });
    }
    Ok(out)
}

fn resolve_muscles(
    spec: &SpatialModelSpec,
    bodies: &[Body],
    objects: &[WrapObject],
    cx: &Cx,
) -> Result<Vec<Muscle>, SpecError> {
    let mut muscles = Vec::new();
    for (i, m) in spec.muscles.iter().enumerate() {
        let mp = format!("muscles[{i}]");
        if spec.muscles[..i].iter().any(|x| x.name == m.name) {
            return Err(cx.err(
                &format!("{mp}.name"),
                format!("duplicate muscle '{}'", m.name),
            ));
        }
        crate::biomech::check_positive(
            &mp,
            &[
                ("max_isometric_force", m.max_isometric_force),
                ("optimal_fiber_length", m.optimal_fiber_length),
                ("tendon_slack_length", m.tendon_slack_length),
                ("max_contraction_velocity", m.max_contraction_velocity),
                ("active_force_width_scale", m.active_force_width_scale),
            ],
            &|p, msg| cx.err(p, msg),
        )?;
        if !(0.0..std::f64::consts::FRAC_PI_2).contains(&m.pennation_angle) {
            return Err(cx.err(
                &format!("{mp}.pennation_angle"),
                format!(
                    "pennation_angle must be in [0, π/2) rad, got {}",
                    m.pennation_angle
                ),
            ));
        }
        if !(m.fiber_damping.is_finite() && m.fiber_damping >= 0.0) {
            return Err(cx.err(
                &format!("{mp}.fiber_damping"),
                format!(
                    "fiber_damping must be finite and ≥ 0, got {}",
                    m.fiber_damping
                ),
            ));
        }
        if m.path.len() < 2 {
            return Err(cx.err(
                &format!("{mp}.path"),
                "a muscle path needs at least an origin and an insertion",
            ));
        }
        let path = m
            .path
            .iter()
            .enumerate()
            .map(|(k, p)| resolve_point(spec, bodies, cx, &format!("{mp}.path[{k}]"), p))
            .collect::<Result<Vec<_>, _>>()?;
        let mut wraps = Vec::new();
        for (k, w) in m.wraps.iter().enumerate() {
            let wp = format!("{mp}.wraps[{k}]");
            let names = objects.iter().map(|o| o.name.as_str());
            let object = lookup(cx, &format!("{wp}.object"), "wrap object", &w.object, names)?;
            wraps.push(PathWrap {
                object,
                range: w.range,
                method: match w.method {
                    MethodSpec::Hybrid => PlaneMethod::Hybrid,
                    MethodSpec::Midpoint => PlaneMethod::Midpoint,
                    MethodSpec::Axial => PlaneMethod::Axial,
                },
            });
        }
        muscles.push(Muscle {
            name: m.name.clone(),
            params: MuscleParams {
                max_isometric_force: m.max_isometric_force,
                optimal_fiber_length: m.optimal_fiber_length,
                tendon_slack_length: m.tendon_slack_length,
                pennation_angle: m.pennation_angle,
                max_contraction_velocity: m.max_contraction_velocity,
                passive_fiber_force: m.passive_fiber_force,
                active_force_width_scale: m.active_force_width_scale,
                fiber_damping: m.fiber_damping,
            },
            path,
            wraps,
        });
    }
    Ok(muscles)
}

fn resolve_point(
    spec: &SpatialModelSpec,
    bodies: &[Body],
    cx: &Cx,
    pp: &str,
    p: &SpatialPointSpec,
) -> Result<PathPoint, SpecError> {
    let b = body(cx, &format!("{pp}.body"), bodies, &p.body)?;
    let pose = cx.frame(&format!("{pp}.frame"), &p.frame)?;
    cx.finite(&format!("{pp}.location"), &p.location)?;
    // the coordinates points see: the path coordinates, when the file has them
    let coordinate = |path: String, name: &str| {
        if spec.path_coordinates.is_empty() {
            let names = spec.coordinates.iter().map(|c| c.name.as_str());
            lookup(cx, &path, "coordinate", name, names)
        } else {
            let names = spec.path_coordinates.iter().map(|c| c.name.as_str());
            lookup(cx, &path, "path coordinate", name, names)
        }
    };
    let kind = match (&p.conditional, &p.moving) {
        (None, None) => PointKind::Fixed,
        (Some(_), Some(_)) => {
            return Err(cx.err(
                &format!("{pp}.moving"),
                "a point is conditional or moving, not both",
            ))
        }
        (Some(c), None) => {
            let cp = format!("{pp}.conditional");
            let coordinate = coordinate(format!("{cp}.coordinate"), &c.coordinate)?;
            if c.range.iter().any(|v| v.is_nan()) || c.range[0] > c.range[1] {
                return Err(cx.err(
                    &format!("{cp}.range"),
                    format!("range must be [lower, upper], got {:?}", c.range),
                ));
            }
            PointKind::Conditional {
                coordinate,
                range: c.range,
            }
        }
        (None, Some(m)) => {
            let mut comps: [Option<(usize, Function)>; 3] = [None, None, None];
            for (k, (axis, c)) in [("x", &m.x), ("y", &m.y), ("z", &m.z)]
                .into_iter()
                .enumerate()
            {
                if let Some(c) = c {
                    let mp = format!("{pp}.moving.{axis}");
                    let ci = coordinate(format!("{mp}.coordinate"), &c.coordinate)?;
                    let f = resolve_function(cx, &format!("{mp}.function"), &c.function)?;
                    comps[k] = Some((ci, f));
                }
            }
            PointKind::Moving(Box::new(comps))
        }
    };
    Ok(PathPoint {
        name: p.name.clone(),
        frame: FrameRef { body: b, pose },
        location: p.location,
        kind,
    })
}
