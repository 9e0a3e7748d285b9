//! Vehicle time: the autopilot's `time_boot_ms` turned into seconds, with reboot detection; the
//! tick schedule in vehicle time; the measured rate of a telemetry stream in vehicle time; how
//! long a stream has repeated the very same value (a hung sensor); and the pace of vehicle
//! time against wall time (a SITL's speed-up). Pure: every time is passed in. Owns no message decoding (`telemetry.rs`) and no wall clock.

/// The telemetry streams whose times are tracked separately (each arrives in order).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    Attitude,
    Depth,
    Velocity,
    /// The autopilot's own depth (GLOBAL_POSITION_INT) when it is not the depth source.
    Position,
    /// A downward rangefinder (DISTANCE_SENSOR).
    Range,
}

const SOURCES: usize = 5;

impl Source {
    fn index(self) -> usize {
        match self {
            Self::Attitude => 0,
            Self::Depth => 1,
            Self::Velocity => 2,
            Self::Position => 3,
            Self::Range => 4,
        }
    }
}

/// What one timestamp means.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Stamp {
    /// Vehicle time in seconds.
    Time(f64),
    /// The stream's time went back by more than [`REORDER_WINDOW_MS`]: the autopilot
    /// rebooted. Vehicle time restarts here (seconds); every source's history is forgotten.
    Reboot(f64),
    /// Older than the stream's newest sample, by up to [`REORDER_WINDOW_MS`]: a datagram the
    /// network delivered late (reordered). Dropped: a tick never runs backwards.
    Late,
    /// The same time as the stream's newest sample: a duplicated datagram. Dropped: the
    /// estimator never takes one measurement twice.
    Repeat,
}

/// How far back (ms) a stream's time may step and still be a late datagram rather than a
/// reboot. An autopilot takes seconds to boot and its streams restart near 0, so a reboot
/// steps back by more than this unless it had run for under a second.
pub const REORDER_WINDOW_MS: u32 = 1000;

/// Tracks `time_boot_ms` per stream. UDP may reorder and duplicate datagrams: a sample no
/// newer than its stream's newest is dropped ([`Stamp::Late`], [`Stamp::Repeat`]) unless it
/// is so far back that the autopilot must have rebooted.
#[derive(Debug, Clone, Default)]
pub struct VehicleClock {
    last_ms: [Option<u32>; SOURCES],
    /// The newest vehicle time seen on any stream (s).
    latest: Option<f64>,
}

impl VehicleClock {
    pub fn new() -> Self {
        Self::default()
    }

    /// A sample of `source` stamped `ms` (`time_boot_ms`).
    pub fn observe(&mut self, source: Source, ms: u32) -> Stamp {
        let t = f64::from(ms) / 1000.0;
        let slot = &mut self.last_ms[source.index()];
        match *slot {
            Some(last) if ms == last => return Stamp::Repeat,
            Some(last) if ms < last && last - ms <= REORDER_WINDOW_MS => return Stamp::Late,
            Some(last) if ms < last => {
                self.last_ms = [None; SOURCES];
                self.last_ms[source.index()] = Some(ms);
                self.latest = Some(t);
                return Stamp::Reboot(t);
            }
            _ => {}
        }
        *slot = Some(ms);
        self.latest = Some(self.latest.map_or(t, |l| l.max(t)));
        Stamp::Time(t)
    }

    /// The newest vehicle time seen (for a message that carries no time, e.g. VFR_HUD).
    pub fn latest(&self) -> Option<f64> {
        self.latest
    }

    /// Forget everything (a new autopilot).
    pub fn reset(&mut self) {
        *self = Self::default();
    }
}

/// The control tick schedule in vehicle time. Tick `k` is due at `k·T` after the first; a
/// sample at time `t` closes the tick when `t ≥ due − T/4`. The quarter-period tolerance keeps
/// a same-rate stream with timestamp jitter (ArduPilot stamps in whole milliseconds) from
/// skipping ticks, while a stream faster than the control rate still ticks at the control rate.
/// After a gap longer than a period the schedule restarts from the sample that ends it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickClock {
    period: f64,
    due: Option<f64>,
}

