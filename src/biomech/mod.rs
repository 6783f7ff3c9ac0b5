//! Musculoskeletal models as data: multibody trees ([`multibody`], planar models on its
//! planar algebra), De Groote 2016 muscles on
//! straight-line paths through origin, via and insertion points, and activation dynamics.
//!
//! A model file (`models/*.yaml`) lists coordinates, bodies, muscles and activation constants;
//! [`load_model`] turns it into a [`Model`]. Model code is generic over
//! `D: DualNum<Primitive = f64> + Copy`; parameters stay `f64`.
//!
//! Moment arms are the exact derivatives ∂l/∂q of the path length, computed from the point
//! Jacobians of the tree (∂P/∂q_j = axis_j · perp(P − O_j) for every joint j between the
//! ground and P's body), so they need no second dual layer.

mod checks;
pub mod contraction;
pub mod figure;
pub mod function;
pub mod geometry;
pub mod id_derivatives;
pub mod model;
pub mod multibody;
pub mod muscle;
pub mod muscle_force;
pub mod osim;
pub mod shoulder;
pub mod spatial_file;
pub mod vec3;
pub mod workspace;
pub mod wrap;

use crate::spec::{nearest, Locator, SpecError};
pub use model::{Model, ModelData, ModelKinematics, Muscle, MusclePath};
use multibody::{Body, Joint, Multibody, Planar};
use muscle::{Activation, MuscleParams};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
pub use workspace::Workspace;

/// A generalised coordinate and its speed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CoordinateSpec {
    /// Coordinate name (a state of the problem).
    pub name: String,
    /// Speed name (a state of the problem).
    pub speed: String,
    /// Lower bound (rad).
    #[serde(default)]
    pub lower: Option<f64>,
    /// Upper bound (rad).
    #[serde(default)]
    pub upper: Option<f64>,
    /// Lower speed bound (rad/s).
    #[serde(default)]
    pub speed_lower: Option<f64>,
    /// Upper speed bound (rad/s).
    #[serde(default)]
    pub speed_upper: Option<f64>,
}

/// A revolute joint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointSpec {
    /// The coordinate it rotates by.
    pub coordinate: String,
    /// +1: counter-clockwise (world x forward, y up), −1: clockwise. Default +1.
    #[serde(default = "one")]
    pub axis: f64,
}

fn one() -> f64 {
    1.0
}

/// A body.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BodySpec {
    /// Name.
    pub name: String,
    /// Parent body name, or `ground`.
    pub parent: String,
    /// Revolute joint; absent = welded to the parent.
    #[serde(default)]
    pub joint: Option<JointSpec>,
    /// Joint location in the parent frame (m).
    pub location: [f64; 2],
    /// Mass (kg).
    pub mass: f64,
    /// Centre of mass in the body frame (m).
    #[serde(default)]
    pub com: [f64; 2],
    /// Moment of inertia about the centre of mass (kg m²).
    #[serde(default)]
    pub inertia: f64,
    /// Name of the joint with the parent, for outputs such as reaction forces (default
    /// `<parent>_<name>`).
    #[serde(default)]
    pub joint_name: Option<String>,
}

/// A path point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PathPointSpec {
    /// Body name, or `ground`.
    pub body: String,
    /// Position in the body frame (m).
    pub point: [f64; 2],
}

/// A muscle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MuscleSpec {
    /// Name.
    pub name: String,
    /// F0 (N).
    pub max_isometric_force: f64,
    /// l0 (m).
    pub optimal_fiber_length: f64,
    /// Tendon slack length (m).
    pub tendon_slack_length: f64,
    /// Pennation angle at l0 (rad).
    pub pennation_angle: f64,
    /// Maximum contraction velocity (m/s).
    pub max_contraction_velocity: f64,
    /// Whether the passive fibre force acts (default true).
    #[serde(default = "crate::spec::yes")]
    pub passive_fiber_force: bool,
    /// Origin, via points, insertion.
    pub path: Vec<PathPointSpec>,
}

pub use crate::spec::ActivationSpec;

