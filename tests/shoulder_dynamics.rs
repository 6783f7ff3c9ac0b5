//! Dynamics of the closed-chain shoulder: the mass matrix against the kinetic energy, forward
//! dynamics against inverse dynamics and the constraint accelerations, the compliant chain
//! against VALIDATION.md, the GH joint reaction against Newton's law for the arm, the glenoid
//! cone, and the DAS3 muscle model at the passive equilibrium.

#![allow(clippy::needless_range_loop)]

mod common;
use common::shoulder;
use ocp::biomech::multibody::Spatial;
use ocp::biomech::shoulder::dynamics::Glenoid;
use ocp::biomech::shoulder::{das3_equilibrium, ChainMode, Shoulder};

/// A posture on the closed chain near the equilibrium, and a speed tangent to it.
fn posture(s: &Shoulder) -> (Vec<f64>, Vec<f64>) {
    let mut q = das3_equilibrium();
    q[7] += 0.3;
    q[9] += 0.2;
    let q = s.correct_angles(&q).unwrap().angles;
    // a tangent speed: project a trial speed onto the null space of Wᵀ
    let w = s.constraint_basis(&q);
    let mut u: Vec<f64> = (0..11).map(|i| 0.3 * ((i as f64) * 1.7).sin()).collect();
    for _ in 0..50 {
        for k in 0..3 {
            let wk: Vec<f64> = (0..11).map(|j| w[j][k]).collect();
            let d: f64 = (0..11).map(|j| wk[j] * u[j]).sum();
            let nn: f64 = wk.iter().map(|v| v * v).sum();
            for j in 0..11 {
                u[j] -= d / nn * wk[j];
            }
        }
    }
    (q, u)
}

#[test]
fn mass_matrix_is_the_hessian_of_the_kinetic_energy() {
    let s = shoulder();
    let (q, _) = posture(&s);
    let m = s.mass_matrix(&q);
    let h = 1e-3;
    let e = |u: &[f64]| s.tree.energy::<f64, Spatial>(&q, u);
    let zero = vec![0.0; 11];
    for i in 0..11 {
        for j in 0..11 {
            assert!((m[i][j] - m[j][i]).abs() < 1e-12, "symmetry {i} {j}");
            let mut pp = zero.clone();
            pp[i] += h;
            pp[j] += h;
            let mut pm = zero.clone();
            pm[i] += h;
            pm[j] -= h;
            let mut mp = zero.clone();
            mp[i] -= h;
            mp[j] += h;
            let mut mm = zero.clone();
            mm[i] -= h;
            mm[j] -= h;
            let fd = (e(&pp) - e(&pm) - e(&mp) + e(&mm)) / (4.0 * h * h);
            assert!(
                (fd - m[i][j]).abs() < 1e-7 + 1e-6 * m[i][i].abs(),
                "M[{i}][{j}] = {} vs ∂²T/∂u² = {fd}",
                m[i][j]
            );
        }
        assert!(m[i][i] > 0.0);
    }
}

#[test]
fn rigid_forward_dynamics_inverts_the_inverse_dynamics_and_keeps_the_chain_closed() {
    let s = shoulder();
    assert_eq!(s.scapulothoracic, ChainMode::Rigid);
    let (q, u) = posture(&s);
    let tau: Vec<f64> = (0..11).map(|i| 2.0 * ((i as f64) * 0.9).cos()).collect();
    let (udot, lam) = s.forward_dynamics(&q, &u, &tau).unwrap();
    // M u̇ + h = τ + W λ
    let mut id = vec![0.0; 11];
    s.inverse_dynamics(&q, &u, &udot, &[], &mut id);
    let w = s.constraint_basis(&q);
    for j in 0..11 {
        let wl: f64 = (0..3).map(|k| w[j][k] * lam[k]).sum();
        assert!(
            (id[j] - tau[j] - wl).abs() < 1e-9,
            "DOF {j}: {} vs {}",
            id[j],
            tau[j] + wl
        );
    }
    // the chain functions have zero second derivative along q(t) = q + u t + ½ u̇ t²
    // (second differences at h and h/2, Richardson-extrapolated: u̇ is large on the light
    // scapula, so the h² term of a plain second difference is not negligible)
    let at = |t: f64| -> Vec<f64> {
        let qt: Vec<f64> = (0..11)
            .map(|i| q[i] + u[i] * t + 0.5 * udot[i] * t * t)
            .collect();
        s.chain_residuals(&qt)
    };
    let free = |t: f64| -> Vec<f64> {
        let qt: Vec<f64> = (0..11).map(|i| q[i] + u[i] * t).collect();
        s.chain_residuals(&qt)
    };
    let second = |f: &dyn Fn(f64) -> Vec<f64>, k: usize| {
        let d = |h: f64| (f(-h)[k] - 2.0 * f(0.0)[k] + f(h)[k]) / (h * h);
        let h = 2e-4;
        (4.0 * d(h / 2.0) - d(h)) / 3.0
    };
    for k in 0..3 {
        let with = second(&at, k);
        let without = second(&free, k);
        assert!(
            with.abs() < 1e-4 * without.abs().max(1e-3),
            "constraint {k}: c̈ = {with:e} (without u̇: {without:e})"
        );
    }
}

