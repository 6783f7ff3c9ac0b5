//! The DAS3 shoulder from its tables: reference values of ../shared/data/shoulder/VALIDATION.md
//! §1, moment arms against finite differences, inverse dynamics against the power balance,
//! the input-angle correction, and malformed tables.

#![allow(clippy::needless_range_loop, clippy::type_complexity)]

mod common;
use common::shoulder;
use ocp::biomech::multibody::Spatial;
use ocp::biomech::shoulder::das3_equilibrium;
use ocp::biomech::{load, AnyModel};
use std::path::{Path, PathBuf};

fn close(x: f64, y: f64, tol: f64, what: &str) {
    assert!((x - y).abs() <= tol, "{what}: {x} vs {y} (tolerance {tol})");
}

#[test]
fn the_whole_arm_loads_through_the_common_loader() {
    let s = shoulder();
    assert_eq!(s.ndof(), 11);
    assert_eq!(s.elements.len(), 138);
    let names: Vec<&str> = s.segments.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(
        names,
        [
            "thorax",
            "clavicle_r",
            "scapula_r",
            "humerus_r",
            "ulna_r",
            "radius_r",
            "hand_r"
        ]
    );
    let coords: Vec<&str> = s.coordinates.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(
        coords,
        ["SC_y", "SC_z", "SC_x", "AC_y", "AC_z", "AC_x", "GH_y", "GH_z", "GH_yy", "EL_x", "PS_y"]
    );
    // 103 elements use a wrap object, bic_l two (data README)
    assert_eq!(
        s.elements.iter().filter(|e| !e.wraps.is_empty()).count(),
        103
    );
    assert_eq!(s.wraps.len(), 12);
    // the squat file still loads as a planar model through the same entry
    let squat = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/squat2d.yaml");
    assert!(matches!(
        load(&squat, &Default::default()).unwrap(),
        AnyModel::Musculoskeletal(_)
    ));
}

/// VALIDATION.md §1: the DAS3 passive equilibrium posture. The documented values are given to
/// 3–4 digits; the contact forces to 0.1 N of our computed (83.28, 123.69, 218.03) and
/// (43.00, 28.41, 211.63), which are within 0.3 % of DAS3's documented ones.
#[test]
fn closed_chain_at_the_das3_equilibrium() {
    let s = shoulder();
    let q = das3_equilibrium();
    let k = s.kinematics(&q);
    let p = s.contact_points(&k);
    assert_eq!(s.contacts[0].name, "TS");
    close(s.ellipsoid_value(p[0]), -0.0231, 5e-5, "F(TS)");
    close(s.ellipsoid_value(p[1]), -0.0132, 5e-5, "F(AI)");
    let f = s.contact_forces(&q);
    for (got, want) in [
        (f[0], [83.28, 123.69, 218.03]),
        (f[1], [43.00, 28.41, 211.63]),
    ] {
        for i in 0..3 {
            close(got[i], want[i], 0.1, "contact force");
        }
    }
    // documented by DAS3 (N): within 0.3 %
    for (got, want) in [
        (f[0], [83.26, 123.66, 217.98]),
        (f[1], [42.94, 28.38, 211.37]),
    ] {
        for i in 0..3 {
            close(
                got[i],
                want[i],
                3e-3 * want[i].abs() + 0.05,
                "documented contact force",
            );
        }
    }
    // pressed onto the thorax: the force points outward, along +∇F
    let (m, a) = s.ellipsoid;
    for (pt, fc) in p.iter().zip(&f) {
        let grad: f64 = (0..3).map(|i| (pt[i] - m[i]) / (a[i] * a[i]) * fc[i]).sum();
        assert!(grad > 0.0);
    }
    close(s.conoid_length(&q), 0.0291, 5e-5, "conoid distance");
    // a stretched spring: about 0.94 kN at 80 kN/m
    close(s.conoid_force(&q), 0.94e3, 0.01e3, "conoid force");
    let gh = s.origin_of("humerus_1", &q).unwrap();
    for (g, w) in gh.iter().zip([0.1689, -0.0256, 0.0681]) {
        close(*g, w, 5e-5, "GH centre");
    }
    // the rigid conoid's reference length is the equilibrium's
    close(s.chain_residuals(&q)[2], 0.0, 1e-15, "conoid residual");
}

