//! The HTML report: self-contained, one section per plot of the solution, behind a menu.

use std::path::Path;

#[test]
fn report_lists_every_plot_and_needs_nothing_from_the_network() {
    for problem in [
        "problems/squat.yaml",
        "problems/benchmarks/two_burn_orbit_raise.yaml",
        "problems/squat_tracking.yaml",
    ] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(problem);
        let (_, sol) = ocp::driver::solve_file(&path, &Default::default()).unwrap();
        let dir =
            std::env::temp_dir().join(format!("ocp-report-{}-{}", std::process::id(), sol.problem));
        ocp::report::write_solution(&sol, &dir).unwrap();
        let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
        assert!(html.starts_with("<!DOCTYPE html>"));
        assert!(html.ends_with("</html>\n"));
        let plots = sol.plots();
        assert!(plots.len() >= 3);
        for (i, (name, p)) in plots.iter().enumerate() {
            assert!(
                html.contains(&format!("<option value=\"plot-{i}\" data-name=\"{name}\">")),
                "{name}"
            );
            assert!(
                html.contains(&format!(
                    "<div class=\"plot\" id=\"plot-{i}\" data-name=\"{name}\">"
                )),
                "{name}"
            );
            assert!(html.contains(&p.title.replace('&', "&amp;")), "{}", p.title);
        }
        // every series of every plot carries its hover data
        assert!(html.matches("data-xy=\"").count() >= plots.len());
        // self-contained: no external resources
        for bad in ["src=\"http", "href=\"http", "<link ", "@import", "url(http"] {
            assert!(!html.contains(bad), "{bad}");
        }
        // the summary table shows each cost term
        for c in &sol.costs {
            assert!(html.contains(&format!("<td class=\"l\">{}</td>", c.name)));
        }
        // `ocp report DIR` re-renders from solution.json: the same page
        let back = ocp::solution::Solution::read(&dir).unwrap();
        assert_eq!(ocp::report::render(&back), html);
        let _ = std::fs::remove_dir_all(&dir);
    }
}

/// Bryson–Denham (Bryson & Ho 1975): with x ≤ l = 1/9 the state rides its limit exactly on
/// t ∈ [3l, 1 − 3l] = [1/3, 2/3]. The margins must say so, whether the limit is a bound on x
/// or a path constraint, and the report must show them.
#[test]
fn margins_find_the_constrained_arc_of_bryson_denham() {
    let base = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("problems/benchmarks/bryson_denham.yaml"),
    )
    .unwrap();
    let as_path = base
        .replace(
            "{name: x, upper: 0.1111111111111111, initial: 0.0, final: 0.0}",
            "{name: x, initial: 0.0, final: 0.0}",
        )
        .replace(
            "    integrals:",
            "    path:\n      - {name: x_limit, expr: \"x\", upper: 0.1111111111111111}\n    integrals:",
        );
    assert_ne!(as_path, base);
    for (src, kind, name) in [(&base, "state", "x"), (&as_path, "path", "x_limit")] {
        let file = ocp::spec::parse_str(src, Path::new("inline.yaml")).unwrap();
        let problem = ocp::problem::resolve(&file).unwrap();
        let sol = ocp::driver::solve(&problem, None).unwrap().1;
        assert!(sol.status.is_success());
        assert!((sol.objective - 4.0).abs() < 1e-4, "{}", sol.objective);
        let m = sol
            .margins
            .iter()
            .find(|m| m.kind == kind && m.name == name)
            .unwrap_or_else(|| panic!("no margin for {kind} {name}: {:?}", sol.margins));
        assert_eq!(m.nearest, "upper");
        assert_eq!(m.upper, Some(1.0 / 9.0));
        assert!(m.min_margin.abs() < 1e-6, "{}", m.min_margin);
        let t = m.at_time.unwrap();
        assert!((1.0 / 3.0 - 0.02..=2.0 / 3.0 + 0.02).contains(&t), "{t}");
        // active on (about) the middle third of the points, never outside [1/3, 2/3]
        let ph = &sol.phases[0];
        let x = &ph.states[0];
        for (ti, xi) in ph.time.iter().zip(x) {
            if *ti < 1.0 / 3.0 - 0.05 || *ti > 2.0 / 3.0 + 0.05 {
                assert!(1.0 / 9.0 - xi > 1e-4, "t = {ti}: x = {xi}");
            }
        }
        assert!(
            m.active_fraction > 0.15 && m.active_fraction < 0.6,
            "{}",
            m.active_fraction
        );
        // the unconstrained velocity has no margin entry, the control none either
        assert!(!sol.margins.iter().any(|m| m.name == "v" || m.name == "u"));
        let html = ocp::report::render(&sol);
        assert!(html.contains("<table id=\"margins-table\">"));
        assert!(html.contains(&format!("<td class=\"l\">{name}</td>")));
        let has_plot = sol.plots().iter().any(|(n, _)| n == "constraint_margins");
        assert_eq!(has_plot, kind == "path");
        if kind == "path" {
            let (_, v) = &ph.path[0];
            let active = v
                .iter()
                .zip(&ph.time)
                .filter(|(v, _)| (1.0 / 9.0 - **v).abs() < 1e-6)
                .count();
            assert!(active > 3, "{active}");
        }
    }
}

#[test]
fn squat_report_shows_joint_reactions_and_active_bounds() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("problems/squat.yaml");
    let (_, sol) = ocp::driver::solve_file(&path, &Default::default()).unwrap();
    let html = ocp::report::render(&sol);
    assert!(html.contains("<table id=\"reactions-table\">"));
    for j in ["ankle", "knee", "hip"] {
        assert!(html.contains(&format!("<td class=\"l\">{j}</td>")), "{j}");
    }
    assert!(sol.plots().iter().any(|(n, _)| n == "joint_reactions"));
    // the body weight is the model's: (7.5 + 15.15 + 51.22) kg × 9.81
    let bw = sol.body_weight.unwrap();
    assert!((bw - 73.87 * 9.81).abs() < 1e-9, "{bw}");
    // the excitations of the minimum-effort squat rest on their lower bound part of the time
    assert!(sol
        .margins
        .iter()
        .any(|m| m.kind == "control" && m.nearest == "lower" && m.active_fraction > 0.1));
}
