//! Forward simulation: ODE integrators for ẋ = f(t, x).
//!
//! Four methods, chosen by [`Method`]:
//! - explicit Euler (order 1) and classical RK4 (order 4), fixed step;
//! - Dormand–Prince 5(4) (order 5), adaptive with error control on `atol + rtol·|x|`, or with a
//!   fixed step;
//! - Radau IIA with three stages (order 5, L-stable, stiffly accurate) for stiff models: each
//!   step solves its 3n stage equations by simplified Newton with the exact Jacobian (forward
//!   dual numbers over the system's structural pattern) and a sparse LU from faer, whose
//!   symbolic analysis is done once per run. Adaptive by step doubling, or fixed step.
//!
//! Every method stops exactly at the requested output times (and so at control breaks, when
//! they are among them), so that a piecewise control never falls inside a step.
//!
//! [`model`] builds systems from problem phases and musculoskeletal models, re-simulates
//! solutions (`ocp simulate`, `ocp solve --verify`) and runs IFDOC.

pub mod model;
pub mod plant;
pub mod request;

pub use crate::solution::verification::{Method, Options, Stats};

use faer::linalg::solvers::Solve;
use faer::sparse::linalg::solvers::{Lu, SymbolicLu};
use faer::sparse::{SparseColMat, Triplet};
use num_dual::{DualNum, DualSVec64};

/// Errors of a simulation.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// Stopped by Ctrl-C or SIGTERM (the solver's interrupt flag).
    #[error("interrupted")]
    Interrupted,
    /// The state became NaN or infinite.
    #[error("the state is not finite at t = {t} s (the step may be too large for this method: try `--method radau`)")]
    NotFinite {
        /// Time of the failing step.
        t: f64,
    },
    /// The adaptive step fell below the smallest allowed step.
    #[error("the step size fell below {h_min:e} s at t = {t} s")]
    StepTooSmall {
        /// Time.
        t: f64,
        /// Smallest step.
        h_min: f64,
    },
    /// Radau's Newton iteration failed with a fixed step.
    #[error("the Newton iteration of the implicit step did not converge at t = {t} s (use an adaptive step or a smaller one)")]
    Newton {
        /// Time.
        t: f64,
    },
    /// The sparse LU failed (singular iteration matrix).
    #[error("the sparse LU of the Newton matrix failed at t = {t} s: {message}")]
    Lu {
        /// Time.
        t: f64,
        /// faer's message.
        message: String,
    },
    /// More steps than allowed.
    #[error("more than {0} steps")]
    TooManySteps(usize),
    /// Bad settings or inputs.
    #[error("{0}")]
    Input(String),
    /// The result files could not be written.
    #[error("writing into {}: {message}", dir.display())]
    Write {
        /// The output directory.
        dir: std::path::PathBuf,
        /// What failed.
        message: String,
    },
}

/// An ODE ẋ = f(t, x), evaluable on dual numbers, with its structural Jacobian pattern.
pub trait System {
    /// Number of states.
    fn dim(&self) -> usize;
    /// ẋ at (t, x).
    fn rhs<D: DualNum<Primitive = f64> + Copy>(&self, t: f64, x: &[D], out: &mut [D]);
    /// The entries (row, column) of ∂f/∂x that can be nonzero, from which variables each
    /// component depends on (never detected numerically).
    fn pattern(&self) -> Vec<(usize, usize)>;
    /// ∂f/∂x at (t, x) into `jac` (row-major, n × n), the columns where `cols` is true (the
    /// others zero); returns the right-hand-side evaluations it cost. By default
    /// [`jacobian`]'s dual passes; a system with closed forms for some columns overrides it.
    fn jacobian(&self, t: f64, x: &[f64], cols: &[bool], jac: &mut [f64]) -> usize {
        jacobian(self, t, x, cols, jac);
        jacobian_passes(cols)
    }
}

impl Method {
    /// Classical order of convergence.
    pub fn order(self) -> u32 {
        match self {
            Method::Euler => 1,
            Method::Rk4 => 4,
            Method::Rk45 | Method::Radau => 5,
        }
    }
}

impl Default for Options {
    fn default() -> Self {
        Options {
            method: Method::Rk45,
            step: 1e-3,
            adaptive: true,
            rtol: 1e-8,
            atol: 1e-10,
            max_steps: 5_000_000,
        }
    }
}

