//! The structure of the Jacobian and of the Hessian, from the elements' structure alone:
//! which variables each slot depends on and which slot pairs each kernel couples
//! nonlinearly. Nonzeros are numbered in the order they are first met: the constant
//! Jacobian entries first, then element by element.

use super::{Affine, Element, Kernel, Target};
use crate::expr::Tape;
use std::collections::HashMap;

/// An element as the rows add it: its slots as affine functions of global variables.
pub(super) struct RawElement {
    /// What it evaluates.
    pub(super) kernel: Kernel,
    /// One target per output.
    pub(super) targets: Vec<Target>,
    /// Constant factor.
    pub(super) weight: f64,
    /// Number of slots the kernel reads from.
    pub(super) nslots: usize,
    /// (slot, its value).
    pub(super) slots: Vec<(usize, Affine)>,
    /// The affine scale factor.
    pub(super) scale: Affine,
}

impl Kernel {
    /// Number of outputs.
    pub(super) fn outputs(&self) -> usize {
        match self {
            Kernel::Expr(_) => 1,
            Kernel::Model(t) => t.outputs(),
        }
    }
    /// The slots the kernel reads, sorted.
    pub(super) fn inputs(&self, tapes: &[Tape]) -> Vec<usize> {
        match self {
            Kernel::Expr(t) => {
                let mut v = tapes[*t].inputs().to_vec();
                v.sort_unstable();
                v.dedup();
                v
            }
            Kernel::Model(t) => t.inputs(),
        }
    }
    /// The slots output `k` reads, sorted (None: all of [`Kernel::inputs`]).
    pub(super) fn output_inputs(&self, k: usize) -> Option<Vec<usize>> {
        match self {
            Kernel::Expr(_) => None,
            Kernel::Model(t) => t.output_inputs(k),
        }
    }
    /// Slot pairs with a possibly nonzero second derivative (lower triangle by slot).
    pub(super) fn hessian_pairs(&self, tapes: &[Tape]) -> Vec<(usize, usize)> {
        match self {
            Kernel::Expr(t) => tapes[*t].hessian_pairs().to_vec(),
            Kernel::Model(t) => t.hessian_pairs(),
        }
    }
}

/// Moves every constraint element that is affine in the decision variables into the constant
/// Jacobian entries `linear` ((row, variable, coefficient)) and the rows' constants
/// `row_const`: an expression affine by its ops ([`Tape::affine_form`]) with a constant scale,
/// such as the defect dynamics q̇ = u or the implicit form's u̇ = a. Such an element's
/// Jacobian is constant and its Hessian empty, so it costs nothing per callback once folded.
/// Returns the elements left and, for each element of `raw`, its index among them (None
/// when folded).
pub(super) fn fold_affine(
    raw: Vec<RawElement>,
    tapes: &[Tape],
    linear: &mut Vec<(usize, usize, f64)>,
    row_const: &mut [f64],
) -> (Vec<RawElement>, Vec<Option<usize>>) {
    let mut kept = Vec::with_capacity(raw.len());
    let mut index = Vec::with_capacity(raw.len());
    for re in raw {
        let form = match (&re.kernel, &re.targets[..]) {
            (Kernel::Expr(t), [Target::Row(r)]) if re.scale.terms.is_empty() => {
                tapes[*t].affine_form().map(|f| (*r, f))
            }
            _ => None,
        };
        let Some((r, (c0, terms))) = form else {
            index.push(Some(kept.len()));
            kept.push(re);
            continue;
        };
        let w = re.weight * re.scale.c0;
        let mut constant = c0;
        for &(s, c) in &terms {
            // a slot the element does not set reads 0 (as in `Ctx::eval`)
            if let Some((_, a)) = re.slots.iter().find(|(k, _)| *k == s) {
                constant += c * a.c0;
                linear.extend(a.terms.iter().map(|&(v, cv)| (r, v, w * c * cv)));
            }
        }
        row_const[r] += w * constant;
        index.push(None);
    }
    (kept, index)
}

