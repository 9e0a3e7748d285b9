//! Who may change the hold: ArduPilot's SYSID_ENFORCE and MAV_GCS_SYSID, as
//! `DH_SYSID_ENFORCE` and `DH_GCS_SYSID`. When enforced, a message that would change the
//! daemon — PARAM_SET, SET_POSITION_TARGET_GLOBAL_INT / _LOCAL_NED, COMMAND_LONG / COMMAND_INT
//! addressed to it — is obeyed only from the ground station's system id or from the vehicle's
//! own system (the autopilot and its components, e.g. a Lua script on it). Anything else
//! changes nothing; each refused sender is told once (a STATUSTEXT and a log line) and then
//! only counted. Reading (PARAM_REQUEST_LIST / _READ) stays open to everyone, as on ArduPilot.
//! Pure: no clock, no socket.

use mavlink::MavHeader;
use mavlink::dialects::ardupilotmega::MavMessage;
use std::collections::BTreeSet;

/// Refused senders remembered so that each is told only once; beyond this many, further
/// strangers are refused and counted without a message (a sysid sweep cannot grow memory or
/// flood the ground station).
pub const TOLD_MAX: usize = 64;

/// The rule in force: the parameters, and who we and the vehicle are.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rule {
    /// DH_SYSID_ENFORCE.
    pub enforce: bool,
    /// DH_GCS_SYSID.
    pub gcs_sysid: u8,
    /// The vehicle's system id (the adopted autopilot's; we speak as it).
    pub vehicle_sysid: u8,
    /// Our component id.
    pub compid: u8,
}

/// What to do with one message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Verdict {
    /// Not a change, or a change from someone allowed to make it.
    Allowed,
    /// A change from someone who may not make it: drop it. `tell` is the sentence for the
    /// ground station and the log the first time this sender is refused (`None` after).
    Refused { tell: Option<String> },
}

/// Refusals so far.
#[derive(Debug, Clone, Default)]
pub struct Authority {
    told: BTreeSet<(u32, u8)>,
    refused: u64,
}

/// The name of `msg` when it is a change addressed to us (`None` for everything else: reads,
/// telemetry, and changes meant for another component). The targets are those the handlers
/// act on: PARAM_SET also when broadcast (as the parameter server answers it), set-points and
/// commands only when addressed to our component.
pub fn change_to_us(msg: &MavMessage, sysid: u8, compid: u8) -> Option<&'static str> {
    let ours = |ts: u8, tc: u8| ts == sysid && tc == compid;
    match msg {
        MavMessage::PARAM_SET(p)
            if (p.target_system == sysid || p.target_system == 0)
                && (p.target_component == compid || p.target_component == 0) =>
        {
            Some("PARAM_SET")
        }
        MavMessage::SET_POSITION_TARGET_GLOBAL_INT(s)
            if ours(s.target_system, s.target_component) =>
        {
            Some("SET_POSITION_TARGET_GLOBAL_INT")
        }
        MavMessage::SET_POSITION_TARGET_LOCAL_NED(s)
            if ours(s.target_system, s.target_component) =>
        {
            Some("SET_POSITION_TARGET_LOCAL_NED")
        }
        MavMessage::COMMAND_LONG(c) if ours(c.target_system, c.target_component) => {
            Some("COMMAND_LONG")
        }
        MavMessage::COMMAND_INT(c) if ours(c.target_system, c.target_component) => {
            Some("COMMAND_INT")
        }
        _ => None,
    }
}

impl Authority {
    /// Judge one received message under `rule`.
    pub fn judge(&mut self, h: &MavHeader, msg: &MavMessage, rule: Rule) -> Verdict {
        let Some(what) = change_to_us(msg, rule.vehicle_sysid, rule.compid) else {
            return Verdict::Allowed;
        };
        if !rule.enforce
            || h.system_id == u32::from(rule.gcs_sysid)
            || h.system_id == u32::from(rule.vehicle_sysid)
        {
            return Verdict::Allowed;
        }
        self.refused += 1;
        let sender = (h.system_id, h.component_id);
        let first = self.told.len() < TOLD_MAX && self.told.insert(sender);
        Verdict::Refused {
            tell: first.then(|| {
                format!(
                    "{what} from {}/{} refused: only the GCS (DH_GCS_SYSID {}) or the vehicle may change the hold (DH_SYSID_ENFORCE)",
                    h.system_id, h.component_id, rule.gcs_sysid
                )
            }),
        }
    }

