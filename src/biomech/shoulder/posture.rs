//! Task postures: the posture of the whole shoulder for a humerothoracic task (the humerus's
//! orientation in the thorax, weighted highest), with the girdle as near to a reference (the
//! rhythm) as the closed chain allows: TS and AI on the thorax ellipsoid, the conoid no longer
//! than its reference length (a ligament pulls, it does not push), the joints inside the
//! model's ranges.
//!
//! Solved with Ipopt and exact derivatives: one second-order dual pass (`Dual2SVec64<9>`) over
//! the coordinates and bodies up to the humerus, the contacts and the conoid gives the
//! objective's and the constraints' gradients and Hessians, once per point.

use super::{vec3, Correction, Shoulder};
use crate::nlp::{EvalResult, Nlp, NlpError};
use num_dual::{Dual2SVec64, DualNum};

/// The most coordinates the exact Hessian's dual pass takes: those that move the humerus, the
/// scapula's contact points or the conoid (DAS3: the 9 of SC, AC and GH; the elbow's enter the
/// objective only, in closed form).
const MAX_DOF: usize = 9;

/// Weight of the humerus's orientation: W ‖R_h(q) − R*‖²_F (≈ 4W(1 − cos θ) for an error of
/// θ about one axis) against 1 per rad² for each girdle angle's departure from its reference:
/// a 1° humerus error costs as much as a 26° change of one girdle angle.
pub const HUMERUS_WEIGHT: f64 = 1e3;

/// Weight of the GH angles' departure from their reference when the humerus is kept (they
/// follow from the scapula and the humerus; this only settles the Y-Z-Y gimbal).
pub const GH_WEIGHT: f64 = 1e-2;

/// The GH coordinates (Y-Z-Y) in DAS3's coordinate order.
const GH_COORDINATES: std::ops::Range<usize> = 6..9;

/// How the joint ranges enter a task posture.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Ranges {
    /// Not at all.
    Free,
    /// As bounds: the posture stays inside DAS3's ranges (within Ipopt's bound relaxation,
    /// 1e-8 relative).
    Hard,
}

/// What a task posture asks for.
#[derive(Debug, Clone)]
pub struct Task<'a> {
    /// The reference angles (rad): the girdle's targets, and the humerus's orientation when
    /// `keep_humerus`.
    pub reference: &'a [f64],
    /// Keep the humerus's orientation in the thorax at the reference's (weighted highest).
    pub keep_humerus: bool,
    /// The conoid as a tension-only ligament (length ≤ reference), or at its reference length.
    pub conoid_tension_only: bool,
    /// How the joint ranges enter.
    pub ranges: Ranges,
    /// Where Ipopt starts (default: the reference).
    pub start: Option<&'a [f64]>,
}

impl<'a> Task<'a> {
    /// The task of a motion's frame: the humerus kept, the conoid tension-only, the model's
    /// ranges as bounds, started from `start` (the previous frame) when given.
    pub fn keeping_humerus(reference: &'a [f64], start: Option<&'a [f64]>) -> Task<'a> {
        Task {
            reference,
            keep_humerus: true,
            conoid_tension_only: true,
            ranges: Ranges::Hard,
            start,
        }
    }
}

struct PostureNlp<'a> {
    model: &'a Shoulder,
    task: Task<'a>,
    /// The humerus body and its target rotation.
    humerus: Option<(usize, vec3::M3<f64>)>,
    weights: Vec<f64>,
    /// The coordinates of the dual pass (slot k is coordinate `active[k]`).
    active: Vec<usize>,
    /// The bodies the pass computes: the humerus, the contacts' and the conoid's bodies and
    /// their ancestors.
    bodies: Vec<bool>,
    /// The last point's second-order pass (Ipopt asks for the gradient, the Jacobian and the
    /// Hessian at the same point).
    cache: Option<(Vec<f64>, [Dual2SVec64<MAX_DOF>; 4])>,
}

