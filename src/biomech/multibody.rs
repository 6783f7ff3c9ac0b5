//! Planar multibody trees: forward kinematics, recursive Newton–Euler inverse dynamics, the
//! mass matrix and forward dynamics, generic over dual numbers.
//!
//! Conventions: world axes x forward, y up; a body's angle ψ is counter-clockwise from the
//! world axes. A body's frame has its origin at its joint with the parent. `R(ψ)` maps body to
//! world coordinates: `p_world = o + R(ψ) p_body`. A revolute joint adds `axis · q` to the
//! parent's angle (axis = ±1); a weld adds nothing. Bodies are ordered parents first.

use num_dual::DualNum;

/// A 2-vector of scalars.
pub type V2<D> = [D; 2];

fn rot<D: DualNum<Primitive = f64> + Copy>(psi: D, p: [f64; 2]) -> V2<D> {
    let (s, c) = psi.sin_cos();
    [c * p[0] - s * p[1], s * p[0] + c * p[1]]
}

fn cross<D: DualNum<Primitive = f64> + Copy>(a: V2<D>, b: V2<D>) -> D {
    a[0] * b[1] - a[1] * b[0]
}

fn perp<D: DualNum<Primitive = f64> + Copy>(a: V2<D>) -> V2<D> {
    [-a[1], a[0]]
}

fn add<D: DualNum<Primitive = f64> + Copy>(a: V2<D>, b: V2<D>) -> V2<D> {
    [a[0] + b[0], a[1] + b[1]]
}

fn sub<D: DualNum<Primitive = f64> + Copy>(a: V2<D>, b: V2<D>) -> V2<D> {
    [a[0] - b[0], a[1] - b[1]]
}

fn scale<D: DualNum<Primitive = f64> + Copy>(a: V2<D>, s: D) -> V2<D> {
    [a[0] * s, a[1] * s]
}

/// How a body hangs on its parent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Joint {
    /// Rotation by `axis · q[coordinate]`.
    Revolute {
        /// Index of the generalised coordinate.
        coordinate: usize,
        /// +1 (counter-clockwise) or −1.
        axis: f64,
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
    /// Joint location in the parent frame (ground: world coordinates).
    pub location: [f64; 2],
    /// Mass (kg).
    pub mass: f64,
    /// Centre of mass in the body frame (m).
    pub com: [f64; 2],
    /// Moment of inertia about the centre of mass (kg m²).
    pub inertia: f64,
    /// Name of the joint with the parent (a weld is a joint too: it carries a reaction).
    pub joint_name: String,
}

/// A planar tree of bodies rooted at the ground.
#[derive(Debug, Clone, PartialEq)]
pub struct Multibody {
    /// Bodies, parents first.
    pub bodies: Vec<Body>,
    /// Number of generalised coordinates.
    pub ndof: usize,
    /// Gravity (m/s²) in world coordinates.
    pub gravity: [f64; 2],
}

/// Accelerations of every body (forward pass of Newton–Euler).
struct BodyAccelerations<D> {
    alpha: Vec<D>,
    acc: Vec<V2<D>>,
    acc_com: Vec<V2<D>>,
    com: Vec<V2<D>>,
}