/// A model file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelSpec {
    /// Name.
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: Option<String>,
    /// Gravity in world coordinates (m/s²).
    pub gravity: [f64; 2],
    /// Coordinates.
    pub coordinates: Vec<CoordinateSpec>,
    /// Bodies, parents first.
    pub bodies: Vec<BodySpec>,
    /// Activation dynamics.
    pub activation: ActivationSpec,
    /// Muscles.
    #[serde(default)]
    pub muscles: Vec<MuscleSpec>,
}

/// Kinematics of a planar tree.
pub type PlanarKinematics<D> = multibody::Kinematics<D, Planar>;

/// A point of the plane as a point of space (z = 0).
pub fn in_plane(p: [f64; 2]) -> [f64; 3] {
    [p[0], p[1], 0.0]
}

/// Settings a problem file may change on a model (sweeps, variants).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelSettings {
    /// Multiplies every mass and inertia. Default 1.
    #[serde(default)]
    pub mass_scale: Option<f64>,
    /// Replaces the activation time constants.
    #[serde(default)]
    pub activation: Option<ActivationSpec>,
    /// Switches every muscle's passive fibre force on or off, whatever the model file says
    /// per muscle.
    #[serde(default)]
    pub passive_muscle_forces: Option<bool>,
    /// Multiplies every muscle's maximum isometric force (Moco's
    /// `ModOpScaleMaxIsometricForce`). Default 1.
    #[serde(default)]
    pub max_isometric_force_scale: Option<f64>,
    /// Every muscle's active force–length width scale (Moco's
    /// `ModOpScaleActiveFiberForceCurveWidthDGF`). Default 1.
    #[serde(default)]
    pub active_force_width_scale: Option<f64>,
    /// Every muscle's fibre damping (default: the model's, 0 for our model files).
    #[serde(default)]
    pub fiber_damping: Option<f64>,
    /// How the muscle paths pass their wrap objects (default: exact shortest paths).
    #[serde(default)]
    pub wrapping: Option<geometry::Wrapping>,
}

impl ModelSettings {
    /// Checks the muscle settings: the name of the first bad one and why.
    pub fn check(&self) -> Result<(), (&'static str, String)> {
        for (name, v, zero_ok) in [
            ("mass_scale", self.mass_scale, false),
            (
                "max_isometric_force_scale",
                self.max_isometric_force_scale,
                false,
            ),
            (
                "active_force_width_scale",
                self.active_force_width_scale,
                false,
            ),
            ("fiber_damping", self.fiber_damping, true),
        ] {
            if let Some(v) = v {
                if !(v.is_finite() && (v > 0.0 || zero_ok && v == 0.0)) {
                    let want = if zero_ok { "≥ 0" } else { "> 0" };
                    return Err((name, format!("{name} must be finite and {want}, got {v}")));
                }
            }
        }
        Ok(())
    }

    /// Applies the settings that act on every muscle: passive forces, force scale, width and
    /// damping.
    pub fn apply_to_muscles(&self, muscles: &mut [Muscle]) {
        for m in muscles {
            let p = &mut m.params;
            if let Some(on) = self.passive_muscle_forces {
                p.passive_fiber_force = on;
            }
            p.max_isometric_force *= self.max_isometric_force_scale.unwrap_or(1.0);
            if let Some(w) = self.active_force_width_scale {
                p.active_force_width_scale = w;
            }
            if let Some(d) = self.fiber_damping {
                p.fiber_damping = d;
            }
        }
    }

    /// Applies every setting to a model built without them (an imported one).
    pub fn apply(&self, model: &mut Model) {
        let scale = self.mass_scale.unwrap_or(1.0);
        for b in &mut model.multibody.bodies {
            b.mass *= scale;
            b.inertia = b.inertia.map(|row| row.map(|v| v * scale));
        }
        if let Some(a) = self.activation {
            model.activation = Activation {
                tau_a: a.tau_a,
                tau_d: a.tau_d,
                b: a.b,
            };
        }
        self.apply_to_muscles(&mut model.muscles);
        if let Some(w) = self.wrapping {
            model.wrapping = w;
        }
    }
}