impl PostureNlp<'_> {
    /// The objective and the three chain functions (F(TS), F(AI), conoid − reference) on `D`.
    fn eval<D: DualNum<Primitive = f64> + Copy>(&self, q: &[D]) -> (D, [D; 3]) {
        let m = self.model;
        let k = m
            .tree
            .kinematics_of::<D, super::multibody::Spatial>(q, &[], Some(&self.bodies));
        let mut f = D::zero();
        for (j, (&a, &b)) in q.iter().zip(self.task.reference).enumerate() {
            f += (a - b) * (a - b) * self.weights[j];
        }
        if let Some((h, target)) = self.humerus {
            for i in 0..3 {
                for j in 0..3 {
                    let d = k.rot[h][i][j] - target[i][j];
                    f += d * d * HUMERUS_WEIGHT;
                }
            }
        }
        let p = m.contact_points(&k);
        let (o, _) = m.tree.point(&k, Some(m.conoid.origin.0), m.conoid.origin.1);
        let (i, _) = m
            .tree
            .point(&k, Some(m.conoid.insertion.0), m.conoid.insertion.1);
        let conoid = vec3::norm(vec3::sub(i, o)) - m.conoid.reference_length;
        (
            f,
            [m.ellipsoid_value(p[0]), m.ellipsoid_value(p[1]), conoid],
        )
    }

    /// Minimum-norm Gauss–Newton steps onto the active chain functions (Ipopt stops at about
    /// 1e-8 of them), moving only the coordinates that are not at a bound.
    fn polish(&mut self, x: &mut [f64]) {
        let n = x.len();
        let (mut lo, mut hi) = (vec![0.0; n], vec![0.0; n]);
        self.variable_bounds(&mut lo, &mut hi);
        let free: Vec<bool> = (0..n)
            .map(|j| x[j] > lo[j] + 1e-9 && x[j] < hi[j] - 1e-9)
            .collect();
        for _ in 0..5 {
            let d = self.second_order(x);
            let rows: Vec<usize> = (0..3)
                .filter(|&r| r < 2 || !self.task.conoid_tension_only || d[3].re > -1e-7)
                .collect();
            if rows.iter().all(|&r| d[r + 1].re.abs() < 1e-14) {
                return;
            }
            let jac: Vec<Vec<f64>> = rows
                .iter()
                .map(|&r| {
                    let g = self.gradient_of(&d[r + 1], x, false);
                    (0..n).map(|j| if free[j] { g[j] } else { 0.0 }).collect()
                })
                .collect();
            let jj: Vec<Vec<f64>> = jac
                .iter()
                .map(|a| {
                    jac.iter()
                        .map(|b| (0..n).map(|k| a[k] * b[k]).sum())
                        .collect()
                })
                .collect();
            let r: Vec<f64> = rows.iter().map(|&r| d[r + 1].re).collect();
            let Some(y) = super::dynamics::solve_dense(jj, r) else {
                return;
            };
            for k in 0..n {
                x[k] -= (0..rows.len()).map(|a| jac[a][k] * y[a]).sum::<f64>();
            }
        }
    }

    /// One second-order pass: value, gradient and Hessian of the objective and the three
    /// constraints (kept for the next call at the same point).
    fn second_order(&mut self, x: &[f64]) -> [Dual2SVec64<MAX_DOF>; 4] {
        if let Some((at, d)) = &self.cache {
            if at.as_slice() == x {
                return *d;
            }
        }
        let mut qd: Vec<Dual2SVec64<MAX_DOF>> =
            x.iter().map(|&v| Dual2SVec64::from_re(v)).collect();
        for (k, &j) in self.active.iter().enumerate() {
            qd[j] = qd[j].derivative(k);
        }
        let (f, c) = self.eval(&qd);
        let d = [f, c[0], c[1], c[2]];
        self.cache = Some((x.to_vec(), d));
        d
    }
}

impl PostureNlp<'_> {
    /// The gradient (all coordinates) of a chain function, or of the objective with the
    /// misfit of the coordinates outside the pass added.
    fn gradient_of(&self, d: &Dual2SVec64<MAX_DOF>, x: &[f64], objective: bool) -> Vec<f64> {
        let g =
            d.v1.unwrap_generic(nalgebra::Const::<1>, nalgebra::Const::<MAX_DOF>);
        let mut out = vec![0.0; x.len()];
        for (k, &j) in self.active.iter().enumerate() {
            out[j] = g[k];
        }
        if objective {
            for j in self.outside() {
                out[j] = 2.0 * self.weights[j] * (x[j] - self.task.reference[j]);
            }
        }
        out
    }

    /// The coordinates outside the dual pass (they enter the objective's misfit only).
    fn outside(&self) -> impl Iterator<Item = usize> + '_ {
        (0..self.task.reference.len()).filter(|j| !self.active.contains(j))
    }
}

fn hessian_of(d: &Dual2SVec64<MAX_DOF>) -> nalgebra::SMatrix<f64, MAX_DOF, MAX_DOF> {
    d.v2.unwrap_generic(nalgebra::Const::<MAX_DOF>, nalgebra::Const::<MAX_DOF>)
}

