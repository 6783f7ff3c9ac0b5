//! Issue 21: a solve says `solved` only when its trajectory is real. The accuracy check
//! re-integrates every mesh interval from its collocated start with its own controls; a
//! spurious optimum of the discrete problem (LGR on the hang glider: the collocation
//! equations hold, the phugoid gains energy that the dynamics do not have) ends `inaccurate`,
//! exit 1, with its output written.

use ocp::driver::{self, Overrides};
use ocp::nlp::Status;
use ocp::spec::SchemeSpec;
use std::path::{Path, PathBuf};
use std::process::Command;

fn bench(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("problems/benchmarks/{name}.yaml"))
}

fn lgr_10x4_unrefined() -> Overrides {
    Overrides {
        scheme: Some(SchemeSpec::Lgr),
        no_refine: true,
        ..Overrides::default()
    }
}

#[test]
fn a_spurious_lgr_optimum_is_not_reported_as_solved() {
    let (_, sol) = driver::solve_file(&bench("hang_glider"), &lgr_10x4_unrefined()).unwrap();
    let reference = sol.reference.expect("a benchmark").objective;
    // Ipopt converged, to a "range" several times the true optimum
    assert!(sol.objective > 2.0 * reference, "J = {}", sol.objective);
    assert_eq!(sol.status, Status::Inaccurate, "{}", sol.message);
    let a = sol.accuracy.as_ref().expect("the check ran");
    assert!(!a.ok && a.max_deviation > 0.1, "{a:?}");
    assert!(a.time[0] < a.time[1] && a.interval < a.intervals, "{a:?}");
    assert!(sol.message.contains("re-integrated"), "{}", sol.message);
    // the message names the state that departs most: the one whose own deviation is the
    // interval's (the same integration, state by state)
    let state = a.state.clone().expect("a failed check names its state");
    assert!(
        sol.message.contains(&format!("most in {state}")),
        "{}",
        sol.message
    );
    let (_, problem) = driver::load(&bench("hang_glider"), &lgr_10x4_unrefined()).unwrap();
    let pi = sol.phases.iter().position(|p| p.name == a.phase).unwrap();
    assert!(sol.phases[pi].state_names.contains(&state), "{state}");
    let o = ocp::simulate::model::check_options(problem.accuracy);
    let (s, d) = ocp::simulate::model::worst_state(&problem, &sol, pi, a.interval, &o).unwrap();
    assert_eq!(s, state);
    assert!(
        (d - a.max_deviation).abs() <= 1e-12 * a.max_deviation,
        "{d} against {}",
        a.max_deviation
    );
    // the true optimum on the same mesh and scheme, refined: the check passes there
    let refined = Overrides {
        scheme: Some(SchemeSpec::FlippedLgr),
        ..Overrides::default()
    };
    let (_, good) = driver::solve_file(&bench("hang_glider"), &refined).unwrap();
    assert_eq!(good.status, Status::Solved, "{}", good.message);
    let a = good.accuracy.as_ref().expect("the check ran");
    assert!(a.ok && a.max_deviation <= 1e-6, "{a:?}");
    assert!(
        (good.objective - reference).abs() < 1e-4 * reference,
        "J = {}",
        good.objective
    );
}

#[test]
fn an_inaccurate_solve_exits_1_with_its_output_written() {
    let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join("accuracy_hang_glider_lgr");
    let _ = std::fs::remove_dir_all(&out);
    let o = Command::new(env!("CARGO_BIN_EXE_ocp"))
        .args(["solve", "-q", "--scheme", "lgr", "--no-refine", "-o"])
        .arg(&out)
        .arg(bench("hang_glider"))
        .output()
        .expect("run ocp");
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("interval") && stderr.contains("mesh.accuracy"),
        "{stderr}"
    );
    let text = std::fs::read_to_string(out.join("summary.json")).expect("summary.json");
    let s: serde_json::Value = serde_json::from_str(&text).expect("json");
    assert_eq!(s["status"], "inaccurate", "{s}");
    assert_eq!(s["accuracy"]["ok"], false, "{s}");
    assert!(s["accuracy"]["state"].is_string(), "{s}");
    assert!(out.join("solution.csv").exists() && out.join("report.html").exists());
}

