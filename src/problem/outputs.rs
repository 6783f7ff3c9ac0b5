//! What a phase's model computes, as expression variables: muscle forces `F_<muscle>`, fibre
//! lengths `lM_<muscle>` and velocities `vM_<muscle>` (normalised), muscle power
//! `P_<muscle>`, the force–length multiplier `fl_<muscle>` and active fibre force
//! `Fact_<muscle>`, moment arms `r_<muscle>_<q>`, the muscles' generalised forces `tau_<q>`,
//! accelerations `udot_<q>` and joint reactions `R_<joint>_x`, `R_<joint>_y`, `R_<joint>` —
//! the names of solution.csv — and for the shoulder the element forces `F_<element>`.
//!
//! A phase expression that reads an output sees it as one more slot after the phase's own
//! (states, controls, parameters, t): output `k` of [`PhaseModel::outputs`] is slot
//! `base + k`. [`ModelExpression`] evaluates such an expression on any dual number by
//! computing the outputs it reads from the phase slots first, so its derivatives are exact
//! and its structural sparsity is the union of what each output depends on
//! ([`PhaseModel::output_inputs`]) and what the expression reads directly.

use super::phase_model::PhaseModel;
use crate::biomech::muscle::MuscleState;
use crate::biomech::MusclePath;
use crate::expr::Tape;
use num_dual::{Dual, DualNum};

/// One output of a model phase.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OutputKind {
    /// Tendon force of muscle i (N); for the shoulder, the element's force along its path.
    Force(usize),
    /// Normalised fibre length l̃_M of muscle i.
    FiberLength(usize),
    /// Normalised fibre velocity ṽ_M of muscle i (positive lengthening).
    FiberVelocity(usize),
    /// Muscle power −F·v_MT (W, positive while shortening under tension).
    Power(usize),
    /// The active force–length multiplier f_L(l̃_M) of muscle i.
    ForceLength(usize),
    /// Active fibre force F0 · a · f_L · f_V of muscle i (N, along the fibre).
    ActiveFiberForce(usize),
    /// Passive fibre force F0 · f_PE (with the fibre damping, when there is one) of muscle i
    /// (N, along the fibre).
    PassiveFiberForce(usize),
    /// Moment arm ∂l_i/∂q_j (m or m/m).
    MomentArm(usize, usize),
    /// The muscles' generalised force on coordinate j, −Σ_i F_i ∂l_i/∂q_j.
    GeneralizedForce(usize),
    /// u̇_j of the forward dynamics.
    Acceleration(usize),
    /// The jerk d(u̇_j)/dt along the motion: the forward dynamics' u̇_j differentiated in the
    /// direction q̇ = u, u̇ (the forward dynamics'), ȧ = f(e, a) (models with activation
    /// dynamics, or without muscles).
    Jerk(usize),
    /// Joint reaction of body b (world axes, N): component 0 = x, 1 = y, 2 = z, 3 =
    /// magnitude.
    Reaction(usize, usize),
    /// The shoulder's GH joint force magnitude |g| (N) from its controls `GH_n`, `GH_ap`,
    /// `GH_si`.
    GhForce,
}

/// A named output.
#[derive(Debug, Clone, PartialEq)]
pub struct Output {
    /// Its name in expressions (and in solution.csv).
    pub name: String,
    /// What it is.
    pub kind: OutputKind,
}

