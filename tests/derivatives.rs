//! Exact derivatives of the transcribed NLP against central finite differences, on every
//! benchmark problem file.
//!
//! At several seeded random points (near the initial guess, or uniform inside narrow finite
//! bounds) this compares
//!
//! * the objective gradient with central differences of the objective,
//! * the full constraint Jacobian with central differences of the constraints, including the
//!   entries outside the structural pattern (which must be zero: the pattern is a superset),
//! * the Hessian of the Lagrangian `σ ∇²f + Σ λ_i ∇²g_i` (random σ, λ), expanded from its lower
//!   triangle, with central differences of the exact `σ ∇f + Jᵀλ`, again over all entries.
//!
//! A small mesh keeps every NLP at a few hundred variables, so dense matrices are fine.

use ocp::driver::{self, Overrides};
use ocp::nlp::Nlp;
use ocp::problem::Problem;
use ocp::spec::SchemeSpec;
use ocp::transcription::{TimeVar, Transcription};
use std::path::{Path, PathBuf};

/// Relative tolerance of Jacobian (and gradient) entries.
const TOL_JAC: f64 = 1e-5;
/// Relative tolerance of Hessian entries.
const TOL_HESS: f64 = 1e-4;
/// Random points per problem and scheme.
const POINTS: usize = 6;

/// xorshift64*: deterministic, dependency-free.
struct Rng(u64);

impl Rng {
    fn new(seed: u64) -> Rng {
        Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }
    fn next_u64(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        x.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    /// Uniform in [0, 1).
    fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Uniform in [a, b).
    fn uniform(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.unit()
    }
    /// Uniform in ±[lo, hi).
    fn signed(&mut self, lo: f64, hi: f64) -> f64 {
        let v = self.uniform(lo, hi);
        if self.next_u64() & 1 == 0 {
            v
        } else {
            -v
        }
    }
}

fn seed_of(name: &str) -> u64 {
    // FNV-1a: a per-problem seed that does not depend on the iteration order
    name.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
    })
}

fn benchmark_files() -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("problems/benchmarks");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.expect("directory entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "yaml" || e == "yml"))
        .collect();
    files.sort();
    assert!(
        files.len() >= 13,
        "expected the 13 benchmark files, found {}",
        files.len()
    );
    files
}

/// Intervals × points of the small meshes.
#[derive(Debug, Clone, Copy)]
struct MeshSize(usize, usize);

const SMALL: MeshSize = MeshSize(3, 3);

fn load(path: &Path, scheme: Option<SchemeSpec>, mesh: MeshSize) -> (Problem, Transcription) {
    let o = Overrides {
        intervals: Some(mesh.0),
        points: Some(mesh.1),
        scheme,
        ..Overrides::default()
    };
    let (_, problem) = driver::load(path, &o).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let tr = Transcription::new(&problem).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    (problem, tr)
}

/// A readable name for every variable, from the public layout.
fn column_names(problem: &Problem, tr: &Transcription) -> Vec<String> {
    let mut names: Vec<String> = (0..tr.n()).map(|j| format!("x[{j}]")).collect();
    for (lay, ph) in tr.phases.iter().zip(&problem.phases) {
        for p in 0..lay.num_points() {
            for (s, st) in ph.states.iter().enumerate() {
                names[lay.state_var(p, s)] = format!("{}: state {} at point {p}", ph.name, st.name);
            }
            for (c, co) in ph.controls.iter().enumerate() {
                if let Some(v) = lay.control_var(p, c) {
                    names[v] = format!("{}: control {} at point {p}", ph.name, co.name);
                }
            }
        }
        for (k, q) in ph.integrals.iter().enumerate() {
            names[lay.q_offset + k] = format!("{}: integral {}", ph.name, q.name);
        }
        if let TimeVar::Free(v) = lay.t0 {
            names[v] = format!("{}: t0", ph.name);
        }
        if let TimeVar::Free(v) = lay.tf {
            names[v] = format!("{}: tf", ph.name);
        }
    }
    for (k, p) in problem.parameters.iter().enumerate() {
        names[tr.param_offset + k] = format!("parameter {}", p.name);
    }
    names
}

