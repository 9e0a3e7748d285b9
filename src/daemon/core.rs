//! The daemon's brain, sans I/O: everything the control-tick task does, as a state machine fed
//! with what arrived (`on_message`) and with the passing of wall time (`on_timer`), returning
//! what to send, what to log and what to change in the parameter store. The tokio tasks in
//! `run.rs` only move these values around, so this whole behaviour is unit-tested without a
//! socket.
//!
//! Time. Control ticks run in *vehicle* time: the ATTITUDE sample whose `time_boot_ms` crosses
//! the next tick boundary closes a tick (`clock::TickClock`), the laws integrate with that time,
//! and staleness is judged from the vehicle-time age of the newest accepted attitude and depth
//! samples. When telemetry stops altogether no tick closes, so a wall-clock watchdog judges it:
//! data not *received* for DH_FS_TIMEOUT of vehicle time is stale, the vehicle time that has
//! passed being the wall-clock age times the measured pace of vehicle time (`clock::Pace`: 1
//! on a real vehicle, the speed-up of a SITL). The pace is never taken below 1 and only errs
//! low (a stalled or restarted vehicle clock measures as 1), so the watchdog never fires
//! early; it fires DH_FS_TIMEOUT after the last message in vehicle time, but never sooner
//! than [`WATCHDOG_MIN_WALL`] of wall time (a SITL at ×10 goes neutral 0.5 s simulated =
//! 50 ms wall after the last message; at ×50 after 20 ms wall = 1 s simulated).
//!
//! Set-points. An accepted SET_POSITION_TARGET_* becomes DH_DEPTH through the parameter task,
//! so it is echoed as PARAM_VALUE, persisted, and applied at the next tick like a PARAM_SET.

use super::clock::{Pace, RateMeter, Source, Stamp, TickClock, VehicleClock};
use super::gcs_check::{GcsCheck, Verdict};
use super::identity::{HeartbeatEvent, Identity};
use super::outputs::{OutMode, OutputConfig, Outputs, Refusal, RefusedBy};
use super::pilot::{Commands, Pilot, PilotError};
use super::report::{TickRow, named_values};
use super::setpoint::{self, SetPoint};
use super::streams::StreamRequester;
use super::supervisor::{Cause, Failsafe, Inputs, Limits, Output, State, Step, Supervisor};
use super::telemetry::{self, DepthSource, Sample};
use crate::estimate::VehicleState;
use crate::link::messages::{companion_heartbeat, field_text, header, statustext_continued};
use crate::params::ParamStore;
use mavlink::MavHeader;
use mavlink::dialects::ardupilotmega::{MavCmd, MavMessage, MavSeverity, MavState};

/// A measured telemetry rate below this fraction of DH_RATE_HZ is reported.
pub const RATE_WARN_FRACTION: f64 = 0.5;
/// Vehicle seconds over which a telemetry rate is measured.
pub const RATE_WINDOW: f64 = 5.0;
/// The neutral command on leaving ENGAGED is sent this many times, [`NEUTRAL_SPACING`] apart
/// (a single lost datagram must not leave a fin deflected forever).
pub const NEUTRAL_REPEATS: u8 = 3;
pub const NEUTRAL_SPACING: f64 = 0.1;
/// Longest sleep between two timer calls (wall s): a floor under [`Core::next_timer`].
pub const TIMER_MAX: f64 = 0.25;
/// The watchdog's shortest wall-clock timeout: below it, scheduling jitter of a busy computer
/// would be taken for silence.
pub const WATCHDOG_MIN_WALL: f64 = 0.02;
/// Wall seconds without any autopilot after which the log says so (and again as often).
pub const ABSENCE_REPORT: f64 = 10.0;
/// Prefix of every STATUSTEXT the daemon sends.
pub const TEXT_PREFIX: &str = "DH: ";

/// How serious a notice is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Level {
    Info,
    Warn,
    Critical,
}

/// A line for the log (and, when `to_gcs`, a STATUSTEXT that has been queued already).
#[derive(Debug, Clone, PartialEq)]
pub struct Notice {
    pub level: Level,
    pub text: String,
    pub to_gcs: bool,
}

/// A message to send, with its header.
#[derive(Debug, Clone, PartialEq)]
pub struct Outgoing {
    pub header: MavHeader,
    pub msg: MavMessage,
    /// An actuator command computed by the tick closed during this call (for the latency
    /// measurement: receipt of the closing ATTITUDE → the command is on the wire).
    pub from_tick: bool,
}

/// A change the parameter task must make (it owns the store and the file).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ParamCmd {
    /// DH_STATE (read-only) follows the supervisor.
    State(f32),
    /// DH_DEPTH from an accepted set-point.
    Depth(f32),
    /// The adopted system id (the param server answers as it).
    Sysid(u8),
}

/// Everything one call produced. Reused between calls (`clear`) so the tick allocates little.
#[derive(Debug, Default)]
pub struct Out {
    pub send: Vec<Outgoing>,
    pub notices: Vec<Notice>,
    pub rows: Vec<TickRow>,
    pub params: Vec<ParamCmd>,
    /// Sequence number of a tick closed during this call.
    pub tick: Option<u64>,
}

