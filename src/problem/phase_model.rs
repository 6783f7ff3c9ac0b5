//! The phase-model seam: what a phase's model gives everything downstream (the transcription,
//! the simulator, the inverse path, the report) without asking which model it is.
//!
//! A model phase's states are the coordinates q, their speeds `u_<q>` (or the model's own
//! speed names) and, with activation dynamics, one activation `a_<muscle>` per muscle; its
//! controls start with one excitation `e_<muscle>` per muscle. Without activation dynamics
//! (a tree model with `activation_dynamics: false`) the excitations are the activations.
//! Where muscle i's activation lives is [`PhaseModel::activation`]; every reader of
//! activations goes through it. [`PhaseModel::accelerations`] is the forward dynamics
//! u̇(q, u, a, controls) on any dual number, whatever the transcription solved (explicit or
//! implicit dynamics, open or closed chain).

use crate::biomech::shoulder::ocp::ShoulderOcp;
use crate::biomech::Model;
use num_dual::DualNum;
use std::ops::Range;
use std::sync::Arc;

/// Where a muscle's activation lives among a model phase's variables.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ActivationVar {
    /// The state `a_<muscle>` of this index, with activation dynamics ȧ = f(e, a).
    State(usize),
    /// The excitation control `e_<muscle>` of this index: no activation dynamics, a = e.
    Control(usize),
}

impl ActivationVar {
    /// The phase slot (states first, controls from slot `nx`).
    pub fn slot(self, nx: usize) -> usize {
        match self {
            ActivationVar::State(s) => s,
            ActivationVar::Control(c) => nx + c,
        }
    }

    /// Its column among a solution's state and control columns.
    pub fn column<'v, T>(self, states: &'v [T], controls: &'v [T]) -> &'v T {
        match self {
            ActivationVar::State(s) => &states[s],
            ActivationVar::Control(c) => &controls[c],
        }
    }
}

/// The model a phase's dynamics come from.
#[derive(Debug, Clone)]
pub enum PhaseModel {
    /// A tree model with muscles on paths (the planar squat and its kind).
    Musculoskeletal {
        /// The model.
        model: Arc<Model>,
        /// Whether its muscles have activation states (else a = e).
        activation_dynamics: bool,
    },
    /// The DAS3 shoulder with its closed scapulothoracic chain, in its OCP settings. Its
    /// controls after the excitations: `udot_<q>`, the chain forces `F_TS`, `F_AI`,
    /// `F_conoid`, then the reserves `r_<q>` (when the reserve moment is positive).
    Shoulder(Arc<ShoulderOcp>),
}

impl PhaseModel {
    /// Number of coordinates.
    pub fn ndof(&self) -> usize {
        match self {
            PhaseModel::Musculoskeletal { model: m, .. } => m.ndof(),
            PhaseModel::Shoulder(s) => s.ndof(),
        }
    }

    /// Number of muscles (of excitation controls, and of activation states when the phase has
    /// activation dynamics).
    pub fn num_muscles(&self) -> usize {
        match self {
            PhaseModel::Musculoskeletal { model: m, .. } => m.muscles.len(),
            PhaseModel::Shoulder(s) => s.model.elements.len(),
        }
    }