impl PhaseModel {
    /// Every output the phase's model offers, in slot order (output `k` is slot `base + k`),
    /// which is also the order of the solution's output columns.
    pub fn outputs(&self) -> Vec<Output> {
        let mut v = Vec::new();
        let mut push = |name: String, kind| v.push(Output { name, kind });
        let muscles = self.muscle_names();
        let coords = self.coordinate_names();
        for (i, m) in muscles.iter().enumerate() {
            push(format!("F_{m}"), OutputKind::Force(i));
        }
        if self.shoulder().is_some_and(|s| s.gh_rows() > 0) {
            push("GH_force".into(), OutputKind::GhForce);
        }
        let Some(model) = self.musculoskeletal() else {
            return v;
        };
        for (i, m) in muscles.iter().enumerate() {
            push(format!("lM_{m}"), OutputKind::FiberLength(i));
        }
        for (i, m) in muscles.iter().enumerate() {
            push(format!("vM_{m}"), OutputKind::FiberVelocity(i));
        }
        for (j, c) in coords.iter().enumerate() {
            push(format!("tau_{c}"), OutputKind::GeneralizedForce(j));
        }
        for (i, m) in muscles.iter().enumerate() {
            push(format!("P_{m}"), OutputKind::Power(i));
        }
        for (i, m) in muscles.iter().enumerate() {
            for (j, c) in coords.iter().enumerate() {
                push(format!("r_{m}_{c}"), OutputKind::MomentArm(i, j));
            }
        }
        for (b, body) in model.multibody.bodies.iter().enumerate() {
            let j = &body.joint_name;
            push(format!("R_{j}_x"), OutputKind::Reaction(b, 0));
            push(format!("R_{j}_y"), OutputKind::Reaction(b, 1));
            push(format!("R_{j}"), OutputKind::Reaction(b, 3));
            if !model.is_planar() {
                push(format!("R_{j}_z"), OutputKind::Reaction(b, 2));
            }
        }
        for (j, c) in coords.iter().enumerate() {
            push(format!("udot_{c}"), OutputKind::Acceleration(j));
        }
        for (i, m) in muscles.iter().enumerate() {
            push(format!("fl_{m}"), OutputKind::ForceLength(i));
        }
        for (i, m) in muscles.iter().enumerate() {
            push(format!("Fact_{m}"), OutputKind::ActiveFiberForce(i));
        }
        for (i, m) in muscles.iter().enumerate() {
            push(format!("Fpas_{m}"), OutputKind::PassiveFiberForce(i));
        }
        if self.has_activation_dynamics() || muscles.is_empty() {
            for (j, c) in coords.iter().enumerate() {
                push(format!("jerk_{c}"), OutputKind::Jerk(j));
            }
        }
        v
    }

    /// The phase slots output `kind` depends on (sorted), for a phase whose states take `nx`
    /// slots.
    pub fn output_inputs(&self, kind: OutputKind, nx: usize) -> Vec<usize> {
        let nd = self.ndof();
        let (q, qu) = (0..nd, 0..2 * nd);
        let mut v: Vec<usize> = match kind {
            OutputKind::FiberLength(_) | OutputKind::MomentArm(..) | OutputKind::ForceLength(_) => {
                q.collect()
            }
            OutputKind::FiberVelocity(_) | OutputKind::PassiveFiberForce(_) => qu.collect(),
            OutputKind::Force(i) | OutputKind::Power(i) | OutputKind::ActiveFiberForce(i) => qu
                .chain(std::iter::once(self.activation(i).slot(nx)))
                .collect(),
            OutputKind::GeneralizedForce(_)
            | OutputKind::Acceleration(_)
            | OutputKind::Reaction(..) => qu.chain(self.activation_slots(nx)).collect(),
            // ȧ_i reads e_i, control i
            OutputKind::Jerk(_) => qu
                .chain(self.activation_slots(nx))
                .chain((0..self.num_muscles()).map(|i| nx + i))
                .collect(),
            OutputKind::GhForce => self
                .shoulder()
                .map_or(Vec::new(), |s| s.gh_slots(nx).collect()),
        };
        v.sort_unstable();
        v.dedup();
        v
    }

