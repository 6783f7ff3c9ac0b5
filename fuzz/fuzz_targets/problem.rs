//! The problem-file parser and validator: `spec::parse_bytes`, `problem::resolve`, then, for a
//! valid problem, the transcription and one evaluation of the NLP at its starting point. The
//! file sits in a folder that does not exist, so relative data and model files are missing.
#![no_main]
use libfuzzer_sys::fuzz_target;
use ocp::nlp::Nlp;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    // plan meshes against 256 MiB (libFuzzer's RSS limit is 2 GiB)
    std::env::set_var("OCP_MEMORY_LIMIT", "256M");
    let path = Path::new("/nonexistent-ocp-fuzz/problem.yaml");
    let Ok(problem) = ocp::spec::parse_bytes(data, path).and_then(|f| ocp::problem::resolve(&f))
    else {
        return;
    };
    let Ok(mut tr) = ocp::transcription::Transcription::new(&problem) else {
        return;
    };
    let x = tr.x0.clone();
    let mut g = vec![0.0; tr.num_constraints()];
    let _ = tr.objective(&x, true);
    let _ = tr.constraints(&x, false, &mut g);
    let mut grad = vec![0.0; tr.num_variables()];
    let _ = tr.gradient(&x, false, &mut grad);
    let mut jac = vec![0.0; tr.jacobian_nonzeros()];
    let _ = tr.jacobian_values(&x, false, &mut jac);
});
