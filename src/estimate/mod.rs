//! Telemetry → vehicle state. Owns the conversion of pressure to depth (ArduPilot's
//! BARO_SPEC_GRAV convention) and its zero — DH_SURF_PRESS when set, else the autopilot's own
//! (given by the caller, [`Estimator::set_autopilot_zero`]), else a calibration from the
//! first samples — the depth filter (z, ż), the
//! body speeds (a fresh DVL velocity when there is one; else u = DH_U0, v = 0 and w from the
//! depth rate by the kinematics), and the age of every input. Times are vehicle seconds passed in by the caller; no clock, no I/O.

pub mod depth_filter;
pub mod seafloor;

use crate::control::Measurement;
use crate::params::ParamStore;
use crate::params::key;
use depth_filter::{DepthFilter, DepthFilterConfig, SampleOutcome};
use seafloor::{RangeOutcome, Seafloor, SeafloorConfig};

/// ArduPilot's water barometers: depth = Δp / (9800 Pa/m · BARO_SPEC_GRAV) (ardusub-mavlink §1.4).
pub const PA_PER_M_FRESH: f64 = 9800.0;

/// Longest step of the surge model's integration (s).
pub const SPEED_MODEL_STEP: f64 = 0.05;

/// Below this |cos θ cos φ| the heave velocity is not observable from the depth rate.
pub const MIN_COS_FOR_W: f64 = 0.2;

/// Samples averaged for the surface-pressure calibration.
pub const SURFACE_SAMPLES: usize = 25;

/// Vehicle seconds over which the zero is aligned to the autopilot's own depth (an
/// exponential mean; a plain mean over the first samples).
pub const ALIGN_TAU: f64 = 10.0;
/// The alignment takes samples only while the depth changes slower than this (m/s): the
/// autopilot's estimate lags in motion.
pub const ALIGN_MAX_RATE: f64 = 0.05;
/// Nor a sample further than this from our depth (m): the autopilot's estimate sits
/// centimetres off its barometer's zero, never this far — unless its zero moved (booted
/// underwater, it zeroes at the depth it is at), which the alignment must not follow.
pub const ALIGN_MAX_GAP: f64 = 0.5;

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
    /// Surge model: m_u = m − X_u̇ (kg) and X_u|u| (kg/m, negative), DH_MU and DH_XUU.
    pub surge_mass: f64,
    pub surge_drag: f64,
    /// How old a depth sample already is when it is stamped (s, DH_EST_DELAY): it is filed
    /// at its stamp minus this, and the filter predicts over the gap to the present.
    pub depth_delay: f64,
    pub depth: DepthFilterConfig,
    pub seafloor: SeafloorConfig,
}

impl EstimatorConfig {
    pub fn from_params(p: &ParamStore) -> Self {
        let surf = f64::from(p.get(key::DH_SURF_PRESS));
        Self {
            spec_grav: f64::from(p.get(key::DH_SPEC_GRAV)),
            surface_hpa: (surf > 0.0).then_some(surf),
            u0: f64::from(p.get(key::DH_U0)),
            speed_timeout: f64::from(p.get(key::DH_FS_TIMEOUT)),
            velocity_noise: f64::from(p.get(key::DH_EST_VNOISE)),
            surge_mass: f64::from(p.get(key::DH_MU)),
            surge_drag: f64::from(p.get(key::DH_XUU)),
            depth_delay: f64::from(p.get(key::DH_EST_DELAY)),
            depth: DepthFilterConfig {
                noise_m: f64::from(p.get(key::DH_EST_ZNOISE)),
                accel_noise: f64::from(p.get(key::DH_EST_ACC)),
                gate_sigma: f64::from(p.get(key::DH_EST_GATE)),
                max_reject_s: f64::from(p.get(key::DH_EST_JUMP)),
            },
            seafloor: SeafloorConfig::from_params(p),
        }
    }
}

