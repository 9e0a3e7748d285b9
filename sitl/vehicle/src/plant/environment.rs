//! What the world does to the vehicle besides its actuators: extra buoyancy, a constant current,
//! an external moment, white-noise moments, and the paper's random pitch disturbance
//! (`offset − uniform·rand()`, Li & Lee 2005 §4.2, drawn by the caller at each control step).
//! All randomness comes from seeded `Rng`s. Owns no dynamics.

use crate::rng::Rng;
use nalgebra::Vector3;

/// Conditions held constant over one `Plant::step`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Environment {
    /// Buoyancy added to the model's B (N); with the default neutral model this is B − W.
    /// Positive floats the vehicle (Prestero's measured hull: about +7 N).
    pub buoyancy_offset_n: f64,
    /// Constant water current in NED (m/s). Hydrodynamic terms see ν_r = ν − ν_c, rigid-body
    /// terms see ν (Fossen's convention).
    pub current_ned_m_s: Vector3<f64>,
    /// External moment on the hull in body axes [K, M, N] (N m): e.g. the pitch disturbance of
    /// a `Disturbance` in the middle component.
    pub external_moment_nm: Vector3<f64>,
    /// Standard deviation of white-noise moments [K, M, N] (N m) that the plant draws from its
    /// own seeded generator, one sample per `PlantConfig::moment_noise_interval_s`, held (a
    /// physics step that spans several intervals applies the mean of their samples).
    pub moment_noise_std_nm: Vector3<f64>,
}

impl Environment {
    /// Still water, neutral buoyancy, no disturbance.
    pub fn calm() -> Self {
        Self::default()
    }

    /// The same environment with an external pitch moment (N m).
    pub fn with_pitch_moment(mut self, pitch_moment_nm: f64) -> Self {
        self.external_moment_nm.y = pitch_moment_nm;
        self
    }

    pub(crate) fn problem(&self) -> Option<&'static str> {
        let finite = self.buoyancy_offset_n.is_finite()
            && self.current_ned_m_s.iter().all(|v| v.is_finite())
            && self.external_moment_nm.iter().all(|v| v.is_finite());
        if !finite {
            return Some("environment values must be finite");
        }
        if !self
            .moment_noise_std_nm
            .iter()
            .all(|v| v.is_finite() && *v >= 0.0)
        {
            return Some("moment noise standard deviations must be 0 or positive");
        }
        None
    }
}

/// The paper's pitch disturbance d = offset − uniform·rand(), rand() uniform on [0, 1)
/// (Li & Lee 2005: Δ = 3 − 4·rand()), from a seeded generator.
#[derive(Debug, Clone)]
pub struct Disturbance {
    pub offset_nm: f64,
    pub uniform_nm: f64,
    rng: Rng,
}

impl Disturbance {
    pub fn new(offset_nm: f64, uniform_nm: f64, seed: u64) -> Self {
        Self {
            offset_nm,
            uniform_nm,
            rng: Rng::stream(seed, STREAM_DISTURBANCE),
        }
    }

    /// Li & Lee's Δ = 3 − 4·rand() N m.
    pub fn paper(seed: u64) -> Self {
        Self::new(3.0, 4.0, seed)
    }

    /// The next value (N m): one draw per call.
    pub fn sample(&mut self) -> f64 {
        self.offset_nm - self.uniform_nm * self.rng.uniform()
    }
}

/// Stream numbers of the plant's generators (sensors use their own, see `sensors.rs`).
pub(crate) const STREAM_DISTURBANCE: u64 = 1;
pub(crate) const STREAM_MOMENT_NOISE: u64 = 2;

/// White-noise moments: a Gaussian sample per axis every `interval_s` of plant time, held.
#[derive(Debug, Clone)]
pub(crate) struct MomentNoise {
    rng: Rng,
    interval_s: f64,
    next_draw_s: f64,
    unit_sample: Vector3<f64>,
}