/// How a test point is drawn.
#[derive(Debug, Clone, Copy)]
enum Draw {
    /// `x0 + r·max(|x0|, 0.1)·u`, `u ∈ [−1, 1]`, clamped to the bounds.
    NearGuess(f64),
    /// Uniform inside finite bounds no wider than 50; `NearGuess(0.05)` elsewhere.
    InBounds,
}

fn draw_point(nlp: &impl Nlp, x0: &[f64], how: Draw, rng: &mut Rng) -> Vec<f64> {
    let n = nlp.num_variables();
    let (mut lo, mut hi) = (vec![0.0; n], vec![0.0; n]);
    nlp.variable_bounds(&mut lo, &mut hi);
    (0..n)
        .map(|j| {
            let near = |rng: &mut Rng, r: f64| {
                (x0[j] + r * x0[j].abs().max(0.1) * rng.uniform(-1.0, 1.0)).clamp(lo[j], hi[j])
            };
            if lo[j] == hi[j] {
                return lo[j];
            }
            match how {
                Draw::NearGuess(r) => near(rng, r),
                Draw::InBounds => {
                    if lo[j].is_finite() && hi[j].is_finite() && hi[j] - lo[j] <= 50.0 {
                        rng.uniform(lo[j], hi[j])
                    } else {
                        near(rng, 0.05)
                    }
                }
            }
        })
        .collect()
}

/// `rel <= tol`, false for NaN.
fn within(rel: f64, tol: f64) -> bool {
    rel <= tol
}

fn step(x: f64) -> f64 {
    1e-6 * x.abs().max(1.0)
}

/// The worst entry of one comparison.
#[derive(Debug, Clone, Default)]
struct Worst {
    /// |a − b| / max(1, |a|, |b|)
    rel: f64,
    row: usize,
    col: usize,
    exact: f64,
    fd: f64,
    structural: bool,
}

impl Worst {
    fn update(&mut self, row: usize, col: usize, exact: f64, fd: f64, structural: bool) {
        let rel = if exact.is_finite() && fd.is_finite() {
            (exact - fd).abs() / 1f64.max(exact.abs()).max(fd.abs())
        } else {
            f64::INFINITY
        };
        if rel > self.rel || (rel.is_nan() && !self.rel.is_nan()) {
            *self = Worst {
                rel,
                row,
                col,
                exact,
                fd,
                structural,
            };
        }
    }
}

/// Names used in messages.
struct Names<'a> {
    rows: &'a [String],
    cols: &'a [String],
}

impl Names<'_> {
    fn row(&self, i: usize) -> String {
        self.rows
            .get(i)
            .cloned()
            .unwrap_or_else(|| format!("g[{i}]"))
    }
    fn col(&self, j: usize) -> String {
        self.cols
            .get(j)
            .cloned()
            .unwrap_or_else(|| format!("x[{j}]"))
    }
}

/// The worst errors at one point.
#[derive(Debug, Clone, Default)]
struct PointReport {
    gradient: Worst,
    jacobian: Worst,
    hessian: Worst,
}

/// Dense exact Jacobian (m × n, row-major) from the sparse values; also returns the pattern.
fn dense_jacobian(nlp: &mut impl Nlp, x: &[f64]) -> (Vec<f64>, Vec<bool>) {
    let (n, m) = (nlp.num_variables(), nlp.num_constraints());
    let nnz = nlp.jacobian_nonzeros();
    let (mut r, mut c, mut v) = (vec![0; nnz], vec![0; nnz], vec![0.0; nnz]);
    nlp.jacobian_structure(&mut r, &mut c);
    nlp.jacobian_values(x, true, &mut v)
        .expect("jacobian_values");
    let mut jac = vec![0.0; m * n];
    let mut pat = vec![false; m * n];
    for k in 0..nnz {
        assert!(r[k] < m && c[k] < n, "Jacobian nonzero {k} out of range");
        jac[r[k] * n + c[k]] += v[k];
        pat[r[k] * n + c[k]] = true;
    }
    (jac, pat)
}

