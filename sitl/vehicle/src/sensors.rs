//! The vehicle's sensors, sampled from the plant's true state: water pressure (hPa), attitude
//! (Euler angles), gyro (body rates), a DVL (velocity over ground, body or NED axes), an
//! accelerometer (specific force, body axes) and, when configured, a downward rangefinder
//! (slant range to the seafloor of a [`Bathymetry`], sampled at its own rate, with outliers).
//! Each has Gaussian noise, an optional delay (a
//! ring buffer in seconds of vehicle time) and optional dropout (a probability per sample or
//! time intervals). Every sensor draws from its own seeded stream, so the same seed gives the
//! same readings bit for bit and switching one sensor's noise leaves the others' draws alone.
//! Owns no plant dynamics and no clock: the caller passes the time of each sample.

use crate::bathymetry::Bathymetry;
use crate::plant::{Euler, Model, PlantState};
use crate::rng::Rng;
use nalgebra::Vector3;
use std::collections::VecDeque;
use std::f64::consts::{FRAC_PI_2, PI, TAU};

/// Standard gravity (m/s²) used to turn a water column into pressure.
pub const STANDARD_GRAVITY: f64 = 9.80665;

/// When a sensor's samples are lost.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum Dropout {
    #[default]
    Never,
    /// Each sample is lost with this probability (0…1).
    Probability(f64),
    /// Samples measured inside any of these [start, end) windows (s) are lost.
    Intervals(Vec<(f64, f64)>),
}

/// Delay and dropout of one sensor.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Timing {
    /// Age (s) of the sample a reading shows; 0 for none.
    pub delay_s: f64,
    pub dropout: Dropout,
}

/// Age of a water-pressure reading by default (s): ArduSub's SCALED_PRESSURE2 lags its
/// physics by this much (measured on its SITL, README "Beside a real ArduSub"); the daemon's
/// DH_EST_DELAY default is the same.
pub const PRESSURE_DELAY_S: f64 = 0.06;

/// Water-pressure sensor at the body origin.
#[derive(Debug, Clone, PartialEq)]
pub struct PressureConfig {
    /// Air pressure at the surface (hPa).
    pub surface_hpa: f64,
    /// Water density (kg/m³).
    pub rho: f64,
    /// Gravity (m/s²).
    pub g: f64,
    /// Standard deviation of the noise, as metres of water.
    pub noise_std_m: f64,
    /// Correlation time of the noise (s): a first-order Gauss–Markov process, each sample
    /// keeping exp(−Δt/τ) of the last one's noise (ArduPilot's barometer averages its
    /// readings, so its noise is not white); 0 for white noise.
    pub noise_tau_s: f64,
    /// Resolution (quantisation step), as metres of water; 0 for none.
    pub resolution_m: f64,
    pub timing: Timing,
}

/// A sensor of a 3-vector (or of three angles) with white Gaussian noise and a constant bias.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct VectorSensorConfig {
    /// Standard deviation of the noise per component (sensor units).
    pub noise_std: f64,
    /// Constant bias per component (sensor units).
    pub bias: Vector3<f64>,
    pub timing: Timing,
}

/// Axes in which the DVL reports velocity over ground.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DvlFrame {
    /// [u v w], body axes.
    #[default]
    Body,
    /// [north east down].
    Ned,
}

/// A downward rangefinder (an echo sounder or altimeter) at the body origin, its beam along
/// the body z axis.
#[derive(Debug, Clone, PartialEq)]
pub struct RangefinderConfig {
    /// Longest range it measures (m); beyond it a reading is out of range.
    pub max_m: f64,
    /// Shortest range it measures (m); below it a reading is out of range.
    pub min_m: f64,
    /// Standard deviation of the range noise (m).
    pub noise_m: f64,
    /// Age of a reading (s).
    pub latency_s: f64,
    /// Sample rate (Hz); a reading is held between samples.
    pub rate_hz: f64,
    /// Probability that a sample is lost (no reading at all).
    pub dropout: f64,
    /// Probability that a sample is a spurious echo: the true range plus a uniform draw in
    /// ±`outlier_m` (a multipath echo reads long, fish or bubbles read short), clamped into
    /// [`min_m`, `max_m`] so that it looks like a good reading.
    pub outlier_rate: f64,
    /// Spread of an outlier (m).
    pub outlier_m: f64,
}

