//! The 3-D shoulder (DAS3, derived from the DSEM) from its CSV tables: the spatial tree of
//! thorax, clavicle, scapula, humerus, ulna, radius and hand (11 DOF, the spherical SC, AC and
//! GH joints as Y-Z-X, Y-Z-X and Y-Z-Y body-fixed sequences), the closed chain (TS and AI on
//! the thorax ellipsoid, the conoid ligament), muscle paths and the input-angle correction.
//!
//! A model file `format: das3_tables` names the folder of the tables (`tables:`) and the
//! closed-chain variant:
//!
//! ```yaml
//! name: shoulder_das3
//! format: das3_tables
//! tables: das3            # relative to this file
//! scapulothoracic: rigid  # rigid (DSEM: F(TS) = F(AI) = 0) or penalty (DAS3 contact)
//! conoid: rigid           # rigid (constant length) or spring (DAS3, tension only)
//! ```
//!
//! Muscle paths are the straight lines through their origin, via and insertion points, wrapped
//! over the sphere, cylinder and ellipsoid wrap objects with OpenSim's semantics (quadrants,
//! finite cylinders, one segment per wrap object; see [`super::wrap`]).

pub mod dynamics;
pub mod muscles;
pub mod ocp;

use super::spatial::{self, SBody, SJoint, SKinematics, Spatial, V3};
use crate::spec::SpecError;
use num_dual::{Dual, DualNum, DualSVec64};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// The model file of a table-based shoulder.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShoulderSpec {
    /// Name.
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: Option<String>,
    /// `das3_tables`.
    pub format: String,
    /// Folder of the CSV tables, relative to the model file.
    pub tables: PathBuf,
    /// The scapulothoracic closed chain.
    #[serde(default)]
    pub scapulothoracic: ChainMode,
    /// The conoid ligament.
    #[serde(default)]
    pub conoid: ChainMode,
    /// Reference posture (11 angles, rad, DOF order) whose conoid length is the rigid
    /// conoid's length; default: the DAS3 passive equilibrium.
    #[serde(default)]
    pub reference_posture: Option<Vec<f64>>,
    /// The contraction model of every element (`das3` or `de_groote`).
    #[serde(default)]
    pub muscle_model: muscles::ContractionModel,
    /// Per-element overrides of `muscle_model`: element name → model.
    #[serde(default)]
    pub muscle_models: std::collections::BTreeMap<String, muscles::ContractionModel>,
    /// The glenoid (GH stability); default: DSEM cadaver geometry (see [`dynamics::Glenoid`]).
    #[serde(default)]
    pub glenoid: Option<dynamics::GlenoidSpec>,
}

/// Rigid holonomic constraint or DAS3's compliant element.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ChainMode {
    /// A holonomic constraint (DSEM).
    #[default]
    Rigid,
    /// DAS3: compressive penalty contact (scapulothoracic) or tension-only spring (conoid).
    #[serde(alias = "spring")]
    Penalty,
}

/// One coordinate.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Coordinate {
    /// Name.
    pub name: String,
    /// Default (rad).
    pub default: f64,
    /// Range (rad).
    pub range: (f64, f64),
}

/// A scapula contact point on the thorax ellipsoid.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Contact {
    /// TS or AI.
    pub name: String,
    /// The body.
    pub body: usize,
    /// Point in the body frame.
    pub point: [f64; 3],
    /// Penalty stiffness (N/m).
    pub k: f64,
    /// Smoothing ε.
    pub eps: f64,
}

/// The conoid ligament.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Conoid {
    /// Origin body and point.
    pub origin: (usize, [f64; 3]),
    /// Insertion body and point.
    pub insertion: (usize, [f64; 3]),
    /// Slack length of the DAS3 spring (m).
    pub slack: f64,
    /// Spring stiffness (N/m).
    pub k: f64,
    /// Smoothing (m).
    pub eps: f64,
    /// Length of the rigid constraint (m).
    pub reference_length: f64,
}

/// A wrap object.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WrapObject {
    /// Name.
    pub name: String,
    /// `ellipsoid`, `sphere` or `cylinder`.
    pub shape: String,
    /// Body.
    pub body: usize,
    /// Centre in the body frame.
    pub centre: [f64; 3],
    /// Body-fixed X-Y-Z rotation angles.
    pub rotation: [f64; 3],
    /// Radii.
    pub radii: [f64; 3],
    /// Cylinder length.
    pub length: Option<f64>,
    /// Quadrant (`all`, `x`, `-y`, ...).
    pub quadrant: String,
    /// Wrap frame → body rotation, from the body-fixed X-Y-Z angles.
    pub frame: [[f64; 3]; 3],
}

/// A muscle element.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Element {
    /// Name.
    pub name: String,
    /// Group.
    pub group: String,
    /// Path points (body, point in the body frame).
    pub path: Vec<(Option<usize>, [f64; 3])>,
    /// Wrap objects it uses (indices into [`Shoulder::wraps`]).
    pub wraps: Vec<usize>,
    /// F0 (N).
    pub max_isometric_force: f64,
    /// l0 (m).
    pub optimal_fiber_length: f64,
    /// Tendon slack length (m).
    pub tendon_slack_length: f64,
    /// Pennation at l0 (rad).
    pub pennation: f64,
    /// Activation and deactivation time constants (s).
    pub tau: (f64, f64),
    /// Normalised fibre length where the passive element starts (DAS3 `pee_slack_lopt`).
    pub pee_slack: f64,
    /// Maximum contraction velocity (optimal fibre lengths per second).
    pub vmax: f64,
    /// The contraction model of this element.
    pub model: muscles::ContractionModel,
}

/// The shoulder model.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Shoulder {
    /// Name.
    pub name: String,
    /// The tree (with the massless frames between the rotations of SC, AC and GH).
    #[serde(skip)]
    pub tree: Spatial,
    /// Coordinates in DOF order.
    pub coordinates: Vec<Coordinate>,
    /// The named segments: (name, body index).
    pub segments: Vec<(String, usize)>,
    /// The thorax ellipsoid: centre and radii (thorax = world frame).
    pub ellipsoid: ([f64; 3], [f64; 3]),
    /// TS and AI.
    pub contacts: Vec<Contact>,
    /// The conoid.
    pub conoid: Conoid,
    /// Muscle elements.
    pub elements: Vec<Element>,
    /// Wrap objects.
    pub wraps: Vec<WrapObject>,
    /// Scapulothoracic variant.
    pub scapulothoracic: ChainMode,
    /// Conoid variant.
    pub conoid_mode: ChainMode,
    /// Rhythm regression: (output, [intercept, a, b, c, rest angle]).
    pub rhythm: Vec<(String, [f64; 5])>,
    /// DAS3 passive joint moments: (K1 N·m/rad, K2 N·m/rad², B N·m·s/rad).
    pub passive_joint: (f64, f64, f64),
    /// The glenoid cone of GH stability.
    pub glenoid: dynamics::Glenoid,
}

