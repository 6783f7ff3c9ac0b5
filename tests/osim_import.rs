//! The `.osim` import against OpenSim 4.6's own numbers (tests/osim_reference, written by
//! scripts/osim_reference.py): body poses, the mass matrix and inverse dynamics at ten random
//! states of each of the six models in models/osim, and the path lengths of muscles without
//! wrap objects.

mod common;

use ocp::biomech::multibody::{Multibody, Spatial};
use ocp::biomech::osim::OsimModel;
use serde_json::Value;
use std::path::Path;

use common::{floats, OSIM_MODELS as MODELS};

fn load(name: &str) -> (OsimModel, Value) {
    common::osim_and_reference(name)
}

/// Our coordinate index of each of OpenSim's coordinates (by name).
fn coordinate_map(m: &OsimModel, r: &Value) -> Vec<usize> {
    r["coordinates"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            let n = c["name"].as_str().unwrap();
            m.skeleton
                .coordinates
                .iter()
                .position(|k| k.name == n)
                .unwrap_or_else(|| panic!("coordinate {n} missing"))
        })
        .collect()
}

fn state_vectors(m: &OsimModel, r: &Value, s: &Value) -> [Vec<f64>; 3] {
    let map = coordinate_map(m, r);
    let n = m.skeleton.coordinates.len();
    ["q", "u", "udot"].map(|k| {
        let v = floats(&s[k]);
        let mut out = vec![0.0; n];
        for (i, &c) in map.iter().enumerate() {
            out[c] = v[i];
        }
        out
    })
}

#[test]
fn coordinates_are_read_in_opensims_order() {
    for name in MODELS {
        let (m, r) = load(name);
        let map = coordinate_map(&m, &r);
        assert_eq!(map, (0..map.len()).collect::<Vec<_>>(), "{name}");
        for (c, rc) in m
            .skeleton
            .coordinates
            .iter()
            .zip(r["coordinates"].as_array().unwrap())
        {
            let range = floats(&rc["range"]);
            assert_eq!(c.range.to_vec(), range, "{name} {}", c.name);
            let mt = rc["motion_type"].as_str().unwrap();
            assert_eq!(c.motion_type.name(), mt, "{name} {}", c.name);
        }
    }
}

#[test]
fn body_poses_match_opensim() {
    for name in MODELS {
        let (m, r) = load(name);
        let mb = &m.skeleton.multibody;
        let mut worst: f64 = 0.0;
        for s in r["states"].as_array().unwrap() {
            let [q, u, _] = state_vectors(&m, &r, s);
            let k = mb.kinematics::<f64, Spatial>(&q, &u);
            for (body, pose) in s["body_origin_in_ground_and_R"].as_object().unwrap() {
                let b = m
                    .skeleton
                    .body(body)
                    .unwrap_or_else(|| panic!("{name}: {body}"));
                let o = floats(&pose["origin"]);
                for i in 0..3 {
                    worst = worst.max((k.origin[b][i] - o[i]).abs());
                    let row = floats(&pose["R"][i]);
                    for (ours, theirs) in k.rot[b][i].iter().zip(&row) {
                        worst = worst.max((ours - theirs).abs());
                    }
                }
            }
        }
        assert!(worst < 1e-9, "{name}: body poses off by {worst:e}");
    }
}

/// max |a − b| / max(1, max |b|).
fn relative(a: &[f64], b: &[f64]) -> f64 {
    let scale = b.iter().fold(1.0_f64, |m, x| m.max(x.abs()));
    a.iter()
        .zip(b)
        .fold(0.0_f64, |m, (x, y)| m.max((x - y).abs()))
        / scale
}

/// Our indices of the coordinates named in the reference's list `key`.
fn indices(m: &OsimModel, r: &Value, key: &str) -> Vec<usize> {
    r[key]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            let c = c.as_str().unwrap();
            m.skeleton
                .coordinates
                .iter()
                .position(|k| k.name == c)
                .unwrap()
        })
        .collect()
}

