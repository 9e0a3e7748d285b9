//! The daemon against the SITL, both in this process on loopback: a SITL (noisy sensors,
//! fixed seed) at some depth and speed-up, the daemon (`depthhold::daemon::run::spawn`) on
//! `udpout:` to it, and a ground station (`serve_support::Client`) that arms the vehicle and
//! talks to the daemon through the SITL's router. Ground truth is the SITL's true state.
//! Waits are in simulated time with a wall-clock limit; nothing sleeps in place of the vehicle.

use crate::serve_support::{Client, LIMIT};
use depthhold::daemon::run::{self, DaemonHandle, RunOptions};
use depthhold::daemon::tick_csv::{Col, Columns};
use depthhold::link::dialect::{self as apm, MavCmd, MavMessage, MavResult};
use depthhold::link::frame::decode_datagram;
use depthhold::link::messages::{DAEMON_COMPID, command_long, field_text};
use depthhold::link::transport::LinkOptions;
use depthhold_vehicle::autopilot::world::WorldConfig;
use depthhold_vehicle::serve::{Sitl, SitlConfig, SitlHandle, TrueState};
use mavlink::types::CharArray;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// Tests of one binary run one at a time: each runs a SITL and a daemon flat out, and at a
/// speed-up every wall-clock millisecond a starved thread loses is 50 simulated ones.
pub fn serial() -> std::sync::MutexGuard<'static, ()> {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    LOCK.lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// The SITL's surface pressure (hPa), as the parameters take it: tests that start under water
/// give it to the daemon (DH_SURF_PRESS), as an operator would after a dive-start.
pub const SURFACE_HPA: f32 = depthhold_testkit::SURFACE_HPA as f32;

/// A SITL with its default (noisy) sensors, seeded, starting at rest at `depth` m.
pub fn sitl(depth: f64, speedup: f64, listen: Option<SocketAddr>) -> SitlHandle {
    let world = if depth > 0.0 {
        WorldConfig::remus100().at_depth(depth)
    } else {
        WorldConfig::remus100()
    };
    Sitl::spawn(SitlConfig {
        listen: listen.unwrap_or_else(|| SocketAddr::from(([127, 0, 0, 1], 0))),
        speedup,
        world: world.with_seed(7),
        seed: Some(7),
        ..SitlConfig::default()
    })
    .expect("SITL starts")
}

/// How long a test waits for the daemon to engage.
pub const ENGAGE_WAIT: Duration = Duration::from_secs(20);

/// A SITL at 10 m and `speedup`, the daemon holding 10 m with `extra` parameters, engaged and
/// settled for 20 s of vehicle time.
pub fn holding_at(speedup: f64, extra: &[(&str, f32)]) -> Rig {
    let mut params = vec![("DH_DEPTH", 10.0), ("DH_SURF_PRESS", SURFACE_HPA)];
    params.extend_from_slice(extra);
    let mut rig = Rig::start(10.0, speedup, &params);
    rig.arm(true);
    rig.wait_until("ENGAGED", ENGAGE_WAIT, |r| r.state() == 1);
    let t = rig.sim_time();
    rig.record_until(t + 20.0);
    assert_eq!(rig.state(), 1);
    rig
}

/// Daemon options for the SITL at `addr`, its parameter file holding `params` (plus
/// DH_ENABLE 1), logs in `dir`.
pub fn daemon_options(
    addr: SocketAddr,
    dir: &std::path::Path,
    params: &[(&str, f32)],
) -> RunOptions {
    let file = dir.join("depthhold.parm");
    let mut text = String::from("DH_ENABLE 1\n");
    for (n, v) in params {
        text.push_str(&format!("{n} {v}\n"));
    }
    std::fs::write(&file, text).unwrap();
    RunOptions {
        params_path: file,
        log_dir: dir.join("logs"),
        link: LinkOptions {
            initial_backoff: Duration::from_millis(50),
            max_backoff: Duration::from_millis(500),
            connect_timeout: Duration::from_secs(2),
        },
        ..RunOptions::new(format!("udpout:{addr}").parse().unwrap())
    }
}

pub struct Rig {
    pub sitl: SitlHandle,
    pub daemon: Option<DaemonHandle>,
    pub gcs: Client,
    pub dir: tempfile::TempDir,
    last_heartbeat: Instant,
    /// Every STATUSTEXT the daemon sent that the ground station received so far.
    pub texts: Vec<String>,
    /// Every STATUSTEXT of the autopilot received so far.
    pub autopilot_texts: Vec<String>,
}

impl Rig {
    /// SITL at `depth` and `speedup`, the daemon with `params`, a ground station.
    pub fn start(depth: f64, speedup: f64, params: &[(&str, f32)]) -> Self {
        let sitl = sitl(depth, speedup, None);
        let dir = tempfile::tempdir().unwrap();
        let daemon = run::spawn(daemon_options(sitl.local_addr(), dir.path(), params))
            .expect("daemon starts");
        Self::from_parts(sitl, daemon, dir)
    }

