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
//! ranges_deg:             # optional: joint ranges replacing coordinates.csv's (deg)
//!   GH_z: [-30, 120]
//! fibre_lengths: tables   # or at_reference: l_opt, l_ts rescaled to this geometry
//! ```
//!
//! Muscle paths are the straight lines through their origin, via and insertion points, wrapped
//! over the sphere, cylinder and ellipsoid wrap objects with OpenSim's semantics (quadrants,
//! finite cylinders, one segment per wrap object; see [`super::wrap`]).

pub mod chain_force;
pub mod dynamics;
pub mod gh;
mod load;
pub mod muscles;
pub mod ocp;
pub mod posture;
pub mod spans;

use super::multibody::{self, Multibody};
use super::vec3::{self, V3};

/// Kinematics of the shoulder's tree.
pub type Kinematics<D> = multibody::Kinematics<D, multibody::Spatial>;
use crate::spec::SpecError;
use num_dual::{Dual, DualNum, DualSVec64};
use serde::{Deserialize, Serialize};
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
    /// conoid's length, and where `fibre_lengths: at_reference` puts every fibre at its
    /// optimal length; default: the DAS3 passive equilibrium.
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
    /// Joint ranges that replace the tables' (coordinate → [min, max], deg). They bound the
    /// task postures and set where DAS3's passive joint moments stiffen (K2 d² beyond them).
    #[serde(default)]
    pub ranges_deg: std::collections::BTreeMap<String, [f64; 2]>,
    /// The elements' optimal fibre and tendon slack lengths: as tabulated, or rescaled to
    /// this geometry (see [`FibreLengths`]).
    #[serde(default)]
    pub fibre_lengths: FibreLengths,
}

/// Where the elements' optimal fibre lengths l_opt and tendon slack lengths l_ts come from.
///
/// DAS3's tabulated lengths (das3.osim, release 2 and the 2011 version alike) do not fit its
/// own path geometry: at the DAS3 passive equilibrium l_path / (l_opt + l_ts) has a median
/// |1 − ratio| of 13 % over the 138 elements, from 0.47 (rhomboid_5: its origin on the spine
/// is 84 mm from the scapula's inferior angle, its l_opt + l_ts is 157 mm) to 1.49
/// (serr_ant_4), so that the rhomboids work at 0–0.6 optimal lengths and the serratus at
/// 1.3–2.1 along an abduction. The lengths come from the DSEM's cadaver measurements on its
/// own geometry (and DAS3 simulated with polynomial path surrogates that differ from the
/// osim paths by up to 120 mm, data README).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FibreLengths {
    /// The tables' values (das3.osim).
    #[default]
    Tables,
    /// l_opt and l_ts of every element scaled by one factor, l_path(q_ref) / (l_opt + l_ts),
    /// so that at the model's reference posture (`reference_posture`, default the DAS3
    /// equilibrium) the path length is l_opt + l_ts: the fibre at its optimal length with the
    /// tendon at its slack length, and the tables' fibre-to-tendon ratio kept. This is
    /// OpenSim's Scale tool rule for a changed geometry.
    AtReference,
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
    pub tree: Multibody,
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
pub(crate) struct Csv {
    file: PathBuf,
    header: Vec<String>,
    pub(crate) rows: Vec<(usize, Vec<String>)>,
}

