//! The glenohumeral joint force as a quantity of the shoulder OCP.
//!
//! The force g of the humerus on the glenoid, in glenoid axes (compression along the glenoid
//! normal `GH_n`, anterior–posterior shear `GH_ap`, superior–inferior shear `GH_si`), is three
//! controls of a shoulder phase, tied at every collocation point to the motion and the muscle
//! forces by three equality rows after the dynamics residuals
//!
//! G(q, u, u̇, a, g) = g + Bᵀ R_sᵀ(q) S(q, u, u̇) + Σ_i F_i(a_i, l_i, ∇_q l_i · u) ∂l_i/∂δ = 0,
//!
//! where S is the force (world) the scapula must exert on the arm (humerus and everything below
//! it) for the motion without muscles (the arm's inverse dynamics), R_s the scapula's rotation,
//! B = [n, ap, si] the glenoid axes (scapula frame), and ∂l_i/∂δ how element i's length changes
//! with a rigid translation δ of the arm along the glenoid axes (its paths, via points and wrap
//! objects moving with it): −F_i ∂l_i/∂δ is the force element i exerts on the arm. The muscle
//! sum is the dynamics' muscle term with δ as three more coordinates, so one pass of duals over
//! (q, δ) gives both, with the same closed-form first and second derivatives
//! ([`ShoulderOcp::muscle_jacobian`], [`ShoulderOcp::muscle_hessian`]).
//!
//! With g a control, the joint force magnitude and the glenoid stability cone
//! (g_ap/tan α_ap)² + (g_si/tan α_si)² ≤ g_n² are expressions of three variables: a path
//! constraint with a 3 × 3 Hessian, where the same quantities as functions of the motion would
//! couple all 138 activations at every point.

use super::ocp::ShoulderOcp;
use super::Kinematics;
use crate::biomech::vec3::{self, V3};
use num_dual::DualNum;

/// The names of the GH force controls of a shoulder phase (N, glenoid axes).
pub const GH_CONTROLS: [&str; 3] = ["GH_n", "GH_ap", "GH_si"];

impl ShoulderOcp {
    /// The glenoid axes (scapula frame) n, ap, si.
    fn glenoid_axes(&self) -> [[f64; 3]; 3] {
        let g = &self.model.glenoid;
        [g.normal, g.anterior_posterior, g.superior_inferior]
    }

    /// The GH body (the arm's root) and the scapula, when the model has both.
    fn gh_bodies(&self) -> Option<(usize, usize)> {
        Some((self.model.gh_body()?, self.model.body("scapula_r")?))
    }

    /// Whether the model has an arm to take the GH force of (a GH body and a scapula).
    pub fn has_gh_joint(&self) -> bool {
        self.gh_bodies().is_some()
    }

    /// Moves the arm (the GH body's subtree) of kinematics `k` by `delta` along the glenoid
    /// axes (nothing without a GH joint).
    pub(super) fn translate_arm<T: DualNum<Primitive = f64> + Copy>(
        &self,
        k: &mut Kinematics<T>,
        delta: [T; 3],
    ) {
        let Some((gh, scapula)) = self.gh_bodies() else {
            return;
        };
        let axes = self.glenoid_axes();
        let local: V3<T> =
            std::array::from_fn(|r| (0..3).fold(T::zero(), |s, c| s + delta[c] * axes[c][r]));
        let world = vec3::mul(&k.rot[scapula], local);
        let inside = self.model.tree.subtree(gh);
        for (o, _) in k.origin.iter_mut().zip(&inside).filter(|(_, i)| **i) {
            *o = vec3::add(*o, world);
        }
    }

    /// The GH rows without muscles, g + Bᵀ R_sᵀ S, from the inverse dynamics' kinematics `k`
    /// and `forces` (the force each body's parent exerts on it, world) (3 outputs).
    pub(super) fn gh_skeleton_rows<D: DualNum<Primitive = f64> + Copy>(
        &self,
        k: &Kinematics<D>,
        forces: &[V3<D>],
        g: &[D],
        out: &mut [D],
    ) {
        let Some((gh, scapula)) = self.gh_bodies() else {
            out.iter_mut().for_each(|o| *o = D::from(f64::NAN));
            return;
        };
        let s = vec3::mul_t(&k.rot[scapula], forces[gh]);
        for (r, axis) in self.glenoid_axes().iter().enumerate() {
            out[r] = g[r] + vec3::dot(s, vec3::constant(*axis));
        }
    }
}
