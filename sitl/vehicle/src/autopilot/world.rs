//! The simulated world both vehicle faces share (`serve` and `json-physics`): the REMUS plant
//! with its actuators, the environment with the SIM_ parameters applied (buoyancy, current)
//! and a scenario's random pitch moment (one draw per step), the sensors (sampled every step,
//! or sampled and held at a scenario's sensor rates), a DVL dead-reckoned position, the
//! seafloor (a scenario's bathymetry) under the rangefinder with the SIM_RNG_BAD /
//! SIM_RNG_FAIL faults, and the stuck-fin fault. Built from a scenario's vehicle part (`scenario::VehicleSetup`) or in
//! code. Driven with injected time; no sockets, no wall clock.
//!
//! The plant's fin travel and thrust limits are widened so the SIM_FIN_MAX / SIM_PROP_MAX
//! scaling of the servo map is what bounds a surface at run time (their defaults come from the
//! plant configuration, so nothing changes until someone sets them); rate limits and lags stay.

use super::params::IDX;
use crate::bathymetry::Bathymetry;
use crate::plant::{
    ActuatorCommand, Disturbance, Environment, Euler, InitialState, Model, Plant, PlantConfig,
    PlantError, PlantState,
};
use crate::scenario::{PitchDisturbance, SensorRates, TimedSet, VehicleSetup};
use crate::sensors::{
    DvlFrame, RangefinderConfig, SensorConfig, SensorError, SensorReadings, Sensors,
};
use depthhold::params::ParamStore;
use nalgebra::Vector3;

/// Widest fin travel the plant allows (rad): SIM_FIN_MAX's upper bound.
const FIN_TRAVEL_RAD: f64 = std::f64::consts::FRAC_PI_2;
/// Largest thrust either way (N): SIM_PROP_MAX's upper bound.
const THRUST_LIMIT_N: f64 = 1000.0;

/// Everything a world is built from: what a scenario file describes.
#[derive(Debug, Clone)]
pub struct WorldConfig {
    pub model: Model,
    pub plant: PlantConfig,
    pub environment: Environment,
    pub sensors: SensorConfig,
    pub initial: InitialState,
    /// The paper's random pitch moment, drawn anew every step; `None` for none.
    pub pitch_disturbance: Option<PitchDisturbance>,
    /// Sensor sample rates (`None`: every step); between samples a reading is held.
    pub sensor_rates: SensorRates,
    /// Whether a DVL is fitted (SIM_DVL_ENABLE's default).
    pub dvl: bool,
    /// Seed of the pitch disturbance (the plant and sensors carry their own).
    pub seed: u64,
    /// SITL parameters to set at vehicle times (a scenario's `[[faults]]`), in time order.
    pub faults: Vec<TimedSet>,
    /// The seafloor (`None`: none; a rangefinder then never reads).
    pub bathymetry: Option<Bathymetry>,
}

impl From<VehicleSetup> for WorldConfig {
    fn from(v: VehicleSetup) -> Self {
        Self {
            model: v.model,
            plant: v.plant,
            environment: v.environment,
            sensors: v.sensors,
            initial: v.initial,
            pitch_disturbance: v.pitch_disturbance,
            sensor_rates: v.sensor_rates,
            dvl: v.dvl,
            seed: v.seed,
            faults: v.faults,
            bathymetry: v.bathymetry,
        }
    }
}

impl WorldConfig {
    /// REMUS 100 (`remus100.toml`), default plant and sensors, still water, at rest floating
    /// at the surface (where ArduSub's own SITL boots).
    pub fn remus100() -> Self {
        let model = Model::remus100();
        Self {
            plant: PlantConfig::default(),
            environment: Environment::calm(),
            sensors: SensorConfig::for_model(&model),
            initial: InitialState::at_surface(&model, 0.0),
            pitch_disturbance: None,
            sensor_rates: SensorRates::default(),
            dvl: true,
            seed: 0,
            faults: Vec::new(),
            bathymetry: None,
            model,
        }
    }

