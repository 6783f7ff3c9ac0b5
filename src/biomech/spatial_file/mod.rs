//! The 3-D form of our model file: everything a [`Model`] holds, written by
//! `ocp model import X.osim -o X.yaml` ([`write`]) and read back by the common loader
//! ([`super::load`], [`super::load_model`]) into the same model.
//!
//! A model file is in the 3-D form when it has the top-level field `dimensions: 3`; without
//! it, it is the planar form (`models/squat2d.yaml`). The 3-D form:
//!
//! ```yaml
//! dimensions: 3
//! name: arm26
//! gravity: [0.0, -9.80665, 0.0]
//! coordinates:                        # the solved coordinates, as in the planar form
//!   - {name: r_shoulder_elev, speed: u_r_shoulder_elev, lower: -1.57, upper: 3.14}
//! path_coordinates:                   # what path points see (optional; absent: the
//!   - name: knee_angle_r_beta         # coordinates themselves)
//!     follows: knee_angle_r           # q = function(q_follows); no function: q = q_follows
//!     function: {spline: {x: [0.0, 1.0], y: [0.0, 2.0]}}
//!     range: [0.0, 2.0]
//! bodies:                             # parents first
//!   - name: r_humerus
//!     parent: base                    # or ground
//!     joint_name: r_shoulder
//!     location: [-0.017, -0.007, 0.17] # joint location in the parent frame (m)
//!     mass: 1.86
//!     com: [0.0, -0.18, 0.0]
//!     inertia: [[0.013, 0.0, 0.0], [0.0, 0.004, 0.0], [0.0, 0.0, 0.014]]
//!     joint:                          # absent: welded to the parent
//!       type: revolute                # revolute | prismatic | fixed | weld
//!       coordinate: r_shoulder_elev
//!       axis: [0.0, 0.0, 1.0]         # unit, parent frame
//!       # angle = q (default), scale·q + offset (`scale`, `offset`), or `motion: <function>`
//! activation: {tau_a: 0.015, tau_d: 0.06, b: 0.1}
//! wrap_objects:
//!   - name: TRIlonghh
//!     body: r_humerus
//!     frame: {rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], translation: [0.0, 0.0, 0.0]}
//!     cylinder: {radius: 0.02, length: 0.1}   # or sphere: {radius}, ellipsoid: {dimensions}
//!     quadrant: -y                    # all, x, -x, y, -y, z, -z
//!     active: true
//! muscles:
//!   - name: TRIlong
//!     max_isometric_force: 798.5
//!     optimal_fiber_length: 0.134
//!     tendon_slack_length: 0.143
//!     pennation_angle: 0.2094
//!     max_contraction_velocity: 1.34
//!     passive_fiber_force: true       # default true
//!     active_force_width_scale: 1.0   # default 1
//!     fiber_damping: 0.0              # default 0
//!     path:                           # origin first
//!       - {name: o, body: r_scapula, location: [-0.05, -0.05, 0.0]}
//!       - name: via
//!         body: r_humerus
//!         location: [0.0, -0.2, 0.0]
//!         conditional: {coordinate: r_elbow_flex, range: [-2.0, 1.0]}
//!       - name: moving
//!         body: r_ulna
//!         location: [0.0, 0.0, 0.0]   # the components without a function
//!         moving: {x: {coordinate: r_elbow_flex, function: {linear: {slope: 0.01, intercept: 0.0}}}}
//!     wraps:
//!       - {object: TRIlonghh, range: [-1, -1], method: hybrid}
//! ```
//!
//! A point's or wrap object's `frame` (default: the body frame) is its frame's pose in the
//! body: `rotation` (frame axes → body axes, rows) and `translation`. Functions are one-key
//! maps: `{constant: c}`, `{linear: {slope, intercept}}`, `{spline: {x, y}}` (OpenSim's
//! `SimmSpline` through the knots), `{piecewise_linear: {x, y}}`, `{polynomial: [c…]}`
//! (highest power first), `{multiplier: {scale, function}}`, `{compose: {outer, inner}}`
//! (outer(inner(q))). Coordinates of conditional and moving points are path coordinates when
//! the file has them, else solved coordinates. Numbers are written in the shortest form that
//! reads back to the same `f64`, so a written model loads back bit for bit.

mod resolve;
mod write;