impl Default for RangefinderConfig {
    /// 0.3–30 m, 2 cm noise, 10 Hz, no latency, no dropout, no outliers (5 m when enabled).
    fn default() -> Self {
        Self {
            max_m: 30.0,
            min_m: 0.3,
            noise_m: 0.02,
            latency_s: 0.0,
            rate_hz: 10.0,
            dropout: 0.0,
            outlier_rate: 0.0,
            outlier_m: 5.0,
        }
    }
}

/// What a rangefinder reading means, as ArduPilot's `RangeFinder::Status` classes it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RangeStatus {
    /// Within [min, max].
    Good,
    /// Below the shortest range.
    OutOfRangeLow,
    /// Beyond the longest range.
    OutOfRangeHigh,
}

/// One rangefinder sample that returned a distance (possibly out of range).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RangeSample {
    /// The distance the sensor measured (m).
    pub distance_m: f64,
    pub status: RangeStatus,
}

impl RangefinderConfig {
    /// A measured `distance_m` with its status against [`Self::min_m`], [`Self::max_m`].
    pub fn classify(&self, distance_m: f64) -> RangeSample {
        let status = if distance_m > self.max_m {
            RangeStatus::OutOfRangeHigh
        } else if distance_m < self.min_m {
            RangeStatus::OutOfRangeLow
        } else {
            RangeStatus::Good
        };
        RangeSample { distance_m, status }
    }

    fn check(&self) -> Result<(), SensorError> {
        let fail = |rule| {
            Err(SensorError::Config {
                sensor: "rangefinder",
                rule,
            })
        };
        let non_negative = |v: f64| v.is_finite() && v >= 0.0;
        let probability = |v: f64| (0.0..=1.0).contains(&v);
        if !(non_negative(self.min_m) && self.max_m.is_finite() && self.max_m > self.min_m) {
            return fail("min_m must be 0 or more and max_m above it");
        }
        if !(non_negative(self.noise_m) && non_negative(self.outlier_m)) {
            return fail("noise_m and outlier_m must be 0 or positive");
        }
        if !non_negative(self.latency_s) {
            return fail("latency_s must be 0 or a positive number of seconds");
        }
        if !(self.rate_hz.is_finite() && self.rate_hz > 0.0 && self.rate_hz <= 1000.0) {
            return fail("rate_hz must be a positive number up to 1000 Hz");
        }
        if !(probability(self.dropout) && probability(self.outlier_rate)) {
            return fail("dropout and outlier_rate must be probabilities in 0…1");
        }
        Ok(())
    }
}

/// The smallest cos θ cos φ (the beam's tilt from the vertical) at which the rangefinder
/// still sees the seafloor: beyond about 84° of tilt it returns nothing.
pub const RANGE_MIN_COS_TILT: f64 = 0.1;

/// The true slant range (m) along the body z axis from `state` to the seafloor of
/// `bathymetry`: (seafloor depth − vehicle depth) / (cos θ cos φ), the seafloor taken as flat
/// at its depth under the vehicle (a slope under a tilted beam is not traced). `None` when the
/// beam points within [`RANGE_MIN_COS_TILT`] of the horizontal or up, or the vehicle is at or
/// below the seafloor.
pub fn true_range(state: &PlantState, bathymetry: &Bathymetry) -> Option<f64> {
    let p = state.position_ned;
    let altitude = bathymetry.depth_at(p.x, p.y) - p.z;
    let e = state.euler();
    let cos_tilt = e.pitch.cos() * e.roll.cos();
    (cos_tilt > RANGE_MIN_COS_TILT && altitude > 0.0).then(|| altitude / cos_tilt)
}

