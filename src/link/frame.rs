//! MAVLink frames ↔ bytes for a socket or device the caller owns (the daemon's links, the
//! SITL's multi-client UDP server): every frame of one datagram, or of a byte stream's buffer
//! (serial, TCP), decoded, and messages encoded with our own sequence counter.
//! Pure: no socket, no clock. Malformed input (garbage, truncated frames, bad CRCs, unknown
//! message ids, payloads the dialect refuses) is skipped, never a panic.
//!
//! A datagram is a closed unit, unlike a stream: a frame cut at its end will never be completed.
//! So each candidate frame is measured from its header and decoded from exactly its own bytes
//! (with rust-mavlink's `MavlinkReader`); a candidate that does not fit or does not check out
//! costs one byte, and the frames after it are still found.

use super::signing::{SIGNATURE_SIZE, SigningKey, sign_frame};
use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::error::{MessageReadError, MessageWriteError};
use mavlink::{MAV_STX, MAV_STX_V2, MavHeader, MavlinkReader, MavlinkVersion, Message, consts};

/// One frame found in a datagram.
#[derive(Debug, Clone, PartialEq)]
pub struct Decoded {
    pub header: MavHeader,
    pub msg: MavMessage,
    pub version: MavlinkVersion,
    /// Where the frame lies in the datagram: forward `&datagram[span]` to pass it on byte for
    /// byte (signature and sender's sequence included) instead of re-encoding it.
    pub span: std::ops::Range<usize>,
}

/// Every valid frame in `bytes`, in order.
pub fn decode_datagram(bytes: &[u8]) -> Vec<Decoded> {
    let mut out = Vec::new();
    decode_datagram_into(bytes, &mut out);
    out
}

/// Like [`decode_datagram`], appending to `out`; returns how many frames were appended.
pub fn decode_datagram_into(bytes: &[u8], out: &mut Vec<Decoded>) -> usize {
    let before = out.len();
    scan(bytes, out, false);
    out.len() - before
}

/// What [`decode_stream_into`] did with a stream's buffered bytes.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StreamDecode {
    /// Bytes at the front of the buffer that are done with (decoded or skipped): drop them.
    /// What follows is the beginning of a frame still arriving.
    pub consumed: usize,
    /// Candidates of a known message whose checksum was wrong (a frame damaged on the line,
    /// or a start marker inside another frame's bytes after a loss).
    pub bad_crc: u64,
    /// The message id the last of them claimed.
    pub last_bad_id: Option<u32>,
}

/// Every complete valid frame of a byte stream's buffer (a serial line, TCP), appended to
/// `out` with spans into `bytes`. Unlike a datagram, a frame cut at the end is kept for the
/// next read; after a damaged frame the search goes on one byte later, so the stream
/// re-synchronises on the next good frame.
pub fn decode_stream_into(bytes: &[u8], out: &mut Vec<Decoded>) -> StreamDecode {
    scan(bytes, out, true)
}

/// The frames of `bytes`, in order. A candidate cut at the end: in a `stream` the rest of it
/// is still to come (the scan stops there); in a datagram it never will (garbage, one byte).
fn scan(bytes: &[u8], out: &mut Vec<Decoded>, stream: bool) -> StreamDecode {
    let mut result = StreamDecode::default();
    let mut pos = 0;
    while let Some(start) = next_start(bytes, pos) {
        pos = match candidate_at(bytes, start) {
            Candidate::Frame(d) => {
                let end = d.span.end;
                out.push(d);
                end
            }
            Candidate::Unparsed(end) => end,
            Candidate::BadCrc(id) => {
                result.bad_crc += 1;
                result.last_bad_id = Some(id);
                start + 1
            }
            Candidate::Incomplete if stream => {
                result.consumed = start;
                return result;
            }
            Candidate::None | Candidate::Incomplete => start + 1,
        };
    }
    result.consumed = bytes.len();
    result
}

/// The frame that starts at `bytes[0]`, if a valid one does (a `.tlog` record's).
pub fn decode_frame_at(bytes: &[u8]) -> Option<Decoded> {
    if !matches!(bytes.first(), Some(&MAV_STX | &MAV_STX_V2)) {
        return None;
    }
    match candidate_at(bytes, 0) {
        Candidate::Frame(d) => Some(d),
        _ => None,
    }
}