    /// The coordinate names, in state order.
    pub fn coordinate_names(&self) -> Vec<&str> {
        match self {
            PhaseModel::Musculoskeletal { model: m, .. } => {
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
            PhaseModel::Musculoskeletal { model: m, .. } => {
                m.muscles.iter().map(|c| c.name.as_str()).collect()
            }
            PhaseModel::Shoulder(s) => s.model.elements.iter().map(|c| c.name.as_str()).collect(),
        }
    }

    /// Body weight (N).
    pub fn body_weight(&self) -> f64 {
        match self {
            PhaseModel::Musculoskeletal { model: m, .. } => m.body_weight(),
            PhaseModel::Shoulder(s) => s.body_mass_kg * crate::biomech::shoulder::ocp::GRAVITY,
        }
    }

    /// The tree model, when the phase has one.
    pub fn musculoskeletal(&self) -> Option<&Arc<Model>> {
        match self {
            PhaseModel::Musculoskeletal { model: m, .. } => Some(m),
            PhaseModel::Shoulder(_) => None,
        }
    }

    /// The closed-chain shoulder, when the phase has it.
    pub fn shoulder(&self) -> Option<&Arc<ShoulderOcp>> {
        match self {
            PhaseModel::Shoulder(s) => Some(s),
            PhaseModel::Musculoskeletal { .. } => None,
        }
    }

    /// Whether the muscles have activation states `a_<muscle>` with their dynamics (the
    /// shoulder's always do).
    pub fn has_activation_dynamics(&self) -> bool {
        match self {
            PhaseModel::Musculoskeletal {
                activation_dynamics,
                ..
            } => *activation_dynamics,
            PhaseModel::Shoulder(_) => true,
        }
    }

    /// The model drawn at coordinates `q` (the report's animation).
    pub fn figure(&self, q: &[f64]) -> crate::biomech::figure::Figure {
        match self {
            PhaseModel::Musculoskeletal { model: m, .. } => m.figure(q),
            PhaseModel::Shoulder(s) => s.model.figure(q),
        }
    }

    /// What is drawn still behind the figure: the floor (y = 0) for a tree model, the thorax
    /// ellipsoid for the shoulder. `figure` is one posture, to size the floor by.
    pub fn scenery(&self, figure: &crate::biomech::figure::Figure) -> Vec<Vec<[f64; 3]>> {
        match self {
            PhaseModel::Musculoskeletal { .. } => {
                let xs = figure
                    .bones
                    .iter()
                    .flatten()
                    .chain(figure.muscles.iter().flatten());
                let (lo, hi) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                    (lo.min(p[0]), hi.max(p[0]))
                });
                if lo.is_finite() {
                    vec![vec![[lo - 0.3, 0.0, 0.0], [hi + 0.3, 0.0, 0.0]]]
                } else {
                    Vec::new()
                }
            }
            PhaseModel::Shoulder(s) => s.model.ellipsoid_outline(),
        }
    }

    /// Whether the model moves in the x–y plane only (then the sagittal view shows it all).
    pub fn is_planar(&self) -> bool {
        match self {
            PhaseModel::Musculoskeletal { model: m, .. } => m.multibody.is_planar(),
            PhaseModel::Shoulder(_) => false,
        }
    }

    /// Number of states: q, u, and the activations when they are states.
    pub fn num_states(&self) -> usize {
        let activations = if self.has_activation_dynamics() {
            self.num_muscles()
        } else {
            0
        };
        2 * self.ndof() + activations
    }

    /// Where muscle `i`'s activation lives: its state `a_<muscle>` (after q and u), or, without
    /// activation dynamics, its excitation control `e_<muscle>` (the first controls).
    pub fn activation(&self, i: usize) -> ActivationVar {
        if self.has_activation_dynamics() {
            ActivationVar::State(2 * self.ndof() + i)
        } else {
            ActivationVar::Control(i)
        }
    }

    /// The phase slots of all activations, in muscle order (contiguous), for a phase whose
    /// states take `nx` slots.
    pub fn activation_slots(&self, nx: usize) -> Range<usize> {
        let first = self.activation(0).slot(nx);
        first..first + self.num_muscles()
    }

    /// The coordinates, speeds and activations among a phase's slots.
    fn split<'s, T>(&self, slots: &'s [T], nx: usize) -> (&'s [T], &'s [T], &'s [T]) {
        let nd = self.ndof();
        (
            &slots[..nd],
            &slots[nd..2 * nd],
            &slots[self.activation_slots(nx)],
        )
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
        let nd = self.ndof();
        let (q, u, a) = self.split(slots, nx);
        match self {
            PhaseModel::Musculoskeletal { model: m, .. } => m.accelerations(q, u, a, out),
            PhaseModel::Shoulder(s) => {
                let (_, _, reserve) = s.control_slots(nx);
                match s.accelerations(q, u, a, &slots[reserve]) {
                    Some((udot, _)) => out[..nd].copy_from_slice(&udot),
                    None => out[..nd].iter_mut().for_each(|o| *o = D::from(f64::NAN)),
                }
            }
        }
    }

    /// ∂u̇/∂a of [`PhaseModel::accelerations`] at f64 phase slots (ndof rows, one column per
    /// muscle), from the model's closed forms (the activations enter the forward dynamics only
    /// through the muscles' generalised forces, and linearly there): what a simulator's
    /// Jacobian needs without dual passes through every muscle path per activation. None
    /// where the model has no closed form; then differentiate `accelerations` itself.
    pub fn activation_jacobian(&self, slots: &[f64], nx: usize) -> Option<Vec<Vec<f64>>> {
        let (q, u, a) = self.split(slots, nx);
        match self {
            PhaseModel::Musculoskeletal { model: m, .. } => m.activation_jacobian(
                &mut crate::biomech::workspace::Workspace::default(),
                q,
                u,
                a,
            ),
            PhaseModel::Shoulder(s) => {
                let (_, _, reserve) = s.control_slots(nx);
                s.activation_jacobian(q, u, a, &slots[reserve])
            }
        }
    }

    /// ȧ of muscle `i` at excitation `e` and activation `a` (for phases with activation
    /// dynamics).
    pub fn activation_derivative<D: DualNum<Primitive = f64> + Copy>(
        &self,
        i: usize,
        e: D,
        a: D,
    ) -> D {
        match self {
            PhaseModel::Musculoskeletal { model: m, .. } => m.activation.derivative(e, a),
            PhaseModel::Shoulder(s) => s.model.elements[i].activation_rate(e, a),
        }
    }
}
