//! `demo.png`: four panels over vehicle time — true depth against the trajectory asked for and
//! the daemon's reference, the depth error with the settling band, true pitch against the
//! daemon's pitch command, and the true stern plane with its limit — drawn with the offline
//! simulator's page and panel code (and its bundled font). Owns the choice of panels only.

use super::summary::{Sample, Summary};
use crate::sim::{BLUE_, GREEN_, GREY, ORANGE, Panel, PlotError, RED_, draw_page, line};
use std::path::Path;

/// What the title and subtitle say besides the numbers.
#[derive(Debug, Clone)]
pub struct PlotLabels {
    pub law: String,
    pub speedup: f64,
    pub seed: u64,
    pub trajectory: String,
}

fn series(samples: &[Sample], f: impl Fn(&Sample) -> f64) -> Vec<(f64, f64)> {
    samples.iter().map(|s| (s.t, f(s))).collect()
}

fn constant(t1: f64, v: f64) -> Vec<(f64, f64)> {
    vec![(0.0, v), (t1, v)]
}

/// Draw `samples` with `summary`'s numbers in the title to `path`.
pub fn plot(
    samples: &[Sample],
    summary: &Summary,
    fin_max_deg: f64,
    labels: &PlotLabels,
    path: &Path,
) -> Result<(), PlotError> {
    if samples.is_empty() {
        return Err(PlotError::Empty);
    }
    let t1 = summary.end_at;
    let depth = series(samples, |s| s.depth);
    let target = series(samples, |s| s.target);
    let reference = series(samples, |s| s.reference);
    // The error from settling on: the dive itself would set the scale (a 10 m step).
    let settled = summary.settled_at.unwrap_or(f64::INFINITY);
    let error: Vec<(f64, f64)> = samples
        .iter()
        .filter(|s| s.t >= settled)
        .map(|s| (s.t, s.error()))
        .collect();
    let band_hi = constant(t1, summary.band_m);
    let band_lo = constant(t1, -summary.band_m);
    let pitch = series(samples, |s| s.pitch_deg);
    let pitch_cmd = series(samples, |s| s.pitch_cmd_deg);
    let stern = series(samples, |s| s.stern_deg);
    let lim_hi = constant(t1, fin_max_deg);
    let lim_lo = constant(t1, -fin_max_deg);
    let panels = vec![
        Panel {
            title: "Depth (down is deeper): the SITL's true depth, the trajectory asked for, the daemon's reference".into(),
            y_desc: "depth (m)",
            lines: vec![
                line("true depth", BLUE_, 2, false, &depth),
                line("target", GREY, 1, false, &target),
                line("daemon reference z_d", ORANGE, 2, true, &reference),
            ],
            depth_axis: true,
            x: None,
        },
        Panel {
            title: match summary.settled_at {
                Some(t) => format!(
                    "Depth error = true depth − target, after the dive (from {t:.1} s), settling band ±{:.0} cm",
                    100.0 * summary.band_m
                ),
                None => "Depth error: the dive never settled".to_string(),
            },
            y_desc: "error (m)",
            lines: vec![
                line("error", RED_, 2, false, &error),
                line("settling band", GREY, 1, true, &band_hi),
                line("", GREY, 1, true, &band_lo),
            ],
            depth_axis: false,
            x: None,
        },
        Panel {
            title: "Pitch (nose up positive)".into(),
            y_desc: "pitch (deg)",
            lines: vec![
                line("true pitch", BLUE_, 2, false, &pitch),
                line("daemon pitch command", GREEN_, 1, false, &pitch_cmd),
            ],
            depth_axis: false,
            x: None,
        },
        Panel {
            title: "Stern plane (δs > 0 noses down), as the SITL moved it".into(),
            y_desc: "stern plane (deg)",
            lines: vec![
                line("true δs", BLUE_, 2, false, &stern),
                line("limit", RED_, 1, true, &lim_hi),
                line("", RED_, 1, true, &lim_lo),
            ],
            depth_axis: false,
            x: None,
        },
    ];
    draw_page(
        path,
        &title(summary, labels),
        &subtitle(labels),
        &panels,
        t1,
    )
}

fn title(summary: &Summary, labels: &PlotLabels) -> String {
    let after = summary
        .after_dive
        .map_or("no settled hold".to_string(), |w| {
            format!("RMS {:.1} cm after the dive", 100.0 * w.rms_m)
        });
    let settle = summary
        .settling_s()
        .map_or("never settled".to_string(), |s| {
            format!("settled in {s:.1} s")
        });
    let sat = summary.after_dive.map_or(0.0, |w| w.fin_saturated_pct);
    format!(
        "depthhold demo — {} over MAVLink: {after}, {settle}, fins saturated {sat:.1} %",
        labels.law
    )
}

fn subtitle(labels: &PlotLabels) -> String {
    format!(
        "REMUS 100 SITL at ×{} (seed {}); target {}; depth below the surface the daemon zeroed its pressure sensor at",
        labels.speedup, labels.seed, labels.trajectory
    )
}