/// Moment arms are −∂l/∂q: dual numbers against central differences for every element and
/// coordinate, at the equilibrium.
#[test]
fn moment_arms_are_the_derivatives_of_the_lengths() {
    let s = shoulder();
    let q = das3_equilibrium();
    let (l, arms) = s.lengths_and_moment_arms(&q);
    let length = |q: &[f64], i: usize| s.element_length(&s.kinematics(q), i);
    let h = 1e-6;
    let mut checked = 0;
    for i in 0..s.elements.len() {
        assert!(l[i] > 0.0 && l[i] < 1.0, "{}: {}", s.elements[i].name, l[i]);
        for j in 0..11 {
            let (mut qp, mut qm) = (q.clone(), q.clone());
            qp[j] += h;
            qm[j] -= h;
            let fd = -(length(&qp, i) - length(&qm, i)) / (2.0 * h);
            close(
                arms[i][j],
                fd,
                1e-7,
                &format!("{} / {}", s.elements[i].name, s.coordinates[j].name),
            );
            checked += 1;
        }
    }
    assert_eq!(checked, 138 * 11);
}

/// VALIDATION.md §1 [computed]: straight-line moment arms at the all-mid-range posture agree
/// with DAS3's for these elements (mm); our paths are the same straight lines, so to 0.05 mm.
#[test]
fn geometric_moment_arms_at_mid_range() {
    let s = shoulder();
    let q = common::mid_range(&s);
    let (_, arms) = s.lengths_and_moment_arms(&q);
    for (e, d, mm) in [
        ("brachiorad_1", "EL_x", 80.5),
        ("pect_min_3", "AC_x", -63.1),
        ("lat_dorsi_1", "AC_y", 57.6),
        ("ter_maj_2", "GH_z", -76.7),
    ] {
        let got = common::arm_mm(&s, &arms, e, d);
        println!("{e} / {d}: {got:.2} mm (VALIDATION: {mm})");
        close(got, mm, 0.06, &format!("{e} / {d}"));
    }
}

/// VALIDATION.md §1 [verified]: DAS3's largest moment arms at mid-range (from its polynomial
/// path surrogates, with wrapping). Our paths (OpenSim's wrapping semantics) agree within
/// 1.2 mm for these elements, ter_maj_2 within 3.5 mm: the surrogates' own fitting error is
/// of that order (their RMS length error is 30 mm for the worst, thoracoscapular, elements,
/// VALIDATION.md §1), and both models use the same points. The forearm's pron_quad_3 and
/// supinator_1 agree because their cylinders' quadrants send the paths round the active side
/// as OpenSim does (straight or the short way they were 0.99 and −11.5 mm), serr_ant_6
/// because it wraps over the thorax ellipsoid (82.8 mm straight). Not listed:
/// pect_maj_t_3 (GH_y, 37.9 against 31.8 mm: its path does not touch its quadrant-free
/// cylinder here, so no wrapping rule is involved) and the other thoracoscapular rows, where
/// the all-mid-range posture is outside the surrogates' fitting domain (VALIDATION.md §1).
#[test]
fn moment_arms_near_das3_at_mid_range() {
    let s = shoulder();
    let q = common::mid_range(&s);
    let (_, arms) = s.lengths_and_moment_arms(&q);
    for (e, d, mm, tol) in [
        ("delt_scap11", "GH_z", 28.3, 1.2),
        ("ter_maj_2", "GH_z", -73.7, 3.5),
        ("delt_scap_3", "GH_y", -17.7, 1.2),
        ("ter_min_3", "GH_yy", -14.9, 1.2),
        ("brachiorad_1", "EL_x", 81.6, 1.2),
        ("tric_lat_1", "EL_x", -19.7, 1.2),
        ("pron_quad_3", "PS_y", 8.7, 1.2),
        ("supinator_1", "PS_y", -17.3, 1.2),
        ("serr_ant_6", "AC_x", 68.7, 1.2),
    ] {
        let got = common::arm_mm(&s, &arms, e, d);
        println!("{e} / {d}: {got:.2} mm (DAS3: {mm})");
        close(got, mm, tol, &format!("{e} / {d}"));
    }
}

