//! Muscle paths in space: path points on bodies (fixed, conditional, moving with coordinates),
//! the wrap objects they pass, and a path's length, its nodes (the points and tangent points it
//! runs through, each with its Jacobian) and from them the exact moment arms, on any tree.
//!
//! Moment arms come from the envelope theorem: a path over wrap objects is the shortest one
//! for its tangent points, so ∂l/∂q is the sum over its straight pieces of
//! e · (∂P_end/∂q − ∂P_start/∂q), with each tangent point held fixed on its wrap object's
//! body. That is exact for paths whose wraps are exact geodesics (spheres, and the
//! `Shortest` cylinder and ellipsoid wraps that [`posed_wraps`] picks when `exact` is set).
//!
//! Path points and wraps see *path coordinates*: every coordinate of the source model
//! (dependent ones included), each following a solved coordinate ([`PathCoordinate`]).

use crate::biomech::function::Function;
use crate::biomech::multibody::{Kinematics, Multibody, Spatial};
use crate::biomech::vec3::{self, M3, V3};
use crate::biomech::wrap::path::{self as wpath, Element};
use crate::biomech::wrap::{PlaneMethod, Quadrant};
use num_dual::DualNum;

/// A rotation (body axes → parent axes) and a translation (parent frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transform {
    /// Rotation.
    pub r: [[f64; 3]; 3],
    /// Translation.
    pub p: [f64; 3],
}

impl Transform {
    /// The identity.
    pub const IDENTITY: Transform = Transform {
        r: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        p: [0.0; 3],
    };

    /// OpenSim's offset: `translation`, and `orientation` as body-fixed X-Y-Z angles.
    pub fn from_xyz(p: [f64; 3], xyz: [f64; 3]) -> Transform {
        let [x, y, z] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        let r = vec3::matmul(
            &vec3::matmul(&vec3::axis_angle(x, xyz[0]), &vec3::axis_angle(y, xyz[1])),
            &vec3::axis_angle(z, xyz[2]),
        );
        Transform { r, p }
    }

    /// self ∘ other.
    pub fn then(&self, o: &Transform) -> Transform {
        let rp = vec3::mul(&self.r, o.p);
        Transform {
            r: vec3::matmul(&self.r, &o.r),
            p: [self.p[0] + rp[0], self.p[1] + rp[1], self.p[2] + rp[2]],
        }
    }

    /// The inverse.
    pub fn inverse(&self) -> Transform {
        let rt = transpose(&self.r);
        let p = vec3::mul(&rt, self.p);
        Transform {
            r: rt,
            p: [-p[0], -p[1], -p[2]],
        }
    }

    /// A point of the child frame in the parent frame.
    pub fn point(&self, x: [f64; 3]) -> [f64; 3] {
        let v = vec3::mul(&self.r, x);
        [v[0] + self.p[0], v[1] + self.p[1], v[2] + self.p[2]]
    }
}

pub(crate) fn transpose(a: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    [0, 1, 2].map(|i| [0, 1, 2].map(|j| a[j][i]))
}

/// Where a frame sits: a body (None = ground) and the frame's pose in it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameRef {
    /// The body: its index in the multibody (None = ground).
    pub body: Option<usize>,
    /// The frame in the body frame.
    pub pose: Transform,
}

/// How a path point sits on its body.
#[derive(Debug, Clone, PartialEq)]
pub enum PointKind {
    /// Fixed.
    Fixed,
    /// Active while coordinate `coordinate` is in `range` (± 1e-5).
    Conditional {
        /// Model coordinate index.
        coordinate: usize,
        /// Range.
        range: [f64; 2],
    },
    /// Each location component a function of a coordinate (None: the `location` value).
    Moving(Box<[Option<(usize, Function)>; 3]>),
}

/// A path point.
#[derive(Debug, Clone, PartialEq)]
pub struct PathPoint {
    /// Name.
    pub name: String,
    /// Its frame.
    pub frame: FrameRef,
    /// Location in its frame.
    pub location: [f64; 3],
    /// Fixed, conditional or moving.
    pub kind: PointKind,
}

