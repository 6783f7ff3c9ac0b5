//! The closed chain's generalised force in the shoulder OCP, R = −W(q)λ, with exact
//! derivatives from one pass of dual numbers.
//!
//! W's columns ([`super::Shoulder::constraint_basis`]) are the contacts' unit normals carried
//! to the coordinates, W_k = ∇_q F_k/s_k (F_k the ellipsoid function at contact point k,
//! s_k = |∇_P F_k|), and the conoid's −∇_q L. So R_j = −Σ_k λ_k W_jk and
//! - ∂R_j/∂λ_k = −W_jk, ∂R_j/∂q_m = −Σ_k λ_k ∂W_jk/∂q_m with ∂W_k/∂q = ∇²F_k/s_k −
//!   ∇F_k ∇s_kᵀ/s_k²: one second-order pass over the coordinates gives F_k, s_k, L and their
//!   gradients and Hessians;
//! - ν·R = −Σ_k λ_k (W_k · ν): its q–q block is −Σ_k λ_k ∇²(W_k · ν) and its λ_k–q block
//!   −∇(W_k · ν), from one second-order pass with a first-order direction ν on top
//!   (W_k · ν = (∇F_k · ν)/s_k).
//!
//! Evaluating W on generic duals instead takes one pass per coordinate, each through the whole
//! chain on duals of all the term's 14 variables (30 ms per collocation point for the Hessian,
//! measured; these take well under 1 ms).

use super::ocp::ShoulderOcp;
use num_dual::{Dual, Dual2SVec64};

/// The number of coordinates of the closed forms (DAS3).
const N: usize = 11;

/// −W(q)λ with its Jacobian, all [`ShoulderOcp::rows`] (the GH rows are zero).
#[derive(Debug, Clone)]
pub struct ChainForceJacobian {
    /// −W(q)λ.
    pub value: Vec<f64>,
    /// ∂/∂q (`dq[row][q]`).
    pub dq: Vec<[f64; N]>,
    /// ∂/∂λ (`dl[row][k]`: TS, AI, conoid).
    pub dl: Vec<[f64; 3]>,
}

/// The blocks of Σ_j ν_j ∂²R_j ([`ShoulderOcp::chain_force_hessian`]).
#[derive(Debug, Clone)]
pub struct ChainForceHessian {
    /// q–q.
    pub qq: [[f64; N]; N],
    /// λ–q (`lq[k][q]`).
    pub lq: [[f64; N]; 3],
}

impl ShoulderOcp {
    /// [`ShoulderOcp::chain_force_residual`] with its exact Jacobian; None unless the model
    /// has 11 coordinates.
    pub fn chain_force_jacobian(&self, q: &[f64], lambda: &[f64]) -> Option<ChainForceJacobian> {
        if q.len() != N {
            return None;
        }
        let qd: Vec<Dual2SVec64<N>> = (0..N)
            .map(|j| Dual2SVec64::<N>::from_re(q[j]).derivative(j))
            .collect();
        let rows = self.rows();
        let mut out = ChainForceJacobian {
            value: vec![0.0; rows],
            dq: vec![[0.0; N]; rows],
            dl: vec![[0.0; 3]; rows],
        };
        // column k of W and its derivative ∂W_jk/∂q_m
        let mut columns: Vec<([f64; N], [[f64; N]; N])> = Vec::with_capacity(3);
        for (f, gn) in self.model.contact_parts(&qd).into_iter().take(2) {
            // W_k = ∇F/|∇F|: ∂W_jk/∂q_m = ∇²F_jm/s − ∇F_j ∇s_m/s² (s = |∇_P F|)
            let g = f.v1.unwrap_generic(nalgebra::U1, nalgebra::Const::<N>);
            let h =
                f.v2.unwrap_generic(nalgebra::Const::<N>, nalgebra::Const::<N>);
            let ds = gn.v1.unwrap_generic(nalgebra::U1, nalgebra::Const::<N>);
            let s = gn.re;
            columns.push((
                std::array::from_fn(|j| g[j] / s),
                std::array::from_fn(|j| {
                    std::array::from_fn(|m| h[(j, m)] / s - g[j] * ds[m] / (s * s))
                }),
            ));
        }
        let l = self.model.conoid_length(&qd);
        let (g, h) = (
            l.v1.unwrap_generic(nalgebra::U1, nalgebra::Const::<N>),
            l.v2.unwrap_generic(nalgebra::Const::<N>, nalgebra::Const::<N>),
        );
        columns.push((
            std::array::from_fn(|j| -g[j]),
            std::array::from_fn(|j| std::array::from_fn(|m| -h[(j, m)])),
        ));
        for (k, (w, dw)) in columns.iter().enumerate() {
            for j in 0..N {
                out.value[j] -= w[j] * lambda[k];
                out.dl[j][k] = -w[j];
                for m in 0..N {
                    out.dq[j][m] -= lambda[k] * dw[j][m];
                }
            }
        }
        Some(out)
    }

    /// Σ_j ν_j ∂²R_j of R = −W(q)λ with respect to (q, λ) (λ–λ is zero; `nu` may carry the
    /// GH rows' multipliers too, which R does not reach); None unless the model has 11
    /// coordinates.
    pub fn chain_force_hessian(
        &self,
        q: &[f64],
        lambda: &[f64],
        nu: &[f64],
    ) -> Option<ChainForceHessian> {
        if q.len() != N {
            return None;
        }
        let qd: Vec<Dual<Dual2SVec64<N>>> = (0..N)
            .map(|j| {
                Dual::new(
                    Dual2SVec64::<N>::from_re(q[j]).derivative(j),
                    Dual2SVec64::<N>::from_re(nu[j]),
                )
            })
            .collect();
        let mut out = ChainForceHessian {
            qq: [[0.0; N]; N],
            lq: [[0.0; N]; 3],
        };
        // ν·W_k as a function of q, with its gradient and Hessian: (∇F·ν)/|∇_P F| for the
        // contacts, −∇L·ν for the conoid
        let mut along: Vec<Dual2SVec64<N>> = self
            .model
            .contact_parts(&qd)
            .into_iter()
            .take(2)
            .map(|(f, gn)| f.eps / gn.re)
            .collect();
        along.push(-self.model.conoid_length(&qd).eps);
        for (k, cn) in along.iter().enumerate() {
            let g = cn.v1.unwrap_generic(nalgebra::U1, nalgebra::Const::<N>);
            let h = cn
                .v2
                .unwrap_generic(nalgebra::Const::<N>, nalgebra::Const::<N>);
            for m in 0..N {
                out.lq[k][m] = -g[m];
                for j in 0..N {
                    out.qq[j][m] -= lambda[k] * h[(j, m)];
                }
            }
        }
        Some(out)
    }
}