#[test]
fn compliant_chain_forces_match_das3_at_its_equilibrium() {
    let mut s = shoulder();
    s.scapulothoracic = ChainMode::Penalty;
    s.conoid_mode = ChainMode::Penalty;
    let q = das3_equilibrium();
    let lam = s.compliant_chain_forces(&q);
    // VALIDATION.md §1: TS (83.26, 123.66, 217.98) N, AI (42.94, 28.38, 211.37) N, pressing
    let ts = (83.26f64.powi(2) + 123.66f64.powi(2) + 217.98f64.powi(2)).sqrt();
    let ai = (42.94f64.powi(2) + 28.38f64.powi(2) + 211.37f64.powi(2)).sqrt();
    assert!((lam[0] - ts).abs() < 0.01 * ts, "TS {} vs {ts}", lam[0]);
    assert!((lam[1] - ai).abs() < 0.01 * ai, "AI {} vs {ai}", lam[1]);
    // conoid stretched 11.7 mm at 80 kN/m: about 0.94 kN, in tension
    assert!(
        (lam[2] - 80000.0 * (0.0291 - 0.0174)).abs() < 15.0,
        "conoid {}",
        lam[2]
    );
    // the generalised contact force equals Jᵀ f of the documented force vectors
    let f = s.contact_forces(&q);
    let w = s.constraint_basis(&q);
    let k = s.kinematics(&q);
    let _ = k;
    for (c, fc) in f.iter().enumerate() {
        let n = (fc[0] * fc[0] + fc[1] * fc[1] + fc[2] * fc[2]).sqrt();
        assert!((n - lam[c]).abs() < 1e-9 * n);
        // Jᵀ f by finite differences of the contact point
        let h = 1e-7;
        for j in 0..11 {
            let mut qp = q.clone();
            qp[j] += h;
            let mut qm = q.clone();
            qm[j] -= h;
            let pp = s.contact_points(&s.kinematics(&qp))[c];
            let pm = s.contact_points(&s.kinematics(&qm))[c];
            let jt: f64 = (0..3).map(|d| (pp[d] - pm[d]) / (2.0 * h) * fc[d]).sum();
            assert!(
                (jt - w[j][c] * lam[c]).abs() < 1e-5 * n,
                "contact {c} DOF {j}: {jt} vs {}",
                w[j][c] * lam[c]
            );
        }
    }
    // forward dynamics with the compliant chain reports those forces
    let zero = vec![0.0; 11];
    let (_, l2) = s.forward_dynamics(&q, &zero, &zero).unwrap();
    for k in 0..3 {
        assert!((l2[k] - lam[k]).abs() < 1e-9 * lam[k].abs());
    }
}