/// ∇L(xp) − ∇L(xm) of L = σ f + λᵀ g, differenced term by term before the terms are summed:
/// a gradient entry can be a sum of large terms (λ times forces of 1e4 N) that a step in
/// one variable barely changes, and differencing the sums would leave their rounding
/// (1e-9 of a sum of 1e7, divided by 2h = 2e-6: 7e-4 on a metabolic Hessian entry of 0.13)
/// in the finite difference.
fn lagrangian_gradient_difference(
    nlp: &mut impl Nlp,
    xp: &[f64],
    xm: &[f64],
    sigma: f64,
    lambda: &[f64],
) -> Vec<f64> {
    let n = nlp.num_variables();
    let (mut gp, mut gm) = (vec![0.0; n], vec![0.0; n]);
    nlp.gradient(xp, true, &mut gp).expect("gradient");
    nlp.gradient(xm, true, &mut gm).expect("gradient");
    let mut diff: Vec<f64> = gp.iter().zip(&gm).map(|(p, m)| sigma * (p - m)).collect();
    let nnz = nlp.jacobian_nonzeros();
    let (mut r, mut c) = (vec![0; nnz], vec![0; nnz]);
    let (mut vp, mut vm) = (vec![0.0; nnz], vec![0.0; nnz]);
    nlp.jacobian_structure(&mut r, &mut c);
    nlp.jacobian_values(xp, true, &mut vp)
        .expect("jacobian_values");
    nlp.jacobian_values(xm, true, &mut vm)
        .expect("jacobian_values");
    for k in 0..nnz {
        diff[c[k]] += lambda[r[k]] * (vp[k] - vm[k]);
    }
    diff
}

/// Compares all derivatives at `x`.
fn check_point(nlp: &mut impl Nlp, x: &[f64], rng: &mut Rng) -> PointReport {
    let (n, m) = (nlp.num_variables(), nlp.num_constraints());
    let mut rep = PointReport::default();
    let f = nlp.objective(x, true).expect("objective at the test point");
    assert!(f.is_finite());
    let mut g = vec![0.0; m];
    nlp.constraints(x, true, &mut g).expect("constraints");
    if let Some(i) = g.iter().position(|v| !v.is_finite()) {
        panic!("constraint {i} is {} at the test point", g[i]);
    }

    // gradient
    let mut grad = vec![0.0; n];
    nlp.gradient(x, true, &mut grad).expect("gradient");
    let mut xp = x.to_vec();
    for j in 0..n {
        let h = step(x[j]);
        xp[j] = x[j] + h;
        let fp = nlp.objective(&xp, true).expect("objective");
        xp[j] = x[j] - h;
        let fm = nlp.objective(&xp, true).expect("objective");
        xp[j] = x[j];
        rep.gradient
            .update(0, j, grad[j], (fp - fm) / (2.0 * h), true);
    }

    // Jacobian, over all m × n entries
    let (jac, pat) = dense_jacobian(nlp, x);
    let (mut gp, mut gm) = (vec![0.0; m], vec![0.0; m]);
    for j in 0..n {
        let h = step(x[j]);
        xp[j] = x[j] + h;
        nlp.constraints(&xp, true, &mut gp).expect("constraints");
        xp[j] = x[j] - h;
        nlp.constraints(&xp, true, &mut gm).expect("constraints");
        xp[j] = x[j];
        for i in 0..m {
            let fd = (gp[i] - gm[i]) / (2.0 * h);
            rep.jacobian
                .update(i, j, jac[i * n + j], fd, pat[i * n + j]);
        }
    }

    // Hessian of the Lagrangian, symmetric expansion of the lower triangle
    assert!(nlp.has_hessian());
    let sigma = rng.uniform(0.5, 2.0);
    let lambda: Vec<f64> = (0..m).map(|_| rng.signed(0.5, 1.5)).collect();
    let nnz = nlp.hessian_nonzeros();
    let (mut hr, mut hc, mut hv) = (vec![0; nnz], vec![0; nnz], vec![0.0; nnz]);
    nlp.hessian_structure(&mut hr, &mut hc);
    nlp.hessian_values(x, true, sigma, &lambda, &mut hv)
        .expect("hessian_values");
    let mut hess = vec![0.0; n * n];
    let mut hpat = vec![false; n * n];
    let mut seen = std::collections::HashSet::new();
    for k in 0..nnz {
        let (r, c) = (hr[k], hc[k]);
        assert!(r < n && c < n, "Hessian nonzero {k} out of range");
        assert!(
            r >= c,
            "Hessian nonzero {k} ({r}, {c}) is not in the lower triangle"
        );
        assert!(
            seen.insert((r, c)),
            "Hessian nonzero ({r}, {c}) listed twice"
        );
        hess[r * n + c] += hv[k];
        hpat[r * n + c] = true;
        if r != c {
            hess[c * n + r] += hv[k];
            hpat[c * n + r] = true;
        }
    }
    for j in 0..n {
        let h = step(x[j]);
        let mut xm = x.to_vec();
        xp[j] = x[j] + h;
        xm[j] = x[j] - h;
        let dl = lagrangian_gradient_difference(nlp, &xp, &xm, sigma, &lambda);
        xp[j] = x[j];
        for i in 0..n {
            let fd = dl[i] / (2.0 * h);
            rep.hessian
                .update(i, j, hess[i * n + j], fd, hpat[i * n + j]);
        }
    }
    rep
}

