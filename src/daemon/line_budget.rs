//! What a serial line can carry, and whether the daemon's traffic fits in it. A UART moves
//! baud / 10 bytes a second each way (8N1); ArduSub's TELEM2 runs at 57 600 by default, so the
//! telemetry the daemon asks for, what the autopilot sends besides, and the daemon's own
//! commands and reports all share 5 760 bytes a second. Pure: sizes from the dialect,
//! rates from the parameters, and a meter over the link's byte counters in vehicle time.
//!
//! - [`fit`]: at start and on a change of what sets the traffic, the bytes per vehicle
//!   second each way at the worst case (every payload at its full length; ArduPilot trims
//!   trailing zeros, so real frames are shorter); where that is more than the line carries,
//!   the report rate, then the control rate, lowered until it fits, and said with what to
//!   set (never a silent degradation).
//! - [`LineMeter`]: what the line really carries, per vehicle second; a line the autopilot
//!   fills is said once, with what to do (its telemetry then comes late and thinned).
//!
//! On a network link (UDP, TCP) nothing here applies: there is no baud.

use super::outputs::OutMode;
use mavlink::MessageData;
use mavlink::dialects::ardupilotmega as apm;

/// MAVLink 2 header and checksum (bytes).
pub const FRAME_OVERHEAD: usize = 12;
/// A signature's bytes.
pub const SIGNATURE: usize = 13;
/// Share of the line the telemetry the daemon asks for may take (the rest: what the autopilot
/// sends besides and DH_TLM_TRIM cannot stop — ArduSub's own NAMED_VALUE_FLOATs, its
/// HEARTBEAT, GLOBAL_POSITION_INT, STATUSTEXT, parameters: about 1 kB/s measured).
pub const DOWN_SHARE: f64 = 0.7;
/// Share of the line the daemon's commands and reports may take.
pub const UP_SHARE: f64 = 0.8;
/// A measured share above which the line is said to be full.
pub const FULL: f64 = 0.9;
/// Below this the full line is taken as relieved (said again if it fills again).
pub const RELIEVED: f64 = 0.8;
/// Vehicle seconds a measurement spans.
pub const WINDOW_S: f64 = 10.0;
/// Rate of LOCAL_POSITION_NED on a serial line (Hz): it carries the speed over ground, which
/// changes slowly; at the control rate it would cost as much as ATTITUDE.
pub const SLOW_HZ: f64 = 10.0;

/// A serial line's capacity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Line {
    pub baud: u32,
}

impl Line {
    /// Bytes per second each way.
    pub fn bytes_per_s(&self) -> f64 {
        f64::from(self.baud) / 10.0
    }
}

/// The longest frame of message `id` on the wire: the whole payload (ArduPilot trims
/// trailing zeros, so real frames are often shorter), 0 for a message not listed.
pub fn frame_bytes(id: u32, signed: bool) -> usize {
    use apm::*;
    let payload = match id {
        ATTITUDE_DATA::ID => ATTITUDE_DATA::ENCODED_LEN,
        SCALED_PRESSURE_DATA::ID => SCALED_PRESSURE_DATA::ENCODED_LEN,
        SCALED_PRESSURE2_DATA::ID => SCALED_PRESSURE2_DATA::ENCODED_LEN,
        SCALED_PRESSURE3_DATA::ID => SCALED_PRESSURE3_DATA::ENCODED_LEN,
        GLOBAL_POSITION_INT_DATA::ID => GLOBAL_POSITION_INT_DATA::ENCODED_LEN,
        LOCAL_POSITION_NED_DATA::ID => LOCAL_POSITION_NED_DATA::ENCODED_LEN,
        COMMAND_LONG_DATA::ID => COMMAND_LONG_DATA::ENCODED_LEN,
        COMMAND_ACK_DATA::ID => COMMAND_ACK_DATA::ENCODED_LEN,
        RC_CHANNELS_OVERRIDE_DATA::ID => RC_CHANNELS_OVERRIDE_DATA::ENCODED_LEN,
        SET_ACTUATOR_CONTROL_TARGET_DATA::ID => SET_ACTUATOR_CONTROL_TARGET_DATA::ENCODED_LEN,
        NAMED_VALUE_FLOAT_DATA::ID => NAMED_VALUE_FLOAT_DATA::ENCODED_LEN,
        HEARTBEAT_DATA::ID => HEARTBEAT_DATA::ENCODED_LEN,
        _ => return 0,
    };
    FRAME_OVERHEAD + payload + if signed { SIGNATURE } else { 0 }
}

