//! The files a problem refers to that a layer above `problem` loads: resolution asks its
//! [`Sources`] before reading a `track.file` or `guess.file` itself. The driver passes the
//! shoulder's inverse tasks this way (it runs a task and hands over its motion or its IFDO
//! path); [`resolve`](super::resolve) passes [`FilesOnly`].

use super::Table;
use crate::motion::Recording;
use std::path::Path;

/// Already loaded, or loadable, sources of a problem's recordings and guess tables.
pub trait Sources {
    /// True when `path` (a `track.file` or `guess.file`, joined to the problem's directory)
    /// comes from here rather than being read as a recording or table.
    fn provides(&self, path: &Path) -> bool;
    /// The motion recording of `path`, a `track.file` this provides; the message of an error
    /// is reported at that field.
    fn recording(&self, path: &Path) -> Result<Recording, String>;
    /// The initial-guess table of `path`, a `guess.file` this provides, for a problem whose
    /// shoulder has reserve actuators of strength `reserve` (0: none, or no shoulder); the
    /// message of an error is reported at that field.
    fn guess_table(&self, path: &Path, reserve: f64) -> Result<Table, String>;
}

/// No sources: every file is read as a recording or a table.
#[derive(Debug, Clone, Copy, Default)]
pub struct FilesOnly;

impl Sources for FilesOnly {
    fn provides(&self, _: &Path) -> bool {
        false
    }
    fn recording(&self, path: &Path) -> Result<Recording, String> {
        Err(format!("{} is not a loaded source", path.display()))
    }
    fn guess_table(&self, path: &Path, _: f64) -> Result<Table, String> {
        Err(format!("{} is not a loaded source", path.display()))
    }
}
