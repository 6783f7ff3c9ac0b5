//! One multibody tree for every model, in the style of Pinocchio: an f64 [`Multibody`] (bodies
//! parents first, a joint per body) and algorithms generic over the dual number — forward
//! kinematics, point positions, velocities and Jacobians, recursive Newton–Euler with external
//! forces, the mass matrix, forward dynamics, joint reactions and energy.
//!
//! Conventions: a body's frame has its origin at its joint with the parent, at `location`
//! (parent frame; ground: world). A revolute joint rotates the child by `q · axis` about a unit
//! axis given in the parent frame (a Y-Z-X sequence of body-fixed rotations is three revolute
//! joints through massless intermediate bodies); a weld adds nothing. The orientation of body
//! `b` maps its frame to the world: `p_world = origin_b + R_b p_body`.
//!
//! The algorithms run on an [`Algebra`]: [`Spatial`] (3-D vectors, rotation matrices) for any
//! tree, or [`Planar`] for a tree that lies in the plane z = 0 with every axis along ±z (the
//! squat). The planar algebra is the spatial one restricted to that plane, as Pinocchio's
//! `JointModelRZ` is a revolute joint whose motion subspace is a constant: vectors keep their
//! x-y part, angular quantities their z part, orientations an angle. It computes exactly what
//! [`Spatial`] computes on such a tree (tested), at the cost of a planar code.

use crate::biomech::function::Function;
use crate::biomech::vec3::{self, M3, V3};
use num_dual::DualNum;
use std::sync::Arc;

/// How a joint's angle or displacement follows its coordinate: f(q).
#[derive(Debug, Clone, PartialEq)]
pub enum Motion {
    /// f(q) = q.
    Identity,
    /// f(q) = scale · q + offset (OpenSim's `LinearFunction`).
    Linear {
        /// Slope.
        scale: f64,
        /// Value at q = 0.
        offset: f64,
    },
    /// Any function of the coordinate (OpenSim's splines, polynomials, a coupler substituted
    /// into a joint's function): its f′ and f″ enter the velocities and accelerations.
    Function(Arc<Function>),
}

impl Motion {
    /// f(q).
    pub fn at<D: DualNum<Primitive = f64> + Copy>(&self, q: D) -> D {
        match self {
            Motion::Identity => q,
            Motion::Linear { scale, offset } => q * *scale + *offset,
            Motion::Function(f) => f.value(q),
        }
    }

    /// f as a [`Function`].
    pub fn function(&self) -> Function {
        match self {
            Motion::Identity => Function::identity(),
            Motion::Linear { scale, offset } => Function::Linear {
                slope: *scale,
                intercept: *offset,
            },
            Motion::Function(f) => (**f).clone(),
        }
    }
}

/// How a body hangs on its parent.
#[derive(Debug, Clone, PartialEq)]
pub enum Joint {
    /// Rotation by f(q[coordinate]) about `axis` (unit, parent frame).
    Revolute {
        /// Index of the generalised coordinate.
        coordinate: usize,
        /// Unit axis in the parent frame.
        axis: [f64; 3],
        /// f.
        motion: Motion,
    },
    /// Translation by f(q[coordinate]) along `axis` (unit, parent frame), after `location`.
    Prismatic {
        /// Index of the generalised coordinate.
        coordinate: usize,
        /// Unit axis in the parent frame.
        axis: [f64; 3],
        /// f.
        motion: Motion,
    },
    /// Rigidly attached, its frame rotated by a constant rotation (parent frame; an OpenSim
    /// offset frame's orientation).
    Fixed {
        /// Child → parent rotation.
        rotation: [[f64; 3]; 3],
    },
    /// Rigidly attached.
    Weld,
}

impl Joint {
    /// A revolute joint with f(q) = q.
    pub fn revolute(coordinate: usize, axis: [f64; 3]) -> Joint {
        Joint::Revolute {
            coordinate,
            axis,
            motion: Motion::Identity,
        }
    }
}

/// A rigid body.
#[derive(Debug, Clone, PartialEq)]
pub struct Body {
    /// Name.
    pub name: String,
    /// Parent body (None = ground).
    pub parent: Option<usize>,
    /// Joint.
    pub joint: Joint,
    /// Name of the joint with the parent (a weld is a joint too: it carries a reaction).
    pub joint_name: String,
    /// Joint location in the parent frame (ground: world coordinates), m.
    pub location: [f64; 3],
    /// Mass (kg); 0 for the massless frames between the rotations of a spherical joint.
    pub mass: f64,
    /// Centre of mass in the body frame (m).
    pub com: [f64; 3],
    /// Inertia about the centre of mass, body frame (kg m²).
    pub inertia: [[f64; 3]; 3],
}

/// A tree of bodies rooted at the ground.
#[derive(Debug, Clone, PartialEq)]
pub struct Multibody {
    /// Bodies, parents first.
    pub bodies: Vec<Body>,
    /// Number of generalised coordinates.
    pub ndof: usize,
    /// Gravity (m/s²) in world coordinates.
    pub gravity: [f64; 3],
}

/// The vector algebra the algorithms run on: linear vectors `V`, angular vectors `W` and
/// orientations `R`.
pub trait Algebra<D: DualNum<Primitive = f64> + Copy>: Copy + std::fmt::Debug {
    /// A point, a linear velocity or a force.
    type V: Copy + std::fmt::Debug;
    /// An angular velocity, acceleration or moment.
    type W: Copy + std::fmt::Debug;
    /// A body → world rotation.
    type R: Copy + std::fmt::Debug;
    /// Whether angular vectors have three components (gyroscopic terms exist).
    const SPATIAL: bool;
    /// A constant vector.
    fn v(p: [f64; 3]) -> Self::V;
    /// The zero angular vector.
    fn w0() -> Self::W;
    /// The identity rotation.
    fn identity() -> Self::R;
    /// a + b.
    fn add(a: Self::V, b: Self::V) -> Self::V;
    /// a − b.
    fn sub(a: Self::V, b: Self::V) -> Self::V;
    /// s a.
    fn scale(a: Self::V, s: D) -> Self::V;
    /// a · b.
    fn dot(a: Self::V, b: Self::V) -> D;
    /// a + b (angular).
    fn wadd(a: Self::W, b: Self::W) -> Self::W;
    /// s a (angular).
    fn wscale(a: Self::W, s: D) -> Self::W;
    /// a · b (angular).
    fn wdot(a: Self::W, b: Self::W) -> D;
    /// R p for a constant p.
    fn rotate(r: &Self::R, p: [f64; 3]) -> Self::V;
    /// R · Rot(axis, q).
    fn turn(r: &Self::R, axis: [f64; 3], q: D) -> Self::R;
    /// R · C for a constant rotation C.
    fn fixed(r: &Self::R, c: &[[f64; 3]; 3]) -> Self::R;
    /// R axis, as an angular vector.
    fn axis(r: &Self::R, axis: [f64; 3]) -> Self::W;
    /// ω × v.
    fn w_cross_v(w: Self::W, v: Self::V) -> Self::V;
    /// a × b, an angular vector (a moment r × f).
    fn v_cross_v(a: Self::V, b: Self::V) -> Self::W;
    /// a × b of two angular vectors (zero in the plane).
    fn w_cross_w(a: Self::W, b: Self::W) -> Self::W;
    /// ω × (ω × r).
    fn centripetal(w: Self::W, r: Self::V) -> Self::V;
    /// R I Rᵀ w: the inertia `i` (body frame) applied to a world angular vector.
    fn inertia(r: &Self::R, i: &[[f64; 3]; 3], w: Self::W) -> Self::W;
}

