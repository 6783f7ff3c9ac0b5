//! The phase-model seam: what a phase's model gives everything downstream (the transcription,
//! the simulator, the inverse path, the report) without asking which model it is.
//!
//! A model phase's states are the coordinates q, their speeds `u_<q>` (or the model's own
//! speed names) and one activation `a_<muscle>` per muscle; its controls start with one
//! excitation `e_<muscle>` per muscle. [`PhaseModel::accelerations`] is the forward dynamics
//! u̇(q, u, a, controls) on any dual number, whatever the transcription solved (explicit or
//! implicit dynamics, open or closed chain).

use crate::biomech::shoulder::ocp::ShoulderOcp;
use crate::biomech::Model;
use num_dual::DualNum;
use std::sync::Arc;

/// The model a phase's dynamics come from.
#[derive(Debug, Clone)]
pub enum PhaseModel {
    /// A tree model with muscles on paths (the planar squat and its kind).
    Musculoskeletal(Arc<Model>),
    /// The DAS3 shoulder with its closed scapulothoracic chain, in its OCP settings. Its
    /// controls after the excitations: `udot_<q>`, the chain forces `F_TS`, `F_AI`,
    /// `F_conoid`, then the reserves `r_<q>` (when the reserve moment is positive).
    Shoulder(Arc<ShoulderOcp>),
}

impl PhaseModel {
    /// Number of coordinates.
    pub fn ndof(&self) -> usize {
        match self {
            PhaseModel::Musculoskeletal(m) => m.ndof(),
            PhaseModel::Shoulder(s) => s.ndof(),
        }
    }

    /// Number of muscles (of activation states and excitation controls).
    pub fn num_muscles(&self) -> usize {
        match self {
            PhaseModel::Musculoskeletal(m) => m.muscles.len(),
            PhaseModel::Shoulder(s) => s.model.elements.len(),
        }
    }

    /// The coordinate names, in state order.
    pub fn coordinate_names(&self) -> Vec<&str> {
        match self {
            PhaseModel::Musculoskeletal(m) => {
                m.coordinates.iter().map(|c| c.name.as_str()).collect()
            }
            PhaseModel::Shoulder(s) => s
                .model
                .coordinates
                .iter()
                .map(|c| c.name.as_str())
                .collect(),
        }
    }

    /// The muscle names, in state order.
    pub fn muscle_names(&self) -> Vec<&str> {
        match self {
            PhaseModel::Musculoskeletal(m) => m.muscles.iter().map(|c| c.name.as_str()).collect(),
            PhaseModel::Shoulder(s) => s.model.elements.iter().map(|c| c.name.as_str()).collect(),
        }
    }

    /// Body weight (N).
    pub fn body_weight(&self) -> f64 {
        match self {
            PhaseModel::Musculoskeletal(m) => m.body_weight(),
            PhaseModel::Shoulder(s) => s.body_mass_kg * crate::biomech::shoulder::ocp::GRAVITY,
        }
    }

    /// The tree model, when the phase has one.
    pub fn musculoskeletal(&self) -> Option<&Arc<Model>> {
        match self {
            PhaseModel::Musculoskeletal(m) => Some(m),
            PhaseModel::Shoulder(_) => None,
        }
    }

    /// The closed-chain shoulder, when the phase has it.
    pub fn shoulder(&self) -> Option<&Arc<ShoulderOcp>> {
        match self {
            PhaseModel::Shoulder(s) => Some(s),
            PhaseModel::Musculoskeletal(_) => None,
        }
    }

    /// Forward dynamics: u̇ (`out`, ndof values) from the phase slots (states, then controls
    /// from slot `nx`). The shoulder's closed chain is held rigid by its constraint forces
    /// (not the `F_*` controls, which the dynamics recompute); its reserves `r_<q>` act. Not
    /// finite where the constrained mass matrix is singular.
    pub fn accelerations<D: DualNum<Primitive = f64> + Copy>(
        &self,
        slots: &[D],
        nx: usize,
        out: &mut [D],
    ) {
        let (nd, nm) = (self.ndof(), self.num_muscles());
        let (q, u, a) = (
            &slots[..nd],
            &slots[nd..2 * nd],
            &slots[2 * nd..2 * nd + nm],
        );
        match self {
            PhaseModel::Musculoskeletal(m) => m.accelerations(q, u, a, out),
            PhaseModel::Shoulder(s) => {
                let (_, _, reserve) = s.control_slots(nx);
                match s.accelerations(q, u, a, &slots[reserve]) {
                    Some((udot, _)) => out[..nd].copy_from_slice(&udot),
                    None => out[..nd].iter_mut().for_each(|o| *o = D::from(f64::NAN)),
                }
            }
        }
    }

    /// ȧ of muscle `i` at excitation `e` and activation `a`.
    pub fn activation_derivative<D: DualNum<Primitive = f64> + Copy>(
        &self,
        i: usize,
        e: D,
        a: D,
    ) -> D {
        match self {
            PhaseModel::Musculoskeletal(m) => m.activation.derivative(e, a),
            PhaseModel::Shoulder(s) => s.model.elements[i].activation_rate(e, a),
        }
    }
}