fn describe(what: &str, w: &Worst, names: &Names, hessian: bool) -> String {
    let row = if hessian {
        names.col(w.row)
    } else if what == "gradient" {
        "objective".to_string()
    } else {
        names.row(w.row)
    };
    format!(
        "{what}: rel err {:.3e} at row {} '{}', col {} '{}': exact {:.12e}, fd {:.12e}{}",
        w.rel,
        w.row,
        row,
        w.col,
        names.col(w.col),
        w.exact,
        w.fd,
        if w.structural {
            ""
        } else {
            " (OUTSIDE the structural pattern)"
        }
    )
}

/// Checks one problem file with one scheme; returns (summary line, failures).
fn check_file(path: &Path, scheme: Option<SchemeSpec>, mesh: MeshSize) -> (String, Vec<String>) {
    let (problem, mut tr) = load(path, scheme, mesh);
    let cols = column_names(&problem, &tr);
    let rows = tr.row_names.clone();
    let x0 = tr.x0.clone();
    let label = format!(
        "{} [{} {}x{}]",
        problem.name,
        match scheme {
            Some(SchemeSpec::FlippedLgr) => "flipped_lgr",
            _ => "lgr",
        },
        mesh.0,
        mesh.1
    );
    let mut rng = Rng::new(seed_of(&label));
    let draws = [Draw::NearGuess(1e-3), Draw::NearGuess(0.05), Draw::InBounds];
    let names = Names {
        rows: &rows,
        cols: &cols,
    };
    let mut failures = Vec::new();
    let mut worst = PointReport::default();
    for k in 0..POINTS {
        let how = draws[k % draws.len()];
        let x = draw_point(&tr, &x0, how, &mut rng);
        let rep = check_point(&mut tr, &x, &mut rng);
        for (what, w, tol, hess) in [
            ("gradient", &rep.gradient, TOL_JAC, false),
            ("jacobian", &rep.jacobian, TOL_JAC, false),
            ("hessian", &rep.hessian, TOL_HESS, true),
        ] {
            if !within(w.rel, tol) {
                failures.push(format!(
                    "{label}, point {k} ({how:?}): {}",
                    describe(what, w, &names, hess)
                ));
            }
        }
        for (acc, w) in [
            (&mut worst.gradient, rep.gradient),
            (&mut worst.jacobian, rep.jacobian),
            (&mut worst.hessian, rep.hessian),
        ] {
            if w.rel > acc.rel || w.rel.is_nan() {
                *acc = w;
            }
        }
    }
    let summary = format!(
        "{label:<45} n={:<4} m={:<4} worst rel err: gradient {:.1e}, jacobian {:.1e}, hessian {:.1e}",
        tr.n(),
        tr.m(),
        worst.gradient.rel,
        worst.jacobian.rel,
        worst.hessian.rel
    );
    (summary, failures)
}

fn check_files(files: &[PathBuf], scheme: Option<SchemeSpec>, mesh: MeshSize) {
    let mut failures = Vec::new();
    for f in files {
        let (summary, fails) = check_file(f, scheme, mesh);
        println!("{summary}");
        failures.extend(fails);
    }
    assert!(
        failures.is_empty(),
        "{} derivative mismatch(es):\n{}",
        failures.len(),
        failures.join("\n")
    );
}

#[test]
fn lgr_derivatives_match_finite_differences_on_every_benchmark() {
    check_files(&benchmark_files(), None, SMALL);
}