impl Out {
    pub fn clear(&mut self) {
        self.send.clear();
        self.notices.clear();
        self.rows.clear();
        self.params.clear();
        self.tick = None;
    }
}

#[derive(Debug, Clone, Copy)]
struct Burst {
    remaining: u8,
    next: f64,
}

/// The values a parameter change can move that the core keeps itself.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Settings {
    enabled: bool,
    rate_hz: f64,
    fs_timeout: f64,
    depth_src: DepthSource,
    nv_period: Option<f64>,
}

impl Settings {
    fn from_params(p: &ParamStore) -> Self {
        let nv = f64::from(p.get("DH_NV_RATE"));
        Self {
            enabled: p.get_int("DH_ENABLE") == 1,
            rate_hz: f64::from(p.get("DH_RATE_HZ")),
            fs_timeout: f64::from(p.get("DH_FS_TIMEOUT")),
            depth_src: DepthSource::from_param(p.get_int("DH_DEPTH_SRC")),
            nv_period: (nv > 0.0).then(|| 1.0 / nv),
        }
    }
}

/// The daemon's state machine. See the module comment.
#[derive(Debug)]
pub struct Core {
    params: ParamStore,
    pending_params: Option<ParamStore>,
    settings: Settings,
    pilot: Pilot,
    supervisor: Supervisor,
    identity: Identity,
    clock: VehicleClock,
    ticks: TickClock,
    outputs: Outputs,
    streams: StreamRequester,
    gcs_check: Option<GcsCheck>,
    burst: Option<Burst>,
    /// Wall time each stream was last received.
    attitude_wall: Option<f64>,
    depth_wall: Option<f64>,
    /// Vehicle seconds per wall second, from the attitude stream.
    pace: Pace,
    /// Vehicle time of the last sample of each stream, and whether the gap before a sample
    /// exceeded DH_FS_TIMEOUT since the last tick (a stall seen only once data returns).
    attitude_t: Option<f64>,
    depth_t: Option<f64>,
    gap: Option<f64>,
    attitude_rate: RateMeter,
    depth_rate: RateMeter,
    rate_low: [bool; 2],
    next_heartbeat: f64,
    next_nv: f64,
    last_row: Option<TickRow>,
    /// The newest estimate (from the last tick), for the watchdog's decisions.
    last_state: Option<VehicleState>,
    seq: u64,
    /// Told the operator that the surface pressure cannot be calibrated while armed.
    calibration_blocked_said: bool,
    /// An autopilot was adopted before (a later adoption restarts vehicle time).
    had_autopilot: bool,
    /// Shutting down: only forced (neutral) commands go out.
    stopping: bool,
    /// Wall time from which a missing autopilot is reported (again).
    report_absence_at: f64,
}

impl Core {
    /// A core serving `params` as component `compid`. Fails only if the parameters make the
    /// pilot refuse (the store's own rules prevent that for stored values).
    pub fn new(params: ParamStore, compid: u8) -> Result<(Self, Vec<Notice>), PilotError> {
        let pilot = Pilot::new(&params)?;
        let outputs = Outputs::new(OutputConfig::from_params(&params));
        let settings = Settings::from_params(&params);
        let core = Self {
            supervisor: Supervisor::new(Limits::from_params(&params)),
            identity: Identity::new(compid),
            clock: VehicleClock::new(),
            ticks: TickClock::new(settings.rate_hz),
            outputs,
            streams: StreamRequester::new(),
            gcs_check: None,
            burst: None,
            attitude_wall: None,
            depth_wall: None,
            pace: Pace::new(),
            attitude_t: None,
            depth_t: None,
            gap: None,
            attitude_rate: RateMeter::new(RATE_WINDOW),
            depth_rate: RateMeter::new(RATE_WINDOW),
            rate_low: [false; 2],
            next_heartbeat: 0.0,
            next_nv: 0.0,
            last_row: None,
            last_state: None,
            seq: 0,
            calibration_blocked_said: false,
            had_autopilot: false,
            stopping: false,
            report_absence_at: ABSENCE_REPORT,
            pilot,
            settings,
            params,
            pending_params: None,
        };
        Ok((core, Vec::new()))
    }

    pub fn state(&self) -> State {
        self.supervisor.state()
    }

    pub fn identity(&self) -> &Identity {
        &self.identity
    }

    pub fn pilot(&self) -> &Pilot {
        &self.pilot
    }

    pub fn outputs(&self) -> &Outputs {
        &self.outputs
    }

    pub fn params(&self) -> &ParamStore {
        &self.params
    }

    /// Ticks closed so far.
    pub fn ticks(&self) -> u64 {
        self.seq
    }

    /// A new parameter set from the parameter task; applied at the next control tick (or by
    /// the watchdog when no tick runs).
    pub fn queue_params(&mut self, store: ParamStore) {
        self.pending_params = Some(store);
    }

