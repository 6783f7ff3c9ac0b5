//! The Ipopt adapter on small NLPs with known answers.

use ocp::nlp::{EvalError, EvalResult, HessianMode, Ipopt, IpoptOptions, Nlp, Status};

/// A warm start: x, λ, z_L, z_U.
type Warm = (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>);

/// Hock & Schittkowski problem 71: min x1 x4 (x1+x2+x3) + x3, s.t. x1x2x3x4 >= 25,
/// Σx² = 40, 1 <= x <= 5. Optimum 17.0140173 at (1, 4.743, 3.821, 1.379).
#[derive(Default)]
struct Hs071 {
    warm: Option<Warm>,
    nan_above: Option<f64>,
    nan_on_calls: Vec<usize>,
    panic_in_jacobian: bool,
    objective_calls: usize,
}

impl Nlp for Hs071 {
    fn num_variables(&self) -> usize {
        4
    }
    fn num_constraints(&self) -> usize {
        2
    }
    fn variable_bounds(&self, l: &mut [f64], u: &mut [f64]) {
        l.fill(1.0);
        u.fill(5.0);
    }
    fn constraint_bounds(&self, l: &mut [f64], u: &mut [f64]) {
        l[0] = 25.0;
        u[0] = f64::INFINITY;
        l[1] = 40.0;
        u[1] = 40.0;
    }
    fn initial_point(&self, x: &mut [f64]) {
        match &self.warm {
            Some((x0, ..)) => x.copy_from_slice(x0),
            None => x.copy_from_slice(&[1.0, 5.0, 5.0, 1.0]),
        }
    }
    fn initial_multipliers(&self, lam: &mut [f64], zl: &mut [f64], zu: &mut [f64]) -> bool {
        match &self.warm {
            Some((_, l, a, b)) => {
                lam.copy_from_slice(l);
                zl.copy_from_slice(a);
                zu.copy_from_slice(b);
                true
            }
            None => false,
        }
    }
    fn objective(&mut self, x: &[f64], _new_x: bool) -> EvalResult<f64> {
        self.objective_calls += 1;
        if self.nan_on_calls.contains(&self.objective_calls) {
            return Ok(f64::NAN);
        }
        if let Some(c) = self.nan_above {
            if x[0] > c {
                return Ok(f64::NAN);
            }
        }
        Ok(x[0] * x[3] * (x[0] + x[1] + x[2]) + x[2])
    }
    fn gradient(&mut self, x: &[f64], _new_x: bool, g: &mut [f64]) -> EvalResult {
        g[0] = x[3] * (2.0 * x[0] + x[1] + x[2]);
        g[1] = x[0] * x[3];
        g[2] = x[0] * x[3] + 1.0;
        g[3] = x[0] * (x[0] + x[1] + x[2]);
        Ok(())
    }
    fn constraints(&mut self, x: &[f64], _new_x: bool, g: &mut [f64]) -> EvalResult {
        g[0] = x.iter().product();
        g[1] = x.iter().map(|v| v * v).sum();
        Ok(())
    }
    fn jacobian_nonzeros(&self) -> usize {
        8
    }
    fn jacobian_structure(&self, r: &mut [usize], c: &mut [usize]) {
        for k in 0..8 {
            r[k] = k / 4;
            c[k] = k % 4;
        }
    }
    fn jacobian_values(&mut self, x: &[f64], _new_x: bool, v: &mut [f64]) -> EvalResult {
        if self.panic_in_jacobian {
            panic!("deliberate panic in the Jacobian");
        }
        v[0] = x[1] * x[2] * x[3];
        v[1] = x[0] * x[2] * x[3];
        v[2] = x[0] * x[1] * x[3];
        v[3] = x[0] * x[1] * x[2];
        for k in 0..4 {
            v[4 + k] = 2.0 * x[k];
        }
        Ok(())
    }
    fn has_hessian(&self) -> bool {
        true
    }
    fn hessian_nonzeros(&self) -> usize {
        10
    }
    fn hessian_structure(&self, r: &mut [usize], c: &mut [usize]) {
        let mut k = 0;
        for i in 0..4 {
            for j in 0..=i {
                r[k] = i;
                c[k] = j;
                k += 1;
            }
        }
    }
    fn hessian_values(
        &mut self,
        x: &[f64],
        _new_x: bool,
        s: f64,
        l: &[f64],
        v: &mut [f64],
    ) -> EvalResult {
        v[0] = s * 2.0 * x[3] + l[1] * 2.0; // (0,0)
        v[1] = s * x[3] + l[0] * x[2] * x[3]; // (1,0)
        v[2] = l[1] * 2.0; // (1,1)
        v[3] = s * x[3] + l[0] * x[1] * x[3]; // (2,0)
        v[4] = l[0] * x[0] * x[3]; // (2,1)
        v[5] = l[1] * 2.0; // (2,2)
        v[6] = s * (2.0 * x[0] + x[1] + x[2]) + l[0] * x[1] * x[2]; // (3,0)
        v[7] = s * x[0] + l[0] * x[0] * x[2]; // (3,1)
        v[8] = s * x[0] + l[0] * x[0] * x[1]; // (3,2)
        v[9] = l[1] * 2.0; // (3,3)
        Ok(())
    }
}

