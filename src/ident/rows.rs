//! The rows of a fit: the rate and the regressors through one Gaussian kernel, the fins through
//! their lag and slew, each row's instruments from the other half of the samples.

use super::*;

/// The rows of a fit and their instruments.
pub(super) struct Rows {
    pub(super) x: Vec<Vec<f64>>,
    pub(super) z: Vec<Vec<f64>>,
    pub(super) y: Vec<f64>,
}

/// Rows of the fit, every FIT_SPACING_S of each segment: the rate and the regressors (`row`
/// of each sample, the fins through their lag and slew) through one Gaussian kernel G of
/// standard deviation `window_s` / 2 — y = (G′ ∗ rate), the exact derivative of the smoothed
/// rate, against x = (G ∗ regressors). The same kernel on both sides, so a noise-free log of
/// the model fits it exactly, relay corners included (a smoothed derivative and smoothed
/// regressors of different kernels would not), and every sample averages the noise.
///
/// Each instant gives two rows, one from the even samples and one from the odd: each row's
/// instruments are its regressors from the other half, the same motion with sensor noise
/// independent of its own as long as that noise is white at the tick rate ([`fit::instrumented`];
/// a signal held over several ticks, or filtered, shares its noise and the bias comes back).
pub(super) fn rows(
    samples: &[Sample],
    opts: &Options,
    rate: impl Fn(&Sample) -> f64,
    row: impl Fn(&Sample, f64, f64) -> Vec<f64>,
) -> Rows {
    let sigma = 0.5 * opts.window();
    let reach = 3.0 * sigma;
    let mut out = Rows {
        x: Vec::new(),
        z: Vec::new(),
        y: Vec::new(),
    };
    for seg in log::segments(samples, 0.5) {
        let fins = fin_positions(seg, opts);
        let regressors: Vec<Vec<f64>> = seg
            .iter()
            .zip(&fins)
            .map(|(s, &(stern, rudder))| row(s, stern, rudder))
            .collect();
        // Each sample's share of time: half the gaps either side.
        let n = seg.len();
        let share: Vec<f64> = (0..n)
            .map(|k| 0.5 * (seg[(k + 1).min(n - 1)].t - seg[k.saturating_sub(1)].t))
            .collect();
        let (first, last) = (seg[0].t, seg[n - 1].t);
        let width = regressors.first().map_or(0, Vec::len);
        let mut next = f64::NEG_INFINITY;
        let mut lo = 0;
        for i in 0..n {
            let t = seg[i].t;
            if t < first + reach || t > last - reach || t < next {
                continue;
            }
            next = t + FIT_SPACING_S;
            while seg[lo].t < t - reach {
                lo += 1;
            }
            // [even, odd]: the smoothed regressors, the smoothed rate's slope, the weight.
            let mut mean = [vec![0.0; width], vec![0.0; width]];
            let (mut slope, mut weight, mut count) = ([0.0; 2], [0.0; 2], [0usize; 2]);
            for k in lo..n {
                let tau = t - seg[k].t;
                if tau < -reach {
                    break;
                }
                let half = k % 2;
                let g = (-0.5 * (tau / sigma).powi(2)).exp() * share[k];
                weight[half] += g;
                count[half] += 1;
                slope[half] += rate(&seg[k]) * (-tau / (sigma * sigma)) * g;
                for (m, a) in mean[half].iter_mut().zip(&regressors[k]) {
                    *m += a * g;
                }
            }
            // A slope needs samples either side of the instant in each half.
            if weight.iter().any(|&w| w <= 0.0) || count.iter().any(|&c| c < MIN_HALF_SAMPLES) {
                continue;
            }
            let smoothed =
                |h: usize| -> Vec<f64> { mean[h].iter().map(|m| m / weight[h]).collect() };
            for h in 0..2 {
                out.x.push(smoothed(h));
                out.z.push(smoothed(1 - h));
                out.y.push(slope[h] / weight[h]);
            }
        }
    }
    out
}

/// Where the fins are at each sample: the command a tick sends acts from that tick on (the
/// daemon commands after it has read the sample), so the fin at sample k has followed the
/// commands up to k − 1 through a first-order lag and a slew limit.
pub(super) fn fin_positions(seg: &[Sample], opts: &Options) -> Vec<(f64, f64)> {
    let (mut stern, mut rudder) = (seg[0].stern, seg[0].rudder);
    let mut out = Vec::with_capacity(seg.len());
    for (k, s) in seg.iter().enumerate() {
        if k > 0 {
            let before = &seg[k - 1];
            let dt = s.t - before.t;
            let a = if opts.fin_lag_s > 0.0 {
                1.0 - (-dt / opts.fin_lag_s).exp()
            } else {
                1.0
            };
            let slew = if opts.fin_rate > 0.0 {
                opts.fin_rate * dt
            } else {
                f64::INFINITY
            };
            let toward = |at: f64, command: f64| at + (a * (command - at)).clamp(-slew, slew);
            stern = toward(stern, before.stern);
            rudder = toward(rudder, before.rudder);
        }
        out.push((stern, rudder));
    }
    out
}

pub(super) fn checked(
    window_s: f64,
    model: &'static str,
    terms: &[&'static str],
    fly: &'static str,
    rows: &Rows,
) -> Result<Fit, IdentError> {
    let mut f = fit::instrumented(&rows.x, &rows.z, &rows.y)
        .map_err(|source| IdentError::Fit { model, source })?;
    // Overlapping intervals share their samples' noise, and the two rows of an instant (even
    // and odd samples) share whatever the model leaves out.
    let overlap = (2.0 * (window_s / FIT_SPACING_S).max(1.0)).sqrt();
    for c in &mut f.ci95 {
        *c *= overlap;
    }
    if f.condition > CONDITION_MAX || !f.condition.is_finite() {
        return Err(IdentError::NotExcited {
            model,
            term: terms[f.weakest],
            condition: f.condition,
            max: CONDITION_MAX,
            fly,
        });
    }
    Ok(f)
}