/// 3-D vectors and rotation matrices: any tree.
#[derive(Debug, Clone, Copy)]
pub struct Spatial;

/// The plane z = 0: x-y vectors, z angular components, orientations as angles. Only for trees
/// where [`Multibody::is_planar`] holds.
#[derive(Debug, Clone, Copy)]
pub struct Planar;

/// An orientation in the plane: the angle and its cosine and sine.
#[derive(Debug, Clone, Copy)]
pub struct PlaneRotation<D> {
    /// Angle (counter-clockwise about z).
    pub angle: D,
    /// cos(angle).
    pub cos: D,
    /// sin(angle).
    pub sin: D,
}

impl<D: DualNum<Primitive = f64> + Copy> Algebra<D> for Spatial {
    type V = V3<D>;
    type W = V3<D>;
    type R = M3<D>;
    const SPATIAL: bool = true;
    fn v(p: [f64; 3]) -> V3<D> {
        vec3::constant(p)
    }
    fn w0() -> V3<D> {
        [D::zero(); 3]
    }
    fn identity() -> M3<D> {
        vec3::identity()
    }
    fn add(a: V3<D>, b: V3<D>) -> V3<D> {
        vec3::add(a, b)
    }
    fn sub(a: V3<D>, b: V3<D>) -> V3<D> {
        vec3::sub(a, b)
    }
    fn scale(a: V3<D>, s: D) -> V3<D> {
        vec3::scale(a, s)
    }
    fn dot(a: V3<D>, b: V3<D>) -> D {
        vec3::dot(a, b)
    }
    fn wadd(a: V3<D>, b: V3<D>) -> V3<D> {
        vec3::add(a, b)
    }
    fn wscale(a: V3<D>, s: D) -> V3<D> {
        vec3::scale(a, s)
    }
    fn wdot(a: V3<D>, b: V3<D>) -> D {
        vec3::dot(a, b)
    }
    fn rotate(r: &M3<D>, p: [f64; 3]) -> V3<D> {
        vec3::mul_const(r, p)
    }
    fn turn(r: &M3<D>, axis: [f64; 3], q: D) -> M3<D> {
        vec3::matmul(r, &vec3::axis_angle(axis, q))
    }
    fn fixed(r: &M3<D>, c: &[[f64; 3]; 3]) -> M3<D> {
        [0, 1, 2]
            .map(|i| [0, 1, 2].map(|j| r[i][0] * c[0][j] + r[i][1] * c[1][j] + r[i][2] * c[2][j]))
    }
    fn axis(r: &M3<D>, axis: [f64; 3]) -> V3<D> {
        vec3::mul_const(r, axis)
    }
    fn w_cross_v(w: V3<D>, v: V3<D>) -> V3<D> {
        vec3::cross(w, v)
    }
    fn v_cross_v(a: V3<D>, b: V3<D>) -> V3<D> {
        vec3::cross(a, b)
    }
    fn w_cross_w(a: V3<D>, b: V3<D>) -> V3<D> {
        vec3::cross(a, b)
    }
    fn centripetal(w: V3<D>, r: V3<D>) -> V3<D> {
        vec3::cross(w, vec3::cross(w, r))
    }
    fn inertia(r: &M3<D>, i: &[[f64; 3]; 3], w: V3<D>) -> V3<D> {
        vec3::mul(r, vec3::const_mul(i, vec3::mul_t(r, w)))
    }
}

impl<D: DualNum<Primitive = f64> + Copy> Algebra<D> for Planar {
    type V = [D; 2];
    type W = D;
    type R = PlaneRotation<D>;
    const SPATIAL: bool = false;
    fn v(p: [f64; 3]) -> [D; 2] {
        [D::from(p[0]), D::from(p[1])]
    }
    fn w0() -> D {
        D::zero()
    }
    fn identity() -> PlaneRotation<D> {
        PlaneRotation {
            angle: D::zero(),
            cos: D::one(),
            sin: D::zero(),
        }
    }
    fn add(a: [D; 2], b: [D; 2]) -> [D; 2] {
        [a[0] + b[0], a[1] + b[1]]
    }
    fn sub(a: [D; 2], b: [D; 2]) -> [D; 2] {
        [a[0] - b[0], a[1] - b[1]]
    }
    fn scale(a: [D; 2], s: D) -> [D; 2] {
        [a[0] * s, a[1] * s]
    }
    fn dot(a: [D; 2], b: [D; 2]) -> D {
        a[0] * b[0] + a[1] * b[1]
    }
    fn wadd(a: D, b: D) -> D {
        a + b
    }
    fn wscale(a: D, s: D) -> D {
        a * s
    }
    fn wdot(a: D, b: D) -> D {
        a * b
    }
    fn rotate(r: &PlaneRotation<D>, p: [f64; 3]) -> [D; 2] {
        [r.cos * p[0] - r.sin * p[1], r.sin * p[0] + r.cos * p[1]]
    }
    fn turn(r: &PlaneRotation<D>, axis: [f64; 3], q: D) -> PlaneRotation<D> {
        let angle = r.angle + q * axis[2];
        let (sin, cos) = angle.sin_cos();
        PlaneRotation { angle, cos, sin }
    }
    fn fixed(r: &PlaneRotation<D>, c: &[[f64; 3]; 3]) -> PlaneRotation<D> {
        let angle = r.angle + c[1][0].atan2(c[0][0]);
        let (sin, cos) = angle.sin_cos();
        PlaneRotation { angle, cos, sin }
    }
    fn axis(_: &PlaneRotation<D>, axis: [f64; 3]) -> D {
        D::from(axis[2])
    }
    fn w_cross_v(w: D, v: [D; 2]) -> [D; 2] {
        [-(v[1] * w), v[0] * w]
    }
    fn v_cross_v(a: [D; 2], b: [D; 2]) -> D {
        a[0] * b[1] - a[1] * b[0]
    }
    fn w_cross_w(_: D, _: D) -> D {
        D::zero()
    }
    fn centripetal(w: D, r: [D; 2]) -> [D; 2] {
        let w2 = -(w * w);
        [r[0] * w2, r[1] * w2]
    }
    fn inertia(_: &PlaneRotation<D>, i: &[[f64; 3]; 3], w: D) -> D {
        w * i[2][2]
    }
}