/// What sets the daemon's traffic.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Traffic {
    /// DH_RATE_HZ: ATTITUDE and the depth at this rate, one batch of commands a tick.
    pub rate_hz: f64,
    /// The depth source's message id.
    pub depth_id: u32,
    pub out_mode: OutMode,
    /// DH_NV_RATE (Hz; 0 = off).
    pub nv_hz: f64,
    /// Frames signed (13 bytes more each).
    pub signed: bool,
}

/// Bytes per vehicle second each way, at the worst case.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Needs {
    /// From the autopilot: what the daemon asks for (and the autopilot's answers to commands).
    pub down: f64,
    /// To the autopilot: commands, reports, HEARTBEAT.
    pub up: f64,
}

fn size(id: u32, signed: bool) -> f64 {
    frame_bytes(id, signed) as f64
}

/// The traffic's needs on a line.
pub fn needs(t: &Traffic) -> Needs {
    let s = |id| size(id, t.signed);
    let mut down = t.rate_hz * (s(apm::ATTITUDE_DATA::ID) + s(t.depth_id))
        + SLOW_HZ.min(t.rate_hz) * s(apm::LOCAL_POSITION_NED_DATA::ID);
    let per_tick = match t.out_mode {
        // Three DO_SET_SERVOs, each answered by a COMMAND_ACK.
        OutMode::Servo => {
            down += 3.0 * t.rate_hz * s(apm::COMMAND_ACK_DATA::ID);
            3.0 * s(apm::COMMAND_LONG_DATA::ID)
        }
        OutMode::RcOverride => s(apm::RC_CHANNELS_OVERRIDE_DATA::ID),
        OutMode::Script => s(apm::SET_ACTUATOR_CONTROL_TARGET_DATA::ID),
    };
    let nvf = s(apm::NAMED_VALUE_FLOAT_DATA::ID);
    let up = t.rate_hz * per_tick
        + t.nv_hz * crate::daemon::report::NAMED_VALUES as f64 * nvf
        + s(apm::HEARTBEAT_DATA::ID);
    Needs { down, up }
}

/// The traffic fitted to a line: the control (and telemetry) rate and the report rate the
/// daemon uses, at most what the parameters ask.
#[derive(Debug, Clone, PartialEq)]
pub struct Fit {
    pub rate_hz: f64,
    pub nv_hz: f64,
    /// The fit is below what was asked (said as a warning, naming what to set).
    pub reduced: bool,
    /// The sentence for the log and the ground station.
    pub text: String,
}

/// Lowest control rate a fit goes to (DH_RATE_HZ's own minimum).
pub const RATE_MIN: f64 = 5.0;

