//! `depthhold-sitl bench`: the daemon's cost on a loopback link to the SITL. Runs the real
//! `depthhold` binary as a child process against an in-process SITL at real time, holding
//! depth, and reports
//! - latency per control tick, p50 / p99 / max, from the receipt of the ATTITUDE that closes the
//!   tick to its servo commands (with `--mode 2` the tick's one message; they and the tick's
//!   reports go as one datagram) handed to the socket, and to that send call returned (the
//!   daemon timestamps both with its monotonic clock and writes one line per tick to its
//!   `*-latency.csv`). On loopback the kernel delivers the datagram and, often, runs the woken
//!   receiver inside the send call, so "sent" includes some of the SITL's time;
//! - the floor of "sent" on this machine: a bare 60-byte send, one per tick period, to a receiver
//!   blocked in `recv` on another thread (what the SITL is), timed around the call — no daemon
//!   can return from its send sooner;
//! - CPU share of the daemon process (utime + stime from `/proc/<pid>/stat`) at DH_RATE_HZ;
//! - resident memory (VmRSS, and the peak VmHWM, from `/proc/<pid>/status`).
//!
//! Linux only (reads `/proc`). Owns its temporary directory and the child; the SITL runs in
//! this process so its CPU is not counted.

use depthhold::link::dialect::{MavCmd, MavMessage, MavResult, MavState};
use depthhold::link::frame::{FrameEncoder, decode_datagram};
use depthhold::link::messages::{command_long, companion_heartbeat, header};
use depthhold_vehicle::autopilot::world::WorldConfig;
use depthhold_vehicle::serve::{Sitl, SitlConfig, SitlHandle};
use std::fs;
use std::net::{SocketAddr, UdpSocket};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// With this set to a path, the daemon's log (stderr) goes there.
pub const LOG_ENV: &str = "DEPTHHOLD_BENCH_LOG";

/// What to measure.
#[derive(Debug, Clone)]
pub struct BenchConfig {
    /// The `depthhold` binary.
    pub daemon: PathBuf,
    /// Measured wall seconds (after the hold has started and warmed up).
    pub seconds: f64,
    /// DH_RATE_HZ of the daemon.
    pub rate_hz: u32,
    /// DH_OUT_MODE of the daemon (2: one message per tick, which the SITL takes as
    /// depthhold-watchdog.lua does).
    pub out_mode: u8,
}

/// The numbers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BenchReport {
    pub ticks: usize,
    /// ATTITUDE received → the tick's servo commands sent (the send returned).
    pub p50_us: f64,
    pub p99_us: f64,
    pub max_us: f64,
    /// ATTITUDE received → the tick's servo commands handed to the socket.
    pub call_p50_us: f64,
    pub call_p99_us: f64,
    pub call_max_us: f64,
    /// A bare send on this machine (see the module comment).
    pub floor_p50_us: f64,
    pub floor_p99_us: f64,
    /// Percent of one core.
    pub cpu_pct: f64,
    pub rss_kb: u64,
    pub peak_rss_kb: u64,
    pub wall_s: f64,
}

impl BenchReport {
    pub fn text(&self, rate_hz: u32) -> String {
        format!(
            "depthhold at {rate_hz} Hz on loopback, {:.0} s, {} ticks\n\
             latency ATTITUDE in -> servo commands handed to the socket: p50 {:.1} us, p99 {:.1} us, max {:.1} us\n\
             latency ATTITUDE in -> servo commands sent (call returned): p50 {:.1} us, p99 {:.1} us, max {:.1} us\n\
             floor: a bare send on this machine, to a waiting receiver: p50 {:.1} us, p99 {:.1} us\n\
             CPU: {:.2} % of one core\n\
             memory: VmRSS {:.1} MB (peak {:.1} MB)",
            self.wall_s,
            self.ticks,
            self.call_p50_us,
            self.call_p99_us,
            self.call_max_us,
            self.p50_us,
            self.p99_us,
            self.max_us,
            self.floor_p50_us,
            self.floor_p99_us,
            self.cpu_pct,
            self.rss_kb as f64 / 1024.0,
            self.peak_rss_kb as f64 / 1024.0,
        )
    }

