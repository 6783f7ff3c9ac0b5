//! The report's animation: stick figures checked against the models' own geometry (joint
//! centres by hand, muscle lengths), the frames of a solve, and the page in headless Chromium
//! (a planar and a 3-D model: the figure changes between frames and the slider moves it).

mod common;

use ocp::biomech::{load_model, ModelSettings};
use ocp::solution::animation::{Animation, Frame};
use std::path::Path;
use std::process::Command;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn close(a: [f64; 3], b: [f64; 3]) -> bool {
    (0..3).all(|i| (a[i] - b[i]).abs() < 1e-12)
}

#[test]
fn the_squat_figure_has_its_joints_where_the_model_puts_them() {
    let m = load_model(
        &root().join("models/squat2d.yaml"),
        &ModelSettings::default(),
    )
    .unwrap();
    let (q1, q2) = (30f64.to_radians(), 60f64.to_radians());
    let f = m.figure(&[q1, q2]);
    // models/squat2d.yaml: ankle at (-0.15, 0.08); the shank (0.435 m) tilts forward by q1,
    // the thigh (0.4 m) turns back from it by q2
    let ankle = [-0.15, 0.08, 0.0];
    let knee = [
        ankle[0] + 0.435 * q1.sin(),
        ankle[1] + 0.435 * q1.cos(),
        0.0,
    ];
    let hip = [
        knee[0] + 0.4 * (q1 - q2).sin(),
        knee[1] + 0.4 * (q1 - q2).cos(),
        0.0,
    ];
    assert_eq!(f.bones.len(), 2, "{:?}", f.bones);
    assert!(close(f.bones[0][0], ankle) && close(f.bones[0][1], knee));
    assert!(close(f.bones[1][0], knee) && close(f.bones[1][1], hip));
    // every muscle's polyline is its path: its length is the model's musculotendon length
    let paths = m.muscle_paths(&[q1, q2], &[0.0, 0.0]);
    assert_eq!(f.muscles.len(), 5);
    for (line, p) in f.muscles.iter().zip(&paths) {
        let len: f64 = line
            .windows(2)
            .map(|w| {
                (0..3)
                    .map(|i| (w[1][i] - w[0][i]).powi(2))
                    .sum::<f64>()
                    .sqrt()
            })
            .sum();
        assert!((len - p.length).abs() < 1e-12, "{len} vs {}", p.length);
    }
}

#[test]
fn the_shoulder_figure_joins_its_joint_centres_and_contact_points() {
    let s = common::shoulder();
    let q = common::mid_range(&s);
    let f = s.figure(&q);
    let k = s.kinematics(&q);
    let joints = s.joint_centres(&k);
    let at = |l: &str| joints.iter().find(|(n, _)| *n == l).unwrap().1;
    let contacts = s.contact_points(&k);
    // clavicle SC–AC, scapula AC–TS–AI–AC, AC–GH, humerus GH–HU, forearm HU–UR–RC
    assert_eq!(f.bones.len(), 8);
    assert!(close(f.bones[0][0], at("SC")) && close(f.bones[0][1], at("AC")));
    assert!(close(f.bones[1][1], contacts[0]) && close(f.bones[2][1], contacts[1]));
    assert!(close(f.bones[5][0], at("GH")) && close(f.bones[5][1], at("HU")));
    assert_eq!(f.muscles.len(), s.elements.len());
    for (line, e) in f.muscles.iter().zip(&s.elements) {
        assert_eq!(line.len(), e.path.len(), "{}", e.name);
        assert!(close(
            line[0],
            s.tree.position(&k, e.path[0].0, e.path[0].1)
        ));
    }
    // the thorax ellipsoid's outline lies on the ellipsoid
    for ring in s.ellipsoid_outline() {
        for p in ring {
            assert!(s.ellipsoid_value(p).abs() < 1e-12);
        }
    }
}

#[test]
fn a_squat_solve_carries_its_motion_frame_by_frame() {
    let path = root().join("problems/squat.yaml");
    let (problem, sol) = ocp::driver::solve_file(&path, &Default::default()).unwrap();
    let a = sol
        .animation
        .as_ref()
        .expect("a model problem has an animation");
    assert!(a.planar);
    assert_eq!(a.phases, ["down", "up"]);
    // 20 × 3 points per phase and their end points, the shared phase boundary once
    assert_eq!(a.frames.len(), 61 + 60);
    let model = problem.phases[0].model.as_ref().unwrap();
    for (k, f) in a.frames.iter().enumerate().step_by(17) {
        let (p, i) = if k < 61 { (0, k) } else { (1, k - 60) };
        let ps = &sol.phases[p];
        assert_eq!(f.t, ps.time[i]);
        let q = [ps.states[0][i], ps.states[1][i]];
        assert_eq!(f.figure, model.figure(&q));
        let vas = ps.state_names.iter().position(|n| n == "a_VAS").unwrap();
        let m = a.muscles.iter().position(|n| n == "VAS").unwrap();
        assert!((f.activation[m] - ps.states[vas][i]).abs() < 1e-12);
    }
    // solution.json keeps it, so that `ocp report` can draw it again
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("animation-roundtrip");
    ocp::report::write_solution(&sol, &dir).unwrap();
    let again = ocp::solution::Solution::read(&dir).unwrap();
    assert_eq!(again.animation.as_ref(), Some(a));
    let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
    assert!(html.contains("id=\"anim-canvas\"") && html.contains("svg data-x=\"time\""));
}

