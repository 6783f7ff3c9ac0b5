//! `linear`: force = a F0, whatever the length and velocity (a toy model that shows a new
//! contraction model is one file plus one registry line).

use super::Contraction;
use crate::biomech::shoulder::Element;
use num_dual::DualNum;

/// Force a F0, no state.
#[derive(Debug, Clone, Copy)]
pub struct Linear;

impl Contraction for Linear {
    fn has_state(&self) -> bool {
        false
    }

    fn line_force<D: DualNum<Primitive = f64> + Copy>(
        &self,
        e: &Element,
        a: D,
        _length: D,
        _velocity: D,
    ) -> D {
        a * e.max_isometric_force
    }
}

#[cfg(test)]
mod tests {
    use crate::biomech::contraction::ContractionModel;
    use crate::biomech::shoulder::Element;

    #[test]
    fn linear_force_is_a_times_f0() {
        let model: ContractionModel = serde_yaml::from_str("linear").expect("a registered model");
        let e = Element {
            name: "m".into(),
            group: "g".into(),
            path: vec![],
            wraps: vec![],
            max_isometric_force: 500.0,
            optimal_fiber_length: 0.1,
            tendon_slack_length: 0.05,
            pennation: 0.2,
            tau: (0.014, 0.05),
            pee_slack: 1.0,
            vmax: 10.0,
            model,
        };
        assert_eq!(e.line_force(0.3, 0.16, -0.05), 0.3 * 500.0);
        assert_eq!(e.affine_force(0.16, -0.05), (500.0, 0.0));
    }
}
