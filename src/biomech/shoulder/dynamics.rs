//! Dynamics of the closed-chain shoulder: passive joint moments, the constraint-force basis of
//! the scapulothoracic contacts and the conoid, forward dynamics (rigid holonomic constraints
//! with Lagrange multipliers, or DAS3's compliant elements), the glenohumeral joint reaction
//! and the glenoid stability cone.
//!
//! Sign conventions (the same for the rigid and the compliant variants):
//! - a contact force λ_TS, λ_AI is the magnitude of the thorax's push on the scapula point
//!   along the ellipsoid's outward normal: λ > 0 presses the scapula onto the thorax
//!   (compression), λ < 0 would pull it (the lectures' "contact force must be compressive");
//! - the conoid force λ_c is its tension: λ_c > 0 pulls origin and insertion together.
//!
//! The generalised constraint force is W λ with the columns of W
//! ∇_q F(P)/|∇_P F(P)| (the unit outward normal carried to the coordinates) and −∇_q L_conoid.

use super::{ChainMode, Shoulder};
use crate::biomech::vec3::{self, V3};
use num_dual::{Dual2, DualNum, DualSVec64};
use serde::{Deserialize, Serialize};

/// The glenoid in a model file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GlenoidSpec {
    /// Direction from the GH centre to the glenoid centre, scapula frame (normalised on
    /// load); default: the DSEM cadaver points.
    #[serde(default)]
    pub normal: Option<[f64; 3]>,
    /// Half-angles of the stability cone (deg): anterior–posterior, superior–inferior.
    #[serde(default = "default_half_angles")]
    pub half_angles_deg: [f64; 2],
}

fn default_half_angles() -> [f64; 2] {
    [38.55, 44.37]
}

/// The glenoid cone: the force of the humerus on the scapula must lie in the elliptic cone
/// around `normal` with the given half-angles (a second-order cone after scaling).
///
/// Default geometry: the DSEM cadaver file as used by DAS3 (`das3gui.m`, Blana 2012): GH
/// centre (17.08, −1.92, 6.55) cm, mid-point of the glenoid articular surface
/// (15.14, −1.98, 7.81) cm, scapula frame from the landmarks AA (18.26, 0.75, 10.56),
/// TS (7.50, −1.17, 15.60), AI (10.16, −12.62, 15.67) cm (x from TS to AA, z normal to x and
/// AA–AI, y = z × x; the DAS3 scapula frame); half-angles 38.55° (anterior–posterior) and
/// 44.37° (superior–inferior), the glenoid rim of the DSEM (van der Helm 1994) as coded there.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Glenoid {
    /// Unit direction from the GH centre into the glenoid (scapula frame).
    pub normal: [f64; 3],
    /// Unit anterior–posterior axis of the glenoid plane (scapula frame).
    pub anterior_posterior: [f64; 3],
    /// Unit superior–inferior axis of the glenoid plane (scapula frame).
    pub superior_inferior: [f64; 3],
    /// tan of the half-angles: (anterior–posterior, superior–inferior).
    pub tan_half_angles: (f64, f64),
}

fn unit(v: [f64; 3]) -> [f64; 3] {
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    [v[0] / n, v[1] / n, v[2] / n]
}

