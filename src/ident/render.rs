//! What `depthhold identify` prints and writes: the report of each value with its interval, and the
//! `.parm` with the gains scaled to the new m_q.

use super::*;
use crate::params::{Key, key};
use std::fmt::Write as _;

/// The report printed for the user: each value with its interval, each fit's residual.
pub fn report(id: &Identified) -> String {
    let mut out = String::new();
    let why = match (id.window_given, id.relay_half_period_s) {
        (true, _) => "given".to_string(),
        (false, Some(h)) => format!("a tenth of the stern relay's half-period, {h:.1} s"),
        (false, None) => "no stern relay in the log to scale it by".to_string(),
    };
    let _ = writeln!(out, "smoothing window {:.2} s ({why})", id.window_s);
    for m in [Some(&id.pitch), id.surge.as_ref(), id.yaw.as_ref()]
        .into_iter()
        .flatten()
    {
        let f = &m.fit;
        let _ = writeln!(
            out,
            "{}: {} rows (two per instant), residual RMS {:.3e} of {:.3e} ({:.1} % explained), condition number {:.0}",
            m.model,
            f.samples,
            f.residual_rms,
            f.y_rms,
            100.0 * f.explained(),
            f.condition
        );
        for v in &m.values {
            let _ = writeln!(
                out,
                "  {:<14} {:>12.5} ± {:<10.3} {}",
                v.name, v.value, v.ci95, v.unit
            );
        }
    }
    for s in &id.skipped {
        let _ = writeln!(out, "not fitted: {s}");
    }
    out
}

/// Parameters that scale with m_q: the law's gains on x3, the robust gain, the adaptation
/// gain and the projection radius keep their closed-loop meaning per unit of inertia.
pub(super) const SCALE_WITH_MQ: [Key; 4] =
    [key::DH_K3, key::DH_CQ, key::DH_GAMMA, key::DH_TH_RADIUS];

/// The largest share of the stern plane's whole moment at DH_U0, `|F_s| u0² δ_max`, that the
/// robust gain DH_CQ is written at. Scaled with m_q alone, a heavy vehicle with weak fins got a
/// robust term that asked more than the plane's travel (the NPS AUV II: 3000 N m, 122 %), and
/// a kick of a few degrees set the plane banging between its limits in a pitch cycle
/// (docs/vehicles.md).
pub const CQ_SHARE: f64 = 0.6;

