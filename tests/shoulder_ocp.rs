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
        body_mass_kg: 75.0,
        gh_stability: true,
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
    let a: Vec<f64> = (0..ne)
        .map(|i| 0.02 + 0.1 * ((i as f64) * 0.37).sin().abs())
        .collect();
    (q, u, a)
}

#[test]
fn muscle_jacobian_matches_finite_differences() {
    for passive in [false, true] {
        let s = ocp_model(passive);
        let (q, u, a) = point(&s);
        let j = s.muscle_jacobian(&q, &u, &a).expect("11 DOF");
        // the 11 dynamics rows and the 3 GH force rows
        let rows = s.rows();
        assert_eq!((rows, j.value.len()), (14, 14));
        let mut r0 = vec![0.0; rows];
        s.muscle_residual(&q, &u, &a, &mut r0);
        for k in 0..rows {
            assert!(
                (j.value[k] - r0[k]).abs() <= 1e-9 * (1.0 + r0[k].abs()),
                "value {k}"
            );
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
                let mut r = vec![0.0; rows];
                s.muscle_residual(&qq, &uu, &aa, &mut r);
                out.push(r);
            }
            (0..rows)
                .map(|k| (out[0][k] - out[1][k]) / (2.0 * h))
                .collect()
        };
        let mut worst: (f64, String) = (0.0, String::new());
        for c in 0..11 {
            let (dq, du) = (fd(&q, 0, c), fd(&u, 1, c));
            for k in 0..rows {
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
            for k in 0..rows {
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
    // the dynamics rows and the GH force rows (newtons: weights of a similar size)
    let nu: Vec<f64> = (0..s.rows())
        .map(|k| 1.0 + 0.5 * (k as f64).cos())
        .collect();
    let h = s.muscle_hessian(&q, &u, &a, &nu).expect("11 DOF");
    // ∇(ν·R) with respect to q, u, a from the exact Jacobian
    let grad = |q: &[f64], u: &[f64]| -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let j = s.muscle_jacobian(q, u, &a).unwrap();
        let col = |m: &Vec<Vec<f64>>, c: usize| (0..nu.len()).map(|k| nu[k] * m[k][c]).sum::<f64>();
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

/// The GH force rows against the joint force computed independently (the solution's f64
/// path: the arm's inverse dynamics and per element the net force of one newton of tension on
/// the arm) at a posture with speeds, accelerations and activations; and, arm at rest without
/// muscle force, the arm's weight pressing straight down.
#[test]
fn gh_rows_give_the_joint_force() {
    let s = ocp_model(false);
    let m = &s.model;
    let (q, u, a) = point(&s);
    let (n, ne) = (m.ndof(), m.elements.len());
    let udot: Vec<f64> = (0..n).map(|j| 2.0 * ((j as f64) * 1.3).cos()).collect();
    // g = −(skeleton part at g = 0 + muscle part)
    let gh_of = |u: &[f64], udot: &[f64], a: &[f64]| -> [f64; 3] {
        let mut sk = vec![0.0; s.rows()];
        s.skeleton_residual(&q, (u, udot), &[], &[0.0; 3], &mut sk);
        let mut mu = vec![0.0; s.rows()];
        s.muscle_residual(&q, u, a, &mut mu);
        std::array::from_fn(|r| -(sk[n + r] + mu[n + r]))
    };
    let g = gh_of(&u, &udot, &a);
    let (base, per) = m.gh_reaction_terms(&q, &u, &udot, &[]).expect("a GH joint");
    let (lengths, arms) = m.lengths_and_moment_arms(&q);
    let forces: Vec<f64> = (0..ne)
        .map(|i| {
            let v = -(0..n).map(|j| arms[i][j] * u[j]).sum::<f64>();
            s.element_force(i, a[i], lengths[i], v)
        })
        .collect();
    let world: [f64; 3] =
        std::array::from_fn(|r| -(base[r] - (0..ne).map(|i| forces[i] * per[i][r]).sum::<f64>()));
    let rot = m.scapula_rotation(&q);
    let expected = m.glenoid.components(ocp::biomech::vec3::mul_t(&rot, world));
    let size = expected.iter().map(|v| v * v).sum::<f64>().sqrt();
    assert!(size > 50.0, "a loaded joint: {size} N");
    for r in 0..3 {
        assert!(
            (g[r] - expected[r]).abs() < 1e-9 * size,
            "component {r}: {} vs {}",
            g[r],
            expected[r]
        );
    }
    // at rest, no muscle force: the arm's weight, straight down in the world
    let zero = vec![0.0; n];
    let g = gh_of(&zero, &zero, &vec![0.0; ne]);
    let gh = m.gh_body().unwrap();
    let inside = m.tree.subtree(gh);
    let arm_mass: f64 = (0..m.tree.bodies.len())
        .filter(|&b| inside[b])
        .map(|b| m.tree.bodies[b].mass)
        .sum();
    let gl = &m.glenoid;
    let local: [f64; 3] = std::array::from_fn(|c| {
        g[0] * gl.normal[c] + g[1] * gl.anterior_posterior[c] + g[2] * gl.superior_inferior[c]
    });
    let down = ocp::biomech::vec3::mul(&rot, local);
    for c in 0..3 {
        let want = arm_mass * m.tree.gravity[c];
        assert!(
            (down[c] - want).abs() < 1e-9 * arm_mass * 9.81,
            "axis {c}: {} vs m g = {want} (arm {arm_mass} kg)",
            down[c]
        );
    }
}

fn problem_file() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/shoulder_ocp/problem.yaml")
}

/// The short abduction (tests/shoulder_ocp/problem.yaml: 20° → 50° in 0.6 s and back, 2 × 3
/// intervals of 3 points) converges from the IFDO path of its task, and at every collocation
/// point of the solution, recomputed here from the model (first-order path derivatives and
/// the mass matrix, not the transcription's terms): the closed chain holds, the chain forces
/// have their signs, the implicit dynamics balance, and the motion stays near the tracked one.
#[test]
fn abduction_ocp_converges_from_the_ifdo_guess() {
    let (problem, sol) =
        ocp::driver::solve_file(&problem_file(), &Default::default()).expect("solves");
    assert!(sol.status.is_success(), "{}", sol.message);
    let sh = problem.phases[0]
        .shoulder()
        .cloned()
        .expect("a shoulder phase");
    let m = &sh.model;
    let (n, ne) = (m.ndof(), m.elements.len());
    let inv =
        ocp::inverse::shoulder::run_task_file(&problem_file().parent().unwrap().join("task.yaml"))
            .unwrap();
    let mut worst_track: (f64, String) = (0.0, String::new());
    let (mut sq, mut count) = (0.0, 0usize);
    for ph in &sol.phases {
        let ctl = |name: &str| ph.control_names.iter().position(|c| c == name).unwrap();
        let (udot0, f0) = (ctl(&format!("udot_{}", m.coordinates[0].name)), ctl("F_TS"));
        let r0 = ctl(&format!("r_{}", m.coordinates[0].name));
        for p in 0..ph.time.len() {
            let q: Vec<f64> = (0..n).map(|j| ph.states[j][p]).collect();
            for (k, r) in m.chain_residuals(&q).iter().enumerate() {
                assert!(
                    r.abs() < 1e-6,
                    "{} t = {}: chain {k} = {r}",
                    ph.name,
                    ph.time[p]
                );
            }
            // the tracked motion at this time (the task's frames, linearly interpolated)
            let t = ph.time[p];
            let k = inv
                .frames
                .iter()
                .rposition(|f| f.t <= t)
                .unwrap()
                .min(inv.frames.len() - 2);
            let (a, b) = (&inv.frames[k], &inv.frames[k + 1]);
            let s = (t - a.t) / (b.t - a.t);
            for j in 0..n {
                let reference = a.q[j] + s * (b.q[j] - a.q[j]);
                let err = (q[j] - reference).abs();
                sq += err * err;
                count += 1;
                if err > worst_track.0 {
                    worst_track = (err, format!("{} at t = {t}", m.coordinates[j].name));
                }
            }
            if p == 0 {
                continue; // no controls at a phase's first point (flipped LGR)
            }
            let u: Vec<f64> = (0..n).map(|j| ph.states[n + j][p]).collect();
            let act: Vec<f64> = (0..ne).map(|i| ph.states[2 * n + i][p]).collect();
            let udot: Vec<f64> = (0..n).map(|j| ph.controls[udot0 + j][p]).collect();
            let lam: Vec<f64> = (0..3).map(|k| ph.controls[f0 + k][p]).collect();
            let res: Vec<f64> = (0..n).map(|j| ph.controls[r0 + j][p]).collect();
            for (k, l) in lam.iter().enumerate() {
                assert!(*l >= -1e-8, "chain force {k} = {l} at t = {t}");
            }
            let worst = dynamics_residual(&sh, (&q, &u, &act), &udot, &lam, &res);
            assert!(
                worst < 1e-5,
                "{} t = {t}: dynamics residual {worst} N·m",
                ph.name
            );
        }
    }
    // tracking weight 100 per (0.1 rad)²: the motion follows the task closely on average and
    // within a few degrees everywhere
    let rms = (sq / count as f64).sqrt().to_degrees();
    let (worst, at) = (worst_track.0.to_degrees(), worst_track.1);
    assert!(
        rms < 1.0 && worst < 5.0,
        "tracking error: rms {rms:.3}°, largest {worst:.2}° ({at})"
    );
    eprintln!("tracking error: rms {rms:.3}°, largest {worst:.2}° ({at})");
    // the effort is what the cost says, and the reserves do little of the work
    let cost = |n: &str| sol.costs.iter().find(|c| c.name == n).unwrap().value;
    assert!(
        cost("reserves") < 0.1 * cost("effort"),
        "reserves {} effort {}",
        cost("reserves"),
        cost("effort")
    );
    gh_force_is_stable_and_limited(&sol);
    forward_dynamics_reproduces_the_collocation(&problem, &sol, &sh);
    resimulation_keeps_the_chain_closed(&problem, &sol);
    ifdoc_follows_the_shoulder_solution(&problem, &sol);
}

/// Every output is finite at every point. At every collocated point the GH force controls are
/// the joint force the solution reports
/// (computed from the motion and the muscle forces, not from the controls), inside the glenoid
/// cone (its stability value from that force, ≤ 0), and within the raise phase's `GH_force ≤
/// 320 N` path constraint, which is active at the peak (about 332 N without it).
fn gh_force_is_stable_and_limited(sol: &ocp::solution::Solution) {
    let mut peak: f64 = 0.0;
    for ph in &sol.phases {
        // every output is a number at every point, the phase's non-collocated end included
        for (name, v) in &ph.outputs {
            assert!(v.iter().all(|x| x.is_finite()), "{}: {name} {v:?}", ph.name);
        }
        let out = |name: &str| &ph.outputs.iter().find(|(n, _)| n == name).unwrap().1;
        let (force, stability) = (out("GH_force"), out("GH_stability"));
        let ctl =
            |name: &str| &ph.controls[ph.control_names.iter().position(|c| c == name).unwrap()];
        let (gn, gap, gsi) = (ctl("GH_n"), ctl("GH_ap"), ctl("GH_si"));
        for p in 1..ph.time.len() {
            let t = ph.time[p];
            let g = (gn[p] * gn[p] + gap[p] * gap[p] + gsi[p] * gsi[p]).sqrt();
            assert!(
                (g - force[p]).abs() < 1e-6 * force[p],
                "{} t = {t}: controls {g} N, joint force {} N",
                ph.name,
                force[p]
            );
            assert!(
                stability[p] <= 1e-6,
                "{} t = {t}: stability {}",
                ph.name,
                stability[p]
            );
            if ph.name == "raise" {
                assert!(force[p] <= 320.0 * (1.0 + 1e-6), "t = {t}: {} N", force[p]);
                peak = peak.max(force[p]);
            }
        }
    }
    assert!(peak > 319.0, "the limit is active: peak {peak} N");
}

/// The largest |M u̇ + h − τ_passive − Wλ − R r − Σ r_i F_i| (N·m) at (q, u, a), recomputed
/// from the model (mass matrix, h = RNEA at u̇ = 0, first-order moment arms), not from the
/// transcription's terms.
fn dynamics_residual(
    sh: &ShoulderOcp,
    (q, u, act): (&[f64], &[f64], &[f64]),
    udot: &[f64],
    lam: &[f64],
    reserves: &[f64],
) -> f64 {
    let m = &sh.model;
    let (n, ne) = (m.ndof(), m.elements.len());
    let mass = m.mass_matrix(q);
    let mut h = vec![0.0; n];
    m.inverse_dynamics(q, u, &vec![0.0; n], &[], &mut h);
    let passive = m.passive_moments(q, u);
    let w = m.constraint_basis(q);
    let (lengths, arms) = m.lengths_and_moment_arms(q);
    let mut worst: f64 = 0.0;
    for j in 0..n {
        let mut r = (0..n).map(|c| mass[j][c] * udot[c]).sum::<f64>() + h[j];
        r -= passive[j] + (0..3).map(|k| w[j][k] * lam[k]).sum::<f64>();
        r -= sh.reserve * reserves[j];
        for i in 0..ne {
            let v = -(0..n).map(|c| arms[i][c] * u[c]).sum::<f64>();
            r -= arms[i][j] * sh.element_force(i, act[i], lengths[i], v);
        }
        worst = worst.max(r.abs());
    }
    worst
}

/// The phase's forward dynamics (the seam every simulation uses: M u̇ − Wλ = τ with the
/// chain's acceleration constraint), at every collocated point of the solution: its u̇ and λ
/// balance the dynamics as the test recomputes them (mass matrix, moment arms), and drive the
/// chain errors c as c̈ + 2αċ + α²c = 0 (Baumgarte; c along q + s u + s²/2 u̇, by central
/// differences). The
/// collocation's own u̇ and λ differ from them only by the chain-acceleration error of the
/// coarse mesh; printed.
fn forward_dynamics_reproduces_the_collocation(
    problem: &ocp::problem::Problem,
    sol: &ocp::solution::Solution,
    sh: &ShoulderOcp,
) {
    let m = &sh.model;
    let n = sh.ndof();
    let (mut worst_res, mut worst_chain) = (0.0f64, 0.0f64);
    let (mut d_udot, mut d_lam, mut scale) = (0.0f64, 0.0f64, 0.0f64);
    for (ph, ps) in problem.phases.iter().zip(&sol.phases) {
        let pm = ph.model.as_ref().expect("a model phase");
        let nx = ps.state_names.len();
        let ctl = |name: &str| ps.control_names.iter().position(|c| c == name).unwrap();
        let (udot0, f0) = (ctl(&format!("udot_{}", m.coordinates[0].name)), ctl("F_TS"));
        let r0 = ctl(&format!("r_{}", m.coordinates[0].name));
        for p in 1..ps.time.len() {
            let slots: Vec<f64> = (0..nx)
                .map(|s| ps.states[s][p])
                .chain(ps.controls.iter().map(|c| c[p]))
                .collect();
            let mut udot = vec![0.0; n];
            pm.accelerations(&slots, nx, &mut udot);
            let (q, u, act) = (&slots[..n], &slots[n..2 * n], &slots[2 * n..nx]);
            let r: Vec<f64> = (0..n).map(|j| slots[nx + r0 + j]).collect();
            let (udot2, lam) = sh.accelerations(q, u, act, &r).expect("regular");
            assert_eq!(udot, udot2, "the seam and the model's accelerations");
            worst_res = worst_res.max(dynamics_residual(sh, (q, u, act), &udot, &lam, &r));
            // c̈ + 2α ċ + α² c = 0 (Baumgarte) along q + s u + s²/2 u̇, by differences
            let (ds, alpha) = (1e-4, ocp::biomech::shoulder::ocp::CHAIN_STABILIZATION);
            let at = |s: f64| -> Vec<f64> {
                let qs: Vec<f64> = (0..n)
                    .map(|j| q[j] + s * u[j] + 0.5 * s * s * udot[j])
                    .collect();
                m.chain_errors(&qs)
            };
            let (cp, c0, cm) = (at(ds), at(0.0), at(-ds));
            for k in 0..3 {
                let acc = (cp[k] - 2.0 * c0[k] + cm[k]) / (ds * ds);
                let rate = (cp[k] - cm[k]) / (2.0 * ds);
                let stab = acc + 2.0 * alpha * rate + alpha * alpha * c0[k];
                worst_chain = worst_chain.max(stab.abs());
            }
            for j in 0..n {
                let c = ps.controls[udot0 + j][p];
                d_udot = d_udot.max((udot[j] - c).abs());
                scale = scale.max(c.abs());
            }
            for (k, l) in lam.iter().enumerate() {
                d_lam = d_lam.max((l - ps.controls[f0 + k][p]).abs());
            }
        }
    }
    eprintln!(
        "forward dynamics: residual {worst_res:.2e} N·m, chain acceleration {worst_chain:.2e}; \
         vs the collocation: u̇ {d_udot:.2e} rad/s² (largest {scale:.2}), λ {d_lam:.2e} N"
    );
    assert!(
        worst_res < 1e-6,
        "forward dynamics residual {worst_res} N·m"
    );
    assert!(worst_chain < 1e-4, "chain acceleration {worst_chain}");
}

/// `ocp simulate --controls DIR` for the shoulder: the solution re-simulated with its own
/// excitations and reserves through the rigid chain's forward dynamics (not its u̇ controls)
/// keeps the chain closed to 1e-4, and stays near the collocated motion over the first
/// interval.
fn resimulation_keeps_the_chain_closed(
    problem: &ocp::problem::Problem,
    sol: &ocp::solution::Solution,
) {
    let o = ocp::simulate::Options::default(); // adaptive Dormand–Prince, rtol 1e-8
    let sim = ocp::simulate::model::resimulate(problem, sol, &o).expect("re-simulates");
    let sh = problem.phases[0].shoulder().expect("shoulder");
    let n = sh.ndof();
    let mut drift: f64 = 0.0;
    for ph in &sim.phases {
        for p in 0..ph.time.len() {
            let q: Vec<f64> = (0..n).map(|j| ph.states[j][p]).collect();
            for r in sh.model.chain_residuals(&q) {
                drift = drift.max(r.abs());
            }
        }
    }
    let first = &sim.phases[0];
    let reference = first.reference.as_ref().expect("a reference");
    let points = sol.phases[0].points[0];
    let dev: f64 = (0..n)
        .map(|j| (first.states[j][points] - reference[j][points]).abs())
        .fold(0.0, f64::max);
    eprintln!(
        "re-simulation: chain drift {drift:.2e}, first interval q deviation {:.3}°, {} steps",
        dev.to_degrees(),
        sim.stats.steps
    );
    // the coarse collocation's speeds are off the chain's tangent by ~1e-3 at the interval
    // starts; Baumgarte (α = 20/s) takes that out within ~50 ms (unstabilised: 5.5e-4)
    assert!(
        drift < 1e-4,
        "the chain opened by {drift} in the re-simulation"
    );
    assert!(
        dev.to_degrees() < 2.0,
        "first-interval deviation {}°",
        dev.to_degrees()
    );
}

/// Bad shoulder settings in a problem file are errors naming the file, line and field.
#[test]
fn bad_shoulder_settings_name_file_line_and_field() {
    let base = std::fs::read_to_string(problem_file()).unwrap();
    let dir = std::env::temp_dir().join(format!("ocp-shoulder-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let here = problem_file().parent().unwrap().to_path_buf();
    let abs = |s: &str| {
        s.replace(
            "file: ../../models",
            &format!("file: {}/../../models", here.display()),
        )
        .replace(
            "file: task.yaml",
            &format!("file: {}/task.yaml", here.display()),
        )
    };
    let cases: [(&str, &str, &str, &str); 7] = [
        ("reserve: 10", "reserve: -1", "model.reserve", "≥ 0"),
        (
            "reserve: 10",
            "reserve: 10\n  mass_scale: 2",
            "model.mass_scale",
            "planar",
        ),
        (
            "reserve: 10",
            "reserve: 10\n  dynamics: explicit",
            "model.dynamics",
            "implicit",
        ),
        (
            "guess:\n  file: task.yaml",
            "guess:\n  file: no_such_task.yaml",
            "guess.file",
            "",
        ),
        (
            "guess:\n  file: task.yaml",
            "guess: {method: ifdo}",
            "guess.method",
            "inverse task",
        ),
        (
            "- {name: u_SC_y, initial: 0.0}",
            "- {name: u_SC_q, initial: 0.0}",
            "states[0].name",
            "u_SC_y",
        ),
        (
            "expr: \"GH_force\"",
            "expr: \"GH_forces\"",
            "phases[0].path[0].expr",
            "GH_forces",
        ),
    ];
    for (k, (from, to, field, words)) in cases.iter().enumerate() {
        assert!(
            base.contains(from),
            "case {k}: the base file has no `{from}`"
        );
        let text = abs(&base).replacen(&abs(from), &abs(to), 1);
        let file = dir.join(format!("bad{k}.yaml"));
        std::fs::write(&file, &text).unwrap();
        let line = text
            .lines()
            .position(|l| l.contains(to.lines().last().unwrap().trim()))
            .unwrap()
            + 1;
        let err = match ocp::driver::load(&file, &Default::default()) {
            Ok(_) => panic!("case {k} ({to}) loads"),
            Err(e) => e.to_string(),
        };
        assert!(
            err.contains(&format!("bad{k}.yaml:{line}:")),
            "case {k}: {err}"
        );
        assert!(
            err.contains(field) && err.contains(words),
            "case {k}: {err}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// IFDOC on the shoulder (`ocp simulate … --follow DIR`): following the solution's motion
/// from its first state, the elements driven by IFDOC's load sharing (chain forces ≥ 0, GH
/// stability) keep the arm on the motion within a few degrees over the raise's first half, with the chain
/// closed; without feedback (ω → 0, the same load sharing at the reference accelerations) the
/// error grows larger.
fn ifdoc_follows_the_shoulder_solution(
    problem: &ocp::problem::Problem,
    sol: &ocp::solution::Solution,
) {
    use ocp::simulate::model as sm;
    let pm = problem.phases[0].model.as_ref().expect("a model phase");
    let sh = pm.shoulder().expect("the shoulder");
    let n = sh.ndof();
    let ne = sh.model.elements.len();
    let motion = sm::SolutionMotion {
        phases: &sol.phases,
        ndof: n,
    };
    let first = &sol.phases[0];
    let x0: Vec<f64> = first.states.iter().map(|v| v[0]).take(2 * n + ne).collect();
    let s = sm::IfdocSettings {
        step: 0.005,
        ..Default::default()
    };
    let o = ocp::simulate::Options::default();
    let tf = first.t0 + 0.3; // the first half of the raise
    let r = sm::ifdoc(pm, &motion, first.t0, tf, &x0, &s, &o).expect("IFDOC runs");
    let mut drift: f64 = 0.0;
    for k in 0..r.time.len() {
        let q: Vec<f64> = (0..n).map(|j| r.q[j][k]).collect();
        for c in sh.model.chain_residuals(&q) {
            drift = drift.max(c.abs());
        }
    }
    let open = sm::IfdocSettings { omega: 1e-3, ..s };
    let r0 = sm::ifdoc(pm, &motion, first.t0, tf, &x0, &open, &o).expect("IFDOC runs");
    eprintln!(
        "shoulder IFDOC: largest error {:.3}° (open loop {:.3}°), residual {:.2} N·m, chain drift {drift:.1e}, {} steps",
        r.max_deg, r0.max_deg, r.max_residual, r.time.len() - 1
    );
    assert!(drift < 1e-6, "the chain opened by {drift}");
    assert!(r.max_deg < 3.0, "IFDOC error {}°", r.max_deg);
    assert!(
        r.max_deg < r0.max_deg,
        "feedback {}° vs open loop {}°",
        r.max_deg,
        r0.max_deg
    );
    // what IFDOC reached is the activation it asked for: a within [0, 1]
    for a in r.a.iter().flatten() {
        assert!((-1e-9..=1.0 + 1e-9).contains(a), "activation {a}");
    }
}

/// The shoulder's element forces as expression variables (`F_<element>` in a path constraint
/// or cost): equal to the solution's element forces (lengths and moment arms computed
/// separately), with exact derivatives equal to central differences in q, u and a.
#[test]
fn element_force_outputs_match_the_model_and_finite_differences() {
    use num_dual::Dual64;
    use ocp::problem::{OutputKind, PhaseModel};
    use std::sync::Arc;
    let s = ocp_model(false);
    let (q, u, a) = point(&s);
    let (n, ne) = (s.ndof(), s.model.elements.len());
    let pm = PhaseModel::Shoulder(Arc::new(s.clone()));
    let nx = 2 * n + ne;
    let slots: Vec<f64> = q.iter().chain(&u).chain(&a).copied().collect();
    let mut catalogue = pm.outputs();
    // the element forces, then the GH joint force (from its controls)
    assert_eq!(catalogue.len(), ne + 1);
    let gh = catalogue.pop().unwrap();
    assert_eq!(
        (gh.name.as_str(), gh.kind),
        ("GH_force", OutputKind::GhForce)
    );
    let mut ctl = vec![0.0; s.gh_slots(nx).end - nx];
    let g: [f64; 3] = [180.0, -35.0, 150.0];
    ctl[s.gh_slots(nx).start - nx..].copy_from_slice(&g);
    let with_controls: Vec<f64> = q.iter().chain(&u).chain(&a).chain(&ctl).copied().collect();
    let mut out = [Dual64::from(0.0)];
    let k = s.gh_slots(nx).start + 2;
    let x: Vec<Dual64> = with_controls
        .iter()
        .enumerate()
        .map(|(j, &v)| {
            if j == k {
                Dual64::from(v).derivative()
            } else {
                Dual64::from(v)
            }
        })
        .collect();
    pm.eval_outputs(&x, nx, &[OutputKind::GhForce], &mut out);
    let norm: f64 = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
    assert!(
        (out[0].re - norm).abs() < 1e-9 * norm,
        "|g| {} vs {norm}",
        out[0].re
    );
    assert!(
        (out[0].eps - g[2] / norm).abs() < 1e-12,
        "∂|g|/∂g_si {}",
        out[0].eps
    );
    let kinds: Vec<OutputKind> = catalogue.iter().map(|o| o.kind).collect();
    let mut f = vec![0.0; ne];
    pm.eval_outputs(&slots, nx, &kinds, &mut f);
    let (lengths, arms) = s.model.lengths_and_moment_arms(&q);
    let mut active = 0;
    for i in 0..ne {
        let v = -(0..n).map(|j| arms[i][j] * u[j]).sum::<f64>();
        let want = s.element_force(i, a[i], lengths[i], v);
        assert!(
            (f[i] - want).abs() <= 1e-9 * want.abs().max(1.0),
            "{}: {} vs {want}",
            catalogue[i].name,
            f[i]
        );
        active += (want > 1.0) as usize;
    }
    assert!(active > ne / 2, "only {active} elements pull");
    // d F_i / d slot_k for a few slots of each kind: in q at rest (at speed, ∂F/∂q holds
    // ∂²l/∂q² through the velocity, which the ellipsoid wraps give to first order only: 3e-4
    // relative on the serratus), in u and a at speed
    let rest: Vec<f64> = q.iter().chain(&vec![0.0; n]).chain(&a).copied().collect();
    for (k, slots) in [
        (0, &rest),
        (3, &rest),
        (7, &rest),
        (n + 1, &slots),
        (n + 6, &slots),
        (2 * n + 5, &slots),
        (2 * n + 40, &slots),
    ] {
        let dual: Vec<Dual64> = slots
            .iter()
            .enumerate()
            .map(|(j, &x)| {
                if j == k {
                    Dual64::from(x).derivative()
                } else {
                    Dual64::from(x)
                }
            })
            .collect();
        let mut fd = vec![Dual64::from(0.0); ne];
        pm.eval_outputs(&dual, nx, &kinds, &mut fd);
        let h = 1e-6;
        let at = |d: f64| {
            let mut x = slots.clone();
            x[k] += d;
            let mut o = vec![0.0; ne];
            pm.eval_outputs(&x, nx, &kinds, &mut o);
            o
        };
        let (p, m) = (at(h), at(-h));
        for i in 0..ne {
            let num = (p[i] - m[i]) / (2.0 * h);
            assert!(
                (fd[i].eps - num).abs() <= 1e-5 * num.abs().max(1.0),
                "{} slot {k}: exact {} fd {num}",
                catalogue[i].name,
                fd[i].eps
            );
        }
    }
}

/// The chain force −W(q)λ's closed-form Jacobian and Hessian against the same residual on
/// generic second-order duals of all 14 variables (q and λ), the way the transcription
/// differentiates a term without closed forms: equal to rounding.
#[test]
fn chain_force_derivatives_equal_generic_dual_numbers() {
    use num_dual::Dual2SVec64;
    let s = ocp_model(false);
    let (q, _, _) = point(&s);
    let lambda = [35.0, 12.0, 80.0];
    let rows = s.rows();
    let nu: Vec<f64> = (0..rows).map(|k| 0.7 + 0.4 * (k as f64).sin()).collect();
    let x: Vec<Dual2SVec64<14>> = (0..14)
        .map(|j| {
            let v = if j < 11 { q[j] } else { lambda[j - 11] };
            Dual2SVec64::<14>::from_re(v).derivative(j)
        })
        .collect();
    let mut r = vec![Dual2SVec64::<14>::from_re(0.0); rows];
    s.chain_force_residual(&x[..11], &x[11..], &mut r);
    let j = s.chain_force_jacobian(&q, &lambda).expect("11 DOF");
    let h = s.chain_force_hessian(&q, &lambda, &nu).expect("11 DOF");
    let close = |a: f64, b: f64, what: &str| {
        assert!(
            (a - b).abs() <= 1e-9 * (1.0 + b.abs()),
            "{what}: {a} against {b}"
        );
    };
    let mut lagrangian = nalgebra::SMatrix::<f64, 14, 14>::zeros();
    for k in 0..rows {
        close(j.value[k], r[k].re, &format!("value {k}"));
        let g = r[k].v1.unwrap_generic(nalgebra::U1, nalgebra::Const::<14>);
        for c in 0..11 {
            close(j.dq[k][c], g[c], &format!("∂R_{k}/∂q_{c}"));
        }
        for c in 0..3 {
            close(j.dl[k][c], g[11 + c], &format!("∂R_{k}/∂λ_{c}"));
        }
        lagrangian += r[k]
            .v2
            .unwrap_generic(nalgebra::Const::<14>, nalgebra::Const::<14>)
            * nu[k];
    }
    for a in 0..11 {
        for b in 0..11 {
            close(h.qq[a][b], lagrangian[(a, b)], &format!("q_{a}–q_{b}"));
        }
        for k in 0..3 {
            close(h.lq[k][a], lagrangian[(11 + k, a)], &format!("λ_{k}–q_{a}"));
            for l in 0..3 {
                close(lagrangian[(11 + k, 11 + l)], 0.0, "λ–λ");
            }
        }
    }
    // the chain force does reach the girdle: W is not zero there
    assert!(j.dl.iter().take(6).flatten().any(|w| w.abs() > 1e-3));
}

/// Every element's length is unchanged by the coordinates outside its span (the structural
/// dependency the structured derivatives rely on) and changes with some inside it, at two
/// postures; the spans are smaller than the 11 coordinates for most elements.
#[test]
fn element_lengths_depend_on_their_spans_only() {
    use num_dual::DualSVec64;
    let s = ocp_model(false);
    let (q45, _, _) = point(&s);
    let (_, c) = s
        .model
        .rhythm_posture_near(0.0, 100.0, 0.0, 5.0, 81.441, None)
        .unwrap();
    let mut total = 0;
    for q in [q45, c.angles] {
        let qd: Vec<DualSVec64<11>> = (0..11)
            .map(|j| DualSVec64::<11>::from_re(q[j]).derivative(j))
            .collect();
        let k = s.model.kinematics(&qd);
        total = 0;
        for i in 0..s.model.elements.len() {
            let span = s.model.element_span(i);
            total += span.coordinates.len();
            let g = s
                .model
                .element_length(&k, i)
                .eps
                .unwrap_generic(nalgebra::Const::<11>, nalgebra::U1);
            let name = &s.model.elements[i].name;
            for j in 0..11 {
                if !span.coordinates.contains(&j) {
                    // zero but for the rounding of rotations composed in the thorax frame
                    assert!(
                        g[j].abs() < 1e-12,
                        "{name}: ∂l/∂q_{j} = {} outside its span",
                        g[j]
                    );
                }
            }
            assert!(
                span.coordinates.iter().any(|&j| g[j].abs() > 1e-6),
                "{name}: no coordinate of {:?} moves it",
                span.coordinates
            );
        }
    }
    let ne = s.model.elements.len();
    assert!(
        total < 6 * ne,
        "{total} span coordinates over {ne} elements"
    );
}

/// The shoulder NLP (one interval per phase) against central differences at its initial
/// guess, column by column at one collocation point: the Jacobian of the constraints in
/// every state and control column there, the Hessian of the Lagrangian in the activation
/// columns (exact: the q–q block's omitted third-derivative terms are not in them). Entries
/// the structural pattern leaves out — the muscle term's rows and pairs outside each
/// element's span — must be zero, and every entry in it must match.
#[test]
fn shoulder_nlp_derivatives_match_differences_in_the_columns_of_one_point() {
    use ocp::nlp::Nlp;
    let o = ocp::driver::Overrides {
        intervals: Some(1),
        ..Default::default()
    };
    let (_, problem) = ocp::driver::load(&problem_file(), &o).expect("loads");
    let mut tr = ocp::transcription::Transcription::new(&problem).expect("transcribes");
    let (n, m) = (tr.num_variables(), tr.num_constraints());
    let x0 = tr.x0.clone();
    let lambda: Vec<f64> = (0..m).map(|i| 0.5 + 0.25 * (i % 5) as f64).collect();
    let (jn, hn) = (tr.jacobian_nonzeros(), tr.hessian_nonzeros());
    let (mut jr, mut jc) = (vec![0; jn], vec![0; jn]);
    tr.jacobian_structure(&mut jr, &mut jc);
    let (mut hr, mut hc) = (vec![0; hn], vec![0; hn]);
    tr.hessian_structure(&mut hr, &mut hc);
    let mut jv = vec![0.0; jn];
    tr.jacobian_values(&x0, true, &mut jv).unwrap();
    let mut hv = vec![0.0; hn];
    tr.hessian_values(&x0, true, 1.0, &lambda, &mut hv).unwrap();
    // ∇L = ∇f + Jᵀλ
    let grad_l = |tr: &mut ocp::transcription::Transcription, x: &[f64]| -> Vec<f64> {
        let mut g = vec![0.0; n];
        tr.gradient(x, true, &mut g).unwrap();
        let mut v = vec![0.0; jn];
        tr.jacobian_values(x, true, &mut v).unwrap();
        for k in 0..jn {
            g[jc[k]] += lambda[jr[k]] * v[k];
        }
        g
    };
    let at_point = " at point 2 of phase 'raise'";
    let columns: Vec<usize> = (0..n)
        .filter(|&v| tr.describe_var(v).ends_with(at_point))
        .collect();
    assert!(columns.len() > 300, "{} columns", columns.len());
    let (mut worst_j, mut worst_h, mut checked_h) =
        ((0.0f64, String::new()), (0.0f64, String::new()), 0);
    for &c in &columns {
        let h = 1e-6 * (1.0 + x0[c].abs());
        let (mut xp, mut xm) = (x0.clone(), x0.clone());
        xp[c] += h;
        xm[c] -= h;
        let (mut gp, mut gm) = (vec![0.0; m], vec![0.0; m]);
        tr.constraints(&xp, true, &mut gp).unwrap();
        tr.constraints(&xm, true, &mut gm).unwrap();
        let mut exact = vec![0.0; m];
        for k in (0..jn).filter(|&k| jc[k] == c) {
            exact[jr[k]] += jv[k];
        }
        let (err, r, fd) = worst_entry(&exact, &gp, &gm, h);
        keep_worst(&mut worst_j, err, || {
            let (row, var) = (tr.describe_row(r), tr.describe_var(c));
            format!("{row} / {var}: {} against {fd}", exact[r])
        });
        if !tr.describe_var(c).starts_with("state 'a_") {
            continue;
        }
        checked_h += 1;
        let (lp, lm) = (grad_l(&mut tr, &xp), grad_l(&mut tr, &xm));
        let mut exact = vec![0.0; n];
        for k in 0..hn {
            if hc[k] == c {
                exact[hr[k]] += hv[k];
            } else if hr[k] == c {
                exact[hc[k]] += hv[k];
            }
        }
        let (err, r, fd) = worst_entry(&exact, &lp, &lm, h);
        keep_worst(&mut worst_h, err, || {
            let (row, var) = (tr.describe_var(r), tr.describe_var(c));
            format!("{row} / {var}: {} against {fd}", exact[r])
        });
    }
    assert_eq!(
        checked_h,
        problem.phases[0].shoulder().unwrap().model.elements.len()
    );
    assert!(
        worst_j.0 < 1e-5,
        "Jacobian: worst {:.2e}: {}",
        worst_j.0,
        worst_j.1
    );
    assert!(
        worst_h.0 < 1e-5,
        "Hessian: worst {:.2e}: {}",
        worst_h.0,
        worst_h.1
    );
}

/// Keeps the larger of `worst` and (`err`, its description).
fn keep_worst(worst: &mut (f64, String), err: f64, what: impl FnOnce() -> String) {
    if err > worst.0 {
        *worst = (err, what());
    }
}

/// The largest relative error of `exact` against the central differences (plus − minus)/2h:
/// (error, entry, difference).
fn worst_entry(exact: &[f64], plus: &[f64], minus: &[f64], h: f64) -> (f64, usize, f64) {
    let mut worst = (0.0, 0, 0.0);
    for r in 0..exact.len() {
        let fd = (plus[r] - minus[r]) / (2.0 * h);
        let err = (exact[r] - fd).abs() / (1.0 + fd.abs());
        if err > worst.0 {
            worst = (err, r, fd);
        }
    }
    worst
}

/// The simulator's closed form ∂u̇/∂a (`ShoulderOcp::activation_jacobian`: the forward
/// dynamics' linear map of the moments times each element's moment per activation) equals
/// dual numbers seeded in the activations of `accelerations`, and central differences.
#[test]
fn activation_jacobian_equals_dual_passes_of_the_accelerations() {
    let s = ocp_model(false);
    let (q, u, a) = point(&s);
    let r: Vec<f64> = (0..11).map(|j| 0.1 * (j as f64 - 5.0) / 5.0).collect();
    let closed = s
        .activation_jacobian(&q, &u, &a, &r)
        .expect("a closed form");
    let ne = a.len();
    type D = num_dual::Dual64;
    let c = |v: &[f64]| v.iter().map(|&x| D::from_re(x)).collect::<Vec<D>>();
    let (qd, ud, rd) = (c(&q), c(&u), c(&r));
    let mut worst = (0.0f64, String::new());
    for i in (0..ne).step_by(7) {
        let mut ad = c(&a);
        ad[i] = ad[i].derivative();
        let (udot, _) = s.accelerations(&qd, &ud, &ad, &rd).expect("regular");
        let h = 1e-6;
        let (mut ap, mut am) = (a.clone(), a.clone());
        ap[i] += h;
        am[i] -= h;
        let (up, _) = s.accelerations(&q, &u, &ap, &r).unwrap();
        let (um, _) = s.accelerations(&q, &u, &am, &r).unwrap();
        for j in 0..11 {
            let dual = udot[j].eps;
            let err = (closed[j][i] - dual).abs() / (1.0 + dual.abs());
            keep_worst(&mut worst, err, || {
                format!("u̇_{j}/a_{i}: {} against {dual}", closed[j][i])
            });
            let fd = (up[j] - um[j]) / (2.0 * h);
            assert!(
                (fd - dual).abs() <= 1e-5 * (1.0 + dual.abs()),
                "u̇_{j}/a_{i}: dual {dual} against differences {fd}"
            );
        }
    }
    assert!(
        worst.0 < 1e-10,
        "largest difference {:.2e}: {}",
        worst.0,
        worst.1
    );
    // the map is not trivially zero: the activations move the arm
    let size = closed.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(size > 1.0, "∂u̇/∂a up to {size}");
}