impl TickClock {
    /// `rate_hz` > 0.
    pub fn new(rate_hz: f64) -> Self {
        Self {
            period: 1.0 / rate_hz,
            due: None,
        }
    }

    pub fn period(&self) -> f64 {
        self.period
    }

    /// A new rate from the next tick on; the phase is kept.
    pub fn set_rate(&mut self, rate_hz: f64) {
        let period = 1.0 / rate_hz;
        if let Some(due) = self.due.as_mut() {
            *due += period - self.period;
        }
        self.period = period;
    }

    /// Restart (a reboot: vehicle time starts again).
    pub fn reset(&mut self) {
        self.due = None;
    }

    /// Does a sample at vehicle time `t` close a tick?
    pub fn closes(&mut self, t: f64) -> bool {
        if !t.is_finite() {
            return false;
        }
        let tol = self.period / 4.0;
        match self.due {
            None => {
                self.due = Some(t + self.period);
                true
            }
            Some(due) if t >= due - tol => {
                // On schedule (within one period): keep the phase; after a gap: resync.
                self.due = Some(if t < due + self.period {
                    due + self.period
                } else {
                    t + self.period
                });
                true
            }
            Some(due) if t < due - 2.0 * self.period - tol => {
                // Far before the schedule (time moved back without a reboot being detected,
                // e.g. after a rate change): resync rather than wait.
                self.due = Some(t + self.period);
                true
            }
            Some(_) => false,
        }
    }
}

/// The rate of a stream measured in vehicle time over windows of `window` seconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RateMeter {
    window: f64,
    start: Option<f64>,
    count: u32,
}

impl RateMeter {
    pub fn new(window: f64) -> Self {
        Self {
            window,
            start: None,
            count: 0,
        }
    }

    pub fn reset(&mut self) {
        self.start = None;
        self.count = 0;
    }

    /// Count one sample at vehicle time `t`; at the end of a window returns its rate (Hz).
    pub fn sample(&mut self, t: f64) -> Option<f64> {
        let Some(start) = self.start else {
            self.start = Some(t);
            self.count = 0;
            return None;
        };
        if t < start {
            self.start = Some(t);
            self.count = 0;
            return None;
        }
        self.count += 1;
        let span = t - start;
        if span >= self.window {
            let rate = f64::from(self.count) / span;
            self.start = Some(t);
            self.count = 0;
            return Some(rate);
        }
        None
    }
}

/// Wall seconds over which the pace of vehicle time is measured.
pub const PACE_WINDOW: f64 = 1.0;
/// A measured pace below this is taken as real time (1): link jitter on a real vehicle must
/// never make the watchdog fire early.
pub const PACE_MIN: f64 = 1.25;
/// The fastest pace believed (a faster measurement is clipped to it).
pub const PACE_MAX: f64 = 100.0;

/// How many vehicle seconds pass per wall second: 1 on a real vehicle, the speed-up of a SITL.
/// Measured from one stream's (wall, vehicle) times over windows of [`PACE_WINDOW`]; 1 until
/// measured. A vehicle clock that stalls or restarts (a reboot) measures as 1 for that window,
/// so an error only ever lengthens what the pace is used to shorten.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pace {
    anchor: Option<(f64, f64)>,
    pace: f64,
    measured: bool,
}

impl Default for Pace {
    fn default() -> Self {
        Self {
            anchor: None,
            pace: 1.0,
            measured: false,
        }
    }
}

impl Pace {
    pub fn new() -> Self {
        Self::default()
    }

    /// A sample received at wall time `wall`, stamped `t` in vehicle time.
    pub fn sample(&mut self, wall: f64, t: f64) {
        let Some((w0, t0)) = self.anchor else {
            self.anchor = Some((wall, t));
            return;
        };
        if wall - w0 >= PACE_WINDOW {
            self.measure(w0, t0, wall, t);
        }
    }

