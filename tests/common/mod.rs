//! Helpers shared by the test binaries (`mod common;`).

#![allow(dead_code)]

use ocp::biomech::shoulder::Shoulder;
use ocp::biomech::{load, AnyModel};
use std::path::{Path, PathBuf};

/// The DAS3 shoulder model file of the repository.
pub fn shoulder_file() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("models/shoulder_das3.yaml")
}

/// The DAS3 shoulder, loaded through the common model loader.
pub fn shoulder() -> Shoulder {
    match load(&shoulder_file(), &Default::default()).unwrap() {
        AnyModel::Shoulder(s) => *s,
        AnyModel::Musculoskeletal(_) => panic!("the shoulder file loads as a spatial model"),
    }
}

/// Every coordinate at the middle of its range (VALIDATION.md §1's moment-arm posture).
pub fn mid_range(s: &Shoulder) -> Vec<f64> {
    s.coordinates
        .iter()
        .map(|c| 0.5 * (c.range.0 + c.range.1))
        .collect()
}

/// Moment arm (mm) of element `e` about coordinate `d` from `arms[element][coordinate]` (m).
pub fn arm_mm(s: &Shoulder, arms: &[Vec<f64>], e: &str, d: &str) -> f64 {
    let i = s.elements.iter().position(|x| x.name == e).unwrap();
    let j = s.coordinates.iter().position(|x| x.name == d).unwrap();
    arms[i][j] * 1000.0
}

/// Bisection on a switch: `inside(lo)` holds and `inside(hi)` does not; returns the bracket
/// after 60 halvings (where a path starts touching a wrap object, say).
pub fn bisect(mut lo: f64, mut hi: f64, inside: impl Fn(f64) -> bool) -> (f64, f64) {
    assert!(inside(lo) && !inside(hi), "no switch in [{lo}, {hi}]");
    for _ in 0..60 {
        let m = 0.5 * (lo + hi);
        if inside(m) {
            lo = m;
        } else {
            hi = m;
        }
    }
    (lo, hi)
}

/// The OpenSim models of models/osim that tests/osim_reference has OpenSim's numbers for.
pub const OSIM_MODELS: [&str; 6] = [
    "arm26",
    "leg6dof9musc",
    "gait10dof18musc",
    "squatToStand_3dof9musc",
    "LaiUhlrich2022_scaled",
    "das3",
];

/// `models/osim/NAME.osim` read, and OpenSim's reference numbers for it.
pub fn osim_and_reference(name: &str) -> (ocp::biomech::osim::OsimModel, serde_json::Value) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let m = ocp::biomech::osim::load_osim(&root.join(format!("models/osim/{name}.osim")))
        .unwrap_or_else(|e| panic!("{name}: {e}"));
    let text = std::fs::read_to_string(root.join(format!("tests/osim_reference/{name}.json")))
        .expect("reference file");
    (m, serde_json::from_str(&text).expect("json"))
}

/// A JSON array of numbers.
pub fn floats(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

/// Debian's Chromium (`scripts/test.sh` installs it), if it is on PATH.
pub fn chromium() -> Option<&'static str> {
    ["chromium", "chromium-browser"].into_iter().find(|c| {
        std::process::Command::new(c)
            .arg("--version")
            .output()
            .is_ok_and(|o| o.status.success())
    })
}

/// Chromium for a browser test: None (the test is skipped, saying so) only outside CI, where
/// a missing browser fails the test instead.
pub fn chromium_or_skip() -> Option<&'static str> {
    let browser = chromium();
    if browser.is_none() {
        assert!(
            std::env::var("CI").is_err(),
            "chromium is missing: scripts/test.sh installs it"
        );
        eprintln!("SKIPPED: no chromium on PATH (scripts/test.sh installs it)");
    }
    browser
}

/// Headless Chromium as this machine's closed network needs it (no background connections),
/// logging to stderr, with 3 s of virtual time for the page's scripts.
pub const CHROMIUM_FLAGS: [&str; 11] = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--enable-logging=stderr",
    "--v=0",
    "--virtual-time-budget=3000",
];