    /// The same world started at rest, level, at `depth` (m).
    pub fn at_depth(mut self, depth: f64) -> Self {
        self.initial = InitialState::at_depth(depth, 0.0);
        self
    }

    /// Seed every random stream of the world (plant moments and sensors) from `seed`.
    pub fn with_seed(mut self, seed: u64) -> Self {
        self.plant.seed = seed;
        self.sensors.seed = seed;
        self.seed = seed;
        self
    }

    /// The parameter values this world implies (fin and thrust scale from the plant's
    /// limits, buoyancy and current from the environment, baro noise from the sensor, and
    /// BARO_SPEC_GRAV for the water the sensor is in, as a configured ArduSub has it), as
    /// (index, value) pairs for `ParamStore::set_all`.
    pub fn param_values(&self) -> Vec<(usize, f32)> {
        let e = &self.environment;
        let p = &self.sensors.pressure;
        let spec_grav = p.rho * p.g / depthhold::estimate::PA_PER_M_FRESH;
        vec![
            (IDX.spec_grav, spec_grav as f32),
            (IDX.fin_max, self.plant.stern.max.to_degrees() as f32),
            (IDX.prop_max, self.plant.thrust.max as f32),
            (IDX.buoyancy, e.buoyancy_offset_n as f32),
            (IDX.current[0], e.current_ned_m_s.x as f32),
            (IDX.current[1], e.current_ned_m_s.y as f32),
            (IDX.current[2], e.current_ned_m_s.z as f32),
            (IDX.baro_rnd, self.sensors.pressure.noise_std_m as f32),
            (IDX.dvl_enable, if self.dvl { 1.0 } else { 0.0 }),
        ]
    }
}

