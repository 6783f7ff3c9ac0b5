//! OpenSim models: loading the 80-muscle LaiUhlrich2022 model (issue 22 target: under 100 ms),
//! its mass matrix and inverse dynamics at the default posture, and every muscle's length over
//! its wrap objects with the moment arms about all 35 coordinates (one dual pass per
//! coordinate, as `ocp model show` does); the solving model loaded from the `.osim` and from
//! its model file (`ocp model import`).
//!
//! Run with `cargo bench --bench osim`.

use criterion::{criterion_group, criterion_main, Criterion};
use ocp::biomech::multibody::Spatial;
use ocp::biomech::osim::load_osim;
use std::hint::black_box;
use std::path::Path;

fn bench(c: &mut Criterion) {
    let f = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/osim/LaiUhlrich2022_scaled.osim");
    c.bench_function(
        "osim: load LaiUhlrich2022 (80 muscles, 44 wrap cylinders)",
        |b| b.iter(|| black_box(load_osim(black_box(&f)).expect("load"))),
    );
    let m = load_osim(&f).expect("load");
    let settings = ocp::biomech::ModelSettings::default();
    c.bench_function("osim: LaiUhlrich2022 solving model from the .osim", |b| {
        b.iter(|| black_box(ocp::biomech::load(black_box(&f), &settings).expect("load")))
    });
    let (_, text) = m.model_file("bench").expect("model file");
    let yaml = std::env::temp_dir().join(format!("ocp-bench-lai-{}.yaml", std::process::id()));
    std::fs::write(&yaml, text).expect("write");
    c.bench_function(
        "osim: LaiUhlrich2022 solving model from its model file",
        |b| b.iter(|| black_box(ocp::biomech::load(black_box(&yaml), &settings).expect("load"))),
    );
    std::fs::remove_file(&yaml).ok();
    let q = m.default_posture();
    let mb = &m.skeleton.multibody;
    c.bench_function("osim: LaiUhlrich2022 mass matrix (35 coordinates)", |b| {
        b.iter(|| black_box(mb.mass_matrix::<f64, Spatial>(black_box(&q))))
    });
    let u = vec![0.3; q.len()];
    let mut tau = vec![0.0; q.len()];
    c.bench_function("osim: LaiUhlrich2022 inverse dynamics", |b| {
        b.iter(|| mb.inverse_dynamics::<f64, Spatial>(black_box(&q), &u, &u, &[], &mut tau))
    });
    c.bench_function("osim: LaiUhlrich2022 80 lengths + moment arms", |b| {
        b.iter(|| black_box(m.lengths_and_moment_arms(black_box(&q))))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