pub use resolve::load_str;
pub use write::{to_spec, to_yaml};

use super::{ActivationSpec, CoordinateSpec};
use serde::{Deserialize, Serialize};

/// A model file in the 3-D form.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpatialModelSpec {
    /// Always 3 (it marks the 3-D form).
    pub dimensions: u32,
    /// Name.
    pub name: String,
    /// Free text.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// Gravity in world coordinates (m/s²).
    pub gravity: [f64; 3],
    /// The solved coordinates, in index order.
    pub coordinates: Vec<CoordinateSpec>,
    /// The coordinates path points see (empty: the solved ones).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub path_coordinates: Vec<PathCoordinateSpec>,
    /// Bodies, parents first.
    pub bodies: Vec<SpatialBodySpec>,
    /// Activation dynamics.
    pub activation: ActivationSpec,
    /// Wrap objects.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub wrap_objects: Vec<WrapObjectSpec>,
    /// Muscles.
    #[serde(default)]
    pub muscles: Vec<SpatialMuscleSpec>,
}

/// A path coordinate: a coordinate that follows a solved one.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PathCoordinateSpec {
    /// Name (points refer to it).
    pub name: String,
    /// The solved coordinate it follows.
    pub follows: String,
    /// q = function(q_follows); absent: q = q_follows.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub function: Option<FunctionSpec>,
    /// Its range (moving points clamp it there).
    pub range: [f64; 2],
}

/// A function of one variable: exactly one of the fields.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FunctionSpec {
    /// f(x) = c.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub constant: Option<f64>,
    /// f(x) = slope · x + intercept.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub linear: Option<LinearSpec>,
    /// OpenSim's `SimmSpline` through the knots.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spline: Option<KnotsSpec>,
    /// Straight lines between the knots.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub piecewise_linear: Option<KnotsSpec>,
    /// Coefficients, highest power first.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub polynomial: Option<Vec<f64>>,
    /// scale · function(x).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub multiplier: Option<Box<MultiplierSpec>>,
    /// outer(inner(x)).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub compose: Option<Box<ComposeSpec>>,
}

/// slope · x + intercept.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinearSpec {
    /// Slope.
    pub slope: f64,
    /// Value at 0.
    pub intercept: f64,
}

/// Knots of a spline or of a piecewise linear function.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KnotsSpec {
    /// Abscissae (not decreasing).
    pub x: Vec<f64>,
    /// Values.
    pub y: Vec<f64>,
}

/// scale · function(x).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MultiplierSpec {
    /// Factor.
    pub scale: f64,
    /// The function scaled.
    pub function: FunctionSpec,
}

/// outer(inner(x)).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ComposeSpec {
    /// Applied second.
    pub outer: FunctionSpec,
    /// Applied first.
    pub inner: FunctionSpec,
}

/// A body of the 3-D form.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpatialBodySpec {
    /// Name.
    pub name: String,
    /// Parent body name, or `ground`.
    pub parent: String,
    /// Name of the joint with the parent (default `<parent>_<name>`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joint_name: Option<String>,
    /// Joint location in the parent frame (m).
    pub location: [f64; 3],
    /// Mass (kg).
    pub mass: f64,
    /// Centre of mass in the body frame (m).
    #[serde(default)]
    pub com: [f64; 3],
    /// Inertia about the centre of mass, body frame (kg m², rows).
    #[serde(default)]
    pub inertia: [[f64; 3]; 3],
    /// The joint; absent: welded to the parent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joint: Option<SpatialJointSpec>,
}

/// Kind of a joint.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JointType {
    /// Rotation about `axis`.
    Revolute,
    /// Translation along `axis`.
    Prismatic,
    /// A constant `rotation`.
    Fixed,
    /// Rigidly attached.
    Weld,
}

/// A joint of the 3-D form.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpatialJointSpec {
    /// revolute, prismatic, fixed or weld.
    #[serde(rename = "type")]
    pub kind: JointType,
    /// The coordinate it moves by (revolute, prismatic).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub coordinate: Option<String>,
    /// Unit axis in the parent frame (revolute, prismatic).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub axis: Option<[f64; 3]>,
    /// Angle or displacement = scale · q + offset (with `offset`; default: q).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scale: Option<f64>,
    /// See `scale`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub offset: Option<f64>,
    /// Angle or displacement = motion(q) (instead of `scale` and `offset`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub motion: Option<FunctionSpec>,
    /// Child → parent rotation (fixed; rows).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotation: Option<[[f64; 3]; 3]>,
}

