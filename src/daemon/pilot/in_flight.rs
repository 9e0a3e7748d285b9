//! The stern commands still in flight over the loop's delay (DH_LAG_S), by the sample time of
//! the tick that sent them: what the predictor integrates the pitch model over.

/// Stern commands by the sample time of their tick, over the longest DH_LAG_S (and the one
/// before, still acting at its start) whatever the lag in use, so a lag that changes — the
/// first measurement under DH_LAG_S −1 — finds the commands already sent. Bounded: a tick a
/// millisecond over that second.
#[derive(Debug, Clone, Default)]
pub(super) struct InFlight {
    commands: std::collections::VecDeque<(f64, f64)>,
}

/// The longest lag (s): DH_LAG_S's maximum.
const LAG_MAX: f64 = 1.0;
/// At most this many commands are kept.
const IN_FLIGHT_MAX: usize = 1024;

impl InFlight {
    pub(super) fn push(&mut self, t: f64, stern: f64) {
        if self.commands.back().is_some_and(|&(t0, _)| t < t0) {
            // Vehicle time went back (a reboot): those commands are of another clock.
            self.commands.clear();
        }
        self.commands.push_back((t, stern));
        while self.commands.len() > IN_FLIGHT_MAX
            || self
                .commands
                .get(1)
                .is_some_and(|&(t1, _)| t1 <= t - LAG_MAX)
        {
            self.commands.pop_front();
        }
    }

    /// The stern command of the newest tick at or before sample time `t`; before the oldest
    /// kept, the oldest (neutral before any).
    pub(super) fn at(&self, t: f64) -> f64 {
        self.commands
            .iter()
            .rev()
            .find(|&&(tk, _)| tk <= t)
            .or(self.commands.front())
            .map_or(0.0, |&(_, stern)| stern)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_commands_in_flight_are_kept_over_the_longest_lag_and_forgotten_on_a_reboot() {
        let mut f = InFlight::default();
        assert_eq!(f.at(5.0), 0.0, "neutral before any");
        for k in 0..200 {
            f.push(f64::from(k) * 0.02, f64::from(k));
        }
        // 4 s of ticks at 50 Hz: the last second and the one before it are kept.
        assert_eq!(f.at(3.99), 199.0);
        assert_eq!(f.at(3.5), 175.0);
        assert_eq!(f.at(3.0), 150.0);
        assert_eq!(f.at(0.5), f.at(2.9), "before the oldest kept: the oldest");
        assert!(f.commands.len() <= 52, "{}", f.commands.len());
        // Vehicle time restarts: the old clock's commands go.
        f.push(0.1, -1.0);
        assert_eq!((f.at(0.1), f.at(0.0), f.commands.len()), (-1.0, -1.0, 1));
    }
}
