//! Who we are and who the autopilot is. The daemon adopts the system id of the first
//! autopilot it hears (a HEARTBEAT whose `autopilot` is not MAV_AUTOPILOT_INVALID and whose
//! type is neither a GCS nor an onboard controller), keeps its own component id, reads the
//! armed flag from that autopilot's HEARTBEATs, and forgets it when its HEARTBEATs stop for
//! [`AUTOPILOT_TIMEOUT`] seconds of wall time; the next autopilot heard is adopted afresh.
//! Pure: the caller passes the wall time.

pub use crate::link::messages::is_autopilot_heartbeat;
use mavlink::MavHeader;
use mavlink::dialects::ardupilotmega::{HEARTBEAT_DATA, MavModeFlag};

/// Before any autopilot is heard, HEARTBEATs go out with ArduSub's default system id, so a
/// router or a `udpout` peer learns where we are.
pub const PROVISIONAL_SYSID: u8 = 1;

/// Wall seconds without the adopted autopilot's HEARTBEAT after which it counts as gone.
pub const AUTOPILOT_TIMEOUT: f64 = 5.0;

/// The adopted autopilot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Autopilot {
    pub sysid: u8,
    pub compid: u8,
    pub armed: bool,
    pub last_heartbeat: f64,
}

/// What a HEARTBEAT changed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HeartbeatEvent {
    /// A new autopilot was adopted.
    Adopted {
        sysid: u8,
        compid: u8,
    },
    Armed,
    Disarmed,
}

#[derive(Debug, Clone)]
pub struct Identity {
    sysid: u8,
    compid: u8,
    autopilot: Option<Autopilot>,
}

impl Identity {
    pub fn new(compid: u8) -> Self {
        Self {
            sysid: PROVISIONAL_SYSID,
            compid,
            autopilot: None,
        }
    }

    /// Our system id (the autopilot's once adopted).
    pub fn sysid(&self) -> u8 {
        self.sysid
    }

    pub fn compid(&self) -> u8 {
        self.compid
    }

    pub fn autopilot(&self) -> Option<&Autopilot> {
        self.autopilot.as_ref()
    }

    pub fn armed(&self) -> bool {
        self.autopilot.is_some_and(|a| a.armed)
    }

    /// Is this message from the adopted autopilot?
    pub fn is_autopilot(&self, h: &MavHeader) -> bool {
        self.autopilot
            .is_some_and(|a| h.system_id == u32::from(a.sysid) && h.component_id == a.compid)
    }

    /// Is this header our own (a loop in the routing)?
    pub fn is_self(&self, h: &MavHeader) -> bool {
        h.system_id == u32::from(self.sysid) && h.component_id == self.compid
    }

    /// A HEARTBEAT arrived at wall time `wall`.
    pub fn on_heartbeat(
        &mut self,
        wall: f64,
        h: &MavHeader,
        hb: &HEARTBEAT_DATA,
    ) -> Option<HeartbeatEvent> {
        let armed = hb
            .base_mode
            .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED);
        if let Some(a) = self.autopilot.as_mut() {
            if h.system_id != u32::from(a.sysid) || h.component_id != a.compid {
                return None;
            }
            a.last_heartbeat = wall;
            let was = a.armed;
            a.armed = armed;
            return match (was, armed) {
                (false, true) => Some(HeartbeatEvent::Armed),
                (true, false) => Some(HeartbeatEvent::Disarmed),
                _ => None,
            };
        }
        if !is_autopilot_heartbeat(hb) {
            return None;
        }
        let sysid = u8::try_from(h.system_id).ok().filter(|&s| s != 0)?;
        self.sysid = sysid;
        self.autopilot = Some(Autopilot {
            sysid,
            compid: h.component_id,
            armed,
            last_heartbeat: wall,
        });
        Some(HeartbeatEvent::Adopted {
            sysid,
            compid: h.component_id,
        })
    }

    /// Forget the autopilot if its HEARTBEATs stopped. Returns the one forgotten. Our system
    /// id stays until another autopilot is adopted.
    pub fn check_timeout(&mut self, wall: f64) -> Option<Autopilot> {
        let a = self.autopilot?;
        if wall - a.last_heartbeat > AUTOPILOT_TIMEOUT {
            self.autopilot = None;
            return Some(a);
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::messages::header;
    use mavlink::dialects::ardupilotmega::{MavAutopilot, MavType};

    fn hb(mavtype: MavType, autopilot: MavAutopilot, armed: bool) -> HEARTBEAT_DATA {
        HEARTBEAT_DATA {
            custom_mode: 0,
            mavtype,
            autopilot,
            base_mode: if armed {
                MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED
            } else {
                MavModeFlag::empty()
            },
            system_status: mavlink::dialects::ardupilotmega::MavState::MAV_STATE_STANDBY,
            mavlink_version: 3,
        }
    }

    const SUB: MavType = MavType::MAV_TYPE_SUBMARINE;
    const APM: MavAutopilot = MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA;

    #[test]
    fn adopts_the_first_autopilot_not_a_gcs_or_companion() {
        let mut id = Identity::new(192);
        assert_eq!(id.sysid(), PROVISIONAL_SYSID);
        let gcs = hb(
            MavType::MAV_TYPE_GCS,
            MavAutopilot::MAV_AUTOPILOT_INVALID,
            false,
        );
        assert_eq!(id.on_heartbeat(0.0, &header(255, 190), &gcs), None);
        let other = hb(MavType::MAV_TYPE_ONBOARD_CONTROLLER, APM, false);
        assert_eq!(id.on_heartbeat(0.0, &header(7, 191), &other), None);
        let invalid = hb(SUB, MavAutopilot::MAV_AUTOPILOT_INVALID, false);
        assert_eq!(id.on_heartbeat(0.0, &header(7, 1), &invalid), None);
        assert_eq!(
            id.on_heartbeat(0.5, &header(7, 1), &hb(SUB, APM, false)),
            Some(HeartbeatEvent::Adopted {
                sysid: 7,
                compid: 1
            })
        );
        assert_eq!(id.sysid(), 7);
        assert!(id.is_autopilot(&header(7, 1)));
        assert!(!id.is_autopilot(&header(7, 2)));
        assert!(id.is_self(&header(7, 192)));
        // A second vehicle is ignored.
        assert_eq!(
            id.on_heartbeat(0.6, &header(8, 1), &hb(SUB, APM, true)),
            None
        );
        assert!(!id.armed());
    }

    #[test]
    fn follows_arming_and_forgets_a_silent_autopilot() {
        let mut id = Identity::new(192);
        id.on_heartbeat(0.0, &header(1, 1), &hb(SUB, APM, false));
        assert_eq!(
            id.on_heartbeat(1.0, &header(1, 1), &hb(SUB, APM, true)),
            Some(HeartbeatEvent::Armed)
        );
        assert!(id.armed());
        assert_eq!(id.check_timeout(5.9), None);
        assert!(id.check_timeout(6.1).is_some());
        assert!(!id.armed());
        assert_eq!(id.sysid(), 1, "kept until another is adopted");
        // The next one heard (here a different system) is adopted.
        assert_eq!(
            id.on_heartbeat(7.0, &header(3, 1), &hb(SUB, APM, true)),
            Some(HeartbeatEvent::Adopted {
                sysid: 3,
                compid: 1
            })
        );
        assert!(id.armed());
    }
}