/// Positions and velocities of every body for one (q, u).
#[derive(Debug, Clone)]
pub struct Kinematics<D> {
    /// Body angles.
    pub angle: Vec<D>,
    /// Joint origins in the world.
    pub origin: Vec<V2<D>>,
    /// Angular velocities.
    pub omega: Vec<D>,
    /// Origin velocities.
    pub velocity: Vec<V2<D>>,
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
            angle: Vec::with_capacity(n),
            origin: Vec::with_capacity(n),
            omega: Vec::with_capacity(n),
            velocity: Vec::with_capacity(n),
        };
        for b in &self.bodies {
            let (pa, po, pw, pv) = match b.parent {
                Some(p) => (k.angle[p], k.origin[p], k.omega[p], k.velocity[p]),
                None => (D::zero(), [D::zero(); 2], D::zero(), [D::zero(); 2]),
            };
            let r = rot(pa, b.location);
            let o = add(po, r);
            let v = add(pv, scale(perp(r), pw));
            let (a, w) = match b.joint {
                Joint::Revolute { coordinate, axis } => {
                    (pa + q[coordinate] * axis, pw + u[coordinate] * axis)
                }
                Joint::Weld => (pa, pw),
            };
            k.angle.push(a);
            k.origin.push(o);
            k.omega.push(w);
            k.velocity.push(v);
        }
        k
    }

    /// World position of a point fixed in `body` (None = ground), and its velocity.
    pub fn point<D: DualNum<Primitive = f64> + Copy>(
        &self,
        k: &Kinematics<D>,
        body: Option<usize>,
        p: [f64; 2],
    ) -> (V2<D>, V2<D>) {
        match body {
            None => ([D::from(p[0]), D::from(p[1])], [D::zero(); 2]),
            Some(b) => {
                let r = rot(k.angle[b], p);
                (
                    add(k.origin[b], r),
                    add(k.velocity[b], scale(perp(r), k.omega[b])),
                )
            }
        }
    }

    /// ∂(world position of point p on `body`)/∂q_j for every coordinate j.
    pub fn point_jacobian<D: DualNum<Primitive = f64> + Copy>(
        &self,
        k: &Kinematics<D>,
        body: Option<usize>,
        pos: V2<D>,
        out: &mut [V2<D>],
    ) {
        out.iter_mut().for_each(|o| *o = [D::zero(); 2]);
        let mut b = body;
        while let Some(i) = b {
            if let Joint::Revolute { coordinate, axis } = self.bodies[i].joint {
                out[coordinate] = scale(perp(sub(pos, k.origin[i])), D::from(axis));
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
        self.rnea(&k, udot, true, tau);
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
            [D::from(-self.gravity[0]), D::from(-self.gravity[1])]
        } else {
            [D::zero(); 2]
        };
        for (i, b) in self.bodies.iter().enumerate() {
            let (pal, pacc, pw, pa) = match b.parent {
                Some(p) => (out.alpha[p], out.acc[p], k.omega[p], k.angle[p]),
                None => (D::zero(), g, D::zero(), D::zero()),
            };
            let r = rot(pa, b.location);
            let a_o = add(add(pacc, scale(perp(r), pal)), scale(r, -(pw * pw)));
            let al = match b.joint {
                Joint::Revolute { coordinate, axis } => pal + udot[coordinate] * axis,
                Joint::Weld => pal,
            };
            let d = rot(k.angle[i], b.com);
            let w = k.omega[i];
            let a_c = add(add(a_o, scale(perp(d), al)), scale(d, -(w * w)));
            out.alpha.push(al);
            out.acc.push(a_o);
            out.acc_com.push(a_c);
            out.com.push(d);
        }
        out
    }

    /// Recursive Newton–Euler on precomputed kinematics (its angular velocities are used).
    pub fn rnea<D: DualNum<Primitive = f64> + Copy>(
        &self,
        k: &Kinematics<D>,
        udot: &[D],
        gravity: bool,
        tau: &mut [D],
    ) {
        let n = self.bodies.len();
        let ba = self.accelerations_of(k, udot, gravity);
        // backward pass: force and moment (about the body's joint origin) from the parent
        let mut force: Vec<V2<D>> = vec![[D::zero(); 2]; n];
        let mut moment: Vec<D> = vec![D::zero(); n];
        tau.iter_mut().for_each(|t| *t = D::zero());
        for i in (0..n).rev() {
            let b = &self.bodies[i];
            let ma = scale(ba.acc_com[i], D::from(b.mass));
            let f = add(force[i], ma);
            let m = moment[i] + ba.alpha[i] * b.inertia + cross(ba.com[i], ma);
            if let Joint::Revolute { coordinate, axis } = b.joint {
                tau[coordinate] += m * axis;
            }
            if let Some(p) = b.parent {
                let lever = sub(k.origin[i], k.origin[p]);
                force[p] = add(force[p], f);
                moment[p] += m + cross(lever, f);
            }
        }
    }

    /// Joint reaction forces: for every body, the force (world axes, N) that its parent (or the
    /// ground) exerts on it at its joint, for accelerations `udot` and external point forces
    /// `external` = (body, force in world axes) acting on the bodies (muscles, contacts).
    /// Newton for the subtree of each body: R_i = Σ_subtree m (a_c − g) − Σ_subtree F_ext.
    pub fn joint_reactions<D: DualNum<Primitive = f64> + Copy>(
        &self,
        k: &Kinematics<D>,
        udot: &[D],
        external: &[(usize, V2<D>)],
    ) -> Vec<V2<D>> {
        let n = self.bodies.len();
        let ba = self.accelerations_of(k, udot, true);
        let mut force: Vec<V2<D>> = (0..n)
            .map(|i| scale(ba.acc_com[i], D::from(self.bodies[i].mass)))
            .collect();
        for (b, f) in external {
            force[*b] = sub(force[*b], *f);
        }
        for i in (0..n).rev() {
            if let Some(p) = self.bodies[i].parent {
                force[p] = add(force[p], force[i]);
            }
        }
        force
    }

    /// Mass matrix (row-major) from the positions in `k`: columns are RNEA with unit
    /// accelerations, no velocities and no gravity.
    pub fn mass_matrix_from<D: DualNum<Primitive = f64> + Copy>(
        &self,
        k: &Kinematics<D>,
    ) -> Vec<D> {
        let n = self.ndof;
        let mut k0 = k.clone();
        k0.omega.iter_mut().for_each(|w| *w = D::zero());
        let mut m = vec![D::zero(); n * n];
        let mut col = vec![D::zero(); n];
        let mut e = vec![D::zero(); n];
        for j in 0..n {
            e.iter_mut().for_each(|x| *x = D::zero());
            e[j] = D::one();
            self.rnea(&k0, &e, false, &mut col);
            for i in 0..n {
                m[i * n + j] = col[i];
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
        self.rnea(k, &zero, true, &mut h);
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
        let h = self.bias_from(&k);
        let mut m = self.mass_matrix_from(&k);
        let mut rhs: Vec<D> = (0..self.ndof).map(|i| gen_force[i] - h[i]).collect();
        solve_in_place(&mut m, &mut rhs, self.ndof);
        udot.copy_from_slice(&rhs);
    }

    /// Kinetic plus potential energy.
    pub fn energy<D: DualNum<Primitive = f64> + Copy>(&self, q: &[D], u: &[D]) -> D {
        let k = self.kinematics(q, u);
        let mut e = D::zero();
        for (i, b) in self.bodies.iter().enumerate() {
            let (c, v) = self.point(&k, Some(i), b.com);
            e += (v[0] * v[0] + v[1] * v[1]) * (0.5 * b.mass)
                + k.omega[i] * k.omega[i] * (0.5 * b.inertia)
                - (c[0] * self.gravity[0] + c[1] * self.gravity[1]) * b.mass;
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
