//! The simulated vehicle: Prestero's REMUS 100 6-DOF model (`sitl/models/remus100.toml`) or a
//! model of the Healey–Lienard form (the NPS AUV II, `sitl/models/nps-auv2.toml`),
//! integrated with fixed-step RK4 at its own physics rate whatever step the caller asks for,
//! with fin and propeller actuators, the free surface, currents and disturbance moments.
//!
//! The plant is a pure state machine driven with injected time: `step(dt, command,
//! environment)`. It never imports the controller, never touches a socket, a file (except the
//! model file `Model::load` reads when the caller asks) or the wall clock.

mod actuators;
mod coefficients;
mod config;
mod dynamics;
mod environment;
mod healey_lienard;
mod hull;
mod integrate;
mod linearise;
mod model;
mod model_error;
mod model_file;
mod state;
mod surface;
mod trim;

pub use actuators::ActuatorLimits;
pub use coefficients::Coefficients;
pub use config::{ActuatorCommand, MAX_PHYSICS_RATE_HZ, PlantConfig, Propulsion, RollTorque};
pub use environment::{Disturbance, Environment};
pub use healey_lienard::HealeyLienard;
pub use integrate::rk4_step;
pub use linearise::{InputVar, Linearisation, StateVar, linearise};
pub use model::{At, BUILTIN_MODELS, CoefficientInfo, Hull, Model, ModelError, Origin};
pub use state::{Euler, InitialState, PlantState};
pub use surface::{Submersion, floating_depth, submerged_fraction, submersion};
pub use trim::{Trim, TrimError, trim_level_flight, trim_steady_dive};

use actuators::Actuator;
use dynamics::{Dynamics, Loads, NU, POSITION, QUATERNION, StateVector};
use environment::MomentNoise;
use nalgebra::{Matrix6, Quaternion, UnitQuaternion, Vector3, Vector6};

/// The longest single `step` (s): a day of vehicle time.
pub const MAX_STEP_S: f64 = 86_400.0;