    /// Whether [`Self::on_message`] does anything with a message of this kind (the reader
    /// drops the rest: SYS_STATUS, RC_CHANNELS, … need not wake the tick).
    pub fn wants(msg: &MavMessage) -> bool {
        matches!(
            msg,
            MavMessage::HEARTBEAT(_)
                | MavMessage::ATTITUDE(_)
                | MavMessage::SCALED_PRESSURE(_)
                | MavMessage::SCALED_PRESSURE2(_)
                | MavMessage::SCALED_PRESSURE3(_)
                | MavMessage::GLOBAL_POSITION_INT(_)
                | MavMessage::VFR_HUD(_)
                | MavMessage::LOCAL_POSITION_NED(_)
                | MavMessage::COMMAND_ACK(_)
                | MavMessage::STATUSTEXT(_)
                | MavMessage::PARAM_VALUE(_)
                | MavMessage::SET_POSITION_TARGET_GLOBAL_INT(_)
                | MavMessage::SET_POSITION_TARGET_LOCAL_NED(_)
        )
    }

    /// One received message at wall time `wall` (seconds since start, monotonic).
    pub fn on_message(&mut self, wall: f64, h: &MavHeader, msg: &MavMessage, out: &mut Out) {
        if self.identity.is_self(h) {
            return;
        }
        if let MavMessage::HEARTBEAT(hb) = msg {
            match self.identity.on_heartbeat(wall, h, hb) {
                Some(HeartbeatEvent::Adopted { sysid, compid }) => {
                    self.adopted(wall, sysid, compid, out);
                }
                Some(HeartbeatEvent::Armed) => {
                    self.note(Level::Info, "autopilot armed", false, out);
                }
                Some(HeartbeatEvent::Disarmed) => {
                    self.note(Level::Info, "autopilot disarmed", false, out);
                }
                None => {}
            }
            return;
        }
        match setpoint::parse(
            msg,
            self.identity.sysid(),
            self.identity.compid(),
            f64::from(self.params.get("DH_DEPTH_MAX")),
        ) {
            SetPoint::NotForUs => {}
            SetPoint::Accepted { depth, from } => {
                self.note(
                    Level::Info,
                    &format!("depth set-point {depth:.2} m from {from}"),
                    true,
                    out,
                );
                out.params.push(ParamCmd::Depth(depth as f32));
                return;
            }
            SetPoint::Refused { reason } => {
                self.note(Level::Warn, &reason, true, out);
                return;
            }
        }
        if !self.identity.is_autopilot(h) {
            return;
        }
        match msg {
            // An ACK addressed to another requester (MAVLink 2 target fields) is not ours; 0
            // means the autopilot did not say.
            MavMessage::COMMAND_ACK(a)
                if (a.target_system != 0 && a.target_system != self.identity.sysid())
                    || (a.target_component != 0
                        && a.target_component != self.identity.compid()) => {}
            MavMessage::COMMAND_ACK(a) => match a.command {
                MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => {
                    let mut msgs = Vec::new();
                    let note = self.streams.on_ack(wall, a.result, &mut msgs);
                    self.send_all(msgs, out);
                    if let Some(n) = note {
                        self.note(Level::Info, &n.text, false, out);
                    }
                }
                MavCmd::MAV_CMD_DO_SET_SERVO => {
                    if let Some(r) = self.outputs.on_ack(wall, a.result) {
                        self.report_refusal(r, out);
                    }
                }
                _ => {}
            },
            MavMessage::STATUSTEXT(s) => {
                let text = field_text(&s.text);
                if let Some(r) = self.outputs.on_autopilot_text(&text) {
                    self.report_refusal(r, out);
                }
            }
            MavMessage::PARAM_VALUE(p) => {
                if let Some(c) = self.gcs_check.as_mut() {
                    c.on_param_value(p);
                }
            }
            _ => {
                if let Some(sample) = telemetry::decode(msg, self.settings.depth_src) {
                    self.on_sample(wall, sample, out);
                }
            }
        }
    }

    /// The passing of wall time (call every 10 ms or so): HEARTBEAT, reports, request
    /// timeouts, the repeated neutral, and the watchdog that acts when no tick runs.
    pub fn on_timer(&mut self, wall: f64, out: &mut Out) {
        if self.identity.autopilot().is_some() {
            self.report_absence_at = wall + ABSENCE_REPORT;
        } else if wall >= self.report_absence_at {
            self.report_absence_at = wall + ABSENCE_REPORT;
            self.note(
                Level::Warn,
                "no autopilot HEARTBEAT heard yet (check --connect and the router endpoint)",
                false,
                out,
            );
        }
        if let Some(lost) = self.identity.check_timeout(wall) {
            self.note(
                Level::Warn,
                &format!(
                    "autopilot {}/{} silent for {:.0} s: treated as disarmed until heard again",
                    lost.sysid,
                    lost.compid,
                    super::identity::AUTOPILOT_TIMEOUT
                ),
                false,
                out,
            );
        }
        if wall >= self.next_heartbeat {
            self.next_heartbeat = wall + 1.0;
            let status = match self.state() {
                State::Idle => MavState::MAV_STATE_STANDBY,
                State::Engaged => MavState::MAV_STATE_ACTIVE,
                State::Failsafe(_) => MavState::MAV_STATE_CRITICAL,
            };
            self.send(companion_heartbeat(status), false, out);
        }
        let mut msgs = Vec::new();
        if let Some(n) = self.streams.poll(wall, &mut msgs) {
            self.note(Level::Warn, &n.text, false, out);
        }
        self.send_all(msgs, out);
        let verdict = self
            .gcs_check
            .as_mut()
            .and_then(|c| c.poll(wall, self.identity.sysid()));
        if let Some(v) = verdict {
            let level = if matches!(v, Verdict::Accepted { .. }) {
                Level::Info
            } else {
                Level::Warn
            };
            let text = v.text(self.identity.sysid());
            self.note(level, &text, level != Level::Info, out);
        }
        if !self.ticking(wall) {
            // While ticks run they send the reports (no wake-up of their own).
            self.named_values(wall, out);
        }
        self.watchdog(wall, out);
        self.neutral_repeats(wall, out);
    }