#[test]
fn a_real_solution_passes_the_check_and_it_can_be_turned_off() {
    let (_, sol) = driver::solve_file(&bench("brachistochrone"), &Overrides::default()).unwrap();
    assert_eq!(sol.status, Status::Solved, "{}", sol.message);
    let a = sol.accuracy.as_ref().expect("the check ran");
    // the refinement's tolerance (1e-6) holds for the re-integrated trajectory too
    assert!(a.ok && a.max_deviation <= 1e-6, "{a:?}");
    // `mesh.accuracy: .inf` turns it off: the spurious optimum is then `solved`
    let (_, mut problem) = driver::load(&bench("hang_glider"), &lgr_10x4_unrefined()).unwrap();
    problem.accuracy = f64::INFINITY;
    let (_, sol) = driver::solve(&problem, None).unwrap();
    assert_eq!(sol.status, Status::Solved, "{}", sol.message);
    assert!(sol.accuracy.is_none());
}

#[test]
fn a_state_constraint_corner_is_split_until_the_optimum_is_reached() {
    // Bryson–Denham from 4 × 3: x <= 1/9 becomes active on [1/3, 2/3], inside two intervals.
    // Before the check between the nodes, refinement stopped on the error estimate with the
    // objective 1.4e-4 below the true 4 (the polynomial crossing the bound between nodes).
    let o = Overrides {
        intervals: Some(4),
        points: Some(3),
        ..Overrides::default()
    };
    let (_, sol) = driver::solve_file(&bench("bryson_denham"), &o).unwrap();
    assert_eq!(sol.status, Status::Solved, "{}", sol.message);
    let r = sol.reference.expect("a benchmark");
    assert!(
        r.ok,
        "J = {} vs {} ({:.1e})",
        sol.objective, r.objective, r.error_rel
    );
    assert!(sol.mesh_history.len() > 1, "refined");
}

fn check_str(src: &str) -> Vec<String> {
    let file = ocp::spec::parse_str(src, Path::new("inline.yaml")).unwrap();
    let problem = ocp::problem::resolve(&file).unwrap();
    let summary = driver::check(&problem).unwrap();
    summary["warnings"]
        .as_array()
        .expect("check lists warnings")
        .iter()
        .map(|w| w.as_str().unwrap().to_string())
        .collect()
}

const UNIT: &str = "name: unit\nphases:\n  - t0: 0\n    tf: 1\n    states:\n      - {name: x, initial: 0}\n      - {name: y, initial: 0}\n    controls:\n      - {name: ux GUESS}\n      - {name: uy}\n    dynamics: {x: ux, y: uy}\n    path:\n      - {name: unit, expr: \"ux^2 + uy^2\", lower: 1, upper: 1}\nobjective: {maximize: \"p1.final(x)\"}\nmesh: {intervals: 4, points: 3}\n";

#[test]
fn a_flat_start_is_nudged_and_check_warns_where_it_cannot_be() {
    // issue 21 item 4: a unit-vector control pair defaults to (0, 0), where the gradient of
    // ux² + uy² = 1 vanishes and Ipopt called the problem infeasible; the solve nudges those
    // controls off 0, and reaches max x(1) = 1 (ux ≡ 1)
    let unit = UNIT.replace(" GUESS", "");
    assert!(check_str(&unit).is_empty(), "{:?}", check_str(&unit));
    let sol = solve_str(&unit);
    assert_eq!(sol.status, Status::Solved, "{}", sol.message);
    assert!((sol.objective - 1.0).abs() < 1e-7, "J = {}", sol.objective);
    // on states no nudge applies: `ocp check` says where and how often
    let on_states = "name: circle\nphases:\n  - t0: 0\n    tf: 1\n    states:\n      - {name: x}\n      - {name: y}\n    controls:\n      - {name: ux}\n      - {name: uy}\n    dynamics: {x: ux, y: uy}\n    path:\n      - {name: ring, expr: \"x^2 + y^2\", lower: 1, upper: 1}\nobjective: {maximize: \"p1.final(x)\"}\nmesh: {intervals: 4, points: 3}\n";
    let w = check_str(on_states);
    assert_eq!(w.len(), 1, "{w:?}");
    assert!(
        w[0].starts_with("the path constraint 'ring' in phase 'p1'")
            && w[0].contains("zero gradient")
            && w[0].ends_with("(12 points)"),
        "{w:?}"
    );
    // an inactive inequality may be flat: nothing to say
    assert!(check_str(&on_states.replace("lower: 1, upper: 1", "upper: 4")).is_empty());
    // dynamics that are NaN at the guess: √ of a negative number
    let nan = "name: nan\nphases:\n  - t0: 0\n    tf: 1\n    states:\n      - {name: x, initial: 1, final: 1.5}\n    dynamics: {x: \"sqrt(x - 2)\"}\nobjective: {minimize: \"p1.final(x)\"}\nmesh: {intervals: 2, points: 3}\n";
    let w = check_str(nan);
    assert!(
        w.len() == 1 && w[0].contains("state 'x'") && w[0].contains("NaN"),
        "{w:?}"
    );
}

