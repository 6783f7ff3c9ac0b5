//! The shoulder in an optimal control problem: the terms of the implicit closed-chain
//! dynamics at one collocation point, generic over dual numbers, and a structured exact
//! Jacobian of the muscle term (one second-order pass over all 138 paths; the ellipsoid-wrapped
//! paths' curvature from central differences of their exact gradients).
//!
//! At every point the transcription imposes
//!
//! R(q, u, u̇, λ, r, a) = M(q)u̇ + h(q, u) − τ_passive(q, u) − W(q)λ − R_max r − Σ_i Q_i = 0,
//!
//! with Q_i = −∇_q l_i F_i(a_i, l_i, ∇_q l_i · u) the generalised force of element i (its rigid
//! tendon force along the path), and the closed chain φ(q) = 0 (TS and AI on the thorax
//! ellipsoid, the conoid at its length). λ (TS, AI compressive ≥ 0, conoid tensile ≥ 0) and
//! the normalised reserves r are controls, as are the accelerations u̇.

use super::Shoulder;
use num_dual::{Derivative, Dual2SVec64, DualNum, DualSVec, DualSVec64};

/// The shoulder with the settings a problem chooses.
#[derive(Debug, Clone)]
pub struct ShoulderOcp {
    /// The model.
    pub model: Shoulder,
    /// Reserve actuators: the moment (N·m) of a reserve control at 1 (0: none).
    pub reserve: f64,
    /// Include the elements' passive (parallel-element) forces.
    pub passive: bool,
    /// The subject's body mass (kg), for forces in % body weight.
    pub body_mass_kg: f64,
}

/// Standard gravity (m/s²), for body weights.
pub const GRAVITY: f64 = 9.80665;

/// Baumgarte rate (1/s) of the rigid chain in forward simulations of an OCP's shoulder
/// ([`ShoulderOcp::accelerations`]): drift off the chain decays over ~50 ms, well inside the
/// motions' time scales.
pub const CHAIN_STABILIZATION: f64 = 20.0;

/// The number of coordinates of the structured Jacobian (DAS3).
const N: usize = 11;

/// Value and Jacobian of the muscle term Σ_i ∇_q l_i F_i at one point (`n` = coordinates).
#[derive(Debug, Clone)]
pub struct MuscleJacobian {
    /// Σ_i ∇_q l_i F_i (n).
    pub value: Vec<f64>,
    /// ∂/∂q (`dq[row][q]`).
    pub dq: Vec<Vec<f64>>,
    /// ∂/∂u.
    pub du: Vec<Vec<f64>>,
    /// ∂/∂a (`da[row][element]`).
    pub da: Vec<Vec<f64>>,
}

/// The blocks of [`ShoulderOcp::muscle_hessian`] (`uq[u][q]`, `aq[element][q]`, …).
#[derive(Debug, Clone)]
pub struct MuscleHessian {
    /// q–q.
    pub qq: Vec<Vec<f64>>,
    /// u–q.
    pub uq: Vec<Vec<f64>>,
    /// u–u.
    pub uu: Vec<Vec<f64>>,
    /// a–q.
    pub aq: Vec<Vec<f64>>,
    /// a–u.
    pub au: Vec<Vec<f64>>,
}

impl ShoulderOcp {
    /// Number of coordinates.
    pub fn ndof(&self) -> usize {
        self.model.ndof()
    }

    /// Force of element `i` along its path at activation `a`, length `l` and lengthening
    /// velocity `v` (without its passive part unless `passive`).
    pub fn element_force<D: DualNum<Primitive = f64> + Copy>(
        &self,
        i: usize,
        a: D,
        l: D,
        v: D,
    ) -> D {
        let e = &self.model.elements[i];
        let f = e.line_force(a, l, v);
        if self.passive {
            f
        } else {
            f - e.line_force(D::zero(), l, v)
        }
    }

