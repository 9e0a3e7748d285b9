//! The speed at which (29) counts the stern plane's authority `F_s u²` (beyond the paper):
//! DH_U0 — except while the vehicle is still changing speed to a new DH_U0, when it is the
//! speed measured, between the old and the new. Owns that transition only; the law that uses
//! it is `backstepping.rs` (which judges its stall protection and the plane's deceleration
//! against the same speed, and lends it to the daemon's fin check).
//!
//! Why: the plane's moment grows with u², and a new DH_U0 (the operator's, in flight, or the
//! speed `DH_SPD_AUTO` raises to) is flown only after the surge loop has got the vehicle
//! there, seconds to tens of seconds later. Counted at the new speed at once, the plane is
//! credited with up to (u_new / u)² the moment it has: on the Monte-Carlo's light hulls that
//! `DH_SPD_AUTO` sped up from the surface (1.04 → 1.73 m/s asked while flying 1.2) the law
//! commanded half the plane it meant to, braked the pitch late, and stood it 35.9° nose down
//! against a limit of 30°. The speed measured is believed only between the speed counted when
//! the change began and the new one (a DVL over ground in a current is not the water the fins
//! see), and only for the change: it ends once the vehicle is within [`REACHED`] of the new
//! speed, or after [`CHANGE_MAX_S`] (a vehicle that never gets there — a head current over
//! ground, a propeller at its limit — is flown at u0 again, as the paper's law).

/// A change ends when the speed measured is within this share of the new u0.
pub const REACHED: f64 = 0.02;
/// A change ends after this long (s) whatever the speed: the surge loop's time constant is
/// 1/DH_KU, 2 s as shipped, and DH_SPD_AUTO judges a speed 20 s after it asked for it.
pub const CHANGE_MAX_S: f64 = 30.0;

/// A change of DH_U0 the vehicle has not completed.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct SpeedChange {
    /// The speed the authority was counted at when the change began (m/s; `None`: none).
    from: Option<f64>,
    /// The speed it was counted at on the last step (m/s; `None`: no step yet).
    last: Option<f64>,
    /// Seconds since the change began.
    elapsed: f64,
}

impl SpeedChange {
    /// DH_U0 changed from `old` to `new`: the authority moves from the speed it was last
    /// counted at (or `old`, before any step) to `new` as the vehicle's speed does.
    pub(crate) fn begin(&mut self, old: f64, new: f64) {
        let from = self.last.unwrap_or(old);
        self.from = (from.is_finite() && from > 0.0 && from != new).then_some(from);
        self.elapsed = 0.0;
    }

    /// No change under way (a new engagement: the vehicle's speed is the surge loop's to make).
    pub(crate) fn clear(&mut self) {
        self.from = None;
        self.last = None;
    }

    /// The speed to count the authority at for DH_U0 `u0` with the vehicle measured at `u`
    /// (m/s), `h` seconds after the last step; the change ends once `u` is within [`REACHED`]
    /// of `u0` (or past it), or [`CHANGE_MAX_S`] after it began. A `u` that is not finite
    /// counts `u0`.
    pub(crate) fn speed(&mut self, u0: f64, u: f64, h: f64) -> f64 {
        if h.is_finite() && h > 0.0 {
            self.elapsed += h;
        }
        let counted = match self.from {
            Some(from) if u.is_finite() => {
                let near = REACHED * u0.abs();
                let reached = if from < u0 {
                    u >= u0 - near
                } else {
                    u <= u0 + near
                };
                if reached || self.elapsed >= CHANGE_MAX_S {
                    self.from = None;
                    u0
                } else {
                    // max/min, not clamp: no panic whichever way the change goes.
                    u.max(from.min(u0)).min(from.max(u0))
                }
            }
            _ => u0,
        };
        self.last = Some(counted);
        counted
    }

