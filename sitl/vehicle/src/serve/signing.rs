//! MAVLink 2 signing on the SITL's UDP port, as ArduSub's MAVLink layer does it: a
//! SETUP_SIGNING aimed at the vehicle sets the key (all zeros: signing off) — refused while
//! armed, as ArduSub refuses; once a key is set the vehicle signs everything it sends,
//! forged and replayed frames are dropped before routing, and unsigned messages that would
//! change the vehicle (parameters, commands, RC overrides, manual control, set-points, a new
//! key) are not handled by it. They are still routed: each component judges what is addressed
//! to it (the daemon refuses unsigned changes itself). The key lives in memory only.

use depthhold::link::MavMessage;
use depthhold::link::frame::Signer;
use depthhold::link::messages::AUTOPILOT_COMPID;
use depthhold::link::signing::{ReplayGuard, Signature, SigningKey, check_frame, timestamp_at};
use mavlink::MavHeader;
use std::sync::{Arc, Mutex, PoisonError};
use std::time::SystemTime;

/// The key in force and the replay rule, shared by the receiver and the sender.
#[derive(Debug, Default)]
pub struct SigningState {
    key: Option<SigningKey>,
    /// Bumped at every key change, so each client's encoder picks the new key up.
    generation: u64,
    guard: ReplayGuard,
    /// Whether the vehicle is armed (SETUP_SIGNING is refused then).
    pub armed: bool,
}

pub type SharedSigning = Arc<Mutex<SigningState>>;

pub fn lock(s: &SharedSigning) -> std::sync::MutexGuard<'_, SigningState> {
    s.lock().unwrap_or_else(PoisonError::into_inner)
}

/// What to do with one received frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Judged {
    /// Route it; `handle`: the vehicle may act on it.
    Pass { handle: bool },
    /// Forged, replayed, or a SETUP_SIGNING consumed here: nothing more.
    Drop,
}

/// Messages that change the vehicle (ArduSub refuses them unsigned once it has a key).
fn changes_vehicle(msg: &MavMessage) -> bool {
    matches!(
        msg,
        MavMessage::PARAM_SET(_)
            | MavMessage::COMMAND_LONG(_)
            | MavMessage::COMMAND_INT(_)
            | MavMessage::RC_CHANNELS_OVERRIDE(_)
            | MavMessage::MANUAL_CONTROL(_)
            | MavMessage::SET_POSITION_TARGET_GLOBAL_INT(_)
            | MavMessage::SET_POSITION_TARGET_LOCAL_NED(_)
            | MavMessage::SETUP_SIGNING(_)
    )
}

impl SigningState {
    pub fn generation(&self) -> u64 {
        self.generation
    }

    /// A signer for a client's encoder, if a key is set (link id per client).
    pub fn signer(&self, link_id: u8) -> Option<Signer> {
        let now = timestamp_at(SystemTime::now());
        self.key.clone().map(|k| Signer::new(k, link_id, now))
    }

    /// Judge a frame (`bytes`: the whole frame) before it is routed.
    pub fn judge(&mut self, bytes: &[u8], h: &MavHeader, msg: &MavMessage) -> Judged {
        let signed = match &self.key {
            None => false,
            Some(key) => match check_frame(bytes, key) {
                Signature::Unsigned => false,
                Signature::Forged => return Judged::Drop,
                Signature::Valid { link_id, timestamp } => {
                    if !self
                        .guard
                        .accept(link_id, h.system_id, h.component_id, timestamp)
                    {
                        return Judged::Drop;
                    }
                    true
                }
            },
        };
        let trusted = self.key.is_none() || signed || !changes_vehicle(msg);
        if let MavMessage::SETUP_SIGNING(s) = msg
            && s.target_system == crate::autopilot::SYSID
            && (s.target_component == AUTOPILOT_COMPID || s.target_component == 0)
        {
            if trusted && !self.armed {
                self.key = (s.secret_key != [0; 32]).then(|| SigningKey::from_bytes(s.secret_key));
                self.generation += 1;
                self.guard = ReplayGuard::new(s.initial_timestamp);
            }
            return Judged::Drop;
        }
        Judged::Pass { handle: trusted }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use depthhold::link::frame::FrameEncoder;
    use depthhold::link::messages::header;
    use mavlink::dialects::ardupilotmega as apm;

    fn setup(key: [u8; 32]) -> MavMessage {
        MavMessage::SETUP_SIGNING(apm::SETUP_SIGNING_DATA {
            initial_timestamp: 1_000,
            target_system: 1,
            target_component: 1,
            secret_key: key,
        })
    }

    fn param_set() -> MavMessage {
        MavMessage::PARAM_SET(apm::PARAM_SET_DATA {
            target_system: 1,
            target_component: 1,
            ..apm::PARAM_SET_DATA::DEFAULT
        })
    }

    fn frame(msg: &MavMessage, signer: Option<Signer>) -> Vec<u8> {
        let mut e = FrameEncoder::default();
        e.set_signer(signer);
        e.encode(&header(255, 190), msg).unwrap()
    }

    #[test]
    fn after_setup_signing_unsigned_changes_are_not_handled_and_forgeries_are_dropped() {
        let mut s = SigningState::default();
        let h = header(255, 190);
        let ps = param_set();
        assert_eq!(
            s.judge(&frame(&ps, None), &h, &ps),
            Judged::Pass { handle: true }
        );
        s.armed = true;
        let m = setup([9; 32]);
        assert_eq!(s.judge(&frame(&m, None), &h, &m), Judged::Drop);
        assert!(s.signer(0).is_none(), "refused while armed");
        s.armed = false;
        assert_eq!(s.judge(&frame(&m, None), &h, &m), Judged::Drop);
        let key = SigningKey::from_bytes([9; 32]);
        assert!(s.signer(0).is_some());
        assert_eq!(
            s.judge(&frame(&ps, None), &h, &ps),
            Judged::Pass { handle: false }
        );
        let hb = MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA::DEFAULT);
        assert_eq!(
            s.judge(&frame(&hb, None), &h, &hb),
            Judged::Pass { handle: true }
        );
        let signed = frame(&ps, Some(Signer::new(key, 2, 5_000)));
        assert_eq!(s.judge(&signed, &h, &ps), Judged::Pass { handle: true });
        assert_eq!(s.judge(&signed, &h, &ps), Judged::Drop, "a replay");
        let forged = frame(
            &ps,
            Some(Signer::new(SigningKey::from_bytes([1; 32]), 2, 9_000)),
        );
        assert_eq!(s.judge(&forged, &h, &ps), Judged::Drop);
        // An unsigned SETUP_SIGNING cannot take the key away.
        let off = setup([0; 32]);
        assert_eq!(s.judge(&frame(&off, None), &h, &off), Judged::Drop);
        assert!(s.signer(0).is_some());
    }
}
