//! What the demo prints while it runs: one status line rewritten in place on a terminal (at most
//! ten times a wall second), or a plain line every [`PLAIN_EVERY_S`] simulated seconds when
//! the output is a file or a pipe; events (the daemon's STATUSTEXTs, the ground station's
//! steps) as lines of their own above it. Owns the formatting and the output only.

use std::io::Write;
use std::time::{Duration, Instant};

/// Simulated seconds between plain status lines (not a terminal).
pub const PLAIN_EVERY_S: f64 = 10.0;
/// Wall time between rewrites of the terminal line.
const TTY_EVERY: Duration = Duration::from_millis(100);

/// One instant, as the status line shows it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Status {
    pub t: f64,
    pub depth: f64,
    pub target: f64,
    pub pitch_deg: f64,
    pub stern_deg: f64,
    /// DH_STATE: 0 IDLE, 1 ENGAGED, 2 FAILSAFE.
    pub state: u8,
    pub phase: &'static str,
}

/// The state's name as DH_STATE's description spells it.
pub fn state_name(state: u8) -> &'static str {
    match state {
        0 => "IDLE",
        1 => "ENGAGED",
        _ => "FAILSAFE",
    }
}

impl Status {
    /// The line's text (no newline).
    pub fn text(&self) -> String {
        let target = if self.target.is_finite() {
            format!("{:6.2} m", self.target)
        } else {
            "     — ".to_string()
        };
        let error = if self.target.is_finite() {
            format!("{:+6.1} cm", 100.0 * (self.depth - self.target))
        } else {
            "      — ".to_string()
        };
        format!(
            "t {:6.1} s  depth {:6.2} m  target {target}  error {error}  pitch {:+5.1}°  stern {:+5.1}°  {:<8} {}",
            self.t,
            self.depth,
            self.pitch_deg,
            self.stern_deg,
            state_name(self.state),
            self.phase
        )
    }
}

pub struct StatusLine<W: Write> {
    out: W,
    tty: bool,
    last_draw: Option<Instant>,
    next_plain_t: f64,
    /// The terminal line currently shows a status (it must be cleared before an event).
    shown: bool,
}

impl<W: Write> StatusLine<W> {
    /// Output to `out`, rewriting in place when `tty`.
    pub fn new(out: W, tty: bool) -> Self {
        Self {
            out,
            tty,
            last_draw: None,
            next_plain_t: 0.0,
            shown: false,
        }
    }

    /// Show `status` if it is time to.
    pub fn update(&mut self, status: &Status) {
        if self.tty {
            if self.last_draw.is_some_and(|at| at.elapsed() < TTY_EVERY) {
                return;
            }
            self.last_draw = Some(Instant::now());
            let _ = write!(self.out, "\r{}\x1b[K", status.text());
            let _ = self.out.flush();
            self.shown = true;
        } else if status.t >= self.next_plain_t {
            self.next_plain_t = (status.t / PLAIN_EVERY_S).floor() * PLAIN_EVERY_S + PLAIN_EVERY_S;
            let _ = writeln!(self.out, "{}", status.text());
            let _ = self.out.flush();
        }
    }

    /// A line of its own (the status line is drawn again at the next update).
    pub fn event(&mut self, t: f64, text: &str) {
        if self.shown {
            let _ = write!(self.out, "\r\x1b[K");
            self.shown = false;
            self.last_draw = None;
        }
        let _ = writeln!(self.out, "[{t:6.1} s] {text}");
        let _ = self.out.flush();
    }

    /// End the status line (before the summary).
    pub fn finish(&mut self, last: Option<&Status>) {
        if self.tty && self.shown {
            if let Some(s) = last {
                let _ = write!(self.out, "\r{}\x1b[K", s.text());
            }
            let _ = writeln!(self.out);
            self.shown = false;
        } else if !self.tty
            && let Some(s) = last
        {
            let _ = writeln!(self.out, "{}", s.text());
        }
        let _ = self.out.flush();
    }

    pub fn into_inner(self) -> W {
        self.out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn status(t: f64) -> Status {
        Status {
            t,
            depth: 10.03,
            target: 10.0,
            pitch_deg: -1.2,
            stern_deg: 0.8,
            state: 1,
            phase: "hold",
        }
    }

    #[test]
    fn plain_output_prints_a_line_every_ten_simulated_seconds() {
        let mut line = StatusLine::new(Vec::new(), false);
        for k in 0..=250 {
            line.update(&status(f64::from(k) * 0.1));
        }
        line.event(25.0, "DH: ENGAGED");
        let text = String::from_utf8(line.into_inner()).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 4, "{text}");
        assert!(
            lines[0].starts_with("t    0.0 s  depth  10.03 m  target  10.00 m  error   +3.0 cm")
        );
        assert!(lines[2].starts_with("t   20.0 s"));
        assert_eq!(lines[3], "[  25.0 s] DH: ENGAGED");
        assert!(!text.contains('\r'));
    }

    #[test]
    fn a_terminal_line_is_rewritten_in_place_and_cleared_for_events() {
        let mut line = StatusLine::new(Vec::new(), true);
        line.update(&status(1.0));
        line.update(&status(1.1)); // within 100 ms of wall time: not drawn
        line.event(1.2, "armed");
        line.update(&status(1.3));
        line.finish(Some(&status(1.4)));
        let text = String::from_utf8(line.into_inner()).unwrap();
        assert_eq!(text.matches("\x1b[K").count(), 4, "{text:?}");
        assert!(text.contains("\r\x1b[K[   1.2 s] armed\n"));
        assert!(text.ends_with("ENGAGED  hold\x1b[K\n"), "{text:?}");
        let mut before = StatusLine::new(Vec::new(), true);
        before.update(&Status {
            target: f64::NAN,
            state: 0,
            phase: "start",
            ..status(0.0)
        });
        let text = String::from_utf8(before.into_inner()).unwrap();
        assert!(
            text.contains("target      —") && text.contains("IDLE"),
            "{text}"
        );
    }
}
