//! Telemetry → vehicle state. Owns the conversion of pressure to depth (ArduPilot's
//! BARO_SPEC_GRAV convention), the surface-pressure calibration, the depth filter (z, ż), the
//! body speeds (a fresh DVL velocity when there is one; else u = DH_U0, v = 0 and w from the
//! depth rate by the kinematics), and the age of every input. Times are vehicle seconds passed in by the caller; no clock, no I/O.

pub mod depth_filter;

use crate::control::Measurement;
use crate::params::ParamStore;
use depth_filter::{DepthFilter, DepthFilterConfig, SampleOutcome};

/// ArduPilot's water barometers: depth = Δp / (9800 Pa/m · BARO_SPEC_GRAV) (ardusub-mavlink §1.4).
pub const PA_PER_M_FRESH: f64 = 9800.0;

/// Below this |cos θ cos φ| the heave velocity is not observable from the depth rate.
pub const MIN_COS_FOR_W: f64 = 0.2;

/// Samples averaged for the surface-pressure calibration.
pub const SURFACE_SAMPLES: usize = 25;

#[derive(Debug, Clone, Copy)]
pub struct EstimatorConfig {
    /// Water specific gravity (BARO_SPEC_GRAV convention).
    pub spec_grav: f64,
    /// Surface pressure in hPa; `None` = calibrate from the first samples.
    pub surface_hpa: Option<f64>,
    /// Nominal forward speed used when no fresh speed measurement exists.
    pub u0: f64,
    /// A speed measurement older than this is not used (s).
    pub speed_timeout: f64,
    /// Standard deviation of a measured vertical velocity (m/s) fused into the depth filter;
    /// 0 = do not fuse.
    pub velocity_noise: f64,
    pub depth: DepthFilterConfig,
}

impl EstimatorConfig {
    pub fn from_params(p: &ParamStore) -> Self {
        let surf = f64::from(p.get("DH_SURF_PRESS"));
        Self {
            spec_grav: f64::from(p.get("DH_SPEC_GRAV")),
            surface_hpa: (surf > 0.0).then_some(surf),
            u0: f64::from(p.get("DH_U0")),
            speed_timeout: f64::from(p.get("DH_FS_TIMEOUT")),
            velocity_noise: f64::from(p.get("DH_EST_VNOISE")),
            depth: DepthFilterConfig {
                noise_m: f64::from(p.get("DH_EST_ZNOISE")),
                accel_noise: f64::from(p.get("DH_EST_ACC")),
                gate_sigma: f64::from(p.get("DH_EST_GATE")),
                ..DepthFilterConfig::default()
            },
        }
    }
}

/// One ATTITUDE sample: Euler angles (rad) and body rates (rad/s).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Attitude {
    pub roll: f64,
    pub pitch: f64,
    pub yaw: f64,
    pub p: f64,
    pub q: f64,
    pub r: f64,
}

impl Attitude {
    fn is_finite(&self) -> bool {
        [self.roll, self.pitch, self.yaw, self.p, self.q, self.r]
            .iter()
            .all(|v| v.is_finite())
    }
}

/// The estimated state at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleState {
    pub z: f64,
    pub z_dot: f64,
    pub attitude: Attitude,
    /// Body velocities (m/s).
    pub u: f64,
    pub v: f64,
    pub w: f64,
    /// `u`, `v`, `w` come from a fresh velocity measurement (else u = u0, v = 0 and w from
    /// the depth rate).
    pub speed_measured: bool,
    /// `w` is observable (|cos θ cos φ| large enough); else w = 0.
    pub w_valid: bool,
}

impl VehicleState {
    /// The laws' input. u̇ and ẇ are not estimated (0): their regressor terms stay off.
    pub fn measurement(&self) -> Measurement {
        let a = self.attitude;
        Measurement {
            z: self.z,
            z_dot: self.z_dot,
            theta: a.pitch,
            phi: a.roll,
            psi: a.yaw,
            p: a.p,
            q: a.q,
            r: a.r,
            u: self.u,
            v: self.v,
            w: self.w,
            u_dot: 0.0,
            w_dot: 0.0,
        }
    }
}

/// How old each input is (s); infinite when never received.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ages {
    pub depth: f64,
    pub attitude: f64,
}

#[derive(Debug, Clone)]
pub struct Estimator {
    cfg: EstimatorConfig,
    depth: DepthFilter,
    attitude: Option<(f64, Attitude)>,
    velocity_ned: Option<(f64, [f64; 3])>,
    surface_hpa: Option<f64>,
    calibration: Vec<f64>,
    glitches: u64,
}

impl Estimator {
    pub fn new(cfg: EstimatorConfig) -> Self {
        Self {
            cfg,
            depth: DepthFilter::new(cfg.depth),
            attitude: None,
            velocity_ned: None,
            surface_hpa: cfg.surface_hpa,
            calibration: Vec::with_capacity(SURFACE_SAMPLES),
            glitches: 0,
        }
    }