/// Why the plant refused a request.
#[derive(Debug, thiserror::Error)]
pub enum PlantError {
    #[error("plant configuration: {0}")]
    Config(String),
    #[error("step dt = {0} s: must be a number from 0 to {MAX_STEP_S} s")]
    BadStep(f64),
    #[error("actuator command {0:?}: every value must be finite")]
    BadCommand(ActuatorCommand),
    #[error("{0}")]
    BadEnvironment(&'static str),
    #[error("state: {0}")]
    BadState(&'static str),
}

/// The simulated vehicle.
#[derive(Debug, Clone)]
pub struct Plant {
    model: Model,
    config: PlantConfig,
    dynamics: Dynamics,
    x: StateVector,
    stern: Actuator,
    rudder: Actuator,
    thrust: Actuator,
    noise: MomentNoise,
    time_s: f64,
    last_environment: Environment,
    state: PlantState,
    /// Whether each step ends with ν̇ and the specific force (one more evaluation of the
    /// dynamics); off, they read NaN.
    accelerations: bool,
}

impl Plant {
    pub fn new(
        model: Model,
        config: PlantConfig,
        initial: InitialState,
    ) -> Result<Self, PlantError> {
        if let Some(rule) = config.problem() {
            return Err(PlantError::Config(rule));
        }
        let dynamics = Dynamics::new(&model)
            .ok_or_else(|| PlantError::Config("mass matrix is singular".into()))?;
        let mut plant = Self {
            noise: MomentNoise::new(config.seed, config.moment_noise_interval_s),
            stern: Actuator::new(config.stern, 0.0),
            rudder: Actuator::new(config.rudder, 0.0),
            thrust: Actuator::new(config.thrust, 0.0),
            model,
            config,
            dynamics,
            x: StateVector::zeros(),
            time_s: 0.0,
            last_environment: Environment::default(),
            state: blank_state(),
            accelerations: true,
        };
        let mut start = blank_state();
        start.position_ned = initial.position_ned;
        start.attitude = initial.attitude;
        start.nu = initial.nu;
        start.stern_rad = initial.stern_rad;
        start.rudder_rad = initial.rudder_rad;
        start.thrust_n = initial.thrust_n;
        plant.set_state(&start)?;
        Ok(plant)
    }

    pub fn model(&self) -> &Model {
        &self.model
    }

    pub fn config(&self) -> &PlantConfig {
        &self.config
    }

    /// The constant mass matrix the plant solves with.
    pub fn mass_matrix(&self) -> &Matrix6<f64> {
        self.dynamics.mass_matrix()
    }

    /// Plant time (s) since the start.
    pub fn time(&self) -> f64 {
        self.time_s
    }

    pub fn state(&self) -> &PlantState {
        &self.state
    }

    /// Replace the vehicle's state (position, attitude, ν and actuator positions; ν̇, the
    /// specific force, the roll torque and the submerged fraction are recomputed with the
    /// last environment). Time and the random streams are not touched.
    pub fn set_state(&mut self, state: &PlantState) -> Result<(), PlantError> {
        let finite = state.position_ned.iter().all(|v| v.is_finite())
            && state.nu.iter().all(|v| v.is_finite())
            && state.attitude.coords.iter().all(|v| v.is_finite())
            && [state.stern_rad, state.rudder_rad, state.thrust_n]
                .iter()
                .all(|v| v.is_finite());
        if !finite {
            return Err(PlantError::BadState("every value must be finite"));
        }
        let q = state.attitude.quaternion();
        if q.norm() < 0.5 {
            return Err(PlantError::BadState(
                "attitude quaternion must be a unit quaternion",
            ));
        }
        let mut x = StateVector::zeros();
        x.fixed_rows_mut::<3>(POSITION)
            .copy_from(&state.position_ned);
        let q = q.normalize();
        x[QUATERNION] = q.w;
        x[QUATERNION + 1] = q.i;
        x[QUATERNION + 2] = q.j;
        x[QUATERNION + 3] = q.k;
        x.fixed_rows_mut::<6>(NU).copy_from(&state.nu);
        self.x = x;
        self.stern = Actuator::new(self.config.stern, state.stern_rad);
        self.rudder = Actuator::new(self.config.rudder, state.rudder_rad);
        self.thrust = Actuator::new(self.config.thrust, state.thrust_n);
        let environment = self.last_environment;
        let loads = self.loads_at(
            self.stern.position,
            self.rudder.position,
            self.thrust.position,
            &environment,
            Vector3::zeros(),
        );
        self.refresh_state(&loads);
        Ok(())
    }

    /// Advance by `dt` seconds with `command` and `environment` held, in equal RK4 sub-steps of
    /// at most 1/physics_rate_hz.
    pub fn step(
        &mut self,
        dt: f64,
        command: &ActuatorCommand,
        environment: &Environment,
    ) -> Result<(), PlantError> {
        if !(0.0..=MAX_STEP_S).contains(&dt) {
            return Err(PlantError::BadStep(dt));
        }
        let thrust_command = match command.propulsion {
            Propulsion::Thrust(t) => t,
            Propulsion::ShaftSpeed(n) => self.model.shaft_thrust(n),
        };
        if ![command.stern_rad, command.rudder_rad, thrust_command]
            .iter()
            .all(|v| v.is_finite())
        {
            return Err(PlantError::BadCommand(*command));
        }
        if let Some(rule) = environment.problem() {
            return Err(PlantError::BadEnvironment(rule));
        }
        self.last_environment = *environment;
        let h_max = 1.0 / self.config.physics_rate_hz;
        let substeps = (dt / h_max - 1e-9).ceil().max(1.0);
        let h = dt / substeps;
        let mut end_loads = None;
        for _ in 0..substeps as u64 {
            if h == 0.0 {
                break;
            }
            let noise = self
                .noise
                .moment(self.time_s, h, &environment.moment_noise_std_nm);
            let stern = self.stern.advance(command.stern_rad, h);
            let rudder = self.rudder.advance(command.rudder_rad, h);
            let thrust = self.thrust.advance(thrust_command, h);
            let stage_loads =
                |s: f64| self.loads_at(stern.at(s), rudder.at(s), thrust.at(s), environment, noise);
            let dynamics = &self.dynamics;
            let next = rk4_step(&self.x, h, |s, x| {
                dynamics.evaluate(x, &stage_loads(s)).x_dot
            });
            end_loads = Some(stage_loads(1.0));
            self.x = next;
            self.normalise_quaternion();
            self.time_s += h;
        }
        let loads = end_loads.unwrap_or_else(|| {
            self.loads_at(
                self.stern.position,
                self.rudder.position,
                self.thrust.position,
                environment,
                Vector3::zeros(),
            )
        });
        self.refresh_state(&loads);
        Ok(())
    }

    /// ẋ of the plant at `state` under `environment`, without noise: ν̇, the NED velocity and
    /// the Euler-angle rates. The actuator positions are taken as given, not limited to their
    /// travel (a trim may need more than the fins give). Used for linearisation and trim.
    pub fn derivative(&self, state: &PlantState, environment: &Environment) -> StateDerivative {
        let mut x = StateVector::zeros();
        x.fixed_rows_mut::<3>(POSITION)
            .copy_from(&state.position_ned);
        let q = state.attitude.quaternion();
        x[QUATERNION] = q.w;
        x[QUATERNION + 1] = q.i;
        x[QUATERNION + 2] = q.j;
        x[QUATERNION + 3] = q.k;
        x.fixed_rows_mut::<6>(NU).copy_from(&state.nu);
        let thrust = state.thrust_n;
        let loads = Loads {
            stern_rad: state.stern_rad,
            rudder_rad: state.rudder_rad,
            thrust_n: thrust,
            prop_torque_nm: self.prop_torque(thrust),
            buoyancy_n: self.model.buoyancy() + environment.buoyancy_offset_n,
            current_ned_m_s: environment.current_ned_m_s,
            moment_nm: environment.external_moment_nm,
        };
        let evaluation = self.dynamics.evaluate(&x, &loads);
        let e = state.euler();
        let (p, q, r) = (state.nu[3], state.nu[4], state.nu[5]);
        let (sin_roll, cos_roll) = e.roll.sin_cos();
        let euler_rates = Vector3::new(
            p + (q * sin_roll + r * cos_roll) * e.pitch.tan(),
            q * cos_roll - r * sin_roll,
            (q * sin_roll + r * cos_roll) / e.pitch.cos(),
        );
        StateDerivative {
            velocity_ned: evaluation.x_dot.fixed_rows::<3>(POSITION).into_owned(),
            euler_rates,
            nu_dot: evaluation.nu_dot,
        }
    }

    fn prop_torque(&self, thrust_n: f64) -> f64 {
        // The Healey–Lienard form has no propeller roll torque (MSS's K_prop = 0).
        let Some(k) = self.model.prestero() else {
            return 0.0;
        };
        match self.config.roll_torque {
            RollTorque::Off => 0.0,
            RollTorque::Constant => k.K_prop,
            RollTorque::Propeller if k.X_nabsn != 0.0 => k.K_nabsn / k.X_nabsn * thrust_n,
            RollTorque::Propeller => 0.0,
        }
    }

    fn loads_at(
        &self,
        stern_rad: f64,
        rudder_rad: f64,
        thrust_n: f64,
        environment: &Environment,
        noise: Vector3<f64>,
    ) -> Loads {
        Loads {
            stern_rad,
            rudder_rad,
            thrust_n,
            prop_torque_nm: self.prop_torque(thrust_n),
            buoyancy_n: self.model.buoyancy() + environment.buoyancy_offset_n,
            current_ned_m_s: environment.current_ned_m_s,
            moment_nm: environment.external_moment_nm + noise,
        }
    }

    fn normalise_quaternion(&mut self) {
        let q = self.x.fixed_rows::<4>(QUATERNION).into_owned();
        let norm = q.norm();
        if norm > 0.0 && norm.is_finite() {
            self.x
                .fixed_rows_mut::<4>(QUATERNION)
                .copy_from(&(q / norm));
        }
    }

    /// Rebuild the public state from the integrated vector, with ν̇ evaluated at `loads`.
    /// Leave ν̇ and the specific force out of the state (NaN) and save the evaluation of the
    /// dynamics each step ends with — for a user with no accelerometer (the offline
    /// simulator).
    pub fn set_accelerations(&mut self, on: bool) {
        self.accelerations = on;
    }

    fn refresh_state(&mut self, loads: &Loads) {
        let (nu_dot, fraction) = if self.accelerations {
            let evaluation = self.dynamics.evaluate(&self.x, loads);
            (evaluation.nu_dot, evaluation.submerged_fraction)
        } else {
            (
                Vector6::repeat(f64::NAN),
                self.dynamics.submersion(&self.x).fraction,
            )
        };
        let q = Quaternion::new(
            self.x[QUATERNION],
            self.x[QUATERNION + 1],
            self.x[QUATERNION + 2],
            self.x[QUATERNION + 3],
        );
        let attitude = UnitQuaternion::new_normalize(q);
        let nu = self.x.fixed_rows::<6>(NU).into_owned();
        // Specific force at the origin: a − g, a = v̇ + ω × v (body axes), g = g·(down).
        let velocity = Vector3::new(nu[0], nu[1], nu[2]);
        let rates = Vector3::new(nu[3], nu[4], nu[5]);
        let acceleration = Vector3::new(nu_dot[0], nu_dot[1], nu_dot[2]) + rates.cross(&velocity);
        let gravity_body = attitude.inverse() * Vector3::new(0.0, 0.0, self.model.gravity());
        self.state = PlantState {
            position_ned: self.x.fixed_rows::<3>(POSITION).into_owned(),
            attitude,
            nu,
            nu_dot,
            specific_force_body: acceleration - gravity_body,
            stern_rad: loads.stern_rad,
            rudder_rad: loads.rudder_rad,
            thrust_n: loads.thrust_n,
            prop_torque_nm: loads.prop_torque_nm,
            submerged_fraction: fraction,
        };
    }
}

/// Time derivative of the plant's state in the coordinates tests and trims use.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateDerivative {
    /// ṗ in NED (m/s); the third component is ż.
    pub velocity_ned: Vector3<f64>,
    /// (φ̇, θ̇, ψ̇) (rad/s); singular at θ = ±90°, like the angles.
    pub euler_rates: Vector3<f64>,
    /// ν̇ (m/s², rad/s²).
    pub nu_dot: Vector6<f64>,
}

fn blank_state() -> PlantState {
    PlantState {
        position_ned: Vector3::zeros(),
        attitude: UnitQuaternion::identity(),
        nu: Vector6::zeros(),
        nu_dot: Vector6::zeros(),
        specific_force_body: Vector3::zeros(),
        stern_rad: 0.0,
        rudder_rad: 0.0,
        thrust_n: 0.0,
        prop_torque_nm: 0.0,
        submerged_fraction: 1.0,
    }
}
