use ocp::biomech::{load, AnyModel};
use std::path::Path;
#[test]
fn inside() {
    let f = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/shoulder_das3.yaml");
    let s = match load(&f, &Default::default()).unwrap() {
        AnyModel::Shoulder(s) => *s,
        _ => panic!(),
    };
    let base = ocp::biomech::shoulder::das3_equilibrium();
    let i = s
        .elements
        .iter()
        .position(|e| e.name == "serr_ant_4")
        .unwrap();
    let e = &s.elements[i];
    for deg in [33.9, 33.98, 34.0, 34.05, 34.1] {
        let mut q = base.clone();
        q[2] = f64::to_radians(deg);
        let k = s.kinematics(&q);
        let p = s.tree.position(&k, e.path[0].0, e.path[0].1);
        println!(
            "SC_x {deg}: F(origin) = {:.6}, length {:.5}",
            s.ellipsoid_value(p),
            s.element_length(&k, i)
        );
    }
    // fraction of the sweeps with the origin inside, per serratus element
    for e in s.elements.iter().filter(|e| e.group == "serr_ant") {
        let mut inside = 0;
        let mut n = 0;
        for j in 0..6 {
            let c = &s.coordinates[j];
            for k in 0..=50 {
                let mut q = base.clone();
                q[j] = c.range.0 + (c.range.1 - c.range.0) * k as f64 / 50.0;
                let kin = s.kinematics(&q);
                let p = s.tree.position(&kin, e.path[0].0, e.path[0].1);
                n += 1;
                if s.ellipsoid_value(p) <= 0.0 {
                    inside += 1;
                }
            }
        }
        println!(
            "{} origin inside in {inside}/{n} one-DOF girdle sweeps from the equilibrium",
            e.name
        );
    }
}
