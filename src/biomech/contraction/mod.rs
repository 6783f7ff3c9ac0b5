//! The registry of muscle contraction models: what a model computes for one muscle element
//! ([`Contraction`]), each model in its own file, and [`ContractionModel`], the per-element
//! choice (`muscle_model:` and `muscle_models:` of a shoulder model file).
//!
//! A new model is its file here (a unit struct implementing [`Contraction`]) plus one line in
//! the `contraction_models!` list at the end of this file: the line declares the file's
//! module and adds the variant (`<module>` in the model file, in list order in serde's
//! "expected" listing) with the dispatch to the model.
//!
//! For inverse problems and the OCP every model is used in its rigid-tendon form
//! ([`Contraction::line_force`]): the fibre length follows from the path length minus the
//! tendon slack length, and the force is affine in the activation at a known state,
//! F = A a + P ([`Contraction::affine_force`]).

use crate::biomech::shoulder::Element;
use num_dual::DualNum;
use serde::{Deserialize, Serialize};

/// What a contraction model computes for one muscle element.
pub trait Contraction {
    /// Rigid-tendon force along the path (N) of element `e` at activation `a`, path length
    /// `length` (m) and lengthening velocity `velocity` (m/s).
    fn line_force<D: DualNum<Primitive = f64> + Copy>(
        &self,
        e: &Element,
        a: D,
        length: D,
        velocity: D,
    ) -> D;

    /// F = A a + P of [`Contraction::line_force`] at a known length and velocity: (A, P)
    /// (by default from the forces at a = 0 and a = 1, exact for a force affine in a).
    fn affine_force(&self, e: &Element, length: f64, velocity: f64) -> (f64, f64) {
        let p = self.line_force(e, 0.0, length, velocity);
        (self.line_force(e, 1.0, length, velocity) - p, p)
    }
}

/// Declares the models' modules and generates [`ContractionModel`], one variant per model
/// (named as the model's unit struct, written as its module's name in the model file), with
/// [`Contraction`] dispatched to the variant's model.
macro_rules! contraction_models {
    ($($(#[$attr:meta])* $variant:ident => $module:ident,)*) => {
        $(pub mod $module;)*

        /// Which contraction model an element uses.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
        #[serde(rename_all = "snake_case")]
        pub enum ContractionModel {
            $(
                $(#[$attr])*
                #[doc = concat!("`", stringify!($module), "`: [`", stringify!($module), "::",
                    stringify!($variant), "`].")]
                $variant,
            )*
        }

        impl Contraction for ContractionModel {
            fn line_force<D: DualNum<Primitive = f64> + Copy>(
                &self,
                e: &Element,
                a: D,
                length: D,
                velocity: D,
            ) -> D {
                match self {
                    $(ContractionModel::$variant => {
                        $module::$variant.line_force(e, a, length, velocity)
                    })*
                }
            }

            fn affine_force(&self, e: &Element, length: f64, velocity: f64) -> (f64, f64) {
                match self {
                    $(ContractionModel::$variant => {
                        $module::$variant.affine_force(e, length, velocity)
                    })*
                }
            }
        }
    };
}

// The registered models (the first, marked `#[default]`, is the model file's default).
contraction_models! {
    #[default] Das3 => das3,
    DeGroote => de_groote,
}