    /// The pace from `(w0, t0)` to `(wall, t)` (wall and vehicle times), taken whatever the
    /// span (a window shorter than [`PACE_WINDOW`] when nothing better is known); the next
    /// window starts there.
    pub fn measure(&mut self, w0: f64, t0: f64, wall: f64, t: f64) {
        let p = (t - t0) / (wall - w0);
        self.pace = if p.is_finite() && p >= PACE_MIN {
            p.min(PACE_MAX)
        } else {
            1.0
        };
        self.anchor = Some((wall, t));
        self.measured = true;
    }

    /// A window has been measured (until then [`Self::get`] is 1 by default, not measured).
    pub fn measured(&self) -> bool {
        self.measured
    }

    /// Vehicle seconds per wall second (≥ 1).
    pub fn get(&self) -> f64 {
        self.pace
    }

    /// Start the next window at the next sample, keeping the pace measured so far (after a
    /// backlog, whose samples say nothing of the pace: [`Self::sample`] was not given them).
    pub fn restart_window(&mut self) {
        self.anchor = None;
    }
}

/// How long (vehicle time) a stream has sent the very same value: a live sensor's noise
/// changes every sample, a hung one repeats itself (DH_FS_FROZEN).
#[derive(Debug, Clone, Copy, Default)]
pub struct Repeats<T> {
    /// The last value and the time it first came.
    last: Option<(T, f64)>,
}

impl<T: PartialEq + Copy> Repeats<T> {
    /// A sample `value` at `t`.
    pub fn sample(&mut self, t: f64, value: T) {
        if self.last.is_none_or(|(v, _)| v != value) {
            self.last = Some((value, t));
        }
    }

    /// How long before `t` the current value first came (0 before any sample).
    pub fn unchanged_for(&self, t: f64) -> f64 {
        self.last.map_or(0.0, |(_, since)| (t - since).max(0.0))
    }