impl Stats {
    /// Adds another run's counters.
    pub fn add(&mut self, o: &Stats) {
        self.steps += o.steps;
        self.rejected += o.rejected;
        self.rhs_evals += o.rhs_evals;
        self.jacobian_evals += o.jacobian_evals;
        self.lu_factorizations += o.lu_factorizations;
        self.newton_iterations += o.newton_iterations;
    }
}

/// States at the output times.
#[derive(Debug, Clone)]
pub struct Trajectory {
    /// Output times.
    pub time: Vec<f64>,
    /// `states[k]`: the state at `time[k]`.
    pub states: Vec<Vec<f64>>,
    /// Work done.
    pub stats: Stats,
}

/// Columns seeded together in one pass of [`jacobian`].
const JACOBIAN_WIDTH: usize = 8;

/// The exact Jacobian ∂f/∂x at (t, x), dense row-major, by forward dual numbers: the columns
/// that the pattern says are not empty, [`JACOBIAN_WIDTH`] of them seeded in each evaluation
/// (one evaluation per column made the shoulder's accuracy check, 160 states through 138
/// muscle paths, take minutes per interval).
pub fn jacobian<S: System + ?Sized>(sys: &S, t: f64, x: &[f64], cols: &[bool], jac: &mut [f64]) {
    type D = DualSVec64<JACOBIAN_WIDTH>;
    let n = sys.dim();
    jac.iter_mut().for_each(|v| *v = 0.0);
    let active: Vec<usize> = (0..n).filter(|&j| cols[j]).collect();
    let mut xd: Vec<D> = x.iter().map(|&v| D::from_re(v)).collect();
    let mut out = vec![D::from_re(0.0); n];
    for chunk in active.chunks(JACOBIAN_WIDTH) {
        for (k, &j) in chunk.iter().enumerate() {
            xd[j] = D::from_re(x[j]).derivative(k);
        }
        sys.rhs(t, &xd, &mut out);
        for i in 0..n {
            let eps = out[i]
                .eps
                .unwrap_generic(nalgebra::Const::<JACOBIAN_WIDTH>, nalgebra::U1);
            for (k, &j) in chunk.iter().enumerate() {
                jac[i * n + j] = eps[k];
            }
        }
        for &j in chunk {
            xd[j] = D::from_re(x[j]);
        }
    }
}

/// Evaluations [`jacobian`] makes for `cols`.
pub fn jacobian_passes(cols: &[bool]) -> usize {
    cols.iter().filter(|c| **c).count().div_ceil(JACOBIAN_WIDTH)
}

fn finite(x: &[f64]) -> bool {
    x.iter().all(|v| v.is_finite())
}

fn err_norm(a: &[f64], b: &[f64], x0: &[f64], x1: &[f64], o: &Options) -> f64 {
    let n = a.len();
    let s: f64 = (0..n)
        .map(|i| {
            let sc = o.atol + o.rtol * x0[i].abs().max(x1[i].abs());
            let e = (a[i] - b[i]) / sc;
            e * e
        })
        .sum();
    (s / n.max(1) as f64).sqrt()
}

