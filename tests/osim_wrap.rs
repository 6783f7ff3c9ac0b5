//! Muscle wrapping against OpenSim 4.6's own numbers (issue 22): every (model, state, muscle)
//! with wrap objects in tests/osim_reference/wrap_cases.json (scripts/osim_wrap_cases.py,
//! from OpenSim's current paths and lengths; 1570 cases of arm26, squatToStand, Lai–Uhlrich
//! and DAS3, the other two models have no wrap objects) rebuilt with
//! `ocp::biomech::wrap::path`, which applies the path's wrap objects to its fixed points as
//! OpenSim's GeometryPath does.
//!
//! * [`wrap_path_as_opensim`] (OpenSim's stale tangent-point cache included) must give
//!   OpenSim's path (which wrap objects wrap, between which points), its total length and its
//!   tangent points within 0.1 mm; ellipsoid tangent points within 0.5 mm, because OpenSim
//!   stops their iteration early (see `ocp::biomech::wrap::plane`).
//! * [`wrap_path`] (the path of its final pass) must be the same wherever the path has one
//!   wrap object; with several, the difference is OpenSim's stale cache, reported.
//! * The shortest path over an ellipsoid must be no longer than OpenSim's plane path.

use ocp::biomech::wrap::path::{
    wrap_path, wrap_path_as_opensim, CylinderWrap, Element, EllipsoidWrap, PathWrap, Shape,
    WrappedPath,
};
use ocp::biomech::wrap::{PlaneMethod, Quadrant};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::f64::consts::PI;

const TOL: f64 = 1e-4;

#[derive(Deserialize)]
struct Cases {
    cases: Vec<Case>,
}

#[derive(Deserialize)]
struct Case {
    model: String,
    state: usize,
    muscle: String,
    points: Vec<[f64; 3]>,
    wraps: Vec<Wrap>,
    opensim: OpenSim,
}

#[derive(Deserialize)]
struct Wrap {
    name: String,
    shape: String,
    active: bool,
    quadrant: String,
    method: String,
    range_in_points: Option<(usize, usize)>,
    origin: [f64; 3],
    rotation: [[f64; 3]; 3],
    radius: Option<f64>,
    length: Option<f64>,
    dimensions: Option<[f64; 3]>,
}

#[derive(Deserialize)]
struct OpenSim {
    length: f64,
    sequence: Vec<serde_json::Value>,
    tangent: BTreeMap<String, [[f64; 3]; 2]>,
}

fn cases() -> Vec<Case> {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/osim_reference/wrap_cases.json"
    );
    let text = std::fs::read_to_string(path).expect("wrap_cases.json");
    serde_json::from_str::<Cases>(&text)
        .expect("wrap_cases.json")
        .cases
}

fn path_wrap(w: &Wrap, shortest: bool) -> PathWrap<f64> {
    let shape = match w.shape.as_str() {
        "sphere" => Shape::Sphere {
            radius: w.radius.unwrap(),
        },
        "cylinder" => Shape::Cylinder {
            radius: w.radius.unwrap(),
            length: w.length.unwrap(),
            wrap: if shortest {
                CylinderWrap::Shortest
            } else {
                CylinderWrap::OpenSim
            },
        },
        "ellipsoid" => Shape::Ellipsoid {
            radii: w.dimensions.unwrap(),
            wrap: if shortest {
                EllipsoidWrap::Shortest
            } else {
                EllipsoidWrap::Plane(PlaneMethod::parse(&w.method).unwrap())
            },
        },
        s => panic!("shape {s}"),
    };
    PathWrap {
        shape,
        quadrant: Quadrant::parse(&w.quadrant).unwrap_or_else(|| panic!("{}", w.quadrant)),
        active: w.active,
        origin: w.origin,
        rotation: w.rotation,
        range: w.range_in_points,
    }
}

/// OpenSim's path as elements.
fn opensim_elements(c: &Case) -> Vec<Element> {
    c.opensim
        .sequence
        .iter()
        .map(|v| match v {
            serde_json::Value::Number(n) => Element::Point(n.as_u64().unwrap() as usize),
            serde_json::Value::String(s) => Element::Wrap(s[1..].parse().unwrap()),
            _ => panic!("sequence entry {v}"),
        })
        .collect()
}

fn dist(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((0..3).map(|i| (a[i] - b[i]).powi(2)).sum::<f64>()).sqrt()
}

