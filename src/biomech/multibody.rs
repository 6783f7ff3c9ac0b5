//! Multibody trees, Pinocchio-style: an `f64` model ([`Multibody`]: a parent, a joint and mass
//! properties per body) and a kinematics workspace ([`Kinematics`]) generic over dual
//! numbers, with the algorithms as methods: forward kinematics, point positions, velocities
//! and Jacobians, frame Jacobians, recursive Newton–Euler with external forces, joint
//! reaction forces, the mass matrix, bias forces, forward dynamics and energy.
//!
//! Conventions: a body's frame has its origin at its joint with the parent, at `location`
//! (parent frame; the ground's frame is the world's). A revolute joint rotates the child by
//! `q · axis` about a unit axis given in the parent frame (so a Y-Z-X sequence of body-fixed
//! rotations is three revolute joints through massless intermediate bodies, each axis
//! expressed in the frame the previous rotation produced); a weld adds nothing. `rot[b]` maps
//! body `b` to world coordinates: `p_world = origin[b] + rot[b] p_body`. Bodies are ordered
//! parents first. Vectors of the results are in world axes.
//!
//! A planar model is the special case of revolute joints about ±z with everything in the
//! plane z = 0 (`models/squat2d.yaml` loads so). Axis-aligned revolute joints rotate by one
//! sine and cosine (Pinocchio's RX/RY/RZ joint models), and products with the model's
//! constants skip their zeros, so that a planar model does not pay for the third dimension
//! where it is known to be zero. A joint whose rotations and translations are functions of
//! several coordinates (OpenSim's CustomJoint) would be one more [`Joint`] variant.

use super::vec3::{add, c, column, cross, dot, mul_f, mul_t, rotate, scale, sub, M3, V3};
use num_dual::DualNum;

/// How a body hangs on its parent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Joint {
    /// Rotation by `q[coordinate]` about `axis` (unit, parent frame).
    Revolute {
        /// Index of the generalised coordinate.
        coordinate: usize,
        /// Unit axis in the parent frame (a planar joint: `[0, 0, ±1]`).
        axis: [f64; 3],
    },
    /// Rigidly attached.
    Weld,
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
    /// Joint location in the parent frame (ground: world coordinates), m.
    pub location: [f64; 3],
    /// Mass (kg); 0 for the massless frames between the rotations of a spherical joint.
    pub mass: f64,
    /// Centre of mass in the body frame (m).
    pub com: [f64; 3],
    /// Inertia about the centre of mass, body frame (kg m²).
    pub inertia: [[f64; 3]; 3],
    /// Name of the joint with the parent (a weld is a joint too: it carries a reaction).
    pub joint_name: String,
}

/// A tree of bodies rooted at the ground.
#[derive(Debug, Clone, PartialEq)]
pub struct Multibody {
    /// Bodies, parents first.
    pub bodies: Vec<Body>,
    /// Number of generalised coordinates.
    pub ndof: usize,
    /// Gravity in world coordinates (m/s²).
    pub gravity: [f64; 3],
}

/// Positions, orientations and velocities of every body for one (q, u).
#[derive(Debug, Clone)]
pub struct Kinematics<D> {
    /// Body → world rotation.
    pub rot: Vec<M3<D>>,
    /// Joint origins in the world.
    pub origin: Vec<V3<D>>,
    /// Angular velocities (world).
    pub omega: Vec<V3<D>>,
    /// Origin velocities (world).
    pub velocity: Vec<V3<D>>,
    /// Joint axes in the world (zero for a weld).
    pub axis: Vec<V3<D>>,
    /// Angular velocities relative to the parent, `axis · u` (zero for a weld).
    pub joint_velocity: Vec<V3<D>>,
}

/// An external force on a body: (body, world point of application, world force).
pub type ExternalForce<D> = (usize, V3<D>, V3<D>);

