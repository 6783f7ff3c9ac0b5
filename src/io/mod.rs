//! The leaf of the pipeline: located input errors, bounded reading of input files and atomic
//! writing of output files. It imports nothing else of the crate, so every layer can use it.
//!
//! - [`SpecError`]: a bad input file — file, 1-based line and column, field path, message.
//! - [`Locator`]: where each field of a YAML file is (field path → line and column).
//! - [`read_limited`]: reads a regular file of bounded size; directories, devices and FIFOs are
//!   refused before anything is opened for reading, so no input can block or exhaust memory.
//! - [`atomic_write`]: writes through a temporary file and a rename, so a killed run leaves
//!   each output either as it was or complete.

mod locate;
mod output;

pub use locate::{Locator, MAX_DEPTH};
pub use output::{begin_output, commit_output, remove_stale_temporaries, SUMMARY};

use std::io::Write;
use std::path::{Path, PathBuf};

/// Largest problem or model file read (bytes).
pub const MAX_FILE_SIZE: usize = 16 << 20;

/// Largest recording or data table read (bytes).
pub const MAX_TABLE_SIZE: u64 = 64 << 20;

/// A bad input file: where and what.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}:{line}:{column}: {}{message}", file.display(), if path.is_empty() { String::new() } else { format!("{path}: ") })]
pub struct SpecError {
    /// The file.
    pub file: PathBuf,
    /// 1-based line.
    pub line: usize,
    /// 1-based column.
    pub column: usize,
    /// Field path, e.g. `phases[1].dynamics.v` (empty when no field is known, e.g. for a
    /// badly indented line).
    pub path: String,
    /// What is wrong.
    pub message: String,
}

impl SpecError {
    /// An error about the file as a whole (line 1, column 1, no field).
    pub fn whole_file(file: &Path, message: impl Into<String>) -> SpecError {
        SpecError {
            file: file.to_path_buf(),
            line: 1,
            column: 1,
            path: String::new(),
            message: message.into(),
        }
    }
}

