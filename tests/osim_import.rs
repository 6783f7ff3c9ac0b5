//! The `.osim` import against OpenSim 4.6's own numbers (tests/osim_reference, written by
//! scripts/osim_reference.py): body poses, the mass matrix and inverse dynamics at ten random
//! states of each of the six models in models/osim, and the path lengths of muscles without
//! wrap objects.

use ocp::biomech::multibody::{Multibody, Spatial};
use ocp::biomech::osim::{load_osim, OsimModel};
use serde_json::Value;
use std::path::Path;

const MODELS: [&str; 6] = [
    "arm26",
    "leg6dof9musc",
    "gait10dof18musc",
    "squatToStand_3dof9musc",
    "LaiUhlrich2022_scaled",
    "das3",
];

fn load(name: &str) -> (OsimModel, Value) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let m = load_osim(&root.join(format!("models/osim/{name}.osim")))
        .unwrap_or_else(|e| panic!("{name}: {e}"));
    let text = std::fs::read_to_string(root.join(format!("tests/osim_reference/{name}.json")))
        .expect("reference file");
    (m, serde_json::from_str(&text).expect("json"))
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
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
        for (c, rc) in m.skeleton.coordinates.iter().zip(r["coordinates"].as_array().unwrap()) {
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
                let b = m.skeleton.body(body).unwrap_or_else(|| panic!("{name}: {body}"));
                let o = floats(&pose["origin"]);
                for i in 0..3 {
                    worst = worst.max((k.origin[b][i] - o[i]).abs());
                    let row = floats(&pose["R"][i]);
                    for j in 0..3 {
                        worst = worst.max((k.rot[b][i][j] - row[j]).abs());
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

fn mass_matrix_in_mobility_order(m: &OsimModel, mb: &Multibody, q: &[f64], r: &Value) -> Vec<f64> {
    let ours = mb.mass_matrix::<f64, Spatial>(q);
    let n = mb.ndof;
    let mob: Vec<usize> = r["mobility_to_coordinate"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            let c = c.as_str().unwrap();
            m.skeleton.coordinates.iter().position(|k| k.name == c).unwrap()
        })
        .collect();
    let mut out = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            out[i * n + j] = ours[mob[i] * n + mob[j]];
        }
    }
    out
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
            eid = eid.max(relative(&tau, &floats(&s["inverse_dynamics"])));
        }
        assert!(em < 1e-8, "{name}: mass matrix off by {em:e} (relative)");
        assert!(eid < 1e-8, "{name}: inverse dynamics off by {eid:e} (relative)");
    }
}

#[test]
fn coupled_coordinates_substituted_give_the_reduced_dynamics() {
    // τ_i + Σ_d (∂q_d/∂q_i) τ_d on the independent coordinates (the reference's README)
    for name in ["leg6dof9musc", "squatToStand_3dof9musc", "LaiUhlrich2022_scaled"] {
        let (m, r) = load(name);
        assert!(!m.skeleton.couplers.is_empty(), "{name} has couplers");
        let (mb, kept) = m.skeleton.independent_multibody();
        let mut worst: f64 = 0.0;
        for s in r["states"].as_array().unwrap() {
            let [q, u, ud] = state_vectors(&m, &r, s);
            let tau_full = floats(&s["inverse_dynamics"]);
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
        assert!(worst < 1e-8, "{name}: reduced inverse dynamics off by {worst:e}");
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
                assert_eq!(pts.len(), theirs.as_array().unwrap().len(), "{name} {}", mu.name);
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
        assert!(worst < 1e-9, "{name}: path points or lengths off by {worst:e} m");
    }
    assert!(compared > 500, "only {compared} lengths compared");
}
