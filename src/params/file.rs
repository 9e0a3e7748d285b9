//! `.parm` files in MAVProxy's format: `NAME value` per line, `#` comments; `,` or `=` also
//! separate (Mission Planner's `NAME,value`). Loading is strict — a line that does not parse,
//! an unknown name, a duplicate or an out-of-range value stops with `file:line: reason`, so a
//! typo never flies. Saving is atomic: temp file in the same directory, fsync, rename, fsync of
//! the directory, so a crash at any moment leaves the old file or the new one, never a torn one.

use super::{ParamError, ParamStore, format_value};
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Why a file could not be loaded or saved. Displays as `file:line: reason`.
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}:{line}: {reason}")]
    Line {
        path: PathBuf,
        line: usize,
        reason: String,
    },
    #[error("{path}: {source}")]
    Rule { path: PathBuf, source: ParamError },
}

/// One parsed assignment of a file.
#[derive(Debug, Clone, PartialEq)]
pub struct Assignment {
    pub line: usize,
    pub name: String,
    pub value: f32,
}

/// Parse the text of a `.parm` file into assignments (syntax only; names are not checked).
pub fn parse(text: &str) -> Result<Vec<Assignment>, (usize, String)> {
    let mut out = Vec::new();
    for (n, raw) in text.lines().enumerate() {
        let line = n + 1;
        let body = raw.trim();
        if body.is_empty() || body.starts_with('#') {
            continue;
        }
        let tokens: Vec<&str> = body
            .split(|c: char| c == ',' || c == '=' || c.is_whitespace())
            .filter(|t| !t.is_empty())
            .collect();
        let tokens: &[&str] = match tokens.as_slice() {
            [name, value, flag] if flag.eq_ignore_ascii_case("@READONLY") => &[name, value],
            t => t,
        };
        let [name, value] = tokens else {
            return Err((line, format!("expected `NAME value`, found {body:?}")));
        };
        if name.len() > 16 || !name.is_ascii() {
            return Err((
                line,
                format!("{name}: a parameter name is at most 16 ASCII characters"),
            ));
        }
        let value = parse_number(value)
            .ok_or_else(|| (line, format!("{name}: {value:?} is not a number")))?;
        out.push(Assignment {
            line,
            name: (*name).to_string(),
            value,
        });
    }
    Ok(out)
}

fn parse_number(s: &str) -> Option<f32> {
    if let Some(hex) = s.strip_prefix("0x").or_else(|| s.strip_prefix("0X")) {
        return i64::from_str_radix(hex, 16).ok().map(|v| v as f32);
    }
    s.parse::<f32>().ok()
}

/// Largest text file (`.parm`, scenario, model) read (bytes).
pub const MAX_TEXT_BYTES: u64 = 4 << 20;

/// The text of a regular file of at most [`MAX_TEXT_BYTES`]: a path to a device, a pipe or a
/// directory (`/dev/zero`, `/dev/stdin`) is refused instead of being read for ever.
pub fn read_text(path: &Path) -> std::io::Result<String> {
    use std::io::{Error, ErrorKind, Read};
    let file = fs::File::open(path)?;
    let meta = file.metadata()?;
    if !meta.is_file() {
        return Err(Error::new(ErrorKind::InvalidInput, "not a regular file"));
    }
    let too_big = || {
        Error::new(
            ErrorKind::InvalidData,
            format!("larger than {MAX_TEXT_BYTES} bytes"),
        )
    };
    if meta.len() > MAX_TEXT_BYTES {
        return Err(too_big());
    }
    let mut text = String::new();
    file.take(MAX_TEXT_BYTES + 1).read_to_string(&mut text)?;
    if text.len() as u64 > MAX_TEXT_BYTES {
        return Err(too_big());
    }
    Ok(text)
}