/// Orientations, positions and velocities of every body for one (q, u).
#[derive(Debug, Clone)]
pub struct Kinematics<D: DualNum<Primitive = f64> + Copy, A: Algebra<D>> {
    /// Body → world rotations.
    pub rot: Vec<A::R>,
    /// Joint origins in the world.
    pub origin: Vec<A::V>,
    /// Angular velocities (world).
    pub omega: Vec<A::W>,
    /// Origin velocities (world).
    pub velocity: Vec<A::V>,
    /// f′(q) and f″(q) of every body's joint motion ([`Motion::Function`] joints only; unused
    /// elsewhere).
    pub slope: Vec<[D; 2]>,
}

impl<D: DualNum<Primitive = f64> + Copy, A: Algebra<D>> Kinematics<D, A> {
    /// No bodies, no capacity.
    pub fn empty() -> Self {
        Kinematics {
            rot: Vec::new(),
            origin: Vec::new(),
            omega: Vec::new(),
            velocity: Vec::new(),
            slope: Vec::new(),
        }
    }

    fn clear(&mut self) {
        self.rot.clear();
        self.origin.clear();
        self.omega.clear();
        self.velocity.clear();
        self.slope.clear();
    }
}

/// Accelerations of every body (forward pass of Newton–Euler).
struct BodyAccelerations<V, W> {
    alpha: Vec<W>,
    acc: Vec<V>,
    acc_com: Vec<V>,
    com: Vec<V>,
}

impl<V, W> BodyAccelerations<V, W> {
    fn new() -> Self {
        BodyAccelerations {
            alpha: Vec::new(),
            acc: Vec::new(),
            acc_com: Vec::new(),
            com: Vec::new(),
        }
    }
}

/// The workspace of the tree's algorithms for one number type and algebra, in the style of
/// Pinocchio's `Data`: the kinematics and Newton–Euler buffers that a pass fills, kept between
/// passes so that a derivative callback allocates nothing per collocation point (issue 24:
/// a dozen vectors per inverse-dynamics pass, 13 % of the squat's Hessian callback in malloc
/// and free). [`Multibody::inverse_dynamics_in`] leaves the kinematics in `kin`.
pub struct Data<D: DualNum<Primitive = f64> + Copy, A: Algebra<D>> {
    /// The kinematics of the last pass.
    pub kin: Kinematics<D, A>,
    acc: BodyAccelerations<A::V, A::W>,
    force: Vec<A::V>,
    moment: Vec<A::W>,
    /// Point Jacobians of a path's two segment ends (see `Model::muscle_path_in`).
    pub(crate) ends: [Vec<A::V>; 2],
}

impl<D: DualNum<Primitive = f64> + Copy, A: Algebra<D>> Default for Data<D, A> {
    fn default() -> Self {
        Data {
            kin: Kinematics::empty(),
            acc: BodyAccelerations::new(),
            force: Vec::new(),
            moment: Vec::new(),
            ends: [Vec::new(), Vec::new()],
        }
    }
}

/// An external force on a body: (body, world point of application, world force).
pub type PointForce<V> = (usize, V, V);

impl Multibody {
    /// Whether the tree lies in the plane z = 0 with every joint axis along ±z and gravity in
    /// the plane, so that [`Planar`] computes it exactly.
    pub fn is_planar(&self) -> bool {
        self.gravity[2] == 0.0
            && self.bodies.iter().all(|b| {
                b.location[2] == 0.0
                    && b.com[2] == 0.0
                    && match b.joint {
                        Joint::Revolute { axis, .. } => axis[0] == 0.0 && axis[1] == 0.0,
                        Joint::Prismatic { axis, .. } => axis[2] == 0.0,
                        Joint::Fixed { rotation: c } => {
                            c[2] == [0.0, 0.0, 1.0] && c[0][2] == 0.0 && c[1][2] == 0.0
                        }
                        Joint::Weld => true,
                    }
            })
    }

    /// Forward kinematics (orientations, positions and velocities).
    pub fn kinematics<D: DualNum<Primitive = f64> + Copy, A: Algebra<D>>(
        &self,
        q: &[D],
        u: &[D],
    ) -> Kinematics<D, A> {
        self.kinematics_of(q, u, None)
    }

    /// Forward kinematics of the bodies in `only` (all: None); `only` must hold the parent of
    /// every body it holds ([`Multibody::ancestors`]). The other bodies get the identity and
    /// zeros. An empty `u` is the tree at rest: the velocities are zero and not computed.
    pub fn kinematics_of<D: DualNum<Primitive = f64> + Copy, A: Algebra<D>>(
        &self,
        q: &[D],
        u: &[D],
        only: Option<&[bool]>,
    ) -> Kinematics<D, A> {
        let mut k = Kinematics::empty();
        self.kinematics_in(q, u, only, &mut k);
        k
    }

    /// Spatial kinematics at rest (velocities zero), where the bodies marked `given` take
    /// their values from `base`, the f64 kinematics at the same q: for a dual pass whose
    /// directions move none of the joints above those bodies, so that their kinematics carry
    /// no derivatives and need no dual arithmetic. `given` must hold the parent of every body
    /// it holds.
    pub fn kinematics_at_rest_from<D: DualNum<Primitive = f64> + Copy>(
        &self,
        q: &[D],
        base: &Kinematics<f64, Spatial>,
        given: &[bool],
    ) -> Kinematics<D, Spatial> {
        let lift3 = |v: &V3<f64>| v.map(D::from);
        self.kinematics_with(q, &[], |i, k: &mut Kinematics<D, Spatial>| {
            if given[i] {
                k.slope.push(base.slope[i].map(D::from));
                k.rot.push(base.rot[i].map(|row| row.map(D::from)));
                k.origin.push(lift3(&base.origin[i]));
                k.omega.push([D::zero(); 3]);
                k.velocity.push([D::zero(); 3]);
            }
            given[i]
        })
    }

    /// The forward pass of [`Multibody::kinematics_of`]; `pushed(i, k)` may fill body `i`
    /// itself (returning true).
    fn kinematics_with<D: DualNum<Primitive = f64> + Copy, A: Algebra<D>>(
        &self,
        q: &[D],
        u: &[D],
        pushed: impl FnMut(usize, &mut Kinematics<D, A>) -> bool,
    ) -> Kinematics<D, A> {
        let mut k = Kinematics::empty();
        self.kinematics_fill(q, u, pushed, &mut k);
        k
    }

