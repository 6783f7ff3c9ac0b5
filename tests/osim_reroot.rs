//! OpenSim models re-rooted at a body (`model.root`), coordinates that follow others
//! (`model.follow`), the closed-form derivatives of muscle forces the solver uses, and the
//! deep squat with the full-body model.

use ocp::biomech::multibody::Spatial;
use ocp::biomech::osim::{load_osim, load_osim_rooted, reduce::Reduction, OsimModel};
use ocp::biomech::Model;
use std::path::{Path, PathBuf};

fn osim(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("models/osim/{name}.osim"))
}

/// A small deterministic generator (xorshift) of numbers in [lo, hi].
struct Rng(u64);

impl Rng {
    fn next(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        lo + (hi - lo) * (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// A posture within the coordinates' ranges (translations within ±0.2 m).
fn posture(m: &Model, rng: &mut Rng) -> Vec<f64> {
    m.coordinates
        .iter()
        .map(|c| {
            let lo = c.lower.unwrap_or(-1.0).max(-1.5);
            let hi = c.upper.unwrap_or(1.0).min(1.5);
            rng.next(lo, hi)
        })
        .collect()
}

fn value_of(m: &Model, q: &[f64], name: &str) -> Option<f64> {
    m.coordinates
        .iter()
        .position(|c| c.name == name)
        .map(|i| q[i])
}

/// Body `name`'s pose (rotation, origin) in the frame of body `root`.
fn relative_pose(o: &OsimModel, m: &Model, q: &[f64], name: &str, root: &str) -> [f64; 12] {
    let k = m
        .multibody
        .kinematics::<f64, Spatial>(q, &vec![0.0; q.len()]);
    let (b, r) = (
        o.skeleton.body(name).unwrap(),
        o.skeleton.body(root).unwrap(),
    );
    let (rb, rr) = (k.rot[b], k.rot[r]);
    let d: Vec<f64> = (0..3).map(|i| k.origin[b][i] - k.origin[r][i]).collect();
    let mut out = [0.0; 12];
    for i in 0..3 {
        for j in 0..3 {
            out[3 * i + j] = (0..3).map(|l| rr[l][i] * rb[l][j]).sum();
        }
        out[9 + i] = (0..3).map(|l| rr[l][i] * d[l]).sum();
    }
    out
}

#[test]
fn a_rerooted_model_moves_as_the_original_relative_to_its_new_root() {
    for (name, root) in [
        ("LaiUhlrich2022_scaled", "calcn_r"),
        ("gait10dof18musc", "calcn_l"),
        ("leg6dof9musc", "tibia_r"),
    ] {
        let orig = load_osim(&osim(name)).unwrap();
        let rooted = load_osim_rooted(&osim(name), Some(root)).unwrap();
        let (mo, mr) = (
            orig.to_model(&Default::default()),
            rooted.to_model(&Default::default()),
        );
        // the free joint's coordinates are gone, the rest kept in order
        let kept: Vec<&str> = mr.coordinates.iter().map(|c| c.name.as_str()).collect();
        let expected: Vec<&str> = mo
            .coordinates
            .iter()
            .map(|c| c.name.as_str())
            .filter(|n| !n.starts_with("pelvis_"))
            .collect();
        assert_eq!(kept, expected, "{name}");
        let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
        for _ in 0..5 {
            let qo = posture(&mo, &mut rng);
            let qr: Vec<f64> = mr
                .coordinates
                .iter()
                .map(|c| value_of(&mo, &qo, &c.name).unwrap())
                .collect();
            for (b, _) in &orig.skeleton.bodies {
                let (a, c) = (
                    relative_pose(&orig, &mo, &qo, b, root),
                    relative_pose(&rooted, &mr, &qr, b, root),
                );
                for (x, y) in a.iter().zip(&c) {
                    assert!((x - y).abs() < 1e-12, "{name} {b}: {a:?} vs {c:?}");
                }
            }
            // path lengths do not see where the tree is rooted
            let zo = vec![0.0; qo.len()];
            let zr = vec![0.0; qr.len()];
            for i in 0..mo.muscles.len() {
                let (lo, lr) = (
                    mo.muscle_path(&qo, &zo, i).length,
                    mr.muscle_path(&qr, &zr, i).length,
                );
                assert!(
                    (lo - lr).abs() < 1e-9,
                    "{name} {}: {lo} vs {lr}",
                    mo.muscles[i].name
                );
            }
        }
    }
}

#[test]
fn the_floor_holds_the_whole_weight_of_a_model_standing_on_its_foot() {
    let rooted = load_osim_rooted(&osim("LaiUhlrich2022_scaled"), Some("calcn_r")).unwrap();
    let m = rooted.to_model(&Default::default());
    let foot = rooted.skeleton.body("calcn_r").unwrap();
    assert_eq!(m.multibody.bodies[foot].parent, None);
    assert_eq!(m.multibody.bodies[foot].joint_name, "ground_calcn_r");
    let mass: f64 = m.multibody.bodies.iter().map(|b| b.mass).sum();
    let g = m.multibody.gravity;
    let mut rng = Rng(7);
    for _ in 0..3 {
        let q = posture(&m, &mut rng);
        let z = vec![0.0; q.len()];
        // at rest the joint actuators hold the posture; the floor carries m g
        let r = m.joint_reactions_at(&q, &z, &z, &vec![0.0; m.muscles.len()]);
        for i in 0..3 {
            assert!(
                (r[foot][i] + mass * g[i]).abs() < 1e-9 * mass,
                "{:?} vs m g = {mass} × {g:?}",
                r[foot]
            );
        }
    }
}

#[test]
fn a_follower_coordinate_moves_with_its_leader() {
    let rooted = load_osim_rooted(&osim("LaiUhlrich2022_scaled"), Some("calcn_r")).unwrap();
    let base = Reduction {
        sagittal: true,
        lock: vec![("lumbar_extension".into(), 0.0)],
        ..Default::default()
    };
    let follow = Reduction {
        follow: vec![
            ("hip_flexion_l".into(), "hip_flexion_r".into()),
            ("knee_angle_l".into(), "knee_angle_r".into()),
        ],
        ..base.clone()
    };
    let free = rooted.reduced(&base).unwrap().to_model(&Default::default());
    let tied = rooted
        .reduced(&follow)
        .unwrap()
        .to_model(&Default::default());
    let names =
        |m: &Model| -> Vec<String> { m.coordinates.iter().map(|c| c.name.clone()).collect() };
    assert!(names(&free).contains(&"knee_angle_l".to_string()));
    assert!(!names(&tied).contains(&"knee_angle_l".to_string()));
    assert!(!names(&tied).contains(&"hip_flexion_l".to_string()));
    let mut rng = Rng(11);
    for _ in 0..4 {
        let qt = posture(&tied, &mut rng);
        let qf: Vec<f64> = free
            .coordinates
            .iter()
            .map(|c| {
                let leader = match c.name.as_str() {
                    "hip_flexion_l" => "hip_flexion_r",
                    "knee_angle_l" => "knee_angle_r",
                    n => n,
                };
                value_of(&tied, &qt, leader).unwrap()
            })
            .collect();
        // the left knee's muscles (over the walker knee's coupled patella) see the right knee
        for (i, mu) in free.muscles.iter().enumerate() {
            let j = tied.muscles.iter().position(|x| x.name == mu.name).unwrap();
            let lf = free.muscle_path(&qf, &vec![0.0; qf.len()], i).length;
            let lt = tied.muscle_path(&qt, &vec![0.0; qt.len()], j).length;
            assert!((lf - lt).abs() < 1e-9, "{}: {lf} vs {lt}", mu.name);
        }
    }
    // errors name what is wrong
    let bad = |f: &str, l: &str| {
        rooted
            .reduced(&Reduction {
                follow: vec![(f.into(), l.into())],
                ..Default::default()
            })
            .unwrap_err()
    };
    assert!(bad("knee_angle_l", "knee_angle_rr").contains("did you mean `knee_angle_r`"));
    assert!(bad("knee_angle_l_beta", "knee_angle_r").contains("already follows knee_angle_l"));
    assert!(bad("knee_angle_l", "knee_angle_l").contains("itself"));
}

/// The solver's closed-form derivatives of every muscle's generalised force against
/// second-order dual numbers over all its inputs (q, u, a: NS = 2n + 1 of them).
fn check_muscle_force_derivatives<const NS: usize>(m: &Model, rng: &mut Rng, label: &str) {
    use num_dual::Dual2SVec64;
    let n = m.ndof();
    assert_eq!(2 * n + 1, NS);
    // one workspace for all the muscles: its buffers, kept from one muscle to the next, must
    // not leak into the next muscle's numbers
    let mut ws = ocp::biomech::Workspace::default();
    for i in 0..m.muscles.len() {
        let q = posture(m, rng);
        let u: Vec<f64> = (0..n).map(|_| rng.next(-2.0, 2.0)).collect();
        let a = rng.next(0.05, 1.0);
        let nu: Vec<f64> = (0..n).map(|_| rng.next(-1.0, 1.0)).collect();
        let (value, jac) = m
            .muscle_force_jacobian(&mut ws, &q, &u, a, i)
            .expect("closed form");
        let hess = m
            .muscle_force_hessian(&mut ws, (&q, &u, a), i, &nu)
            .expect("closed form");
        let x: Vec<f64> = q.iter().chain(&u).copied().chain([a]).collect();
        let z: Vec<Dual2SVec64<NS>> = x
            .iter()
            .enumerate()
            .map(|(k, &v)| Dual2SVec64::<NS>::from_re(v).derivative(k))
            .collect();
        let mut out = vec![Dual2SVec64::<NS>::from_re(0.0); n];
        m.muscle_generalized_force(&z[..n], &z[n..2 * n], z[2 * n], i, &mut out);
        let scale = 1.0 + out.iter().map(|o| o.re.abs()).fold(0.0, f64::max);
        let mut h = vec![0.0; NS * NS];
        let name = &m.muscles[i].name;
        for (j, o) in out.iter().enumerate() {
            assert!((o.re - value[j]).abs() < 1e-12 * scale, "{label} {name}");
            let g = o.v1.unwrap_generic(nalgebra::U1, nalgebra::Const::<NS>);
            for s in 0..NS {
                let (d, c) = (g[s], jac[j * NS + s]);
                assert!(
                    (d - c).abs() < 1e-9 * scale,
                    "{label} {name} dQ_{j}/dx_{s}: {c} vs duals {d}"
                );
            }
            let v2 =
                o.v2.unwrap_generic(nalgebra::Const::<NS>, nalgebra::Const::<NS>);
            for s in 0..NS * NS {
                h[s] += nu[j] * v2[(s / NS, s % NS)];
            }
        }
        for s in 0..NS * NS {
            assert!(
                (h[s] - hess[s]).abs() < 1e-8 * scale,
                "{label} {name} Hessian ({}, {}): {} vs duals {}",
                s / NS,
                s % NS,
                hess[s],
                h[s]
            );
        }
    }
}

#[test]
fn closed_form_muscle_force_derivatives_equal_dual_numbers() {
    let mut rng = Rng(3);
    // the squat (planar), Moco's squat-to-stand (wrap cylinders, a coupled patella), and the
    // full-body model on its foot (the walker knee's coupled translations)
    let squat = ocp::biomech::load_model(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("models/squat2d.yaml"),
        &Default::default(),
    )
    .unwrap();
    check_muscle_force_derivatives::<5>(&squat, &mut rng, "squat2d");
    let s2s = load_osim(&osim("squatToStand_3dof9musc")).unwrap();
    check_muscle_force_derivatives::<7>(
        &s2s.to_model(&Default::default()),
        &mut rng,
        "squatToStand",
    );
    let lai = load_osim_rooted(&osim("LaiUhlrich2022_scaled"), Some("calcn_r"))
        .unwrap()
        .reduced(&Reduction {
            sagittal: true,
            lock: [
                "lumbar_extension",
                "arm_flex_r",
                "arm_flex_l",
                "elbow_flex_r",
                "elbow_flex_l",
            ]
            .map(|c| (c.to_string(), 0.0))
            .to_vec(),
            muscles: Some(vec!["*_r".into()]),
            follow: ["hip_flexion", "knee_angle", "ankle_angle"]
                .map(|c| (format!("{c}_l"), format!("{c}_r")))
                .to_vec(),
        })
        .unwrap()
        .to_model(&Default::default());
    check_muscle_force_derivatives::<7>(&lai, &mut rng, "Lai");
}

#[test]
fn the_squat_tracked_with_the_full_body_model_on_its_foot_solves() {
    // problems/squat_deep_tracking.yaml on the squat's descent (to the bottom, where the
    // recording is at rest again), on a coarse mesh
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("osim_reroot_squat");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(root.join("problems/squat_deep_tracking.yaml"))
        .unwrap()
        .replace("window: [1.63, 3.08]", "window: [1.63, 2.46]")
        .replace("../", &format!("{}/", root.display()));
    assert!(text.contains("window: [1.63, 2.46]"));
    std::fs::write(dir.join("p.yaml"), text).unwrap();
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_ocp"))
        .env_remove("OCP_LOG")
        .args([
            "solve",
            "-q",
            "--intervals",
            "4",
            "--tolerance",
            "1e-4",
            // 4 intervals for a test's speed: re-integrated, its first interval departs by
            // 0.67 (relative), so the accuracy check would rightly say `inaccurate`
            "--accuracy",
            "inf",
            "-o",
        ])
        .arg(dir.join("out"))
        .arg(dir.join("p.yaml"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("out/summary.json")).unwrap())
            .unwrap();
    assert_eq!(s["status"], "solved", "{s}");
    let tracked: Vec<(&str, f64)> = s["tracking"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| (t["variable"].as_str().unwrap(), t["rms"].as_f64().unwrap()))
        .collect();
    assert_eq!(tracked.len(), 3, "{tracked:?}");
    for (v, rms) in &tracked {
        assert!(*rms < 5.0, "{v}: {rms}° RMS");
    }
}
