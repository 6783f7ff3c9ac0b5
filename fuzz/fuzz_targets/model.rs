//! The model-file loader: `biomech::load_model_str`, then the model's kinematics and dynamics
//! at its default posture when it loads.
#![no_main]
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let Ok(src) = std::str::from_utf8(data) else {
        return;
    };
    let path = Path::new("/nonexistent-ocp-fuzz/model.yaml");
    let settings = ocp::biomech::ModelSettings::default();
    if let Ok(m) = ocp::biomech::load_model_str(src, path, &settings) {
        let n = m.ndof();
        let q = vec![0.1; n];
        let u = vec![0.2; n];
        let a = vec![0.5; m.muscles.len()];
        let mut udot = vec![0.0; n];
        m.accelerations::<f64>(&q, &u, &a, &mut udot);
    }
});