fn next_start(bytes: &[u8], from: usize) -> Option<usize> {
    bytes[from..]
        .iter()
        .position(|&b| b == MAV_STX || b == MAV_STX_V2)
        .map(|offset| from + offset)
}

/// A start marker at `start`, judged. Short-lived (one per start marker, moved straight
/// into the output), so the frame is not boxed.
#[allow(clippy::large_enum_variant)]
enum Candidate {
    Frame(Decoded),
    /// A frame that checked out (CRC, known id) but whose payload did not parse, e.g. an enum
    /// value this dialect lacks: skip the whole frame, up to this offset.
    Unparsed(usize),
    /// A known message id (this one) with a wrong checksum.
    BadCrc(u32),
    /// Not a frame of ours (unknown id, or the reader refused it).
    None,
    /// The header, or the frame it claims, runs past the end of the bytes.
    Incomplete,
}

fn candidate_at(bytes: &[u8], start: usize) -> Candidate {
    let rest = &bytes[start..];
    let Some(len) = frame_len(rest) else {
        return Candidate::Incomplete;
    };
    if len > rest.len() {
        return Candidate::Incomplete;
    }
    match checksum(&rest[..len]) {
        Check::Ok => {}
        Check::UnknownId => return Candidate::None,
        Check::Bad(id) => return Candidate::BadCrc(id),
    }
    let version = if rest[0] == MAV_STX_V2 {
        MavlinkVersion::V2
    } else {
        MavlinkVersion::V1
    };
    let mut reader = MavlinkReader::with_capacity(len, &rest[..len]);
    match reader.read_any_message::<MavMessage>() {
        Ok((header, msg)) => Candidate::Frame(Decoded {
            header,
            msg,
            version,
            span: start..start + len,
        }),
        Err(MessageReadError::Parse(_)) => Candidate::Unparsed(start + len),
        Err(MessageReadError::Io(_)) => Candidate::None,
    }
}

enum Check {
    Ok,
    UnknownId,
    Bad(u32),
}

/// The candidate `frame` (its claimed length): a message id the dialect does not know, or a
/// checksum that is wrong for the one it names, is not handed to the reader, which would
/// search the rest of it for another start marker: a datagram full of start bytes then cost
/// O(n · 280²) (a 31 KB one took a second; found by the `datagram` fuzz target).
fn checksum(frame: &[u8]) -> Check {
    let payload = usize::from(frame[consts::PAYLOAD_LEN_OFFSET]);
    let (id, header) = match frame[0] {
        MAV_STX => (u32::from(frame[5]), consts::v1::HEADER_SIZE),
        _ if frame[consts::v2::INCOMPAT_FLAGS_OFFSET] & consts::v2::IFLAG_SYSID32 != 0 => {
            return Check::Ok;
        }
        _ => (
            u32::from_le_bytes([frame[7], frame[8], frame[9], 0]),
            consts::v2::MIN_HEADER_SIZE,
        ),
    };
    if MavMessage::default_message_from_id(id).is_none() {
        // No frame of ours (the reader could not check its checksum either).
        return Check::UnknownId;
    }
    let end = consts::STX_SIZE + header + payload;
    let sent = u16::from_le_bytes([frame[end], frame[end + 1]]);
    if mavlink::calculate_crc(&frame[1..end], MavMessage::extra_crc(id)) == sent {
        Check::Ok
    } else {
        Check::Bad(id)
    }
}

/// The length a frame starting at `b[0]` (a start marker) claims, from its header;
/// `None` if the header itself is cut off.
fn frame_len(b: &[u8]) -> Option<usize> {
    let payload = usize::from(*b.get(consts::PAYLOAD_LEN_OFFSET)?);
    match b[0] {
        MAV_STX => {
            Some(consts::STX_SIZE + consts::v1::HEADER_SIZE + payload + consts::CHECKSUM_SIZE)
        }
        MAV_STX_V2 => {
            let flags = *b.get(consts::v2::INCOMPAT_FLAGS_OFFSET)?;
            let sysid32 = if flags & consts::v2::IFLAG_SYSID32 != 0 {
                consts::v2::SYSID32_EXTRA_HEADER_SIZE
            } else {
                0
            };
            let signature = if flags & consts::v2::IFLAG_SIGNED != 0 {
                consts::v2::SIGNATURE_SIZE
            } else {
                0
            };
            Some(
                consts::STX_SIZE
                    + consts::v2::MIN_HEADER_SIZE
                    + sysid32
                    + payload
                    + consts::CHECKSUM_SIZE
                    + signature,
            )
        }
        _ => None,
    }
}