/// Fit the traffic to the line: first the NAMED_VALUE_FLOAT reports (down to 1 Hz), then the
/// control rate, within [`DOWN_SHARE`] and [`UP_SHARE`] of the line.
pub fn fit(line: Line, t: &Traffic) -> Fit {
    let cap = line.bytes_per_s();
    let up_fits = |x: &Traffic| needs(x).up <= UP_SHARE * cap;
    let fits = |x: &Traffic| up_fits(x) && needs(x).down <= DOWN_SHARE * cap;
    let mut f = *t;
    while !up_fits(&f) && f.nv_hz > 1.0 {
        f.nv_hz = (f.nv_hz - 1.0).max(1.0);
    }
    while !fits(&f) && f.rate_hz > RATE_MIN {
        f.rate_hz = (f.rate_hz - 1.0).max(RATE_MIN).floor();
    }
    let n = needs(&f);
    let pct = |x: f64| 100.0 * x / cap;
    let head = format!(
        "serial {} baud carries {:.0} B/s each way: telemetry {:.0} B/s ({:.0} %), commands and reports {:.0} B/s ({:.0} %)",
        line.baud,
        cap,
        n.down,
        pct(n.down),
        n.up,
        pct(n.up)
    );
    let reduced = f.rate_hz < t.rate_hz || f.nv_hz < t.nv_hz || !fits(&f);
    let text = if !fits(&f) {
        format!(
            "{head} even at DH_RATE_HZ {:.0} and reports at 1 Hz: this line cannot carry it; set a faster SERIALn_BAUD{}",
            f.rate_hz,
            if t.out_mode == OutMode::Servo {
                " or DH_OUT_MODE 2"
            } else {
                ""
            }
        )
    } else if reduced {
        let mut what = Vec::new();
        if f.rate_hz < t.rate_hz {
            what.push(format!(
                "control and telemetry at {:.0} Hz, not DH_RATE_HZ {:.0}",
                f.rate_hz, t.rate_hz
            ));
        }
        if f.nv_hz < t.nv_hz {
            what.push(format!(
                "reports at {:.0} Hz, not DH_NV_RATE {:.0}",
                f.nv_hz, t.nv_hz
            ));
        }
        let fix = if t.out_mode == OutMode::Servo {
            "set DH_OUT_MODE 2 (one message a tick, no COMMAND_ACKs) or a faster SERIALn_BAUD"
        } else {
            "set a faster SERIALn_BAUD (or these rates, to be told nothing)"
        };
        format!("{head} once fitted: {}; {fix}", what.join(", "))
    } else {
        head
    };
    Fit {
        rate_hz: f.rate_hz,
        nv_hz: f.nv_hz,
        reduced,
        text,
    }
}

/// The line's use as measured: bytes each way per vehicle second over [`WINDOW_S`].
#[derive(Debug, Clone, Default)]
pub struct LineMeter {
    start: Option<(f64, u64, u64)>,
    full: bool,
    /// The last window's shares (received, sent) of the line.
    pub last: Option<(f64, f64)>,
}

