//! Cost of one full derivative evaluation of the transcribed NLP (what one Ipopt iteration
//! asks for), and of evaluating a compiled expression tape on `f64` and on 8-direction duals.
//!
//! Run with `cargo bench --bench derivatives`.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use num_dual::DualSVec64;
use ocp::driver::{self, Overrides};
use ocp::expr::{self, Resolved, Resolver, Tape};
use ocp::nlp::Nlp;
use ocp::transcription::Transcription;
use std::hint::black_box;
use std::path::Path;

/// The NLP of a benchmark file at `intervals` intervals (points as in the file).
fn transcription(file: &str, intervals: usize) -> Transcription {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("problems/benchmarks")
        .join(file);
    let o = Overrides {
        intervals: Some(intervals),
        ..Overrides::default()
    };
    let (_, problem) = driver::load(&path, &o).expect("load");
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
        // a point off the guess, and multipliers that are all nonzero (no element is skipped)
        let x: Vec<f64> = tr
            .x0
            .iter()
            .enumerate()
            .map(|(j, &v)| v + 1e-3 * v.abs().max(0.1) * ((j % 7) as f64 - 3.0) / 3.0)
            .collect();
        let (mut lo, mut hi) = (vec![0.0; n], vec![0.0; n]);
        tr.variable_bounds(&mut lo, &mut hi);
        let x = x
            .iter()
            .zip(lo.iter().zip(&hi))
            .map(|(&v, (&l, &h))| v.clamp(l, h))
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
    let mut group = c.benchmark_group("nlp_full_derivatives");
    for file in ["brachistochrone.yaml", "goddard_rocket_cops.yaml"] {
        let stem = file.trim_end_matches(".yaml");
        for intervals in [50, 400] {
            let mut tr = transcription(file, intervals);
            let mut b = Buffers::new(&tr);
            group.throughput(Throughput::Elements(tr.jacobian_nonzeros() as u64));
            let id = BenchmarkId::new(
                stem,
                format!(
                    "{intervals}iv_n{}_m{}_jnz{}_hnz{}",
                    tr.n(),
                    tr.m(),
                    tr.jacobian_nonzeros(),
                    tr.hessian_nonzeros()
                ),
            );
            group.bench_function(id, |bench| bench.iter(|| full_evaluation(&mut tr, &mut b)));
        }
    }
    group.finish();
}

/// Slots: v = 0, theta = 1, g = 9.8 as a constant.
struct BrachistochroneNames;

impl Resolver for BrachistochroneNames {
    fn ident(&self, name: &str) -> Option<Resolved<'_>> {
        match name {
            "v" => Some(Resolved::Input(0)),
            "theta" => Some(Resolved::Input(1)),
            "g" => Some(Resolved::Constant(9.8)),
            _ => None,
        }
    }
}

fn compile(src: &str) -> Tape {
    let ast = expr::parse(src).expect("parse");
    expr::compile(&ast, &BrachistochroneNames).expect("compile")
}

fn tape_eval(c: &mut Criterion) {
    let mut group = c.benchmark_group("tape_eval");
    let exprs = [
        ("v_sin_theta", "v*sin(theta)"),
        ("g_cos_theta", "g*cos(theta)"),
        (
            "goddard_like",
            "(theta - 310*v^2*exp(-500*(theta - 1)) - v*(1/theta)^2)/v",
        ),
    ];
    for (name, src) in exprs {
        let tape = compile(src);
        let xf = [2.5f64, 0.8];
        let mut wsf: Vec<f64> = Vec::new();
        group.bench_function(BenchmarkId::new("f64", name), |bench| {
            bench.iter(|| tape.eval(black_box(&xf[..]), &mut wsf))
        });
        // two seeded directions, as the Jacobian chunks do (8 lanes, only some seeded)
        let xd: [DualSVec64<8>; 2] = [
            DualSVec64::<8>::from_re(2.5).derivative(0),
            DualSVec64::<8>::from_re(0.8).derivative(1),
        ];
        let mut wsd: Vec<DualSVec64<8>> = Vec::new();
        group.bench_function(BenchmarkId::new("dual_svec8", name), |bench| {
            bench.iter(|| tape.eval(black_box(&xd[..]), &mut wsd))
        });
    }
    group.finish();
}

criterion_group!(benches, nlp_derivatives, tape_eval);
criterion_main!(benches);
