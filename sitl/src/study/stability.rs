//! The depth hold's linearised closed loop: the plant of a scenario's vehicle (noise and
//! disturbances off, roll torque off so straight flight is an equilibrium), the daemon's
//! backstepping depth law and surge loop fed the plant's true state, one tick at the control
//! rate. Owns the operating point (the loop settled from the plant's level-flight trim), the
//! Jacobian of one tick by central differences, and its modes (`s = ln λ / h`, damping ratio ζ,
//! natural frequency ω_n). The sensors and the estimator are not in it (the law reads the
//! truth); the fin lag, the fin's travel, the stern-command low-pass, Θ̂ and d̂ are.
//!
//! The state of one tick, in order: depth z, pitch θ, surge u, heave w, pitch rate q, the stern
//! plane's position (when it has a lag), the surge loop's integral, d̂, the dive-speed factor κ̂, the 13 Θ̂ and the
//! stern-command low-pass (when DH_FIN_TAU > 0). Lateral states stay zero: a symmetric hull in
//! straight flight does not couple them into the vertical plane to first order.

use depthhold::control::{Backstepping, Measurement, N_PHI, RefSample, SurgeController};
use depthhold::params::ParamStore;
use depthhold::params::key;
use depthhold_vehicle::plant::{
    ActuatorCommand, Environment, Euler, Plant, PlantError, PlantState, Trim,
};
use depthhold_vehicle::plant::{TrimError, trim_level_flight};
use depthhold_vehicle::scenario::VehicleSetup;
use nalgebra::DMatrix;

/// How long the loop flies from trim to find its operating point (s).
const SETTLE_S: f64 = 600.0;
/// How close (rad) to a stop the stern plane counts as on it: 0.1°.
const FIN_STOP_MARGIN: f64 = 0.1 * std::f64::consts::PI / 180.0;

/// One mode of the closed loop: a pole `s` (1/s) of the continuous-time equivalent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mode {
    pub re: f64,
    pub im: f64,
}

impl Mode {
    /// Natural frequency |s| (rad/s).
    pub fn omega_n(&self) -> f64 {
        self.re.hypot(self.im)
    }

    /// Damping ratio −Re s / |s| (1 for a real stable pole, negative when unstable).
    pub fn zeta(&self) -> f64 {
        let w = self.omega_n();
        if w == 0.0 { 1.0 } else { -self.re / w }
    }

    /// Whether it oscillates (a complex pair; one of its two members).
    pub fn oscillates(&self) -> bool {
        self.im.abs() > 1e-9
    }
}

/// The loop at one operating point.
#[derive(Debug, Clone)]
pub struct Analysis {
    /// The plant's level-flight trim the loop started from.
    pub trim: Trim,
    /// The operating point: the plant's state after [`SETTLE_S`] of flight.
    pub state: PlantState,
    /// d̂ there (m/s).
    pub d_hat: f64,
    /// |depth error| there (m).
    pub depth_error: f64,
    /// Whether the stern plane was within its travel there (else the loop is on a limit).
    pub fin_within_limit: bool,
    /// The tick's largest change of any state at the operating point (0 at an equilibrium).
    pub residual: f64,
    /// The modes with a finite pole, by natural frequency.
    pub modes: Vec<Mode>,
}

impl Analysis {
    /// The least damped oscillating mode with ω_n at most `omega_max` (`None`: none oscillates).
    pub fn least_damped(&self, omega_max: f64) -> Option<Mode> {
        self.modes
            .iter()
            .filter(|m| m.oscillates() && m.omega_n() <= omega_max)
            .copied()
            .min_by(|a, b| a.zeta().total_cmp(&b.zeta()))
    }

    /// The slowest decay rate of any mode (−max Re s, 1/s; negative when unstable).
    pub fn decay_rate(&self) -> f64 {
        self.modes
            .iter()
            .map(|m| -m.re)
            .fold(f64::INFINITY, f64::min)
    }
}

