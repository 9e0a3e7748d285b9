//! The PNG of a run's log: the daemon's depth against its reference, the error, pitch and its
//! command, the stern plane with its limit, the heave-bias estimate d̂, how far Θ̂ moved from
//! its prior, and the supervisor's state (the failsafes and engagements as steps). Drawn with
//! the simulator's page and panel code. Owns the choice of panels only.

use super::{RunLog, phases, transitions};
use crate::sim::{BLUE_, GREEN_, GREY, ORANGE, Panel, PlotError, RED_, draw_page, line};
use std::path::Path;

fn series(log: &RunLog, f: impl Fn(&super::Tick) -> f64) -> Vec<(f64, f64)> {
    log.ticks
        .iter()
        .map(|k| (k.t, f(k)))
        .filter(|(_, v)| v.is_finite())
        .collect()
}

/// The state as a number for its panel: 0 IDLE, 1 ENGAGED, 2 a failsafe.
fn state_level(state: &str) -> f64 {
    match state {
        "IDLE" => 0.0,
        "ENGAGED" => 1.0,
        _ => 2.0,
    }
}

/// Draw `log` to `path`, the stern plane's limit at `fin_max_deg`.
pub fn plot(log: &RunLog, fin_max_deg: f64, path: &Path) -> Result<(), PlotError> {
    if log.ticks.is_empty() {
        return Err(PlotError::Empty);
    }
    let t0 = log.ticks[0].t;
    // Time from the log's first tick.
    let shift = |v: Vec<(f64, f64)>| -> Vec<(f64, f64)> {
        v.into_iter().map(|(t, y)| (t - t0, y)).collect()
    };
    let t1 = log.ticks[log.ticks.len() - 1].t - t0;
    let depth = shift(series(log, |k| k.z));
    let reference = shift(series(log, |k| k.z_d));
    // The error of each engagement, a line of its own (not joined across the gaps).
    let mut engagements: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut previous = "";
    for k in &log.ticks {
        if k.state == "ENGAGED" {
            if previous != "ENGAGED" {
                engagements.push(Vec::new());
            }
            let e = k.z - k.z_d;
            if let (Some(seg), true) = (engagements.last_mut(), e.is_finite()) {
                seg.push((k.t - t0, e));
            }
        }
        previous = &k.state;
    }
    let pitch = shift(series(log, |k| k.pitch_deg));
    let pitch_cmd = shift(series(log, |k| k.theta_cmd_deg));
    let stern = shift(series(log, |k| k.stern_deg));
    let lim_hi = vec![(0.0, fin_max_deg), (t1, fin_max_deg)];
    let lim_lo = vec![(0.0, -fin_max_deg), (t1, -fin_max_deg)];
    let d_hat = shift(series(log, |k| 100.0 * k.d_hat));
    let theta = shift(series(log, |k| 100.0 * k.theta_dev));
    // The state as steps: each change drawn as a vertical edge.
    let mut state = Vec::new();
    for (t, s) in transitions(log) {
        let level = state_level(&s);
        if let Some(&(_, prev)) = state.last() {
            state.push((t - t0, prev));
        }
        state.push((t - t0, level));
    }
    if let Some(&(_, last)) = state.last() {
        state.push((t1, last));
    }
    let panels = vec![
        Panel {
            title: "Depth (down is deeper): the daemon's estimate and its reference z_d".into(),
            y_desc: "depth (m)",
            lines: vec![
                line("depth (daemon)", BLUE_, 2, false, &depth),
                line("reference z_d", ORANGE, 2, true, &reference),
            ],
            depth_axis: true,
            x: None,
        },
        Panel {
            title: "Depth − reference while ENGAGED".into(),
            y_desc: "error (m)",
            lines: engagements
                .iter()
                .enumerate()
                .map(|(i, seg)| line(if i == 0 { "error" } else { "" }, RED_, 2, false, seg))
                .collect(),
            depth_axis: false,
            x: None,
        },
        Panel {
            title: "Pitch (nose up positive) and the law's pitch command".into(),
            y_desc: "pitch (deg)",
            lines: vec![
                line("pitch", BLUE_, 2, false, &pitch),
                line("pitch command", GREEN_, 1, false, &pitch_cmd),
            ],
            depth_axis: false,
            x: None,
        },
        Panel {
            title: format!("Stern plane commanded (δs > 0 noses down), limit ±{fin_max_deg:.0}°"),
            y_desc: "stern plane (deg)",
            lines: vec![
                line("δs", BLUE_, 2, false, &stern),
                line("limit", RED_, 1, true, &lim_hi),
                line("", RED_, 1, true, &lim_lo),
            ],
            depth_axis: false,
            x: None,
        },
        Panel {
            title: "Heave-bias estimate d̂ of step 1 (the depth rate the pitch does not explain)"
                .into(),
            y_desc: "d̂ (cm/s)",
            lines: vec![line("d̂", ORANGE, 2, false, &d_hat)],
            depth_axis: false,
            x: None,
        },
        Panel {
            title: "Θ̂'s distance from its prior Θ0, |Θ̂ − Θ0| / |Θ0| (the adaptation's work)".into(),
            y_desc: "Θ̂ moved (%)",
            lines: vec![line("|Θ̂ − Θ0| / |Θ0|", GREEN_, 2, false, &theta)],
            depth_axis: false,
            x: None,
        },
        Panel {
            title: "Supervisor: 0 IDLE, 1 ENGAGED, 2 FAILSAFE (each change a step)".into(),
            y_desc: "state",
            lines: vec![line("state", GREY, 2, false, &state)],
            depth_axis: false,
            x: None,
        },
    ];
    let engaged: Vec<_> = phases(log, fin_max_deg)
        .into_iter()
        .filter(|p| p.state == "ENGAGED")
        .collect();
    let failsafes = transitions(log)
        .iter()
        .filter(|(_, s)| s.starts_with("FAILSAFE"))
        .count();
    let best = engaged.iter().max_by(|a, b| a.ticks.cmp(&b.ticks)).map_or(
        "never engaged".to_string(),
        |p| {
            format!(
                "longest hold {:.0} s: RMS {:.2} cm, fins at the limit {:.1} %",
                p.to - p.from,
                100.0 * p.rms_m,
                100.0 * p.saturated
            )
        },
    );
    let title = format!(
        "depthhold run — {best}; {} engagement(s), {failsafes} failsafe(s)",
        engaged.len()
    );
    let subtitle = format!(
        "{} — vehicle time from {t0:.1} s; the daemon's estimate, not the truth",
        log.path.display()
    );
    draw_page(path, &title, &subtitle, &panels, t1)
}