/// Inverse dynamics of the spatial tree against the power balance τ·u = dE/dt (no external
/// forces, gravity in E), at generic states.
#[test]
fn spatial_inverse_dynamics_satisfies_the_power_balance() {
    let s = shoulder();
    let tree = &s.tree;
    let q = das3_equilibrium();
    let u: Vec<f64> = (0..11)
        .map(|j| 0.3 * ((j as f64) * 1.7).sin() + 0.1)
        .collect();
    let ud: Vec<f64> = (0..11).map(|j| 2.0 * ((j as f64) * 0.9).cos()).collect();
    let mut tau = vec![0.0; 11];
    tree.inverse_dynamics::<f64, Spatial>(&q, &u, &ud, &[], &mut tau);
    let h = 1e-6;
    let at = |s_: f64| {
        let qs: Vec<f64> = (0..11)
            .map(|j| q[j] + s_ * u[j] + 0.5 * s_ * s_ * ud[j])
            .collect();
        let us: Vec<f64> = (0..11).map(|j| u[j] + s_ * ud[j]).collect();
        tree.energy::<f64, Spatial>(&qs, &us)
    };
    let de = (at(h) - at(-h)) / (2.0 * h);
    let power: f64 = tau.iter().zip(&u).map(|(t, v)| t * v).sum();
    close(power, de, 1e-6 * (1.0 + de.abs()), "τ·u vs dE/dt");
    // holding still, every joint moment is the gravity moment: −∂V/∂q
    let zero = vec![0.0; 11];
    tree.inverse_dynamics::<f64, Spatial>(&q, &zero, &zero, &[], &mut tau);
    for j in 0..11 {
        let (mut qp, mut qm) = (q.clone(), q.clone());
        qp[j] += h;
        qm[j] -= h;
        let dv = (tree.energy::<f64, Spatial>(&qp, &zero)
            - tree.energy::<f64, Spatial>(&qm, &zero))
            / (2.0 * h);
        close(tau[j], dv, 1e-6, &format!("gravity moment {j}"));
    }
}

/// Input-angle correction: from perturbed angles to a posture on the constraints (1e-9), and
/// a posture already on them does not move.
#[test]
fn input_angle_correction() {
    let s = shoulder();
    let mut measured = das3_equilibrium();
    for (j, d) in [(0, 3.0), (1, -2.0), (3, 4.0), (4, 2.5), (5, -3.0)] {
        measured[j] += f64::to_radians(d);
    }
    let c = s.correct_angles(&measured).unwrap();
    assert!(c.status.is_success(), "{:?}", c.status);
    for r in &c.residuals {
        assert!(r.abs() < 1e-9, "{:?}", c.residuals);
    }
    // the GH, elbow and forearm angles are not part of the chain: unchanged
    for j in 6..11 {
        close(c.angles[j], measured[j], 1e-9, "free angle");
    }
    // and it moved the girdle angles as little as it had to: less than the perturbation
    let moved: f64 = c.objective.sqrt().to_degrees();
    println!(
        "correction moved {moved:.3}° in {} iterations, residuals {:?}",
        c.iterations, c.residuals
    );
    assert!(moved > 0.1 && moved < 7.0, "{moved}");
    let again = s.correct_angles(&c.angles).unwrap();
    for (a, b) in again.angles.iter().zip(&c.angles) {
        close(*a, *b, 1e-8, "a corrected posture stays");
    }
}

