use ocp::biomech::{load, AnyModel};
use std::path::Path;
#[test]
fn scan() {
    let f = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/shoulder_das3.yaml");
    let s = match load(&f, &Default::default()).unwrap() {
        AnyModel::Shoulder(s) => *s,
        _ => panic!(),
    };
    for (pname, base) in [
        (
            "mid",
            s.coordinates
                .iter()
                .map(|c| 0.5 * (c.range.0 + c.range.1))
                .collect::<Vec<f64>>(),
        ),
        ("eq", ocp::biomech::shoulder::das3_equilibrium()),
    ] {
        for j in 0..11 {
            let c = &s.coordinates[j];
            let n = 2000;
            let mut prev: Option<Vec<f64>> = None;
            let mut prevd: Option<Vec<f64>> = None;
            for k in 0..=n {
                let mut q = base.clone();
                q[j] = c.range.0 + (c.range.1 - c.range.0) * k as f64 / n as f64;
                let kin = s.kinematics(&q);
                let l: Vec<f64> = (0..s.elements.len())
                    .map(|i| s.element_length(&kin, i))
                    .collect();
                if let Some(p) = &prev {
                    let d: Vec<f64> = l.iter().zip(p).map(|(a, b)| a - b).collect();
                    if let Some(pd) = &prevd {
                        for i in 0..l.len() {
                            if (d[i] - pd[i]).abs() > 2e-4 {
                                println!("JUMP {pname} {} {} at {:.2} deg: {:.5} -> {:.5} (dl {:.2e} vs {:.2e})", s.elements[i].name, c.name, q[j].to_degrees(), p[i], l[i], d[i], pd[i]);
                            }
                        }
                    }
                    prevd = Some(d);
                }
                prev = Some(l);
            }
        }
    }
}
