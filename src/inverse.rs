//! The inverse path: inverse dynamics of a motion, load sharing (clarabel), and IFDO
//! (inverse–forward dynamic optimisation, Happee 1994/1995): at each frame the reachable force
//! range comes from the muscles' own activation dynamics over one step, load sharing is solved
//! inside it, and the excitation that produces the chosen activation is found by inverting the
//! discrete activation map; the march re-integrates, so activations are a forward simulation of
//! the excitations (notes/ifdo.md §2).
//!
//! Conventions: the joint moments M are the generalised forces the skeleton needs,
//! M = M(q)u̇ + h(q, u) (RNEA). A muscle with force F produces −F ∂l/∂q, so load sharing solves
//! B F = M with B_ji = −∂l_i/∂q_j. Forces are affine in activation at a known (q, u):
//! F_i = A_i a_i + P_i (rigid tendon).

pub mod shoulder;

use crate::biomech::Model;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use serde::{Deserialize, Serialize};

/// Load-sharing criteria (the optimisation lecture's list).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Criterion {
    /// Σ a² (what an OCP minimising ∫Σe² wants as its guess).
    #[default]
    SquaredActivation,
    /// Σ (F/PCSA)², with PCSA ∝ F0.
    SquaredStress,
    /// Σ F/PCSA (an LP: recruits muscles one at a time).
    SumStress,
    /// max F/PCSA (an LP with an epigraph variable).
    MinMaxStress,
    /// Σ (F/PCSA)³ (power cones: s_i ≥ g_i³ as (s_i, 1, g_i) ∈ K_pow(1/3)).
    CubedStress,
}

/// Errors of the inverse path.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum InverseError {
    /// The load-sharing solver failed (not for infeasibility: residuals absorb that).
    #[error("load sharing failed at t = {time}: {message}")]
    LoadSharing {
        /// frame time
        time: f64,
        /// what clarabel said
        message: String,
    },
    /// The motion is unusable.
    #[error("motion: {0}")]
    Motion(String),
}

/// One frame of the inverse path.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Time.
    pub t: f64,
    /// Coordinates.
    pub q: Vec<f64>,
    /// Speeds.
    pub u: Vec<f64>,
    /// Accelerations.
    pub udot: Vec<f64>,
    /// Required joint moments (generalised forces).
    pub moments: Vec<f64>,
    /// Activations.
    pub a: Vec<f64>,
    /// Excitations held over (t, t + h] (the last frame repeats the previous one).
    pub e: Vec<f64>,
    /// Muscle forces.
    pub forces: Vec<f64>,
    /// Residual generalised forces that the muscles could not supply.
    pub residuals: Vec<f64>,
}

/// A motion: q(t), u(t), u̇(t).
pub trait Motion {
    /// Coordinates, speeds and accelerations at `t`.
    fn eval(&self, t: f64, q: &mut [f64], u: &mut [f64], udot: &mut [f64]);
}

/// A minimum-jerk blend from `q0` to `q1` over [t0, tf] (zero speed and acceleration at both
/// ends), the guess motion through boundary and via postures.
#[derive(Debug, Clone, PartialEq)]
pub struct MinimumJerk {
    /// Start time.
    pub t0: f64,
    /// End time.
    pub tf: f64,
    /// Start posture.
    pub q0: Vec<f64>,
    /// End posture.
    pub q1: Vec<f64>,
}

impl Motion for MinimumJerk {
    fn eval(&self, t: f64, q: &mut [f64], u: &mut [f64], udot: &mut [f64]) {
        let d = self.tf - self.t0;
        let s = ((t - self.t0) / d).clamp(0.0, 1.0);
        let p = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
        let dp = 30.0 * s * s * (1.0 - s) * (1.0 - s) / d;
        let ddp = 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s) / (d * d);
        for j in 0..q.len() {
            let dq = self.q1[j] - self.q0[j];
            q[j] = self.q0[j] + dq * p;
            u[j] = dq * dp;
            udot[j] = dq * ddp;
        }
    }
}

/// A recorded motion: each coordinate's filtered signal (crate::motion: zero-lag Butterworth,
/// uniform resampling) through a cubic spline; u is the spline's derivative and u̇ the derivative
/// of a spline through u.
#[derive(Debug, Clone)]
pub struct RecordedMotion {
    q: Vec<crate::motion::CubicSpline>,
    u: Vec<crate::motion::CubicSpline>,
    /// The recording's time span (the window).
    pub span: (f64, f64),
}

