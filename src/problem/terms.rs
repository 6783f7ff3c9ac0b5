//! The per-point terms a phase model contributes to the transcription, and the rows they go
//! into: the transcription asks the phase's [`PhaseModel`] for [`TermBlock`]s and evaluates
//! [`ModelTerm`]s on slot values, without knowing which model it is.
//!
//! A term reads ranges of the phase slots (states, then controls from slot `nx`, parameters,
//! t) and writes a fixed number of outputs. It says which slots it reads and which slot pairs
//! it couples nonlinearly (the Hessian's structure comes from that, never from a numerical
//! probe), evaluates on any dual number, and may give its exact derivatives in closed form
//! (the shoulder's muscle term does).

use super::outputs::ModelExpression;
use super::phase_model::PhaseModel;
use crate::biomech::shoulder::ocp::ShoulderOcp;
use crate::biomech::{Model, Workspace};
use num_dual::DualNum;
use std::ops::Range;
use std::sync::Arc;

/// One term of a model's dynamics or constraints at a point.
#[derive(Debug, Clone)]
pub enum ModelTerm {
    /// −M⁻¹h: the tree's accelerations without muscles (ndof outputs).
    AccelBias {
        /// The model.
        model: Arc<Model>,
        /// Coordinate slots.
        q: Range<usize>,
        /// Speed slots.
        u: Range<usize>,
    },
    /// M⁻¹Q_i: the accelerations muscle `muscle` causes (ndof outputs), from q, u, a_i (a
    /// state, or the excitation control without activation dynamics).
    AccelMuscle {
        /// The model.
        model: Arc<Model>,
        /// Muscle index.
        muscle: usize,
        /// Coordinate slots.
        q: Range<usize>,
        /// Speed slots.
        u: Range<usize>,
        /// Activation slot.
        a: usize,
    },
    /// Inverse dynamics M(q)u̇ + h(q, u) (ndof outputs).
    InverseDynamics {
        /// The model.
        model: Arc<Model>,
        /// Coordinate slots.
        q: Range<usize>,
        /// Speed slots.
        u: Range<usize>,
        /// Acceleration slots.
        udot: Range<usize>,
    },
    /// The generalised force Q_i of muscle `muscle` (ndof outputs), from q, u, a_i.
    MuscleForce {
        /// The model.
        model: Arc<Model>,
        /// Muscle index.
        muscle: usize,
        /// Coordinate slots.
        q: Range<usize>,
        /// Speed slots.
        u: Range<usize>,
        /// Activation slot.
        a: usize,
    },
    /// ȧ of one muscle from its a and e slots (one output).
    Activation {
        /// The model.
        model: PhaseModel,
        /// Muscle index.
        muscle: usize,
        /// Activation slot.
        a: usize,
        /// Excitation slot.
        e: usize,
    },
    /// The closed chain's skeleton M(q)u̇ + h − τ_passive − R_max r (ndof outputs), then the
    /// GH force rows' g + Bᵀ R_sᵀ S (3 more, when the model has them: see
    /// [`crate::biomech::shoulder::gh`]).
    ChainSkeleton {
        /// The model.
        model: Arc<ShoulderOcp>,
        /// Coordinate slots.
        q: Range<usize>,
        /// Speed slots.
        u: Range<usize>,
        /// Acceleration slots.
        udot: Range<usize>,
        /// Reserve slots.
        reserve: Range<usize>,
        /// GH force slots (`GH_n`, `GH_ap`, `GH_si`; empty without GH rows).
        gh: Range<usize>,
    },
    /// The chain forces' generalised forces −W(q)λ (ndof outputs).
    ChainForce {
        /// The model.
        model: Arc<ShoulderOcp>,
        /// Coordinate slots.
        q: Range<usize>,
        /// Chain force slots.
        lambda: Range<usize>,
    },
    /// Σ_i ∇l_i F_i = −Σ_i Q_i over all muscle elements (ndof outputs), then the GH rows'
    /// Σ_i ∂l_i/∂δ F_i (when the model has them), with closed-form first and second
    /// derivatives.
    ChainMuscles {
        /// The model.
        model: Arc<ShoulderOcp>,
        /// Coordinate slots.
        q: Range<usize>,
        /// Speed slots.
        u: Range<usize>,
        /// Activation slots.
        a: Range<usize>,
    },
    /// The closed-chain residuals φ(q) (3 outputs).
    Chain {
        /// The model.
        model: Arc<ShoulderOcp>,
        /// Coordinate slots.
        q: Range<usize>,
    },
    /// A phase expression that reads model outputs (one output).
    Expression(Arc<ModelExpression>),
}

