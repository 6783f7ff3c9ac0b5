//! Reused buffers for the element evaluations, so that an NLP callback allocates nothing per
//! element: one set of vectors per number type (f64, and each dual type an element's size
//! asks for), kept between elements and between callbacks.
//!
//! A profile of the squat at 80 intervals (issue 24) had a fifth of the callbacks' time in
//! malloc, free, memmove and page faults: four to six fresh vectors per element and pass,
//! some of them of 1 kB duals.

use crate::biomech::Workspace;

/// The vectors of one number type.
pub(super) struct Bufs<D> {
    /// The element's local variables (seeded).
    pub(super) z: Vec<D>,
    /// The kernel's outputs.
    pub(super) out: Vec<D>,
    /// The kernel's slots.
    pub(super) slots: Vec<D>,
    /// The tape's registers.
    pub(super) ws: Vec<D>,
}

impl<D> Default for Bufs<D> {
    fn default() -> Self {
        Bufs {
            z: Vec::new(),
            out: Vec::new(),
            slots: Vec::new(),
            ws: Vec::new(),
        }
    }
}

/// Buffers of every number type met so far (in a [`Workspace`], keyed by type).
#[derive(Default)]
pub(super) struct Pools(Workspace);

/// The pools, plus f64 work vectors.
#[derive(Default)]
pub(super) struct Scratch {
    /// Per number type.
    pub(super) pools: Pools,
    /// Gradients of an element's outputs (`k * n + j`).
    pub(super) grads: Vec<f64>,
    /// Values of an element's outputs.
    pub(super) values: Vec<f64>,
    /// Multipliers of an element's outputs.
    pub(super) mult: Vec<f64>,
    /// Multipliers times the element's weight (closed-form Hessians).
    pub(super) nu: Vec<f64>,
    /// Slot values (closed-form derivatives).
    pub(super) slot: Vec<f64>,
    /// The model's buffers for the closed-form derivatives.
    pub(super) ws: Workspace,
    /// The sums of the chunks of heavy elements this thread evaluates (`for_elements`), kept
    /// for their capacity.
    pub(super) chunks: Vec<Vec<f64>>,
}

/// A copy starts with empty buffers: they hold no state, only capacity.
impl Clone for Scratch {
    fn clone(&self) -> Self {
        Scratch::default()
    }
}

impl std::fmt::Debug for Scratch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Scratch({} number types)", self.pools.0.len())
    }
}

impl Pools {
    /// The buffers for number type `D` (made on first use).
    pub(super) fn bufs<D: Send + 'static>(&mut self) -> &mut Bufs<D> {
        self.0.get::<Bufs<D>>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use num_dual::DualSVec64;

    #[test]
    fn each_type_has_its_own_buffers_and_keeps_them() {
        let mut s = Pools::default();
        s.bufs::<f64>().z.extend([1.0, 2.0]);
        s.bufs::<DualSVec64<3>>().z.push(DualSVec64::from_re(5.0));
        assert_eq!(s.bufs::<f64>().z, vec![1.0, 2.0]);
        assert_eq!(s.bufs::<DualSVec64<3>>().z.len(), 1);
        assert_eq!(s.bufs::<DualSVec64<3>>().z[0].re, 5.0);
        assert!(s.bufs::<DualSVec64<4>>().z.is_empty());
    }
}
