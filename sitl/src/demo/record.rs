//! The demo's record on disk, and what it borrows from the daemon's own log: `demo.csv` (one
//! row per sample of the SITL's true state, with the trajectory asked for and the daemon's
//! reference, estimate and pitch command of the same instant), and the reader of the daemon's
//! tick CSV (`depthhold run`'s log) by column name. Owns the column set; computes nothing.

use super::summary::{Phase, Sample};
use std::io::{self, Write};
use std::path::Path;

/// Columns of `demo.csv` (SI units, angles in degrees).
pub const CSV_HEADER: &str = "t_s,phase,state,depth_m,target_m,error_m,reference_m,estimate_m,\
pitch_deg,pitch_cmd_deg,stern_deg,stern_pwm,speed_mps";

/// Write `samples` as CSV.
pub fn write_csv<W: Write>(out: &mut W, samples: &[Sample]) -> io::Result<()> {
    writeln!(out, "{CSV_HEADER}")?;
    for s in samples {
        let state = match s.state {
            0 => "IDLE",
            1 => "ENGAGED",
            _ => "FAILSAFE",
        };
        writeln!(
            out,
            "{:.3},{},{state},{:.4},{:.4},{:.4},{:.4},{:.4},{:.3},{:.3},{:.3},{},{:.3}",
            s.t,
            s.phase.name(),
            s.depth,
            s.target,
            s.error(),
            s.reference,
            s.estimate,
            s.pitch_deg,
            s.pitch_cmd_deg,
            s.stern_deg,
            s.stern_pwm,
            s.speed
        )?;
    }
    Ok(())
}

/// What the demo takes from one tick of the daemon's log.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DaemonTick {
    /// Vehicle time (s).
    pub t: f64,
    pub reference: f64,
    pub estimate: f64,
    pub pitch_cmd_deg: f64,
}

/// Why the daemon's log could not be read.
#[derive(Debug, thiserror::Error)]
pub enum LogReadError {
    #[error("{path}: {source}")]
    Io { path: String, source: io::Error },
    #[error("{path}: no column {column:?} in the header")]
    Column { path: String, column: &'static str },
}

/// The ticks of the daemon's CSV at `path` (rows that do not parse are skipped).
pub fn read_daemon_csv(path: &Path) -> Result<Vec<DaemonTick>, LogReadError> {
    let text = std::fs::read_to_string(path).map_err(|source| LogReadError::Io {
        path: path.display().to_string(),
        source,
    })?;
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let col = |column: &'static str| {
        head.iter()
            .position(|h| *h == column)
            .ok_or_else(|| LogReadError::Column {
                path: path.display().to_string(),
                column,
            })
    };
    let (t, z_d, z, theta) = (col("t")?, col("z_d")?, col("z")?, col("theta_cmd_deg")?);
    let num = |fields: &[&str], i: usize| {
        fields
            .get(i)
            .and_then(|f| f.parse::<f64>().ok())
            .unwrap_or(f64::NAN)
    };
    Ok(lines
        .filter_map(|line| {
            let fields: Vec<&str> = line.split(',').collect();
            let tick = DaemonTick {
                t: num(&fields, t),
                reference: num(&fields, z_d),
                estimate: num(&fields, z),
                pitch_cmd_deg: num(&fields, theta),
            };
            tick.t.is_finite().then_some(tick)
        })
        .collect())
}

/// Fill each sample's daemon columns from the last tick at or before it, if that tick is at
/// most `max_age` seconds older (both in time order); the reference only once engaged. The daemon measures depth from the
/// surface it zeroed its pressure sensor at, as the samples do, so its depths go in as they are.
pub fn join_daemon(samples: &mut [Sample], ticks: &[DaemonTick], max_age: f64) {
    let mut k = 0;
    for s in samples.iter_mut() {
        while k + 1 < ticks.len() && ticks[k + 1].t <= s.t + 1e-6 {
            k += 1;
        }
        match ticks.get(k) {
            Some(tick) if tick.t <= s.t + 1e-6 && s.t - tick.t <= max_age => {
                // Before it engages the daemon's reference is not flown: leave it out.
                if s.phase != Phase::Start {
                    s.reference = tick.reference;
                }
                s.estimate = tick.estimate;
                s.pitch_cmd_deg = tick.pitch_cmd_deg;
            }
            _ => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(t: f64) -> Sample {
        Sample {
            t,
            phase: Phase::Hold,
            state: 1,
            depth: 10.0,
            target: 10.0,
            reference: f64::NAN,
            estimate: f64::NAN,
            pitch_deg: 0.0,
            pitch_cmd_deg: f64::NAN,
            stern_deg: 0.0,
            stern_pwm: 1500,
            speed: 1.5,
        }
    }

    #[test]
    fn the_daemon_log_is_read_by_column_name_and_joined_by_time() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("ticks.csv");
        std::fs::write(
            &path,
            "seq,t,state,z,z_d,theta_cmd_deg\n1,1.00,ENGAGED,9.9,10.0,-2\n\
             2,1.02,ENGAGED,9.95,10.0,-1\nbad line\n3,5.00,ENGAGED,10.1,10.0,1\n",
        )
        .unwrap();
        let ticks = read_daemon_csv(&path).unwrap();
        assert_eq!(ticks.len(), 3);
        let mut samples = vec![sample(0.5), sample(1.01), sample(1.03), sample(3.0)];
        join_daemon(&mut samples, &ticks, 0.1);
        assert!(samples[0].reference.is_nan(), "before the first tick");
        assert_eq!(samples[1].estimate, 9.9);
        assert_eq!(samples[2].pitch_cmd_deg, -1.0);
        assert!(samples[3].estimate.is_nan(), "the last tick is too old");
        let mut out = Vec::new();
        write_csv(&mut out, &samples).unwrap();
        let text = String::from_utf8(out).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 5);
        let columns = CSV_HEADER.split(',').count();
        assert!(lines.iter().all(|l| l.split(',').count() == columns));
        assert!(lines[2].starts_with("1.010,hold,ENGAGED,10.0000,10.0000,0.0000,10.0000,9.9000"));
    }

    #[test]
    fn a_log_without_the_columns_names_the_missing_one() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("ticks.csv");
        std::fs::write(&path, "seq,t,z\n").unwrap();
        let e = read_daemon_csv(&path).unwrap_err().to_string();
        assert!(e.contains("\"z_d\""), "{e}");
    }
}