/// An element's slots in local variables: (slot, constant, [(local var, coefficient)]).
type LocalSlots = Vec<(usize, f64, Vec<(usize, f64)>)>;

/// The slots `re`'s kernel reads, the global variable of each local variable (those slots'
/// and the scale's, sorted), and the slots and the scale in local variables.
fn localise(re: &RawElement, tapes: &[Tape]) -> (Vec<usize>, LocalSlots, (f64, Vec<(usize, f64)>)) {
    let inputs = re.kernel.inputs(tapes);
    let used: Vec<&(usize, Affine)> = re
        .slots
        .iter()
        .filter(|(s, _)| inputs.binary_search(s).is_ok())
        .collect();
    let mut vars: Vec<usize> = used
        .iter()
        .flat_map(|(_, a)| a.terms.iter().map(|t| t.0))
        .chain(re.scale.terms.iter().map(|t| t.0))
        .collect();
    vars.sort_unstable();
    vars.dedup();
    let local = |v: usize| vars.binary_search(&v).expect("present");
    let slots: LocalSlots = used
        .iter()
        .map(|(s, a)| {
            (
                *s,
                a.c0,
                a.terms.iter().map(|&(v, c)| (local(v), c)).collect(),
            )
        })
        .collect();
    let scale = (
        re.scale.c0,
        re.scale
            .terms
            .iter()
            .map(|&(v, c)| (local(v), c))
            .collect::<Vec<_>>(),
    );
    (vars, slots, scale)
}

/// The structural Hessian pairs of an element in local variables ((larger, smaller), sorted):
/// the kernel's slot pairs, and with an affine scale its variables with every slot variable.
fn local_hessian_pairs(
    kernel: &Kernel,
    slots: &LocalSlots,
    scale: &(f64, Vec<(usize, f64)>),
    tapes: &[Tape],
) -> Vec<(usize, usize)> {
    let slot_vars = |s: usize| -> Vec<usize> {
        slots
            .iter()
            .find(|x| x.0 == s)
            .map(|x| x.2.iter().map(|t| t.0).collect())
            .unwrap_or_default()
    };
    let mut pairs: Vec<(usize, usize)> = Vec::new();
    for (sa, sb) in kernel.hessian_pairs(tapes) {
        for &a in &slot_vars(sa) {
            for &bb in &slot_vars(sb) {
                pairs.push((a.max(bb), a.min(bb)));
            }
        }
    }
    if !scale.1.is_empty() {
        let all: Vec<usize> = slots.iter().flat_map(|x| x.2.iter().map(|t| t.0)).collect();
        // d²(s·f)/ds dv = df/dv; d²(s·f)/dv² = 2 df/dv when s depends on v too
        for &(a, _) in &scale.1 {
            for &bb in &all {
                pairs.push((a.max(bb), a.min(bb)));
            }
        }
    }
    pairs.sort_unstable();
    pairs.dedup();
    pairs
}

/// An element's Jacobian entry for a local variable that its output does not read
/// ([`Kernel::output_inputs`]): structurally zero, no nonzero.
pub(super) const NO_ENTRY: usize = usize::MAX;

/// Which local variables output `k` reads (None: all): those of its slots, and the scale's.
fn output_locals(
    kernel: &Kernel,
    k: usize,
    slots: &LocalSlots,
    scale: &(f64, Vec<(usize, f64)>),
    nvars: usize,
) -> Option<Vec<bool>> {
    let ins = kernel.output_inputs(k)?;
    let mut reads = vec![false; nvars];
    for (s, _, terms) in slots {
        if ins.binary_search(s).is_ok() {
            terms.iter().for_each(|&(l, _)| reads[l] = true);
        }
    }
    scale.1.iter().for_each(|&(l, _)| reads[l] = true);
    Some(reads)
}

