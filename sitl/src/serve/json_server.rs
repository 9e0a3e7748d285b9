//! `json-physics` over UDP: a thread that answers every servo packet with the sensor reply, to
//! the packet's sender, in lockstep (the SITL on the other side sets the pace), and its
//! handle. Owns the socket; the protocol and the physics are `json::JsonBackend`'s.

use super::json::JsonBackend;
use super::net::{POLL, transient_recv_error};
use super::setup::build_setup;
use super::sitl::SitlError;
use crate::vehicle::world::WorldConfig;
use std::net::{SocketAddr, UdpSocket};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::JoinHandle;
use std::time::Duration;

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
        let backend = JsonBackend::new(world, store)
            .map_err(|e| SitlError::Vehicle(crate::vehicle::VehicleError::World(e)))?;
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
                .spawn(move || serve(&socket, backend, &shared))
                .map_err(SitlError::Thread)?
        };
        Ok(JsonHandle {
            local_addr,
            shared,
            thread: Some(thread),
        })
    }
}

fn serve(socket: &UdpSocket, mut backend: JsonBackend, shared: &Shared) {
    let mut buf = [0u8; 2048];
    while !shared.stop.load(Ordering::Relaxed) {
        let (n, from) = match socket.recv_from(&mut buf) {
            Ok(r) => r,
            Err(e) if transient_recv_error(e.kind()) => continue,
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
            }
            None => {
                shared.ignored.fetch_add(1, Ordering::Relaxed);
            }
        }
    }
}

/// A running JSON backend. Dropping it stops it.
pub struct JsonHandle {
    local_addr: SocketAddr,
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
}

impl JsonHandle {
    pub fn local_addr(&self) -> SocketAddr {
        self.local_addr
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