impl RecordedMotion {
    /// Reads `file` (columns named like the model's coordinates, in the file's units; OpenSim
    /// `inDegrees=yes` is honoured) and filters it at `cutoff` Hz.
    pub fn read(
        model: &Model,
        file: &std::path::Path,
        cutoff: f64,
    ) -> Result<RecordedMotion, String> {
        let rec = crate::motion::read(file, None).map_err(|e| e.to_string())?;
        let maps: Vec<crate::motion::ColumnMap> = model
            .coordinates
            .iter()
            .map(|c| crate::motion::ColumnMap {
                signal: c.name.clone(),
                column: c.name.clone(),
                sign: 1.0,
                scale: 1.0,
                offset: 0.0,
                unit: None,
            })
            .collect();
        let sig = crate::motion::process(
            &rec,
            &maps,
            &crate::motion::Processing {
                cutoff: Some(cutoff),
                rate: None,
                window: None,
            },
        )
        .map_err(|e| e.to_string())?;
        let mut q = Vec::new();
        let mut u = Vec::new();
        for c in &model.coordinates {
            let (v, d) = sig
                .signal(&c.name)
                .ok_or_else(|| format!("no signal {}", c.name))?;
            q.push(crate::motion::CubicSpline::new(&sig.time, v));
            u.push(crate::motion::CubicSpline::new(&sig.time, d));
        }
        Ok(RecordedMotion {
            q,
            u,
            span: sig.window,
        })
    }
}

impl Motion for RecordedMotion {
    fn eval(&self, t: f64, q: &mut [f64], u: &mut [f64], udot: &mut [f64]) {
        for j in 0..q.len() {
            q[j] = self.q[j].eval(t);
            u[j] = self.u[j].eval(t);
            udot[j] = self.u[j].derivative(t);
        }
    }
}

/// The discrete activation map Φ_h(a; e): RK4 with `substeps` steps, e held constant.
pub fn activation_step(model: &Model, a: f64, e: f64, h: f64, substeps: usize) -> f64 {
    let act = &model.activation;
    let dt = h / substeps as f64;
    let mut x = a;
    for _ in 0..substeps {
        let k1 = act.derivative(e, x);
        let k2 = act.derivative(e, x + 0.5 * dt * k1);
        let k3 = act.derivative(e, x + 0.5 * dt * k2);
        let k4 = act.derivative(e, x + dt * k3);
        x += dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
    }
    x.clamp(0.0, 1.0)
}

/// The excitation e ∈ [0, 1] with Φ_h(a; e) = target. Φ is increasing in e (notes/ifdo.md
/// §2.1), so a bracketed Illinois (modified regula falsi) iteration converges in a few steps.
pub fn invert_activation(model: &Model, a: f64, target: f64, h: f64, substeps: usize) -> f64 {
    let f = |e: f64| activation_step(model, a, e, h, substeps) - target;
    let (mut lo, mut hi) = (0.0, 1.0);
    let (mut flo, mut fhi) = (f(lo), f(hi));
    if flo >= 0.0 {
        return 0.0;
    }
    if fhi <= 0.0 {
        return 1.0;
    }
    let mut side = 0;
    let mut e = 0.5;
    for _ in 0..60 {
        e = (lo * fhi - hi * flo) / (fhi - flo);
        let fe = f(e);
        if fe.abs() < 1e-13 || hi - lo < 1e-13 {
            break;
        }
        if fe < 0.0 {
            lo = e;
            flo = fe;
            if side == -1 {
                fhi *= 0.5;
            }
            side = -1;
        } else {
            hi = e;
            fhi = fe;
            if side == 1 {
                flo *= 0.5;
            }
            side = 1;
        }
    }
    e
}

/// Per-frame muscle data: B (ndof × nm, row-major; B·F are the generalised forces), and the
/// affine force coefficients F = A∘a + P.
pub fn muscle_terms(model: &Model, q: &[f64], u: &[f64]) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let nd = model.ndof();
    let nm = model.muscles.len();
    let k = model.kinematics(q, u);
    let mut b = vec![0.0; nd * nm];
    let mut a_coef = vec![0.0; nm];
    let mut p_coef = vec![0.0; nm];
    for i in 0..nm {
        let path = model.muscle_path_at(&k, q, u, i);
        let s0 = model.muscles[i]
            .params
            .state(0.0, path.length, path.velocity);
        let s1 = model.muscles[i]
            .params
            .state(1.0, path.length, path.velocity);
        p_coef[i] = s0.force;
        a_coef[i] = s1.force - s0.force;
        for j in 0..nd {
            b[j * nm + i] = -path.moment_arms[j];
        }
    }
    (b, a_coef, p_coef)
}