/// One case compared with OpenSim.
struct Compared {
    /// |length − OpenSim's|.
    length: f64,
    /// The worst tangent-point distance, of cylinders and spheres and of ellipsoids.
    tangent: f64,
    tangent_ellipsoid: f64,
    /// Whether the path's elements are OpenSim's.
    same_path: bool,
    /// Whether OpenSim wraps anything here.
    wrapped: bool,
}

fn compare(c: &Case, ours: &WrappedPath<f64>) -> Compared {
    let mut out = Compared {
        length: (ours.length - c.opensim.length).abs(),
        tangent: 0.0,
        tangent_ellipsoid: 0.0,
        same_path: ours.elements == opensim_elements(c),
        wrapped: !c.opensim.tangent.is_empty(),
    };
    for (k, [r1, r2]) in &c.opensim.tangent {
        let k: usize = k.parse().unwrap();
        let d = match &ours.tangents[k] {
            Some(t) => dist(&t.r1, r1).max(dist(&t.r2, r2)),
            None => f64::INFINITY,
        };
        if c.wraps[k].shape == "ellipsoid" {
            out.tangent_ellipsoid = out.tangent_ellipsoid.max(d);
        } else {
            out.tangent = out.tangent.max(d);
        }
    }
    out
}

fn wraps_of(c: &Case, shortest: bool) -> Vec<PathWrap<f64>> {
    c.wraps.iter().map(|w| path_wrap(w, shortest)).collect()
}

fn label(c: &Case) -> String {
    let names: Vec<&str> = c.wraps.iter().map(|w| w.name.as_str()).collect();
    format!("{} state {} {} {:?}", c.model, c.state, c.muscle, names)
}

fn max(v: impl Iterator<Item = f64>) -> f64 {
    v.fold(0.0, f64::max)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    if v.is_empty() {
        0.0
    } else {
        v[v.len() / 2]
    }
}

/// OpenSim's paths, lengths and tangent points, reproduced.
#[test]
fn wrapped_paths_reproduce_opensim() {
    let cases = cases();
    assert!(cases.len() > 1500, "{} cases", cases.len());
    let mut per_model: BTreeMap<&str, Vec<Compared>> = BTreeMap::new();
    let mut failures = Vec::new();
    for c in &cases {
        let ours = wrap_path_as_opensim(&c.points, &wraps_of(c, false));
        let cmp = compare(c, &ours);
        if cmp.length > TOL
            || cmp.tangent > TOL
            || cmp.tangent_ellipsoid > 5.0 * TOL
            || !cmp.same_path
        {
            failures.push(format!(
                "{}: length {:.6} vs OpenSim {:.6}, tangent points {:.2e} (ellipsoids {:.2e}), \
                 path {:?} vs OpenSim {:?}",
                label(c),
                ours.length,
                c.opensim.length,
                cmp.tangent,
                cmp.tangent_ellipsoid,
                ours.elements,
                opensim_elements(c),
            ));
        }
        per_model.entry(&c.model).or_default().push(cmp);
    }
    for (m, v) in &per_model {
        let wrapped: Vec<f64> = v.iter().filter(|x| x.wrapped).map(|x| x.length).collect();
        println!(
            "{m}: {} cases ({} wrapped), length error max {:.1e} m, median over the wrapped \
             {:.1e} m, tangent points max {:.1e} m (ellipsoids {:.1e} m, {} over 0.1 mm), \
             {} with OpenSim's path",
            v.len(),
            wrapped.len(),
            max(v.iter().map(|x| x.length)),
            median(wrapped),
            max(v.iter().map(|x| x.tangent)),
            max(v.iter().map(|x| x.tangent_ellipsoid)),
            v.iter().filter(|x| x.tangent_ellipsoid > TOL).count(),
            v.iter().filter(|x| x.same_path).count(),
        );
    }
    for f in &failures {
        println!("{f}");
    }
    assert!(
        failures.is_empty(),
        "{} of {} cases disagree",
        failures.len(),
        cases.len()
    );
}