fn cross3(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn dot3(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn minus(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

impl Glenoid {
    fn new(normal: [f64; 3], half_angles_deg: [f64; 2]) -> Glenoid {
        let n = unit(normal);
        // superior (scapula y) made orthogonal to the normal
        let y = [0.0, 1.0, 0.0];
        let si = unit(minus(y, n.map(|c| c * dot3(y, n))));
        let ap = cross3(n, si);
        Glenoid {
            normal: n,
            anterior_posterior: ap,
            superior_inferior: si,
            tan_half_angles: (
                half_angles_deg[0].to_radians().tan(),
                half_angles_deg[1].to_radians().tan(),
            ),
        }
    }

    /// The DSEM default (see the type's documentation).
    pub fn dsem() -> Glenoid {
        let gh = [17.08, -1.92, 6.55];
        let gc = [15.14, -1.98, 7.81];
        let (aa, ts, ai) = (
            [18.26, 0.75, 10.56],
            [7.50, -1.17, 15.60],
            [10.16, -12.62, 15.67],
        );
        let x = unit(minus(aa, ts));
        let z = unit(cross3(x, minus(aa, ai)));
        let y = cross3(z, x);
        let d = minus(gc, gh);
        Glenoid::new([dot3(x, d), dot3(y, d), dot3(z, d)], default_half_angles())
    }

    /// From a model file's `glenoid:`.
    pub fn from_spec(s: &GlenoidSpec) -> Result<Glenoid, String> {
        let [a, b] = s.half_angles_deg;
        if !(a > 0.0 && a < 90.0 && b > 0.0 && b < 90.0) {
            return Err(format!(
                "half_angles_deg must lie in (0, 90), got [{a}, {b}]"
            ));
        }
        let normal = match s.normal {
            Some(n) => {
                if n.iter().any(|v| !v.is_finite()) || dot3(n, n) < 1e-12 {
                    return Err(format!(
                        "normal must be a finite non-zero vector, got {n:?}"
                    ));
                }
                n
            }
            None => Glenoid::dsem().normal,
        };
        Ok(Glenoid::new(normal, [a, b]))
    }

    /// Components of a force (scapula frame) along (normal, anterior–posterior,
    /// superior–inferior).
    pub fn components(&self, f: [f64; 3]) -> [f64; 3] {
        [
            dot3(f, self.normal),
            dot3(f, self.anterior_posterior),
            dot3(f, self.superior_inferior),
        ]
    }

    /// Stability value of the force of the humerus on the scapula (scapula frame):
    /// (f_ap/(f_n tan α_ap))² + (f_si/(f_n tan α_si))² − 1; ≤ 0 inside the cone (stable),
    /// +∞ when the force does not press into the glenoid.
    pub fn stability(&self, f: [f64; 3]) -> f64 {
        let [n, ap, si] = self.components(f);
        if n <= 0.0 {
            return f64::INFINITY;
        }
        let (ta, ts) = self.tan_half_angles;
        (ap / (n * ta)).powi(2) + (si / (n * ts)).powi(2) - 1.0
    }

    /// Angle (deg) between the force and the glenoid normal, and the cone's half-angle in
    /// that force's direction: the force is stable when the first is at most the second.
    pub fn angles(&self, f: [f64; 3]) -> (f64, f64) {
        let [n, ap, si] = self.components(f);
        let t = (ap * ap + si * si).sqrt();
        let angle = t.atan2(n).to_degrees();
        let (ta, ts) = self.tan_half_angles;
        let limit = if t > 0.0 {
            // boundary of the ellipse in this direction: tan θ = 1/√((c/ta)² + (s/ts)²)
            let (c, s) = (ap / t, si / t);
            (1.0 / ((c / ta).powi(2) + (s / ts).powi(2)).sqrt())
                .atan()
                .to_degrees()
        } else {
            ta.min(ts).atan().to_degrees()
        };
        (angle, limit)
    }
}

/// Dense solve of A x = b by Gaussian elimination with partial pivoting (pivots chosen on the
/// real parts), generic over dual numbers.
pub fn solve_dense<D: DualNum<Primitive = f64> + Copy>(
    mut a: Vec<Vec<D>>,
    mut b: Vec<D>,
) -> Option<Vec<D>> {
    let n = b.len();
    for c in 0..n {
        let p = (c..n).max_by(|&i, &j| {
            a[i][c]
                .re()
                .abs()
                .partial_cmp(&a[j][c].re().abs())
                .unwrap_or(std::cmp::Ordering::Equal)
        })?;
        if a[p][c].re().abs() < 1e-300 || !a[p][c].re().is_finite() {
            return None;
        }
        a.swap(c, p);
        b.swap(c, p);
        for r in c + 1..n {
            let f = a[r][c] / a[c][c];
            if f.re() == 0.0 {
                continue;
            }
            for k in c..n {
                let v = a[c][k];
                a[r][k] -= f * v;
            }
            let v = b[c];
            b[r] -= f * v;
        }
    }
    let mut x = vec![D::zero(); n];
    for r in (0..n).rev() {
        let mut s = b[r];
        for k in r + 1..n {
            s -= a[r][k] * x[k];
        }
        x[r] = s / a[r][r];
    }
    Some(x)
}

impl Shoulder {
    /// DAS3's passive joint moments: −K1 (q − q_mid) − B u, and K2 d² back into the range
    /// when q is beyond a limit by d.
    pub fn passive_moments<D: DualNum<Primitive = f64> + Copy>(&self, q: &[D], u: &[D]) -> Vec<D> {
        let (k1, k2, b) = self.passive_joint;
        self.coordinates
            .iter()
            .enumerate()
            .map(|(j, c)| {
                let (lo, hi) = c.range;
                let mut m = -(q[j] - 0.5 * (lo + hi)) * k1 - u[j] * b;
                if q[j].re() > hi {
                    let d = q[j] - hi;
                    m -= d * d * k2;
                } else if q[j].re() < lo {
                    let d = -q[j] + lo;
                    m += d * d * k2;
                }
                m
            })
            .collect()
    }

    /// F(TS), F(AI) (the contact points' ellipsoid function) and the norms |∇_P F| of their
    /// point gradients, as functions of q.
    pub(crate) fn contact_parts<D: DualNum<Primitive = f64> + Copy>(&self, q: &[D]) -> Vec<(D, D)> {
        let k = self.kinematics(q);
        let (m, a) = self.ellipsoid;
        self.contact_points(&k)
            .into_iter()
            .map(|p| {
                let g: Vec<D> = (0..3)
                    .map(|i| (p[i] - m[i]) * (2.0 / (a[i] * a[i])))
                    .collect();
                let gn = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
                (self.ellipsoid_value(p), gn)
            })
            .collect()
    }

    /// The scalar closed-chain functions F(TS), F(AI) (each divided by the norm of its point
    /// gradient |∇_P F|, evaluated in f64 and held fixed, so that its gradient is the unit
    /// normal carried to the coordinates at any point) and −L_conoid: the constraint
    /// accelerations' curvature ([`Shoulder::chain_curvature`]). Their dual parts omit the
    /// norm's derivative; W and its derivatives come from [`Shoulder::contact_parts`]
    /// instead ([`Shoulder::constraint_basis`], `super::chain_force`).
    fn chain_functions<D: DualNum<Primitive = f64> + Copy>(&self, q: &[D]) -> Vec<D> {
        let mut out: Vec<D> = self
            .contact_parts(q)
            .into_iter()
            .map(|(f, gn)| f / gn.re())
            .collect();
        out.push(-self.conoid_length(q));
        out
    }

    /// The chain's errors F(TS)/|∇_P F|, F(AI)/|∇_P F| (the norm a function of q too, so
    /// that their derivatives are those of the f64 values) and L_ref − L_conoid: zero where
    /// the chain is closed.
    pub fn chain_errors<D: DualNum<Primitive = f64> + Copy>(&self, q: &[D]) -> Vec<D> {
        let mut c: Vec<D> = self
            .contact_parts(q)
            .into_iter()
            .map(|(f, gn)| f / gn)
            .collect();
        c.push(-self.conoid_length(q) + self.conoid.reference_length);
        c
    }

    /// The constraint-force basis W (`w[j][k]`: coordinate j, force k of TS, AI, conoid):
    /// the generalised force of the closed chain is W λ (sign conventions in the module doc).
    /// The contact columns are J_Pᵀ ∇_P F/|∇_P F|, the unit normal carried to the
    /// coordinates at any posture; on duals, W's derivatives include the norm's (holding the
    /// norm fixed, as before session 19, left ∇F ∇|∇_P F|ᵀ λ/|∇_P F|² out of the Jacobian of
    /// W λ: up to 30 against 1 N·m/rad in `tests/shoulder_ocp.rs`'s column check).
    pub fn constraint_basis<D: DualNum<Primitive = f64> + Copy>(&self, q: &[D]) -> Vec<[D; 3]> {
        let n = q.len();
        let mut w = vec![[D::zero(); 3]; n];
        for (j, wj) in w.iter_mut().enumerate() {
            let x = super::seeded(q, j);
            for (k, (f, gn)) in self.contact_parts(&x).into_iter().enumerate().take(2) {
                wj[k] = f.eps / gn.re;
            }
            wj[2] = -self.conoid_length(&x).eps;
        }
        w
    }

    /// uᵀ (∂²c/∂q²) u for each chain function c (the constraint acceleration at u̇ = 0).
    fn chain_curvature<D: DualNum<Primitive = f64> + Copy>(&self, q: &[D], u: &[D]) -> Vec<D> {
        let qt: Vec<Dual2<D>> = q
            .iter()
            .zip(u)
            .map(|(&qi, &ui)| Dual2::new(qi, ui, D::zero()))
            .collect();
        self.chain_functions(&qt).iter().map(|v| v.v2).collect()
    }

    /// The accelerations nearest to `want` (least squares) that the rigid chain allows at
    /// (q, u): `want − W (WᵀW)⁻¹ (Wᵀ want + uᵀ∇²c u)` (all three chain functions).
    pub fn chain_consistent(&self, q: &[f64], u: &[f64], want: &[f64]) -> Vec<f64> {
        let n = q.len();
        let w = self.constraint_basis(q);
        let curv = self.chain_curvature(q, u);
        let g: Vec<Vec<f64>> = (0..3)
            .map(|k| {
                (0..3)
                    .map(|l| (0..n).map(|j| w[j][k] * w[j][l]).sum())
                    .collect()
            })
            .collect();
        let b: Vec<f64> = (0..3)
            .map(|k| (0..n).map(|j| w[j][k] * want[j]).sum::<f64>() + curv[k])
            .collect();
        match solve_dense(g, b) {
            Some(m) => (0..n)
                .map(|j| want[j] - (0..3).map(|k| w[j][k] * m[k]).sum::<f64>())
                .collect(),
            None => want.to_vec(),
        }
    }

    /// The mass matrix M(q) (row-major), column by column from the inverse dynamics.
    pub fn mass_matrix<D: DualNum<Primitive = f64> + Copy>(&self, q: &[D]) -> Vec<Vec<D>> {
        let n = q.len();
        let zero = vec![D::zero(); n];
        let mut base = vec![D::zero(); n];
        self.inverse_dynamics(q, &zero, &zero, &[], &mut base);
        let mut m = vec![vec![D::zero(); n]; n];
        let mut tau = vec![D::zero(); n];
        let mut e = zero.clone();
        for j in 0..n {
            e[j] = D::one();
            self.inverse_dynamics(q, &zero, &e, &[], &mut tau);
            e[j] = D::zero();
            for i in 0..n {
                m[i][j] = tau[i] - base[i];
            }
        }
        m
    }

    /// The forces of the compliant chain (DAS3 penalty contacts and conoid spring), λ in the
    /// module's sign convention; their generalised force is W λ.
    pub fn compliant_chain_forces<D: DualNum<Primitive = f64> + Copy>(&self, q: &[D]) -> [D; 3] {
        let k = self.kinematics(q);
        let (m, a) = self.ellipsoid;
        let sa: f64 = a.iter().map(|x| x * x).sum();
        let mut lam = [D::zero(); 3];
        for (i, (c, p)) in self
            .contacts
            .iter()
            .zip(self.contact_points(&k))
            .enumerate()
        {
            if i >= 2 {
                break;
            }
            let f = self.ellipsoid_value(p);
            let fm = (f - (f * f + c.eps * c.eps).sqrt()) * 0.5;
            // DAS3: force = −k ΣA² diag(1/A²)(P − M) F⁻, along the (unnormalised) normal
            let g = [0, 1, 2].map(|d| (p[d] - m[d]) / (a[d] * a[d]));
            let gn = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
            lam[i] = -fm * gn * (c.k * sa);
        }
        let d = self.conoid_length(q) - self.conoid.slack;
        let e = self.conoid.eps;
        lam[2] = (d + (d * d + e * e).sqrt()) * (0.5 * self.conoid.k);
        lam
    }

    /// Forward dynamics: u̇ and the chain forces λ (TS, AI, conoid) for applied generalised
    /// forces `tau` (muscles, passive joints, ...). Rigid chain: M u̇ − W λ = tau − h with
    /// the constraint accelerations Wᵀu̇ + uᵀ∇²c u = 0 (index-1 form; drift is the
    /// integrator's to control); compliant chain: λ from the DAS3 elements.
    /// With one variant rigid and the other compliant, each is treated its own way.
    pub fn forward_dynamics<D: DualNum<Primitive = f64> + Copy>(
        &self,
        q: &[D],
        u: &[D],
        tau: &[D],
    ) -> Option<(Vec<D>, [D; 3])> {
        let rigid = [
            self.scapulothoracic == ChainMode::Rigid,
            self.scapulothoracic == ChainMode::Rigid,
            self.conoid_mode == ChainMode::Rigid,
        ];
        self.forward_dynamics_with(q, u, tau, rigid, 0.0)
    }

    /// [`Shoulder::forward_dynamics`] with the rigid parts of the chain (TS, AI, conoid)
    /// chosen by the caller instead of the model's modes (an OCP keeps the whole chain rigid),
    /// and Baumgarte stabilisation at rate `alpha` (1/s; 0: none): the rigid constraints'
    /// accelerations are −2α ċ − α² c instead of 0, so that a simulation's drift off the
    /// chain decays instead of growing.
    pub fn forward_dynamics_with<D: DualNum<Primitive = f64> + Copy>(
        &self,
        q: &[D],
        u: &[D],
        tau: &[D],
        rigid: [bool; 3],
        alpha: f64,
    ) -> Option<(Vec<D>, [D; 3])> {
        let n = q.len();
        let mut h = vec![D::zero(); n];
        let zero = vec![D::zero(); n];
        self.inverse_dynamics(q, u, &zero, &[], &mut h);
        let m = self.mass_matrix(q);
        let lam_c = self.compliant_chain_forces(q);
        let w = self.constraint_basis(q);
        let mut rhs: Vec<D> = (0..n).map(|i| tau[i] - h[i]).collect();
        for (i, r) in rhs.iter_mut().enumerate() {
            for k in 0..3 {
                if !rigid[k] {
                    *r += w[i][k] * lam_c[k];
                }
            }
        }
        let active: Vec<usize> = (0..3).filter(|&k| rigid[k]).collect();
        let na = active.len();
        let mut a = vec![vec![D::zero(); n + na]; n + na];
        for i in 0..n {
            a[i][..n].copy_from_slice(&m[i]);
            for (c, &k) in active.iter().enumerate() {
                a[i][n + c] = -w[i][k];
                a[n + c][i] = w[i][k];
            }
        }
        let curv = if na > 0 {
            self.chain_curvature(q, u)
        } else {
            vec![]
        };
        let err = if alpha > 0.0 && na > 0 {
            self.chain_errors(q)
        } else {
            vec![D::zero(); 3]
        };
        for &k in &active {
            let rate = (0..n).fold(D::zero(), |s, j| s + w[j][k] * u[j]);
            rhs.push(-curv[k] - rate * (2.0 * alpha) - err[k] * (alpha * alpha));
        }
        let x = solve_dense(a, rhs)?;
        let mut lam = lam_c;
        for (c, &k) in active.iter().enumerate() {
            lam[k] = x[n + c];
        }
        Some((x[..n].to_vec(), lam))
    }

    /// Body index of the humerus (the first GH frame: the joint whose reaction is the GH
    /// force).
    pub fn gh_body(&self) -> Option<usize> {
        let h = self.body("humerus_r")?;
        // walk up through the massless GH frames that share the GH centre
        let mut b = h;
        while let Some(p) = self.tree.bodies[b].parent {
            if self.tree.bodies[p].mass == 0.0 && self.tree.bodies[b].location == [0.0; 3] {
                b = p;
            } else {
                break;
            }
        }
        Some(b)
    }

    /// The GH joint reaction in two parts: the force (world) the scapula must exert on the
    /// arm (humerus and everything below it) for the motion, with `external` loads and
    /// without muscles, and per element the net force (world) one newton of its tension
    /// exerts on the arm, −∂l/∂δ for a rigid translation δ of the arm (paths, via points and
    /// wrap objects moving with it). The scapula's force on the arm is
    /// `base − Σ F_i · per_element[i]`; the arm presses on the glenoid with its negative.
    pub fn gh_reaction_terms(
        &self,
        q: &[f64],
        u: &[f64],
        udot: &[f64],
        external: &[(usize, V3<f64>, V3<f64>)],
    ) -> Option<([f64; 3], Vec<[f64; 3]>)> {
        let gh = self.gh_body()?;
        let n = q.len();
        let mut tau = vec![0.0; n];
        let forces = self.inverse_dynamics(q, u, udot, external, &mut tau);
        let base = forces[gh];
        let inside = self.tree.subtree(gh);
        type D3 = DualSVec64<3>;
        let qd: Vec<D3> = q.iter().map(|&v| D3::from(v)).collect();
        let mut k = self.kinematics(&qd);
        let delta: V3<D3> = [0, 1, 2].map(|i| D3::from(0.0).derivative(i));
        for (b, o) in k.origin.iter_mut().enumerate() {
            if inside[b] {
                *o = vec3::add(*o, delta);
            }
        }
        let per = (0..self.elements.len())
            .map(|i| {
                let l = self.element_length(&k, i);
                let e = l.eps.unwrap_generic(nalgebra::Const::<3>, nalgebra::U1);
                [-e[0], -e[1], -e[2]]
            })
            .collect();
        Some((base, per))
    }

    /// The scapula → world rotation at posture `q` (a world vector v is `mul_t(&r, v)` in
    /// scapula axes).
    pub fn scapula_rotation(&self, q: &[f64]) -> vec3::M3<f64> {
        let k = self.kinematics(q);
        k.rot[self.body("scapula_r").unwrap_or(0)]
    }

    /// Thorax → humerus Y-Z-Y angles (plane of elevation, elevation, axial rotation; deg).
    pub fn humerothoracic(&self, q: &[f64]) -> [f64; 3] {
        let k = self.kinematics(q);
        let h = self.body("humerus_r").unwrap_or(0);
        super::yzy(&k.rot[h]).map(f64::to_degrees)
    }

    /// A copy with a point mass `kg` held at the hand's centre of mass (inertia about the
    /// hand's COM unchanged: a point at the COM adds none).
    pub fn with_hand_load(&self, kg: f64) -> Shoulder {
        let mut m = self.clone();
        if let Some(h) = m.body("hand_r") {
            m.tree.bodies[h].mass += kg;
        }
        m
    }
}
