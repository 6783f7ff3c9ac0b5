//! The squat of `problems/squat.yaml`, built in Rust instead of read from a problem file:
//! stand upright at rest, squat to (30°, 60°) at rest at t = 0.5 s, stand up again by t = 1 s,
//! with the least ∫ Σ e² — the planar 2-DOF, 5-muscle model of `models/squat2d.yaml`
//! (models are data), flipped LGR 20 × 3 per phase, tolerance 1e-8.
//!
//! Run from the repository root with `cargo run --release --example squat_rust`; it prints the
//! objective (the reference optimum is 0.10862557) and the peak force of each muscle.

use ocp::spec::build::{PhaseBuilder, ProblemBuilder};
use ocp::spec::{ModelUseSpec, SchemeSpec, StateSpec};
use std::path::Path;
use std::process::ExitCode;

/// The squat problem, built (public so that tests/builder.rs solves exactly this one).
pub fn squat() -> ProblemBuilder {
    let (q1_via, q2_via) = (30f64.to_radians(), 60f64.to_radians());
    // upright at rest at t = 0, at the via posture at rest at t = 0.5 s; activations free
    let down = PhaseBuilder::new("down", 0.0, 0.5)
        .state(StateSpec::named("q1").initial(0.0).final_value(q1_via))
        .state(StateSpec::named("q2").initial(0.0).final_value(q2_via))
        .state(StateSpec::named("u1").initial(0.0).final_value(0.0))
        .state(StateSpec::named("u2").initial(0.0).final_value(0.0));
    // upright at rest again at t = 1 s
    let mut up = PhaseBuilder::new("up", 0.5, 1.0);
    for s in ["q1", "q2", "u1", "u2"] {
        up = up.state(StateSpec::named(s).final_value(0.0));
    }
    ProblemBuilder::new("squat_rust")
        .relative_to(Path::new(env!("CARGO_MANIFEST_DIR")))
        .model(ModelUseSpec::file("models/squat2d.yaml"))
        .phase(down)
        .phase(up)
        .link("down", "up", false)
        .effort(1.0)
        .mesh(20, 3, SchemeSpec::FlippedLgr)
        .tolerance(1e-8)
}

fn main() -> ExitCode {
    let file = squat().build();
    let result = ocp::problem::resolve(&file)
        .map_err(ocp::driver::Error::from)
        .and_then(|problem| ocp::driver::solve(&problem, None));
    let (_, sol) = match result {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(if e.is_input_error() { 2 } else { 3 });
        }
    };
    println!("{}: {} ({})", file.spec.name, sol.message, sol.status);
    println!("objective   {:.8}   (reference 0.10862557)", sol.objective);
    println!("iterations  {}", sol.iterations);
    for phase in &sol.phases {
        for (name, values) in phase.outputs.iter().filter(|(n, _)| n.starts_with("F_")) {
            let peak = values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            println!("{:<6} {:<8} peak {:8.1} N", phase.name, &name[2..], peak);
        }
    }
    if sol.status.is_success() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    }
}
