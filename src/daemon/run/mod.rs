//! `depthhold run`: the tokio tasks around the pure [`Core`] and [`ParamServer`].
//!
//! ```text
//!            ┌────────── control ─────────────┐  PARAM_*, FTP     ┌── params ──┐
//!  Link ───► │ recv, stamp (Instant), .tlog,  │ ────────────────► │ ParamServer│──► writer
//!            │ Core: ticks, timer;            │ ◄──────────────── └────────────┘   (replies)
//!            │ its commands + reports sent    │  new store; DH_STATE, DH_DEPTH, sysid
//!  Link ◄─── │ at once (UDP), else by writer  │ ─► logger: CSV rows, latency
//!            └────────────────────────────────┘
//! ```
//! All tasks run on one current-thread runtime. A control tick's commands and its reports
//! leave as one batch (one datagram on UDP) from the control task itself, without waiting
//! (`Link::try_send_now`); what cannot go at once (a stream link, a full socket buffer) and
//! the parameter task's replies go through the writer task, which packs what is queued into
//! one batch. Every channel is unbounded and only ever sent to without waiting, so the tick
//! never waits on I/O. Files are written by the logger's own thread (`logger.rs`), parameter
//! saves included.
//!
//! The tasks are `control`, `param_task` and `writer`; `params_file` is the parameter file's
//! policy at start. This module spawns and wires them.
//!
//! Stopping (SIGINT/SIGTERM, or [`DaemonHandle::stop`]): the control task sends neutral fins and
//! propeller, waits up to 3 × 150 ms for the autopilot to acknowledge them (resending), lets the
//! writer drain, and the daemon exits cleanly.

mod control;
mod param_task;
mod params_file;
mod writer;

use crate::params::key;
use control::{Wiring, control_task};
use param_task::{ParamInput, ParamTaskConfig, param_task};
pub use params_file::load_params;
use writer::{TickStamp, WriteItem, writer_task};

use crate::daemon::core::{Core, Level, Notice, Out, Outgoing, ParamCmd, Route, route};
use crate::daemon::logger::{LogError, LogMsg, Logger, LoggerConfig, save_params_now};
use crate::daemon::pilot::PilotError;
use crate::daemon::signing_clock;
use crate::daemon::supervisor::State;
use crate::link::messages::{header, statustext};
use crate::link::param_server::{ParamServer, ParamServerError, REFUSAL_SEVERITY};
use crate::link::signing::{KeyError, SigningKey};
use crate::link::tlog::unix_micros;
use crate::link::transport::{Link, LinkOptions, SendError};
use crate::link::url::ConnectUrl;
use crate::link::{MavHeader, MavMessage};
use crate::params::ParamStore;
use crate::params::file::{self, FileError};
use mavlink::Message as _;
use std::future::Future;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU8, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, mpsc as std_mpsc};
use std::time::{Duration, Instant, SystemTime};
use tokio::sync::{mpsc, watch};
use tracing::{debug, error, info, warn};

/// How often the parameter task sends the next few PARAM_VALUEs of a list.
pub const LIST_PERIOD: Duration = Duration::from_millis(20);
/// PARAM_VALUEs per list period (≈ 250 per second).
pub const LIST_BURST: usize = 5;

/// Everything `depthhold run` is told on its command line.
#[derive(Debug, Clone)]
pub struct RunOptions {
    pub connect: ConnectUrl,
    /// The parameter file (created with the defaults when missing, unless `!save`).
    pub params_path: PathBuf,
    pub compid: u8,
    pub log_dir: PathBuf,
    /// The log directory's size budget (MB, `log_budget`).
    pub log_max_mb: u64,
    /// Write accepted parameter changes to `params_path`.
    pub save: bool,
    /// Log everything received to a `.tlog` regardless of DH_LOG_TLOG.
    pub tlog: bool,
    pub link: LinkOptions,
    /// MAVLink 2 signing: the key file (`SigningKey::load`). Its timestamp is kept in
    /// `log_dir/`[`signing_clock::FILE`].
    pub signing_key: Option<PathBuf>,
}

/// `--log-max-mb`'s default: a few days of 50 Hz tick rows and `.tlog`s on an SD card.
pub const DEFAULT_LOG_MAX_MB: u64 = 2000;