fn broken_tables(name: &str, file: &str, edit: impl Fn(String) -> String) -> PathBuf {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("models");
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("shoulder-{name}"));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(d.join("das3")).unwrap();
    std::fs::copy(src.join("shoulder_das3.yaml"), d.join("shoulder_das3.yaml")).unwrap();
    for e in std::fs::read_dir(src.join("das3")).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), d.join("das3").join(e.file_name())).unwrap();
    }
    let f = d.join("das3").join(file);
    let text = std::fs::read_to_string(&f).unwrap();
    let new = edit(text.clone());
    assert_ne!(new, text, "the edit changed nothing");
    std::fs::write(&f, new).unwrap();
    d.join("shoulder_das3.yaml")
}

#[test]
fn malformed_tables_name_the_file_and_line() {
    let cases: Vec<(&str, &str, Box<dyn Fn(String) -> String>, &str, usize)> = vec![
        (
            "unknown-body",
            "muscle_path_points.csv",
            Box::new(|t: String| {
                t.replacen(
                    "trap_scap_1,2,insertion,scapula_r",
                    "trap_scap_1,2,insertion,scapula_x",
                    1,
                )
            }),
            "unknown body 'scapula_x'",
            3,
        ),
        (
            "unknown-wrap",
            "muscles.csv",
            Box::new(|t: String| t.replacen(",deltoid,sphere,", ",deltoidd,sphere,", 1)),
            "unknown wrap object 'deltoidd'",
            0,
        ),
        (
            "columns",
            "segments.csv",
            Box::new(|t: String| t.replacen("0.156,0.0983", "0.156,,0.0983", 1)),
            "row has 20 fields, the header 19",
            3,
        ),
        (
            "nan",
            "joints.csv",
            Box::new(|t: String| {
                t.replacen(
                    "sc1,revolute,thorax,clavicle_1,0.0014",
                    "sc1,revolute,thorax,clavicle_1,NaN",
                    1,
                )
            }),
            "column 'loc_x_in_parent_m': NaN is not finite",
            3,
        ),
    ];
    for (name, file, edit, msg, line) in cases {
        let f = broken_tables(name, file, edit);
        let e = load(&f, &Default::default()).unwrap_err();
        let text = e.to_string();
        println!("{text}");
        assert!(text.contains(msg), "{name}: {text}");
        assert!(e.file.ends_with(file), "{name}: {}", e.file.display());
        if line > 0 {
            assert_eq!(e.line, line, "{name}: {text}");
        } else {
            assert!(e.line > 1, "{name}: {text}");
        }
    }
}

