//! The daemon's one writer of files, on its own thread so that no file system stall ever
//! reaches the control tick: the per-run CSV of ticks, the per-run latency log (receipt of the
//! ATTITUDE that closed a tick → its batch of commands handed to the socket, and that send
//! returned; for the benchmark), the
//! optional `.tlog` of everything received (pymavlink's format, `link::tlog`), and the
//! parameter file (saved atomically with `params::file::write_atomic`).
//!
//! Parameter saves are coalesced: of the stores queued since the thread last looked (it looks
//! every [`POLL`]), only the newest is written, so a storm of PARAM_SETs costs at most five
//! writes a second and the file always ends up holding the last accepted state.
//!
//! Files of one run share a stem `depthhold-YYYYMMDD-HHMMSS` (UTC) under the log directory.
//! Test seam (only in a build with the `testing` feature, which the package's tests enable and
//! `cargo build` never does): with `DEPTHHOLD_TEST_PAUSE_BEFORE_RENAME=<marker path>`, a
//! parameter save stops after the temporary file is written and fsynced and before it is
//! renamed over the old file, creates the marker, and waits forever — so a test can kill the
//! process at exactly the worst moment and check the old file survived.

use super::log_budget;
use super::report::TickRow;
use super::tick_csv::{csv_row, header};
use crate::link::tlog::TlogWriter;
use crate::params::ParamStore;
use crate::params::file::{self, FileError};
use mavlink::MavHeader;
use mavlink::dialects::ardupilotmega::MavMessage;
use std::fs::{self, File};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, mpsc};
use std::thread::JoinHandle;
use std::time::{Duration, SystemTime, UNIX_EPOCH};
use tracing::{info, warn};

/// The environment variable of the test seam (see the module comment).
pub const PAUSE_BEFORE_RENAME_ENV: &str = "DEPTHHOLD_TEST_PAUSE_BEFORE_RENAME";

/// How often buffered log lines reach the disk at the latest.
const FLUSH_EVERY: Duration = Duration::from_secs(1);
/// The logger looks for work this often instead of blocking on its channel: a sender then
/// never has to wake a sleeping thread (a system call on the control tick's path), and the
/// thread wakes 5 times a second instead of 100+.
const POLL: Duration = Duration::from_millis(200);

/// What the logger is asked to do.
#[derive(Debug)]
pub enum LogMsg {
    Row(Box<TickRow>),
    /// Receipt of a tick's closing ATTITUDE → its commands sent (ns). They go as one batch
    /// (one datagram on UDP), so there is one send per tick.
    Latency {
        seq: u64,
        t: f64,
        /// Receipt → the batch handed to the socket.
        handed_ns: u64,
        /// Receipt → that send returned.
        sent_ns: u64,
    },
    /// A received message for the `.tlog` (Unix microseconds of receipt).
    Tlog {
        unix_us: u64,
        header: MavHeader,
        msg: Box<MavMessage>,
    },
    /// Write the parameter file (the newest queued store wins; see the module comment).
    SaveParams(Box<ParamStore>),
    /// Keep the next signing timestamp (`signing_clock::FILE` under the log directory).
    SigningTimestamp(u64),
    /// Flush everything and answer.
    Flush(mpsc::Sender<()>),
}

/// Where the logger writes.
#[derive(Debug, Clone)]
pub struct LoggerConfig {
    pub dir: PathBuf,
    /// `None`: changes are kept in memory only (`--no-save`).
    pub params_path: Option<PathBuf>,
    /// Size budget of the directory's `depthhold-*` files (bytes; `log_budget`).
    pub max_bytes: u64,
}

/// Why the logger could not start.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    #[error("log directory {path}: {source}")]
    Dir { path: PathBuf, source: io::Error },
    #[error("{path}: {source}")]
    Create { path: PathBuf, source: io::Error },
}

/// The running logger. Dropping the last sender ends it; [`Logger::close`] waits for that.
pub struct Logger {
    tx: mpsc::Sender<LogMsg>,
    thread: Option<JoinHandle<()>>,
    csv_path: PathBuf,
    saves: Arc<AtomicU64>,
    save_failure: tokio::sync::watch::Receiver<Option<String>>,
}

