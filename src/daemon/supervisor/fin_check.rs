//! The fin check (rule 9, DH_FS_FIN_S): a stern plane commanded to its limit whose moment does
//! not show in the pitch. Owns one run of ticks — the plane at its limit on one side, the
//! pitch turning against it by FIN_AGAINST at every tick — and its verdict, judged on the
//! law's pitch model.
//!
//! Over the last DH_FS_FIN_S of the run, the change of the pitch rate measured, less the change
//! the model expects with the plane where it was commanded, is a share of the plane's own part
//! of that expectation: the share of its moment that is missing. A plane jammed at neutral or
//! disconnected gives none of it (1), one jammed on the other side less than none (above 1); a
//! plane that gives its moment on a vehicle too heavy or too slow for its travel leaves the
//! model's expectation met (near 0), the pitch turning against it all the same — a trim beyond
//! the travel, which the envelope check speaks of, and latching would stop the propeller and
//! sink the vehicle. Judged over a trailing window, a plane that jams in the middle of a long
//! run shows within DH_FS_FIN_S as it would from the run's start. The run latches when it has
//! lasted DH_FS_FIN_S with more than FIN_MISSING of the moment missing, or when the model cannot
//! tell: a tick without it (m_q not positive, a regressor that cannot be evaluated), or the
//! plane's own part under FIN_FLOOR (too slow for its moment to show) — then the pitch alone
//! judges, as it did before the model.
//!
//! Not guarded against: Θ̂ taking up a jam's moment while the law's command is still inside its
//! travel (the anti-wind-up holds it only once the command is beyond the limit), which lowers
//! the share a jam shows (a +5° jam against a −15° command shows 115–117 % where 133 % is the
//! ideal).

/// The pitch rate (rad/s) against a stern plane at its limit that shows it does not act.
pub const FIN_AGAINST: f64 = 0.5 * std::f64::consts::PI / 180.0;

/// The share of the stern plane's moment missing over a run beyond which the plane is taken
/// for jammed or disconnected. A working plane leaves the model's error (the fin's lag, Θ̂'s
/// own) of a few tenths at most; a jam at neutral, 1.
pub const FIN_MISSING: f64 = 0.5;

/// The least pitch-rate change (rad/s) the stern plane's own part of the model must come to
/// over the window for the model to judge it: 1°/s.
pub const FIN_FLOOR: f64 = 2.0 * FIN_AGAINST;

/// Ticks kept in a window at the most (a minute at 100 Hz; at DH_RATE_HZ 400 the window
/// shortens to 20 s).
const WINDOW_MAX: usize = 8192;

/// The law's pitch model at one tick (rad/s²), with the stern command acting then, in the
/// law's frame (u0, in which Θ̂ adapts).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PitchAccel {
    /// The pitch acceleration expected, `(ΦᵀΘ̂ + F_s u0² δs) / m_q`.
    pub expected: f64,
    /// The stern plane's part of it, `F_s u0² δs / m_q`.
    pub fin: f64,
}

/// One run of ticks with the plane at its limit and the pitch turning against it.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct FinRun {
    /// Vehicle time it started at.
    pub since: f64,
    /// The side the plane pushes (+1 or −1, the sign of F_s·δs).
    pub side: f64,
    /// The run's ticks over the last window: (t, q, ∫ expected dt, ∫ fin dt) from the run's
    /// start (rad/s); the integrals NaN once a tick had no model.
    ticks: std::collections::VecDeque<(f64, f64, f64, f64)>,
    /// The last tick's model (integrated over the interval it opens).
    last: Option<PitchAccel>,
}

impl FinRun {
    pub fn start(t: f64, side: f64, q: f64, model: Option<PitchAccel>) -> Self {
        let start = if model.is_some() { 0.0 } else { f64::NAN };
        Self {
            since: t,
            side,
            ticks: std::collections::VecDeque::from([(t, q, start, start)]),
            last: model,
        }
    }

    /// One more tick of the run at `t` with the pitch rate `q`; the window kept is `window` s.
    pub fn extend(&mut self, t: f64, q: f64, model: Option<PitchAccel>, window: f64) {
        let Some(&(t_last, _, e, f)) = self.ticks.back() else {
            return;
        };
        let dt = (t - t_last).max(0.0);
        let (e, f) = match (self.last, model) {
            (Some(a), Some(_)) => (e + a.expected * dt, f + a.fin * dt),
            _ => (f64::NAN, f64::NAN),
        };
        self.ticks.push_back((t, q, e, f));
        self.last = model;
        // The oldest kept is the newest at or before t − window.
        while self.ticks.len() > WINDOW_MAX
            || self.ticks.get(1).is_some_and(|&(t1, ..)| t1 <= t - window)
        {
            self.ticks.pop_front();
        }
    }