/// Why a world could not be built or stepped.
#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    #[error("plant: {0}")]
    Plant(#[from] PlantError),
    #[error("sensors: {0}")]
    Sensors(#[from] SensorError),
}

/// The simulated world.
#[derive(Debug, Clone)]
pub struct World {
    plant: Plant,
    environment: Environment,
    sensor_config: SensorConfig,
    sensors: Sensors,
    readings: SensorReadings,
    attitude: Euler,
    gyro: Vector3<f64>,
    velocity_ned: Vector3<f64>,
    pressure_hpa: f64,
    dvl_position_ned: Vector3<f64>,
    stern_stuck_rad: Option<f64>,
    disturbance: Option<Disturbance>,
    rates: SensorRates,
    bathymetry: Option<Bathymetry>,
    next_pressure_s: f64,
    next_attitude_s: f64,
    next_dvl_s: f64,
}

impl World {
    pub fn new(config: &WorldConfig) -> Result<Self, WorldError> {
        let mut plant_config = config.plant;
        for fin in [&mut plant_config.stern, &mut plant_config.rudder] {
            fin.min = -FIN_TRAVEL_RAD;
            fin.max = FIN_TRAVEL_RAD;
        }
        plant_config.thrust.min = -THRUST_LIMIT_N;
        plant_config.thrust.max = THRUST_LIMIT_N;
        let plant = Plant::new(config.model.clone(), plant_config, config.initial)?;
        let sensors = Sensors::new(config.sensors.clone())?.with_bathymetry(config.bathymetry);
        let state = *plant.state();
        let mut world = Self {
            environment: config.environment,
            sensor_config: config.sensors.clone(),
            readings: SensorReadings::default(),
            attitude: state.euler(),
            gyro: state.rates_body(),
            velocity_ned: state.velocity_ned(),
            pressure_hpa: sensors.pressure_at_depth(state.depth()),
            dvl_position_ned: state.position_ned,
            stern_stuck_rad: None,
            disturbance: config
                .pitch_disturbance
                .map(|d| Disturbance::new(d.offset_nm, d.uniform_nm, config.seed)),
            rates: config.sensor_rates,
            bathymetry: config.bathymetry,
            next_pressure_s: 0.0,
            next_attitude_s: 0.0,
            next_dvl_s: 0.0,
            sensors,
            plant,
        };
        world.sample()?;
        Ok(world)
    }

    /// Advance by `dt` seconds with `command`, the SIM_ parameters of `params` applied to the
    /// environment, then sample the sensors.
    pub fn step(
        &mut self,
        dt: f64,
        command: ActuatorCommand,
        params: &ParamStore,
    ) -> Result<(), WorldError> {
        let v = params.values();
        let mut environment = self.environment;
        environment.buoyancy_offset_n = f64::from(v[IDX.buoyancy]);
        environment.current_ned_m_s = Vector3::new(
            f64::from(v[IDX.current[0]]),
            f64::from(v[IDX.current[1]]),
            f64::from(v[IDX.current[2]]),
        );
        if let Some(d) = &mut self.disturbance {
            environment.external_moment_nm.y += d.sample();
        }
        let mut command = command;
        if let Some(stuck) = self.stern_stuck_rad {
            command.stern_rad = stuck;
        }
        self.plant.step(dt, &command, &environment)?;
        self.sample()?;
        self.rangefinder_faults(f64::from(v[IDX.rng_bad]), v[IDX.rng_fail] != 0.0);
        // Dead reckoning on the DVL between samples (the last velocity held through dropouts).
        self.dvl_position_ned += self.velocity_ned * dt;
        Ok(())
    }

    fn sample(&mut self) -> Result<(), WorldError> {
        let t = self.plant.time();
        let state = *self.plant.state();
        let fresh = self.sensors.sample(t, &state)?;
        // A sensor with a sample rate shows its held reading between samples.
        let held = self.readings;
        self.readings = fresh;
        if !due(&mut self.next_pressure_s, self.rates.pressure_hz, t) {
            self.readings.pressure_hpa = held.pressure_hpa;
        }
        if !due(&mut self.next_attitude_s, self.rates.attitude_hz, t) {
            self.readings.attitude = held.attitude;
            self.readings.gyro_rad_s = held.gyro_rad_s;
        }
        if !due(&mut self.next_dvl_s, self.rates.dvl_hz, t) {
            self.readings.velocity_m_s = held.velocity_m_s;
        }
        if let Some(a) = self.readings.attitude {
            self.attitude = a;
        }
        if let Some(g) = self.readings.gyro_rad_s {
            self.gyro = g;
        }
        if let Some(p) = self.readings.pressure_hpa {
            self.pressure_hpa = p;
        }
        if let Some(v) = self.readings.velocity_m_s {
            self.velocity_ned = match self.sensor_config.dvl_frame {
                DvlFrame::Ned => v,
                DvlFrame::Body => self.attitude.to_quaternion() * v,
            };
        }
        Ok(())
    }

    /// SIM_RNG_BAD (`bad_m` added to the reading, which is then classed against the
    /// rangefinder's limits again) and SIM_RNG_FAIL (`fail`: no reading at all).
    fn rangefinder_faults(&mut self, bad_m: f64, fail: bool) {
        let Some(config) = &self.sensor_config.rangefinder else {
            return;
        };
        let range = if fail {
            None
        } else if bad_m != 0.0 {
            self.readings
                .range
                .map(|r| config.classify((r.distance_m + bad_m).max(0.0)))
        } else {
            return;
        };
        self.readings.set_range(range);
    }

    /// The rangefinder, if one is fitted.
    pub fn rangefinder(&self) -> Option<&RangefinderConfig> {
        self.sensor_config.rangefinder.as_ref()
    }

    /// The seafloor, if there is one.
    pub fn bathymetry(&self) -> Option<&Bathymetry> {
        self.bathymetry.as_ref()
    }

    /// Depth of the seafloor under the vehicle (m), `None` without a seafloor.
    pub fn seafloor_depth(&self) -> Option<f64> {
        let p = self.plant.state().position_ned;
        self.bathymetry.map(|b| b.depth_at(p.x, p.y))
    }

    /// The vehicle's true height above the seafloor (m): seafloor depth − vehicle depth.
    pub fn altitude(&self) -> Option<f64> {
        self.seafloor_depth()
            .map(|d| d - self.plant.state().depth())
    }

    /// Freeze the stern plane where it is now (`true`) or let it follow its command again.
    pub fn set_fin_stuck(&mut self, stuck: bool) {
        self.stern_stuck_rad = stuck.then(|| self.plant.state().stern_rad);
    }

    /// Jam the stern plane at `rad` (the plant's sign), whatever its servo says.
    pub fn set_fin_stuck_at(&mut self, rad: f64) {
        self.stern_stuck_rad = Some(rad);
    }

    /// SIM_FIN_STUCK `mode` with SIM_FIN_JAM_DEG `jam_deg`, as both the MAVLink vehicle and the
    /// JSON backend apply them: 0 frees the stern plane, 1 freezes it where it is (only when
    /// the mode itself is set: `mode_changed`; a new jam angle leaves it), 2 jams it at
    /// `jam_deg`.
    pub fn apply_fin_fault(&mut self, mode: f32, jam_deg: f32, mode_changed: bool) {
        match mode as i32 {
            0 => self.set_fin_stuck(false),
            1 if mode_changed => self.set_fin_stuck(true),
            2 => self.set_fin_stuck_at(f64::from(jam_deg).to_radians()),
            _ => {}
        }
    }

    /// Change the water-pressure sensor's noise (m of water). The sensors are rebuilt with
    /// the same seed, so their streams restart.
    pub fn set_baro_noise(&mut self, std_m: f64) -> Result<(), WorldError> {
        self.sensor_config.pressure.noise_std_m = std_m.max(0.0);
        self.sensors = Sensors::new(self.sensor_config.clone())?.with_bathymetry(self.bathymetry);
        Ok(())
    }

    /// Plant time (s).
    pub fn time(&self) -> f64 {
        self.plant.time()
    }

    /// The true state.
    pub fn state(&self) -> &PlantState {
        self.plant.state()
    }

    pub fn model(&self) -> &Model {
        self.plant.model()
    }

    /// The latest sampling (`None` fields: lost this step).
    pub fn readings(&self) -> &SensorReadings {
        &self.readings
    }

    /// Latest good attitude reading.
    pub fn attitude(&self) -> Euler {
        self.attitude
    }

    /// Latest good gyro reading (rad/s).
    pub fn gyro(&self) -> Vector3<f64> {
        self.gyro
    }

    /// Latest good water pressure (hPa).
    pub fn pressure_hpa(&self) -> f64 {
        self.pressure_hpa
    }

    /// Air pressure at the surface (hPa), the hull barometer's reading.
    pub fn surface_hpa(&self) -> f64 {
        self.sensor_config.pressure.surface_hpa
    }

    /// Water pressure per metre of depth (hPa/m) of the sensor model.
    pub fn hpa_per_metre(&self) -> f64 {
        let p = &self.sensor_config.pressure;
        p.rho * p.g / 100.0
    }

    /// DVL velocity in NED (m/s), the last good one.
    pub fn dvl_velocity_ned(&self) -> Vector3<f64> {
        self.velocity_ned
    }

    /// Position dead-reckoned from the DVL since the start (NED, m).
    pub fn dvl_position_ned(&self) -> Vector3<f64> {
        self.dvl_position_ned
    }

    /// The environment the last step used, with the current of `params`.
    pub fn current_ned(&self, params: &ParamStore) -> Vector3<f64> {
        let v = params.values();
        Vector3::new(
            f64::from(v[IDX.current[0]]),
            f64::from(v[IDX.current[1]]),
            f64::from(v[IDX.current[2]]),
        )
    }
}

/// Whether a sensor at `rate_hz` (`None`: every step) samples at `t`; moves `next` on.
fn due(next: &mut f64, rate_hz: Option<f64>, t: f64) -> bool {
    match rate_hz {
        Some(rate) if rate > 0.0 => {
            if t + 1e-9 < *next {
                return false;
            }
            while *next <= t + 1e-9 {
                *next += 1.0 / rate;
            }
            true
        }
        _ => true,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::autopilot::params::sitl_store;

    fn ideal(depth: f64) -> World {
        let mut c = WorldConfig::remus100().at_depth(depth);
        c.sensors = SensorConfig::ideal(&c.model);
        World::new(&c).unwrap()
    }

    #[test]
    fn buoyancy_parameter_moves_the_vehicle() {
        let mut store = sitl_store();
        let mut neutral = ideal(5.0);
        let mut light = ideal(5.0);
        store.set("SIM_BUOYANCY", 0.0).unwrap();
        for _ in 0..2000 {
            neutral
                .step(0.005, ActuatorCommand::neutral(), &store)
                .unwrap();
        }
        store.set("SIM_BUOYANCY", 20.0).unwrap();
        for _ in 0..2000 {
            light
                .step(0.005, ActuatorCommand::neutral(), &store)
                .unwrap();
        }
        assert!((neutral.state().depth() - 5.0).abs() < 0.01);
        assert!(light.state().depth() < 4.0, "{}", light.state().depth());
    }

    #[test]
    fn a_stuck_fin_ignores_its_command() {
        let store = sitl_store();
        let mut w = ideal(5.0);
        w.set_fin_stuck(true);
        for _ in 0..200 {
            w.step(0.005, ActuatorCommand::thrust(0.2, 0.0, 0.0), &store)
                .unwrap();
        }
        assert_eq!(w.state().stern_rad, 0.0);
        w.set_fin_stuck(false);
        for _ in 0..200 {
            w.step(0.005, ActuatorCommand::thrust(0.2, 0.0, 0.0), &store)
                .unwrap();
        }
        assert!((w.state().stern_rad - 0.2).abs() < 1e-3);
    }

    #[test]
    fn dvl_dead_reckoning_follows_the_vehicle() {
        let store = sitl_store();
        let mut w = ideal(5.0);
        for _ in 0..4000 {
            w.step(0.005, ActuatorCommand::thrust(0.0, 0.0, 8.0), &store)
                .unwrap();
        }
        let err = (w.dvl_position_ned() - w.state().position_ned).norm();
        assert!(w.state().position_ned.x > 5.0);
        assert!(err < 0.05, "{err}");
    }

    #[test]
    fn a_sensor_rate_holds_the_reading_between_samples() {
        let mut store = sitl_store();
        store.set("SIM_BUOYANCY", 30.0).unwrap();
        let mut c = WorldConfig::remus100().at_depth(5.0);
        c.sensors = SensorConfig::ideal(&c.model);
        c.sensor_rates.pressure_hz = Some(10.0);
        let mut w = World::new(&c).unwrap();
        let mut changes = 0;
        let mut last = w.pressure_hpa();
        for _ in 0..200 {
            w.step(0.005, ActuatorCommand::neutral(), &store).unwrap();
            if w.pressure_hpa() != last {
                changes += 1;
                last = w.pressure_hpa();
            }
        }
        assert!(
            (9..=11).contains(&changes),
            "{changes} new samples in 1 s at 10 Hz"
        );
    }

    #[test]
    fn param_values_mirror_the_configuration() {
        let c = WorldConfig::remus100();
        let mut store = sitl_store();
        store.set_all(&c.param_values()).unwrap();
        assert!((store.get("SIM_FIN_MAX") - 15.0).abs() < 1e-4);
        assert_eq!(store.get("SIM_PROP_MAX"), 12.0);
        assert_eq!(store.get("SIM_BARO_RND"), 0.02);
    }
}
