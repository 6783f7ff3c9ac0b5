//! The problem-file parser and validator: `spec::parse_str` then `problem::resolve`.
//! The file sits in a folder that does not exist, so relative data and model files are missing.
#![no_main]
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let path = Path::new("/nonexistent-ocp-fuzz/problem.yaml");
    let _ = ocp::spec::parse_bytes(data, path).and_then(|f| ocp::problem::resolve(&f));
});