    /// M(q)u̇ + h(q, u) − τ_passive(q, u) − R_max r (n outputs; `r` may be empty).
    pub fn skeleton_residual<D: DualNum<Primitive = f64> + Copy>(
        &self,
        q: &[D],
        u: &[D],
        udot: &[D],
        r: &[D],
        out: &mut [D],
    ) {
        let m = &self.model;
        m.inverse_dynamics(q, u, udot, &[], out);
        let p = m.passive_moments(q, u);
        for j in 0..q.len() {
            out[j] -= p[j];
            if let Some(&rj) = r.get(j) {
                out[j] -= rj * self.reserve;
            }
        }
    }

    /// −W(q)λ: the closed chain's generalised force, negated (n outputs).
    pub fn chain_force_residual<D: DualNum<Primitive = f64> + Copy>(
        &self,
        q: &[D],
        lambda: &[D],
        out: &mut [D],
    ) {
        let w = self.model.constraint_basis(q);
        for j in 0..q.len() {
            out[j] = -(0..3).fold(D::zero(), |s, k| s + w[j][k] * lambda[k]);
        }
    }

    /// Σ_i ∇_q l_i F_i(a_i, l_i, ∇_q l_i · u) = −Σ_i Q_i (n outputs); the path gradients from
    /// one 11-direction pass (DAS3), else one forward pass per coordinate.
    pub fn muscle_residual<D: DualNum<Primitive = f64> + Copy>(
        &self,
        q: &[D],
        u: &[D],
        a: &[D],
        out: &mut [D],
    ) {
        let n = q.len();
        let ne = self.model.elements.len();
        let mut len = vec![D::zero(); ne];
        let mut grad = vec![vec![D::zero(); n]; ne];
        if n == N {
            // one pass with 11 directions on top of D
            let qd: Vec<DualSVec<D, N>> = (0..N)
                .map(|j| {
                    let e = nalgebra::SVector::<D, N>::from_fn(|i, _| {
                        if i == j {
                            D::one()
                        } else {
                            D::zero()
                        }
                    });
                    DualSVec::new(q[j], Derivative::some(e))
                })
                .collect();
            let k = self.model.kinematics(&qd);
            for i in 0..ne {
                let l = self.model.element_length(&k, i);
                len[i] = l.re;
                let e = l.eps.unwrap_generic(nalgebra::Const::<N>, nalgebra::U1);
                for j in 0..N {
                    grad[i][j] = e[j];
                }
            }
        } else {
            for j in 0..n {
                let k = self.model.kinematics(&super::seeded(q, j));
                for i in 0..ne {
                    let l = self.model.element_length(&k, i);
                    len[i] = l.re;
                    grad[i][j] = l.eps;
                }
            }
        }
        out.iter_mut().for_each(|o| *o = D::zero());
        for i in 0..ne {
            let v = (0..n).fold(D::zero(), |s, j| s + grad[i][j] * u[j]);
            let f = self.element_force(i, a[i], len[i], v);
            for j in 0..n {
                out[j] += grad[i][j] * f;
            }
        }
    }