/// Every sensor's configuration and the seed of their noise.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorConfig {
    pub seed: u64,
    pub pressure: PressureConfig,
    /// Attitude (rad): roll, pitch, yaw.
    pub attitude: VectorSensorConfig,
    /// Gyro (rad/s): p, q, r.
    pub gyro: VectorSensorConfig,
    /// DVL (m/s).
    pub dvl: VectorSensorConfig,
    pub dvl_frame: DvlFrame,
    /// Accelerometer (m/s²), specific force at the body origin.
    pub accel: VectorSensorConfig,
    /// The downward rangefinder, if one is fitted.
    pub rangefinder: Option<RangefinderConfig>,
}

impl Default for SensorConfig {
    /// Pressure: 1013.25 hPa at the surface, ρ = 1030, 2 cm noise, 2 mm resolution, 60 ms
    /// old (what ArduSub's barometer pipeline adds, measured on its SITL); attitude 0.1°
    /// noise; gyro 0.005 rad/s; DVL 0.01 m/s in body axes; accelerometer 0.02 m/s²; no other
    /// delays, no dropouts; seed 0.
    fn default() -> Self {
        let vector = |noise_std: f64| VectorSensorConfig {
            noise_std,
            ..VectorSensorConfig::default()
        };
        Self {
            seed: 0,
            pressure: PressureConfig {
                surface_hpa: 1013.25,
                rho: 1030.0,
                g: STANDARD_GRAVITY,
                noise_std_m: 0.02,
                noise_tau_s: 0.0,
                resolution_m: 0.002,
                timing: Timing {
                    delay_s: PRESSURE_DELAY_S,
                    ..Timing::default()
                },
            },
            attitude: vector(0.1f64.to_radians()),
            gyro: vector(0.005),
            dvl: vector(0.01),
            dvl_frame: DvlFrame::Body,
            accel: vector(0.02),
            rangefinder: None,
        }
    }
}

impl SensorConfig {
    /// The defaults with the water density of `model`.
    pub fn for_model(model: &Model) -> Self {
        let mut config = Self::default();
        config.pressure.rho = model.rho();
        config
    }

    /// What a real ArduSub SITL shows its companion (measured at rest by
    /// `tests/python/test_ardusub_telemetry.py`, README "Beside a real ArduSub"): the water
    /// pressure with 1.15 cm of noise (ArduPilot's ±2 cm uniform, SIM_BAR2_RND 0.02), 80 % of
    /// it still in the next sample 20 ms later (a correlation time of 0.09 s) and no
    /// quantisation to speak of, 60 ms old; the attitude of its EKF with 0.01° of noise and
    /// its rates with 0.004°/s; the velocity of LOCAL_POSITION_NED with 0.23 cm/s (its EKF
    /// on SITL's GPS). The rest as [`Self::for_model`]. `serve` starts with these.
    pub fn ardusub(model: &Model) -> Self {
        let mut config = Self::for_model(model);
        config.pressure.noise_std_m = 0.0115;
        config.pressure.noise_tau_s = 0.09;
        config.pressure.resolution_m = 0.0;
        config.attitude.noise_std = 0.01f64.to_radians();
        config.gyro.noise_std = 0.004f64.to_radians();
        config.dvl.noise_std = 0.0023;
        config
    }

    /// Every sensor exact: no noise, bias, resolution, delay or dropout (a rangefinder, if
    /// fitted later, has the defaults of [`RangefinderConfig`]).
    pub fn ideal(model: &Model) -> Self {
        let mut config = Self::for_model(model);
        config.pressure.noise_std_m = 0.0;
        config.pressure.resolution_m = 0.0;
        config.pressure.timing = Timing::default();
        for sensor in [
            &mut config.attitude,
            &mut config.gyro,
            &mut config.dvl,
            &mut config.accel,
        ] {
            *sensor = VectorSensorConfig::default();
        }
        config
    }
}