/// Where a block's outputs go.
#[derive(Debug, Clone, PartialEq)]
pub enum BlockRows {
    /// New equality rows, one per label (`"{phase}: {label} at point {p}"`).
    New(Vec<String>),
    /// The speed defects whose dynamics are the model's explicit accelerations; the outputs
    /// are u̇, scaled by the interval's time factor like every other dynamics.
    SpeedDefects,
}

/// Terms whose weighted sum fills some rows at a collocation point.
#[derive(Debug, Clone)]
pub struct TermBlock {
    /// The rows.
    pub rows: BlockRows,
    /// (term, weight).
    pub terms: Vec<(ModelTerm, f64)>,
    /// Whether the terms read only the states (a posture constraint, such as a closed chain):
    /// such a block holds at every point where the states exist, not only where controls do.
    pub posture: bool,
}

impl PhaseModel {
    /// The blocks the model adds at every collocation point of its phase, whose states take
    /// `nx` slots (controls follow); `implicit`: the speeds' dynamics are acceleration
    /// controls with residual rows (else explicit accelerations in the speed defects).
    pub fn point_blocks(&self, nx: usize, implicit: bool) -> Vec<TermBlock> {
        let nd = self.ndof();
        let (q, u) = (0..nd, nd..2 * nd);
        let residual_labels = || -> Vec<String> {
            self.coordinate_names()
                .iter()
                .map(|c| format!("dynamics residual {c}"))
                .collect()
        };
        match self {
            PhaseModel::Musculoskeletal { model: m, .. } => {
                let nm = m.muscles.len();
                let muscle_terms = (0..nm).map(|muscle| (muscle, self.activation(muscle).slot(nx)));
                if implicit {
                    let first_udot = nx + nm;
                    let mut terms = vec![(
                        ModelTerm::InverseDynamics {
                            model: m.clone(),
                            q: q.clone(),
                            u: u.clone(),
                            udot: first_udot..first_udot + nd,
                        },
                        1.0,
                    )];
                    terms.extend(muscle_terms.map(|(muscle, a)| {
                        let model = m.clone();
                        let (q, u) = (q.clone(), u.clone());
                        (
                            ModelTerm::MuscleForce {
                                model,
                                muscle,
                                q,
                                u,
                                a,
                            },
                            -1.0,
                        )
                    }));
                    vec![TermBlock {
                        rows: BlockRows::New(residual_labels()),
                        terms,
                        posture: false,
                    }]
                } else {
                    let bias = ModelTerm::AccelBias {
                        model: m.clone(),
                        q: q.clone(),
                        u: u.clone(),
                    };
                    let mut terms = vec![(bias, -1.0)];
                    terms.extend(muscle_terms.map(|(muscle, a)| {
                        let model = m.clone();
                        let (q, u) = (q.clone(), u.clone());
                        (
                            ModelTerm::AccelMuscle {
                                model,
                                muscle,
                                q,
                                u,
                                a,
                            },
                            -1.0,
                        )
                    }));
                    vec![TermBlock {
                        rows: BlockRows::SpeedDefects,
                        terms,
                        posture: false,
                    }]
                }
            }
            PhaseModel::Shoulder(s) => {
                let (udot, lambda, reserve) = s.control_slots(nx);
                let model = || s.clone();
                let terms = vec![
                    (
                        ModelTerm::ChainSkeleton {
                            model: model(),
                            q: q.clone(),
                            u: u.clone(),
                            udot,
                            reserve,
                            gh: s.gh_slots(nx),
                        },
                        1.0,
                    ),
                    (
                        ModelTerm::ChainForce {
                            model: model(),
                            q: q.clone(),
                            lambda,
                        },
                        1.0,
                    ),
                    (
                        ModelTerm::ChainMuscles {
                            model: model(),
                            q: q.clone(),
                            u: u.clone(),
                            a: self.activation_slots(nx),
                        },
                        1.0,
                    ),
                ];
                let mut labels = residual_labels();
                labels.extend(
                    crate::biomech::shoulder::gh::GH_CONTROLS[..s.gh_rows()]
                        .iter()
                        .map(|c| format!("GH force {c}")),
                );
                let mut blocks = vec![TermBlock {
                    rows: BlockRows::New(labels),
                    terms,
                    posture: false,
                }];
                blocks.extend(self.posture_blocks());
                blocks
            }
        }
    }