/// Integrates from `x0` at `t0` to the last of `times` (sorted, all ≥ t0), returning the
/// state at every one of `times`.
pub fn integrate<S: System>(
    sys: &S,
    t0: f64,
    x0: &[f64],
    times: &[f64],
    o: &Options,
) -> Result<Trajectory, SimError> {
    let n = sys.dim();
    if x0.len() != n {
        return Err(SimError::Input(format!(
            "{} initial values for {n} states",
            x0.len()
        )));
    }
    if !(o.step.is_finite() && o.step > 0.0) {
        return Err(SimError::Input(format!(
            "the step must be positive, got {}",
            o.step
        )));
    }
    if !finite(x0) {
        return Err(SimError::NotFinite { t: t0 });
    }
    if times.windows(2).any(|w| w[1] < w[0]) || times.first().is_some_and(|&t| t < t0) {
        return Err(SimError::Input(
            "output times must be sorted and not before the start".into(),
        ));
    }
    let mut st = Stepper::new(sys, o);
    let mut out = Trajectory {
        time: Vec::with_capacity(times.len()),
        states: Vec::with_capacity(times.len()),
        stats: Stats::default(),
    };
    let mut t = t0;
    let mut x = x0.to_vec();
    let mut h = o.step;
    let adaptive = o.adaptive && matches!(o.method, Method::Rk45 | Method::Radau);
    for &target in times {
        while target - t > 1e-12 * target.abs().max(1.0) {
            if crate::nlp::interrupt_flag().load(std::sync::atomic::Ordering::Relaxed) {
                return Err(SimError::Interrupted);
            }
            if st.stats.steps + st.stats.rejected >= o.max_steps {
                return Err(SimError::TooManySteps(o.max_steps));
            }
            let remaining = target - t;
            // fixed steps: an equal subdivision of the span to the next output time
            let hs = if adaptive {
                h.min(remaining)
            } else {
                remaining / (remaining / o.step - 1e-9).ceil().max(1.0)
            };
            match st.step(t, &x, hs, adaptive)? {
                StepResult::Accepted { x_new, h_next } => {
                    t = if hs == remaining { target } else { t + hs };
                    x = x_new;
                    if !finite(&x) {
                        return Err(SimError::NotFinite { t });
                    }
                    st.stats.steps += 1;
                    if adaptive && hs < remaining {
                        h = h_next;
                    } else if adaptive {
                        // the step was cut to hit the output time: keep the controller's step
                        h = h.max(h_next.min(h * 2.0));
                    }
                }
                StepResult::Rejected { h_next } => {
                    st.stats.rejected += 1;
                    h = h_next;
                    let h_min = 1e-14 * t.abs().max(1.0);
                    if h < h_min {
                        return Err(SimError::StepTooSmall { t, h_min });
                    }
                }
            }
        }
        out.time.push(target);
        out.states.push(x.clone());
    }
    out.stats = st.stats;
    Ok(out)
}

enum StepResult {
    Accepted { x_new: Vec<f64>, h_next: f64 },
    Rejected { h_next: f64 },
}

impl StepResult {
    /// The step-size controller of the adaptive methods: accept when the scaled error is at
    /// most 1; next step h · clamp(0.9 err^(−exponent), 0.2, max_growth) (at most 0.9 h after a
    /// rejection, h/4 when the error is not finite).
    fn control(
        err: f64,
        h: f64,
        exponent: f64,
        max_growth: f64,
        x_new: impl FnOnce() -> Vec<f64>,
    ) -> StepResult {
        if !err.is_finite() {
            return StepResult::Rejected { h_next: h * 0.25 };
        }
        let fac = (0.9 * err.max(1e-10).powf(-exponent)).clamp(0.2, max_growth);
        if err <= 1.0 {
            StepResult::Accepted {
                x_new: x_new(),
                h_next: h * fac,
            }
        } else {
            StepResult::Rejected {
                h_next: h * fac.min(0.9),
            }
        }
    }
}

