//! `depthhold-sitl demo`, the README's main job: the bundled SITL vehicle and the real daemon in
//! this process, each on its own threads, joined by MAVLink over loopback UDP (the daemon on
//! `udpout:` to the SITL's free port), and a ground station on a third socket that does what an
//! operator would: PARAM_SET DH_DEPTH = 10 (and DH_LAW) on the daemon through the vehicle,
//! COMPONENT_ARM_DISARM to the vehicle, PARAM_SET DH_ENABLE = 1; once the hold has settled
//! (|error| < [`SETTLED_M`] for [`SETTLED_FOR_S`]) DH_TRAJ_AMP, DH_TRAJ_OMG and DH_TRAJ = 1 for
//! 10 + 2 sin(0.1 t); at `--duration` it disarms, checks the fins went neutral on the vehicle,
//! and stops the daemon cleanly. Nothing is faked: the daemon only ever sees MAVLink.
//!
//! Truth comes from the SITL's true state, sampled every [`SAMPLE_DT`] s of vehicle time; depth
//! is the true depth below the surface the daemon zeroed its pressure sensor at (the hull
//! floats a little under it, and ArduSub zeroes its sensor the same way). The daemon's own tick
//! log (reference, estimate, pitch command) is joined to the samples afterwards by vehicle
//! time, for the plot. Outputs: `DIR/demo.csv`, `DIR/demo.png`, the daemon's parameter file and
//! logs under `DIR/demo-daemon/`.
//!
//! Parts: `gcs` (the ground station's socket), `summary` (the numbers and the verdict),
//! `record` (the CSV and the daemon's log), `plot`, `status` (the live line). This module owns
//! the sequence and the waits; every wait is for a vehicle-time instant or a message, with a
//! wall-clock limit.

pub mod gcs;
pub mod plot;
pub mod record;
pub mod status;
pub mod summary;

use crate::sim::{PlotError, law_name};
use depthhold::control::Law;
use depthhold::daemon::run::{self, DaemonHandle, RunError, RunOptions};
use depthhold::link::dialect::{MavCmd, MavMessage, MavResult};
use depthhold::link::messages::{AUTOPILOT_COMPID, DAEMON_COMPID, field_text};
use depthhold::params::key;
use depthhold::params::{ParamKind, ParamStore};
use depthhold_vehicle::autopilot::world::WorldConfig;
use depthhold_vehicle::serve::{Sitl, SitlConfig, SitlError, SitlHandle, TrueState};
use gcs::{GCS_COMPID, GCS_SYSID, Gcs, GcsError};
use record::LogReadError;
use status::{Status, StatusLine};
use std::io::Write;
use std::path::PathBuf;
use std::time::{Duration, Instant};
use summary::{Phase, Sample, Summary};

/// The depth the demo dives to and holds (m), and the sine it then follows.
pub const DEPTH_M: f32 = 10.0;
pub const SINE_AMP_M: f32 = 2.0;
pub const SINE_OMEGA: f32 = 0.1;
/// Vehicle time between samples of the true state (s).
pub const SAMPLE_DT: f64 = 0.05;
/// The hold has settled when |error| stayed under this (m) for [`SETTLED_FOR_S`] seconds.
pub const SETTLED_M: f64 = 0.05;
pub const SETTLED_FOR_S: f64 = 10.0;
/// Wall-clock limit of any wait for a message.
pub const WAIT_LIMIT: Duration = Duration::from_secs(20);
/// Tries of a PARAM_SET or a command, each waiting this long for its answer (as MAVProxy).
const TRIES: usize = 3;
const TRY_WAIT: Duration = Duration::from_secs(1);
/// The fins count as neutral within this of zero (deg), the propeller within this (N).
const NEUTRAL_DEG: f64 = 0.05;
const NEUTRAL_N: f64 = 0.01;

/// How the demo runs.
#[derive(Debug, Clone)]
pub struct DemoConfig {
    /// Simulated seconds per wall second.
    pub speedup: f64,
    /// Simulated seconds from the SITL's boot to the end.
    pub duration_s: f64,
    /// Directory of `demo.csv`, `demo.png` and `demo-daemon/`.
    pub out: PathBuf,
    pub law: Law,
    /// Seed of the SITL's noise.
    pub seed: u64,
    /// Daemon parameters the ground station sets (PARAM_SET) before arming.
    pub sets: Vec<(String, f32)>,
}

