//! Whom `udpin` listens to: the address of the autopilot, pinned. The first address that sends
//! a datagram holding an autopilot's HEARTBEAT (`messages::is_autopilot_heartbeat`: not a
//! ground station, not a companion) is pinned; from then on datagrams from any other address
//! are dropped whole and counted, and replies go to the pinned address only. Before the pin
//! nothing is delivered (nobody to answer yet; a stranger's PARAM_SET must not get in first).
//!
//! Re-pinning: when the pinned address has sent no valid frame for [`REPIN_SILENCE`], the next
//! address that sends an autopilot's HEARTBEAT is pinned instead (an autopilot or router that
//! restarted on a new source port). An impostor can take the pin only while the autopilot is
//! silent — the daemon is then in FAILSAFE, its fins neutral — and even then its replies, the
//! fin commands, go to the impostor, not to the vehicle. The autopilot coming back to its old
//! address while another holds the pin is dropped until that one falls silent: reported, so an
//! operator sees it.
//!
//! Strangers are reported at most once per [`REPORT_EVERY`] (count since the last report and
//! the last address). Pure: the caller passes the time.

use super::frame::Decoded;
use super::messages::is_autopilot_heartbeat;
use mavlink::dialects::ardupilotmega::MavMessage;
use std::net::SocketAddr;
use std::time::Duration;

/// Silence of the pinned address after which another may take the pin.
pub const REPIN_SILENCE: Duration = Duration::from_secs(2);
/// Shortest time between two reports of dropped strangers.
pub const REPORT_EVERY: Duration = Duration::from_secs(10);

/// What the pin decided about one datagram.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Admit {
    /// Deliver its frames.
    pub deliver: bool,
    /// Something to say (log and ground station).
    pub report: Option<String>,
}

/// The pin and its counters.
#[derive(Debug, Clone, Default)]
pub struct Pin {
    peer: Option<SocketAddr>,
    /// When the pinned address last sent a valid frame.
    heard: Duration,
    dropped: u64,
    unreported: u64,
    last_stranger: Option<SocketAddr>,
    last_report: Option<Duration>,
}

impl Pin {
    /// The pinned address.
    pub fn peer(&self) -> Option<SocketAddr> {
        self.peer
    }

    /// Datagrams dropped because they came from another address.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Judge a datagram from `from` whose valid frames are `frames` (at least one), at `now`.
    pub fn admit(&mut self, now: Duration, from: SocketAddr, frames: &[Decoded]) -> Admit {
        if self.peer == Some(from) {
            self.heard = now;
            return Admit {
                deliver: true,
                report: None,
            };
        }
        let silent = self
            .peer
            .is_none_or(|_| now.saturating_sub(self.heard) >= REPIN_SILENCE);
        if silent && frames.iter().any(from_an_autopilot) {
            let report = match self.peer.replace(from) {
                None => format!("udpin: pinned to the autopilot at {from}"),
                Some(old) => format!(
                    "udpin: the autopilot moved from {old} to {from} ({:.1} s silent): re-pinned",
                    now.saturating_sub(self.heard).as_secs_f64()
                ),
            };
            self.heard = now;
            return Admit {
                deliver: true,
                report: Some(report),
            };
        }
        self.dropped += 1;
        self.unreported += 1;
        self.last_stranger = Some(from);
        let due = self
            .last_report
            .is_none_or(|t| now.saturating_sub(t) >= REPORT_EVERY);
        let report = due.then(|| {
            self.last_report = Some(now);
            let n = std::mem::take(&mut self.unreported);
            match self.peer {
                Some(p) => format!(
                    "udpin: dropped {n} datagram(s) not from the autopilot at {p} (last from {from})"
                ),
                None => format!(
                    "udpin: dropped {n} datagram(s) before any autopilot HEARTBEAT (last from {from})"
                ),
            }
        });
        Admit {
            deliver: false,
            report,
        }
    }
}

