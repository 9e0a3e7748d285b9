//! The plant's state as callers see it (NED position, body-to-NED unit quaternion, ν, ν̇,
//! actual actuator positions, specific force), Euler angles derived from the quaternion, and
//! the initial states a run starts from. Owns no dynamics.

use super::model::Model;
use super::surface::floating_depth;
use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3, Vector6};

/// Roll φ, pitch θ, yaw ψ (rad), aerospace z-y-x order: R = Rz(ψ) Ry(θ) Rx(φ).
/// Pitch is nose-up positive and lies in [−π/2, π/2]; roll and yaw in (−π, π].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Euler {
    pub roll: f64,
    pub pitch: f64,
    pub yaw: f64,
}

impl Euler {
    pub fn new(roll: f64, pitch: f64, yaw: f64) -> Self {
        Self { roll, pitch, yaw }
    }

    /// Euler angles of a body-to-NED attitude. Well defined at θ = ±90° (roll and yaw then
    /// share one degree of freedom and the split is arbitrary but finite).
    pub fn from_quaternion(q: &UnitQuaternion<f64>) -> Self {
        let r = rotation_matrix(q.quaternion());
        Self {
            roll: r[(2, 1)].atan2(r[(2, 2)]),
            pitch: pitch_of(r[(2, 0)]),
            yaw: r[(1, 0)].atan2(r[(0, 0)]),
        }
    }

    /// The pitch alone of a body-to-NED attitude (what `from_quaternion` gives as `pitch`),
    /// without the two arctangents of roll and yaw.
    pub fn pitch_of(q: &UnitQuaternion<f64>) -> f64 {
        let q = q.quaternion();
        let n2 = q.norm_squared();
        let s = if n2 > 0.0 { 2.0 / n2 } else { 0.0 };
        pitch_of(s * (q.i * q.k - q.w * q.j))
    }

    /// The body-to-NED attitude of these angles.
    pub fn to_quaternion(self) -> UnitQuaternion<f64> {
        UnitQuaternion::from_euler_angles(self.roll, self.pitch, self.yaw)
    }
}

/// θ from the element R₂₀ = −sin θ of the rotation matrix.
fn pitch_of(r20: f64) -> f64 {
    (-r20).clamp(-1.0, 1.0).asin()
}

/// Body-to-NED rotation matrix of a (not necessarily unit) quaternion, normalised on the way.
pub(crate) fn rotation_matrix(q: &Quaternion<f64>) -> Matrix3<f64> {
    let n2 = q.norm_squared();
    let s = if n2 > 0.0 { 2.0 / n2 } else { 0.0 };
    let (w, x, y, z) = (q.w, q.i, q.j, q.k);
    Matrix3::new(
        1.0 - s * (y * y + z * z),
        s * (x * y - w * z),
        s * (x * z + w * y),
        s * (x * y + w * z),
        1.0 - s * (x * x + z * z),
        s * (y * z - w * x),
        s * (x * z - w * y),
        s * (y * z + w * x),
        1.0 - s * (x * x + y * y),
    )
}

/// Everything the plant exposes about the vehicle at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantState {
    /// Position of the body origin (the centre of buoyancy) in NED (m); `z` is depth.
    pub position_ned: Vector3<f64>,
    /// Attitude, body to NED.
    pub attitude: UnitQuaternion<f64>,
    /// Body velocities over ground ν = [u v w p q r] (m/s, rad/s).
    pub nu: Vector6<f64>,
    /// ν̇ at the end of the last step (m/s², rad/s²); recomputed by `set_state`.
    pub nu_dot: Vector6<f64>,
    /// Specific force at the body origin in body axes (m/s²), what an accelerometer there
    /// reads: [0, 0, −g] level at rest. Recomputed with `nu_dot`.
    pub specific_force_body: Vector3<f64>,
    /// Actual stern-plane angle δs (rad); > 0 pitches the nose down.
    pub stern_rad: f64,
    /// Actual rudder angle δr (rad); > 0 gives a negative yaw moment.
    pub rudder_rad: f64,
    /// Actual propeller thrust (N).
    pub thrust_n: f64,
    /// Propeller roll torque acting on the hull (N m).
    pub prop_torque_nm: f64,
    /// Fraction of the hull under water (1 below the surface band).
    pub submerged_fraction: f64,
}