    /// Forward kinematics of the bodies in `only` (all: None) into `k`, reusing its vectors
    /// (see [`Multibody::kinematics_of`]).
    pub fn kinematics_in<D: DualNum<Primitive = f64> + Copy, A: Algebra<D>>(
        &self,
        q: &[D],
        u: &[D],
        only: Option<&[bool]>,
        k: &mut Kinematics<D, A>,
    ) {
        self.kinematics_fill(
            q,
            u,
            |i, k| {
                let skip = only.is_some_and(|o| !o[i]);
                if skip {
                    k.slope.push([D::one(), D::zero()]);
                    k.rot.push(A::identity());
                    k.origin.push(A::v([0.0; 3]));
                    k.omega.push(A::w0());
                    k.velocity.push(A::v([0.0; 3]));
                }
                skip
            },
            k,
        );
    }

    /// The forward pass into `k` (cleared first).
    fn kinematics_fill<D: DualNum<Primitive = f64> + Copy, A: Algebra<D>>(
        &self,
        q: &[D],
        u: &[D],
        mut pushed: impl FnMut(usize, &mut Kinematics<D, A>) -> bool,
        k: &mut Kinematics<D, A>,
    ) {
        debug_assert!(A::SPATIAL || self.is_planar());
        let rest = u.is_empty();
        k.clear();
        for (i, b) in self.bodies.iter().enumerate() {
            if pushed(i, k) {
                continue;
            }
            let (pr, po, pw, pv) = match b.parent {
                Some(p) => (k.rot[p], k.origin[p], k.omega[p], k.velocity[p]),
                None => (A::identity(), A::v([0.0; 3]), A::w0(), A::v([0.0; 3])),
            };
            let mut r = A::rotate(&pr, b.location);
            let mut v = if rest {
                pv
            } else {
                A::add(pv, A::w_cross_v(pw, r))
            };
            let mut slope = [D::one(), D::zero()];
            let (rot, w) = match &b.joint {
                Joint::Revolute {
                    coordinate,
                    axis,
                    motion,
                } => {
                    let (angle, s) = motion_at(motion, q[*coordinate]);
                    slope = s;
                    let rot = A::turn(&pr, *axis, angle);
                    if rest {
                        (rot, pw)
                    } else {
                        let rate = speed(motion, slope, u[*coordinate]);
                        (rot, A::wadd(pw, A::wscale(A::axis(&pr, *axis), rate)))
                    }
                }
                Joint::Prismatic {
                    coordinate,
                    axis,
                    motion,
                } => {
                    let (slide, s) = motion_at(motion, q[*coordinate]);
                    slope = s;
                    let ax = A::rotate(&pr, *axis);
                    let d = A::scale(ax, slide);
                    r = A::add(r, d);
                    if !rest {
                        v = A::add(
                            A::add(v, A::w_cross_v(pw, d)),
                            A::scale(ax, speed(motion, slope, u[*coordinate])),
                        );
                    }
                    (pr, pw)
                }
                Joint::Fixed { rotation } => (A::fixed(&pr, rotation), pw),
                Joint::Weld => (pr, pw),
            };
            k.slope.push(slope);
            k.rot.push(rot);
            k.origin.push(A::add(po, r));
            k.omega.push(w);
            k.velocity.push(v);
        }
    }

    /// World position of point `p` (body frame) of `body` (None = ground).
    pub fn position<D: DualNum<Primitive = f64> + Copy, A: Algebra<D>>(
        &self,
        k: &Kinematics<D, A>,
        body: Option<usize>,
        p: [f64; 3],
    ) -> A::V {
        match body {
            None => A::v(p),
            Some(b) => A::add(k.origin[b], A::rotate(&k.rot[b], p)),
        }
    }

    /// World position and velocity of point `p` (body frame) of `body` (None = ground).
    pub fn point<D: DualNum<Primitive = f64> + Copy, A: Algebra<D>>(
        &self,
        k: &Kinematics<D, A>,
        body: Option<usize>,
        p: [f64; 3],
    ) -> (A::V, A::V) {
        match body {
            None => (A::v(p), A::v([0.0; 3])),
            Some(b) => {
                let r = A::rotate(&k.rot[b], p);
                (
                    A::add(k.origin[b], r),
                    A::add(k.velocity[b], A::w_cross_v(k.omega[b], r)),
                )
            }
        }
    }

    /// ∂(world position `pos` of a point fixed on `body`)/∂q_j for every coordinate j.
    pub fn point_jacobian<D: DualNum<Primitive = f64> + Copy, A: Algebra<D>>(
        &self,
        k: &Kinematics<D, A>,
        body: Option<usize>,
        pos: A::V,
        out: &mut [A::V],
    ) {
        out.iter_mut().for_each(|o| *o = A::v([0.0; 3]));
        let mut b = body;
        while let Some(i) = b {
            let parent = self.bodies[i].parent;
            match &self.bodies[i].joint {
                Joint::Revolute {
                    coordinate,
                    axis,
                    motion,
                } => {
                    let pr = parent.map_or_else(A::identity, |p| k.rot[p]);
                    let d = A::w_cross_v(A::axis(&pr, *axis), A::sub(pos, k.origin[i]));
                    let c = *coordinate;
                    out[c] = A::add(out[c], scaled::<D, A>(motion, k.slope[i], d));
                }
                Joint::Prismatic {
                    coordinate,
                    axis,
                    motion,
                } => {
                    let pr = parent.map_or_else(A::identity, |p| k.rot[p]);
                    let d = A::rotate(&pr, *axis);
                    let c = *coordinate;
                    out[c] = A::add(out[c], scaled::<D, A>(motion, k.slope[i], d));
                }
                Joint::Fixed { .. } | Joint::Weld => {}
            }
            b = parent;
        }
    }

    /// Forward pass of Newton–Euler: angular accelerations, joint-origin accelerations, centre
    /// of mass accelerations (with gravity: relative to a ground that accelerates at −g, so
    /// that `m a_c` already contains `−m g`) and the world offsets joint → centre of mass.
    fn accelerations_of<D: DualNum<Primitive = f64> + Copy, A: Algebra<D>>(
        &self,
        k: &Kinematics<D, A>,
        u: &[D],
        udot: &[D],
        gravity: bool,
    ) -> BodyAccelerations<A::V, A::W> {
        let mut out = BodyAccelerations::new();
        self.accelerations_into(k, u, udot, gravity, &mut out);
        out
    }