/// `x` as forward duals seeded in direction `j` (one column of a Jacobian per pass).
pub(crate) fn seeded<D: DualNum<Primitive = f64> + Copy>(x: &[D], j: usize) -> Vec<Dual<D>> {
    x.iter()
        .enumerate()
        .map(|(i, &v)| {
            if i == j {
                Dual::new(v, D::one())
            } else {
                Dual::from_re(v)
            }
        })
        .collect()
}

/// The DAS3 passive equilibrium posture (VALIDATION.md §1), rad.
pub fn das3_equilibrium() -> Vec<f64> {
    [
        -21.246, 7.551, 12.761, 35.555, -24.940, -17.947, 24.878, 28.549, 15.642, 37.638, 81.441,
    ]
    .iter()
    .map(|d: &f64| d.to_radians())
    .collect()
}

/// A CSV table with the line of every row.
struct Csv {
    file: PathBuf,
    header: Vec<String>,
    rows: Vec<(usize, Vec<String>)>,
}

impl Csv {
    fn read(path: &Path) -> Result<Csv, SpecError> {
        let err = |line: usize, m: String| SpecError {
            file: path.to_path_buf(),
            line,
            column: 1,
            path: String::new(),
            message: m,
        };
        let mut r = csv::ReaderBuilder::new()
            .has_headers(true)
            .flexible(true)
            .from_path(path)
            .map_err(|e| err(1, format!("cannot read the table: {e}")))?;
        let header: Vec<String> = r
            .headers()
            .map_err(|e| err(1, format!("bad header: {e}")))?
            .iter()
            .map(|s| s.trim().to_string())
            .collect();
        let mut rows = Vec::new();
        for rec in r.records() {
            let rec = rec.map_err(|e| {
                let line = e.position().map(|p| p.line() as usize).unwrap_or(1);
                err(line, format!("bad row: {e}"))
            })?;
            let line = rec.position().map(|p| p.line() as usize).unwrap_or(0);
            rows.push((line, rec.iter().map(|s| s.trim().to_string()).collect()));
        }
        Ok(Csv {
            file: path.to_path_buf(),
            header,
            rows,
        })
    }

    fn err(&self, line: usize, m: impl Into<String>) -> SpecError {
        SpecError {
            file: self.file.clone(),
            line,
            column: 1,
            path: String::new(),
            message: m.into(),
        }
    }

    fn col(&self, name: &str) -> Result<usize, SpecError> {
        self.header
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| self.err(1, format!("no column '{name}'")))
    }

    fn str<'a>(&self, row: &'a (usize, Vec<String>), name: &str) -> Result<&'a str, SpecError> {
        let c = self.col(name)?;
        row.1.get(c).map(|s| s.as_str()).ok_or_else(|| {
            self.err(
                row.0,
                format!(
                    "row has {} fields, the header {}",
                    row.1.len(),
                    self.header.len()
                ),
            )
        })
    }

    fn num(&self, row: &(usize, Vec<String>), name: &str) -> Result<f64, SpecError> {
        let s = self.str(row, name)?;
        let v: f64 = s
            .parse()
            .map_err(|_| self.err(row.0, format!("column '{name}': '{s}' is not a number")))?;
        if !v.is_finite() {
            return Err(self.err(row.0, format!("column '{name}': {v} is not finite")));
        }
        Ok(v)
    }

    fn v3(&self, row: &(usize, Vec<String>), names: [&str; 3]) -> Result<[f64; 3], SpecError> {
        Ok([
            self.num(row, names[0])?,
            self.num(row, names[1])?,
            self.num(row, names[2])?,
        ])
    }

    fn check_widths(&self) -> Result<(), SpecError> {
        for r in &self.rows {
            if r.1.len() != self.header.len() {
                return Err(self.err(
                    r.0,
                    format!(
                        "row has {} fields, the header {}",
                        r.1.len(),
                        self.header.len()
                    ),
                ));
            }
        }
        Ok(())
    }
}

