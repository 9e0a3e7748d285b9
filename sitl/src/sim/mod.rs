//! The offline closed loop: the daemon's own control tick (`depthhold::daemon::pilot::Pilot`,
//! with its estimator) flying the simulated plant in one process, faster than real time.
//! Owns the loop, the record of a run and its metrics, the CSV and PNG outputs and parameter
//! sweeps. Knows nothing of MAVLink; the laws are never wired here, only `Pilot` is driven.
//!
//! One control tick at `t = k / rate` (vehicle time, engaged at t = 0):
//! 1. the sensors sample the plant's true state (pressure, attitude + gyro, DVL in NED, the
//!    downward rangefinder over a scenario's `[bathymetry]`);
//! 2. each reading that is due at its sensor's rate is fed to the pilot's estimator — the
//!    laws see the estimate, never the true state;
//! 3. `Pilot::tick(t)` gives stern plane, rudder and thrust;
//! 4. the plant integrates 1/rate seconds at its own physics rate with those commands held,
//!    under the scenario's environment plus a fresh draw of its pitch disturbance.
//!
//! In altitude hold (DH_MODE 1 over a bathymetry) the trajectory a run is scored against is
//! the true seafloor under the vehicle minus DH_ALT, so `rms_m` is the altitude error.
//!
//! A run stops early, `diverged`, when the depth error exceeds [`DIVERGED_M`] or the plant's
//! state is not finite.

mod decimal;
mod metrics;
pub(crate) mod plot;
mod record;
pub mod report;
mod sweep;

use depthhold::params::key;
pub use metrics::{Metrics, STEADY_WINDOW_S};
pub(crate) use plot::{BLUE_, GREEN_, GREY, ORANGE, Panel, RED_, draw_page, line};
pub use plot::{PlotError, plot_compare, plot_run};
use record::Recorder;
pub use record::{CSV_HEADER, Row, write_csv};
pub use sweep::{GridAxis, SORT_KEYS, SweepResult, parse_grid, sort_key, sweep};

use depthhold::control::{Law, Target};
use depthhold::daemon::pilot::{Pilot, PilotError};
use depthhold::estimate::Attitude;
use depthhold::params::ParamStore;
use depthhold_vehicle::plant::{ActuatorCommand, PlantError};
use depthhold_vehicle::scenario::{ReferenceSpec, Scenario};
use depthhold_vehicle::sensors::SensorError;
use std::io::Write;
use std::time::Instant;

/// Depth error (m) beyond which a run counts as diverged and stops.
pub const DIVERGED_M: f64 = 20.0;

/// Why a run could not be made (a scenario that loaded but cannot be flown).
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error("plant: {0}")]
    Plant(#[from] PlantError),
    #[error("sensors: {0}")]
    Sensors(#[from] SensorError),
    #[error("pilot: {0}")]
    Pilot(#[from] PilotError),
    #[error("control rate {0} Hz must be a positive number")]
    Rate(f64),
    #[error(
        "{ticks} control ticks (duration_s × the control rate) are more than a run records \
         ({max}, a day at 50 Hz)",
        max = MAX_TICKS
    )]
    TooLong { ticks: f64 },
    #[error("CSV: {0}")]
    Csv(std::io::Error),
}

/// The most ticks a run records: 4.32 M rows (1.3 GB), a day at 50 Hz.
pub const MAX_TICKS: u64 = 50 * 86_400;

/// One finished run: every tick's record and the metrics.
#[derive(Debug, Clone)]
pub struct SimRun {
    pub scenario: String,
    pub law: Law,
    pub seed: u64,
    pub reference: ReferenceSpec,
    /// Stern-plane limit of the plant (rad), for plots.
    pub fin_max_rad: f64,
    pub score_from_s: f64,
    /// Altitude hold (DH_MODE 1 over a bathymetry): DH_ALT (m), what the run was scored on.
    pub hold_alt: Option<f64>,
    pub rows: Vec<Row>,
    pub metrics: Metrics,
}

