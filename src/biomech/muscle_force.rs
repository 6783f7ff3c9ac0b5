//! Exact first and second derivatives of a muscle's generalised force
//! Q(q, u, a) = −F(a, l(q), v(q, u)) r(q), with v = r(q)·u, from a path computed on duals of
//! q alone.
//!
//! The path geometry (kinematics, wraps, point Jacobians) depends on q only, and it is almost
//! all of the work. Differentiated with the term's full slot set (q, u, a: 2n + 1 slots), each
//! of its numbers carries 1 + (2n+1) + (2n+1)² values; on q alone, 1 + n + n². The path's
//! l, ∇l, ∇²l and r_j, ∇r_j, ∇²r_j then enter the chain rule below in plain f64:
//!
//! - ∂v/∂q = Σ_k u_k ∇r_k, ∂v/∂u_k = r_k, ∂²v/∂q∂q = Σ_k u_k ∇²r_k, ∂²v/∂q_i∂u_k = ∂r_k/∂q_i;
//! - with x = (a, l, v), F_s = Σ_α F_α x_α,s and F_st = Σ_αβ F_αβ x_α,s x_β,t + Σ_α F_α x_α,st
//!   (F's own derivatives from a three-slot dual);
//! - Σ_j ν_j Q_j,st = −[ρ F_st + F_s R_t + F_t R_s + F Σ_j ν_j r_j,st], with ρ = Σ_j ν_j r_j
//!   and R_s = Σ_j ν_j r_j,s (r depends on q only).

use super::model::{Model, ModelData};
use super::workspace::Workspace;
use num_dual::{Dual2SVec64, DualSVec64};

/// The path of one muscle with its derivatives with respect to q (n coordinates), and the
/// chain rule's work vectors: kept in the [`Workspace`] between calls.
#[derive(Default)]
struct PathDerivatives {
    n: usize,
    l: f64,
    /// ∂l/∂q_i.
    dl: Vec<f64>,
    /// ∂²l/∂q_i∂q_k, row-major.
    ddl: Vec<f64>,
    /// r_j = ∂l/∂q_j.
    r: Vec<f64>,
    /// ∂r_j/∂q_i at `j * n + i`.
    dr: Vec<f64>,
    /// ∂²r_j/∂q_i∂q_k at `(j * n + i) * n + k`.
    ddr: Vec<f64>,
    /// ∂x_α/∂s (see [`Model::inner`]).
    dx: Vec<f64>,
    /// F_s, then R_s (see [`Model::muscle_force_hessian`]).
    fs: Vec<f64>,
    rs: Vec<f64>,
}

impl PathDerivatives {
    fn clear(&mut self, n: usize) {
        self.n = n;
        for v in [
            &mut self.dl,
            &mut self.ddl,
            &mut self.r,
            &mut self.dr,
            &mut self.ddr,
        ] {
            v.clear();
        }
    }
}

/// Largest number of coordinates for which the closed-form path is used (static duals).
pub const MAX_CLOSED_FORM_DOF: usize = 12;

impl Model {
    fn path_derivatives_n<const N: usize>(
        &self,
        ws: &mut Workspace,
        q: &[f64],
        i: usize,
        p: &mut PathDerivatives,
    ) {
        let mut data = ws.take::<ModelData<Dual2SVec64<N>>>();
        let qd: [_; N] = std::array::from_fn(|k| Dual2SVec64::<N>::from_re(q[k]).derivative(k));
        // at rest (an empty u): the path's velocity is not needed, the kinematics skip it
        let path = self.muscle_path_in(&mut data, &qd, &[], i);
        p.clear(N);
        let grad = |d: &Dual2SVec64<N>, out: &mut Vec<f64>| {
            let g = d.v1.unwrap_generic(nalgebra::U1, nalgebra::Const::<N>);
            out.extend((0..N).map(|k| g[k]));
        };
        let hess = |d: &Dual2SVec64<N>, out: &mut Vec<f64>| {
            let h =
                d.v2.unwrap_generic(nalgebra::Const::<N>, nalgebra::Const::<N>);
            out.extend((0..N * N).map(|k| h[(k / N, k % N)]));
        };
        p.l = path.length.re;
        grad(&path.length, &mut p.dl);
        hess(&path.length, &mut p.ddl);
        for r in &path.moment_arms {
            p.r.push(r.re);
            grad(r, &mut p.dr);
            hess(r, &mut p.ddr);
        }
        data.recycle(path);
        ws.put(data);
    }

