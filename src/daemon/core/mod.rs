//! The daemon's brain, sans I/O: everything the control task does, as a state machine fed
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
//!
//! Files. `samples.rs` takes telemetry in (stamps, gaps, rates, a stall's backlog, reboots,
//! adoption), `tick.rs` runs a tick and applies parameters, `actuation.rs` sends the outputs,
//! `zero.rs` the depth zero (its own state, `zero::ZeroState`), `line.rs` a serial line's
//! budget (its own, `line::LineState`), `settings.rs` the parameters read once per change.
//! Each telemetry stream's record is a `Stream`; the parts with state of their own own it.

mod out;
mod settings;
mod zero;

use crate::params::key;
pub use out::{Level, Notice, Out, Outgoing, ParamCmd};
use settings::Settings;
use zero::ZeroState;
pub use zero::{SPEC_GRAV_WARN, ZERO_JUMP_M};

use super::authority::{Authority, Rule, Verdict as Authorised, change_to_us};
use super::autopilot_zero::{AutopilotZero, ZeroEvent};
use super::clock::{Pace, RateMeter, Repeats, Source, Stamp, TickClock, VehicleClock};
use super::gcs_check::{GcsCheck, Verdict};
use super::identity::{Autopilot, HeartbeatEvent, Identity, is_autopilot_heartbeat};
use super::loop_delay::LoopDelay;
use super::outputs::{OutMode, OutputConfig, Outputs, Refusal, RefusedBy, Role};
use super::pilot::{Commands, IdentEnd, Pilot, PilotError};
use super::provenance::{self, Provenance};
use super::report::{TickRow, named_values};
use super::setpoint::{self, SetPoint};
use super::streams::StreamRequester;
use super::supervisor::{
    Cause, Failsafe, Inputs, Limits, Output, PitchAccel, State, Step, Supervisor,
};
use super::telemetry::{self, DepthSource, Sample};
use crate::estimate::{Attitude, PA_PER_M_FRESH, VehicleState, ZeroSource};
use crate::link::messages::{
    command_ack, companion_heartbeat, field_text, header, named_value_float, sender_system,
    statustext_continued,
};
use crate::params::ParamStore;
use mavlink::MavHeader;
use mavlink::dialects::ardupilotmega::{
    MavCmd, MavMessage, MavResult, MavSeverity, MavState, PARAM_VALUE_DATA, TIMESYNC_DATA,
};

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
/// The alignment of the depth to the autopilot's own is logged after this many samples.
pub const ALIGN_REPORT_AFTER: u32 = 25;
/// Shortest wall time between two HEARTBEATs (they are 1 Hz of vehicle time).
pub const HEARTBEAT_MIN_WALL: f64 = 0.1;
/// Message kinds DH_TLM_TRIM stops at most (ArduSub sends about 30 the daemon does not read).
pub const TRIM_MAX: usize = 64;
/// Prefix of every STATUSTEXT the daemon sends.
pub const TEXT_PREFIX: &str = "DH: ";

#[derive(Debug, Clone, Copy)]
struct Burst {
    remaining: u8,
    next: f64,
}

/// Where the daemon sends one received message (the rule of `daemon::run`'s receive loop, and of the datagram fuzz harness).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Route {
    /// PARAM_* and FTP requests: the parameter task, after `Core::admits`.
    Params,
    /// Telemetry and commands the core reads.
    Core,
    /// Everything else: counted by `Core::on_dropped` (and asked stopped under DH_TLM_TRIM).
    Dropped,
}

/// The route of `msg`.
pub fn route(msg: &MavMessage) -> Route {
    match msg {
        MavMessage::PARAM_REQUEST_LIST(_)
        | MavMessage::PARAM_REQUEST_READ(_)
        | MavMessage::PARAM_SET(_)
        | MavMessage::FILE_TRANSFER_PROTOCOL(_) => Route::Params,
        m if Core::wants(m) => Route::Core,
        _ => Route::Dropped,
    }
}

/// One telemetry stream as received: the wall time it last came, the vehicle time of its last
/// sample, its rate, and how long its value has repeated itself (a hung sensor).
#[derive(Debug, Clone)]
struct Stream<T> {
    wall: Option<f64>,
    t: Option<f64>,
    rate: RateMeter,
    repeats: Repeats<T>,
}

impl<T: Default> Default for Stream<T> {
    fn default() -> Self {
        Self {
            wall: None,
            t: None,
            rate: RateMeter::new(RATE_WINDOW),
            repeats: Repeats::default(),
        }
    }
}

/// Telemetry being skipped after a stall (`Core::backlog_age`): ticks skipped, the oldest
/// sample's age (vehicle s), the first skipped sample's vehicle and wall time, and whether
/// the last one came slowly (not back to back).
#[derive(Debug, Clone, Copy)]
struct Backlog {
    skipped: u64,
    oldest: f64,
    first: (f64, f64),
    slow: bool,
}