/// Loads a table-based shoulder model.
pub fn load(file: &Path, src: &str) -> Result<Shoulder, SpecError> {
    let spec: ShoulderSpec = serde_yaml::from_str(src).map_err(|e| {
        let (line, column) = e
            .location()
            .map(|l| (l.line(), l.column()))
            .unwrap_or((1, 1));
        SpecError {
            file: file.to_path_buf(),
            line,
            column,
            path: String::new(),
            message: e.to_string(),
        }
    })?;
    let top = |path: &str, m: String| {
        let loc = crate::spec::Locator::new(src);
        let (line, column) = loc.find(path);
        SpecError {
            file: file.to_path_buf(),
            line,
            column,
            path: path.into(),
            message: m,
        }
    };
    if spec.format != "das3_tables" {
        return Err(top(
            "format",
            format!("unknown format '{}'; expected das3_tables", spec.format),
        ));
    }
    let dir = file.parent().unwrap_or(Path::new(".")).join(&spec.tables);
    if !dir.is_dir() {
        return Err(top("tables", format!("no folder {}", dir.display())));
    }
    let t = |n: &str| Csv::read(&dir.join(n));
    let joints = t("joints.csv")?;
    let segments = t("segments.csv")?;
    let coords = t("coordinates.csv")?;
    for c in [&joints, &segments, &coords] {
        c.check_widths()?;
    }
    // coordinates
    let mut coordinates = Vec::new();
    for r in &coords.rows {
        coordinates.push(Coordinate {
            name: coords.str(r, "coordinate")?.to_string(),
            default: coords.num(r, "default_rad")?,
            range: (coords.num(r, "min_rad")?, coords.num(r, "max_rad")?),
        });
    }
    // bodies: one per joint row (the child), with mass properties from the segments table
    let mut bodies: Vec<SBody> = Vec::new();
    let mut index: HashMap<String, usize> = HashMap::new();
    for r in &joints.rows {
        let parent_name = joints.str(r, "parent_body")?;
        let child = joints.str(r, "child_body")?.to_string();
        let parent = match parent_name {
            "ground" => None,
            p => Some(*index.get(p).ok_or_else(|| {
                joints.err(
                    r.0,
                    format!("unknown parent body '{p}' (bodies must come after their parents)"),
                )
            })?),
        };
        let jt = joints.str(r, "type")?;
        let joint = match jt {
            "weld" => SJoint::Weld,
            "revolute" => {
                let name = joints.str(r, "coordinate")?;
                let coordinate = coordinates
                    .iter()
                    .position(|c| c.name == name)
                    .ok_or_else(|| joints.err(r.0, format!("unknown coordinate '{name}'")))?;
                let a = joints.v3(r, ["axis_x", "axis_y", "axis_z"])?;
                let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
                if !(n > 0.5 && n < 1.5) {
                    return Err(joints.err(r.0, format!("axis {a:?} is not a unit vector")));
                }
                SJoint::Revolute {
                    coordinate,
                    axis: [a[0] / n, a[1] / n, a[2] / n],
                }
            }
            other => return Err(joints.err(r.0, format!("unknown joint type '{other}'"))),
        };
        let location = joints.v3(
            r,
            [
                "loc_x_in_parent_m",
                "loc_y_in_parent_m",
                "loc_z_in_parent_m",
            ],
        )?;
        index.insert(child.clone(), bodies.len());
        bodies.push(SBody {
            name: child,
            parent,
            location,
            joint,
            mass: 0.0,
            com: [0.0; 3],
            inertia: [[0.0; 3]; 3],
        });
    }
    let mut seg_list = Vec::new();
    for r in &segments.rows {
        let name = segments.str(r, "segment")?;
        let &b = index.get(name).ok_or_else(|| {
            segments.err(r.0, format!("segment '{name}' is not a body of joints.csv"))
        })?;
        let m = segments.num(r, "mass_kg")?;
        if m < 0.0 {
            return Err(segments.err(r.0, format!("negative mass {m}")));
        }
        let com = segments.v3(r, ["com_x_m", "com_y_m", "com_z_m"])?;
        let [ixx, iyy, izz] = segments.v3(r, ["Ixx_kgm2", "Iyy_kgm2", "Izz_kgm2"])?;
        let [ixy, ixz, iyz] = segments.v3(r, ["Ixy_kgm2", "Ixz_kgm2", "Iyz_kgm2"])?;
        bodies[b].mass = m;
        bodies[b].com = com;
        bodies[b].inertia = [[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]];
        seg_list.push((name.to_string(), b));
    }
    let body = |tbl: &Csv, line: usize, n: &str| -> Result<Option<usize>, SpecError> {
        match n {
            "ground" => Ok(None),
            n => index
                .get(n)
                .copied()
                .map(Some)
                .ok_or_else(|| tbl.err(line, format!("unknown body '{n}'"))),
        }
    };
    let some_body = |tbl: &Csv, line: usize, n: &str| -> Result<usize, SpecError> {
        body(tbl, line, n)?
            .ok_or_else(|| tbl.err(line, "a point on the ground is not allowed here"))
    };
    // closed chain
    let ell = t("thorax_ellipsoid.csv")?;
    ell.check_widths()?;
    let er = ell
        .rows
        .first()
        .ok_or_else(|| ell.err(1, "the table is empty"))?;
    let ellipsoid = (
        ell.v3(er, ["centre_x_m", "centre_y_m", "centre_z_m"])?,
        ell.v3(er, ["radius_x_m", "radius_y_m", "radius_z_m"])?,
    );
    let cp = t("scapula_contact_points.csv")?;
    cp.check_widths()?;
    let mut contacts = Vec::new();
    for r in &cp.rows {
        if cp.str(r, "in_use")? != "1" {
            continue;
        }
        contacts.push(Contact {
            name: cp.str(r, "point")?.to_string(),
            body: some_body(&cp, r.0, cp.str(r, "body")?)?,
            point: cp.v3(r, ["x_m", "y_m", "z_m"])?,
            k: cp.num(r, "contact_stiffness_k_N_per_m")?,
            eps: cp.num(r, "contact_eps")?,
        });
    }
    let co = t("conoid.csv")?;
    co.check_widths()?;
    let cr = co
        .rows
        .first()
        .ok_or_else(|| co.err(1, "the table is empty"))?;
    let mut conoid = Conoid {
        origin: (
            some_body(&co, cr.0, co.str(cr, "origin_body")?)?,
            co.v3(cr, ["origin_x_m", "origin_y_m", "origin_z_m"])?,
        ),
        insertion: (
            some_body(&co, cr.0, co.str(cr, "insertion_body")?)?,
            co.v3(cr, ["insertion_x_m", "insertion_y_m", "insertion_z_m"])?,
        ),
        slack: co.num(cr, "slack_length_m")?,
        k: co.num(cr, "stiffness_N_per_m")?,
        eps: co.num(cr, "eps_m")?,
        reference_length: 0.0,
    };
    // wrap objects
    let wo = t("wrap_objects.csv")?;
    wo.check_widths()?;
    let mut wraps = Vec::new();
    for r in &wo.rows {
        let shape = wo.str(r, "shape")?.to_string();
        if !["ellipsoid", "sphere", "cylinder"].contains(&shape.as_str()) {
            return Err(wo.err(r.0, format!("unknown wrap shape '{shape}'")));
        }
        let rad = |n: &str| -> Result<f64, SpecError> {
            if wo.str(r, n)?.is_empty() {
                Ok(f64::NAN)
            } else {
                wo.num(r, n)
            }
        };
        wraps.push(WrapObject {
            name: wo.str(r, "wrap_object")?.to_string(),
            body: some_body(&wo, r.0, wo.str(r, "body")?)?,
            centre: wo.v3(r, ["centre_x_m", "centre_y_m", "centre_z_m"])?,
            rotation: wo.v3(r, ["rot_x_rad", "rot_y_rad", "rot_z_rad"])?,
            radii: [rad("radius_x_m")?, rad("radius_y_m")?, rad("radius_z_m")?],
            length: if shape == "cylinder" {
                Some(wo.num(r, "cylinder_length_m")?)
            } else {
                None
            },
            quadrant: wo.str(r, "quadrant")?.to_string(),
            frame: {
                let [ax, ay, az] = wo.v3(r, ["rot_x_rad", "rot_y_rad", "rot_z_rad"])?;
                let rx = spatial::axis_angle([1.0, 0.0, 0.0], ax);
                let ry = spatial::axis_angle([0.0, 1.0, 0.0], ay);
                let rz = spatial::axis_angle([0.0, 0.0, 1.0], az);
                spatial::matmul(&spatial::matmul(&rx, &ry), &rz)
            },
            shape,
        });
        let q = wo.str(r, "quadrant")?;
        if super::wrap::Quadrant::parse(q).is_none() {
            return Err(wo.err(r.0, format!("unknown quadrant '{q}'")));
        }
    }
    // muscles and their path points
    let mu = t("muscles.csv")?;
    mu.check_widths()?;
    let pp = t("muscle_path_points.csv")?;
    pp.check_widths()?;
    let mut paths: HashMap<String, Vec<(usize, Option<usize>, [f64; 3])>> = HashMap::new();
    for r in &pp.rows {
        let el = pp.str(r, "element")?.to_string();
        let k: usize = pp
            .str(r, "point_index")?
            .parse()
            .map_err(|_| pp.err(r.0, "point_index is not a whole number"))?;
        let b = body(&pp, r.0, pp.str(r, "body")?)?;
        paths
            .entry(el)
            .or_default()
            .push((k, b, pp.v3(r, ["x_m", "y_m", "z_m"])?));
    }
    let mut elements = Vec::new();
    for r in &mu.rows {
        let name = mu.str(r, "element")?.to_string();
        let mut pts = paths.remove(&name).ok_or_else(|| {
            mu.err(
                r.0,
                format!("element '{name}' has no points in muscle_path_points.csv"),
            )
        })?;
        pts.sort_by_key(|p| p.0);
        let n: usize = mu
            .str(r, "n_path_points")?
            .parse()
            .map_err(|_| mu.err(r.0, "n_path_points is not a whole number"))?;
        if pts.len() != n || pts.len() < 2 {
            return Err(mu.err(
                r.0,
                format!(
                    "element '{name}': {n} path points here, {} in muscle_path_points.csv",
                    pts.len()
                ),
            ));
        }
        let mut wl = Vec::new();
        for w in ["wrap1_object", "wrap2_object"] {
            let wn = mu.str(r, w)?;
            if !wn.is_empty() {
                let i = wraps.iter().position(|o| o.name == wn).ok_or_else(|| {
                    mu.err(r.0, format!("element '{name}': unknown wrap object '{wn}'"))
                })?;
                wl.push(i);
            }
        }
        elements.push(Element {
            group: mu.str(r, "muscle_group")?.to_string(),
            path: pts.into_iter().map(|(_, b, p)| (b, p)).collect(),
            wraps: wl,
            max_isometric_force: mu.num(r, "max_isometric_force_N")?,
            optimal_fiber_length: mu.num(r, "optimal_fiber_length_m")?,
            tendon_slack_length: mu.num(r, "tendon_slack_length_m")?,
            pennation: mu.num(r, "pennation_at_optimal_rad")?,
            tau: (mu.num(r, "tau_act_s")?, mu.num(r, "tau_deact_s")?),
            pee_slack: mu.num(r, "pee_slack_lopt")?,
            vmax: mu.num(r, "max_contraction_velocity_lopt_per_s")?,
            model: spec.muscle_model,
            name,
        });
    }
    if let Some(extra) = paths.keys().next() {
        return Err(pp.err(1, format!("path points of an unknown element '{extra}'")));
    }
    let rh = t("shoulder_rhythm_degroot_brand_2001.csv")?;
    rh.check_widths()?;
    let mut rhythm = Vec::new();
    for r in &rh.rows {
        rhythm.push((
            rh.str(r, "output_angle")?.to_string(),
            [
                rh.num(r, "intercept_deg")?,
                rh.num(r, "coef_humerus_plane_Hy")?,
                rh.num(r, "coef_humerus_elevation_Hz")?,
                rh.num(r, "coef_rest_angle")?,
                rh.num(r, "rest_angle_deg")?,
            ],
        ));
    }
    // DAS3 passive joint moments (model_constants.csv)
    let mc = t("model_constants.csv")?;
    mc.check_widths()?;
    let constant = |name: &str| -> Result<f64, SpecError> {
        let r = mc
            .rows
            .iter()
            .find(|r| mc.str(r, "parameter").ok() == Some(name))
            .ok_or_else(|| mc.err(1, format!("no parameter '{name}'")))?;
        mc.num(r, "value")
    };
    let passive_joint = (
        constant("passive_joint_K1")?,
        constant("passive_joint_K2")?,
        constant("passive_joint_B")?,
    );
    for (name, m) in &spec.muscle_models {
        let e = elements
            .iter_mut()
            .find(|e| &e.name == name)
            .ok_or_else(|| {
                top(
                    &format!("muscle_models.{name}"),
                    format!("unknown element '{name}'"),
                )
            })?;
        e.model = *m;
    }
    let glenoid = match &spec.glenoid {
        Some(g) => dynamics::Glenoid::from_spec(g).map_err(|m| top("glenoid", m))?,
        None => dynamics::Glenoid::dsem(),
    };
    let ndof = coordinates.len();
    let tree = Spatial {
        bodies,
        ndof,
        gravity: [0.0, -9.80665, 0.0],
    };
    let mut model = Shoulder {
        name: spec.name.clone(),
        tree,
        coordinates,
        segments: seg_list,
        ellipsoid,
        contacts,
        conoid: conoid.clone(),
        elements,
        wraps,
        scapulothoracic: spec.scapulothoracic,
        conoid_mode: spec.conoid,
        rhythm,
        passive_joint,
        glenoid,
    };
    let reference = match &spec.reference_posture {
        Some(p) if p.len() == ndof && p.iter().all(|v| v.is_finite()) => p.clone(),
        Some(p) => {
            return Err(top(
                "reference_posture",
                format!("{} finite angles needed, got {}", ndof, p.len()),
            ))
        }
        None => das3_equilibrium(),
    };
    conoid.reference_length = model.conoid_length(&reference);
    model.conoid = conoid;
    Ok(model)
}

