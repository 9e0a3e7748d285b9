//! A constant-velocity Kalman filter on depth samples: gives z and ż at any vehicle time from
//! noisy, irregular depth measurements, and rejects one-off glitches with an innovation gate.
//!
//! The sensor's noise is measured, not assumed: the variance of one sample is estimated from
//! the innovations (E[ν²] = P_zz + R, so R ≈ mean(ν² − P_zz), an exponential mean over
//! [`NOISE_SAMPLES`] samples; a rejected sample counts with its innovation clipped to the
//! gate), and the filter and its gate use the larger of that estimate and the configured
//! `noise_m`. A sensor far noisier than configured (ArduPilot SITL's default ±0.2 m on its
//! water barometer against a 2 cm setting) then neither shakes ż nor floods the gate with
//! "glitches"; a quiet one is filtered as configured. Pure: no clock (times are passed in),
//! no I/O.

/// Tuning of the depth filter.
#[derive(Debug, Clone, Copy)]
pub struct DepthFilterConfig {
    /// Standard deviation of one depth sample (m).
    pub noise_m: f64,
    /// Standard deviation of the unmodelled vertical acceleration (m/s²).
    pub accel_noise: f64,
    /// A sample whose innovation exceeds this many standard deviations (and 0.25 m) is rejected.
    pub gate_sigma: f64,
    /// After rejecting every sample for this long (s) the filter accepts the new level (a
    /// real jump). Longer than a telemetry timeout: meanwhile the depth ages, so a daemon
    /// goes neutral (FAILSAFE) rather than steer on a level it cannot trust either way; a
    /// glitch shorter than this is never followed.
    pub max_reject_s: f64,
}

impl Default for DepthFilterConfig {
    fn default() -> Self {
        Self {
            noise_m: 0.02,
            accel_noise: 0.3,
            gate_sigma: 6.0,
            max_reject_s: 1.5,
        }
    }
}

/// What happened to one sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SampleOutcome {
    Accepted,
    /// Outside the innovation gate: treated as a glitch.
    Rejected,
    /// Older than the last accepted sample, or not finite.
    Ignored,
}

#[derive(Debug, Clone)]
pub struct DepthFilter {
    cfg: DepthFilterConfig,
    /// Time of the state (s), depth (m), depth rate (m/s), covariance.
    t: f64,
    z: f64,
    zdot: f64,
    p: [[f64; 2]; 2],
    /// Time of the last accepted depth sample (rate samples do not make depth fresh).
    t_depth: f64,
    initialised: bool,
    /// The consecutive rejections so far.
    rejecting_since: Option<RejectRun>,
    /// Measured variance of one depth sample (m²); kept across restarts.
    r_measured: f64,
}

/// The smallest innovation that may ever be rejected (m): normal noise never is.
const MIN_GATE_M: f64 = 0.25;

/// Rejected samples after which the filter restarts on the newest when they do not look
/// like a glitch: they scatter on both sides of the prediction, or they stay within twice the
/// gate of the last accepted depth (the prediction's rate ran away, not the depth). A glitch — every
/// rejected sample on one side, away from the last depth — waits for DH_EST_JUMP.
const SCATTERED_REJECTS: u32 = 10;

/// A run of consecutive rejections.
#[derive(Debug, Clone, Copy)]
struct RejectRun {
    /// Time of the first and the gate then.
    since: f64,
    gate: f64,
    /// The first one's side of the prediction (±1), whether another fell on the other side,
    /// whether any was away from the last accepted depth, and how many so far.
    side: f64,
    both_sides: bool,
    away: bool,
    count: u32,
}

/// A rate sample this far from the filter's time (s) is not fused.
pub const RATE_WINDOW: f64 = 0.25;

/// Samples over which the measured noise variance is averaged (exponentially).
pub const NOISE_SAMPLES: f64 = 250.0;

impl DepthFilter {
    pub fn new(cfg: DepthFilterConfig) -> Self {
        Self {
            cfg,
            t: 0.0,
            z: 0.0,
            zdot: 0.0,
            p: [[0.0; 2]; 2],
            t_depth: 0.0,
            initialised: false,
            rejecting_since: None,
            r_measured: 0.0,
        }
    }

