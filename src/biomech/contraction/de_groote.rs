//! `de_groote`: De Groote et al. (2016) curves with a rigid tendon
//! ([`crate::biomech::muscle`]), with the element's F0, l0, tendon slack length, pennation and
//! v_max = `vmax` · l0.

use super::Contraction;
use crate::biomech::muscle::MuscleParams;
use crate::biomech::shoulder::Element;
use num_dual::DualNum;

/// De Groote 2016, rigid tendon.
#[derive(Debug, Clone, Copy)]
pub struct DeGroote;

impl Element {
    /// The De Groote parameters of this element.
    pub fn de_groote(&self) -> MuscleParams {
        MuscleParams {
            max_isometric_force: self.max_isometric_force,
            optimal_fiber_length: self.optimal_fiber_length,
            tendon_slack_length: self.tendon_slack_length,
            pennation_angle: self.pennation,
            max_contraction_velocity: self.vmax * self.optimal_fiber_length,
            passive_fiber_force: true,
            ..MuscleParams::default()
        }
    }
}

impl Contraction for DeGroote {
    fn line_force<D: DualNum<Primitive = f64> + Copy>(
        &self,
        e: &Element,
        a: D,
        length: D,
        velocity: D,
    ) -> D {
        e.de_groote().state(a, length, velocity).force
    }
}