#[test]
fn flipped_lgr_derivatives_match_finite_differences_on_every_benchmark() {
    check_files(&benchmark_files(), Some(SchemeSpec::FlippedLgr), SMALL);
}

#[test]
fn other_mesh_sizes_match_finite_differences() {
    let files = benchmark_files();
    check_files(&files, None, MeshSize(2, 5));
    check_files(&files, Some(SchemeSpec::FlippedLgr), MeshSize(4, 2));
    check_files(&files, None, MeshSize(1, 1));
}

/// A synthetic problem that uses what the benchmarks do not: explicit time in free-time
/// phases, parameters in dynamics, path constraints, integrals in events and costs, nonlinear
/// events, interp1, aux expressions and a phase-local mesh.
const COVERAGE: &str = r#"
name: derivative_coverage
constants: {k: 0.7}
parameters:
  - {name: a, lower: 0.5, upper: 2.0, guess: 1.0}
  - {name: b, guess: 0.3}
data:
  tab:
    columns:
      s: [0.0, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0]
      c: [1.0, 1.2, 0.9, 1.4, 1.1, 1.0, 0.8, 1.3]
phases:
  - name: one
    t0: {lower: -0.5, upper: 0.5, guess: 0.0}
    tf: {lower: 1.0, upper: 3.0, guess: 1.5}
    states:
      - {name: x, lower: 0.5, upper: 3.0, initial: 1.0, guess: [1.0, 1.5]}
      - {name: v, guess: [0.2, -0.1]}
    controls:
      - {name: u, lower: -2.0, upper: 2.0, guess: 0.5}
      - {name: w, lower: 0.1, upper: 1.0, guess: 0.4}
    aux:
      drag: "b*v*smooth_abs(v, 0.1)"
    dynamics:
      x: "v*cos(a*t) + b*x*u"
      v: "(u - drag)/x + t^2*w - k*sin(x*w)*interp1(tab, c, t + 1)"
    path:
      - {name: energy, expr: "x^2*w + exp(0.3*v*u) - a*t", upper: 10.0}
      - {name: ratio, expr: "sqrt(x)*atan2(v, w) + log(x + w) + smooth_max(u, w, 0.05)", lower: -5.0}
    integrals:
      - {name: E, integrand: "u^2*w + t*v^2 + a*x*b"}
  - name: two
    t0: {lower: 1.0, upper: 3.0, guess: 1.5}
    tf: {lower: 2.0, upper: 5.0, guess: 3.0}
    states:
      - {name: x, guess: [1.5, 1.2]}
      - {name: v, guess: [-0.1, 0.3]}
    controls:
      - {name: u, guess: 0.2}
    dynamics:
      x: "v*a"
      v: "-a*x + u*t/(1 + t^2) - b*v^3"
    integrals:
      - {name: F, integrand: "(x - 1)^2*t + u^2*tanh(v)"}
    mesh: {intervals: 2, points: 4}
linkage:
  - {phases: [one, two]}
events:
  - {name: e1, expr: "one.final(x)*one.tf + two.F*a - one.E^2*b", lower: -100.0, upper: 100.0}
  - {name: e2, expr: "two.final(v)^2 + sin(two.tf - one.t0)*a", equals: 0.5}
objective:
  minimize: "one.E*two.tf + a^2*b + two.final(x)*two.tf"
  costs:
    - {name: lag, type: integral, phase: two, integrand: "x*u^2*t + a*v^2"}
"#;

#[test]
fn synthetic_coverage_problem_matches_finite_differences() {
    let path = Path::new(env!("CARGO_TARGET_TMPDIR")).join("derivative_coverage.yaml");
    std::fs::write(&path, COVERAGE).expect("write the coverage problem");
    let files = [path];
    check_files(&files, None, SMALL);
    check_files(&files, Some(SchemeSpec::FlippedLgr), SMALL);
    check_files(&files, None, MeshSize(2, 5));
}