/// The path of the final pass: OpenSim's wherever one wrap object is on the path, but for
/// OpenSim's long-wrap turn of more than a full turn round a cylinder (checked to be exactly
/// that); with several, OpenSim's stale cache makes its length that of no path (reported).
#[test]
fn final_pass_paths_and_opensims_stale_cache() {
    let cases = cases();
    let mut multi: Vec<(f64, String)> = Vec::new();
    let mut long_turns = 0;
    for c in &cases {
        let wraps = wraps_of(c, false);
        let ours = wrap_path(&c.points, &wraps);
        // the length is the sum of the path's pieces
        let mut pieces = 0.0;
        let mut prev: Option<[f64; 3]> = None;
        for e in &ours.elements {
            let (first, last, surface) = match *e {
                Element::Point(i) => (c.points[i], c.points[i], 0.0),
                Element::Wrap(k) => {
                    let t = ours.tangents[k].unwrap();
                    (t.r1, t.r2, t.surface)
                }
            };
            pieces += prev.map_or(0.0, |p| dist(&p, &first)) + surface;
            prev = Some(last);
        }
        assert!((pieces - ours.length).abs() < 1e-12, "{}", label(c));
        if wraps.len() == 1 {
            let cmp = compare(c, &ours);
            if cmp.length > TOL && cmp.tangent <= TOL && cmp.same_path {
                // OpenSim's long-wrap turn 2π − θ for a negative signed angle θ from r1 to r2,
                // against our 2π − |θ|: the helix's length with both turns
                let w = &c.wraps[0];
                let t = ours.tangents[0].expect("a wrap");
                let local = |x: &[f64; 3]| {
                    let d = [0, 1, 2].map(|i| x[i] - w.origin[i]);
                    [0, 1, 2].map(|j| (0..3).map(|i| w.rotation[i][j] * d[i]).sum::<f64>())
                };
                let (a, b) = (local(&t.r1), local(&t.r2));
                let theta = (a[0] * b[1] - a[1] * b[0]).atan2(a[0] * b[0] + a[1] * b[1]);
                let r = w.radius.unwrap();
                let helix = |turn: f64| (r * turn).hypot(b[2] - a[2]);
                let artefact = helix(2.0 * PI - theta) - helix(2.0 * PI + theta);
                let d = c.opensim.length - ours.length;
                assert!(
                    w.shape == "cylinder" && theta < 0.0 && (d - artefact).abs() < 1e-9,
                    "{}: {:.6} vs OpenSim {:.6}",
                    label(c),
                    ours.length,
                    c.opensim.length
                );
                println!("{}: OpenSim's long-wrap turn adds {d:.5} m", label(c));
                long_turns += 1;
                continue;
            }
            assert!(
                cmp.length <= TOL && cmp.tangent <= TOL && cmp.same_path,
                "{}: {:.6} vs OpenSim {:.6}",
                label(c),
                ours.length,
                c.opensim.length
            );
        } else {
            let d = ours.length - c.opensim.length;
            multi.push((d, label(c)));
        }
    }
    multi.sort_by(|a, b| b.0.abs().partial_cmp(&a.0.abs()).unwrap());
    let over = multi.iter().filter(|x| x.0.abs() > TOL).count();
    println!(
        "paths with several wrap objects: {} cases, {over} differ from OpenSim by more than \
         0.1 mm (OpenSim's stale tangent points), largest:",
        multi.len()
    );
    for (d, l) in multi.iter().take(8) {
        println!("  {d:+.5} m  {l}");
    }
    assert!(multi.len() > 50);
    assert!(long_turns <= 1, "{long_turns} long-wrap turns");
}

/// The shortest paths over cylinders and ellipsoids against OpenSim's (its cylinder tangent
/// points, its ellipsoid plane path), on paths with one wrap object: never longer where both
/// wrap the same segment (both run over the surface from P to S), and how much shorter.
#[test]
fn shortest_paths_are_no_longer_than_opensims() {
    let cases = cases();
    let mut diffs: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    for c in cases
        .iter()
        .filter(|c| c.wraps.len() == 1 && c.wraps[0].shape != "sphere")
    {
        let ours = wrap_path(&c.points, &wraps_of(c, false));
        let shortest = wrap_path(&c.points, &wraps_of(c, true));
        if ours.elements != shortest.elements {
            // a finite cylinder's end cut at other tangent points, or another segment
            println!(
                "{}: {:?} vs shortest {:?}",
                label(c),
                ours.elements,
                shortest.elements
            );
            continue;
        }
        let d = ours.length - shortest.length;
        assert!(
            d > -3e-6,
            "{}: shortest {} vs OpenSim's {}",
            label(c),
            shortest.length,
            ours.length
        );
        if ours.tangents[0].is_some() {
            let key = format!("{} {} {}", c.model, c.wraps[0].shape, c.wraps[0].name);
            diffs.entry(key).or_default().push(d);
        }
    }
    assert!(diffs.len() > 10);
    for (k, v) in &diffs {
        println!(
            "{k}: {} wrapped, OpenSim's path longer by median {:.1e}, max {:.1e} m",
            v.len(),
            median(v.clone()),
            max(v.iter().copied())
        );
    }
}

mod common;

