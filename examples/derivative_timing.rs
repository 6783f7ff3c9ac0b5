//! Times each NLP callback of a problem once transcribed (a development aid; the benches in
//! `benches/` are the careful measurements).
//!
//! ```sh
//! cargo run --release --example derivative_timing -- [FILE] [INTERVALS]
//! ```
//!
//! `FILE` defaults to `problems/squat.yaml`, `INTERVALS` to the file's mesh. The point is the
//! initial guess, the multipliers are all nonzero (so that no Hessian element is skipped), and
//! every callback is repeated for about 0.3 s; the median of the repetitions is printed.
//! `OCP_TIMING_ONLY=hessian` (or another callback's name) times that callback alone, for
//! profiling it (`perf record`).

use ocp::driver::{self, Overrides};
use ocp::nlp::Nlp;
use ocp::transcription::Transcription;
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// Median time of `f` in seconds, over repetitions taking about `budget` in total.
fn median_time(budget: Duration, mut f: impl FnMut()) -> (f64, usize) {
    f(); // warm up
    let mut times = Vec::new();
    let start = Instant::now();
    while start.elapsed() < budget || times.len() < 5 {
        let t = Instant::now();
        f();
        times.push(t.elapsed().as_secs_f64());
    }
    times.sort_by(f64::total_cmp);
    (times[times.len() / 2], times.len())
}

fn main() -> ExitCode {
    let mut args = std::env::args().skip(1);
    let path = args.next().unwrap_or_else(|| "problems/squat.yaml".into());
    let intervals = match args.next().map(|s| s.parse::<usize>()) {
        None => None,
        Some(Ok(k)) if k > 0 => Some(k),
        Some(_) => {
            eprintln!("error: INTERVALS must be a positive integer");
            return ExitCode::from(2);
        }
    };
    let o = Overrides {
        intervals,
        ..Overrides::default()
    };
    let problem = match driver::load(path.as_ref(), &o) {
        Ok((_, p)) => p,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    let t = Instant::now();
    let mut tr = match Transcription::new(&problem) {
        Ok(tr) => tr,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    let setup = t.elapsed().as_secs_f64();
    let (n, m) = (tr.num_variables(), tr.num_constraints());
    println!(
        "{}: n = {n}, m = {m}, Jacobian nonzeros {}, Hessian nonzeros {} (transcription {:.2} ms)",
        problem.name,
        tr.jacobian_nonzeros(),
        tr.hessian_nonzeros(),
        setup * 1e3
    );

    let x = tr.x0.clone();
    let mut g = vec![0.0; m];
    let mut grad = vec![0.0; n];
    let mut jac = vec![0.0; tr.jacobian_nonzeros()];
    let mut hess = vec![0.0; tr.hessian_nonzeros()];
    let lambda: Vec<f64> = (0..m).map(|i| 0.5 + (i % 5) as f64 * 0.25).collect();
    let budget = Duration::from_millis(300);
    let mut total = 0.0;
    let only = std::env::var("OCP_TIMING_ONLY").ok();
    let wanted = |name: &str| only.as_deref().is_none_or(|o| o == name);
    let mut report = |name: &str, (s, reps): (f64, usize)| {
        total += s;
        println!("{name:<12} {:>10.1} µs  ({reps} repetitions)", s * 1e6);
    };
    for name in [
        "objective",
        "gradient",
        "constraints",
        "jacobian",
        "hessian",
    ] {
        if !wanted(name) {
            continue;
        }
        let time = median_time(budget, || match name {
            "objective" => {
                tr.objective(&x, true).expect("objective");
            }
            "gradient" => tr.gradient(&x, true, &mut grad).expect("gradient"),
            "constraints" => tr.constraints(&x, true, &mut g).expect("constraints"),
            "jacobian" => tr.jacobian_values(&x, true, &mut jac).expect("jacobian"),
            _ => tr
                .hessian_values(&x, true, 1.0, &lambda, &mut hess)
                .expect("hessian"),
        });
        report(name, time);
    }
    println!("{:<12} {:>10.1} µs", "sum", total * 1e6);
    ExitCode::SUCCESS
}