/// Why a sensor configuration is unusable.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SensorError {
    #[error("sensor {sensor}: {rule}")]
    Config {
        sensor: &'static str,
        rule: &'static str,
    },
    #[error("sample time {0} s must be finite")]
    BadTime(f64),
}

fn check_timing(sensor: &'static str, timing: &Timing) -> Result<(), SensorError> {
    let fail = |rule| Err(SensorError::Config { sensor, rule });
    if !(timing.delay_s.is_finite() && timing.delay_s >= 0.0) {
        return fail("delay must be 0 or a positive number of seconds");
    }
    match &timing.dropout {
        Dropout::Never => Ok(()),
        Dropout::Probability(p) if (0.0..=1.0).contains(p) => Ok(()),
        Dropout::Probability(_) => fail("dropout probability must be within 0…1"),
        Dropout::Intervals(windows) => {
            if windows
                .iter()
                .all(|(a, b)| a.is_finite() && b.is_finite() && a <= b)
            {
                Ok(())
            } else {
                fail("dropout intervals must be finite with start ≤ end")
            }
        }
    }
}

fn check_vector(sensor: &'static str, config: &VectorSensorConfig) -> Result<(), SensorError> {
    if !(config.noise_std.is_finite() && config.noise_std >= 0.0) {
        return Err(SensorError::Config {
            sensor,
            rule: "noise standard deviation must be 0 or positive",
        });
    }
    if !config.bias.iter().all(|b| b.is_finite()) {
        return Err(SensorError::Config {
            sensor,
            rule: "bias must be finite",
        });
    }
    check_timing(sensor, &config.timing)
}

/// Samples measured at a time, released once they are `delay_s` old; lost samples are `None`.
#[derive(Debug, Clone)]
struct DelayLine<T: Copy> {
    delay_s: f64,
    samples: VecDeque<(f64, Option<T>)>,
}

impl<T: Copy> DelayLine<T> {
    fn new(delay_s: f64) -> Self {
        Self {
            delay_s,
            samples: VecDeque::new(),
        }
    }

    /// Record `sample` measured at `t` and return what the sensor shows at `t`: the newest
    /// sample at least `delay_s` old (`None` while there is none yet, or when it was lost).
    fn push(&mut self, t: f64, sample: Option<T>) -> Option<T> {
        if self.delay_s == 0.0 {
            return sample;
        }
        self.samples.push_back((t, sample));
        let due = t - self.delay_s;
        while self.samples.len() > 1 && self.samples[1].0 <= due {
            self.samples.pop_front();
        }
        match self.samples.front() {
            Some(&(measured, value)) if measured <= due => value,
            _ => None,
        }
    }
}

/// Noise, bias, delay and dropout of one sensor.
#[derive(Debug, Clone)]
struct Channel<T: Copy> {
    rng: Rng,
    dropout: Dropout,
    line: DelayLine<T>,
}

impl<T: Copy> Channel<T> {
    fn new(seed: u64, stream: u64, timing: &Timing) -> Self {
        Self {
            rng: Rng::stream(seed, stream),
            dropout: timing.dropout.clone(),
            line: DelayLine::new(timing.delay_s),
        }
    }

    /// Measure at `t` with `measure` (given this channel's generator) and return the reading.
    /// The dropout draw comes first and is made for every sample, so the noise stream does not
    /// depend on which samples were lost.
    fn sample(&mut self, t: f64, measure: impl FnOnce(&mut Rng) -> T) -> Option<T> {
        let lost = match &self.dropout {
            Dropout::Never => false,
            Dropout::Probability(p) => self.rng.chance(*p),
            Dropout::Intervals(windows) => windows.iter().any(|(a, b)| t >= *a && t < *b),
        };
        let value = measure(&mut self.rng);
        self.line.push(t, (!lost).then_some(value))
    }
}

