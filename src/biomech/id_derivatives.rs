//! The exact Hessian of ν·τ(q, u, u̇), τ = M(q)u̇ + h(q, u) the skeleton's inverse dynamics,
//! using that τ is affine in u̇:
//!
//! - the (q, u) block from one pass on second-order duals of q and u only (2n directions, u̇
//!   held at its value): 1 + 2n + 4n² numbers per value instead of 1 + 3n + 9n²;
//! - the (u̇_k, q_j) block is ∂(ν·M(q)e_k)/∂q_j, and M(q)e_k = τ(q, u, e_k) − τ(q, u, 0)
//!   exactly: n + 1 passes on first-order duals of q;
//! - the (u̇, u) and (u̇, u̇) blocks are zero.

use super::model::{Model, ModelData};
use super::workspace::Workspace;
use num_dual::{Dual2SVec64, DualSVec64};

/// Largest number of coordinates for which [`Model::inverse_dynamics_hessian`] answers.
pub const MAX_ID_HESSIAN_DOF: usize = 8;

impl Model {
    /// Σ_j ν_j ∂²τ_j/∂s∂t over the slots s, t = (q, u, u̇) (3n each way, row-major), or None
    /// beyond [`MAX_ID_HESSIAN_DOF`] coordinates.
    pub fn inverse_dynamics_hessian(
        &self,
        ws: &mut Workspace,
        q: &[f64],
        u: &[f64],
        udot: &[f64],
        nu: &[f64],
    ) -> Option<Vec<f64>> {
        macro_rules! dispatch {
            ($($n:literal => $n2:literal),*) => {
                match q.len() {
                    $($n => Some(self.id_hessian_n::<$n, $n2>(ws, q, u, udot, nu)),)*
                    _ => None,
                }
            };
        }
        dispatch!(1 => 2, 2 => 4, 3 => 6, 4 => 8, 5 => 10, 6 => 12, 7 => 14, 8 => 16)
    }

    /// τ and ∂τ_j/∂s over the slots s = (q, u, u̇) (`j * 3n + s`) from one pass of
    /// first-order duals in the workspace, or None beyond [`MAX_ID_HESSIAN_DOF`] coordinates.
    pub fn inverse_dynamics_jacobian(
        &self,
        ws: &mut Workspace,
        q: &[f64],
        u: &[f64],
        udot: &[f64],
    ) -> Option<(Vec<f64>, Vec<f64>)> {
        macro_rules! dispatch {
            ($($n:literal => $n3:literal),*) => {
                match q.len() {
                    $($n => Some(self.id_jacobian_n::<$n, $n3>(ws, q, u, udot)),)*
                    _ => None,
                }
            };
        }
        dispatch!(1 => 3, 2 => 6, 3 => 9, 4 => 12, 5 => 15, 6 => 18, 7 => 21, 8 => 24)
    }

    fn id_jacobian_n<const N: usize, const N3: usize>(
        &self,
        ws: &mut Workspace,
        q: &[f64],
        u: &[f64],
        udot: &[f64],
    ) -> (Vec<f64>, Vec<f64>) {
        let var = |k: usize, v: f64| DualSVec64::<N3>::from_re(v).derivative(k);
        let qd: [_; N] = std::array::from_fn(|k| var(k, q[k]));
        let ud: [_; N] = std::array::from_fn(|k| var(N + k, u[k]));
        let ad: [_; N] = std::array::from_fn(|k| var(2 * N + k, udot[k]));
        let mut tau = [DualSVec64::<N3>::from_re(0.0); N];
        let mut data = ws.take::<ModelData<DualSVec64<N3>>>();
        self.inverse_dynamics_in(&mut data, (&qd, &ud, &ad), &mut tau);
        ws.put(data);
        let mut jac = Vec::with_capacity(N * N3);
        for t in &tau {
            let g = t.eps.unwrap_generic(nalgebra::Const::<N3>, nalgebra::U1);
            jac.extend((0..N3).map(|s| g[s]));
        }
        (tau.iter().map(|t| t.re).collect(), jac)
    }