fn from_an_autopilot(d: &Decoded) -> bool {
    matches!(&d.msg, MavMessage::HEARTBEAT(hb) if is_autopilot_heartbeat(hb))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::frame::FrameEncoder;
    use crate::link::frame::decode_datagram;
    use crate::link::messages::{companion_heartbeat, header, heartbeat};
    use mavlink::dialects::ardupilotmega::{MavAutopilot, MavModeFlag, MavState, MavType};

    fn frames(sysid: u8, compid: u8, msg: &MavMessage) -> Vec<Decoded> {
        let bytes = FrameEncoder::default()
            .encode(&header(sysid, compid), msg)
            .unwrap();
        decode_datagram(&bytes)
    }

    fn autopilot() -> Vec<Decoded> {
        frames(
            1,
            1,
            &heartbeat(
                MavType::MAV_TYPE_SUBMARINE,
                MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
                MavModeFlag::empty(),
                19,
                MavState::MAV_STATE_STANDBY,
            ),
        )
    }

    fn gcs() -> Vec<Decoded> {
        frames(255, 190, &companion_heartbeat(MavState::MAV_STATE_ACTIVE))
    }

    fn at(s: f64) -> Duration {
        Duration::from_secs_f64(s)
    }

    const AP: &str = "127.0.0.1:14550";
    const STRANGER: &str = "127.0.0.1:40000";

    #[test]
    fn the_first_autopilot_is_pinned_and_strangers_are_dropped_and_reported_rarely() {
        let mut pin = Pin::default();
        let (ap, stranger) = (AP.parse().unwrap(), STRANGER.parse().unwrap());
        let a = pin.admit(at(0.0), stranger, &gcs());
        assert!(!a.deliver, "nothing before an autopilot");
        assert!(a.report.unwrap().contains("before any autopilot"));
        let a = pin.admit(at(0.1), ap, &autopilot());
        assert!(
            a.deliver
                && a.report
                    .unwrap()
                    .contains("pinned to the autopilot at 127.0.0.1:14550")
        );
        // A stranger with the autopilot's own HEARTBEAT, 1000 times in 9 s while the autopilot
        // talks: dropped, and not reported again before REPORT_EVERY after the first report.
        let mut reports = Vec::new();
        for i in 0..1000 {
            let t = 0.2 + f64::from(i) * 0.009;
            if i % 50 == 0 {
                assert!(pin.admit(at(t), ap, &gcs()).deliver);
            }
            reports.extend(pin.admit(at(t), stranger, &autopilot()).report);
        }
        assert!(reports.is_empty(), "{reports:?}");
        pin.admit(at(9.5), ap, &gcs());
        let a = pin.admit(at(10.0), stranger, &autopilot());
        let text = a.report.unwrap();
        assert!(
            text.contains("dropped 1001") && text.contains("40000"),
            "{text}"
        );
        assert_eq!(pin.dropped(), 1002);
        assert_eq!(pin.peer(), Some(ap));
    }

    #[test]
    fn a_silent_autopilot_may_be_replaced_by_one_that_moved() {
        let mut pin = Pin::default();
        let (ap, moved): (SocketAddr, SocketAddr) =
            (AP.parse().unwrap(), STRANGER.parse().unwrap());
        pin.admit(at(0.0), ap, &autopilot());
        // Talking: the new address is refused even with an autopilot's HEARTBEAT.
        pin.admit(at(1.5), ap, &gcs());
        assert!(!pin.admit(at(3.0), moved, &autopilot()).deliver);
        // Silent for REPIN_SILENCE: a datagram without an autopilot HEARTBEAT does not take it,
        // one with it does.
        assert!(!pin.admit(at(3.6), moved, &gcs()).deliver);
        let a = pin.admit(at(3.7), moved, &autopilot());
        assert!(a.deliver, "re-pinned");
        assert!(
            a.report
                .unwrap()
                .contains("moved from 127.0.0.1:14550 to 127.0.0.1:40000")
        );
        assert_eq!(pin.peer(), Some(moved));
        // And the old address is now the stranger.
        assert!(!pin.admit(at(3.8), ap, &autopilot()).deliver);
    }
}