/// One sampling of every sensor; `None` for a reading that is not available.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SensorReadings {
    /// Vehicle time of the sampling (s).
    pub time_s: f64,
    /// Absolute pressure (hPa).
    pub pressure_hpa: Option<f64>,
    pub attitude: Option<Euler>,
    /// Body rates p, q, r (rad/s).
    pub gyro_rad_s: Option<Vector3<f64>>,
    /// Velocity over ground (m/s) in `SensorConfig::dvl_frame` axes.
    pub velocity_m_s: Option<Vector3<f64>>,
    /// Specific force at the body origin, body axes (m/s²).
    pub specific_force_m_s2: Option<Vector3<f64>>,
    /// The rangefinder's slant range to the seafloor (m), only when it is a good reading
    /// (within its min…max); `None` without a rangefinder or seafloor, when lost, tilted too
    /// far or out of range. Sampled at the rangefinder's rate and held between samples.
    pub range_m: Option<f64>,
    /// The rangefinder's last sample as it measured it, out of range included (what
    /// ArduPilot's rangefinder backend holds and DISTANCE_SENSOR reports); `None` for no data.
    pub range: Option<RangeSample>,
}

impl SensorReadings {
    /// Set the rangefinder's sample (and `range_m` from it).
    pub fn set_range(&mut self, range: Option<RangeSample>) {
        self.range = range;
        self.range_m = range
            .filter(|r| r.status == RangeStatus::Good)
            .map(|r| r.distance_m);
    }
}

const STREAM_PRESSURE: u64 = 101;
const STREAM_ATTITUDE: u64 = 102;
const STREAM_GYRO: u64 = 103;
const STREAM_DVL: u64 = 104;
const STREAM_ACCEL: u64 = 105;
const STREAM_RANGE: u64 = 106;

/// The rangefinder's state: its channel (noise, dropout, latency), the seafloor it sees and
/// its sample clock.
#[derive(Debug, Clone)]
struct Rangefinder {
    config: RangefinderConfig,
    channel: Channel<Option<f64>>,
    next_s: f64,
    held: Option<RangeSample>,
}

/// The sensor suite.
#[derive(Debug, Clone)]
pub struct Sensors {
    config: SensorConfig,
    pressure: Channel<f64>,
    /// The pressure noise of the last sample (m) and its time, for correlated noise.
    pressure_noise: Option<(f64, f64)>,
    attitude: Channel<Euler>,
    gyro: Channel<Vector3<f64>>,
    dvl: Channel<Vector3<f64>>,
    accel: Channel<Vector3<f64>>,
    /// Whether the accelerometer is read (its channel has a stream of its own: leaving it
    /// out changes no other reading).
    accelerometer: bool,
    rangefinder: Option<Rangefinder>,
    /// The seafloor the rangefinder sees; `None`: no seafloor (no reading ever).
    bathymetry: Option<Bathymetry>,
}

fn noisy(rng: &mut Rng, truth: Vector3<f64>, config: &VectorSensorConfig) -> Vector3<f64> {
    let noise = Vector3::new(
        rng.normal(config.noise_std),
        rng.normal(config.noise_std),
        rng.normal(config.noise_std),
    );
    truth + config.bias + noise
}

/// `angle` wrapped to (−π, π].
fn wrap_angle(angle: f64) -> f64 {
    let wrapped = angle - TAU * ((angle + PI) / TAU).floor();
    if wrapped <= -PI {
        wrapped + TAU
    } else {
        wrapped
    }
}