/// The DAS3 tables model (models/shoulder_das3.yaml, `biomech::shoulder`, its own path
/// assembly in `Shoulder::segment_length`) against OpenSim's das3.osim lengths at the ten
/// reference states of tests/osim_reference/das3.json: within 0.1 mm but for three
/// elements whose differences are explained (OpenSim's long-wrap turn for pron_quad_3, the
/// two wrap objects of bic_l, the exact geodesic over the thorax for serr_ant12).
#[test]
fn das3_tables_model_lengths_against_opensim() {
    #[derive(Deserialize)]
    struct Reference {
        coordinates: Vec<Named>,
        muscles: Vec<Named>,
        states: Vec<State>,
    }
    #[derive(Deserialize)]
    struct Named {
        name: String,
    }
    #[derive(Deserialize)]
    struct State {
        q: Vec<f64>,
        muscle_length: Vec<f64>,
    }
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/osim_reference/das3.json"
    );
    let r: Reference = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let s = common::shoulder();
    let index: Vec<usize> = s
        .coordinates
        .iter()
        .map(|c| r.coordinates.iter().position(|x| x.name == c.name).unwrap())
        .collect();
    let mut worst: BTreeMap<String, (f64, usize)> = BTreeMap::new();
    for (k, st) in r.states.iter().enumerate() {
        let q: Vec<f64> = index.iter().map(|&i| st.q[i]).collect();
        let (lengths, _) = s.lengths_and_moment_arms(&q);
        for (e, l) in s.elements.iter().zip(&lengths) {
            let m = r.muscles.iter().position(|x| x.name == e.name).unwrap();
            let d = l - st.muscle_length[m];
            let w = worst.entry(e.name.clone()).or_insert((0.0, k));
            if d.abs() > w.0.abs() {
                *w = (d, k);
            }
        }
    }
    let mut off: Vec<_> = worst.iter().filter(|(_, w)| w.0.abs() > TOL).collect();
    off.sort_by(|a, b| b.1 .0.abs().partial_cmp(&a.1 .0.abs()).unwrap());
    for (e, (d, k)) in &off {
        println!("{e}: tables model − OpenSim {d:+.5} m at state {k}");
        match e.as_str() {
            // OpenSim's long-wrap turn (a turn too many; see final_pass_paths_...)
            "pron_quad_3" => assert!((d + 0.04374).abs() < 1e-5 && *k == 4),
            // a path over a sphere and a cylinder: the tables model applies each once, OpenSim
            // iterates (with its stale tangent points)
            "bic_l" => assert!(d.abs() < 5e-4),
            // the shortest path over the thorax ellipsoid, shorter than OpenSim's plane path
            e if e.starts_with("serr_ant") => assert!(*d < 0.0 && *d > -2e-4),
            _ => panic!("{e}"),
        }
    }
    println!(
        "{} of {} elements within 0.1 mm at all ten states",
        worst.len() - off.len(),
        worst.len()
    );
}

/// The tables model's paths rebuilt with `wrap::path` at 400 random postures (uniform in the
/// coordinate ranges): for elements with one wrap object the same length as the tables
/// model's own `element_length`; and where OpenSim's reported length differs from the path's
/// (`wrap_path_as_opensim`), OpenSim's long-wrap turn is why (reported per element: this is
/// where das3.osim and the tables model disagree by centimetres).
#[test]
fn das3_tables_paths_and_opensims_long_turns() {
    use ocp::biomech::vec3;
    let s = common::shoulder();
    let mut seed: u64 = 20260122;
    let mut uniform = move || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut same = 0;
    let mut turns: BTreeMap<String, (f64, usize)> = BTreeMap::new();
    for posture in 0..400 {
        let q: Vec<f64> = s
            .coordinates
            .iter()
            .map(|c| c.range.0 + (c.range.1 - c.range.0) * uniform())
            .collect();
        let k = s.kinematics(&q);
        for (i, e) in s.elements.iter().enumerate() {
            if e.wraps.is_empty() {
                continue;
            }
            let points: Vec<[f64; 3]> = e
                .path
                .iter()
                .map(|(b, p)| s.tree.position(&k, *b, *p))
                .collect();
            let wraps: Vec<PathWrap<f64>> = e
                .wraps
                .iter()
                .map(|&w| {
                    let o = &s.wraps[w];
                    let rot = &k.rot[o.body];
                    let shape = match o.shape.as_str() {
                        "sphere" => Shape::Sphere { radius: o.radii[0] },
                        "cylinder" => Shape::Cylinder {
                            radius: o.radii[0],
                            length: o.length.unwrap_or(f64::INFINITY),
                            wrap: CylinderWrap::OpenSim,
                        },
                        _ => Shape::Ellipsoid {
                            radii: o.radii,
                            wrap: EllipsoidWrap::Shortest,
                        },
                    };
                    PathWrap {
                        shape,
                        quadrant: Quadrant::parse(&o.quadrant).unwrap(),
                        active: true,
                        origin: vec3::add(k.origin[o.body], vec3::mul(rot, o.centre.map(|x| x))),
                        rotation: vec3::matmul(rot, &o.frame),
                        range: Some((0, points.len() - 1)),
                    }
                })
                .collect();
            let ours = wrap_path(&points, &wraps);
            if wraps.len() == 1 {
                let tables = s.element_length(&k, i);
                assert!(
                    (tables - ours.length).abs() < 1e-12,
                    "{} at posture {posture}: tables {tables} vs path {}",
                    e.name,
                    ours.length
                );
                same += 1;
                let reported = wrap_path_as_opensim(&points, &wraps);
                let d = reported.length - ours.length;
                if d.abs() > TOL {
                    // only a cylinder's long turn differs on a one-object path
                    assert!(
                        matches!(wraps[0].shape, Shape::Cylinder { .. }),
                        "{}",
                        e.name
                    );
                    let t = turns.entry(e.name.clone()).or_insert((0.0, 0));
                    t.0 = t.0.max(d);
                    t.1 += 1;
                }
            }
        }
    }
    println!("{same} one-object paths equal to the tables model's");
    for (e, (d, n)) in &turns {
        println!("{e}: OpenSim's long-wrap turn at {n} of 400 postures, up to {d:.4} m longer");
    }
    assert!(same > 1000);
}

