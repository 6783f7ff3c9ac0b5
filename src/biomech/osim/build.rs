//! An OpenSim model as our musculoskeletal [`Model`]: the tree on the independent
//! coordinates (each coupled coordinate follows its coupler, in the joints and in the muscle
//! paths), the muscles as De Groote 2016 muscles with a rigid tendon
//! ([`OsimMuscle::de_groote`](super::OsimMuscle::de_groote)) on their OpenSim paths and wrap
//! objects, and each coordinate's range as its bounds (as Moco bounds them, clamped or not).

use super::{MotionType, OsimModel};
use crate::biomech::geometry::PathCoordinate;
use crate::biomech::model::{Model, Muscle};
use crate::biomech::muscle::Activation;
use crate::biomech::{CoordinateSpec, ModelSettings};

impl OsimModel {
    /// The model to solve with, with `settings` applied (checked by the caller,
    /// [`ModelSettings::check`]; De Groote's activation constants unless they say otherwise).
    /// The speed of coordinate `q` is named `u_q`.
    pub fn to_model(&self, settings: &ModelSettings) -> Model {
        let sk = &self.skeleton;
        let (multibody, kept) = sk.independent_multibody();
        let mut solved = vec![usize::MAX; sk.coordinates.len()];
        for (i, &c) in kept.iter().enumerate() {
            solved[c] = i;
        }
        let path_coordinates = sk
            .coordinates
            .iter()
            .enumerate()
            .map(
                |(c, coord)| match sk.couplers.iter().find(|k| k.dependent == c) {
                    None => PathCoordinate {
                        solved: solved[c],
                        function: None,
                        range: coord.range,
                    },
                    Some(k) => PathCoordinate {
                        solved: solved[k.independent],
                        function: Some(k.function.clone()),
                        range: coord.range,
                    },
                },
            )
            .collect();
        let coordinates = kept
            .iter()
            .map(|&c| {
                let co = &sk.coordinates[c];
                let [lo, hi] = co.range;
                CoordinateSpec {
                    name: co.name.clone(),
                    speed: format!("u_{}", co.name),
                    lower: Some(lo),
                    upper: Some(hi),
                    speed_lower: None,
                    speed_upper: None,
                }
            })
            .collect();
        let muscles = self
            .muscles
            .iter()
            .map(|m| Muscle {
                name: m.name.clone(),
                params: m.de_groote(),
                path: m.points.clone(),
                wraps: m.wraps.clone(),
            })
            .collect();
        let mut model = Model::new(
            self.name.clone(),
            multibody,
            coordinates,
            muscles,
            Activation::default(),
            self.wrap_objects.clone(),
            path_coordinates,
        );
        settings.apply(&mut model);
        model
    }

    /// The model to solve with (default settings) and its model file in the 3-D form
    /// ([`spatial_file`](crate::biomech::spatial_file)), `header` as its leading comment; its
    /// path coordinates are named after this model's coordinates.
    pub fn model_file(&self, header: &str) -> Result<(Model, String), String> {
        let model = self.to_model(&ModelSettings::default());
        let names: Vec<String> = self
            .skeleton
            .coordinates
            .iter()
            .map(|c| c.name.clone())
            .collect();
        let text = crate::biomech::spatial_file::to_yaml(&model, Some(&names), header)?;
        Ok((model, text))
    }

    /// Whether coordinate `c` is an angle (else a length, m).
    pub fn is_angle(&self, c: usize) -> bool {
        self.skeleton.coordinates[c].motion_type != MotionType::Translational
    }
}
