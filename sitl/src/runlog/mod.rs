//! `depthhold plot LOG` (drawn here, in the lab, so the daemon links no plotting library):
//! what an operator opens after a dive — the tick CSV of `depthhold run` read by its header
//! (`depthhold::daemon::tick_csv`), its `.tlog` beside it when there is one, a
//! summary in text (RMS by phase, fin saturation, rejected samples, link statistics) and one
//! PNG (`plot.rs`). A malformed line is counted and skipped, never a panic; a missing or empty
//! log is an error that names the file.

pub mod plot;

use depthhold::daemon::tick_csv::{Col, Columns};
use depthhold::link::MavMessage;
use depthhold::link::tlog::read_tlog;
use std::collections::BTreeMap;
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// One control tick as the daemon logged it (the columns the plot and summary use).
#[derive(Debug, Clone, PartialEq)]
pub struct Tick {
    pub t: f64,
    pub state: String,
    pub z: f64,
    pub z_d: f64,
    pub x1: f64,
    pub pitch_deg: f64,
    pub theta_cmd_deg: f64,
    pub stern_deg: f64,
    pub glitches: f64,
    /// NaN in logs written before these columns existed.
    pub d_hat: f64,
    pub theta_dev: f64,
}

/// A run's log, read.
#[derive(Debug, Clone, Default)]
pub struct RunLog {
    pub path: PathBuf,
    pub ticks: Vec<Tick>,
    /// Lines that did not parse (cut, garbled), skipped.
    pub bad_lines: usize,
    /// From the `.tlog` beside it: messages by (sender, name), the daemon's STATUSTEXTs
    /// (seconds from the log's first record, text), and its span in wall seconds.
    pub link: Option<LinkLog>,
}

#[derive(Debug, Clone, Default)]
pub struct LinkLog {
    pub path: PathBuf,
    pub counts: BTreeMap<(u32, u8, &'static str), u64>,
    pub texts: Vec<(f64, String)>,
    pub span_s: f64,
    /// Bytes at the end that were not a whole record.
    pub left: usize,
}

#[derive(Debug, thiserror::Error)]
pub enum RunLogError {
    #[error("{path}: {source}")]
    Read {
        path: String,
        source: std::io::Error,
    },
    #[error("{path}: not a depthhold tick log (no header with t, state, z, z_d, x1)")]
    NotATickLog { path: String },
    #[error("{path}: no control tick in the log")]
    Empty { path: String },
}

/// Read a tick CSV (and its `.tlog` if one is beside it, same name).
pub fn read(path: &Path) -> Result<RunLog, RunLogError> {
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| RunLogError::Read {
        path: name.clone(),
        source,
    })?;
    let mut lines = text.lines();
    let cols = Columns::parse(lines.next().unwrap_or(""));
    if cols
        .missing(&[Col::T, Col::State, Col::Z, Col::ZD, Col::X1])
        .is_some()
    {
        return Err(RunLogError::NotATickLog { path: name });
    }
    let mut log = RunLog {
        path: path.to_path_buf(),
        ..RunLog::default()
    };
    for line in lines {
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != cols.width() {
            log.bad_lines += 1;
            continue;
        }
        let num = |c: Col| cols.num(&f, c);
        let t = num(Col::T);
        if !t.is_finite() {
            log.bad_lines += 1;
            continue;
        }
        log.ticks.push(Tick {
            t,
            state: cols.field(&f, Col::State).unwrap_or("").to_string(),
            z: num(Col::Z),
            z_d: num(Col::ZD),
            x1: num(Col::X1),
            pitch_deg: num(Col::PitchDeg),
            theta_cmd_deg: num(Col::ThetaCmdDeg),
            stern_deg: num(Col::SternDeg),
            glitches: num(Col::Glitches),
            d_hat: num(Col::DHat),
            theta_dev: num(Col::ThetaDev),
        });
    }
    if log.ticks.is_empty() {
        return Err(RunLogError::Empty { path: name });
    }
    let tlog = path.with_extension("tlog");
    if let Ok(bytes) = std::fs::read(&tlog) {
        log.link = Some(read_link(&tlog, &bytes));
    }
    Ok(log)
}