/// Where the depth zero in use comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ZeroSource {
    /// DH_SURF_PRESS.
    Parameter,
    /// The autopilot's own barometer calibration.
    Autopilot,
    /// The daemon's own calibration from its first samples.
    Calibrated,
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
    /// `u`, `v`, `w` come from a fresh velocity measurement (else u from the surge model or
    /// u0, v = 0 and w from the depth rate).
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
            u_water: 0.0,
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
    /// The zero the autopilot uses (hPa), and its specific gravity.
    autopilot_hpa: Option<f64>,
    autopilot_spec_grav: Option<f64>,
    /// The daemon's own calibration (hPa).
    calibrated_hpa: Option<f64>,
    calibration: Vec<f64>,
    /// The last water-pressure sample (hPa), to move the filter when the zero moves.
    last_hpa: Option<f64>,
    /// With the autopilot's zero: metres added so that the depth agrees with the one the
    /// autopilot reports (its estimator's own offset from its barometer), samples so far,
    /// vehicle time of the last.
    align: Alignment,
    /// The surge model's speed (m/s) at vehicle time `t` under thrust `thrust` (N); `None`
    /// until the daemon commands the propeller.
    speed_model: Option<SpeedModel>,
    /// The same model for the speed through the water (the depth law's dive speed, the speed
    /// gate's): started (and, when the daemon commands thrust again after [`DIVE_RESTART_S`] of
    /// none, re-started) from the measured surge speed, DH_U0 without one, so that a hold
    /// engaged at speed does not start from rest ([`Self::water_speed`]).
    dive_model: Option<SpeedModel>,
    /// `dive_model` was (re-)started from a measured speed, not from DH_U0.
    dive_measured: bool,
    /// Since when the daemon has commanded no thrust (`None`: it commands some).
    idle_since: Option<f64>,
    glitches: u64,
    /// The seafloor under the vehicle, from a downward rangefinder.
    seafloor: Seafloor,
}

/// After this long commanding no thrust (s), the daemon commanding thrust again re-starts the
/// law's water-speed model from the measured speed: it was disengaged, and the autopilot or
/// the current may have moved the vehicle meanwhile.
pub const DIVE_RESTART_S: f64 = 5.0;

#[derive(Debug, Clone, Copy, PartialEq)]
struct SpeedModel {
    t: f64,
    u: f64,
    thrust: f64,
}

#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Alignment {
    offset: f64,
    samples: u32,
    t: Option<f64>,
}

impl Estimator {
    pub fn new(cfg: EstimatorConfig) -> Self {
        Self {
            cfg,
            depth: DepthFilter::new(cfg.depth),
            attitude: None,
            velocity_ned: None,
            autopilot_hpa: None,
            autopilot_spec_grav: None,
            calibrated_hpa: None,
            calibration: Vec::with_capacity(SURFACE_SAMPLES),
            last_hpa: None,
            align: Alignment::default(),
            speed_model: None,
            dive_model: None,
            dive_measured: false,
            idle_since: None,
            glitches: 0,
            seafloor: Seafloor::new(cfg.seafloor),
        }
    }

    /// New tuning; keeps the state. A surface pressure given by parameter wins over every
    /// other zero; setting it back to 0 falls back to the autopilot's or the calibrated one.
    pub fn set_config(&mut self, cfg: EstimatorConfig) {
        self.rezero(|e| e.cfg = cfg);
        self.depth.set_config(cfg.depth);
        self.seafloor.set_config(cfg.seafloor);
    }

    /// The autopilot's depth zero (hPa) and specific gravity, or `None` to forget them. The
    /// depth filter is moved by the change, so a moved zero is not taken for motion.
    pub fn set_autopilot_zero(&mut self, surface_hpa: Option<f64>, spec_grav: Option<f64>) {
        self.rezero(|e| {
            e.autopilot_hpa = surface_hpa.filter(|p| p.is_finite() && *p > 0.0);
            e.autopilot_spec_grav = spec_grav.filter(|g| g.is_finite() && *g > 0.0);
            if e.autopilot_hpa.is_none() {
                e.align = Alignment::default();
            }
        });
    }