impl Logger {
    pub fn spawn(cfg: LoggerConfig) -> Result<Self, LogError> {
        fs::create_dir_all(&cfg.dir).map_err(|source| LogError::Dir {
            path: cfg.dir.clone(),
            source,
        })?;
        let stem = unique_stem(&cfg.dir, &run_stem(SystemTime::now()));
        let csv_path = cfg.dir.join(format!("{stem}.csv"));
        let lat_path = cfg.dir.join(format!("{stem}-latency.csv"));
        let tlog_path = cfg.dir.join(format!("{stem}.tlog"));
        let create = |p: &Path| {
            File::create(p)
                .map(BufWriter::new)
                .map_err(|source| LogError::Create {
                    path: p.to_path_buf(),
                    source,
                })
        };
        let mut csv = create(&csv_path)?;
        let mut lat = create(&lat_path)?;
        let header_ok =
            writeln!(csv, "{}", header()).and_then(|()| writeln!(lat, "seq,t,handed_ns,sent_ns"));
        if let Err(source) = header_ok {
            return Err(LogError::Create {
                path: csv_path,
                source,
            });
        }
        // The seam exists only in a build with the `testing` feature (the package's tests).
        let pause_marker = if cfg!(feature = "testing") {
            std::env::var_os(PAUSE_BEFORE_RENAME_ENV).map(PathBuf::from)
        } else {
            None
        };
        let (tx, rx) = mpsc::channel();
        let saves = Arc::new(AtomicU64::new(0));
        let (failure_tx, save_failure) = tokio::sync::watch::channel(None);
        let mut worker = Worker {
            dir: cfg.dir.clone(),
            max_bytes: cfg.max_bytes,
            csv_path: csv_path.clone(),
            lat_path,
            save_failure: failure_tx,
            signing_path: cfg.dir.join(super::signing_clock::FILE),
            saves: saves.clone(),
            pending_save: None,
            csv,
            lat,
            tlog: None,
            tlog_path,
            params_path: cfg.params_path,
            pause_marker,
            line: String::with_capacity(256),
        };
        let thread = std::thread::Builder::new()
            .name("depthhold-logger".into())
            .spawn(move || worker.run(&rx))
            .map_err(|source| LogError::Create {
                path: csv_path.clone(),
                source,
            })?;
        Ok(Self {
            tx,
            thread: Some(thread),
            csv_path,
            saves,
            save_failure,
        })
    }

    /// Why the last parameter save failed (`None` once one succeeds): the change stays in
    /// memory, the file keeps what it held.
    pub fn save_failure(&self) -> tokio::sync::watch::Receiver<Option<String>> {
        self.save_failure.clone()
    }

    pub fn sender(&self) -> mpsc::Sender<LogMsg> {
        self.tx.clone()
    }

    /// The CSV of this run.
    pub fn csv_path(&self) -> &Path {
        &self.csv_path
    }

    /// Parameter files written so far (successful or not).
    pub fn saves(&self) -> u64 {
        self.saves.load(Ordering::Relaxed)
    }