impl Shoulder {
    /// Number of DOF.
    pub fn ndof(&self) -> usize {
        self.tree.ndof
    }

    /// Body index by name.
    pub fn body(&self, name: &str) -> Option<usize> {
        self.tree.bodies.iter().position(|b| b.name == name)
    }

    /// Kinematics at rest (u = 0).
    pub fn kinematics<D: DualNum<Primitive = f64> + Copy>(&self, q: &[D]) -> SKinematics<D> {
        let zero = vec![D::zero(); q.len()];
        self.tree.kinematics(q, &zero)
    }

    /// The ellipsoid function F(P) = Σ((P − M)/A)² − 1 (F < 0: inside).
    pub fn ellipsoid_value<D: DualNum<Primitive = f64> + Copy>(&self, p: V3<D>) -> D {
        let (m, a) = self.ellipsoid;
        (0..3)
            .map(|i| {
                let x = (p[i] - m[i]) / a[i];
                x * x
            })
            .fold(D::zero(), |s, v| s + v)
            - 1.0
    }

    /// World positions of TS and AI.
    pub fn contact_points<D: DualNum<Primitive = f64> + Copy>(
        &self,
        k: &SKinematics<D>,
    ) -> Vec<V3<D>> {
        self.contacts
            .iter()
            .map(|c| self.tree.position(k, Some(c.body), c.point))
            .collect()
    }

    /// DAS3's penalty force on each contact point (thorax frame, N): compressive only,
    /// −k (ΣA²) diag(1/A²)(P − M) F⁻ with F⁻ = ½(F − √(F² + ε²)).
    pub fn contact_forces(&self, q: &[f64]) -> Vec<[f64; 3]> {
        let k = self.kinematics(q);
        let (m, a) = self.ellipsoid;
        let sa: f64 = a.iter().map(|x| x * x).sum();
        self.contacts
            .iter()
            .zip(self.contact_points(&k))
            .map(|(c, p)| {
                let f = self.ellipsoid_value(p);
                let fm = 0.5 * (f - (f * f + c.eps * c.eps).sqrt());
                [0, 1, 2].map(|i| -c.k * sa * (p[i] - m[i]) / (a[i] * a[i]) * fm)
            })
            .collect()
    }