/// Load a file into `store`, all or nothing. Read-only parameters in the file (a status that a
/// ground station's `param save` wrote out) are skipped; everything else must be valid.
pub fn load(path: &Path, store: &mut ParamStore) -> Result<(), FileError> {
    let text = read_text(path).map_err(|source| FileError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    load_str(path, &text, store)
}

/// As `load`, from text already read (`path` is only used in messages).
pub fn load_str(path: &Path, text: &str, store: &mut ParamStore) -> Result<(), FileError> {
    let line_err = |line, reason| FileError::Line {
        path: path.to_path_buf(),
        line,
        reason,
    };
    let assignments = parse(text).map_err(|(line, reason)| line_err(line, reason))?;
    let mut first_line = vec![0usize; store.len()];
    let mut values = Vec::with_capacity(assignments.len());
    for a in &assignments {
        let Some(index) = store.index_of(&a.name) else {
            return Err(line_err(a.line, format!("{}: no such parameter", a.name)));
        };
        let def = store.def(index).expect("index from index_of");
        if def.read_only {
            continue;
        }
        if first_line[index] != 0 {
            let first = first_line[index];
            return Err(line_err(
                a.line,
                format!("{} is set twice (first on line {first})", a.name),
            ));
        }
        first_line[index] = a.line;
        ParamStore::validate(def, a.value).map_err(|e| line_err(a.line, e.to_string()))?;
        values.push((index, a.value));
    }
    store.set_all(&values).map_err(|source| FileError::Rule {
        path: path.to_path_buf(),
        source,
    })
}

/// The text of a file holding every writable parameter of `store`, in index order.
pub fn render(store: &ParamStore, header: &str) -> String {
    let mut out = String::new();
    for line in header.lines() {
        out.push_str("# ");
        out.push_str(line);
        out.push('\n');
    }
    for (d, v) in store.defs().iter().zip(store.values()) {
        if d.read_only {
            continue;
        }
        out.push_str(&format!("{:<16} {}\n", d.name, format_value(d.kind, *v)));
    }
    out
}

/// Save `store` to `path` atomically.
pub fn save(path: &Path, store: &ParamStore, header: &str) -> Result<(), FileError> {
    write_atomic(path, render(store, header).as_bytes(), || {})
}

/// Remove the temporary files that [`write_atomic`] leaves beside `path` when its process
/// is killed between creating and renaming one (`.NAME.tmpPID`), unless that process is
/// still running; returns how many were removed. Without this every kill in mid-save would
/// leave one behind for good.
pub fn remove_stale_temps(path: &Path) -> usize {
    let (Some(dir), Some(name)) = (path.parent(), path.file_name()) else {
        return 0;
    };
    let dir = if dir.as_os_str().is_empty() {
        Path::new(".")
    } else {
        dir
    };
    let prefix = format!(".{}.tmp", name.to_string_lossy());
    let Ok(entries) = fs::read_dir(dir) else {
        return 0;
    };
    let mut removed = 0;
    for entry in entries.filter_map(Result::ok) {
        let file = entry.file_name();
        let Some(pid) = file
            .to_string_lossy()
            .strip_prefix(&prefix)
            .map(str::to_owned)
        else {
            continue;
        };
        let Ok(pid) = pid.parse::<u32>() else {
            continue;
        };
        let alive = pid != std::process::id() && Path::new(&format!("/proc/{pid}")).exists();
        if !alive && fs::remove_file(entry.path()).is_ok() {
            removed += 1;
        }
    }
    removed
}

/// Write `bytes` to `path` so that a crash leaves the old or the new content, never a mix:
/// write a temp file beside it, fsync it, (`before_rename` runs here — a test seam), rename it
/// over `path`, fsync the directory.
pub fn write_atomic(
    path: &Path,
    bytes: &[u8],
    before_rename: impl FnOnce(),
) -> Result<(), FileError> {
    let io = |source| FileError::Io {
        path: path.to_path_buf(),
        source,
    };
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let file_name = path.file_name().ok_or_else(|| {
        io(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            "not a file path",
        ))
    })?;
    let tmp = dir.join(format!(
        ".{}.tmp{}",
        file_name.to_string_lossy(),
        std::process::id()
    ));
    let result = (|| {
        let mut f = fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        drop(f);
        before_rename();
        fs::rename(&tmp, path)?;
        // Make the rename itself durable.
        fs::File::open(&dir)?.sync_all()?;
        Ok(())
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result.map_err(io)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::key;

    fn tmpdir() -> tempfile::TempDir {
        tempfile::tempdir().expect("temp dir")
    }

    #[test]
    fn a_device_a_directory_or_a_huge_file_is_refused_not_read_for_ever() {
        let mut s = ParamStore::daemon();
        for path in ["/dev/zero", "/dev/null", "/tmp"] {
            let e = load(Path::new(path), &mut s).unwrap_err().to_string();
            assert!(e.contains("not a regular file"), "{path}: {e}");
        }
        let dir = tmpdir();
        let big = dir.path().join("big.parm");
        fs::write(&big, "# x\n".repeat((MAX_TEXT_BYTES / 4 + 1) as usize)).unwrap();
        let e = load(&big, &mut s).unwrap_err().to_string();
        assert!(e.contains("larger than"), "{e}");
        assert_eq!(s.values(), ParamStore::daemon().values(), "nothing changed");
    }

    #[test]
    fn round_trip_keeps_every_value() {
        let dir = tmpdir();
        let path = dir.path().join("dh.parm");
        let mut s = ParamStore::daemon();
        s.set(key::DH_K3, 77.25).unwrap();
        s.set(key::DH_LAW, 2.0).unwrap();
        s.set(key::DH_BL_EPS, 0.1).unwrap();
        save(&path, &s, "test").unwrap();
        let mut back = ParamStore::daemon();
        load(&path, &mut back).unwrap();
        for (a, b) in s.values().iter().zip(back.values()) {
            assert_eq!(a.to_bits(), b.to_bits());
        }
    }

    #[test]
    fn reads_mavproxy_and_mission_planner_formats() {
        let text = "# saved by MAVProxy\nDH_K1            1.500000\nDH_K2,3.0\n\n  DH_LAW 0x1\nDH_STATE 1.000000\n";
        let mut s = ParamStore::daemon();
        load_str(Path::new("x.parm"), text, &mut s).unwrap();
        assert_eq!(s.get(key::DH_K1), 1.5);
        assert_eq!(s.get(key::DH_K2), 3.0);
        assert_eq!(s.get(key::DH_LAW), 1.0);
    }

    #[test]
    fn bad_lines_stop_with_file_and_line() {
        let cases = [
            ("DH_K1 1\nDH_KK 2\n", ":2:", "DH_KK"),
            ("DH_K1 1\n\nDH_K2 two\n", ":3:", "not a number"),
            ("DH_K1 1e9\n", ":1:", "range"),
            ("DH_K1 1\nDH_K1 2\n", ":2:", "twice"),
            ("DH_K1\n", ":1:", "NAME value"),
            ("DH_LAW 0.5\n", ":1:", "integer"),
        ];
        for (text, at, why) in cases {
            let mut s = ParamStore::daemon();
            let before = s.values().to_vec();
            let e = load_str(Path::new("bad.parm"), text, &mut s)
                .unwrap_err()
                .to_string();
            assert!(
                e.starts_with("bad.parm") && e.contains(at) && e.contains(why),
                "{text:?} -> {e}"
            );
            assert_eq!(s.values(), &before[..], "a failed load changed values");
        }
    }

    #[test]
    fn stale_temporary_files_are_removed_and_a_live_writers_kept() {
        let dir = tmpdir();
        let path = dir.path().join("dh.parm");
        fs::write(&path, "DH_K1 1\n").unwrap();
        // A dead writer's (no such pid), this process's own, a live one's (pid 1), others.
        for name in [
            ".dh.parm.tmp4000000000",
            ".dh.parm.tmp1",
            ".dh.parm.tmpx",
            "other",
        ] {
            fs::write(dir.path().join(name), "x").unwrap();
        }
        fs::write(
            dir.path()
                .join(format!(".dh.parm.tmp{}", std::process::id())),
            "x",
        )
        .unwrap();
        assert_eq!(remove_stale_temps(&path), 2);
        let left: Vec<String> = fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        assert!(left.contains(&".dh.parm.tmp1".to_string()), "{left:?}");
        assert!(left.contains(&".dh.parm.tmpx".to_string()));
        assert!(left.contains(&"dh.parm".to_string()));
        assert_eq!(left.len(), 4, "{left:?}");
    }

    #[test]
    fn a_crash_before_rename_leaves_the_old_file() {
        let dir = tmpdir();
        let path = dir.path().join("dh.parm");
        fs::write(&path, "DH_K1 2\n").unwrap();
        let r = std::panic::catch_unwind(|| {
            let _ = write_atomic(&path, b"DH_K1 3\nDH_K2 garbage-half-writ", || {
                panic!("crash")
            });
        });
        assert!(r.is_err());
        assert_eq!(fs::read_to_string(&path).unwrap(), "DH_K1 2\n");
    }

    #[test]
    fn missing_file_is_a_clear_error() {
        let mut s = ParamStore::daemon();
        let e = load(Path::new("/nonexistent/dir/x.parm"), &mut s)
            .unwrap_err()
            .to_string();
        assert!(e.contains("/nonexistent/dir/x.parm"), "{e}");
    }
}