    /// The posture constraints (blocks that read only the coordinates), which also hold at
    /// a phase's first point when it is not collocated.
    pub fn posture_blocks(&self) -> Vec<TermBlock> {
        match self {
            PhaseModel::Musculoskeletal { .. } => Vec::new(),
            PhaseModel::Shoulder(s) => {
                let labels = ["TS on the thorax", "AI on the thorax", "conoid length"]
                    .iter()
                    .map(|what| format!("chain {what}"))
                    .collect();
                vec![TermBlock {
                    rows: BlockRows::New(labels),
                    terms: vec![(
                        ModelTerm::Chain {
                            model: s.clone(),
                            q: 0..s.ndof(),
                        },
                        1.0,
                    )],
                    posture: true,
                }]
            }
        }
    }

    /// The term of muscle `muscle`'s activation dynamics ȧ = f(e, a) in phase slots (of a
    /// phase with activation dynamics).
    pub fn activation_term(&self, muscle: usize, nx: usize) -> ModelTerm {
        debug_assert!(self.has_activation_dynamics());
        ModelTerm::Activation {
            model: self.clone(),
            muscle,
            a: self.activation(muscle).slot(nx),
            e: nx + muscle,
        }
    }
}

/// Every slot pair (lower triangle, (larger, smaller)) among `slots`.
fn all_pairs(slots: &[usize]) -> Vec<(usize, usize)> {
    let mut v = Vec::new();
    for (i, &x) in slots.iter().enumerate() {
        for &y in &slots[..=i] {
            v.push((x.max(y), x.min(y)));
        }
    }
    v
}

/// The pairs of each slot of `a` with each of `b` ((larger, smaller)).
fn cross_pairs(a: Range<usize>, b: &[usize]) -> Vec<(usize, usize)> {
    a.flat_map(|x| b.iter().map(move |&y| (x.max(y), x.min(y))))
        .collect()
}

/// Exact derivatives of a term by slot: `d(k, s)` = ∂out_k/∂slot_s.
pub struct SlotJacobian {
    /// The outputs.
    pub value: Vec<f64>,
    /// ∂out_k/∂slot_s, as `d(k, s)`.
    pub d: Box<dyn Fn(usize, usize) -> f64>,
}

impl ModelTerm {
    /// Number of outputs.
    pub fn outputs(&self) -> usize {
        match self {
            ModelTerm::AccelBias { model, .. }
            | ModelTerm::AccelMuscle { model, .. }
            | ModelTerm::InverseDynamics { model, .. }
            | ModelTerm::MuscleForce { model, .. } => model.ndof(),
            ModelTerm::Activation { .. } => 1,
            ModelTerm::ChainSkeleton { model, .. }
            | ModelTerm::ChainForce { model, .. }
            | ModelTerm::ChainMuscles { model, .. } => model.rows(),
            ModelTerm::Chain { .. } => 3,
            ModelTerm::Expression(_) => 1,
        }
    }