    /// The values of outputs `kinds` from the phase slots (states, then controls from slot
    /// `nx`), on any dual number.
    pub fn eval_outputs<D: DualNum<Primitive = f64> + Copy>(
        &self,
        slots: &[D],
        nx: usize,
        kinds: &[OutputKind],
        out: &mut [D],
    ) {
        let nd = self.ndof();
        let (q, u) = (&slots[..nd], &slots[nd..2 * nd]);
        let act = |i: usize| slots[self.activation(i).slot(nx)];
        match self {
            PhaseModel::Shoulder(s) => {
                for (o, k) in out.iter_mut().zip(kinds) {
                    if *k == OutputKind::GhForce {
                        let g = &slots[s.gh_slots(nx)];
                        *o = g.iter().fold(D::zero(), |acc, &x| acc + x * x).sqrt();
                        continue;
                    }
                    let OutputKind::Force(i) = *k else {
                        *o = D::from(f64::NAN);
                        continue;
                    };
                    // l and l̇ = ∂l/∂q·u in one pass: q seeded in direction u
                    let qd: Vec<Dual<D>> =
                        q.iter().zip(u).map(|(&a, &b)| Dual::new(a, b)).collect();
                    let l = s.model.element_length(&s.model.kinematics(&qd), i);
                    *o = s.element_force(i, act(i), l.re, l.eps);
                }
            }
            PhaseModel::Musculoskeletal { model: m, .. } => {
                let whole = kinds.iter().any(|k| {
                    matches!(
                        k,
                        OutputKind::GeneralizedForce(_)
                            | OutputKind::Acceleration(_)
                            | OutputKind::Reaction(..)
                            | OutputKind::Jerk(_)
                    )
                });
                let nm = m.muscles.len();
                let a: Vec<D> = (0..nm).map(act).collect();
                if whole {
                    // ȧ, for the jerk
                    let adot: Vec<D> = if self.has_activation_dynamics() {
                        (0..nm)
                            .map(|i| self.activation_derivative(i, slots[nx + i], a[i]))
                            .collect()
                    } else {
                        vec![D::zero(); nm]
                    };
                    self.whole_model_outputs(m, q, u, (&a, &adot), kinds, out);
                    return;
                }
                // one path and state per muscle, however many of its outputs are read
                let mut seen: Vec<Option<(MusclePath<D>, MuscleState<D>)>> =
                    (0..nm).map(|_| None).collect();
                for (o, k) in out.iter_mut().zip(kinds) {
                    *o = match *k {
                        OutputKind::Force(i)
                        | OutputKind::FiberLength(i)
                        | OutputKind::FiberVelocity(i)
                        | OutputKind::Power(i)
                        | OutputKind::ForceLength(i)
                        | OutputKind::ActiveFiberForce(i)
                        | OutputKind::PassiveFiberForce(i)
                        | OutputKind::MomentArm(i, _) => {
                            let (p, st) = seen[i].get_or_insert_with(|| {
                                let p = m.muscle_path(q, u, i);
                                let st = m.muscles[i].params.state(a[i], p.length, p.velocity);
                                (p, st)
                            });
                            muscle_output(*k, p, st, m.muscles[i].params.max_isometric_force)
                        }
                        _ => unreachable!("whole-model outputs are handled above"),
                    };
                }
            }
        }
    }

