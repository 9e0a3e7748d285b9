//! `json-physics` over UDP: a thread that answers every servo packet with the sensor reply, to
//! the packet's sender, in lockstep (the SITL on the other side sets the pace), and its
//! handle. Beside it, optionally, the truth log (`--log`: a CSV row every
//! [`TRUTH_LOG_PERIOD`] of physics time) and the control channel (`--control`: requests of
//! `json_control`, answered between servo packets). Owns the sockets and the file; the
//! protocol and the physics are `json::JsonBackend`'s.

use super::json::JsonBackend;
use super::json_control::{TRUTH_CSV_HEADER, TRUTH_LOG_PERIOD, Truth, handle_request};
use super::net::{POLL, transient_recv_error};
use super::setup::build_setup;
use super::sitl::SitlError;
use crate::autopilot::world::WorldConfig;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::net::{SocketAddr, UdpSocket};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Wall time between two looks at the control channel while servo packets stream in.
const CONTROL_POLL: Duration = Duration::from_millis(5);

/// How `json-physics` starts.
#[derive(Debug, Clone)]
pub struct JsonConfig {
    /// Where ArduPilot sends its servo packets (its `--model JSON:<ip>` and port 9002).
    pub listen: SocketAddr,
    pub scenario: Option<PathBuf>,
    /// `.parm` file of SITL parameters (the SIM_ channel map and scales).
    pub params: Option<PathBuf>,
    pub seed: Option<u64>,
    /// The world when no scenario is given.
    pub world: WorldConfig,
    /// CSV of the physics' true state (`Truth`), one row per [`TRUTH_LOG_PERIOD`].
    pub log: Option<PathBuf>,
    /// UDP address of the control channel (`json_control`); none when `None`.
    pub control: Option<SocketAddr>,
    /// A restarted SITL (an autopilot rebooting) finds the vehicle where it was, its time
    /// running on, instead of a fresh world at the surface.
    pub keep_on_restart: bool,
}

impl Default for JsonConfig {
    /// `127.0.0.1:9002`, REMUS 100 floating at the surface.
    fn default() -> Self {
        Self {
            listen: SocketAddr::from(([127, 0, 0, 1], 9002)),
            scenario: None,
            params: None,
            seed: None,
            world: WorldConfig::remus100(),
            log: None,
            control: None,
            keep_on_restart: false,
        }
    }
}

/// The JSON physics backend.
pub struct JsonPhysics;

struct Shared {
    stop: AtomicBool,
    frames: AtomicU64,
    ignored: AtomicU64,
    resets: AtomicU64,
    time_us: AtomicU64,
    depth_m: Mutex<f64>,
}

impl JsonPhysics {
    /// Bind and start answering.
    pub fn spawn(config: JsonConfig) -> Result<JsonHandle, SitlError> {
        let (world, store) = build_setup(
            config.scenario.as_deref(),
            &config.world,
            config.params.as_deref(),
            config.seed,
        )?;
        let mut backend = JsonBackend::new(world, store)
            .map_err(|e| SitlError::Vehicle(crate::autopilot::VehicleError::World(e)))?;
        backend.keep_on_restart(config.keep_on_restart);
        let socket = UdpSocket::bind(config.listen).map_err(|source| SitlError::Bind {
            addr: config.listen,
            source,
        })?;
        let local_addr = socket.local_addr().map_err(|source| SitlError::Bind {
            addr: config.listen,
            source,
        })?;
        socket
            .set_read_timeout(Some(POLL))
            .map_err(SitlError::Thread)?;
        let control = match config.control {
            Some(addr) => {
                let c = UdpSocket::bind(addr).map_err(|source| SitlError::Bind { addr, source })?;
                c.set_nonblocking(true).map_err(SitlError::Thread)?;
                Some(c)
            }
            None => None,
        };
        let control_addr = control.as_ref().and_then(|c| c.local_addr().ok());
        let log = match &config.log {
            Some(path) => {
                let file = File::create(path).map_err(|source| SitlError::Log {
                    path: path.clone(),
                    source,
                })?;
                let mut w = BufWriter::new(file);
                writeln!(w, "{TRUTH_CSV_HEADER}").map_err(|source| SitlError::Log {
                    path: path.clone(),
                    source,
                })?;
                Some(w)
            }
            None => None,
        };
        let shared = Arc::new(Shared {
            stop: AtomicBool::new(false),
            frames: AtomicU64::new(0),
            ignored: AtomicU64::new(0),
            resets: AtomicU64::new(0),
            time_us: AtomicU64::new(0),
            depth_m: Mutex::new(backend.world().state().depth()),
        });
        let thread = {
            let shared = shared.clone();
            std::thread::Builder::new()
                .name("sitl-json".into())
                .spawn(move || {
                    serve(
                        &socket,
                        backend,
                        &shared,
                        Extras {
                            control,
                            log,
                            next_row: 0.0,
                            polled: Instant::now(),
                        },
                    );
                })
                .map_err(SitlError::Thread)?
        };
        Ok(JsonHandle {
            local_addr,
            control_addr,
            shared,
            thread: Some(thread),
        })
    }
}