    /// [`ShoulderOcp::muscle_residual`] with its exact Jacobian: one pass of second-order
    /// duals over the 11 coordinates gives every path's l, ∇l and ∇²l; then
    /// ∂(∇l F)/∂q = ∇²l F + ∇l (F_l ∇lᵀ + F_v (∇²l u)ᵀ), ∂/∂u = F_v ∇l ∇lᵀ, ∂/∂a_i = ∇l F_a.
    /// None unless the model has 11 coordinates.
    pub fn muscle_jacobian(&self, q: &[f64], u: &[f64], a: &[f64]) -> Option<MuscleJacobian> {
        let n = q.len();
        if n != N {
            return None;
        }
        let ne = self.model.elements.len();
        let qd: Vec<Dual2SVec64<N>> = (0..n)
            .map(|j| Dual2SVec64::<N>::from_re(q[j]).derivative(j))
            .collect();
        let k = self.model.kinematics(&qd);
        let mut out = MuscleJacobian {
            value: vec![0.0; n],
            dq: vec![vec![0.0; n]; n],
            du: vec![vec![0.0; n]; n],
            da: vec![vec![0.0; ne]; n],
        };
        let fd = self.ellipsoid_hessians(q);
        for i in 0..ne {
            let l = self.model.element_length(&k, i);
            let g = l.v1.unwrap_generic(nalgebra::U1, nalgebra::Const::<N>);
            let h = match fd.iter().find(|(e, _)| *e == i) {
                Some((_, h)) => *h,
                None => {
                    l.v2.unwrap_generic(nalgebra::Const::<N>, nalgebra::Const::<N>)
                }
            };
            let v: f64 = (0..n).map(|j| g[j] * u[j]).sum();
            let hu: Vec<f64> = (0..n)
                .map(|j| (0..n).map(|m| h[(j, m)] * u[m]).sum())
                .collect();
            let d = |x: f64, k: usize| DualSVec64::<3>::from_re(x).derivative(k);
            let f = self.element_force(i, d(a[i], 0), d(l.re, 1), d(v, 2));
            let fe = f.eps.unwrap_generic(nalgebra::Const::<3>, nalgebra::U1);
            let (fa, fl, fv) = (fe[0], fe[1], fe[2]);
            for r in 0..n {
                out.value[r] += g[r] * f.re;
                out.da[r][i] = g[r] * fa;
                for c in 0..n {
                    out.dq[r][c] += h[(r, c)] * f.re + g[r] * (fl * g[c] + fv * hu[c]);
                    out.du[r][c] += fv * g[r] * g[c];
                }
            }
        }
        Some(out)
    }

