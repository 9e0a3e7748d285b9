//! Numerical linearisation of the plant about an operating point by central differences:
//! A = ∂ẋ/∂x over a chosen set of state coordinates (NED position, Euler angles, ν) and
//! B = ∂ẋ/∂u over actuator positions, with everything else held. Uses `Plant::derivative`
//! (no noise, actuators at the positions given). Owns no dynamics of its own.

use super::{Environment, Euler, Plant, PlantState, StateDerivative};
use nalgebra::DMatrix;

/// A state coordinate of the linearisation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StateVar {
    North,
    East,
    /// Depth z.
    Down,
    Roll,
    Pitch,
    Yaw,
    U,
    V,
    W,
    P,
    Q,
    R,
}

/// An input of the linearisation (the actuator's actual position).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputVar {
    Stern,
    Rudder,
    Thrust,
}

/// ẋ ≈ A δx + B δu about the operating point, rows and columns in the order asked for.
#[derive(Debug, Clone, PartialEq)]
pub struct Linearisation {
    pub states: Vec<StateVar>,
    pub inputs: Vec<InputVar>,
    pub a: DMatrix<f64>,
    pub b: DMatrix<f64>,
}

impl StateVar {
    fn rate(self, d: &StateDerivative) -> f64 {
        match self {
            Self::North => d.velocity_ned.x,
            Self::East => d.velocity_ned.y,
            Self::Down => d.velocity_ned.z,
            Self::Roll => d.euler_rates.x,
            Self::Pitch => d.euler_rates.y,
            Self::Yaw => d.euler_rates.z,
            Self::U => d.nu_dot[0],
            Self::V => d.nu_dot[1],
            Self::W => d.nu_dot[2],
            Self::P => d.nu_dot[3],
            Self::Q => d.nu_dot[4],
            Self::R => d.nu_dot[5],
        }
    }

    fn perturbed(self, at: &PlantState, delta: f64) -> PlantState {
        let mut s = *at;
        let euler = at.euler();
        let with_euler = |e: Euler| {
            let mut s = *at;
            s.attitude = e.to_quaternion();
            s
        };
        match self {
            Self::North => s.position_ned.x += delta,
            Self::East => s.position_ned.y += delta,
            Self::Down => s.position_ned.z += delta,
            Self::Roll => {
                return with_euler(Euler {
                    roll: euler.roll + delta,
                    ..euler
                });
            }
            Self::Pitch => {
                return with_euler(Euler {
                    pitch: euler.pitch + delta,
                    ..euler
                });
            }
            Self::Yaw => {
                return with_euler(Euler {
                    yaw: euler.yaw + delta,
                    ..euler
                });
            }
            Self::U => s.nu[0] += delta,
            Self::V => s.nu[1] += delta,
            Self::W => s.nu[2] += delta,
            Self::P => s.nu[3] += delta,
            Self::Q => s.nu[4] += delta,
            Self::R => s.nu[5] += delta,
        }
        s
    }
}

impl InputVar {
    fn perturbed(self, at: &PlantState, delta: f64) -> PlantState {
        let mut s = *at;
        match self {
            Self::Stern => s.stern_rad += delta,
            Self::Rudder => s.rudder_rad += delta,
            Self::Thrust => s.thrust_n += delta,
        }
        s
    }
}

/// Central-difference step: small against every operating value, large against rounding.
const DELTA: f64 = 1e-6;

/// Linearise `plant` about `at` (its ν, attitude, position and actuator positions) in the
/// coordinates `states`, with inputs `inputs`.
pub fn linearise(
    plant: &Plant,
    at: &PlantState,
    environment: &Environment,
    states: &[StateVar],
    inputs: &[InputVar],
) -> Linearisation {
    let column = |plus: &PlantState, minus: &PlantState| {
        let (dp, dm) = (
            plant.derivative(plus, environment),
            plant.derivative(minus, environment),
        );
        states
            .iter()
            .map(|s| (s.rate(&dp) - s.rate(&dm)) / (2.0 * DELTA))
            .collect::<Vec<_>>()
    };
    let mut a = DMatrix::zeros(states.len(), states.len());
    for (j, var) in states.iter().enumerate() {
        let col = column(&var.perturbed(at, DELTA), &var.perturbed(at, -DELTA));
        for (i, value) in col.into_iter().enumerate() {
            a[(i, j)] = value;
        }
    }
    let mut b = DMatrix::zeros(states.len(), inputs.len());
    for (j, input) in inputs.iter().enumerate() {
        let col = column(&input.perturbed(at, DELTA), &input.perturbed(at, -DELTA));
        for (i, value) in col.into_iter().enumerate() {
            b[(i, j)] = value;
        }
    }
    Linearisation {
        states: states.to_vec(),
        inputs: inputs.to_vec(),
        a,
        b,
    }
}