/// Accelerations of every body (forward pass of Newton–Euler).
struct BodyAccelerations<D> {
    /// Angular accelerations.
    alpha: Vec<V3<D>>,
    /// Joint-origin accelerations.
    acc: Vec<V3<D>>,
    /// Centre-of-mass accelerations.
    acc_com: Vec<V3<D>>,
    /// World offsets joint origin → centre of mass.
    com: Vec<V3<D>>,
}

/// `inertia` (body frame) applied to the world vector `v`: R I Rᵀ v, skipping the rows and
/// columns of `inertia` that are zero.
fn inertia_world<D: DualNum<Primitive = f64> + Copy>(
    rot: &M3<D>,
    inertia: &[[f64; 3]; 3],
    v: V3<D>,
) -> V3<D> {
    let used: [bool; 3] = std::array::from_fn(|r| inertia[r].iter().any(|&x| x != 0.0));
    let local: [D; 3] = std::array::from_fn(|r| {
        if used[r] {
            dot(column(rot, r), v)
        } else {
            D::zero()
        }
    });
    let mut out = [D::zero(); 3];
    let mut first = true;
    for r in (0..3).filter(|&r| used[r]) {
        let mut il = D::zero();
        for s in (0..3).filter(|&s| inertia[r][s] != 0.0) {
            il += local[s] * inertia[r][s];
        }
        let term = scale(column(rot, r), il);
        out = if first { term } else { add(out, term) };
        first = false;
    }
    out
}

impl Multibody {
    /// Forward kinematics (positions and velocities).
    pub fn kinematics<D: DualNum<Primitive = f64> + Copy>(
        &self,
        q: &[D],
        u: &[D],
    ) -> Kinematics<D> {
        let n = self.bodies.len();
        let mut k = Kinematics {
            rot: Vec::with_capacity(n),
            origin: Vec::with_capacity(n),
            omega: Vec::with_capacity(n),
            velocity: Vec::with_capacity(n),
            axis: Vec::with_capacity(n),
            joint_velocity: Vec::with_capacity(n),
        };
        let zero = [D::zero(); 3];
        for b in &self.bodies {
            let parent = b.parent;
            let pr = parent.map(|p| k.rot[p]);
            let (o, v, pw) = match parent {
                Some(p) => {
                    let r = mul_f(&k.rot[p], b.location);
                    let pw = k.omega[p];
                    (add(k.origin[p], r), add(k.velocity[p], cross(pw, r)), pw)
                }
                None => (c(b.location), zero, zero),
            };
            let (rot, ax, jv) = match b.joint {
                Joint::Revolute { coordinate, axis } => {
                    let uc = u[coordinate];
                    let (ax, jv) = match &pr {
                        Some(pr) => {
                            let ax = mul_f(pr, axis);
                            (ax, scale(ax, uc))
                        }
                        // on the ground, the axis is a constant
                        None => (
                            c(axis),
                            axis.map(|a| if a == 0.0 { D::zero() } else { uc * a }),
                        ),
                    };
                    (rotate(pr.as_ref(), axis, q[coordinate]), ax, jv)
                }
                Joint::Weld => (pr.unwrap_or_else(super::vec3::identity), zero, zero),
            };
            let w = match b.joint {
                Joint::Revolute { .. } => add(pw, jv),
                Joint::Weld => pw,
            };
            k.rot.push(rot);
            k.origin.push(o);
            k.omega.push(w);
            k.velocity.push(v);
            k.axis.push(ax);
            k.joint_velocity.push(jv);
        }
        k
    }

    /// World position of point `p` (body frame) of `body` (None = ground).
    pub fn position<D: DualNum<Primitive = f64> + Copy>(
        &self,
        k: &Kinematics<D>,
        body: Option<usize>,
        p: [f64; 3],
    ) -> V3<D> {
        match body {
            None => c(p),
            Some(b) => add(k.origin[b], mul_f(&k.rot[b], p)),
        }
    }

