//! The demo's numbers, from its record of the SITL's true state: per phase the RMS and the
//! largest depth error and the share of time the stern plane sat at its limit, the settling
//! time of the dive, and the verdict (held or not). Pure arithmetic over samples, and the
//! summary table's text. Owns these definitions:
//!
//! - error `e = depth − target`, where depth is the vehicle's true depth below the surface the
//!   daemon zeroed its pressure sensor at, and target the trajectory the ground station asked
//!   for (DH_DEPTH, then DH_DEPTH + A sin(ω (t − t_sine)) from the instant DH_TRAJ = 1 was sent);
//! - settling time: from engaging, the earliest instant after which |e| stays within the band
//!   (2 % of the dive, never under [`MIN_BAND_M`]) until the sine starts (or the run ends);
//! - the phases of the table: the dive (engaging → settled), the hold (settled → the sine's
//!   start), joining the sine (→ the earliest instant after which |e| stays within the band to
//!   the end: the reference starts from the measured depth and catches the sine under its rate
//!   limits), the sine (→ the disarm: samples taken after it, phase `End`, are recorded but
//!   never scored);
//! - "after the dive": the hold from settling and the sine once joined — the two transitions
//!   (the dive and joining the sine) have rows of their own and are left out. The run held
//!   depth when the dive settled, the sine (if it started) was joined, and the RMS error after
//!   the dive is under [`HELD_RMS_M`].

use std::fmt::Write as _;

/// The RMS error after the dive under which depth counts as held (m).
pub const HELD_RMS_M: f64 = 0.10;
/// Narrowest settling band (m).
pub const MIN_BAND_M: f64 = 0.05;
/// The stern plane counts as saturated this close to its limit (deg).
pub const SATURATION_MARGIN_DEG: f64 = 0.05;

/// Where the run was when a sample was taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Before the daemon engaged: calibration, configuration, arming.
    Start,
    /// Engaged, holding DH_DEPTH (the dive, then the hold).
    Hold,
    /// Following the sine.
    Sine,
    /// After the flight: disarming, the daemon's shutdown. Recorded, never scored.
    End,
}

impl Phase {
    pub fn name(self) -> &'static str {
        match self {
            Self::Start => "start",
            Self::Hold => "hold",
            Self::Sine => "sine",
            Self::End => "end",
        }
    }
}

/// One sample of the true state (and of the daemon's log, joined by vehicle time).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Vehicle time (s since the SITL booted).
    pub t: f64,
    pub phase: Phase,
    /// DH_STATE: 0 IDLE, 1 ENGAGED, 2 FAILSAFE.
    pub state: u8,
    /// True depth below the zeroed surface (m).
    pub depth: f64,
    /// The trajectory asked for (m); NaN before engaging.
    pub target: f64,
    /// The daemon's reference z_d and depth estimate (m), NaN where its log has no tick.
    pub reference: f64,
    pub estimate: f64,
    /// True pitch and the daemon's pitch command (deg).
    pub pitch_deg: f64,
    pub pitch_cmd_deg: f64,
    /// True stern-plane angle (deg, > 0 noses down) and the PWM on its output.
    pub stern_deg: f64,
    pub stern_pwm: u16,
    /// True surge speed (m/s).
    pub speed: f64,
}

impl Sample {
    pub fn error(&self) -> f64 {
        self.depth - self.target
    }
}

/// The numbers of one stretch of the run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Window {
    pub from: f64,
    pub to: f64,
    pub rms_m: f64,
    pub max_abs_m: f64,
    pub fin_saturated_pct: f64,
    pub samples: usize,
}

impl Window {
    fn of(samples: &[Sample], from: f64, to: f64, fin_max_deg: f64) -> Option<Self> {
        Self::of_spans(samples, &[(from, to)], fin_max_deg)
    }

    /// Over the samples in any of `spans` (each `[from, to]`, in time order); `from` and `to`
    /// are the first span's start and the last span's end.
    fn of_spans(samples: &[Sample], spans: &[(f64, f64)], fin_max_deg: f64) -> Option<Self> {
        let (from, to) = (spans.first()?.0, spans.last()?.1);
        let inside: Vec<&Sample> = samples
            .iter()
            .filter(|s| s.target.is_finite() && spans.iter().any(|&(a, b)| s.t >= a && s.t <= b))
            .collect();
        if inside.is_empty() {
            return None;
        }
        let n = inside.len() as f64;
        let sum_sq: f64 = inside.iter().map(|s| s.error().powi(2)).sum();
        let max_abs = inside.iter().map(|s| s.error().abs()).fold(0.0, f64::max);
        let saturated = inside
            .iter()
            .filter(|s| s.stern_deg.abs() >= fin_max_deg - SATURATION_MARGIN_DEG)
            .count();
        Some(Self {
            from,
            to,
            rms_m: (sum_sq / n).sqrt(),
            max_abs_m: max_abs,
            fin_saturated_pct: 100.0 * saturated as f64 / n,
            samples: inside.len(),
        })
    }
}