fn err(file: &Path, loc: &Locator, path: &str, msg: impl Into<String>) -> SpecError {
    let (line, column) = loc.find(path);
    SpecError {
        file: file.to_path_buf(),
        line,
        column,
        path: path.to_string(),
        message: msg.into(),
    }
}

/// A model of any kind, as [`load`] returns it.
// loaded once per problem: the size of the variants does not matter
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
pub enum AnyModel {
    /// A tree model with muscles (`models/squat2d.yaml`, an `.osim` file).
    Musculoskeletal(Model),
    /// A spatial model from tables (`format: das3_tables`, `models/shoulder_das3.yaml`).
    Shoulder(Box<shoulder::Shoulder>),
}

/// Loads any model file: an OpenSim model (`.osim`), a table-based spatial model when its
/// top-level `format` says so, else a model in our format (with `settings` applied).
pub fn load(file: &Path, settings: &ModelSettings) -> Result<AnyModel, SpecError> {
    if file
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("osim"))
    {
        if let Err((_, msg)) = settings.check() {
            return Err(SpecError::whole_file(file, msg));
        }
        let m = osim::load_osim(file)?.to_model(settings);
        return Ok(AnyModel::Musculoskeletal(m));
    }
    let bytes = crate::spec::read_limited(file, crate::spec::MAX_FILE_SIZE as u64, "model file")
        .map_err(|m| SpecError {
            file: file.to_path_buf(),
            line: 1,
            column: 1,
            path: String::new(),
            message: m,
        })?;
    let src = crate::spec::utf8(&bytes, file)?;
    let tables = form_keys(src).format
        || match load_model_str(src, file, settings) {
            Ok(m) => return Ok(AnyModel::Musculoskeletal(m)),
            // a `format` the line scan cannot see (a flow-style file): ask the YAML reader
            Err(e) if e.message.contains("unknown field `format`") => top_level_keys(src).format,
            Err(e) => return Err(e),
        };
    if tables {
        shoulder::load(file, src).map(|m| AnyModel::Shoulder(Box::new(m)))
    } else {
        load_model_str(src, file, settings).map(AnyModel::Musculoskeletal)
    }
}

/// Loads a model file and applies `settings`.
pub fn load_model(file: &Path, settings: &ModelSettings) -> Result<Model, SpecError> {
    let io = |m: String| SpecError {
        file: file.to_path_buf(),
        line: 1,
        column: 1,
        path: String::new(),
        message: m,
    };
    let bytes = crate::spec::read_limited(file, crate::spec::MAX_FILE_SIZE as u64, "model file")
        .map_err(io)?;
    load_model_str(crate::spec::utf8(&bytes, file)?, file, settings)
}

/// Which of the top-level keys that choose a model file's form a YAML text has (none when it
/// is not a mapping or not YAML: the loader of the planar form reports that).
#[derive(Debug, Default, serde::Deserialize)]
struct FormKeys {
    /// `format`: the DAS3 tables form.
    #[serde(default, deserialize_with = "present")]
    format: bool,
    /// `dimensions`: the 3-D form ([`spatial_file`]).
    #[serde(default, deserialize_with = "present")]
    dimensions: bool,
}

fn present<'de, D: serde::Deserializer<'de>>(d: D) -> Result<bool, D::Error> {
    serde::de::IgnoredAny::deserialize(d).map(|_| true)
}

fn top_level_keys(src: &str) -> FormKeys {
    serde_yaml::from_str(src).unwrap_or_default()
}

/// The form keys of a block-style file without parsing it: its top-level keys are the lines
/// that start in column 0 with a key (nothing else of a block mapping starts there). Files it
/// misses get [`top_level_keys`] when the planar loader meets the key.
fn form_keys(src: &str) -> FormKeys {
    let mut k = FormKeys::default();
    for line in src.lines() {
        k.format |= line.starts_with("format:");
        k.dimensions |= line.starts_with("dimensions:");
    }
    k
}

