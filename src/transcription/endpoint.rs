//! The rows after all phases: the events over the endpoint slots, the linkage rows, and the
//! objective's elements.

use super::layout::Builder;
use super::sparsity::RawElement;
use super::{Affine, Kernel, PhaseLayout, Target, TimeVar, TranscriptionError};
use crate::problem::{EndpointSlot, Problem};

/// Objective elements per objective term: (name, weight, elements).
pub(super) type TermElements = Vec<(String, f64, Vec<usize>)>;

/// A state at a fixed time of a fixed-time phase, from the collocation polynomial of the
/// interval it falls in.
fn sample_affine(l: &PhaseLayout, state: usize, time: f64) -> Result<Affine, TranscriptionError> {
    let (TimeVar::Fixed(t0), TimeVar::Fixed(tf)) = (l.t0, l.tf) else {
        return Err(TranscriptionError::Guess(
            "samples need fixed phase times".into(),
        ));
    };
    let tau = (2.0 * (time - t0) / (tf - t0) - 1.0).clamp(-1.0, 1.0);
    let ki = l
        .mesh
        .breaks
        .windows(2)
        .position(|w| tau <= w[1])
        .unwrap_or(l.elements.len() - 1);
    let (a, bb) = (l.mesh.breaks[ki], l.mesh.breaks[ki + 1]);
    let xi = (2.0 * (tau - a) / (bb - a) - 1.0).clamp(-1.0, 1.0);
    let el = &l.elements[ki];
    let mut basis = vec![0.0; el.n + 1];
    el.basis(xi, &mut basis);
    Ok(Affine {
        c0: 0.0,
        terms: basis
            .iter()
            .enumerate()
            .filter(|(_, c)| **c != 0.0)
            .map(|(j, &c)| (l.state_var(l.interval_start[ki] + j, state), c))
            .collect(),
    })
}

/// What an endpoint slot stands for, as an affine function of the decision variables.
fn endpoint_affine(
    layouts: &[PhaseLayout],
    param_offset: usize,
    s: &EndpointSlot,
) -> Result<Affine, TranscriptionError> {
    Ok(match s {
        EndpointSlot::Initial { phase, state } => Affine::var(layouts[*phase].state_var(0, *state)),
        EndpointSlot::Final { phase, state } => {
            let l = &layouts[*phase];
            Affine::var(l.state_var(l.num_points() - 1, *state))
        }
        EndpointSlot::T0(p) => layouts[*p].t0.affine(),
        EndpointSlot::Tf(p) => layouts[*p].tf.affine(),
        EndpointSlot::Integral { phase, index } => Affine::var(layouts[*phase].q_offset + index),
        EndpointSlot::Parameter(k) => Affine::var(param_offset + k),
        EndpointSlot::Sample { phase, state, time } => {
            sample_affine(&layouts[*phase], *state, *time)?
        }
    })
}

/// One row per event, each an element over the endpoint slots; returns their rows.
fn push_events(b: &mut Builder, problem: &Problem, ep_slots: &[(usize, Affine)]) -> Vec<usize> {
    let mut event_rows = Vec::with_capacity(problem.events.len());
    for ev in &problem.events {
        let t = b.tape(&ev.tape);
        let r = b.row(ev.bounds.lo(), ev.bounds.hi(), format!("event {}", ev.name));
        event_rows.push(r);
        b.raw_elements.push(RawElement {
            kernel: Kernel::Expr(t),
            targets: vec![Target::Row(r)],
            weight: 1.0,
            nslots: ep_slots.len(),
            slots: ep_slots.to_vec(),
            scale: Affine::constant(1.0),
        });
    }
    event_rows
}

/// One linear row `a − b = 0` per link, none where both sides are the same constant; an
/// error where they are different constants.
fn push_links(
    b: &mut Builder,
    problem: &Problem,
    layouts: &[PhaseLayout],
    param_offset: usize,
) -> Result<(), TranscriptionError> {
    for l in &problem.links {
        let a = endpoint_affine(layouts, param_offset, &l.a)?;
        let bb = endpoint_affine(layouts, param_offset, &l.b)?;
        let d = Affine::scaled_sum(&a, 1.0, &bb, -1.0);
        if d.terms.is_empty() {
            if d.c0.abs() > 1e-12 {
                return Err(TranscriptionError::Linkage(format!(
                    "{:?} and {:?} are fixed to different values",
                    l.a, l.b
                )));
            }
            continue;
        }
        let r = b.row(0.0, 0.0, format!("linkage {:?} = {:?}", l.a, l.b));
        b.row_const[r] = d.c0;
        for &(v, c) in &d.terms {
            b.linear.push((r, v, c));
        }
    }
    Ok(())
}

/// One objective element per objective term; returns the elements of each term name.
fn push_objective(
    b: &mut Builder,
    problem: &Problem,
    ep_slots: &[(usize, Affine)],
) -> TermElements {
    let mut term_elements: TermElements = Vec::new();
    for term in &problem.objective {
        let t = b.tape(&term.tape);
        let idx = b.raw_elements.len();
        b.raw_elements.push(RawElement {
            kernel: Kernel::Expr(t),
            targets: vec![Target::Objective],
            weight: term.weight,
            nslots: ep_slots.len(),
            slots: ep_slots.to_vec(),
            scale: Affine::constant(1.0),
        });
        match term_elements.iter_mut().find(|(n, _, _)| *n == term.name) {
            Some(e) => e.2.push(idx),
            None => term_elements.push((term.name.clone(), term.weight, vec![idx])),
        }
    }
    term_elements
}

/// The events, the linkage rows and the objective; returns the event rows and the objective
/// elements of each term.
pub(super) fn push_endpoint_rows(
    b: &mut Builder,
    problem: &Problem,
    layouts: &[PhaseLayout],
    param_offset: usize,
) -> Result<(Vec<usize>, TermElements), TranscriptionError> {
    let ep: Vec<Affine> = problem
        .endpoint_slots
        .iter()
        .map(|s| endpoint_affine(layouts, param_offset, s))
        .collect::<Result<_, _>>()?;
    let ep_slots: Vec<(usize, Affine)> = ep.into_iter().enumerate().collect();
    let event_rows = push_events(b, problem, &ep_slots);
    push_links(b, problem, layouts, param_offset)?;
    let term_elements = push_objective(b, problem, &ep_slots);
    Ok((event_rows, term_elements))
}