#[test]
fn gh_reaction_is_newtons_law_for_the_arm() {
    let s = shoulder();
    let (q, _) = posture(&s);
    let zero = vec![0.0; 11];
    let (base, per) = s.gh_reaction_terms(&q, &zero, &zero, &[]).unwrap();
    // static, no muscles: the scapula carries the arm's weight
    let gh = s.gh_body().unwrap();
    let inside = s.tree.subtree(gh);
    let mass: f64 = s
        .tree
        .bodies
        .iter()
        .zip(&inside)
        .filter(|(_, i)| **i)
        .map(|(b, _)| b.mass)
        .sum();
    assert!(mass > 1.0 && mass < 10.0);
    assert!(base[0].abs() < 1e-9 && base[2].abs() < 1e-9);
    assert!((base[1] - mass * 9.80665).abs() < 1e-9, "{base:?}");
    // with a 2 kg hand load the weight grows by 19.6 N
    let loaded = s.with_hand_load(2.0);
    let (b2, _) = loaded.gh_reaction_terms(&q, &zero, &zero, &[]).unwrap();
    assert!((b2[1] - base[1] - 2.0 * 9.80665).abs() < 1e-9);
    // an element from the scapula straight to the humerus pulls the arm towards its origin
    let scap = s.body("scapula_r").unwrap();
    let k = s.kinematics(&q);
    let mut checked = 0;
    for (i, e) in s.elements.iter().enumerate() {
        let straight = e.path.len() == 2 && e.wraps.is_empty();
        let (b0, p0) = e.path[0];
        let (b1, p1) = e.path[1];
        if !(straight && b0 == Some(scap) && b1.is_some_and(|b| inside[b])) {
            continue;
        }
        let o = s.tree.position(&k, b0, p0);
        let x = s.tree.position(&k, b1, p1);
        let d: Vec<f64> = (0..3).map(|c| o[c] - x[c]).collect();
        let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        for c in 0..3 {
            assert!((per[i][c] - d[c] / n).abs() < 1e-12, "{}", e.name);
        }
        checked += 1;
    }
    assert!(
        checked >= 3,
        "only {checked} straight scapulohumeral elements"
    );
    // an element that does not cross GH exerts no net force on the arm
    for (i, e) in s.elements.iter().enumerate() {
        let ends_in = e
            .path
            .iter()
            .filter(|(b, _)| b.is_some_and(|b| inside[b]))
            .count();
        if ends_in == 0 || ends_in == e.path.len() {
            assert!(per[i].iter().all(|v| v.abs() < 1e-12), "{}", e.name);
        }
    }
}

#[test]
fn glenoid_cone() {
    let g = Glenoid::dsem();
    // the DSEM glenoid faces medially (−x) in the scapula frame
    assert!(g.normal[0] < -0.9, "{:?}", g.normal);
    assert!((g.stability(g.normal) + 1.0).abs() < 1e-12);
    assert_eq!(g.stability(g.normal.map(|v| -v)), f64::INFINITY);
    // on the rim in each principal direction
    let (ta, ts) = g.tan_half_angles;
    let rim_ap: Vec<f64> = (0..3)
        .map(|i| g.normal[i] + ta * g.anterior_posterior[i])
        .collect();
    let rim_si: Vec<f64> = (0..3)
        .map(|i| g.normal[i] + ts * g.superior_inferior[i])
        .collect();
    assert!(g.stability([rim_ap[0], rim_ap[1], rim_ap[2]]).abs() < 1e-12);
    assert!(g.stability([rim_si[0], rim_si[1], rim_si[2]]).abs() < 1e-12);
    let (angle, limit) = g.angles([rim_si[0], rim_si[1], rim_si[2]]);
    assert!((angle - 44.37).abs() < 1e-9 && (limit - 44.37).abs() < 1e-9);
}

#[test]
fn das3_passive_forces_at_the_equilibrium() {
    let s = shoulder();
    let q = das3_equilibrium();
    let (lengths, _) = s.lengths_and_moment_arms(&q);
    // VALIDATION.md §1 (DAS3's own lengths come from polynomial surrogates that the data
    // README measures 30 mm RMS off the geometry, so only the order of magnitude can agree)
    for (name, documented) in [
        ("trap_scap11", 41.1),
        ("delt_clav_1", 51.1),
        ("serr_ant_4", 81.2),
        ("pect_maj_t_5", 8.2),
        ("supra_1", 6.4),
    ] {
        let i = s.elements.iter().position(|e| e.name == name).unwrap();
        let e = &s.elements[i];
        let (st, f) = e.das3_isometric(0.0, lengths[i]);
        let d = e.das3(0.0, st, 0.0, lengths[i]);
        assert!(d.imbalance.abs() < 1e-10);
        // passive, tensile, and below the element's strength
        assert!(f > 0.0 && f < e.max_isometric_force, "{name}: {f}");
        eprintln!(
            "{name}: {f:.1} N (DAS3 {documented} N), length {:.4}",
            lengths[i]
        );
    }
}