/// Parses model-file text, in the planar form or, with a top-level `dimensions` field, in the
/// 3-D form ([`spatial_file`]); `file` names it in messages.
pub fn load_model_str(
    src: &str,
    file: &Path,
    settings: &ModelSettings,
) -> Result<Model, SpecError> {
    if form_keys(src).dimensions {
        return spatial_file::load_str(src, file, settings);
    }
    let loc = Locator::new(src);
    crate::spec::check_depth(&loc, file)?;
    let spec: ModelSpec = match serde_yaml::from_str(src) {
        Ok(s) => s,
        Err(e) => {
            let e = yaml_error(e, file);
            // a `dimensions` the line scan cannot see (a flow-style file)
            if top_level_keys(src).dimensions {
                return spatial_file::load_str(src, file, settings);
            }
            return Err(e);
        }
    };
    resolve_model(&spec, file, &loc, settings)
}

/// A serde_yaml error as a located [`SpecError`], the field path in `path`.
fn yaml_error(e: serde_yaml::Error, file: &Path) -> SpecError {
    let (line, column) = e
        .location()
        .map(|l| (l.line(), l.column()))
        .unwrap_or((1, 1));
    let msg = e.to_string();
    let msg = match msg.rfind(" at line ") {
        Some(i) => msg[..i].to_string(),
        None => msg,
    };
    // serde_yaml prefixes the field path ("muscles[3]: missing field ..."): move it to
    // `path`, where the other errors keep it.
    let (path, msg) = match msg.split_once(": ") {
        Some((head, rest))
            if !head.is_empty()
                && head
                    .chars()
                    .all(|c| c.is_alphanumeric() || "_.[]".contains(c)) =>
        {
            (head.to_string(), rest.to_string())
        }
        _ => (String::new(), msg),
    };
    SpecError {
        file: file.to_path_buf(),
        line,
        column,
        path,
        message: crate::spec::messages::plain_serde_message(&msg),
    }
}

fn resolve_model(
    spec: &ModelSpec,
    file: &Path,
    loc: &Locator,
    settings: &ModelSettings,
) -> Result<Model, SpecError> {
    let e = |p: &str, m: String| err(file, loc, p, m);
    let scale = settings.mass_scale.unwrap_or(1.0);
    if !(scale.is_finite() && scale > 0.0) {
        return Err(e("", format!("mass_scale must be positive, got {scale}")));
    }
    if spec.coordinates.is_empty() {
        return Err(e(
            "coordinates",
            "a model needs at least one coordinate".into(),
        ));
    }
    if let Some(g) = spec.gravity.iter().find(|g| !g.is_finite()) {
        return Err(e("gravity", format!("gravity must be finite, got {g}")));
    }
    check_coordinates(&spec.coordinates, &e)?;
    let bodies = resolve_bodies(spec, scale, &e)?;
    let mut muscles = resolve_muscles(spec, &bodies, settings.passive_muscle_forces, &e)?;
    if let Err((_, m)) = settings.check() {
        return Err(e("", m));
    }
    settings.apply_to_muscles(&mut muscles);
    let act = settings.activation.unwrap_or(spec.activation);
    check_activation(&act, &e)?;
    let model = Model::new(
        spec.name.clone(),
        Multibody {
            bodies,
            ndof: spec.coordinates.len(),
            gravity: in_plane(spec.gravity),
        },
        spec.coordinates.clone(),
        muscles,
        Activation {
            tau_a: act.tau_a,
            tau_d: act.tau_d,
            b: act.b,
        },
        Vec::new(),
        Vec::new(),
    );
    let q = checks::reference_posture(&spec.coordinates);
    checks::check_paths(&model, &q, &e)?;
    checks::check_inertia(&model, &q, &e)?;
    Ok(model)
}

/// Checks the coordinates' bounds (no NaN, lower ≤ upper) and that names are unique.
/// The activation constants must be finite and positive; `e` locates the error at
/// `activation.<field>`.
fn check_activation(
    a: &ActivationSpec,
    e: &dyn Fn(&str, String) -> SpecError,
) -> Result<(), SpecError> {
    let fields = [("tau_a", a.tau_a), ("tau_d", a.tau_d), ("b", a.b)];
    check_positive("activation", &fields, e)
}

