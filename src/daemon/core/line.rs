//! The core on a serial line: the plan of its traffic said when the autopilot's streams are
//! asked for (and what to set where it does not fit), LOCAL_POSITION_NED at a slow rate, the
//! line's measured use in vehicle time (a full line said once), and DH_TLM_TRIM's automatic
//! setting (on: a serial port is a link of its own). `line_budget.rs` holds the figures.

use super::*;
use crate::daemon::line_budget::{self, Fit, Line, LineMeter, Traffic};

/// What the core keeps of its serial line.
#[derive(Debug, Clone)]
pub(super) struct LineState {
    line: Line,
    meter: LineMeter,
    /// The traffic fitted to the line, last said (a request that changes nothing says
    /// nothing).
    fit: Option<Fit>,
}

impl Core {
    /// The link is a serial line at `baud` (`None`: a network link, the default).
    pub fn set_line(&mut self, baud: Option<u32>) {
        self.line = baud.filter(|&b| b > 0).map(|baud| LineState {
            line: Line { baud },
            meter: LineMeter::default(),
            fit: None,
        });
    }

    /// The control rate in force: DH_RATE_HZ, or on a line what fits in it.
    pub(super) fn control_rate(&self) -> f64 {
        self.line
            .as_ref()
            .and_then(|s| s.fit.as_ref())
            .map_or(self.settings.rate_hz, |f| f.rate_hz)
    }

    /// The NAMED_VALUE_FLOAT period in force (wall s): DH_NV_RATE's, or what fits.
    pub(super) fn nv_period(&self) -> Option<f64> {
        let fitted = self.line.as_ref().and_then(|s| s.fit.as_ref());
        match (self.settings.nv_period, fitted) {
            (Some(_), Some(f)) => Some(1.0 / f.nv_hz),
            (p, _) => p,
        }
    }

    /// DH_TLM_TRIM in force: 1 on, 0 off, −1 on exactly on a serial line.
    pub(super) fn trim_on(&self) -> bool {
        self.settings.tlm_trim.unwrap_or(self.line.is_some())
    }

    /// Trim in force under `settings` (for a change of them).
    pub(super) fn trim_under(&self, settings: &Settings) -> bool {
        settings.tlm_trim.unwrap_or(self.line.is_some())
    }

    /// The rate to ask LOCAL_POSITION_NED at: the control rate, or on a line the slow one.
    pub(super) fn slow_rate(&self) -> Option<f64> {
        self.line
            .as_ref()
            .map(|_| line_budget::SLOW_HZ.min(self.control_rate()))
    }

    /// Fit the traffic to the line (before its streams are asked for) and say the fit if it
    /// changed since last said; the tick clock follows the fitted rate.
    pub(super) fn fit_line(&mut self, out: &mut Out) {
        let Some(state) = self.line.as_ref() else {
            return;
        };
        let traffic = Traffic {
            rate_hz: self.settings.rate_hz,
            depth_id: self.settings.depth_src.message_id(),
            out_mode: self.outputs.config().mode,
            nv_hz: self.settings.nv_period.map_or(0.0, |p| 1.0 / p),
            signed: self.signing,
        };
        let fit = line_budget::fit(state.line, &traffic);
        self.ticks.set_rate(fit.rate_hz);
        if state.fit.as_ref() == Some(&fit) {
            return;
        }
        let level = if fit.reduced {
            Level::Warn
        } else {
            Level::Info
        };
        self.note(level, &fit.text, true, out);
        if let Some(s) = self.line.as_mut() {
            s.fit = Some(fit);
        }
    }

    /// The link's byte counters (received, sent) now: the line's use per vehicle second,
    /// and a full line said once.
    pub fn on_line_counts(&mut self, rx: u64, tx: u64, out: &mut Out) {
        let trim = self.trim_on();
        let Some(t) = self.attitude.t else { return };
        let Some(state) = self.line.as_mut() else {
            return;
        };
        if let Some((warn, text)) = state.meter.update(state.line, t, rx, tx, trim) {
            let level = if warn { Level::Warn } else { Level::Info };
            self.note(level, &text, true, out);
        }
    }

    /// The last measured shares of the line (received, sent), for the log.
    pub fn line_use(&self) -> Option<(f64, f64)> {
        self.line.as_ref().and_then(|s| s.meter.last)
    }
}
