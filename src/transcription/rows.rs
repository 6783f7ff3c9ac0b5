//! The rows of each phase. At every collocation point, in this order: the defects
//! `Σ_j D_ij X_j − α_k f(X_i, U_i, t_i, p)`, the phase model's blocks (the elements of its
//! explicit accelerations in the speed defects, or its residual rows, then its posture
//! constraints such as a closed chain; see [`crate::problem::terms`]), the path constraints. After the intervals: the integral rows
//! `q − Σ α_k w_i g_i`, then the duration row.

use super::layout::Builder;
use super::scaling::defect_scale;
use super::sparsity::RawElement;
use super::{Affine, Kernel, PhaseLayout, Target, TimeVar};
use crate::problem::terms::{BlockRows, ModelTerm, TermBlock};
use crate::problem::{Constraint, Dyn, EndpointSlot, Phase, Problem};

/// The rows and elements of a model block at point `p`: its rows (new equality rows, or the
/// speed defects `accel_rows` with the interval's time factor `alpha`) and one element per
/// term. A posture block reads the states only.
#[allow(clippy::too_many_arguments)]
fn push_block(
    b: &mut Builder,
    lay: &PhaseLayout,
    phase: &str,
    p: usize,
    nslots: usize,
    block: TermBlock,
    slots: &[(usize, Affine)],
    (alpha, accel_rows): (&Affine, &[Target]),
) {
    let (targets, scale) = match &block.rows {
        BlockRows::New(labels) => (
            labels
                .iter()
                .map(|l| Target::Row(b.row(0.0, 0.0, format!("{phase}: {l} at point {p}"))))
                .collect::<Vec<_>>(),
            Affine::constant(1.0),
        ),
        BlockRows::SpeedDefects => (accel_rows.to_vec(), alpha.clone()),
    };
    let slots: Vec<(usize, Affine)> = if block.posture {
        (0..lay.nx)
            .map(|j| (j, Affine::var(lay.state_var(p, j))))
            .collect()
    } else {
        slots.to_vec()
    };
    for (term, weight) in block.terms {
        b.raw_elements.push(RawElement {
            kernel: Kernel::Model(term),
            targets: targets.clone(),
            weight,
            nslots,
            slots: slots.clone(),
            scale: scale.clone(),
        });
    }
}

/// Whether the first posture of phase `pi` is linked to a previous phase's end (where the
/// closed chain holds already).
fn linked_start(problem: &Problem, pi: usize) -> bool {
    problem.links.iter().any(|l| {
        [&l.a, &l.b].iter().any(
            |s| matches!(s, EndpointSlot::Initial { phase, state } if *phase == pi && *state == 0),
        )
    })
}

/// What the rows of one phase share: the phase, its layout, its slots and where its tapes
/// are in the builder's list.
struct PhaseRows<'a> {
    ph: &'a Phase,
    lay: &'a PhaseLayout,
    /// number of static parameters
    np: usize,
    /// number of phase slots
    nslots: usize,
    /// slot of t
    tslot: usize,
    /// first parameter variable
    param_offset: usize,
    /// tape of each state's expression dynamics
    dyn_tapes: Vec<Option<usize>>,
    /// tapes of the implicit u̇ (one per coordinate)
    udot_tapes: Option<Vec<usize>>,
    /// tape of the first path constraint
    path_base: usize,
    /// tape of the first integrand
    int_base: usize,
    /// t0 as an affine function
    t0a: Affine,
    /// tf as an affine function
    tfa: Affine,
}

/// The rows of the intervals, by kind.
struct IntervalRows {
    /// First defect row of each (interval, collocation point).
    defect_rows: Vec<Vec<usize>>,
    /// For each path constraint: (point, row) at every collocation point.
    path_rows: Vec<Vec<(usize, usize)>>,
    /// For each integral: its quadrature elements (their target row is set later).
    integrands: Vec<Vec<RawElement>>,
}

