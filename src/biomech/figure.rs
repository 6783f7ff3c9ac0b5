//! Stick figures of models for the report's animation: the bones (lines between joint
//! centres) and the muscle paths at one posture, in world coordinates (m), and the scenery
//! that does not move (the floor, the thorax ellipsoid).
//!
//! Drawing only: a wrapped path is drawn through its tangent points (the arc over a wrap
//! object as a chord), and a DAS3 element straight through its path points.

use super::model::Model;
use super::multibody::{Kinematics, Spatial};
use super::shoulder::Shoulder;
use serde::{Deserialize, Serialize};

/// A model drawn at one posture.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Figure {
    /// Bones: the two ends of each line (m).
    pub bones: Vec<[[f64; 3]; 2]>,
    /// Every muscle's path as a polyline (m), in the model's muscle order.
    pub muscles: Vec<Vec<[f64; 3]>>,
}

impl Model {
    /// The model at coordinates `q`: a bone from every body's joint centre to its parent's
    /// (and, for a body without children, from its joint centre through twice its centre of
    /// mass), and the muscle paths.
    pub fn figure(&self, q: &[f64]) -> Figure {
        let mb = &self.multibody;
        let zero = vec![0.0; q.len()];
        let k: Kinematics<f64, Spatial> = mb.kinematics(q, &zero);
        let mut bones = Vec::new();
        for (i, b) in mb.bodies.iter().enumerate() {
            let here = k.origin[i];
            match b.parent {
                Some(p) => bones.push([k.origin[p], here]),
                None => bones.push([b.location, here]),
            }
            let leaf = !mb.bodies.iter().any(|c| c.parent == Some(i));
            if leaf && b.com.iter().any(|c| c.abs() > 1e-9) {
                let end = mb.position(&k, Some(i), b.com.map(|c| 2.0 * c));
                bones.push([here, end]);
            }
        }
        bones.retain(|[a, b]| a != b);
        let muscles = (0..self.muscles.len())
            .map(|i| {
                let p = self.spatial_path(&k, q, i);
                p.nodes.iter().map(|n| n.position).collect()
            })
            .collect();
        Figure { bones, muscles }
    }
}

/// The joint centres of DAS3 by body: (body, label).
const DAS3_JOINTS: [(&str, &str); 6] = [
    ("clavicle_1", "SC"),
    ("scapula_1", "AC"),
    ("humerus_1", "GH"),
    ("ulna_r", "HU"),
    ("radius_r", "UR"),
    ("hand_r", "RC"),
];

impl Shoulder {
    /// The joint centres SC, AC, GH, HU, UR and RC that the model has, with their labels.
    pub fn joint_centres(&self, k: &Kinematics<f64, Spatial>) -> Vec<(&'static str, [f64; 3])> {
        DAS3_JOINTS
            .iter()
            .filter_map(|&(body, label)| self.body(body).map(|b| (label, k.origin[b])))
            .collect()
    }

    /// The shoulder at coordinates `q`: the clavicle (SC–AC), the scapula's outline (AC, TS,
    /// AI), the humerus (GH–HU), the forearm and hand (HU–UR–RC), and every element's path.
    pub fn figure(&self, q: &[f64]) -> Figure {
        let k = self.kinematics(q);
        let at = |label: &str, joints: &[(&str, [f64; 3])]| {
            joints.iter().find(|(l, _)| *l == label).map(|(_, p)| *p)
        };
        let joints = self.joint_centres(&k);
        let contacts = self.contact_points(&k);
        let landmark = |label: &str| {
            at(label, &joints).or_else(|| {
                self.contacts
                    .iter()
                    .zip(&contacts)
                    .find(|(c, _)| c.name == label)
                    .map(|(_, p)| *p)
            })
        };
        let chain = [
            ["SC", "AC"],
            ["AC", "TS"],
            ["TS", "AI"],
            ["AI", "AC"],
            ["AC", "GH"],
            ["GH", "HU"],
            ["HU", "UR"],
            ["UR", "RC"],
        ];
        let bones = chain
            .iter()
            .filter_map(|[a, b]| Some([landmark(a)?, landmark(b)?]))
            .collect();
        let muscles = self
            .elements
            .iter()
            .map(|e| {
                e.path
                    .iter()
                    .map(|(b, p)| self.tree.position(&k, *b, *p))
                    .collect()
            })
            .collect();
        Figure { bones, muscles }
    }

    /// The thorax ellipsoid as three ellipses in its principal planes (m).
    pub fn ellipsoid_outline(&self) -> Vec<Vec<[f64; 3]>> {
        let (m, a) = self.ellipsoid;
        let n = 48;
        [(0, 1), (1, 2), (0, 2)]
            .iter()
            .map(|&(i, j)| {
                (0..=n)
                    .map(|s| {
                        let t = std::f64::consts::TAU * s as f64 / n as f64;
                        let mut p = m;
                        p[i] += a[i] * t.cos();
                        p[j] += a[j] * t.sin();
                        p
                    })
                    .collect()
            })
            .collect()
    }
}