    /// World position and velocity of point `p` (body frame) of `body` (None = ground).
    pub fn point<D: DualNum<Primitive = f64> + Copy>(
        &self,
        k: &Kinematics<D>,
        body: Option<usize>,
        p: [f64; 3],
    ) -> (V3<D>, V3<D>) {
        match body {
            None => (c(p), [D::zero(); 3]),
            Some(b) => {
                let r = mul_f(&k.rot[b], p);
                (
                    add(k.origin[b], r),
                    add(k.velocity[b], cross(k.omega[b], r)),
                )
            }
        }
    }

    /// ∂(world position `pos` of a point fixed in `body`)/∂q_j for every coordinate j:
    /// axis_j × (pos − origin_j) for the revolute joints between the ground and `body`.
    pub fn point_jacobian<D: DualNum<Primitive = f64> + Copy>(
        &self,
        k: &Kinematics<D>,
        body: Option<usize>,
        pos: V3<D>,
        out: &mut [V3<D>],
    ) {
        out.iter_mut().for_each(|o| *o = [D::zero(); 3]);
        let mut b = body;
        while let Some(i) = b {
            if let Joint::Revolute { coordinate, .. } = self.bodies[i].joint {
                out[coordinate] = cross(k.axis[i], sub(pos, k.origin[i]));
            }
            b = self.bodies[i].parent;
        }
    }

    /// The frame Jacobian of `body` at its origin: for every coordinate j, (∂ω/∂u_j,
    /// ∂v_origin/∂u_j) in world axes.
    pub fn frame_jacobian<D: DualNum<Primitive = f64> + Copy>(
        &self,
        k: &Kinematics<D>,
        body: usize,
        out: &mut [(V3<D>, V3<D>)],
    ) {
        out.iter_mut()
            .for_each(|o| *o = ([D::zero(); 3], [D::zero(); 3]));
        let pos = k.origin[body];
        let mut b = Some(body);
        while let Some(i) = b {
            if let Joint::Revolute { coordinate, .. } = self.bodies[i].joint {
                out[coordinate] = (k.axis[i], cross(k.axis[i], sub(pos, k.origin[i])));
            }
            b = self.bodies[i].parent;
        }
    }

    /// Inverse dynamics τ = M(q) u̇ + h(q, u) by recursive Newton–Euler (gravity included).
    pub fn inverse_dynamics<D: DualNum<Primitive = f64> + Copy>(
        &self,
        q: &[D],
        u: &[D],
        udot: &[D],
        tau: &mut [D],
    ) {
        let k = self.kinematics(q, u);
        self.rnea(&k, udot, true, &[], tau);
    }

    /// [`Multibody::inverse_dynamics`] with external forces, also returning for every body
    /// the force (world) that its parent exerts on it through their joint, i.e. on the body's
    /// whole subtree.
    pub fn inverse_dynamics_forces<D: DualNum<Primitive = f64> + Copy>(
        &self,
        q: &[D],
        u: &[D],
        udot: &[D],
        external: &[ExternalForce<D>],
        tau: &mut [D],
    ) -> Vec<V3<D>> {
        let k = self.kinematics(q, u);
        self.rnea(&k, udot, true, external, tau)
    }