/// Everything the summary table says.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// Vehicle times of engaging, of the sine's start and of the last sample.
    pub engaged_at: Option<f64>,
    pub sine_at: Option<f64>,
    pub end_at: f64,
    /// The dive's size (m) and the settling band (m).
    pub dive_m: f64,
    pub band_m: f64,
    /// Vehicle time from which |e| stayed within the band in the hold (absolute).
    pub settled_at: Option<f64>,
    /// Vehicle time from which |e| stayed within the band on the sine (absolute).
    pub sine_joined_at: Option<f64>,
    pub dive: Option<Window>,
    pub hold: Option<Window>,
    pub joining: Option<Window>,
    pub sine: Option<Window>,
    pub after_dive: Option<Window>,
    /// Samples taken in FAILSAFE after engaging.
    pub failsafe_samples: usize,
}

/// The first time from which every sample of `part` stays within `band`, if the last does.
fn settles(part: &[&Sample], band: f64) -> Option<f64> {
    match part.iter().rposition(|s| s.error().abs() > band) {
        None => part.first().map(|s| s.t),
        Some(i) => part.get(i + 1).map(|s| s.t),
    }
}

impl Summary {
    /// The summary of `samples` (in time order), taken with the stern-plane limit `fin_max_deg`;
    /// the dive started from `start_depth` m.
    pub fn of(samples: &[Sample], start_depth: f64, fin_max_deg: f64) -> Self {
        let end_at = samples
            .iter()
            .rev()
            .find(|s| s.phase != Phase::End)
            .map_or(0.0, |s| s.t);
        let engaged_at = samples
            .iter()
            .find(|s| !matches!(s.phase, Phase::Start | Phase::End))
            .map(|s| s.t);
        let sine_at = samples.iter().find(|s| s.phase == Phase::Sine).map(|s| s.t);
        let of_phase =
            |p: Phase| -> Vec<&Sample> { samples.iter().filter(|s| s.phase == p).collect() };
        let hold = of_phase(Phase::Hold);
        let dive_m = hold.first().map_or(0.0, |s| (s.target - start_depth).abs());
        let band_m = (0.02 * dive_m).max(MIN_BAND_M);
        let settled_at = settles(&hold, band_m);
        let sine_joined_at = settles(&of_phase(Phase::Sine), band_m);
        // A phase's window ends just before the next one's first sample.
        const BEFORE: f64 = 1e-6;
        let hold_end = sine_at.map_or(end_at, |t| t - BEFORE);
        let window = |from: Option<f64>, to: Option<f64>| match (from, to) {
            (Some(f), Some(t)) => Window::of(samples, f, t, fin_max_deg),
            _ => None,
        };
        Self {
            engaged_at,
            sine_at,
            end_at,
            dive_m,
            band_m,
            settled_at,
            sine_joined_at,
            dive: window(
                engaged_at,
                settled_at.map(|t| t - BEFORE).or(Some(hold_end)),
            ),
            hold: window(settled_at, Some(hold_end)),
            joining: window(sine_at, sine_joined_at.map(|t| t - BEFORE).or(Some(end_at))),
            sine: window(sine_joined_at, Some(end_at)),
            after_dive: match (settled_at, sine_at, sine_joined_at) {
                (Some(settled), None, _) => Window::of(samples, settled, end_at, fin_max_deg),
                (Some(settled), Some(_), Some(joined)) => Window::of_spans(
                    samples,
                    &[(settled, hold_end), (joined, end_at)],
                    fin_max_deg,
                ),
                _ => None,
            },
            failsafe_samples: samples
                .iter()
                .filter(|s| matches!(s.phase, Phase::Hold | Phase::Sine) && s.state == 2)
                .count(),
        }
    }

    /// Seconds from engaging to settling.
    pub fn settling_s(&self) -> Option<f64> {
        Some(self.settled_at? - self.engaged_at?)
    }