fn read_link(path: &Path, bytes: &[u8]) -> LinkLog {
    let (records, left) = read_tlog(bytes);
    let mut link = LinkLog {
        path: path.to_path_buf(),
        left,
        ..LinkLog::default()
    };
    let t0 = records.first().map_or(0, |(t, _)| *t);
    for (t, d) in &records {
        let key = (
            d.header.system_id,
            d.header.component_id,
            message_name(&d.msg),
        );
        *link.counts.entry(key).or_default() += 1;
        if let MavMessage::STATUSTEXT(s) = &d.msg {
            let text = depthhold::link::messages::field_text(&s.text).into_owned();
            link.texts.push(((t.saturating_sub(t0)) as f64 / 1e6, text));
        }
    }
    link.span_s = records
        .last()
        .map_or(0.0, |(t, _)| t.saturating_sub(t0) as f64 / 1e6);
    link
}

fn message_name(m: &MavMessage) -> &'static str {
    use mavlink::Message;
    m.message_name()
}

/// A stretch of ticks in one state.
#[derive(Debug, Clone, PartialEq)]
pub struct Phase {
    pub state: String,
    pub from: f64,
    pub to: f64,
    pub ticks: usize,
    /// ENGAGED: RMS and largest |depth − reference| (m), fin share at its limit.
    pub rms_m: f64,
    pub max_m: f64,
    pub saturated: f64,
}

/// The run in phases of one state each.
pub fn phases(log: &RunLog, fin_max_deg: f64) -> Vec<Phase> {
    let mut out: Vec<Phase> = Vec::new();
    let mut start = 0;
    for i in 1..=log.ticks.len() {
        if i < log.ticks.len() && log.ticks[i].state == log.ticks[start].state {
            continue;
        }
        let run = &log.ticks[start..i];
        let errs: Vec<f64> = run
            .iter()
            .map(|k| k.z - k.z_d)
            .filter(|e| e.is_finite())
            .collect();
        let rms = if errs.is_empty() {
            f64::NAN
        } else {
            (errs.iter().map(|e| e * e).sum::<f64>() / errs.len() as f64).sqrt()
        };
        let max = errs.iter().fold(f64::NAN, |m, e| m.max(e.abs()));
        let fins: Vec<f64> = run
            .iter()
            .map(|k| k.stern_deg)
            .filter(|s| s.is_finite())
            .collect();
        let saturated = if fins.is_empty() {
            f64::NAN
        } else {
            fins.iter()
                .filter(|s| s.abs() >= fin_max_deg - 0.05)
                .count() as f64
                / fins.len() as f64
        };
        out.push(Phase {
            state: run[0].state.clone(),
            from: run[0].t,
            to: run[run.len() - 1].t,
            ticks: run.len(),
            rms_m: rms,
            max_m: max,
            saturated,
        });
        start = i;
    }
    out
}

