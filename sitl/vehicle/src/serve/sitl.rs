//! `Sitl::spawn`: the simulated ArduSub running in two threads — the vehicle thread (paces
//! physics steps against the wall clock, applies what arrived at the next step, sends
//! telemetry) and the receive thread (routes and forwards datagrams) — and the handle that
//! tests and the CLI hold: address, simulated time, true state, parameter access for fault
//! injection, achieved speed-up, and `stop` (also on drop) that ends and joins both threads.

use super::CLIENT_TIMEOUT;
use super::net::{self, Inbound, LinkFaults, Outbox, SharedRouter};
use super::pacer::{Pace, Pacer};
use super::router::Router;
use super::setup::{SetupError, build_setup};
use super::signing::SharedSigning;
use crate::autopilot::modes::Mode;
use crate::autopilot::params::CHANNELS;
use crate::autopilot::world::WorldConfig;
use crate::autopilot::{STEP_US, SYSID, Vehicle, VehicleError};
use crate::plant::PlantState;
use crate::sensors::SensorConfig;
use depthhold::link::messages::AUTOPILOT_COMPID;
use depthhold::params::ParamError;
use std::net::{SocketAddr, UdpSocket};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, TryRecvError};
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant, SystemTime};

/// How a SITL starts.
#[derive(Debug, Clone)]
pub struct SitlConfig {
    /// UDP address to serve on (`127.0.0.1:0` picks a free port: see `local_addr`).
    pub listen: SocketAddr,
    /// Simulated seconds per wall-clock second.
    pub speedup: f64,
    /// Scenario file whose vehicle part sets plant, environment, sensors and initial state;
    /// `None`: `world`.
    pub scenario: Option<PathBuf>,
    /// `.parm` file of vehicle parameters, loaded at start (never written).
    pub params: Option<PathBuf>,
    /// Seed of every random stream (plant, sensors, packet loss); `None`: the scenario's.
    pub seed: Option<u64>,
    /// The world when no scenario is given (tests build one in code).
    pub world: WorldConfig,
}

impl Default for SitlConfig {
    /// `127.0.0.1:0`, real time, REMUS 100 floating at the surface with the sensors a real
    /// ArduSub SITL shows (`SensorConfig::ardusub`), no parameter file.
    fn default() -> Self {
        let mut world = WorldConfig::remus100();
        world.sensors = SensorConfig::ardusub(&world.model);
        Self {
            listen: SocketAddr::from(([127, 0, 0, 1], 0)),
            speedup: 1.0,
            scenario: None,
            params: None,
            seed: None,
            world,
        }
    }
}