/// A model phase whose path constraints, integrals and cost terms read the model's outputs
/// (forces, fibre lengths and velocities, power, moment arms, generalised forces,
/// accelerations, jerks, joint reactions, metabolic inputs) and every output cost term; `{model}` and `{dynamics}`
/// are filled in.
const MODEL_OUTPUTS: &str = r#"
name: output_coverage
model: {file: "{model}", dynamics: {dynamics}, fiber_length_limits: [0.3, 1.9], fiber_velocity_limit: 2.0}
phases:
  - name: down
    t0: 0.0
    tf: 0.5
    states:
      # moderate postures and speeds: at the model's limits (±20 rad/s, q2 = 2.5) passive
      # forces and the accelerations' squares reach 1e7, where central differences lose 1e-4
      # to rounding
      - {name: q1, initial: 0.0, final: 0.5, lower: -0.1, upper: 0.6}
      - {name: q2, initial: 0.0, final: 1.0, lower: 0.0, upper: 1.2}
      - {name: u1, initial: 0.0, lower: -2, upper: 2}
      - {name: u2, initial: 0.0, lower: -2, upper: 2}
    aux:
      press: "R_knee_x*R_knee_y/1000"
    path:
      - {name: vas, expr: "F_VAS/1000", upper: 5}
      - {name: mix, expr: "lM_SOL*vM_GAS + P_BFSH/100 + r_GAS_q1*tau_q2 + press", upper: 1.0e6}
      - {name: acc, expr: "udot_q2^2 + udot_q1*R_hip", upper: 1.0e9}
      - {name: active, expr: "fl_VAS*Fact_GAS/1000", upper: 1.0e9}
      - {name: jolt, expr: "jerk_q2/100 + Fpas_VAS/1000", upper: 1.0e9}
    integrals:
      - {name: W, integrand: "P_VAS^2/1000 + F_TA*lM_TA"}
objective:
  minimize: "down.W/1000"
  costs:
    - {name: effort, type: effort}
    - {name: fatigue, type: activation, exponent: 3}
    - {name: stress, type: stress, muscles: [VAS, G*]}
    - {name: force, type: muscle_force, weight: 1.0e-4}
    - {name: work, type: mechanical_work, weight: 1.0e-3}
    - {name: knee, type: joint_reaction, joints: [knee, hip]}
    - {name: torque, type: torque}
    - {name: smooth, type: acceleration, weight: 1.0e-3}
    - {name: energy, type: metabolic, weight: 1.0e-3}
    - {name: energy_b, type: metabolic, model: bhargava2004, basal: false, weight: 1.0e-3}
    - {name: minjerk, type: jerk, weight: 1.0e-6}
"#;

#[test]
fn model_outputs_and_output_costs_match_finite_differences() {
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/squat2d.yaml");
    let mut files = Vec::new();
    for dynamics in ["implicit", "explicit"] {
        let path = Path::new(env!("CARGO_TARGET_TMPDIR"))
            .join(format!("derivative_outputs_{dynamics}.yaml"));
        let src = MODEL_OUTPUTS
            .replace("{model}", &model.display().to_string())
            .replace("{dynamics}", dynamics);
        std::fs::write(&path, src).expect("write the output coverage problem");
        files.push(path);
    }
    check_files(&files, Some(SchemeSpec::FlippedLgr), MeshSize(2, 3));
    check_files(&files, None, MeshSize(1, 2));
}

/// The checker itself: a wrapper NLP with a wrong Jacobian value, a Jacobian entry missing
/// from the pattern and a wrong Hessian value must each be caught.
mod checker {
    use super::*;
    use ocp::nlp::EvalResult;

    #[derive(Clone, Copy, PartialEq)]
    enum Fault {
        JacobianValue,
        JacobianPattern,
        HessianValue,
        HessianPattern,
    }

    struct Faulty {
        inner: Transcription,
        fault: Fault,
    }

