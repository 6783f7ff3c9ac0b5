//! The closed chain's generalised force in the shoulder OCP, R = −W(q)λ, with exact
//! derivatives from one pass of dual numbers.
//!
//! W's columns are the gradients of the chain functions c_k (TS and AI on the thorax
//! ellipsoid, the conoid length; [`super::Shoulder::constraint_basis`]), so
//! R_j = −Σ_k λ_k ∂c_k/∂q_j and
//! - ∂R_j/∂q_m = −Σ_k λ_k ∂²c_k/∂q_j∂q_m, ∂R_j/∂λ_k = −∂c_k/∂q_j: one second-order pass over
//!   the coordinates gives c_k, ∇c_k and ∇²c_k;
//! - ν·R = −Σ_k λ_k (∇c_k · ν): its q–q block is −Σ_k λ_k ∇²(∇c_k · ν) and its λ_k–q block
//!   −∇(∇c_k · ν), from one second-order pass with a first-order direction ν on top.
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
        let c = self.model.chain_functions(&qd);
        let rows = self.rows();
        let mut out = ChainForceJacobian {
            value: vec![0.0; rows],
            dq: vec![[0.0; N]; rows],
            dl: vec![[0.0; 3]; rows],
        };
        for (k, ck) in c.iter().enumerate().take(3) {
            let g = ck.v1.unwrap_generic(nalgebra::U1, nalgebra::Const::<N>);
            let h = ck
                .v2
                .unwrap_generic(nalgebra::Const::<N>, nalgebra::Const::<N>);
            for j in 0..N {
                out.value[j] -= g[j] * lambda[k];
                out.dl[j][k] = -g[j];
                for m in 0..N {
                    out.dq[j][m] -= lambda[k] * h[(j, m)];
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
        let c = self.model.chain_functions(&qd);
        let mut out = ChainForceHessian {
            qq: [[0.0; N]; N],
            lq: [[0.0; N]; 3],
        };
        for (k, ck) in c.iter().enumerate().take(3) {
            // ∇c_k · ν as a function of q, with its gradient and Hessian
            let cn = &ck.eps;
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