    /// [`Multibody::accelerations_of`] into `out` (cleared first).
    fn accelerations_into<D: DualNum<Primitive = f64> + Copy, A: Algebra<D>>(
        &self,
        k: &Kinematics<D, A>,
        u: &[D],
        udot: &[D],
        gravity: bool,
        out: &mut BodyAccelerations<A::V, A::W>,
    ) {
        out.alpha.clear();
        out.acc.clear();
        out.acc_com.clear();
        out.com.clear();
        let g = if gravity {
            A::v(self.gravity.map(|x| -x))
        } else {
            A::v([0.0; 3])
        };
        for (i, b) in self.bodies.iter().enumerate() {
            let (pal, pacc, pw, pr) = match b.parent {
                Some(p) => (out.alpha[p], out.acc[p], k.omega[p], k.rot[p]),
                None => (A::w0(), g, A::w0(), A::identity()),
            };
            let origin_acc =
                |r: A::V| A::add(A::add(pacc, A::w_cross_v(pal, r)), A::centripetal(pw, r));
            let (a_o, al) = match &b.joint {
                Joint::Revolute {
                    coordinate,
                    axis,
                    motion,
                } => {
                    let c = *coordinate;
                    let ax = A::axis(&pr, *axis);
                    let acc = acceleration(motion, k.slope[i], u[c], udot[c]);
                    let al = A::wadd(pal, A::wscale(ax, acc));
                    let al = if A::SPATIAL {
                        let rel = A::wscale(ax, speed(motion, k.slope[i], u[c]));
                        A::wadd(al, A::w_cross_w(pw, rel))
                    } else {
                        al
                    };
                    (origin_acc(A::rotate(&pr, b.location)), al)
                }
                Joint::Prismatic {
                    coordinate,
                    axis,
                    motion,
                } => {
                    // the offset from the parent's origin includes the slide; relative
                    // velocity v_rel along the axis adds its rate and Coriolis 2 ω × v_rel
                    let c = *coordinate;
                    let po = b.parent.map_or_else(|| A::v([0.0; 3]), |p| k.origin[p]);
                    let ax = A::rotate(&pr, *axis);
                    let rel = A::scale(ax, speed(motion, k.slope[i], u[c]));
                    let coriolis = A::w_cross_v(pw, A::add(rel, rel));
                    let acc = acceleration(motion, k.slope[i], u[c], udot[c]);
                    let slide = A::add(A::scale(ax, acc), coriolis);
                    (A::add(origin_acc(A::sub(k.origin[i], po)), slide), pal)
                }
                Joint::Fixed { .. } | Joint::Weld => (origin_acc(A::rotate(&pr, b.location)), pal),
            };
            let d = A::rotate(&k.rot[i], b.com);
            let w = k.omega[i];
            let a_c = A::add(A::add(a_o, A::w_cross_v(al, d)), A::centripetal(w, d));
            out.alpha.push(al);
            out.acc.push(a_o);
            out.acc_com.push(a_c);
            out.com.push(d);
        }
    }

    /// Recursive Newton–Euler on kinematics `k` (its angular velocities are used; `u` only for
    /// the spatial joints' relative-velocity term): τ = M u̇ + h (with gravity if `gravity`)
    /// minus the generalised forces of `external`. Returns for every body the force (world)
    /// that its parent exerts on it through their joint, i.e. on the body's whole subtree.
    pub fn rnea<D: DualNum<Primitive = f64> + Copy, A: Algebra<D>>(
        &self,
        k: &Kinematics<D, A>,
        u: &[D],
        udot: &[D],
        gravity: bool,
        external: &[PointForce<A::V>],
        tau: &mut [D],
    ) -> Vec<A::V> {
        let mut ba = BodyAccelerations::new();
        let (mut force, mut moment) = (Vec::new(), Vec::new());
        self.rnea_parts(
            k,
            (u, udot),
            gravity,
            external,
            tau,
            (&mut ba, &mut force, &mut moment),
        );
        force
    }

    /// [`Multibody::rnea`] with its buffers given (the subtree forces left in `force`).
    #[allow(clippy::type_complexity)]
    fn rnea_parts<D: DualNum<Primitive = f64> + Copy, A: Algebra<D>>(
        &self,
        k: &Kinematics<D, A>,
        (u, udot): (&[D], &[D]),
        gravity: bool,
        external: &[PointForce<A::V>],
        tau: &mut [D],
        (ba, force, moment): (
            &mut BodyAccelerations<A::V, A::W>,
            &mut Vec<A::V>,
            &mut Vec<A::W>,
        ),
    ) {
        let n = self.bodies.len();
        self.accelerations_into(k, u, udot, gravity, ba);
        // backward pass: force and moment (about the body's joint origin) from the parent
        force.clear();
        force.resize(n, A::v([0.0; 3]));
        moment.clear();
        moment.resize(n, A::w0());
        for &(b, p, f) in external {
            force[b] = A::sub(force[b], f);
            moment[b] = A::wadd(
                moment[b],
                A::wscale(A::v_cross_v(A::sub(p, k.origin[b]), f), D::from(-1.0)),
            );
        }
        tau.iter_mut().for_each(|t| *t = D::zero());
        for i in (0..n).rev() {
            let b = &self.bodies[i];
            let ma = A::scale(ba.acc_com[i], D::from(b.mass));
            let f = A::add(force[i], ma);
            let mut m = A::wadd(moment[i], A::inertia(&k.rot[i], &b.inertia, ba.alpha[i]));
            if A::SPATIAL {
                let w = k.omega[i];
                m = A::wadd(m, A::w_cross_w(w, A::inertia(&k.rot[i], &b.inertia, w)));
            }
            m = A::wadd(m, A::v_cross_v(ba.com[i], ma));
            match &b.joint {
                Joint::Revolute {
                    coordinate,
                    axis,
                    motion,
                } => {
                    let pr = b.parent.map_or_else(A::identity, |p| k.rot[p]);
                    let m_axis = A::wdot(m, A::axis(&pr, *axis));
                    tau[*coordinate] += speed(motion, k.slope[i], m_axis);
                }
                Joint::Prismatic {
                    coordinate,
                    axis,
                    motion,
                } => {
                    let pr = b.parent.map_or_else(A::identity, |p| k.rot[p]);
                    let f_axis = A::dot(f, A::rotate(&pr, *axis));
                    tau[*coordinate] += speed(motion, k.slope[i], f_axis);
                }
                Joint::Fixed { .. } | Joint::Weld => {}
            }
            if let Some(p) = b.parent {
                let lever = A::sub(k.origin[i], k.origin[p]);
                force[p] = A::add(force[p], f);
                moment[p] = A::wadd(moment[p], A::wadd(m, A::v_cross_v(lever, f)));
            }
            force[i] = f;
        }
    }

