//! The rows of each phase. At every collocation point, in this order: the defects
//! `Σ_j D_ij X_j − α_k f(X_i, U_i, t_i, p)`, the model's dynamics (the elements of its
//! explicit accelerations, or its implicit residual rows), the shoulder's residual and
//! closed-chain rows, the path constraints. After the intervals: the integral rows
//! `q − Σ α_k w_i g_i`, then the duration row.

use super::layout::Builder;
use super::scaling::defect_scale;
use super::sparsity::RawElement;
use super::{Affine, Kernel, PhaseLayout, Target, TimeVar};
use crate::biomech::shoulder::ocp::ShoulderOcp;
use crate::problem::{Dyn, EndpointSlot, Phase, Problem};

/// The implicit-dynamics residual rows (= 0) of one point, one per coordinate.
fn residual_rows<'a>(
    b: &mut Builder,
    phase: &str,
    p: usize,
    coordinates: impl Iterator<Item = &'a str>,
) -> Vec<Target> {
    coordinates
        .map(|c| {
            Target::Row(b.row(
                0.0,
                0.0,
                format!("{phase}: dynamics residual {c} at point {p}"),
            ))
        })
        .collect()
}

/// The three closed-chain rows φ(q) = 0 of a shoulder phase at point `p`.
fn push_chain_rows(
    b: &mut Builder,
    lay: &PhaseLayout,
    sh: &ShoulderOcp,
    si: usize,
    phase: &str,
    p: usize,
    nslots: usize,
) {
    let n = sh.ndof();
    let targets: Vec<Target> = ["TS on the thorax", "AI on the thorax", "conoid length"]
        .iter()
        .map(|what| Target::Row(b.row(0.0, 0.0, format!("{phase}: chain {what} at point {p}"))))
        .collect();
    let slots: Vec<(usize, Affine)> = (0..n)
        .map(|j| (j, Affine::var(lay.state_var(p, j))))
        .collect();
    b.raw_elements.push(RawElement {
        kernel: Kernel::ShoulderChain { model: si, q: 0..n },
        targets,
        weight: 1.0,
        nslots,
        slots,
        scale: Affine::constant(1.0),
    });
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

/// What the rows of one phase share: the phase, its layout, its slots and where its tapes,
/// model and shoulder are in the builder's lists.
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
    /// index of the phase's model
    model_idx: Option<usize>,
    /// index of the phase's shoulder
    shoulder_idx: Option<usize>,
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
    /// Adds the phase's tapes, model and shoulder to the builder's lists.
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
        let model_idx = ph.musculoskeletal().map(|m| {
            b.models.push(m.clone());
            b.models.len() - 1
        });
        let shoulder_idx = ph.shoulder().map(|m| {
            b.shoulders.push(m.clone());
            b.shoulders.len() - 1
        });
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
            model_idx,
            shoulder_idx,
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
                self.model_dynamics(b, p, &slots, &alpha, &accel_rows);
                self.shoulder_dynamics(b, p, &slots);
                for (c, pc) in ph.path.iter().enumerate() {
                    let r = b.row(
                        pc.bounds.lo(),
                        pc.bounds.hi(),
                        format!("{}: path {} at point {p}", ph.name, pc.name),
                    );
                    path_rows[c].push((p, r));
                    b.raw_elements.push(RawElement {
                        kernel: Kernel::Expr(self.path_base + c),
                        targets: vec![Target::Row(r)],
                        weight: 1.0,
                        nslots: self.nslots,
                        slots: slots.clone(),
                        scale: Affine::constant(1.0),
                    });
                }
                for (m, integrand) in integrands.iter_mut().enumerate() {
                    integrand.push(RawElement {
                        kernel: Kernel::Expr(self.int_base + m),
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
                    let nd = m.ndof();
                    Kernel::Activation {
                        model: self.model_idx.expect("model phase"),
                        a: 2 * nd + mi,
                        e: lay.nx + mi,
                    }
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

    /// The model's dynamics at point `p`: with implicit dynamics the residual rows
    /// M(q)u̇ + h(q, u) − Σ Q_i = 0, else the elements of −α_k u̇(q, u, a) in the
    /// `accel_rows` defects.
    fn model_dynamics(
        &self,
        b: &mut Builder,
        p: usize,
        slots: &[(usize, Affine)],
        alpha: &Affine,
        accel_rows: &[Target],
    ) {
        let (ph, nslots) = (self.ph, self.nslots);
        if let (Some(m), Some(mi), Some(_)) =
            (ph.musculoskeletal(), self.model_idx, &self.udot_tapes)
        {
            // implicit dynamics: M(q)u̇ + h(q, u) − Σ Q_i = 0 at this point
            let nd = m.ndof();
            let nm = m.muscles.len();
            let rows = residual_rows(
                b,
                &ph.name,
                p,
                m.coordinates.iter().map(|c| c.name.as_str()),
            );
            let (q, u) = (0..nd, nd..2 * nd);
            let first_udot = self.lay.nx + nm;
            b.raw_elements.push(RawElement {
                kernel: Kernel::InverseDynamics {
                    model: mi,
                    q: q.clone(),
                    u: u.clone(),
                    udot: first_udot..first_udot + nd,
                },
                targets: rows.clone(),
                weight: 1.0,
                nslots,
                slots: slots.to_vec(),
                scale: Affine::constant(1.0),
            });
            for muscle in 0..nm {
                b.raw_elements.push(RawElement {
                    kernel: Kernel::MuscleForce {
                        model: mi,
                        muscle,
                        q: q.clone(),
                        u: u.clone(),
                        a: 2 * nd + muscle,
                    },
                    targets: rows.clone(),
                    weight: -1.0,
                    nslots,
                    slots: slots.to_vec(),
                    scale: Affine::constant(1.0),
                });
            }
        } else if let (Some(m), Some(mi)) = (ph.musculoskeletal(), self.model_idx) {
            let nd = m.ndof();
            let nm = m.muscles.len();
            let (q, u) = (0..nd, nd..2 * nd);
            let mut kernels = vec![Kernel::AccelBias {
                model: mi,
                q: q.clone(),
                u: u.clone(),
            }];
            for muscle in 0..nm {
                kernels.push(Kernel::AccelMuscle {
                    model: mi,
                    muscle,
                    q: q.clone(),
                    u: u.clone(),
                    a: 2 * nd + muscle,
                });
            }
            for kernel in kernels {
                b.raw_elements.push(RawElement {
                    kernel,
                    targets: accel_rows.to_vec(),
                    weight: -1.0,
                    nslots,
                    slots: slots.to_vec(),
                    scale: alpha.clone(),
                });
            }
        }
    }

    /// The shoulder's implicit closed-chain dynamics at point `p` (residual rows of the
    /// skeleton, chain forces and muscles) and the closed chain itself.
    fn shoulder_dynamics(&self, b: &mut Builder, p: usize, slots: &[(usize, Affine)]) {
        let (ph, nx) = (self.ph, self.lay.nx);
        let (Some(sh), Some(si)) = (ph.shoulder(), self.shoulder_idx) else {
            return;
        };
        let n = sh.ndof();
        let ne = sh.model.elements.len();
        let rows = residual_rows(
            b,
            &ph.name,
            p,
            sh.model.coordinates.iter().map(|c| c.name.as_str()),
        );
        let (udot, lambda, reserve) = sh.control_slots(nx);
        for kernel in [
            Kernel::ShoulderSkeleton {
                model: si,
                q: 0..n,
                u: n..2 * n,
                udot,
                reserve,
            },
            Kernel::ShoulderChainForce {
                model: si,
                q: 0..n,
                lambda,
            },
            Kernel::ShoulderMuscles {
                model: si,
                q: 0..n,
                u: n..2 * n,
                a: 2 * n..2 * n + ne,
            },
        ] {
            b.raw_elements.push(RawElement {
                kernel,
                targets: rows.clone(),
                weight: 1.0,
                nslots: self.nslots,
                slots: slots.to_vec(),
                scale: Affine::constant(1.0),
            });
        }
        push_chain_rows(b, self.lay, sh, si, &ph.name, p, self.nslots);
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
        if let (Some(sh), Some(si)) = (pr.ph.shoulder(), pr.shoulder_idx) {
            if !pr.lay.has_control[0] && !linked_start(problem, pi) {
                push_chain_rows(b, pr.lay, sh, si, &pr.ph.name, 0, pr.nslots);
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