/// The shoulder raised in the scapular plane (40°) along its rhythm from 20° to 120° of
/// elevation (degrees, as `rhythm_posture` takes them): a 3-D animation of 5 frames.
fn shoulder_abduction() -> Animation {
    let s = common::shoulder();
    let frames = (0..5)
        .map(|k| {
            let elevation = 20.0 + 25.0 * k as f64;
            let (q, _) = s.rhythm_posture(40.0, elevation, 0.0, 10.0, 10.0).unwrap();
            Frame {
                t: 0.25 * k as f64,
                phase: 0,
                figure: s.figure(&q),
                activation: vec![0.1 * k as f64; s.elements.len()],
                ghost: None,
            }
        })
        .collect();
    Animation {
        planar: false,
        phases: vec!["raise".into()],
        muscles: s.elements.iter().map(|e| e.name.clone()).collect(),
        scenery: s.ellipsoid_outline(),
        frames,
    }
}

/// The canvas's (frame, view, pixel checksum) after the page ran with `hash`.
fn drawn(browser: &str, page: &Path, hash: &str, shot: Option<&Path>) -> (String, String, String) {
    let profile = page.with_extension("profile");
    let mut c = Command::new(browser);
    c.args(common::CHROMIUM_FLAGS)
        .arg(format!("--user-data-dir={}", profile.display()));
    match shot {
        Some(s) => c
            .arg(format!("--screenshot={}", s.display()))
            .arg("--window-size=900,1100"),
        None => c.arg("--dump-dom"),
    };
    let out = c
        .arg(format!("file://{}#{hash}", page.display()))
        .output()
        .unwrap();
    assert!(out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    for bad in ["Uncaught", "CONSOLE", "net::ERR"] {
        assert!(!err.contains(bad), "browser reported `{bad}`:\n{err}");
    }
    let html = String::from_utf8_lossy(&out.stdout).to_string();
    if shot.is_some() {
        return Default::default();
    }
    assert!(
        html.contains("data-anim-ready="),
        "the script did not finish"
    );
    let attr = |name: &str| {
        let key = format!("{name}=\"");
        let at = html.find(&key).unwrap_or_else(|| panic!("no {name}")) + key.len();
        html[at..at + html[at..].find('"').unwrap()].to_string()
    };
    (attr("data-frame"), attr("data-view"), attr("data-sum"))
}

fn check_animation(browser: &str, page: &Path, last: usize, views: &[&str]) {
    let (f0, v0, s0) = drawn(browser, page, "frame=0", None);
    let (f1, _, s1) = drawn(browser, page, &format!("frame={last}"), None);
    assert_eq!((f0.as_str(), f1), ("0", last.to_string()));
    assert_ne!(
        s0, s1,
        "the figure did not change between frames 0 and {last}"
    );
    assert_eq!(v0, views[0]);
    for v in &views[1..] {
        let (_, vv, sv) = drawn(browser, page, &format!("frame=0&view={v}"), None);
        assert_eq!(&vv, v);
        assert_ne!(sv, s0, "the {v} view drew what the {} view drew", views[0]);
    }
    let png = page.with_extension("png");
    drawn(browser, page, &format!("frame={}", last / 2), Some(&png));
    let bytes = std::fs::read(&png).unwrap();
    assert!(bytes.len() > 10_000 && bytes.starts_with(b"\x89PNG"));
}

#[test]
fn the_animation_plays_in_headless_chromium_for_a_planar_and_a_3d_model() {
    let Some(browser) = common::chromium_or_skip() else {
        return;
    };
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("animation-browser");
    std::fs::create_dir_all(&dir).unwrap();
    // the squat's report: its slider over 121 frames, sagittal and orbiting views
    let (_, sol) =
        ocp::driver::solve_file(&root().join("problems/squat.yaml"), &Default::default()).unwrap();
    ocp::report::write_solution(&sol, &dir.join("squat")).unwrap();
    let n = sol.animation.as_ref().unwrap().frames.len();
    check_animation(
        browser,
        &dir.join("squat/report.html"),
        n / 2,
        &["sagittal", "orbit"],
    );
    // the shoulder: 3-D first, then frontal and sagittal
    let page = dir.join("shoulder.html");
    let html = ocp::report::motion::page("shoulder abduction", &shoulder_abduction());
    std::fs::write(&page, html).unwrap();
    check_animation(browser, &page, 4, &["orbit", "frontal", "sagittal"]);
}

#[test]
fn the_shoulder_figure_raises_the_humerus_as_far_as_the_posture_asks() {
    // the humerus bone GH–HU against the thorax's downward vertical: the rhythm's elevation
    for (k, f) in shoulder_abduction().frames.iter().enumerate() {
        let [gh, hu] = f.figure.bones[5];
        let v: Vec<f64> = (0..3).map(|i| hu[i] - gh[i]).collect();
        let n = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        let elevation = (-v[1] / n).acos().to_degrees();
        let asked = 20.0 + 25.0 * k as f64;
        assert!((elevation - asked).abs() < 2.0, "{elevation}° for {asked}°");
    }
}