impl MomentNoise {
    pub fn new(seed: u64, interval_s: f64) -> Self {
        Self {
            rng: Rng::stream(seed, STREAM_MOMENT_NOISE),
            interval_s,
            next_draw_s: 0.0,
            unit_sample: Vector3::zeros(),
        }
    }

    /// The moment (N m) to apply over the physics step [t, t + h), for standard deviations
    /// `std`. Every interval that starts within the step gets its own draw, and the step
    /// applies their mean: the same impulse, and the same low-frequency power σ²·interval,
    /// however many intervals one step spans. A step that starts none keeps the last value.
    /// With every deviation 0 nothing is drawn.
    pub fn moment(&mut self, t: f64, h: f64, std: &Vector3<f64>) -> Vector3<f64> {
        // Step and draw times are sums of different increments: a draw that falls on the
        // step's end within rounding belongs to the next step.
        let end = t + h - 1e-9 * self.interval_s;
        if *std == Vector3::zeros() {
            // No noise: the draws' times pass without drawing (the stream advances only while
            // the noise is on).
            while self.next_draw_s < end || self.next_draw_s <= t {
                self.next_draw_s += self.interval_s;
            }
            self.unit_sample = Vector3::zeros();
            return Vector3::zeros();
        }
        let (mut sum, mut draws) = (Vector3::zeros(), 0u32);
        while self.next_draw_s < end || self.next_draw_s <= t {
            sum += Vector3::new(
                self.rng.gaussian(),
                self.rng.gaussian(),
                self.rng.gaussian(),
            );
            draws += 1;
            self.next_draw_s += self.interval_s;
        }
        if draws > 0 {
            self.unit_sample = sum / f64::from(draws);
        }
        self.unit_sample.component_mul(std)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_disturbance_is_bounded_and_seeded() {
        let mut a = Disturbance::paper(9);
        let mut b = Disturbance::paper(9);
        let mut mean = 0.0;
        for _ in 0..10_000 {
            let d = a.sample();
            assert_eq!(d, b.sample());
            assert!(d > -1.0 && d <= 3.0);
            mean += d / 10_000.0;
        }
        assert!((mean - 1.0).abs() < 0.05);
    }

    #[test]
    fn no_noise_draws_nothing_and_noise_resumes_on_time() {
        let mut noise = MomentNoise::new(3, 0.1);
        let (off, on) = (Vector3::zeros(), Vector3::new(1.0, 1.0, 1.0));
        assert_eq!(noise.moment(0.0, 0.25, &off), Vector3::zeros());
        // The draw of the interval starting at 0.3 s is the stream's first.
        let resumed = noise.moment(0.25, 0.1, &on);
        let mut fresh = MomentNoise::new(3, 0.1);
        assert_eq!(resumed, fresh.moment(0.0, 0.05, &on));
        assert_eq!(
            noise.moment(0.35, 0.02, &on),
            resumed,
            "held until the next interval"
        );
    }

    #[test]
    fn moment_noise_holds_between_draws() {
        let mut noise = MomentNoise::new(3, 0.1);
        let std = Vector3::new(1.0, 2.0, 0.0);
        let first = noise.moment(0.0, 0.05, &std);
        assert_eq!(noise.moment(0.05, 0.05, &std), first);
        assert_ne!(noise.moment(0.1, 0.05, &std), first);
        assert_eq!(first.z, 0.0);
    }

    #[test]
    fn a_step_longer_than_the_interval_applies_the_mean_of_its_draws() {
        // One 20 ms step over two 10 ms intervals applies the mean of the two draws that two
        // 10 ms steps apply one after the other.
        let std = Vector3::new(1.0, 1.0, 1.0);
        let mut fine = MomentNoise::new(5, 0.01);
        let mut coarse = MomentNoise::new(5, 0.01);
        for k in 0..50 {
            let t = 0.02 * f64::from(k);
            let a = fine.moment(t, 0.01, &std);
            let b = fine.moment(t + 0.01, 0.01, &std);
            let mean = coarse.moment(t, 0.02, &std);
            assert!((mean - (a + b) / 2.0).norm() < 1e-15, "step {k}");
        }
    }
}