/// The text summary: phases, saturation, rejected samples, the link.
pub fn summary(log: &RunLog, fin_max_deg: f64) -> String {
    let mut s = String::new();
    let t0 = log.ticks[0].t;
    let t1 = log.ticks[log.ticks.len() - 1].t;
    let _ = writeln!(
        s,
        "{}: {} ticks over {:.1} s of vehicle time ({:.1} to {:.1} s){}",
        log.path.display(),
        log.ticks.len(),
        t1 - t0,
        t0,
        t1,
        if log.bad_lines > 0 {
            format!(", {} malformed line(s) skipped", log.bad_lines)
        } else {
            String::new()
        }
    );
    let _ = writeln!(s, "phases:");
    for p in phases(log, fin_max_deg) {
        let _ = write!(
            s,
            "  {:>8.1} – {:>8.1} s  {:<18} {:>6} ticks",
            p.from, p.to, p.state, p.ticks
        );
        if p.state == "ENGAGED" {
            let _ = write!(
                s,
                "  depth − reference RMS {:.2} cm, max {:.2} cm; stern plane at ±{fin_max_deg:.0}° {:.1} % of ticks",
                100.0 * p.rms_m,
                100.0 * p.max_m,
                100.0 * p.saturated
            );
        }
        let _ = writeln!(s);
    }
    let rejected = log
        .ticks
        .iter()
        .map(|k| k.glitches)
        .filter(|g| g.is_finite())
        .fold(0.0, f64::max);
    let _ = writeln!(s, "depth samples rejected as glitches: {rejected:.0}");
    if let Some(d) = log
        .ticks
        .iter()
        .rev()
        .map(|k| k.d_hat)
        .find(|d| d.is_finite())
    {
        let dev = log
            .ticks
            .iter()
            .rev()
            .map(|k| k.theta_dev)
            .find(|d| d.is_finite())
            .unwrap_or(f64::NAN);
        let _ = writeln!(
            s,
            "adaptation at the end: d̂ {:+.2} cm/s, Θ̂ {:.2} % from its prior",
            100.0 * d,
            100.0 * dev
        );
    }
    match &log.link {
        None => {
            let _ = writeln!(s, "link: no .tlog beside the log");
        }
        Some(l) => {
            let _ = writeln!(
                s,
                "link ({}): {:.0} s of wall time{}",
                l.path.display(),
                l.span_s,
                if l.left > 0 {
                    format!(", {} byte(s) at the end not a whole record", l.left)
                } else {
                    String::new()
                }
            );
            let mut by: Vec<_> = l.counts.iter().collect();
            by.sort_by(|a, b| b.1.cmp(a.1));
            for ((sys, comp, name), n) in by.into_iter().take(12) {
                let _ = writeln!(
                    s,
                    "  {sys}/{comp} {name:<28} {n:>8} ({:.1}/s)",
                    *n as f64 / l.span_s.max(1e-9)
                );
            }
            let failsafes: Vec<_> = l
                .texts
                .iter()
                .filter(|(_, t)| t.contains("FAILSAFE") || t.contains("FAILED"))
                .collect();
            let _ = writeln!(
                s,
                "  STATUSTEXT received: {} ({} failsafe)",
                l.texts.len(),
                failsafes.len()
            );
        }
    }
    s
}

