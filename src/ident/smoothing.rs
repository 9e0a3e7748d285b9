//! The smoothing of a log before it is differentiated: the Gaussian kernel's width from the relay's
//! half-period.

use super::*;

/// The smoothing kernel for a log whose stern relay switches every `half_period_s`: a tenth
/// of it, within 0.2–2 s ([`DEFAULT_WINDOW_S`] without a relay). The relay's corners carry
/// what tells the terms apart and a kernel much narrower than them passes the sensors' noise:
/// on two NPS AUV II logs (half-periods 10 s, neutral, and 12 s, 500 N light) 0.5 s gave m_q
/// 40 400 ± 19 300 and 50 500 ± 24 300, 1.0 s 45 500 ± 14 200 and 52 900 ± 14 700 (true
/// 50 022); REMUS's (4.1 s) m_q is the same at 0.4 and 0.5 s (8.05 ± 0.42, 8.01 ± 0.45). One
/// width serves every fit of the log (the yaw and surge phases too).
pub fn window_for(half_period_s: Option<f64>) -> f64 {
    half_period_s.map_or(DEFAULT_WINDOW_S, |h| {
        (WINDOW_PER_HALF_PERIOD * h).clamp(WINDOW_RANGE_S.0, WINDOW_RANGE_S.1)
    })
}

/// The median time (s) between switches of the stern command across the middle of its
/// range (the relay's trim ± its step, between its 5th and 95th percentiles: an outlier
/// does not move it) in the pitch phase's `samples`, within each stretch of the log without
/// a gap ([`log::segments`]); `None` with fewer than three such intervals.
pub(super) fn relay_half_period(samples: &[Sample]) -> Option<f64> {
    let mut sterns: Vec<f64> = samples.iter().map(|s| s.stern).collect();
    if sterns.is_empty() {
        return None;
    }
    sterns.sort_by(f64::total_cmp);
    let at = |p: f64| sterns[((sterns.len() - 1) as f64 * p).round() as usize];
    let trim = 0.5 * (at(0.05) + at(0.95));
    let mut halves = Vec::new();
    for segment in log::segments(samples, 0.5) {
        let mut switched: Option<f64> = None;
        for w in segment.windows(2) {
            if (w[0].stern > trim) != (w[1].stern > trim) {
                if let Some(t) = switched {
                    halves.push(w[1].t - t);
                }
                switched = Some(w[1].t);
            }
        }
    }
    if halves.len() < 3 {
        return None;
    }
    halves.sort_by(f64::total_cmp);
    Some(halves[halves.len() / 2])
}
