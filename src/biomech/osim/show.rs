//! What `ocp model show X.osim` prints: every muscle's length and moment arms at a posture, and
//! the body origins (also as `moment_arms.csv` and `landmarks.csv`).

use super::skeleton::MotionType;
use super::OsimModel;
use crate::biomech::multibody::Spatial;
use crate::biomech::shoulder::Csv;
use crate::spec::SpecError;
use num_dual::{Dual64, DualNum};
use std::path::Path;

impl OsimModel {
    /// Every coordinate at its default value, the coupled ones following their couplers.
    pub fn default_posture(&self) -> Vec<f64> {
        let mut q: Vec<f64> = self
            .skeleton
            .coordinates
            .iter()
            .map(|c| c.default_value)
            .collect();
        self.follow_couplers(&mut q);
        q
    }

    /// Sets every coupled coordinate from its independent one.
    pub fn follow_couplers<D: DualNum<Primitive = f64> + Copy>(&self, q: &mut [D]) {
        for k in &self.skeleton.couplers {
            q[k.dependent] = k.function.value(q[k.independent]);
        }
    }

    /// A posture from a CSV with rows `coordinate,value` (degrees for angles, metres for
    /// translations); coordinates not listed keep their default values.
    pub fn read_posture(&self, file: &Path) -> Result<Vec<f64>, SpecError> {
        let mut q = self.default_posture();
        let coords = &self.skeleton.coordinates;
        let names: Vec<&str> = coords.iter().map(|c| c.name.as_str()).collect();
        for (j, v) in Csv::read(file)?.named_values(&names, "value")? {
            q[j] = match coords[j].motion_type {
                MotionType::Translational => v,
                _ => v.to_radians(),
            };
        }
        self.follow_couplers(&mut q);
        Ok(q)
    }

    /// Lengths (over the wrap objects) and moment arms −dl/dq about
    /// every independent coordinate, the coupled ones following (OpenSim's convention).
    pub fn lengths_and_moment_arms(&self, q: &[f64]) -> (Vec<f64>, Vec<Vec<f64>>) {
        let n = q.len();
        let dependent: Vec<bool> = (0..n)
            .map(|c| self.skeleton.couplers.iter().any(|k| k.dependent == c))
            .collect();
        let mb = &self.skeleton.multibody;
        let zero = vec![0.0; n];
        let k = mb.kinematics::<f64, Spatial>(q, &zero);
        let lengths = (0..self.muscles.len())
            .map(|i| self.muscle_length(&k, q, i))
            .collect();
        let mut arms = vec![vec![0.0; n]; self.muscles.len()];
        for j in (0..n).filter(|&j| !dependent[j]) {
            let mut qd: Vec<Dual64> = q.iter().map(|&v| Dual64::from(v)).collect();
            qd[j] = qd[j].derivative();
            self.follow_couplers(&mut qd);
            let zd = vec![Dual64::from(0.0); n];
            let kd = mb.kinematics::<Dual64, Spatial>(&qd, &zd);
            for (i, a) in arms.iter_mut().enumerate() {
                a[j] = -self.muscle_length(&kd, &qd, i).eps;
            }
        }
        (lengths, arms)
    }

    /// The summary `ocp model show` prints; with `dir`, also the tables.
    pub fn show(&self, q: &[f64], dir: Option<&Path>) -> std::io::Result<serde_json::Value> {
        let mb = &self.skeleton.multibody;
        let zero = vec![0.0; q.len()];
        let k = mb.kinematics::<f64, Spatial>(q, &zero);
        let (lengths, arms) = self.lengths_and_moment_arms(q);
        let coords = &self.skeleton.coordinates;
        if let Some(dir) = dir {
            std::fs::create_dir_all(dir)?;
            let mut csv = String::from("muscle,length_m,wrap_objects");
            for c in coords {
                csv.push_str(&format!(",arm_{}_mm", c.name));
            }
            csv.push('\n');
            for (i, m) in self.muscles.iter().enumerate() {
                let wraps: Vec<&str> = m
                    .wraps
                    .iter()
                    .map(|w| self.wrap_objects[w.object].name.as_str())
                    .collect();
                csv.push_str(&format!("{},{:.6},{}", m.name, lengths[i], wraps.join(" ")));
                for a in &arms[i] {
                    csv.push_str(&format!(",{:.3}", a * 1000.0));
                }
                csv.push('\n');
            }
            crate::io::atomic_write(&dir.join("moment_arms.csv"), csv.as_bytes())?;
            let mut l = String::from("body,x_m,y_m,z_m\n");
            for (name, b) in &self.skeleton.bodies {
                let p = k.origin[*b];
                l.push_str(&format!("{name},{:.6},{:.6},{:.6}\n", p[0], p[1], p[2]));
            }
            crate::io::atomic_write(&dir.join("landmarks.csv"), l.as_bytes())?;
        }
        let wrapped = self.muscles.iter().filter(|m| !m.wraps.is_empty()).count();
        Ok(serde_json::json!({
            "model": self.name,
            "coordinates": coords.iter().zip(q).enumerate().map(|(i, (c, v))| serde_json::json!({
                "name": c.name,
                "motion_type": c.motion_type.name(),
                "value": v,
                "range": c.range,
                "coupled": self.skeleton.couplers.iter().any(|k| k.dependent == i),
            })).collect::<Vec<_>>(),
            "bodies": self.skeleton.bodies.len(),
            "muscles": self.muscles.iter().enumerate().map(|(i, m)| serde_json::json!({
                "muscle": m.name,
                "class": m.class,
                "length_m": lengths[i],
                "moment_arms_m": coords.iter().zip(&arms[i]).filter(|(_, a)| a.abs() > 1e-12)
                    .map(|(c, a)| (c.name.clone(), *a))
                    .collect::<std::collections::BTreeMap<_, _>>(),
            })).collect::<Vec<_>>(),
            "wrapped_muscles": wrapped,
            "warnings": self.warnings,
        }))
    }
}