    /// Conoid origin–insertion distance (m).
    pub fn conoid_length<D: DualNum<Primitive = f64> + Copy>(&self, q: &[D]) -> D {
        let k = self.kinematics(q);
        let (o, _) = self
            .tree
            .point(&k, Some(self.conoid.origin.0), self.conoid.origin.1);
        let (i, _) = self
            .tree
            .point(&k, Some(self.conoid.insertion.0), self.conoid.insertion.1);
        spatial::norm(spatial::sub(i, o))
    }

    /// DAS3's tension-only conoid spring force (N): k·½(d + √(d² + ε²)), d = length − slack.
    pub fn conoid_force(&self, q: &[f64]) -> f64 {
        let d = self.conoid_length(q) - self.conoid.slack;
        let e = self.conoid.eps;
        self.conoid.k * 0.5 * (d + (d * d + e * e).sqrt())
    }

    /// The closed-chain residuals: F(TS), F(AI), conoid length − reference length.
    pub fn chain_residuals<D: DualNum<Primitive = f64> + Copy>(&self, q: &[D]) -> Vec<D> {
        let k = self.kinematics(q);
        let mut r: Vec<D> = self
            .contact_points(&k)
            .into_iter()
            .map(|p| self.ellipsoid_value(p))
            .collect();
        r.push(self.conoid_length(q) - self.conoid.reference_length);
        r
    }

    /// World position of a segment's origin (the joint centre), e.g. the GH centre.
    pub fn origin_of(&self, segment: &str, q: &[f64]) -> Option<[f64; 3]> {
        let b = self.body(segment)?;
        Some(self.kinematics(q).origin[b])
    }

    /// Length of element `i` (straight lines through its path points).
    pub fn element_length<D: DualNum<Primitive = f64> + Copy>(
        &self,
        k: &SKinematics<D>,
        i: usize,
    ) -> D {
        let e = &self.elements[i];
        let mut prev = self.tree.position(k, e.path[0].0, e.path[0].1);
        let mut l = D::zero();
        for (b, p) in &e.path[1..] {
            let x = self.tree.position(k, *b, *p);
            l += self.segment_length(k, e, prev, x);
            prev = x;
        }
        l
    }

    /// Length of one path segment: straight, or wrapped over the first of the element's wrap
    /// objects (spheres, finite cylinders, the thorax ellipsoid) that wraps it with OpenSim's
    /// semantics, quadrants included (see [`super::wrap`]). On a path of several segments a
    /// wrap object wraps one of them only, as OpenSim's `GeometryPath::applyWrapObjects` does:
    /// the first that crosses it, else the forced wrap that lengthens its segment least.
    fn segment_length<D: DualNum<Primitive = f64> + Copy>(
        &self,
        k: &SKinematics<D>,
        e: &Element,
        a: V3<D>,
        b: V3<D>,
    ) -> D {
        use super::wrap::{self, Quadrant, WrapAction};
        /// The segment a → b (world frame) over object `o` of a body at (rot, origin).
        fn over<T: DualNum<Primitive = f64> + Copy>(
            o: &WrapObject,
            rot: &spatial::M3<T>,
            origin: V3<T>,
            a: V3<T>,
            b: V3<T>,
        ) -> (T, WrapAction) {
            let to_wrap = |x: V3<T>| -> V3<T> {
                let local = spatial::mul_t(rot, spatial::sub(x, origin));
                let rel = [0, 1, 2].map(|i| local[i] - o.centre[i]);
                let r = o.frame;
                // wrap frame → body is r: wrap coordinates are rᵀ rel
                [0, 1, 2].map(|i| rel[0] * r[0][i] + rel[1] * r[1][i] + rel[2] * r[2][i])
            };
            let q = Quadrant::parse(&o.quadrant).unwrap_or(Quadrant::All);
            let (pa, pb) = (to_wrap(a), to_wrap(b));
            match o.shape.as_str() {
                "sphere" => wrap::sphere(pa, pb, o.radii[0], q),
                "cylinder" => {
                    let len = o.length.unwrap_or(f64::INFINITY);
                    wrap::cylinder(pa, pb, o.radii[0], len, q)
                }
                "ellipsoid" => wrap::ellipsoid(pa, pb, o.radii, q),
                _ => (spatial::norm(spatial::sub(b, a)), WrapAction::NoWrap),
            }
        }
        let re = |v: V3<D>| v.map(|x| x.re());
        for &w in &e.wraps {
            let o = &self.wraps[w];
            let (len, action) = over(o, &k.rot[o.body], k.origin[o.body], a, b);
            if !action.wraps() {
                continue;
            }
            if e.path.len() > 2 {
                // OpenSim's choice among the path's segments, in f64
                let rot_re = |b: usize| k.rot[b].map(|r| r.map(|x| x.re()));
                let (rot, origin) = (rot_re(o.body), re(k.origin[o.body]));
                let pts: Vec<[f64; 3]> = e
                    .path
                    .iter()
                    .map(|(body, p)| match body {
                        None => *p,
                        Some(b) => {
                            let (r, o) = (rot_re(*b), re(k.origin[*b]));
                            [0, 1, 2]
                                .map(|i| o[i] + r[i][0] * p[0] + r[i][1] * p[1] + r[i][2] * p[2])
                        }
                    })
                    .collect();
                let mut best: Option<(usize, f64)> = None;
                for j in 0..pts.len() - 1 {
                    let (l, act) = over(o, &rot, origin, pts[j], pts[j + 1]);
                    let change = l - spatial::norm(spatial::sub(pts[j + 1], pts[j]));
                    if act == WrapAction::Mandatory {
                        best = Some((j, f64::NEG_INFINITY));
                        break;
                    }
                    if act == WrapAction::Forced && best.is_none_or(|(_, c)| change < c) {
                        best = Some((j, change));
                    }
                }
                let same = |x: [f64; 3], y: [f64; 3]| (0..3).all(|i| (x[i] - y[i]).abs() < 1e-12);
                let this =
                    best.is_some_and(|(j, _)| same(pts[j], re(a)) && same(pts[j + 1], re(b)));
                if !this {
                    continue;
                }
            }
            return len;
        }
        spatial::norm(spatial::sub(b, a))
    }