impl Sensors {
    pub fn new(config: SensorConfig) -> Result<Self, SensorError> {
        let p = &config.pressure;
        let positive = |v: f64| v.is_finite() && v > 0.0;
        let non_negative = |v: f64| v.is_finite() && v >= 0.0;
        if !(positive(p.rho) && positive(p.g) && non_negative(p.surface_hpa)) {
            return Err(SensorError::Config {
                sensor: "pressure",
                rule: "rho and g must be positive and the surface pressure 0 or more",
            });
        }
        if !(non_negative(p.noise_std_m)
            && non_negative(p.noise_tau_s)
            && non_negative(p.resolution_m))
        {
            return Err(SensorError::Config {
                sensor: "pressure",
                rule: "noise, its correlation time and resolution must be 0 or positive",
            });
        }
        check_timing("pressure", &p.timing)?;
        check_vector("attitude", &config.attitude)?;
        check_vector("gyro", &config.gyro)?;
        check_vector("dvl", &config.dvl)?;
        check_vector("accel", &config.accel)?;
        if let Some(r) = &config.rangefinder {
            r.check()?;
        }
        let seed = config.seed;
        let rangefinder = config.rangefinder.as_ref().map(|r| {
            let timing = Timing {
                delay_s: r.latency_s,
                dropout: if r.dropout > 0.0 {
                    Dropout::Probability(r.dropout)
                } else {
                    Dropout::Never
                },
            };
            Rangefinder {
                config: r.clone(),
                channel: Channel::new(seed, STREAM_RANGE, &timing),
                next_s: 0.0,
                held: None,
            }
        });
        Ok(Self {
            pressure: Channel::new(seed, STREAM_PRESSURE, &p.timing),
            pressure_noise: None,
            attitude: Channel::new(seed, STREAM_ATTITUDE, &config.attitude.timing),
            gyro: Channel::new(seed, STREAM_GYRO, &config.gyro.timing),
            dvl: Channel::new(seed, STREAM_DVL, &config.dvl.timing),
            accel: Channel::new(seed, STREAM_ACCEL, &config.accel.timing),
            accelerometer: true,
            rangefinder,
            bathymetry: None,
            config,
        })
    }

    /// The same sensors over the seafloor `bathymetry` (`None`: none).
    pub fn with_bathymetry(mut self, bathymetry: Option<Bathymetry>) -> Self {
        self.set_bathymetry(bathymetry);
        self
    }

    /// Put the seafloor `bathymetry` under the rangefinder (`None`: none).
    pub fn set_bathymetry(&mut self, bathymetry: Option<Bathymetry>) {
        self.bathymetry = bathymetry;
    }

    /// The seafloor the rangefinder sees.
    pub fn bathymetry(&self) -> Option<&Bathymetry> {
        self.bathymetry.as_ref()
    }

    /// Read no accelerometer (`specific_force_m_s2` is `None`), for a plant that computes no
    /// accelerations.
    pub fn set_accelerometer(&mut self, on: bool) {
        self.accelerometer = on;
    }

    pub fn config(&self) -> &SensorConfig {
        &self.config
    }

    /// Absolute pressure (hPa) the sensor would show, noise-free, at depth `depth_m`.
    pub fn pressure_at_depth(&self, depth_m: f64) -> f64 {
        let p = &self.config.pressure;
        p.surface_hpa + p.rho * p.g * depth_m.max(0.0) / 100.0
    }

