//! The shoulder's muscle elements: their activation dynamics, and their force through the
//! element's contraction model, chosen per element (`muscle_model:` and `muscle_models:` in
//! the model file) from the registry of [`crate::biomech::contraction`] (DAS3's Hill model,
//! De Groote 2016 with a rigid tendon, …).
//!
//! For inverse problems every model is used in its rigid-tendon form
//! ([`Element::line_force`]): the fibre length follows from the path length minus the tendon
//! slack length, and the force is affine in the activation at a known state, F = A a + P.

use super::Element;
pub use crate::biomech::contraction::das3::Das3Forces;
use crate::biomech::contraction::Contraction;
pub use crate::biomech::contraction::ContractionModel;
use num_dual::DualNum;

impl Element {
    /// DAS3's activation dynamics ȧ = (e/τ_a + (1 − e)/τ_d)(e − a).
    pub fn activation_rate<D: DualNum<Primitive = f64> + Copy>(&self, e: D, a: D) -> D {
        let (ta, td) = self.tau;
        (e / ta + (-e + 1.0) / td) * (e - a)
    }

    /// Rigid-tendon force along the path (N) at activation `a`, path length `length` (m) and
    /// lengthening velocity `velocity` (m/s), with the element's own contraction model.
    pub fn line_force<D: DualNum<Primitive = f64> + Copy>(
        &self,
        a: D,
        length: D,
        velocity: D,
    ) -> D {
        self.model.line_force(self, a, length, velocity)
    }

    /// F = A a + P of [`Element::line_force`] at a known length and velocity: (A, P).
    pub fn affine_force(&self, length: f64, velocity: f64) -> (f64, f64) {
        self.model.affine_force(self, length, velocity)
    }
}

/// A pathless DAS3 element for the contraction models' unit tests.
#[cfg(test)]
pub(crate) fn test_element(pennation: f64) -> Element {
    Element {
        name: "m".into(),
        group: "g".into(),
        path: vec![],
        wraps: vec![],
        max_isometric_force: 500.0,
        optimal_fiber_length: 0.1,
        tendon_slack_length: 0.05,
        pennation,
        tau: (0.014, 0.05),
        pee_slack: 1.0,
        vmax: 10.0,
        model: ContractionModel::Das3,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn element(pennation: f64) -> Element {
        test_element(pennation)
    }

    #[test]
    fn rigid_tendon_forces_are_affine_in_activation() {
        for model in [ContractionModel::Das3, ContractionModel::DeGroote] {
            let mut e = element(0.2);
            e.model = model;
            let (l, v) = (0.16, -0.05);
            let (a1, p) = e.affine_force(l, v);
            let mid = e.line_force(0.37, l, v);
            assert!((mid - (p + 0.37 * a1)).abs() < 1e-9, "{model:?}");
            assert!(a1 > 0.0);
        }
    }
}