fn mass_matrix_in_mobility_order(m: &OsimModel, mb: &Multibody, q: &[f64], r: &Value) -> Vec<f64> {
    let ours = mb.mass_matrix::<f64, Spatial>(q);
    let n = mb.ndof;
    let mob = indices(m, r, "mobility_to_coordinate");
    let mut out = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            out[i * n + j] = ours[mob[i] * n + mob[j]];
        }
    }
    out
}

/// Simbody's function-based mobilizer (OpenSim's CustomJoint) differentiates its angular
/// velocity Σ W_i θ̇_i as if rotation i moved with mobility i alone (`buildHdot` in
/// Simbody's MobilizedBodyImpl.h: Ẇ's columns from V1 = H·(u₀, 0, …), V2 = H·(u₀, u₁, 0)).
/// On a joint whose three rotations all follow one coordinate (the walker knee of
/// LaiUhlrich2022/Rajagopal) that adds a spurious angular acceleration Δα = θ̇₂θ̇₃ (W₃ × W₂) of
/// the joint's child about its origin. The generalised force of the child subtree's inertial
/// wrench under Δα: what OpenSim's inverse dynamics adds to the exact one.
fn simbody_hdot_term(mb: &Multibody, q: &[f64], u: &[f64]) -> Vec<f64> {
    use ocp::biomech::multibody::Joint;
    let k = mb.kinematics::<f64, Spatial>(q, u);
    let world = |b: usize, a: [f64; 3]| -> [f64; 3] {
        let r = mb.bodies[b].parent.map(|p| k.rot[p]).unwrap();
        [0, 1, 2].map(|i| r[i][0] * a[0] + r[i][1] * a[1] + r[i][2] * a[2])
    };
    let cross = |a: [f64; 3], b: [f64; 3]| {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    };
    let mut external = Vec::new();
    let names: Vec<&str> = mb.bodies.iter().map(|b| b.joint_name.as_str()).collect();
    for joint in names
        .iter()
        .copied()
        .collect::<std::collections::BTreeSet<_>>()
    {
        let turns: Vec<usize> = (0..mb.bodies.len())
            .filter(|&b| names[b] == joint && matches!(mb.bodies[b].joint, Joint::Revolute { .. }))
            .collect();
        if turns.len() != 3 {
            continue;
        }
        let rate = |b: usize| match &mb.bodies[b].joint {
            Joint::Revolute {
                coordinate, axis, ..
            } => {
                let w = world(b, *axis);
                (w, k.slope[b][0] * u[*coordinate], *coordinate)
            }
            _ => unreachable!(),
        };
        let (_, _, c1) = rate(turns[0]);
        let (w2, t2, c2) = rate(turns[1]);
        let (w3, t3, c3) = rate(turns[2]);
        if !(c1 == c2 && c2 == c3) {
            continue; // one mobility per rotation: Simbody's derivative is exact
        }
        let x = cross(w3, w2);
        let dalpha = x.map(|v| v * t2 * t3);
        let o = k.origin[turns[2]];
        let inside = mb.subtree(turns[2]);
        for (b, body) in mb.bodies.iter().enumerate() {
            if !inside[b] || body.mass == 0.0 {
                continue;
            }
            let r = k.rot[b];
            let c = mb.position(&k, Some(b), body.com);
            let d = [c[0] - o[0], c[1] - o[1], c[2] - o[2]];
            let acc = cross(dalpha, d);
            // minus the inertial wrench, as external forces: m a at c, and the couple I Δα
            let f = acc.map(|v| -v * body.mass);
            external.push((b, c, f));
            let rt_a =
                [0, 1, 2].map(|i| r[0][i] * dalpha[0] + r[1][i] * dalpha[1] + r[2][i] * dalpha[2]);
            let ib = [0, 1, 2].map(|i| (0..3).map(|j| body.inertia[i][j] * rt_a[j]).sum::<f64>());
            let moment = [0, 1, 2].map(|i| -(r[i][0] * ib[0] + r[i][1] * ib[1] + r[i][2] * ib[2]));
            for e in [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]] {
                // Σ_k e_k × (M × e_k) / 2 = M: a couple per axis
                let fk = cross(moment, e).map(|v| v / 2.0);
                external.push((b, [c[0] + e[0], c[1] + e[1], c[2] + e[2]], fk));
                external.push((b, c, fk.map(|v| -v)));
            }
        }
    }
    let z = vec![0.0; q.len()];
    let (mut with, mut without) = (vec![0.0; mb.ndof], vec![0.0; mb.ndof]);
    mb.inverse_dynamics::<f64, Spatial>(q, u, &z, &external, &mut with);
    mb.inverse_dynamics::<f64, Spatial>(q, u, &z, &[], &mut without);
    with.iter().zip(&without).map(|(a, b)| a - b).collect()
}

