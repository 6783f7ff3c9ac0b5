//! OpenSim models (`.osim`, OpenSim 4.x XML) read into our model layer: the skeleton as a
//! [`Multibody`](crate::biomech::multibody::Multibody) ([`skeleton`]) and the muscles with their
//! paths ([`paths`]).
//!
//! What is read and how it maps is written in the module docs of each part; what is not read
//! (visual geometry, markers, probes, controllers, contact) is skipped, and the classes skipped
//! that could matter to a user are listed in [`OsimModel::warnings`].

mod build;
pub mod paths;
pub mod reduce;
mod show;
pub mod skeleton;
mod xml;

use crate::biomech::function::Function;
use crate::biomech::geometry;
use crate::biomech::multibody::{Body, Joint, Kinematics, Motion, Multibody, Spatial};
use crate::biomech::vec3::{self, V3};
use crate::biomech::wrap::path::{self as wpath, WrappedPath};
use crate::spec::SpecError;
use num_dual::DualNum;
pub use paths::{OsimMuscle, PathPoint, PathWrap, PointKind, WrapObject, WrapShape};
pub use skeleton::{Coordinate, Coupler, FrameRef, MotionType, Skeleton, Transform};
use std::path::Path;
use std::sync::Arc;
use xml::{child, Xml};

/// An OpenSim model.
#[derive(Debug, Clone)]
pub struct OsimModel {
    /// The model's name.
    pub name: String,
    /// Bodies, joints, coordinates and couplers.
    pub skeleton: Skeleton,
    /// Muscles.
    pub muscles: Vec<OsimMuscle>,
    /// Wrap objects.
    pub wrap_objects: Vec<WrapObject>,
    /// What was skipped that could matter.
    pub warnings: Vec<String>,
}

/// Largest `.osim` file read (full-body models are about 1 MB).
pub const MAX_OSIM_SIZE: u64 = 64 << 20;

/// Reads an `.osim` file.
pub fn load_osim(file: &Path) -> Result<OsimModel, SpecError> {
    load_osim_rooted(file, None)
}

/// Reads an `.osim` file with its tree re-rooted at body `root` (welded to the ground where
/// the default posture puts it; the joint that held that branch to the ground is dropped with
/// its coordinates, the joints on the way reversed).
pub fn load_osim_rooted(file: &Path, root: Option<&str>) -> Result<OsimModel, SpecError> {
    let bytes = crate::spec::read_limited(file, MAX_OSIM_SIZE, "model file")
        .map_err(|m| SpecError::whole_file(file, m))?;
    load_osim_str_rooted(crate::spec::utf8(&bytes, file)?, file, root)
}

/// Reads `.osim` text; `file` names it in messages.
pub fn load_osim_str(src: &str, file: &Path) -> Result<OsimModel, SpecError> {
    load_osim_str_rooted(src, file, None)
}

/// Reads `.osim` text re-rooted at `root` (see [`load_osim_rooted`]).
pub fn load_osim_str_rooted(
    src: &str,
    file: &Path,
    new_root: Option<&str>,
) -> Result<OsimModel, SpecError> {
    let x = Xml::parse(src, file)?;
    let root = x.doc.root_element();
    if root.tag_name().name() != "OpenSimDocument" {
        return Err(x.err(
            root,
            "not an OpenSim model: the root element is not <OpenSimDocument>",
        ));
    }
    let version: u32 = root
        .attribute("Version")
        .and_then(|v| v.trim().parse().ok())
        .unwrap_or(0);
    if version < 40000 {
        return Err(x.err(
            root,
            format!(
                "document version {version}: OpenSim 4 models (version 40000 or later) are read; \
                 open and save this file in OpenSim 4 to update it"
            ),
        ));
    }
    let model = child(root, "Model").ok_or_else(|| x.err(root, "no <Model> element"))?;
    let skeleton = skeleton::read(&x, model, new_root)?;
    let (muscles, wrap_objects, mut warnings) = paths::read(&x, model, &skeleton)?;
    warnings.splice(0..0, skeleton_warnings(&x, model));
    Ok(OsimModel {
        name: xml::name(model).to_string(),
        skeleton,
        muscles,
        wrap_objects,
        warnings,
    })
}

/// Constraints other than coordinate couplers, which are not read.
fn skeleton_warnings(x: &Xml<'_>, model: xml::El<'_>) -> Vec<String> {
    xml::set_objects(model, "ConstraintSet")
        .into_iter()
        .filter(|c| c.tag_name().name() != "CoordinateCouplerConstraint")
        .map(|c| {
            let p = x.doc.text_pos_at(c.range().start);
            format!(
                "line {}: constraint {} ({}) is not read",
                p.row,
                xml::name(c),
                c.tag_name().name()
            )
        })
        .collect()
}