impl SimRun {
    /// What the run followed, for headings: the reference, or the altitude held.
    pub fn followed(&self) -> String {
        match self.hold_alt {
            Some(alt) => format!("altitude {alt} m above the seafloor (DH_MODE 1)"),
            None => format!("reference {}", self.reference),
        }
    }
}

/// The law's name as the command line spells it.
pub fn law_name(law: Law) -> &'static str {
    match law {
        Law::Backstepping => "backstepping",
        Law::Linearised => "linearized",
        Law::Pid => "pid",
    }
}

/// A law from its command-line name (`linearised` is accepted too).
pub fn parse_law(name: &str) -> Option<Law> {
    match name {
        "backstepping" | "sin" => Some(Law::Backstepping),
        "linearized" | "linearised" => Some(Law::Linearised),
        "pid" => Some(Law::Pid),
        _ => None,
    }
}

/// Decides at each tick whether a sensor sampled at `rate` (None: every tick) is due.
#[derive(Debug, Clone, Copy)]
struct Due {
    period: Option<f64>,
    next: f64,
}

impl Due {
    fn new(rate_hz: Option<f64>) -> Self {
        Self {
            period: rate_hz.map(|r| 1.0 / r),
            next: 0.0,
        }
    }

    fn check(&mut self, t: f64) -> bool {
        match self.period {
            None => true,
            Some(p) if t + 1e-9 >= self.next => {
                while self.next <= t + 1e-9 {
                    self.next += p;
                }
                true
            }
            Some(_) => false,
        }
    }
}

/// Fly `scenario` with the daemon parameters it holds (DH_LAW chooses the law).
pub fn run(scenario: &Scenario) -> Result<SimRun, SimError> {
    run_with(scenario, &scenario.control.params)
}

/// Fly `scenario` with `params` in place of its own daemon parameters.
pub fn run_with(scenario: &Scenario, params: &ParamStore) -> Result<SimRun, SimError> {
    fly(scenario, params, None)
}

/// [`run_with`], its CSV (the bytes [`write_csv`] writes) written to `out` on another thread
/// while the flight goes on, so that a long run's CSV costs hardly more than its flight. A
/// run that fails leaves a partial CSV in `out` (the caller discards it).
pub fn run_with_csv(
    scenario: &Scenario,
    params: &ParamStore,
    out: &mut (impl Write + Send),
) -> Result<SimRun, SimError> {
    // A few taps in flight at most: a slow disk holds the flight back rather than a second
    // copy of the record piling up in the queue.
    let (tap, rows) = std::sync::mpsc::sync_channel(4);
    std::thread::scope(|s| {
        let writer = s.spawn(move || record::CsvFormatter::run(&rows, out));
        let run = fly(scenario, params, Some(tap));
        // The writer only formats and writes; a panic there is a bug, reported as one.
        let written = writer
            .join()
            .map_err(|_| SimError::Csv(std::io::Error::other("the CSV writer failed")));
        let run = run?;
        written?.map_err(SimError::Csv)?;
        Ok(run)
    })
}

