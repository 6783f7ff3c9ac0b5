//! An output directory written as a transaction: `summary.json` is the commit record of a run.
//!
//! A run opens its writing with [`begin_output`], which removes the previous run's record,
//! writes its files (each through [`super::atomic_write`]), and ends with [`commit_output`],
//! which removes the files of the previous run it did not write again and writes the record
//! last, listing the files. So a run killed or failing while writing never leaves a summary that
//! claims files which are missing or belong to another run.

use std::path::Path;

/// The commit record of a run in its output directory.
pub const SUMMARY: &str = "summary.json";

/// Opens a run's writing into `dir` (created if needed): removes the previous run's
/// `summary.json` and returns the files it listed (under `"files"`), for [`commit_output`].
pub fn begin_output(dir: &Path) -> std::io::Result<Vec<String>> {
    std::fs::create_dir_all(dir)?;
    let record = dir.join(SUMMARY);
    let previous = std::fs::read(&record)
        .ok()
        .and_then(|b| serde_json::from_slice::<serde_json::Value>(&b).ok())
        .and_then(|v| {
            v.get("files").and_then(|f| f.as_array()).map(|f| {
                f.iter()
                    .filter_map(|n| n.as_str().map(str::to_string))
                    .collect()
            })
        })
        .unwrap_or_default();
    match std::fs::remove_file(&record) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(e),
        _ => {}
    }
    Ok(previous)
}

/// Ends a run's writing into `dir`: removes the files of `previous` (see [`begin_output`]) that
/// are not among `files` — the plots of another problem, say — and writes `summary` with
/// `"files": files` as `dir/summary.json`, last. Only plain file names are ever removed.
pub fn commit_output(
    dir: &Path,
    previous: &[String],
    files: &[String],
    mut summary: serde_json::Value,
) -> std::io::Result<()> {
    for old in previous {
        let plain = Path::new(old)
            .file_name()
            .is_some_and(|n| n == old.as_str());
        if plain && old != SUMMARY && !files.contains(old) {
            let _ = std::fs::remove_file(dir.join(old));
        }
    }
    if let Some(o) = summary.as_object_mut() {
        o.insert("files".into(), serde_json::json!(files));
    }
    let json = serde_json::to_string_pretty(&summary).expect("serialisable");
    super::atomic_write(&dir.join(SUMMARY), json.as_bytes())
}

/// Removes the temporary files (`NAME.tmpPID`, see [`super::atomic_write`]) that processes
/// which are gone left in `dir`: a run killed while writing leaves one. Files of live
/// processes are kept. Does nothing where `/proc` does not tell which processes live.
pub fn remove_stale_temporaries(dir: &Path) {
    let proc = Path::new("/proc");
    if !proc.join("self").exists() {
        return;
    }
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name();
        let Some(pid) = temporary_owner(&name.to_string_lossy()) else {
            continue;
        };
        let is_file = e.file_type().is_ok_and(|t| t.is_file());
        if is_file && !proc.join(pid.to_string()).exists() {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

/// The process id in a temporary file's name `NAME.tmpPID`, if it is one.
fn temporary_owner(name: &str) -> Option<u32> {
    let (_, pid) = name.rsplit_once(".tmp")?;
    if pid.is_empty() || !pid.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    pid.parse().ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn temporary_names_give_their_owner() {
        assert_eq!(temporary_owner("solution.csv.tmp123"), Some(123));
        assert_eq!(temporary_owner("plots.svg.tmp7"), Some(7));
        assert_eq!(temporary_owner("solution.csv"), None);
        assert_eq!(temporary_owner("a.tmp"), None);
        assert_eq!(temporary_owner("a.tmpx1"), None);
    }

    #[test]
    fn a_commit_lists_its_files_and_removes_only_the_previous_runs_others() {
        let dir = std::env::temp_dir().join(format!("ocp-output-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        for f in ["old.svg", "kept.svg", "mine.txt"] {
            std::fs::write(dir.join(f), "x").unwrap();
        }
        let record = serde_json::json!({"files": ["old.svg", "kept.svg", "../outside"]});
        std::fs::write(dir.join(SUMMARY), record.to_string()).unwrap();
        let previous = begin_output(&dir).unwrap();
        assert_eq!(previous, ["old.svg", "kept.svg", "../outside"]);
        assert!(!dir.join(SUMMARY).exists(), "the old record is gone first");
        let files = vec!["kept.svg".to_string()];
        commit_output(&dir, &previous, &files, serde_json::json!({"status": "x"})).unwrap();
        assert!(!dir.join("old.svg").exists());
        assert!(dir.join("kept.svg").exists() && dir.join("mine.txt").exists());
        let v: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.join(SUMMARY)).unwrap()).unwrap();
        assert_eq!(v["files"], serde_json::json!(["kept.svg"]));
        assert_eq!(v["status"], "x");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
