//! Spatial (3-D) multibody trees: forward kinematics, point positions and velocities, and
//! recursive Newton–Euler inverse dynamics, generic over dual numbers.
//!
//! Conventions: a body's frame has its origin at its joint with the parent, at `location`
//! (parent frame). A revolute joint rotates the child by `q · axis` about a unit axis given
//! in the parent frame (so a Y-Z-X sequence of body-fixed rotations is three revolute joints
//! through massless intermediate bodies, each axis expressed in the frame the previous
//! rotation produced); a weld adds nothing. `rot[b]` maps body `b` to world coordinates.
//! Bodies are ordered parents first.

use num_dual::DualNum;

/// A 3-vector.
pub type V3<D> = [D; 3];
/// A 3×3 matrix, row-major.
pub type M3<D> = [[D; 3]; 3];

/// How a body hangs on its parent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SJoint {
    /// Rotation by `q[coordinate]` about `axis` (unit, parent frame).
    Revolute {
        /// Generalised coordinate.
        coordinate: usize,
        /// Unit axis in the parent frame.
        axis: [f64; 3],
    },
    /// Rigidly attached.
    Weld,
}

/// A rigid body of a spatial tree.
#[derive(Debug, Clone, PartialEq)]
pub struct SBody {
    /// Name.
    pub name: String,
    /// Parent (None = ground).
    pub parent: Option<usize>,
    /// Joint location in the parent frame (m).
    pub location: [f64; 3],
    /// Joint.
    pub joint: SJoint,
    /// Mass (kg); 0 for the massless frames between the rotations of a spherical joint.
    pub mass: f64,
    /// Centre of mass in the body frame (m).
    pub com: [f64; 3],
    /// Inertia about the centre of mass, body frame (kg m²).
    pub inertia: [[f64; 3]; 3],
}

/// A spatial tree rooted at the ground.
#[derive(Debug, Clone, PartialEq)]
pub struct Spatial {
    /// Bodies, parents first.
    pub bodies: Vec<SBody>,
    /// Number of generalised coordinates.
    pub ndof: usize,
    /// Gravity in world coordinates (m/s²).
    pub gravity: [f64; 3],
}

/// Positions, orientations and velocities of every body.
#[derive(Debug, Clone)]
pub struct SKinematics<D> {
    /// Body → world rotation.
    pub rot: Vec<M3<D>>,
    /// Origins in the world.
    pub origin: Vec<V3<D>>,
    /// Angular velocities (world).
    pub omega: Vec<V3<D>>,
    /// Origin velocities (world).
    pub velocity: Vec<V3<D>>,
}

fn c<D: DualNum<Primitive = f64> + Copy>(v: [f64; 3]) -> V3<D> {
    [D::from(v[0]), D::from(v[1]), D::from(v[2])]
}