#[test]
fn walker_knee_opensim_adds_simbodys_approximate_hdot() {
    // Our dynamics is the exact one: dE/dt = u·τ along (u, u̇) to rounding, where OpenSim's τ
    // misses it. With Simbody's term added, ours equals OpenSim's to 1e-8.
    use num_dual::Dual64;
    let (m, r) = load("LaiUhlrich2022_scaled");
    let mb = &m.skeleton.multibody;
    let (mut plain, mut with_term, mut energy, mut energy_osim) =
        (0.0_f64, 0.0_f64, 0.0_f64, 0.0_f64);
    for s in r["states"].as_array().unwrap() {
        let [q, u, ud] = state_vectors(&m, &r, s);
        let theirs = floats(&s["inverse_dynamics"]);
        let mut tau = vec![0.0; mb.ndof];
        mb.inverse_dynamics::<f64, Spatial>(&q, &u, &ud, &[], &mut tau);
        plain = plain.max(relative(&tau, &theirs));
        let extra = simbody_hdot_term(mb, &q, &u);
        let sum: Vec<f64> = tau.iter().zip(&extra).map(|(a, b)| a + b).collect();
        with_term = with_term.max(relative(&sum, &theirs));
        let qd: Vec<Dual64> = q.iter().zip(&u).map(|(a, b)| Dual64::new(*a, *b)).collect();
        let uu: Vec<Dual64> = u
            .iter()
            .zip(&ud)
            .map(|(a, b)| Dual64::new(*a, *b))
            .collect();
        let rate = mb.energy::<Dual64, Spatial>(&qd, &uu).eps;
        let power = |t: &[f64]| t.iter().zip(&u).map(|(a, b)| a * b).sum::<f64>();
        energy = energy.max((rate - power(&tau)).abs() / rate.abs().max(1.0));
        energy_osim = energy_osim.max((rate - power(&theirs)).abs() / rate.abs().max(1.0));
    }
    assert!(
        with_term < 1e-8,
        "with Simbody's term: off by {with_term:e}"
    );
    assert!(plain > 1e-6, "the term matters: {plain:e}");
    assert!(energy < 1e-12, "ours: dE/dt − u·τ = {energy:e}");
    assert!(
        energy_osim > 1e-7,
        "OpenSim's: dE/dt − u·τ = {energy_osim:e}"
    );
}

#[test]
fn mass_matrix_and_inverse_dynamics_match_opensim() {
    for name in MODELS {
        let (m, r) = load(name);
        let mb = &m.skeleton.multibody;
        let (mut em, mut eid) = (0.0_f64, 0.0_f64);
        for s in r["states"].as_array().unwrap() {
            let [q, u, ud] = state_vectors(&m, &r, s);
            let mm = mass_matrix_in_mobility_order(&m, mb, &q, &r);
            let theirs: Vec<f64> = s["mass_matrix_mobility_order"]
                .as_array()
                .unwrap()
                .iter()
                .flat_map(floats)
                .collect();
            em = em.max(relative(&mm, &theirs));
            let mut tau = vec![0.0; mb.ndof];
            mb.inverse_dynamics::<f64, Spatial>(&q, &u, &ud, &[], &mut tau);
            // OpenSim's approximation on the walker knee (see above) added, where it exists
            let extra = simbody_hdot_term(mb, &q, &u);
            tau.iter_mut().zip(&extra).for_each(|(t, e)| *t += e);
            eid = eid.max(relative(&tau, &floats(&s["inverse_dynamics"])));
        }
        assert!(em < 1e-8, "{name}: mass matrix off by {em:e} (relative)");
        assert!(
            eid < 1e-8,
            "{name}: inverse dynamics off by {eid:e} (relative)"
        );
    }
}