/// Every `(field, value)` must be finite and positive; `e` locates the error at
/// `<prefix>.<field>`.
fn check_positive(
    prefix: &str,
    fields: &[(&str, f64)],
    e: &dyn Fn(&str, String) -> SpecError,
) -> Result<(), SpecError> {
    for &(f, v) in fields {
        if !(v.is_finite() && v > 0.0) {
            return Err(e(
                &format!("{prefix}.{f}"),
                format!("{f} must be positive, got {v}"),
            ));
        }
    }
    Ok(())
}

fn check_coordinates(
    coordinates: &[CoordinateSpec],
    e: &dyn Fn(&str, String) -> SpecError,
) -> Result<(), SpecError> {
    for (i, c) in coordinates.iter().enumerate() {
        for (lo, hi, what) in [
            (c.lower, c.upper, "lower"),
            (c.speed_lower, c.speed_upper, "speed_lower"),
        ] {
            if lo.is_some_and(f64::is_nan) || hi.is_some_and(f64::is_nan) {
                return Err(e(
                    &format!("coordinates[{i}]"),
                    format!("NaN is not a valid bound of coordinate '{}'", c.name),
                ));
            }
            if let (Some(a), Some(b)) = (lo, hi) {
                if a > b {
                    return Err(e(
                        &format!("coordinates[{i}].{what}"),
                        format!("lower bound {a} is above upper bound {b}"),
                    ));
                }
            }
        }
        if coordinates[..i]
            .iter()
            .any(|d| d.name == c.name || d.speed == c.speed)
        {
            return Err(e(
                &format!("coordinates[{i}]"),
                format!("duplicate coordinate '{}'", c.name),
            ));
        }
    }
    Ok(())
}

/// The bodies, parents first, with their joints; every coordinate drives exactly one joint.
fn resolve_bodies(
    spec: &ModelSpec,
    scale: f64,
    e: &dyn Fn(&str, String) -> SpecError,
) -> Result<Vec<Body>, SpecError> {
    let mut bodies: Vec<Body> = Vec::new();
    let mut used = vec![false; spec.coordinates.len()];
    for (i, b) in spec.bodies.iter().enumerate() {
        let bp = format!("bodies[{i}]");
        if b.name == "ground" || bodies.iter().any(|x| x.name == b.name) {
            return Err(e(
                &format!("{bp}.name"),
                format!("duplicate body name '{}'", b.name),
            ));
        }
        let parent = find_body(&bodies, &b.parent).map_err(|hint| {
            e(
                &format!("{bp}.parent"),
                format!(
                    "unknown parent '{}' (parents must come first){hint}",
                    b.parent
                ),
            )
        })?;
        if !(b.mass.is_finite() && b.mass >= 0.0) {
            return Err(e(
                &format!("{bp}.mass"),
                format!("mass must be finite and not negative, got {}", b.mass),
            ));
        }
        if !(b.inertia.is_finite() && b.inertia >= 0.0) {
            return Err(e(
                &format!("{bp}.inertia"),
                format!("inertia must be finite and not negative, got {}", b.inertia),
            ));
        }
        if !b.location.iter().chain(&b.com).all(|v| v.is_finite()) {
            return Err(e(&bp, "location and com must be finite".into()));
        }
        let joint = match &b.joint {
            None => Joint::Weld,
            Some(j) => {
                let Some(c) = spec.coordinates.iter().position(|c| c.name == j.coordinate) else {
                    let hint = nearest(
                        &j.coordinate,
                        spec.coordinates.iter().map(|c| c.name.as_str()),
                    )
                    .map(|n| format!("; did you mean `{n}`?"))
                    .unwrap_or_default();
                    return Err(e(
                        &format!("{bp}.joint.coordinate"),
                        format!("unknown coordinate '{}'{hint}", j.coordinate),
                    ));
                };
                if used[c] {
                    return Err(e(
                        &format!("{bp}.joint.coordinate"),
                        format!("coordinate '{}' drives two joints", j.coordinate),
                    ));
                }
                used[c] = true;
                if j.axis != 1.0 && j.axis != -1.0 {
                    return Err(e(
                        &format!("{bp}.joint.axis"),
                        format!("axis must be 1 or -1, got {}", j.axis),
                    ));
                }
                Joint::revolute(c, [0.0, 0.0, j.axis])
            }
        };
        bodies.push(Body {
            name: b.name.clone(),
            parent,
            joint,
            location: in_plane(b.location),
            mass: b.mass * scale,
            com: in_plane(b.com),
            inertia: multibody::planar_inertia(b.inertia * scale),
            joint_name: b
                .joint_name
                .clone()
                .unwrap_or_else(|| format!("{}_{}", b.parent, b.name)),
        });
    }
    if let Some(c) = used.iter().position(|u| !u) {
        return Err(e(
            &format!("coordinates[{c}]"),
            format!("coordinate '{}' drives no joint", spec.coordinates[c].name),
        ));
    }
    Ok(bodies)
}

