//! The musculoskeletal model: a tree ([`Multibody`]), muscles on paths ([`geometry`]) and
//! activation dynamics, with its algorithms generic over `D: DualNum<Primitive = f64> + Copy`.
//!
//! A model whose tree lies in a plane and whose muscles run straight between fixed points of
//! that plane is computed on the planar algebra ([`Planar`], the squat); any other model on
//! the spatial one ([`Spatial`]). The choice is made once, when the model is built
//! ([`Model::new`]); the results are the same, the planar one is cheaper.
//!
//! Moment arms are the exact derivatives ∂l/∂q of the path length, computed from the point
//! Jacobians of the tree (∂P/∂q_j = axis_j × (P − O_j) for every joint j between the ground
//! and P's body), so they need no second dual layer; over wrap objects, by the envelope
//! theorem (see [`geometry`]).

use super::geometry::{
    self, PathCoordinate, PathPoint, PathWrap, SpatialPath, WrapObject, Wrapping,
};
use super::multibody::{self, Algebra, Data, Kinematics, Multibody, Planar, Spatial};
use super::muscle::{Activation, MuscleParams, MuscleState};
use super::CoordinateSpec;
use num_dual::DualNum;

/// A muscle after resolution.
#[derive(Debug, Clone, PartialEq)]
pub struct Muscle {
    /// Name.
    pub name: String,
    /// Parameters.
    pub params: MuscleParams,
    /// Path points, origin first.
    pub path: Vec<PathPoint>,
    /// The wrap objects (of [`Model::wrap_objects`]) the path may pass, in order.
    pub wraps: Vec<PathWrap>,
}

/// A resolved model.
#[derive(Debug, Clone, PartialEq)]
pub struct Model {
    /// Name.
    pub name: String,
    /// The skeleton.
    pub multibody: Multibody,
    /// Coordinates (in index order).
    pub coordinates: Vec<CoordinateSpec>,
    /// Muscles.
    pub muscles: Vec<Muscle>,
    /// Activation dynamics.
    pub activation: Activation,
    /// Wrap objects.
    pub wrap_objects: Vec<WrapObject>,
    /// The coordinates path points see (see [`geometry::PathCoordinate`]); empty: the
    /// solved coordinates.
    pub path_coordinates: Vec<PathCoordinate>,
    /// How the paths pass their wrap objects (default [`Wrapping::Exact`]).
    pub wrapping: Wrapping,
    planar: bool,
    /// Per muscle: the bodies its path needs (its points' and wrap objects' bodies and their
    /// ancestors).
    path_bodies: Vec<Vec<bool>>,
}

/// Geometry of one muscle at one instant.
#[derive(Debug, Clone)]
pub struct MusclePath<D> {
    /// Musculotendon length (m).
    pub length: D,
    /// Lengthening velocity (m/s).
    pub velocity: D,
    /// ∂l/∂q_j (m/rad); with [`Wrapping::Opensim`], OpenSim's (see there).
    pub moment_arms: Vec<D>,
}

/// Kinematics of a model's tree on the algebra the model is computed on.
#[derive(Debug, Clone)]
pub enum ModelKinematics<D: DualNum<Primitive = f64> + Copy> {
    /// Planar.
    Planar(Kinematics<D, Planar>),
    /// Spatial.
    Spatial(Kinematics<D, Spatial>),
}

/// A model's workspace for one number type ([`Data`] of either algebra, and a path's moment
/// arms): what [`Model::inverse_dynamics_in`] and [`Model::muscle_path_in`] fill, kept
/// between calls (see [`super::Workspace`]).
pub struct ModelData<D: DualNum<Primitive = f64> + Copy> {
    planar: Data<D, Planar>,
    spatial: Data<D, Spatial>,
    arms: Vec<D>,
}

impl<D: DualNum<Primitive = f64> + Copy> Default for ModelData<D> {
    fn default() -> Self {
        ModelData {
            planar: Data::default(),
            spatial: Data::default(),
            arms: Vec::new(),
        }
    }
}

impl<D: DualNum<Primitive = f64> + Copy> ModelData<D> {
    /// Keeps a path's moment-arm vector for the next [`Model::muscle_path_in`].
    pub fn recycle(&mut self, path: MusclePath<D>) {
        self.arms = path.moment_arms;
    }
}