    /// When [`Self::on_timer`] has something to do next (wall time), at most [`TIMER_MAX`]
    /// after `wall`: the next HEARTBEAT, report, request time-out, repeat of the neutral,
    /// the moment telemetry would turn stale, the autopilot's time-out. The caller sleeps
    /// until then instead of waking at a fixed rate (each wake-up costs more CPU than the
    /// work it does).
    pub fn next_timer(&self, wall: f64) -> f64 {
        let mut next = wall + TIMER_MAX;
        let mut at = |t: f64| {
            if t > wall && t < next {
                next = t;
            }
        };
        at(self.next_heartbeat);
        if self.settings.nv_period.is_some() {
            at(self.next_nv);
        }
        if let Some(t) = self.streams.deadline() {
            at(t);
        }
        if let Some(t) = self.gcs_check.as_ref().and_then(GcsCheck::deadline) {
            at(t);
        }
        if let Some(b) = self.burst {
            at(b.next);
        }
        match self.identity.autopilot() {
            Some(a) => at(a.last_heartbeat + super::identity::AUTOPILOT_TIMEOUT),
            None => at(self.report_absence_at),
        }
        let timeout = self.wall_timeout();
        for w in [self.attitude_wall, self.depth_wall].into_iter().flatten() {
            at(w + timeout);
        }
        next
    }

    /// The wall-clock age at which received data has been DH_FS_TIMEOUT old in vehicle time.
    fn wall_timeout(&self) -> f64 {
        (self.settings.fs_timeout / self.pace.get()).max(WATCHDOG_MIN_WALL)
    }

    /// Are control ticks running (ATTITUDE received within the watchdog's timeout)?
    fn ticking(&self, wall: f64) -> bool {
        let timeout = self.wall_timeout();
        self.attitude_wall.is_some_and(|w| wall - w <= timeout)
    }

    /// NAMED_VALUE_FLOAT reports when due (DH_NV_RATE, wall time).
    fn named_values(&mut self, wall: f64, out: &mut Out) {
        if let Some(nv) = self.settings.nv_period
            && wall >= self.next_nv
        {
            self.next_nv = wall + nv;
            let ms = self.clock.latest().map_or(0, |t| (t * 1000.0) as u32);
            for m in named_values(ms, self.state(), self.last_row.as_ref()) {
                self.send(m, false, out);
            }
        }
    }

    /// The ground-station reports due at wall time `wall` (NAMED_VALUE_FLOAT at DH_NV_RATE).
    /// The tick task calls this right after it handed a tick's commands to the writer, so
    /// building the reports never delays a fin command; without ticks the timer sends them.
    pub fn reports(&mut self, wall: f64, out: &mut Out) {
        self.named_values(wall, out);
    }

    /// Stopping (SIGINT/SIGTERM): neutral fins and propeller if anything we drive may be off
    /// neutral or the state is not IDLE. Returns whether commands were queued.
    pub fn shutdown(&mut self, wall: f64, out: &mut Out) -> bool {
        self.stopping = true;
        let must = self.outputs.needs_neutral() || self.state() != State::Idle;
        if must && self.identity.autopilot().is_some() {
            self.note(
                Level::Info,
                "stopping: fins and propeller neutral",
                true,
                out,
            );
            self.drive_neutral(wall, true, out);
            true
        } else {
            false
        }
    }

    /// Send neutral again (a shutdown retry while commands are unacknowledged).
    pub fn resend_neutral(&mut self, wall: f64, out: &mut Out) {
        if self.identity.autopilot().is_some() {
            self.drive_neutral(wall, true, out);
        }
    }

    /// Commands sent and not yet acknowledged.
    pub fn outputs_in_flight(&self) -> usize {
        self.outputs.in_flight()
    }

    // ----- telemetry -----