const HS071_OPT: f64 = 17.014_017_3;

fn quiet() -> IpoptOptions {
    IpoptOptions::default()
}

#[test]
fn hs071_exact_hessian() {
    let mut p = Hs071::default();
    let r = Ipopt::new(quiet()).solve(&mut p).unwrap();
    assert_eq!(r.status, Status::Solved);
    assert!((r.objective - HS071_OPT).abs() < 1e-6, "{}", r.objective);
    assert!((r.x[0] - 1.0).abs() < 1e-6);
    assert!((r.x[1] - 4.743).abs() < 1e-3);
    assert!(r.iterations > 0 && r.iterations < 50);
    assert_eq!(r.history.len(), r.iterations + 1);
    assert!(r.timing.total >= r.timing.callbacks);
}

#[test]
fn hs071_limited_memory() {
    let mut p = Hs071::default();
    let opts = IpoptOptions {
        hessian: HessianMode::LimitedMemory,
        ..quiet()
    };
    let r = Ipopt::new(opts).solve(&mut p).unwrap();
    assert_eq!(r.status, Status::Solved);
    assert!((r.objective - HS071_OPT).abs() < 1e-6);
}

#[test]
fn hs071_warm_start_takes_fewer_iterations() {
    let mut p = Hs071::default();
    let cold = Ipopt::new(quiet()).solve(&mut p).unwrap();
    let mut warm = Hs071 {
        warm: Some((
            cold.x.clone(),
            cold.lambda.clone(),
            cold.z_l.clone(),
            cold.z_u.clone(),
        )),
        ..Default::default()
    };
    let opts = IpoptOptions {
        warm_start: true,
        ..quiet()
    };
    let r = Ipopt::new(opts).solve(&mut warm).unwrap();
    assert_eq!(r.status, Status::Solved);
    assert!((r.objective - HS071_OPT).abs() < 1e-6);
    assert!(
        r.iterations < cold.iterations,
        "warm {} vs cold {}",
        r.iterations,
        cold.iterations
    );
}

#[test]
fn hs071_iteration_limit_keeps_last_iterate() {
    let mut p = Hs071::default();
    let opts = IpoptOptions {
        max_iterations: 3,
        ..quiet()
    };
    let r = Ipopt::new(opts).solve(&mut p).unwrap();
    assert_eq!(r.status, Status::MaxIterations);
    assert_eq!(r.iterations, 3);
    assert!(r.x.iter().all(|v| v.is_finite() && (1.0..=5.0).contains(v)));
    assert!(r.x != vec![1.0, 5.0, 5.0, 1.0]);
}

#[test]
fn observer_can_stop_and_sees_every_iteration() {
    let mut p = Hs071::default();
    let mut seen = Vec::new();
    let r = {
        let mut ip = Ipopt::new(quiet());
        ip.add_observer(|info| {
            seen.push(info.iteration);
            info.iteration < 2
        });
        ip.solve(&mut p).unwrap()
    };
    assert_eq!(r.status, Status::UserRequestedStop);
    assert_eq!(seen, vec![0, 1, 2]);
}

#[test]
fn nan_objective_takes_the_failed_evaluation_path() {
    // NaN at two trial points of the line search: it must back off, and still find the optimum.
    let mut p = Hs071 {
        nan_on_calls: vec![3, 5],
        ..Default::default()
    };
    let opts = IpoptOptions {
        max_iterations: 200,
        ..quiet()
    };
    let r = Ipopt::new(opts).solve(&mut p).unwrap();
    assert!(r.eval_failures > 0, "no failed evaluation was seen");
    assert_eq!(r.status, Status::Solved);
    assert!((r.objective - HS071_OPT).abs() < 1e-6);
}