#[test]
fn model_show_prints_and_writes_the_posture_report() {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join("shoulder-show");
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    let posture = d.join("posture.csv");
    std::fs::write(&posture, "coordinate,angle_deg\nGH_z,60\nEL_x,90\n").unwrap();
    let run = |args: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_ocp"))
            .args(args)
            .output()
            .unwrap()
    };
    let mf = common::shoulder_file();
    let out = d.join("out");
    let o = run(&[
        "model",
        "show",
        mf.to_str().unwrap(),
        "--posture",
        posture.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    close(
        j["posture_deg"]["GH_z"].as_f64().unwrap(),
        60.0,
        1e-9,
        "posture",
    );
    close(
        j["posture_deg"]["SC_y"].as_f64().unwrap(),
        -21.246,
        1e-9,
        "default angle",
    );
    // the same numbers as the library
    let s = shoulder();
    let q = s.read_posture(&posture).unwrap();
    close(
        j["closed_chain"]["ellipsoid_F_TS"].as_f64().unwrap(),
        s.chain_residuals(&q)[0],
        1e-12,
        "F(TS)",
    );
    let csv = std::fs::read_to_string(out.join("moment_arms.csv")).unwrap();
    assert_eq!(csv.lines().count(), 139);
    assert!(csv.starts_with("element,length_m,wrapped,arm_SC_y_mm"));
    assert!(csv.contains("\ndelt_scap11,") && csv.contains(",sphere/cylinder,"));
    assert!(std::fs::read_to_string(out.join("landmarks.csv"))
        .unwrap()
        .contains("\nGH,"));
    // a bad posture names its file and line, exit code 2
    std::fs::write(&posture, "coordinate,angle_deg\nGH_q,60\n").unwrap();
    let o = run(&[
        "model",
        "show",
        mf.to_str().unwrap(),
        "--posture",
        posture.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("posture.csv:2:1: unknown coordinate 'GH_q'"),
        "{err}"
    );
}

mod wrapping {
    use num_dual::Dual64;
    use ocp::biomech::wrap::{
        cylinder, cylinder_wrap, sphere, CylinderTangents, Quadrant, WrapAction,
    };
    const INF: f64 = f64::INFINITY;

    fn d(v: [f64; 3]) -> [Dual64; 3] {
        v.map(Dual64::from)
    }

    /// Straight through the centre of a unit sphere from 2 m away on both sides: two tangents
    /// of √3 and a great-circle arc of π − 2·acos(1/2) = π/3.
    #[test]
    fn sphere_and_cylinder_against_closed_forms() {
        let (l, w) = sphere(d([-2.0, 0.0, 0.0]), d([2.0, 0.0, 0.0]), 1.0, Quadrant::All);
        assert!(w.wraps());
        let want = 2.0 * 3f64.sqrt() + std::f64::consts::PI / 3.0;
        assert!((l.re - want).abs() < 1e-12, "{} vs {want}", l.re);
        // rotating the configuration does not change the length
        let (c, s) = (0.3f64.cos(), 0.3f64.sin());
        let rot = |v: [f64; 3]| [c * v[0] - s * v[2], v[1], s * v[0] + c * v[2]];
        let (l2, _) = sphere(
            d(rot([-2.0, 0.1, 0.0])),
            d(rot([2.0, -0.1, 0.0])),
            1.0,
            Quadrant::All,
        );
        let (l3, _) = sphere(d([-2.0, 0.1, 0.0]), d([2.0, -0.1, 0.0]), 1.0, Quadrant::All);
        assert!((l2.re - l3.re).abs() < 1e-12);
        // a helix: the same planar path with a rise of h, unrolled, as the shortest path;
        // OpenSim's tangent points (kept at P's and S's heights here, where the line meets
        // the axis) make it longer
        let h = 0.7;
        let (p, s) = (d([-2.0, 0.0, 0.0]), d([2.0, 0.0, h]));
        let (w, t) = cylinder_wrap(p, s, 1.0, INF, Quadrant::All, CylinderTangents::Shortest);
        assert!(w.wraps());
        let lc = t.unwrap().length(&p, &s);
        assert!((lc.re - (want * want + h * h).sqrt()).abs() < 1e-12);
        let (lo, w) = cylinder(p, s, 1.0, INF, Quadrant::All);
        assert!(w.wraps() && lo.re > lc.re, "{} vs {}", lo.re, lc.re);
        // a segment that misses stays straight
        let (ls, w) = sphere(d([-2.0, 1.5, 0.0]), d([2.0, 1.5, 0.0]), 1.0, Quadrant::All);
        assert!(!w.wraps() && (ls.re - 4.0).abs() < 1e-12);
        // quadrants: the short arc here passes y > 0; `y` allows it, and `-y` (both points on
        // the inactive side) forces the path round the other side, which is longer
        let (lup, w) = cylinder(
            d([-2.0, 0.2, 0.0]),
            d([2.0, 0.2, 0.0]),
            1.0,
            INF,
            Quadrant::parse("y").unwrap(),
        );
        assert!(w.wraps());
        let (ldown, w) = cylinder(
            d([-2.0, 0.2, 0.0]),
            d([2.0, 0.2, 0.0]),
            1.0,
            INF,
            Quadrant::parse("-y").unwrap(),
        );
        assert_eq!(w, WrapAction::Forced);
        assert!(ldown.re > lup.re + 0.3, "{} {}", ldown.re, lup.re);
        assert_eq!(Quadrant::parse("bad"), None);
    }

    /// Sliding S so that the segment goes from missing the sphere to crossing it: the length
    /// and its derivative are continuous where the path starts touching (C¹).
    #[test]
    fn length_and_derivative_are_continuous_at_first_contact() {
        // P = (−2, 1, 0), S = (2, y, 0): the segment touches the unit sphere at y = y*, found
        // by bisection on the wrap flag
        let len = |y: f64| {
            let s = [Dual64::from(2.0), Dual64::new(y, 1.0), Dual64::from(0.0)];
            sphere(d([-2.0, 1.0, 0.0]), s, 1.0, Quadrant::All)
        };
        let (lo, hi) = crate::common::bisect(-1.0, 1.0, |y| len(y).1.wraps()); // wraps at lo
        for delta in [1e-4, 1e-6] {
            let (a, b) = (len(lo - delta).0, len(hi + delta).0);
            assert!(
                (a.re - b.re).abs() < 3.0 * delta,
                "value jump {}",
                a.re - b.re
            );
            assert!(
                (a.eps - b.eps).abs() < 1e2 * delta.sqrt(),
                "slope jump {} at δ = {delta}",
                a.eps - b.eps
            );
        }
        // the same for the cylinder, with a rise
        let lenc = |y: f64| {
            let s = [Dual64::from(2.0), Dual64::new(y, 1.0), Dual64::from(0.5)];
            cylinder(d([-2.0, 1.0, 0.0]), s, 1.0, INF, Quadrant::All)
        };
        let (lo, hi) = crate::common::bisect(-1.0, 1.0, |y| lenc(y).1.wraps());
        let (a, b) = (lenc(lo - 1e-6).0, lenc(hi + 1e-6).0);
        assert!(
            (a.re - b.re).abs() < 3e-6 && (a.eps - b.eps).abs() < 0.1,
            "{a:?} {b:?}"
        );
        // derivatives from duals equal central differences on a wrapped path
        let y = -0.5;
        let (l, _) = len(y);
        let fd = (len(y + 1e-6).0.re - len(y - 1e-6).0.re) / 2e-6;
        assert!((l.eps - fd).abs() < 1e-7, "{} vs {fd}", l.eps);
    }
}

/// The rhythm gives the girdle for an abduction, the correction puts it on the closed chain;
/// the scapula rotates laterally as the arm rises (about 0.3–0.45°/°, VALIDATION.md §2).
#[test]
fn rhythm_then_correction_along_an_abduction() {
    let s = shoulder();
    let mut lateral = Vec::new();
    for elev in [0.0, 30.0, 60.0, 90.0] {
        let (raw, c) = s.rhythm_posture(0.0, elev, 0.0, 10.0, 10.0).unwrap();
        assert!(c.status.is_success());
        for r in &c.residuals {
            assert!(r.abs() < 1e-9, "{elev}: {:?}", c.residuals);
        }
        // the humerus keeps its humerothoracic elevation through the correction? It moves
        // with the scapula; the rhythm's own posture composes back exactly
        let k = s.kinematics(&raw);
        let h = s.body("humerus_r").unwrap();
        let y = k.rot[h][1][1]; // cos(elevation) of the humerus long axis against +Y
        close(
            y.acos().to_degrees(),
            elev,
            1e-6,
            "humerothoracic elevation of the rhythm posture",
        );
        let sc = s.body("scapula_r").unwrap();
        let kc = s.kinematics(&c.angles);
        // lateral (upward) rotation: the scapula's rotation about the thorax's Z axis
        let r = kc.rot[sc];
        lateral.push(r[1][0].atan2(r[0][0]).to_degrees());
    }
    let slope = (lateral[3] - lateral[0]) / 90.0;
    println!("scapular rotation about Z: {lateral:?}, slope {slope:.3}°/°");
    assert!(slope.abs() > 0.15 && slope.abs() < 0.6, "{slope}");
}
