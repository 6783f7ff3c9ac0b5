//! The DAS3 shoulder: lengths and moment arms of all 138 elements with their derivatives at
//! one posture (issue target: well under 100 µs on one core; the thorax-ellipsoid wraps of
//! the serratus anterior add a Newton solve each), and the closed-chain residuals.
//!
//! Also one point of the shoulder OCP (the muscle term's structured Jacobian and Hessian).
//!
//! Run with `cargo bench --bench shoulder`.

use criterion::{criterion_group, criterion_main, Criterion};
use ocp::biomech::shoulder::{das3_equilibrium, Shoulder};
use ocp::biomech::{load, AnyModel};
use std::hint::black_box;
use std::path::Path;

fn shoulder() -> Shoulder {
    let f = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/shoulder_das3.yaml");
    match load(&f, &Default::default()).expect("load") {
        AnyModel::Shoulder(s) => *s,
        AnyModel::Musculoskeletal(_) => panic!("not the shoulder"),
    }
}

fn bench(c: &mut Criterion) {
    let s = shoulder();
    let q = das3_equilibrium();
    c.bench_function("shoulder: 138 lengths + moment arms (11 DOF)", |b| {
        b.iter(|| black_box(s.lengths_and_moment_arms(black_box(&q))))
    });
    let qd: Vec<num_dual::DualSVec64<11>> = (0..11)
        .map(|i| num_dual::DualSVec64::<11>::from_re(q[i]).derivative(i))
        .collect();
    c.bench_function("shoulder: kinematics on 11-direction duals", |b| {
        b.iter(|| black_box(s.kinematics(black_box(&qd))))
    });
    let k = s.kinematics(&qd);
    c.bench_function("shoulder: 138 lengths on 11-direction duals", |b| {
        b.iter(|| {
            for i in 0..s.elements.len() {
                black_box(s.element_length(black_box(&k), i));
            }
        })
    });
    // one serratus-anterior-like path over the thorax ellipsoid (thorax frame, about its centre)
    let (p, sp) = ([-0.02, 0.09, -0.09], [0.138, -0.0612, -0.0238]);
    c.bench_function("shoulder: one thorax-ellipsoid wrap (f64 solve)", |b| {
        b.iter(|| {
            black_box(ocp::biomech::wrap::ellipsoid_path(
                black_box(p),
                black_box(sp),
                [0.147, 0.2079, 0.0944],
            ))
        })
    });
    c.bench_function("shoulder: closed-chain residuals", |b| {
        b.iter(|| black_box(s.chain_residuals(black_box(&q))))
    });
    // one collocation point of the shoulder OCP: the muscle term's structured Jacobian and
    // Hessian (all 138 elements; the per-iteration cost of `ocp solve` on a shoulder problem
    // is about points × (Jacobian + Hessian))
    let sh = ocp::biomech::shoulder::ocp::ShoulderOcp {
        model: s.clone(),
        reserve: 10.0,
        passive: false,
        body_mass_kg: 75.0,
        gh_stability: true,
    };
    let u = vec![0.2; 11];
    let a = vec![0.05; s.elements.len()];
    c.bench_function("shoulder OCP point: muscle-term Jacobian", |b| {
        b.iter(|| black_box(sh.muscle_jacobian(black_box(&q), &u, &a)))
    });
    let nu = vec![1.0; 11];
    c.bench_function("shoulder OCP point: muscle-term Hessian", |b| {
        b.iter(|| black_box(sh.muscle_hessian(black_box(&q), &u, &a, &nu)))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