impl PlantState {
    pub fn euler(&self) -> Euler {
        Euler::from_quaternion(&self.attitude)
    }

    /// Pitch θ (rad), the same as `euler().pitch`.
    pub fn pitch(&self) -> f64 {
        Euler::pitch_of(&self.attitude)
    }

    /// Depth of the body origin (m, positive down).
    pub fn depth(&self) -> f64 {
        self.position_ned.z
    }

    /// Linear body velocity [u v w] over ground (m/s).
    pub fn velocity_body(&self) -> Vector3<f64> {
        Vector3::new(self.nu[0], self.nu[1], self.nu[2])
    }

    /// Angular body rate [p q r] (rad/s), what a gyro reads.
    pub fn rates_body(&self) -> Vector3<f64> {
        Vector3::new(self.nu[3], self.nu[4], self.nu[5])
    }

    /// Velocity over ground in NED (m/s).
    pub fn velocity_ned(&self) -> Vector3<f64> {
        self.attitude * self.velocity_body()
    }
}

/// Where and how a run starts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InitialState {
    pub position_ned: Vector3<f64>,
    pub attitude: UnitQuaternion<f64>,
    pub nu: Vector6<f64>,
    pub stern_rad: f64,
    pub rudder_rad: f64,
    pub thrust_n: f64,
}

impl InitialState {
    /// At rest, level, heading north, at the depth where the hull floats with the model's
    /// buoyancy plus `buoyancy_offset_n` (just awash, top at the waterline, when it is not
    /// positively buoyant). This is the default start of a run.
    pub fn at_surface(model: &Model, buoyancy_offset_n: f64) -> Self {
        let depth = floating_depth(
            model.weight(),
            model.buoyancy() + buoyancy_offset_n,
            0.5 * model.diameter(),
        );
        Self::at_depth(depth, 0.0)
    }

    /// Level, heading north, at `depth` (m) moving ahead at `speed` (m/s), fins neutral.
    pub fn at_depth(depth: f64, speed: f64) -> Self {
        Self {
            position_ned: Vector3::new(0.0, 0.0, depth),
            attitude: UnitQuaternion::identity(),
            nu: Vector6::new(speed, 0.0, 0.0, 0.0, 0.0, 0.0),
            stern_rad: 0.0,
            rudder_rad: 0.0,
            thrust_n: 0.0,
        }
    }

    /// The same start with the given attitude.
    pub fn with_attitude(mut self, euler: Euler) -> Self {
        self.attitude = euler.to_quaternion();
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn euler_round_trip_and_gimbal_lock_is_finite() {
        let e = Euler::new(0.3, -0.7, 2.5);
        let back = Euler::from_quaternion(&e.to_quaternion());
        assert!((back.roll - e.roll).abs() < 1e-12);
        assert!((back.pitch - e.pitch).abs() < 1e-12);
        assert!((back.yaw - e.yaw).abs() < 1e-12);
        let up = Euler::from_quaternion(
            &Euler::new(0.0, std::f64::consts::FRAC_PI_2, 0.0).to_quaternion(),
        );
        assert!((up.pitch - std::f64::consts::FRAC_PI_2).abs() < 1e-7);
        assert!(up.roll.is_finite() && up.yaw.is_finite());
    }

    #[test]
    fn pitch_alone_is_the_euler_pitch_bit_for_bit() {
        for (r, p, y) in [(0.3, -0.7, 2.5), (-2.0, 1.2, -0.4), (0.0, 1.5, 3.0)] {
            let q = Euler::new(r, p, y).to_quaternion();
            assert_eq!(Euler::pitch_of(&q), Euler::from_quaternion(&q).pitch);
        }
    }

    #[test]
    fn rotation_matrix_matches_nalgebra() {
        let q = Euler::new(0.2, 0.4, -1.1).to_quaternion();
        let mine = rotation_matrix(q.quaternion());
        let theirs = q.to_rotation_matrix().into_inner();
        assert!((mine - theirs).norm() < 1e-14);
    }
}
