//! Reading a run for identification: the daemon's tick CSV (`logs/depthhold-*.csv`, columns
//! by name through `daemon::tick_csv`, so older logs without the attitude columns are refused by name). Keeps the rows
//! while ENGAGED with every value a fit reads finite; splits them into segments at gaps.
//! Owns the log format; knows nothing of the fits.

use crate::daemon::tick_csv::{Col, Columns};
use std::path::Path;

/// One engaged tick, SI units and radians.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    pub t: f64,
    pub z: f64,
    pub pitch: f64,
    pub roll: f64,
    pub q: f64,
    pub p: f64,
    pub r: f64,
    pub u: f64,
    pub w: f64,
    pub stern: f64,
    pub rudder: f64,
    pub thrust: f64,
    /// The identification phase of the tick (0 none, 1 pitch, 2 yaw, 3 surge).
    pub ident: u8,
}

/// Why a log cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    #[error("cannot read {path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("{path}: no header line")]
    Empty { path: String },
    #[error(
        "{path}: column `{column}` missing (a tick CSV of depthhold run, this version or later)"
    )]
    Column { path: String, column: &'static str },
    #[error("{path}:{line}: {reason}")]
    Line {
        path: String,
        line: usize,
        reason: String,
    },
}

/// The columns a fit reads, in the order of the values below.
const COLUMNS: [Col; 14] = [
    Col::T,
    Col::State,
    Col::Z,
    Col::PitchDeg,
    Col::RollDeg,
    Col::QDps,
    Col::PDps,
    Col::RDps,
    Col::U,
    Col::W,
    Col::SternDeg,
    Col::RudderDeg,
    Col::ThrustN,
    Col::Ident,
];

/// The engaged ticks of the CSV at `path`.
pub fn read(path: &Path) -> Result<Vec<Sample>, LogError> {
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| LogError::Io {
        path: name.clone(),
        source,
    })?;
    parse(&text, &name)
}

/// The engaged ticks of CSV text (`path` names it in errors).
pub fn parse(text: &str, path: &str) -> Result<Vec<Sample>, LogError> {
    let mut lines = text.lines().enumerate();
    let Some((_, header)) = lines.next() else {
        return Err(LogError::Empty { path: path.into() });
    };
    let cols = Columns::parse(header);
    if let Some(c) = cols.missing(&COLUMNS) {
        return Err(LogError::Column {
            path: path.into(),
            column: c.name(),
        });
    }
    let mut out = Vec::new();
    for (n, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.split(',').collect();
        let field = |i: usize| -> Result<&str, LogError> {
            cols.field(&fields, COLUMNS[i])
                .ok_or_else(|| LogError::Line {
                    path: path.into(),
                    line: n + 1,
                    reason: format!("{} fields, no `{}`", fields.len(), COLUMNS[i].name()),
                })
        };
        if field(1)? != "ENGAGED" {
            continue;
        }
        let mut v = [0.0f64; COLUMNS.len()];
        for (i, slot) in v.iter_mut().enumerate() {
            if i == 1 {
                continue;
            }
            let raw = field(i)?;
            *slot = raw.parse().map_err(|_| LogError::Line {
                path: path.into(),
                line: n + 1,
                reason: format!("`{}` is not a number: {raw:?}", COLUMNS[i].name()),
            })?;
        }
        if !v.iter().all(|x| x.is_finite()) {
            continue;
        }
        let rad = f64::to_radians;
        out.push(Sample {
            t: v[0],
            z: v[2],
            pitch: rad(v[3]),
            roll: rad(v[4]),
            q: rad(v[5]),
            p: rad(v[6]),
            r: rad(v[7]),
            u: v[8],
            w: v[9],
            stern: rad(v[10]),
            rudder: rad(v[11]),
            thrust: v[12],
            ident: v[13].clamp(0.0, 255.0) as u8,
        });
    }
    Ok(out)
}

/// Runs of samples without a gap longer than `gap` s (nor time going back).
pub fn segments(samples: &[Sample], gap: f64) -> Vec<&[Sample]> {
    let mut out = Vec::new();
    let mut start = 0;
    for i in 1..=samples.len() {
        let split = i == samples.len() || {
            let dt = samples[i].t - samples[i - 1].t;
            !(dt > 0.0 && dt <= gap)
        };
        if split {
            if i > start {
                out.push(&samples[start..i]);
            }
            start = i;
        }
    }
    out
}