/// A frame's pose in its body.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrameSpec {
    /// Frame axes → body axes (rows); default the identity.
    #[serde(default = "identity3")]
    pub rotation: [[f64; 3]; 3],
    /// The frame's origin in the body frame (m).
    #[serde(default)]
    pub translation: [f64; 3],
}

fn identity3() -> [[f64; 3]; 3] {
    [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
}

/// A path point of the 3-D form.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpatialPointSpec {
    /// Name.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub name: String,
    /// Body name, or `ground`.
    pub body: String,
    /// The point's frame in the body (default: the body frame).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frame: Option<FrameSpec>,
    /// Location in its frame (m; a moving point's components without a function).
    pub location: [f64; 3],
    /// On the path only while a coordinate is in a range.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub conditional: Option<ConditionalSpec>,
    /// Location components that are functions of coordinates.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub moving: Option<MovingSpec>,
}

/// A conditional point's condition.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConditionalSpec {
    /// The coordinate.
    pub coordinate: String,
    /// Its range (± 1e-5, as OpenSim).
    pub range: [f64; 2],
}

/// A moving point's functions, per axis of its frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MovingSpec {
    /// x.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub x: Option<MovingComponentSpec>,
    /// y.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub y: Option<MovingComponentSpec>,
    /// z.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub z: Option<MovingComponentSpec>,
}

/// One location component as a function of a coordinate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MovingComponentSpec {
    /// The coordinate (clamped to its range).
    pub coordinate: String,
    /// The function.
    pub function: FunctionSpec,
}

/// A cylinder (axis z of its frame).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CylinderSpec {
    /// Radius (m).
    pub radius: f64,
    /// Length along z (m).
    pub length: f64,
}

/// A sphere.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SphereSpec {
    /// Radius (m).
    pub radius: f64,
}

/// An ellipsoid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EllipsoidSpec {
    /// Semi-axes along x, y, z (m).
    pub dimensions: [f64; 3],
}

/// A wrap object: exactly one of `cylinder`, `sphere`, `ellipsoid`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WrapObjectSpec {
    /// Name (muscles' wraps refer to it).
    pub name: String,
    /// Body name, or `ground`.
    pub body: String,
    /// The object's frame in the body (default: the body frame).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frame: Option<FrameSpec>,
    /// A cylinder.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cylinder: Option<CylinderSpec>,
    /// A sphere.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sphere: Option<SphereSpec>,
    /// An ellipsoid.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ellipsoid: Option<EllipsoidSpec>,
    /// `all`, `x`, `-x`, `y`, `-y`, `z`, `-z` (default all).
    #[serde(default = "all")]
    pub quadrant: String,
    /// Whether it is active (default true).
    #[serde(default = "crate::spec::yes")]
    pub active: bool,
}

fn all() -> String {
    "all".into()
}

/// How OpenSim finds an ellipsoid's wrapping plane.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MethodSpec {
    /// OpenSim's default.
    #[default]
    Hybrid,
    /// The closest surface point to the chord's middle.
    Midpoint,
    /// The closest surface point to the chord's crossing of a coordinate plane.
    Axial,
}

/// A muscle's use of a wrap object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PathWrapSpec {
    /// The wrap object's name.
    pub object: String,
    /// Path point range (1-based, inclusive; default [-1, -1]: the whole path).
    #[serde(default = "whole_path")]
    pub range: [i32; 2],
    /// hybrid (default), midpoint or axial.
    #[serde(default)]
    pub method: MethodSpec,
}

fn whole_path() -> [i32; 2] {
    [-1, -1]
}

/// A muscle of the 3-D form.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpatialMuscleSpec {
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
    /// Active force–length width scale (default 1).
    #[serde(default = "one")]
    pub active_force_width_scale: f64,
    /// Fibre damping (default 0).
    #[serde(default)]
    pub fiber_damping: f64,
    /// Path points, origin first.
    pub path: Vec<SpatialPointSpec>,
    /// The wrap objects the path may pass, in order.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub wraps: Vec<PathWrapSpec>,
}

fn one() -> f64 {
    1.0
}