    /// Whether one evaluation is expensive (the threads share such terms out evenly).
    pub fn is_heavy(&self) -> bool {
        matches!(
            self,
            ModelTerm::ChainMuscles { .. }
                | ModelTerm::ChainSkeleton { .. }
                | ModelTerm::ChainForce { .. }
                | ModelTerm::Expression(_)
        )
    }

    /// The slots the term reads, sorted.
    pub fn inputs(&self) -> Vec<usize> {
        let once = std::iter::once;
        let mut v: Vec<usize> = match self {
            ModelTerm::AccelBias { q, u, .. } => q.clone().chain(u.clone()).collect(),
            ModelTerm::AccelMuscle { q, u, a, .. } | ModelTerm::MuscleForce { q, u, a, .. } => {
                q.clone().chain(u.clone()).chain(once(*a)).collect()
            }
            ModelTerm::InverseDynamics { q, u, udot, .. } => {
                q.clone().chain(u.clone()).chain(udot.clone()).collect()
            }
            ModelTerm::Activation { a, e, .. } => vec![*a, *e],
            ModelTerm::ChainSkeleton {
                q,
                u,
                udot,
                reserve,
                gh,
                ..
            } => q
                .clone()
                .chain(u.clone())
                .chain(udot.clone())
                .chain(reserve.clone())
                .chain(gh.clone())
                .collect(),
            ModelTerm::ChainForce { q, lambda, .. } => q.clone().chain(lambda.clone()).collect(),
            ModelTerm::ChainMuscles { q, u, a, .. } => {
                q.clone().chain(u.clone()).chain(a.clone()).collect()
            }
            ModelTerm::Chain { q, .. } => q.clone().collect(),
            ModelTerm::Expression(e) => e.inputs(),
        };
        v.sort_unstable();
        v.dedup();
        v
    }

    /// The slots output `k` reads, sorted, when that is fewer than [`ModelTerm::inputs`]
    /// (None: all of them). The shoulder's muscle term: row j (coordinate j) reads the
    /// activations of the elements whose span has j, a GH force row those that cross the GH
    /// joint; every row reads all q and u.
    pub fn output_inputs(&self, k: usize) -> Option<Vec<usize>> {
        let ModelTerm::ChainMuscles { model, q, u, a } = self else {
            return None;
        };
        let n = q.len();
        let mut v: Vec<usize> = q.clone().chain(u.clone()).collect();
        for (i, ai) in a.clone().enumerate() {
            let span = model.model.element_span(i);
            let reads = if k < n {
                span.coordinates.contains(&k)
            } else {
                span.crosses_gh
            };
            if reads {
                v.push(ai);
            }
        }
        v.sort_unstable();
        Some(v)
    }

