//! Times the accuracy check of an earlier solve (a development aid): every mesh interval of
//! `DIR/solution.json` re-integrated from its collocated start with its own controls, as
//! `ocp solve` does after a successful solve.
//!
//! ```sh
//! cargo run --release --example accuracy_timing -- FILE DIR [RTOL]
//! ```
//!
//! `RTOL` overrides the integrator's relative tolerance (the absolute one is 1e-2 of it);
//! without it the check's own options for the problem's `accuracy` are used.

use ocp::driver::{self, Overrides};
use std::process::ExitCode;
use std::time::Instant;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 2 {
        eprintln!("usage: accuracy_timing FILE DIR [RTOL]");
        return ExitCode::from(2);
    }
    let problem = match driver::load(args[0].as_ref(), &Overrides::default()) {
        Ok((_, p)) => p,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    let sol = match ocp::solution::Solution::read(args[1].as_ref()) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    let accuracy = if problem.accuracy.is_finite() {
        problem.accuracy
    } else {
        5e-2
    };
    let mut o = ocp::simulate::model::check_options(accuracy);
    if let Some(r) = args.get(2) {
        match r.parse::<f64>() {
            Ok(r) if r > 0.0 => {
                o.rtol = r;
                o.atol = r * 1e-2;
            }
            _ => {
                eprintln!("error: RTOL must be a positive number");
                return ExitCode::from(2);
            }
        }
    }
    print_costs(&problem, &sol);
    let t = Instant::now();
    let d = ocp::simulate::model::interval_deviations(&problem, &sol, &o);
    let secs = t.elapsed().as_secs_f64();
    for (p, dev) in sol.phases.iter().zip(&d) {
        let s: Vec<String> = dev.iter().map(|v| format!("{v:.6e}")).collect();
        println!("{}: {}", p.name, s.join(" "));
    }
    let worst = d.iter().flatten().fold(0.0, |m: f64, v| m.max(*v));
    println!("rtol {:e}: worst {worst:.6e} in {secs:.2} s", o.rtol);
    ExitCode::SUCCESS
}

/// The cost of one right-hand side and of one Jacobian of the first phase at its start.
fn print_costs(problem: &ocp::problem::Problem, sol: &ocp::solution::Solution) {
    use ocp::simulate::System;
    let (ph, ps) = (&problem.phases[0], &sol.phases[0]);
    let ctl = ocp::simulate::model::IntervalControls::new(ps, 0);
    let f = |t: f64, out: &mut [f64]| ctl.eval(t, out);
    let params: Vec<f64> = sol.parameters.iter().map(|p| p.1).collect();
    let sys = ocp::simulate::model::PhaseSystem::new(ph, &params, &f);
    let n = sys.dim();
    let x: Vec<f64> = ps.states.iter().map(|s| s[0]).collect();
    let mut out = vec![0.0; n];
    let reps = 20;
    let t = Instant::now();
    for _ in 0..reps {
        sys.rhs(ps.t0, &x, &mut out);
    }
    let rhs = t.elapsed().as_secs_f64() / reps as f64;
    let cols = vec![true; n];
    let mut jac = vec![0.0; n * n];
    let t = Instant::now();
    ocp::simulate::jacobian(&sys, ps.t0, &x, &cols, &mut jac);
    let generic = t.elapsed().as_secs_f64();
    let mut own = vec![0.0; n * n];
    let t = Instant::now();
    sys.jacobian(ps.t0, &x, &cols, &mut own);
    let system = t.elapsed().as_secs_f64();
    let diff = jac
        .iter()
        .zip(&own)
        .map(|(a, b)| (a - b).abs() / (1.0 + a.abs()))
        .fold(0.0, f64::max);
    println!(
        "one rhs {:.3} ms; one Jacobian: dual passes {:.1} ms ({:.0} rhs), the system's own {:.1} ms ({:.0} rhs), largest difference {diff:.2e}",
        rhs * 1e3,
        generic * 1e3,
        generic / rhs,
        system * 1e3,
        system / rhs
    );
}