    /// Flush and stop (waits for pending writes, parameter saves included).
    pub fn close(mut self) {
        let (done_tx, done_rx) = mpsc::channel();
        if self.tx.send(LogMsg::Flush(done_tx)).is_ok() {
            let _ = done_rx.recv_timeout(Duration::from_secs(10));
        }
        drop(self.tx);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

struct Worker {
    dir: PathBuf,
    max_bytes: u64,
    csv_path: PathBuf,
    lat_path: PathBuf,
    csv: BufWriter<File>,
    lat: BufWriter<File>,
    tlog: Option<TlogWriter<BufWriter<File>>>,
    tlog_path: PathBuf,
    params_path: Option<PathBuf>,
    pause_marker: Option<PathBuf>,
    line: String,
    signing_path: PathBuf,
    /// The newest store asked to be saved since the last look.
    pending_save: Option<Box<ParamStore>>,
    save_failure: tokio::sync::watch::Sender<Option<String>>,
    saves: Arc<AtomicU64>,
}

impl Worker {
    fn run(&mut self, rx: &mpsc::Receiver<LogMsg>) {
        let mut last_flush = std::time::Instant::now();
        'outer: loop {
            loop {
                match rx.try_recv() {
                    Ok(m) => self.handle(m),
                    Err(mpsc::TryRecvError::Empty) => break,
                    Err(mpsc::TryRecvError::Disconnected) => break 'outer,
                }
            }
            self.save_pending();
            if last_flush.elapsed() >= FLUSH_EVERY {
                self.flush();
                self.keep_within_budget();
                last_flush = std::time::Instant::now();
            }
            std::thread::sleep(POLL);
        }
        self.save_pending();
        self.flush();
    }

    fn handle(&mut self, m: LogMsg) {
        match m {
            LogMsg::Row(r) => {
                self.line.clear();
                csv_row(&r, &mut self.line);
                if let Err(e) = self.csv.write_all(self.line.as_bytes()) {
                    warn!(error = %e, "tick log write failed");
                }
            }
            LogMsg::Latency {
                seq,
                t,
                handed_ns,
                sent_ns,
            } => {
                let _ = writeln!(self.lat, "{seq},{t:.3},{handed_ns},{sent_ns}");
            }
            LogMsg::Tlog {
                unix_us,
                header,
                msg,
            } => self.tlog(unix_us, &header, &msg),
            LogMsg::SaveParams(store) => self.pending_save = Some(store),
            LogMsg::SigningTimestamp(ts) => {
                let text = format!("{ts}\n");
                if let Err(e) = file::write_atomic(&self.signing_path, text.as_bytes(), || {}) {
                    warn!(error = %e, "signing timestamp NOT saved");
                }
            }
            LogMsg::Flush(done) => {
                self.save_pending();
                self.flush();
                let _ = done.send(());
            }
        }
    }

    fn tlog(&mut self, unix_us: u64, header: &MavHeader, msg: &MavMessage) {
        if self.tlog.is_none() {
            match TlogWriter::create(&self.tlog_path) {
                Ok(w) => {
                    info!(path = %self.tlog_path.display(), "telemetry log started");
                    self.tlog = Some(w);
                }
                Err(e) => {
                    warn!(error = %e, "cannot write the .tlog");
                    return;
                }
            }
        }
        if let Some(w) = self.tlog.as_mut()
            && let Err(e) = w.write_message(unix_us, header, msg)
        {
            warn!(error = %e, "tlog write failed");
        }
    }

    fn save_pending(&mut self) {
        let Some(store) = self.pending_save.take() else {
            return;
        };
        let Some(path) = self.params_path.clone() else {
            return;
        };
        self.saves.fetch_add(1, Ordering::Relaxed);
        let text = file::render(&store, PARAMS_HEADER);
        let marker = self.pause_marker.clone();
        // A file the operator made read-only is theirs: it is not replaced.
        let read_only = fs::metadata(&path).is_ok_and(|m| m.permissions().readonly());
        let result = if read_only {
            Err(format!("{} is read-only", path.display()))
        } else {
            file::write_atomic(&path, text.as_bytes(), || {
                if let Some(m) = marker {
                    pause_forever(&m);
                }
            })
            .map_err(|e| e.to_string())
        };
        match &result {
            Ok(()) => info!(path = %path.display(), "parameters saved"),
            Err(e) => warn!(error = %e, "parameters NOT saved (kept in memory)"),
        }
        let failure = result.err();
        self.save_failure.send_if_modified(|last| {
            let changed = *last != failure;
            last.clone_from(&failure);
            changed
        });
    }

    /// The directory's budget: old runs removed, this run's files rotated if alone too big.
    fn keep_within_budget(&mut self) {
        let open = [
            self.csv_path.as_path(),
            self.lat_path.as_path(),
            self.tlog_path.as_path(),
        ];
        let done = log_budget::enforce(&self.dir, self.max_bytes, &open);
        for path in &done.removed {
            info!(path = %path.display(), "old log removed (--log-max-mb)");
        }
        if done.rotate {
            self.rotate();
        }
    }

    /// Start this run's files afresh, each kept as `NAME.1` (replacing an older `.1`).
    fn rotate(&mut self) {
        let reopen = |path: &Path| -> io::Result<BufWriter<File>> {
            fs::rename(path, log_budget::rotated(path))?;
            File::create(path).map(BufWriter::new)
        };
        match reopen(&self.csv_path) {
            Ok(mut csv) => {
                let _ = writeln!(csv, "{}", header());
                self.csv = csv;
            }
            Err(e) => warn!(error = %e, "tick log not rotated"),
        }
        match reopen(&self.lat_path) {
            Ok(mut lat) => {
                let _ = writeln!(lat, "seq,t,handed_ns,sent_ns");
                self.lat = lat;
            }
            Err(e) => warn!(error = %e, "latency log not rotated"),
        }
        // The .tlog is recreated (with its own header) by its next message.
        if self.tlog.take().is_some() {
            let _ = fs::rename(&self.tlog_path, log_budget::rotated(&self.tlog_path));
        }
        info!(csv = %self.csv_path.display(), "logs rotated to stay within --log-max-mb");
    }

    fn flush(&mut self) {
        let _ = self.csv.flush();
        let _ = self.lat.flush();
        if let Some(w) = self.tlog.as_mut() {
            let _ = w.flush();
        }
    }
}

/// The comment at the top of a saved parameter file.
pub const PARAMS_HEADER: &str = "depthhold parameters (written by depthhold run; MAVProxy format)";

/// Save `store` to `path` now (used at start to create a missing file).
pub fn save_params_now(path: &Path, store: &ParamStore) -> Result<(), FileError> {
    file::save(path, store, PARAMS_HEADER)
}

/// The test seam: announce the pause and never return (the test kills the process).
fn pause_forever(marker: &Path) {
    let _ = fs::write(marker, b"paused before rename\n");
    loop {
        std::thread::sleep(Duration::from_secs(3600));
    }
}

/// `depthhold-YYYYMMDD-HHMMSS` for a time (UTC).
pub fn run_stem(t: SystemTime) -> String {
    let secs = t.duration_since(UNIX_EPOCH).map_or(0, |d| d.as_secs());
    let (y, m, d) = civil_from_days((secs / 86_400) as i64);
    let s = secs % 86_400;
    format!(
        "depthhold-{y:04}{m:02}{d:02}-{:02}{:02}{:02}",
        s / 3600,
        (s / 60) % 60,
        s % 60
    )
}

/// A stem whose CSV does not exist yet (two runs in one second get `-1`, `-2`, …).
fn unique_stem(dir: &Path, stem: &str) -> String {
    if !dir.join(format!("{stem}.csv")).exists() {
        return stem.to_string();
    }
    (1..)
        .map(|n| format!("{stem}-{n}"))
        .find(|s| !dir.join(format!("{s}.csv")).exists())
        .unwrap_or_else(|| stem.to_string())
}

/// Days since 1970-01-01 → (year, month, day), proleptic Gregorian (Howard Hinnant's
/// `civil_from_days` algorithm).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let y = yoe + era * 400;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (if m <= 2 { y + 1 } else { y }, m, d)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::key;