#[test]
fn nan_at_the_start_is_a_status_not_a_crash() {
    let mut p = Hs071 {
        nan_above: Some(0.0),
        ..Default::default()
    };
    let r = Ipopt::new(quiet()).solve(&mut p).unwrap();
    assert!(!r.status.is_success());
    assert!(r.eval_failures > 0);
}

#[test]
fn panicking_callback_becomes_an_error() {
    let prev = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let mut p = Hs071 {
        panic_in_jacobian: true,
        ..Default::default()
    };
    let r = Ipopt::new(quiet()).solve(&mut p);
    std::panic::set_hook(prev);
    let err = r.expect_err("a panic must surface as an error");
    let msg = err.to_string();
    assert!(
        msg.contains("jacobian") && msg.contains("deliberate panic"),
        "{msg}"
    );
    // The process lives and Ipopt still works afterwards.
    let mut q = Hs071::default();
    assert_eq!(
        Ipopt::new(quiet()).solve(&mut q).unwrap().status,
        Status::Solved
    );
}

/// Extended Rosenbrock in n (even) dimensions (Moré, Garbow & Hillstrom 1981, problem 21):
/// f = Σ_i 100 (x_{2i} − x_{2i−1}²)² + (1 − x_{2i−1})², minimum 0 at (1, ..., 1).
struct Rosenbrock {
    n: usize,
}

impl Nlp for Rosenbrock {
    fn num_variables(&self) -> usize {
        self.n
    }
    fn num_constraints(&self) -> usize {
        0
    }
    fn variable_bounds(&self, l: &mut [f64], u: &mut [f64]) {
        l.fill(f64::NEG_INFINITY);
        u.fill(f64::INFINITY);
    }
    fn constraint_bounds(&self, _: &mut [f64], _: &mut [f64]) {}
    fn initial_point(&self, x: &mut [f64]) {
        // the standard start: (-1.2, 1, -1.2, 1, ...)
        for (i, v) in x.iter_mut().enumerate() {
            *v = if i % 2 == 0 { -1.2 } else { 1.0 };
        }
    }
    fn objective(&mut self, x: &[f64], _: bool) -> EvalResult<f64> {
        Ok((0..self.n)
            .step_by(2)
            .map(|i| 100.0 * (x[i + 1] - x[i] * x[i]).powi(2) + (1.0 - x[i]).powi(2))
            .sum())
    }
    fn gradient(&mut self, x: &[f64], _: bool, g: &mut [f64]) -> EvalResult {
        g.fill(0.0);
        for i in (0..self.n).step_by(2) {
            let a = x[i + 1] - x[i] * x[i];
            g[i] += -400.0 * a * x[i] - 2.0 * (1.0 - x[i]);
            g[i + 1] += 200.0 * a;
        }
        Ok(())
    }
    fn constraints(&mut self, _: &[f64], _: bool, _: &mut [f64]) -> EvalResult {
        Ok(())
    }
    fn jacobian_nonzeros(&self) -> usize {
        0
    }
    fn jacobian_structure(&self, _: &mut [usize], _: &mut [usize]) {}
    fn jacobian_values(&mut self, _: &[f64], _: bool, _: &mut [f64]) -> EvalResult {
        Ok(())
    }
    fn has_hessian(&self) -> bool {
        true
    }
    fn hessian_nonzeros(&self) -> usize {
        self.n + self.n / 2
    }
    fn hessian_structure(&self, r: &mut [usize], c: &mut [usize]) {
        for i in 0..self.n {
            r[i] = i;
            c[i] = i;
        }
        for k in 0..self.n / 2 {
            r[self.n + k] = 2 * k + 1;
            c[self.n + k] = 2 * k;
        }
    }
    fn hessian_values(
        &mut self,
        x: &[f64],
        _: bool,
        s: f64,
        _: &[f64],
        v: &mut [f64],
    ) -> EvalResult {
        v.fill(0.0);
        for i in (0..self.n).step_by(2) {
            v[i] = s * (1200.0 * x[i] * x[i] - 400.0 * x[i + 1] + 2.0);
            v[i + 1] = s * 200.0;
            v[self.n + i / 2] = s * (-400.0 * x[i]);
        }
        Ok(())
    }
}

