//! Who may change the hold: ArduPilot's SYSID_ENFORCE and MAV_GCS_SYSID, as
//! `DH_SYSID_ENFORCE` and `DH_GCS_SYSID`. When enforced, a message that would change the
//! daemon — PARAM_SET, SET_POSITION_TARGET_GLOBAL_INT / _LOCAL_NED, COMMAND_LONG / COMMAND_INT
//! addressed to it — is obeyed only from the ground station's system id or from the vehicle's
//! own system (the autopilot and its components, e.g. a Lua script on it). Anything else
//! changes nothing; each refused sender is told once (a STATUSTEXT and a log line) and then
//! only counted. Reading (PARAM_REQUEST_LIST / _READ) stays open to everyone, as on ArduPilot.
//!
//! With a signing key (`depthhold run --signing-key`), a change must also be validly signed
//! (the link drops forged and replayed frames before this), whoever sends it; and the
//! autopilot's telemetry is used only signed unless `DH_SIGN_TLM` is 1 (ArduSub signs its own
//! once it has the key). Pure: no clock, no socket.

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
    /// A signing key is set: changes must be signed.
    pub signing: bool,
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
    unsigned_telemetry: u64,
    unreported_telemetry: u64,
    telemetry_report: Option<f64>,
}

/// Shortest wall time between two reports of unsigned telemetry dropped.
pub const TELEMETRY_REPORT_EVERY: f64 = 10.0;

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
    /// Judge one received message under `rule`; `signed`: it was validly signed.
    pub fn judge(&mut self, h: &MavHeader, msg: &MavMessage, signed: bool, rule: Rule) -> Verdict {
        let Some(what) = change_to_us(msg, rule.vehicle_sysid, rule.compid) else {
            return Verdict::Allowed;
        };
        let why = if rule.signing && !signed {
            "refused: not signed, and signing is on"
        } else if rule.enforce
            && h.system_id != u32::from(rule.gcs_sysid)
            && h.system_id != u32::from(rule.vehicle_sysid)
        {
            "refused: only the GCS (DH_GCS_SYSID) or the vehicle may change the hold (DH_SYSID_ENFORCE)"
        } else {
            return Verdict::Allowed;
        };
        self.refused += 1;
        let sender = (h.system_id, h.component_id);
        let first = self.told.len() < TOLD_MAX && self.told.insert(sender);
        Verdict::Refused {
            tell: first.then(|| format!("{what} from {}/{} {why}", h.system_id, h.component_id)),
        }
    }

    /// The autopilot's telemetry arrived unsigned while signing is on and DH_SIGN_TLM is 0:
    /// count it; the sentence to say when a report is due (wall seconds).
    pub fn unsigned_telemetry(&mut self, wall: f64) -> Option<String> {
        self.unsigned_telemetry += 1;
        self.unreported_telemetry += 1;
        let due = self
            .telemetry_report
            .is_none_or(|t| wall - t >= TELEMETRY_REPORT_EVERY);
        due.then(|| {
            self.telemetry_report = Some(wall);
            format!(
                "signing: {} unsigned frame(s) of the autopilot not used (DH_SIGN_TLM 1 accepts them)",
                std::mem::take(&mut self.unreported_telemetry)
            )
        })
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
        signing: false,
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
        let Verdict::Refused { tell: Some(text) } = a.judge(&header(42, 190), &m, false, RULE)
        else {
            panic!("sysid 42 was not refused with a reason");
        };
        assert!(
            text.contains("PARAM_SET from 42/190") && text.contains("DH_SYSID_ENFORCE"),
            "{text}"
        );
        assert_eq!(
            a.judge(&header(42, 190), &setpoint(), false, RULE),
            Verdict::Refused { tell: None }
        );
        assert!(matches!(
            a.judge(&header(43, 190), &m, false, RULE),
            Verdict::Refused { tell: Some(_) }
        ));
        assert_eq!(a.refused(), 3);
    }

    #[test]
    fn the_gcs_and_the_vehicle_may_change_it_and_anyone_may_read() {
        let mut a = Authority::default();
        let m = param_set(0, 0);
        assert_eq!(
            a.judge(&header(255, 190), &m, false, RULE),
            Verdict::Allowed
        );
        assert_eq!(
            a.judge(&header(1, 1), &setpoint(), false, RULE),
            Verdict::Allowed
        );
        let read = MavMessage::PARAM_REQUEST_LIST(apm::PARAM_REQUEST_LIST_DATA {
            target_system: 1,
            target_component: DAEMON_COMPID,
        });
        assert_eq!(
            a.judge(&header(42, 190), &read, false, RULE),
            Verdict::Allowed
        );
        let other = Rule {
            gcs_sysid: 42,
            ..RULE
        };
        assert_eq!(
            a.judge(&header(42, 190), &m, false, other),
            Verdict::Allowed
        );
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
            a.judge(&header(42, 190), &param_set(1, DAEMON_COMPID), false, open),
            Verdict::Allowed
        );
    }

    #[test]
    fn changes_for_another_component_are_not_ours_to_judge() {
        let mut a = Authority::default();
        // A PARAM_SET for the autopilot, forwarded to us by its routing.
        assert_eq!(
            a.judge(&header(42, 190), &param_set(1, 1), false, RULE),
            Verdict::Allowed
        );
        let cmd = MavMessage::COMMAND_LONG(apm::COMMAND_LONG_DATA {
            target_system: 1,
            target_component: 1,
            ..apm::COMMAND_LONG_DATA::DEFAULT
        });
        assert_eq!(
            a.judge(&header(42, 190), &cmd, false, RULE),
            Verdict::Allowed
        );
        let ours = MavMessage::COMMAND_INT(apm::COMMAND_INT_DATA {
            target_system: 1,
            target_component: DAEMON_COMPID,
            ..apm::COMMAND_INT_DATA::DEFAULT
        });
        assert!(matches!(
            a.judge(&header(42, 190), &ours, false, RULE),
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
                    a.judge(&header(s, c), &m, false, RULE),
                    Verdict::Refused { tell: Some(_) }
                )
            })
            .count();
        assert_eq!(told, TOLD_MAX);
    }

    #[test]
    fn with_signing_on_a_change_must_be_signed_whoever_sends_it() {
        let mut a = Authority::default();
        let signing = Rule {
            signing: true,
            ..RULE
        };
        let m = param_set(1, DAEMON_COMPID);
        let Verdict::Refused { tell: Some(text) } = a.judge(&header(255, 190), &m, false, signing)
        else {
            panic!("an unsigned PARAM_SET from the GCS was not refused");
        };
        assert!(text.contains("not signed"), "{text}");
        assert_eq!(
            a.judge(&header(255, 190), &m, true, signing),
            Verdict::Allowed
        );
        assert!(
            matches!(
                a.judge(&header(42, 190), &m, true, signing),
                Verdict::Refused { .. }
            ),
            "signed, but not the GCS"
        );
        assert!(a.unsigned_telemetry(0.0).is_some());
        assert!(a.unsigned_telemetry(5.0).is_none());
        let text = a.unsigned_telemetry(10.0).unwrap();
        assert!(text.contains("2 unsigned"), "{text}");
    }
}