impl LineMeter {
    /// The link's byte counters `rx`, `tx` at vehicle time `t`. Returns a sentence when the
    /// line turns full (from the autopilot: the daemon cannot slow what it is not asked
    /// for; `trim` says whether DH_TLM_TRIM already stops what the daemon does not read) or
    /// relieved.
    pub fn update(
        &mut self,
        line: Line,
        t: f64,
        rx: u64,
        tx: u64,
        trim: bool,
    ) -> Option<(bool, String)> {
        let Some((t0, rx0, tx0)) = self.start else {
            self.start = Some((t, rx, tx));
            return None;
        };
        let dt = t - t0;
        if dt < 0.0 || rx < rx0 || tx < tx0 {
            // A reboot (vehicle time restarted) or a new connection: start again.
            self.start = Some((t, rx, tx));
            return None;
        }
        if dt < WINDOW_S {
            return None;
        }
        self.start = Some((t, rx, tx));
        let cap = line.bytes_per_s();
        let down = (rx - rx0) as f64 / dt;
        let up = (tx - tx0) as f64 / dt;
        self.last = Some((down / cap, up / cap));
        let worst = (down / cap).max(up / cap);
        if !self.full && worst > FULL {
            self.full = true;
            let (who, rate) = if down >= up {
                ("the autopilot fills", down)
            } else {
                ("depthhold fills", up)
            };
            let fix = if down >= up && !trim {
                "set DH_TLM_TRIM 1 (stops, on this link of its own, what depthhold does not read) or a faster SERIALn_BAUD"
            } else if down >= up {
                "lower the autopilot's SRn_ stream rates on this port or set a faster SERIALn_BAUD"
            } else {
                "lower DH_RATE_HZ or DH_NV_RATE, or set a faster SERIALn_BAUD"
            };
            return Some((
                true,
                format!(
                    "serial: {who} {:.0} % of the {}-baud line ({rate:.0} of {cap:.0} B/s): telemetry comes late and thinned; {fix}",
                    100.0 * worst,
                    line.baud
                ),
            ));
        }
        if self.full && worst < RELIEVED {
            self.full = false;
            return Some((
                false,
                format!(
                    "serial: the line is at {:.0} % of its {} baud again",
                    100.0 * worst,
                    line.baud
                ),
            ));
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn traffic(out_mode: OutMode, rate_hz: f64) -> Traffic {
        Traffic {
            rate_hz,
            depth_id: apm::SCALED_PRESSURE2_DATA::ID,
            out_mode,
            nv_hz: 10.0,
            signed: false,
        }
    }

    #[test]
    fn frames_are_measured_at_their_full_length() {
        assert_eq!(frame_bytes(apm::ATTITUDE_DATA::ID, false), 40);
        assert_eq!(frame_bytes(apm::ATTITUDE_DATA::ID, true), 53);
    }

    /// ArduSub's default TELEM2 baud carries the daemon's default traffic (one message a
    /// tick to the watchdog script) as asked; signed, or with three DO_SET_SERVOs a tick and
    /// their ACKs, it does not, and the fit lowers the reports, then the control rate, and
    /// says so naming what to set.
    #[test]
    fn at_57600_baud_the_script_output_fits_and_more_is_fitted_and_said() {
        let line = Line { baud: 57_600 };
        let f = fit(line, &traffic(OutMode::Script, 50.0));
        assert!(!f.reduced, "{}", f.text);
        assert_eq!((f.rate_hz, f.nv_hz), (50.0, 10.0));
        assert!(f.text.contains("5760 B/s each way"), "{}", f.text);
        let n = needs(&traffic(OutMode::Script, 50.0));
        assert!((3000.0..4700.0).contains(&n.down), "{n:?}");
        assert!((2500.0..4700.0).contains(&n.up), "{n:?}");
        let signed = Traffic {
            signed: true,
            ..traffic(OutMode::Script, 50.0)
        };
        let f = fit(line, &signed);
        assert!(f.reduced && f.rate_hz < 50.0 && f.rate_hz >= 25.0, "{f:?}");
        assert!(f.text.contains("not DH_RATE_HZ 50"), "{}", f.text);
        let n = needs(&Traffic {
            rate_hz: f.rate_hz,
            nv_hz: f.nv_hz,
            ..signed
        });
        assert!(
            n.down <= DOWN_SHARE * 5760.0 && n.up <= UP_SHARE * 5760.0,
            "{n:?}"
        );
        let f = fit(line, &traffic(OutMode::Servo, 50.0));
        assert!(f.reduced && f.text.contains("DH_OUT_MODE 2"), "{}", f.text);
        // A line that carries nothing worth having: said so, not "fitted".
        let f = fit(Line { baud: 2_400 }, &traffic(OutMode::Servo, 50.0));
        assert!(f.reduced && f.rate_hz == RATE_MIN, "{f:?}");
        assert!(f.text.contains("cannot carry it"), "{}", f.text);
        // At 115 200 all of it fits.
        assert!(!fit(Line { baud: 115_200 }, &traffic(OutMode::Servo, 50.0)).reduced);
        assert!(!fit(Line { baud: 115_200 }, &signed).reduced);
    }

    #[test]
    fn a_full_line_is_said_once_and_its_relief_once() {
        let line = Line { baud: 57_600 };
        let mut m = LineMeter::default();
        assert!(m.update(line, 0.0, 0, 0, false).is_none());
        // 5 700 B/s from the autopilot for 10 s of vehicle time.
        let (warn, text) = m.update(line, 10.0, 57_000, 30_000, false).unwrap();
        assert!(
            warn && text.contains("99 %") && text.contains("DH_TLM_TRIM 1"),
            "{text}"
        );
        assert!(
            m.update(line, 20.0, 114_000, 60_000, false).is_none(),
            "said once"
        );
        let (warn, text) = m.update(line, 30.0, 150_000, 90_000, false).unwrap();
        assert!(!warn, "{text}");
        // Vehicle time restarted (a reboot): the window starts again, nothing said.
        assert!(m.update(line, 1.0, 150_100, 90_100, false).is_none());
    }
}