    /// Sample every sensor at vehicle time `t` (s) from the true `state`.
    pub fn sample(&mut self, t: f64, state: &PlantState) -> Result<SensorReadings, SensorError> {
        if !t.is_finite() {
            return Err(SensorError::BadTime(t));
        }
        let config = &self.config;
        let pressure_config = &config.pressure;
        let last_noise = &mut self.pressure_noise;
        let pressure_hpa = self.pressure.sample(t, |rng| {
            let fresh = rng.normal(pressure_config.noise_std_m);
            let noise = match *last_noise {
                Some((n, t0)) if pressure_config.noise_tau_s > 0.0 => {
                    let keep = (-(t - t0).max(0.0) / pressure_config.noise_tau_s).exp();
                    keep * n + (1.0 - keep * keep).sqrt() * fresh
                }
                _ => fresh,
            };
            *last_noise = Some((noise, t));
            let column = state.depth().max(0.0) + noise;
            let column = if pressure_config.resolution_m > 0.0 {
                (column / pressure_config.resolution_m).round() * pressure_config.resolution_m
            } else {
                column
            };
            pressure_config.surface_hpa + pressure_config.rho * pressure_config.g * column / 100.0
        });
        let attitude = self.attitude.sample(t, |rng| {
            let e = state.euler();
            let v = noisy(rng, Vector3::new(e.roll, e.pitch, e.yaw), &config.attitude);
            Euler::new(
                wrap_angle(v.x),
                v.y.clamp(-FRAC_PI_2, FRAC_PI_2),
                wrap_angle(v.z),
            )
        });
        let gyro_rad_s = self
            .gyro
            .sample(t, |rng| noisy(rng, state.rates_body(), &config.gyro));
        let velocity_truth = match config.dvl_frame {
            DvlFrame::Body => state.velocity_body(),
            DvlFrame::Ned => state.velocity_ned(),
        };
        let velocity_m_s = self
            .dvl
            .sample(t, |rng| noisy(rng, velocity_truth, &config.dvl));
        let specific_force_m_s2 = if self.accelerometer {
            self.accel.sample(t, |rng| {
                noisy(rng, state.specific_force_body, &config.accel)
            })
        } else {
            None
        };
        let mut readings = SensorReadings {
            time_s: t,
            pressure_hpa,
            attitude,
            gyro_rad_s,
            velocity_m_s,
            specific_force_m_s2,
            range_m: None,
            range: None,
        };
        if let Some(r) = &mut self.rangefinder {
            readings.set_range(r.sample(t, state, self.bathymetry.as_ref()));
        }
        Ok(readings)
    }
}

impl Rangefinder {
    /// The reading at `t`: a new sample when one is due (every 1/rate_hz), else the held one.
    /// Each sample draws the same numbers (dropout, noise, outlier chance, outlier offset)
    /// whatever it returns, so the stream does not depend on the geometry.
    fn sample(
        &mut self,
        t: f64,
        state: &PlantState,
        bathymetry: Option<&Bathymetry>,
    ) -> Option<RangeSample> {
        if t + 1e-9 < self.next_s {
            return self.held;
        }
        let period = 1.0 / self.config.rate_hz;
        while self.next_s <= t + 1e-9 {
            self.next_s += period;
        }
        let truth = bathymetry.and_then(|b| true_range(state, b));
        let c = &self.config;
        let measured = self.channel.sample(t, |rng| {
            let noise = rng.normal(c.noise_m);
            let outlier = rng.chance(c.outlier_rate);
            let offset = rng.uniform_range(-c.outlier_m, c.outlier_m);
            truth.map(|range| {
                if outlier {
                    (range + offset).clamp(c.min_m, c.max_m)
                } else {
                    (range + noise).max(0.0)
                }
            })
        });
        self.held = measured.flatten().map(|d| c.classify(d));
        self.held
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn delay_line_releases_samples_once_old_enough() {
        let mut line = DelayLine::new(0.1);
        let mut shown = Vec::new();
        for i in 0..30 {
            let t = f64::from(i) * 0.01;
            shown.push(line.push(t, Some(i)));
        }
        assert_eq!(shown[5], None);
        // At t = 0.20 the newest sample ≥ 0.1 s old is the one from t = 0.10.
        assert_eq!(shown[20], Some(10));
        assert!(line.samples.len() <= 12);
    }

    #[test]
    fn angles_wrap_into_the_half_open_circle() {
        assert!((wrap_angle(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-12);
        assert_eq!(wrap_angle(-PI), PI);
        assert!((wrap_angle(0.25) - 0.25).abs() < 1e-15);
    }
}