impl<'a> PhaseRows<'a> {
    /// Adds the phase's tapes to the builder's list.
    fn new(
        b: &mut Builder,
        problem: &'a Problem,
        lay: &'a PhaseLayout,
        pi: usize,
        param_offset: usize,
    ) -> PhaseRows<'a> {
        let ph = &problem.phases[pi];
        let np = problem.parameters.len();
        let dyn_tapes: Vec<Option<usize>> = ph
            .dynamics
            .iter()
            .map(|d| match d {
                Dyn::Expr(t) => Some(b.tape(t)),
                _ => None,
            })
            .collect();
        let udot_tapes: Option<Vec<usize>> = ph
            .implicit_udot
            .as_ref()
            .map(|ts| ts.iter().map(|t| b.tape(t)).collect());
        let path_base = b.tapes.len();
        b.tapes.extend(ph.path.iter().map(|c| c.tape.clone()));
        let int_base = b.tapes.len();
        b.tapes.extend(ph.integrals.iter().map(|c| c.tape.clone()));
        PhaseRows {
            ph,
            lay,
            np,
            nslots: ph.num_slots(np),
            tslot: ph.time_slot(np),
            param_offset,
            dyn_tapes,
            udot_tapes,
            path_base,
            int_base,
            t0a: lay.t0.affine(),
            tfa: lay.tf.affine(),
        }
    }

    /// The phase slots at collocation point `p` (states, controls, parameters, t).
    fn point_slots(&self, p: usize) -> Vec<(usize, Affine)> {
        let (lay, nx, nu) = (self.lay, self.lay.nx, self.lay.nu);
        let mut v = Vec::with_capacity(self.nslots);
        for s in 0..nx {
            v.push((s, Affine::var(lay.state_var(p, s))));
        }
        for c in 0..nu {
            v.push((
                nx + c,
                Affine::var(lay.control_var(p, c).expect("collocated")),
            ));
        }
        for k in 0..self.np {
            v.push((nx + nu + k, Affine::var(self.param_offset + k)));
        }
        let tau = lay.tau[p];
        v.push((
            self.tslot,
            Affine::scaled_sum(&self.t0a, (1.0 - tau) / 2.0, &self.tfa, (1.0 + tau) / 2.0),
        ));
        v
    }

    /// What evaluates a phase constraint or integrand: its tape (number `tape`), or, when it
    /// reads model outputs, the model expression that computes them first.
    fn kernel(&self, c: &Constraint, tape: usize) -> Kernel {
        match &c.outputs {
            Some(e) => Kernel::Model(ModelTerm::Expression(e.clone())),
            None => Kernel::Expr(tape),
        }
    }

    /// The rows of every collocation point of every interval.
    fn intervals(&self, b: &mut Builder) -> IntervalRows {
        let (ph, lay) = (self.ph, self.lay);
        let mut integrands: Vec<Vec<RawElement>> =
            (0..ph.integrals.len()).map(|_| vec![]).collect();
        let mut defect_rows = Vec::new();
        let mut path_rows: Vec<Vec<(usize, usize)>> = vec![Vec::new(); ph.path.len()];
        for ki in 0..lay.elements.len() {
            let el = &lay.elements[ki];
            let dt = lay.mesh.breaks[ki + 1] - lay.mesh.breaks[ki];
            let alpha = Affine::scaled_sum(&self.tfa, dt / 4.0, &self.t0a, -dt / 4.0);
            let mut rows_k = Vec::new();
            for (i, &p) in lay.colloc[ki].iter().enumerate() {
                let slots = self.point_slots(p);
                rows_k.push(b.g_lower.len());
                let accel_rows = self.defects(b, ki, i, p, &slots, &alpha);
                self.model_blocks(b, p, &slots, &alpha, &accel_rows);
                for (c, pc) in ph.path.iter().enumerate() {
                    let r = b.row(
                        pc.bounds.lo(),
                        pc.bounds.hi(),
                        format!("{}: path {} at point {p}", ph.name, pc.name),
                    );
                    path_rows[c].push((p, r));
                    b.raw_elements.push(RawElement {
                        kernel: self.kernel(pc, self.path_base + c),
                        targets: vec![Target::Row(r)],
                        weight: 1.0,
                        nslots: self.nslots,
                        slots: slots.clone(),
                        scale: Affine::constant(1.0),
                    });
                }
                for (m, integrand) in integrands.iter_mut().enumerate() {
                    integrand.push(RawElement {
                        kernel: self.kernel(&ph.integrals[m], self.int_base + m),
                        targets: vec![Target::Objective], // set by `integral_rows`
                        weight: -el.weights[i],
                        nslots: self.nslots,
                        slots: slots.clone(),
                        scale: alpha.clone(),
                    });
                }
            }
            defect_rows.push(rows_k);
        }
        IntervalRows {
            defect_rows,
            path_rows,
            integrands,
        }
    }

    /// The defect rows of collocation point `i` (global point `p`) of interval `ki`, one per
    /// state, with the elements of their dynamics; returns the rows whose dynamics are the
    /// model's explicit accelerations (their elements come from [`Self::model_dynamics`]).
    fn defects(
        &self,
        b: &mut Builder,
        ki: usize,
        i: usize,
        p: usize,
        slots: &[(usize, Affine)],
        alpha: &Affine,
    ) -> Vec<Target> {
        let (ph, lay) = (self.ph, self.lay);
        let el = &lay.elements[ki];
        let mut accel_rows = Vec::new();
        for (s, st) in ph.states.iter().enumerate() {
            let r = b.row(
                0.0,
                0.0,
                format!("{}: defect {} at point {p}", ph.name, st.name),
            );
            let sv = lay.state_var(p, s);
            b.g_scale[r] = defect_scale(&st.bounds, b.x_lower[sv], b.x_upper[sv]);
            for j in 0..=el.n {
                let d = el.d(i, j);
                if d != 0.0 {
                    b.linear
                        .push((r, lay.state_var(lay.interval_start[ki] + j, s), d));
                }
            }
            let kernel = match &ph.dynamics[s] {
                Dyn::Expr(_) => Kernel::Expr(self.dyn_tapes[s].expect("expression")),
                Dyn::ModelAcceleration(j) if self.udot_tapes.is_some() => {
                    Kernel::Expr(self.udot_tapes.as_ref().expect("implicit")[*j])
                }
                Dyn::ModelAcceleration(_) => {
                    accel_rows.push(Target::Row(r));
                    continue;
                }
                Dyn::ModelActivation(mi) => {
                    let m = ph.model.as_ref().expect("model phase");
                    Kernel::Model(m.activation_term(*mi, lay.nx))
                }
            };
            b.raw_elements.push(RawElement {
                kernel,
                targets: vec![Target::Row(r)],
                weight: -1.0,
                nslots: self.nslots,
                slots: slots.to_vec(),
                scale: alpha.clone(),
            });
        }
        accel_rows
    }

    /// The phase model's blocks at point `p` ([`crate::problem::PhaseModel::point_blocks`]):
    /// with implicit dynamics its residual rows, else the elements of −α_k u̇(q, u, a) in the
    /// `accel_rows` defects; then its posture constraints.
    fn model_blocks(
        &self,
        b: &mut Builder,
        p: usize,
        slots: &[(usize, Affine)],
        alpha: &Affine,
        accel_rows: &[Target],
    ) {
        let Some(m) = &self.ph.model else {
            return;
        };
        for block in m.point_blocks(self.lay.nx, self.udot_tapes.is_some()) {
            let rows = (alpha, accel_rows);
            push_block(
                b,
                self.lay,
                &self.ph.name,
                p,
                self.nslots,
                block,
                slots,
                rows,
            );
        }
    }

    /// One row `q − Σ α_k w_i g_i = 0` per integral, with its quadrature elements.
    fn integral_rows(&self, b: &mut Builder, integrands: Vec<Vec<RawElement>>) {
        let (ph, lay) = (self.ph, self.lay);
        for (m, (q, elements)) in ph.integrals.iter().zip(integrands).enumerate() {
            let r = b.row(0.0, 0.0, format!("{}: integral {}", ph.name, q.name));
            b.linear.push((r, lay.q_offset + m, 1.0));
            for mut e in elements {
                e.targets = vec![Target::Row(r)];
                b.raw_elements.push(e);
            }
        }
    }

    /// The duration row, and a positive duration whenever a time is free.
    fn duration_row(&self, b: &mut Builder) {
        let (ph, lay) = (self.ph, self.lay);
        let free = matches!(lay.t0, TimeVar::Free(_)) || matches!(lay.tf, TimeVar::Free(_));
        if free || ph.duration.is_some() {
            let d = ph.duration.unwrap_or_default();
            let lo = d.lo().max(if free { 0.0 } else { f64::NEG_INFINITY });
            let dur = Affine::scaled_sum(&self.tfa, 1.0, &self.t0a, -1.0);
            let r = b.row(lo, d.hi(), format!("{}: duration", ph.name));
            b.row_const[r] = dur.c0;
            for &(v, c) in &dur.terms {
                b.linear.push((r, v, c));
            }
        }
    }
}

/// Adds the rows of phase `pi` and records its defect and path rows in its layout.
pub(super) fn push_phase_rows(
    b: &mut Builder,
    problem: &Problem,
    layouts: &mut [PhaseLayout],
    pi: usize,
    param_offset: usize,
) {
    let rows = {
        let pr = PhaseRows::new(b, problem, &layouts[pi], pi, param_offset);
        // the closed chain at the phase's first point when it is not collocated (flipped
        // LGR) and its posture is not linked to a previous phase's end (where the chain
        // holds already: a second copy of those rows would be linearly dependent)
        if let Some(m) = &pr.ph.model {
            if !pr.lay.has_control[0] && !linked_start(problem, pi) {
                for block in m.posture_blocks() {
                    let none = (&Affine::constant(1.0), &[][..]);
                    push_block(b, pr.lay, &pr.ph.name, 0, pr.nslots, block, &[], none);
                }
            }
        }
        let mut rows = pr.intervals(b);
        pr.integral_rows(b, std::mem::take(&mut rows.integrands));
        pr.duration_row(b);
        rows
    };
    layouts[pi].defect_rows = rows.defect_rows;
    layouts[pi].path_rows = rows.path_rows;
}