fn fly(
    scenario: &Scenario,
    params: &ParamStore,
    tap: Option<std::sync::mpsc::SyncSender<Vec<Row>>>,
) -> Result<SimRun, SimError> {
    let wall = Instant::now();
    let vehicle = &scenario.vehicle;
    let rate = scenario
        .control
        .control_rate_hz
        .unwrap_or_else(|| f64::from(params.get(key::DH_RATE_HZ)));
    if !(rate.is_finite() && rate > 0.0) {
        return Err(SimError::Rate(rate));
    }
    let dt = 1.0 / rate;
    let reference = scenario
        .control
        .reference
        .clone()
        .unwrap_or_else(|| ReferenceSpec {
            target: Target::from_params(params),
            raw: false,
        });

    // The daemon's estimator reads no accelerometer: the plant's step saves the evaluation
    // that would give it.
    let mut plant = vehicle.build_plant()?;
    plant.set_accelerations(false);
    let mut sensors = vehicle.build_sensors()?;
    sensors.set_accelerometer(false);
    let mut disturbance = vehicle.build_disturbance();
    let mut pilot = Pilot::new(params)?;
    // Before any sample the new target starts from t = 0 (its phase origin).
    pilot.set_target(0.0, reference.target.clone())?;
    pilot.reference_mut().set_raw(reference.raw);

    let mut due_pressure = Due::new(vehicle.sensor_rates.pressure_hz);
    let mut due_attitude = Due::new(vehicle.sensor_rates.attitude_hz);
    let mut due_dvl = Due::new(vehicle.sensor_rates.dvl_hz);
    let mut due_range = Due::new(sensors.config().rangefinder.as_ref().map(|r| r.rate_hz));
    let hold_alt = (params.get_int(key::DH_MODE) == 1).then(|| f64::from(params.get(key::DH_ALT)));

    let ticks = (scenario.duration_s * rate).round();
    if ticks.is_nan() || ticks > MAX_TICKS as f64 {
        return Err(SimError::TooLong { ticks });
    }
    let ticks = ticks as u64;
    let mut record = Recorder::new(ticks as usize + 1);
    if let Some(tap) = tap {
        record = record.tapped(tap);
    }
    let mut diverged = false;
    let z0 = plant.state().depth();
    for k in 0..=ticks {
        let t = k as f64 * dt;
        let truth = *plant.state();
        let readings = sensors.sample(t, &truth)?;
        let est = pilot.estimator_mut();
        if let (Some(p), true) = (readings.pressure_hpa, due_pressure.check(t)) {
            est.on_pressure(t, p);
        }
        if let (Some(a), Some(g), true) = (
            readings.attitude,
            readings.gyro_rad_s,
            due_attitude.check(t),
        ) {
            est.on_attitude(
                t,
                Attitude {
                    roll: a.roll,
                    pitch: a.pitch,
                    yaw: a.yaw,
                    p: g.x,
                    q: g.y,
                    r: g.z,
                },
            );
        }
        if vehicle.dvl
            && let (Some(v), true) = (readings.velocity_m_s, due_dvl.check(t))
        {
            est.on_velocity_ned(t, [v.x, v.y, v.z]);
        }
        if let (Some(m), true) = (readings.range_m, due_range.check(t)) {
            est.on_range(t, m);
        }
        if !pilot.is_engaged() {
            // Engage at t = 0, or as soon as depth and attitude have arrived.
            let _ = pilot.engage(t);
        }
        let tick = pilot.tick(t);
        // The propeller's command drives the surge model, as the daemon's does.
        pilot.estimator_mut().on_thrust(t, tick.commands.thrust);
        let seafloor = vehicle.seafloor_depth(&truth);
        let target = match (hold_alt, seafloor) {
            (Some(alt), Some(floor)) => floor - alt,
            _ => reference.target.sample(t).z,
        };
        let row = Row::new(
            &tick,
            &truth,
            target,
            seafloor,
            pilot.depth_controller().theta_hat(),
            pilot.depth_controller().d_hat(),
        );
        let finite = row.is_finite();
        let error = truth.depth() - target;
        record.push(row);
        if !finite || error.abs() > DIVERGED_M {
            diverged = true;
            break;
        }
        if k == ticks {
            break;
        }
        let mut environment = vehicle.environment;
        if let Some(d) = disturbance.as_mut() {
            environment.external_moment_nm.y += d.sample();
        }
        let c = tick.commands;
        plant.step(
            dt,
            &ActuatorCommand::thrust(c.stern, c.rudder, c.thrust),
            &environment,
        )?;
    }
    let rows = record.into_rows();
    let wall_s = wall.elapsed().as_secs_f64();
    let metrics = Metrics::compute(
        &rows,
        &reference.target,
        z0,
        scenario.score_from_s,
        diverged,
        wall_s,
    );
    Ok(SimRun {
        scenario: scenario.name.clone(),
        law: Law::from_param(params.get_int(key::DH_LAW)),
        seed: scenario.seed(),
        reference,
        fin_max_rad: vehicle.plant.stern.max,
        score_from_s: scenario.score_from_s,
        hold_alt: hold_alt.filter(|_| vehicle.bathymetry.is_some()),
        rows,
        metrics,
    })
}