/// Solves one load-sharing problem in the activations:
/// minimise criterion + W Σ|r| subject to B (A∘a + P) + r = M, lo ≤ a ≤ hi.
/// Returns (a, r).
#[allow(clippy::too_many_arguments)]
pub fn load_sharing(
    model: &Model,
    b: &[f64],
    a_coef: &[f64],
    p_coef: &[f64],
    moments: &[f64],
    lo: &[f64],
    hi: &[f64],
    criterion: Criterion,
    residual_weight: f64,
) -> Result<(Vec<f64>, Vec<f64>), String> {
    let f0: Vec<f64> = model
        .muscles
        .iter()
        .map(|m| m.params.max_isometric_force)
        .collect();
    let s = Sharing {
        b,
        a_coef,
        p_coef,
        f0: &f0,
        moments,
        lo,
        hi,
        criterion,
        residual_weight,
        extra: &[],
        cones: &[],
    }
    .solve()?;
    if let Some(status) = &s.unconverged {
        tracing::warn!("load sharing stopped early ({status}); its last iterate is used");
    }
    Ok((s.activations, s.residuals))
}

/// An extra generalised-force variable of a load-sharing problem (a constraint force of a
/// closed chain, say): its column in the moment balance and its sign restriction.
#[derive(Debug, Clone, PartialEq)]
pub struct ExtraForce {
    /// Generalised force per unit of the variable (one entry per coordinate).
    pub column: Vec<f64>,
    /// Lower bound (`None`: free).
    pub lower: Option<f64>,
}

/// An affine function of the load-sharing variables: c + Σ gᵢ aᵢ + Σ hₖ xₖ (x the extra
/// forces).
#[derive(Debug, Clone, PartialEq)]
pub struct Affine {
    /// Constant.
    pub constant: f64,
    /// Per activation.
    pub activation: Vec<f64>,
    /// Per extra force.
    pub extra: Vec<f64>,
}

/// A load-sharing problem in the activations, with extra force variables and second-order
/// cones ‖(c₁, …, c_m)‖ ≤ c₀ over affine functions c (e.g. a joint reaction force inside a
/// cone), solved exactly by clarabel:
/// minimise criterion + W Σ|r| subject to B (A∘a + P) + Σ x_k w_k + r = M, lo ≤ a ≤ hi,
/// the extras' bounds and the cones.
#[derive(Debug, Clone, Copy)]
pub struct Sharing<'a> {
    /// B (coordinates × muscles, row-major).
    pub b: &'a [f64],
    /// Force per activation.
    pub a_coef: &'a [f64],
    /// Force at zero activation.
    pub p_coef: &'a [f64],
    /// Maximum isometric forces (the criteria's PCSA stand-in).
    pub f0: &'a [f64],
    /// Required generalised forces.
    pub moments: &'a [f64],
    /// Activation bounds.
    pub lo: &'a [f64],
    /// Activation bounds.
    pub hi: &'a [f64],
    /// Criterion.
    pub criterion: Criterion,
    /// Weight of the residual actuators.
    pub residual_weight: f64,
    /// Extra force variables.
    pub extra: &'a [ExtraForce],
    /// Second-order cones: [c₀, c₁, …] with ‖(c₁, …)‖ ≤ c₀.
    pub cones: &'a [Vec<Affine>],
}

/// The solution of a [`Sharing`] problem.
#[derive(Debug, Clone, PartialEq)]
pub struct Shared {
    /// Activations.
    pub activations: Vec<f64>,
    /// Extra forces.
    pub extra: Vec<f64>,
    /// Residual generalised forces.
    pub residuals: Vec<f64>,
    /// `None` when the solver converged; else its status, and the values above are its last
    /// (finite) iterate.
    pub unconverged: Option<String>,
}

/// The caps of min-max's secondary step: the largest stress and the residual sum.
#[derive(Debug, Clone, Copy)]
struct Caps {
    stress: f64,
    residual: f64,
}