/// The state changes: (vehicle time, new state).
pub fn transitions(log: &RunLog) -> Vec<(f64, String)> {
    let mut out = Vec::new();
    let mut last: Option<&str> = None;
    for k in &log.ticks {
        if last != Some(k.state.as_str()) {
            out.push((k.t, k.state.clone()));
            last = Some(k.state.as_str());
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn csv(rows: &[&str]) -> String {
        let mut s = String::from(depthhold::daemon::tick_csv::header());
        s.push('\n');
        for r in rows {
            s.push_str(r);
            s.push('\n');
        }
        s
    }

    /// A row of the daemon's own format.
    fn row(t: f64, state: &str, z: f64, z_d: f64, stern: f64) -> String {
        format!(
            "1,{t:.3},0.0,{state},{z:.4},0,0,0,1.5,0,{z_d:.4},0,{:.4},0,0,0,{stern:.3},0,0,1500,1500,1600,,0,2,0.02,0,0,0,0,0,NaN,,NaN,-0.01,0.2",
            z - z_d
        )
    }

    #[test]
    fn phases_and_summary_of_a_log() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.csv");
        let mut rows = Vec::new();
        for i in 0..100 {
            rows.push(row(f64::from(i) * 0.02, "IDLE", 0.0, 5.0, f64::NAN));
        }
        for i in 100..300 {
            let e = if i % 2 == 0 { 0.01 } else { -0.01 };
            let stern = if i < 120 { 15.0 } else { 2.0 };
            rows.push(row(f64::from(i) * 0.02, "ENGAGED", 5.0 + e, 5.0, stern));
        }
        let refs: Vec<&str> = rows.iter().map(String::as_str).collect();
        let mut text = csv(&refs);
        text.push_str("garbage,line\n");
        std::fs::write(&path, text).unwrap();
        let log = read(&path).unwrap();
        assert_eq!(log.ticks.len(), 300);
        assert_eq!(log.bad_lines, 1);
        let p = phases(&log, 15.0);
        assert_eq!(p.len(), 2);
        assert_eq!(p[1].state, "ENGAGED");
        assert!((p[1].rms_m - 0.01).abs() < 1e-9, "{p:?}");
        assert!((p[1].saturated - 0.1).abs() < 1e-9, "{p:?}");
        let s = summary(&log, 15.0);
        assert!(s.contains("RMS 1.00 cm"), "{s}");
        assert!(s.contains("1 malformed line(s) skipped"), "{s}");
        assert!(s.contains("rejected as glitches: 2"), "{s}");
        assert!(s.contains("no .tlog"), "{s}");
        assert_eq!(transitions(&log).len(), 2);
        let png = dir.path().join("run.png");
        plot::plot(&log, 15.0, &png).unwrap();
        assert!(std::fs::metadata(&png).unwrap().len() > 10_000);
    }

    /// With the run's `.tlog` beside the log: messages per sender and kind, and the
    /// STATUSTEXTs with the failsafes among them.
    #[test]
    fn the_tlog_beside_the_log_gives_the_link_statistics() {
        use depthhold::link::dialect as apm;
        use depthhold::link::messages::{header, statustext};
        use depthhold::link::tlog::TlogWriter;
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.csv");
        let rows: Vec<String> = (0..50)
            .map(|i| row(f64::from(i) * 0.02, "ENGAGED", 5.0, 5.0, 1.0))
            .collect();
        let refs: Vec<&str> = rows.iter().map(String::as_str).collect();
        std::fs::write(&path, csv(&refs)).unwrap();
        let mut w = TlogWriter::create(path.with_extension("tlog")).unwrap();
        let t0 = 1_700_000_000_000_000u64;
        for i in 0..100u64 {
            let att = MavMessage::ATTITUDE(apm::ATTITUDE_DATA::DEFAULT);
            w.write_message(t0 + i * 20_000, &header(1, 1), &att)
                .unwrap();
        }
        let text = statustext(
            apm::MavSeverity::MAV_SEVERITY_WARNING,
            "DH: FAILSAFE: telemetry older than 0.5 s",
        );
        w.write_message(t0 + 2_000_000, &header(1, 192), &text[0])
            .unwrap();
        w.flush().unwrap();
        drop(w);
        let log = read(&path).unwrap();
        let link = log.link.as_ref().unwrap();
        assert_eq!(link.counts[&(1, 1, "ATTITUDE")], 100);
        assert_eq!(link.texts.len(), 1);
        let s = summary(&log, 15.0);
        assert!(s.contains("1/1 ATTITUDE"), "{s}");
        assert!(s.contains("STATUSTEXT received: 1 (1 failsafe)"), "{s}");
    }

    #[test]
    fn a_missing_or_foreign_file_is_an_error_naming_it() {
        let dir = tempfile::tempdir().unwrap();
        let e = read(&dir.path().join("none.csv")).unwrap_err();
        assert!(e.to_string().contains("none.csv"), "{e}");
        let other = dir.path().join("other.csv");
        std::fs::write(&other, "a,b\n1,2\n").unwrap();
        assert!(matches!(read(&other), Err(RunLogError::NotATickLog { .. })));
        let empty = dir.path().join("empty.csv");
        std::fs::write(&empty, csv(&[])).unwrap();
        assert!(matches!(read(&empty), Err(RunLogError::Empty { .. })));
    }
}