    /// Σ_k ν_k ∂²R_k of the muscle term R = Σ_i ∇l_i F_i with respect to (q, u, a), from
    /// each path's l, ∇l, ∇²l, its third derivatives along ν and u, and the exact second
    /// derivatives of F(a, l, v): exact, except that the third-derivative terms of the 12
    /// ellipsoid-wrapped paths are left out of the q–q block. With
    /// c_i = ν·∇l_i, w_i = ∇²l_i u, z_i = ∇²l_i ν:
    /// ∂²/∂a∂q = (F_al ∇l + F_av w) c + F_a z, ∂²/∂a∂u = F_av c ∇l, ∂²/∂u² = F_vv c ∇l∇lᵀ,
    /// ∂²/∂u_r∂q_m = ((F_vl ∇l_m + F_vv w_m) c + F_v z_m) ∇l_r + F_v c ∇²l_rm, and
    /// ∂²/∂q² = c (F_ll ∇l∇lᵀ + F_lv (∇l wᵀ + w∇lᵀ) + F_vv wwᵀ + F_l ∇²l) + F_l (∇l zᵀ + z∇lᵀ)
    /// plus F_v (w zᵀ + z wᵀ) + F ∂³l[ν] + F_v c ∂³l[u]. None unless the model has 11
    /// coordinates.
    pub fn muscle_hessian(
        &self,
        q: &[f64],
        u: &[f64],
        a: &[f64],
        nu: &[f64],
    ) -> Option<MuscleHessian> {
        let n = q.len();
        if n != N {
            return None;
        }
        let ne = self.model.elements.len();
        // second-order duals over q, with a first-order part along ν and along u on top: the
        // first gives l, ∇l, ∇²l, the second the third derivatives ∂³l[ν], ∂³l[u]
        let qd: Vec<DualSVec<Dual2SVec64<N>, 2>> = (0..n)
            .map(|j| {
                let c = |x: f64| Dual2SVec64::<N>::from_re(x);
                DualSVec::new(
                    c(q[j]).derivative(j),
                    Derivative::some(nalgebra::SVector::from([c(nu[j]), c(u[j])])),
                )
            })
            .collect();
        let k = self.model.kinematics(&qd);
        let fd = self.ellipsoid_hessians(q);
        let mut out = MuscleHessian {
            qq: vec![vec![0.0; n]; n],
            uq: vec![vec![0.0; n]; n],
            uu: vec![vec![0.0; n]; n],
            aq: vec![vec![0.0; n]; ne],
            au: vec![vec![0.0; n]; ne],
        };
        for i in 0..ne {
            let lt = self.model.element_length(&k, i);
            let l = lt.re;
            let g = l.v1.unwrap_generic(nalgebra::U1, nalgebra::Const::<N>);
            let d3 = lt.eps.unwrap_generic(nalgebra::Const::<2>, nalgebra::U1);
            let sq = |x: &Dual2SVec64<N>| {
                x.v2.unwrap_generic(nalgebra::Const::<N>, nalgebra::Const::<N>)
            };
            // ∂³l[ν], ∂³l[u] (not for the ellipsoid paths, whose ∇²l is a difference quotient)
            let (h, third) = match fd.iter().find(|(e, _)| *e == i) {
                Some((_, h)) => (*h, None),
                None => (
                    l.v2.unwrap_generic(nalgebra::Const::<N>, nalgebra::Const::<N>),
                    Some((sq(&d3[0]), sq(&d3[1]))),
                ),
            };
            let v: f64 = (0..n).map(|j| g[j] * u[j]).sum();
            let c: f64 = (0..n).map(|j| g[j] * nu[j]).sum();
            let w: Vec<f64> = (0..n)
                .map(|j| (0..n).map(|m| h[(j, m)] * u[m]).sum())
                .collect();
            let z: Vec<f64> = (0..n)
                .map(|j| (0..n).map(|m| h[(j, m)] * nu[m]).sum())
                .collect();
            let d = |x: f64, k: usize| Dual2SVec64::<3>::from_re(x).derivative(k);
            let f = self.element_force(i, d(a[i], 0), d(l.re, 1), d(v, 2));
            let f1 = f.v1.unwrap_generic(nalgebra::U1, nalgebra::Const::<3>);
            let f2 =
                f.v2.unwrap_generic(nalgebra::Const::<3>, nalgebra::Const::<3>);
            let (fa, fl, fv) = (f1[0], f1[1], f1[2]);
            let (fal, fav, fll, flv, fvv) =
                (f2[(0, 1)], f2[(0, 2)], f2[(1, 1)], f2[(1, 2)], f2[(2, 2)]);
            for m in 0..n {
                out.aq[i][m] = (fal * g[m] + fav * w[m]) * c + fa * z[m];
                out.au[i][m] = fav * c * g[m];
            }
            for r in 0..n {
                for m in 0..n {
                    out.uu[r][m] += fvv * c * g[r] * g[m];
                    out.uq[r][m] +=
                        ((flv * g[m] + fvv * w[m]) * c + fv * z[m]) * g[r] + fv * c * h[(r, m)];
                    out.qq[r][m] += c
                        * (fll * g[r] * g[m]
                            + flv * (g[r] * w[m] + w[r] * g[m])
                            + fvv * w[r] * w[m]
                            + fl * h[(r, m)])
                        + fl * (g[r] * z[m] + z[r] * g[m])
                        + fv * (w[r] * z[m] + z[r] * w[m]);
                    if let Some((tn, tu)) = &third {
                        out.qq[r][m] += f.re * tn[(r, m)] + fv * c * tu[(r, m)];
                    }
                }
            }
        }
        Some(out)
    }