/// Derivatives of the wrapped length with respect to the first path point, by dual numbers
/// through [`wrap_path`] (OpenSim's cylinder tangent points and ellipsoid plane path, whose
/// closest-point iterations run in the dual type) against central differences, on every
/// wrapped case.
#[test]
fn wrapped_length_derivatives_match_central_differences() {
    use num_dual::Dual64;
    let cases = cases();
    let mut worst: BTreeMap<String, f64> = BTreeMap::new();
    let mut checked = 0;
    for c in cases.iter().filter(|c| !c.opensim.tangent.is_empty()) {
        let wraps = wraps_of(c, false);
        let dual_wraps: Vec<PathWrap<Dual64>> = wraps
            .iter()
            .map(|w| PathWrap {
                shape: w.shape,
                quadrant: w.quadrant,
                active: w.active,
                origin: w.origin.map(Dual64::from),
                rotation: w.rotation.map(|r| r.map(Dual64::from)),
                range: w.range,
            })
            .collect();
        let length = |p: &[[f64; 3]]| wrap_path(p, &wraps).length;
        for axis in 0..3 {
            let mut pd: Vec<[Dual64; 3]> = c.points.iter().map(|p| p.map(Dual64::from)).collect();
            pd[0][axis] = Dual64::new(c.points[0][axis], 1.0);
            let l = wrap_path(&pd, &dual_wraps).length;
            let h = 1e-6;
            let (mut plus, mut minus) = (c.points.clone(), c.points.clone());
            plus[0][axis] += h;
            minus[0][axis] -= h;
            let (lp, lm) = (length(&plus), length(&minus));
            if (lp - l.re).abs() > 1e-5 || (l.re - lm).abs() > 1e-5 {
                continue; // a choice switches inside the step (which segment or side)
            }
            // central, forward and backward differences: OpenSim's discrete steps (a
            // polygon's piece count, a cylinder's tangent refinement stopping at 0.1°) make
            // the length jump by up to ~1e-9 m, which spoils a difference that straddles one
            let fd = [(lp - lm) / (2.0 * h), (lp - l.re) / h, (l.re - lm) / h];
            let e = fd
                .iter()
                .map(|f| (l.eps - f).abs())
                .fold(f64::INFINITY, f64::min);
            let key = format!(
                "{} {}",
                c.model,
                c.wraps
                    .iter()
                    .map(|w| w.shape.as_str())
                    .collect::<Vec<_>>()
                    .join("+")
            );
            let w = worst.entry(key).or_insert(0.0);
            *w = w.max(e);
            checked += 1;
            assert!(
                e < 2e-3,
                "{} axis {axis}: dual {} vs differences {fd:?}",
                label(c),
                l.eps
            );
        }
    }
    for (k, e) in &worst {
        println!("{k}: worst |dual − finite difference| {e:.1e}");
    }
    assert!(checked > 1500, "{checked}");
}