impl Csv {
    pub(crate) fn read(path: &Path) -> Result<Csv, SpecError> {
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
            // a UTF-8 byte order mark (spreadsheet exports) is not part of the first name
            .map(|s| s.trim_start_matches('\u{feff}').trim().to_string())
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

    pub(crate) fn err(&self, line: usize, m: impl Into<String>) -> SpecError {
        SpecError {
            file: self.file.clone(),
            line,
            column: 1,
            path: String::new(),
            message: m.into(),
        }
    }

    /// The rows `coordinate,<value>` of a posture table: the index of the coordinate in `names`
    /// and the finite value, each error naming its line.
    pub(crate) fn named_values(
        &self,
        names: &[&str],
        value: &str,
    ) -> Result<Vec<(usize, f64)>, SpecError> {
        self.check_widths()?;
        let (cn, cv) = (self.col("coordinate")?, self.col(value)?);
        self.rows
            .iter()
            .map(|r| {
                let name = &r.1[cn];
                let j = names
                    .iter()
                    .position(|c| c == name)
                    .ok_or_else(|| self.err(r.0, format!("unknown coordinate '{name}'")))?;
                let v: f64 = r.1[cv]
                    .parse()
                    .ok()
                    .filter(|v: &f64| v.is_finite())
                    .ok_or_else(|| {
                        self.err(r.0, format!("'{}' is not a finite number", r.1[cv]))
                    })?;
                Ok((j, v))
            })
            .collect()
    }

    pub(crate) fn col(&self, name: &str) -> Result<usize, SpecError> {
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

    pub(crate) fn check_widths(&self) -> Result<(), SpecError> {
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
    load::load(file, src)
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

    /// Inverse dynamics of the tree, τ = M(q) u̇ + h(q, u) with external forces (body, world
    /// point, world force); returns the force each body's parent exerts on it.
    pub fn inverse_dynamics<D: DualNum<Primitive = f64> + Copy>(
        &self,
        q: &[D],
        u: &[D],
        udot: &[D],
        external: &[(usize, V3<D>, V3<D>)],
        tau: &mut [D],
    ) -> Vec<V3<D>> {
        self.tree
            .inverse_dynamics::<D, multibody::Spatial>(q, u, udot, external, tau)
    }

    /// Kinematics at rest (u = 0).
    pub fn kinematics<D: DualNum<Primitive = f64> + Copy>(&self, q: &[D]) -> Kinematics<D> {
        self.tree.kinematics(q, &[])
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
        k: &Kinematics<D>,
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
        vec3::norm(vec3::sub(i, o))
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
        k: &Kinematics<D>,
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
    /// the first it wraps mandatorily, else the forced wrap that lengthens its segment least
    /// (a sphere without a quadrant only ever forces). Each wrap object is applied once, with
    /// a single wrap's tangent points; OpenSim iterates over paths with several (DAS3's bic_l:
    /// 0.3 mm apart at one of the reference states, tests/osim_wrap.rs).
    fn segment_length<D: DualNum<Primitive = f64> + Copy>(
        &self,
        k: &Kinematics<D>,
        e: &Element,
        a: V3<D>,
        b: V3<D>,
    ) -> D {
        use super::wrap::{self, Quadrant, WrapAction};
        /// The segment a → b (world frame) over object `o` of a body at (rot, origin).
        fn over<T: DualNum<Primitive = f64> + Copy>(
            o: &WrapObject,
            rot: &vec3::M3<T>,
            origin: V3<T>,
            a: V3<T>,
            b: V3<T>,
        ) -> (T, WrapAction) {
            let to_wrap = |x: V3<T>| -> V3<T> {
                let local = vec3::mul_t(rot, vec3::sub(x, origin));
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
                _ => (vec3::norm(vec3::sub(b, a)), WrapAction::NoWrap),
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
                    let change = l - vec3::norm(vec3::sub(pts[j + 1], pts[j]));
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
        vec3::norm(vec3::sub(b, a))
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

/// The result of [`Shoulder::correct_angles`] and [`Shoulder::task_posture`].
#[derive(Debug, Clone, Serialize)]
pub struct Correction {
    /// The corrected angles (rad).
    pub angles: Vec<f64>,
    /// Closed-chain residuals there: F(TS), F(AI), conoid length − reference (m).
    pub residuals: Vec<f64>,
    /// The objective there: Σ w_j (θ_ref − θ)² (rad²), plus the humerus term when it is kept
    /// ([`posture::Task`]).
    pub objective: f64,
    /// Ipopt's status.
    pub status: crate::nlp::Status,
    /// Ipopt iterations.
    pub iterations: usize,
}

impl Shoulder {
    /// Input-angle correction (the first lecture, eq. 13): the angles closest to `measured`
    /// (least squares, rad) with TS and AI on the thorax ellipsoid and the conoid at its
    /// reference length: the task posture ([`Shoulder::task_posture`]) without the humerus
    /// term and without ranges (exact Hessian, a Gauss–Newton polish onto the constraints).
    pub fn correct_angles(&self, measured: &[f64]) -> Result<Correction, crate::nlp::NlpError> {
        self.task_posture(posture::Task {
            reference: measured,
            keep_humerus: false,
            conoid_tension_only: false,
            ranges: posture::Ranges::Free,
            start: None,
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
        let mut q = das3_equilibrium();
        let names: Vec<&str> = self.coordinates.iter().map(|c| c.name.as_str()).collect();
        for (j, v) in Csv::read(file)?.named_values(&names, "angle_deg")? {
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
        let mut landmarks: Vec<(String, [f64; 3])> = self
            .joint_centres(&k)
            .into_iter()
            .map(|(label, p)| (label.to_string(), p))
            .collect();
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
    vec3::axis_angle([0.0, 1.0, 0.0], a)
}
fn rz(a: f64) -> [[f64; 3]; 3] {
    vec3::axis_angle([0.0, 0.0, 1.0], a)
}
fn rx(a: f64) -> [[f64; 3]; 3] {
    vec3::axis_angle([1.0, 0.0, 0.0], a)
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
    /// from the de Groot & Brand rhythm in DAS3's frames ([`Shoulder::rhythm_girdle`]), then
    /// the task posture ([`Shoulder::task_posture`]): the humerus kept where the task puts it
    /// (weighted highest), the girdle as near the rhythm as the closed chain allows (TS and AI
    /// on the thorax, the conoid tension-only), inside the model's joint ranges. Where the
    /// ranges forbid the task's elevation (with DAS3's, beyond about 105° in the frontal plane:
    /// SC_z ≤ 30° and GH_z ≤ 84° bind together), the humerus stops as near it as they allow.
    /// Returns the rhythm's posture and the task posture.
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
        let q = self.rhythm_reference(plane, elevation, axial, elbow, forearm, near);
        let c = self.task_posture(posture::Task::keeping_humerus(&q, near))?;
        Ok((q, c))
    }

    /// The rhythm's posture (rad) for [`Shoulder::rhythm_posture_near`], before the correction:
    /// the girdle from [`Shoulder::rhythm_girdle`], the GH angles that put the humerus at the
    /// task's humerothoracic angles, the elbow and forearm as given.
    pub fn rhythm_reference(
        &self,
        plane: f64,
        elevation: f64,
        axial: f64,
        elbow: f64,
        forearm: f64,
        near: Option<&[f64]>,
    ) -> Vec<f64> {
        let (rc, rs) = self.rhythm_girdle(plane, elevation);
        let sc = yzx(&rc);
        let ac = yzx(&vec3::matmul(&transpose(&rc), &rs));
        let rh = vec3::matmul(
            &vec3::matmul(&ry(plane.to_radians()), &rz(elevation.to_radians())),
            &ry(axial.to_radians()),
        );
        let mut gh = yzy(&vec3::matmul(&transpose(&rs), &rh));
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
        vec![
            sc[0],
            sc[1],
            sc[2],
            ac[0],
            ac[1],
            ac[2],
            gh[0],
            gh[1],
            gh[2],
            elbow.to_radians(),
            forearm.to_radians(),
        ]
    }
}