impl Default for DemoConfig {
    fn default() -> Self {
        Self {
            speedup: 10.0,
            duration_s: 180.0,
            out: PathBuf::from("out"),
            law: Law::Backstepping,
            seed: 1,
            sets: Vec::new(),
        }
    }
}

/// Why the demo could not run to its end.
#[derive(Debug, thiserror::Error)]
pub enum DemoError {
    #[error("{0}")]
    Config(String),
    #[error("SITL: {0}")]
    Sitl(#[from] SitlError),
    #[error("daemon: {0}")]
    Daemon(#[from] RunError),
    #[error("{0}")]
    Gcs(#[from] GcsError),
    #[error("{path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("no {what} within {limit:?} of wall time (vehicle time {sim_s:.1} s)")]
    Timeout {
        what: String,
        limit: Duration,
        sim_s: f64,
    },
    #[error("the daemon refused {name} = {value} (it kept {kept}); see its STATUSTEXT above")]
    Refused { name: String, value: f32, kept: f32 },
    #[error("the vehicle answered {command} with {result}")]
    Command { command: String, result: String },
    #[error("daemon log: {0}")]
    Log(#[from] LogReadError),
    #[error("{0}")]
    Plot(#[from] PlotError),
}

/// What a finished demo produced.
#[derive(Debug, Clone)]
pub struct Outcome {
    pub summary: Summary,
    pub csv: PathBuf,
    pub png: PathBuf,
    pub daemon_dir: PathBuf,
    /// True depth (m) at which the daemon zeroed its pressure sensor.
    pub zero_m: f64,
    /// The fins and propeller were neutral on the vehicle after disarming and after the
    /// daemon stopped.
    pub fins_neutral: bool,
    pub achieved_speedup: f64,
}

impl Outcome {
    /// Depth was held and everything ended neutral: the demo's exit status is 0.
    pub fn success(&self) -> bool {
        self.summary.held() && self.fins_neutral
    }

    /// The closing lines: the table, the verdict, the files.
    pub fn report(&self) -> String {
        let mut s = self.summary.table();
        let verdict = if self.success() { "HELD" } else { "NOT HELD" };
        let rms = self
            .summary
            .after_dive
            .map_or("no settled hold".to_string(), |w| {
                format!("RMS {:.2} cm after the dive", 100.0 * w.rms_m)
            });
        s.push_str(&format!(
            "  {:<16} {verdict}: {rms} (limit {:.0} cm); fins {} after disarming and shutdown\n",
            "result",
            100.0 * summary::HELD_RMS_M,
            if self.fins_neutral {
                "neutral"
            } else {
                "NOT neutral"
            }
        ));
        s.push_str(&format!(
            "  {:<16} depth below the surface the daemon zeroed at (the hull floated {:.1} cm deep); \
             SITL ran at x{:.1}\n",
            "note",
            100.0 * self.zero_m,
            self.achieved_speedup
        ));
        s.push_str(&format!(
            "  wrote {}, {} and the daemon's parameters and logs in {}\n",
            self.csv.display(),
            self.png.display(),
            self.daemon_dir.display()
        ));
        s
    }
}

/// The trajectory the ground station asked for, as a function of vehicle time.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Target {
    None,
    Hold,
    Sine { from: f64 },
}

impl Target {
    fn at(self, t: f64) -> f64 {
        match self {
            Self::None => f64::NAN,
            Self::Hold => f64::from(DEPTH_M),
            Self::Sine { from } => {
                f64::from(DEPTH_M)
                    + f64::from(SINE_AMP_M) * (f64::from(SINE_OMEGA) * (t - from)).sin()
            }
        }
    }

    fn describe(self) -> String {
        match self {
            Self::Sine { from } => format!(
                "{DEPTH_M} m, then {DEPTH_M} + {SINE_AMP_M} sin({SINE_OMEGA} (t − {from:.1} s)) m"
            ),
            _ => format!("{DEPTH_M} m"),
        }
    }
}

/// Run the demo, printing to `status`.
pub fn run<W: Write>(config: &DemoConfig, status: StatusLine<W>) -> Result<Outcome, DemoError> {
    check(config)?;
    let daemon_dir = config.out.join("demo-daemon");
    std::fs::create_dir_all(&daemon_dir).map_err(|source| DemoError::Io {
        path: daemon_dir.display().to_string(),
        source,
    })?;
    // Every demo starts from the daemon's defaults: the ground station sets what it needs.
    let params_path = daemon_dir.join("depthhold.parm");
    if params_path.exists() {
        std::fs::remove_file(&params_path).map_err(|source| DemoError::Io {
            path: params_path.display().to_string(),
            source,
        })?;
    }
    // The SITL's own world: REMUS 100 with the sensors a real ArduSub SITL shows.
    let world = SitlConfig::default().world.with_seed(config.seed);
    let sitl = Sitl::spawn(SitlConfig {
        speedup: config.speedup,
        seed: Some(config.seed),
        world: world.clone(),
        ..SitlConfig::default()
    })?;
    let connect = format!("udpout:{}", sitl.local_addr());
    let daemon = run::spawn(RunOptions {
        params_path,
        log_dir: daemon_dir.join("logs"),
        ..RunOptions::new(
            connect
                .parse()
                .map_err(|e| DemoError::Config(format!("--connect {connect}: {e}")))?,
        )
    })?;
    let gcs = Gcs::connect(sitl.local_addr())?;
    // The stern plane saturates at the smaller of the vehicle's travel and the daemon's limit.
    let daemon_fin_max = config
        .sets
        .iter()
        .rev()
        .find(|(n, _)| n == key::DH_FIN_MAX.name())
        .map_or_else(|| ParamStore::daemon().get(key::DH_FIN_MAX), |(_, v)| *v);
    let fin_max_deg =
        f64::from(sitl.param("SIM_FIN_MAX")?.unwrap_or(15.0)).min(f64::from(daemon_fin_max));
    let stern_ch = sitl.param("SIM_FIN_S_CH")?.unwrap_or(9.0) as usize;
    let mut demo = Demo {
        config,
        sitl,
        daemon: Some(daemon),
        gcs,
        status,
        world,
        samples: Vec::with_capacity((config.duration_s / SAMPLE_DT) as usize + 16),
        next_sample: 0.0,
        zero: None,
        phase: Phase::Start,
        target: Target::None,
        calm_since: None,
        last_heartbeat: Instant::now(),
        daemon_heard: false,
        calibrated: false,
        param_values: Vec::new(),
        acks: Vec::new(),
        stern_ch,
        last_status: None,
        daemon_csv: None,
        achieved_speedup: 0.0,
    };
    let result = demo.fly();
    let end = demo.finish();
    let (mut samples, zero, fins_neutral) = match (result, end) {
        (Ok(()), Ok(v)) => v,
        (Err(e), _) | (Ok(()), Err(e)) => return Err(e),
    };
    for s in &mut samples {
        s.depth -= zero;
    }
    let csv_log = demo.daemon_csv.take();
    if let Some(path) = csv_log {
        let ticks = record::read_daemon_csv(&path)?;
        record::join_daemon(&mut samples, &ticks, 0.1);
    }
    let summary = Summary::of(&samples, 0.0, fin_max_deg);
    let csv = config.out.join("demo.csv");
    let write_csv = || -> std::io::Result<()> {
        let mut w = std::io::BufWriter::new(std::fs::File::create(&csv)?);
        record::write_csv(&mut w, &samples)?;
        w.flush()
    };
    write_csv().map_err(|source| DemoError::Io {
        path: csv.display().to_string(),
        source,
    })?;
    let png = config.out.join("demo.png");
    plot::plot(
        &samples,
        &summary,
        fin_max_deg,
        &plot::PlotLabels {
            law: law_name(config.law).to_string(),
            speedup: config.speedup,
            seed: config.seed,
            trajectory: demo.target.describe(),
        },
        &png,
    )?;
    Ok(Outcome {
        summary,
        csv,
        png,
        daemon_dir,
        zero_m: zero,
        fins_neutral,
        achieved_speedup: demo.achieved_speedup,
    })
}

fn check(c: &DemoConfig) -> Result<(), DemoError> {
    if !(c.speedup.is_finite() && c.speedup > 0.0 && c.speedup <= 1000.0) {
        return Err(DemoError::Config(format!(
            "--speedup {}: must be in (0, 1000]",
            c.speedup
        )));
    }
    if !(c.duration_s.is_finite() && c.duration_s >= 30.0) {
        return Err(DemoError::Config(format!(
            "--duration {}: must be at least 30 simulated seconds (the dive alone takes about 25)",
            c.duration_s
        )));
    }
    let table = ParamStore::daemon();
    for (name, _) in &c.sets {
        if table.index_of(name).is_none() {
            return Err(DemoError::Config(format!(
                "--set {name}: not a daemon parameter (see `depthhold params`)"
            )));
        }
    }
    Ok(())
}

struct Demo<'a, W: Write> {
    config: &'a DemoConfig,
    sitl: SitlHandle,
    daemon: Option<DaemonHandle>,
    gcs: Gcs,
    status: StatusLine<W>,
    world: WorldConfig,
    samples: Vec<Sample>,
    next_sample: f64,
    /// True depth at which the daemon's depth is zero.
    zero: Option<f64>,
    phase: Phase,
    target: Target,
    /// Since when |error| stayed under SETTLED_M in the hold.
    calm_since: Option<f64>,
    last_heartbeat: Instant,
    daemon_heard: bool,
    calibrated: bool,
    /// The daemon's PARAM_VALUEs (name, value) not consumed yet.
    param_values: Vec<(String, f32)>,
    /// COMMAND_ACKs from the vehicle addressed to the ground station, not consumed yet.
    acks: Vec<(MavCmd, MavResult)>,
    stern_ch: usize,
    last_status: Option<Status>,
    /// Filled by `finish`: the daemon's tick log, the SITL's achieved speed-up.
    daemon_csv: Option<PathBuf>,
    achieved_speedup: f64,
}

impl<W: Write> Demo<'_, W> {
    fn sim_s(&self) -> f64 {
        self.sitl.sim_time().as_secs_f64()
    }

    fn event(&mut self, text: &str) {
        let t = self.sim_s();
        self.status.event(t, text);
    }

    /// The whole flight, up to `--duration`.
    fn fly(&mut self) -> Result<(), DemoError> {
        self.event(&format!(
            "SITL (ArduSub-like REMUS 100, sysid 1) on udp {}, x{}; depthhold on udpout:{}; \
             ground station {GCS_SYSID}/{GCS_COMPID} talks to the vehicle only",
            self.sitl.local_addr(),
            self.config.speedup,
            self.sitl.local_addr()
        ));
        self.wait_for("the daemon's HEARTBEAT through the vehicle", |d| {
            d.daemon_heard
        })?;
        self.set_daemon_param(key::DH_DEPTH.name(), DEPTH_M)?;
        self.set_daemon_param(key::DH_LAW.name(), self.config.law.param_value() as f32)?;
        for (name, value) in self.config.sets.clone() {
            self.set_daemon_param(&name, value)?;
        }
        self.zero = Some(self.find_zero()?);
        self.command(
            "arming",
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        )?;
        self.set_daemon_param(key::DH_ENABLE.name(), 1.0)?;
        self.wait_for("ENGAGED", |d| d.daemon_state() == 1)?;
        self.phase = Phase::Hold;
        self.target = Target::Hold;
        let duration = self.config.duration_s;
        while self.sim_s() < duration {
            self.pump(Duration::from_millis(1))?;
            if self.phase == Phase::Hold
                && self
                    .calm_since
                    .is_some_and(|t0| self.sim_s() - t0 >= SETTLED_FOR_S)
            {
                self.event(&format!(
                    "the hold has settled (|error| < {:.0} cm for {SETTLED_FOR_S:.0} s): sine next",
                    100.0 * SETTLED_M
                ));
                self.set_daemon_param(key::DH_TRAJ_AMP.name(), SINE_AMP_M)?;
                self.set_daemon_param(key::DH_TRAJ_OMG.name(), SINE_OMEGA)?;
                let from = self.sim_s();
                self.set_daemon_param(key::DH_TRAJ.name(), 1.0)?;
                self.phase = Phase::Sine;
                self.target = Target::Sine { from };
            }
        }
        if self.phase == Phase::Hold {
            self.event("the hold never settled: no sine in this run");
        }
        Ok(())
    }

    /// The true depth at which the daemon's depth is zero: where it calibrated its surface
    /// pressure (the STATUSTEXT says when), or what a DH_SURF_PRESS given with --set means
    /// against the SITL's own surface pressure.
    fn find_zero(&mut self) -> Result<f64, DemoError> {
        let p = &self.world.sensors.pressure;
        if let Some((_, hpa)) = self
            .config
            .sets
            .iter()
            .find(|(n, v)| n == key::DH_SURF_PRESS.name() && *v > 0.0)
        {
            return Ok((f64::from(*hpa) - p.surface_hpa) / (p.rho * p.g / 100.0));
        }
        self.wait_for("the daemon's surface-pressure calibration", |d| {
            d.calibrated
        })?;
        Ok(self.sitl.true_state().plant.depth())
    }

    fn daemon_state(&self) -> u8 {
        self.daemon.as_ref().map_or(0, |d| d.stats().state())
    }

    /// Read what arrived (at most `wait`), sample the truth if due, keep the ground station
    /// known to the vehicle, redraw the status line.
    fn pump(&mut self, wait: Duration) -> Result<(), DemoError> {
        if let Some(why) = self.sitl.failure() {
            return Err(SitlError::Stopped(Some(why)).into());
        }
        if self.last_heartbeat.elapsed() >= Duration::from_secs(1) {
            self.gcs.heartbeat()?;
            self.last_heartbeat = Instant::now();
        }
        let frames: Vec<_> = self.gcs.receive(wait)?.collect();
        for d in frames {
            let from = (d.header.system_id, d.header.component_id);
            match &d.msg {
                MavMessage::HEARTBEAT(_) if from == (1, DAEMON_COMPID) => {
                    self.daemon_heard = true;
                }
                MavMessage::STATUSTEXT(t)
                    if from.1 == DAEMON_COMPID || from.1 == AUTOPILOT_COMPID =>
                {
                    let text = field_text(&t.text).into_owned();
                    if from.1 == DAEMON_COMPID && text.contains("surface pressure calibrated") {
                        self.calibrated = true;
                    }
                    let who = if from.1 == DAEMON_COMPID {
                        "daemon"
                    } else {
                        "vehicle"
                    };
                    self.event(&format!("{who}: {text}"));
                }
                MavMessage::PARAM_VALUE(v) if from.1 == DAEMON_COMPID => {
                    self.param_values
                        .push((field_text(&v.param_id).into_owned(), v.param_value));
                }
                MavMessage::COMMAND_ACK(a)
                    if from.1 == AUTOPILOT_COMPID
                        && a.target_system == GCS_SYSID
                        && a.target_component == GCS_COMPID =>
                {
                    self.acks.push((a.command, a.result));
                }
                _ => {}
            }
        }
        let truth = self.sitl.true_state();
        if truth.time_s + 1e-9 >= self.next_sample {
            self.sample(&truth);
            self.next_sample = (truth.time_s / SAMPLE_DT).floor() * SAMPLE_DT + SAMPLE_DT;
        }
        Ok(())
    }

    fn sample(&mut self, truth: &TrueState) {
        let p = &truth.plant;
        let t = truth.time_s;
        let zero = self.zero.unwrap_or(0.0);
        let target = self.target.at(t);
        let sample = Sample {
            t,
            phase: self.phase,
            state: self.daemon_state(),
            depth: p.depth(),
            target,
            reference: f64::NAN,
            estimate: f64::NAN,
            pitch_deg: p.euler().pitch.to_degrees(),
            pitch_cmd_deg: f64::NAN,
            stern_deg: p.stern_rad.to_degrees(),
            stern_pwm: truth
                .servo_pwm
                .get(self.stern_ch.wrapping_sub(1))
                .copied()
                .unwrap_or(0),
            speed: p.nu[0],
        };
        self.samples.push(sample);
        let error = p.depth() - zero - target;
        if self.phase == Phase::Hold {
            if error.abs() < SETTLED_M {
                self.calm_since.get_or_insert(t);
            } else {
                self.calm_since = None;
            }
        }
        let status = Status {
            t,
            depth: p.depth() - zero,
            target,
            pitch_deg: sample.pitch_deg,
            stern_deg: sample.stern_deg,
            state: sample.state,
            phase: self.phase.name(),
        };
        self.status.update(&status);
        self.last_status = Some(status);
    }

    /// Pump until `done`, failing after [`WAIT_LIMIT`] of wall time.
    fn wait_for(&mut self, what: &str, done: impl Fn(&Self) -> bool) -> Result<(), DemoError> {
        self.wait_within(what, WAIT_LIMIT, done)
    }

    fn wait_within(
        &mut self,
        what: &str,
        limit: Duration,
        done: impl Fn(&Self) -> bool,
    ) -> Result<(), DemoError> {
        let end = Instant::now() + limit;
        while !done(self) {
            if Instant::now() >= end {
                return Err(DemoError::Timeout {
                    what: what.to_string(),
                    limit,
                    sim_s: self.sim_s(),
                });
            }
            self.pump(Duration::from_millis(1))?;
        }
        Ok(())
    }

    /// PARAM_SET on the daemon (1/192) through the vehicle, until its PARAM_VALUE echoes the
    /// value; an echo of another value is a refusal.
    fn set_daemon_param(&mut self, name: &str, value: f32) -> Result<(), DemoError> {
        let table = ParamStore::daemon();
        let kind = table
            .index_of(name)
            .and_then(|i| table.def(i))
            .map_or(ParamKind::Float, |d| d.kind);
        for _ in 0..TRIES {
            self.param_values.clear();
            self.gcs.param_set(1, DAEMON_COMPID, name, value, kind)?;
            let end = Instant::now() + TRY_WAIT;
            while Instant::now() < end {
                self.pump(Duration::from_millis(1))?;
                if let Some((_, echoed)) = self.param_values.iter().find(|(n, _)| n == name) {
                    let echoed = *echoed;
                    if (echoed - value).abs() <= 1e-6 * value.abs().max(1.0) {
                        self.event(&format!(
                            "ground station: {name} = {value} (PARAM_SET to 1/{DAEMON_COMPID}, echoed)"
                        ));
                        return Ok(());
                    }
                    return Err(DemoError::Refused {
                        name: name.to_string(),
                        value,
                        kept: echoed,
                    });
                }
            }
        }
        Err(DemoError::Timeout {
            what: format!("PARAM_VALUE echo of {name} from the daemon ({TRIES} tries)"),
            limit: TRY_WAIT * TRIES as u32,
            sim_s: self.sim_s(),
        })
    }

    /// A COMMAND_LONG to the vehicle, until it is acknowledged; anything but ACCEPTED fails.
    fn command(&mut self, what: &str, cmd: MavCmd, params: [f32; 7]) -> Result<(), DemoError> {
        for _ in 0..TRIES {
            self.acks.clear();
            self.gcs.command(1, AUTOPILOT_COMPID, cmd, params)?;
            let end = Instant::now() + TRY_WAIT;
            while Instant::now() < end {
                self.pump(Duration::from_millis(1))?;
                if let Some(&(_, result)) = self.acks.iter().find(|(c, _)| *c == cmd) {
                    if result == MavResult::MAV_RESULT_ACCEPTED {
                        self.event(&format!("ground station: {what} ({cmd:?} accepted)"));
                        return Ok(());
                    }
                    return Err(DemoError::Command {
                        command: format!("{cmd:?}"),
                        result: format!("{result:?}"),
                    });
                }
            }
        }
        Err(DemoError::Timeout {
            what: format!("COMMAND_ACK of {cmd:?} ({TRIES} tries)"),
            limit: TRY_WAIT * TRIES as u32,
            sim_s: self.sim_s(),
        })
    }

    /// Fins and propeller at rest on the vehicle.
    fn neutral(&self) -> bool {
        let p = self.sitl.true_state().plant;
        p.stern_rad.to_degrees().abs() < NEUTRAL_DEG
            && p.rudder_rad.to_degrees().abs() < NEUTRAL_DEG
            && p.thrust_n.abs() < NEUTRAL_N
    }

    /// Disarm as a ground station would, wait for IDLE and neutral fins, stop the daemon
    /// cleanly, check the fins are still neutral, stop the SITL. Returns the samples, the
    /// zero and whether everything ended neutral. Runs even when the flight failed (then
    /// its own errors are secondary).
    fn finish(&mut self) -> Result<(Vec<Sample>, f64, bool), DemoError> {
        let mut neutral = true;
        // What follows is recorded but not scored: the flight ends with the disarm.
        self.phase = Phase::End;
        let disarmed = self.command(
            "disarming",
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        );
        let idle = disarmed
            .and_then(|()| self.wait_for("IDLE after disarming", |d| d.daemon_state() == 0));
        // The fin's actuator lags: allow it a couple of simulated seconds.
        if idle.is_ok()
            && self
                .wait_within(
                    "neutral fins after disarming",
                    Duration::from_secs(5),
                    |d| d.neutral(),
                )
                .is_err()
        {
            neutral = false;
            self.event("the fins did NOT go neutral after disarming");
        }
        if let Some(daemon) = self.daemon.take() {
            self.daemon_csv = daemon.stats().csv_path();
            daemon.join()?;
            self.event("daemon stopped");
        }
        let t = self.sim_s();
        // Let the vehicle run a moment (half a simulated second) after the daemon is gone.
        let _ = self.wait_within("vehicle time after the shutdown", WAIT_LIMIT, |d| {
            d.sim_s() >= t + 0.5
        });
        if !self.neutral() {
            neutral = false;
            self.event("the fins are NOT neutral after the daemon stopped");
        }
        self.achieved_speedup = self.sitl.achieved_speedup();
        self.status.finish(self.last_status.as_ref());
        idle?;
        Ok((
            std::mem::take(&mut self.samples),
            self.zero.unwrap_or(0.0),
            neutral,
        ))
    }
}