/// Shape of a wrap object (its own frame: a cylinder's axis is z).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum WrapShape {
    /// Cylinder.
    Cylinder {
        /// Radius.
        radius: f64,
        /// Length along z.
        length: f64,
    },
    /// Sphere.
    Sphere {
        /// Radius.
        radius: f64,
    },
    /// Ellipsoid.
    Ellipsoid {
        /// Semi-axes along x, y, z.
        dimensions: [f64; 3],
    },
}

/// A wrap object on a body.
#[derive(Debug, Clone, PartialEq)]
pub struct WrapObject {
    /// Name.
    pub name: String,
    /// Body (multibody index; None = ground) and the object's frame in it.
    pub frame: FrameRef,
    /// Shape.
    pub shape: WrapShape,
    /// `quadrant` (`all`, `x`, `-y`, …).
    pub quadrant: Quadrant,
    /// Whether it is active.
    pub active: bool,
}

/// A path's use of a wrap object.
#[derive(Debug, Clone, PartialEq)]
pub struct PathWrap {
    /// Index in [`super::OsimModel`]'s wrap objects.
    pub object: usize,
    /// Path point range (1-based, inclusive; [-1, -1] = whole path).
    pub range: [i32; 2],
    /// `method` (hybrid, midpoint, axial): how OpenSim finds an ellipsoid's wrapping plane.
    pub method: PlaneMethod,
}

impl PathPoint {
    /// Whether the point is on the path at model coordinates `q`.
    pub fn active(&self, q: &[f64]) -> bool {
        match &self.kind {
            PointKind::Conditional { coordinate, range } => {
                let v = q[*coordinate];
                v >= range[0] - 1e-5 && v <= range[1] + 1e-5
            }
            _ => true,
        }
    }

    /// Location in its frame at model coordinates `q` (each clamped to `ranges`).
    pub fn local<D: DualNum<Primitive = f64> + Copy>(
        &self,
        q: &[D],
        ranges: &[[f64; 2]],
    ) -> [D; 3] {
        let mut p = self.location.map(D::from);
        if let PointKind::Moving(comps) = &self.kind {
            for (k, c) in comps.iter().enumerate() {
                if let Some((ci, f)) = c {
                    let [lo, hi] = ranges[*ci];
                    let v = q[*ci];
                    let v = if v.re() < lo {
                        D::from(lo)
                    } else if v.re() > hi {
                        D::from(hi)
                    } else {
                        v
                    };
                    p[k] = f.value(v);
                }
            }
        }
        p
    }

    /// World position, from kinematics `k` of `mb` at model coordinates `q`.
    pub fn world<D: DualNum<Primitive = f64> + Copy>(
        &self,
        mb: &Multibody,
        k: &Kinematics<D, Spatial>,
        q: &[D],
        ranges: &[[f64; 2]],
    ) -> V3<D> {
        let l = self.local(q, ranges);
        let t = self.frame.pose;
        // the point in the body frame: p_frame + R_frame l
        let lb: [D; 3] =
            [0, 1, 2].map(|i| l[0] * t.r[i][0] + l[1] * t.r[i][1] + l[2] * t.r[i][2] + t.p[i]);
        match self.frame.body {
            None => lb,
            Some(b) => {
                let o = mb.position(k, Some(b), [0.0; 3]);
                let r = &k.rot[b];
                [0, 1, 2].map(|i| o[i] + r[i][0] * lb[0] + r[i][1] * lb[1] + r[i][2] * lb[2])
            }
        }
    }
}

impl PathPoint {
    /// A point fixed on `body` (None = ground) at `point` in its frame.
    pub fn fixed(body: Option<usize>, point: [f64; 3]) -> PathPoint {
        PathPoint {
            name: String::new(),
            frame: FrameRef {
                body,
                pose: Transform::IDENTITY,
            },
            location: point,
            kind: PointKind::Fixed,
        }
    }

