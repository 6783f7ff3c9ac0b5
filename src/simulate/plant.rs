//! What IFDOC needs of a model, for every [`PhaseModel`]: the activations reachable over a
//! control step, the load sharing that gives wanted accelerations, the excitations that reach
//! target activations, and the model's own ODE under held excitations.
//!
//! - A tree model: inverse dynamics, then the muscles' load sharing within the reachable
//!   activations ([`inverse::load_sharing`]).
//! - The closed-chain shoulder: the wanted accelerations made consistent with the rigid chain
//!   (least-squares projection), then the shoulder's load sharing of the inverse path
//!   ([`crate::inverse::shoulder::share_state`]: elements, chain forces ≥ 0, GH stability),
//!   and the rigid chain's forward dynamics ([`ShoulderOcp::accelerations`]).

use super::{integrate, Options, SimError, System, Trajectory};
use crate::biomech::shoulder::ocp::ShoulderOcp;
use crate::inverse::shoulder::{
    activation_after, excitation_for, share_state, ShoulderInverseSpec,
};
use crate::inverse::{self, Criterion};
use crate::problem::PhaseModel;
use num_dual::DualNum;

/// The load sharing at one state: target activations and the largest residual moment (N·m).
pub struct Shared {
    /// Target activations.
    pub activations: Vec<f64>,
    /// Largest residual moment (what the muscles could not deliver).
    pub worst_residual: f64,
}

/// The IFDOC plant of a phase model.
pub struct Plant<'a> {
    model: &'a PhaseModel,
    criterion: Criterion,
    substeps: usize,
    shoulder: Option<ShoulderInverseSpec>,
}

impl<'a> Plant<'a> {
    /// The plant of `model` with the load-sharing `criterion` and activation-map `substeps`.
    pub fn new(model: &'a PhaseModel, criterion: Criterion, substeps: usize) -> Plant<'a> {
        let shoulder = model.shoulder().map(|s| ShoulderInverseSpec {
            criterion,
            passive_muscle_forces: s.passive,
            ..ShoulderInverseSpec::defaults("<phase model>".into())
        });
        Plant {
            model,
            criterion,
            substeps,
            shoulder,
        }
    }

    /// Number of coordinates and of muscles.
    pub fn dims(&self) -> (usize, usize) {
        (self.model.ndof(), self.model.num_muscles())
    }

    /// The activations reachable over `h` from `a`: (at zero excitation, at full excitation).
    pub fn reachable(&self, a: &[f64], h: f64) -> (Vec<f64>, Vec<f64>) {
        match self.model {
            PhaseModel::Musculoskeletal { model: m, .. } => a
                .iter()
                .map(|&v| {
                    (
                        inverse::activation_step(m, v, 0.0, h, self.substeps),
                        inverse::activation_step(m, v, 1.0, h, self.substeps),
                    )
                })
                .unzip(),
            PhaseModel::Shoulder(s) => a
                .iter()
                .zip(&s.model.elements)
                .map(|(&v, e)| {
                    (
                        activation_after(e.tau, v, 0.0, h),
                        activation_after(e.tau, v, 1.0, h),
                    )
                })
                .unzip(),
        }
    }

    /// The excitations held over `h` that take `a` to `target`.
    pub fn excitations(&self, a: &[f64], target: &[f64], h: f64) -> Vec<f64> {
        match self.model {
            PhaseModel::Musculoskeletal { model: m, .. } => (0..a.len())
                .map(|i| inverse::invert_activation(m, a[i], target[i], h, self.substeps))
                .collect(),
            PhaseModel::Shoulder(s) => (0..a.len())
                .map(|i| excitation_for(s.model.elements[i].tau, a[i], target[i], h))
                .collect(),
        }
    }

    /// The activations within [lo, hi] that give the accelerations `want` at (q, u).
    pub fn share(
        &self,
        t: f64,
        (q, u, want): (&[f64], &[f64], &[f64]),
        lo: &[f64],
        hi: &[f64],
    ) -> Result<Shared, SimError> {
        let worst = |r: &[f64]| r.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        match self.model {
            PhaseModel::Musculoskeletal { model: m, .. } => {
                let mut moments = vec![0.0; m.ndof()];
                m.inverse_dynamics(q, u, want, &mut moments);
                let (b, ac, pc) = inverse::muscle_terms(m, q, u);
                let (a, r) =
                    inverse::load_sharing(m, &b, &ac, &pc, &moments, lo, hi, self.criterion, 1e3)
                        .map_err(|e| SimError::Input(format!("load sharing at t = {t}: {e}")))?;
                Ok(Shared {
                    worst_residual: worst(&r),
                    activations: a,
                })
            }
            PhaseModel::Shoulder(s) => {
                let spec = self.shoulder.as_ref().expect("a shoulder plant");
                let udot = s.model.chain_consistent(q, u, want);
                let f = share_state(&s.model, spec, t, q, u, &udot, (lo, hi))
                    .map_err(|e| SimError::Input(format!("load sharing at t = {t}: {e}")))?;
                Ok(Shared {
                    worst_residual: worst(&f.residuals),
                    activations: f.a,
                })
            }
        }
    }

    /// The model's ODE from `x` at `t` to `t1` under the excitations `e`.
    pub fn step(
        &self,
        t: f64,
        x: &[f64],
        e: &[f64],
        t1: f64,
        o: &Options,
    ) -> Result<Trajectory, SimError> {
        match self.model {
            PhaseModel::Musculoskeletal { model: m, .. } => {
                integrate(&super::model::ModelSystem { model: m, e }, t, x, &[t1], o)
            }
            PhaseModel::Shoulder(s) => integrate(&ShoulderSystem { model: s, e }, t, x, &[t1], o),
        }
    }
}

/// The shoulder's ODE under held excitations: q̇ = u, u̇ from the rigid chain's forward
/// dynamics (no reserves), ȧ from each element's activation dynamics.
pub struct ShoulderSystem<'a> {
    /// The shoulder in its OCP settings.
    pub model: &'a ShoulderOcp,
    /// Excitations.
    pub e: &'a [f64],
}

impl System for ShoulderSystem<'_> {
    fn dim(&self) -> usize {
        2 * self.model.ndof() + self.model.model.elements.len()
    }
    fn rhs<D: DualNum<Primitive = f64> + Copy>(&self, _t: f64, x: &[D], out: &mut [D]) {
        let n = self.model.ndof();
        let ne = self.model.model.elements.len();
        let (q, u, a) = (&x[..n], &x[n..2 * n], &x[2 * n..2 * n + ne]);
        out[..n].copy_from_slice(u);
        match self.model.accelerations(q, u, a, &[]) {
            Some((udot, _)) => out[n..2 * n].copy_from_slice(&udot),
            None => out[n..2 * n]
                .iter_mut()
                .for_each(|o| *o = D::from(f64::NAN)),
        }
        for (i, el) in self.model.model.elements.iter().enumerate() {
            out[2 * n + i] = el.activation_rate(D::from(self.e[i]), a[i]);
        }
    }
    fn pattern(&self) -> Vec<(usize, usize)> {
        let n = self.model.ndof();
        let ne = self.model.model.elements.len();
        let dim = 2 * n + ne;
        let mut p: Vec<(usize, usize)> = (0..n).map(|j| (j, n + j)).collect();
        for r in n..2 * n {
            p.extend((0..dim).map(|c| (r, c)));
        }
        p.extend((0..ne).map(|i| (2 * n + i, 2 * n + i)));
        p
    }
}