    /// New tuning; keeps the state. A surface pressure given by parameter replaces the
    /// calibrated one; setting it back to "calibrate" keeps the last calibration.
    pub fn set_config(&mut self, cfg: EstimatorConfig) {
        if cfg.surface_hpa.is_some() {
            self.surface_hpa = cfg.surface_hpa;
        }
        self.depth.set_config(cfg.depth);
        self.cfg = cfg;
    }

    /// Forget every sample (an autopilot reboot); the surface calibration is kept.
    pub fn reset(&mut self) {
        self.depth.reset();
        self.attitude = None;
        self.velocity_ned = None;
    }

    /// Start a new surface calibration (only meaningful at the surface, disarmed).
    pub fn recalibrate_surface(&mut self) {
        self.surface_hpa = self.cfg.surface_hpa;
        self.calibration.clear();
        self.depth.reset();
    }

    pub fn surface_hpa(&self) -> Option<f64> {
        self.surface_hpa
    }

    /// Number of depth samples rejected as glitches so far.
    pub fn glitches(&self) -> u64 {
        self.glitches
    }

    /// A water-pressure sample (hPa) at vehicle time `t`.
    pub fn on_pressure(&mut self, t: f64, press_hpa: f64) -> SampleOutcome {
        if !press_hpa.is_finite() || press_hpa <= 0.0 {
            return SampleOutcome::Ignored;
        }
        let Some(surface) = self.surface_hpa else {
            self.calibration.push(press_hpa);
            if self.calibration.len() >= SURFACE_SAMPLES {
                let mean = self.calibration.iter().sum::<f64>() / self.calibration.len() as f64;
                self.surface_hpa = Some(mean);
                self.calibration.clear();
            }
            return SampleOutcome::Ignored;
        };
        let z = (press_hpa - surface) * 100.0 / (PA_PER_M_FRESH * self.cfg.spec_grav);
        self.on_depth(t, z)
    }

    /// A depth sample (m, positive down) at vehicle time `t`.
    pub fn on_depth(&mut self, t: f64, z: f64) -> SampleOutcome {
        let outcome = self.depth.update(t, z);
        if outcome == SampleOutcome::Rejected {
            self.glitches += 1;
        }
        outcome
    }

    pub fn on_attitude(&mut self, t: f64, a: Attitude) -> SampleOutcome {
        if !t.is_finite() || !a.is_finite() {
            return SampleOutcome::Ignored;
        }
        if self.attitude.is_some_and(|(t0, _)| t < t0) {
            return SampleOutcome::Ignored;
        }
        self.attitude = Some((t, a));
        SampleOutcome::Accepted
    }

    /// A velocity over ground in NED (m/s), e.g. LOCAL_POSITION_NED from a DVL-aided EKF. Its
    /// down component also feeds the depth filter as a depth-rate measurement.
    pub fn on_velocity_ned(&mut self, t: f64, v: [f64; 3]) -> SampleOutcome {
        if !t.is_finite() || v.iter().any(|x| !x.is_finite()) {
            return SampleOutcome::Ignored;
        }
        self.velocity_ned = Some((t, v));
        if self.cfg.velocity_noise > 0.0 {
            self.depth.update_rate(t, v[2], self.cfg.velocity_noise);
        }
        SampleOutcome::Accepted
    }

    pub fn ages(&self, now: f64) -> Ages {
        let age = |t: Option<f64>| t.map_or(f64::INFINITY, |t| (now - t).max(0.0));
        Ages {
            depth: age(self.depth.last_time()),
            attitude: age(self.attitude.map(|a| a.0)),
        }
    }

    /// The state at vehicle time `now`, once depth and attitude have both been received.
    pub fn state(&self, now: f64) -> Option<VehicleState> {
        let (z, z_dot) = self.depth.at(now)?;
        let (_, att) = self.attitude?;
        let cp = att.roll.cos();
        let (st, ct) = att.pitch.sin_cos();
        let fresh = self
            .velocity_ned
            .filter(|(t, _)| now - t <= self.cfg.speed_timeout);
        let state = |u, v, w, speed_measured, w_valid| VehicleState {
            z,
            z_dot,
            attitude: att,
            u,
            v,
            w,
            speed_measured,
            w_valid,
        };
        if let Some((_, vn)) = fresh {
            // A velocity measurement gives all three body speeds directly, far less noisy
            // than a heave speed differentiated from pressure.
            let [u, v, w] = ned_to_body(vn, att);
            return Some(state(u, v, w, true, true));
        }
        // ż = −u sθ + v cθ sφ + w cθ cφ (control-law.md, last section), solved for w, with
        // u = u0 and v = 0.
        let u = self.cfg.u0;
        let c = ct * cp;
        let w_valid = c.abs() >= MIN_COS_FOR_W;
        let w = if w_valid { (z_dot + u * st) / c } else { 0.0 };
        Some(state(u, 0.0, w, false, w_valid))
    }
}