    /// Change only the autopilot's ground pressure (hPa), its specific gravity kept.
    pub fn set_autopilot_ground(&mut self, surface_hpa: f64) {
        if surface_hpa.is_finite() && surface_hpa > 0.0 {
            self.rezero(|e| e.autopilot_hpa = Some(surface_hpa));
        }
    }

    /// The autopilot's own depth (m) at vehicle time `t` (GLOBAL_POSITION_INT): with the
    /// autopilot's zero in use, the depth is aligned to it (its estimator can sit a few
    /// centimetres off its own barometer's zero). Taken only while the vertical rate is
    /// below [`ALIGN_MAX_RATE`].
    pub fn on_autopilot_depth(&mut self, t: f64, z: f64) -> SampleOutcome {
        if self.zero_source() != Some(ZeroSource::Autopilot) || !t.is_finite() || !z.is_finite() {
            return SampleOutcome::Ignored;
        }
        let Some((ours, rate)) = self.depth.at(t) else {
            return SampleOutcome::Ignored;
        };
        if rate.abs() > ALIGN_MAX_RATE || (z - ours).abs() > ALIGN_MAX_GAP {
            return SampleOutcome::Ignored;
        }
        let a = self.align;
        let dt = a.t.map_or(0.0, |t0| (t - t0).max(0.0));
        let samples = a.samples.saturating_add(1);
        let weight = (1.0 / f64::from(samples)).max((dt / ALIGN_TAU).min(1.0));
        let offset = a.offset + weight * (z - ours);
        self.rezero(|e| {
            e.align = Alignment {
                offset,
                samples,
                t: Some(t),
            };
        });
        SampleOutcome::Accepted
    }

    /// Metres the depth is moved to agree with the autopilot's own (0 without its zero),
    /// and the samples that measured it.
    pub fn alignment(&self) -> (f64, u32) {
        if self.zero_source() == Some(ZeroSource::Autopilot) {
            (self.align.offset, self.align.samples)
        } else {
            (0.0, 0)
        }
    }

    /// Apply `change` to the zero, moving the filter's depth by what it moved the last
    /// sample's.
    fn rezero(&mut self, change: impl FnOnce(&mut Self)) {
        let before = self.last_hpa.and_then(|p| self.depth_of(p));
        change(self);
        let after = self.last_hpa.and_then(|p| self.depth_of(p));
        if let (Some(a), Some(b)) = (before, after) {
            self.depth.shift(b - a);
        }
    }

    /// The specific gravity in use: the autopilot's, else DH_SPEC_GRAV.
    pub fn spec_grav(&self) -> f64 {
        self.autopilot_spec_grav.unwrap_or(self.cfg.spec_grav)
    }

    /// Depth (m) of a pressure (hPa), once the zero is known.
    fn depth_of(&self, press_hpa: f64) -> Option<f64> {
        let surface = self.surface_hpa()?;
        let z = (press_hpa - surface) * 100.0 / (PA_PER_M_FRESH * self.spec_grav());
        Some(z + self.alignment().0)
    }

    /// Where the zero comes from.
    pub fn zero_source(&self) -> Option<ZeroSource> {
        if self.cfg.surface_hpa.is_some() {
            Some(ZeroSource::Parameter)
        } else if self.autopilot_hpa.is_some() {
            Some(ZeroSource::Autopilot)
        } else if self.calibrated_hpa.is_some() {
            Some(ZeroSource::Calibrated)
        } else {
            None
        }
    }

    /// Standard deviation of one depth sample as the filter measures it (m).
    pub fn depth_noise(&self) -> f64 {
        self.depth.noise()
    }

    /// Forget every sample (an autopilot reboot); the surface calibration and the surge
    /// model are kept.
    pub fn reset(&mut self) {
        self.depth.reset();
        self.attitude = None;
        self.velocity_ned = None;
        self.seafloor.reset();
        // The water-speed model starts again from the DVL when the daemon next commands the
        // propeller: the vehicle coasted meanwhile, and its vehicle time starts again too (the
        // model's clock, ahead of the new one, would hold it where it was).
        self.dive_model = None;
        self.dive_measured = false;
        self.idle_since = None;
    }

