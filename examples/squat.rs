//! Solves the squat (`problems/squat.yaml`) through the library, prints the objective, the
//! iterations, where the time went and the peak force of every muscle, and writes the output
//! files to `results/squat_example/`.
//!
//! Run from the repository root with `cargo run --release --example squat`.

use ocp::driver::{self, Overrides};
use std::path::Path;
use std::process::ExitCode;

fn main() -> ExitCode {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let file = root.join("problems/squat.yaml");
    let out = root.join("results/squat_example");
    let (problem, sol) = match driver::solve_file(&file, &Overrides::default()) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(if e.is_input_error() { 2 } else { 3 });
        }
    };

    println!("{}: {} ({})", problem.name, sol.message, sol.status);
    print!("objective   {:.8}", sol.objective);
    if let Some(r) = &sol.reference {
        print!(
            "  (reference {:.8}, relative error {:.1e})",
            r.objective, r.error_rel
        );
    }
    println!();
    println!("iterations  {}", sol.iterations);
    println!(
        "NLP         {} variables, {} constraints, {} Jacobian and {} Hessian nonzeros",
        sol.nlp.variables, sol.nlp.constraints, sol.nlp.jacobian_nonzeros, sol.nlp.hessian_nonzeros
    );
    let t = &sol.timing_s;
    println!(
        "time        {:.3} s: setup {:.3} s, callbacks {:.3} s, Ipopt {:.3} s",
        t.total, t.setup, t.callbacks, t.ipopt
    );

    // peak |F| of every muscle over all phases, in the order the outputs list the muscles
    let mut peaks: Vec<(String, f64, f64, String)> = Vec::new();
    for phase in &sol.phases {
        for (name, values) in &phase.outputs {
            let Some(muscle) = name.strip_prefix("F_") else {
                continue;
            };
            let Some((k, &f)) = values
                .iter()
                .enumerate()
                .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
            else {
                continue;
            };
            let time = phase.time[k];
            match peaks.iter_mut().find(|p| p.0 == muscle) {
                Some(p) if f.abs() > p.1.abs() => *p = (p.0.clone(), f, time, phase.name.clone()),
                Some(_) => {}
                None => peaks.push((muscle.to_string(), f, time, phase.name.clone())),
            }
        }
    }
    println!("peak muscle forces:");
    for (muscle, f, time, phase) in &peaks {
        println!("  {muscle:<6} {f:>9.1} N  at t = {time:.3} s ({phase})");
    }

    if let Err(e) = ocp::report::write_solution(&sol, &out) {
        eprintln!("error: {e}");
        return ExitCode::from(3);
    }
    println!("wrote {}", out.display());
    if sol.status.is_success() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    }
}