/// Reads at most `limit` bytes of a regular file: a directory, a device such as `/dev/zero` or
/// a FIFO is refused before it is opened (opening a FIFO for reading blocks until a writer
/// comes), and a file longer than `limit` (also one that grows while being read) is refused
/// after `limit + 1` bytes, so no input can exhaust memory or block. The error is a message for
/// the caller to place (`what` names the kind of file).
pub fn read_limited(path: &Path, limit: u64, what: &str) -> Result<Vec<u8>, String> {
    use std::io::Read;
    let cannot = |e: std::io::Error| format!("cannot read the {what}: {e}");
    // stat first: it does not open the file, so a FIFO is seen before anything blocks on it
    check_regular(&std::fs::metadata(path).map_err(cannot)?, what)?;
    let f = std::fs::File::open(path).map_err(cannot)?;
    // and again on what was opened, in case the path changed in between
    let meta = f.metadata().map_err(cannot)?;
    check_regular(&meta, what)?;
    if meta.len() > limit {
        return Err(format!(
            "the {what} is {} bytes; at most {limit} bytes are allowed",
            meta.len()
        ));
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    f.take(limit + 1).read_to_end(&mut bytes).map_err(cannot)?;
    if bytes.len() as u64 > limit {
        return Err(format!(
            "the {what} is more than {limit} bytes; at most {limit} bytes are allowed"
        ));
    }
    Ok(bytes)
}

fn check_regular(meta: &std::fs::Metadata, what: &str) -> Result<(), String> {
    if meta.is_dir() {
        return Err(format!("cannot read the {what}: it is a directory"));
    }
    if !meta.is_file() {
        return Err(format!("cannot read the {what}: it is not a regular file"));
    }
    Ok(())
}

/// An advisory lock on an output directory (`DIR/.ocp.lock`), held while this value lives:
/// two runs writing into one directory would mix their files.
#[derive(Debug)]
pub struct DirLock {
    _file: std::fs::File,
}

/// Why an output directory could not be locked.
#[derive(Debug, thiserror::Error)]
pub enum LockError {
    /// Another run holds the lock.
    #[error("the output directory {0} is in use by another ocp run")]
    InUse(PathBuf),
    /// The output path names something that is not a directory.
    #[error("the output directory {0} is a file, not a directory")]
    NotADirectory(PathBuf),
    /// The directory or its lock file could not be created.
    #[error("cannot write into the output directory {path}: {cause}")]
    Io {
        /// The directory.
        path: PathBuf,
        /// The error (not a `source`: the message says it once).
        cause: std::io::Error,
    },
}

/// Creates `dir` if needed and locks it for this run (see [`DirLock`]), before any work is
/// done: a directory that cannot be written, or a path that is a file, fails here.
pub fn lock_dir(dir: &Path) -> Result<DirLock, LockError> {
    let io = |cause| LockError::Io {
        path: dir.to_path_buf(),
        cause,
    };
    if std::fs::metadata(dir).is_ok_and(|m| !m.is_dir()) {
        return Err(LockError::NotADirectory(dir.to_path_buf()));
    }
    std::fs::create_dir_all(dir).map_err(io)?;
    let file = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(dir.join(".ocp.lock"))
        .map_err(io)?;
    match file.try_lock() {
        Ok(()) => {
            remove_stale_temporaries(dir);
            Ok(DirLock { _file: file })
        }
        Err(std::fs::TryLockError::WouldBlock) => Err(LockError::InUse(dir.to_path_buf())),
        Err(std::fs::TryLockError::Error(e)) => Err(io(e)),
    }
}

/// Writes `bytes` to `path` through a temporary file (`path.tmpPID`) and a rename; when
/// writing fails (a full disk, say) the temporary file is removed, and `path` is as it was.
pub fn atomic_write(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let tmp = path.with_extension(format!(
        "{}.tmp{}",
        path.extension().and_then(|e| e.to_str()).unwrap_or(""),
        std::process::id()
    ));
    let written = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_locked_directory_is_refused_until_released() {
        let dir = std::env::temp_dir().join(format!("ocp-lock-{}", std::process::id()));
        let first = super::lock_dir(&dir).expect("first lock");
        let second = super::lock_dir(&dir);
        assert!(
            matches!(second, Err(super::LockError::InUse(ref p)) if p == &dir),
            "{second:?}"
        );
        drop(first);
        // a child that another test forks at this moment holds a copy of the lock's file
        // descriptor until it execs (flock locks belong to the open file): wait that out
        let again = (0..200).find_map(|_| match super::lock_dir(&dir) {
            Ok(l) => Some(l),
            Err(_) => {
                std::thread::sleep(std::time::Duration::from_millis(10));
                None
            }
        });
        assert!(again.is_some(), "still locked 2 s after release");
        drop(again);
        let file = dir.join("a_file");
        std::fs::write(&file, "x").expect("write");
        assert!(matches!(
            super::lock_dir(&file),
            Err(super::LockError::NotADirectory(_))
        ));
        let _ = std::fs::remove_dir_all(&dir);
    }

    use super::*;

    #[test]
    fn directories_and_devices_are_refused_before_reading() {
        let dir = std::env::temp_dir();
        let e = read_limited(&dir, 10, "file").unwrap_err();
        assert!(e.contains("it is a directory"), "{e}");
        let e = read_limited(Path::new("/dev/zero"), 10, "file").unwrap_err();
        assert!(e.contains("not a regular file"), "{e}");
    }

    #[test]
    fn a_fifo_is_refused_without_blocking() {
        let p = std::env::temp_dir().join(format!("ocp_io_fifo_{}", std::process::id()));
        let _ = std::fs::remove_file(&p);
        let made = std::process::Command::new("mkfifo").arg(&p).status();
        if !made.map(|s| s.success()).unwrap_or(false) {
            panic!("mkfifo is needed for this test");
        }
        // if the check came after open(), this call would block forever: run it on a thread
        // and give it a generous time
        let q = p.clone();
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || tx.send(read_limited(&q, 10, "file")).unwrap());
        let got = rx.recv_timeout(std::time::Duration::from_secs(20));
        let _ = std::fs::remove_file(&p);
        let e = got.expect("reading a FIFO blocked").unwrap_err();
        assert!(e.contains("not a regular file"), "{e}");
    }

    #[test]
    fn limits_and_atomic_writes() {
        let p = std::env::temp_dir().join(format!("ocp_io_{}.txt", std::process::id()));
        atomic_write(&p, b"0123456789").unwrap();
        assert_eq!(read_limited(&p, 10, "file").unwrap(), b"0123456789");
        let e = read_limited(&p, 9, "file").unwrap_err();
        assert!(e.contains("is 10 bytes; at most 9"), "{e}");
        let _ = std::fs::remove_file(&p);
    }
}
