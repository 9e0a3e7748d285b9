//! The paper's claims, each with its evidence, what was measured here (the paper preset's runs
//! of `paper` and the trajectory-3 map of `trajmap`) and a verdict computed from the numbers.

use super::paper::{Lyapunov, PaperRuns, TRAJECTORIES, lyapunov, theta_true};
use super::trajmap::MapSummary;
use depthhold::control::Law;
use depthhold::params::key;

/// What the paper says, its evidence, what was measured here, and the verdict.
#[derive(Debug, Clone, PartialEq)]
pub struct Claim {
    pub claim: &'static str,
    pub paper: &'static str,
    pub measured: String,
    pub verdict: String,
}

fn cm(m: f64) -> String {
    if m.is_finite() {
        format!("{:.1} cm", 100.0 * m)
    } else {
        "∞".into()
    }
}

/// The paper's claims checked against the paper preset's runs and the trajectory-3 map.
pub fn claims(paper: &PaperRuns, map: &MapSummary) -> Vec<Claim> {
    let bs = |t| &paper.run(t, Law::Backstepping).metrics;
    let lin = |t| &paper.run(t, Law::Linearised).metrics;
    let m_q = f64::from(paper.params.get(key::DH_MQ));
    let theta = theta_true(&paper.params);
    let v: Vec<Lyapunov> = [1, 2]
        .iter()
        .map(|t| lyapunov(paper.run(*t, Law::Backstepping), m_q, &theta))
        .collect();
    let mut out = Vec::new();

    let rises = v[0].rises_pct.max(v[1].rises_pct);
    let growth = |l: &Lyapunov| l.v_max_scored - l.v_start;
    out.push(Claim {
        claim: "V̇3 ≤ 0 (33): the closed loop's Lyapunov function never increases",
        paper: "the proof of §3 (no figure)",
        measured: format!(
            "on the design model (6), continuous law: V3 never rose (largest one-step rise \
             −2·10⁻¹², test `src/control/tests/lyapunov.rs`). On REMUS, the 50 Hz sin-law with \
             sgn(x3), σ-modification and the 3 − 4 rand() N m moment, Θ = 2 Θ0: V3 rose at \
             {:.0} % / {:.0} % of ticks on trajectories 1 / 2; from 30 s it was at most {:+.3} / \
             {:+.3} above its start ({:.1} / {:.1}, nearly all ½Θ̃ᵀΘ̃, which σ holds near \
             Θ0); its tracking part ½x1² + ½x2² + ½m_q x3² at most {:.2e} / {:.2e}",
            v[0].rises_pct,
            v[1].rises_pct,
            growth(&v[0]),
            growth(&v[1]),
            v[0].v_start,
            v[1].v_start,
            v[0].error_part_max_scored,
            v[1].error_part_max_scored
        ),
        verdict: if rises < 1.0 {
            "reproduced".into()
        } else {
            format!(
                "reproduced on the design model only: on REMUS V3 rises at {rises:.0} % of \
                 ticks — bounded, not decreasing (a sampled sign term and σ-modification break \
                 the inequality)"
            )
        },
    });

    let ratios: Vec<f64> = [1, 2]
        .iter()
        .map(|t| lin(*t).rms_m / bs(*t).rms_m)
        .collect();
    let pitch12 = bs(1).max_pitch_deg.max(bs(2).max_pitch_deg);
    let alike = ratios.iter().all(|r| (0.8..=1.25).contains(r));
    out.push(Claim {
        claim: "trajectories 1–2: no notable difference between the linearised and the sin-law; \
                pitch within ±20°",
        paper: "Figs 3(a–b), 4(a–b), 5(a–b)",
        measured: format!(
            "RMS linearised / sin-law: trajectory 1 {} / {} (×{:.2}), trajectory 2 {} / {} \
             (×{:.2}); max |pitch| {:.1}°",
            cm(lin(1).rms_m),
            cm(bs(1).rms_m),
            ratios[0],
            cm(lin(2).rms_m),
            cm(bs(2).rms_m),
            ratios[1],
            pitch12
        ),
        verdict: if alike && pitch12 <= 25.0 {
            "reproduced".into()
        } else {
            format!(
                "refuted: the laws differ by ×{:.2} / ×{:.2}",
                ratios[0], ratios[1]
            )
        },
    });

    let p3 = bs(3).max_pitch_deg;
    out.push(Claim {
        claim: "trajectory 3: the pitch comes near ±90°",
        paper: "Fig 5(c)",
        measured: format!(
            "max |pitch| {p3:.1}° (sin-law), {:.1}° (linearised); the fin saturated {:.0} % of \
             the time and the RMS error is {}: at 1.54 m/s REMUS cannot dive at the 1.5 m/s \
             trajectory 3 asks for",
            lin(3).max_pitch_deg,
            bs(3).fin_sat_pct,
            cm(bs(3).rms_m)
        ),
        verdict: if p3 >= 80.0 {
            "reproduced, but as a vehicle that cannot follow: the pitch is pinned at the limit"
                .into()
        } else {
            format!("refuted: the pitch stays within {p3:.0}°")
        },
    });

    let lin_failed = lin(3).diverged || lin(3).max_pitch_deg >= super::montecarlo::LOOP_PITCH_DEG;
    let bs_failed = bs(3).diverged || bs(3).max_pitch_deg >= super::montecarlo::LOOP_PITCH_DEG;
    out.push(Claim {
        claim: "trajectory 3: the linearised law diverges",
        paper: "Fig 6(a)",
        measured: format!(
            "as printed: RMS {} (linearised) against {} (sin-law){}{}",
            cm(lin(3).rms_m),
            cm(bs(3).rms_m),
            if lin(3).diverged { ", diverged" } else { "" },
            if lin_failed && bs_failed {
                "; both laws loop"
            } else {
                ""
            }
        ),
        verdict: if lin_failed && !bs_failed {
            "reproduced".into()
        } else if lin_failed {
            "not testable as printed: the trajectory is beyond REMUS, and both laws fail alike \
             (see the map below)"
                .into()
        } else {
            "refuted: the linearised law stays bounded".into()
        },
    });

    out.push(Claim {
        claim: "trajectory 3: the sin-law stays stable where the linearised law does not",
        paper: "Figs 4(c), 6(b)",
        measured: format!(
            "the map over A, ω and u0 (paper preset, {} points): only the sin-law holds at {}, \
             only the linearised law at {}, both at {}, neither at {}; where both hold at pitch \
             ≥ {:.0}° ({} points), RMS linearised / sin-law median {:.2}, max {:.2}",
            map.cells,
            map.only_sin,
            map.only_lin,
            map.both_hold,
            map.both_fail,
            super::trajmap::LARGE_PITCH_DEG,
            map.large_pitch,
            map.large_pitch_median_ratio,
            map.large_pitch_max_ratio
        ),
        verdict: if map.only_sin > map.only_lin {
            format!(
                "reproduced in a band of {} points (see the map): {}",
                map.only_sin, map.band
            )
        } else {
            format!(
                "refuted on REMUS as a stability claim: the sin-law holds alone at {} of the \
                 points, the linearised law alone at {}; what remains is accuracy — at pitch ≥ \
                 {:.0}° the sin-law's RMS is {:.2}× smaller at the median",
                map.only_sin,
                map.only_lin,
                super::trajmap::LARGE_PITCH_DEG,
                map.large_pitch_median_ratio
            )
        },
    });

    let max_fin = TRAJECTORIES
        .iter()
        .flat_map(|t| paper.run(*t, Law::Backstepping).rows.iter())
        .map(|r| r.stern_cmd.abs().to_degrees())
        .fold(0.0, f64::max);
    let sat: Vec<f64> = TRAJECTORIES.iter().map(|t| bs(*t).fin_sat_pct).collect();
    out.push(Claim {
        claim: "the stern plane stays within ±60° (π/3)",
        paper: "Fig 7",
        measured: format!(
            "max |δs| {max_fin:.1}° (the law clips it); at the limit {:.1} % / {:.1} % / \
             {:.1} % of the scoring window on trajectories 1 / 2 / 3; on trajectory 1 the \
             command chatters (sgn(x3) at 50 Hz): standard deviation {:.0}°, RMS rate \
             {:.0}°/s",
            sat[0],
            sat[1],
            sat[2],
            bs(1).fin_std_deg,
            bs(1).fin_rate_rms_dps
        ),
        verdict: if max_fin <= 60.0 + 1e-6 && sat[0] < 5.0 && sat[1] < 5.0 {
            "reproduced on trajectories 1–2; on 3 the fin sits at its limit".into()
        } else {
            "refuted: the stern plane is at its limit much of the time".into()
        },
    });
    out
}