/// Why a SITL could not start, or refused a request.
#[derive(Debug, thiserror::Error)]
pub enum SitlError {
    #[error(transparent)]
    Setup(#[from] SetupError),
    #[error("vehicle: {0}")]
    Vehicle(#[from] VehicleError),
    #[error("--speedup {0}: {1}")]
    Speedup(f64, ParamError),
    #[error("cannot serve on {addr}: {source}")]
    Bind {
        addr: SocketAddr,
        source: std::io::Error,
    },
    #[error("cannot start a SITL thread: {0}")]
    Thread(std::io::Error),
    #[error("cannot write {}: {source}", .path.display())]
    Log {
        path: std::path::PathBuf,
        source: std::io::Error,
    },
    #[error("{0}")]
    Param(#[from] ParamError),
    #[error("the SITL has stopped{}", .0.as_deref().map(|r| format!(": {r}")).unwrap_or_default())]
    Stopped(Option<String>),
}

/// What the vehicle is really doing (for tests; no client sees this).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrueState {
    /// Simulated time (s).
    pub time_s: f64,
    pub plant: PlantState,
    /// PWM of outputs 1..16.
    pub servo_pwm: [u16; CHANNELS],
    pub armed: bool,
    pub mode: Mode,
}

impl TrueState {
    fn of(vehicle: &Vehicle) -> Self {
        Self {
            time_s: vehicle.time_us() as f64 * 1e-6,
            plant: *vehicle.world().state(),
            servo_pwm: vehicle.servo_pwm(),
            armed: vehicle.autopilot().armed,
            mode: vehicle.autopilot().mode,
        }
    }
}

/// A request from the handle to the vehicle thread.
enum Control {
    SetParam {
        name: String,
        value: f32,
        reply: mpsc::Sender<Result<f32, ParamError>>,
    },
    GetParam {
        name: String,
        reply: mpsc::Sender<Option<f32>>,
    },
}

/// State the threads publish.
struct Shared {
    stop: AtomicBool,
    sim_us: AtomicU64,
    given_up_us: AtomicU64,
    sent: AtomicU64,
    dropped: AtomicU64,
    state: Mutex<TrueState>,
    failure: Mutex<Option<String>>,
}

impl Shared {
    fn failure(&self) -> Option<String> {
        self.failure
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .clone()
    }
}

/// The simulated ArduSub.
pub struct Sitl;

impl Sitl {
    /// Bind, build the vehicle and start its threads.
    pub fn spawn(config: SitlConfig) -> Result<SitlHandle, SitlError> {
        let (world, mut store) = build_setup(
            config.scenario.as_deref(),
            &config.world,
            config.params.as_deref(),
            config.seed,
        )?;
        store
            .set("SIM_SPEEDUP", config.speedup as f32)
            .map_err(|e| SitlError::Speedup(config.speedup, e))?;
        let unix_boot_us = SystemTime::now()
            .duration_since(SystemTime::UNIX_EPOCH)
            .map_or(0, |d| d.as_micros() as u64);
        let seed = config.seed.unwrap_or(world.seed);
        let vehicle = Vehicle::new(&world, store, unix_boot_us)?;
        let socket = UdpSocket::bind(config.listen).map_err(|source| SitlError::Bind {
            addr: config.listen,
            source,
        })?;
        let local_addr = socket.local_addr().map_err(|source| SitlError::Bind {
            addr: config.listen,
            source,
        })?;
        socket
            .set_read_timeout(Some(net::POLL))
            .map_err(SitlError::Thread)?;
        let socket = Arc::new(socket);
        let router: SharedRouter = Arc::new(Mutex::new(Router::new(
            SYSID,
            AUTOPILOT_COMPID,
            CLIENT_TIMEOUT,
        )));
        let shared = Arc::new(Shared {
            stop: AtomicBool::new(false),
            sim_us: AtomicU64::new(0),
            given_up_us: AtomicU64::new(0),
            sent: AtomicU64::new(0),
            dropped: AtomicU64::new(0),
            state: Mutex::new(TrueState::of(&vehicle)),
            failure: Mutex::new(None),
        });
        let signing: SharedSigning = Arc::default();
        let (inbox_tx, inbox_rx) = mpsc::channel::<Inbound>();
        let (control_tx, control_rx) = mpsc::channel::<Control>();
        let started = Instant::now();

        let receiver = {
            let (socket, router, shared, signing) = (
                socket.clone(),
                router.clone(),
                shared.clone(),
                signing.clone(),
            );
            std::thread::Builder::new()
                .name("sitl-udp".into())
                .spawn(move || {
                    net::receive_loop(&socket, &router, &signing, &inbox_tx, &shared.stop, started);
                })
                .map_err(SitlError::Thread)?
        };
        let outbox = Outbox::new(socket, router, signing, seed);
        let vehicle_thread = {
            let shared = shared.clone();
            std::thread::Builder::new()
                .name("sitl-vehicle".into())
                .spawn(move || {
                    run_vehicle(vehicle, outbox, &inbox_rx, &control_rx, &shared);
                    shared.stop.store(true, Ordering::Relaxed);
                })
        };
        let vehicle_thread = match vehicle_thread {
            Ok(t) => t,
            Err(e) => {
                shared.stop.store(true, Ordering::Relaxed);
                let _ = receiver.join();
                return Err(SitlError::Thread(e));
            }
        };
        Ok(SitlHandle {
            local_addr,
            shared,
            control: control_tx,
            threads: vec![receiver, vehicle_thread],
            started,
        })
    }
}

/// The vehicle thread: pace, apply what arrived, step, send, publish.
fn run_vehicle(
    mut vehicle: Vehicle,
    mut outbox: Outbox,
    inbox: &Receiver<Inbound>,
    control: &Receiver<Control>,
    shared: &Shared,
) {
    let mut pacer = Pacer::new(Instant::now(), vehicle.time_us(), vehicle.speedup());
    let mut out = Vec::new();
    let mut steps: u64 = 0;
    while !shared.stop.load(Ordering::Relaxed) {
        loop {
            match control.try_recv() {
                Ok(Control::SetParam { name, value, reply }) => {
                    let _ = reply.send(vehicle.set_param(&name, value));
                }
                Ok(Control::GetParam { name, reply }) => {
                    let _ = reply.send(vehicle.params().get_by_name(&name));
                }
                Err(TryRecvError::Empty | TryRecvError::Disconnected) => break,
            }
        }
        while let Ok((header, msg)) = inbox.try_recv() {
            if !outbox.lose_incoming(vehicle.packet_loss_in()) {
                vehicle.handle(&header, &msg);
            }
        }
        if vehicle.speedup() != pacer.speedup() {
            pacer.set_speedup(vehicle.speedup(), Instant::now(), vehicle.time_us());
        }
        match pacer.pace(vehicle.time_us() + STEP_US, Instant::now()) {
            Pace::Wait(d) => {
                std::thread::sleep(d.min(net::POLL));
                continue;
            }
            Pace::Run => {}
        }
        if let Err(e) = vehicle.step(&mut out) {
            *shared
                .failure
                .lock()
                .unwrap_or_else(PoisonError::into_inner) = Some(format!(
                "physics failed at {:.3} s: {e}",
                vehicle.time_us() as f64 * 1e-6
            ));
            return;
        }
        // Publish the state before the telemetry that reports it, so an observer that has
        // seen a message never reads an older truth.
        *shared.state.lock().unwrap_or_else(PoisonError::into_inner) = TrueState::of(&vehicle);
        shared.sim_us.store(vehicle.time_us(), Ordering::Relaxed);
        let (duplicate, reorder) = vehicle.duplication_and_reordering();
        let faults = LinkFaults {
            loss: vehicle.packet_loss(),
            duplicate,
            reorder,
        };
        for m in out.drain(..) {
            outbox.send(&m, faults);
        }
        shared
            .given_up_us
            .store(pacer.given_up().as_micros() as u64, Ordering::Relaxed);
        let (sent, dropped) = outbox.counts();
        shared.sent.store(sent, Ordering::Relaxed);
        shared.dropped.store(dropped, Ordering::Relaxed);
        steps += 1;
        if steps.is_multiple_of(2000) {
            outbox.prune();
        }
    }
}

/// A running SITL. Dropping it stops it.
pub struct SitlHandle {
    local_addr: SocketAddr,
    shared: Arc<Shared>,
    control: mpsc::Sender<Control>,
    threads: Vec<JoinHandle<()>>,
    started: Instant,
}

/// How long a parameter request waits for the vehicle thread.
const CONTROL_TIMEOUT: Duration = Duration::from_secs(5);

impl SitlHandle {
    /// The UDP address clients send to.
    pub fn local_addr(&self) -> SocketAddr {
        self.local_addr
    }

    /// Simulated time since boot.
    pub fn sim_time(&self) -> Duration {
        Duration::from_micros(self.shared.sim_us.load(Ordering::Relaxed))
    }

    /// The true state after the last step.
    pub fn true_state(&self) -> TrueState {
        *self
            .shared
            .state
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
    }

    /// Simulated time per wall time since the start.
    pub fn achieved_speedup(&self) -> f64 {
        let wall = self.started.elapsed().as_secs_f64();
        if wall > 0.0 {
            self.sim_time().as_secs_f64() / wall
        } else {
            0.0
        }
    }

    /// Wall time the pacer gave up because the machine could not keep up.
    pub fn lag_given_up(&self) -> Duration {
        Duration::from_micros(self.shared.given_up_us.load(Ordering::Relaxed))
    }

    /// Datagrams the vehicle sent, and those the packet-loss fault dropped.
    pub fn datagrams(&self) -> (u64, u64) {
        (
            self.shared.sent.load(Ordering::Relaxed),
            self.shared.dropped.load(Ordering::Relaxed),
        )
    }

    /// Why the SITL stopped by itself, if it did.
    pub fn failure(&self) -> Option<String> {
        self.shared.failure()
    }

    /// Set a vehicle parameter at the next step (fault injection from a test); the table's
    /// rules apply and clients see a PARAM_VALUE. Returns the value now held.
    pub fn set_param(&self, name: &str, value: f32) -> Result<f32, SitlError> {
        let (reply, answer) = mpsc::channel();
        let request = Control::SetParam {
            name: name.to_string(),
            value,
            reply,
        };
        self.request(request, &answer)?.map_err(SitlError::Param)
    }

    /// A vehicle parameter's value (`None`: no such parameter).
    pub fn param(&self, name: &str) -> Result<Option<f32>, SitlError> {
        let (reply, answer) = mpsc::channel();
        let request = Control::GetParam {
            name: name.to_string(),
            reply,
        };
        self.request(request, &answer)
    }

    fn request<T>(&self, request: Control, answer: &Receiver<T>) -> Result<T, SitlError> {
        if self.control.send(request).is_err() {
            return Err(SitlError::Stopped(self.failure()));
        }
        match answer.recv_timeout(CONTROL_TIMEOUT) {
            Ok(v) => Ok(v),
            Err(RecvTimeoutError::Timeout | RecvTimeoutError::Disconnected) => {
                Err(SitlError::Stopped(self.failure()))
            }
        }
    }

    /// Wait until simulated time reaches `t` (or `wall_limit` passes); returns whether it did.
    pub fn wait_until(&self, t: Duration, wall_limit: Duration) -> bool {
        let give_up = Instant::now() + wall_limit;
        while self.sim_time() < t {
            if Instant::now() >= give_up || self.shared.stop.load(Ordering::Relaxed) {
                return false;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        true
    }

    /// Whether both threads still run.
    pub fn is_running(&self) -> bool {
        !self.shared.stop.load(Ordering::Relaxed)
    }

    /// Stop and join every thread.
    pub fn stop(mut self) {
        self.shutdown();
    }

    fn shutdown(&mut self) {
        self.shared.stop.store(true, Ordering::Relaxed);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

impl Drop for SitlHandle {
    fn drop(&mut self) {
        self.shutdown();
    }
}

impl std::fmt::Debug for SitlHandle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SitlHandle")
            .field("local_addr", &self.local_addr)
            .field("sim_time", &self.sim_time())
            .finish_non_exhaustive()
    }
}