    /// Forward pass of Newton–Euler: angular accelerations, joint-origin accelerations, centre
    /// of mass accelerations (with gravity: relative to a ground that accelerates at −g, so
    /// that `m a_c` already contains `−m g`) and the world offsets joint → centre of mass.
    fn accelerations_of<D: DualNum<Primitive = f64> + Copy>(
        &self,
        k: &Kinematics<D>,
        udot: &[D],
        gravity: bool,
    ) -> BodyAccelerations<D> {
        let n = self.bodies.len();
        let mut out = BodyAccelerations {
            alpha: Vec::with_capacity(n),
            acc: Vec::with_capacity(n),
            acc_com: Vec::with_capacity(n),
            com: Vec::with_capacity(n),
        };
        let g = if gravity {
            c(self.gravity.map(|x| -x))
        } else {
            [D::zero(); 3]
        };
        for (i, b) in self.bodies.iter().enumerate() {
            let (pal, a_o, pw) = match b.parent {
                Some(p) => {
                    let r = mul_f(&k.rot[p], b.location);
                    let (pal, pw) = (out.alpha[p], k.omega[p]);
                    let a_o = add(add(out.acc[p], cross(pal, r)), cross(pw, cross(pw, r)));
                    (pal, a_o, pw)
                }
                None => ([D::zero(); 3], g, [D::zero(); 3]),
            };
            let al = match b.joint {
                Joint::Revolute { coordinate, .. } => add(
                    add(pal, scale(k.axis[i], udot[coordinate])),
                    cross(pw, k.joint_velocity[i]),
                ),
                Joint::Weld => pal,
            };
            let d = mul_f(&k.rot[i], b.com);
            let w = k.omega[i];
            let a_c = add(add(a_o, cross(al, d)), cross(w, cross(w, d)));
            out.alpha.push(al);
            out.acc.push(a_o);
            out.acc_com.push(a_c);
            out.com.push(d);
        }
        out
    }