impl Nlp for PostureNlp<'_> {
    fn num_variables(&self) -> usize {
        self.task.reference.len()
    }
    fn num_constraints(&self) -> usize {
        3
    }
    fn variable_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        for (j, c) in self.model.coordinates.iter().enumerate() {
            (lower[j], upper[j]) = match self.task.ranges {
                Ranges::Free => (f64::NEG_INFINITY, f64::INFINITY),
                Ranges::Hard => c.range,
            };
        }
    }
    fn constraint_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        lower.fill(0.0);
        upper.fill(0.0);
        if self.task.conoid_tension_only {
            lower[2] = f64::NEG_INFINITY;
        }
    }
    fn initial_point(&self, x: &mut [f64]) {
        x.copy_from_slice(self.task.start.unwrap_or(self.task.reference));
    }
    fn objective(&mut self, x: &[f64], _: bool) -> EvalResult<f64> {
        Ok(self.eval(x).0)
    }
    fn gradient(&mut self, x: &[f64], _: bool, g: &mut [f64]) -> EvalResult {
        let [f, ..] = self.second_order(x);
        g.copy_from_slice(&self.gradient_of(&f, x, true));
        Ok(())
    }
    fn constraints(&mut self, x: &[f64], _: bool, g: &mut [f64]) -> EvalResult {
        g.copy_from_slice(&self.eval(x).1);
        Ok(())
    }
    fn jacobian_nonzeros(&self) -> usize {
        3 * self.num_variables()
    }
    fn jacobian_structure(&self, rows: &mut [usize], cols: &mut [usize]) {
        let n = self.num_variables();
        for r in 0..3 {
            for j in 0..n {
                rows[r * n + j] = r;
                cols[r * n + j] = j;
            }
        }
    }
    fn jacobian_values(&mut self, x: &[f64], _: bool, vals: &mut [f64]) -> EvalResult {
        let n = x.len();
        let d = self.second_order(x);
        for r in 0..3 {
            vals[r * n..(r + 1) * n].copy_from_slice(&self.gradient_of(&d[r + 1], x, false));
        }
        Ok(())
    }
    fn has_hessian(&self) -> bool {
        true
    }
    fn hessian_nonzeros(&self) -> usize {
        let n = self.num_variables();
        n * (n + 1) / 2
    }
    fn hessian_structure(&self, rows: &mut [usize], cols: &mut [usize]) {
        let mut k = 0;
        for a in 0..self.num_variables() {
            for b in 0..=a {
                (rows[k], cols[k]) = (a, b);
                k += 1;
            }
        }
    }
    fn hessian_values(
        &mut self,
        x: &[f64],
        _: bool,
        obj_factor: f64,
        lambda: &[f64],
        vals: &mut [f64],
    ) -> EvalResult {
        let d = self.second_order(x);
        let mut h = hessian_of(&d[0]) * obj_factor;
        for r in 0..3 {
            h += hessian_of(&d[r + 1]) * lambda[r];
        }
        vals.fill(0.0);
        let at = |a: usize, b: usize| a.max(b) * (a.max(b) + 1) / 2 + a.min(b);
        for (ka, &a) in self.active.iter().enumerate() {
            for (kb, &b) in self.active.iter().enumerate() {
                if b <= a {
                    vals[at(a, b)] = h[(ka, kb)];
                }
            }
        }
        for j in self.outside() {
            vals[at(j, j)] = 2.0 * self.weights[j] * obj_factor;
        }
        Ok(())
    }
}

impl Shoulder {
    /// The posture for `task` (see the module's text), with Ipopt's status; the residuals are
    /// the three chain functions there (the conoid's ≤ 0 when it is tension-only).
    pub fn task_posture(&self, task: Task<'_>) -> Result<Correction, NlpError> {
        let n = self.ndof();
        let finite = |s: &[f64]| s.len() == n && s.iter().all(|v| v.is_finite());
        if !finite(task.reference) || task.start.is_some_and(|s| !finite(s)) {
            return Err(NlpError::Inconsistent(format!(
                "a task posture needs {n} finite angles"
            )));
        }
        let (active, bodies) = self.posture_pass();
        if active.len() > MAX_DOF {
            return Err(NlpError::Inconsistent(format!(
                "a task posture takes at most {MAX_DOF} coordinates that move the humerus, the \
                 contacts or the conoid; this model has {}",
                active.len()
            )));
        }
        let humerus = match (task.keep_humerus, self.body("humerus_r")) {
            (true, Some(h)) => Some((h, self.kinematics(task.reference).rot[h])),
            _ => None,
        };
        let weights = (0..n)
            .map(|j| {
                if humerus.is_some() && GH_COORDINATES.contains(&j) {
                    GH_WEIGHT
                } else {
                    1.0
                }
            })
            .collect();
        let mut nlp = PostureNlp {
            model: self,
            task,
            humerus,
            weights,
            active,
            bodies,
            cache: None,
        };
        let opts = crate::nlp::IpoptOptions {
            tolerance: 1e-10,
            max_iterations: 200,
            ..Default::default()
        };
        let mut res = crate::nlp::Ipopt::new(opts).solve(&mut nlp)?;
        nlp.polish(&mut res.x);
        let (objective, residuals) = nlp.eval(&res.x);
        Ok(Correction {
            residuals: residuals.to_vec(),
            objective,
            status: res.status,
            iterations: res.iterations,
            angles: res.x,
        })
    }
}