    /// Location in the body frame at path coordinates `q` (see [`PathPoint::local`]), and for
    /// each moving component, the path coordinate it moves with and the derivative of the
    /// location by it.
    fn in_body<D: DualNum<Primitive = f64> + Copy>(
        &self,
        q: &[D],
        ranges: &[[f64; 2]],
    ) -> ([D; 3], Vec<(usize, V3<D>)>) {
        let t = self.frame.pose;
        let PointKind::Moving(comps) = &self.kind else {
            // a fixed point's body-frame location is a constant: no dual arithmetic
            return (t.point(self.location).map(D::from), Vec::new());
        };
        let mut l = self.location.map(D::from);
        let mut slopes = Vec::new();
        for (k, c) in comps.iter().enumerate() {
            if let Some((ci, f)) = c {
                let [lo, hi] = ranges[*ci];
                let v = q[*ci];
                if v.re() < lo || v.re() > hi {
                    l[k] = f.value(D::from(v.re().clamp(lo, hi)));
                } else {
                    let [fv, df, _] = f.eval(v);
                    l[k] = fv;
                    slopes.push((*ci, [0, 1, 2].map(|i| df * t.r[i][k])));
                }
            }
        }
        let lb = [0, 1, 2].map(|i| l[0] * t.r[i][0] + l[1] * t.r[i][1] + l[2] * t.r[i][2] + t.p[i]);
        (lb, slopes)
    }
}

/// A coordinate that path points and wraps see: a coordinate of the source model, which
/// follows a solved coordinate (itself, a coupled one, or a locked one fixed at a value is
/// not one: locking removes it).
#[derive(Debug, Clone, PartialEq)]
pub struct PathCoordinate {
    /// The solved coordinate it follows.
    pub solved: usize,
    /// q = f(q_solved); None: q = q_solved.
    pub function: Option<Function>,
    /// Its range (moving points clamp it there, as OpenSim does).
    pub range: [f64; 2],
}

/// The path coordinates' values and their derivatives by the solved coordinate each follows;
/// with no path coordinates, the solved coordinates themselves.
pub fn path_coordinates<D: DualNum<Primitive = f64> + Copy>(
    pcs: &[PathCoordinate],
    q: &[D],
) -> (Vec<D>, Vec<D>) {
    if pcs.is_empty() {
        return (q.to_vec(), vec![D::one(); q.len()]);
    }
    pcs.iter()
        .map(|c| match &c.function {
            None => (q[c.solved], D::one()),
            Some(f) => {
                let [v, d, _] = f.eval(q[c.solved]);
                (v, d)
            }
        })
        .unzip()
}

/// A frame's origin and rotation (columns: its axes) in the world.
pub fn posed<D: DualNum<Primitive = f64> + Copy>(
    mb: &Multibody,
    k: &Kinematics<D, Spatial>,
    f: &FrameRef,
) -> (V3<D>, M3<D>) {
    let (p, r) = (f.pose.p, f.pose.r);
    match f.body {
        None => (vec3::constant(p), r.map(|row| row.map(D::from))),
        Some(b) => {
            let rb = &k.rot[b];
            let o = mb.position(k, Some(b), p);
            let rot = [0, 1, 2].map(|i| {
                [0, 1, 2].map(|j| rb[i][0] * r[0][j] + rb[i][1] * r[1][j] + rb[i][2] * r[2][j])
            });
            (o, rot)
        }
    }
}