    /// Inverse dynamics τ = M(q) u̇ + h(q, u) (gravity included) with external forces
    /// `external` (body, world point, world force).
    pub fn inverse_dynamics<D: DualNum<Primitive = f64> + Copy, A: Algebra<D>>(
        &self,
        q: &[D],
        u: &[D],
        udot: &[D],
        external: &[PointForce<A::V>],
        tau: &mut [D],
    ) -> Vec<A::V> {
        let k = self.kinematics::<D, A>(q, u);
        self.rnea(&k, u, udot, true, external, tau)
    }

    /// [`Multibody::inverse_dynamics`] in the workspace `data` (its kinematics and Newton–Euler
    /// buffers; the subtree forces are not returned).
    pub fn inverse_dynamics_in<D: DualNum<Primitive = f64> + Copy, A: Algebra<D>>(
        &self,
        data: &mut Data<D, A>,
        (q, u, udot): (&[D], &[D], &[D]),
        external: &[PointForce<A::V>],
        tau: &mut [D],
    ) {
        let Data {
            kin,
            acc,
            force,
            moment,
            ..
        } = data;
        self.kinematics_in(q, u, None, kin);
        self.rnea_parts(kin, (u, udot), true, external, tau, (acc, force, moment));
    }

    /// Joint reaction forces: for every body, the force (world axes, N) that its parent (or the
    /// ground) exerts on it at its joint, for accelerations `udot` and external forces
    /// `external` = (body, world force) on the bodies (muscles, contacts). Newton for the
    /// subtree of each body: R_i = Σ_subtree m (a_c − g) − Σ_subtree F_ext.
    pub fn joint_reactions<D: DualNum<Primitive = f64> + Copy, A: Algebra<D>>(
        &self,
        k: &Kinematics<D, A>,
        u: &[D],
        udot: &[D],
        external: &[(usize, A::V)],
    ) -> Vec<A::V> {
        let n = self.bodies.len();
        let ba = self.accelerations_of(k, u, udot, true);
        let mut force: Vec<A::V> = (0..n)
            .map(|i| A::scale(ba.acc_com[i], D::from(self.bodies[i].mass)))
            .collect();
        for &(b, f) in external {
            force[b] = A::sub(force[b], f);
        }
        for i in (0..n).rev() {
            if let Some(p) = self.bodies[i].parent {
                force[p] = A::add(force[p], force[i]);
            }
        }
        force
    }

    /// Mass matrix (row-major) from the positions in `k`: columns are Newton–Euler with unit
    /// accelerations, no velocities and no gravity.
    pub fn mass_matrix_from<D: DualNum<Primitive = f64> + Copy, A: Algebra<D>>(
        &self,
        k: &Kinematics<D, A>,
    ) -> Vec<D> {
        let n = self.ndof;
        let mut k0 = k.clone();
        k0.omega.iter_mut().for_each(|w| *w = A::w0());
        let mut m = vec![D::zero(); n * n];
        let mut col = vec![D::zero(); n];
        let mut e = vec![D::zero(); n];
        let zero = vec![D::zero(); n];
        for j in 0..n {
            e.iter_mut().for_each(|x| *x = D::zero());
            e[j] = D::one();
            self.rnea(&k0, &zero, &e, false, &[], &mut col);
            for i in 0..n {
                m[i * n + j] = col[i];
            }
        }
        m
    }

    /// Mass matrix (row-major).
    pub fn mass_matrix<D: DualNum<Primitive = f64> + Copy, A: Algebra<D>>(
        &self,
        q: &[D],
    ) -> Vec<D> {
        let zero = vec![D::zero(); self.ndof];
        let k = self.kinematics::<D, A>(q, &zero);
        self.mass_matrix_from(&k)
    }

    /// Bias forces h(q, u) (Coriolis, centrifugal and gravity) from `k`.
    pub fn bias_from<D: DualNum<Primitive = f64> + Copy, A: Algebra<D>>(
        &self,
        k: &Kinematics<D, A>,
        u: &[D],
    ) -> Vec<D> {
        let zero = vec![D::zero(); self.ndof];
        let mut h = vec![D::zero(); self.ndof];
        self.rnea(k, u, &zero, true, &[], &mut h);
        h
    }

    /// Forward dynamics: u̇ = M(q)⁻¹ (Q − h(q, u)) for generalised forces `gen_force`.
    pub fn forward_dynamics<D: DualNum<Primitive = f64> + Copy, A: Algebra<D>>(
        &self,
        q: &[D],
        u: &[D],
        gen_force: &[D],
        udot: &mut [D],
    ) {
        let k = self.kinematics::<D, A>(q, u);
        let h = self.bias_from(&k, u);
        let mut m = self.mass_matrix_from(&k);
        let mut rhs: Vec<D> = (0..self.ndof).map(|i| gen_force[i] - h[i]).collect();
        solve_in_place(&mut m, &mut rhs, self.ndof);
        udot.copy_from_slice(&rhs);
    }

    /// Whether each body is one of `bodies` or an ancestor of one.
    pub fn ancestors(&self, bodies: impl IntoIterator<Item = usize>) -> Vec<bool> {
        let mut keep = vec![false; self.bodies.len()];
        for b in bodies {
            let mut at = Some(b);
            while let Some(i) = at {
                if keep[i] {
                    break;
                }
                keep[i] = true;
                at = self.bodies[i].parent;
            }
        }
        keep
    }

    /// Whether each body is `root` or one of its descendants.
    pub fn subtree(&self, root: usize) -> Vec<bool> {
        let mut inside = vec![false; self.bodies.len()];
        for (i, b) in self.bodies.iter().enumerate() {
            inside[i] = i == root || b.parent.is_some_and(|p| inside[p]);
        }
        inside
    }

    /// Kinetic plus potential energy.
    pub fn energy<D: DualNum<Primitive = f64> + Copy, A: Algebra<D>>(&self, q: &[D], u: &[D]) -> D {
        let k = self.kinematics::<D, A>(q, u);
        let g = A::v(self.gravity);
        let mut e = D::zero();
        for (i, b) in self.bodies.iter().enumerate() {
            if b.mass == 0.0 && b.inertia == [[0.0; 3]; 3] {
                continue;
            }
            let (c, v) = self.point(&k, Some(i), b.com);
            let w = k.omega[i];
            e += A::dot(v, v) * (0.5 * b.mass)
                + A::wdot(w, A::inertia(&k.rot[i], &b.inertia, w)) * 0.5
                - A::dot(c, g) * b.mass;
        }
        e
    }
}

/// f(q) and (f′(q), f″(q)); the slopes only for [`Motion::Function`] (the other motions
/// have constant slopes, used without a product).
fn motion_at<D: DualNum<Primitive = f64> + Copy>(motion: &Motion, q: D) -> (D, [D; 2]) {
    match motion {
        Motion::Function(f) => {
            let [v, d1, d2] = f.eval(q);
            (v, [d1, d2])
        }
        _ => (motion.at(q), [D::one(), D::zero()]),
    }
}

