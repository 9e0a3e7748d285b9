//! The three fits: the pitch model the depth law adapts, the surge model, the yaw model of the
//! heading loop; each checked for what the log excites.

use super::rows::{checked, rows};
use super::*;
use crate::params::key;

pub(super) const PITCH_TERMS: [&str; 6] = [
    "u q",
    "u w",
    "q|q|",
    "sin(theta)",
    "cos(theta)cos(phi)",
    "u^2 stern",
];
pub(super) const SURGE_TERMS: [&str; 2] = ["u|u|", "thrust"];
pub(super) const YAW_TERMS: [&str; 3] = ["r|r|", "u^2 rudder", "bias"];

/// The pitch regressors of [`PITCH_TERMS`] for a sample and its stern-plane angle.
pub(super) fn pitch_row(s: &Sample, stern: f64, _rudder: f64) -> Vec<f64> {
    vec![
        s.u * s.q,
        s.u * s.w,
        s.q * s.q.abs(),
        s.pitch.sin(),
        s.pitch.cos() * s.roll.cos(),
        s.u * s.u * stern,
    ]
}

pub(super) fn fit_pitch(samples: &[Sample], opts: &Options) -> Result<ModelFit, IdentError> {
    let rows = rows(samples, opts, |s| s.q, pitch_row);
    let f = checked(
        opts.window(),
        "pitch",
        &PITCH_TERMS,
        "fly the identification manoeuvre (DH_IDENT 1): its stern-plane relay swings the pitch",
        &rows,
    )?;
    let b = &f.beta;
    let (mq, mq_rel) = match (opts.mq, opts.restoring_nm) {
        (Some(mq), _) => (mq, 0.0),
        (None, Some(restoring)) => {
            if b[3] >= 0.0 {
                return Err(IdentError::NoRestoring { per_mq: b[3] });
            }
            (-restoring / b[3], f.ci95[3] / b[3].abs())
        }
        (None, None) => return Err(IdentError::NoScale),
    };
    let scaled = |i: usize| {
        let rel = f.ci95[i] / b[i].abs().max(1e-300);
        (
            mq * b[i],
            (mq * b[i]).abs() * (rel * rel + mq_rel * mq_rel).sqrt(),
        )
    };
    let value = |name, i: usize, unit| {
        let (value, ci95) = scaled(i);
        Value {
            name,
            value,
            ci95,
            unit,
        }
    };
    // The law's w term carries the speed: Θ_w = Θ_uw ū.
    let mean_u = samples.iter().map(|s| s.u).sum::<f64>() / samples.len().max(1) as f64;
    let munk = value(key::DH_TH0_W.name(), 1, "kg m/s");
    let values = vec![
        Value {
            name: key::DH_MQ.name(),
            value: mq,
            ci95: mq * mq_rel,
            unit: "kg m^2",
        },
        value(key::DH_FS.name(), 5, "kg/rad"),
        value(key::DH_TH0_UQ.name(), 0, "kg m/rad"),
        Value {
            value: munk.value * mean_u,
            ci95: munk.ci95 * mean_u.abs(),
            ..munk
        },
        value(key::DH_TH0_QABSQ.name(), 2, "kg m^2"),
        value(key::DH_TH0_SINT.name(), 3, "N m"),
        value(key::DH_TH0_CTCP.name(), 4, "N m"),
    ];
    Ok(ModelFit {
        model: "pitch",
        values,
        fit: f,
    })
}

pub(super) fn fit_surge(samples: &[Sample], opts: &Options) -> Result<ModelFit, IdentError> {
    let rows = rows(
        samples,
        opts,
        |s| s.u,
        |s, _, _| vec![s.u * s.u.abs(), s.thrust],
    );
    let f = checked(
        opts.window(),
        "surge",
        &SURGE_TERMS,
        "the thrust steps of the manoeuvre's third phase (DH_IDENT 1)",
        &rows,
    )?;
    let (a, b) = (f.beta[0], f.beta[1]);
    if b <= 0.0 {
        return Err(IdentError::Surge { per_mu: b });
    }
    let (rel_a, rel_b) = (f.ci95[0] / a.abs().max(1e-300), f.ci95[1] / b);
    let values = vec![
        Value {
            name: key::DH_MU.name(),
            value: 1.0 / b,
            ci95: rel_b / b,
            unit: "kg",
        },
        Value {
            name: key::DH_XUU.name(),
            value: a / b,
            ci95: (a / b).abs() * (rel_a * rel_a + rel_b * rel_b).sqrt(),
            unit: "kg/m",
        },
    ];
    Ok(ModelFit {
        model: "surge",
        values,
        fit: f,
    })
}

pub(super) fn fit_yaw(samples: &[Sample], opts: &Options) -> Result<ModelFit, IdentError> {
    let rows = rows(
        samples,
        opts,
        |s| s.r,
        |s, _, rudder| vec![s.r * s.r.abs(), s.u * s.u * rudder, 1.0],
    );
    let f = checked(
        opts.window(),
        "yaw",
        &YAW_TERMS,
        "the rudder relay of the manoeuvre's second phase (DH_IDENT 1)",
        &rows,
    )?;
    let values = vec![
        Value {
            name: key::DH_NRR.name(),
            value: f.beta[0],
            ci95: f.ci95[0],
            unit: "1/rad",
        },
        Value {
            name: key::DH_BR.name(),
            value: f.beta[1],
            ci95: f.ci95[1],
            unit: "1/(m^2 rad)",
        },
    ];
    Ok(ModelFit {
        model: "yaw",
        values,
        fit: f,
    })
}