/// The Jacobian and Hessian structure with the finished elements.
pub(super) struct Structure {
    /// (row, Jacobian nonzero, coefficient) of the constant Jacobian entries.
    pub(super) linear: Vec<(usize, usize, f64)>,
    /// Row of each Jacobian nonzero.
    pub(super) jac_rows: Vec<usize>,
    /// Column of each Jacobian nonzero.
    pub(super) jac_cols: Vec<usize>,
    /// Row of each Hessian nonzero (lower triangle).
    pub(super) hess_rows: Vec<usize>,
    /// Column of each Hessian nonzero.
    pub(super) hess_cols: Vec<usize>,
    /// The elements with their local variables and nonzeros.
    pub(super) elements: Vec<Element>,
    /// Jacobian nonzero of each (row, column).
    jmap: HashMap<(usize, usize), usize>,
    /// Hessian nonzero of each (row, column).
    hmap: HashMap<(usize, usize), usize>,
}

impl Structure {
    /// Numbers the nonzeros of the constant entries `linear` ((row, variable, coefficient)),
    /// then of each element, and finishes the elements.
    pub(super) fn build(
        linear: &[(usize, usize, f64)],
        raw_elements: Vec<RawElement>,
        tapes: &[Tape],
    ) -> Structure {
        let mut st = Structure {
            linear: Vec::with_capacity(linear.len()),
            jac_rows: Vec::new(),
            jac_cols: Vec::new(),
            hess_rows: Vec::new(),
            hess_cols: Vec::new(),
            elements: Vec::with_capacity(raw_elements.len()),
            jmap: HashMap::new(),
            hmap: HashMap::new(),
        };
        for &(r, v, c) in linear {
            let k = st.jac_index(r, v);
            st.linear.push((r, k, c));
        }
        for re in raw_elements {
            let el = st.element(re, tapes);
            st.elements.push(el);
        }
        st
    }

    /// The Jacobian nonzero at (r, c), new if it has none yet.
    fn jac_index(&mut self, r: usize, c: usize) -> usize {
        let (rows, cols) = (&mut self.jac_rows, &mut self.jac_cols);
        *self.jmap.entry((r, c)).or_insert_with(|| {
            rows.push(r);
            cols.push(c);
            rows.len() - 1
        })
    }

    /// The Hessian nonzero at the global pair (a, b), new if it has none yet.
    fn hess_index(&mut self, a: usize, b: usize) -> usize {
        let key = (a.max(b), a.min(b));
        let (rows, cols) = (&mut self.hess_rows, &mut self.hess_cols);
        *self.hmap.entry(key).or_insert_with(|| {
            rows.push(key.0);
            cols.push(key.1);
            rows.len() - 1
        })
    }

    /// Finishes an element: its local variables, its Jacobian nonzeros (or gradient indices)
    /// per output and its Hessian nonzeros.
    fn element(&mut self, re: RawElement, tapes: &[Tape]) -> Element {
        let (vars, slots, scale) = localise(&re, tapes);
        let jac: Vec<Vec<usize>> = re
            .targets
            .iter()
            .enumerate()
            .map(|(k, t)| match t {
                Target::Row(r) => {
                    let reads = output_locals(&re.kernel, k, &slots, &scale, vars.len());
                    vars.iter()
                        .enumerate()
                        .map(|(l, &v)| match &reads {
                            Some(m) if !m[l] => NO_ENTRY,
                            _ => self.jac_index(*r, v),
                        })
                        .collect()
                }
                Target::Objective => vars.clone(),
            })
            .collect();
        let hess: Vec<(usize, usize, usize)> =
            local_hessian_pairs(&re.kernel, &slots, &scale, tapes)
                .into_iter()
                .map(|(la, lb)| (la, lb, self.hess_index(vars[la], vars[lb])))
                .collect();
        debug_assert_eq!(re.targets.len(), re.kernel.outputs());
        Element {
            kernel: re.kernel,
            targets: re.targets,
            weight: re.weight,
            nslots: re.nslots,
            slots,
            scale,
            vars,
            jac,
            hess,
        }
    }
}