#[test]
fn coupled_coordinates_substituted_give_the_reduced_dynamics() {
    // τ_i + Σ_d (∂q_d/∂q_i) τ_d on the independent coordinates (the reference's README)
    for name in [
        "leg6dof9musc",
        "squatToStand_3dof9musc",
        "LaiUhlrich2022_scaled",
    ] {
        let (m, r) = load(name);
        assert!(!m.skeleton.couplers.is_empty(), "{name} has couplers");
        let (mb, kept) = m.skeleton.independent_multibody();
        let mut worst: f64 = 0.0;
        for s in r["states"].as_array().unwrap() {
            let [q, u, ud] = state_vectors(&m, &r, s);
            // OpenSim's walker-knee approximation taken out (see above)
            let extra = simbody_hdot_term(&m.skeleton.multibody, &q, &u);
            let tau_full: Vec<f64> = floats(&s["inverse_dynamics"])
                .iter()
                .zip(&extra)
                .map(|(t, e)| t - e)
                .collect();
            let mut reduced: Vec<f64> = kept.iter().map(|&c| tau_full[c]).collect();
            for k in &m.skeleton.couplers {
                let i = kept.iter().position(|&c| c == k.independent).unwrap();
                let [_, slope, _] = k.function.eval(q[k.independent]);
                reduced[i] += slope * tau_full[k.dependent];
            }
            let pick = |v: &[f64]| kept.iter().map(|&c| v[c]).collect::<Vec<f64>>();
            let mut tau = vec![0.0; mb.ndof];
            mb.inverse_dynamics::<f64, Spatial>(&pick(&q), &pick(&u), &pick(&ud), &[], &mut tau);
            worst = worst.max(relative(&tau, &reduced));
        }
        assert!(
            worst < 1e-8,
            "{name}: reduced inverse dynamics off by {worst:e}"
        );
    }
}

#[test]
fn unwrapped_path_lengths_and_points_match_opensim() {
    // muscles without wrap objects: conditional and moving points, within 0.1 mm (we get
    // rounding); the wrapped ones are tested with the wrap objects
    let mut compared = 0;
    for name in MODELS {
        let (m, r) = load(name);
        let mb = &m.skeleton.multibody;
        let names: Vec<&str> = r["muscles"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x["name"].as_str().unwrap())
            .collect();
        let mut worst: f64 = 0.0;
        for s in r["states"].as_array().unwrap() {
            let [q, u, _] = state_vectors(&m, &r, s);
            let k = mb.kinematics::<f64, Spatial>(&q, &u);
            let lengths = floats(&s["muscle_length"]);
            for (i, mu) in m.muscles.iter().enumerate() {
                assert_eq!(names[i], mu.name, "{name}: muscle order");
                if !mu.wraps.is_empty() {
                    continue;
                }
                let pts = m.path_points(&k, &q, i);
                let theirs = &s["path_points_in_ground"][&mu.name]["xyz"];
                assert_eq!(
                    pts.len(),
                    theirs.as_array().unwrap().len(),
                    "{name} {}",
                    mu.name
                );
                for (p, t) in pts.iter().zip(theirs.as_array().unwrap()) {
                    let t = floats(t);
                    for j in 0..3 {
                        worst = worst.max((p[j] - t[j]).abs());
                    }
                }
                worst = worst.max((m.straight_length(&k, &q, i) - lengths[i]).abs());
                compared += 1;
            }
        }
        assert!(
            worst < 1e-9,
            "{name}: path points or lengths off by {worst:e} m"
        );
    }
    assert!(compared > 500, "only {compared} lengths compared");
}