    /// Slot pairs with a possibly nonzero second derivative (lower triangle by slot).
    pub fn hessian_pairs(&self) -> Vec<(usize, usize)> {
        let without = |skip: &dyn Fn(usize, usize) -> bool| -> Vec<(usize, usize)> {
            let ins = self.inputs();
            let mut v = Vec::new();
            for (i, &x) in ins.iter().enumerate() {
                for &y in &ins[..=i] {
                    if !skip(x, y) {
                        v.push((x.max(y), x.min(y)));
                    }
                }
            }
            v
        };
        match self {
            // affine in the accelerations: no (u̇_i, u̇_j) pairs
            ModelTerm::InverseDynamics { udot, .. } => {
                without(&|x, y| udot.contains(&x) && udot.contains(&y))
            }
            ModelTerm::AccelBias { .. } => without(&|_, _| false),
            // the muscle part is affine in its activation: no (a_i, a_i) pair
            ModelTerm::AccelMuscle { a, .. } | ModelTerm::MuscleForce { a, .. } => {
                without(&|x, y| x == *a && y == *a)
            }
            ModelTerm::Activation { a, e, .. } => {
                let (hi, lo) = ((*a).max(*e), (*a).min(*e));
                vec![(*a, *a), (*e, *e), (hi, lo)]
            }
            // affine in u̇ (no u–u̇, u̇–u̇ pairs), in the reserves and in g (none)
            ModelTerm::ChainSkeleton { q, u, udot, .. } => {
                let qu: Vec<usize> = q.clone().chain(u.clone()).collect();
                let mut v = all_pairs(&qu);
                v.extend(cross_pairs(udot.clone(), &q.clone().collect::<Vec<_>>()));
                v
            }
            // affine in λ
            ModelTerm::ChainForce { q, lambda, .. } => {
                let qs: Vec<usize> = q.clone().collect();
                let mut v = all_pairs(&qs);
                v.extend(cross_pairs(lambda.clone(), &qs));
                v
            }
            // affine in each activation (no a–a pairs), a_i coupled with the coordinates and
            // speeds of element i's span only
            ModelTerm::ChainMuscles { model, q, u, a } => {
                let qu: Vec<usize> = q.clone().chain(u.clone()).collect();
                let mut v = all_pairs(&qu);
                for (i, ai) in a.clone().enumerate() {
                    let span = model.model.element_span(i);
                    let mine: Vec<usize> = span
                        .coordinates
                        .iter()
                        .flat_map(|&j| [q.start + j, u.start + j])
                        .collect();
                    v.extend(cross_pairs(ai..ai + 1, &mine));
                }
                v
            }
            ModelTerm::Chain { q, .. } => all_pairs(&q.clone().collect::<Vec<_>>()),
            ModelTerm::Expression(e) => e.hessian_pairs(),
        }
    }

    /// Evaluates the term on slot values `s` into `out` (its outputs).
    pub fn eval<D: DualNum<Primitive = f64> + Copy>(&self, s: &[D], out: &mut [D]) {
        let r = |r: &Range<usize>| &s[r.clone()];
        match self {
            ModelTerm::AccelBias { model, q, u } => model.bias_accelerations(r(q), r(u), out),
            ModelTerm::AccelMuscle {
                model,
                muscle,
                q,
                u,
                a,
            } => model.muscle_accelerations(r(q), r(u), s[*a], *muscle, out),
            ModelTerm::InverseDynamics { model, q, u, udot } => {
                model.inverse_dynamics(r(q), r(u), r(udot), out)
            }
            ModelTerm::MuscleForce {
                model,
                muscle,
                q,
                u,
                a,
            } => model.muscle_generalized_force(r(q), r(u), s[*a], *muscle, out),
            ModelTerm::Activation {
                model,
                muscle,
                a,
                e,
            } => out[0] = model.activation_derivative(*muscle, s[*e], s[*a]),
            ModelTerm::ChainSkeleton {
                model,
                q,
                u,
                udot,
                reserve,
                gh,
            } => model.skeleton_residual(r(q), (r(u), r(udot)), r(reserve), r(gh), out),
            ModelTerm::ChainForce { model, q, lambda } => {
                model.chain_force_residual(r(q), r(lambda), out)
            }
            ModelTerm::ChainMuscles { model, q, u, a } => {
                model.muscle_residual(r(q), r(u), r(a), out)
            }
            ModelTerm::Chain { model, q } => model.chain(r(q), out),
            ModelTerm::Expression(e) => out[0] = e.eval(s, &mut Vec::new()),
        }
    }