    #[test]
    fn run_stems_are_utc_dates() {
        assert_eq!(run_stem(UNIX_EPOCH), "depthhold-19700101-000000");
        let t = UNIX_EPOCH + Duration::from_secs(1_709_251_199); // 2024-02-29 23:59:59
        assert_eq!(run_stem(t), "depthhold-20240229-235959");
        let t = UNIX_EPOCH + Duration::from_secs(951_782_400); // 2000-02-29 00:00:00
        assert_eq!(run_stem(t), "depthhold-20000229-000000");
    }

    /// A logger writing under a fresh temporary directory, and its parameter file's path.
    fn logger_in_tempdir() -> (tempfile::TempDir, PathBuf, Logger) {
        let dir = tempfile::tempdir().unwrap();
        let params = dir.path().join("dh.parm");
        let logger = Logger::spawn(LoggerConfig {
            dir: dir.path().join("logs"),
            params_path: Some(params.clone()),
            max_bytes: 1 << 30,
        })
        .unwrap();
        (dir, params, logger)
    }

    #[test]
    fn writes_rows_latency_tlog_and_parameters() {
        let (_dir, params, logger) = logger_in_tempdir();
        let csv = logger.csv_path().to_path_buf();
        let tx = logger.sender();
        tx.send(LogMsg::Latency {
            seq: 1,
            t: 2.0,
            handed_ns: 7_000,
            sent_ns: 12_345,
        })
        .unwrap();
        let hb = crate::link::messages::companion_heartbeat(
            mavlink::dialects::ardupilotmega::MavState::MAV_STATE_ACTIVE,
        );
        tx.send(LogMsg::Tlog {
            unix_us: 1,
            header: crate::link::messages::header(1, 192),
            msg: Box::new(hb),
        })
        .unwrap();
        let mut store = ParamStore::daemon();
        store.set(key::DH_K1, 2.5).unwrap();
        tx.send(LogMsg::SaveParams(Box::new(store))).unwrap();
        drop(tx);
        logger.close();
        let text = fs::read_to_string(&csv).unwrap();
        assert_eq!(text.lines().next(), Some(header()));
        let stem = csv.file_stem().unwrap().to_string_lossy().into_owned();
        let lat = fs::read_to_string(csv.with_file_name(format!("{stem}-latency.csv"))).unwrap();
        assert_eq!(lat.lines().nth(1), Some("1,2.000,7000,12345"));
        let tlog = fs::read(csv.with_extension("tlog")).unwrap();
        assert!(tlog.len() > 8 + 12, "one entry");
        let mut back = ParamStore::daemon();
        file::load(&params, &mut back).unwrap();
        assert_eq!(back.get(key::DH_K1), 2.5);
    }