    /// The speed counted on the last step, or `u0` before any.
    pub(crate) fn counted(&self, u0: f64) -> f64 {
        self.last.unwrap_or(u0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const H: f64 = 0.02;

    #[test]
    fn without_a_change_the_authority_is_counted_at_u0() {
        let mut c = SpeedChange::default();
        assert_eq!(c.speed(1.54, 1.2, H), 1.54);
        assert_eq!(c.speed(1.54, 2.0, H), 1.54);
        assert_eq!(c.speed(1.54, f64::NAN, H), 1.54);
    }

    #[test]
    fn a_faster_u0_is_counted_at_the_speed_measured_until_the_vehicle_gets_there() {
        let mut c = SpeedChange::default();
        c.begin(1.0, 2.0);
        assert_eq!(c.speed(2.0, 0.9, H), 1.0, "never below where it started");
        assert_eq!(c.speed(2.0, 1.4, H), 1.4);
        assert_eq!(c.speed(2.0, 1.9, H), 1.9);
        assert_eq!(c.speed(2.0, 1.97, H), 2.0, "within 2 %: reached");
        assert_eq!(c.speed(2.0, 1.8, H), 2.0, "ended: u0 again");
    }

    #[test]
    fn a_slower_u0_is_counted_at_the_speed_measured_until_the_vehicle_slows_to_it() {
        let mut c = SpeedChange::default();
        c.begin(1.54, 1.0);
        assert_eq!(c.speed(1.0, 1.6, H), 1.54, "never above where it started");
        assert_eq!(c.speed(1.0, 1.3, H), 1.3);
        assert_eq!(c.speed(1.0, 1.019, H), 1.0, "within 2 %: reached");
        assert_eq!(c.speed(1.0, 1.3, H), 1.0);
    }

    #[test]
    fn a_change_begun_during_a_change_starts_from_the_speed_counted_last() {
        let mut c = SpeedChange::default();
        c.begin(1.54, 1.0);
        assert_eq!(c.speed(1.0, 1.3, H), 1.3);
        c.begin(1.0, 2.0);
        assert_eq!(
            c.speed(2.0, 1.1, H),
            1.3,
            "from 1.3, where the last step counted it"
        );
        assert_eq!(c.speed(2.0, 1.5, H), 1.5);
    }

    #[test]
    fn a_measurement_that_is_not_finite_counts_u0_and_keeps_the_change() {
        let mut c = SpeedChange::default();
        c.begin(1.0, 2.0);
        assert_eq!(c.speed(2.0, f64::NAN, H), 2.0);
        assert_eq!(c.speed(2.0, f64::INFINITY, H), 2.0);
        assert_eq!(c.speed(2.0, 1.2, H), 1.2, "still under way");
        c.clear();
        assert_eq!(c.speed(2.0, 1.2, H), 2.0);
    }

    #[test]
    fn no_change_to_the_same_speed_or_from_nothing() {
        let mut c = SpeedChange::default();
        c.begin(1.54, 1.54);
        assert_eq!(c.speed(1.54, 1.0, H), 1.54);
        c.clear();
        c.begin(f64::NAN, 1.54);
        assert_eq!(c.speed(1.54, 1.0, H), 1.54);
        c.clear();
        c.begin(0.0, 1.54);
        assert_eq!(c.speed(1.54, 1.0, H), 1.54);
    }

    #[test]
    fn a_vehicle_that_never_gets_there_is_flown_at_u0_after_the_change_s_time() {
        let mut c = SpeedChange::default();
        c.begin(1.0, 2.0);
        // 1.7 m/s for good (a propeller at its limit): the speed measured, then u0.
        let steps = (CHANGE_MAX_S / H) as usize;
        for _ in 0..steps - 5 {
            assert_eq!(c.speed(2.0, 1.7, H), 1.7);
        }
        for _ in 0..10 {
            c.speed(2.0, 1.7, H);
        }
        assert_eq!(c.speed(2.0, 1.7, H), 2.0);
        assert_eq!(c.counted(2.0), 2.0);
    }
}