    fn on_sample(&mut self, wall: f64, sample: Sample, out: &mut Out) {
        match sample {
            Sample::Attitude { ms, attitude } => {
                let Some(t) = self.stamp(wall, Source::Attitude, ms, out) else {
                    return;
                };
                self.attitude_wall = Some(wall);
                self.pace.sample(wall, t);
                self.note_gap(self.attitude_t, t);
                self.attitude_t = Some(t);
                self.pilot.estimator_mut().on_attitude(t, attitude);
                if let Some(rate) = self.attitude_rate.sample(t) {
                    self.check_rate(wall, 0, "ATTITUDE", rate, out);
                }
                if self.ticks.closes(t) {
                    self.tick(t, wall, out);
                }
            }
            Sample::Pressure { ms, hpa } => {
                let Some(t) = self.stamp(wall, Source::Depth, ms, out) else {
                    return;
                };
                self.depth_wall = Some(wall);
                self.count_depth(wall, t, out);
                if self.pilot.estimator().surface_hpa().is_none() {
                    // Calibrate only at the surface: while the autopilot says disarmed.
                    if self.identity.autopilot().is_none() || self.identity.armed() {
                        if self.identity.armed() && !self.calibration_blocked_said {
                            self.calibration_blocked_said = true;
                            self.note(
                                Level::Warn,
                                "surface pressure unknown and the vehicle is armed: set DH_SURF_PRESS or disarm at the surface",
                                true,
                                out,
                            );
                        }
                        return;
                    }
                    self.pilot.estimator_mut().on_pressure(t, hpa);
                    if let Some(p) = self.pilot.estimator().surface_hpa() {
                        self.note(
                            Level::Info,
                            &format!("surface pressure calibrated: {p:.2} hPa"),
                            true,
                            out,
                        );
                    }
                    return;
                }
                self.pilot.estimator_mut().on_pressure(t, hpa);
            }
            Sample::Depth { ms, z } => {
                let t = match ms {
                    Some(ms) => match self.stamp(wall, Source::Depth, ms, out) {
                        Some(t) => t,
                        None => return,
                    },
                    None => match self.clock.latest() {
                        Some(t) => t,
                        None => return,
                    },
                };
                self.depth_wall = Some(wall);
                self.count_depth(wall, t, out);
                self.pilot.estimator_mut().on_depth(t, z);
            }
            Sample::VelocityNed { ms, v } => {
                if let Some(t) = self.stamp(wall, Source::Velocity, ms, out) {
                    self.pilot.estimator_mut().on_velocity_ned(t, v);
                }
            }
        }
    }

    /// A stream's sample at `t` after one at `prev`: a gap longer than DH_FS_TIMEOUT means
    /// the data was stale in between, even if nobody looked.
    fn note_gap(&mut self, prev: Option<f64>, t: f64) {
        if let Some(p) = prev {
            let gap = t - p;
            if gap > self.settings.fs_timeout {
                self.gap = Some(self.gap.map_or(gap, |g| g.max(gap)));
            }
        }
    }

    fn count_depth(&mut self, wall: f64, t: f64, out: &mut Out) {
        self.note_gap(self.depth_t, t);
        self.depth_t = Some(t);
        if let Some(rate) = self.depth_rate.sample(t) {
            let name = self.settings.depth_src.name();
            self.check_rate(wall, 1, name, rate, out);
        }
    }

    /// Vehicle time of a sample; handles a reboot first.
    fn stamp(&mut self, wall: f64, source: Source, ms: u32, out: &mut Out) -> Option<f64> {
        match self.clock.observe(source, ms) {
            Stamp::Time(t) => Some(t),
            Stamp::Reboot(t) => {
                self.vehicle_restarted(wall, "autopilot rebooted (time_boot_ms went back)", out);
                Some(t)
            }
        }
    }

    /// Vehicle time restarted (reboot, or another autopilot): estimator and reference start
    /// again, Θ̂ is kept; an engaged hold becomes a telemetry failsafe until data is good.
    fn vehicle_restarted(&mut self, wall: f64, why: &str, out: &mut Out) {
        self.pilot.reboot();
        self.attitude_t = None;
        self.depth_t = None;
        self.gap = None;
        self.ticks.reset();
        self.supervisor.reset_clock();
        self.attitude_rate.reset();
        self.depth_rate.reset();
        self.note(
            Level::Warn,
            &format!("{why}: estimator and reference restarted, adaptation kept"),
            true,
            out,
        );
        if self.state() == State::Engaged {
            let inputs = Inputs {
                armed: self.identity.armed(),
                enabled: self.settings.enabled,
                fresh: false,
                finite: true,
                depth: f64::NAN,
                pitch: f64::NAN,
            };
            let step = self.supervisor.step(None, &inputs);
            self.act_on_step(step, None, wall, out);
        }
        self.request_streams(wall, out);
    }

    fn check_rate(&mut self, wall: f64, which: usize, name: &str, rate: f64, out: &mut Out) {
        let want = self.settings.rate_hz;
        let low = rate < RATE_WARN_FRACTION * want;
        if low && !self.rate_low[which] {
            self.rate_low[which] = true;
            self.note(
                Level::Warn,
                &format!(
                    "{name} arrives at {rate:.1} Hz (vehicle time), far below the {want} Hz asked for; asking again"
                ),
                false,
                out,
            );
            if self.streams.is_done() {
                self.request_streams(wall, out);
            }
        } else if !low && self.rate_low[which] {
            self.rate_low[which] = false;
            self.note(
                Level::Info,
                &format!("{name} now at {rate:.1} Hz"),
                false,
                out,
            );
        }
    }

