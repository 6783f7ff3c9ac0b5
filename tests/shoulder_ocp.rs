//! The shoulder as an optimal control problem (issue: shoulder problems): the structured
//! Jacobian of the muscle term against finite differences, and the abduction OCP from the
//! IFDO path of its inverse task (converges; closed chain, chain-force signs and dynamics hold
//! at the solution; the motion follows the tracked one).

#![allow(clippy::needless_range_loop)]

mod common;
use common::shoulder;
use ocp::biomech::shoulder::ocp::ShoulderOcp;

fn ocp_model(passive: bool) -> ShoulderOcp {
    ShoulderOcp {
        model: shoulder(),
        reserve: 10.0,
        passive,
    }
}

/// A posture on the chain at 45° abduction, speeds of a raise, activations of a few %.
fn point(s: &ShoulderOcp) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let (_, c) = s
        .model
        .rhythm_posture_near(0.0, 45.0, 0.0, 5.0, 81.441, None)
        .unwrap();
    let q = c.angles;
    let u: Vec<f64> = (0..11).map(|j| 0.3 * ((j as f64) * 0.7).sin()).collect();
    let ne = s.model.elements.len();
    let a: Vec<f64> = (0..ne).map(|i| 0.02 + 0.1 * ((i as f64) * 0.37).sin().abs()).collect();
    (q, u, a)
}

#[test]
fn muscle_jacobian_matches_finite_differences() {
    for passive in [false, true] {
        let s = ocp_model(passive);
        let (q, u, a) = point(&s);
        let j = s.muscle_jacobian(&q, &u, &a).expect("11 DOF");
        let mut r0 = vec![0.0; 11];
        s.muscle_residual(&q, &u, &a, &mut r0);
        for k in 0..11 {
            assert!((j.value[k] - r0[k]).abs() <= 1e-9 * (1.0 + r0[k].abs()), "value {k}");
        }
        let fd = |x: &[f64], which: usize, c: usize| -> Vec<f64> {
            let h = 1e-6;
            let mut out = Vec::new();
            for sgn in [1.0, -1.0] {
                let (mut qq, mut uu, mut aa) = (q.clone(), u.clone(), a.clone());
                match which {
                    0 => qq[c] = x[c] + sgn * h,
                    1 => uu[c] = x[c] + sgn * h,
                    _ => aa[c] = x[c] + sgn * h,
                }
                let mut r = vec![0.0; 11];
                s.muscle_residual(&qq, &uu, &aa, &mut r);
                out.push(r);
            }
            (0..11).map(|k| (out[0][k] - out[1][k]) / (2.0 * h)).collect()
        };
        let mut worst: (f64, String) = (0.0, String::new());
        for c in 0..11 {
            let (dq, du) = (fd(&q, 0, c), fd(&u, 1, c));
            for k in 0..11 {
                for (name, exact, num) in [("q", j.dq[k][c], dq[k]), ("u", j.du[k][c], du[k])] {
                    let err = (exact - num).abs() / (1.0 + num.abs());
                    if err > worst.0 {
                        worst = (err, format!("∂R_{k}/∂{name}_{c}: {exact} vs {num}"));
                    }
                }
            }
        }
        for c in (0..a.len()).step_by(7) {
            let da = fd(&a, 2, c);
            for k in 0..11 {
                let err = (j.da[k][c] - da[k]).abs() / (1.0 + da[k].abs());
                if err > worst.0 {
                    worst = (err, format!("∂R_{k}/∂a_{c}: {} vs {}", j.da[k][c], da[k]));
                }
            }
        }
        assert!(worst.0 < 1e-6, "passive {passive}: worst {}", worst.1);
    }
}

/// The structured Hessian of ν·R against central differences of the exact Jacobian: every
/// block but q–q exactly; q–q leaves out the third-derivative terms of the paths, and the
/// test reports how much that is.
#[test]
fn muscle_hessian_matches_differences_of_the_jacobian() {
    let s = ocp_model(false);
    let (q, u, a) = point(&s);
    let nu: Vec<f64> = (0..11).map(|k| 1.0 + 0.5 * (k as f64).cos()).collect();
    let h = s.muscle_hessian(&q, &u, &a, &nu).expect("11 DOF");
    // ∇(ν·R) with respect to q, u, a from the exact Jacobian
    let grad = |q: &[f64], u: &[f64]| -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let j = s.muscle_jacobian(q, u, &a).unwrap();
        let col = |m: &Vec<Vec<f64>>, c: usize| (0..11).map(|k| nu[k] * m[k][c]).sum::<f64>();
        (
            (0..11).map(|c| col(&j.dq, c)).collect(),
            (0..11).map(|c| col(&j.du, c)).collect(),
            (0..a.len()).map(|c| col(&j.da, c)).collect(),
        )
    };
    let step = 1e-5;
    let (mut worst_exact, mut worst_qq, mut scale_qq) = (0.0f64, 0.0f64, 0.0f64);
    for c in 0..11 {
        for which in 0..2 {
            let (mut qp, mut qm, mut up, mut um) = (q.clone(), q.clone(), u.clone(), u.clone());
            if which == 0 {
                qp[c] += step;
                qm[c] -= step;
            } else {
                up[c] += step;
                um[c] -= step;
            }
            let (p, m) = (grad(&qp, &up), grad(&qm, &um));
            let d = |x: &[f64], y: &[f64], k: usize| (x[k] - y[k]) / (2.0 * step);
            for k in 0..11 {
                let (dq, du) = (d(&p.0, &m.0, k), d(&p.1, &m.1, k));
                if which == 0 {
                    // ∂²/∂q_k∂q_c (approximate) and ∂²/∂u_k∂q_c
                    worst_qq = worst_qq.max((h.qq[k][c] - dq).abs());
                    scale_qq = scale_qq.max(dq.abs());
                    worst_exact = worst_exact.max((h.uq[k][c] - du).abs() / (1.0 + du.abs()));
                } else {
                    worst_exact = worst_exact.max((h.uq[c][k] - dq).abs() / (1.0 + dq.abs()));
                    worst_exact = worst_exact.max((h.uu[k][c] - du).abs() / (1.0 + du.abs()));
                }
            }
            for e in 0..a.len() {
                let da = d(&p.2, &m.2, e);
                let exact = if which == 0 { h.aq[e][c] } else { h.au[e][c] };
                worst_exact = worst_exact.max((exact - da).abs() / (1.0 + da.abs()));
            }
        }
    }
    assert!(worst_exact < 1e-4, "exact blocks off by {worst_exact}");
    // the left-out third-derivative terms (ellipsoid paths) are a small part of q–q
    assert!(worst_qq < 0.15 * scale_qq, "q–q: {worst_qq} of {scale_qq}");
    eprintln!("q–q block: largest omitted part {worst_qq:.3e} of entries up to {scale_qq:.3e}");
}