/// f′(q) · x (a rate, or a force projected on the joint axis), without a product for the
/// identity; `slope` = (f′, f″) from the kinematics.
fn speed<D: DualNum<Primitive = f64> + Copy>(motion: &Motion, slope: [D; 2], x: D) -> D {
    match motion {
        Motion::Identity => x,
        Motion::Linear { scale, .. } => x * *scale,
        Motion::Function(_) => x * slope[0],
    }
}

/// The joint's acceleration f′(q) u̇ + f″(q) u².
fn acceleration<D: DualNum<Primitive = f64> + Copy>(
    motion: &Motion,
    slope: [D; 2],
    u: D,
    udot: D,
) -> D {
    match motion {
        Motion::Function(_) => udot * slope[0] + u * u * slope[1],
        _ => speed(motion, slope, udot),
    }
}

/// f′(q) · v for a vector, without a product for the identity.
fn scaled<D: DualNum<Primitive = f64> + Copy, A: Algebra<D>>(
    motion: &Motion,
    slope: [D; 2],
    v: A::V,
) -> A::V {
    match motion {
        Motion::Identity => v,
        Motion::Linear { scale, .. } => A::scale(v, D::from(*scale)),
        Motion::Function(_) => A::scale(v, slope[0]),
    }
}

/// A planar body's inertia: `izz` about the centre of mass, about z.
pub fn planar_inertia(izz: f64) -> [[f64; 3]; 3] {
    [[0.0; 3], [0.0; 3], [0.0, 0.0, izz]]
}

