//! Cost of the squat (`problems/squat.yaml`, 2 phases × 20 intervals × 3 flipped-LGR points,
//! 2-DOF 5-muscle model): one full derivative evaluation of its NLP (what one Ipopt iteration
//! asks for), the Hessian and the Jacobian alone, the model kernels alone on `f64` and on the
//! dual numbers the transcription uses (and the skeleton's inverse dynamics on the planar and
//! on the spatial algebra of the one multibody), and the whole solve end to end.
//!
//! Run with `cargo bench --bench squat`.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use num_dual::{Dual2SVec64, DualNum, DualSVec64};
use ocp::biomech::multibody::{Planar, Spatial};
use ocp::biomech::{self, Model};
use ocp::driver::{self, Overrides};
use ocp::nlp::Nlp;
use ocp::transcription::Transcription;
use std::hint::black_box;
use std::path::{Path, PathBuf};

fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

/// The squat's NLP, with the mesh of the problem file.
fn transcription() -> Transcription {
    let (_, problem) =
        driver::load(&repo("problems/squat.yaml"), &Overrides::default()).expect("load");
    Transcription::new(&problem).expect("transcribe")
}

/// Buffers for one evaluation of everything Ipopt asks for per iteration.
struct Buffers {
    x: Vec<f64>,
    grad: Vec<f64>,
    g: Vec<f64>,
    jac: Vec<f64>,
    lambda: Vec<f64>,
    hess: Vec<f64>,
}

impl Buffers {
    fn new(tr: &Transcription) -> Buffers {
        let (n, m) = (tr.num_variables(), tr.num_constraints());
        // a point off the guess (inside the bounds), and multipliers that are all nonzero (no
        // element is skipped)
        let (mut lo, mut hi) = (vec![0.0; n], vec![0.0; n]);
        tr.variable_bounds(&mut lo, &mut hi);
        let x = tr
            .x0
            .iter()
            .zip(lo.iter().zip(&hi))
            .enumerate()
            .map(|(j, (&v, (&l, &h)))| {
                (v + 1e-3 * v.abs().max(0.1) * ((j % 7) as f64 - 3.0) / 3.0).clamp(l, h)
            })
            .collect();
        Buffers {
            x,
            grad: vec![0.0; n],
            g: vec![0.0; m],
            jac: vec![0.0; tr.jacobian_nonzeros()],
            lambda: (0..m).map(|i| 0.5 + (i % 5) as f64 * 0.25).collect(),
            hess: vec![0.0; tr.hessian_nonzeros()],
        }
    }
}

fn full_evaluation(tr: &mut Transcription, b: &mut Buffers) -> f64 {
    let x = black_box(&b.x[..]);
    let f = tr.objective(x, true).expect("objective");
    tr.gradient(x, false, &mut b.grad).expect("gradient");
    tr.constraints(x, false, &mut b.g).expect("constraints");
    tr.jacobian_values(x, false, &mut b.jac).expect("jacobian");
    tr.hessian_values(x, false, black_box(1.0), black_box(&b.lambda), &mut b.hess)
        .expect("hessian");
    black_box(&b.grad);
    black_box(&b.g);
    black_box(&b.jac);
    black_box(&b.hess);
    f
}

fn nlp_derivatives(c: &mut Criterion) {
    let mut tr = transcription();
    let mut b = Buffers::new(&tr);
    let size = format!(
        "n{}_m{}_jnz{}_hnz{}",
        tr.n(),
        tr.m(),
        tr.jacobian_nonzeros(),
        tr.hessian_nonzeros()
    );
    let mut group = c.benchmark_group("squat_nlp");
    group.bench_function(BenchmarkId::new("full_derivatives", &size), |bench| {
        bench.iter(|| full_evaluation(&mut tr, &mut b))
    });
    group.throughput(Throughput::Elements(tr.hessian_nonzeros() as u64));
    group.bench_function(BenchmarkId::new("hessian", &size), |bench| {
        bench.iter(|| {
            tr.hessian_values(
                black_box(&b.x),
                true,
                black_box(1.0),
                black_box(&b.lambda),
                &mut b.hess,
            )
            .expect("hessian");
            black_box(&b.hess);
        })
    });
    group.throughput(Throughput::Elements(tr.jacobian_nonzeros() as u64));
    group.bench_function(BenchmarkId::new("jacobian", &size), |bench| {
        bench.iter(|| {
            tr.jacobian_values(black_box(&b.x), true, &mut b.jac)
                .expect("jacobian");
            black_box(&b.jac);
        })
    });
    group.finish();
}

/// A mid-squat state: q, u and the five activations.
const Q: [f64; 2] = [0.3, 0.6];
const U: [f64; 2] = [0.4, -0.7];
const A: [f64; 5] = [0.15, 0.05, 0.2, 0.3, 0.1];

