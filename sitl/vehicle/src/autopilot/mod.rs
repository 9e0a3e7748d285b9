//! The ArduSub-like autopilot of the SITL, as a pure state machine over simulated time: the
//! world (plant, sensors), modes and arming, the 16 servo outputs with their SERVOn_FUNCTION,
//! RC overrides, the stream schedule, the PARAM protocol over its own table, the commands and
//! the fault parameters. `handle` takes what arrived, `step` advances one control period and
//! returns what to send. No socket, no thread, no wall clock: `serve` owns those.
//!
//! Where ArduSub's behaviour is imitated, the module that does it cites docs/reference/ardusub-mavlink.md.
//! The SITL never moves a fin or the propeller by itself: the surfaces follow the outputs only.

pub mod actuation;
mod commands;
pub mod faults;
pub mod modes;
pub mod output;
pub mod params;
pub mod rc;
pub mod servos;
pub mod streams;
pub mod telemetry;
pub mod world;

use crate::plant::InitialState;
use crate::rng::Rng;
use actuation::SurfaceMap;
use depthhold::daemon::outputs::SCRIPT_GROUP;
use depthhold::link::MavHeader;
use depthhold::link::dialect::{MavMessage, MavSeverity};
use depthhold::link::messages::{AUTOPILOT_COMPID, sender_system, statustext};
use depthhold::link::param_server::{ParamServer, ParamServerError};
use depthhold::params::{ParamError, ParamStore};
use faults::SensorFaults;
use modes::Autopilot;
use output::{Kind, Outgoing, OutputStage, To};
use params::{CHANNELS, IDX};
use rc::RcInput;
use servos::ServoOutputs;
use streams::{Schedule, Stream};
use telemetry::Instant;
use world::{World, WorldConfig, WorldError};

/// The vehicle's control period (µs): outputs, streams and the physics advance in steps of
/// 5 ms (200 Hz; ArduSub's main loop runs at 400 Hz). The plant sub-steps at its own rate.
pub const STEP_US: u64 = 5_000;
/// How long a DH_OUT_MODE 2 command holds its output (µs): depthhold-watchdog.lua's
/// DHW_TIMEOUT default.
pub const SCRIPT_TIMEOUT_US: u64 = 1_500_000;

/// PARAM_VALUEs of a list request sent per step (1000 per second of simulated time).
const PARAMS_PER_STEP: usize = 5;

/// The vehicle's MAVLink system id.
pub const SYSID: u8 = 1;