    /// The path's first derivatives only (`ddl`, `ddr` empty).
    fn path_gradients_n<const N: usize>(
        &self,
        ws: &mut Workspace,
        q: &[f64],
        i: usize,
        p: &mut PathDerivatives,
    ) {
        let mut data = ws.take::<ModelData<DualSVec64<N>>>();
        let qd: [_; N] = std::array::from_fn(|k| DualSVec64::<N>::from_re(q[k]).derivative(k));
        let path = self.muscle_path_in(&mut data, &qd, &[], i);
        p.clear(N);
        let grad = |d: &DualSVec64<N>, out: &mut Vec<f64>| {
            let g = d.eps.unwrap_generic(nalgebra::Const::<N>, nalgebra::U1);
            out.extend((0..N).map(|k| g[k]));
        };
        p.l = path.length.re;
        grad(&path.length, &mut p.dl);
        for r in &path.moment_arms {
            p.r.push(r.re);
            grad(r, &mut p.dr);
        }
        data.recycle(path);
        ws.put(data);
    }

    /// The path and its derivatives to second order (`second`) or first, into `p`; false for
    /// models of more than [`MAX_CLOSED_FORM_DOF`] coordinates.
    fn path_derivatives(
        &self,
        ws: &mut Workspace,
        q: &[f64],
        i: usize,
        second: bool,
        p: &mut PathDerivatives,
    ) -> bool {
        macro_rules! dispatch {
            ($($n:literal),*) => {
                match (q.len(), second) {
                    $(($n, true) => self.path_derivatives_n::<$n>(ws, q, i, p),)*
                    $(($n, false) => self.path_gradients_n::<$n>(ws, q, i, p),)*
                    _ => return false,
                }
            };
        }
        dispatch!(1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12);
        true
    }

    /// F(a, l, v) of muscle `i` with its gradient and Hessian over (a, l, v).
    fn force_derivatives(&self, i: usize, a: f64, l: f64, v: f64) -> (f64, [f64; 3], [f64; 9]) {
        let x = [a, l, v].map(Dual2SVec64::<3>::from_re);
        let [xa, xl, xv] = [x[0].derivative(0), x[1].derivative(1), x[2].derivative(2)];
        let f = self.muscles[i].params.state(xa, xl, xv).force;
        let g = f.v1.unwrap_generic(nalgebra::U1, nalgebra::Const::<3>);
        let h =
            f.v2.unwrap_generic(nalgebra::Const::<3>, nalgebra::Const::<3>);
        (
            f.re,
            [g[0], g[1], g[2]],
            std::array::from_fn(|k| h[(k / 3, k % 3)]),
        )
    }

    /// F(a, l, v) of muscle `i` with its gradient over (a, l, v) (first-order duals).
    fn force_gradient(&self, i: usize, a: f64, l: f64, v: f64) -> (f64, [f64; 3]) {
        let x = [a, l, v].map(DualSVec64::<3>::from_re);
        let [xa, xl, xv] = [x[0].derivative(0), x[1].derivative(1), x[2].derivative(2)];
        let f = self.muscles[i].params.state(xa, xl, xv).force;
        let g = f.eps.unwrap_generic(nalgebra::Const::<3>, nalgebra::U1);
        (f.re, [g[0], g[1], g[2]])
    }

    /// ∂x_α/∂s for x = (a, l, v) and the term's slots s (q, u, a), at `alpha * (2n+1) + s`,
    /// into `p.dx`.
    fn inner(p: &mut PathDerivatives, u: &[f64]) {
        let n = p.n;
        let m = 2 * n + 1;
        let dx = &mut p.dx;
        dx.clear();
        dx.resize(3 * m, 0.0);
        dx[2 * n] = 1.0;
        for s in 0..n {
            dx[m + s] = p.dl[s];
            dx[2 * m + s] = (0..n).map(|k| u[k] * p.dr[k * n + s]).sum();
            dx[2 * m + n + s] = p.r[s];
        }
    }