impl Model {
    /// A model from its parts; decides the algebra it is computed on.
    pub fn new(
        name: String,
        multibody: Multibody,
        coordinates: Vec<CoordinateSpec>,
        muscles: Vec<Muscle>,
        activation: Activation,
        wrap_objects: Vec<WrapObject>,
        path_coordinates: Vec<PathCoordinate>,
    ) -> Model {
        let planar = multibody.is_planar()
            && path_coordinates.iter().all(|c| c.function.is_none())
            && muscles.iter().all(|m| {
                m.wraps.is_empty()
                    && m.path.iter().all(|p| {
                        p.kind == geometry::PointKind::Fixed
                            && p.frame.pose.point(p.location)[2] == 0.0
                    })
            });
        let path_bodies = muscles
            .iter()
            .map(|m| {
                let points = m.path.iter().filter_map(|p| p.frame.body);
                let wraps = m
                    .wraps
                    .iter()
                    .filter_map(|w| wrap_objects[w.object].frame.body);
                multibody.ancestors(points.chain(wraps))
            })
            .collect();
        Model {
            name,
            multibody,
            coordinates,
            muscles,
            activation,
            wrap_objects,
            path_coordinates,
            wrapping: Wrapping::default(),
            planar,
            path_bodies,
        }
    }

    /// Whether the model is computed on the planar algebra.
    pub fn is_planar(&self) -> bool {
        self.planar
    }

    /// Number of degrees of freedom.
    pub fn ndof(&self) -> usize {
        self.multibody.ndof
    }

    /// Forward kinematics of the skeleton.
    pub fn kinematics<D: DualNum<Primitive = f64> + Copy>(
        &self,
        q: &[D],
        u: &[D],
    ) -> ModelKinematics<D> {
        if self.planar {
            ModelKinematics::Planar(self.multibody.kinematics(q, u))
        } else {
            ModelKinematics::Spatial(self.multibody.kinematics(q, u))
        }
    }

    /// Inverse dynamics of the skeleton: τ = M(q) u̇ + h(q, u).
    pub fn inverse_dynamics<D: DualNum<Primitive = f64> + Copy>(
        &self,
        q: &[D],
        u: &[D],
        udot: &[D],
        tau: &mut [D],
    ) {
        let mb = &self.multibody;
        if self.planar {
            mb.inverse_dynamics::<D, Planar>(q, u, udot, &[], tau);
        } else {
            mb.inverse_dynamics::<D, Spatial>(q, u, udot, &[], tau);
        }
    }

    /// [`Model::inverse_dynamics`] in the workspace `data`.
    pub fn inverse_dynamics_in<D: DualNum<Primitive = f64> + Copy>(
        &self,
        data: &mut ModelData<D>,
        (q, u, udot): (&[D], &[D], &[D]),
        tau: &mut [D],
    ) {
        let mb = &self.multibody;
        if self.planar {
            mb.inverse_dynamics_in(&mut data.planar, (q, u, udot), &[], tau);
        } else {
            mb.inverse_dynamics_in(&mut data.spatial, (q, u, udot), &[], tau);
        }
    }

    /// Forward dynamics of the skeleton: u̇ = M(q)⁻¹ (Q − h(q, u)).
    pub fn forward_dynamics<D: DualNum<Primitive = f64> + Copy>(
        &self,
        q: &[D],
        u: &[D],
        gen_force: &[D],
        udot: &mut [D],
    ) {
        let mb = &self.multibody;
        if self.planar {
            mb.forward_dynamics::<D, Planar>(q, u, gen_force, udot);
        } else {
            mb.forward_dynamics::<D, Spatial>(q, u, gen_force, udot);
        }
    }

    /// Kinetic plus potential energy of the skeleton.
    pub fn energy<D: DualNum<Primitive = f64> + Copy>(&self, q: &[D], u: &[D]) -> D {
        if self.planar {
            self.multibody.energy::<D, Planar>(q, u)
        } else {
            self.multibody.energy::<D, Spatial>(q, u)
        }
    }

    /// Mass matrix of the skeleton (row-major).
    pub fn mass_matrix<D: DualNum<Primitive = f64> + Copy>(&self, q: &[D]) -> Vec<D> {
        let zero = vec![D::zero(); q.len()];
        self.mass_matrix_at(&self.kinematics(q, &zero))
    }