impl RunOptions {
    /// The defaults of the command line for `connect`.
    pub fn new(connect: ConnectUrl) -> Self {
        Self {
            connect,
            params_path: PathBuf::from("depthhold.parm"),
            compid: crate::link::messages::DAEMON_COMPID,
            log_dir: PathBuf::from("logs"),
            log_max_mb: DEFAULT_LOG_MAX_MB,
            save: true,
            tlog: false,
            link: LinkOptions::default(),
            signing_key: None,
        }
    }
}

/// Why the daemon did not start.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error("{0}")]
    Params(#[from] FileError),
    #[error("parameters: {0}")]
    Pilot(#[from] PilotError),
    #[error("parameter server: {0}")]
    ParamServer(#[from] ParamServerError),
    #[error("{0}")]
    Log(#[from] LogError),
    #[error("component id {0}: must be 2..=255 (0 is broadcast, 1 is the autopilot)")]
    Compid(u8),
    #[error("cannot start the runtime: {0}")]
    Runtime(std::io::Error),
    #[error("{0}")]
    Key(#[from] KeyError),
}

/// Counters and measurements a test or the benchmark can read while the daemon runs.
#[derive(Debug, Default)]
pub struct Stats {
    ticks: AtomicU64,
    state: AtomicU8,
    send_failures: AtomicU64,
    csv_path: Mutex<Option<PathBuf>>,
}

impl Stats {
    /// Control ticks closed.
    pub fn ticks(&self) -> u64 {
        self.ticks.load(Ordering::Relaxed)
    }

    /// DH_STATE: 0 IDLE, 1 ENGAGED, 2 FAILSAFE.
    pub fn state(&self) -> u8 {
        self.state.load(Ordering::Relaxed)
    }

    /// Messages the link could not send (not connected, no peer yet).
    pub fn send_failures(&self) -> u64 {
        self.send_failures.load(Ordering::Relaxed)
    }

    /// The CSV of this run.
    pub fn csv_path(&self) -> Option<PathBuf> {
        self.csv_path.lock().ok().and_then(|p| p.clone())
    }
}

/// A daemon running on its own thread (tests, the benchmark, the demo).
pub struct DaemonHandle {
    stop: watch::Sender<bool>,
    thread: Option<std::thread::JoinHandle<Result<(), RunError>>>,
    stats: Arc<Stats>,
}

impl DaemonHandle {
    pub fn stats(&self) -> &Arc<Stats> {
        &self.stats
    }

    /// Ask it to stop (neutral, then exit).
    pub fn stop(&self) {
        self.stop.send_replace(true);
    }

    /// Stop and wait for the thread.
    pub fn join(mut self) -> Result<(), RunError> {
        self.stop();
        match self.thread.take().map(std::thread::JoinHandle::join) {
            Some(Ok(r)) => r,
            Some(Err(_)) | None => Ok(()),
        }
    }
}

impl Drop for DaemonHandle {
    fn drop(&mut self) {
        self.stop();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Start the daemon on its own thread with its own current-thread runtime. Parameter and
/// start-up errors are returned here, before the thread starts.
pub fn spawn(opts: RunOptions) -> Result<DaemonHandle, RunError> {
    let prepared = prepare(&opts)?;
    let stats = Arc::new(Stats::default());
    let (stop, stop_rx) = watch::channel(false);
    let thread_stats = stats.clone();
    let thread = std::thread::Builder::new()
        .name("depthhold".into())
        .spawn(move || {
            let rt = tokio::runtime::Builder::new_current_thread()
                .enable_all()
                .build()
                .map_err(RunError::Runtime)?;
            let mut stop_rx = stop_rx;
            rt.block_on(run_prepared(opts, prepared, thread_stats, async move {
                let _ = stop_rx.wait_for(|&s| s).await;
            }))
        })
        .map_err(RunError::Runtime)?;
    Ok(DaemonHandle {
        stop,
        thread: Some(thread),
        stats,
    })
}

/// Run until `shutdown` completes (the binary passes SIGINT/SIGTERM).
pub async fn run(
    opts: RunOptions,
    stats: Arc<Stats>,
    shutdown: impl Future<Output = ()>,
) -> Result<(), RunError> {
    let prepared = prepare(&opts)?;
    run_prepared(opts, prepared, stats, shutdown).await
}

struct Prepared {
    store: ParamStore,
    core: Core,
    server: ParamServer,
    notices: Vec<Notice>,
    /// The key and the timestamp to sign from.
    signing: Option<(SigningKey, u64)>,
}

fn prepare(opts: &RunOptions) -> Result<Prepared, RunError> {
    if opts.compid < 2 {
        return Err(RunError::Compid(opts.compid));
    }
    let signing = match &opts.signing_key {
        Some(path) => {
            let key = SigningKey::load(path)?;
            Some((
                key,
                signing_clock::floor(&opts.log_dir.join(signing_clock::FILE)),
            ))
        }
        None => None,
    };
    let store = load_params(&opts.params_path, opts.save)?;
    let (mut core, notices) = Core::new(store.clone(), opts.compid)?;
    core.set_signing(signing.is_some());
    core.set_line(opts.connect.baud());
    let server = ParamServer::new(store.clone(), core.identity().sysid(), opts.compid)?;
    Ok(Prepared {
        store,
        core,
        server,
        notices,
        signing,
    })
}

async fn run_prepared(
    opts: RunOptions,
    p: Prepared,
    stats: Arc<Stats>,
    shutdown: impl Future<Output = ()>,
) -> Result<(), RunError> {
    let logger = Logger::spawn(LoggerConfig {
        dir: opts.log_dir.clone(),
        params_path: opts.save.then(|| opts.params_path.clone()),
        max_bytes: opts.log_max_mb.saturating_mul(1_000_000),
    })?;
    if let Ok(mut c) = stats.csv_path.lock() {
        *c = Some(logger.csv_path().to_path_buf());
    }
    info!(
        connect = %opts.connect,
        compid = opts.compid,
        params = %opts.params_path.display(),
        csv = %logger.csv_path().display(),
        save = opts.save,
        "depthhold starting"
    );
    for n in &p.notices {
        log_notice(n);
    }
    let mut link = Link::new(opts.connect.clone(), opts.link);
    if let Some((key, floor)) = p.signing {
        info!(from = floor, "MAVLink 2 signing on");
        link = link.with_signing(key, signing_clock::LINK_ID, floor);
    }
    let link = Arc::new(link);
    let tlog_on = Arc::new(AtomicBool::new(
        opts.tlog || p.store.get_int(key::DH_LOG_TLOG) == 1,
    ));
    let (param_tx, param_rx) = mpsc::unbounded_channel();
    let (store_tx, store_rx) = mpsc::unbounded_channel();
    let (write_tx, write_rx) = mpsc::unbounded_channel();
    let (stop_tx, stop_rx) = watch::channel(false);
    let log = logger.sender();

    let writer = tokio::spawn(writer_task(
        link.clone(),
        write_rx,
        log.clone(),
        stats.clone(),
    ));
    let params = tokio::spawn(param_task(
        p.server,
        param_rx,
        store_tx,
        write_tx.clone(),
        log.clone(),
        ParamTaskConfig {
            save: opts.save,
            save_failure: logger.save_failure(),
            tlog_forced: opts.tlog,
            tlog_on: tlog_on.clone(),
        },
        stop_rx.clone(),
    ));
    let mut notifier = crate::daemon::notify::Notifier::from_env();
    if let Some(every) = notifier.watchdog() {
        info!(
            every_s = every.as_secs_f64(),
            "systemd watchdog: pinged from the control loop"
        );
    }
    notifier.ready();
    let control = tokio::spawn(control_task(
        p.core,
        notifier,
        Wiring {
            link: link.clone(),
            write: write_tx,
            params: param_tx,
            log,
            stats: stats.clone(),
            tlog_on,
        },
        store_rx,
        stop_rx,
    ));

    shutdown.await;
    info!("stopping");
    stop_tx.send_replace(true);
    let _ = control.await;
    let _ = params.await;
    // The writer ends when every sender is gone (control and params hold them): it drains first.
    if tokio::time::timeout(Duration::from_secs(2), writer)
        .await
        .is_err()
    {
        warn!("the writer did not drain in 2 s");
    }
    link.shutdown();
    logger.close();
    info!("stopped");
    Ok(())
}

fn log_notice(n: &Notice) {
    match n.level {
        Level::Info => info!("{}", n.text),
        Level::Warn => warn!("{}", n.text),
        Level::Critical => error!("{}", n.text),
    }
}