    fn id_hessian_n<const N: usize, const N2: usize>(
        &self,
        ws: &mut Workspace,
        q: &[f64],
        u: &[f64],
        udot: &[f64],
        nu: &[f64],
    ) -> Vec<f64> {
        let m = 3 * N;
        let mut h = vec![0.0; m * m];
        // (q, u) block: second-order duals of q and u
        let var = |k: usize, v: f64| Dual2SVec64::<N2>::from_re(v).derivative(k);
        // arrays, not Vecs: this runs in the Hessian callback, once per collocation point
        let qd: [_; N] = std::array::from_fn(|k| var(k, q[k]));
        let ud: [_; N] = std::array::from_fn(|k| var(N + k, u[k]));
        let ad: [_; N] = std::array::from_fn(|k| Dual2SVec64::<N2>::from_re(udot[k]));
        let mut tau = [Dual2SVec64::<N2>::from_re(0.0); N];
        let mut data = ws.take::<ModelData<Dual2SVec64<N2>>>();
        self.inverse_dynamics_in(&mut data, (&qd, &ud, &ad), &mut tau);
        ws.put(data);
        let mut phi = Dual2SVec64::<N2>::from_re(0.0);
        for (t, &w) in tau.iter().zip(nu) {
            phi += *t * w;
        }
        let v2 = phi
            .v2
            .unwrap_generic(nalgebra::Const::<N2>, nalgebra::Const::<N2>);
        for s in 0..N2 {
            for t in 0..N2 {
                h[s * m + t] = v2[(s, t)];
            }
        }
        // (u̇_k, q_j): ∂/∂q_j ν·[τ(q, u, e_k) − τ(q, u, 0)]
        let qd: [_; N] = std::array::from_fn(|k| DualSVec64::<N>::from_re(q[k]).derivative(k));
        let ud: [_; N] = std::array::from_fn(|k| DualSVec64::<N>::from_re(u[k]));
        let mut data = ws.take::<ModelData<DualSVec64<N>>>();
        let mut weighted = |acc: &[f64; N]| -> [f64; N] {
            let ad = acc.map(DualSVec64::<N>::from_re);
            let mut tau = [DualSVec64::<N>::from_re(0.0); N];
            self.inverse_dynamics_in(&mut data, (&qd, &ud, &ad), &mut tau);
            let mut phi = DualSVec64::<N>::from_re(0.0);
            for (t, &w) in tau.iter().zip(nu) {
                phi += *t * w;
            }
            let g = phi.eps.unwrap_generic(nalgebra::Const::<N>, nalgebra::U1);
            std::array::from_fn(|j| g[j])
        };
        let base = weighted(&[0.0; N]);
        let mut e = [0.0; N];
        for k in 0..N {
            e[k] = 1.0;
            let g = weighted(&e);
            e[k] = 0.0;
            for j in 0..N {
                let d = g[j] - base[j];
                h[(2 * N + k) * m + j] = d;
                h[j * m + 2 * N + k] = d;
            }
        }
        ws.put(data);
        h
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The closed form against one pass of second-order duals over all 3n slots, at a
    /// posture with speeds and accelerations.
    #[test]
    fn matches_second_order_duals_over_all_slots() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let file = dir.join("models/squat2d.yaml");
        let crate::biomech::AnyModel::Musculoskeletal(model) =
            crate::biomech::load(&file, &Default::default()).unwrap()
        else {
            panic!("the squat is a musculoskeletal model")
        };
        assert_eq!(model.ndof(), 2);
        let (q, u, udot) = ([0.4, -0.9], [1.3, -0.7], [2.1, 0.8]);
        let nu = [0.7, -1.9];
        let mut ws = Workspace::default();
        let h = model
            .inverse_dynamics_hessian(&mut ws, &q, &u, &udot, &nu)
            .unwrap();
        // the workspace's kept buffers give the same numbers
        let again = model
            .inverse_dynamics_hessian(&mut ws, &q, &u, &udot, &nu)
            .unwrap();
        assert_eq!(h, again);
        let (tau0, jac) = model
            .inverse_dynamics_jacobian(&mut ws, &q, &u, &udot)
            .unwrap();
        let x: Vec<f64> = q.iter().chain(&u).chain(&udot).copied().collect();
        let xd: Vec<Dual2SVec64<6>> = (0..6)
            .map(|k| Dual2SVec64::<6>::from_re(x[k]).derivative(k))
            .collect();
        let mut tau = vec![Dual2SVec64::<6>::from_re(0.0); 2];
        model.inverse_dynamics(&xd[..2], &xd[2..4], &xd[4..], &mut tau);
        for j in 0..2 {
            assert!((tau0[j] - tau[j].re).abs() < 1e-12 * (1.0 + tau[j].re.abs()));
            let g = tau[j].v1.unwrap_generic(nalgebra::U1, nalgebra::Const::<6>);
            for s in 0..6 {
                let (a, b) = (jac[j * 6 + s], g[s]);
                assert!((a - b).abs() < 1e-12 * (1.0 + b.abs()), "J({j}, {s})");
            }
        }
        let phi = tau[0] * nu[0] + tau[1] * nu[1];
        let full = phi
            .v2
            .unwrap_generic(nalgebra::Const::<6>, nalgebra::Const::<6>);
        for s in 0..6 {
            for t in 0..6 {
                let (a, b) = (h[s * 6 + t], full[(s, t)]);
                assert!(
                    (a - b).abs() < 1e-12 * (1.0 + b.abs()),
                    "({s}, {t}): {a} against {b}"
                );
            }
        }
        // not trivially zero: the (q, q), (q, u) and (u̇, q) blocks each carry terms
        let block = |rows: std::ops::Range<usize>, cols: std::ops::Range<usize>| {
            rows.flat_map(|s| cols.clone().map(move |t| (s, t)))
                .map(|(s, t)| h[s * 6 + t].abs())
                .fold(0.0, f64::max)
        };
        for (name, b) in [
            ("q-q", block(0..2, 0..2)),
            ("q-u", block(0..2, 2..4)),
            ("udot-q", block(4..6, 0..2)),
        ] {
            assert!(b > 1e-3, "{name}: {b}");
        }
        assert!(phi.re.is_finite());
    }
}