    pub fn set_config(&mut self, cfg: DepthFilterConfig) {
        self.cfg = cfg;
    }

    pub fn reset(&mut self) {
        *self = Self::new(self.cfg);
    }

    /// The standard deviation of one depth sample the filter uses (m): the measured one, or
    /// the configured `noise_m` when that is larger.
    pub fn noise(&self) -> f64 {
        self.r().sqrt()
    }

    fn r(&self) -> f64 {
        self.cfg.noise_m.powi(2).max(self.r_measured).max(1e-8)
    }

    /// Move the state by `dz` (m) without counting it as motion: the depth's zero changed.
    pub fn shift(&mut self, dz: f64) {
        if self.initialised && dz.is_finite() {
            self.z += dz;
        }
    }

    pub fn is_initialised(&self) -> bool {
        self.initialised
    }

    /// Time of the last accepted depth sample.
    pub fn last_time(&self) -> Option<f64> {
        self.initialised.then_some(self.t_depth)
    }

    /// Depth and depth rate extrapolated to `t` (constant velocity).
    pub fn at(&self, t: f64) -> Option<(f64, f64)> {
        if !self.initialised {
            return None;
        }
        let dt = (t - self.t).max(0.0);
        Some((self.z + self.zdot * dt, self.zdot))
    }

    fn start(&mut self, t: f64, z: f64) {
        let r = self.r();
        self.t = t;
        self.t_depth = t;
        self.z = z;
        self.zdot = 0.0;
        self.p = [[r, 0.0], [0.0, 0.25]];
        self.initialised = true;
        self.rejecting_since = None;
    }

    /// Feed one measurement of the depth rate (m/s, e.g. a DVL's vertical velocity over ground)
    /// with standard deviation `noise` (m/s), taken at vehicle time `t`. It is fused at the
    /// filter's own time, which it does not move (the rate changes slowly; depth samples
    /// filed at their own, earlier times must still find the filter behind them); one more
    /// than [`RATE_WINDOW`] away from it, or before the first depth sample, is ignored.
    pub fn update_rate(&mut self, t: f64, zdot: f64, noise: f64) -> SampleOutcome {
        if !self.initialised || !t.is_finite() || !zdot.is_finite() {
            return SampleOutcome::Ignored;
        }
        if (t - self.t).abs() > RATE_WINDOW {
            return SampleOutcome::Ignored;
        }
        let r = noise.powi(2).max(1e-10);
        let [[p00, p01], [_, p11]] = self.p;
        let s = p11 + r;
        let innovation = zdot - self.zdot;
        let (k0, k1) = (p01 / s, p11 / s);
        self.z += k0 * innovation;
        self.zdot += k1 * innovation;
        self.p = [
            [p00 - k0 * p01, (1.0 - k1) * p01],
            [(1.0 - k1) * p01, (1.0 - k1) * p11],
        ];
        SampleOutcome::Accepted
    }

    fn predicted(&self, t: f64) -> (f64, [[f64; 2]; 2]) {
        let dt = t - self.t;
        let q = self.cfg.accel_noise.powi(2);
        let [[p00, p01], [_, p11]] = self.p;
        let pp00 = p00 + 2.0 * dt * p01 + dt * dt * p11 + q * dt.powi(4) / 4.0;
        let pp01 = p01 + dt * p11 + q * dt.powi(3) / 2.0;
        let pp11 = p11 + q * dt * dt;
        (self.z + self.zdot * dt, [[pp00, pp01], [pp01, pp11]])
    }