    /// Depth was held: the dive settled, the sine (if any) was joined, and the RMS error
    /// after the dive is under [`HELD_RMS_M`].
    pub fn held(&self) -> bool {
        self.after_dive.is_some_and(|w| w.rms_m < HELD_RMS_M)
    }

    /// The table, one line per row, ending with a newline.
    pub fn table(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "  {:<16} {:>8} {:>8} {:>11} {:>12} {:>15}",
            "", "from", "to", "RMS error", "max |error|", "fins saturated"
        );
        let rows = [
            ("dive", self.dive, false),
            ("hold", self.hold, true),
            ("joining the sine", self.joining, true),
            ("sine", self.sine, true),
            ("after the dive¹", self.after_dive, true),
        ];
        for (name, w, errors) in rows {
            match w {
                Some(w) if errors => {
                    let _ = writeln!(
                        s,
                        "  {:<16} {:>6.1} s {:>6.1} s {:>8.2} cm {:>9.2} cm {:>13.1} %",
                        name,
                        w.from,
                        w.to,
                        100.0 * w.rms_m,
                        100.0 * w.max_abs_m,
                        w.fin_saturated_pct
                    );
                }
                Some(w) => {
                    let _ = writeln!(
                        s,
                        "  {:<16} {:>6.1} s {:>6.1} s {:>11} {:>12} {:>13.1} %",
                        name, w.from, w.to, "—", "—", w.fin_saturated_pct
                    );
                }
                None => {
                    let _ = writeln!(s, "  {name:<16} {:>8}", "—");
                }
            }
        }
        let settling = match self.settling_s() {
            Some(t) => format!(
                "{t:.1} s after engaging (|error| within {:.0} cm of the {:.1} m dive's target)",
                100.0 * self.band_m,
                self.dive_m
            ),
            None => format!(
                "never (|error| not within {:.0} cm by the end of the hold)",
                100.0 * self.band_m
            ),
        };
        let _ = writeln!(s, "  {:<16} {settling}", "settling time");
        let _ = writeln!(
            s,
            "  ¹ the hold from settling and the sine once joined (the two transitions left out)"
        );
        if self.failsafe_samples > 0 {
            let _ = writeln!(
                s,
                "  {:<16} {} samples in FAILSAFE after engaging",
                "failsafe", self.failsafe_samples
            );
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(t: f64, phase: Phase, depth: f64, target: f64, stern_deg: f64) -> Sample {
        Sample {
            t,
            phase,
            state: u8::from(phase != Phase::Start),
            depth,
            target,
            reference: f64::NAN,
            estimate: f64::NAN,
            pitch_deg: 0.0,
            pitch_cmd_deg: 0.0,
            stern_deg,
            stern_pwm: 1500,
            speed: 1.5,
        }
    }

    /// Surface until 2 s, a linear dive to 10 m by 22 s, a hold with a ±3 cm wobble, a sine
    /// from 60 s tracked with a 4 cm offset; the fins at their limit during the first 5 s.
    fn run() -> Vec<Sample> {
        let mut v = Vec::new();
        for k in 0..=1200 {
            let t = k as f64 * 0.1;
            let (phase, target, depth) = if t < 2.0 {
                (Phase::Start, f64::NAN, 0.0)
            } else if t < 60.0 {
                let d = ((t - 2.0) / 2.0).min(10.0);
                let wobble = if t > 22.0 {
                    0.03 * (t * 3.0).sin()
                } else {
                    0.0
                };
                (Phase::Hold, 10.0, d + wobble)
            } else {
                let z = 10.0 + 2.0 * (0.1 * (t - 60.0)).sin();
                (Phase::Sine, z, z + 0.04)
            };
            let stern = if (2.0..7.0).contains(&t) { 15.0 } else { 1.0 };
            v.push(sample(t, phase, depth, target, stern));
        }
        v
    }

    #[test]
    fn phases_settling_and_errors() {
        let s = Summary::of(&run(), 0.0, 15.0);
        assert_eq!(s.engaged_at, Some(2.0));
        assert!((s.sine_at.unwrap() - 60.0).abs() < 0.11);
        assert!((s.dive_m - 10.0).abs() < 1e-9);
        assert!((s.band_m - 0.2).abs() < 1e-9);
        // The linear dive enters the 20 cm band at 9.8 m, i.e. t = 21.6 s.
        let settle = s.settling_s().unwrap();
        assert!((settle - 19.7).abs() < 0.15, "{settle}");
        let after = s.after_dive.unwrap();
        assert!(after.max_abs_m <= 0.2 + 1e-9 && after.max_abs_m >= 0.04);
        assert_eq!(after.from, s.settled_at.unwrap());
        let sine = s.sine.unwrap();
        assert!((sine.rms_m - 0.04).abs() < 1e-9 && (sine.max_abs_m - 0.04).abs() < 1e-9);
        assert_eq!(sine.fin_saturated_pct, 0.0);
        // 5 s of the 19.7 s dive at the limit, none in the hold.
        let dive = s.dive.unwrap();
        assert!(
            (dive.fin_saturated_pct - 100.0 * 50.0 / 198.0).abs() < 1.0,
            "{dive:?}"
        );
        assert_eq!(s.hold.unwrap().fin_saturated_pct, 0.0);
        // The sine is tracked within the band from its first sample.
        assert_eq!(s.sine_joined_at, s.sine_at);
        assert!(s.held());
        let text = s.table();
        assert!(text.contains("after the dive") && text.contains("settling time"));
        assert!(text.contains("4.00 cm"), "{text}");
    }

    #[test]
    fn a_hold_that_never_settles_is_not_held() {
        let mut v = run();
        for s in v
            .iter_mut()
            .filter(|s| s.phase == Phase::Hold && s.t > 50.0)
        {
            s.depth = s.target + 0.5;
        }
        v.retain(|s| s.phase != Phase::Sine);
        let s = Summary::of(&v, 0.0, 15.0);
        assert_eq!(s.settled_at, None);
        assert!(s.after_dive.is_none());
        assert!(!s.held());
        assert!(s.table().contains("never"));
    }

    #[test]
    fn joining_the_sine_has_its_own_row_and_is_left_out_of_the_verdict() {
        let mut v = run();
        // The first 5 s of the sine lag by 50 cm, then it is tracked within 1 cm.
        for s in v.iter_mut().filter(|s| s.phase == Phase::Sine) {
            s.depth = s.target + if s.t < 65.0 { 0.5 } else { 0.01 };
        }
        let s = Summary::of(&v, 0.0, 15.0);
        let joined = s.sine_joined_at.unwrap();
        assert!((joined - 65.0).abs() < 0.11, "{joined}");
        let joining = s.joining.unwrap();
        assert!((joining.rms_m - 0.5).abs() < 0.02, "{joining:?}");
        assert!((s.sine.unwrap().rms_m - 0.01).abs() < 1e-9);
        let after = s.after_dive.unwrap();
        assert!(after.max_abs_m < 0.2 && after.rms_m < 0.05, "{after:?}");
        assert_eq!(
            after.samples,
            s.hold.unwrap().samples + s.sine.unwrap().samples
        );
        assert!(s.held());
        // A sine never joined is not a hold.
        for s in v.iter_mut().filter(|s| s.phase == Phase::Sine) {
            s.depth = s.target + 0.5;
        }
        let s = Summary::of(&v, 0.0, 15.0);
        assert!(s.sine_joined_at.is_none() && s.after_dive.is_none() && !s.held());
    }

    #[test]
    fn what_follows_the_disarm_is_not_scored() {
        let mut v = run();
        let end = v.last().unwrap().t;
        let held = Summary::of(&v, 0.0, 15.0);
        // Disarmed: the vehicle drifts 80 cm off the sine while the daemon shuts down.
        for k in 1..=100 {
            let t = end + 0.1 * f64::from(k);
            v.push(sample(t, Phase::End, 9.2, 10.0, 0.0));
        }
        let s = Summary::of(&v, 0.0, 15.0);
        assert_eq!(s.end_at, end);
        assert_eq!(s.sine_joined_at, held.sine_joined_at);
        assert_eq!(s.after_dive, held.after_dive);
        assert!(s.held());
    }

    #[test]
    fn a_large_error_after_settling_is_not_held() {
        let mut v = run();
        // Within the band (so joined) but 15 cm off all along the sine.
        for s in v.iter_mut().filter(|s| s.phase == Phase::Sine) {
            s.depth = s.target + 0.15;
        }
        let s = Summary::of(&v, 0.0, 15.0);
        assert!(s.settled_at.is_some() && s.sine_joined_at.is_some());
        assert!(s.after_dive.unwrap().rms_m > HELD_RMS_M);
        assert!(!s.held());
    }
}