impl Skeleton {
    /// The multibody on the independent coordinates only: every joint on a coupled
    /// coordinate q_d = g(q_i) moves by f(g(q_i)) instead. Returns it and, for each of its
    /// coordinates, the index of the model coordinate.
    pub fn independent_multibody(&self) -> (Multibody, Vec<usize>) {
        let n = self.coordinates.len();
        let coupled: Vec<Option<&Coupler>> = (0..n)
            .map(|c| self.couplers.iter().find(|k| k.dependent == c))
            .collect();
        let kept: Vec<usize> = (0..n).filter(|&c| coupled[c].is_none()).collect();
        let mut new_index = vec![usize::MAX; n];
        for (i, &c) in kept.iter().enumerate() {
            new_index[c] = i;
        }
        let substitute = |c: usize, m: &Motion| -> (usize, Motion) {
            match coupled[c] {
                None => (new_index[c], m.clone()),
                Some(k) => {
                    let f = Function::Compose {
                        outer: Box::new(m.function()),
                        inner: Box::new(k.function.clone()),
                    };
                    (new_index[k.independent], Motion::Function(Arc::new(f)))
                }
            }
        };
        let bodies = self
            .multibody
            .bodies
            .iter()
            .map(|b| {
                let joint = match &b.joint {
                    Joint::Revolute {
                        coordinate,
                        axis,
                        motion,
                    } => {
                        let (coordinate, motion) = substitute(*coordinate, motion);
                        Joint::Revolute {
                            coordinate,
                            axis: *axis,
                            motion,
                        }
                    }
                    Joint::Prismatic {
                        coordinate,
                        axis,
                        motion,
                    } => {
                        let (coordinate, motion) = substitute(*coordinate, motion);
                        Joint::Prismatic {
                            coordinate,
                            axis: *axis,
                            motion,
                        }
                    }
                    j => j.clone(),
                };
                Body { joint, ..b.clone() }
            })
            .collect();
        let mb = Multibody {
            bodies,
            ndof: kept.len(),
            gravity: self.multibody.gravity,
        };
        (mb, kept)
    }

    /// Index in the multibody of the OpenSim body `name`.
    pub fn body(&self, name: &str) -> Option<usize> {
        self.bodies.iter().find(|(n, _)| n == name).map(|(_, i)| *i)
    }
}

impl OsimModel {
    /// Every coordinate's range.
    pub fn ranges(&self) -> Vec<[f64; 2]> {
        self.skeleton.coordinates.iter().map(|c| c.range).collect()
    }

    /// The active path points of muscle `i` in the world, at model coordinates `q` (every
    /// coordinate, dependent ones included) with kinematics `k` of the skeleton's multibody,
    /// without wrapping.
    pub fn path_points<D: DualNum<Primitive = f64> + Copy>(
        &self,
        k: &Kinematics<D, Spatial>,
        q: &[D],
        i: usize,
    ) -> Vec<V3<D>> {
        let qr: Vec<f64> = q.iter().map(|v| v.re()).collect();
        let ranges = self.ranges();
        self.muscles[i]
            .points
            .iter()
            .filter(|p| p.active(&qr))
            .map(|p| p.world(&self.skeleton.multibody, k, q, &ranges))
            .collect()
    }

    /// Muscle `i`'s path over its wrap objects (with OpenSim's semantics, without its
    /// artefacts when `as_opensim` is false: see [`crate::biomech::wrap::path`]), in the
    /// world, from kinematics `k` at model coordinates `q`.
    pub fn wrapped_path<D: DualNum<Primitive = f64> + Copy>(
        &self,
        k: &Kinematics<D, Spatial>,
        q: &[D],
        i: usize,
        as_opensim: bool,
    ) -> WrappedPath<D> {
        let m = &self.muscles[i];
        let qr: Vec<f64> = q.iter().map(|v| v.re()).collect();
        let active: Vec<bool> = m.points.iter().map(|p| p.active(&qr)).collect();
        let points = self.path_points(k, q, i);
        let mb = &self.skeleton.multibody;
        let wraps = geometry::posed_wraps(mb, k, &self.wrap_objects, &m.wraps, &active, false);
        if as_opensim {
            wpath::wrap_path_as_opensim(&points, &wraps)
        } else {
            wpath::wrap_path(&points, &wraps)
        }
    }

    /// Muscle `i`'s length over its wrap objects (see [`OsimModel::wrapped_path`]).
    pub fn muscle_length<D: DualNum<Primitive = f64> + Copy>(
        &self,
        k: &Kinematics<D, Spatial>,
        q: &[D],
        i: usize,
    ) -> D {
        if self.muscles[i].wraps.is_empty() {
            self.straight_length(k, q, i)
        } else {
            self.wrapped_path(k, q, i, false).length
        }
    }

    /// Length of muscle `i`'s path through its active points (straight segments; wrap objects
    /// are not applied).
    pub fn straight_length<D: DualNum<Primitive = f64> + Copy>(
        &self,
        k: &Kinematics<D, Spatial>,
        q: &[D],
        i: usize,
    ) -> D {
        let pts = self.path_points(k, q, i);
        pts.windows(2)
            .map(|w| vec3::norm(vec3::sub(w[1], w[0])))
            .fold(D::zero(), |a, b| a + b)
    }
}
