//! Scratch: Moco's squat-to-stand solution in ocp's model: inverse-dynamics residual
//! M u̇ + h − Σ Q_i(e) at Moco's knots (u̇ by central differences of Moco's speeds).
use ocp::biomech::osim::load_osim;
use ocp::biomech::ModelSettings;

fn main() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let o = load_osim(&root.join("models/osim/squatToStand_3dof9musc.osim")).unwrap();
    let settings = ModelSettings {
        max_isometric_force_scale: Some(2.0),
        passive_muscle_forces: Some(false),
        active_force_width_scale: Some(1.5),
        ..Default::default()
    };
    let m = o.to_model(&settings);
    let text = std::fs::read_to_string(root.join("docs/peers/moco_squat_to_stand.sto")).unwrap();
    let mut lines = text.lines().skip_while(|l| *l != "endheader").skip(1);
    let cols: Vec<String> = lines.next().unwrap().split('\t').map(String::from).collect();
    let rows: Vec<Vec<f64>> = lines
        .filter(|l| !l.trim().is_empty())
        .map(|l| l.split('\t').map(|x| x.parse().unwrap()).collect())
        .collect();
    let col = |name: &str| cols.iter().position(|c| c.contains(name)).unwrap();
    let qn: Vec<String> = m.coordinates.iter().map(|c| c.name.clone()).collect();
    let qi: Vec<usize> = qn.iter().map(|n| col(&format!("/{n}/value"))).collect();
    let ui: Vec<usize> = qn.iter().map(|n| col(&format!("/{n}/speed"))).collect();
    let ei: Vec<usize> = m.muscles.iter().map(|mu| col(&format!("/forceset/{}", mu.name))).collect();
    println!("coords {qn:?}");
    let mut ss = [0.0; 2];
    let mut worst = 0.0f64;
    for k in 1..rows.len() - 1 {
        let r = &rows[k];
        let dt = rows[k + 1][0] - rows[k - 1][0];
        let q: Vec<f64> = qi.iter().map(|&c| r[c]).collect();
        let u: Vec<f64> = ui.iter().map(|&c| r[c]).collect();
        let ud: Vec<f64> = ui.iter().map(|&c| (rows[k + 1][c] - rows[k - 1][c]) / dt).collect();
        let e: Vec<f64> = ei.iter().map(|&c| r[c]).collect();
        let mut tau = vec![0.0; q.len()];
        m.inverse_dynamics(&q, &u, &ud, &mut tau);
        let mut gf = vec![0.0; q.len()];
        m.muscle_forces(&q, &u, &e, &mut gf);
        let res: Vec<String> = tau.iter().zip(&gf).map(|(t, g)| format!("{:8.3}/{:8.3}", t - g, t)).collect();
        if k % 3 == 0 {
            println!("t={:.2} residual/tau {}", r[0], res.join("  "));
        }
        for j in 0..q.len() {
            ss[0] += (tau[j] - gf[j]).powi(2);
            ss[1] += tau[j].powi(2);
            worst = worst.max((tau[j] - gf[j]).abs());
        }
    }
    println!("rms residual / rms tau = {:.4}, worst {worst:.3}", (ss[0] / ss[1]).sqrt());
}