/// A message that could not be encoded: MAVLink 1 carries neither message ids above 255 nor
/// system ids above 255.
#[derive(Debug, thiserror::Error)]
pub enum EncodeError {
    #[error("cannot encode {message} as MAVLink {version:?}: {source}")]
    Write {
        message: &'static str,
        version: MavlinkVersion,
        #[source]
        source: MessageWriteError,
    },
    #[error("cannot encode {message} as MAVLink 1: system id {system_id} is above 255")]
    SystemIdTooLarge {
        message: &'static str,
        system_id: u32,
    },
}

/// Encodes messages into frames, numbering them with its own sequence counter (one encoder per
/// outgoing stream, i.e. per component we speak as).
#[derive(Debug, Clone)]
pub struct FrameEncoder {
    version: MavlinkVersion,
    sequence: u8,
    signer: Option<Signer>,
}

/// What signs an encoder's MAVLink 2 frames: the key, our link id, and the next timestamp
/// (never below the last one used, so it never goes back).
#[derive(Debug, Clone)]
pub struct Signer {
    key: SigningKey,
    link_id: u8,
    next: u64,
}

impl Signer {
    /// Timestamps start at `floor` (at least: the persisted last one, and the clock).
    pub fn new(key: SigningKey, link_id: u8, floor: u64) -> Self {
        Self {
            key,
            link_id,
            next: floor,
        }
    }

    /// The clock says `now` (signing timestamp units): timestamps do not lag behind it.
    pub fn advance_to(&mut self, now: u64) {
        self.next = self.next.max(now);
    }

    /// The next timestamp (to persist).
    pub fn next_timestamp(&self) -> u64 {
        self.next
    }
}

impl Default for FrameEncoder {
    fn default() -> Self {
        Self::new(MavlinkVersion::V2)
    }
}

impl FrameEncoder {
    pub fn new(version: MavlinkVersion) -> Self {
        Self {
            version,
            sequence: 0,
            signer: None,
        }
    }

    /// Sign every MAVLink 2 frame from now on (`None`: stop).
    pub fn set_signer(&mut self, signer: Option<Signer>) {
        self.signer = signer;
    }

    pub fn signer_mut(&mut self) -> Option<&mut Signer> {
        self.signer.as_mut()
    }

    pub fn version(&self) -> MavlinkVersion {
        self.version
    }

    /// The sequence number the next frame gets.
    pub fn next_sequence(&self) -> u8 {
        self.sequence
    }

    /// One frame as a new buffer. `header.sequence` is replaced by the counter.
    pub fn encode(&mut self, header: &MavHeader, msg: &MavMessage) -> Result<Vec<u8>, EncodeError> {
        let mut out = Vec::with_capacity(consts::MAX_FRAME_SIZE);
        self.encode_into(&mut out, header, msg)?;
        Ok(out)
    }

