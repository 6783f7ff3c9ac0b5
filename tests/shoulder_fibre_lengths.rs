//! The girdle's fibre lengths (issue: the shoulder as a biomechanist would test it): DAS3's
//! tabulated optimal fibre and tendon slack lengths against its own path geometry, and the
//! model key `fibre_lengths: at_reference` that rescales them to it.

mod common;
use ocp::biomech::shoulder::Shoulder;
use ocp::biomech::{load, AnyModel};
use ocp::inverse::shoulder::{run, ElevationSpec, ShoulderInverseSpec};
use ocp::inverse::Criterion;
use std::path::{Path, PathBuf};

/// models/shoulder_das3_overhead.yaml with its `fibre_lengths:` line set to `mode`, written
/// into a folder of the calling test's own (`test`: the tests run in parallel).
fn overhead(test: &str, mode: &str) -> (PathBuf, Shoulder) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let src = std::fs::read_to_string(root.join("models/shoulder_das3_overhead.yaml")).unwrap();
    let text = src
        .replace(
            "tables: das3",
            &format!("tables: {}", root.join("models/das3").display()),
        )
        .replace(
            "fibre_lengths: at_reference",
            &format!("fibre_lengths: {mode}"),
        );
    assert!(text.contains(&format!("fibre_lengths: {mode}")));
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("shoulder-fibres-{test}-{mode}"));
    std::fs::create_dir_all(&d).unwrap();
    let f = d.join("shoulder.yaml");
    std::fs::write(&f, text).unwrap();
    match load(&f, &Default::default()).unwrap() {
        AnyModel::Shoulder(s) => (f, *s),
        AnyModel::Musculoskeletal(_) => panic!("a shoulder file"),
    }
}

/// Normalised fibre length (l_path − l_ts) / l_opt of every element at `q` (rigid tendon).
fn fibre_lengths(s: &Shoulder, q: &[f64]) -> Vec<f64> {
    let k = s.kinematics(q);
    (0..s.elements.len())
        .map(|i| {
            let e = &s.elements[i];
            (s.element_length(&k, i) - e.tendon_slack_length) / e.optimal_fiber_length
        })
        .collect()
}

/// DAS3's tables put the rhomboids far below and the serratus far above their optimal
/// lengths at the DAS3 equilibrium; `at_reference` puts every fibre at 1 there, with the
/// tables' fibre-to-tendon ratio and the geometry unchanged.
#[test]
fn at_reference_puts_every_fibre_at_its_optimal_length_at_the_equilibrium() {
    let (_, tables) = overhead("optimum", "tables");
    let (_, scaled) = overhead("optimum", "at_reference");
    let q = ocp::biomech::shoulder::das3_equilibrium();
    let before = fibre_lengths(&tables, &q);
    let after = fibre_lengths(&scaled, &q);
    let of = |name: &str| tables.elements.iter().position(|e| e.name == name).unwrap();
    println!(
        "tables at the equilibrium: rhomboid_5 {:.2}, serr_ant_4 {:.2}",
        before[of("rhomboid_5")],
        before[of("serr_ant_4")]
    );
    assert!(before[of("rhomboid_5")] < 0.5 && before[of("serr_ant_4")] > 1.5);
    let (kt, ks) = (tables.kinematics(&q), scaled.kinematics(&q));
    for (i, (a, b)) in tables.elements.iter().zip(&scaled.elements).enumerate() {
        assert!((after[i] - 1.0).abs() < 1e-12, "{}: {}", a.name, after[i]);
        let ratio =
            |e: &ocp::biomech::shoulder::Element| e.tendon_slack_length / e.optimal_fiber_length;
        assert!(
            (ratio(a) - ratio(b)).abs() < 1e-12 * ratio(a).max(1.0),
            "{}",
            a.name
        );
        assert_eq!(tables.element_length(&kt, i), scaled.element_length(&ks, i));
        assert_eq!(a.max_isometric_force, b.max_isometric_force);
    }
}

/// The slow frontal-plane abduction to 150° (coarse frames), without and with 2 kg: unloaded
/// the girdle muscles carry it without residual moments; with 2 kg the rescaled lengths cut
/// the residual the tables' lengths need by a third or more.
#[test]
fn rescaled_fibres_let_the_girdle_muscles_carry_the_abduction() {
    let largest = |s: &Shoulder, f: &Path, hand: f64| {
        let spec = ShoulderInverseSpec {
            motion: ElevationSpec {
                plane_deg: 0.0,
                from_deg: 20.0,
                to_deg: 150.0,
                raise_s: 2.0,
                lower_s: None,
                axial_deg: 0.0,
                elbow_deg: 5.0,
                forearm_deg: 81.441,
            },
            hand_load_kg: hand,
            step_s: 0.1,
            criterion: Criterion::SquaredStress,
            ..ShoulderInverseSpec::defaults(f.to_path_buf())
        };
        let r = run(s, &spec, |_, _, _| {}).unwrap();
        r.frames
            .iter()
            .flat_map(|f| f.residuals.iter().map(|v| v.abs()))
            .fold(0.0, f64::max)
    };
    let (ft, tables) = overhead("girdle", "tables");
    let (fs, scaled) = overhead("girdle", "at_reference");
    let unloaded = largest(&scaled, &fs, 0.0);
    let (t2, s2) = (largest(&tables, &ft, 2.0), largest(&scaled, &fs, 2.0));
    println!(
        "largest residual: unloaded {unloaded:.3} N·m; 2 kg: tables {t2:.2}, rescaled {s2:.2} N·m"
    );
    assert!(unloaded <= 1.0, "{unloaded}");
    assert!(s2 < 0.67 * t2, "2 kg: tables {t2}, rescaled {s2}");
}