/// The daemon's state machine. See the module comment.
#[derive(Debug, Clone)]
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
    /// Message ids asked stopped under DH_TLM_TRIM (at most [`TRIM_MAX`]).
    trimmed: Vec<u32>,
    gcs_check: Option<GcsCheck>,
    authority: Authority,
    provenance: Provenance,
    /// The link signs and checks frames (`--signing-key`).
    signing: bool,
    /// A serial line's capacity and use (`None`: a network link).
    line: Option<line::LineState>,
    /// The depth zero: the autopilot's, kept, refused (`zero.rs`).
    zero: ZeroState,
    /// The last tick commanded: its vehicle time, wall time and the pace then; and the
    /// backlog being skipped (`backlog_age`).
    tick_anchor: Option<(f64, f64, f64)>,
    backlog: Option<Backlog>,
    burst: Option<Burst>,
    /// What has come of each stream (`Stream`): attitude and depth.
    attitude: Stream<Attitude>,
    depth: Stream<f64>,
    /// Vehicle seconds per wall second, from the attitude stream.
    pace: Pace,
    /// Telemetry samples dropped as late (reordered) or repeated (duplicated) datagrams.
    dropped_samples: u64,
    /// Depth minus reference at the last tick that controlled (NaN otherwise).
    last_z_err: f64,
    /// DH_IDENT was 1 in the parameters the daemon started with (a manoeuvre cut short by a
    /// stop): set back to 0 at the first tick, so it reads as what is flying.
    ident_at_start: bool,
    /// The longest gap between two samples of a stream since the last tick, when it exceeded
    /// DH_FS_TIMEOUT (a stall seen only once data returns).
    gap: Option<f64>,
    /// Whether the log has said that depth or attitude repeat themselves, since they last moved.
    frozen_said: bool,
    /// Whether each stream's rate (attitude, depth) is said to be low.
    rate_low: [bool; 2],
    next_heartbeat: f64,
    next_nv: f64,
    last_row: Option<TickRow>,
    /// The dive rate in force last said (`report_dive_rate`).
    dive_rate: Option<f64>,
    /// The loop delay measured with TIMESYNC (DH_LAG_S −1), and the last figure logged.
    loop_delay: LoopDelay,
    lag_said: Option<f64>,
    /// The newest estimate (from the last tick), for the watchdog's decisions.
    last_state: Option<VehicleState>,
    seq: u64,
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
            trimmed: Vec::new(),
            gcs_check: None,
            authority: Authority::default(),
            provenance: Provenance::default(),
            signing: false,
            line: None,
            zero: ZeroState::default(),
            tick_anchor: None,
            backlog: None,
            burst: None,
            attitude: Stream::default(),
            depth: Stream::default(),
            pace: Pace::new(),
            dropped_samples: 0,
            last_z_err: f64::NAN,
            ident_at_start: params.get(key::DH_IDENT) != 0.0,
            gap: None,
            frozen_said: false,
            rate_low: [false; 2],
            next_heartbeat: 0.0,
            next_nv: 0.0,
            last_row: None,
            dive_rate: None,
            loop_delay: LoopDelay::default(),
            lag_said: None,
            last_state: None,
            seq: 0,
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

    /// Telemetry samples dropped as late (reordered) or duplicated datagrams.
    pub fn dropped_samples(&self) -> u64 {
        self.dropped_samples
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

    /// Whether [`Self::on_message`] does anything with a message of this kind (the control
    /// task drops the rest: SYS_STATUS, RC_CHANNELS, …).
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
                | MavMessage::COMMAND_LONG(_)
                | MavMessage::COMMAND_INT(_)
                | MavMessage::TIMESYNC(_)
                | MavMessage::DISTANCE_SENSOR(_)
        )
    }

    /// Whether this core reads `msg` under its settings: [`Self::wants`], less VFR_HUD when it
    /// is not the depth source (ArduSub sends it at 10 Hz: on a serial line worth stopping
    /// under DH_TLM_TRIM).
    pub fn reads(&self, msg: &MavMessage) -> bool {
        Self::wants(msg)
            && !(matches!(msg, MavMessage::VFR_HUD(_))
                && self.settings.depth_src != DepthSource::VfrHud)
    }

    /// The link signs what we send and checks what we receive: changes must be signed, and
    /// the autopilot's telemetry too unless DH_SIGN_TLM.
    pub fn set_signing(&mut self, on: bool) {
        self.signing = on;
    }

    /// May the sender of `msg` make the change it asks for (DH_SYSID_ENFORCE, and with a
    /// signing key, a valid signature: `signed`)? A refusal is told to the ground station and
    /// the log once per sender; a refused command is answered MAV_RESULT_DENIED. The control
    /// task asks this before it hands a PARAM_SET to the parameter task;
    /// [`Core::on_signed_message`] asks it itself.
    pub fn admits(&mut self, h: &MavHeader, msg: &MavMessage, signed: bool, out: &mut Out) -> bool {
        let rule = Rule {
            enforce: self.settings.sysid_enforce,
            gcs_sysid: self.settings.gcs_sysid,
            vehicle_sysid: self.identity.sysid(),
            compid: self.identity.compid(),
            signing: self.signing,
        };
        let Authorised::Refused { tell } = self.authority.judge(h, msg, signed, rule) else {
            return true;
        };
        if let Some(text) = tell {
            self.note(Level::Warn, &text, true, out);
        }
        if let Some(command) = command_of(msg) {
            self.send(ack_to(h, command, MavResult::MAV_RESULT_DENIED), false, out);
        }
        false
    }

    /// Say `text` to the log and, as STATUSTEXT, to the ground station (what the link
    /// reports about who it listens to).
    pub fn announce(&self, level: Level, text: &str, out: &mut Out) {
        self.note(level, text, true, out);
    }

    /// Frames claiming to be the autopilot dropped as another source's (`provenance.rs`).
    pub fn impostor_frames(&self) -> u64 {
        self.provenance.dropped()
    }

    /// Changes refused by DH_SYSID_ENFORCE since start.
    pub fn refused_changes(&self) -> u64 {
        self.authority.refused()
    }

    /// One received message at wall time `wall` (seconds since start, monotonic), unsigned.
    pub fn on_message(&mut self, wall: f64, h: &MavHeader, msg: &MavMessage, out: &mut Out) {
        self.on_signed_message(wall, h, msg, false, out);
    }

    /// One received message; `signed`: the link found a valid signature on it.
    pub fn on_signed_message(
        &mut self,
        wall: f64,
        h: &MavHeader,
        msg: &MavMessage,
        signed: bool,
        out: &mut Out,
    ) {
        if self.identity.is_self(h) || !self.admits(h, msg, signed, out) {
            return;
        }
        let autopilot = self.identity.is_autopilot(h)
            || (self.identity.autopilot().is_none()
                && matches!(msg, MavMessage::HEARTBEAT(hb) if is_autopilot_heartbeat(hb)));
        if autopilot && self.signing && !signed && !self.settings.sign_tlm {
            if let Some(text) = self.authority.unsigned_telemetry(wall) {
                self.note(Level::Warn, &text, true, out);
            }
            return;
        }
        if self.identity.is_autopilot(h) {
            let pace = self.pace.measured().then(|| self.pace.get());
            if let provenance::Verdict::Drop { report } = self.provenance.judge(wall, h, msg, pace)
            {
                if let Some(text) = report {
                    self.note(Level::Warn, &text, true, out);
                }
                return;
            }
        }
        if !self.reads(msg) {
            // A kind routed here that these settings do not read (VFR_HUD when it is not the
            // depth source): dropped, and under DH_TLM_TRIM asked stopped like the others.
            self.on_dropped(wall, h, mavlink::Message::message_id(msg), signed, out);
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
            f64::from(self.params.get(key::DH_DEPTH_MAX)),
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
        if let Some(command) = command_of(msg)
            && change_to_us(msg, self.identity.sysid(), self.identity.compid()).is_some()
        {
            // The daemon is driven by parameters and set-points; it carries out no command.
            self.send(
                ack_to(h, command, MavResult::MAV_RESULT_UNSUPPORTED),
                false,
                out,
            );
            return;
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
            MavMessage::TIMESYNC(t) if t.tc1 != 0 => self.on_timesync(t.tc1, t.ts1, out),
            MavMessage::PARAM_VALUE(p) => {
                if let Some(c) = self.gcs_check.as_mut() {
                    c.on_param_value(p);
                }
                self.zero_param_value(p, out);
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
            // 1 Hz of vehicle time (an autopilot-side watchdog counts in its own clock), at
            // most 10 per wall second.
            self.next_heartbeat = wall + (1.0 / self.pace.get()).max(HEARTBEAT_MIN_WALL);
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
        // While ticks run they send the reports: no wake-up of their own.
        if self.nv_period().is_some() && !self.ticking(wall) {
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
        for w in [self.attitude.wall, self.depth.wall].into_iter().flatten() {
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
        self.attitude.wall.is_some_and(|w| wall - w <= timeout)
    }

    /// NAMED_VALUE_FLOAT reports when due (DH_NV_RATE, wall time).
    fn named_values(&mut self, wall: f64, out: &mut Out) {
        if let Some(nv) = self.nv_period()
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
    /// The control task calls this after a tick, before it sends the tick's commands, so the
    /// reports share their batch (one datagram); without ticks the timer sends them.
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

mod actuation;
mod line;
mod samples;
mod tick;

#[cfg(test)]
mod tests;

/// The command a COMMAND_LONG / COMMAND_INT carries.
fn command_of(msg: &MavMessage) -> Option<MavCmd> {
    match msg {
        MavMessage::COMMAND_LONG(c) => Some(c.command),
        MavMessage::COMMAND_INT(c) => Some(c.command),
        _ => None,
    }
}

/// COMMAND_ACK of `command` to the sender of `h`.
fn ack_to(h: &MavHeader, command: MavCmd, result: MavResult) -> MavMessage {
    let mut ack = command_ack(command, result);
    if let MavMessage::COMMAND_ACK(a) = &mut ack {
        a.target_system = sender_system(h).unwrap_or(0);
        a.target_component = h.component_id;
    }
    ack
}