/// The truth log and the control channel, beside the protocol.
struct Extras {
    control: Option<UdpSocket>,
    log: Option<BufWriter<File>>,
    /// Physics time of the next truth row.
    next_row: f64,
    /// Wall time the control channel was last read.
    polled: Instant,
}

impl Extras {
    /// Answer every waiting control request.
    fn poll_control(&mut self, backend: &mut JsonBackend) {
        self.polled = Instant::now();
        let Some(c) = &self.control else {
            return;
        };
        let mut buf = [0u8; 512];
        while let Ok((n, from)) = c.recv_from(&mut buf) {
            let request = String::from_utf8_lossy(&buf[..n]);
            let reply = handle_request(backend, &request);
            let _ = c.send_to(reply.as_bytes(), from);
        }
    }

    /// A truth row when one is due (a write error stops the log, not the physics).
    fn log_truth(&mut self, backend: &JsonBackend) {
        let Some(w) = &mut self.log else {
            return;
        };
        let t = backend.world().time();
        if t + 1e-9 < self.next_row {
            if t + TRUTH_LOG_PERIOD < self.next_row {
                self.next_row = t; // the world was reset: time went back
            } else {
                return;
            }
        }
        self.next_row = t + TRUTH_LOG_PERIOD;
        let mut row = String::with_capacity(160);
        Truth::of(backend).csv_row(&mut row);
        if let Err(e) = w.write_all(row.as_bytes()) {
            eprintln!("depthhold-sitl json-physics: truth log stopped: {e}");
            self.log = None;
        }
    }

    fn flush(&mut self) {
        if let Some(w) = &mut self.log {
            let _ = w.flush();
        }
    }
}

fn serve(socket: &UdpSocket, mut backend: JsonBackend, shared: &Shared, mut extras: Extras) {
    let mut buf = [0u8; 2048];
    while !shared.stop.load(Ordering::Relaxed) {
        if extras.polled.elapsed() >= CONTROL_POLL {
            extras.poll_control(&mut backend);
        }
        let (n, from) = match socket.recv_from(&mut buf) {
            Ok(r) => r,
            Err(e) if transient_recv_error(e.kind()) => {
                extras.flush();
                continue;
            }
            Err(e) => {
                eprintln!("depthhold-sitl json-physics: UDP receive failed: {e}");
                std::thread::sleep(POLL);
                continue;
            }
        };
        match backend.handle(&buf[..n]) {
            Some(reply) => {
                // Publish first: whoever got the reply may look at the counters at once.
                shared.frames.fetch_add(1, Ordering::Relaxed);
                shared.resets.store(backend.resets(), Ordering::Relaxed);
                shared
                    .time_us
                    .store((backend.world().time() * 1e6) as u64, Ordering::Relaxed);
                *shared
                    .depth_m
                    .lock()
                    .unwrap_or_else(PoisonError::into_inner) = backend.world().state().depth();
                let _ = socket.send_to(reply.as_bytes(), from);
                extras.log_truth(&backend);
            }
            None => {
                shared.ignored.fetch_add(1, Ordering::Relaxed);
            }
        }
    }
    extras.flush();
}

/// A running JSON backend. Dropping it stops it.
pub struct JsonHandle {
    local_addr: SocketAddr,
    control_addr: Option<SocketAddr>,
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
}

impl JsonHandle {
    pub fn local_addr(&self) -> SocketAddr {
        self.local_addr
    }

    /// The control channel's address, when there is one.
    pub fn control_addr(&self) -> Option<SocketAddr> {
        self.control_addr
    }

    /// Servo packets answered.
    pub fn frames(&self) -> u64 {
        self.shared.frames.load(Ordering::Relaxed)
    }

    /// Datagrams that were not servo packets (no reply).
    pub fn ignored(&self) -> u64 {
        self.shared.ignored.load(Ordering::Relaxed)
    }

    /// Resets by a restarted SITL.
    pub fn resets(&self) -> u64 {
        self.shared.resets.load(Ordering::Relaxed)
    }

    /// Physics time.
    pub fn physics_time(&self) -> Duration {
        Duration::from_micros(self.shared.time_us.load(Ordering::Relaxed))
    }

    /// True depth (m).
    pub fn depth(&self) -> f64 {
        *self
            .shared
            .depth_m
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
    }

    pub fn stop(mut self) {
        self.shutdown();
    }

    fn shutdown(&mut self) {
        self.shared.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for JsonHandle {
    fn drop(&mut self) {
        self.shutdown();
    }
}