    fn mass_matrix_at<D: DualNum<Primitive = f64> + Copy>(&self, k: &ModelKinematics<D>) -> Vec<D> {
        match k {
            ModelKinematics::Planar(k) => self.multibody.mass_matrix_from(k),
            ModelKinematics::Spatial(k) => self.multibody.mass_matrix_from(k),
        }
    }

    /// Path length, lengthening velocity and moment arms of every muscle at (q, u).
    pub fn muscle_paths<D: DualNum<Primitive = f64> + Copy>(
        &self,
        q: &[D],
        u: &[D],
    ) -> Vec<MusclePath<D>> {
        let k = self.kinematics(q, u);
        (0..self.muscles.len())
            .map(|i| self.muscle_path_at(&k, q, u, i))
            .collect()
    }

    /// Path length, lengthening velocity and moment arms of muscle `i` at (q, u).
    pub fn muscle_path<D: DualNum<Primitive = f64> + Copy>(
        &self,
        q: &[D],
        u: &[D],
        i: usize,
    ) -> MusclePath<D> {
        let only = Some(self.path_bodies[i].as_slice());
        let k = if self.planar {
            ModelKinematics::Planar(self.multibody.kinematics_of(q, u, only))
        } else {
            ModelKinematics::Spatial(self.multibody.kinematics_of(q, u, only))
        };
        self.muscle_path_at(&k, q, u, i)
    }

    /// [`Model::muscle_path`] in the workspace `data` (give the path back with
    /// [`ModelData::recycle`] to keep its vector).
    pub fn muscle_path_in<D: DualNum<Primitive = f64> + Copy>(
        &self,
        data: &mut ModelData<D>,
        q: &[D],
        u: &[D],
        i: usize,
    ) -> MusclePath<D> {
        let only = Some(self.path_bodies[i].as_slice());
        if self.planar {
            let d = &mut data.planar;
            self.multibody.kinematics_in(q, u, only, &mut d.kin);
            let arms = std::mem::take(&mut data.arms);
            let Data { kin, ends, .. } = d;
            self.straight_path_in(kin, ends, arms, i)
        } else {
            let kin = &mut data.spatial.kin;
            self.multibody.kinematics_in(q, u, only, kin);
            self.spatial_muscle_path(kin, q, u, i)
        }
    }

    /// Muscle `i`'s path from kinematics `k` of (q, u).
    pub fn muscle_path_at<D: DualNum<Primitive = f64> + Copy>(
        &self,
        k: &ModelKinematics<D>,
        q: &[D],
        u: &[D],
        i: usize,
    ) -> MusclePath<D> {
        match k {
            ModelKinematics::Planar(k) => self.straight_path(k, i),
            ModelKinematics::Spatial(k) => self.spatial_muscle_path(k, q, u, i),
        }
    }

    fn spatial_muscle_path<D: DualNum<Primitive = f64> + Copy>(
        &self,
        k: &Kinematics<D, Spatial>,
        q: &[D],
        u: &[D],
        i: usize,
    ) -> MusclePath<D> {
        let p = self.spatial_path(k, q, i);
        let arms = p.moment_arms(self.ndof());
        let velocity = arms
            .iter()
            .zip(u)
            .fold(D::zero(), |v, (r, &ui)| v + *r * ui);
        MusclePath {
            length: p.length,
            velocity,
            moment_arms: arms,
        }
    }

    /// Muscle `i`'s path nodes on the spatial algebra (any model).
    pub fn spatial_path<D: DualNum<Primitive = f64> + Copy>(
        &self,
        k: &Kinematics<D, Spatial>,
        q: &[D],
        i: usize,
    ) -> SpatialPath<D> {
        let m = &self.muscles[i];
        geometry::spatial_path(
            &self.multibody,
            k,
            &self.path_coordinates,
            &self.wrap_objects,
            &m.path,
            &m.wraps,
            q,
            self.wrapping,
        )
    }

    /// A path of straight segments between fixed points, on any algebra.
    fn straight_path<D: DualNum<Primitive = f64> + Copy, A: Algebra<D>>(
        &self,
        k: &Kinematics<D, A>,
        i: usize,
    ) -> MusclePath<D> {
        self.straight_path_in(k, &mut [Vec::new(), Vec::new()], Vec::new(), i)
    }

