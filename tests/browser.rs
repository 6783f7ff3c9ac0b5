//! End to end: the HTML report in headless Chromium (Debian's `chromium`, installed by
//! `scripts/test.sh`). The page must run without console errors, open the plot asked for in
//! the URL through its menu, and render; a screenshot is saved for people to look at.

mod common;

use common::CHROMIUM_FLAGS;
use std::path::Path;
use std::process::Command;

#[test]
fn report_opens_in_headless_chromium_and_selects_a_plot() {
    let Some(browser) = common::chromium_or_skip() else {
        return;
    };
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("problems/squat.yaml");
    let (_, sol) = ocp::driver::solve_file(&path, &Default::default()).unwrap();
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("browser-report");
    ocp::report::write_solution(&sol, &dir).unwrap();
    let plots = sol.plots();
    let profile = dir.join("chromium-profile");
    for (k, name) in ["muscle_forces", "joint_reactions"].into_iter().enumerate() {
        let want = plots
            .iter()
            .position(|(n, _)| n == name)
            .unwrap_or_else(|| panic!("the squat has a plot {name}"));
        let url = format!("file://{}#plot={name}", dir.join("report.html").display());
        check_page(
            browser,
            &profile,
            &url,
            want,
            &dir.join(format!("report-{k}.png")),
        );
    }
}

fn check_page(browser: &str, profile: &Path, url: &str, want: usize, shot: &Path) {
    let run = |extra: &[String]| {
        let out = Command::new(browser)
            .args(CHROMIUM_FLAGS)
            .arg(format!("--user-data-dir={}", profile.display()))
            .args(extra)
            .arg(url)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        out
    };
    let dom = run(&["--dump-dom".into()]);
    let html = String::from_utf8_lossy(&dom.stdout);
    let err = String::from_utf8_lossy(&dom.stderr);
    // page scripts ran to the end, chose the plot through the menu, and threw nothing
    assert!(
        html.contains(&format!("data-ready=\"plot-{want}\"")),
        "the script did not finish"
    );
    assert!(html.contains(&format!("class=\"plot active\" id=\"plot-{want}\"")));
    for bad in ["Uncaught", "CONSOLE", "net::ERR", "Failed to load"] {
        assert!(!err.contains(bad), "browser reported `{bad}`:\n{err}");
    }
    run(&[
        format!("--screenshot={}", shot.display()),
        "--window-size=1200,1400".into(),
    ]);
    let png = std::fs::read(shot).unwrap();
    assert!(png.len() > 10_000 && png.starts_with(b"\x89PNG"));
}