/// A path's wraps posed in the world, for its points' activity `active`: with OpenSim's
/// cylinder and ellipsoid methods, or with `exact`, the shortest paths over them.
pub fn posed_wraps<D: DualNum<Primitive = f64> + Copy>(
    mb: &Multibody,
    k: &Kinematics<D, Spatial>,
    objects: &[WrapObject],
    wraps: &[PathWrap],
    active: &[bool],
    exact: bool,
) -> Vec<wpath::PathWrap<D>> {
    wraps
        .iter()
        .map(|w| {
            let o = &objects[w.object];
            let (origin, rotation) = posed(mb, k, &o.frame);
            let shape = match o.shape {
                WrapShape::Cylinder { radius, length } => wpath::Shape::Cylinder {
                    radius,
                    length,
                    wrap: if exact {
                        wpath::CylinderWrap::Shortest
                    } else {
                        wpath::CylinderWrap::OpenSim
                    },
                },
                WrapShape::Sphere { radius } => wpath::Shape::Sphere { radius },
                WrapShape::Ellipsoid { dimensions } => wpath::Shape::Ellipsoid {
                    radii: dimensions,
                    wrap: if exact {
                        wpath::EllipsoidWrap::Shortest
                    } else {
                        wpath::EllipsoidWrap::Plane(w.method)
                    },
                },
            };
            wpath::PathWrap {
                shape,
                quadrant: o.quadrant,
                active: o.active,
                origin,
                rotation,
                range: wpath::active_range(w.range, active),
            }
        })
        .collect()
}

/// How a model's muscle paths pass their wrap objects.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Wrapping {
    /// The shortest path over each wrap object (a helix on a cylinder, a geodesic on an
    /// ellipsoid), passes iterated to round-off: the length is smooth and its moment arms
    /// are its exact derivatives −∂l/∂q (the envelope theorem).
    #[default]
    Exact,
    /// As OpenSim 4.6 computes it ([`wpath::wrap_path_as_opensim`]): its tangent-point
    /// methods, at most 8 passes to 0.5 mm, its stale tangent-point cache on paths over
    /// several wrap objects. The moment arms are then those of OpenSim's forces (a unit
    /// tension pulling along each straight piece at OpenSim's tangent points, as
    /// `GeometryPath::produceForces` applies it), which are not the derivatives of
    /// its length where its tangent points are not those of the shortest path (2 % on the
    /// squat-to-stand gluteus maximus). For reproducing OpenSim's and Moco's numbers.
    Opensim,
}

/// A point a path runs through at one instant: a path point, or a tangent point held on its
/// wrap object's body.
#[derive(Debug, Clone)]
pub struct PathNode<D> {
    /// The body it is on (None = ground).
    pub body: Option<usize>,
    /// World position.
    pub position: V3<D>,
    /// ∂position/∂q_j for every solved coordinate j.
    pub jacobian: Vec<V3<D>>,
    /// Whether a straight piece leads to the next node (false: the surface of a wrap object,
    /// or the last node).
    pub straight: bool,
}

/// A muscle's path at one instant.
#[derive(Debug, Clone)]
pub struct SpatialPath<D> {
    /// Length (straight pieces and surfaces).
    pub length: D,
    /// The nodes, in path order.
    pub nodes: Vec<PathNode<D>>,
}

impl<D: DualNum<Primitive = f64> + Copy> SpatialPath<D> {
    /// ∂l/∂q_j for every solved coordinate (the envelope theorem, see the module docs).
    pub fn moment_arms(&self, ndof: usize) -> Vec<D> {
        let mut arms = vec![D::zero(); ndof];
        for (a, b, e) in self.pieces() {
            for (j, arm) in arms.iter_mut().enumerate() {
                *arm += vec3::dot(e, vec3::sub(b.jacobian[j], a.jacobian[j]));
            }
        }
        arms
    }

    /// The straight pieces: start, end and unit direction.
    pub fn pieces(&self) -> impl Iterator<Item = (&PathNode<D>, &PathNode<D>, V3<D>)> {
        self.nodes.windows(2).filter(|w| w[0].straight).map(|w| {
            let d = vec3::sub(w[1].position, w[0].position);
            (&w[0], &w[1], vec3::scale(d, vec3::norm(d).recip()))
        })
    }
}