    /// [`Model::straight_path`] with the point Jacobians' buffers and the moment arms' vector
    /// given.
    fn straight_path_in<D: DualNum<Primitive = f64> + Copy, A: Algebra<D>>(
        &self,
        k: &Kinematics<D, A>,
        [ja, jb]: &mut [Vec<A::V>; 2],
        mut arms: Vec<D>,
        i: usize,
    ) -> MusclePath<D> {
        let n = self.ndof();
        let mb = &self.multibody;
        ja.clear();
        ja.resize(n, A::v([0.0; 3]));
        jb.clear();
        jb.resize(n, A::v([0.0; 3]));
        let mut length = D::zero();
        let mut velocity = D::zero();
        arms.clear();
        arms.resize(n, D::zero());
        for w in self.muscles[i].path.windows(2) {
            let (ba, bb) = (w[0].frame.body, w[1].frame.body);
            let (pa, va) = mb.point(k, ba, w[0].frame.pose.point(w[0].location));
            let (pb, vb) = mb.point(k, bb, w[1].frame.pose.point(w[1].location));
            let d = A::sub(pb, pa);
            let len = A::dot(d, d).sqrt();
            let e = A::scale(d, len.recip());
            length += len;
            velocity += A::dot(e, A::sub(vb, va));
            mb.point_jacobian(k, ba, pa, ja);
            mb.point_jacobian(k, bb, pb, jb);
            for j in 0..n {
                arms[j] += A::dot(e, A::sub(jb[j], ja[j]));
            }
        }
        MusclePath {
            length,
            velocity,
            moment_arms: arms,
        }
    }

    /// The part of u̇ that does not come from the muscles: −M⁻¹ h(q, u).
    pub fn bias_accelerations<D: DualNum<Primitive = f64> + Copy>(
        &self,
        q: &[D],
        u: &[D],
        out: &mut [D],
    ) {
        let k = self.kinematics(q, u);
        let h = match &k {
            ModelKinematics::Planar(k) => self.multibody.bias_from(k, u),
            ModelKinematics::Spatial(k) => self.multibody.bias_from(k, u),
        };
        let mut m = self.mass_matrix_at(&k);
        for (o, hi) in out.iter_mut().zip(&h) {
            *o = -*hi;
        }
        multibody::solve_in_place(&mut m, out, self.ndof());
    }

    /// The generalised force Q_i = −F_i ∂l_i/∂q of muscle `i` at activation `a`.
    pub fn muscle_generalized_force<D: DualNum<Primitive = f64> + Copy>(
        &self,
        q: &[D],
        u: &[D],
        a: D,
        i: usize,
        out: &mut [D],
    ) {
        let p = self.muscle_path(q, u, i);
        let f = self.muscles[i].params.state(a, p.length, p.velocity).force;
        for (o, r) in out.iter_mut().zip(&p.moment_arms) {
            *o = -(f * *r);
        }
    }

    /// The part of u̇ that muscle `i` causes at activation `a`: M⁻¹ Q_i. Summed over the muscles
    /// and added to [`Model::bias_accelerations`], it gives u̇ (u̇ is affine in the muscle
    /// forces), so that each piece touches only (q, u, a_i): the Hessian is partially separable.
    pub fn muscle_accelerations<D: DualNum<Primitive = f64> + Copy>(
        &self,
        q: &[D],
        u: &[D],
        a: D,
        i: usize,
        out: &mut [D],
    ) {
        let k = self.kinematics(q, u);
        let p = self.muscle_path_at(&k, q, u, i);
        let f = self.muscles[i].params.state(a, p.length, p.velocity).force;
        for (o, r) in out.iter_mut().zip(&p.moment_arms) {
            *o = -(f * *r);
        }
        let mut m = self.mass_matrix_at(&k);
        multibody::solve_in_place(&mut m, out, self.ndof());
    }