fn solve_str(src: &str) -> ocp::solution::Solution {
    let file = ocp::spec::parse_str(src, Path::new("inline.yaml")).unwrap();
    let problem = ocp::problem::resolve(&file).unwrap();
    driver::solve(&problem, None).unwrap().1
}

/// Issue 21 item 7: named endpoint expressions (top-level `aux`) in events and the objective.
#[test]
fn endpoint_aux_names_work_in_events_and_the_objective() {
    // min ∫u² with x' = u, x(0) = 0 and the event miss = x(1) − 1/2 = 0: u ≡ 1/2, J = 1/4;
    // the objective is written through a second aux that uses the first
    let src = "name: aux\nphases:\n  - t0: 0\n    tf: 1\n    states: [{name: x, initial: 0}]\n    controls: [{name: u}]\n    dynamics: {x: u}\n    integrals: [{name: E, integrand: \"u^2\"}]\naux:\n  miss: \"p1.final(x) - 0.5\"\n  cost: \"p1.E + 0*miss\"\nevents:\n  - {name: reach, expr: \"miss\", equals: 0}\nobjective: {minimize: \"cost\"}\nmesh: {intervals: 3, points: 3}\n";
    let sol = solve_str(src);
    assert_eq!(sol.status, Status::Solved, "{}", sol.message);
    assert!((sol.objective - 0.25).abs() < 1e-9, "J = {}", sol.objective);
    let x = &sol.phases[0].states[0];
    assert!((x[x.len() - 1] - 0.5).abs() < 1e-9);
    // an unknown name inside an aux is reported at the aux, with its line and column
    let bad = src.replace("p1.final(x) - 0.5", "p1.final(y) - 0.5");
    let file = ocp::spec::parse_str(&bad, Path::new("inline.yaml")).unwrap();
    let e = ocp::problem::resolve(&file).unwrap_err().to_string();
    assert!(e.contains("aux.miss") && e.contains("no state 'y'"), "{e}");
    // and one that names itself is a cycle, not a stack overflow
    let cyc = src.replace("p1.E + 0*miss", "p1.E + cost");
    let file = ocp::spec::parse_str(&cyc, Path::new("inline.yaml")).unwrap();
    let e = ocp::problem::resolve(&file).unwrap_err().to_string();
    assert!(e.contains("aux.cost"), "{e}");
}

/// Issue 21 item 4: a free end with no better information stays at its fixed start (an
/// orbit's position is not guessed at the Earth's centre), but a state that starts on a bound
/// (the brachistochrone's speed from rest) still goes toward the middle of its bounds.
#[test]
fn a_free_end_state_is_guessed_at_its_start_unless_it_starts_on_a_bound() {
    let src = "name: free\nphases:\n  - t0: 0\n    tf: 1\n    states:\n      - {name: r, lower: -10, upper: 10, initial: 5}\n      - {name: v, lower: 0, upper: 20, initial: 0}\n    controls: [{name: u}]\n    dynamics: {r: \"u\", v: \"u\"}\nobjective: {minimize: \"p1.final(r)\"}\nmesh: {intervals: 3, points: 3}\n";
    let file = ocp::spec::parse_str(src, Path::new("inline.yaml")).unwrap();
    let problem = ocp::problem::resolve(&file).unwrap();
    let tr = ocp::transcription::Transcription::new(&problem).unwrap();
    let lay = &tr.phases[0];
    let last = lay.num_points() - 1;
    for p in 0..=last {
        assert_eq!(tr.x0[lay.state_var(p, 0)], 5.0, "r at point {p}");
    }
    assert_eq!(tr.x0[lay.state_var(0, 1)], 0.0);
    assert!(
        (tr.x0[lay.state_var(last, 1)] - 10.0).abs() < 1e-12,
        "v toward the middle"
    );
}