#[derive(Debug, thiserror::Error)]
pub enum StabilityError {
    #[error("plant: {0}")]
    Plant(#[from] PlantError),
    #[error("{0}")]
    Trim(#[from] TrimError),
    #[error("control rate {0} Hz must be a positive number")]
    Rate(f64),
    #[error("the eigenvalues of the linearised loop did not converge")]
    Eigenvalues,
    #[error("the law faulted at the operating point: {0}")]
    Fault(String),
}

/// The closed loop's controller state and the plant it flies.
#[derive(Clone)]
struct Loop {
    plant: Plant,
    law: Backstepping,
    surge: SurgeController,
    environment: Environment,
    reference: RefSample,
    t: f64,
    h: f64,
}

/// The law's measurement of the plant's true state (u, v, w over ground, as a DVL gives them).
fn measurement(s: &PlantState) -> Measurement {
    let e = s.euler();
    let v = s.velocity_ned();
    Measurement {
        z: s.depth(),
        z_dot: v.z,
        theta: e.pitch,
        phi: e.roll,
        psi: e.yaw,
        p: s.nu[3],
        q: s.nu[4],
        r: s.nu[5],
        u: s.nu[0],
        v: s.nu[1],
        w: s.nu[2],
        u_dot: 0.0,
        w_dot: 0.0,
        // No current in a linearisation: the water speed is the surge speed.
        u_water: s.nu[0],
    }
}

impl Loop {
    /// One control tick: the law and the surge loop on the present state, then the plant over
    /// the tick with those commands held.
    fn tick(&mut self) -> Result<(), StabilityError> {
        let meas = measurement(self.plant.state());
        let out = self.law.step(self.t, &meas, &self.reference);
        if let Some(fault) = out.fault {
            return Err(StabilityError::Fault(format!("{fault:?}")));
        }
        let thrust = self.surge.step(self.t, &meas).thrust;
        self.plant.step(
            self.h,
            &ActuatorCommand::thrust(out.stern, 0.0, thrust),
            &self.environment,
        )?;
        self.t += self.h;
        Ok(())
    }

    fn stern_lagged(&self) -> bool {
        self.plant.config().stern.time_constant_s > 0.0
    }

    fn filtered(&self) -> bool {
        self.law.config().fin_tau > 0.0
    }

    /// The state vector of the module comment.
    fn vector(&self) -> Vec<f64> {
        let s = self.plant.state();
        let mut x = vec![s.depth(), s.pitch(), s.nu[0], s.nu[2], s.nu[4]];
        if self.stern_lagged() {
            x.push(s.stern_rad);
        }
        x.push(self.surge.integral());
        x.push(self.law.d_hat());
        x.push(self.law.dive_speed_factor());
        x.extend_from_slice(self.law.theta_hat());
        if self.filtered() {
            x.push(self.law.command_filter().unwrap_or(0.0));
        }
        x
    }

    /// This loop with its state set from `x` (laid out as [`Self::vector`]).
    fn with_vector(&self, x: &[f64]) -> Result<Self, StabilityError> {
        let mut l = self.clone();
        let mut s = *self.plant.state();
        let mut it = x.iter().copied();
        let mut next = || it.next().unwrap_or(0.0);
        s.position_ned.z = next();
        s.attitude = Euler::new(0.0, next(), 0.0).to_quaternion();
        s.nu = nalgebra::Vector6::new(next(), 0.0, next(), 0.0, next(), 0.0);
        if self.stern_lagged() {
            s.stern_rad = next();
        }
        s.rudder_rad = 0.0;
        l.surge.set_integral(next());
        l.law.set_d_hat(next());
        l.law.set_dive_speed_factor(next());
        let mut theta = [0.0; N_PHI];
        for t in &mut theta {
            *t = next();
        }
        l.law.set_theta_hat(theta);
        if self.filtered() {
            l.law.set_command_filter(Some(next()));
        }
        l.plant.set_state(&s)?;
        Ok(l)
    }
}

/// Perturbation of each coordinate for the central differences.
fn step_size(x: f64) -> f64 {
    1e-6 * x.abs().max(1.0)
}

/// The loop of `vehicle` under the daemon parameters `params` (the backstepping law whatever
/// DH_LAW says), holding `depth_m` at the speed DH_U0 asks for: settled from trim, linearised
/// over one control tick.
pub fn analyse(
    vehicle: &VehicleSetup,
    params: &ParamStore,
    depth_m: f64,
) -> Result<Analysis, StabilityError> {
    let rate = f64::from(params.get(key::DH_RATE_HZ));
    if !(rate.is_finite() && rate > 0.0) {
        return Err(StabilityError::Rate(rate));
    }
    let h = 1.0 / rate;
    let mut config = vehicle.plant;
    config.roll_torque = depthhold_vehicle::plant::RollTorque::Off;
    let mut plant = Plant::new(vehicle.model.clone(), config, vehicle.initial)?;
    let mut environment = vehicle.environment;
    environment.moment_noise_std_nm = nalgebra::Vector3::zeros();
    environment.external_moment_nm = nalgebra::Vector3::zeros();
    let speed = f64::from(params.get(key::DH_U0));
    let trim = trim_level_flight(&plant, speed, depth_m, &environment)?;
    plant.set_state(&trim.state)?;
    let mut l = Loop {
        plant,
        law: Backstepping::from_params(params),
        surge: SurgeController::from_params(params),
        environment,
        reference: RefSample {
            z: depth_m,
            ..RefSample::default()
        },
        t: 0.0,
        h,
    };
    let ticks = (SETTLE_S * rate).round() as usize;
    for _ in 0..ticks {
        l.tick()?;
    }
    // The map of one tick, X_k → X_{k+1}, and its Jacobian.
    let x0 = l.vector();
    let mut next = l.clone();
    next.tick()?;
    let x1 = next.vector();
    let residual = x0
        .iter()
        .zip(&x1)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    let n = x0.len();
    let mut jacobian = DMatrix::zeros(n, n);
    for j in 0..n {
        let d = step_size(x0[j]);
        let mut plus = x0.clone();
        let mut minus = x0.clone();
        plus[j] += d;
        minus[j] -= d;
        let mut lp = l.with_vector(&plus)?;
        let mut lm = l.with_vector(&minus)?;
        lp.tick()?;
        lm.tick()?;
        for (i, (a, b)) in lp.vector().iter().zip(lm.vector()).enumerate() {
            jacobian[(i, j)] = (a - b) / (2.0 * d);
        }
    }
    let mut modes = modes_of(&jacobian, h)?;
    modes.sort_by(|a, b| a.omega_n().total_cmp(&b.omega_n()));
    let s = *l.plant.state();
    let fin = l.plant.config().stern;
    Ok(Analysis {
        trim,
        // A plane within FIN_STOP_MARGIN of a stop is on it: its lag approaches the stop and
        // never quite reaches it (draw 245 of the spread held at -14.9999 deg of 15, its
        // saturated loop's held integrator a pole at +0.0000 that counted as unstable).
        fin_within_limit: s.stern_rad > fin.min + FIN_STOP_MARGIN
            && s.stern_rad < fin.max - FIN_STOP_MARGIN,
        depth_error: (s.depth() - depth_m).abs(),
        d_hat: l.law.d_hat(),
        state: s,
        residual,
        modes,
    })
}

/// The Schur iteration's tolerances, tightest first ([`modes_of`]).
const SCHUR_TOLERANCES: [f64; 3] = [1e-13, 1e-11, 1e-9];

/// The poles `ln λ / h` of the tick map `jacobian`, with those of λ = 0 (an instant state)
/// left out. Coordinates that neither act on nor are acted on by any other (a Θ̂ whose term
/// is off, d̂ with γ_z = 0) are their own eigenvalue and are taken out first: the repeated
/// eigenvalues they add can keep the Schur iteration from converging.
///
/// The rest is decomposed as `J − I`, whose eigenvalues `λ − 1 ≈ s h` are the poles scaled by
/// the tick. Those of `J` itself all sit within `|s| h` (a few thousandths) of 1, and on that
/// cluster the Schur iteration did not converge: at 1.0 m/s on `realistic-slow-step.toml`, and
/// on 77 of the Monte-Carlo's 438 draws that fly level, which the linearised study then left
/// out. An iteration that still does not converge at a tolerance of 1e-13 is run again at the
/// next of [`SCHUR_TOLERANCES`] (the poles move by about the tolerance, relatively: one draw of
/// 500 needs 1e-11).
fn modes_of(jacobian: &DMatrix<f64>, h: f64) -> Result<Vec<Mode>, StabilityError> {
    let n = jacobian.nrows();
    let decoupled = |i: usize| {
        (0..n).all(|j| j == i || (jacobian[(i, j)].abs() < 1e-12 && jacobian[(j, i)].abs() < 1e-12))
    };
    let (alone, coupled): (Vec<usize>, Vec<usize>) = (0..n).partition(|&i| decoupled(i));
    let mut lambdas: Vec<nalgebra::Complex<f64>> = alone
        .iter()
        .map(|&i| nalgebra::Complex::new(jacobian[(i, i)], 0.0))
        .collect();
    let m = coupled.len();
    let shifted = DMatrix::from_fn(m, m, |i, j| {
        jacobian[(coupled[i], coupled[j])] - if i == j { 1.0 } else { 0.0 }
    });
    // Bounded iterations: an unbounded Schur iteration can cycle.
    let (eps, schur) = SCHUR_TOLERANCES
        .iter()
        .find_map(|&eps| {
            nalgebra::linalg::Schur::try_new(shifted.clone(), eps, 100_000).map(|s| (eps, s))
        })
        .ok_or(StabilityError::Eigenvalues)?;
    lambdas.extend(schur.complex_eigenvalues().iter().map(|mu| mu + 1.0));
    // An instant state's λ = 0 comes back as μ + 1 within about the tolerance of 0.
    let instant = (10.0 * eps).max(1e-12);
    Ok(lambdas
        .iter()
        .filter(|l| l.norm() > instant)
        .map(|l| {
            let s = l.ln() / h;
            Mode { re: s.re, im: s.im }
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use depthhold_vehicle::scenario::Scenario;
    use std::path::Path;

    fn realistic() -> Scenario {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/realistic-traj1.toml");
        Scenario::load(&path).unwrap()
    }

    fn at(scenario: &Scenario, sets: &[(&str, f32)]) -> Analysis {
        let mut params = scenario.control.params.clone();
        for (name, value) in sets {
            params.set(*name, *value).unwrap();
        }
        analyse(&scenario.vehicle, &params, 10.0).unwrap()
    }

    /// The slowest oscillating mode's damping among those under 3 rad/s (the depth loop,
    /// d̂ and the surge loop; the pitch-rate loop with the fin lag is faster).
    fn depth_damping(a: &Analysis) -> f64 {
        a.least_damped(3.0).map_or(1.0, |m| m.zeta())
    }

    #[test]
    fn the_linearisation_finds_the_surge_loops_own_poles() {
        // With the drag model exact, (39') closes u̇ = −k_u e − k_i ∫e: s² + k_u s + k_i = 0.
        let s = realistic();
        let a = at(&s, &[("DH_KU_I", 0.1)]);
        let (ku, ki) = (0.5, 0.1);
        let (re, im) = (-ku / 2.0, (ki - ku * ku / 4.0f64).sqrt());
        let found = a
            .modes
            .iter()
            .any(|m| (m.re - re).abs() < 0.01 * re.abs() && (m.im.abs() - im).abs() < 0.01 * im);
        assert!(found, "no pole near {re} ± {im}i in {:?}", a.modes);
        assert!(a.residual < 1e-9 && a.depth_error < 1e-9, "{a:?}");
    }

    #[test]
    fn the_loop_is_linearised_and_stable_at_every_speed_of_the_envelope() {
        // The slow step's vehicle (1 N buoyant): its Jacobian at 1.0 m/s is one on which the
        // Schur iteration of the tick map itself did not converge.
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/realistic-slow-step.toml");
        let s = Scenario::load(&path).unwrap();
        for tenths in 8..=22 {
            let u0 = tenths as f32 / 10.0;
            let a = at(&s, &[("DH_U0", u0)]);
            assert!(a.decay_rate() > 0.0, "{u0} m/s: {:?}", a.modes);
            // The depth loop's damping: 0.47 at its least (1.5 m/s), short of the 0.7 the
            // envelope asks (docs/control-law.md, "What is not reached yet").
            assert!(depth_damping(&a) > 0.45, "{u0} m/s: {:?}", a.modes);
        }
    }

    #[test]
    fn the_heave_bias_gain_scaled_with_speed_keeps_the_depth_loops_damping_below_the_tuning_speed()
    {
        let s = realistic();
        let tuned = depth_damping(&at(&s, &[("DH_U0", 1.54)]));
        for u0 in [0.8f32, 1.0, 1.2] {
            let scheduled = at(&s, &[("DH_U0", u0)]);
            let fixed = at(&s, &[("DH_U0", u0), ("DH_GZ_SPD", 0.0)]);
            let (z, z_fixed) = (depth_damping(&scheduled), depth_damping(&fixed));
            assert!(
                z >= tuned - 0.01 && z > z_fixed + 0.15,
                "{u0} m/s: ζ {z:.3} scheduled, {z_fixed:.3} fixed, {tuned:.3} at 1.54 m/s"
            );
            assert!(
                scheduled.decay_rate() > 0.0,
                "{u0} m/s: {:?}",
                scheduled.modes
            );
        }
        // Above the tuning speed the gain is the operator's and the loop is stable to 2.2 m/s.
        for u0 in [1.8f32, 2.2] {
            let a = at(&s, &[("DH_U0", u0)]);
            assert!(
                a.decay_rate() > 0.0 && depth_damping(&a) >= tuned - 0.01,
                "{u0}: {:?}",
                a.modes
            );
        }
    }
}