/// Solves `a x = b` (row-major n×n) by Gaussian elimination with partial pivoting on the real
/// parts; `b` is overwritten by `x`.
pub fn solve_in_place<D: DualNum<Primitive = f64> + Copy>(a: &mut [D], b: &mut [D], n: usize) {
    for c in 0..n {
        let p = (c..n)
            .max_by(|&i, &j| {
                a[i * n + c]
                    .re()
                    .abs()
                    .partial_cmp(&a[j * n + c].re().abs())
                    .unwrap_or(std::cmp::Ordering::Equal)
            })
            .unwrap_or(c);
        if p != c {
            for j in 0..n {
                a.swap(c * n + j, p * n + j);
            }
            b.swap(c, p);
        }
        let piv = a[c * n + c];
        for r in c + 1..n {
            let f = a[r * n + c] / piv;
            for j in c..n {
                let v = a[c * n + j];
                a[r * n + j] -= f * v;
            }
            let v = b[c];
            b[r] -= f * v;
        }
    }
    for c in (0..n).rev() {
        let mut s = b[c];
        for j in c + 1..n {
            s -= a[c * n + j] * b[j];
        }
        b[c] = s / a[c * n + c];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use num_dual::Dual64;

    fn body(
        name: &str,
        parent: Option<usize>,
        joint: Joint,
        location: [f64; 3],
        mass: f64,
        com: [f64; 3],
        inertia: [[f64; 3]; 3],
    ) -> Body {
        Body {
            name: name.into(),
            parent,
            joint,
            joint_name: format!("{name}_joint"),
            location,
            mass,
            com,
            inertia,
        }
    }

    /// z-rotation by `a` as a constant matrix.
    fn rot_z(a: f64) -> [[f64; 3]; 3] {
        let (s, c) = a.sin_cos();
        [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
    }

    /// A planar chain hanging from a ground joint: revolutes (one with a linear motion), a
    /// weld, a fixed rotation and a slider in the plane that shares a coordinate with a
    /// revolute (a coupled joint, as OpenSim's knees).
    fn chain() -> Multibody {
        let rz = |c, s: f64| Joint::revolute(c, [0.0, 0.0, s]);
        let i = planar_inertia;
        let lin = Motion::Linear {
            scale: -0.5,
            offset: 0.2,
        };
        Multibody {
            bodies: vec![
                body(
                    "a",
                    None,
                    rz(0, 1.0),
                    [0.1, 0.2, 0.0],
                    3.0,
                    [0.0, -0.3, 0.0],
                    i(0.2),
                ),
                body(
                    "b",
                    Some(0),
                    rz(1, -1.0),
                    [0.0, -0.6, 0.0],
                    2.0,
                    [0.1, -0.2, 0.0],
                    i(0.1),
                ),
                body(
                    "c",
                    Some(1),
                    Joint::Weld,
                    [0.0, -0.5, 0.0],
                    0.5,
                    [0.05, 0.0, 0.0],
                    i(0.01),
                ),
                body(
                    "d",
                    Some(2),
                    rz(2, 1.0),
                    [0.2, 0.0, 0.0],
                    1.0,
                    [0.0, 0.1, 0.0],
                    i(0.05),
                ),
                body(
                    "e",
                    Some(3),
                    Joint::Fixed {
                        rotation: rot_z(0.4),
                    },
                    [0.1, 0.1, 0.0],
                    0.7,
                    [0.02, 0.03, 0.0],
                    i(0.02),
                ),
                body(
                    "f",
                    Some(4),
                    Joint::Prismatic {
                        coordinate: 1,
                        axis: [0.6, 0.8, 0.0],
                        motion: lin.clone(),
                    },
                    [0.0, 0.05, 0.0],
                    0.4,
                    [0.01, 0.0, 0.0],
                    i(0.01),
                ),
                body(
                    "g",
                    Some(5),
                    Joint::Revolute {
                        coordinate: 0,
                        axis: [0.0, 0.0, 1.0],
                        motion: lin.clone(),
                    },
                    [0.1, 0.0, 0.0],
                    0.3,
                    [0.0, 0.05, 0.0],
                    i(0.005),
                ),
            ],
            ndof: 3,
            gravity: [0.0, -9.81, 0.0],
        }
    }

    /// A spatial chain: oblique revolutes (one with a linear motion), a fixed rotation, an
    /// oblique slider sharing its coordinate with a revolute, full inertia tensors.
    fn spatial_chain() -> Multibody {
        let n = |v: [f64; 3]| {
            let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            v.map(|x| x / l)
        };
        let inertia = |d: f64| {
            [
                [0.02 * d, 0.001, -0.002],
                [0.001, 0.03 * d, 0.0015],
                [-0.002, 0.0015, 0.025 * d],
            ]
        };
        let fixed = vec3::matmul(
            &vec3::axis_angle([1.0, 0.0, 0.0], 0.3),
            &vec3::axis_angle([0.0, 1.0, 0.0], -0.7),
        );
        Multibody {
            bodies: vec![
                body(
                    "a",
                    None,
                    Joint::revolute(0, n([0.2, 1.0, 0.1])),
                    [0.0, 0.1, 0.0],
                    2.0,
                    [0.1, -0.2, 0.05],
                    inertia(1.0),
                ),
                body(
                    "b",
                    Some(0),
                    Joint::Revolute {
                        coordinate: 1,
                        axis: n([1.0, 0.0, 0.3]),
                        motion: Motion::Linear {
                            scale: 1.5,
                            offset: -0.1,
                        },
                    },
                    [0.0, -0.4, 0.1],
                    1.5,
                    [0.0, -0.15, 0.02],
                    inertia(0.8),
                ),
                body(
                    "c",
                    Some(1),
                    Joint::Fixed { rotation: fixed },
                    [0.05, -0.3, 0.0],
                    0.0,
                    [0.0; 3],
                    [[0.0; 3]; 3],
                ),
                body(
                    "d",
                    Some(2),
                    Joint::Prismatic {
                        coordinate: 2,
                        axis: n([0.3, -1.0, 0.2]),
                        motion: Motion::Identity,
                    },
                    [0.0, 0.0, 0.05],
                    0.8,
                    [0.02, -0.1, 0.0],
                    inertia(0.5),
                ),
                body(
                    "e",
                    Some(3),
                    Joint::revolute(2, n([0.0, 0.4, 1.0])),
                    [0.0, -0.2, 0.0],
                    0.5,
                    [0.03, 0.0, -0.02],
                    inertia(0.3),
                ),
            ],
            ndof: 3,
            gravity: [0.0, -9.81, 0.0],
        }
    }

    #[test]
    fn planar_algebra_computes_what_the_spatial_one_computes() {
        let mb = chain();
        assert!(mb.is_planar());
        let q = [0.3, -0.7, 1.1];
        let u = [0.5, 1.5, -2.0];
        let ud = [1.0, -3.0, 0.4];
        let (mut tp, mut ts) = ([0.0; 3], [0.0; 3]);
        let kp = mb.kinematics::<f64, Planar>(&q, &u);
        let ks = mb.kinematics::<f64, Spatial>(&q, &u);
        let ext_p = [(6, [0.4, 0.1], [2.0, -1.0])];
        let ext_s = [(6, [0.4, 0.1, 0.0], [2.0, -1.0, 0.0])];
        let fp = mb.rnea(&kp, &u, &ud, true, &ext_p, &mut tp);
        let fs = mb.rnea(&ks, &u, &ud, true, &ext_s, &mut ts);
        for j in 0..3 {
            assert!((tp[j] - ts[j]).abs() < 1e-12, "{tp:?} vs {ts:?}");
        }
        for (a, b) in fp.iter().zip(&fs) {
            assert!((a[0] - b[0]).abs() < 1e-12 && (a[1] - b[1]).abs() < 1e-12);
            assert!(b[2].abs() < 1e-12);
        }
        let (ep, es) = (
            mb.energy::<f64, Planar>(&q, &u),
            mb.energy::<f64, Spatial>(&q, &u),
        );
        assert!((ep - es).abs() < 1e-12);
        let (mp, ms) = (
            mb.mass_matrix::<f64, Planar>(&q),
            mb.mass_matrix::<f64, Spatial>(&q),
        );
        for (a, b) in mp.iter().zip(&ms) {
            assert!((a - b).abs() < 1e-12);
        }
    }

    /// dE/dt along (u, u̇) by one forward dual in time.
    fn energy_rate<A: Algebra<Dual64>>(mb: &Multibody, q: &[f64], u: &[f64], ud: &[f64]) -> f64 {
        let qd: Vec<Dual64> = (0..q.len()).map(|i| Dual64::new(q[i], u[i])).collect();
        let uu: Vec<Dual64> = (0..q.len()).map(|i| Dual64::new(u[i], ud[i])).collect();
        mb.energy::<Dual64, A>(&qd, &uu).eps
    }

    #[test]
    fn forward_dynamics_conserves_energy_rate() {
        // dE/dt = u · Q for the forward dynamics under generalised forces Q (no damping):
        // checks M, h (Newton–Euler, every joint kind) against the energy, which comes from
        // the point velocities and angular velocities alone
        let q = [0.3, -0.7, 1.1];
        let u = [0.5, 1.5, -2.0];
        let gf = [0.7, -0.2, 0.3];
        let power: f64 = (0..3).map(|i| u[i] * gf[i]).sum();
        let check =
            |de: f64, what: &str| assert!((de - power).abs() < 1e-10, "{what}: {de} vs {power}");
        let (planar, spatial) = (chain(), spatial_chain());
        let mut ud = [0.0; 3];
        planar.forward_dynamics::<f64, Planar>(&q, &u, &gf, &mut ud);
        check(
            energy_rate::<Planar>(&planar, &q, &u, &ud),
            "planar chain, planar algebra",
        );
        planar.forward_dynamics::<f64, Spatial>(&q, &u, &gf, &mut ud);
        check(
            energy_rate::<Spatial>(&planar, &q, &u, &ud),
            "planar chain, spatial algebra",
        );
        spatial.forward_dynamics::<f64, Spatial>(&q, &u, &gf, &mut ud);
        check(
            energy_rate::<Spatial>(&spatial, &q, &u, &ud),
            "spatial chain",
        );
        // and inverse dynamics gives back the forces
        let mut tau = [0.0; 3];
        spatial.inverse_dynamics::<f64, Spatial>(&q, &u, &ud, &[], &mut tau);
        for j in 0..3 {
            assert!((tau[j] - gf[j]).abs() < 1e-10, "{tau:?}");
        }
    }

    #[test]
    fn point_jacobian_matches_the_derivative_of_the_position() {
        // on the spatial chain: coordinate 2 drives a slider and a revolute (contributions add)
        let mb = spatial_chain();
        let q = [0.3, -0.7, 1.1];
        let k = mb.kinematics::<f64, Spatial>(&q, &[0.0; 3]);
        let p = [0.1, 0.2, 0.0];
        let pos = mb.position(&k, Some(4), p);
        let mut jac = vec![[0.0; 3]; 3];
        mb.point_jacobian(&k, Some(4), pos, &mut jac);
        for j in 0..3 {
            let qd: Vec<Dual64> = (0..3)
                .map(|i| Dual64::new(q[i], if i == j { 1.0 } else { 0.0 }))
                .collect();
            let kd = mb.kinematics::<Dual64, Spatial>(&qd, &[Dual64::from(0.0); 3]);
            let pd = mb.position(&kd, Some(4), p);
            for c in 0..3 {
                assert!((pd[c].eps - jac[j][c]).abs() < 1e-12);
            }
        }
    }
}