    /// The share of the plane's moment missing over the window; `None` when the model cannot
    /// tell (a tick had none, or the plane's own part is under [`FIN_FLOOR`] or of the wrong
    /// side).
    pub fn missing(&self) -> Option<f64> {
        let (&(_, q_a, e_a, f_a), &(_, q_b, e_b, f_b)) = (self.ticks.front()?, self.ticks.back()?);
        let fin = f_b - f_a;
        let expected = e_b - e_a;
        if !(expected.is_finite() && fin * self.side > FIN_FLOOR) {
            return None;
        }
        let unexplained = (q_b - q_a) - expected;
        Some(-unexplained / fin).filter(|m| m.is_finite())
    }

    /// Whether the run, lasted `fin_s` by vehicle time `t`, shows a plane that does not act.
    pub fn jammed(&self, t: f64, fin_s: f64) -> bool {
        t - self.since >= fin_s && self.missing().is_none_or(|m| m > FIN_MISSING)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const A: Option<PitchAccel> = Some(PitchAccel {
        expected: -0.5,
        fin: 2.0,
    });

    /// A run of `seconds` at 50 Hz from q = 0.1 rad/s, the model `model(t)` at each tick and
    /// the pitch acceleration measured `measured(t)` (rad/s²), over a 2 s window.
    fn flown(
        seconds: f64,
        model: impl Fn(f64) -> Option<PitchAccel>,
        measured: impl Fn(f64) -> f64,
    ) -> FinRun {
        let mut run = FinRun::start(0.0, 1.0, 0.1, model(0.0));
        let mut q = 0.1;
        for k in 1..=(seconds * 50.0).round() as u32 {
            let t = 0.02 * f64::from(k);
            q += 0.02 * measured(t - 0.02);
            run.extend(t, q, model(t), 2.0);
        }
        run
    }

    #[test]
    fn a_plane_that_gives_its_moment_misses_none_of_it() {
        // The model's −0.5 rad/s² measured: the plane acts, though the pitch turns against it.
        let run = flown(2.0, |_| A, |_| -0.5);
        assert!(run.missing().unwrap().abs() < 1e-9, "{:?}", run.missing());
        assert!(!run.jammed(2.0, 2.0));
    }

    #[test]
    fn a_plane_jammed_at_neutral_misses_all_of_it_and_on_the_other_side_more() {
        // Without the plane's +2: −2.5 rad/s²; jammed at the opposite limit: −4.5 rad/s².
        let m = flown(2.0, |_| A, |_| -2.5).missing().unwrap();
        assert!((m - 1.0).abs() < 1e-9, "{m}");
        let m = flown(2.0, |_| A, |_| -4.5).missing().unwrap();
        assert!((m - 2.0).abs() < 1e-9, "{m}");
    }

    #[test]
    fn a_plane_that_jams_in_a_long_run_shows_within_the_window() {
        // 20 s of a working plane, then it jams at neutral: the window holds the jam alone
        // 2 s later (a share over the whole run would be 0.1).
        let run = flown(22.0, |_| A, |t| if t < 20.0 { -0.5 } else { -2.5 });
        let m = run.missing().unwrap();
        assert!((m - 1.0).abs() < 0.02, "{m}");
        assert!(run.jammed(22.0, 2.0));
    }

    #[test]
    fn without_the_model_or_with_too_little_of_the_plane_in_it_the_pitch_alone_judges() {
        let run = flown(1.0, |_| None, |_| -0.5);
        assert_eq!(run.missing(), None);
        assert!(!run.jammed(1.0, 2.0), "not yet DH_FS_FIN_S");
        assert!(flown(2.0, |_| None, |_| -0.5).jammed(2.0, 2.0));
        // A model lost for one tick of the window counts as none for it.
        let gap = flown(
            2.0,
            |t| if (t - 1.0).abs() < 0.01 { None } else { A },
            |_| -0.5,
        );
        assert_eq!(gap.missing(), None);
        // The plane's part of the wrong side, or worth under 1°/s over the window.
        let wrong = Some(PitchAccel {
            expected: 0.0,
            fin: -2.0,
        });
        assert_eq!(flown(2.0, |_| wrong, |_| 0.0).missing(), None);
        let slow = Some(PitchAccel {
            expected: -0.5,
            fin: 0.004,
        });
        let run = flown(2.0, |_| slow, |_| -0.5);
        assert_eq!(run.missing(), None);
        assert!(run.jammed(2.0, 2.0));
    }
}