    fn adopted(&mut self, wall: f64, sysid: u8, compid: u8, out: &mut Out) {
        self.note(
            Level::Info,
            &format!(
                "autopilot {sysid}/{compid} adopted: depthhold is {sysid}/{}",
                self.identity.compid()
            ),
            false,
            out,
        );
        out.params.push(ParamCmd::Sysid(sysid));
        self.clock.reset();
        if self.had_autopilot {
            self.vehicle_restarted(wall, "a new autopilot", out);
        } else {
            self.request_streams(wall, out);
        }
        self.had_autopilot = true;
        self.start_gcs_check(wall, out);
    }

    fn request_streams(&mut self, wall: f64, out: &mut Out) {
        let Some(ap) = self.identity.autopilot().copied() else {
            return;
        };
        let mut msgs = Vec::new();
        self.streams.start(
            wall,
            (ap.sysid, ap.compid),
            telemetry::wanted_messages(self.settings.depth_src),
            self.settings.rate_hz,
            &mut msgs,
        );
        self.send_all(msgs, out);
    }

    fn start_gcs_check(&mut self, wall: f64, out: &mut Out) {
        if self.outputs.config().mode != OutMode::RcOverride {
            self.gcs_check = None;
            return;
        }
        let Some(ap) = self.identity.autopilot().copied() else {
            return;
        };
        let (check, reqs) = GcsCheck::start(wall, (ap.sysid, ap.compid));
        self.gcs_check = Some(check);
        self.send_all(reqs, out);
    }

    // ----- the tick -----

    fn tick(&mut self, t: f64, wall: f64, out: &mut Out) {
        self.apply_params(t, wall, out);
        self.seq += 1;
        out.tick = Some(self.seq);
        let est = self.pilot.estimator();
        let state = est.state(t);
        let ages = est.ages(t);
        let timeout = self.settings.fs_timeout;
        let wall_fresh = self.wall_fresh(wall);
        let gap = self.gap.take();
        let fresh =
            ages.attitude <= timeout && ages.depth <= timeout && wall_fresh && gap.is_none();
        let inputs = Inputs {
            armed: self.identity.armed(),
            enabled: self.settings.enabled,
            fresh,
            finite: state.is_some_and(|s| state_is_finite(&s)),
            depth: state.map_or(f64::NAN, |s| s.z),
            pitch: state.map_or(f64::NAN, |s| s.attitude.pitch),
        };
        self.last_state = state;
        let step = self.supervisor.step(Some(t), &inputs);
        self.act_on_step(step, Some(t), wall, out);
        let mut output = step.output;
        if output == Output::Control && !self.pilot.is_engaged() {
            // The supervisor holds but the pilot lost its engagement (e.g. after a reboot):
            // restart it from the measured state.
            if self.pilot.engage(t).is_err() {
                let step = self.supervisor.command_fault();
                self.act_on_step(step, Some(t), wall, out);
                output = step.output;
            }
        }
        let tick = match output {
            Output::Surface => None,
            _ => Some(self.pilot.tick(t)),
        };
        let mut commands = match output {
            Output::Off => None,
            Output::Control => tick.map(|k| k.commands),
            Output::Neutral => Some(Commands::NEUTRAL),
            Output::Surface => Some(self.pilot.surfacing(t, fresh)),
        };
        if output == Output::Control && commands.is_some_and(|c| !commands_finite(&c)) {
            let step = self.supervisor.command_fault();
            self.act_on_step(step, Some(t), wall, out);
            commands = Some(Commands::NEUTRAL);
        }
        let pwm = commands.map(|c| self.outputs.config().pwm(&c));
        if let Some(p) = pwm {
            self.drive(wall, p, false, true, out);
        }
        let (reference, depth) = match tick {
            Some(k) => (k.reference, Some(k.depth)),
            None => (self.pilot.reference_mut().step(t), None),
        };
        let c = commands.unwrap_or(Commands {
            stern: f64::NAN,
            rudder: f64::NAN,
            thrust: f64::NAN,
        });
        let s = state;
        let z_err = s.map_or(f64::NAN, |s| s.z - reference.z);
        let row = TickRow {
            seq: self.seq,
            t,
            wall,
            state: self.state(),
            z: s.map_or(f64::NAN, |s| s.z),
            z_dot: s.map_or(f64::NAN, |s| s.z_dot),
            pitch: s.map_or(f64::NAN, |s| s.attitude.pitch),
            q: s.map_or(f64::NAN, |s| s.attitude.q),
            u: s.map_or(f64::NAN, |s| s.u),
            w: s.map_or(f64::NAN, |s| s.w),
            z_d: reference.z,
            z_d_dot: reference.z_dot,
            // x1 of the law when it ran, else the same quantity from the estimate.
            x1: match depth {
                Some(d) if d.fault.is_none() => d.x1,
                _ => z_err,
            },
            x2: depth.map_or(f64::NAN, |d| d.x2),
            x3: depth.map_or(f64::NAN, |d| d.x3),
            theta_cmd: depth.map_or(f64::NAN, |d| d.theta_cmd),
            stern: c.stern,
            rudder: c.rudder,
            thrust: c.thrust,
            pwm: pwm.unwrap_or([0; 3]),
            fault: depth.and_then(|d| d.fault),
            adaptation_frozen: self.pilot.depth_controller().adaptation_frozen(),
            glitches: self.pilot.estimator().glitches(),
        };
        self.last_row = Some(row);
        out.rows.push(row);
    }

