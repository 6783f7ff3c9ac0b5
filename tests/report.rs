//! The HTML report: self-contained, one section per plot of the solution, behind a menu.

use std::path::Path;

#[test]
fn report_lists_every_plot_and_needs_nothing_from_the_network() {
    for problem in [
        "problems/squat.yaml",
        "problems/benchmarks/two_burn_orbit_raise.yaml",
    ] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(problem);
        let (_, sol) = ocp::driver::solve_file(&path, &Default::default()).unwrap();
        let dir =
            std::env::temp_dir().join(format!("ocp-report-{}-{}", std::process::id(), sol.problem));
        sol.write(&dir).unwrap();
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