    /// Muscle states and the generalised forces Q_j = −Σ_i F_i ∂l_i/∂q_j they produce.
    pub fn muscle_forces<D: DualNum<Primitive = f64> + Copy>(
        &self,
        q: &[D],
        u: &[D],
        a: &[D],
        gen_force: &mut [D],
    ) -> Vec<MuscleState<D>> {
        let paths = self.muscle_paths(q, u);
        gen_force.iter_mut().for_each(|g| *g = D::zero());
        self.muscles
            .iter()
            .zip(paths.iter())
            .zip(a)
            .map(|((m, p), &ai)| {
                let s = m.params.state(ai, p.length, p.velocity);
                for (g, r) in gen_force.iter_mut().zip(&p.moment_arms) {
                    *g -= s.force * *r;
                }
                s
            })
            .collect()
    }

    /// Forces that the muscles exert on the bodies: (body, world force) at every path node on
    /// a body, for muscle forces `forces` (N, tension positive). Each straight piece pulls its
    /// two ends towards each other (a wrap object's body takes the pull at its tangent
    /// points).
    pub fn muscle_point_forces<D: DualNum<Primitive = f64> + Copy>(
        &self,
        k: &ModelKinematics<D>,
        q: &[D],
        forces: &[D],
    ) -> Vec<(usize, [D; 3])> {
        let mut out = Vec::new();
        for (i, &f) in forces.iter().enumerate() {
            let mut push = |a: Option<usize>, b: Option<usize>, e: [D; 3]| {
                let e = e.map(|c| c * f);
                if let Some(a) = a {
                    out.push((a, e));
                }
                if let Some(b) = b {
                    out.push((b, e.map(|c| -c)));
                }
            };
            match k {
                ModelKinematics::Planar(k) => {
                    for w in self.muscles[i].path.windows(2) {
                        let (ba, bb) = (w[0].frame.body, w[1].frame.body);
                        let pa =
                            self.multibody
                                .position(k, ba, w[0].frame.pose.point(w[0].location));
                        let pb =
                            self.multibody
                                .position(k, bb, w[1].frame.pose.point(w[1].location));
                        let d = [pb[0] - pa[0], pb[1] - pa[1]];
                        let len = (d[0] * d[0] + d[1] * d[1]).sqrt();
                        push(ba, bb, [d[0] / len, d[1] / len, D::zero()]);
                    }
                }
                ModelKinematics::Spatial(k) => {
                    let p = self.spatial_path(k, q, i);
                    for (a, b, e) in p.pieces() {
                        push(a.body, b.body, e);
                    }
                }
            }
        }
        out
    }

    /// Joint reaction forces (world axes, N) at every body's joint, from the forward
    /// dynamics of (q, u, a): the force the parent exerts on the body, with the muscle forces
    /// acting on the bodies along their paths (so a muscle that crosses a joint presses it).
    pub fn joint_reactions<D: DualNum<Primitive = f64> + Copy>(
        &self,
        q: &[D],
        u: &[D],
        a: &[D],
    ) -> Vec<[D; 3]> {
        let mut gf = vec![D::zero(); self.ndof()];
        let states = self.muscle_forces(q, u, a, &mut gf);
        let mut udot = vec![D::zero(); self.ndof()];
        self.forward_dynamics(q, u, &gf, &mut udot);
        let f: Vec<D> = states.iter().map(|s| s.force).collect();
        self.joint_reactions_at(q, u, &udot, &f)
    }

    /// Joint reaction forces at (q, u) from accelerations and muscle forces already at hand
    /// (see [`Model::joint_reactions`]).
    pub fn joint_reactions_at<D: DualNum<Primitive = f64> + Copy>(
        &self,
        q: &[D],
        u: &[D],
        udot: &[D],
        forces: &[D],
    ) -> Vec<[D; 3]> {
        let k = self.kinematics(q, u);
        let ext = self.muscle_point_forces(&k, q, forces);
        let mb = &self.multibody;
        match &k {
            ModelKinematics::Planar(k) => {
                let ext: Vec<(usize, [D; 2])> =
                    ext.iter().map(|(b, f)| (*b, [f[0], f[1]])).collect();
                mb.joint_reactions(k, u, udot, &ext)
                    .into_iter()
                    .map(|r| [r[0], r[1], D::zero()])
                    .collect()
            }
            ModelKinematics::Spatial(k) => mb.joint_reactions(k, u, udot, &ext),
        }
    }