    /// Turn a supervisor step into actions and reports.
    fn act_on_step(&mut self, step: Step, t: Option<f64>, wall: f64, out: &mut Out) {
        if let Some(tr) = step.transition {
            out.params.push(ParamCmd::State(tr.to.param_value()));
            let (level, text) = self.describe(tr.to, tr.cause);
            self.note(level, &text, true, out);
            match tr.to {
                State::Failsafe(_) | State::Idle => {
                    self.pilot.disengage();
                    self.pilot.freeze_adaptation(true);
                }
                State::Engaged => {}
            }
            if tr.neutralise() {
                self.burst = Some(Burst {
                    remaining: NEUTRAL_REPEATS - 1,
                    next: wall + NEUTRAL_SPACING,
                });
                self.drive_neutral(wall, true, out);
            } else if tr.to != State::Idle {
                self.burst = None;
            }
        }
        if step.engage
            && let Some(t) = t
        {
            match self.pilot.engage(t) {
                Ok(()) => self.pilot.freeze_adaptation(false),
                Err(e) => {
                    self.note(Level::Warn, &format!("cannot engage: {e}"), false, out);
                    let step = self.supervisor.command_fault();
                    self.act_on_step(step, None, wall, out);
                }
            }
        }
    }

    fn describe(&self, to: State, cause: Cause) -> (Level, String) {
        let depth = self.params.get("DH_DEPTH");
        match (to, cause) {
            (State::Engaged, Cause::Recovered) => (
                Level::Info,
                format!(
                    "ENGAGED again: telemetry good for {} s",
                    self.supervisor.limits().recover
                ),
            ),
            (State::Engaged, _) => (Level::Info, format!("ENGAGED: holding {depth} m")),
            (State::Idle, Cause::Disabled) => (Level::Info, "IDLE: DH_ENABLE is 0".into()),
            (State::Idle, _) => (Level::Info, "IDLE: disarmed".into()),
            (State::Failsafe(f), _) => (Level::Critical, self.failsafe_text(f)),
        }
    }

    fn failsafe_text(&self, f: Failsafe) -> String {
        let s = self.last_state;
        match f {
            Failsafe::Stale => format!(
                "FAILSAFE: telemetry older than {} s: fins neutral",
                self.settings.fs_timeout
            ),
            Failsafe::NonFinite => "FAILSAFE: estimate not finite: fins neutral".into(),
            Failsafe::DepthLimit => format!(
                "FAILSAFE latched: depth {:.1} m beyond DH_DEPTH_MAX {} m: surfacing until DH_ENABLE is toggled",
                s.map_or(f64::NAN, |s| s.z),
                self.supervisor.limits().depth_max
            ),
            Failsafe::PitchLimit => format!(
                "FAILSAFE latched: pitch {:.0} deg beyond DH_FS_PITCH {:.0} deg: surfacing until DH_ENABLE is toggled",
                s.map_or(f64::NAN, |s| s.attitude.pitch.to_degrees()),
                self.supervisor.limits().pitch_max.to_degrees()
            ),
        }
    }

    /// Have attitude and depth been received within the watchdog's timeout?
    fn wall_fresh(&self, wall: f64) -> bool {
        let timeout = self.wall_timeout();
        let fresh = |w: Option<f64>| w.is_some_and(|w| wall - w <= timeout);
        fresh(self.attitude_wall) && fresh(self.depth_wall)
    }

    /// When no tick runs (attitude not received within the watchdog's timeout), or the
    /// vehicle is disarmed or disabled, the supervisor is evaluated here.
    fn watchdog(&mut self, wall: f64, out: &mut Out) {
        let ticking = self.ticking(wall);
        if !ticking && self.pending_params.is_some() {
            let t = self.clock.latest().unwrap_or(0.0);
            self.apply_params(t, wall, out);
        }
        let fresh = self.wall_fresh(wall);
        let armed = self.identity.armed();
        let enabled = self.settings.enabled;
        if fresh && armed && enabled {
            return;
        }
        if self.state() == State::Idle && !(armed && enabled) {
            return;
        }
        let s = self.last_state;
        let inputs = Inputs {
            armed,
            enabled,
            fresh,
            finite: s.is_some_and(|s| state_is_finite(&s)),
            depth: s.map_or(f64::NAN, |s| s.z),
            pitch: s.map_or(f64::NAN, |s| s.attitude.pitch),
        };
        let step = self.supervisor.step(None, &inputs);
        self.act_on_step(step, None, wall, out);
        if ticking || self.burst_active() {
            return;
        }
        // No ticks: keep the failsafe's command alive from here.
        let commands = match step.output {
            Output::Neutral => Commands::NEUTRAL,
            Output::Surface => self.pilot.surfacing_config().command(None),
            Output::Off | Output::Control => return,
        };
        let pwm = self.outputs.config().pwm(&commands);
        self.drive(wall, pwm, false, false, out);
    }

