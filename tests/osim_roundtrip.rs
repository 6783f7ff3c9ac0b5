//! `ocp model import X.osim -o X.yaml`: the OpenSim model written in the 3-D form of our model
//! file (`biomech::spatial_file`) loads back to the same model — the same tree (`==`), bit for
//! bit the same muscle lengths, moment arms and dynamics at random states — through the library
//! and through the command line (`ocp model show`, a problem's `model: {file: X.yaml}`); a
//! malformed 3-D file gives a located error.

mod common;

use common::OSIM_MODELS;
use ocp::biomech::osim::{load_osim, OsimModel};
use ocp::biomech::{load, load_model_str, AnyModel, Model, ModelSettings};
use std::path::{Path, PathBuf};
use std::process::Command;

fn osim_file(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("models/osim/{name}.osim"))
}

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("ocp-roundtrip-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The model of an OpenSim file and its model file text.
fn import(name: &str) -> (OsimModel, Model, String) {
    let o = load_osim(&osim_file(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
    let (m, text) = o
        .model_file(&format!("test import of {name}"))
        .unwrap_or_else(|e| panic!("{name}: {e}"));
    (o, m, text)
}

/// A small deterministic generator (xorshift64*), uniform in [0, 1).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Random states (q within the coordinates' bounds, u in ±2).
fn states(m: &Model, n: usize, seed: u64) -> Vec<(Vec<f64>, Vec<f64>)> {
    let mut r = Rng(seed);
    (0..n)
        .map(|_| {
            let q = m
                .coordinates
                .iter()
                .map(|c| {
                    let (lo, hi) = (c.lower.unwrap_or(-1.0), c.upper.unwrap_or(1.0));
                    lo + (hi - lo) * r.next()
                })
                .collect();
            let u = m.coordinates.iter().map(|_| 4.0 * r.next() - 2.0).collect();
            (q, u)
        })
        .collect()
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn every_shared_model_loads_back_from_its_model_file_bit_for_bit() {
    let dir = temp_dir("lib");
    for name in OSIM_MODELS {
        let (o, m, text) = import(name);
        let file = dir.join(format!("{name}.yaml"));
        std::fs::write(&file, &text).unwrap();
        let back = match load(&file, &ModelSettings::default()) {
            Ok(AnyModel::Musculoskeletal(b)) => b,
            Ok(AnyModel::Shoulder(_)) => panic!("{name}: loaded as a tables model"),
            Err(e) => panic!("{name}: {e}"),
        };
        assert!(back.multibody == m.multibody, "{name}: the tree differs");
        assert!(back == m, "{name}: the model differs");
        assert_eq!(back.is_planar(), m.is_planar(), "{name}");
        assert!(!m.muscles.is_empty(), "{name}: no muscles");
        // written again, the same text
        let names: Vec<String> = o
            .skeleton
            .coordinates
            .iter()
            .map(|c| c.name.clone())
            .collect();
        let header = format!("test import of {name}");
        let again = ocp::biomech::spatial_file::to_yaml(&back, Some(&names), &header).unwrap();
        assert!(again == text, "{name}: written again, the text differs");
        // what the solver computes, bit for bit
        let n = m.ndof();
        for (q, u) in states(&m, 2, 0x9e37_79b9 ^ n as u64) {
            let (pa, pb) = (m.muscle_paths(&q, &u), back.muscle_paths(&q, &u));
            for (i, (a, b)) in pa.iter().zip(&pb).enumerate() {
                let mu = &m.muscles[i].name;
                assert_eq!(a.length.to_bits(), b.length.to_bits(), "{name} {mu} length");
                assert_eq!(a.velocity.to_bits(), b.velocity.to_bits(), "{name} {mu}");
                assert_eq!(
                    bits(&a.moment_arms),
                    bits(&b.moment_arms),
                    "{name} {mu} arms"
                );
                assert!(a.length.is_finite() && a.length > 0.0, "{name} {mu}");
            }
            assert_eq!(
                bits(&m.mass_matrix(&q)),
                bits(&back.mass_matrix(&q)),
                "{name}"
            );
            let udot: Vec<f64> = u.iter().map(|v| 0.5 * v).collect();
            let (mut ta, mut tb) = (vec![0.0; n], vec![0.0; n]);
            m.inverse_dynamics(&q, &u, &udot, &mut ta);
            back.inverse_dynamics(&q, &u, &udot, &mut tb);
            assert_eq!(bits(&ta), bits(&tb), "{name} inverse dynamics");
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn settings_act_on_a_model_file_as_on_the_osim_file() {
    // a problem's `model:` settings on the imported file give the model they give on the .osim
    let settings = ModelSettings {
        mass_scale: Some(1.25),
        max_isometric_force_scale: Some(2.0),
        passive_muscle_forces: Some(false),
        active_force_width_scale: Some(1.5),
        fiber_damping: Some(0.01),
        ..Default::default()
    };
    let dir = temp_dir("settings");
    let (_, _, text) = import("squatToStand_3dof9musc");
    let file = dir.join("sts.yaml");
    std::fs::write(&file, &text).unwrap();
    let from_osim = load(&osim_file("squatToStand_3dof9musc"), &settings).unwrap();
    let from_yaml = load(&file, &settings).unwrap();
    match (from_osim, from_yaml) {
        (AnyModel::Musculoskeletal(a), AnyModel::Musculoskeletal(b)) => {
            assert!(a == b);
            assert_eq!(a.muscles[0].params.fiber_damping, 0.01);
            assert!(!a.muscles[0].params.passive_fiber_force);
        }
        _ => panic!("musculoskeletal models expected"),
    }
    std::fs::remove_dir_all(&dir).ok();
}

fn ocp() -> Command {
    Command::new(env!("CARGO_BIN_EXE_ocp"))
}

#[test]
fn the_command_line_imports_and_shows_the_model_file() {
    let dir = temp_dir("cli");
    let out = dir.join("sub/arm26.yaml");
    let r = ocp()
        .args(["model", "import"])
        .arg(osim_file("arm26"))
        .arg("-o")
        .arg(&out)
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let stdout = String::from_utf8_lossy(&r.stdout);
    assert!(
        stdout.contains(&format!("wrote {}", out.display())),
        "{stdout}"
    );
    assert!(stdout.contains("6 muscles"), "{stdout}");
    let text = std::fs::read_to_string(&out).unwrap();
    let first = text.lines().next().unwrap();
    assert!(
        first.starts_with("# ") && first.contains("arm26.osim"),
        "{first}"
    );
    // no temporary file left next to it
    let names: Vec<_> = std::fs::read_dir(out.parent().unwrap()).unwrap().collect();
    assert_eq!(names.len(), 1);
    let (_, m, _) = import("arm26");
    let back = load_model_str(&text, &out, &ModelSettings::default()).unwrap();
    assert!(back == m);
    // `ocp model show` reads it: the lengths and moment arms at q = 0
    let r = ocp().args(["model", "show"]).arg(&out).output().unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let shown: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    let q = vec![0.0; m.ndof()];
    let paths = m.muscle_paths(&q, &q);
    let muscles = shown["muscles"].as_array().unwrap();
    assert_eq!(muscles.len(), m.muscles.len());
    for (s, p) in muscles.iter().zip(&paths) {
        assert_eq!(s["length_m"].as_f64().unwrap(), p.length);
        let arm = s["moment_arms_m"]["r_elbow_flex"].as_f64().unwrap();
        assert_eq!(arm, p.moment_arms[1]);
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_reduced_import_is_the_reduced_model_and_a_problem_runs_on_it() {
    let dir = temp_dir("reduced");
    let out = dir.join("lai_sagittal.yaml");
    let r = ocp()
        .args(["model", "import"])
        .arg(osim_file("LaiUhlrich2022_scaled"))
        .args(["-o"])
        .arg(&out)
        .args([
            "--sagittal",
            "--lock",
            "lumbar_extension=0",
            "--muscles",
            "*_r",
        ])
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(
        text.lines().nth(1).unwrap().contains("--sagittal"),
        "{text:.300}"
    );
    let o = load_osim(&osim_file("LaiUhlrich2022_scaled")).unwrap();
    let reduction = ocp::biomech::osim::reduce::Reduction {
        lock: vec![("lumbar_extension".into(), 0.0)],
        sagittal: true,
        muscles: Some(vec!["*_r".into()]),
        ..Default::default()
    };
    let reduced = o.reduced(&reduction).unwrap().to_model(&Default::default());
    let back = load_model_str(&text, &out, &ModelSettings::default()).unwrap();
    assert!(back == reduced);
    assert!(back.muscles.iter().all(|m| m.name.ends_with("_r")));
    // a problem on the file: `ocp check` sees the same problem as on the .osim
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let problem = std::fs::read_to_string(root.join("problems/squat_to_stand.yaml")).unwrap();
    let sts = dir.join("sts.yaml");
    let r = ocp()
        .args(["--quiet", "model", "import"])
        .arg(osim_file("squatToStand_3dof9musc"))
        .arg("-o")
        .arg(&sts)
        .output()
        .unwrap();
    assert!(r.status.success() && r.stdout.is_empty());
    let on_yaml = dir.join("problem.yaml");
    let from = "../models/osim/squatToStand_3dof9musc.osim";
    assert!(problem.contains(from));
    std::fs::write(&on_yaml, problem.replace(from, "sts.yaml")).unwrap();
    let check = |p: &Path| {
        let r = ocp().args(["check", "--json"]).arg(p).output().unwrap();
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
        serde_json::from_slice::<serde_json::Value>(&r.stdout).unwrap()
    };
    assert_eq!(
        check(&on_yaml),
        check(&root.join("problems/squat_to_stand.yaml"))
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// The 1-based line of byte `i` of `text`.
fn line_of(text: &str, i: usize) -> usize {
    text[..i].matches('\n').count() + 1
}

/// The arm26 model file with `from` replaced by `to` (once): the error loading it.
fn malformed(text: &str, from: &str, to: &str) -> (ocp::io::SpecError, usize) {
    let i = text
        .find(from)
        .unwrap_or_else(|| panic!("{from} not in the file"));
    let line = line_of(text, i);
    let bad = text.replacen(from, to, 1);
    let e = load_model_str(&bad, Path::new("bad.yaml"), &ModelSettings::default())
        .expect_err("a malformed model file loads");
    (e, line)
}

#[test]
fn a_malformed_model_file_gives_a_located_error() {
    let (_, _, text) = import("arm26");
    let cases = [
        // unknown field
        (
            "    location: [0.0, 0.8, 0.0]\n",
            "    colour: red\n    location: [0.0, 0.8, 0.0]\n",
            "bodies[0]",
            "unknown field `colour`",
        ),
        // a 2-D point in the 3-D form
        (
            "location: [0.0, 0.8, 0.0]",
            "location: [0.0, 0.8]",
            "bodies[0].location",
            "length 2",
        ),
        ("dimensions: 3", "dimensions: 2", "dimensions", "must be 3"),
        (
            "axis: [-0.058898019716436364,",
            "axis: [-0.5,",
            "bodies[1].joint.axis",
            "unit vector",
        ),
        (
            "body: r_ulna_radius_hand, location: [-0.0219",
            "body: r_ulna_radius_hnd, location: [-0.0219",
            "muscles[0].path[4].body",
            "did you mean `r_ulna_radius_hand`",
        ),
        (
            "{object: TRI, range: [-1, -1], method: hybrid}",
            "{object: TRI, range: [-1, -1], method: sideways}",
            "muscles[0].wraps[0].method",
            "unknown variant `sideways`",
        ),
        (
            "    cylinder: {radius: 0.003, length: 0.03}\n",
            "    cylinder: {radius: 0.003, length: 0.03}\n    sphere: {radius: 0.1}\n",
            "wrap_objects[0]",
            "exactly one of cylinder, sphere, ellipsoid",
        ),
        (
            "      coordinate: r_elbow_flex\n      axis",
            "      coordinate: r_elbow_flex\n      rotation: [[1, 0, 0], [0, 1, 0], [0, 0, 1]]\n      axis",
            "bodies[3].joint.rotation",
            "has no `rotation`",
        ),
    ];
    for (from, to, path, msg) in cases {
        let (e, line) = malformed(&text, from, to);
        assert_eq!(e.path, path, "{e}");
        assert!(e.message.contains(msg), "{e}");
        // the line of the field or of the item that holds it
        assert!(
            e.line >= line.saturating_sub(8) && e.line <= line + 1,
            "{e}: expected near line {line}"
        );
        assert_eq!(e.file, Path::new("bad.yaml"));
    }
    // exactly at the field for a value error
    let (e, line) = malformed(&text, "location: [0.0, 0.8, 0.0]", "location: [0.0, 0.8]");
    assert_eq!(e.line, line, "{e}");
    // a bad function: two kinds in one
    let spline = "{spline: {x: [0.0, 1.0], y: [0.0, 2.0]}, constant: 1.0}";
    let with_function = text.replacen(
        "{name: r_elbow_flex, follows: r_elbow_flex, range",
        &format!("{{name: r_elbow_flex, follows: r_elbow_flex, function: {spline}, range"),
        1,
    );
    let e = load_model_str(&with_function, Path::new("f.yaml"), &Default::default()).unwrap_err();
    assert_eq!(e.path, "path_coordinates[1].function", "{e}");
    assert!(e.message.contains("exactly one of"), "{e}");
}

#[test]
fn the_command_line_reports_a_malformed_model_file_without_a_panic() {
    let dir = temp_dir("bad");
    let (_, _, text) = import("arm26");
    let bad = dir.join("bad.yaml");
    std::fs::write(&bad, text.replacen("mass: 1.864572", "mass: [1.864572]", 1)).unwrap();
    let line = line_of(&text, text.find("mass: 1.864572").unwrap());
    let r = ocp().args(["model", "show"]).arg(&bad).output().unwrap();
    let stderr = String::from_utf8_lossy(&r.stderr);
    assert!(!r.status.success());
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(stderr.contains(&format!("bad.yaml:{line}:")), "{stderr}");
    assert!(stderr.contains("bodies[2].mass"), "{stderr}");
    // import refuses what is not an OpenSim model
    let r = ocp()
        .args(["model", "import"])
        .arg(&bad)
        .arg("-o")
        .arg(dir.join("x.yaml"))
        .output()
        .unwrap();
    assert!(!r.status.success());
    assert!(String::from_utf8_lossy(&r.stderr).contains(".osim"));
    assert!(!dir.join("x.yaml").exists());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn every_kind_of_part_round_trips() {
    // what the six models do not use: linear and piecewise-linear joint motions, constant and
    // polynomial couplers, speed bounds, a fixed rotation, moving points on several
    // coordinates in a rotated frame, the other wrap methods, a sphere, an inactive object, a
    // negative quadrant, the muscle settings, unnamed path coordinates
    use ocp::biomech::function::Function;
    use ocp::biomech::geometry::{PathCoordinate, PointKind, Transform, WrapShape};
    use ocp::biomech::multibody::{Joint, Motion};
    use ocp::biomech::muscle::Activation;
    use ocp::biomech::wrap::{PlaneMethod, Quadrant};
    use std::sync::Arc;
    let (_, m, _) = import("arm26");
    let mut mb = m.multibody.clone();
    mb.gravity = [0.1, -9.8, 0.2];
    let rot = Transform::from_xyz([0.0; 3], [0.1, -0.2, 0.3]).r;
    mb.bodies[0].joint = Joint::Fixed { rotation: rot };
    let set_motion = |j: &mut Joint, motion: Motion| match j {
        Joint::Revolute { motion: m, .. } => *m = motion,
        _ => panic!("a revolute joint expected"),
    };
    set_motion(
        &mut mb.bodies[1].joint,
        Motion::Linear {
            scale: -1.0,
            offset: 0.1,
        },
    );
    let pl = Function::PiecewiseLinear {
        x: vec![0.0, 1.0, 2.5],
        y: vec![0.0, 0.9, 2.6],
    };
    set_motion(
        &mut mb.bodies[3].joint,
        Motion::Function(Arc::new(pl.clone())),
    );
    let mut coords = m.coordinates.clone();
    coords[1].speed_lower = Some(-5.0);
    coords[0].upper = None;
    let mut pcs = m.path_coordinates.clone();
    pcs.push(PathCoordinate {
        solved: 1,
        function: Some(Function::Multiplier {
            scale: 0.5,
            inner: Box::new(Function::Polynomial(vec![0.1, -0.3, 1.0, 0.0])),
        }),
        range: [-1.0, 2.0],
    });
    pcs.push(PathCoordinate {
        solved: 0,
        function: Some(Function::Constant(0.2)),
        range: [f64::NEG_INFINITY, f64::INFINITY],
    });
    let mut muscles = m.muscles.clone();
    let p = &mut muscles[0].path[1];
    p.kind = PointKind::Moving(Box::new([
        Some((2, pl.clone())),
        None,
        Some((3, Function::Constant(-0.01))),
    ]));
    p.frame.pose = Transform::from_xyz([0.01, 0.02, -0.03], [0.3, 0.2, 0.1]);
    muscles[1].path[2].kind = PointKind::Conditional {
        coordinate: 2,
        range: [-1.0, 1.0],
    };
    muscles[0].wraps[0].method = PlaneMethod::Midpoint;
    muscles[0].wraps[1].method = PlaneMethod::Axial;
    muscles[0].wraps[1].range = [2, 4];
    let mp = &mut muscles[2].params;
    mp.passive_fiber_force = false;
    mp.fiber_damping = 0.05;
    mp.active_force_width_scale = 1.3;
    let mut wraps = m.wrap_objects.clone();
    wraps[0].active = false;
    wraps[1].quadrant = Quadrant::Side {
        axis: 2,
        sign: -1.0,
    };
    wraps[2].shape = WrapShape::Sphere { radius: 0.02 };
    let act = Activation {
        tau_a: 0.011,
        tau_d: 0.047,
        b: 0.2,
    };
    let model = Model::new("every part".into(), mb, coords, muscles, act, wraps, pcs);
    let text =
        ocp::biomech::spatial_file::to_yaml(&model, None, "every part\n\nof a model").unwrap();
    assert!(text.starts_with("# every part\n#\n# of a model\ndimensions: 3\n"));
    assert!(
        text.contains("path_coordinate_3"),
        "unnamed path coordinates are numbered"
    );
    let back = load_model_str(&text, Path::new("parts.yaml"), &Default::default())
        .unwrap_or_else(|e| panic!("{e}\n{text}"));
    assert!(back == model, "{text}");
    let q = [0.3f64, 1.1];
    let (a, b) = (model.muscle_paths(&q, &q), back.muscle_paths(&q, &q));
    for (a, b) in a.iter().zip(&b) {
        assert_eq!(a.length.to_bits(), b.length.to_bits());
        assert_eq!(bits(&a.moment_arms), bits(&b.moment_arms));
    }
}

#[test]
fn a_model_file_in_the_flow_style_loads_too() {
    // JSON is YAML whose top-level keys the line scan for `dimensions:` does not see
    let (_, m, text) = import("leg6dof9musc");
    let v: serde_json::Value = serde_yaml::from_str(&text).unwrap();
    let json = serde_json::to_string(&v).unwrap();
    assert!(!json.contains('\n'));
    let dir = temp_dir("flow");
    let file = dir.join("leg.json");
    std::fs::write(&file, &json).unwrap();
    match load(&file, &ModelSettings::default()).unwrap() {
        AnyModel::Musculoskeletal(b) => assert!(b == m),
        AnyModel::Shoulder(_) => panic!("not a tables model"),
    }
    std::fs::remove_dir_all(&dir).ok();
}