impl Sharing<'_> {
    /// Solves the problem. Min-max stress is solved in two steps, since its optimum is rarely
    /// unique (muscles below the maximum are free): first the largest stress s* and the residual
    /// sum R*, then Σa² with every stress ≤ s* and the residual sum ≤ R* (each up to 1e-6
    /// relative), so that the answer is the least-activation one of the min-max optima.
    /// A solver that stops early with a finite iterate (clarabel's `InsufficientProgress`,
    /// `MaxIterations`, `MaxTime`) gives that iterate, with [`Shared::unconverged`] set;
    /// an error only for a non-finite iterate or an infeasible problem.
    pub fn solve(&self) -> Result<Shared, String> {
        let first = self.solve_stage(self.criterion, None)?;
        if self.criterion != Criterion::MinMaxStress {
            return Ok(first);
        }
        let stress = (0..self.a_coef.len())
            .map(|i| (self.a_coef[i] * first.activations[i] + self.p_coef[i]) / self.f0[i])
            .fold(f64::NEG_INFINITY, f64::max);
        let residual: f64 = first.residuals.iter().map(|r| r.abs()).sum();
        let caps = Caps {
            stress: stress + 1e-6 * stress.abs().max(1e-3),
            residual: residual + 1e-6 * residual.max(1e-3),
        };
        match self.solve_stage(Criterion::SquaredActivation, Some(caps)) {
            Ok(second) if second.unconverged.is_none() || first.unconverged.is_some() => Ok(second),
            _ => Ok(first),
        }
    }

    /// One solve: `criterion` over the problem, and with `caps` the stress and residual caps
    /// of min-max's secondary step.
    fn solve_stage(&self, criterion: Criterion, caps: Option<Caps>) -> Result<Shared, String> {
        let (nm, ne, nd) = (self.a_coef.len(), self.extra.len(), self.moments.len());
        let lay = Columns::new(nm, ne, nd, criterion);
        let (pdiag, q) = self.objective(criterion, &lay);
        let mut rows = Rows::default();
        self.balance_rows(&lay, &mut rows);
        self.inequality_rows(caps, &lay, &mut rows);
        let m_lin = rows.rhs.len();
        let mut cones = vec![
            SupportedConeT::ZeroConeT(nd),
            SupportedConeT::NonnegativeConeT(m_lin - nd),
        ];
        self.cone_rows(&lay, &mut rows, &mut cones);
        let n = lay.n;
        let p = CscMatrix::new(n, n, (0..=n).collect(), (0..n).collect(), pdiag);
        let m = rows.rhs.len();
        let a = CscMatrix::new_from_triplets(m, n, rows.ri, rows.ci, rows.vi);
        // a solver that stalls short of 1e-10 (power cones can) gets a second try at 1e-8
        let attempt = |tol: f64| -> Result<(SolverStatus, Vec<f64>), String> {
            let settings = DefaultSettingsBuilder::default()
                .verbose(false)
                .presolve_enable(false)
                .tol_gap_abs(tol)
                .tol_gap_rel(tol)
                .tol_feas(tol)
                .build()
                .map_err(|e| format!("{e:?}"))?;
            let mut s = DefaultSolver::new(&p, &q, &a, &rows.rhs, &cones, settings)
                .map_err(|e| format!("{e:?}"))?;
            s.solve();
            Ok((s.solution.status, s.solution.x))
        };
        let (mut status, mut x) = attempt(1e-10)?;
        if status == SolverStatus::InsufficientProgress {
            (status, x) = attempt(1e-8)?;
        }
        let unconverged = match status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => None,
            other @ (SolverStatus::InsufficientProgress
            | SolverStatus::MaxIterations
            | SolverStatus::MaxTime)
                if x.iter().all(|v| v.is_finite()) =>
            {
                Some(format!("{other:?}"))
            }
            other => return Err(format!("clarabel status {other:?}")),
        };
        let (lo, hi, r0) = (self.lo, self.hi, lay.r0);
        Ok(Shared {
            activations: (0..nm).map(|i| x[i].clamp(lo[i], hi[i])).collect(),
            extra: x[nm..nm + ne].to_vec(),
            residuals: (0..nd).map(|j| x[r0 + j] - x[r0 + nd + j]).collect(),
            unconverged,
        })
    }

    /// The quadratic (diagonal) and linear objective coefficients.
    fn objective(&self, criterion: Criterion, lay: &Columns) -> (Vec<f64>, Vec<f64>) {
        let (a_coef, p_coef, f0) = (self.a_coef, self.p_coef, self.f0);
        let mut q = vec![0.0; lay.n];
        let mut pdiag = vec![0.0; lay.n];
        for i in 0..a_coef.len() {
            match criterion {
                Criterion::SquaredActivation => pdiag[i] = 2.0,
                Criterion::SquaredStress => {
                    // (A a + P)²/F0² → a² A²/F0² + 2 a A P/F0²
                    pdiag[i] = 2.0 * a_coef[i] * a_coef[i] / (f0[i] * f0[i]);
                    q[i] = 2.0 * a_coef[i] * p_coef[i] / (f0[i] * f0[i]);
                }
                Criterion::SumStress => q[i] = a_coef[i] / f0[i],
                Criterion::MinMaxStress | Criterion::CubedStress => {}
            }
            // a tiny regularisation keeps LP-type criteria unique
            pdiag[i] = pdiag[i].max(1e-8);
        }
        // the extras get the same tiny regularisation (unique constraint forces)
        for k in 0..self.extra.len() {
            pdiag[a_coef.len() + k] = 1e-10;
        }
        for j in 0..2 * self.moments.len() {
            q[lay.r0 + j] = self.residual_weight;
        }
        if let Some(s) = lay.minmax {
            q[s] = 1.0;
        }
        if let Some(s0) = lay.cubed {
            for i in 0..a_coef.len() {
                q[s0 + i] = 1.0;
            }
        }
        (pdiag, q)
    }

    /// The moment balance B (A a + P) + Σ x_k w_k + r⁺ − r⁻ = M (the zero cone).
    fn balance_rows(&self, lay: &Columns, rows: &mut Rows) {
        let (nm, nd) = (self.a_coef.len(), self.moments.len());
        for j in 0..nd {
            let row = rows.rhs.len();
            let mut c = self.moments[j];
            for i in 0..nm {
                let v = self.b[j * nm + i];
                c -= v * self.p_coef[i];
                if v * self.a_coef[i] != 0.0 {
                    rows.push(row, i, v * self.a_coef[i]);
                }
            }
            for (k, x) in self.extra.iter().enumerate() {
                if x.column[j] != 0.0 {
                    rows.push(row, nm + k, x.column[j]);
                }
            }
            rows.push(row, lay.r0 + j, 1.0);
            rows.push(row, lay.r0 + nd + j, -1.0);
            rows.rhs.push(c);
        }
    }

    /// The inequalities (s = rhs − A x ≥ 0): activation bounds, min-max's epigraph, the caps,
    /// the extras' lower bounds, r± ≥ 0.
    fn inequality_rows(&self, caps: Option<Caps>, lay: &Columns, rows: &mut Rows) {
        let (a_coef, p_coef, f0) = (self.a_coef, self.p_coef, self.f0);
        let (nm, nd) = (a_coef.len(), self.moments.len());
        for i in 0..nm {
            rows.row(&[(i, 1.0)], self.hi[i]);
            rows.row(&[(i, -1.0)], -self.lo[i]);
            if let Some(s) = lay.minmax {
                // (A a + P)/F0 − s ≤ 0
                rows.row(&[(i, a_coef[i] / f0[i]), (s, -1.0)], -p_coef[i] / f0[i]);
            }
            if let Some(c) = caps {
                // (A a + P)/F0 ≤ s*
                rows.row(&[(i, a_coef[i] / f0[i])], c.stress - p_coef[i] / f0[i]);
            }
        }
        if let Some(c) = caps {
            // Σ (r⁺ + r⁻) ≤ R*
            let terms: Vec<(usize, f64)> = (0..2 * nd).map(|j| (lay.r0 + j, 1.0)).collect();
            rows.row(&terms, c.residual);
        }
        for (k, x) in self.extra.iter().enumerate() {
            if let Some(l) = x.lower {
                rows.row(&[(nm + k, -1.0)], -l);
            }
        }
        for j in 0..2 * nd {
            rows.row(&[(lay.r0 + j, -1.0)], 0.0);
        }
    }

    /// The power cones of cubed stress and the second-order cones of the problem.
    fn cone_rows(&self, lay: &Columns, rows: &mut Rows, cones: &mut Vec<SupportedConeT<f64>>) {
        let (a_coef, p_coef, f0) = (self.a_coef, self.p_coef, self.f0);
        let nm = a_coef.len();
        if let Some(s0) = lay.cubed {
            // (s_i, 1, g_i) ∈ K_pow(1/3) ⇔ s_i^(1/3) ≥ |g_i|, g_i = (A_i a_i + P_i)/F0_i
            for i in 0..nm {
                let row = rows.rhs.len();
                rows.push(row, s0 + i, -1.0);
                rows.rhs.push(0.0);
                rows.rhs.push(1.0);
                rows.push(row + 2, i, -a_coef[i] / f0[i]);
                rows.rhs.push(p_coef[i] / f0[i]);
                cones.push(SupportedConeT::PowerConeT(1.0 / 3.0));
            }
        }
        for cone in self.cones {
            // s = c(x) = constant + g·a + h·x: rows of −g, −h with rhs = constant
            for c in cone {
                let row = rows.rhs.len();
                for (i, &g) in c.activation.iter().enumerate() {
                    if g != 0.0 {
                        rows.push(row, i, -g);
                    }
                }
                for (k, &h) in c.extra.iter().enumerate() {
                    if h != 0.0 {
                        rows.push(row, nm + k, -h);
                    }
                }
                rows.rhs.push(c.constant);
            }
            cones.push(SupportedConeT::SecondOrderConeT(cone.len()));
        }
    }
}