    /// Outputs of a tree model that need every muscle (and the forward dynamics).
    fn whole_model_outputs<D: DualNum<Primitive = f64> + Copy>(
        &self,
        m: &crate::biomech::Model,
        q: &[D],
        u: &[D],
        (a, adot): (&[D], &[D]),
        kinds: &[OutputKind],
        out: &mut [D],
    ) {
        let nd = m.ndof();
        let paths = m.muscle_paths(q, u);
        let mut gf = vec![D::zero(); nd];
        let states: Vec<_> = m
            .muscles
            .iter()
            .zip(&paths)
            .zip(a)
            .map(|((mu, p), &ai)| {
                let s = mu.params.state(ai, p.length, p.velocity);
                for (g, r) in gf.iter_mut().zip(&p.moment_arms) {
                    *g -= s.force * *r;
                }
                s
            })
            .collect();
        let dynamic = kinds.iter().any(|k| {
            matches!(
                k,
                OutputKind::Acceleration(_) | OutputKind::Reaction(..) | OutputKind::Jerk(_)
            )
        });
        let mut udot = vec![D::zero(); nd];
        let mut reactions = Vec::new();
        if dynamic {
            m.forward_dynamics(q, u, &gf, &mut udot);
            if kinds.iter().any(|k| matches!(k, OutputKind::Reaction(..))) {
                let f: Vec<D> = states.iter().map(|s| s.force).collect();
                reactions = m.joint_reactions_at(q, u, &udot, &f);
            }
        }
        let jerk = if kinds.iter().any(|k| matches!(k, OutputKind::Jerk(_))) {
            jerk(m, (q, u, a), (&udot, adot))
        } else {
            Vec::new()
        };
        for (o, k) in out.iter_mut().zip(kinds) {
            *o = match *k {
                OutputKind::GeneralizedForce(j) => gf[j],
                OutputKind::Acceleration(j) => udot[j],
                OutputKind::Jerk(j) => jerk[j],
                OutputKind::GhForce => D::from(f64::NAN), // a shoulder output
                OutputKind::Reaction(b, c) => {
                    let r = reactions[b];
                    if c < 3 {
                        r[c]
                    } else {
                        (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt()
                    }
                }
                OutputKind::Force(i)
                | OutputKind::FiberLength(i)
                | OutputKind::FiberVelocity(i)
                | OutputKind::Power(i)
                | OutputKind::ForceLength(i)
                | OutputKind::ActiveFiberForce(i)
                | OutputKind::PassiveFiberForce(i)
                | OutputKind::MomentArm(i, _) => muscle_output(
                    *k,
                    &paths[i],
                    &states[i],
                    m.muscles[i].params.max_isometric_force,
                ),
            };
        }
    }
}

/// d(u̇)/dt of a tree model at (q, u, a) moving with (q̇, u̇, ȧ) = (u, `udot`, `adot`): the
/// forward dynamics on duals seeded in that direction.
fn jerk<D: DualNum<Primitive = f64> + Copy>(
    m: &crate::biomech::Model,
    (q, u, a): (&[D], &[D], &[D]),
    (udot, adot): (&[D], &[D]),
) -> Vec<D> {
    let seed = |x: &[D], dx: &[D]| -> Vec<Dual<D>> {
        x.iter().zip(dx).map(|(&v, &d)| Dual::new(v, d)).collect()
    };
    let (qd, ud, ad) = (seed(q, u), seed(u, udot), seed(a, adot));
    let paths = m.muscle_paths(&qd, &ud);
    let mut gf = vec![Dual::from_re(D::zero()); m.ndof()];
    for ((mu, p), &ai) in m.muscles.iter().zip(&paths).zip(&ad) {
        let s = mu.params.state(ai, p.length, p.velocity);
        for (g, r) in gf.iter_mut().zip(&p.moment_arms) {
            *g -= s.force * *r;
        }
    }
    let mut udd = vec![Dual::from_re(D::zero()); m.ndof()];
    m.forward_dynamics(&qd, &ud, &gf, &mut udd);
    udd.iter().map(|v| v.eps).collect()
}

/// A per-muscle output from the muscle's path and state.
fn muscle_output<D: DualNum<Primitive = f64> + Copy>(
    kind: OutputKind,
    p: &MusclePath<D>,
    s: &MuscleState<D>,
    f0: f64,
) -> D {
    match kind {
        OutputKind::ForceLength(_) => s.force_length,
        OutputKind::ActiveFiberForce(_) => s.active * f0,
        OutputKind::PassiveFiberForce(_) => s.passive * f0,
        OutputKind::Force(_) => s.force,
        OutputKind::FiberLength(_) => s.fiber_length,
        OutputKind::FiberVelocity(_) => s.fiber_velocity,
        OutputKind::Power(_) => -(s.force * p.velocity),
        OutputKind::MomentArm(_, j) => p.moment_arms[j],
        _ => D::from(f64::NAN),
    }
}

/// A phase expression that reads model outputs: its tape over the phase slots and the
/// output slots after them.
#[derive(Debug, Clone)]
pub struct ModelExpression {
    /// The expression.
    pub tape: Tape,
    /// The model that computes the outputs.
    pub model: PhaseModel,
    /// Slots taken by the states.
    pub nx: usize,
    /// The first output slot (the phase's slot count).
    pub base: usize,
    /// The outputs the tape reads: (slot, kind).
    pub used: Vec<(usize, OutputKind)>,
}

impl ModelExpression {
    /// `tape` as a model expression when it reads outputs of `model` (slots from `base`).
    pub fn new(tape: &Tape, model: &PhaseModel, nx: usize, base: usize) -> Option<ModelExpression> {
        if tape.min_inputs() <= base {
            return None;
        }
        let catalogue = model.outputs();
        let mut used: Vec<(usize, OutputKind)> = tape
            .inputs()
            .iter()
            .filter(|&&s| s >= base)
            .map(|&s| (s, catalogue[s - base].kind))
            .collect();
        used.sort_unstable_by_key(|u| u.0);
        used.dedup_by_key(|u| u.0);
        Some(ModelExpression {
            tape: tape.clone(),
            model: model.clone(),
            nx,
            base,
            used,
        })
    }