/// Why a vehicle could not be built.
#[derive(Debug, thiserror::Error)]
pub enum VehicleError {
    #[error(transparent)]
    World(#[from] WorldError),
    #[error("parameter table: {0}")]
    Params(#[from] ParamServerError),
}

/// The simulated autopilot and its world.
#[derive(Debug)]
pub struct Vehicle {
    time_us: u64,
    world: World,
    params: ParamServer,
    autopilot: Autopilot,
    rc: RcInput,
    servos: ServoOutputs,
    servo_pwm: [u16; CHANNELS],
    schedule: Schedule,
    output: OutputStage,
    pending_glitch_m: f64,
    /// When a glitch of SIM_GLITCH_S ends (`None`: a one-sample glitch, or none).
    glitch_until_us: Option<u64>,
    faults: SensorFaults,
    /// Draws of the latency jitter (SIM_LATENCY_JIT).
    jitter: Rng,
    /// Simulated time at which the autopilot (last) booted: `time_boot_ms` counts from it.
    boot_us: u64,
    /// A scenario's `[[faults]]` still to come: (simulated time µs, parameter, value).
    scheduled: std::collections::VecDeque<(u64, String, f32)>,
    unix_boot_us: u64,
}

/// Seed stream of the latency jitter.
const STREAM_JITTER: u64 = 302;

impl Vehicle {
    /// A vehicle in `world`, with parameter values `store` (defaults, scenario and file
    /// already applied), whose SYSTEM_TIME counts from `unix_boot_us`. Boots disarmed in
    /// MANUAL. Its water sensor is zeroed where the hull floats (BARO2_GND_PRESS), as ArduSub
    /// zeroes its own at boot at the surface; a run that starts under water is one whose
    /// autopilot was booted at the surface before the dive. The hull's air barometer is
    /// zeroed to the air pressure.
    pub fn new(
        world: &WorldConfig,
        mut store: ParamStore,
        unix_boot_us: u64,
    ) -> Result<Self, VehicleError> {
        let mut world_now = World::new(world)?;
        let air_pa = world.sensors.pressure.surface_hpa * 100.0;
        let afloat = InitialState::at_surface(&world.model, world.environment.buoyancy_offset_n);
        let depth = afloat.position_ned.z.max(0.0);
        let water_pa = air_pa + world_now.hpa_per_metre() * depth * 100.0;
        // Finite, positive pressures always fit; the defaults stay otherwise.
        let _ = store.set_internal("BARO1_GND_PRESS", air_pa as f32);
        let _ = store.set_internal("BARO2_GND_PRESS", water_pa as f32);
        world_now.set_baro_noise(f64::from(store.values()[IDX.baro_rnd]))?;

        let mut vehicle = Self {
            time_us: 0,
            world: world_now,
            params: ParamServer::new(store, SYSID, AUTOPILOT_COMPID)?,
            autopilot: Autopilot::default(),
            rc: RcInput::default(),
            servos: ServoOutputs::default(),
            servo_pwm: [0; CHANNELS],
            schedule: Schedule::default(),
            output: OutputStage::default(),
            pending_glitch_m: 0.0,
            glitch_until_us: None,
            faults: SensorFaults::default(),
            jitter: Rng::stream(world.seed, STREAM_JITTER),
            boot_us: 0,
            scheduled: world
                .faults
                .iter()
                .map(|f| ((f.at_s * 1e6) as u64, f.name.clone(), f.value as f32))
                .collect(),
            unix_boot_us,
        };
        vehicle.update_outputs();
        let stall = vehicle.param(IDX.tlm_stall);
        vehicle.output.stall(0, stall);
        for index in [
            IDX.depth_glitch,
            IDX.baro_fault,
            IDX.att_freeze,
            IDX.fin_stuck,
        ] {
            vehicle.param_changed(index);
        }
        Ok(vehicle)
    }

    /// Simulated time since boot (µs).
    pub fn time_us(&self) -> u64 {
        self.time_us
    }

    /// The true state of the plant.
    pub fn world(&self) -> &World {
        &self.world
    }

    pub fn autopilot(&self) -> &Autopilot {
        &self.autopilot
    }

    /// The PWM of outputs 1..16.
    pub fn servo_pwm(&self) -> [u16; CHANNELS] {
        self.servo_pwm
    }

    pub fn params(&self) -> &ParamStore {
        self.params.store()
    }

    /// SIM_SPEEDUP.
    pub fn speedup(&self) -> f64 {
        f64::from(self.param(IDX.speedup))
    }

    /// SIM_PKT_LOSS as a probability.
    pub fn packet_loss(&self) -> f64 {
        f64::from(self.param(IDX.pkt_loss)) / 100.0
    }

    fn param(&self, index: usize) -> f32 {
        self.params.store().values()[index]
    }

    /// SIM_LATENCY_MS with a draw of SIM_LATENCY_JIT (never below 0; the output stage keeps
    /// the order).
    fn latency_us(&mut self) -> u64 {
        let (latency, jitter) = (
            f64::from(self.param(IDX.latency_ms)),
            f64::from(self.param(IDX.latency_jit)),
        );
        let jitter = if jitter > 0.0 {
            self.jitter.uniform_range(-jitter, jitter)
        } else {
            0.0
        };
        ((latency + jitter).max(0.0) * 1000.0) as u64
    }

    /// SIM_PKT_LOSS_IN as a probability.
    pub fn packet_loss_in(&self) -> f64 {
        f64::from(self.param(IDX.pkt_loss_in)) / 100.0
    }

    /// (SIM_PKT_DUP, SIM_PKT_REORDER) as probabilities.
    pub fn duplication_and_reordering(&self) -> (f64, f64) {
        (
            f64::from(self.param(IDX.pkt_dup)) / 100.0,
            f64::from(self.param(IDX.pkt_reorder)) / 100.0,
        )
    }

    /// Queue messages for the clients the router names (every one, for a broadcast).
    fn reply(&mut self, msgs: impl IntoIterator<Item = MavMessage>) {
        self.reply_to(To::Routed, msgs);
    }

    fn reply_to(&mut self, to: To, msgs: impl IntoIterator<Item = MavMessage>) {
        let (now, latency) = (self.time_us, self.latency_us());
        for m in msgs {
            self.output.push(now, latency, Kind::Reply, m, to);
        }
    }

    fn text(&mut self, severity: MavSeverity, text: &str) {
        self.reply(statustext(severity, text));
    }

    /// Set a parameter from inside (a test's fault injection, the CLI): the table's rules
    /// apply, and the change is announced with PARAM_VALUE as a PARAM_SET's would be.
    pub fn set_param(&mut self, name: &str, value: f32) -> Result<f32, ParamError> {
        let index = self
            .params
            .store()
            .index_of(name)
            .ok_or_else(|| ParamError::Unknown {
                name: name.to_string(),
            })?;
        let old = self.param(index);
        self.params.store_mut().set_index(index, value)?;
        if self.param(index) != old {
            self.param_changed(index);
        }
        self.reply(self.params.value_message(index));
        Ok(self.param(index))
    }

    /// Set a parameter the vehicle owns the value of (fault parameters returning to 0) and
    /// announce it.
    fn set_internal(&mut self, index: usize, value: f32) {
        let name = self.params.store().defs()[index].name;
        if self.params.store_mut().set_internal(name, value).is_ok() {
            self.reply(self.params.value_message(index));
        }
    }

    /// React to a parameter whose value changed.
    fn param_changed(&mut self, index: usize) {
        let value = self.param(index);
        if index == IDX.tlm_stall {
            self.output.stall(self.time_us, value);
        } else if index == IDX.depth_glitch {
            self.pending_glitch_m = f64::from(value);
            let seconds = f64::from(self.param(IDX.glitch_s));
            self.glitch_until_us =
                (value != 0.0 && seconds > 0.0).then(|| self.time_us + (seconds * 1e6) as u64);
        } else if index == IDX.baro_fault || index == IDX.baro_fault_s {
            let (kind, seconds) = (self.param(IDX.baro_fault), self.param(IDX.baro_fault_s));
            self.faults.set_baro(self.time_us, kind, seconds);
        } else if index == IDX.att_freeze {
            self.faults.freeze_attitude(self.time_us, value);
        } else if index == IDX.reboot && value > 0.0 {
            self.reboot(value);
        } else if index == IDX.fin_stuck || index == IDX.fin_stuck_deg {
            self.world.apply_fin_fault(
                self.param(IDX.fin_stuck),
                self.param(IDX.fin_stuck_deg),
                index == IDX.fin_stuck,
            );
        } else if index == IDX.baro_rnd
            && let Err(e) = self.world.set_baro_noise(f64::from(value))
        {
            self.text(MavSeverity::MAV_SEVERITY_WARNING, &e.to_string());
        }
    }

    /// The autopilot reboots now (SIM_REBOOT) and boots for `seconds`: silent meanwhile (its
    /// streams stall, what it is sent is lost), then disarmed in MANUAL with its clock from 0,
    /// its stream intervals, RC overrides and script commands forgotten; the parameters kept,
    /// as its EEPROM keeps them. The world goes on.
    fn reboot(&mut self, seconds: f32) {
        let boot_us = self.time_us + (f64::from(seconds) * 1e6) as u64;
        self.unix_boot_us += boot_us - self.boot_us;
        self.boot_us = boot_us;
        self.autopilot = Autopilot::default();
        self.rc = RcInput::default();
        self.servos = ServoOutputs::default();
        self.schedule = Schedule::default();
        self.output = OutputStage::default();
        self.output.stall(self.time_us, seconds);
    }

    /// Whether the autopilot is booting (after SIM_REBOOT): it hears nothing.
    fn booting(&self) -> bool {
        self.time_us < self.boot_us
    }

    /// Handle one message that the router gave to the vehicle. Replies go out with the next
    /// [`Self::step`]. (SET_MODE and REQUEST_DATA_STREAM are deprecated, and ArduSub serves
    /// them.)
    #[allow(deprecated)]
    pub fn handle(&mut self, from: &MavHeader, msg: &MavMessage) {
        if self.booting() {
            return;
        }
        match msg {
            MavMessage::PARAM_REQUEST_LIST(r)
                if self
                    .params
                    .is_addressed_to_us(r.target_system, r.target_component) =>
            {
                self.text(
                    MavSeverity::MAV_SEVERITY_INFO,
                    "ArduSub V4.7.0-dev (depthhold-sitl)",
                );
                self.text(
                    MavSeverity::MAV_SEVERITY_INFO,
                    &format!("Frame: {} (depthhold-sitl)", self.world.model().name()),
                );
                self.handle_params(from, msg);
            }
            MavMessage::PARAM_REQUEST_READ(_) | MavMessage::PARAM_SET(_) => {
                self.handle_params(from, msg);
            }
            MavMessage::COMMAND_LONG(c) => {
                let p = [
                    c.param1, c.param2, c.param3, c.param4, c.param5, c.param6, c.param7,
                ];
                self.command(from, c.command, p);
            }
            MavMessage::COMMAND_INT(c) => {
                let p = [
                    c.param1, c.param2, c.param3, c.param4, c.x as f32, c.y as f32, c.z,
                ];
                self.command(from, c.command, p);
            }
            MavMessage::SET_MODE(m) if m.target_system == SYSID || m.target_system == 0 => {
                self.set_mode_message(from, m);
            }
            MavMessage::REQUEST_DATA_STREAM(r)
                if r.target_system == SYSID || r.target_system == 0 =>
            {
                let rate = match r.start_stop {
                    0 => 0,
                    1 => r.req_message_rate.min(streams::MAX_GROUP_RATE_HZ),
                    _ => return,
                };
                self.schedule
                    .request_group(r.req_stream_id, rate, self.time_us);
            }
            MavMessage::RC_CHANNELS_OVERRIDE(o) => {
                let gcs = self.param(IDX.gcs_sysid) as u8;
                self.rc.apply(sender_system(from), gcs, o, self.time_us);
            }
            MavMessage::SET_ACTUATOR_CONTROL_TARGET(a)
                if a.group_mlx == SCRIPT_GROUP
                    && (a.target_system == SYSID || a.target_system == 0) =>
            {
                self.script_outputs(&a.controls);
            }
            MavMessage::TIMESYNC(t) if t.tc1 == 0 => {
                let reply = MavMessage::TIMESYNC(depthhold::link::dialect::TIMESYNC_DATA {
                    tc1: (self.time_us * 1000) as i64,
                    ts1: t.ts1,
                    target_system: sender_system(from).unwrap_or(0),
                    target_component: from.component_id,
                });
                self.reply([reply]);
            }
            _ => {}
        }
    }

    /// DH_OUT_MODE 2, as `scripts/depthhold-watchdog.lua` applies it: PWM `controls[i]` on
    /// output `controls[3 + i]` (i = stern, rudder, propeller) as an override that lapses
    /// [`SCRIPT_TIMEOUT_US`] later (the script's DHW_TIMEOUT), to SERVOn_TRIM.
    fn script_outputs(&mut self, controls: &[f32; 8]) {
        let until = self.time_us + SCRIPT_TIMEOUT_US;
        for i in 0..3 {
            let (pwm, output) = (controls[i], controls[3 + i]);
            if !(pwm.is_finite() && output.is_finite() && (800.0..=2200.0).contains(&pwm)) {
                continue;
            }
            let channel = output.round().clamp(0.0, 255.0) as usize;
            let Some(n) = channel.checked_sub(1).filter(|&n| n < CHANNELS) else {
                continue;
            };
            let (function, trim) = (
                self.param(IDX.servo_function[n]) as i32,
                self.param(IDX.servo_trim[n]) as u16,
            );
            let _ = self
                .servos
                .set_override(channel, pwm.round() as u16, until, function, trim);
        }
        self.update_outputs();
    }

    /// A read is answered to the one that asked, as ArduPilot answers on the requesting
    /// channel (a companion polling a parameter does not flood the ground station's PARAM_VALUE
    /// traffic); a change is announced to everyone.
    fn handle_params(&mut self, from: &MavHeader, msg: &MavMessage) {
        let reply = self.params.handle(from, msg);
        if let Some(index) = reply.changed {
            self.param_changed(index);
        }
        let to = match (msg, sender_system(from)) {
            (MavMessage::PARAM_REQUEST_READ(_), Some(system)) => {
                To::Asker(system, from.component_id)
            }
            _ => To::Routed,
        };
        self.reply_to(to, reply.send);
    }

    /// Recompute the servo outputs from functions, RC inputs and trims.
    fn update_outputs(&mut self) {
        let v = self.params.store().values();
        let mut functions = [0i32; CHANNELS];
        let mut trims = [0u16; CHANNELS];
        for n in 0..CHANNELS {
            functions[n] = v[IDX.servo_function[n]] as i32;
            trims[n] = v[IDX.servo_trim[n]] as u16;
        }
        let radio_in = self.rc.all(self.time_us, v[IDX.rc_override_time]);
        self.servo_pwm = self
            .servos
            .update(self.time_us, &functions, &trims, &radio_in);
    }

    /// Advance one control period: outputs → surfaces → physics → sensors, then the streams
    /// due at the new instant and the list stream; append what is due to go out to `out`.
    pub fn step(&mut self, out: &mut Vec<Outgoing>) -> Result<(), WorldError> {
        self.update_outputs();
        let command = SurfaceMap::from_params(self.params.store()).command(&self.servo_pwm);
        self.world
            .step(STEP_US as f64 * 1e-6, command, self.params.store())?;
        self.time_us += STEP_US;
        while self
            .scheduled
            .front()
            .is_some_and(|(t, _, _)| *t <= self.time_us)
        {
            if let Some((_, name, value)) = self.scheduled.pop_front()
                && let Err(e) = self.set_param(&name, value)
            {
                self.text(
                    MavSeverity::MAV_SEVERITY_WARNING,
                    &format!("fault {name}: {e}"),
                );
            }
        }
        if self.output.stall_ended(self.time_us) {
            self.set_internal(IDX.tlm_stall, 0.0);
            if self.param(IDX.reboot) != 0.0 && !self.booting() {
                self.set_internal(IDX.reboot, 0.0);
            }
        }
        let ended = self.faults.end_due(self.time_us);
        if ended.baro {
            self.set_internal(IDX.baro_fault, 0.0);
        }
        if ended.attitude {
            self.set_internal(IDX.att_freeze, 0.0);
        }
        if self.glitch_until_us.is_some_and(|end| self.time_us >= end) {
            self.glitch_until_us = None;
            self.pending_glitch_m = 0.0;
            self.set_internal(IDX.depth_glitch, 0.0);
        }
        self.stream_due();
        let listed = self.params.poll(PARAMS_PER_STEP);
        self.reply(listed);
        self.output.release(self.time_us, out);
        Ok(())
    }

    fn stream_due(&mut self) {
        let due: Vec<Stream> = self.schedule.due(self.time_us).collect();
        if due.is_empty() {
            return;
        }
        // A lasting glitch shows on every message; a one-sample glitch on the next pressure.
        let glitch = if self.glitch_until_us.is_some() || due.contains(&Stream::ScaledPressure2) {
            self.pending_glitch_m
        } else {
            0.0
        };
        let radio_in = self.rc.all(self.time_us, self.param(IDX.rc_override_time));
        let at = self.instant(&radio_in, glitch);
        let mut msgs: Vec<MavMessage> = due
            .iter()
            .filter_map(|&s| telemetry::build(s, &at))
            .collect();
        self.faults.apply(&mut msgs);
        let (now, latency) = (self.time_us, self.latency_us());
        for m in msgs {
            self.output.push(now, latency, Kind::Stream, m, To::Routed);
        }
        if glitch != 0.0 && self.glitch_until_us.is_none() {
            self.pending_glitch_m = 0.0;
            self.set_internal(IDX.depth_glitch, 0.0);
        }
    }

    /// The vehicle as the telemetry builders see it now.
    fn instant<'a>(&'a self, radio_in: &'a [u16; CHANNELS], depth_glitch_m: f64) -> Instant<'a> {
        Instant {
            time_us: self.time_us - self.boot_us.min(self.time_us),
            world: &self.world,
            autopilot: &self.autopilot,
            servo_pwm: &self.servo_pwm,
            radio_in,
            params: self.params.store(),
            unix_boot_us: self.unix_boot_us,
            depth_glitch_m,
        }
    }

    /// One message of `stream` now (REQUEST_MESSAGE), as a reply.
    fn send_once(&mut self, stream: Stream) {
        let radio_in = self.rc.all(self.time_us, self.param(IDX.rc_override_time));
        let at = self.instant(&radio_in, 0.0);
        if let Some(m) = telemetry::build(stream, &at) {
            self.reply([m]);
        }
    }
}