/// The `.parm` text of the identified values. With `current` (the parameters the vehicle
/// flew with) the gains of [`SCALE_WITH_MQ`] are scaled by the new m_q over its DH_MQ; Θ0
/// terms the fit does not determine, or determines no better than to ±50 %, are set to 0
/// (the adaptation finds them), and the damping of [`PITCH_DAMPING`] is written at the upper
/// end of its interval; DH_CQ is at most [`CQ_SHARE`] of the identified plane's moment.
pub fn render_parm(id: &Identified, current: Option<&ParamStore>, source: &str) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "# depthhold identify {source}");
    for line in report(id).lines() {
        let _ = writeln!(out, "# {line}");
    }
    for m in [Some(&id.pitch), id.surge.as_ref(), id.yaw.as_ref()]
        .into_iter()
        .flatten()
    {
        for v in &m.values {
            if PITCH_DAMPING.iter().any(|k| k.name() == v.name) {
                // At the interval's upper end, never above 0 (a fitted anti-damping is not
                // passed on): continuous in the interval, so no 50 % rule.
                let written = (v.value + v.ci95).min(0.0);
                let written = if written.is_nan() { 0.0 } else { written };
                let _ = writeln!(
                    out,
                    "# {} {} ± {}: written at its interval's upper end, at most 0 (the damping the law may cancel)",
                    v.name,
                    significant(v.value),
                    significant(v.ci95)
                );
                let _ = writeln!(out, "{:<16} {}", v.name, significant(written));
                continue;
            }
            if v.name.starts_with("DH_TH0_")
                && v.name != key::DH_TH0_SINT.name()
                && (v.ci95 > 0.5 * v.value.abs() || v.ci95.is_nan())
            {
                // A prior the log hardly determines is worse than none: a wrong Θ0 is where
                // the σ-modification pulls Θ̂ back to.
                let _ = writeln!(
                    out,
                    "# {} {} ± {}: not determined to 50 %, left to the adaptation",
                    v.name,
                    significant(v.value),
                    significant(v.ci95)
                );
                let _ = writeln!(out, "{:<16} 0", v.name);
                continue;
            }
            let _ = writeln!(out, "{:<16} {}", v.name, significant(v.value));
        }
    }
    for name in [
        key::DH_TH0_UDOT,
        key::DH_TH0_WDOT,
        key::DH_TH0_VP,
        key::DH_TH0_VR,
        key::DH_TH0_WABSW,
        key::DH_TH0_WQ,
        key::DH_TH0_Q,
        key::DH_TH0_RP,
    ] {
        let _ = writeln!(out, "{name:<16} 0");
    }
    if let Some(p) = current {
        let old = f64::from(p.get(key::DH_MQ));
        let ratio = id.pitch.values[0].value / old;
        let _ = writeln!(
            out,
            "# gains scaled with m_q: x {} (DH_MQ was {old})",
            significant(ratio)
        );
        let fs = id
            .pitch
            .values
            .iter()
            .find(|v| v.name == key::DH_FS.name())
            .map_or(f64::NAN, |v| v.value);
        let u0 = f64::from(p.get(key::DH_U0));
        let fin_max = f64::from(p.get(key::DH_FIN_MAX)).to_radians();
        let cq_max = CQ_SHARE * fs.abs() * u0 * u0 * fin_max;
        for name in SCALE_WITH_MQ {
            let scaled = f64::from(p.get(name)) * ratio;
            if name == key::DH_CQ && scaled > cq_max {
                let _ = writeln!(
                    out,
                    "# DH_CQ {} scaled: written at {:.0} % of the stern plane's moment at DH_U0 {u0} m/s, |DH_FS| u0^2 DH_FIN_MAX = {} N m",
                    significant(scaled),
                    100.0 * CQ_SHARE,
                    significant(cq_max / CQ_SHARE)
                );
                let _ = writeln!(out, "{name:<16} {}", significant(cq_max));
                continue;
            }
            let _ = writeln!(out, "{name:<16} {}", significant(scaled));
        }
    }
    out
}

/// The pitch-rate damping terms of Θ0. The law cancels Φᵀ Θ̂ / m̂_q through F̂_s / m̂_q, so
/// the loop keeps the part of the vehicle's damping it does not cancel: a Θ̂_uq / m̂_q as
/// strong as the vehicle's, with F̂_s / m̂_q 9 % weak (so all the law commands is 9 % larger),
/// cancels more than there is. On the NPS AUV II a fit of Θ_uq −22 771 ± 11 375 with m_q
/// 38 270 (−0.595 per m_q, the model file's −27 498 / 50 022 = −0.550) swung the stern plane
/// to its limits within 35 s of engaging in three flights of three through the SITL (offline,
/// without its delays, it held); its upper end, −11 397, held 10 + 5 sin 0.1 t at 2.8–3.2 cm
/// in three of three (the hand-entered set, whose Θ0 is half the model file's: 3.5–3.6 cm).
/// So they are written at the upper end of their 95 % interval, at most 0, and the
/// adaptation does the rest.
pub(super) const PITCH_DAMPING: [Key; 2] = [key::DH_TH0_UQ, key::DH_TH0_QABSQ];

/// Six significant digits, as a .parm holds them (f32).
pub(super) fn significant(v: f64) -> String {
    let s = format!("{v:.6e}");
    let parsed: f64 = s.parse().unwrap_or(v);
    format!("{}", parsed as f32)
}