    /// The phase slots it depends on, sorted.
    pub fn inputs(&self) -> Vec<usize> {
        let mut v: Vec<usize> = self
            .tape
            .inputs()
            .iter()
            .copied()
            .filter(|&s| s < self.base)
            .collect();
        for &(_, k) in &self.used {
            v.extend(self.model.output_inputs(k, self.nx));
        }
        v.sort_unstable();
        v.dedup();
        v
    }

    /// The phase slots a tape slot stands for: itself, or an output's inputs.
    fn slot_inputs(&self, s: usize) -> Vec<usize> {
        if s < self.base {
            return vec![s];
        }
        let k = self.used.iter().find(|u| u.0 == s).expect("used output").1;
        self.model.output_inputs(k, self.nx)
    }

    /// Slot pairs with a possibly nonzero second derivative ((larger, smaller), sorted): the
    /// tape's pairs through what each slot stands for, and every pair within each output's
    /// inputs (the outputs are nonlinear in them).
    pub fn hessian_pairs(&self) -> Vec<(usize, usize)> {
        let mut v = Vec::new();
        for &(a, b) in self.tape.hessian_pairs() {
            for &x in &self.slot_inputs(a) {
                for &y in &self.slot_inputs(b) {
                    v.push((x.max(y), x.min(y)));
                }
            }
        }
        for &(_, k) in &self.used {
            let ins = self.model.output_inputs(k, self.nx);
            for (i, &x) in ins.iter().enumerate() {
                for &y in &ins[..=i] {
                    v.push((x.max(y), x.min(y)));
                }
            }
        }
        v.sort_unstable();
        v.dedup();
        v
    }

    /// Its value at phase slots `slots` (at least `base` of them).
    pub fn eval<D: DualNum<Primitive = f64> + Copy>(&self, slots: &[D], ws: &mut Vec<D>) -> D {
        let kinds: Vec<OutputKind> = self.used.iter().map(|u| u.1).collect();
        let mut values = vec![D::zero(); kinds.len()];
        self.model.eval_outputs(slots, self.nx, &kinds, &mut values);
        let mut ext: Vec<D> = slots[..self.base].to_vec();
        ext.resize(self.tape.min_inputs(), D::zero());
        for (&(s, _), v) in self.used.iter().zip(values) {
            ext[s] = v;
        }
        self.tape.eval(&ext, ws)
    }
}