impl Shoulder {
    /// The coordinates and bodies of a task posture's dual pass: the humerus, the contacts'
    /// bodies, the conoid's and their ancestors, and the coordinates of their joints.
    fn posture_pass(&self) -> (Vec<usize>, Vec<bool>) {
        let mut bodies = vec![false; self.tree.bodies.len()];
        let ends = self
            .body("humerus_r")
            .into_iter()
            .chain(self.contacts.iter().map(|c| c.body))
            .chain([self.conoid.origin.0, self.conoid.insertion.0]);
        for b in ends {
            for c in self.chain_up(Some(b)).into_iter().flatten() {
                bodies[c] = true;
            }
        }
        let mut active: Vec<usize> = (0..bodies.len())
            .filter(|&b| bodies[b])
            .filter_map(|b| self.joint_coordinate(b))
            .collect();
        active.sort_unstable();
        active.dedup();
        (active, bodies)
    }

    /// The thorax → clavicle and thorax → scapula rotations of the de Groot & Brand rhythm at
    /// humerothoracic `plane` and `elevation` (deg), in DAS3's body frames.
    ///
    /// The regression's angles are rotations of the DSEM's anatomical frames, which are not
    /// DAS3's body frames (at the DAS3 equilibrium thorax → scapula Y-Z-X is (17.0, −11.3,
    /// −12.0)° against the DSEM rest angles (32.0, 10.7, −10.3)°): fed in as DAS3 angles,
    /// they leave TS and AI off the thorax. A rotation from one posture to another, written in
    /// the thorax frame, is the same for every frame fixed in the bone (R_anat = R_body C
    /// gives R_anat(b) R_anat(a)ᵀ = R_body(b) R_body(a)ᵀ), and the two thorax frames are
    /// aligned (x lateral, y up, z posterior). So the rhythm is applied as its change from
    /// the DAS3 equilibrium's humerothoracic angles: R(el) = R_reg(el) R_reg(eq)ᵀ R_DAS3(eq).
    /// The regression has no clavicle axial rotation (DAS3 estimates it apart, van der Helm's
    /// "axclav"): it cancels in the change, and the correction sets it.
    pub fn rhythm_girdle(&self, plane: f64, elevation: f64) -> (vec3::M3<f64>, vec3::M3<f64>) {
        let eq = super::das3_equilibrium();
        let k = self.kinematics(&eq);
        let at = |name: &str| self.body(name).map(|b| k.rot[b]);
        let (c1, s1) = self.rhythm_rotations(plane, elevation);
        let (Some(c_eq), Some(s_eq)) = (at("clavicle_r"), at("scapula_r")) else {
            // not a DAS3 tree: the regression's angles as they are
            return (c1, s1);
        };
        let ht = self.humerothoracic(&eq);
        let (c0, s0) = self.rhythm_rotations(ht[0], ht[1]);
        let change = |r1: &vec3::M3<f64>, r0: &vec3::M3<f64>, eq: &vec3::M3<f64>| {
            vec3::matmul(&vec3::matmul(r1, &super::transpose(r0)), eq)
        };
        (change(&c1, &c0, &c_eq), change(&s1, &s0, &s_eq))
    }