    impl Nlp for Faulty {
        fn num_variables(&self) -> usize {
            self.inner.num_variables()
        }
        fn num_constraints(&self) -> usize {
            self.inner.num_constraints()
        }
        fn variable_bounds(&self, l: &mut [f64], u: &mut [f64]) {
            self.inner.variable_bounds(l, u)
        }
        fn constraint_bounds(&self, l: &mut [f64], u: &mut [f64]) {
            self.inner.constraint_bounds(l, u)
        }
        fn initial_point(&self, x: &mut [f64]) {
            self.inner.initial_point(x)
        }
        fn objective(&mut self, x: &[f64], new_x: bool) -> EvalResult<f64> {
            self.inner.objective(x, new_x)
        }
        fn gradient(&mut self, x: &[f64], new_x: bool, g: &mut [f64]) -> EvalResult {
            self.inner.gradient(x, new_x, g)
        }
        fn constraints(&mut self, x: &[f64], new_x: bool, g: &mut [f64]) -> EvalResult {
            self.inner.constraints(x, new_x, g)
        }
        fn jacobian_nonzeros(&self) -> usize {
            self.inner.jacobian_nonzeros() - usize::from(self.fault == Fault::JacobianPattern)
        }
        fn jacobian_structure(&self, r: &mut [usize], c: &mut [usize]) {
            let nnz = self.inner.jacobian_nonzeros();
            let (mut rr, mut cc) = (vec![0; nnz], vec![0; nnz]);
            self.inner.jacobian_structure(&mut rr, &mut cc);
            let k = r.len();
            r.copy_from_slice(&rr[..k]);
            c.copy_from_slice(&cc[..k]);
        }
        fn jacobian_values(&mut self, x: &[f64], new_x: bool, v: &mut [f64]) -> EvalResult {
            let mut all = vec![0.0; self.inner.jacobian_nonzeros()];
            self.inner.jacobian_values(x, new_x, &mut all)?;
            let k = v.len();
            v.copy_from_slice(&all[..k]);
            if self.fault == Fault::JacobianValue {
                v[k / 2] *= 1.0 + 1e-3;
                v[k / 2] += 1e-3;
            }
            Ok(())
        }
        fn has_hessian(&self) -> bool {
            true
        }
        fn hessian_nonzeros(&self) -> usize {
            self.inner.hessian_nonzeros() - usize::from(self.fault == Fault::HessianPattern)
        }
        fn hessian_structure(&self, r: &mut [usize], c: &mut [usize]) {
            let nnz = self.inner.hessian_nonzeros();
            let (mut rr, mut cc) = (vec![0; nnz], vec![0; nnz]);
            self.inner.hessian_structure(&mut rr, &mut cc);
            let k = r.len();
            r.copy_from_slice(&rr[..k]);
            c.copy_from_slice(&cc[..k]);
        }
        fn hessian_values(
            &mut self,
            x: &[f64],
            new_x: bool,
            sigma: f64,
            lambda: &[f64],
            v: &mut [f64],
        ) -> EvalResult {
            let mut all = vec![0.0; self.inner.hessian_nonzeros()];
            self.inner
                .hessian_values(x, new_x, sigma, lambda, &mut all)?;
            let k = v.len();
            v.copy_from_slice(&all[..k]);
            if self.fault == Fault::HessianValue {
                v[k / 2] *= 1.0 + 1e-2;
                v[k / 2] += 1e-2;
            }
            Ok(())
        }
    }

    #[test]
    fn checker_catches_injected_faults() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("problems/benchmarks/goddard_rocket_cops.yaml");
        let (_, tr) = load(&path, None, SMALL);
        let x0 = tr.x0.clone();
        for fault in [
            Fault::JacobianValue,
            Fault::JacobianPattern,
            Fault::HessianValue,
            Fault::HessianPattern,
        ] {
            let mut nlp = Faulty {
                inner: tr.clone(),
                fault,
            };
            let mut rng = Rng::new(7);
            // the last Hessian / Jacobian entry must be nonzero at x for the pattern faults
            let x = draw_point(&nlp, &x0, Draw::NearGuess(0.05), &mut rng);
            let rep = check_point(&mut nlp, &x, &mut rng);
            let (w, tol) = match fault {
                Fault::JacobianValue | Fault::JacobianPattern => (&rep.jacobian, TOL_JAC),
                Fault::HessianValue | Fault::HessianPattern => (&rep.hessian, TOL_HESS),
            };
            assert!(!within(w.rel, tol), "fault not detected: {w:?}");
            let pattern_fault = matches!(fault, Fault::JacobianPattern | Fault::HessianPattern);
            assert_eq!(!w.structural, pattern_fault, "{w:?}");
            // and the untouched derivatives still pass
            assert!(within(rep.gradient.rel, TOL_JAC), "{:?}", rep.gradient);
        }
    }
}