    /// Lengths (m) and moment arms −∂l/∂q (m, `arms[i][j]`) of every element, by forward dual
    /// numbers: one pass with 11-direction duals (the DAS3 DOF count; other models fall back
    /// to one pass per coordinate).
    pub fn lengths_and_moment_arms(&self, q: &[f64]) -> (Vec<f64>, Vec<Vec<f64>>) {
        const N: usize = 11;
        let n = self.ndof();
        let ne = self.elements.len();
        let mut arms = vec![vec![0.0; n]; ne];
        let mut lengths = vec![0.0; ne];
        if n == N {
            let qd: Vec<DualSVec64<N>> = (0..n)
                .map(|i| DualSVec64::<N>::from_re(q[i]).derivative(i))
                .collect();
            let k = self.kinematics(&qd);
            for (i, arm) in arms.iter_mut().enumerate() {
                let l = self.element_length(&k, i);
                lengths[i] = l.re;
                let eps = l.eps.unwrap_generic(nalgebra::Const::<N>, nalgebra::U1);
                for j in 0..n {
                    arm[j] = -eps[j];
                }
            }
            return (lengths, arms);
        }
        for j in 0..n {
            let k = self.kinematics(&seeded(q, j));
            for (i, arm) in arms.iter_mut().enumerate() {
                let l = self.element_length(&k, i);
                arm[j] = -l.eps;
                lengths[i] = l.re;
            }
        }
        (lengths, arms)
    }
}

/// The result of [`Shoulder::correct_angles`].
#[derive(Debug, Clone, Serialize)]
pub struct Correction {
    /// The corrected angles (rad).
    pub angles: Vec<f64>,
    /// Closed-chain residuals there: F(TS), F(AI), conoid length − reference (m).
    pub residuals: Vec<f64>,
    /// Σ(θ_meas − θ)² (rad²).
    pub objective: f64,
    /// Ipopt's status.
    pub status: crate::nlp::Status,
    /// Ipopt iterations.
    pub iterations: usize,
}

struct CorrectionNlp<'a> {
    model: &'a Shoulder,
    measured: &'a [f64],
    /// Keep the angles inside the DAS3 ranges.
    bounded: bool,
    /// Starting point (default: the measured angles).
    start: Option<&'a [f64]>,
}

/// Weight of the cubic range penalty of the bounded correction (rad⁻³).
const RANGE_PENALTY: f64 = 1e3;

impl CorrectionNlp<'_> {
    /// P Σ (max(0, q − hi)³ + max(0, lo − q)³) when bounded (C², so that a motion's corrected
    /// postures stay smooth where a range is reached: a rhythm 16° beyond a limit ends about
    /// 0.2° beyond it, where DAS3's passive moment K2 d² is 0.06 N·m); adds its gradient to
    /// `g` when given.
    fn range_penalty(&self, x: &[f64], mut g: Option<&mut [f64]>) -> f64 {
        if !self.bounded {
            return 0.0;
        }
        let mut p = 0.0;
        for (j, c) in self.model.coordinates.iter().enumerate() {
            let over = (x[j] - c.range.1).max(0.0);
            let under = (c.range.0 - x[j]).max(0.0);
            p += RANGE_PENALTY * (over.powi(3) + under.powi(3));
            if let Some(g) = g.as_deref_mut() {
                g[j] += 3.0 * RANGE_PENALTY * (over * over - under * under);
            }
        }
        p
    }

    fn jac(&self, x: &[f64]) -> Vec<Vec<f64>> {
        let n = x.len();
        let mut rows = vec![vec![0.0; n]; 3];
        for j in 0..n {
            for (r, v) in self.model.chain_residuals(&seeded(x, j)).iter().enumerate() {
                rows[r][j] = v.eps;
            }
        }
        rows
    }
}

impl crate::nlp::Nlp for CorrectionNlp<'_> {
    fn num_variables(&self) -> usize {
        self.measured.len()
    }
    fn num_constraints(&self) -> usize {
        3
    }
    fn variable_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        lower.fill(f64::NEG_INFINITY);
        upper.fill(f64::INFINITY);
    }
    fn constraint_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        lower.fill(0.0);
        upper.fill(0.0);
    }
    fn initial_point(&self, x: &mut [f64]) {
        x.copy_from_slice(self.start.unwrap_or(self.measured));
    }
    fn objective(&mut self, x: &[f64], _: bool) -> crate::nlp::EvalResult<f64> {
        Ok(x.iter()
            .zip(self.measured)
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f64>()
            + self.range_penalty(x, None))
    }
    fn gradient(&mut self, x: &[f64], _: bool, g: &mut [f64]) -> crate::nlp::EvalResult {
        for (gi, (a, b)) in g.iter_mut().zip(x.iter().zip(self.measured)) {
            *gi = 2.0 * (a - b);
        }
        self.range_penalty(x, Some(g));
        Ok(())
    }
    fn constraints(&mut self, x: &[f64], _: bool, g: &mut [f64]) -> crate::nlp::EvalResult {
        g.copy_from_slice(&self.model.chain_residuals(x));
        Ok(())
    }
    fn jacobian_nonzeros(&self) -> usize {
        3 * self.measured.len()
    }
    fn jacobian_structure(&self, rows: &mut [usize], cols: &mut [usize]) {
        let n = self.measured.len();
        for r in 0..3 {
            for j in 0..n {
                rows[r * n + j] = r;
                cols[r * n + j] = j;
            }
        }
    }
    fn jacobian_values(&mut self, x: &[f64], _: bool, vals: &mut [f64]) -> crate::nlp::EvalResult {
        let n = x.len();
        for (r, row) in self.jac(x).iter().enumerate() {
            vals[r * n..(r + 1) * n].copy_from_slice(row);
        }
        Ok(())
    }
}

impl Shoulder {
    /// Input-angle correction (the first lecture, eq. 13): the angles closest to `measured`
    /// (least squares, rad) with TS and AI on the thorax ellipsoid and the conoid at its
    /// reference length, solved with Ipopt (limited-memory Hessian, tolerance 1e-12) and
    /// polished by Gauss–Newton steps onto the constraints.
    pub fn correct_angles(&self, measured: &[f64]) -> Result<Correction, crate::nlp::NlpError> {
        self.correct_angles_within(measured, false)
    }

    /// [`Shoulder::correct_angles`], optionally kept inside the DAS3 joint ranges (`bounded`:
    /// a stiff cubic penalty beyond them, see `RANGE_PENALTY`; hard bounds made the corrected
    /// postures of a motion kink where a range was reached, and the DAS3 equilibrium itself
    /// has AC_z 3° below its range: DAS3's ranges are soft, its passive moments grow as
    /// 5 kN·m/rad² beyond them).
    pub fn correct_angles_within(
        &self,
        measured: &[f64],
        bounded: bool,
    ) -> Result<Correction, crate::nlp::NlpError> {
        self.correct_angles_from(measured, bounded, None)
    }

