//! The log directory's size budget (`depthhold run --log-max-mb`): a day of 50 Hz tick rows
//! and a `.tlog` is more than a gigabyte, and a companion computer's SD card must not fill.
//! Owns the rule, over the directory's `depthhold-*` files: while they exceed the budget, the
//! oldest (by modification time) that the running logger does not hold open are removed; if
//! the open ones alone pass half of it, the logger is told to rotate them (each becomes its
//! `.1`, so a run keeps its newest half-budget and the half before it). The logger thread
//! applies it every second.

use std::fs;
use std::path::{Path, PathBuf};
use std::time::SystemTime;

/// The prefix of every file a run writes (`logger::run_stem`).
const PREFIX: &str = "depthhold-";

/// What one look did.
#[derive(Debug, Default, PartialEq, Eq)]
pub struct Enforced {
    pub removed: Vec<PathBuf>,
    /// Bytes of the directory's log files after the removals.
    pub total: u64,
    /// The open files alone pass half the budget: rotate them.
    pub rotate: bool,
}

/// Apply `budget` bytes to `dir`, never removing a file of `open`.
pub fn enforce(dir: &Path, budget: u64, open: &[&Path]) -> Enforced {
    let Ok(entries) = fs::read_dir(dir) else {
        return Enforced::default();
    };
    let mut files: Vec<(SystemTime, PathBuf, u64)> = entries
        .filter_map(Result::ok)
        .filter(|e| e.file_name().to_string_lossy().starts_with(PREFIX))
        .filter_map(|e| {
            let m = e.metadata().ok().filter(fs::Metadata::is_file)?;
            Some((
                m.modified().unwrap_or(SystemTime::UNIX_EPOCH),
                e.path(),
                m.len(),
            ))
        })
        .collect();
    files.sort();
    let mut total: u64 = files.iter().map(|f| f.2).sum();
    let mut removed = Vec::new();
    for (_, path, len) in &files {
        if total <= budget {
            break;
        }
        if open.contains(&path.as_path()) {
            continue;
        }
        if fs::remove_file(path).is_ok() {
            total -= len;
            removed.push(path.clone());
        }
    }
    let open_total: u64 = files
        .iter()
        .filter(|(_, path, _)| open.contains(&path.as_path()))
        .map(|f| f.2)
        .sum();
    Enforced {
        removed,
        total,
        rotate: open_total > budget / 2,
    }
}

/// Where an open file goes when it is rotated: `NAME.1`.
pub fn rotated(path: &Path) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".1");
    path.with_file_name(name)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    fn file(dir: &Path, name: &str, len: usize, age_s: u64) -> PathBuf {
        let p = dir.join(name);
        fs::write(&p, vec![b'x'; len]).unwrap();
        let when = SystemTime::now() - Duration::from_secs(age_s);
        fs::File::options()
            .write(true)
            .open(&p)
            .unwrap()
            .set_modified(when)
            .unwrap();
        p
    }

    #[test]
    fn the_oldest_runs_go_first_and_the_open_files_stay() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let oldest = file(d, "depthhold-20260101-000000.csv", 400, 300);
        let older = file(d, "depthhold-20260102-000000.tlog", 400, 200);
        let open = file(d, "depthhold-20260103-000000.csv", 300, 0);
        let other = file(d, "depthhold.parm", 5000, 400);
        let done = enforce(d, 800, &[open.as_path()]);
        assert_eq!(done.removed, [oldest]);
        assert_eq!((done.total, done.rotate), (700, false));
        assert!(
            older.exists() && open.exists() && other.exists(),
            "not ours: kept"
        );
        // Within budget: nothing more.
        assert_eq!(enforce(d, 800, &[open.as_path()]).removed.len(), 0);
        // The open file alone over the budget: the rest goes, and it is to be rotated (as it
        // is past half of it).
        let done = enforce(d, 200, &[open.as_path()]);
        assert_eq!(done.removed, [older]);
        assert!(done.rotate && open.exists());
        assert!(
            enforce(d, 500, &[open.as_path()]).rotate,
            "300 of 500: past half"
        );
        assert!(
            !enforce(d, 700, &[open.as_path()]).rotate,
            "300 of 700: not yet"
        );
        assert_eq!(rotated(&open), d.join("depthhold-20260103-000000.csv.1"));
    }

    #[test]
    fn a_missing_directory_is_no_error() {
        let done = enforce(Path::new("/nonexistent/depthhold-logs"), 1, &[]);
        assert_eq!(done, Enforced::default());
    }
}