    /// Body weight (N): total mass times |g|.
    pub fn body_weight(&self) -> f64 {
        let m: f64 = self.multibody.bodies.iter().map(|b| b.mass).sum();
        let g = self.multibody.gravity;
        m * (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt()
    }

    /// u̇ for coordinates q, speeds u and activations a.
    pub fn accelerations<D: DualNum<Primitive = f64> + Copy>(
        &self,
        q: &[D],
        u: &[D],
        a: &[D],
        udot: &mut [D],
    ) {
        let mut gf = vec![D::zero(); self.ndof()];
        self.muscle_forces(q, u, a, &mut gf);
        self.forward_dynamics(q, u, &gf, udot);
    }

    /// ∂u̇/∂a of [`Model::accelerations`] (ndof rows, one column per muscle) at f64 arguments,
    /// without duals through the muscle paths: the forward dynamics is linear in the muscles'
    /// generalised forces Q, so ∂u̇/∂a_i = (∂u̇/∂Q) ∂Q_i/∂a_i, with ∂Q_i/∂a_i from the
    /// closed-form muscle Jacobian and ∂u̇/∂Q from dual passes of the skeleton alone
    /// ([`force_map`]). None for models beyond the closed forms' size.
    pub fn activation_jacobian(
        &self,
        ws: &mut super::workspace::Workspace,
        q: &[f64],
        u: &[f64],
        a: &[f64],
    ) -> Option<Vec<Vec<f64>>> {
        let n = self.ndof();
        let mut gf = vec![0.0; n];
        let mut b = vec![vec![0.0; a.len()]; n];
        for (i, &ai) in a.iter().enumerate() {
            let (value, d) = self.muscle_force_jacobian(ws, q, u, ai, i)?;
            for j in 0..n {
                gf[j] += value[j];
                b[j][i] = d[j * (2 * n + 1) + 2 * n];
            }
        }
        let (qc, uc): (Vec<_>, Vec<_>) = (0..n)
            .map(|j| {
                (
                    num_dual::DualSVec64::from_re(q[j]),
                    num_dual::DualSVec64::from_re(u[j]),
                )
            })
            .unzip();
        let map = force_map(&gf, |t| {
            let mut udot = vec![num_dual::DualSVec64::from_re(0.0); n];
            self.forward_dynamics(&qc, &uc, t, &mut udot);
            Some(udot)
        })?;
        Some(compose(&map, &b))
    }
}

/// Directions of one [`force_map`] pass.
const FORCE_MAP_WIDTH: usize = 8;

/// ∂u̇/∂τ (rows u̇, columns τ) of a forward dynamics `fd` at the generalised forces `tau`, from
/// dual passes of [`FORCE_MAP_WIDTH`] seeded forces each (`fd` holds q and u constant). None
/// when `fd` fails.
pub fn force_map(
    tau: &[f64],
    fd: impl Fn(
        &[num_dual::DualSVec64<FORCE_MAP_WIDTH>],
    ) -> Option<Vec<num_dual::DualSVec64<FORCE_MAP_WIDTH>>>,
) -> Option<Vec<Vec<f64>>> {
    type D = num_dual::DualSVec64<FORCE_MAP_WIDTH>;
    let n = tau.len();
    let mut map: Vec<Vec<f64>> = Vec::new();
    let cols: Vec<usize> = (0..n).collect();
    for chunk in cols.chunks(FORCE_MAP_WIDTH) {
        let t: Vec<D> = (0..n)
            .map(|c| match chunk.iter().position(|&k| k == c) {
                Some(k) => D::from_re(tau[c]).derivative(k),
                None => D::from_re(tau[c]),
            })
            .collect();
        let out = fd(&t)?;
        map.resize_with(out.len(), || vec![0.0; n]);
        for (row, o) in map.iter_mut().zip(&out) {
            let eps = o
                .eps
                .unwrap_generic(nalgebra::Const::<FORCE_MAP_WIDTH>, nalgebra::U1);
            for (k, &c) in chunk.iter().enumerate() {
                row[c] = eps[k];
            }
        }
    }
    Some(map)
}

/// The product of `a` (r × n) and `b` (n × m), as rows.
pub fn compose(a: &[Vec<f64>], b: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let m = b.first().map_or(0, Vec::len);
    a.iter()
        .map(|row| {
            (0..m)
                .map(|i| row.iter().zip(b).map(|(x, bk)| x * bk[i]).sum())
                .collect()
        })
        .collect()
}