/// The muscles, with their parameters checked and their path points on known bodies;
/// `passive`, when given, switches every muscle's passive fibre force.
fn resolve_muscles(
    spec: &ModelSpec,
    bodies: &[Body],
    passive: Option<bool>,
    e: &dyn Fn(&str, String) -> SpecError,
) -> Result<Vec<Muscle>, SpecError> {
    let mut muscles = Vec::new();
    for (i, m) in spec.muscles.iter().enumerate() {
        let mp = format!("muscles[{i}]");
        if spec.muscles[..i].iter().any(|x| x.name == m.name) {
            return Err(e(
                &format!("{mp}.name"),
                format!("duplicate muscle '{}'", m.name),
            ));
        }
        check_positive(
            &mp,
            &[
                ("max_isometric_force", m.max_isometric_force),
                ("optimal_fiber_length", m.optimal_fiber_length),
                ("tendon_slack_length", m.tendon_slack_length),
                ("max_contraction_velocity", m.max_contraction_velocity),
            ],
            e,
        )?;
        if !(0.0..1.5).contains(&m.pennation_angle) {
            return Err(e(
                &format!("{mp}.pennation_angle"),
                format!(
                    "pennation_angle must be in [0, 1.5) rad, got {}",
                    m.pennation_angle
                ),
            ));
        }
        if m.path.len() < 2 {
            return Err(e(
                &format!("{mp}.path"),
                "a muscle path needs at least an origin and an insertion".into(),
            ));
        }
        let mut path = Vec::new();
        for (k, p) in m.path.iter().enumerate() {
            let body = find_body(bodies, &p.body).map_err(|hint| {
                e(
                    &format!("{mp}.path[{k}].body"),
                    format!("unknown body '{}'{hint}", p.body),
                )
            })?;
            path.push(geometry::PathPoint::fixed(body, in_plane(p.point)));
        }
        muscles.push(Muscle {
            name: m.name.clone(),
            params: MuscleParams {
                max_isometric_force: m.max_isometric_force,
                optimal_fiber_length: m.optimal_fiber_length,
                tendon_slack_length: m.tendon_slack_length,
                pennation_angle: m.pennation_angle,
                max_contraction_velocity: m.max_contraction_velocity,
                passive_fiber_force: passive.unwrap_or(m.passive_fiber_force),
                ..MuscleParams::default()
            },
            path,
            wraps: Vec::new(),
        });
    }
    Ok(muscles)
}

/// A body by name (`ground` = None); on failure, a "did you mean" hint (possibly empty).
fn find_body(bodies: &[Body], name: &str) -> Result<Option<usize>, String> {
    if name == "ground" {
        return Ok(None);
    }
    match bodies.iter().position(|b| b.name == name) {
        Some(b) => Ok(Some(b)),
        None => {
            let names = bodies.iter().map(|x| x.name.as_str()).chain(["ground"]);
            Err(nearest(name, names)
                .map(|n| format!("; did you mean `{n}`?"))
                .unwrap_or_default())
        }
    }
}

/// Path of a model file named in a problem file (relative to the problem's directory).
pub fn model_path(dir: &Path, file: &Path) -> PathBuf {
    dir.join(file)
}