    #[test]
    fn the_log_directory_keeps_to_its_budget() {
        let dir = tempfile::tempdir().unwrap();
        let logs = dir.path().join("logs");
        fs::create_dir_all(&logs).unwrap();
        let old = logs.join("depthhold-20200101-000000.csv");
        fs::write(&old, vec![b'x'; 15_000]).unwrap();
        let budget = 20_000;
        let logger = Logger::spawn(LoggerConfig {
            dir: logs.clone(),
            params_path: None,
            max_bytes: budget,
        })
        .unwrap();
        let lat = {
            let csv = logger.csv_path();
            let stem = csv.file_stem().unwrap().to_string_lossy().into_owned();
            csv.with_file_name(format!("{stem}-latency.csv"))
        };
        let tx = logger.sender();
        // About 60 kB of latency lines over 3 s: three times the budget.
        for seq in 0..3000u64 {
            tx.send(LogMsg::Latency {
                seq,
                t: seq as f64,
                handed_ns: 7_000,
                sent_ns: 12_345,
            })
            .unwrap();
            if seq % 100 == 99 {
                std::thread::sleep(Duration::from_millis(100));
            }
        }
        std::thread::sleep(Duration::from_millis(1300));
        let total: u64 = fs::read_dir(&logs)
            .unwrap()
            .map(|e| e.unwrap().metadata().unwrap().len())
            .sum();
        drop(tx);
        logger.close();
        assert!(!old.exists(), "the oldest run goes first");
        // This run's log was rotated (its .1 then removed as the oldest): it started afresh,
        // with its header, and holds only the newest lines.
        let text = fs::read_to_string(&lat).unwrap();
        assert_eq!(text.lines().next(), Some("seq,t,handed_ns,sent_ns"));
        assert!(
            text.lines().count() < 1000,
            "not rotated: {} lines",
            text.lines().count()
        );
        // At most a second of writing past the budget.
        assert!(total < 2 * budget, "{total} bytes");
    }

    #[test]
    fn a_storm_of_changes_is_written_a_few_times_and_ends_with_the_last() {
        let (_dir, params, logger) = logger_in_tempdir();
        let tx = logger.sender();
        let mut store = ParamStore::daemon();
        for i in 1..=5000 {
            store.set(key::DH_DEPTH, i as f32 / 100.0).unwrap();
            tx.send(LogMsg::SaveParams(Box::new(store.clone())))
                .unwrap();
        }
        drop(tx);
        let started = std::time::Instant::now();
        while logger.saves() == 0 && started.elapsed() < Duration::from_secs(5) {
            std::thread::sleep(Duration::from_millis(10));
        }
        let saves = logger.saves();
        logger.close();
        let mut back = ParamStore::daemon();
        file::load(&params, &mut back).unwrap();
        assert_eq!(back.get(key::DH_DEPTH), 50.0, "the last change is on disk");
        // Queued faster than the thread looks: one write per look, at most two looks here
        // (the one that found them, and close's).
        assert!((1..=2).contains(&saves), "5000 changes cost {saves} writes");
    }
}
