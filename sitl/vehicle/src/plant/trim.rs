//! Longitudinal trim of the plant in straight flight: at a given speed u and depth, find heave
//! velocity w, pitch θ, stern plane δs and thrust T such that u̇ = ẇ = q̇ = 0 and ż is a given
//! rate (0: level flight; > 0 a steady dive, < 0 a climb), by Newton's method with a central-difference Jacobian of `Plant::derivative`. Lateral states
//! are held at zero (set the roll torque off for a true 6-DOF equilibrium). The stern angle is
//! not limited to the fin travel, so a trim that needs more than the fins give is reported as it
//! is, with `stern_within_limit` (or `thrust_within_limit`) false. Owns no dynamics of its own.

use super::{Environment, Euler, Plant, PlantState};
use nalgebra::{Matrix4, Vector4};

/// A steady straight-flight trim (level unless a dive rate was asked for).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Trim {
    pub speed_m_s: f64,
    pub w_m_s: f64,
    pub pitch_rad: f64,
    pub stern_rad: f64,
    pub thrust_n: f64,
    /// Whether δs is within the plant's stern-plane travel.
    pub stern_within_limit: bool,
    /// Whether T is within the plant's thrust limits.
    pub thrust_within_limit: bool,
    /// The trimmed state (at the requested depth, heading north), ready for `set_state`.
    pub state: PlantState,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum TrimError {
    #[error(
        "trim at {speed_m_s} m/s did not converge (residual {residual:e} after {iterations} iterations)"
    )]
    NoConvergence {
        speed_m_s: f64,
        residual: f64,
        iterations: usize,
    },
    #[error("trim at {speed_m_s} m/s: the Jacobian is singular (no unique level-flight trim)")]
    Singular { speed_m_s: f64 },
    #[error("trim speed and depth must be finite numbers")]
    BadRequest,
}

fn state_of(base: &PlantState, speed: f64, unknowns: &Vector4<f64>) -> PlantState {
    let mut s = *base;
    s.nu = nalgebra::Vector6::new(speed, 0.0, unknowns[0], 0.0, 0.0, 0.0);
    s.attitude = Euler::new(0.0, unknowns[1], 0.0).to_quaternion();
    s.stern_rad = unknowns[2];
    s.rudder_rad = 0.0;
    s.thrust_n = unknowns[3];
    s
}

fn residual(
    plant: &Plant,
    state: &PlantState,
    environment: &Environment,
    dive_rate: f64,
) -> Vector4<f64> {
    let d = plant.derivative(state, environment);
    Vector4::new(
        d.nu_dot[0],
        d.nu_dot[2],
        d.nu_dot[4],
        d.velocity_ned.z - dive_rate,
    )
}

/// Trim `plant` for level flight at `speed_m_s` and `depth_m` in `environment`.
pub fn trim_level_flight(
    plant: &Plant,
    speed_m_s: f64,
    depth_m: f64,
    environment: &Environment,
) -> Result<Trim, TrimError> {
    trim_steady_dive(plant, speed_m_s, depth_m, 0.0, environment)
}

/// Trim `plant` for a steady straight dive at `dive_rate_m_s` (ż, down positive; 0 is level
/// flight, negative a climb) at `speed_m_s` and `depth_m` in `environment`.
pub fn trim_steady_dive(
    plant: &Plant,
    speed_m_s: f64,
    depth_m: f64,
    dive_rate_m_s: f64,
    environment: &Environment,
) -> Result<Trim, TrimError> {
    if !(speed_m_s.is_finite() && depth_m.is_finite() && dive_rate_m_s.is_finite()) {
        return Err(TrimError::BadRequest);
    }
    let residual = |state: &PlantState| residual(plant, state, environment, dive_rate_m_s);
    let mut base = *plant.state();
    base.position_ned = nalgebra::Vector3::new(0.0, 0.0, depth_m);
    // Start from the drag balance with everything else level.
    let drag = plant.model().axial_drag();
    let mut x = Vector4::new(0.0, 0.0, 0.0, -drag * speed_m_s * speed_m_s.abs());
    const ITERATIONS: usize = 50;
    const STEP: f64 = 1e-7;
    let mut norm = f64::INFINITY;
    for _ in 0..ITERATIONS {
        let f = residual(&state_of(&base, speed_m_s, &x));
        norm = f.norm();
        if norm < 1e-13 {
            break;
        }
        let mut jacobian = Matrix4::zeros();
        for j in 0..4 {
            let mut plus = x;
            let mut minus = x;
            plus[j] += STEP;
            minus[j] -= STEP;
            let column = (residual(&state_of(&base, speed_m_s, &plus))
                - residual(&state_of(&base, speed_m_s, &minus)))
                / (2.0 * STEP);
            jacobian.set_column(j, &column);
        }
        let Some(delta) = jacobian.lu().solve(&(-f)) else {
            return Err(TrimError::Singular { speed_m_s });
        };
        x += delta;
    }
    if norm.is_nan() || norm >= 1e-9 {
        return Err(TrimError::NoConvergence {
            speed_m_s,
            residual: norm,
            iterations: ITERATIONS,
        });
    }
    let (stern, thrust) = (plant.config().stern, plant.config().thrust);
    Ok(Trim {
        speed_m_s,
        w_m_s: x[0],
        pitch_rad: x[1],
        stern_rad: x[2],
        thrust_n: x[3],
        stern_within_limit: (stern.min..=stern.max).contains(&x[2]),
        thrust_within_limit: (thrust.min..=thrust.max).contains(&x[3]),
        state: state_of(&base, speed_m_s, &x),
    })
}