    /// A rig around a SITL and a daemon already started (with options of a test's own).
    pub fn from_parts(sitl: SitlHandle, daemon: DaemonHandle, dir: tempfile::TempDir) -> Self {
        let gcs = Client::gcs(sitl.local_addr());
        let mut rig = Self {
            sitl,
            daemon: Some(daemon),
            gcs,
            dir,
            last_heartbeat: Instant::now(),
            texts: Vec::new(),
            autopilot_texts: Vec::new(),
        };
        rig.wait_daemon_heard();
        rig
    }

    /// Everything the daemon said, one string.
    pub fn all_texts(&self) -> String {
        self.texts.join(" ")
    }

    pub fn daemon(&self) -> &DaemonHandle {
        self.daemon.as_ref().expect("daemon running")
    }

    /// DH_STATE as the daemon holds it.
    pub fn state(&self) -> u8 {
        self.daemon().stats().state()
    }

    pub fn truth(&self) -> TrueState {
        self.sitl.true_state()
    }

    pub fn sim_time(&self) -> f64 {
        self.sitl.sim_time().as_secs_f64()
    }

    /// Wait until the ground station hears the daemon's HEARTBEAT as (1, 192) through the SITL.
    pub fn wait_daemon_heard(&mut self) {
        self.gcs.wait_for("the daemon's HEARTBEAT", |d| {
            (matches!(d.msg, MavMessage::HEARTBEAT(_))
                && d.header.system_id == 1
                && d.header.component_id == DAEMON_COMPID)
                .then_some(())
        });
    }

    pub fn arm(&mut self, armed: bool) {
        arm(&mut self.gcs, armed);
    }

    /// Keep the ground station known to the SITL's router (it drops clients silent for 10 s)
    /// and read what it received, keeping the daemon's STATUSTEXTs.
    pub fn keep_alive(&mut self) {
        if self.last_heartbeat.elapsed() > Duration::from_secs(1) {
            self.gcs.heartbeat();
            self.last_heartbeat = Instant::now();
        }
        self.pump();
    }

    /// Read every datagram waiting on the ground station's socket.
    fn pump(&mut self) {
        let mut buf = vec![0u8; 65_536];
        self.gcs.socket.set_nonblocking(true).unwrap();
        while let Ok((n, _)) = self.gcs.socket.recv_from(&mut buf) {
            for d in decode_datagram(&buf[..n]) {
                if let MavMessage::STATUSTEXT(t) = &d.msg {
                    let text = field_text(&t.text).into_owned();
                    if d.header.component_id == DAEMON_COMPID {
                        self.texts.push(text);
                    } else {
                        self.autopilot_texts.push(text);
                    }
                }
            }
        }
        self.gcs.socket.set_nonblocking(false).unwrap();
    }

