//! Helpers shared by the test binaries (`mod common;`).

#![allow(dead_code)]

use ocp::biomech::shoulder::Shoulder;
use ocp::biomech::{load, AnyModel};
use std::path::{Path, PathBuf};

/// The DAS3 shoulder model file of the repository.
pub fn shoulder_file() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("models/shoulder_das3.yaml")
}

/// The DAS3 shoulder, loaded through the common model loader.
pub fn shoulder() -> Shoulder {
    match load(&shoulder_file(), &Default::default()).unwrap() {
        AnyModel::Shoulder(s) => *s,
        AnyModel::Planar(_) => panic!("the shoulder file loads as a spatial model"),
    }
}