#[test]
fn moment_arms_are_the_derivatives_of_opensims_lengths() {
    // −∂l/∂q_j by dual numbers against the central differences of OpenSim's lengths
    // (`dl_dq_partial_fd`, every other coordinate held, couplers ignored), muscles without
    // wrap objects and over one
    use num_dual::Dual64;
    let mut compared = 0;
    for name in MODELS {
        let (m, r) = load(name);
        let mb = &m.skeleton.multibody;
        let unlocked = indices(&m, &r, "unlocked_coordinates");
        let (mut worst, mut worst_wrapped) = (0.0_f64, 0.0_f64);
        for s in r["states"].as_array().unwrap().iter().take(4) {
            let [q, _, _] = state_vectors(&m, &r, s);
            for (j, &c) in unlocked.iter().enumerate() {
                let qd: Vec<Dual64> = q
                    .iter()
                    .enumerate()
                    .map(|(i, &v)| {
                        if i == c {
                            Dual64::from(v).derivative()
                        } else {
                            Dual64::from(v)
                        }
                    })
                    .collect();
                let zero = vec![Dual64::from(0.0); q.len()];
                let k = mb.kinematics::<Dual64, Spatial>(&qd, &zero);
                for (i, mu) in m.muscles.iter().enumerate() {
                    // paths over two or more wrap objects have lengths too jumpy in OpenSim
                    // (its 0.1° tangent refinement) for central differences
                    let ours = match mu.wraps.len() {
                        0 => m.straight_length(&k, &qd, i).eps,
                        1 => m.wrapped_path(&k, &qd, i, true).length.eps,
                        _ => continue,
                    };
                    let fd = s["dl_dq_partial_fd"][i][j].as_f64().unwrap();
                    if mu.wraps.is_empty() {
                        worst = worst.max((ours - fd).abs());
                    } else {
                        // OpenSim's ellipsoid iteration stops at a residual of 1e-8: its
                        // lengths are smooth to about 1e-6 m per 1e-6 step
                        worst_wrapped = worst_wrapped.max((ours - fd).abs());
                    }
                    compared += 1;
                }
            }
        }
        assert!(worst < 1e-7, "{name}: dl/dq off by {worst:e} m");
        assert!(
            worst_wrapped < 1e-5,
            "{name}: wrapped dl/dq off by {worst_wrapped:e} m"
        );
    }
    assert!(compared > 1000, "only {compared} compared");
}

/// A one-body model around `joint` (the XML of a joint in the JointSet) and `body` (extra
/// body elements).
fn tiny(joint: &str, body: &str) -> String {
    format!(
        r#"<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40000">
  <Model name="tiny">
    <BodySet>
      <objects>
        <Body name="b">
          <mass>1</mass>
          {body}
        </Body>
      </objects>
    </BodySet>
    <JointSet>
      <objects>
{joint}
      </objects>
    </JointSet>
  </Model>
</OpenSimDocument>
"#
    )
}

const PIN: &str = r#"        <PinJoint name="pin">
          <socket_parent_frame>/ground</socket_parent_frame>
          <socket_child_frame>/bodyset/b</socket_child_frame>
          <coordinates><Coordinate name="q"><range>-1 1</range></Coordinate></coordinates>
        </PinJoint>"#;