    /// Messages refused since start.
    pub fn refused(&self) -> u64 {
        self.refused
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::messages::{DAEMON_COMPID, header};
    use mavlink::dialects::ardupilotmega as apm;

    const RULE: Rule = Rule {
        enforce: true,
        gcs_sysid: 255,
        vehicle_sysid: 1,
        compid: DAEMON_COMPID,
    };

    fn param_set(ts: u8, tc: u8) -> MavMessage {
        MavMessage::PARAM_SET(apm::PARAM_SET_DATA {
            target_system: ts,
            target_component: tc,
            ..apm::PARAM_SET_DATA::DEFAULT
        })
    }

    fn setpoint() -> MavMessage {
        MavMessage::SET_POSITION_TARGET_GLOBAL_INT(apm::SET_POSITION_TARGET_GLOBAL_INT_DATA {
            target_system: 1,
            target_component: DAEMON_COMPID,
            ..apm::SET_POSITION_TARGET_GLOBAL_INT_DATA::DEFAULT
        })
    }

    #[test]
    fn a_stranger_is_refused_and_told_once() {
        let mut a = Authority::default();
        let m = param_set(1, DAEMON_COMPID);
        let Verdict::Refused { tell: Some(text) } = a.judge(&header(42, 190), &m, RULE) else {
            panic!("sysid 42 was not refused with a reason");
        };
        assert!(
            text.contains("PARAM_SET from 42/190") && text.contains("DH_GCS_SYSID 255"),
            "{text}"
        );
        assert_eq!(
            a.judge(&header(42, 190), &setpoint(), RULE),
            Verdict::Refused { tell: None }
        );
        assert!(matches!(
            a.judge(&header(43, 190), &m, RULE),
            Verdict::Refused { tell: Some(_) }
        ));
        assert_eq!(a.refused(), 3);
    }

    #[test]
    fn the_gcs_and_the_vehicle_may_change_it_and_anyone_may_read() {
        let mut a = Authority::default();
        let m = param_set(0, 0);
        assert_eq!(a.judge(&header(255, 190), &m, RULE), Verdict::Allowed);
        assert_eq!(a.judge(&header(1, 1), &setpoint(), RULE), Verdict::Allowed);
        let read = MavMessage::PARAM_REQUEST_LIST(apm::PARAM_REQUEST_LIST_DATA {
            target_system: 1,
            target_component: DAEMON_COMPID,
        });
        assert_eq!(a.judge(&header(42, 190), &read, RULE), Verdict::Allowed);
        let other = Rule {
            gcs_sysid: 42,
            ..RULE
        };
        assert_eq!(a.judge(&header(42, 190), &m, other), Verdict::Allowed);
        assert_eq!(a.refused(), 0);
    }

    #[test]
    fn not_enforced_everyone_may_change_it() {
        let mut a = Authority::default();
        let open = Rule {
            enforce: false,
            ..RULE
        };
        assert_eq!(
            a.judge(&header(42, 190), &param_set(1, DAEMON_COMPID), open),
            Verdict::Allowed
        );
    }

    #[test]
    fn changes_for_another_component_are_not_ours_to_judge() {
        let mut a = Authority::default();
        // A PARAM_SET for the autopilot, forwarded to us by its routing.
        assert_eq!(
            a.judge(&header(42, 190), &param_set(1, 1), RULE),
            Verdict::Allowed
        );
        let cmd = MavMessage::COMMAND_LONG(apm::COMMAND_LONG_DATA {
            target_system: 1,
            target_component: 1,
            ..apm::COMMAND_LONG_DATA::DEFAULT
        });
        assert_eq!(a.judge(&header(42, 190), &cmd, RULE), Verdict::Allowed);
        let ours = MavMessage::COMMAND_INT(apm::COMMAND_INT_DATA {
            target_system: 1,
            target_component: DAEMON_COMPID,
            ..apm::COMMAND_INT_DATA::DEFAULT
        });
        assert!(matches!(
            a.judge(&header(42, 190), &ours, RULE),
            Verdict::Refused { .. }
        ));
    }

    #[test]
    fn a_sysid_sweep_is_told_at_most_told_max_times() {
        let mut a = Authority::default();
        let m = param_set(1, DAEMON_COMPID);
        let told = (0..=254u8)
            .flat_map(|s| (0..4u8).map(move |c| (s, c)))
            .filter(|&(s, _)| s != 1 && s != 255)
            .filter(|&(s, c)| {
                matches!(
                    a.judge(&header(s, c), &m, RULE),
                    Verdict::Refused { tell: Some(_) }
                )
            })
            .count();
        assert_eq!(told, TOLD_MAX);
    }
}