/// Rotate a NED vector into body axes (ZYX Euler angles).
pub fn ned_to_body(v: [f64; 3], a: Attitude) -> [f64; 3] {
    let (sf, cf) = a.roll.sin_cos();
    let (st, ct) = a.pitch.sin_cos();
    let (sy, cy) = a.yaw.sin_cos();
    // R = Rz(ψ) Ry(θ) Rx(φ) maps body → NED; its transpose maps NED → body.
    let r = [
        [cy * ct, cy * st * sf - sy * cf, cy * st * cf + sy * sf],
        [sy * ct, sy * st * sf + cy * cf, sy * st * cf - cy * sf],
        [-st, ct * sf, ct * cf],
    ];
    [
        r[0][0] * v[0] + r[1][0] * v[1] + r[2][0] * v[2],
        r[0][1] * v[0] + r[1][1] * v[1] + r[2][1] * v[2],
        r[0][2] * v[0] + r[1][2] * v[1] + r[2][2] * v[2],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn est() -> Estimator {
        Estimator::new(EstimatorConfig::from_params(&ParamStore::daemon()))
    }

    #[test]
    fn calibrates_the_surface_then_converts_pressure_to_depth() {
        let mut e = est();
        for i in 0..SURFACE_SAMPLES {
            e.on_pressure(i as f64 * 0.02, 1013.25);
        }
        assert!((e.surface_hpa().unwrap() - 1013.25).abs() < 1e-9);
        // 10 m of water at specific gravity 1.0307: 10 * 9800 * 1.0307 Pa.
        let p = 1013.25 + 10.0 * PA_PER_M_FRESH * 1.0307 / 100.0;
        e.on_pressure(1.0, p);
        e.on_attitude(1.0, Attitude::default());
        let s = e.state(1.0).unwrap();
        assert!((s.z - 10.0).abs() < 1e-6, "z = {}", s.z);
    }

    #[test]
    fn no_state_until_depth_and_attitude_and_ages_grow() {
        let mut e = est();
        assert!(e.state(0.0).is_none());
        assert!(e.ages(5.0).depth.is_infinite());
        e.on_depth(1.0, 3.0);
        assert!(e.state(1.0).is_none());
        e.on_attitude(1.5, Attitude::default());
        assert!(e.state(1.5).is_some());
        let a = e.ages(2.0);
        assert!((a.depth - 1.0).abs() < 1e-12 && (a.attitude - 0.5).abs() < 1e-12);
    }

    #[test]
    fn heave_from_kinematics_and_speed_from_a_fresh_dvl() {
        let mut e = est();
        let pitch = -10f64.to_radians(); // nose down, diving
        let (u, w) = (1.5, 0.05);
        let zdot = -u * pitch.sin() + w * pitch.cos();
        for i in 0..400 {
            let t = i as f64 * 0.02;
            e.on_depth(t, 2.0 + zdot * t);
            e.on_attitude(
                t,
                Attitude {
                    pitch,
                    ..Attitude::default()
                },
            );
        }
        let s = e.state(7.98).unwrap();
        assert!(!s.speed_measured && (s.u - 1.54).abs() < 1e-6);
        // With u0 = 1.54 instead of 1.5 the estimate of w absorbs the difference; with the DVL
        // it is exact.
        let vn = [u * pitch.cos() + w * pitch.sin(), 0.0, zdot];
        e.on_velocity_ned(7.98, vn);
        let s = e.state(7.98).unwrap();
        assert!(s.speed_measured && (s.u - u).abs() < 1e-9, "u = {}", s.u);
        assert!((s.w - w).abs() < 0.01, "w = {}", s.w);
        // A stale DVL falls back to u0.
        let s = e.state(7.98 + 1.0).unwrap();
        assert!(!s.speed_measured);
    }

    #[test]
    fn heave_is_not_estimated_near_vertical() {
        let mut e = est();
        e.on_depth(0.0, 5.0);
        e.on_attitude(
            0.0,
            Attitude {
                pitch: 85f64.to_radians(),
                ..Attitude::default()
            },
        );
        let s = e.state(0.0).unwrap();
        assert!(!s.w_valid && s.w == 0.0 && s.z.is_finite());
    }

    #[test]
    fn bad_samples_are_ignored() {
        let mut e = est();
        assert_eq!(e.on_pressure(0.0, f64::NAN), SampleOutcome::Ignored);
        assert_eq!(e.on_pressure(0.0, -3.0), SampleOutcome::Ignored);
        let bad = Attitude {
            pitch: f64::INFINITY,
            ..Attitude::default()
        };
        assert_eq!(e.on_attitude(0.0, bad), SampleOutcome::Ignored);
        assert_eq!(
            e.on_velocity_ned(0.0, [f64::NAN, 0.0, 0.0]),
            SampleOutcome::Ignored
        );
    }
}