    /// Whether [`ModelTerm::slot_jacobian`] and [`ModelTerm::slot_hessian`] give closed-form
    /// derivatives (else they return None: use dual numbers).
    pub fn has_closed_form_derivatives(&self) -> bool {
        match self {
            ModelTerm::ChainMuscles { .. } | ModelTerm::ChainForce { .. } => true,
            ModelTerm::MuscleForce { model, .. } => {
                model.ndof() <= crate::biomech::muscle_force::MAX_CLOSED_FORM_DOF
            }
            ModelTerm::InverseDynamics { model, .. } => {
                model.ndof() <= crate::biomech::id_derivatives::MAX_ID_HESSIAN_DOF
            }
            _ => false,
        }
    }

    /// A muscle-force term's local index (q, u, a: 0..2n+1) of slot `s`.
    fn muscle_local(q: &Range<usize>, u: &Range<usize>, a: usize, s: usize) -> Option<usize> {
        let n = q.len();
        if q.contains(&s) {
            Some(s - q.start)
        } else if u.contains(&s) {
            Some(n + s - u.start)
        } else {
            (s == a).then_some(2 * n)
        }
    }

    /// An inverse-dynamics term's local index (q, u, u̇: 0..3n) of slot `s`.
    fn id_local(blocks: &[Range<usize>; 3], s: usize) -> Option<usize> {
        let n = blocks[0].len();
        blocks
            .iter()
            .enumerate()
            .find_map(|(b, r)| r.contains(&s).then(|| b * n + s - r.start))
    }

    /// The term's outputs and exact first derivatives in closed form, when it has them
    /// (None: use dual numbers).
    pub fn slot_jacobian(&self, s: &[f64], ws: &mut Workspace) -> Option<SlotJacobian> {
        if let ModelTerm::MuscleForce {
            model,
            muscle,
            q,
            u,
            a,
        } = self
        {
            let (value, jac) =
                model.muscle_force_jacobian(ws, &s[q.clone()], &s[u.clone()], s[*a], *muscle)?;
            let (q, u, a) = (q.clone(), u.clone(), *a);
            let m = 2 * q.len() + 1;
            return Some(SlotJacobian {
                value,
                d: Box::new(move |k, s| {
                    Self::muscle_local(&q, &u, a, s).map_or(0.0, |l| jac[k * m + l])
                }),
            });
        }
        if let ModelTerm::InverseDynamics { model, q, u, udot } = self {
            let (value, jac) = model.inverse_dynamics_jacobian(
                ws,
                &s[q.clone()],
                &s[u.clone()],
                &s[udot.clone()],
            )?;
            let n = q.len();
            let blocks = [q.clone(), u.clone(), udot.clone()];
            return Some(SlotJacobian {
                value,
                d: Box::new(move |k, s| {
                    Self::id_local(&blocks, s).map_or(0.0, |l| jac[k * 3 * n + l])
                }),
            });
        }
        if let ModelTerm::ChainForce { model, q, lambda } = self {
            let mut j = model.chain_force_jacobian(&s[q.clone()], &s[lambda.clone()])?;
            let (q, lambda) = (q.clone(), lambda.clone());
            return Some(SlotJacobian {
                value: std::mem::take(&mut j.value),
                d: Box::new(move |k, s| {
                    if q.contains(&s) {
                        j.dq[k][s - q.start]
                    } else if lambda.contains(&s) {
                        j.dl[k][s - lambda.start]
                    } else {
                        0.0
                    }
                }),
            });
        }
        let ModelTerm::ChainMuscles { model, q, u, a } = self else {
            return None;
        };
        let mut j = model.muscle_jacobian(&s[q.clone()], &s[u.clone()], &s[a.clone()])?;
        let (q, u, a) = (q.clone(), u.clone(), a.clone());
        let value = std::mem::take(&mut j.value);
        Some(SlotJacobian {
            value,
            d: Box::new(move |k, s| {
                if q.contains(&s) {
                    j.dq[k][s - q.start]
                } else if u.contains(&s) {
                    j.du[k][s - u.start]
                } else if a.contains(&s) {
                    j.da[k][s - a.start]
                } else {
                    0.0
                }
            }),
        })
    }