/// `q`, `u`, `a` as `D`, with the first `seeded` of the 9 inputs (q, u, a in that order) seeded
/// by `seed(value, direction)`.
fn inputs<D: DualNum<Primitive = f64> + Copy>(
    seeded: usize,
    seed: impl Fn(f64, usize) -> D,
) -> (Vec<D>, Vec<D>, Vec<D>) {
    let all: Vec<D> = Q
        .iter()
        .chain(&U)
        .chain(&A)
        .enumerate()
        .map(|(k, &v)| if k < seeded { seed(v, k) } else { D::from(v) })
        .collect();
    (all[0..2].to_vec(), all[2..4].to_vec(), all[4..].to_vec())
}

fn model_kernels(c: &mut Criterion) {
    let model: Model =
        biomech::load_model(&repo("models/squat2d.yaml"), &Default::default()).expect("model");
    let mut group = c.benchmark_group("squat_model");

    // u̇(q, u, a) on f64
    let (q, u, a) = inputs::<f64>(0, |v, _| v);
    let mut out = vec![0.0; model.ndof()];
    group.bench_function("accelerations/f64", |bench| {
        bench.iter(|| {
            model.accelerations(black_box(&q), black_box(&u), black_box(&a), &mut out);
            black_box(&out);
        })
    });

    // all 9 inputs seeded: the Jacobian of u̇ in one pass
    let (q, u, a) = inputs::<DualSVec64<9>>(9, |v, k| DualSVec64::<9>::from_re(v).derivative(k));
    let mut out = vec![DualSVec64::<9>::from_re(0.0); model.ndof()];
    group.bench_function("accelerations/dual_svec9", |bench| {
        bench.iter(|| {
            model.accelerations(black_box(&q), black_box(&u), black_box(&a), &mut out);
            black_box(&out);
        })
    });

    // q, u and the first activation seeded: a 5 × 5 Hessian block of u̇
    let (q, u, a) = inputs::<Dual2SVec64<5>>(5, |v, k| Dual2SVec64::<5>::from_re(v).derivative(k));
    let mut out = vec![Dual2SVec64::<5>::from_re(0.0); model.ndof()];
    group.bench_function("accelerations/dual2_svec5", |bench| {
        bench.iter(|| {
            model.accelerations(black_box(&q), black_box(&u), black_box(&a), &mut out);
            black_box(&out);
        })
    });

    // one muscle's element M⁻¹Q_i(q, u, a_i), as the transcription's Hessian evaluates it
    for (i, (muscle, &ai)) in model.muscles.iter().zip(&A).enumerate() {
        let mut z: Vec<Dual2SVec64<5>> = Q
            .iter()
            .chain(&U)
            .enumerate()
            .map(|(k, &v)| Dual2SVec64::<5>::from_re(v).derivative(k))
            .collect();
        z.push(Dual2SVec64::<5>::from_re(ai).derivative(4));
        let mut out = vec![Dual2SVec64::<5>::from_re(0.0); model.ndof()];
        let id = BenchmarkId::new("muscle_accelerations/dual2_svec5", &muscle.name);
        group.bench_function(id, |bench| {
            bench.iter(|| {
                model.muscle_accelerations(
                    black_box(&z[0..2]),
                    black_box(&z[2..4]),
                    black_box(z[4]),
                    black_box(i),
                    &mut out,
                );
                black_box(&out);
            })
        });
    }

    // the skeleton's inverse dynamics on the planar algebra (what the squat runs on) and on
    // the spatial one (the same tree in 3-D): the planar fast path's worth
    let (q, u, _) = inputs::<Dual2SVec64<5>>(5, |v, k| Dual2SVec64::<5>::from_re(v).derivative(k));
    let udot = vec![Dual2SVec64::<5>::from_re(1.0); model.ndof()];
    let mut tau = vec![Dual2SVec64::<5>::from_re(0.0); model.ndof()];
    let mb = &model.multibody;
    group.bench_function("inverse_dynamics/dual2_svec5/planar", |bench| {
        bench.iter(|| {
            mb.inverse_dynamics::<_, Planar>(black_box(&q), black_box(&u), &udot, &[], &mut tau);
            black_box(&tau);
        })
    });
    group.bench_function("inverse_dynamics/dual2_svec5/spatial", |bench| {
        bench.iter(|| {
            mb.inverse_dynamics::<_, Spatial>(black_box(&q), black_box(&u), &udot, &[], &mut tau);
            black_box(&tau);
        })
    });
    group.finish();
}

fn end_to_end(c: &mut Criterion) {
    let path = repo("problems/squat.yaml");
    let mut group = c.benchmark_group("squat_solve");
    group.sample_size(10);
    group.bench_function("solve_file", |bench| {
        bench.iter(|| {
            let (_, sol) =
                driver::solve_file(black_box(&path), &Overrides::default()).expect("solve");
            assert!(sol.status.is_success(), "{}", sol.message);
            black_box(sol.objective)
        })
    });
    group.finish();
}

criterion_group!(benches, nlp_derivatives, model_kernels, end_to_end);
criterion_main!(benches);