    pub fn reset(&mut self) {
        self.last = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn repeats_measure_how_long_a_value_stood_still() {
        let mut r = Repeats::default();
        assert_eq!(r.unchanged_for(5.0), 0.0);
        r.sample(1.0, 2.5);
        r.sample(1.1, 2.5);
        r.sample(1.2, 2.5);
        assert!((r.unchanged_for(1.5) - 0.5).abs() < 1e-12);
        r.sample(1.6, 2.6);
        assert!((r.unchanged_for(1.7) - 0.1).abs() < 1e-12);
        // NaN never equals itself: a NaN stream is not "frozen" (it is not finite instead).
        r.sample(2.0, f64::NAN);
        r.sample(3.0, f64::NAN);
        assert_eq!(r.unchanged_for(3.0), 0.0);
    }

    #[test]
    fn a_backwards_step_in_one_stream_is_a_reboot() {
        let mut c = VehicleClock::new();
        assert_eq!(c.observe(Source::Attitude, 1000), Stamp::Time(1.0));
        assert_eq!(c.observe(Source::Depth, 990), Stamp::Time(0.99));
        // Other streams lag a little: not a reboot.
        assert_eq!(c.observe(Source::Attitude, 1020), Stamp::Time(1.02));
        assert_eq!(c.observe(Source::Depth, 1000), Stamp::Time(1.0));
        assert_eq!(c.latest(), Some(1.02));
        // A duplicate, and a datagram overtaken by a newer one: dropped, not a reboot.
        assert_eq!(c.observe(Source::Attitude, 1020), Stamp::Repeat);
        assert_eq!(c.observe(Source::Attitude, 1040), Stamp::Time(1.04));
        assert_eq!(c.observe(Source::Attitude, 1030), Stamp::Late);
        assert_eq!(c.observe(Source::Attitude, 1040), Stamp::Repeat);
        assert_eq!(c.observe(Source::Attitude, 1060), Stamp::Time(1.06));
        // Within the window is late however it came; beyond it the autopilot rebooted.
        assert_eq!(c.observe(Source::Attitude, 60), Stamp::Late);
        assert_eq!(c.observe(Source::Attitude, 59), Stamp::Reboot(0.059));
        assert_eq!(c.observe(Source::Attitude, 80), Stamp::Time(0.08));
        // After the reboot the depth stream starts afresh too.
        assert_eq!(c.observe(Source::Depth, 30), Stamp::Time(0.03));
        assert_eq!(c.latest(), Some(0.08));
    }

    #[test]
    fn ticks_at_the_control_rate_from_streams_at_and_above_it() {
        for (stream_hz, jitter_ms) in [
            (50.0, 0.0),
            (50.0, 1.0),
            (100.0, 0.0),
            (60.0, 0.0),
            (200.0, 0.0),
        ] {
            let mut tc = TickClock::new(50.0);
            let n = (20.0 * stream_hz) as usize;
            let mut ticks = 0;
            for k in 0..n {
                let j = if k % 2 == 0 { jitter_ms } else { -jitter_ms };
                let t = ((k as f64 * 1000.0 / stream_hz + j).round()) / 1000.0 + 5.0;
                if tc.closes(t) {
                    ticks += 1;
                }
            }
            let rate = f64::from(ticks) / 20.0;
            // A stream that is not a multiple of the control rate ticks a little faster on
            // average, never slower.
            let ok = if stream_hz == 60.0 {
                (49.9..=60.0).contains(&rate)
            } else {
                (rate - 50.0).abs() <= 0.1
            };
            assert!(ok, "stream {stream_hz} Hz ±{jitter_ms} ms → {rate} Hz");
        }
    }

    #[test]
    fn a_slower_stream_ticks_on_every_sample_and_a_gap_resyncs() {
        let mut tc = TickClock::new(50.0);
        let ticks = (0..100).filter(|k| tc.closes(*k as f64 * 0.1)).count();
        assert_eq!(ticks, 100, "10 Hz attitude: every sample closes a tick");
        let mut tc = TickClock::new(50.0);
        assert!(tc.closes(1.0));
        assert!(tc.closes(1.02));
        assert!(tc.closes(3.0), "after a gap");
        assert!(!tc.closes(3.01));
        assert!(tc.closes(3.02));
    }

    #[test]
    fn the_rate_meter_measures_in_vehicle_time() {
        let mut m = RateMeter::new(5.0);
        let mut got = None;
        for k in 0..=500 {
            if let Some(r) = m.sample(k as f64 * 0.02) {
                got = Some(r);
                break;
            }
        }
        let r = got.expect("a window completed");
        assert!((r - 50.0).abs() < 0.5, "{r}");
        let mut m = RateMeter::new(5.0);
        let r = (0..=60).find_map(|k| m.sample(k as f64 * 0.1)).unwrap();
        assert!((r - 10.0).abs() < 0.5, "{r}");
    }

    fn pace_of(speedup: f64, jitter: f64) -> f64 {
        let mut p = Pace::new();
        for k in 0..=300 {
            let wall = f64::from(k) * 0.01;
            let noise = if k % 2 == 0 { jitter } else { -jitter };
            p.sample(wall + noise, wall * speedup);
        }
        p.get()
    }

    #[test]
    fn pace_is_the_speed_up_and_real_time_stays_one() {
        assert_eq!(Pace::new().get(), 1.0, "unmeasured");
        assert!((pace_of(10.0, 0.0) - 10.0).abs() < 1e-9);
        assert!((pace_of(50.0, 0.002) - 50.0).abs() < 1.0);
        // Real time with arrival jitter: exactly 1, never above.
        assert_eq!(pace_of(1.0, 0.004), 1.0);
        assert_eq!(pace_of(1.1, 0.0), 1.0);
        assert_eq!(pace_of(1000.0, 0.0), PACE_MAX);
    }

    #[test]
    fn a_stalled_or_restarted_vehicle_clock_measures_as_real_time() {
        let mut p = Pace::new();
        p.sample(0.0, 0.0);
        p.sample(1.0, 10.0);
        assert_eq!(p.get(), 10.0);
        p.sample(2.0, 10.0); // the vehicle clock did not move
        assert_eq!(p.get(), 1.0);
        p.sample(3.0, 20.0);
        assert_eq!(p.get(), 10.0);
        p.sample(4.0, 0.5); // rebooted
        assert_eq!(p.get(), 1.0);
        p.sample(4.5, f64::NAN);
        p.sample(5.0, f64::NAN);
        assert_eq!(p.get(), 1.0);
    }
}