    /// Muscle `i`'s generalised force Q (n values) and ∂Q_j/∂s (`j * (2n+1) + s`, slots q, u,
    /// a), from a path on duals of q only. None for models of more than
    /// [`MAX_CLOSED_FORM_DOF`] coordinates.
    pub fn muscle_force_jacobian(
        &self,
        ws: &mut Workspace,
        q: &[f64],
        u: &[f64],
        a: f64,
        i: usize,
    ) -> Option<(Vec<f64>, Vec<f64>)> {
        let mut p = ws.take::<PathDerivatives>();
        if !self.path_derivatives(ws, q, i, false, &mut p) {
            ws.put(p);
            return None;
        }
        let n = p.n;
        let m = 2 * n + 1;
        let v: f64 = p.r.iter().zip(u).map(|(r, u)| r * u).sum();
        let (f, g) = self.force_gradient(i, a, p.l, v);
        Self::inner(&mut p, u);
        let PathDerivatives { dx, fs, .. } = &mut *p;
        fs.clear();
        fs.extend((0..m).map(|s| (0..3).map(|al| g[al] * dx[al * m + s]).sum::<f64>()));
        let value = p.r.iter().map(|r| -f * r).collect();
        let mut jac = vec![0.0; n * m];
        for j in 0..n {
            for s in 0..m {
                let drs = if s < n { p.dr[j * n + s] } else { 0.0 };
                jac[j * m + s] = -(p.fs[s] * p.r[j] + f * drs);
            }
        }
        ws.put(p);
        Some((value, jac))
    }

    /// Σ_j ν_j ∂²Q_j/∂s∂t (row-major, (2n+1)², slots q, u, a) of muscle `i`'s generalised
    /// force, from a path on duals of q only. None for models of more than
    /// [`MAX_CLOSED_FORM_DOF`] coordinates.
    pub fn muscle_force_hessian(
        &self,
        ws: &mut Workspace,
        (q, u, a): (&[f64], &[f64], f64),
        i: usize,
        nu: &[f64],
    ) -> Option<Vec<f64>> {
        let mut work = ws.take::<PathDerivatives>();
        if !self.path_derivatives(ws, q, i, true, &mut work) {
            ws.put(work);
            return None;
        }
        let n = work.n;
        let m = 2 * n + 1;
        let v: f64 = work.r.iter().zip(u).map(|(r, u)| r * u).sum();
        let (f, g, h) = self.force_derivatives(i, a, work.l, v);
        Self::inner(&mut work, u);
        let p = &mut *work;
        let x = &p.dx;
        let dx = |al: usize, s: usize| x[al * m + s];
        p.fs.clear();
        p.fs.extend((0..m).map(|s| (0..3).map(|al| g[al] * dx(al, s)).sum::<f64>()));
        let rho: f64 = nu.iter().zip(&p.r).map(|(n, r)| n * r).sum();
        // R_s = Σ_j ν_j ∂r_j/∂s (q slots only)
        p.rs.clear();
        p.rs.extend((0..m).map(|s| {
            if s < n {
                (0..n).map(|j| nu[j] * p.dr[j * n + s]).sum()
            } else {
                0.0
            }
        }));
        let (fs, rs) = (&p.fs, &p.rs);
        let mut out = vec![0.0; m * m];
        for s in 0..m {
            for t in 0..=s {
                // F_st: the outer part, then Σ_α F_α x_α,st (l: q-q; v: q-q, q-u)
                let mut fst = 0.0;
                for al in 0..3 {
                    for be in 0..3 {
                        fst += h[al * 3 + be] * dx(al, s) * dx(be, t);
                    }
                }
                let (sq, tq) = (s < n, t < n);
                if sq && tq {
                    fst += g[1] * p.ddl[s * n + t];
                    let vst: f64 = (0..n).map(|k| u[k] * p.ddr[(k * n + s) * n + t]).sum();
                    fst += g[2] * vst;
                } else if tq && s >= n && s < 2 * n {
                    // ∂²v/∂u_k∂q_t = ∂r_k/∂q_t
                    fst += g[2] * p.dr[(s - n) * n + t];
                }
                let mut val = rho * fst + fs[s] * rs[t] + fs[t] * rs[s];
                if sq && tq {
                    let rst: f64 = (0..n).map(|j| nu[j] * p.ddr[(j * n + s) * n + t]).sum();
                    val += f * rst;
                }
                out[s * m + t] = -val;
                out[t * m + s] = -val;
            }
        }
        ws.put(work);
        Some(out)
    }
}