    /// Wait for `cond` over the true state, checked at every wall millisecond; panics after
    /// `limit` of wall time.
    pub fn wait_until(&mut self, what: &str, limit: Duration, mut cond: impl FnMut(&Self) -> bool) {
        let end = Instant::now() + limit;
        while !cond(self) {
            assert!(
                Instant::now() < end,
                "timed out waiting for {what} (sim {:.1} s, depth {:.2} m, DH_STATE {})",
                self.sim_time(),
                self.truth().plant.depth(),
                self.state()
            );
            assert!(
                self.sitl.is_running(),
                "SITL stopped: {:?}",
                self.sitl.failure()
            );
            self.keep_alive();
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    /// Sample the true state until simulated time `t_end`: (sim s, true state).
    pub fn record_until(&mut self, t_end: f64) -> Vec<TrueState> {
        let mut out = Vec::new();
        let wall_limit = Duration::from_secs_f64((t_end - self.sim_time()).max(0.0) * 2.0) + LIMIT;
        let end = Instant::now() + wall_limit;
        let mut last = -1.0;
        while self.sim_time() < t_end {
            assert!(
                Instant::now() < end,
                "simulation too slow to reach {t_end} s"
            );
            assert!(
                self.sitl.is_running(),
                "SITL stopped: {:?}",
                self.sitl.failure()
            );
            let s = self.truth();
            if s.time_s > last {
                last = s.time_s;
                out.push(s);
            }
            self.keep_alive();
            std::thread::sleep(Duration::from_micros(500));
        }
        out
    }

    /// PARAM_SET of a daemon parameter from the ground station, through the SITL; returns the
    /// value the daemon's PARAM_VALUE echoes.
    pub fn set_daemon_param(&mut self, name: &str, value: f32) -> f32 {
        self.gcs.send(&MavMessage::PARAM_SET(apm::PARAM_SET_DATA {
            param_value: value,
            target_system: 1,
            target_component: DAEMON_COMPID,
            param_id: CharArray::from(name),
            param_type: apm::MavParamType::MAV_PARAM_TYPE_REAL32,
        }));
        let name = name.to_string();
        self.gcs
            .wait_for("the daemon's PARAM_VALUE", |d| match &d.msg {
                MavMessage::PARAM_VALUE(v)
                    if d.header.component_id == DAEMON_COMPID
                        && field_text(&v.param_id) == name =>
                {
                    Some(v.param_value)
                }
                _ => None,
            })
    }

    /// Wait for a STATUSTEXT from the daemon containing `needle` (any received since the
    /// start counts).
    pub fn wait_text(&mut self, needle: &str) -> String {
        let end = Instant::now() + LIMIT;
        loop {
            if let Some(t) = self.texts.iter().find(|t| t.contains(needle)) {
                return t.clone();
            }
            assert!(
                Instant::now() < end,
                "no STATUSTEXT with {needle:?}; the daemon said {:?}",
                self.texts
            );
            self.keep_alive();
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    /// Stop the daemon and return its tick CSV.
    pub fn stop_daemon(&mut self) -> Vec<CsvRow> {
        let d = self.daemon.take().expect("daemon running");
        let csv = d.stats().csv_path().expect("a csv");
        d.join().expect("daemon stops cleanly");
        read_csv(&csv)
    }
}

/// The columns of the daemon's tick CSV that tests read.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CsvRow {
    pub t: f64,
    /// Wall seconds since the daemon started.
    pub wall: f64,
    pub state: u8,
    pub z: f64,
    pub z_d: f64,
    pub x1: f64,
    pub stern_deg: f64,
    pub pwm_s: u16,
    pub glitches: u64,
}

pub fn read_csv(path: &PathBuf) -> Vec<CsvRow> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let cols = Columns::parse(lines.next().unwrap());
    let needed = [
        Col::T,
        Col::Wall,
        Col::State,
        Col::Z,
        Col::ZD,
        Col::X1,
        Col::SternDeg,
        Col::PwmS,
        Col::Glitches,
    ];
    assert_eq!(
        cols.missing(&needed),
        None,
        "{}: a tick CSV",
        path.display()
    );
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            assert_eq!(
                f.len(),
                cols.width(),
                "{}: a short row {l:?}",
                path.display()
            );
            let num = |c: Col| cols.num(&f, c);
            CsvRow {
                t: num(Col::T),
                wall: num(Col::Wall),
                state: match cols.field(&f, Col::State) {
                    Some("IDLE") => 0,
                    Some("ENGAGED") => 1,
                    _ => 2,
                },
                z: num(Col::Z),
                z_d: num(Col::ZD),
                x1: num(Col::X1),
                stern_deg: num(Col::SternDeg),
                pwm_s: cols
                    .field(&f, Col::PwmS)
                    .and_then(|v| v.parse().ok())
                    .unwrap_or(0),
                glitches: cols
                    .field(&f, Col::Glitches)
                    .and_then(|v| v.parse().ok())
                    .unwrap_or(0),
            }
        })
        .collect()
}

pub use depthhold_testkit::{daemon_bin, report, rms};

/// Arm or disarm through `gcs`, retransmitting as the MAVLink command protocol does (a
/// datagram may be lost, e.g. to a vehicle that has only just started).
pub fn arm(gcs: &mut Client, armed: bool) {
    let cmd = command_long(
        1,
        1,
        MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
        [if armed { 1.0 } else { 0.0 }, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    );
    for _ in 0..10 {
        gcs.send(&cmd);
        let end = Instant::now() + Duration::from_secs(1);
        while Instant::now() < end {
            if let Some(d) = gcs.next(Duration::from_millis(50))
                && let MavMessage::COMMAND_ACK(a) = &d.msg
                && a.command == MavCmd::MAV_CMD_COMPONENT_ARM_DISARM
            {
                assert_eq!(a.result, MavResult::MAV_RESULT_ACCEPTED);
                return;
            }
        }
    }
    panic!("no answer to COMPONENT_ARM_DISARM in 10 tries");
}

/// The `depthhold` binary as a child process connected to the SITL at `addr`, with a parameter
/// file in `dir` holding `params` (its text) and its logs in `dir/logs`.
pub fn spawn_daemon_process(
    addr: SocketAddr,
    dir: &std::path::Path,
    params: &str,
) -> std::process::Child {
    let file = dir.join("dh.parm");
    std::fs::write(&file, params).unwrap();
    std::process::Command::new(daemon_bin())
        .arg("run")
        .arg("--connect")
        .arg(format!("udpout:{addr}"))
        .arg("--params")
        .arg(&file)
        .arg("--log")
        .arg(dir.join("logs"))
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap()
}
