//! MAVLink FTP (FILE_TRANSFER_PROTOCOL), refused at once. The daemon has no files to serve,
//! but ground stations try FTP first for a component's parameters (MAVProxy asks every
//! component for `@PARAM/param.pck`) and fall back to PARAM_REQUEST_LIST only when FTP fails:
//! without an answer they wait for their FTP timeout (about 10 s in MAVProxy 1.8). A NAK with
//! "file not found" makes them fall back immediately. Pure: a request in, the reply out.
//!
//! Payload layout (MAVLink FTP, 251 bytes): seq u16, session u8, opcode u8, size u8,
//! req_opcode u8, burst_complete u8, padding u8, offset u32, data[239]; little-endian.

use super::messages::sender_system;
use mavlink::MavHeader;
use mavlink::dialects::ardupilotmega::{FILE_TRANSFER_PROTOCOL_DATA, MavMessage};

const OP_TERMINATE_SESSION: u8 = 1;
const OP_RESET_SESSIONS: u8 = 2;
const OP_ACK: u8 = 128;
const OP_NAK: u8 = 129;
/// The error code of a NAK (its one data byte).
pub const ERR_FILE_NOT_FOUND: u8 = 10;

/// The reply to a FILE_TRANSFER_PROTOCOL request addressed to (`sysid`, `compid`) exactly,
/// from `from`: an ACK for ending sessions (there are none, so that always succeeds), a NAK
/// "file not found" for everything else. `None` for a request meant for someone else, a reply
/// (opcode ≥ 128) that is not a request at all, or a sender whose system id does not fit a
/// target field.
pub fn refusal(
    from: &MavHeader,
    req: &FILE_TRANSFER_PROTOCOL_DATA,
    sysid: u8,
    compid: u8,
) -> Option<MavMessage> {
    if req.target_system != sysid || req.target_component != compid {
        return None;
    }
    let p = &req.payload;
    let (seq, session, opcode) = (u16::from_le_bytes([p[0], p[1]]), p[2], p[3]);
    if opcode >= OP_ACK {
        return None;
    }
    let to_system = sender_system(from)?;
    let mut payload = [0u8; 251];
    payload[..2].copy_from_slice(&seq.wrapping_add(1).to_le_bytes());
    payload[2] = session;
    payload[5] = opcode;
    if matches!(opcode, OP_TERMINATE_SESSION | OP_RESET_SESSIONS) {
        payload[3] = OP_ACK;
    } else {
        payload[3] = OP_NAK;
        payload[4] = 1;
        payload[12] = ERR_FILE_NOT_FOUND;
    }
    Some(MavMessage::FILE_TRANSFER_PROTOCOL(
        FILE_TRANSFER_PROTOCOL_DATA {
            target_network: 0,
            target_system: to_system,
            target_component: from.component_id,
            payload,
        },
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn request(opcode: u8, seq: u16, target: (u8, u8)) -> FILE_TRANSFER_PROTOCOL_DATA {
        let mut payload = [0u8; 251];
        payload[..2].copy_from_slice(&seq.to_le_bytes());
        payload[2] = 7;
        payload[3] = opcode;
        let path = b"@PARAM/param.pck";
        payload[4] = path.len() as u8;
        payload[12..12 + path.len()].copy_from_slice(path);
        FILE_TRANSFER_PROTOCOL_DATA {
            target_network: 0,
            target_system: target.0,
            target_component: target.1,
            payload,
        }
    }

    fn gcs() -> MavHeader {
        MavHeader {
            system_id: 255,
            component_id: 190,
            sequence: 0,
        }
    }

    fn reply(m: Option<MavMessage>) -> FILE_TRANSFER_PROTOCOL_DATA {
        match m {
            Some(MavMessage::FILE_TRANSFER_PROTOCOL(r)) => r,
            other => panic!("not an FTP reply: {other:?}"),
        }
    }

    #[test]
    fn opening_a_file_is_refused_as_not_found_to_the_requester() {
        let r = reply(refusal(&gcs(), &request(4, 41, (1, 192)), 1, 192));
        assert_eq!((r.target_system, r.target_component), (255, 190));
        let p = r.payload;
        assert_eq!(u16::from_le_bytes([p[0], p[1]]), 42, "seq + 1");
        assert_eq!(p[2], 7, "the session");
        assert_eq!(
            (p[3], p[4], p[5]),
            (OP_NAK, 1, 4),
            "NAK, one byte, for OpenFileRO"
        );
        assert_eq!(p[12], ERR_FILE_NOT_FOUND);
        // The sequence wraps.
        let r = reply(refusal(&gcs(), &request(3, u16::MAX, (1, 192)), 1, 192));
        assert_eq!(u16::from_le_bytes([r.payload[0], r.payload[1]]), 0);
    }

    #[test]
    fn ending_sessions_is_acknowledged() {
        for op in [OP_TERMINATE_SESSION, OP_RESET_SESSIONS] {
            let p = reply(refusal(&gcs(), &request(op, 3, (1, 192)), 1, 192)).payload;
            assert_eq!((p[3], p[4], p[5]), (OP_ACK, 0, op));
        }
    }

    #[test]
    fn others_requests_and_replies_are_not_answered() {
        assert!(
            refusal(&gcs(), &request(4, 1, (1, 1)), 1, 192).is_none(),
            "the autopilot's"
        );
        assert!(
            refusal(&gcs(), &request(4, 1, (2, 192)), 1, 192).is_none(),
            "another system"
        );
        assert!(
            refusal(&gcs(), &request(4, 1, (1, 0)), 1, 192).is_none(),
            "a broadcast"
        );
        assert!(
            refusal(&gcs(), &request(OP_NAK, 1, (1, 192)), 1, 192).is_none(),
            "a reply"
        );
    }
}