    /// [`Shoulder::correct_angles_within`] started from `start` (e.g. the previous frame's
    /// corrected posture of a motion) instead of the measured angles.
    pub fn correct_angles_from(
        &self,
        measured: &[f64],
        bounded: bool,
        start: Option<&[f64]>,
    ) -> Result<Correction, crate::nlp::NlpError> {
        if start.is_some_and(|s| s.len() != measured.len() || s.iter().any(|v| !v.is_finite())) {
            return Err(crate::nlp::NlpError::Inconsistent(
                "the starting posture must have one finite angle per coordinate".into(),
            ));
        }
        if measured.len() != self.ndof() || measured.iter().any(|v| !v.is_finite()) {
            return Err(crate::nlp::NlpError::Inconsistent(format!(
                "{} finite angles needed, got {}",
                self.ndof(),
                measured.len()
            )));
        }
        let mut nlp = CorrectionNlp {
            model: self,
            measured,
            bounded,
            start,
        };
        let opts = crate::nlp::IpoptOptions {
            tolerance: 1e-12,
            hessian: crate::nlp::HessianMode::LimitedMemory,
            max_iterations: 500,
            ..Default::default()
        };
        let mut res = crate::nlp::Ipopt::new(opts).solve(&mut nlp)?;
        // polish onto the constraints (Ipopt stops at ~1e-8 with the range penalty active):
        // minimum-norm Gauss–Newton steps
        for _ in 0..5 {
            let r = self.chain_residuals(&res.x);
            if r.iter().all(|v| v.abs() < 1e-14) {
                break;
            }
            let j = nlp.jac(&res.x);
            let n = res.x.len();
            let mut jj = vec![vec![0.0; 3]; 3];
            for a in 0..3 {
                for b in 0..3 {
                    jj[a][b] = (0..n).map(|k| j[a][k] * j[b][k]).sum();
                }
            }
            let Some(y) = dynamics::solve_dense(jj, r) else {
                break;
            };
            for k in 0..n {
                res.x[k] -= (0..3).map(|a| j[a][k] * y[a]).sum::<f64>();
            }
        }
        res.objective = res
            .x
            .iter()
            .zip(measured)
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f64>()
            + nlp.range_penalty(&res.x, None);
        Ok(Correction {
            residuals: self.chain_residuals(&res.x),
            objective: res.objective,
            status: res.status,
            iterations: res.iterations,
            angles: res.x,
        })
    }

    /// The de Groot & Brand (2001) rhythm as coded in DAS3: thorax→clavicle Y, Z and
    /// thorax→scapula Y, Z, X angles (deg) for humerothoracic plane of elevation `hy` and
    /// elevation `hz` (deg): intercept + a·Hy + b·Hz + c·rest, coefficients from
    /// `shoulder_rhythm_degroot_brand_2001.csv`.
    pub fn rhythm(&self, hy: f64, hz: f64) -> Vec<(String, f64)> {
        self.rhythm
            .iter()
            .map(|(n, k)| (n.clone(), k[0] + k[1] * hy + k[2] * hz + k[3] * k[4]))
            .collect()
    }
}

impl Shoulder {
    /// Reads a posture: a CSV file with rows `coordinate,angle_deg` (header row first); the
    /// coordinates not listed keep the DAS3 equilibrium angle.
    pub fn read_posture(&self, file: &Path) -> Result<Vec<f64>, SpecError> {
        let t = Csv::read(file)?;
        t.check_widths()?;
        let mut q = das3_equilibrium();
        let (cn, cv) = (t.col("coordinate")?, t.col("angle_deg")?);
        for r in &t.rows {
            let name = &r.1[cn];
            let j = self
                .coordinates
                .iter()
                .position(|c| &c.name == name)
                .ok_or_else(|| t.err(r.0, format!("unknown coordinate '{name}'")))?;
            let v: f64 = r.1[cv]
                .parse()
                .ok()
                .filter(|v: &f64| v.is_finite())
                .ok_or_else(|| t.err(r.0, format!("'{}' is not a finite angle", r.1[cv])))?;
            q[j] = v.to_radians();
        }
        Ok(q)
    }

    /// What `ocp model show` prints for a posture: closed-chain residuals and forces, the
    /// joint centres and contact points, and the lengths and moment arms of every element
    /// (also written as `moment_arms.csv` and `landmarks.csv` when `dir` is given).
    pub fn show(&self, q: &[f64], dir: Option<&Path>) -> std::io::Result<serde_json::Value> {
        let k = self.kinematics(q);
        let res = self.chain_residuals(q);
        let forces = self.contact_forces(q);
        let mut landmarks: Vec<(String, [f64; 3])> = Vec::new();
        for (name, joint) in [
            ("clavicle_1", "SC"),
            ("scapula_1", "AC"),
            ("humerus_1", "GH"),
            ("ulna_r", "HU"),
            ("radius_r", "UR"),
            ("hand_r", "RC"),
        ] {
            if let Some(b) = self.body(name) {
                landmarks.push((joint.to_string(), k.origin[b]));
            }
        }
        for (c, p) in self.contacts.iter().zip(self.contact_points(&k)) {
            landmarks.push((c.name.clone(), p));
        }
        let (lengths, arms) = self.lengths_and_moment_arms(q);
        if let Some(dir) = dir {
            std::fs::create_dir_all(dir)?;
            let mut csv = String::from("element,length_m,wrapped");
            for c in &self.coordinates {
                csv.push_str(&format!(",arm_{}_mm", c.name));
            }
            csv.push('\n');
            for (i, e) in self.elements.iter().enumerate() {
                csv.push_str(&format!(
                    "{},{:.6},{}",
                    e.name,
                    lengths[i],
                    match e
                        .wraps
                        .iter()
                        .map(|&w| self.wraps[w].shape.as_str())
                        .find(|s| *s == "ellipsoid")
                    {
                        _ if e.wraps.is_empty() => "none",
                        Some(_) => "ellipsoid",
                        None => "sphere/cylinder",
                    }
                ));
                for a in &arms[i] {
                    csv.push_str(&format!(",{:.3}", a * 1000.0));
                }
                csv.push('\n');
            }
            crate::io::atomic_write(&dir.join("moment_arms.csv"), csv.as_bytes())?;
            let mut l = String::from("landmark,x_m,y_m,z_m\n");
            for (n, p) in &landmarks {
                l.push_str(&format!("{n},{:.6},{:.6},{:.6}\n", p[0], p[1], p[2]));
            }
            crate::io::atomic_write(&dir.join("landmarks.csv"), l.as_bytes())?;
        }
        // the largest moment arms of every coordinate
        let extremes: Vec<serde_json::Value> = self
            .coordinates
            .iter()
            .enumerate()
            .map(|(j, c)| {
                let (imax, imin) = (0..arms.len()).fold((0, 0), |(a, b), i| {
                    (
                        if arms[i][j] > arms[a][j] { i } else { a },
                        if arms[i][j] < arms[b][j] { i } else { b },
                    )
                });
                serde_json::json!({
                    "coordinate": c.name,
                    "largest_positive": {"element": self.elements[imax].name, "mm": arms[imax][j] * 1000.0},
                    "largest_negative": {"element": self.elements[imin].name, "mm": arms[imin][j] * 1000.0},
                })
            })
            .collect();
        Ok(serde_json::json!({
            "model": self.name,
            "posture_deg": self.coordinates.iter().zip(q).map(|(c, v)| (c.name.clone(), v.to_degrees())).collect::<indexmap::IndexMap<_, _>>(),
            "closed_chain": {
                "ellipsoid_F_TS": res[0],
                "ellipsoid_F_AI": res[1],
                "conoid_length_m": self.conoid_length(q),
                "conoid_reference_length_m": self.conoid.reference_length,
                "conoid_spring_force_N": self.conoid_force(q),
                "contact_force_TS_N": forces[0],
                "contact_force_AI_N": forces[1],
                "note": "F < 0: inside the thorax ellipsoid; contact forces are DAS3's penalty forces, pushing the scapula outward (compressive)",
            },
            "landmarks_m": landmarks.iter().map(|(n, p)| (n.clone(), *p)).collect::<indexmap::IndexMap<_, _>>(),
            "moment_arm_extremes": extremes,
            "wrapping": "sphere, cylinder and thorax-ellipsoid wraps with OpenSim's semantics (quadrants, forced wraps round a quadrant's active side, finite cylinders, one segment per wrap object); the wrapped lengths are the shortest paths over the objects",
        }))
    }
}