    /// ∇²_q l of the elements that wrap over an ellipsoid, by central differences of their
    /// exact gradients (step 1e-5 rad, symmetrised). The ellipsoid path's derivatives come
    /// from the envelope theorem at the f64 geodesic: exact to first order, but its second
    /// derivatives miss how the geodesic moves (up to 0.1 m/rad² off for the serratus).
    fn ellipsoid_hessians(&self, q: &[f64]) -> Vec<(usize, nalgebra::SMatrix<f64, N, N>)> {
        let m = &self.model;
        let which: Vec<usize> = (0..m.elements.len())
            .filter(|&i| {
                m.elements[i]
                    .wraps
                    .iter()
                    .any(|&w| m.wraps[w].shape == "ellipsoid")
            })
            .collect();
        if which.is_empty() {
            return Vec::new();
        }
        let grads = |q: &[f64]| -> Vec<[f64; N]> {
            let qd: Vec<DualSVec64<N>> = (0..N)
                .map(|j| DualSVec64::<N>::from_re(q[j]).derivative(j))
                .collect();
            let k = m.kinematics(&qd);
            which
                .iter()
                .map(|&i| {
                    let l = m.element_length(&k, i);
                    let e = l.eps.unwrap_generic(nalgebra::Const::<N>, nalgebra::U1);
                    std::array::from_fn(|j| e[j])
                })
                .collect()
        };
        let step = 1e-5;
        let mut hs = vec![nalgebra::SMatrix::<f64, N, N>::zeros(); which.len()];
        for c in 0..N {
            let (mut qp, mut qm) = (q.to_vec(), q.to_vec());
            qp[c] += step;
            qm[c] -= step;
            let (gp, gm) = (grads(&qp), grads(&qm));
            for (h, (p, mm)) in hs.iter_mut().zip(gp.iter().zip(&gm)) {
                for r in 0..N {
                    h[(r, c)] = (p[r] - mm[r]) / (2.0 * step);
                }
            }
        }
        which
            .into_iter()
            .zip(hs)
            .map(|(i, h)| (i, (h + h.transpose()) * 0.5))
            .collect()
    }

    /// The slots of the shoulder phase's controls after its `nx` states: (`udot_<q>`, the
    /// chain forces `F_TS`, `F_AI`, `F_conoid`, the reserves `r_<q>` — empty without them);
    /// the excitations `e_<element>` come first.
    pub fn control_slots(
        &self,
        nx: usize,
    ) -> (
        std::ops::Range<usize>,
        std::ops::Range<usize>,
        std::ops::Range<usize>,
    ) {
        let n = self.ndof();
        let udot = nx + self.model.elements.len()..nx + self.model.elements.len() + n;
        let lambda = udot.end..udot.end + 3;
        let nr = if self.reserve > 0.0 { n } else { 0 };
        let reserve = lambda.end..lambda.end + nr;
        (udot, lambda, reserve)
    }

    /// Forward dynamics of the OCP's rigid chain (Baumgarte-stabilised at
    /// [`CHAIN_STABILIZATION`]): u̇ and the chain forces λ (TS, AI, conoid) that the implicit
    /// residual ([`ShoulderOcp::skeleton_residual`] +
    /// [`ShoulderOcp::chain_force_residual`] + [`ShoulderOcp::muscle_residual`] = 0) and the
    /// chain's acceleration constraint give at (q, u, a) with normalised reserves `r` (may be
    /// empty). None when the constrained mass matrix is singular.
    pub fn accelerations<D: DualNum<Primitive = f64> + Copy>(
        &self,
        q: &[D],
        u: &[D],
        a: &[D],
        r: &[D],
    ) -> Option<(Vec<D>, [D; 3])> {
        let n = q.len();
        let mut muscles = vec![D::zero(); n];
        self.muscle_residual(q, u, a, &mut muscles);
        let passive = self.model.passive_moments(q, u);
        let tau: Vec<D> = (0..n)
            .map(|j| {
                let reserve = r.get(j).map_or(D::zero(), |&rj| rj * self.reserve);
                passive[j] + reserve - muscles[j]
            })
            .collect();
        self.model
            .forward_dynamics_with(q, u, &tau, [true; 3], CHAIN_STABILIZATION)
    }

    /// The closed-chain residuals φ(q) (3 outputs).
    pub fn chain<D: DualNum<Primitive = f64> + Copy>(&self, q: &[D], out: &mut [D]) {
        for (o, v) in out.iter_mut().zip(self.model.chain_residuals(q)) {
            *o = v;
        }
    }

    /// The DAS3 activation dynamics of element `i` as an expression over `e` and `a` names:
    /// ȧ = (e/τ_a + (1 − e)/τ_d)(e − a).
    pub fn activation_expr(&self, i: usize, e: &str, a: &str) -> String {
        let (ta, td) = self.model.elements[i].tau;
        format!("({e} / {ta:e} + (1 - {e}) / {td:e}) * ({e} - {a})")
    }
}