    /// Append one frame to `out` (so several can share a datagram); returns its length. On
    /// error `out` and the counter are unchanged.
    pub fn encode_into(
        &mut self,
        out: &mut Vec<u8>,
        header: &MavHeader,
        msg: &MavMessage,
    ) -> Result<usize, EncodeError> {
        // rust-mavlink 0.21 asserts (panics) on a MAVLink 1 header with a 32-bit system id.
        if self.version == MavlinkVersion::V1 && header.system_id > u32::from(u8::MAX) {
            return Err(EncodeError::SystemIdTooLarge {
                message: msg.message_name(),
                system_id: header.system_id,
            });
        }
        let start = out.len();
        let header = MavHeader {
            sequence: self.sequence,
            ..*header
        };
        match mavlink::write_versioned_msg(out, self.version, header, msg) {
            Ok(n) => {
                self.sequence = self.sequence.wrapping_add(1);
                if let Some(s) = self.signer.as_mut()
                    && self.version == MavlinkVersion::V2
                    && sign_frame(
                        out,
                        start,
                        &s.key,
                        s.link_id,
                        s.next,
                        MavMessage::extra_crc(msg.message_id()),
                    )
                {
                    s.next += 1;
                    return Ok(n + SIGNATURE_SIZE);
                }
                Ok(n)
            }
            Err(source) => {
                out.truncate(start);
                Err(EncodeError::Write {
                    message: msg.message_name(),
                    version: self.version,
                    source,
                })
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::messages::{companion_heartbeat, header, param_id, statustext};
    use mavlink::dialects::ardupilotmega::{self as apm, MavParamType, MavSeverity, MavState};
    use proptest::prelude::*;

    fn samples() -> Vec<MavMessage> {
        vec![
            companion_heartbeat(MavState::MAV_STATE_ACTIVE),
            MavMessage::PARAM_VALUE(apm::PARAM_VALUE_DATA {
                param_value: 1.25,
                param_count: 74,
                param_index: 0,
                param_id: param_id("DH_K1").unwrap(),
                param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
            }),
            statustext(MavSeverity::MAV_SEVERITY_WARNING, "DH_K1: read-only").remove(0),
            MavMessage::ATTITUDE(apm::ATTITUDE_DATA {
                time_boot_ms: 123_456,
                roll: 0.01,
                pitch: -0.2,
                yaw: 3.0,
                rollspeed: 0.0,
                pitchspeed: 0.05,
                yawspeed: -0.01,
            }),
        ]
    }

    fn frames(version: MavlinkVersion) -> Vec<Vec<u8>> {
        let mut enc = FrameEncoder::new(version);
        samples()
            .iter()
            .map(|m| enc.encode(&header(1, 1), m).unwrap())
            .collect()
    }

    /// A deterministic xorshift, so the "random" inputs are the same on every run.
    struct XorShift(u64);
    impl XorShift {
        fn next(&mut self) -> u64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            self.0
        }
    }

    #[test]
    fn frames_among_runs_of_start_bytes_are_found() {
        // Every start byte is a candidate whose checksum fails; the frames are still found.
        let mut enc = FrameEncoder::new(MavlinkVersion::V2);
        let msgs = samples();
        let mut dgram = vec![MAV_STX_V2; 3000];
        enc.encode_into(&mut dgram, &header(1, 1), &msgs[0])
            .unwrap();
        dgram.extend(std::iter::repeat_n(MAV_STX, 3000));
        enc.encode_into(&mut dgram, &header(1, 1), &msgs[1])
            .unwrap();
        dgram.extend([MAV_STX_V2, 9, 0]);
        let got = decode_datagram(&dgram);
        assert_eq!(got.len(), 2);
        assert_eq!((&got[0].msg, &got[1].msg), (&msgs[0], &msgs[1]));
    }

    #[test]
    fn several_frames_in_one_datagram_v1_and_v2_mixed() {
        let mut enc2 = FrameEncoder::new(MavlinkVersion::V2);
        let mut enc1 = FrameEncoder::new(MavlinkVersion::V1);
        let msgs = samples();
        let mut dgram = Vec::new();
        enc2.encode_into(&mut dgram, &header(1, 1), &msgs[0])
            .unwrap();
        enc1.encode_into(&mut dgram, &header(255, 190), &msgs[1])
            .unwrap();
        enc2.encode_into(&mut dgram, &header(1, 1), &msgs[3])
            .unwrap();
        let got = decode_datagram(&dgram);
        assert_eq!(got.len(), 3);
        assert_eq!(got[0].msg, msgs[0]);
        assert_eq!(
            (got[0].version, got[0].header.sequence),
            (MavlinkVersion::V2, 0)
        );
        assert_eq!(got[1].msg, msgs[1]);
        assert_eq!(got[1].version, MavlinkVersion::V1);
        assert_eq!(
            (got[1].header.system_id, got[1].header.component_id),
            (255, 190)
        );
        assert_eq!(got[2].msg, msgs[3]);
        assert_eq!(
            got[2].header.sequence, 1,
            "the encoder numbers its own frames"
        );
    }

    #[test]
    fn garbage_and_a_false_start_marker_do_not_hide_later_frames() {
        let f = frames(MavlinkVersion::V2);
        let mut dgram = vec![0x00, 0x13, 0x37];
        // A v2 start marker claiming a 255-byte payload the datagram does not have.
        dgram.extend_from_slice(&[MAV_STX_V2, 0xFF, 0x00, 0x00]);
        dgram.extend_from_slice(&f[0]);
        dgram.extend_from_slice(&[MAV_STX, MAV_STX, 0x42]);
        dgram.extend_from_slice(&f[1]);
        dgram.extend_from_slice(&f[2][..f[2].len() - 3]); // cut short at the end
        let got = decode_datagram(&dgram);
        assert_eq!(
            got.iter().map(|d| d.msg.clone()).collect::<Vec<_>>(),
            samples()[..2]
        );
    }

    #[test]
    fn every_truncation_of_a_frame_yields_nothing() {
        for version in [MavlinkVersion::V1, MavlinkVersion::V2] {
            for f in frames(version) {
                for cut in 0..f.len() {
                    assert!(
                        decode_datagram(&f[..cut]).is_empty(),
                        "{version:?} cut at {cut}"
                    );
                }
                assert_eq!(decode_datagram(&f).len(), 1);
            }
        }
    }

    #[test]
    fn every_prefix_of_a_multi_frame_datagram_yields_the_whole_frames_only() {
        let f = frames(MavlinkVersion::V2);
        let dgram: Vec<u8> = f.concat();
        let ends: Vec<usize> = f
            .iter()
            .scan(0, |acc, fr| {
                *acc += fr.len();
                Some(*acc)
            })
            .collect();
        for cut in 0..=dgram.len() {
            let whole = ends.iter().filter(|&&e| e <= cut).count();
            assert_eq!(decode_datagram(&dgram[..cut]).len(), whole, "cut at {cut}");
        }
    }

    #[test]
    fn every_single_bit_flip_is_rejected() {
        for f in frames(MavlinkVersion::V2)
            .into_iter()
            .chain(frames(MavlinkVersion::V1))
        {
            for byte in 0..f.len() {
                for bit in 0..8 {
                    let mut g = f.clone();
                    g[byte] ^= 1 << bit;
                    assert!(decode_datagram(&g).is_empty(), "flip byte {byte} bit {bit}");
                }
            }
        }
    }

    /// Random bytes: nothing decodes. A random MAVLink 1 candidate that fits and has a known
    /// id passes the CRC with probability 2^-16, so the inputs come from a fixed seed (the
    /// same on every run) rather than from the clock; half the rounds are seeded densely with
    /// MAVLink 2 start markers to exercise the candidate path.
    #[test]
    fn random_bytes_never_panic_and_never_yield_a_message() {
        let mut rng = XorShift(0x9E37_79B9_7F4A_7C15);
        for round in 0..3000 {
            let len = (rng.next() % 600) as usize;
            let mut buf: Vec<u8> = (0..len).map(|_| rng.next() as u8).collect();
            if round % 2 == 0 {
                for i in (0..buf.len()).step_by(17) {
                    buf[i] = MAV_STX_V2;
                }
            }
            assert!(decode_datagram(&buf).is_empty(), "round {round}");
        }
    }

    #[test]
    fn mavlink1_cannot_carry_a_32_bit_sysid_and_nothing_is_written() {
        let mut enc = FrameEncoder::new(MavlinkVersion::V1);
        let mut out = vec![1, 2, 3];
        let big = MavHeader {
            system_id: 70_000,
            component_id: 1,
            sequence: 0,
        };
        let e = enc.encode_into(&mut out, &big, &samples()[0]).unwrap_err();
        assert!(
            e.to_string().contains("HEARTBEAT") && e.to_string().contains("70000"),
            "{e}"
        );
        assert_eq!(out, [1, 2, 3]);
        assert_eq!(enc.next_sequence(), 0);
        // Nor a message id above 255 (VIDEO_STREAM_STATUS is 270).
        let v2_only = MavMessage::VIDEO_STREAM_STATUS(apm::VIDEO_STREAM_STATUS_DATA::DEFAULT);
        let e = enc
            .encode_into(&mut out, &header(1, 1), &v2_only)
            .unwrap_err();
        assert!(matches!(e, EncodeError::Write { .. }), "{e}");
        assert_eq!(out, [1, 2, 3]);
        // MAVLink 2 carries a 32-bit system id (IFLAG_SYSID32) and decodes it back.
        let bytes = FrameEncoder::default().encode(&big, &samples()[0]).unwrap();
        assert_eq!(decode_datagram(&bytes)[0].header.system_id, 70_000);
    }

    #[test]
    fn sequence_wraps() {
        let mut enc = FrameEncoder::default();
        for _ in 0..256 {
            enc.encode(&header(1, 1), &samples()[0]).unwrap();
        }
        assert_eq!(enc.next_sequence(), 0);
    }

    proptest! {
        #[test]
        fn param_value_round_trips(
            sysid in 1u8..=255, compid in 0u8..=255,
            name in "[A-Z][A-Z0-9_]{0,15}",
            value in proptest::num::f32::NORMAL | proptest::num::f32::ZERO,
            index in 0u16..1000,
        ) {
            let msg = MavMessage::PARAM_VALUE(apm::PARAM_VALUE_DATA {
                param_value: value,
                param_count: 1000,
                param_index: index,
                param_id: param_id(&name).unwrap(),
                param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
            });
            let bytes = FrameEncoder::default().encode(&header(sysid, compid), &msg).unwrap();
            let got = decode_datagram(&bytes);
            prop_assert_eq!(got.len(), 1);
            prop_assert_eq!(&got[0].msg, &msg);
            prop_assert_eq!(got[0].header.system_id, u32::from(sysid));
            prop_assert_eq!(got[0].header.component_id, compid);
        }

        #[test]
        fn arbitrary_bytes_around_a_frame_never_lose_it(
            before in proptest::collection::vec(any::<u8>(), 0..64),
            after in proptest::collection::vec(any::<u8>(), 0..64),
        ) {
            let f = &frames(MavlinkVersion::V2)[1];
            // Keep the junk free of start markers: a marker in the junk just before the frame
            // could claim the frame's bytes as its payload (rejected, one byte skipped: the
            // frame is still found); without markers the junk cannot start a candidate at all.
            let clean = |v: &Vec<u8>| v.iter().map(|&b| if b == MAV_STX || b == MAV_STX_V2 { 0 } else { b }).collect::<Vec<u8>>();
            let dgram = [clean(&before), f.clone(), clean(&after)].concat();
            let got = decode_datagram(&dgram);
            prop_assert_eq!(got.len(), 1);
            prop_assert_eq!(&got[0].msg, &samples()[1]);
        }

        /// A byte stream as a serial line delivers it — the frames, cut into reads at any
        /// points — comes out whole, in order, as the link's buffer keeps what a read left
        /// (`decode_stream_into`'s `consumed`); and whatever bytes come, the buffer left
        /// holds less than one frame.
        #[test]
        fn a_stream_cut_anywhere_gives_every_frame_and_junk_leaves_no_growing_buffer(
            cuts in proptest::collection::vec(1usize..90, 1..40),
            junk in proptest::collection::vec(any::<u8>(), 0..600),
        ) {
            let stream: Vec<u8> = frames(MavlinkVersion::V2).concat();
            let mut pending = Vec::new();
            let mut got = Vec::new();
            let mut pos = 0;
            for &n in cuts.iter().cycle() {
                if pos >= stream.len() {
                    break;
                }
                let end = (pos + n).min(stream.len());
                pending.extend_from_slice(&stream[pos..end]);
                pos = end;
                let mut out = Vec::new();
                let r = decode_stream_into(&pending, &mut out);
                prop_assert!(r.consumed <= pending.len());
                got.extend(out.into_iter().map(|d| d.msg));
                pending.drain(..r.consumed);
            }
            prop_assert_eq!(got, samples());
            let mut out = Vec::new();
            let r = decode_stream_into(&junk, &mut out);
            prop_assert!(junk.len() - r.consumed < consts::MAX_FRAME_SIZE);
        }
    }
}