/// The path of `points` over `wraps` (of `objects`) on the tree `mb` with kinematics `k`,
/// at solved coordinates `q` whose path coordinates are `pcs` (see [`path_coordinates`]);
/// wraps as `wrapping` says.
#[allow(clippy::too_many_arguments)]
pub fn spatial_path<D: DualNum<Primitive = f64> + Copy>(
    mb: &Multibody,
    k: &Kinematics<D, Spatial>,
    pcs: &[PathCoordinate],
    objects: &[WrapObject],
    points: &[PathPoint],
    wraps: &[PathWrap],
    q: &[D],
    wrapping: Wrapping,
) -> SpatialPath<D> {
    let n = mb.ndof;
    let (qp, dq) = path_coordinates(pcs, q);
    let solved = |c: usize| if pcs.is_empty() { c } else { pcs[c].solved };
    let ranges: Vec<[f64; 2]> = if pcs.is_empty() {
        vec![[f64::NEG_INFINITY, f64::INFINITY]; q.len()]
    } else {
        pcs.iter().map(|c| c.range).collect()
    };
    let qr: Vec<f64> = qp.iter().map(|v| v.re()).collect();
    let active: Vec<bool> = points.iter().map(|p| p.active(&qr)).collect();
    let mut fixed: Vec<PathNode<D>> = Vec::new();
    for p in points
        .iter()
        .zip(&active)
        .filter(|(_, a)| **a)
        .map(|(p, _)| p)
    {
        let (lb, slopes) = p.in_body(&qp, &ranges);
        let body = p.frame.body;
        let position = match body {
            None => lb,
            Some(b) => vec3::add(mb.position(k, Some(b), [0.0; 3]), vec3::mul(&k.rot[b], lb)),
        };
        let mut jacobian = vec![[D::zero(); 3]; n];
        mb.point_jacobian(k, body, position, &mut jacobian);
        for (c, d) in slopes {
            let dw = match body {
                None => d,
                Some(b) => vec3::mul(&k.rot[b], d),
            };
            let j = solved(c);
            jacobian[j] = vec3::add(jacobian[j], vec3::scale(dw, dq[c]));
        }
        fixed.push(PathNode {
            body,
            position,
            jacobian,
            straight: true,
        });
    }
    if wraps.is_empty() {
        let length = fixed
            .windows(2)
            .map(|w| vec3::norm(vec3::sub(w[1].position, w[0].position)))
            .fold(D::zero(), |a, b| a + b);
        if let Some(last) = fixed.last_mut() {
            last.straight = false;
        }
        return SpatialPath {
            length,
            nodes: fixed,
        };
    }
    let pts: Vec<V3<D>> = fixed.iter().map(|p| p.position).collect();
    let exact = wrapping == Wrapping::Exact;
    let posed = posed_wraps(mb, k, objects, wraps, &active, exact);
    let wp = if exact {
        wpath::wrap_path_converged(&pts, &posed)
    } else {
        wpath::wrap_path_as_opensim(&pts, &posed)
    };
    let mut nodes = Vec::with_capacity(wp.elements.len() + 2);
    for e in &wp.elements {
        match *e {
            Element::Point(i) => nodes.push(fixed[i].clone()),
            Element::Wrap(w) => {
                let t = wp.tangents[w].expect("a wrap element has tangent points");
                // the pieces' directions from the reported tangent points, the point
                // Jacobians at the final pass's (they differ with OpenSim's stale cache only)
                let f = wp.final_tangents.as_ref().and_then(|f| f[w]).unwrap_or(t);
                let body = objects[wraps[w].object].frame.body;
                for (r, at, straight) in [(t.r1, f.r1, false), (t.r2, f.r2, true)] {
                    let mut jacobian = vec![[D::zero(); 3]; n];
                    mb.point_jacobian(k, body, at, &mut jacobian);
                    nodes.push(PathNode {
                        body,
                        position: r,
                        jacobian,
                        straight,
                    });
                }
            }
        }
    }
    if let Some(last) = nodes.last_mut() {
        last.straight = false;
    }
    SpatialPath {
        length: wp.length,
        nodes,
    }
}