fn ry(a: f64) -> [[f64; 3]; 3] {
    spatial::axis_angle([0.0, 1.0, 0.0], a)
}
fn rz(a: f64) -> [[f64; 3]; 3] {
    spatial::axis_angle([0.0, 0.0, 1.0], a)
}
fn rx(a: f64) -> [[f64; 3]; 3] {
    spatial::axis_angle([1.0, 0.0, 0.0], a)
}
fn transpose(m: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    [0, 1, 2].map(|i| [0, 1, 2].map(|j| m[j][i]))
}
/// Y-Z-X angles of R = Ry(a) Rz(b) Rx(c).
fn yzx(r: &[[f64; 3]; 3]) -> [f64; 3] {
    [
        (-r[2][0]).atan2(r[0][0]),
        r[1][0].clamp(-1.0, 1.0).asin(),
        (-r[1][2]).atan2(r[1][1]),
    ]
}
/// Y-Z-Y angles of R = Ry(a) Rz(b) Ry(c) (b in [0, π]).
fn yzy(r: &[[f64; 3]; 3]) -> [f64; 3] {
    [
        r[2][1].atan2(-r[0][1]),
        r[1][1].clamp(-1.0, 1.0).acos(),
        r[1][2].atan2(r[1][0]),
    ]
}

impl Shoulder {
    /// A posture from the humerothoracic angles (deg: plane of elevation, elevation, axial
    /// rotation, Y-Z-Y) and the elbow and forearm angles (deg), with the clavicle and scapula
    /// from the de Groot & Brand rhythm (clavicle axial rotation kept at the DAS3
    /// equilibrium's), then the input-angle correction onto the closed chain. Returns the
    /// rhythm's posture and the corrected one.
    pub fn rhythm_posture(
        &self,
        plane: f64,
        elevation: f64,
        axial: f64,
        elbow: f64,
        forearm: f64,
    ) -> Result<(Vec<f64>, Correction), crate::nlp::NlpError> {
        self.rhythm_posture_near(plane, elevation, axial, elbow, forearm, None)
    }

    /// [`Shoulder::rhythm_posture`] with the GH Y-Z-Y angles on the branch of non-negative
    /// GH elevation ((a, b, c) or the equivalent (a + π, −b, c + π)), a and c shifted by 2π
    /// to lie nearest to `near` (the previous frame of a motion). A motion that passes close
    /// to GH elevation 0 (the gimbal of the Y-Z-Y sequence: the humerus along the scapula's
    /// y axis) swings a and c by about 180° there, fast: start such motions beyond it.
    pub fn rhythm_posture_near(
        &self,
        plane: f64,
        elevation: f64,
        axial: f64,
        elbow: f64,
        forearm: f64,
        near: Option<&[f64]>,
    ) -> Result<(Vec<f64>, Correction), crate::nlp::NlpError> {
        let r = self.rhythm(plane, elevation);
        let get = |n: &str| {
            r.iter()
                .find(|(k, _)| k == n)
                .map(|(_, v)| v.to_radians())
                .unwrap_or(0.0)
        };
        let (cy, cz) = (get("clavicle_thorax_Y"), get("clavicle_thorax_Z"));
        let rs = spatial::matmul(
            &spatial::matmul(&ry(get("scapula_thorax_Y")), &rz(get("scapula_thorax_Z"))),
            &rx(get("scapula_thorax_X")),
        );
        // The regression has no clavicle axial rotation (DAS3 estimates it apart, van der
        // Helm's "axclav"): SC_x stays at the DAS3 equilibrium's, AC follows from the two
        // orientations. (Choosing SC_x to minimise the chain's misfit instead was tried: it
        // finds a girdle whose scapula hardly rotates upward, 0.007°/° against 0.18°/°.)
        let cx = das3_equilibrium()[2];
        let rc = spatial::matmul(&spatial::matmul(&ry(cy), &rz(cz)), &rx(cx));
        let ac = yzx(&spatial::matmul(&transpose(&rc), &rs));
        let rh = spatial::matmul(
            &spatial::matmul(&ry(plane.to_radians()), &rz(elevation.to_radians())),
            &ry(axial.to_radians()),
        );
        let mut gh = yzy(&spatial::matmul(&transpose(&rs), &rh));
        if let Some(prev) = near {
            let pi = std::f64::consts::PI;
            let wrap = |v: f64, to: f64| v + (2.0 * pi) * ((to - v) / (2.0 * pi)).round();
            // the branch with GH elevation ≥ 0 (DAS3's range is −30°…84°), a and c unwrapped
            let b = if gh[1] >= 0.0 {
                gh
            } else {
                [gh[0] + pi, -gh[1], gh[2] + pi]
            };
            let best = [b]
                .into_iter()
                .map(|c| [wrap(c[0], prev[6]), c[1], wrap(c[2], prev[8])])
                .min_by(|a, b| {
                    let d =
                        |x: &[f64; 3]| (0..3).map(|i| (x[i] - prev[6 + i]).powi(2)).sum::<f64>();
                    d(a).total_cmp(&d(b))
                });
            if let Some(b) = best {
                gh = b;
            }
        }
        let q = vec![
            cy,
            cz,
            cx,
            ac[0],
            ac[1],
            ac[2],
            gh[0],
            gh[1],
            gh[2],
            elbow.to_radians(),
            forearm.to_radians(),
        ];
        let c = self.correct_angles_from(&q, true, near)?;
        Ok((q, c))
    }
}
