//! The loop's delay, measured (DH_LAG_S −1): from the telemetry sample a tick ran on to the
//! instant its command reaches the autopilot, in the autopilot's own clock. A TIMESYNC request
//! (tc1 = 0) sent with the tick's commands is stamped by the autopilot when it reads it
//! (ArduPilot answers tc1 = its microseconds since boot × 1000, ts1 echoed), so
//! `tc1 − the sample's time_boot_ms` is the delay the fins see: the link both ways and the
//! daemon's own time, whatever the clocks' offset. Pure: every time is passed in.

/// How many measurements the estimate averages.
const WINDOW: usize = 8;
/// Wall time between requests (s).
const PERIOD: f64 = 0.25;
/// A request unanswered this long (wall s) is given up.
const GIVE_UP: f64 = 2.0;
/// A measurement outside this range (s) is not a loop delay (a reboot, another clock).
const PLAUSIBLE: std::ops::RangeInclusive<f64> = 0.0..=1.0;

#[derive(Debug, Clone, Default)]
pub struct LoopDelay {
    /// The request in flight: its ts1, the sample time of its tick, the wall time it left.
    pending: Option<(i64, f64, f64)>,
    last_request: Option<f64>,
    samples: [f64; WINDOW],
    count: usize,
    next: usize,
}

impl LoopDelay {
    /// The ts1 of a request to send now, with a tick on the sample of vehicle time `sample_t`,
    /// if one is due (none in flight, or the last given up).
    pub fn request(&mut self, wall: f64, sample_t: f64) -> Option<i64> {
        if self
            .pending
            .is_some_and(|(_, _, sent)| wall - sent < GIVE_UP)
        {
            return None;
        }
        if self.last_request.is_some_and(|w| wall - w < PERIOD) {
            return None;
        }
        // ts1 is the sender's time in ns by convention; only equality with the reply matters.
        let ts1 = (wall * 1e9) as i64;
        self.pending = Some((ts1, sample_t, wall));
        self.last_request = Some(wall);
        Some(ts1)
    }

    /// A TIMESYNC reply. Returns the new estimate when it answers the request in flight with
    /// a plausible delay.
    pub fn on_reply(&mut self, tc1: i64, ts1: i64) -> Option<f64> {
        let (want, sample_t, _) = self.pending?;
        if ts1 != want || tc1 <= 0 {
            return None;
        }
        self.pending = None;
        let delay = tc1 as f64 / 1e9 - sample_t;
        if !PLAUSIBLE.contains(&delay) {
            return None;
        }
        self.samples[self.next] = delay;
        self.next = (self.next + 1) % WINDOW;
        self.count = (self.count + 1).min(WINDOW);
        self.estimate()
    }

    /// The mean of the last measurements (s), if any.
    pub fn estimate(&self) -> Option<f64> {
        (self.count > 0).then(|| self.samples[..self.count].iter().sum::<f64>() / self.count as f64)
    }

    /// Forget everything (an autopilot reboot or a new autopilot: another clock).
    pub fn reset(&mut self) {
        *self = Self::default();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_delay_is_the_autopilot_stamp_less_the_sample_time() {
        let mut d = LoopDelay::default();
        let ts1 = d.request(100.0, 12.0).unwrap();
        assert_eq!(d.request(100.1, 12.1), None, "one in flight");
        // Read by the autopilot at its 12.23 s.
        let first = d.on_reply(12_230_000_000, ts1).unwrap();
        assert!((first - 0.23).abs() < 1e-9, "{first}");
        // The mean of the window.
        let ts1 = d.request(100.5, 20.0).unwrap();
        d.on_reply(20_210_000_000, ts1);
        assert!((d.estimate().unwrap() - 0.22).abs() < 1e-9);
    }

    #[test]
    fn foreign_and_implausible_replies_change_nothing() {
        let mut d = LoopDelay::default();
        let ts1 = d.request(1.0, 5.0).unwrap();
        assert_eq!(
            d.on_reply(5_100_000_000, ts1 + 1),
            None,
            "another requester's"
        );
        assert_eq!(d.on_reply(0, ts1), None, "a request, not a reply");
        assert_eq!(
            d.on_reply(3_000_000_000, ts1),
            None,
            "before the sample: another clock"
        );
        assert_eq!(d.estimate(), None);
        // Lost: given up after GIVE_UP, then asked again.
        let _ = d.request(2.0, 6.0).unwrap();
        assert_eq!(d.request(3.0, 7.0), None, "still waiting");
        assert!(d.request(2.0 + GIVE_UP, 8.0).is_some());
    }
}