    fn burst_active(&self) -> bool {
        self.burst.is_some() && self.state() == State::Idle
    }

    fn neutral_repeats(&mut self, wall: f64, out: &mut Out) {
        let Some(b) = self.burst else {
            return;
        };
        if self.state() != State::Idle {
            self.burst = None;
            return;
        }
        if wall < b.next {
            return;
        }
        self.drive_neutral(wall, true, out);
        self.burst = (b.remaining > 1).then(|| Burst {
            remaining: b.remaining - 1,
            next: wall + NEUTRAL_SPACING,
        });
    }

    fn drive_neutral(&mut self, wall: f64, force: bool, out: &mut Out) {
        let pwm = self.outputs.config().neutral();
        self.drive(wall, pwm, force, false, out);
    }

    fn drive(&mut self, wall: f64, pwm: [u16; 3], force: bool, from_tick: bool, out: &mut Out) {
        if self.stopping && !force {
            return;
        }
        let Some(ap) = self.identity.autopilot().copied() else {
            return;
        };
        let mut msgs = Vec::with_capacity(3);
        self.outputs
            .drive(wall, (ap.sysid, ap.compid), pwm, force, &mut msgs);
        let h = self.header();
        out.send.extend(msgs.into_iter().map(|msg| Outgoing {
            header: h,
            msg,
            from_tick,
        }));
    }

    fn apply_params(&mut self, t: f64, wall: f64, out: &mut Out) {
        let Some(p) = self.pending_params.take() else {
            return;
        };
        if let Err(e) = self.pilot.set_params(t, &p) {
            self.note(
                Level::Warn,
                &format!("parameters not applied: {e}"),
                true,
                out,
            );
            return;
        }
        self.supervisor.set_limits(Limits::from_params(&p));
        let target = self
            .identity
            .autopilot()
            .map_or((0, 0), |a| (a.sysid, a.compid));
        let mut msgs = Vec::new();
        let old_mode = self.outputs.config().mode;
        self.outputs
            .set_config(OutputConfig::from_params(&p), wall, target, &mut msgs);
        if self.identity.autopilot().is_some() {
            self.send_all(msgs, out);
        }
        let old = self.settings;
        self.settings = Settings::from_params(&p);
        if old.rate_hz != self.settings.rate_hz {
            self.ticks.set_rate(self.settings.rate_hz);
        }
        if old.rate_hz != self.settings.rate_hz || old.depth_src != self.settings.depth_src {
            self.attitude_rate.reset();
            self.depth_rate.reset();
            self.request_streams(wall, out);
        }
        if old.nv_period != self.settings.nv_period {
            self.next_nv = wall;
        }
        if old_mode != self.outputs.config().mode {
            self.start_gcs_check(wall, out);
        }
        self.params = p;
    }

    fn report_refusal(&mut self, r: Refusal, out: &mut Out) {
        let text = match r.by {
            RefusedBy::Ack(result) => format!(
                "servo {} ({}) refused by the autopilot ({result:?}); no longer commanded. Set SERVO{}_FUNCTION to 0, 1 or RCINn",
                r.channel,
                r.role.name(),
                r.channel
            ),
            RefusedBy::Text => format!(
                "servo {} ({}) is in use by the autopilot; no longer commanded",
                r.channel,
                r.role.name()
            ),
        };
        self.note(Level::Warn, &text, true, out);
    }

    // ----- sending -----

    fn header(&self) -> MavHeader {
        header(self.identity.sysid(), self.identity.compid())
    }

    fn send(&self, msg: MavMessage, from_tick: bool, out: &mut Out) {
        out.send.push(Outgoing {
            header: self.header(),
            msg,
            from_tick,
        });
    }

    fn send_all(&self, msgs: Vec<MavMessage>, out: &mut Out) {
        let h = self.header();
        out.send.extend(msgs.into_iter().map(|msg| Outgoing {
            header: h,
            msg,
            from_tick: false,
        }));
    }

    fn note(&self, level: Level, text: &str, to_gcs: bool, out: &mut Out) {
        if to_gcs {
            let severity = match level {
                Level::Info => MavSeverity::MAV_SEVERITY_INFO,
                Level::Warn => MavSeverity::MAV_SEVERITY_WARNING,
                Level::Critical => MavSeverity::MAV_SEVERITY_CRITICAL,
            };
            let full = format!("{TEXT_PREFIX}{text}");
            for m in statustext_continued(severity, &full, TEXT_PREFIX) {
                self.send(m, false, out);
            }
        }
        out.notices.push(Notice {
            level,
            text: text.to_string(),
            to_gcs,
        });
    }
}

fn state_is_finite(s: &VehicleState) -> bool {
    let a = s.attitude;
    [s.z, s.z_dot, a.roll, a.pitch, a.yaw, a.q, s.u, s.w]
        .iter()
        .all(|v| v.is_finite())
}

fn commands_finite(c: &Commands) -> bool {
    c.stern.is_finite() && c.rudder.is_finite() && c.thrust.is_finite()
}

#[cfg(test)]
#[path = "core_tests.rs"]
mod tests;