    /// Recursive Newton–Euler on precomputed kinematics, with external forces: fills the
    /// generalised forces `tau` and returns for every body the force (world) its parent
    /// exerts on it.
    pub fn rnea<D: DualNum<Primitive = f64> + Copy>(
        &self,
        k: &Kinematics<D>,
        udot: &[D],
        gravity: bool,
        external: &[ExternalForce<D>],
        tau: &mut [D],
    ) -> Vec<V3<D>> {
        let n = self.bodies.len();
        let ba = self.accelerations_of(k, udot, gravity);
        // backward pass: force and moment (about the body's joint origin) from the parent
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
            let d = ba.com[i];
            let ma = scale(ba.acc_com[i], D::from(b.mass));
            let f = add(force[i], ma);
            let iw_alpha = inertia_world(&k.rot[i], &b.inertia, ba.alpha[i]);
            let gyro = cross(w, inertia_world(&k.rot[i], &b.inertia, w));
            let m = add(add(moment[i], add(iw_alpha, gyro)), cross(d, ma));
            if let Joint::Revolute { coordinate, .. } = b.joint {
                tau[coordinate] += dot(m, k.axis[i]);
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

    /// Joint reaction forces: for every body, the force (world axes, N) that its parent (or the
    /// ground) exerts on it at its joint, for accelerations `udot` and `external` forces
    /// acting on the bodies (muscles, contacts). Newton for the subtree of each body:
    /// R_i = Σ_subtree m (a_c − g) − Σ_subtree F_ext.
    pub fn joint_reactions<D: DualNum<Primitive = f64> + Copy>(
        &self,
        k: &Kinematics<D>,
        udot: &[D],
        external: &[ExternalForce<D>],
    ) -> Vec<V3<D>> {
        let n = self.bodies.len();
        let ba = self.accelerations_of(k, udot, true);
        let mut force: Vec<V3<D>> = (0..n)
            .map(|i| scale(ba.acc_com[i], D::from(self.bodies[i].mass)))
            .collect();
        for (b, _, f) in external {
            force[*b] = sub(force[*b], *f);
        }
        for i in (0..n).rev() {
            if let Some(p) = self.bodies[i].parent {
                force[p] = add(force[p], force[i]);
            }
        }
        force
    }

    /// Mass matrix (row-major) from the positions in `k`, as Σ_bodies m J_cᵀ J_c + J_ωᵀ I J_ω
    /// with J_c the Jacobian of the centre of mass and J_ω that of the angular velocity.
    pub fn mass_matrix_from<D: DualNum<Primitive = f64> + Copy>(
        &self,
        k: &Kinematics<D>,
    ) -> Vec<D> {
        let n = self.ndof;
        let mut m = vec![D::zero(); n * n];
        // (coordinate, world axis, ∂c/∂q) of the joints above the body
        let mut chain: Vec<(usize, V3<D>, V3<D>)> = Vec::with_capacity(n);
        for (i, b) in self.bodies.iter().enumerate() {
            let has_inertia = b.inertia.iter().flatten().any(|&x| x != 0.0);
            if b.mass == 0.0 && !has_inertia {
                continue;
            }
            let com = add(k.origin[i], mul_f(&k.rot[i], b.com));
            chain.clear();
            let mut a = Some(i);
            while let Some(j) = a {
                if let Joint::Revolute { coordinate, .. } = self.bodies[j].joint {
                    let ax = k.axis[j];
                    chain.push((coordinate, ax, cross(ax, sub(com, k.origin[j]))));
                }
                a = self.bodies[j].parent;
            }
            for (x, &(cj, aj, vj)) in chain.iter().enumerate() {
                let iaj = has_inertia.then(|| inertia_world(&k.rot[i], &b.inertia, aj));
                for &(ck, ak, vk) in &chain[x..] {
                    let mut e = if b.mass != 0.0 {
                        dot(vj, vk) * b.mass
                    } else {
                        D::zero()
                    };
                    if let Some(ia) = iaj {
                        e += dot(ia, ak);
                    }
                    m[cj * n + ck] += e;
                    if cj != ck {
                        m[ck * n + cj] += e;
                    }
                }
            }
        }
        m
    }

    /// Mass matrix (row-major).
    pub fn mass_matrix<D: DualNum<Primitive = f64> + Copy>(&self, q: &[D]) -> Vec<D> {
        let zero = vec![D::zero(); self.ndof];
        let k = self.kinematics(q, &zero);
        self.mass_matrix_from(&k)
    }

    /// Bias forces h(q, u) (Coriolis, centrifugal and gravity) from `k`.
    pub fn bias_from<D: DualNum<Primitive = f64> + Copy>(&self, k: &Kinematics<D>) -> Vec<D> {
        let zero = vec![D::zero(); self.ndof];
        let mut h = vec![D::zero(); self.ndof];
        self.rnea(k, &zero, true, &[], &mut h);
        h
    }

    /// Forward dynamics: u̇ = M(q)⁻¹ (Q − h(q, u)) for generalised forces `gen_force`.
    pub fn forward_dynamics<D: DualNum<Primitive = f64> + Copy>(
        &self,
        q: &[D],
        u: &[D],
        gen_force: &[D],
        udot: &mut [D],
    ) {
        let k = self.kinematics(q, u);
        self.forward_dynamics_from(&k, gen_force, udot);
    }

    /// [`Multibody::forward_dynamics`] on kinematics at hand.
    pub fn forward_dynamics_from<D: DualNum<Primitive = f64> + Copy>(
        &self,
        k: &Kinematics<D>,
        gen_force: &[D],
        udot: &mut [D],
    ) {
        let h = self.bias_from(k);
        let mut m = self.mass_matrix_from(k);
        let mut rhs: Vec<D> = (0..self.ndof).map(|i| gen_force[i] - h[i]).collect();
        solve_in_place(&mut m, &mut rhs, self.ndof);
        udot.copy_from_slice(&rhs);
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
            let has_inertia = b.inertia.iter().flatten().any(|&x| x != 0.0);
            if b.mass == 0.0 && !has_inertia {
                continue;
            }
            let (p, v) = self.point(&k, Some(i), b.com);
            let wl = mul_t(&k.rot[i], k.omega[i]);
            let mut rot = D::zero();
            for r in 0..3 {
                for s in 0..3 {
                    if b.inertia[r][s] != 0.0 {
                        rot += wl[r] * wl[s] * b.inertia[r][s];
                    }
                }
            }
            e += dot(v, v) * (0.5 * b.mass) + rot * 0.5
                - (p[0] * self.gravity[0] + p[1] * self.gravity[1] + p[2] * self.gravity[2])
                    * b.mass;
        }
        e
    }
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
