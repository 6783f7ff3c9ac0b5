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

use super::spans::Span;
use super::{Kinematics, Shoulder};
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
    /// Keep the GH joint force (the controls `GH_n`, `GH_ap`, `GH_si`, see [`super::gh`])
    /// inside the glenoid stability cone at every collocation point.
    pub gh_stability: bool,
}

/// Standard gravity (m/s²), for body weights.
pub const GRAVITY: f64 = 9.80665;

/// Baumgarte rate (1/s) of the rigid chain in forward simulations of an OCP's shoulder
/// ([`ShoulderOcp::accelerations`]): drift off the chain decays over ~50 ms, well inside the
/// motions' time scales.
pub const CHAIN_STABILIZATION: f64 = 20.0;

/// The number of coordinates of the structured Jacobian (DAS3).
const N: usize = 11;

/// The coordinates and the arm's three translations (the GH rows).
const NT: usize = N + 3;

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

    /// M(q)u̇ + h(q, u) − τ_passive(q, u) − R_max r (n outputs; `r` may be empty) and, when
    /// `out` has 3 more, the GH rows without muscles g + Bᵀ R_sᵀ S ([`super::gh`]; `g`: the
    /// GH force controls).
    pub fn skeleton_residual<D: DualNum<Primitive = f64> + Copy>(
        &self,
        q: &[D],
        (u, udot): (&[D], &[D]),
        r: &[D],
        g: &[D],
        out: &mut [D],
    ) {
        let m = &self.model;
        let n = q.len();
        // the inverse dynamics' own kinematics also give the GH rows their scapula rotation
        let k: super::Kinematics<D> = m.tree.kinematics(q, u);
        let forces = m.tree.rnea(&k, u, udot, true, &[], &mut out[..n]);
        if out.len() > n {
            self.gh_skeleton_rows(&k, &forces, g, &mut out[n..]);
        }
        let p = m.passive_moments(q, u);
        for j in 0..q.len() {
            out[j] -= p[j];
            if let Some(&rj) = r.get(j) {
                out[j] -= rj * self.reserve;
            }
        }
    }

    /// −W(q)λ: the closed chain's generalised force, negated (n outputs; 0 in the GH rows).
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
        // the chain acts on the scapula and the clavicle, not on the arm: no GH part
        out[q.len()..].iter_mut().for_each(|o| *o = D::zero());
    }

    /// Number of GH force rows of the dynamics block: 3 when the model has a GH joint and the
    /// structured derivatives' 11 coordinates (see [`super::gh`]), else 0.
    pub fn gh_rows(&self) -> usize {
        if self.ndof() == N && self.has_gh_joint() {
            3
        } else {
            0
        }
    }

    /// Rows of the dynamics block: the n residuals, then the GH force rows.
    pub fn rows(&self) -> usize {
        self.ndof() + self.gh_rows()
    }

    /// Σ_i ∇_q l_i F_i(a_i, l_i, ∇_q l_i · u) = −Σ_i Q_i (n outputs) and, when `out` has 3
    /// more, the GH rows' muscle sum Σ_i F_i ∂l_i/∂δ ([`super::gh`]); the path gradients from
    /// one pass over the 11 coordinates (and the arm's 3 translations) on DAS3, else one
    /// forward pass per coordinate.
    pub fn muscle_residual<D: DualNum<Primitive = f64> + Copy>(
        &self,
        q: &[D],
        u: &[D],
        a: &[D],
        out: &mut [D],
    ) {
        let n = q.len();
        if n == N && out.len() == NT {
            return self.muscle_rows::<D, NT>(q, u, a, out);
        }
        if n == N {
            return self.muscle_rows::<D, N>(q, u, a, out);
        }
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

    /// The M = 11 (or 14, with the GH rows) rows of [`ShoulderOcp::muscle_residual`] from one
    /// pass with M directions on top of D.
    fn muscle_rows<D: DualNum<Primitive = f64> + Copy, const M: usize>(
        &self,
        q: &[D],
        u: &[D],
        a: &[D],
        out: &mut [D],
    ) {
        let seed = |x: D, j: usize| {
            let e = nalgebra::SVector::<D, M>::from_fn(
                |i, _| {
                    if i == j {
                        D::one()
                    } else {
                        D::zero()
                    }
                },
            );
            DualSVec::new(x, Derivative::some(e))
        };
        let qd: Vec<DualSVec<D, M>> = (0..N).map(|j| seed(q[j], j)).collect();
        let mut k = self.model.kinematics(&qd);
        if M > N {
            self.translate_arm(&mut k, std::array::from_fn(|r| seed(D::zero(), N + r)));
        }
        out.iter_mut().for_each(|o| *o = D::zero());
        for i in 0..self.model.elements.len() {
            let l = self.model.element_length(&k, i);
            let e = l.eps.unwrap_generic(nalgebra::Const::<M>, nalgebra::U1);
            let v = (0..N).fold(D::zero(), |s, j| s + e[j] * u[j]);
            let f = self.element_force(i, a[i], l.re, v);
            for r in 0..M {
                out[r] += e[r] * f;
            }
        }
    }

    /// [`ShoulderOcp::muscle_residual`] with its exact Jacobian (all [`ShoulderOcp::rows`]):
    /// for each group of elements with one [`Span`], one pass of second-order duals over the
    /// span's coordinates (and the arm's translations δ when the group crosses the GH joint)
    /// gives every path's l, ∇l and ∇²l; then with p = ∇_q l (dynamics rows) or ∂l/∂δ (GH
    /// rows): ∂(p F)/∂q = ∇_q p F + p (F_l ∇l + F_v ∇²l u), ∂/∂u = F_v p ∇lᵀ, ∂/∂a_i = p F_a.
    /// None unless the model has 11 coordinates.
    pub fn muscle_jacobian(&self, q: &[f64], u: &[f64], a: &[f64]) -> Option<MuscleJacobian> {
        if q.len() != N {
            return None;
        }
        let (ne, rows) = (self.model.elements.len(), self.rows());
        let mut out = MuscleJacobian {
            value: vec![0.0; rows],
            dq: vec![vec![0.0; N]; rows],
            du: vec![vec![0.0; N]; rows],
            da: vec![vec![0.0; ne]; rows],
        };
        let base = self.model.kinematics(q);
        for (span, elements) in self.model.span_groups() {
            let local = Local::new(
                &span,
                rows > N,
                &base,
                self.model.bodies_fixed_by(&span.coordinates),
            );
            macro_rules! pass {
                ($($k:literal),*) => {
                    match local.len() {
                        $(n if n <= $k => self.jacobian_group::<$k>(q, u, a, &local, &elements, &mut out),)*
                        _ => unreachable!("at most 14 local directions"),
                    }
                };
            }
            pass!(3, 6, 9, 11, 14);
        }
        Some(out)
    }

    /// [`ShoulderOcp::muscle_jacobian`]'s part of one group of `elements` (K ≥ the local
    /// directions).
    fn jacobian_group<const K: usize>(
        &self,
        q: &[f64],
        u: &[f64],
        a: &[f64],
        local: &Local,
        elements: &[usize],
        out: &mut MuscleJacobian,
    ) {
        let x = |v: f64, p: Option<usize>| {
            let d = Dual2SVec64::<K>::from_re(v);
            p.map_or(d, |p| d.derivative(p))
        };
        let qd: Vec<Dual2SVec64<K>> = (0..N).map(|j| x(q[j], local.of(j))).collect();
        let mut k = local.kinematics(&self.model, &qd);
        if local.delta {
            let d0 = local.coords.len();
            self.translate_arm(&mut k, std::array::from_fn(|r| x(0.0, Some(d0 + r))));
        }
        let fd = self.ellipsoid_curvatures::<K>(q, local, elements);
        let nl = local.len();
        for &i in elements {
            let l = self.model.element_length(&k, i);
            let v1 = l.v1.unwrap_generic(nalgebra::U1, nalgebra::Const::<K>);
            let v2 =
                l.v2.unwrap_generic(nalgebra::Const::<K>, nalgebra::Const::<K>);
            // ∂(∇_x l)/∂q_c by local direction (rows) and span coordinate (columns)
            let curv = |p: usize, c: usize| match fd.iter().find(|(e, _)| *e == i) {
                Some((_, m)) => m[(p, c)],
                None => v2[(p, c)],
            };
            let mut rows = vec![0.0; out.value.len()];
            let mut rows_q = vec![[0.0; N]; out.value.len()];
            for p in 0..nl {
                rows[local.row(p)] = v1[p];
                for (c, &jc) in local.coords.iter().enumerate() {
                    rows_q[local.row(p)][jc] = curv(p, c);
                }
            }
            let d = local.derivatives(l.re, |p| v1[p], local.square(curv));
            accumulate_jacobian(self, out, i, &d, u, a[i], &rows, &rows_q);
        }
    }

    /// Σ_k ν_k ∂²R_k of the rows R (dynamics: R = Σ_i ∇l_i F_i; with ν of 14 entries also the
    /// GH rows Σ_i ∂l_i/∂δ F_i) with respect to (q, u, a). ν·R = Σ_i c_i F_i with
    /// c_i = ∇_{q,δ} l_i · ν, the length's derivative in direction ν (on q and on δ): per
    /// group of elements with one [`Span`], one pass of second-order duals over the span's
    /// coordinates with first-order parts along ν and u on top gives l, ∇l, ∇²l, c, ∇c, ∇²c
    /// and ∂³l[u] (see [`accumulate_hessian`]). Exact, except that the third-derivative terms
    /// of the 12 ellipsoid-wrapped paths are left out of the q–q block. None unless the model
    /// has 11 coordinates.
    pub fn muscle_hessian(
        &self,
        q: &[f64],
        u: &[f64],
        a: &[f64],
        nu: &[f64],
    ) -> Option<MuscleHessian> {
        if q.len() != N {
            return None;
        }
        let gh = nu.len() == NT && self.gh_rows() > 0;
        let ne = self.model.elements.len();
        let mut out = MuscleHessian {
            qq: vec![vec![0.0; N]; N],
            uq: vec![vec![0.0; N]; N],
            uu: vec![vec![0.0; N]; N],
            aq: vec![vec![0.0; N]; ne],
            au: vec![vec![0.0; N]; ne],
        };
        let base = self.model.kinematics(q);
        for (span, elements) in self.model.span_groups() {
            let local = Local::new(
                &span,
                gh,
                &base,
                self.model.bodies_fixed_by(&span.coordinates),
            );
            macro_rules! pass {
                ($($k:literal),*) => {
                    match local.coords.len() {
                        $(n if n <= $k => self.hessian_group::<$k>(q, u, a, nu, &local, &elements, &mut out),)*
                        _ => unreachable!("at most 11 coordinates"),
                    }
                };
            }
            pass!(3, 6, 9, 11);
        }
        Some(out)
    }

    /// [`ShoulderOcp::muscle_hessian`]'s part of one group of `elements` (K ≥ the span's
    /// coordinates; δ carries only the direction ν here).
    #[allow(clippy::too_many_arguments)]
    fn hessian_group<const K: usize>(
        &self,
        q: &[f64],
        u: &[f64],
        a: &[f64],
        nu: &[f64],
        local: &Local,
        elements: &[usize],
        out: &mut MuscleHessian,
    ) {
        let c2 = |x: f64| Dual2SVec64::<K>::from_re(x);
        let dir = |re: Dual2SVec64<K>, along_nu: f64, along_u: f64| {
            DualSVec::new(
                re,
                Derivative::some(nalgebra::SVector::from([c2(along_nu), c2(along_u)])),
            )
        };
        let qd: Vec<DualSVec<Dual2SVec64<K>, 2>> = (0..N)
            .map(|j| match local.of(j) {
                Some(p) => dir(c2(q[j]).derivative(p), nu[j], u[j]),
                None => dir(c2(q[j]), 0.0, 0.0),
            })
            .collect();
        let mut k = local.kinematics(&self.model, &qd);
        // (element, ∇²_q l, ∇_q c) of the ellipsoid paths, from differences
        let fd: Vec<(usize, nalgebra::SMatrix<f64, N, N>, [f64; N])> = if local.delta {
            self.translate_arm(
                &mut k,
                std::array::from_fn(|r| dir(c2(0.0), nu[N + r], 0.0)),
            );
            local.along(self.ellipsoid_curvatures::<14>(q, local, elements), nu)
        } else {
            local.along(self.ellipsoid_curvatures::<K>(q, local, elements), nu)
        };
        let sq = |x: &Dual2SVec64<K>| {
            let m =
                x.v2.unwrap_generic(nalgebra::Const::<K>, nalgebra::Const::<K>);
            local.square(|p, c| m[(p, c)])
        };
        for &i in elements {
            let lt = self.model.element_length(&k, i);
            let g = lt.re.v1.unwrap_generic(nalgebra::U1, nalgebra::Const::<K>);
            let dirs = lt.eps.unwrap_generic(nalgebra::Const::<2>, nalgebra::U1);
            let (cn, cu) = (&dirs[0], &dirs[1]);
            let (d, z, third) = match fd.iter().find(|(e, _, _)| *e == i) {
                Some((_, h, z)) => (local.derivatives(lt.re.re, |p| g[p], *h), *z, None),
                None => {
                    let zv = cn.v1.unwrap_generic(nalgebra::U1, nalgebra::Const::<K>);
                    (
                        local.derivatives(lt.re.re, |p| g[p], sq(&lt.re)),
                        local.vector(|p| zv[p]),
                        Some((sq(cn), sq(cu))),
                    )
                }
            };
            accumulate_hessian(self, out, i, &d, u, a[i], (cn.re, &z), third);
        }
    }

    /// ∂(∇_x l)/∂q (local directions × span coordinates; x = the span's coordinates, then the
    /// arm's translations δ when `local` has them) of the `elements` that wrap over an
    /// ellipsoid, by central differences of their exact gradients along the span's
    /// coordinates (step 1e-5 rad; the coordinate block symmetrised). The ellipsoid path's
    /// derivatives come from the envelope theorem at the f64 geodesic: exact to first order,
    /// but its second derivatives miss how the geodesic moves (up to 0.1 m/rad² off for the
    /// serratus). K ≥ the local directions.
    fn ellipsoid_curvatures<const K: usize>(
        &self,
        q: &[f64],
        local: &Local,
        elements: &[usize],
    ) -> Vec<(usize, nalgebra::SMatrix<f64, K, N>)> {
        let m = &self.model;
        let which: Vec<usize> = elements
            .iter()
            .copied()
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
        let grads = |q: &[f64]| -> Vec<[f64; K]> {
            let x = |v: f64, p: Option<usize>| {
                let d = DualSVec64::<K>::from_re(v);
                p.map_or(d, |p| d.derivative(p))
            };
            let qd: Vec<DualSVec64<K>> = (0..N).map(|j| x(q[j], local.of(j))).collect();
            let mut k = m.kinematics(&qd);
            if local.delta {
                let d0 = local.coords.len();
                self.translate_arm(&mut k, std::array::from_fn(|r| x(0.0, Some(d0 + r))));
            }
            which
                .iter()
                .map(|&i| {
                    let l = m.element_length(&k, i);
                    let e = l.eps.unwrap_generic(nalgebra::Const::<K>, nalgebra::U1);
                    std::array::from_fn(|j| e[j])
                })
                .collect()
        };
        let step = 1e-5;
        let mut hs = vec![nalgebra::SMatrix::<f64, K, N>::zeros(); which.len()];
        for (c, &jc) in local.coords.iter().enumerate() {
            let (mut qp, mut qm) = (q.to_vec(), q.to_vec());
            qp[jc] += step;
            qm[jc] -= step;
            let (gp, gm) = (grads(&qp), grads(&qm));
            for (h, (p, mm)) in hs.iter_mut().zip(gp.iter().zip(&gm)) {
                for r in 0..K {
                    h[(r, c)] = (p[r] - mm[r]) / (2.0 * step);
                }
            }
        }
        let nc = local.coords.len();
        for h in &mut hs {
            for r in 0..nc {
                for c in 0..r {
                    let s = 0.5 * (h[(r, c)] + h[(c, r)]);
                    h[(r, c)] = s;
                    h[(c, r)] = s;
                }
            }
        }
        which.into_iter().zip(hs).collect()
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

    /// The slots of the GH force controls `GH_n`, `GH_ap`, `GH_si` (after the reserves; empty
    /// without GH rows, [`ShoulderOcp::gh_rows`]).
    pub fn gh_slots(&self, nx: usize) -> std::ops::Range<usize> {
        let (_, _, reserve) = self.control_slots(nx);
        reserve.end..reserve.end + self.gh_rows()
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

    /// ∂u̇/∂a of [`ShoulderOcp::accelerations`] (N rows, one column per element) at f64
    /// arguments, without duals through the muscle paths: the activations enter only through
    /// the muscle moments τ_m = Σ_i p_i F_i(a_i, l_i, v_i) (p_i = ∇_q l_i), and the chain's
    /// forward dynamics is linear in τ, so ∂u̇/∂a_i = −(∂u̇/∂τ) p_i ∂F_i/∂a_i, with ∂u̇/∂τ
    /// from dual passes of the skeleton alone ([`crate::biomech::model::force_map`]). None
    /// unless the model has 11 coordinates, or where the constrained mass matrix is singular.
    pub fn activation_jacobian(
        &self,
        q: &[f64],
        u: &[f64],
        a: &[f64],
        r: &[f64],
    ) -> Option<Vec<Vec<f64>>> {
        if q.len() != N {
            return None;
        }
        let qd: Vec<DualSVec64<N>> = (0..N)
            .map(|j| DualSVec64::<N>::from_re(q[j]).derivative(j))
            .collect();
        let k = self.model.kinematics(&qd);
        let ne = self.model.elements.len();
        let mut muscles = [0.0; N];
        let mut b = vec![vec![0.0; ne]; N];
        for i in 0..ne {
            let l = self.model.element_length(&k, i);
            let p = l.eps.unwrap_generic(nalgebra::Const::<N>, nalgebra::U1);
            let v: f64 = (0..N).map(|j| p[j] * u[j]).sum();
            let f = self.element_force(
                i,
                num_dual::Dual64::from_re(a[i]).derivative(),
                num_dual::Dual64::from_re(l.re),
                num_dual::Dual64::from_re(v),
            );
            for j in 0..N {
                muscles[j] += p[j] * f.re;
                b[j][i] = -p[j] * f.eps;
            }
        }
        let passive = self.model.passive_moments(q, u);
        let tau: Vec<f64> = (0..N)
            .map(|j| passive[j] + r.get(j).map_or(0.0, |&rj| rj * self.reserve) - muscles[j])
            .collect();
        let (qc, uc): (Vec<_>, Vec<_>) = (0..N)
            .map(|j| (DualSVec64::from_re(q[j]), DualSVec64::from_re(u[j])))
            .unzip();
        let map = crate::biomech::model::force_map(&tau, |t| {
            self.model
                .forward_dynamics_with(&qc, &uc, t, [true; 3], CHAIN_STABILIZATION)
                .map(|(udot, _)| udot)
        })?;
        Some(crate::biomech::model::compose(&map, &b))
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

/// One span's local directions ([`ShoulderOcp::muscle_jacobian`],
/// [`ShoulderOcp::muscle_hessian`]): its coordinates, then the arm's three translations δ
/// when it crosses the GH joint and the GH rows are wanted.
struct Local<'s> {
    /// The span's coordinates (global indices).
    coords: &'s [usize],
    /// Whether δ follows them.
    delta: bool,
    /// The local direction of each global coordinate.
    index: [Option<usize>; N],
    /// The kinematics at the point (f64), and the bodies the span's coordinates do not move:
    /// a dual pass takes those from it instead of computing them on duals.
    base: &'s Kinematics<f64>,
    fixed: Vec<bool>,
}

impl<'s> Local<'s> {
    fn new(
        span: &'s Span,
        gh_rows: bool,
        base: &'s Kinematics<f64>,
        fixed: Vec<bool>,
    ) -> Local<'s> {
        let mut index = [None; N];
        for (p, &j) in span.coordinates.iter().enumerate() {
            index[j] = Some(p);
        }
        Local {
            coords: &span.coordinates,
            delta: gh_rows && span.crosses_gh,
            index,
            base,
            fixed,
        }
    }

    /// The shoulder's kinematics at rest on duals whose directions are the span's
    /// coordinates (and ν, u on top): the bodies they do not move from the f64 pass.
    fn kinematics<D: DualNum<Primitive = f64> + Copy>(
        &self,
        m: &Shoulder,
        q: &[D],
    ) -> Kinematics<D> {
        m.tree.kinematics_at_rest_from(q, self.base, &self.fixed)
    }

    /// Number of local directions.
    fn len(&self) -> usize {
        self.coords.len() + if self.delta { 3 } else { 0 }
    }

    /// The local direction of global coordinate `j` (None: outside the span).
    fn of(&self, j: usize) -> Option<usize> {
        self.index[j]
    }

    /// The row (0..14: coordinates, then δ) of local direction `p`.
    fn row(&self, p: usize) -> usize {
        match self.coords.get(p) {
            Some(&j) => j,
            None => N + p - self.coords.len(),
        }
    }

    /// A vector over the coordinates from its span part `f(p)`.
    fn vector(&self, f: impl Fn(usize) -> f64) -> [f64; N] {
        let mut v = [0.0; N];
        for (p, &j) in self.coords.iter().enumerate() {
            v[j] = f(p);
        }
        v
    }

    /// A coordinate matrix from its span block `f(p, c)`.
    fn square(&self, f: impl Fn(usize, usize) -> f64) -> nalgebra::SMatrix<f64, N, N> {
        let mut m = nalgebra::SMatrix::<f64, N, N>::zeros();
        for (p, &j) in self.coords.iter().enumerate() {
            for (c, &jc) in self.coords.iter().enumerate() {
                m[(j, jc)] = f(p, c);
            }
        }
        m
    }

    /// One element's l, ∇l (span part `g(p)`) and ∇²l.
    fn derivatives(
        &self,
        l: f64,
        g: impl Fn(usize) -> f64,
        h: nalgebra::SMatrix<f64, N, N>,
    ) -> ElementDerivatives {
        ElementDerivatives {
            l,
            g: self.vector(g),
            h,
        }
    }

    /// The ellipsoid paths' curvatures (local directions × span coordinates) as
    /// (element, ∇²_q l, ∇_q c) with c = ∇_x l · ν.
    fn along<const K: usize>(
        &self,
        fd: Vec<(usize, nalgebra::SMatrix<f64, K, N>)>,
        nu: &[f64],
    ) -> Vec<(usize, nalgebra::SMatrix<f64, N, N>, [f64; N])> {
        fd.into_iter()
            .map(|(i, m)| {
                let z = self.vector(|c| (0..self.len()).map(|p| nu[self.row(p)] * m[(p, c)]).sum());
                (i, self.square(|p, c| m[(p, c)]), z)
            })
            .collect()
    }
}

/// One element's path length l, its gradient ∇_q l and curvature ∇²_q l at a point.
struct ElementDerivatives {
    /// l.
    pub l: f64,
    /// ∇_q l.
    pub g: [f64; N],
    /// ∇²_q l.
    pub h: nalgebra::SMatrix<f64, N, N>,
}

/// F of element `i` and its first (a, l, v) and second derivatives at activation `a`, path
/// `d` and speeds `u`: (F, [F_a, F_l, F_v], [[F_aa, F_al, F_av], …], v, w = ∇²l u).
fn force_derivatives(
    s: &ShoulderOcp,
    i: usize,
    d: &ElementDerivatives,
    u: &[f64],
    a: f64,
) -> (f64, [f64; 3], [[f64; 3]; 3], [f64; N]) {
    let v: f64 = (0..N).map(|j| d.g[j] * u[j]).sum();
    let w: [f64; N] = std::array::from_fn(|j| (0..N).map(|m| d.h[(j, m)] * u[m]).sum());
    let x = |x: f64, k: usize| Dual2SVec64::<3>::from_re(x).derivative(k);
    let f = s.element_force(i, x(a, 0), x(d.l, 1), x(v, 2));
    let f1 = f.v1.unwrap_generic(nalgebra::U1, nalgebra::Const::<3>);
    let f2 =
        f.v2.unwrap_generic(nalgebra::Const::<3>, nalgebra::Const::<3>);
    (
        f.re,
        [f1[0], f1[1], f1[2]],
        std::array::from_fn(|r| std::array::from_fn(|c| f2[(r, c)])),
        w,
    )
}

/// Adds element `i`'s part of the Jacobian of rows R_r = p_r F(a, l, ∇l·u) (`rows` = p,
/// `rows_q[r]` = ∇_q p_r): ∂R_r/∂q = ∇_q p_r F + p_r (F_l ∇l + F_v ∇²l u),
/// ∂R_r/∂u = p_r F_v ∇l, ∂R_r/∂a_i = p_r F_a. With p = ∇_q l these are the dynamics' rows.
#[allow(clippy::too_many_arguments)]
fn accumulate_jacobian(
    s: &ShoulderOcp,
    out: &mut MuscleJacobian,
    i: usize,
    d: &ElementDerivatives,
    u: &[f64],
    a: f64,
    rows: &[f64],
    rows_q: &[[f64; N]],
) {
    let (f, [fa, fl, fv], _, w) = force_derivatives(s, i, d, u, a);
    for (r, (&p, pq)) in rows.iter().zip(rows_q).enumerate() {
        out.value[r] += p * f;
        out.da[r][i] = p * fa;
        for c in 0..N {
            out.dq[r][c] += pq[c] * f + p * (fl * d.g[c] + fv * w[c]);
            out.du[r][c] += fv * p * d.g[c];
        }
    }
}

/// Adds element `i`'s part of Σ_r ν_r ∂²R_r for rows R_r = p_r F(a, l, v), v = ∇l·u, given
/// c = ν·p, z = ∇_q c and `third` = (∇²_q c, ∂³l[u]) (None: those terms left out). With
/// w = ∇²l u: ∂²/∂a∂q = (F_al ∇l + F_av w) c + F_a z, ∂²/∂a∂u = F_av c ∇l,
/// ∂²/∂u² = F_vv c ∇l∇lᵀ, ∂²/∂u_r∂q_m = ((F_vl ∇l_m + F_vv w_m) c + F_v z_m) ∇l_r +
/// F_v c ∇²l_rm, and ∂²/∂q² = c (F_ll ∇l∇lᵀ + F_lv (∇l wᵀ + w∇lᵀ) + F_vv wwᵀ + F_l ∇²l) +
/// F_l (∇l zᵀ + z∇lᵀ) + F_v (w zᵀ + z wᵀ) + F ∇²c + F_v c ∂³l[u].
#[allow(clippy::too_many_arguments)]
fn accumulate_hessian(
    s: &ShoulderOcp,
    out: &mut MuscleHessian,
    i: usize,
    d: &ElementDerivatives,
    u: &[f64],
    a: f64,
    (c, z): (f64, &[f64; N]),
    third: Option<(nalgebra::SMatrix<f64, N, N>, nalgebra::SMatrix<f64, N, N>)>,
) {
    let (f, [fa, fl, fv], f2, w) = force_derivatives(s, i, d, u, a);
    let (fal, fav, fll, flv, fvv) = (f2[0][1], f2[0][2], f2[1][1], f2[1][2], f2[2][2]);
    let (g, h) = (&d.g, &d.h);
    for m in 0..N {
        out.aq[i][m] = (fal * g[m] + fav * w[m]) * c + fa * z[m];
        out.au[i][m] = fav * c * g[m];
    }
    for r in 0..N {
        for m in 0..N {
            out.uu[r][m] += fvv * c * g[r] * g[m];
            out.uq[r][m] += ((flv * g[m] + fvv * w[m]) * c + fv * z[m]) * g[r] + fv * c * h[(r, m)];
            out.qq[r][m] += c
                * (fll * g[r] * g[m]
                    + flv * (g[r] * w[m] + w[r] * g[m])
                    + fvv * w[r] * w[m]
                    + fl * h[(r, m)])
                + fl * (g[r] * z[m] + z[r] * g[m])
                + fv * (w[r] * z[m] + z[r] * w[m]);
            if let Some((tn, tu)) = &third {
                out.qq[r][m] += f * tn[(r, m)] + fv * c * tu[(r, m)];
            }
        }
    }
}