    /// Start a new surface calibration (only meaningful at the surface, disarmed).
    pub fn recalibrate_surface(&mut self) {
        self.calibrated_hpa = None;
        self.calibration.clear();
        self.depth.reset();
    }

    /// The surface pressure in use (hPa): DH_SURF_PRESS, else the autopilot's, else the
    /// calibrated one.
    pub fn surface_hpa(&self) -> Option<f64> {
        self.cfg
            .surface_hpa
            .or(self.autopilot_hpa)
            .or(self.calibrated_hpa)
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
        self.last_hpa = Some(press_hpa);
        let Some(z) = self.depth_of(press_hpa) else {
            self.calibration.push(press_hpa);
            if self.calibration.len() >= SURFACE_SAMPLES {
                let mean = self.calibration.iter().sum::<f64>() / self.calibration.len() as f64;
                self.calibrated_hpa = Some(mean);
                self.calibration.clear();
            }
            return SampleOutcome::Ignored;
        };
        self.on_depth(t, z)
    }

    /// A depth sample (m, positive down) stamped at vehicle time `t` (it was taken
    /// DH_EST_DELAY earlier).
    pub fn on_depth(&mut self, t: f64, z: f64) -> SampleOutcome {
        let outcome = self.depth.update(t - self.cfg.depth_delay, z);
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

    /// The propeller thrust (N) the daemon commands from vehicle time `t` on (0 when it
    /// commands nothing). Drives the surge models: the first call starts the one behind the
    /// speed without a DVL at rest, the water-speed one ([`Self::water_speed`]) at the measured
    /// speed.
    pub fn on_thrust(&mut self, t: f64, thrust: f64) {
        if !t.is_finite() {
            return;
        }
        let thrust = if thrust.is_finite() { thrust } else { 0.0 };
        let start = SpeedModel { t, u: 0.0, thrust };
        let m = self.speed_model.map_or(start, |m| self.advance(m, t));
        self.speed_model = Some(SpeedModel { thrust, ..m });
        // The law's model: started, and re-started when the daemon commands thrust again after
        // commanding none for DIVE_RESTART_S (disengaged), from the measured surge speed (DH_U0
        // without one); a tick of no thrust in a hold (the surge loop over speed) goes on.
        let engaging = thrust != 0.0 && self.idle_since.is_some_and(|t0| t - t0 >= DIVE_RESTART_S);
        let d = match self.dive_model {
            Some(m) if !engaging => self.advance(m, t),
            _ => {
                let measured = self.measured_surge(t);
                self.dive_measured = measured.is_some();
                SpeedModel {
                    u: measured.unwrap_or(self.cfg.u0),
                    ..start
                }
            }
        };
        self.dive_model = Some(SpeedModel { thrust, ..d });
        self.idle_since = if thrust == 0.0 {
            self.idle_since.or(Some(t))
        } else {
            None
        };
    }

    /// The body surge speed of a fresh velocity measurement (a DVL) at `t`, if there is one.
    fn measured_surge(&self, t: f64) -> Option<f64> {
        let (tv, v) = self.velocity_ned?;
        let (_, a) = self.attitude?;
        (t - tv <= self.cfg.speed_timeout).then(|| ned_to_body(v, a)[0])
    }

    /// The speed through the water at vehicle time `t` (m/s) for the depth law's dive speed and
    /// the speed gate:
    /// the surge model (thrust against drag) started from the measured speed over ground (DH_U0
    /// without a DVL) when the daemon began commanding the propeller (a current then shows
    /// within the model's time constant, `m_u / (2 |X_u|u|| u)`, 6 s on REMUS); `None` before.
    pub fn water_speed(&self, t: f64) -> Option<f64> {
        self.dive_model.map(|m| self.advance(m, t).u)
    }

    /// [`Self::water_speed`] when its model was started from a measured speed (a DVL's);
    /// `None` when it was started from DH_U0, which says nothing of a vehicle still getting
    /// up to speed: the speed gate's.
    pub fn measured_water_speed(&self, t: f64) -> Option<f64> {
        if self.dive_measured {
            self.water_speed(t)
        } else {
            None
        }
    }

    /// The surge model moved on to `t` (never backwards) under its thrust.
    fn advance(&self, m: SpeedModel, t: f64) -> SpeedModel {
        let span = (t - m.t).clamp(0.0, 60.0);
        let n = (span / SPEED_MODEL_STEP).ceil().max(1.0);
        let h = span / n;
        let (mass, drag) = (self.cfg.surge_mass, self.cfg.surge_drag);
        let mut u = m.u;
        for _ in 0..n as usize {
            u += h * (m.thrust + drag * u * u.abs()) / mass;
        }
        SpeedModel {
            t: m.t.max(t),
            u: if u.is_finite() { u } else { 0.0 },
            ..m
        }
    }

    /// A velocity over ground in NED (m/s), e.g. LOCAL_POSITION_NED from a DVL-aided EKF. Its
    /// down component also feeds the depth filter as a depth-rate measurement.
    pub fn on_velocity_ned(&mut self, t: f64, v: [f64; 3]) -> SampleOutcome {
        if !t.is_finite() || v.iter().any(|x| !x.is_finite()) {
            return SampleOutcome::Ignored;
        }
        self.velocity_ned = Some((t, v));
        if let (Some(m), Some((_, a))) = (self.speed_model, self.attitude) {
            // The model goes on from the measured speed should the measurement stop.
            let [u, _, _] = ned_to_body(v, a);
            self.speed_model = Some(SpeedModel {
                u,
                ..self.advance(m, t)
            });
        }
        if self.cfg.velocity_noise > 0.0 {
            self.depth.update_rate(t, v[2], self.cfg.velocity_noise);
        }
        SampleOutcome::Accepted
    }

    /// A downward range (m, along the beam) measured at vehicle time `t`: a seafloor depth
    /// from the depth and attitude at `t` ([`seafloor`]). Ignored before the state exists.
    pub fn on_range(&mut self, t: f64, range: f64) -> RangeOutcome {
        let Some(s) = self.state(t) else {
            return RangeOutcome::Ignored;
        };
        let a = s.attitude;
        self.seafloor.on_range(t, range, s.z, a.pitch, a.roll)
    }

    pub fn seafloor(&self) -> &Seafloor {
        &self.seafloor
    }

    /// Forget the seafloor (engaging anew: what was seen before is no evidence now).
    pub fn forget_seafloor(&mut self) {
        self.seafloor.reset();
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
        // ż = −u sθ + v cθ sφ + w cθ cφ (docs/control-law.md, "The kinematics of the depth rate"), solved for w, with
        // u from the surge model (u0 without one) and v = 0.
        let u = self
            .speed_model
            .map_or(self.cfg.u0, |m| self.advance(m, now).u);
        let (st, ct) = att.pitch.sin_cos();
        let c = ct * att.roll.cos();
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
    fn the_autopilots_zero_wins_over_the_own_and_a_parameter_over_both() {
        let mut e = est();
        for i in 0..SURFACE_SAMPLES {
            e.on_pressure(i as f64 * 0.02, 1013.25);
        }
        assert_eq!(e.zero_source(), Some(ZeroSource::Calibrated));
        let g = 1.024;
        let p = 1013.25 + 5.0 * PA_PER_M_FRESH * g / 100.0;
        e.on_attitude(1.0, Attitude::default());
        for i in 0..50 {
            e.on_pressure(1.0 + i as f64 * 0.02, p);
        }
        // The autopilot zeroed 10 cm lower: the depth moves 10 cm at once, not as motion.
        let lower = 1013.25 + 0.1 * PA_PER_M_FRESH * g / 100.0;
        e.set_autopilot_zero(Some(lower), Some(g));
        assert_eq!(e.zero_source(), Some(ZeroSource::Autopilot));
        assert!((e.spec_grav() - g).abs() < 1e-12);
        let s = e.state(2.0).unwrap();
        assert!((s.z - 4.9).abs() < 1e-6 && s.z_dot.abs() < 1e-6, "{s:?}");
        e.on_pressure(2.0, p);
        assert_eq!(e.glitches(), 0);
        // DH_SURF_PRESS wins; set back to 0, the autopilot's again.
        let mut cfg = EstimatorConfig::from_params(&ParamStore::daemon());
        cfg.surface_hpa = Some(1013.25);
        e.set_config(cfg);
        assert_eq!(e.zero_source(), Some(ZeroSource::Parameter));
        assert!((e.state(2.0).unwrap().z - 5.0).abs() < 1e-6);
        cfg.surface_hpa = None;
        e.set_config(cfg);
        assert!((e.state(2.0).unwrap().z - 4.9).abs() < 1e-6);
        // Forgotten (another autopilot), the own calibration again, with DH_SPEC_GRAV.
        e.set_autopilot_zero(None, None);
        assert_eq!(e.zero_source(), Some(ZeroSource::Calibrated));
        assert_eq!(e.spec_grav(), cfg.spec_grav);
    }

    #[test]
    fn the_depth_is_aligned_to_the_autopilots_own_while_level() {
        let mut e = est();
        e.set_autopilot_zero(Some(1013.25), None);
        let p = |z: f64| 1013.25 + z * PA_PER_M_FRESH * 1.0307 / 100.0;
        e.on_attitude(0.0, Attitude::default());
        // The autopilot's estimate reads 6 cm shallower than its barometer.
        for i in 0..3000 {
            let t = i as f64 * 0.02;
            e.on_pressure(t, p(5.0));
            if i % 10 == 0 {
                e.on_autopilot_depth(t, 4.94);
            }
        }
        let (offset, n) = e.alignment();
        assert!(
            (offset + 0.06).abs() < 1e-3 && n == 300,
            "{offset} after {n}"
        );
        assert!((e.state(60.0).unwrap().z - 4.94).abs() < 1e-3);
        assert_eq!(e.glitches(), 0);
        // Not while diving (its estimate lags), and not with another zero.
        let before = e.alignment();
        let mut d = est();
        d.set_autopilot_zero(Some(1013.25), None);
        for i in 0..200 {
            let t = i as f64 * 0.02;
            d.on_pressure(t, p(5.0 + 0.3 * t));
        }
        assert_eq!(d.on_autopilot_depth(3.98, 6.0), SampleOutcome::Ignored);
        let mut cfg = EstimatorConfig::from_params(&ParamStore::daemon());
        cfg.surface_hpa = Some(1013.25);
        e.set_config(cfg);
        assert_eq!(e.alignment(), (0.0, 0));
        assert_eq!(e.on_autopilot_depth(60.0, 3.0), SampleOutcome::Ignored);
        cfg.surface_hpa = None;
        e.set_config(cfg);
        assert_eq!(e.alignment(), before);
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
        // A depth sample is DH_EST_DELAY older than its stamp.
        let delay = e.cfg.depth_delay;
        assert!((a.depth - 1.0 - delay).abs() < 1e-12 && (a.attitude - 0.5).abs() < 1e-12);
    }

    #[test]
    fn a_delayed_depth_is_predicted_to_the_present() {
        // Diving at 0.2 m/s; each sample is 60 ms old when stamped (ArduSub's barometer).
        let mut p = ParamStore::daemon();
        p.set(key::DH_EST_DELAY, 0.06).unwrap();
        let mut e = Estimator::new(EstimatorConfig::from_params(&p));
        e.on_attitude(0.0, Attitude::default());
        for i in 0..1000 {
            let t = i as f64 * 0.02;
            e.on_depth(t, 2.0 + 0.2 * (t - 0.06));
        }
        let z = e.state(19.98).unwrap().z;
        assert!((z - (2.0 + 0.2 * 19.98)).abs() < 1e-3, "z = {z}");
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
    fn without_a_dvl_the_speed_follows_the_commanded_thrust_from_rest() {
        let mut e = est();
        e.on_depth(0.0, 0.1);
        e.on_attitude(0.0, Attitude::default());
        // Nothing commanded yet: the nominal speed, as before.
        let s0 = e.state(0.0).unwrap();
        assert!((s0.u - 1.54).abs() < 1e-6, "{s0:?}");
        e.on_thrust(0.0, 0.0);
        assert_eq!(e.state(0.0).unwrap().u, 0.0, "at rest");
        // REMUS's cruise thrust: 1.62 * 1.54^2 = 3.84 N; the speed climbs to 1.54 m/s.
        e.on_thrust(0.0, 3.84);
        let s = e.state(5.0).unwrap();
        assert!(s.u > 0.2 && s.u < 1.2 && !s.speed_measured, "u = {}", s.u);
        let s = e.state(120.0).unwrap();
        assert!((s.u - 1.54).abs() < 0.01, "u = {}", s.u);
        // A DVL wins; the model goes on from its reading once it stops.
        e.on_attitude(120.0, Attitude::default());
        e.on_velocity_ned(120.0, [1.2, 0.0, 0.0]);
        assert!(e.state(120.0).unwrap().speed_measured);
        let s = e.state(121.5).unwrap();
        assert!(!s.speed_measured && s.u > 1.2 && s.u < 1.3, "u = {}", s.u);
        // Thrust off: it slows down.
        e.on_thrust(121.5, 0.0);
        assert!(e.state(180.0).unwrap().u < 0.6);
    }

    /// The law's water speed starts from the DVL's surge when the daemon starts commanding,
    /// not from rest; from there it is the thrust against the drag (a head current: the
    /// thrust of 1.84 m/s while the DVL says 1.54), and it re-starts from the DVL when the
    /// daemon commands thrust again after commanding none for a while (disengaged).
    #[test]
    fn the_water_speed_starts_from_the_measured_speed_and_follows_the_thrust() {
        let mut e = est();
        e.on_depth(0.0, 10.0);
        e.on_attitude(0.0, Attitude::default());
        assert_eq!(e.water_speed(0.0), None, "nothing commanded yet");
        e.on_velocity_ned(0.0, [1.54, 0.0, 0.0]);
        let thrust = 1.62 * 1.84 * 1.84; // -X_u|u| u^2 at 1.84 m/s through the water
        e.on_thrust(0.0, thrust);
        assert!((e.water_speed(0.0).unwrap() - 1.54).abs() < 1e-9);
        assert!((e.water_speed(120.0).unwrap() - 1.84).abs() < 0.01);
        // In the hold, a DVL reading and a 50 Hz tick of no thrust (the surge loop over speed)
        // do not re-start it: it keeps the current it has seen.
        e.on_attitude(110.0, Attitude::default());
        e.on_velocity_ned(110.0, [1.54, 0.0, 0.0]);
        e.on_thrust(110.0, 0.0);
        e.on_thrust(110.02, thrust);
        assert!((e.water_speed(110.1).unwrap() - 1.84).abs() < 0.01);
        // Disengaged: no thrust commanded; engaged again, it starts from the DVL once more.
        e.on_thrust(120.0, 0.0);
        e.on_attitude(200.0, Attitude::default());
        e.on_velocity_ned(200.0, [1.0, 0.0, 0.0]);
        e.on_thrust(200.0, thrust);
        assert!((e.water_speed(200.0).unwrap() - 1.0).abs() < 1e-9);
        // Without a DVL it starts at DH_U0, not at rest.
        let mut e = est();
        e.on_depth(0.0, 10.0);
        e.on_attitude(0.0, Attitude::default());
        e.on_thrust(0.0, 1.62 * 1.54 * 1.54);
        assert!((e.water_speed(0.0).unwrap() - 1.54).abs() < 1e-6);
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