    /// The regression's own rotations (thorax → clavicle Ry Rz, thorax → scapula Ry Rz Rx)
    /// at `plane` and `elevation` (deg).
    fn rhythm_rotations(&self, plane: f64, elevation: f64) -> (vec3::M3<f64>, vec3::M3<f64>) {
        let r = self.rhythm(plane, elevation);
        let get = |n: &str| {
            r.iter()
                .find(|(k, _)| k == n)
                .map(|(_, v)| v.to_radians())
                .unwrap_or(0.0)
        };
        let rc = vec3::matmul(
            &super::ry(get("clavicle_thorax_Y")),
            &super::rz(get("clavicle_thorax_Z")),
        );
        let rs = vec3::matmul(
            &vec3::matmul(
                &super::ry(get("scapula_thorax_Y")),
                &super::rz(get("scapula_thorax_Z")),
            ),
            &super::rx(get("scapula_thorax_X")),
        );
        (rc, rs)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn das3() -> Shoulder {
        let f = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("models/shoulder_das3.yaml");
        match crate::biomech::load(&f, &Default::default()).unwrap() {
            crate::biomech::AnyModel::Shoulder(s) => *s,
            _ => panic!("the DAS3 file is a shoulder"),
        }
    }

    /// The exact gradient, Jacobian and Hessian of the Lagrangian against central differences
    /// of the objective, the constraints and the exact gradients, at a posture off the chain.
    #[test]
    fn exact_derivatives_match_central_differences() {
        let s = das3();
        let reference = s.rhythm_reference(0.0, 70.0, 10.0, 20.0, 60.0, None);
        let x: Vec<f64> = reference
            .iter()
            .enumerate()
            .map(|(j, v)| v + 0.05 * ((j as f64) * 1.7).sin())
            .collect();
        let h = s.body("humerus_r").unwrap();
        let (active, bodies) = s.posture_pass();
        let mut nlp = PostureNlp {
            model: &s,
            task: Task {
                reference: &reference,
                keep_humerus: true,
                conoid_tension_only: true,
                ranges: Ranges::Hard,
                start: None,
            },
            humerus: Some((h, s.kinematics(&reference).rot[h])),
            weights: vec![1.0; 11],
            active,
            bodies,
            cache: None,
        };
        let n = x.len();
        let h = 1e-6;
        let shifted = |j: usize, d: f64| {
            let mut y = x.clone();
            y[j] += d;
            y
        };
        let mut g = vec![0.0; n];
        nlp.gradient(&x, true, &mut g).unwrap();
        let mut jac = vec![0.0; 3 * n];
        nlp.jacobian_values(&x, true, &mut jac).unwrap();
        let (obj_factor, lambda) = (0.7, [1.3, -0.4, 2.1]);
        let mut hv = vec![0.0; nlp.hessian_nonzeros()];
        nlp.hessian_values(&x, true, obj_factor, &lambda, &mut hv)
            .unwrap();
        let lagrangian_gradient = |nlp: &mut PostureNlp, y: &[f64]| {
            let mut g = vec![0.0; n];
            nlp.gradient(y, true, &mut g).unwrap();
            let mut jac = vec![0.0; 3 * n];
            nlp.jacobian_values(y, true, &mut jac).unwrap();
            (0..n)
                .map(|j| {
                    obj_factor * g[j] + (0..3).map(|r| lambda[r] * jac[r * n + j]).sum::<f64>()
                })
                .collect::<Vec<f64>>()
        };
        let mut worst = [0.0f64; 3];
        for j in 0..n {
            let (p, m) = (shifted(j, h), shifted(j, -h));
            let fd = (nlp.eval(&p).0 - nlp.eval(&m).0) / (2.0 * h);
            worst[0] = worst[0].max((fd - g[j]).abs() / (1.0 + fd.abs()));
            let (cp, cm) = (nlp.eval(&p).1, nlp.eval(&m).1);
            for r in 0..3 {
                let fd = (cp[r] - cm[r]) / (2.0 * h);
                worst[1] = worst[1].max((fd - jac[r * n + j]).abs() / (1.0 + fd.abs()));
            }
            let (gp, gm) = (
                lagrangian_gradient(&mut nlp, &p),
                lagrangian_gradient(&mut nlp, &m),
            );
            for a in j..n {
                // lower triangle: row a ≥ column j
                let k = a * (a + 1) / 2 + j;
                let fd = (gp[a] - gm[a]) / (2.0 * h);
                worst[2] = worst[2].max((fd - hv[k]).abs() / (1.0 + fd.abs()));
            }
        }
        println!("worst relative errors: gradient, Jacobian, Hessian {worst:?}");
        assert!(worst.iter().all(|&w| w < 1e-6), "{worst:?}");
        // the objective is not flat there: the test compares something
        assert!(g.iter().map(|v| v.abs()).sum::<f64>() > 1.0);
    }
}