#[test]
fn rosenbrock_10_reaches_zero() {
    let mut p = Rosenbrock { n: 10 };
    let r = Ipopt::new(quiet()).solve(&mut p).unwrap();
    assert_eq!(r.status, Status::Solved);
    assert!(r.objective.abs() < 1e-12, "{}", r.objective);
    for v in &r.x {
        assert!((v - 1.0).abs() < 1e-6, "{v}");
    }
}

/// x0 + x1 = 1 and x0 + x1 = 3 with 0 <= x <= 10: locally infeasible.
struct Infeasible;

impl Nlp for Infeasible {
    fn num_variables(&self) -> usize {
        2
    }
    fn num_constraints(&self) -> usize {
        2
    }
    fn variable_bounds(&self, l: &mut [f64], u: &mut [f64]) {
        l.fill(0.0);
        u.fill(10.0);
    }
    fn constraint_bounds(&self, l: &mut [f64], u: &mut [f64]) {
        l[0] = 1.0;
        u[0] = 1.0;
        l[1] = 3.0;
        u[1] = 3.0;
    }
    fn initial_point(&self, x: &mut [f64]) {
        x.fill(0.5);
    }
    fn objective(&mut self, x: &[f64], _: bool) -> EvalResult<f64> {
        Ok(x[0] * x[0] + x[1] * x[1])
    }
    fn gradient(&mut self, x: &[f64], _: bool, g: &mut [f64]) -> EvalResult {
        g[0] = 2.0 * x[0];
        g[1] = 2.0 * x[1];
        Ok(())
    }
    fn constraints(&mut self, x: &[f64], _: bool, g: &mut [f64]) -> EvalResult {
        g[0] = x[0] + x[1];
        g[1] = x[0] * x[0] + x[1];
        if !x[0].is_finite() {
            return Err(EvalError("non-finite x".into()));
        }
        Ok(())
    }
    fn jacobian_nonzeros(&self) -> usize {
        4
    }
    fn jacobian_structure(&self, r: &mut [usize], c: &mut [usize]) {
        r.copy_from_slice(&[0, 0, 1, 1]);
        c.copy_from_slice(&[0, 1, 0, 1]);
    }
    fn jacobian_values(&mut self, x: &[f64], _: bool, v: &mut [f64]) -> EvalResult {
        v.copy_from_slice(&[1.0, 1.0, 2.0 * x[0], 1.0]);
        Ok(())
    }
}

#[test]
fn infeasible_problem_reports_infeasibility_and_keeps_last_iterate() {
    // g0 = x0 + x1 = 1 and g1 = x0² + x1 = 3 need x0² - x0 = 2, i.e. x0 = 2 (x1 = -1 < 0) or
    // x0 = -1: both outside the bounds, so no feasible point exists.
    let mut p = Infeasible;
    let r = Ipopt::new(quiet()).solve(&mut p).unwrap();
    assert_eq!(r.status, Status::Infeasible, "{:?}", r.status);
    assert!(r.x.iter().all(|v| v.is_finite()));
    assert!(r.iterations > 0);
}

#[test]
fn ma97_is_refused_before_ipopt_sees_it() {
    let e = "ma97".parse::<ocp::nlp::LinearSolver>().unwrap_err();
    assert!(e.to_string().contains("only 'mumps'"), "{e}");
}

#[test]
fn interrupt_flag_stops_with_last_iterate() {
    // Run in a child process so the global flag does not disturb the other tests.
    if std::env::var("OCP_TEST_INTERRUPT_CHILD").is_ok() {
        let mut p = Rosenbrock { n: 10 };
        let mut ip = Ipopt::new(quiet());
        ip.add_observer(|i| {
            if i.iteration == 2 {
                ocp::nlp::interrupt_flag().store(true, std::sync::atomic::Ordering::SeqCst);
            }
            true
        });
        let r = ip.solve(&mut p).unwrap();
        assert_eq!(r.status, Status::Interrupted);
        assert_eq!(r.iterations, 3);
        assert!(r.x.iter().all(|v| v.is_finite()));
        return;
    }
    let exe = std::env::current_exe().unwrap();
    let out = std::process::Command::new(exe)
        .args([
            "interrupt_flag_stops_with_last_iterate",
            "--exact",
            "--nocapture",
        ])
        .env("OCP_TEST_INTERRUPT_CHILD", "1")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("1 passed"));
}