/// The columns of a load-sharing problem: a (nm), x (ne), r⁺ (nd), r⁻ (nd), then min-max's
/// epigraph variable s or cubed stress's s_i (nm).
struct Columns {
    n: usize,
    r0: usize,
    minmax: Option<usize>,
    cubed: Option<usize>,
}

impl Columns {
    fn new(nm: usize, ne: usize, nd: usize, criterion: Criterion) -> Columns {
        let r0 = nm + ne;
        let s0 = r0 + 2 * nd;
        match criterion {
            Criterion::MinMaxStress => Columns {
                n: s0 + 1,
                r0,
                minmax: Some(s0),
                cubed: None,
            },
            Criterion::CubedStress => Columns {
                n: s0 + nm,
                r0,
                minmax: None,
                cubed: Some(s0),
            },
            _ => Columns {
                n: s0,
                r0,
                minmax: None,
                cubed: None,
            },
        }
    }
}

/// Constraint rows as triplets and their right-hand sides.
#[derive(Default)]
struct Rows {
    ri: Vec<usize>,
    ci: Vec<usize>,
    vi: Vec<f64>,
    rhs: Vec<f64>,
}

impl Rows {
    fn push(&mut self, row: usize, col: usize, v: f64) {
        self.ri.push(row);
        self.ci.push(col);
        self.vi.push(v);
    }

