//! Pacing of simulated time against the wall clock at a speed-up factor: every physics step
//! has a wall-clock deadline, `anchor + (t_sim − t_anchor) / speedup`, and the step that ends
//! at `t_sim` runs when its deadline has come. A step that is late runs at once, so short
//! hiccups (timer slack, a busy core) are caught up step by step; a lag longer than
//! [`MAX_CATCH_UP`] is given up instead (the schedule restarts from now), so simulated time
//! falls behind gracefully and never bursts. Pure: the caller passes `now`.

use std::time::{Duration, Instant};

/// The largest lag (wall time) caught up by running late steps back to back.
pub const MAX_CATCH_UP: Duration = Duration::from_millis(25);

/// Deadlines of simulated instants.
#[derive(Debug, Clone)]
pub struct Pacer {
    anchor_wall: Instant,
    anchor_sim_us: u64,
    speedup: f64,
    given_up: Duration,
}

/// What the caller does next.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pace {
    /// The step is due: run it.
    Run,
    /// Not yet: wait this long.
    Wait(Duration),
}

impl Pacer {
    /// Simulated time `sim_us` is now, and runs `speedup` times faster than the wall clock.
    pub fn new(now: Instant, sim_us: u64, speedup: f64) -> Self {
        Self {
            anchor_wall: now,
            anchor_sim_us: sim_us,
            speedup,
            given_up: Duration::ZERO,
        }
    }

    pub fn speedup(&self) -> f64 {
        self.speedup
    }

    /// Change the factor from `now` on (simulated time `sim_us` stays where it is).
    pub fn set_speedup(&mut self, speedup: f64, now: Instant, sim_us: u64) {
        self.anchor_wall = now;
        self.anchor_sim_us = sim_us;
        self.speedup = speedup;
    }

    /// Wall time at which simulated time reaches `sim_us`.
    pub fn deadline(&self, sim_us: u64) -> Instant {
        let ahead_us = sim_us.saturating_sub(self.anchor_sim_us) as f64 / self.speedup;
        self.anchor_wall + Duration::from_secs_f64(ahead_us * 1e-6)
    }

    /// Whether the step that ends at `sim_us` may run at `now`.
    pub fn pace(&mut self, sim_us: u64, now: Instant) -> Pace {
        let deadline = self.deadline(sim_us);
        if now < deadline {
            return Pace::Wait(deadline - now);
        }
        let lag = now - deadline;
        if lag > MAX_CATCH_UP {
            // Too far behind to catch up without a burst: restart the schedule here.
            self.given_up += lag;
            self.anchor_wall = now;
            self.anchor_sim_us = sim_us;
        }
        Pace::Run
    }

    /// Wall time given up so far (lags too long to catch up).
    pub fn given_up(&self) -> Duration {
        self.given_up
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const STEP: u64 = 5_000;

    #[test]
    fn deadlines_scale_with_the_speedup() {
        let t0 = Instant::now();
        let p = Pacer::new(t0, 0, 50.0);
        assert_eq!(p.deadline(STEP) - t0, Duration::from_micros(100));
        assert_eq!(p.deadline(1_000_000) - t0, Duration::from_millis(20));
        let p = Pacer::new(t0, 2_000_000, 0.5);
        assert_eq!(p.deadline(2_000_000 + STEP) - t0, Duration::from_millis(10));
    }

    #[test]
    fn early_waits_late_runs_and_short_lags_are_caught_up() {
        let t0 = Instant::now();
        let mut p = Pacer::new(t0, 0, 1.0);
        assert_eq!(p.pace(STEP, t0), Pace::Wait(Duration::from_millis(5)));
        // 10 ms late for step 1: it and step 2 both run at once (catch-up), step 4 waits.
        let late = t0 + Duration::from_millis(15);
        assert_eq!(p.pace(STEP, late), Pace::Run);
        assert_eq!(p.pace(2 * STEP, late), Pace::Run);
        assert_eq!(p.pace(3 * STEP, late), Pace::Run);
        assert_eq!(p.pace(4 * STEP, late), Pace::Wait(Duration::from_millis(5)));
        assert_eq!(p.given_up(), Duration::ZERO);
    }

    #[test]
    fn a_long_stall_is_given_up_not_burst() {
        let t0 = Instant::now();
        let mut p = Pacer::new(t0, 0, 10.0);
        let stalled = t0 + Duration::from_secs(1);
        assert_eq!(p.pace(STEP, stalled), Pace::Run);
        // The next step is paced from the stall on, not run at once.
        assert_eq!(
            p.pace(2 * STEP, stalled),
            Pace::Wait(Duration::from_micros(500))
        );
        assert!(p.given_up() > Duration::from_millis(990));
    }

    #[test]
    fn changing_the_speedup_keeps_simulated_time() {
        let t0 = Instant::now();
        let mut p = Pacer::new(t0, 0, 1.0);
        let t1 = t0 + Duration::from_secs(1);
        p.set_speedup(100.0, t1, 1_000_000);
        assert_eq!(p.deadline(2_000_000) - t1, Duration::from_millis(10));
        assert_eq!(p.speedup(), 100.0);
    }
}
