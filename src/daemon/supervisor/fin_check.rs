//! The fin check (rule 9, DH_FS_FIN_S): a stern plane commanded to its limit whose moment does
//! not show in the pitch. Owns one run of ticks — the plane at its limit on one side, the
//! pitch turning against it by FIN_AGAINST at every tick — and its verdict, judged on the
//! law's pitch model.
//!
//! Over the run, the change of the pitch rate measured, less the change the model expects with
//! the plane where it was commanded, is a share of the plane's own part of that expectation:
//! the share of its moment that is missing. A plane jammed at neutral or disconnected gives
//! none of it (1), one jammed on the other side less than none (above 1); a plane that gives
//! its moment on a vehicle too heavy or too slow for its travel leaves the model's expectation
//! met (near 0), the pitch turning against it all the same — a trim beyond the travel, which
//! the envelope check speaks of, and latching would stop the propeller and sink the vehicle.
//! The run latches when it has lasted DH_FS_FIN_S with more than FIN_MISSING of the moment
//! missing, or without the model at some tick (m_q not positive, a regressor that cannot be
//! evaluated): then every such run latches, the pitch alone judging.

/// The pitch rate (rad/s) against a stern plane at its limit that shows it does not act.
pub const FIN_AGAINST: f64 = 0.5 * std::f64::consts::PI / 180.0;

/// The share of the stern plane's moment missing over a run beyond which the plane is taken
/// for jammed or disconnected. A working plane leaves the model's error (the fin's lag, Θ̂'s
/// own) of a few tenths at most; a jam at neutral, 1.
pub const FIN_MISSING: f64 = 0.5;

/// The law's pitch model at one tick (rad/s²), with the stern command in effect.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PitchAccel {
    /// The pitch acceleration expected, `(ΦᵀΘ̂ + F_s u² δs) / m_q`.
    pub expected: f64,
    /// The stern plane's part of it, `F_s u² δs / m_q`.
    pub fin: f64,
}

/// One run of ticks with the plane at its limit and the pitch turning against it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct FinRun {
    /// Vehicle time it started at.
    pub since: f64,
    /// The side the plane pushes (+1 or −1, the sign of F_s·δs).
    pub side: f64,
    /// The pitch rate at its start (rad/s).
    q0: f64,
    /// The last tick's time and model (integrated over the interval it opens).
    last: (f64, Option<PitchAccel>),
    /// ∫ expected dt and ∫ fin dt since `since` (rad/s); NaN once a tick had no model.
    expected: f64,
    fin: f64,
}

impl FinRun {
    pub fn start(t: f64, side: f64, q: f64, model: Option<PitchAccel>) -> Self {
        Self {
            since: t,
            side,
            q0: q,
            last: (t, model),
            expected: if model.is_some() { 0.0 } else { f64::NAN },
            fin: 0.0,
        }
    }

    /// One more tick of the run at `t`.
    pub fn extend(&mut self, t: f64, model: Option<PitchAccel>) {
        let (t_last, last) = self.last;
        let dt = (t - t_last).max(0.0);
        match (last, model) {
            (Some(a), Some(_)) => {
                self.expected += a.expected * dt;
                self.fin += a.fin * dt;
            }
            _ => self.expected = f64::NAN,
        }
        self.last = (t, model);
    }

    /// The share of the plane's moment missing over the run, with the pitch rate `q` now;
    /// `None` without the model (a tick had none, or the plane's own part is nil or of the
    /// wrong side: the model cannot tell).
    pub fn missing(&self, q: f64) -> Option<f64> {
        let pushed = self.fin * self.side;
        if !(self.expected.is_finite() && pushed > 0.0) {
            return None;
        }
        let unexplained = (q - self.q0) - self.expected;
        Some(-unexplained / self.fin).filter(|m| m.is_finite())
    }

    /// Whether the run, lasted `fin_s` by vehicle time `t` with the pitch rate `q`, shows a
    /// plane that does not act.
    pub fn jammed(&self, t: f64, q: f64, fin_s: f64) -> bool {
        t - self.since >= fin_s && self.missing(q).is_none_or(|m| m > FIN_MISSING)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A plane that pushes +2 rad/s² for 2 s at 50 Hz, the rest of the model −2.5 rad/s², the
    /// pitch acceleration measured `measured`: the share missing.
    fn share(measured: f64, model: bool) -> Option<f64> {
        let accel = model.then_some(PitchAccel {
            expected: -0.5,
            fin: 2.0,
        });
        let mut run = FinRun::start(0.0, 1.0, 0.1, accel);
        for k in 1..=100 {
            run.extend(0.02 * f64::from(k), accel);
        }
        run.missing(0.1 + 2.0 * measured)
    }

    #[test]
    fn a_plane_that_gives_its_moment_misses_none_of_it() {
        // The model's −0.5 rad/s² measured: the plane acts, though the pitch turns against it.
        let m = share(-0.5, true).unwrap();
        assert!(m.abs() < 1e-9, "{m}");
        let run = {
            let mut r = FinRun::start(
                0.0,
                1.0,
                0.0,
                Some(PitchAccel {
                    expected: -0.5,
                    fin: 2.0,
                }),
            );
            r.extend(
                2.0,
                Some(PitchAccel {
                    expected: -0.5,
                    fin: 2.0,
                }),
            );
            r
        };
        assert!(!run.jammed(2.0, -1.0, 2.0));
    }

    #[test]
    fn a_plane_jammed_at_neutral_misses_all_of_it_and_on_the_other_side_more() {
        // Without the plane's +2: −2.5 rad/s².
        let m = share(-2.5, true).unwrap();
        assert!((m - 1.0).abs() < 1e-9, "{m}");
        // Jammed at the opposite limit: −4.5 rad/s².
        let m = share(-4.5, true).unwrap();
        assert!((m - 2.0).abs() < 1e-9, "{m}");
    }

    #[test]
    fn without_the_model_the_pitch_alone_judges() {
        assert_eq!(share(-0.5, false), None);
        let mut run = FinRun::start(0.0, 1.0, 0.0, None);
        run.extend(1.0, None);
        assert!(!run.jammed(1.0, -1.0, 2.0), "not yet DH_FS_FIN_S");
        run.extend(2.0, None);
        assert!(run.jammed(2.0, -1.0, 2.0));
        // A model lost for one tick of the run counts as none for the whole run.
        let a = Some(PitchAccel {
            expected: -0.5,
            fin: 2.0,
        });
        let mut run = FinRun::start(0.0, 1.0, 0.0, a);
        run.extend(1.0, None);
        run.extend(2.0, a);
        assert_eq!(run.missing(-1.0), None);
    }

    #[test]
    fn a_plane_part_of_the_wrong_side_or_nil_leaves_the_pitch_to_judge() {
        // The model's plane part pushing −, the run's side +: the model cannot tell.
        let a = Some(PitchAccel {
            expected: 0.0,
            fin: -2.0,
        });
        let mut run = FinRun::start(0.0, 1.0, 0.0, a);
        run.extend(2.0, a);
        assert_eq!(run.missing(0.0), None);
        let a = Some(PitchAccel {
            expected: 0.0,
            fin: 0.0,
        });
        let mut run = FinRun::start(0.0, 1.0, 0.0, a);
        run.extend(2.0, a);
        assert!(run.jammed(2.0, 0.0, 2.0));
    }
}
