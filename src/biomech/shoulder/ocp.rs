//! The shoulder in an optimal control problem: the terms of the implicit closed-chain
//! dynamics at one collocation point, generic over dual numbers, and a structured exact
//! Jacobian of the muscle term (one second-order pass over all 138 paths).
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
use num_dual::{Dual2SVec64, DualNum, DualSVec64};

/// The shoulder with the settings a problem chooses.
#[derive(Debug, Clone)]
pub struct ShoulderOcp {
    /// The model.
    pub model: Shoulder,
    /// Reserve actuators: the moment (N·m) of a reserve control at 1 (0: none).
    pub reserve: f64,
    /// Include the elements' passive (parallel-element) forces.
    pub passive: bool,
}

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

impl ShoulderOcp {
    /// Number of coordinates.
    pub fn ndof(&self) -> usize {
        self.model.ndof()
    }

    /// Force of element `i` along its path at activation `a`, length `l` and lengthening
    /// velocity `v` (without its passive part unless `passive`).
    pub fn element_force<D: DualNum<Primitive = f64> + Copy>(&self, i: usize, a: D, l: D, v: D) -> D {
        let e = &self.model.elements[i];
        let f = e.line_force(a, l, v);
        if self.passive {
            f
        } else {
            f - e.line_force(D::zero(), l, v)
        }
    }

    /// M(q)u̇ + h(q, u) − τ_passive − W(q)λ − R_max r (n outputs; `r` may be empty).
    pub fn skeleton_residual<D: DualNum<Primitive = f64> + Copy>(
        &self,
        q: &[D],
        u: &[D],
        udot: &[D],
        lambda: &[D],
        r: &[D],
        out: &mut [D],
    ) {
        let m = &self.model;
        m.tree.inverse_dynamics(q, u, udot, &[], out);
        let p = m.passive_moments(q, u);
        let w = m.constraint_basis(q);
        for j in 0..q.len() {
            out[j] -= p[j];
            for k in 0..3 {
                out[j] -= w[j][k] * lambda[k];
            }
            if let Some(&rj) = r.get(j) {
                out[j] -= rj * self.reserve;
            }
        }
    }

    /// Σ_i ∇_q l_i F_i(a_i, l_i, ∇_q l_i · u) = −Σ_i Q_i (n outputs), one forward pass per
    /// coordinate for the path gradients.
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
        for j in 0..n {
            let k = self.model.kinematics(&super::seeded(q, j));
            for i in 0..ne {
                let l = self.model.element_length(&k, i);
                len[i] = l.re;
                grad[i][j] = l.eps;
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
        for i in 0..ne {
            let l = self.model.element_length(&k, i);
            let g = l.v1.unwrap_generic(nalgebra::U1, nalgebra::Const::<N>);
            let h = l.v2.unwrap_generic(nalgebra::Const::<N>, nalgebra::Const::<N>);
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