    /// Σ_k ν_k ∂²out_k/∂slot_s1∂slot_s2 as a function of (s1, s2), in closed form when the
    /// term has it (None: use dual numbers).
    pub fn slot_hessian(
        &self,
        s: &[f64],
        nu: &[f64],
        ws: &mut Workspace,
    ) -> Option<Box<dyn Fn(usize, usize) -> f64>> {
        if let ModelTerm::MuscleForce {
            model,
            muscle,
            q,
            u,
            a,
        } = self
        {
            let slots = (&s[q.clone()], &s[u.clone()], s[*a]);
            let h = model.muscle_force_hessian(ws, slots, *muscle, nu)?;
            let (q, u, a) = (q.clone(), u.clone(), *a);
            let m = 2 * q.len() + 1;
            return Some(Box::new(move |s1, s2| {
                match (
                    Self::muscle_local(&q, &u, a, s1),
                    Self::muscle_local(&q, &u, a, s2),
                ) {
                    (Some(i), Some(j)) => h[i * m + j],
                    _ => 0.0,
                }
            }));
        }
        if let ModelTerm::InverseDynamics { model, q, u, udot } = self {
            let h = model.inverse_dynamics_hessian(
                ws,
                &s[q.clone()],
                &s[u.clone()],
                &s[udot.clone()],
                nu,
            )?;
            let n = q.len();
            let blocks = [q.clone(), u.clone(), udot.clone()];
            let local = move |s: usize| Self::id_local(&blocks, s);
            return Some(Box::new(move |s1, s2| match (local(s1), local(s2)) {
                (Some(i), Some(j)) => h[i * 3 * n + j],
                _ => 0.0,
            }));
        }
        if let ModelTerm::ChainForce { model, q, lambda } = self {
            let h = model.chain_force_hessian(&s[q.clone()], &s[lambda.clone()], nu)?;
            let (q, lambda) = (q.clone(), lambda.clone());
            return Some(Box::new(move |s1, s2| {
                let qi = |s: usize| q.contains(&s).then(|| s - q.start);
                let li = |s: usize| lambda.contains(&s).then(|| s - lambda.start);
                match (qi(s1), li(s1), qi(s2), li(s2)) {
                    (Some(i), _, Some(j), _) => h.qq[i][j],
                    (_, Some(k), Some(j), _) | (Some(j), _, _, Some(k)) => h.lq[k][j],
                    _ => 0.0,
                }
            }));
        }
        let ModelTerm::ChainMuscles { model, q, u, a } = self else {
            return None;
        };
        let h = model.muscle_hessian(&s[q.clone()], &s[u.clone()], &s[a.clone()], nu)?;
        let (q, u, a) = (q.clone(), u.clone(), a.clone());
        Some(Box::new(move |s1, s2| {
            let qi = |s: usize| q.contains(&s).then(|| s - q.start);
            let ui = |s: usize| u.contains(&s).then(|| s - u.start);
            let ai = |s: usize| a.contains(&s).then(|| s - a.start);
            match (qi(s1), ui(s1), ai(s1), qi(s2), ui(s2), ai(s2)) {
                (Some(i), _, _, Some(j), _, _) => h.qq[i][j],
                (_, Some(i), _, Some(j), _, _) => h.uq[i][j],
                (Some(j), _, _, _, Some(i), _) => h.uq[i][j],
                (_, Some(i), _, _, Some(j), _) => h.uu[i][j],
                (_, _, Some(e), Some(j), _, _) | (Some(j), _, _, _, _, Some(e)) => h.aq[e][j],
                (_, _, Some(e), _, Some(j), _) | (_, Some(j), _, _, _, Some(e)) => h.au[e][j],
                _ => 0.0,
            }
        }))
    }
}