fn error_of(src: &str) -> String {
    match ocp::biomech::osim::load_osim_str(src, Path::new("m.osim")) {
        Ok(_) => panic!("accepted:\n{src}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn bad_osim_files_get_located_errors() {
    // the reference: a pin joint model loads and swings about z
    let m = ocp::biomech::osim::load_osim_str(
        &tiny(PIN, "<mass_center>0 -1 0</mass_center>"),
        Path::new("m.osim"),
    )
    .unwrap();
    let mut tau = [0.0];
    m.skeleton
        .multibody
        .inverse_dynamics::<f64, Spatial>(&[0.5], &[0.0], &[0.0], &[], &mut tau);
    // gravity default −9.80665 y: τ = m g l sin q
    assert!(
        (tau[0] - 9.80665 * 0.5_f64.sin()).abs() < 1e-12,
        "{}",
        tau[0]
    );

    let cases: Vec<(String, &str)> = vec![
        (tiny(PIN, "<mass_center>0 x 0</mass_center>"), "m.osim:8:11: Model[tiny]/BodySet/Body[b]/mass_center: `x` is not a finite number"),
        (tiny(PIN, "<inertia>1 2 3</inertia>"), "m.osim:8:11: Model[tiny]/BodySet/Body[b]/inertia: expected 6 numbers, found 3"),
        (tiny(&PIN.replace("/bodyset/b", "/bodyset/c"), ""), "m.osim:14:9: Model[tiny]/JointSet/PinJoint[pin]: socket_child_frame `/bodyset/c` names no frame of the model"),
        (tiny(&PIN.replace("PinJoint", "BallJoint"), ""), "joint class BallJoint is not supported yet"),
        (tiny("", ""), "m.osim:6:9: Model[tiny]/BodySet/Body[b]: body b is not connected to the ground by joints"),
        (tiny(PIN, "").replace("40000", "30000"), "m.osim:2:1: document version 30000: OpenSim 4 models"),
        (tiny(PIN, "").replace("</Model>", ""), "m.osim:22:1: not well-formed XML: expected 'Model' tag"),
        ("name: a yaml file".to_string(), "m.osim:1:1: not well-formed XML"),
    ];
    for (src, want) in cases {
        let e = error_of(&src);
        assert!(e.contains(want), "wanted `{want}`, got `{e}`");
    }
}

#[test]
fn model_show_prints_opensims_lengths_at_a_posture() {
    // leg6dof9musc has no wrap objects: its lengths at a reference state, from the command
    let (m, r) = load("leg6dof9musc");
    let s = &r["states"][3];
    let dir = std::env::temp_dir().join(format!("ocp-osim-show-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut csv = String::from("coordinate,value\n");
    for (c, v) in m.skeleton.coordinates.iter().zip(floats(&s["q"])) {
        let v = match c.motion_type {
            ocp::biomech::osim::MotionType::Translational => v,
            _ => v.to_degrees(),
        };
        csv.push_str(&format!("{},{v:.17e}\n", c.name));
    }
    let posture = dir.join("posture.csv");
    std::fs::write(&posture, csv).unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_ocp"))
        .args(["model", "show"])
        .arg(root.join("models/osim/leg6dof9musc.osim"))
        .arg("--posture")
        .arg(&posture)
        .arg("-o")
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    let lengths = floats(&s["muscle_length"]);
    for (i, mu) in v["muscles"].as_array().unwrap().iter().enumerate() {
        let l = mu["length_m"].as_f64().unwrap();
        assert!(
            (l - lengths[i]).abs() < 1e-9,
            "{}: {l} vs {}",
            mu["muscle"],
            lengths[i]
        );
        // the total moment arm about the knee (the patella follows): OpenSim's own
        let knee = r["unlocked_coordinates"]
            .as_array()
            .unwrap()
            .iter()
            .position(|c| c == "knee_angle_r")
            .unwrap();
        let theirs = s["moment_arm"][i][knee].as_f64().unwrap();
        let ours = mu["moment_arms_m"]["knee_angle_r"].as_f64().unwrap_or(0.0);
        assert!(
            (ours - theirs).abs() < 1e-7,
            "{}: knee arm {ours} vs {theirs}",
            mu["muscle"]
        );
    }
    let table = std::fs::read_to_string(dir.join("moment_arms.csv")).unwrap();
    assert_eq!(table.lines().count(), 1 + m.muscles.len());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_sagittal_model_with_locked_coordinates_moves_as_the_full_one_does() {
    use ocp::biomech::osim::reduce::{matches, Reduction};
    assert!(matches("vas*_r", "vasint_r") && matches("*", "x") && !matches("vas*_r", "vasint_l"));
    let (m, r) = load("LaiUhlrich2022_scaled");
    let red = m
        .reduced(&Reduction {
            lock: vec![("lumbar_extension".into(), 0.1)],
            sagittal: true,
            muscles: Some(vec!["*_r".into()]),
            ..Default::default()
        })
        .unwrap();
    let kept: Vec<&str> = red
        .skeleton
        .coordinates
        .iter()
        .map(|c| c.name.as_str())
        .collect();
    for c in [
        "pelvis_tilt",
        "pelvis_tx",
        "pelvis_ty",
        "hip_flexion_r",
        "knee_angle_r",
        "ankle_angle_r",
        "knee_angle_r_beta",
    ] {
        assert!(kept.contains(&c), "{c} kept: {kept:?}");
    }
    for c in [
        "pelvis_list",
        "pelvis_tz",
        "hip_adduction_r",
        "hip_rotation_r",
        "subtalar_angle_r",
        "lumbar_extension",
        "lumbar_bend",
    ] {
        assert!(!kept.contains(&c), "{c} locked: {kept:?}");
    }
    assert_eq!(red.muscles.len(), 40);
    // at a state of the reduced model, the full model with the locked values and zero
    // speeds and accelerations gives the same inverse dynamics and path lengths
    let s = &r["states"][2];
    let [q, u, ud] = state_vectors(&m, &r, s);
    let idx: Vec<usize> = kept
        .iter()
        .map(|c| {
            m.skeleton
                .coordinates
                .iter()
                .position(|k| k.name == *c)
                .unwrap()
        })
        .collect();
    let mut full_q = m.default_posture();
    full_q[m
        .skeleton
        .coordinates
        .iter()
        .position(|k| k.name == "lumbar_extension")
        .unwrap()] = 0.1;
    let (mut fu, mut fud) = (vec![0.0; q.len()], vec![0.0; q.len()]);
    for &c in &idx {
        full_q[c] = q[c];
        fu[c] = u[c];
        fud[c] = ud[c];
    }
    let pick = |v: &[f64]| idx.iter().map(|&c| v[c]).collect::<Vec<f64>>();
    let (mut tf, mut tr) = (vec![0.0; q.len()], vec![0.0; idx.len()]);
    m.skeleton
        .multibody
        .inverse_dynamics::<f64, Spatial>(&full_q, &fu, &fud, &[], &mut tf);
    red.skeleton.multibody.inverse_dynamics::<f64, Spatial>(
        &pick(&full_q),
        &pick(&fu),
        &pick(&fud),
        &[],
        &mut tr,
    );
    assert!(
        relative(&tr, &pick(&tf)) < 1e-12,
        "{:e}",
        relative(&tr, &pick(&tf))
    );
    let kf = m
        .skeleton
        .multibody
        .kinematics::<f64, Spatial>(&full_q, &fu);
    let kr = red
        .skeleton
        .multibody
        .kinematics::<f64, Spatial>(&pick(&full_q), &pick(&fu));
    for (i, mu) in red.muscles.iter().enumerate() {
        let j = m.muscles.iter().position(|x| x.name == mu.name).unwrap();
        let (a, b) = (
            red.straight_length(&kr, &pick(&full_q), i),
            m.straight_length(&kf, &full_q, j),
        );
        assert!((a - b).abs() < 1e-12, "{}: {a} vs {b}", mu.name);
    }
    // errors name what is wrong
    let e = m.reduced(&Reduction {
        lock: vec![("knee_angle_r_beta".into(), 0.0)],
        ..Default::default()
    });
    assert!(e.unwrap_err().contains("follows knee_angle_r"));
    let e = m.reduced(&Reduction {
        muscles: Some(vec!["nothing*".into()]),
        ..Default::default()
    });
    assert!(e.unwrap_err().contains("matches no muscle"));
}

#[test]
fn every_muscle_length_matches_opensim_with_the_wrap_objects() {
    // wrap_path_as_opensim reproduces OpenSim 4.6 (its multi-wrap cache and long-wrap turn
    // included); wrap_path leaves those two artefacts out (ocp's own lengths)
    let mut report = Vec::new();
    for name in MODELS {
        let (m, r) = load(name);
        let mb = &m.skeleton.multibody;
        let (mut worst, mut beyond, mut n) = (0.0_f64, 0, 0);
        for s in r["states"].as_array().unwrap() {
            let [q, u, _] = state_vectors(&m, &r, s);
            let k = mb.kinematics::<f64, Spatial>(&q, &u);
            let lengths = floats(&s["muscle_length"]);
            for (i, mu) in m.muscles.iter().enumerate() {
                let as_opensim = if mu.wraps.is_empty() {
                    m.straight_length(&k, &q, i)
                } else {
                    m.wrapped_path(&k, &q, i, true).length
                };
                worst = worst.max((as_opensim - lengths[i]).abs());
                if (m.muscle_length(&k, &q, i) - lengths[i]).abs() > 1e-4 {
                    beyond += 1;
                }
                n += 1;
            }
        }
        assert!(worst < 2e-6, "{name}: lengths off by {worst:e} m");
        report.push(format!(
            "{name}: {beyond} of {n} ocp lengths differ from OpenSim's by > 0.1 mm"
        ));
    }
    println!("{}", report.join("\n"));
}

#[test]
fn truncated_or_mangled_osim_files_give_errors_not_panics() {
    // every cut of a real model and byte changes at many places: an error or a model, never
    // a panic
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let src = std::fs::read_to_string(root.join("models/osim/leg6dof9musc.osim")).unwrap();
    let bytes = src.as_bytes();
    let mut errors = 0;
    for k in 0..400 {
        let cut = (k * 7919) % bytes.len();
        let cut = (cut..bytes.len())
            .find(|&i| src.is_char_boundary(i))
            .unwrap();
        if ocp::biomech::osim::load_osim_str(&src[..cut], Path::new("t.osim")).is_err() {
            errors += 1;
        }
        // digits and tags mangled
        let mut m = bytes.to_vec();
        for j in 0..8 {
            let i = (k * 104729 + j * 7727) % m.len();
            m[i] = match m[i] {
                b'0'..=b'9' => b'-',
                b'<' => b' ',
                b'/' => b'x',
                c => c,
            };
        }
        if let Ok(t) = std::str::from_utf8(&m) {
            let _ = ocp::biomech::osim::load_osim_str(t, Path::new("t.osim"));
        }
    }
    assert!(errors > 390, "truncated files accepted: {}", 400 - errors);
    // a coupler on a coupled coordinate is refused with its line
    let chained = src.replace(
        "<independent_coordinate_names>knee_angle_r</independent_coordinate_names>",
        "<independent_coordinate_names>knee_angle_pat_r</independent_coordinate_names>",
    );
    let e = ocp::biomech::osim::load_osim_str(&chained, Path::new("t.osim")).unwrap_err();
    assert!(e.to_string().contains("only one level of couplers"), "{e}");
}

#[test]
fn de_groote_parameters_are_mocos() {
    // Moco's ModOpReplaceMusclesWithDeGrooteFregly2016 after ModOpScaleMaxIsometricForce(2)
    // on squatToStand (docs/peers/moco_squat_to_stand.json, from Moco 4.6 itself)
    let (m, _) = load("squatToStand_3dof9musc");
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("docs/peers/moco_squat_to_stand.json")).unwrap();
    let moco: Value = serde_json::from_str(&text).unwrap();
    let muscles = moco["muscles"].as_object().unwrap();
    assert_eq!(muscles.len(), m.muscles.len());
    for mu in &m.muscles {
        let theirs = &muscles[&mu.name];
        let p = mu.de_groote();
        let f = |k: &str| theirs[k].as_f64().unwrap();
        assert!((2.0 * p.max_isometric_force - f("max_isometric_force")).abs() < 1e-9);
        assert_eq!(
            p.optimal_fiber_length,
            f("optimal_fiber_length"),
            "{}",
            mu.name
        );
        assert!((p.tendon_slack_length - f("tendon_slack_length")).abs() < 1e-12);
        assert_eq!(p.pennation_angle, f("pennation_angle_at_optimal"));
        let vmax = f("max_contraction_velocity") * f("optimal_fiber_length");
        assert!((p.max_contraction_velocity - vmax).abs() < 1e-12);
        assert_eq!(mu.minimum_activation, f("min_control"), "{}", mu.name);
    }
}

#[test]
fn model_show_makes_a_small_model_on_request() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let lai = root.join("models/osim/LaiUhlrich2022_scaled.osim");
    let run = |extra: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_ocp"))
            .args(["model", "show"])
            .arg(&lai)
            .args(extra)
            .output()
            .unwrap()
    };
    let out = run(&[
        "--sagittal",
        "--lock",
        "lumbar_extension=10",
        "--muscles",
        "*_r",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    let names: Vec<&str> = v["coordinates"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["name"].as_str().unwrap())
        .collect();
    assert!(
        names.contains(&"knee_angle_r") && !names.contains(&"pelvis_list"),
        "{names:?}"
    );
    assert!(!names.contains(&"lumbar_extension"), "{names:?}");
    assert_eq!(v["muscles"].as_array().unwrap().len(), 40);
    let out = run(&["--lock", "knee=3"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--lock knee=3: the model has no coordinate knee"),
        "{err}"
    );
}