// Dormand–Prince 5(4) tableau
const DP_C: [f64; 7] = [0.0, 0.2, 0.3, 0.8, 8.0 / 9.0, 1.0, 1.0];
const DP_A: [[f64; 6]; 7] = [
    [0.0; 6],
    [0.2, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
    [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
    [
        19372.0 / 6561.0,
        -25360.0 / 2187.0,
        64448.0 / 6561.0,
        -212.0 / 729.0,
        0.0,
        0.0,
    ],
    [
        9017.0 / 3168.0,
        -355.0 / 33.0,
        46732.0 / 5247.0,
        49.0 / 176.0,
        -5103.0 / 18656.0,
        0.0,
    ],
    [
        35.0 / 384.0,
        0.0,
        500.0 / 1113.0,
        125.0 / 192.0,
        -2187.0 / 6784.0,
        11.0 / 84.0,
    ],
];
const DP_B: [f64; 7] = [
    35.0 / 384.0,
    0.0,
    500.0 / 1113.0,
    125.0 / 192.0,
    -2187.0 / 6784.0,
    11.0 / 84.0,
    0.0,
];
const DP_E: [f64; 7] = [
    71.0 / 57600.0,
    0.0,
    -71.0 / 16695.0,
    71.0 / 1920.0,
    -17253.0 / 339200.0,
    22.0 / 525.0,
    -1.0 / 40.0,
];

/// Radau IIA, s = 3: the nodes c and the matrix A (its last row is b).
fn radau_tableau() -> ([f64; 3], [[f64; 3]; 3]) {
    let s6 = 6f64.sqrt();
    (
        [(4.0 - s6) / 10.0, (4.0 + s6) / 10.0, 1.0],
        [
            [
                (88.0 - 7.0 * s6) / 360.0,
                (296.0 - 169.0 * s6) / 1800.0,
                (-2.0 + 3.0 * s6) / 225.0,
            ],
            [
                (296.0 + 169.0 * s6) / 1800.0,
                (88.0 + 7.0 * s6) / 360.0,
                (-2.0 - 3.0 * s6) / 225.0,
            ],
            [(16.0 - s6) / 36.0, (16.0 + s6) / 36.0, 1.0 / 9.0],
        ],
    )
}

/// The weights of the stage increments Z_j in the collocation polynomial's increment at
/// s ∈ [0, 1] of a step (the cubic through (0, 0) and (c_j, Z_j)): Lagrange's basis on the
/// nodes 0, c_1, c_2, c_3, without the node 0 (its value is zero).
fn collocation_weights(c: &[f64; 3], s: f64) -> [f64; 3] {
    let nodes = [0.0, c[0], c[1], c[2]];
    std::array::from_fn(|j| {
        let cj = c[j];
        nodes
            .iter()
            .filter(|&&m| m != cj)
            .map(|&m| (s - m) / (cj - m))
            .product()
    })
}

struct Stepper<'a, S: System> {
    sys: &'a S,
    o: Options,
    n: usize,
    stats: Stats,
    // Radau: pattern of the 3n × 3n Newton matrix, its symbolic LU, the Jacobian
    pattern: Vec<(usize, usize)>,
    cols: Vec<bool>,
    symbolic: Option<SymbolicLu<usize>>,
    jac: Vec<f64>,
    /// Whether `jac` holds a Jacobian of this run (from an earlier point): Radau reuses it
    /// while Newton converges with it.
    jac_kept: bool,
    f_buf: Vec<f64>,
}

impl<'a, S: System> Stepper<'a, S> {
    fn new(sys: &'a S, o: &Options) -> Self {
        let n = sys.dim();
        let mut pattern = sys.pattern();
        pattern.retain(|&(r, c)| r < n && c < n);
        pattern.extend((0..n).map(|i| (i, i)));
        pattern.sort_unstable();
        pattern.dedup();
        let mut cols = vec![false; n];
        for &(_, c) in &pattern {
            cols[c] = true;
        }
        Stepper {
            sys,
            o: *o,
            n,
            stats: Stats::default(),
            pattern,
            cols,
            symbolic: None,
            jac: vec![0.0; n * n],
            jac_kept: false,
            f_buf: vec![0.0; n],
        }
    }

    fn f(&mut self, t: f64, x: &[f64]) -> Vec<f64> {
        self.stats.rhs_evals += 1;
        let mut out = std::mem::take(&mut self.f_buf);
        out.resize(self.n, 0.0);
        self.sys.rhs(t, x, &mut out);
        let r = out.clone();
        self.f_buf = out;
        r
    }

    fn step(&mut self, t: f64, x: &[f64], h: f64, adaptive: bool) -> Result<StepResult, SimError> {
        match self.o.method {
            Method::Euler => {
                let k = self.f(t, x);
                Ok(StepResult::Accepted {
                    x_new: x.iter().zip(&k).map(|(a, b)| a + h * b).collect(),
                    h_next: h,
                })
            }
            Method::Rk4 => {
                let n = self.n;
                let k1 = self.f(t, x);
                let x2: Vec<f64> = (0..n).map(|i| x[i] + 0.5 * h * k1[i]).collect();
                let k2 = self.f(t + 0.5 * h, &x2);
                let x3: Vec<f64> = (0..n).map(|i| x[i] + 0.5 * h * k2[i]).collect();
                let k3 = self.f(t + 0.5 * h, &x3);
                let x4: Vec<f64> = (0..n).map(|i| x[i] + h * k3[i]).collect();
                let k4 = self.f(t + h, &x4);
                Ok(StepResult::Accepted {
                    x_new: (0..n)
                        .map(|i| x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
                        .collect(),
                    h_next: h,
                })
            }
            Method::Rk45 => self.dopri(t, x, h, adaptive),
            Method::Radau => self.radau_adaptive(t, x, h, adaptive),
        }
    }

    fn dopri(&mut self, t: f64, x: &[f64], h: f64, adaptive: bool) -> Result<StepResult, SimError> {
        let n = self.n;
        let mut k: Vec<Vec<f64>> = Vec::with_capacity(7);
        for s in 0..7 {
            let xs: Vec<f64> = (0..n)
                .map(|i| x[i] + h * (0..s).map(|j| DP_A[s][j] * k[j][i]).sum::<f64>())
                .collect();
            k.push(self.f(t + DP_C[s] * h, &xs));
        }
        let x_new: Vec<f64> = (0..n)
            .map(|i| x[i] + h * (0..7).map(|s| DP_B[s] * k[s][i]).sum::<f64>())
            .collect();
        if !adaptive {
            return Ok(StepResult::Accepted { x_new, h_next: h });
        }
        let e: Vec<f64> = (0..n)
            .map(|i| h * (0..7).map(|s| DP_E[s] * k[s][i]).sum::<f64>())
            .collect();
        let zero = vec![0.0; n];
        let err = err_norm(&e, &zero, x, &x_new, &self.o);
        Ok(StepResult::control(err, h, 0.2, 5.0, || x_new))
    }

    /// One Radau IIA step of size h with the Jacobian in `self.jac`, Newton started from the
    /// stage increments `z0` (3n, zero when None): the new state and the stage increments;
    /// None when Newton fails.
    fn radau_step(
        &mut self,
        t: f64,
        x: &[f64],
        h: f64,
        z0: Option<Vec<f64>>,
    ) -> Result<Option<(Vec<f64>, Vec<f64>)>, SimError> {
        let n = self.n;
        let (c, a) = radau_tableau();
        // the Newton matrix I − h (A ⊗ J) over the structural pattern
        let mut trip = Vec::with_capacity(9 * self.pattern.len());
        for bi in 0..3 {
            for bj in 0..3 {
                for &(r, cc) in &self.pattern {
                    let mut v = -h * a[bi][bj] * self.jac[r * n + cc];
                    if bi == bj && r == cc {
                        v += 1.0;
                    }
                    trip.push(Triplet::new(bi * n + r, bj * n + cc, v));
                }
            }
        }
        let m = SparseColMat::<usize, f64>::try_new_from_triplets(3 * n, 3 * n, &trip).map_err(
            |e| SimError::Lu {
                t,
                message: format!("{e:?}"),
            },
        )?;
        if self.symbolic.is_none() {
            self.symbolic = Some(SymbolicLu::try_new(m.symbolic()).map_err(|e| SimError::Lu {
                t,
                message: format!("{e:?}"),
            })?);
        }
        let sym = self.symbolic.clone().expect("set above");
        let lu = match Lu::try_new_with_symbolic(sym, m.as_ref()) {
            Ok(lu) => lu,
            Err(_) => return Ok(None),
        };
        self.stats.lu_factorizations += 1;
        // stage increments Z (3n), starting from zero
        let mut z = z0.unwrap_or_else(|| vec![0.0; 3 * n]);
        let mut prev_norm = f64::INFINITY;
        for _ in 0..10 {
            self.stats.newton_iterations += 1;
            let mut fz: Vec<Vec<f64>> = Vec::with_capacity(3);
            for i in 0..3 {
                let xi: Vec<f64> = (0..n).map(|k| x[k] + z[i * n + k]).collect();
                let f = self.f(t + c[i] * h, &xi);
                if !finite(&f) {
                    return Ok(None);
                }
                fz.push(f);
            }
            // residual G = Z − h (A ⊗ I) F(Z); solve (I − h A⊗J) ΔZ = −G
            let mut rhs = faer::Mat::<f64>::zeros(3 * n, 1);
            for i in 0..3 {
                for k in 0..n {
                    let s: f64 = (0..3).map(|j| a[i][j] * fz[j][k]).sum();
                    rhs[(i * n + k, 0)] = -(z[i * n + k] - h * s);
                }
            }
            lu.solve_in_place(rhs.as_mut());
            let mut norm = 0.0;
            for i in 0..3 {
                for k in 0..n {
                    let d = rhs[(i * n + k, 0)];
                    z[i * n + k] += d;
                    let sc = self.o.atol + self.o.rtol * x[k].abs();
                    norm += (d / sc) * (d / sc);
                }
            }
            let norm = (norm / (3 * n) as f64).sqrt();
            if !norm.is_finite() {
                return Ok(None);
            }
            // converged: the increment is far below the error tolerance, or at round-off
            let tiny = z.iter().zip(0..).all(|(zi, i)| {
                let d: f64 = rhs[(i, 0)];
                d.abs() <= 1e-14 * (x[i % n].abs() + zi.abs()).max(1e-300)
            });
            if norm < 1e-3 || tiny {
                let x_new = (0..n).map(|k| x[k] + z[2 * n + k]).collect();
                return Ok(Some((x_new, z)));
            }
            if norm > prev_norm * 0.9 && prev_norm < f64::INFINITY && norm > 1.0 {
                return Ok(None); // diverging
            }
            prev_norm = norm;
        }
        Ok(None)
    }

    /// The Jacobian at (t, x) into `self.jac`.
    fn refresh_jacobian(&mut self, t: f64, x: &[f64]) {
        self.stats.jacobian_evals += 1;
        let mut jac = std::mem::take(&mut self.jac);
        self.stats.rhs_evals += self.sys.jacobian(t, x, &self.cols, &mut jac);
        self.jac = jac;
        self.jac_kept = true;
    }

    /// One Radau step (adaptive: by step doubling). The Newton iterations use the Jacobian of
    /// an earlier point while they converge with it, as RADAU5 does: the step solves the
    /// collocation equations themselves, so the Jacobian's age changes how fast Newton gets
    /// there, never the step's result. When Newton fails with a kept Jacobian, the step is
    /// tried again with a fresh one at (t, x) before the step size is cut.
    fn radau_adaptive(
        &mut self,
        t: f64,
        x: &[f64],
        h: f64,
        adaptive: bool,
    ) -> Result<StepResult, SimError> {
        let kept = self.jac_kept;
        if !kept {
            self.refresh_jacobian(t, x);
        }
        let before = self.stats.newton_iterations;
        match self.radau_attempt(t, x, h, adaptive)? {
            Some(r) => {
                // slow convergence (more than 4 iterations a Radau step, of the 3 that step
                // doubling makes): a fresh Jacobian next step is cheaper than the iterations
                let steps = if adaptive { 3 } else { 1 };
                if self.stats.newton_iterations - before > 4 * steps {
                    self.jac_kept = false;
                }
                Ok(r)
            }
            None if kept => {
                self.refresh_jacobian(t, x);
                match self.radau_attempt(t, x, h, adaptive)? {
                    Some(r) => Ok(r),
                    None => self.newton_failed(t, h, adaptive),
                }
            }
            None => self.newton_failed(t, h, adaptive),
        }
    }

    fn newton_failed(&self, t: f64, h: f64, adaptive: bool) -> Result<StepResult, SimError> {
        if adaptive {
            Ok(StepResult::Rejected { h_next: h * 0.25 })
        } else {
            Err(SimError::Newton { t })
        }
    }

    /// [`Stepper::radau_adaptive`] with the Jacobian in `self.jac`; None when Newton fails.
    fn radau_attempt(
        &mut self,
        t: f64,
        x: &[f64],
        h: f64,
        adaptive: bool,
    ) -> Result<Option<StepResult>, SimError> {
        if !adaptive {
            return Ok(self
                .radau_step(t, x, h, None)?
                .map(|(x_new, _)| StepResult::Accepted { x_new, h_next: h }));
        }
        // step doubling: one step of h against two of h/2 (same Jacobian); the half steps'
        // Newton iterations start from the big step's collocation polynomial
        let Some((big, zb)) = self.radau_step(t, x, h, None)? else {
            return Ok(None);
        };
        let (c, _) = radau_tableau();
        let n = self.n;
        let at = |s: &[f64], shift: f64| -> Vec<f64> {
            let mut z = vec![0.0; 3 * n];
            let w0 = collocation_weights(&c, shift);
            for (i, &si) in s.iter().enumerate() {
                let w = collocation_weights(&c, si);
                for k in 0..n {
                    z[i * n + k] = (0..3).map(|j| (w[j] - w0[j]) * zb[j * n + k]).sum();
                }
            }
            z
        };
        let half: Vec<f64> = c.iter().map(|ci| 0.5 * ci).collect();
        let Some((mid, _)) = self.radau_step(t, x, 0.5 * h, Some(at(&half, 0.0)))? else {
            return Ok(None);
        };
        let late: Vec<f64> = c.iter().map(|ci| 0.5 + 0.5 * ci).collect();
        let Some((two, _)) = self.radau_step(t + 0.5 * h, &mid, 0.5 * h, Some(at(&late, 0.5)))?
        else {
            return Ok(None);
        };
        // error of the two half steps: (two − big) / (2⁵ − 1)
        let e: Vec<f64> = two.iter().zip(&big).map(|(a, b)| (a - b) / 31.0).collect();
        let zero = vec![0.0; self.n];
        let err = err_norm(&e, &zero, x, &two, &self.o);
        // accepted: Richardson extrapolation of the two half steps
        Ok(Some(StepResult::control(err, h, 1.0 / 6.0, 4.0, || {
            two.iter().zip(&e).map(|(a, b)| a + b).collect()
        })))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Decay;
    impl System for Decay {
        fn dim(&self) -> usize {
            1
        }
        fn rhs<D: DualNum<Primitive = f64> + Copy>(&self, _t: f64, x: &[D], out: &mut [D]) {
            out[0] = -x[0];
        }
        fn pattern(&self) -> Vec<(usize, usize)> {
            vec![(0, 0)]
        }
    }

    #[test]
    fn every_method_decays_to_exp_minus_one() {
        for m in [Method::Euler, Method::Rk4, Method::Rk45, Method::Radau] {
            let o = Options {
                method: m,
                step: 1e-3,
                ..Options::default()
            };
            let tr = integrate(&Decay, 0.0, &[1.0], &[0.5, 1.0], &o).unwrap();
            let tol = if m == Method::Euler { 1e-3 } else { 1e-8 };
            assert!((tr.states[1][0] - (-1f64).exp()).abs() < tol, "{m:?}");
            assert_eq!(tr.time, [0.5, 1.0]);
        }
    }

    #[test]
    fn radau_tableau_is_consistent() {
        let (c, a) = radau_tableau();
        for i in 0..3 {
            let s: f64 = a[i].iter().sum();
            assert!((s - c[i]).abs() < 1e-15, "row sum {i}");
        }
        // b = last row integrates polynomials up to degree 2s − 2 = 4... (order 5 quadrature)
        for p in 0..5 {
            let q: f64 = (0..3).map(|j| a[2][j] * c[j].powi(p)).sum();
            assert!((q - 1.0 / (p + 1) as f64).abs() < 1e-14, "degree {p}");
        }
    }

    #[test]
    fn collocation_weights_reproduce_cubics_through_zero() {
        let (c, _) = radau_tableau();
        let p = |s: f64| 0.3 * s - 1.2 * s * s + 0.7 * s * s * s;
        for s in [0.0, 0.25, 0.5, 0.8, 1.0, 1.3] {
            let w = collocation_weights(&c, s);
            let v: f64 = (0..3).map(|j| w[j] * p(c[j])).sum();
            assert!((v - p(s)).abs() < 1e-14, "s = {s}: {v} against {}", p(s));
        }
        for (j, &cj) in c.iter().enumerate() {
            let w = collocation_weights(&c, cj);
            for (k, wk) in w.iter().enumerate() {
                assert!((wk - if j == k { 1.0 } else { 0.0 }).abs() < 1e-14);
            }
        }
    }

    #[test]
    fn bad_inputs_are_errors() {
        let o = Options::default();
        assert!(matches!(
            integrate(&Decay, 0.0, &[1.0, 2.0], &[1.0], &o),
            Err(SimError::Input(_))
        ));
        assert!(matches!(
            integrate(&Decay, 0.0, &[f64::NAN], &[1.0], &o),
            Err(SimError::NotFinite { .. })
        ));
        assert!(matches!(
            integrate(&Decay, 1.0, &[1.0], &[0.5], &o),
            Err(SimError::Input(_))
        ));
    }
}