    /// A new row Σ v·x[col] with its right-hand side.
    fn row(&mut self, terms: &[(usize, f64)], rhs: f64) {
        let row = self.rhs.len();
        for &(c, v) in terms {
            self.push(row, c, v);
        }
        self.rhs.push(rhs);
    }
}

/// Settings of an IFDO run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IfdoSettings {
    /// Frame step (s).
    pub step: f64,
    /// RK4 substeps of the activation map.
    pub substeps: usize,
    /// Load-sharing criterion.
    pub criterion: Criterion,
    /// Weight of the L1 residual penalty.
    pub residual_weight: f64,
}

impl Default for IfdoSettings {
    fn default() -> Self {
        IfdoSettings {
            step: 0.005,
            substeps: 8,
            criterion: Criterion::SquaredActivation,
            residual_weight: 1e3,
        }
    }
}

/// Runs IFDO along `motion` over [t0, tf]. `a0`: the initial activations, or `None` for static
/// optimisation at t0 with bounds [0, 1].
pub fn ifdo(
    model: &Model,
    motion: &dyn Motion,
    t0: f64,
    tf: f64,
    a0: Option<&[f64]>,
    s: &IfdoSettings,
) -> Result<Vec<Frame>, InverseError> {
    if tf.partial_cmp(&t0) != Some(std::cmp::Ordering::Greater) || s.step.is_nan() || s.step <= 0.0
    {
        return Err(InverseError::Motion(format!(
            "empty time span [{t0}, {tf}]"
        )));
    }
    let nd = model.ndof();
    let nm = model.muscles.len();
    let k = ((tf - t0) / s.step).ceil().max(1.0) as usize;
    let h = (tf - t0) / k as f64;
    let mut frames: Vec<Frame> = Vec::with_capacity(k + 1);
    let (mut q, mut u, mut ud) = (vec![0.0; nd], vec![0.0; nd], vec![0.0; nd]);
    let mut moments = vec![0.0; nd];
    let eval =
        |t: f64, q: &mut Vec<f64>, u: &mut Vec<f64>, ud: &mut Vec<f64>, mo: &mut Vec<f64>| {
            motion.eval(t, q, u, ud);
            model.inverse_dynamics(q, u, ud, mo);
        };
    eval(t0, &mut q, &mut u, &mut ud, &mut moments);
    let (b, ac, pc) = muscle_terms(model, &q, &u);
    let mut a = match a0 {
        Some(v) => v.to_vec(),
        None => {
            load_sharing(
                model,
                &b,
                &ac,
                &pc,
                &moments,
                &vec![0.0; nm],
                &vec![1.0; nm],
                s.criterion,
                s.residual_weight,
            )
            .map_err(|m| InverseError::LoadSharing {
                time: t0,
                message: m,
            })?
            .0
        }
    };
    let forces = |a: &[f64], ac: &[f64], pc: &[f64]| -> Vec<f64> {
        (0..nm).map(|i| ac[i] * a[i] + pc[i]).collect()
    };
    let residual = |f: &[f64], b: &[f64], m: &[f64]| -> Vec<f64> {
        (0..nd)
            .map(|j| m[j] - (0..nm).map(|i| b[j * nm + i] * f[i]).sum::<f64>())
            .collect()
    };
    let f = forces(&a, &ac, &pc);
    frames.push(Frame {
        t: t0,
        q: q.clone(),
        u: u.clone(),
        udot: ud.clone(),
        moments: moments.clone(),
        a: a.clone(),
        e: vec![0.0; nm],
        residuals: residual(&f, &b, &moments),
        forces: f,
    });
    for step in 1..=k {
        let t = t0 + h * step as f64;
        eval(t, &mut q, &mut u, &mut ud, &mut moments);
        let (b, ac, pc) = muscle_terms(model, &q, &u);
        let lo: Vec<f64> = a
            .iter()
            .map(|&x| activation_step(model, x, 0.0, h, s.substeps))
            .collect();
        let hi: Vec<f64> = a
            .iter()
            .map(|&x| activation_step(model, x, 1.0, h, s.substeps))
            .collect();
        let (target, _) = load_sharing(
            model,
            &b,
            &ac,
            &pc,
            &moments,
            &lo,
            &hi,
            s.criterion,
            s.residual_weight,
        )
        .map_err(|m| InverseError::LoadSharing {
            time: t,
            message: m,
        })?;
        let e: Vec<f64> = (0..nm)
            .map(|i| invert_activation(model, a[i], target[i], h, s.substeps))
            .collect();
        // re-integrate, never copy
        let next: Vec<f64> = (0..nm)
            .map(|i| activation_step(model, a[i], e[i], h, s.substeps))
            .collect();
        if let Some(prev) = frames.last_mut() {
            prev.e = e.clone();
        }
        a = next;
        let f = forces(&a, &ac, &pc);
        frames.push(Frame {
            t,
            q: q.clone(),
            u: u.clone(),
            udot: ud.clone(),
            moments: moments.clone(),
            a: a.clone(),
            e: e.clone(),
            residuals: residual(&f, &b, &moments),
            forces: f,
        });
    }
    Ok(frames)
}

/// The activation at time `t` inside the IFDO path: the within-step solution Φ_{t − t_k}(a_k; e_k),
/// and the excitation held there.
pub fn sample(model: &Model, frames: &[Frame], t: f64, substeps: usize) -> (Vec<f64>, Vec<f64>) {
    let k = frames
        .windows(2)
        .position(|w| t <= w[1].t)
        .unwrap_or(frames.len().saturating_sub(2));
    let fk = &frames[k];
    let dt = (t - fk.t).max(0.0);
    let a =
        fk.a.iter()
            .zip(&fk.e)
            .map(|(&a, &e)| {
                if dt > 0.0 {
                    activation_step(model, a, e, dt, substeps)
                } else {
                    a
                }
            })
            .collect();
    (a, fk.e.clone())
}
