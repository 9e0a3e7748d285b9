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
//! Stopping (SIGINT/SIGTERM, or [`DaemonHandle::stop`]): the control task sends neutral fins and
//! propeller, waits up to 3 × 150 ms for the autopilot to acknowledge them (resending), lets the
//! writer drain, and the daemon exits cleanly.

use super::core::{Core, Level, Notice, Out, Outgoing, ParamCmd, Route, route};
use super::logger::{LogError, LogMsg, Logger, LoggerConfig, save_params_now};
use super::pilot::PilotError;
use super::supervisor::State;
use crate::link::messages::{header, statustext};
use crate::link::param_server::{ParamServer, ParamServerError, REFUSAL_SEVERITY};
use crate::link::signing::{KeyError, SigningKey, TICKS_PER_S};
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
    /// `log_dir/`[`SIGNING_TIMESTAMP_FILE`].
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

/// Load the parameter file: a missing file is created with the defaults (when `create`);
/// any bad line stops the start with `file:line: reason`.
pub fn load_params(path: &Path, create: bool) -> Result<ParamStore, FileError> {
    let mut store = ParamStore::daemon();
    if create {
        let stale = file::remove_stale_temps(path);
        if stale > 0 {
            info!(stale, "removed temporary parameter files of killed runs");
        }
    }
    if path.exists() {
        file::load(path, &mut store)?;
        info!(path = %path.display(), "parameters loaded");
    } else if create {
        save_params_now(path, &store)?;
        info!(path = %path.display(), "parameter file created with the defaults");
    } else {
        info!(path = %path.display(), "no parameter file; defaults in memory (--no-save)");
    }
    Ok(store)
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
                signing_floor(&opts.log_dir.join(SIGNING_TIMESTAMP_FILE)),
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

/// What the writer sends: messages in order, one batch (one datagram on UDP) per item; `tick`
/// when they are a control tick's, for the latency log.
struct WriteItem {
    msgs: Vec<(MavHeader, MavMessage)>,
    tick: Option<TickStamp>,
}

/// A control tick's batch: which tick, and when its closing ATTITUDE was received.
#[derive(Debug, Clone, Copy)]
struct TickStamp {
    seq: u64,
    t: f64,
    received: Instant,
}

/// Messages the writer packs into one batch at most (a list burst, a tick and its reports).
const WRITE_BATCH: usize = 16;

/// Where, under `--log`, the last signing timestamp is kept across restarts.
pub const SIGNING_TIMESTAMP_FILE: &str = "signing-timestamp";
/// How often (wall seconds) the signing timestamp is saved.
pub const SIGNING_SAVE_EVERY: f64 = 10.0;
/// The link id of our signatures (one link).
pub const SIGNING_LINK_ID: u8 = 0;

/// The first timestamp to sign with: past the saved one by more than could have been used
/// since it was saved (timestamps run with the clock, and it is saved every
/// [`SIGNING_SAVE_EVERY`]), so a restart never signs with a used one even when the
/// computer's clock went back. A missing or unreadable file gives 0 (the clock rules).
fn signing_floor(path: &Path) -> u64 {
    let saved = std::fs::read_to_string(path)
        .ok()
        .and_then(|t| t.trim().parse::<u64>().ok());
    match saved {
        Some(ts) => ts.saturating_add((3.0 * SIGNING_SAVE_EVERY) as u64 * TICKS_PER_S),
        None => {
            if path.exists() {
                warn!(path = %path.display(), "signing timestamp unreadable: starting from the clock");
            }
            0
        }
    }
}

enum ParamInput {
    Msg(MavHeader, Box<MavMessage>),
    Cmd(ParamCmd),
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
        link = link.with_signing(key, SIGNING_LINK_ID, floor);
    }
    let link = Arc::new(link);
    let tlog_on = Arc::new(AtomicBool::new(
        opts.tlog || p.store.get_int("DH_LOG_TLOG") == 1,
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
    let mut notifier = super::notify::Notifier::from_env();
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

async fn writer_task(
    link: Arc<Link>,
    mut rx: mpsc::UnboundedReceiver<WriteItem>,
    log: std_mpsc::Sender<LogMsg>,
    stats: Arc<Stats>,
) {
    while let Some(mut item) = rx.recv().await {
        // What else is already queued goes in the same batch (a tick's batch stays its own).
        let mut ticks: Vec<TickStamp> = item.tick.into_iter().collect();
        while item.msgs.len() < WRITE_BATCH
            && let Ok(more) = rx.try_recv()
        {
            item.msgs.extend(more.msgs);
            ticks.extend(more.tick);
        }
        let handed = Instant::now();
        match link.send_batch(&item.msgs).await {
            Ok(_) => {
                let sent = Instant::now();
                for s in &ticks {
                    record_latency(&log, s, handed, sent);
                }
            }
            Err(e) => {
                if note_send_failure(&stats, &e) {
                    break;
                }
            }
        }
    }
}

/// A tick's batch went out: receipt of its ATTITUDE → handed to the socket, → the call returned.
fn record_latency(log: &std_mpsc::Sender<LogMsg>, s: &TickStamp, handed: Instant, sent: Instant) {
    let ns = |at: Instant| {
        u64::try_from(at.saturating_duration_since(s.received).as_nanos()).unwrap_or(u64::MAX)
    };
    let (call_ns, sent_ns) = (ns(handed), ns(sent));
    let _ = log.send(LogMsg::Latency {
        seq: s.seq,
        t: s.t,
        handed_ns: call_ns,
        sent_ns,
    });
}

/// Count and log a failed send; true when the link is shut down (the writer stops).
fn note_send_failure(stats: &Stats, e: &SendError) -> bool {
    stats.send_failures.fetch_add(1, Ordering::Relaxed);
    match e {
        SendError::NotConnected { .. } | SendError::NoPeer { .. } => {
            debug!(error = %e, "not sent");
        }
        SendError::Closed { .. } => return true,
        SendError::Encode { .. } | SendError::Io { .. } => {
            warn!(error = %e, "send failed");
        }
    }
    false
}

/// Where the control task's results go.
struct Wiring {
    link: Arc<Link>,
    write: mpsc::UnboundedSender<WriteItem>,
    params: mpsc::UnboundedSender<ParamInput>,
    log: std_mpsc::Sender<LogMsg>,
    stats: Arc<Stats>,
    tlog_on: Arc<AtomicBool>,
}

/// The one task on the hot path: receives from the link, stamps each message (Instant), copies
/// it to the .tlog, hands PARAM_* and FTP to the parameter task and the rest to the core, and
/// sends the core's commands itself, at once, where the link can do that without waiting
/// (UDP): ATTITUDE in → fins out without a hop between tasks.
async fn control_task(
    mut core: Core,
    mut notifier: super::notify::Notifier,
    w: Wiring,
    mut store_rx: mpsc::UnboundedReceiver<ParamStore>,
    mut stop: watch::Receiver<bool>,
) {
    let start = Instant::now();
    let wall = |at: Instant| at.saturating_duration_since(start).as_secs_f64();
    let at_wall =
        |w: f64| tokio::time::Instant::from_std(start + Duration::from_secs_f64(w.max(0.0)));
    let mut out = Out::default();
    // The timer sleeps until the core's next duty (Core::next_timer), not at a fixed rate.
    let mut next_timer = 0.0f64;
    let mut next_signing_save = 0.0f64;
    let timer = tokio::time::sleep_until(at_wall(next_timer));
    tokio::pin!(timer);
    // One stop future for the whole loop, not a new one (and a new waiter) per message.
    let stopped = stop.wait_for(|&s| s);
    tokio::pin!(stopped);
    loop {
        tokio::select! {
            biased;
            _ = &mut stopped => break,
            r = w.link.recv_signed() => {
                let Ok(frame) = r else { break };
                let at = Instant::now();
                if !w.take(&mut core, at, wall(at), frame, &mut out) {
                    break;
                }
                // A message may bring a duty forward (a request sent, data that will age).
                next_timer = next_timer.min(core.next_timer(wall(at)));
            }
            s = store_rx.recv() => {
                if let Some(s) = s {
                    core.queue_params(s);
                    // Applied by the next tick, or by the timer soon if no tick runs.
                    next_timer = next_timer.min(wall(Instant::now()) + 0.02);
                }
            }
            () = &mut timer => {
                let now = wall(Instant::now());
                for text in w.link.take_reports() {
                    core.announce(Level::Warn, &text, &mut out);
                }
                let stats = w.link.stats();
                core.on_line_counts(stats.rx_bytes, stats.tx_bytes, &mut out);
                if now >= next_signing_save {
                    w.save_signing_timestamp();
                    next_signing_save = now + SIGNING_SAVE_EVERY;
                }
                core.on_timer(now, &mut out);
                w.dispatch(&core, &mut out, None);
                next_timer = core.next_timer(now);
                // A fired timer stays ready until reset, even to the same deadline.
                timer.as_mut().reset(at_wall(next_timer));
            }
        }
        // The loop went round: systemd's watchdog (a no-op outside systemd, and between
        // pings); the timer wakes the loop at least once per ping period.
        let now = Instant::now();
        notifier.alive(now);
        if let Some(every) = notifier.watchdog() {
            next_timer = next_timer.min(wall(now) + every.as_secs_f64());
        }
        if timer.deadline() != at_wall(next_timer) {
            timer.as_mut().reset(at_wall(next_timer));
        }
    }
    notifier.stopping();
    // Stopping: neutral, and wait a little for the autopilot to acknowledge it.
    if core.shutdown(wall(Instant::now()), &mut out) {
        w.dispatch(&core, &mut out, None);
        for round in 0..3 {
            let deadline = tokio::time::Instant::now() + Duration::from_millis(150);
            while core.outputs_in_flight() > 0 {
                match tokio::time::timeout_at(deadline, w.link.recv_signed()).await {
                    Ok(Ok((h, msg, signed))) => {
                        if Core::wants(&msg) {
                            core.on_signed_message(
                                wall(Instant::now()),
                                &h,
                                &msg,
                                signed,
                                &mut out,
                            );
                            w.dispatch(&core, &mut out, None);
                        }
                    }
                    Ok(Err(_)) | Err(_) => break,
                }
            }
            if core.outputs_in_flight() == 0 && round > 0 {
                break;
            }
            core.resend_neutral(wall(Instant::now()), &mut out);
            w.dispatch(&core, &mut out, None);
        }
    }
    w.save_signing_timestamp();
    w.stats
        .state
        .store(State::Idle.param_value() as u8, Ordering::Relaxed);
}

impl Wiring {
    fn save_signing_timestamp(&self) {
        if let Some(ts) = self.link.signing_timestamp() {
            let _ = self.log.send(LogMsg::SigningTimestamp(ts));
        }
    }

    /// One received message, to the tlog and to its handler; false when the parameter task
    /// is gone (the daemon is stopping).
    fn take(
        &self,
        core: &mut Core,
        at: Instant,
        now: f64,
        (h, msg, signed): (MavHeader, MavMessage, bool),
        out: &mut Out,
    ) -> bool {
        let h = &h;
        if self.tlog_on.load(Ordering::Relaxed) {
            let _ = self.log.send(LogMsg::Tlog {
                unix_us: unix_micros(SystemTime::now()),
                header: *h,
                msg: Box::new(msg.clone()),
            });
        }
        match route(&msg) {
            Route::Params => {
                if !core.admits(h, &msg, signed, out) {
                    self.dispatch(core, out, None);
                    return true;
                }
                return self.params.send(ParamInput::Msg(*h, Box::new(msg))).is_ok();
            }
            Route::Core => {
                let m = msg;
                core.on_signed_message(now, h, &m, signed, out);
                if out.tick.is_some() {
                    // The tick's reports share its batch.
                    core.reports(now, out);
                }
                self.dispatch(core, out, Some(at));
            }
            Route::Dropped => {
                core.on_dropped(now, h, msg.message_id(), signed, out);
                if !out.send.is_empty() {
                    self.dispatch(core, out, None);
                }
            }
        }
        true
    }

    /// Send everything in `out` (at once where the link can, else through the writer) and
    /// hand the rest to the parameter task and the logger.
    fn dispatch(&self, core: &Core, out: &mut Out, received: Option<Instant>) {
        let tick = match (received, out.tick, out.send.iter().any(|o| o.from_tick)) {
            (Some(received), Some(seq), true) => Some(TickStamp {
                seq,
                t: out.rows.last().map_or(f64::NAN, |r| r.t),
                received,
            }),
            _ => None,
        };
        if !out.send.is_empty() {
            let msgs: Vec<(MavHeader, MavMessage)> = out
                .send
                .drain(..)
                .map(|Outgoing { header, msg, .. }| (header, msg))
                .collect();
            let handed = Instant::now();
            match self.link.try_send_now(&msgs) {
                Some(Ok(_)) => {
                    if let Some(s) = &tick {
                        record_latency(&self.log, s, handed, Instant::now());
                    }
                }
                Some(Err(e)) => {
                    note_send_failure(&self.stats, &e);
                }
                None => {
                    let _ = self.write.send(WriteItem { msgs, tick });
                }
            }
        }
        for n in out.notices.drain(..) {
            log_notice(&n);
        }
        for c in out.params.drain(..) {
            let _ = self.params.send(ParamInput::Cmd(c));
        }
        for r in out.rows.drain(..) {
            let _ = self.log.send(LogMsg::Row(Box::new(r)));
        }
        if out.tick.take().is_some() {
            self.stats.ticks.store(core.ticks(), Ordering::Relaxed);
        }
        self.stats
            .state
            .store(core.state().param_value() as u8, Ordering::Relaxed);
    }
}

struct ParamTaskConfig {
    save: bool,
    /// Why the last parameter save failed, from the logger.
    save_failure: watch::Receiver<Option<String>>,
    tlog_forced: bool,
    tlog_on: Arc<AtomicBool>,
}

async fn param_task(
    mut server: ParamServer,
    mut rx: mpsc::UnboundedReceiver<ParamInput>,
    store_tx: mpsc::UnboundedSender<ParamStore>,
    write: mpsc::UnboundedSender<WriteItem>,
    log: std_mpsc::Sender<LogMsg>,
    cfg: ParamTaskConfig,
    mut stop: watch::Receiver<bool>,
) {
    let mut save_failure = cfg.save_failure.clone();
    let mut pace = tokio::time::interval(LIST_PERIOD);
    pace.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let send = |server: &ParamServer, msg: MavMessage| {
        let _ = write.send(WriteItem {
            msgs: vec![(header(server.sysid(), server.compid()), msg)],
            tick: None,
        });
    };
    // An accepted change: to the tick (applied at its next tick), to the file, to the tlog switch.
    let changed = |server: &ParamServer, index: usize| {
        let store = server.store();
        if let Some(def) = store.def(index) {
            info!(
                name = def.name,
                value = store.get_index(index).unwrap_or(f32::NAN),
                "parameter changed"
            );
        }
        let _ = store_tx.send(store.clone());
        if cfg.save {
            let _ = log.send(LogMsg::SaveParams(Box::new(store.clone())));
        }
        cfg.tlog_on.store(
            cfg.tlog_forced || store.get_int("DH_LOG_TLOG") == 1,
            Ordering::Relaxed,
        );
    };
    loop {
        tokio::select! {
            biased;
            _ = stop.wait_for(|&s| s) => break,
            input = rx.recv() => match input {
                None => break,
                Some(ParamInput::Msg(h, msg)) => {
                    let reply = server.handle(&h, &msg);
                    for m in reply.send {
                        if let MavMessage::STATUSTEXT(s) = &m {
                            warn!(text = %crate::link::messages::field_text(&s.text), "parameter request refused");
                        }
                        send(&server, m);
                    }
                    if let Some(i) = reply.changed {
                        changed(&server, i);
                    }
                }
                Some(ParamInput::Cmd(ParamCmd::Sysid(s))) => server.set_sysid(s),
                Some(ParamInput::Cmd(ParamCmd::State(v))) => {
                    let before = server.store().get_by_name("DH_STATE");
                    if server.store_mut().set_internal("DH_STATE", v).is_ok()
                        && before != Some(v)
                        && let Some(i) = server.store().index_of("DH_STATE")
                        && let Some(m) = server.value_message(i)
                    {
                        send(&server, m);
                    }
                }
                Some(ParamInput::Cmd(ParamCmd::Ident(v))) => {
                    let Some(i) = server.store().index_of("DH_IDENT") else { continue };
                    let before = server.store().get_index(i);
                    if server.store_mut().set_index(i, v).is_ok() {
                        if let Some(m) = server.value_message(i) {
                            send(&server, m);
                        }
                        if before != Some(v) {
                            changed(&server, i);
                        }
                    }
                }
                Some(ParamInput::Cmd(ParamCmd::Depth(d))) => {
                    let Some(i) = server.store().index_of("DH_DEPTH") else { continue };
                    let before = server.store().get_index(i);
                    match server.store_mut().set_index(i, d) {
                        Ok(()) => {
                            if let Some(m) = server.value_message(i) {
                                send(&server, m);
                            }
                            if before != Some(d) {
                                changed(&server, i);
                            }
                        }
                        Err(e) => {
                            let text = format!("DH: set-point refused: {e}");
                            warn!("{text}");
                            for m in statustext(REFUSAL_SEVERITY, &text) {
                                send(&server, m);
                            }
                        }
                    }
                }
            },
            // A save that failed (full disk, read-only file) or the first that works again.
            Ok(()) = save_failure.changed() => {
                let failure = save_failure.borrow_and_update().clone();
                let text = match failure {
                    Some(e) => format!("DH: parameters kept in memory, NOT saved: {e}"),
                    None => "DH: parameters saved again".to_string(),
                };
                for m in statustext(REFUSAL_SEVERITY, &text) {
                    send(&server, m);
                }
            }
            // Paced only while a list is being sent: no wake-ups otherwise.
            _ = pace.tick(), if server.listing().is_some() => {
                for m in server.poll(LIST_BURST) {
                    send(&server, m);
                }
            }
        }
    }
}

fn log_notice(n: &Notice) {
    match n.level {
        Level::Info => info!("{}", n.text),
        Level::Warn => warn!("{}", n.text),
        Level::Critical => error!("{}", n.text),
    }
}