    pub fn json(&self) -> String {
        format!(
            "{{\"ticks\":{},\"call_p50_us\":{:.2},\"call_p99_us\":{:.2},\"call_max_us\":{:.2},\"p50_us\":{:.2},\"p99_us\":{:.2},\"max_us\":{:.2},\"floor_p50_us\":{:.2},\"floor_p99_us\":{:.2},\"cpu_pct\":{:.3},\"rss_kb\":{},\"peak_rss_kb\":{},\"wall_s\":{:.2}}}",
            self.ticks,
            self.call_p50_us,
            self.call_p99_us,
            self.call_max_us,
            self.p50_us,
            self.p99_us,
            self.max_us,
            self.floor_p50_us,
            self.floor_p99_us,
            self.cpu_pct,
            self.rss_kb,
            self.peak_rss_kb,
            self.wall_s
        )
    }
}

/// Why the benchmark could not run.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    #[error("{what}: {source}")]
    Io {
        what: String,
        source: std::io::Error,
    },
    #[error("SITL: {0}")]
    Sitl(#[from] depthhold_vehicle::serve::SitlError),
    #[error("{0}")]
    Failed(String),
}

fn io(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> BenchError {
    let what = what.into();
    move |source| BenchError::Io { what, source }
}

/// Run the benchmark.
pub fn run(cfg: &BenchConfig) -> Result<BenchReport, BenchError> {
    let dir = std::env::temp_dir().join(format!("depthhold-bench-{}", std::process::id()));
    fs::create_dir_all(&dir).map_err(io(format!("create {}", dir.display())))?;
    let result = run_in(cfg, &dir);
    let _ = fs::remove_dir_all(&dir);
    result
}

fn run_in(cfg: &BenchConfig, dir: &Path) -> Result<BenchReport, BenchError> {
    let world = WorldConfig::remus100().at_depth(10.0).with_seed(1);
    let surface = world.sensors.pressure.surface_hpa;
    let sitl = Sitl::spawn(SitlConfig {
        speedup: 1.0,
        world,
        ..SitlConfig::default()
    })?;
    let params = dir.join("depthhold.parm");
    fs::write(
        &params,
        format!(
            "DH_ENABLE 1\nDH_DEPTH 10\nDH_SURF_PRESS {surface}\nDH_RATE_HZ {}\nDH_OUT_MODE {}\n",
            cfg.rate_hz, cfg.out_mode
        ),
    )
    .map_err(io("write the parameter file"))?;
    let logs = dir.join("logs");
    let child = Command::new(&cfg.daemon)
        .arg("run")
        .arg("--connect")
        .arg(format!("udpout:{}", sitl.local_addr()))
        .arg("--params")
        .arg(&params)
        .arg("--log")
        .arg(&logs)
        .env("RUST_LOG", "warn")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(match std::env::var_os(LOG_ENV) {
            Some(p) => fs::File::create(&p)
                .map(Stdio::from)
                .map_err(io(format!("create {}", Path::new(&p).display())))?,
            None => Stdio::null(),
        })
        .spawn()
        .map_err(io(format!("start {}", cfg.daemon.display())))?;
    let mut child = Reaper(Some(child));
    let pid = child.pid();
    let mut gcs = Gcs::new(sitl.local_addr())?;
    gcs.arm()?;
    wait_for_hold(&sitl, &mut gcs)?;
    // Warm up, then measure.
    gcs.idle(Duration::from_secs(2))?;
    let ticks_per_s = clock_ticks_per_second();
    let cpu0 = cpu_ticks(pid)?;
    let (t_wall0, t_sim0) = (Instant::now(), sitl.sim_time().as_secs_f64());
    gcs.idle(Duration::from_secs_f64(cfg.seconds))?;
    let cpu1 = cpu_ticks(pid)?;
    let (wall, t_sim1) = (
        t_wall0.elapsed().as_secs_f64(),
        sitl.sim_time().as_secs_f64(),
    );
    let (rss_kb, peak_rss_kb) = memory_kb(pid)?;
    child.terminate()?;
    let Latencies { mut call, mut last } = latencies_us(&logs, t_sim0, t_sim1)?;
    if last.is_empty() {
        return Err(BenchError::Failed(
            "the daemon logged no tick latency in the window".into(),
        ));
    }
    for v in [&mut call, &mut last] {
        v.sort_by(f64::total_cmp);
    }
    let mut floor = send_floor_us(cfg.rate_hz)?;
    floor.sort_by(f64::total_cmp);
    let pct = |v: &[f64], p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    Ok(BenchReport {
        ticks: last.len(),
        p50_us: pct(&last, 0.50),
        p99_us: pct(&last, 0.99),
        max_us: *last.last().unwrap_or(&f64::NAN),
        call_p50_us: pct(&call, 0.50),
        call_p99_us: pct(&call, 0.99),
        call_max_us: *call.last().unwrap_or(&f64::NAN),
        floor_p50_us: pct(&floor, 0.50),
        floor_p99_us: pct(&floor, 0.99),
        cpu_pct: 100.0 * (cpu1 - cpu0) as f64 / ticks_per_s / wall,
        rss_kb,
        peak_rss_kb,
        wall_s: wall,
    })
}

/// Sends timed one by one on loopback (µs), one per tick period for 4 s, each to a receiver
/// thread blocked in `recv` as the SITL is when a tick's commands go out.
fn send_floor_us(rate_hz: u32) -> Result<Vec<f64>, BenchError> {
    let rx = UdpSocket::bind("127.0.0.1:0").map_err(io("bind the floor's receiver"))?;
    let tx = UdpSocket::bind("127.0.0.1:0").map_err(io("bind the floor's sender"))?;
    tx.connect(
        rx.local_addr()
            .map_err(io("the floor's receiver address"))?,
    )
    .map_err(io("connect the floor's sender"))?;
    rx.set_read_timeout(Some(Duration::from_secs(1)))
        .map_err(io("the floor's receive timeout"))?;
    let receiver = std::thread::spawn(move || {
        let mut buf = [0u8; 64];
        while rx.recv(&mut buf).is_ok_and(|n| n > 1) {}
    });
    let period = Duration::from_secs_f64(1.0 / f64::from(rate_hz.max(1)));
    let count = 4 * rate_hz.max(1) as usize;
    let payload = [0x55u8; 60];
    let mut out = Vec::with_capacity(count);
    for _ in 0..count {
        std::thread::sleep(period);
        let at = Instant::now();
        tx.send(&payload).map_err(io("the floor's send"))?;
        out.push(at.elapsed().as_secs_f64() * 1e6);
    }
    let _ = tx.send(&[0]);
    let _ = receiver.join();
    Ok(out)
}

/// Wait until the daemon drives the stern plane (engaged and commanding).
fn wait_for_hold(sitl: &SitlHandle, gcs: &mut Gcs) -> Result<(), BenchError> {
    let end = Instant::now() + Duration::from_secs(30);
    while Instant::now() < end {
        let s = sitl.true_state().servo_pwm;
        if s[8] != 0 && s[10] > 1500 {
            return Ok(());
        }
        gcs.idle(Duration::from_millis(50))?;
    }
    Err(BenchError::Failed(
        "the daemon never started commanding the fins (is it the right binary?)".into(),
    ))
}

/// Kills the child on drop if it was not terminated.
struct Reaper(Option<Child>);

impl Reaper {
    fn pid(&self) -> u32 {
        self.0.as_ref().map_or(0, Child::id)
    }

    /// SIGTERM (through `kill`: no unsafe here) and wait for the exit.
    fn terminate(&mut self) -> Result<(), BenchError> {
        let Some(mut c) = self.0.take() else {
            return Ok(());
        };
        let sent = Command::new("kill")
            .args(["-TERM", &c.id().to_string()])
            .status()
            .map_err(io("run kill"))?;
        if !sent.success() {
            let _ = c.kill();
        }
        let end = Instant::now() + Duration::from_secs(10);
        loop {
            if let Some(status) = c.try_wait().map_err(io("wait for the daemon"))? {
                return if status.success() {
                    Ok(())
                } else {
                    Err(BenchError::Failed(format!(
                        "the daemon exited with {status}"
                    )))
                };
            }
            if Instant::now() > end {
                let _ = c.kill();
                return Err(BenchError::Failed("the daemon ignored SIGTERM".into()));
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }
}

impl Drop for Reaper {
    fn drop(&mut self) {
        if let Some(mut c) = self.0.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// A minimal ground station: HEARTBEAT now and then, and the arming command.
struct Gcs {
    socket: UdpSocket,
    sitl: SocketAddr,
    encoder: FrameEncoder,
    last_heartbeat: Instant,
}

impl Gcs {
    fn new(sitl: SocketAddr) -> Result<Self, BenchError> {
        let socket = UdpSocket::bind("127.0.0.1:0").map_err(io("bind the GCS socket"))?;
        socket
            .set_read_timeout(Some(Duration::from_millis(20)))
            .map_err(io("GCS socket"))?;
        let mut g = Self {
            socket,
            sitl,
            encoder: FrameEncoder::default(),
            last_heartbeat: Instant::now(),
        };
        g.send(&companion_heartbeat(MavState::MAV_STATE_ACTIVE))?;
        Ok(g)
    }

    fn send(&mut self, msg: &MavMessage) -> Result<(), BenchError> {
        let bytes = self
            .encoder
            .encode(&header(255, 190), msg)
            .map_err(|e| BenchError::Failed(e.to_string()))?;
        self.socket
            .send_to(&bytes, self.sitl)
            .map_err(io("GCS send"))?;
        Ok(())
    }

    fn arm(&mut self) -> Result<(), BenchError> {
        let cmd = command_long(
            1,
            1,
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        );
        let mut buf = vec![0u8; 65_536];
        let end = Instant::now() + Duration::from_secs(10);
        let mut resend = Instant::now();
        while Instant::now() < end {
            // Retransmitted each second, as the MAVLink command protocol does.
            if Instant::now() >= resend {
                self.send(&cmd)?;
                resend = Instant::now() + Duration::from_secs(1);
            }
            let Ok((n, _)) = self.socket.recv_from(&mut buf) else {
                continue;
            };
            for d in decode_datagram(&buf[..n]) {
                if let MavMessage::COMMAND_ACK(a) = &d.msg
                    && a.command == MavCmd::MAV_CMD_COMPONENT_ARM_DISARM
                {
                    return if a.result == MavResult::MAV_RESULT_ACCEPTED {
                        Ok(())
                    } else {
                        Err(BenchError::Failed(format!(
                            "arming refused: {:?}",
                            a.result
                        )))
                    };
                }
            }
        }
        Err(BenchError::Failed("no answer to the arming command".into()))
    }

    /// Let `d` pass, draining the socket and keeping the GCS known to the SITL.
    fn idle(&mut self, d: Duration) -> Result<(), BenchError> {
        let end = Instant::now() + d;
        let mut buf = vec![0u8; 65_536];
        while Instant::now() < end {
            if self.last_heartbeat.elapsed() > Duration::from_secs(1) {
                self.send(&companion_heartbeat(MavState::MAV_STATE_ACTIVE))?;
                self.last_heartbeat = Instant::now();
            }
            let _ = self.socket.recv_from(&mut buf);
        }
        Ok(())
    }
}

/// `getconf CLK_TCK`, or Linux's usual 100.
fn clock_ticks_per_second() -> f64 {
    Command::new("getconf")
        .arg("CLK_TCK")
        .output()
        .ok()
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .and_then(|s| s.trim().parse::<f64>().ok())
        .filter(|&v| v > 0.0)
        .unwrap_or(100.0)
}

/// utime + stime of a process (clock ticks), from `/proc/<pid>/stat`.
fn cpu_ticks(pid: u32) -> Result<u64, BenchError> {
    let path = format!("/proc/{pid}/stat");
    let text = fs::read_to_string(&path).map_err(io(format!("read {path}")))?;
    // The command name (field 2) is in parentheses and may hold spaces: split after it.
    let rest = text
        .rsplit_once(')')
        .map(|(_, r)| r)
        .ok_or_else(|| BenchError::Failed(format!("{path}: unexpected format")))?;
    let fields: Vec<&str> = rest.split_whitespace().collect();
    // After ")": state is field 3, so utime (14) and stime (15) are at 11 and 12.
    let get = |i: usize| fields.get(i).and_then(|f| f.parse::<u64>().ok());
    match (get(11), get(12)) {
        (Some(u), Some(s)) => Ok(u + s),
        _ => Err(BenchError::Failed(format!("{path}: no utime/stime"))),
    }
}

/// (VmRSS, VmHWM) in kB from `/proc/<pid>/status`.
fn memory_kb(pid: u32) -> Result<(u64, u64), BenchError> {
    let path = format!("/proc/{pid}/status");
    let text = fs::read_to_string(&path).map_err(io(format!("read {path}")))?;
    let field = |name: &str| {
        text.lines()
            .find_map(|l| l.strip_prefix(name))
            .and_then(|v| v.split_whitespace().next())
            .and_then(|v| v.parse::<u64>().ok())
    };
    match (field("VmRSS:"), field("VmHWM:")) {
        (Some(r), Some(h)) => Ok((r, h)),
        _ => Err(BenchError::Failed(format!("{path}: no VmRSS/VmHWM"))),
    }
}

/// The per-tick latencies (µs) of ticks whose vehicle time lies in [t0, t1].
#[derive(Debug, Default, PartialEq)]
struct Latencies {
    /// To the tick's commands handed to the socket.
    call: Vec<f64>,
    /// To that send returned.
    last: Vec<f64>,
}

fn latencies_us(logs: &Path, t0: f64, t1: f64) -> Result<Latencies, BenchError> {
    let entries = fs::read_dir(logs).map_err(io(format!("read {}", logs.display())))?;
    let mut out = Latencies::default();
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if !name.ends_with("-latency.csv") {
            continue;
        }
        let text = fs::read_to_string(e.path()).map_err(io(format!("read {name}")))?;
        for line in text.lines().skip(1) {
            let f: Vec<f64> = line
                .split(',')
                .map(|x| x.parse::<f64>().unwrap_or(f64::NAN))
                .collect();
            if let [_, t, c, s] = f[..]
                && (t0..=t1).contains(&t)
                && c.is_finite()
                && s.is_finite()
            {
                out.call.push(c / 1000.0);
                out.last.push(s / 1000.0);
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_its_own_cpu_and_memory() {
        let pid = std::process::id();
        let a = cpu_ticks(pid).unwrap();
        let t = Instant::now();
        let mut x = 0u64;
        while t.elapsed() < Duration::from_millis(100) {
            x = x.wrapping_add(1);
        }
        assert!(x > 0);
        assert!(cpu_ticks(pid).unwrap() >= a);
        let (rss, hwm) = memory_kb(pid).unwrap();
        assert!(rss > 0 && hwm >= rss);
    }

    #[test]
    fn picks_latencies_inside_the_window() {
        let dir = std::env::temp_dir().join(format!("dh-bench-test-{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        fs::write(
            dir.join("depthhold-x-latency.csv"),
            "seq,t,handed_ns,sent_ns\n1,0.5,400,1000\n2,1.0,800,2000\n\
             3,1.5,1200,3000\n4,2.5,1600,4000\n",
        )
        .unwrap();
        let got = latencies_us(&dir, 1.0, 2.0).unwrap();
        let _ = fs::remove_dir_all(&dir);
        assert_eq!(
            got,
            Latencies {
                call: vec![0.8, 1.2],
                last: vec![2.0, 3.0],
            }
        );
    }
}
