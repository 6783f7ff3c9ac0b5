//! Times one derivative evaluation of a problem's NLP (development aid).
use ocp::nlp::Nlp;
use std::time::Instant;
fn main() {
    let path = std::env::args()
        .nth(1)
        .unwrap_or("problems/squat.yaml".into());
    let (_, p) = ocp::driver::load(path.as_ref(), &Default::default()).unwrap();
    let mut tr = ocp::transcription::Transcription::new(&p).unwrap();
    let x = tr.x0.clone();
    let (n, m) = (tr.num_variables(), tr.num_constraints());
    let mut g = vec![0.0; m];
    let mut gr = vec![0.0; n];
    let mut j = vec![0.0; tr.jacobian_nonzeros()];
    let mut h = vec![0.0; tr.hessian_nonzeros()];
    let lam = vec![0.5; m];
    for (name, f) in [
        ("objective", 0usize),
        ("gradient", 1),
        ("constraints", 2),
        ("jacobian", 3),
        ("hessian", 4),
    ] {
        let t = Instant::now();
        let reps = 20;
        for _ in 0..reps {
            match f {
                0 => {
                    tr.objective(&x, true).unwrap();
                }
                1 => tr.gradient(&x, true, &mut gr).unwrap(),
                2 => tr.constraints(&x, true, &mut g).unwrap(),
                3 => tr.jacobian_values(&x, true, &mut j).unwrap(),
                _ => tr.hessian_values(&x, true, 1.0, &lam, &mut h).unwrap(),
            }
        }
        println!(
            "{name}: {:.3} ms",
            t.elapsed().as_secs_f64() * 1e3 / reps as f64
        );
    }
}