/// a + b.
pub fn add<D: DualNum<Primitive = f64> + Copy>(a: V3<D>, b: V3<D>) -> V3<D> {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
/// a − b.
pub fn sub<D: DualNum<Primitive = f64> + Copy>(a: V3<D>, b: V3<D>) -> V3<D> {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
/// s a.
pub fn scale<D: DualNum<Primitive = f64> + Copy>(a: V3<D>, s: D) -> V3<D> {
    [a[0] * s, a[1] * s, a[2] * s]
}
/// a · b.
pub fn dot<D: DualNum<Primitive = f64> + Copy>(a: V3<D>, b: V3<D>) -> D {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
/// a × b.
pub fn cross<D: DualNum<Primitive = f64> + Copy>(a: V3<D>, b: V3<D>) -> V3<D> {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
/// |a|.
pub fn norm<D: DualNum<Primitive = f64> + Copy>(a: V3<D>) -> D {
    dot(a, a).sqrt()
}
/// M v.
pub fn mul<D: DualNum<Primitive = f64> + Copy>(m: &M3<D>, v: V3<D>) -> V3<D> {
    [dot(m[0], v), dot(m[1], v), dot(m[2], v)]
}
/// A B.
pub fn matmul<D: DualNum<Primitive = f64> + Copy>(a: &M3<D>, b: &M3<D>) -> M3<D> {
    let mut r = [[D::zero(); 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            r[i][j] = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
        }
    }
    r
}
/// Mᵀ v.
pub fn mul_t<D: DualNum<Primitive = f64> + Copy>(m: &M3<D>, v: V3<D>) -> V3<D> {
    [
        m[0][0] * v[0] + m[1][0] * v[1] + m[2][0] * v[2],
        m[0][1] * v[0] + m[1][1] * v[1] + m[2][1] * v[2],
        m[0][2] * v[0] + m[1][2] * v[1] + m[2][2] * v[2],
    ]
}

/// Rotation by angle `q` about the unit axis `k` (Rodrigues).
pub fn axis_angle<D: DualNum<Primitive = f64> + Copy>(k: [f64; 3], q: D) -> M3<D> {
    let (s, co) = q.sin_cos();
    let v = D::one() - co;
    let [x, y, z] = k;
    [
        [co + v * (x * x), v * (x * y) - s * z, v * (x * z) + s * y],
        [v * (x * y) + s * z, co + v * (y * y), v * (y * z) - s * x],
        [v * (x * z) - s * y, v * (y * z) + s * x, co + v * (z * z)],
    ]
}

/// The identity.
pub fn identity<D: DualNum<Primitive = f64> + Copy>() -> M3<D> {
    let (o, z) = (D::one(), D::zero());
    [[o, z, z], [z, o, z], [z, z, o]]
}

impl Spatial {
    /// Forward kinematics.
    pub fn kinematics<D: DualNum<Primitive = f64> + Copy>(
        &self,
        q: &[D],
        u: &[D],
    ) -> SKinematics<D> {
        let n = self.bodies.len();
        let mut k = SKinematics {
            rot: Vec::with_capacity(n),
            origin: Vec::with_capacity(n),
            omega: Vec::with_capacity(n),
            velocity: Vec::with_capacity(n),
        };
        for b in &self.bodies {
            let (pr, po, pw, pv) = match b.parent {
                Some(p) => (k.rot[p], k.origin[p], k.omega[p], k.velocity[p]),
                None => (identity(), [D::zero(); 3], [D::zero(); 3], [D::zero(); 3]),
            };
            let r = mul(&pr, c(b.location));
            let o = add(po, r);
            let v = add(pv, cross(pw, r));
            let (rot, w) = match b.joint {
                SJoint::Revolute { coordinate, axis } => {
                    let ax = mul(&pr, c(axis));
                    (
                        matmul(&pr, &axis_angle(axis, q[coordinate])),
                        add(pw, scale(ax, u[coordinate])),
                    )
                }
                SJoint::Weld => (pr, pw),
            };
            k.rot.push(rot);
            k.origin.push(o);
            k.omega.push(w);
            k.velocity.push(v);
        }
        k
    }

    /// World position of point `p` (body frame) of `body` (None = ground).
    pub fn position<D: DualNum<Primitive = f64> + Copy>(
        &self,
        k: &SKinematics<D>,
        body: Option<usize>,
        p: [f64; 3],
    ) -> V3<D> {
        match body {
            None => c(p),
            Some(b) => {
                let r = &k.rot[b];
                let o = k.origin[b];
                [0, 1, 2].map(|i| o[i] + r[i][0] * p[0] + r[i][1] * p[1] + r[i][2] * p[2])
            }
        }
    }

    /// World position and velocity of point `p` (body frame) of `body` (None = ground).
    pub fn point<D: DualNum<Primitive = f64> + Copy>(
        &self,
        k: &SKinematics<D>,
        body: Option<usize>,
        p: [f64; 3],
    ) -> (V3<D>, V3<D>) {
        match body {
            None => (c(p), [D::zero(); 3]),
            Some(b) => {
                let r = mul(&k.rot[b], c(p));
                (
                    add(k.origin[b], r),
                    add(k.velocity[b], cross(k.omega[b], r)),
                )
            }
        }
    }

    /// Inverse dynamics τ = M(q) u̇ + h(q, u) (gravity included) by recursive Newton–Euler,
    /// with external forces `external` = (body, world point of application, world force).
    pub fn inverse_dynamics<D: DualNum<Primitive = f64> + Copy>(
        &self,
        q: &[D],
        u: &[D],
        udot: &[D],
        external: &[(usize, V3<D>, V3<D>)],
        tau: &mut [D],
    ) {
        self.inverse_dynamics_forces(q, u, udot, external, tau);
    }

    /// [`Spatial::inverse_dynamics`], also returning for every body the force (world) that its
    /// parent exerts on it through their joint, i.e. on the body's whole subtree.
    pub fn inverse_dynamics_forces<D: DualNum<Primitive = f64> + Copy>(
        &self,
        q: &[D],
        u: &[D],
        udot: &[D],
        external: &[(usize, V3<D>, V3<D>)],
        tau: &mut [D],
    ) -> Vec<V3<D>> {
        let k = self.kinematics(q, u);
        let n = self.bodies.len();
        let g = [
            D::from(-self.gravity[0]),
            D::from(-self.gravity[1]),
            D::from(-self.gravity[2]),
        ];
        let mut alpha: Vec<V3<D>> = Vec::with_capacity(n);
        let mut acc: Vec<V3<D>> = Vec::with_capacity(n);
        for (i, b) in self.bodies.iter().enumerate() {
            let (pal, pacc, pw, pr) = match b.parent {
                Some(p) => (alpha[p], acc[p], k.omega[p], k.rot[p]),
                None => ([D::zero(); 3], g, [D::zero(); 3], identity()),
            };
            let r = mul(&pr, c(b.location));
            let a_o = add(add(pacc, cross(pal, r)), cross(pw, cross(pw, r)));
            let al = match b.joint {
                SJoint::Revolute { coordinate, axis } => {
                    let ax = mul(&pr, c(axis));
                    add(
                        add(pal, scale(ax, udot[coordinate])),
                        cross(pw, scale(ax, u[coordinate])),
                    )
                }
                SJoint::Weld => pal,
            };
            let _ = i;
            alpha.push(al);
            acc.push(a_o);
        }
        // backward pass: force and moment about the joint origin, exerted by the parent
        let mut force: Vec<V3<D>> = vec![[D::zero(); 3]; n];
        let mut moment: Vec<V3<D>> = vec![[D::zero(); 3]; n];
        for (b, p, f) in external {
            force[*b] = sub(force[*b], *f);
            moment[*b] = sub(moment[*b], cross(sub(*p, k.origin[*b]), *f));
        }
        tau.iter_mut().for_each(|t| *t = D::zero());
        for i in (0..n).rev() {
            let b = &self.bodies[i];
            let w = k.omega[i];
            let d = mul(&k.rot[i], c(b.com));
            let a_c = add(add(acc[i], cross(alpha[i], d)), cross(w, cross(w, d)));
            let ma = scale(a_c, D::from(b.mass));
            // inertia in world axes: R I Rᵀ
            let iw = |v: V3<D>| -> V3<D> {
                let local = mul_t(&k.rot[i], v);
                let il = [
                    local[0] * b.inertia[0][0]
                        + local[1] * b.inertia[0][1]
                        + local[2] * b.inertia[0][2],
                    local[0] * b.inertia[1][0]
                        + local[1] * b.inertia[1][1]
                        + local[2] * b.inertia[1][2],
                    local[0] * b.inertia[2][0]
                        + local[1] * b.inertia[2][1]
                        + local[2] * b.inertia[2][2],
                ];
                mul(&k.rot[i], il)
            };
            let f = add(force[i], ma);
            let m = add(
                add(moment[i], add(iw(alpha[i]), cross(w, iw(w)))),
                cross(d, ma),
            );
            if let SJoint::Revolute { coordinate, axis } = b.joint {
                let pr = b.parent.map_or_else(identity, |p| k.rot[p]);
                tau[coordinate] += dot(m, mul(&pr, c(axis)));
            }
            if let Some(p) = b.parent {
                let lever = sub(k.origin[i], k.origin[p]);
                force[p] = add(force[p], f);
                moment[p] = add(add(moment[p], m), cross(lever, f));
            }
            force[i] = f;
        }
        force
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
    pub fn energy<D: DualNum<Primitive = f64> + Copy>(&self, q: &[D], u: &[D]) -> D {
        let k = self.kinematics(q, u);
        let mut e = D::zero();
        for (i, b) in self.bodies.iter().enumerate() {
            if b.mass == 0.0 {
                continue;
            }
            let (p, v) = self.point(&k, Some(i), b.com);
            let wl = mul_t(&k.rot[i], k.omega[i]);
            let mut rot = D::zero();
            for r in 0..3 {
                for s in 0..3 {
                    rot += wl[r] * wl[s] * b.inertia[r][s];
                }
            }
            e += dot(v, v) * (0.5 * b.mass) + rot * 0.5
                - (p[0] * self.gravity[0] + p[1] * self.gravity[1] + p[2] * self.gravity[2])
                    * b.mass;
        }
        e
    }
}