    /// Feed one depth sample taken at vehicle time `t`.
    pub fn update(&mut self, t: f64, z: f64) -> SampleOutcome {
        if !t.is_finite() || !z.is_finite() {
            return SampleOutcome::Ignored;
        }
        if !self.initialised {
            self.start(t, z);
            return SampleOutcome::Accepted;
        }
        if t < self.t {
            return SampleOutcome::Ignored;
        }
        // Predict to t.
        let (z_pred, [[pp00, pp01], [_, pp11]]) = self.predicted(t);
        // Gate.
        let r = self.r();
        let s = pp00 + r;
        let innovation = z - z_pred;
        // During a run of rejections the gate widens with the prediction's uncertainty up to
        // twice what it was at the run's start, no further: a far level must not get in bit
        // by bit as the prediction ages (one that persists is taken whole after DH_EST_JUMP).
        let widened = (self.cfg.gate_sigma * s.sqrt()).max(MIN_GATE_M);
        let gate = match self.rejecting_since {
            Some(run) => widened.min(2.0 * run.gate),
            None => widened,
        };
        let seen = innovation.abs().min(gate);
        let sample = (seen * seen - pp00).max(0.0);
        self.r_measured += (sample - self.r_measured) / NOISE_SAMPLES;
        if innovation.abs() > gate {
            let away = (z - self.z).abs() > 2.0 * gate;
            let run = self.rejecting_since.get_or_insert(RejectRun {
                since: t,
                gate,
                side: innovation.signum(),
                both_sides: false,
                away: false,
                count: 0,
            });
            run.count += 1;
            run.both_sides |= innovation.signum() != run.side;
            run.away |= away;
            let not_a_glitch = (run.both_sides || !run.away) && run.count >= SCATTERED_REJECTS;
            if not_a_glitch || t - run.since >= self.cfg.max_reject_s {
                self.start(t, z);
                return SampleOutcome::Accepted;
            }
            return SampleOutcome::Rejected;
        }
        self.rejecting_since = None;
        // Update.
        let k0 = pp00 / s;
        let k1 = pp01 / s;
        self.t = t;
        self.t_depth = t;
        self.z = z_pred + k0 * innovation;
        self.zdot += k1 * innovation;
        self.p = [
            [(1.0 - k0) * pp00, (1.0 - k0) * pp01],
            [(1.0 - k0) * pp01, pp11 - k1 * pp01],
        ];
        SampleOutcome::Accepted
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A deterministic pseudo-noise in [-1, 1] for tests.
    fn noise(i: u64) -> f64 {
        let x = i.wrapping_mul(0x9E37_79B9_7F4A_7C15).rotate_left(17) ^ 0xD1B5_4A32_D192_ED03;
        (x % 2_000_001) as f64 / 1_000_000.0 - 1.0
    }

    #[test]
    fn tracks_a_constant_dive_rate_through_noise() {
        let mut f = DepthFilter::new(DepthFilterConfig::default());
        let (rate, dt) = (0.4, 0.02);
        for i in 0..1500 {
            let t = i as f64 * dt;
            let z = 1.0 + rate * t + 0.03 * noise(i);
            assert_ne!(
                f.update(t, z),
                SampleOutcome::Rejected,
                "sample {i} rejected"
            );
        }
        let (z, zdot) = f.at(30.0).unwrap();
        assert!((z - (1.0 + rate * 30.0)).abs() < 0.02, "z = {z}");
        assert!((zdot - rate).abs() < 0.03, "zdot = {zdot}");
    }

    #[test]
    fn a_one_off_spike_is_rejected_and_a_real_jump_is_accepted() {
        let mut f = DepthFilter::new(DepthFilterConfig::default());
        for i in 0..200 {
            f.update(i as f64 * 0.02, 10.0);
        }
        assert_eq!(f.update(4.0, 60.0), SampleOutcome::Rejected);
        assert!((f.at(4.0).unwrap().0 - 10.0).abs() < 1e-6);
        f.update(4.02, 10.0);
        // A level that persists for DH_EST_JUMP (1.5 s) is real: taken whole then.
        let outcomes: Vec<_> = (0..=80)
            .map(|i| f.update(4.04 + i as f64 * 0.02, 20.0))
            .collect();
        let first = outcomes.iter().position(|o| *o == SampleOutcome::Accepted);
        assert!(
            first.is_some_and(|k| (74..=76).contains(&k)),
            "accepted at sample {first:?}"
        );
        let z = f.at(5.64).unwrap().0;
        assert!((z - 20.0).abs() < 0.01, "{z}");
    }

    #[test]
    fn a_rate_measurement_smooths_the_depth_and_does_not_make_it_fresh() {
        let cfg = DepthFilterConfig::default();
        let (mut plain, mut fused) = (DepthFilter::new(cfg), DepthFilter::new(cfg));
        let (rate, dt) = (0.2, 0.02);
        let (mut err_plain, mut err_fused) = (0.0, 0.0);
        for i in 0..3000 {
            let t = i as f64 * dt;
            let z = 2.0 + rate * t + 0.03 * noise(i);
            plain.update(t, z);
            fused.update(t, z);
            fused.update_rate(t, rate + 0.01 * noise(i + 7777), 0.01);
            if i > 500 {
                err_plain += (plain.at(t).unwrap().0 - (2.0 + rate * t)).powi(2);
                err_fused += (fused.at(t).unwrap().0 - (2.0 + rate * t)).powi(2);
            }
        }
        assert!(
            err_fused < 0.5 * err_plain,
            "fused {err_fused} plain {err_plain}"
        );
        let (_, zdot) = fused.at(60.0).unwrap();
        assert!((zdot - rate).abs() < 0.005, "zdot = {zdot}");
        // Rate samples do not make the depth fresh, nor move the filter's time: a depth
        // sample filed a little earlier than the last rate sample still counts.
        let last = fused.last_time().unwrap();
        assert_eq!(
            fused.update_rate(last + 0.1, rate, 0.01),
            SampleOutcome::Accepted
        );
        assert_eq!(fused.last_time(), Some(last));
        assert_eq!(
            fused.update(last + 0.05, 2.0 + rate * (last + 0.05)),
            SampleOutcome::Accepted
        );
        assert_eq!(
            fused.update_rate(last + 10.0, rate, 0.01),
            SampleOutcome::Ignored
        );
    }

    #[test]
    fn a_sensor_noisier_than_configured_is_measured_and_not_taken_for_glitches() {
        // ArduPilot SITL's default water barometer: uniform ±0.2 m (std 0.115 m) against the
        // configured 2 cm.
        let cfg = DepthFilterConfig::default();
        let mut f = DepthFilter::new(cfg);
        let mut fixed = DepthFilter::new(cfg);
        fixed.r_measured = f64::NAN; // NaN never wins the max: the configured noise only
        let (mut rejected, mut rejected_fixed) = (0, 0);
        let (mut rate2, mut rate2_fixed, mut n) = (0.0, 0.0, 0.0);
        for i in 0..6000 {
            let t = i as f64 * 0.02;
            let z = 5.0 + 0.2 * noise(i);
            rejected += u32::from(f.update(t, z) == SampleOutcome::Rejected);
            rejected_fixed += u32::from(fixed.update(t, z) == SampleOutcome::Rejected);
            if i >= 1000 {
                rate2 += f.at(t).unwrap().1.powi(2);
                rate2_fixed += fixed.at(t).unwrap().1.powi(2);
                n += 1.0;
            }
        }
        let std = 0.2 / 3f64.sqrt();
        assert!((f.noise() - std).abs() < 0.15 * std, "noise {}", f.noise());
        assert!(rejected < 20, "{rejected} rejected");
        assert!(
            rejected_fixed > 50,
            "{rejected_fixed} rejected without the estimate"
        );
        let (rms, rms_fixed) = ((rate2 / n).sqrt(), (rate2_fixed / n).sqrt());
        assert!(rms < 0.5 * rms_fixed, "rate noise {rms} vs {rms_fixed} m/s");
        // A quiet sensor keeps the configured noise.
        let mut quiet = DepthFilter::new(cfg);
        for i in 0..3000 {
            quiet.update(i as f64 * 0.02, 5.0 + 0.002 * noise(i));
        }
        assert_eq!(quiet.noise(), cfg.noise_m);
    }

    #[test]
    fn old_and_non_finite_samples_change_nothing() {
        let mut f = DepthFilter::new(DepthFilterConfig::default());
        f.update(1.0, 5.0);
        f.update(1.1, 5.0);
        assert_eq!(f.update(0.5, 9.0), SampleOutcome::Ignored);
        assert_eq!(f.update(1.2, f64::NAN), SampleOutcome::Ignored);
        assert_eq!(f.last_time(), Some(1.1));
        assert!((f.at(1.1).unwrap().0 - 5.0).abs() < 1e-9);
    }
}
