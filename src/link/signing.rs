//! MAVLink 2 message signing (<https://mavlink.io/en/guide/message_signing.html>), as ArduPilot,
//! MAVProxy and pymavlink do it: a signed frame has incompatibility flag 0x01 and ends with
//! 13 bytes — link id, a 48-bit timestamp (10 µs units since 2015-01-01 00:00 UTC) and the
//! first 6 bytes of SHA-256(key ‖ the frame up to and including the timestamp).
//!
//! - [`SigningKey`]: 32 bytes, from a key file (refused when anyone but its owner may read
//!   it) or a passphrase hashed with SHA-256 as MAVProxy's `signing setup` and pymavlink's
//!   `setup_signing` do. Its `Debug` never shows the bytes.
//! - [`sign_frame`] signs a frame just encoded; [`check_frame`] tells whether a received one is
//!   unsigned, validly signed (link id, timestamp) or forged.
//! - [`ReplayGuard`]: per stream (link id, sysid, compid), a timestamp must be newer than the
//!   last accepted one; a stream not seen before may not start more than a minute behind the
//!   newest timestamp known (the spec's rule).
//!
//! Why not the crate's `mav2-message-signing`: the daemon's UDP link owns its framing
//! (`frame.rs`); the crate's `SigningData` takes its timestamps from the system clock with no
//! way to start above a persisted one (a companion computer without a real-time clock boots
//! in 1970, and ArduPilot would take every frame for a replay), and its `verify_signature`
//! answers one bool for "unsigned but allowed", "forged" and "replayed", which the daemon must
//! tell apart to report them and to apply `DH_SIGN_TLM` per message. The hash is the same
//! `sha2` crate the feature uses. Pure but for [`SigningKey::load`] (a file) and
//! [`timestamp_at`] (given the time).

use mavlink::{MAV_STX_V2, consts};
use sha2::{Digest, Sha256};
use std::path::Path;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

/// Incompatibility flag of a signed frame.
pub const IFLAG_SIGNED: u8 = consts::v2::IFLAG_SIGNED;
/// Bytes a signature adds to a frame.
pub const SIGNATURE_SIZE: usize = consts::v2::SIGNATURE_SIZE;
/// 2015-01-01 00:00:00 UTC in Unix seconds: the epoch of signing timestamps.
pub const EPOCH_2015: u64 = 1_420_070_400;
/// Timestamp units per second (10 µs).
pub const TICKS_PER_S: u64 = 100_000;
/// A stream not seen before may start at most this far (in timestamp units) behind the
/// newest timestamp known: one minute.
pub const NEW_STREAM_LAG: u64 = 60 * TICKS_PER_S;

/// A 32-byte signing key.
#[derive(Clone, PartialEq, Eq)]
pub struct SigningKey([u8; 32]);

impl std::fmt::Debug for SigningKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("SigningKey(..)")
    }
}

/// Why a key file was not used.
#[derive(Debug, thiserror::Error)]
pub enum KeyError {
    #[error("signing key {path}: {source}")]
    Read {
        path: String,
        source: std::io::Error,
    },
    #[error(
        "signing key {path}: readable by others (mode {mode:03o}); `chmod 600 {path}` and try again"
    )]
    Exposed { path: String, mode: u32 },
    #[error(
        "signing key {path}: empty; it must hold 32 bytes, 64 hex digits, or a passphrase on its first line"
    )]
    Empty { path: String },
}

impl SigningKey {
    pub fn from_bytes(bytes: [u8; 32]) -> Self {
        Self(bytes)
    }

    /// SHA-256 of the passphrase's UTF-8 bytes (MAVProxy `signing setup`, pymavlink).
    pub fn from_passphrase(passphrase: &str) -> Self {
        Self(Sha256::digest(passphrase.as_bytes()).into())
    }

    /// A key file: exactly 32 bytes are the key; 64 hex digits (one line) are the key in hex;
    /// anything else is a passphrase (its first line, without the line ending). Refused when
    /// its group or others may read or write it.
    pub fn load(path: &Path) -> Result<Self, KeyError> {
        let name = path.display().to_string();
        let read = |source| KeyError::Read {
            path: name.clone(),
            source,
        };
        let meta = std::fs::metadata(path).map_err(read)?;
        let mode = permissions_mode(&meta);
        if mode & 0o077 != 0 {
            return Err(KeyError::Exposed { path: name, mode });
        }
        let bytes = std::fs::read(path).map_err(read)?;
        Self::parse(&bytes).ok_or(KeyError::Empty { path: name })
    }

    fn parse(bytes: &[u8]) -> Option<Self> {
        if let Ok(raw) = <[u8; 32]>::try_from(bytes) {
            return Some(Self(raw));
        }
        let text = String::from_utf8_lossy(bytes);
        let line = text.lines().next().unwrap_or("").trim_end_matches('\r');
        if line.is_empty() {
            return None;
        }
        if line.len() == 64 && line.bytes().all(|b| b.is_ascii_hexdigit()) {
            let mut raw = [0u8; 32];
            for (i, out) in raw.iter_mut().enumerate() {
                *out = u8::from_str_radix(&line[2 * i..2 * i + 2], 16).ok()?;
            }
            return Some(Self(raw));
        }
        Some(Self::from_passphrase(line))
    }

    /// The first 6 bytes of SHA-256(key ‖ `signed`).
    fn mac(&self, signed: &[u8]) -> [u8; 6] {
        let mut h = Sha256::new();
        h.update(self.0);
        h.update(signed);
        let d = h.finalize();
        let mut out = [0u8; 6];
        out.copy_from_slice(&d[..6]);
        out
    }
}

#[cfg(unix)]
fn permissions_mode(meta: &std::fs::Metadata) -> u32 {
    use std::os::unix::fs::PermissionsExt;
    meta.permissions().mode() & 0o777
}

#[cfg(not(unix))]
fn permissions_mode(_meta: &std::fs::Metadata) -> u32 {
    0o600
}

/// The signing timestamp of `t` (0 before 2015).
pub fn timestamp_at(t: SystemTime) -> u64 {
    let since = t
        .duration_since(UNIX_EPOCH + Duration::from_secs(EPOCH_2015))
        .unwrap_or_default();
    u64::try_from(since.as_micros() / 10).unwrap_or(u64::MAX)
}

/// Sign the MAVLink 2 frame at `frame[start..]` (just encoded, unsigned): set the flag, redo
/// the CRC (it covers the flags), append link id, `timestamp` and signature. `extra_crc` is
/// the message's CRC_EXTRA. A frame that is not a plain unsigned MAVLink 2 frame is left alone
/// (false).
pub fn sign_frame(
    frame: &mut Vec<u8>,
    start: usize,
    key: &SigningKey,
    link_id: u8,
    timestamp: u64,
    extra_crc: u8,
) -> bool {
    let flags_at = start + consts::v2::INCOMPAT_FLAGS_OFFSET;
    if frame.get(start) != Some(&MAV_STX_V2) || frame.get(flags_at).is_none_or(|&f| f != 0) {
        return false;
    }
    let len = frame.len() - start;
    if len < consts::STX_SIZE + consts::v2::MIN_HEADER_SIZE + consts::CHECKSUM_SIZE {
        return false;
    }
    frame[flags_at] = IFLAG_SIGNED;
    let crc_at = frame.len() - consts::CHECKSUM_SIZE;
    let crc = mavlink::calculate_crc(&frame[start + 1..crc_at], extra_crc);
    frame[crc_at..].copy_from_slice(&crc.to_le_bytes());
    frame.push(link_id);
    frame.extend_from_slice(&timestamp.to_le_bytes()[..6]);
    let mac = key.mac(&frame[start..]);
    frame.extend_from_slice(&mac);
    true
}

/// What a received frame's signature says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Signature {
    /// No signature (MAVLink 1, or MAVLink 2 without the flag).
    Unsigned,
    /// Signed with our key.
    Valid { link_id: u8, timestamp: u64 },
    /// Signed, but not with our key (or altered).
    Forged,
}

/// Check the signature of one whole frame (`frame` from its start marker to its end).
pub fn check_frame(frame: &[u8], key: &SigningKey) -> Signature {
    let signed = frame.first() == Some(&MAV_STX_V2)
        && frame
            .get(consts::v2::INCOMPAT_FLAGS_OFFSET)
            .is_some_and(|f| f & IFLAG_SIGNED != 0);
    if !signed || frame.len() < SIGNATURE_SIZE {
        return Signature::Unsigned;
    }
    let (covered, mac) = frame.split_at(frame.len() - 6);
    if key.mac(covered) != mac {
        return Signature::Forged;
    }
    let block = &frame[frame.len() - SIGNATURE_SIZE..];
    let mut ts = [0u8; 8];
    ts[..6].copy_from_slice(&block[1..7]);
    Signature::Valid {
        link_id: block[0],
        timestamp: u64::from_le_bytes(ts),
    }
}

/// The replay rule over validly signed frames.
#[derive(Debug, Clone, Default)]
pub struct ReplayGuard {
    streams: std::collections::HashMap<(u8, u32, u8), u64>,
    newest: u64,
}

/// Streams remembered at most. Only validly signed frames reach the table, so only a holder
/// of the key can add streams; past this many they are all forgotten and re-learned, each
/// then held to the new-stream rule (at most a minute behind the newest timestamp).
const STREAMS_MAX: usize = 1024;

impl ReplayGuard {
    /// `now`: our own timestamp, which bounds how old a new stream may start.
    pub fn new(now: u64) -> Self {
        Self {
            streams: std::collections::HashMap::new(),
            newest: now,
        }
    }

    /// Accept (and remember) a valid signature of `sysid`/`compid`, or refuse it as a replay.
    pub fn accept(&mut self, link_id: u8, sysid: u32, compid: u8, timestamp: u64) -> bool {
        let key = (link_id, sysid, compid);
        let fresh = match self.streams.get(&key) {
            Some(&last) => timestamp > last,
            None => timestamp.saturating_add(NEW_STREAM_LAG) >= self.newest,
        };
        if !fresh {
            return false;
        }
        if self.streams.len() >= STREAMS_MAX && !self.streams.contains_key(&key) {
            self.streams.clear();
        }
        self.streams.insert(key, timestamp);
        self.newest = self.newest.max(timestamp);
        true
    }
}

/// Shortest time between two reports of dropped frames.
pub const REPORT_EVERY: Duration = Duration::from_secs(10);

/// What a received frame turned out to be.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Checked {
    Unsigned,
    /// Validly signed with our key, and not a replay.
    Signed,
    /// Forged or replayed: drop it.
    Dropped,
}

/// The receiving side of a link with a key: checks each frame against the key and the
/// replay rule, counts what it drops and reports it at most once per [`REPORT_EVERY`].
#[derive(Debug)]
pub struct Verifier {
    key: SigningKey,
    guard: ReplayGuard,
    forged: u64,
    replayed: u64,
    /// Dropped since the last report: (forged, replayed), and the sender of the last one.
    unreported: (u64, u64),
    last_from: (u32, u8),
    last_report: Option<Duration>,
}

impl Verifier {
    /// `now`: our signing timestamp at start.
    pub fn new(key: SigningKey, now: u64) -> Self {
        Self {
            key,
            guard: ReplayGuard::new(now),
            forged: 0,
            replayed: 0,
            unreported: (0, 0),
            last_from: (0, 0),
            last_report: None,
        }
    }

    /// (forged, replayed) frames dropped so far.
    pub fn dropped(&self) -> (u64, u64) {
        (self.forged, self.replayed)
    }

    /// Judge one whole frame of `sysid`/`compid`, at `wall` (any monotonic clock).
    pub fn check(
        &mut self,
        frame: &[u8],
        sysid: u32,
        compid: u8,
        wall: Duration,
    ) -> (Checked, Option<String>) {
        match check_frame(frame, &self.key) {
            Signature::Unsigned => return (Checked::Unsigned, None),
            Signature::Valid { link_id, timestamp } => {
                if self.guard.accept(link_id, sysid, compid, timestamp) {
                    return (Checked::Signed, None);
                }
                self.replayed += 1;
                self.unreported.1 += 1;
            }
            Signature::Forged => {
                self.forged += 1;
                self.unreported.0 += 1;
            }
        }
        self.last_from = (sysid, compid);
        (Checked::Dropped, self.flush(wall))
    }

    /// The report of what was dropped since the last one, if any was and one is due at
    /// `wall`. Called with each drop and by the link's owner now and then, so a burst that
    /// came within [`REPORT_EVERY`] of a report is still said once the interval has passed.
    pub fn flush(&mut self, wall: Duration) -> Option<String> {
        let (forged, replayed) = self.unreported;
        if forged + replayed == 0 {
            return None;
        }
        let due = self
            .last_report
            .is_none_or(|t| wall.saturating_sub(t) >= REPORT_EVERY);
        due.then(|| {
            self.last_report = Some(wall);
            self.unreported = (0, 0);
            let kinds: Vec<String> = [(forged, "not signed with our key"), (replayed, "replayed")]
                .into_iter()
                .filter(|(n, _)| *n > 0)
                .map(|(n, why)| format!("{n} {why}"))
                .collect();
            let (sysid, compid) = self.last_from;
            format!(
                "signing: dropped {} frame(s): {} (last from {sysid}/{compid})",
                forged + replayed,
                kinds.join(", ")
            )
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::frame::{FrameEncoder, decode_datagram};
    use crate::link::messages::{companion_heartbeat, header};
    use mavlink::Message;
    use mavlink::dialects::ardupilotmega::{MavMessage, MavState};

    fn signed_heartbeat(key: &SigningKey, ts: u64) -> Vec<u8> {
        let hb = companion_heartbeat(MavState::MAV_STATE_ACTIVE);
        let mut f = FrameEncoder::default()
            .encode(&header(1, 192), &hb)
            .unwrap();
        assert!(sign_frame(
            &mut f,
            0,
            key,
            3,
            ts,
            MavMessage::extra_crc(hb.message_id())
        ));
        f
    }

    #[test]
    fn a_signed_frame_still_decodes_and_checks_out_with_the_key_only() {
        let key = SigningKey::from_passphrase("depthhold");
        let f = signed_heartbeat(&key, 123_456_789);
        let d = decode_datagram(&f);
        assert_eq!(d.len(), 1, "the CRC covers the flag");
        assert_eq!(d[0].span, 0..f.len());
        assert_eq!(
            check_frame(&f, &key),
            Signature::Valid {
                link_id: 3,
                timestamp: 123_456_789
            }
        );
        let other = SigningKey::from_passphrase("not it");
        assert_eq!(check_frame(&f, &other), Signature::Forged);
        let mut altered = f.clone();
        let n = altered.len();
        altered[n - 8] ^= 1; // the timestamp
        assert_eq!(check_frame(&altered, &key), Signature::Forged);
        let plain = FrameEncoder::default()
            .encode(
                &header(1, 192),
                &companion_heartbeat(MavState::MAV_STATE_ACTIVE),
            )
            .unwrap();
        assert_eq!(check_frame(&plain, &key), Signature::Unsigned);
    }

    #[test]
    fn the_passphrase_is_hashed_as_mavproxy_does() {
        // MAVProxy's `signing setup depthhold`: hashlib.sha256(b"depthhold").digest()
        let k = SigningKey::from_passphrase("depthhold");
        let hex: String = k.0.iter().map(|b| format!("{b:02x}")).collect();
        assert_eq!(
            hex,
            "8e1812bfd033ba2d844d8f8ec778301352b33552a7ba3b775e113de7829f20a7"
        );
        assert_eq!(format!("{k:?}"), "SigningKey(..)", "never the bytes");
    }

    #[test]
    fn key_files_raw_hex_or_passphrase_and_never_readable_by_others() {
        let dir = tempfile::tempdir().unwrap();
        let write = |name: &str, bytes: &[u8], mode: u32| {
            use std::os::unix::fs::PermissionsExt;
            let p = dir.path().join(name);
            std::fs::write(&p, bytes).unwrap();
            std::fs::set_permissions(&p, std::fs::Permissions::from_mode(mode)).unwrap();
            p
        };
        let raw = [7u8; 32];
        assert_eq!(
            SigningKey::load(&write("raw", &raw, 0o600)).unwrap(),
            SigningKey(raw)
        );
        let hex = "07".repeat(32) + "\n";
        assert_eq!(
            SigningKey::load(&write("hex", hex.as_bytes(), 0o400)).unwrap(),
            SigningKey(raw)
        );
        assert_eq!(
            SigningKey::load(&write("pass", b"depthhold\n", 0o600)).unwrap(),
            SigningKey::from_passphrase("depthhold")
        );
        let e = SigningKey::load(&write("open", b"depthhold\n", 0o644)).unwrap_err();
        assert!(e.to_string().contains("chmod 600"), "{e}");
        let e = SigningKey::load(&write("empty", b"\n", 0o600)).unwrap_err();
        assert!(e.to_string().contains("empty"), "{e}");
        let e = SigningKey::load(&dir.path().join("missing")).unwrap_err();
        assert!(e.to_string().contains("missing"), "{e}");
    }

    #[test]
    fn replays_and_stale_new_streams_are_refused() {
        let mut g = ReplayGuard::new(10_000_000);
        assert!(g.accept(0, 255, 190, 10_000_001));
        assert!(!g.accept(0, 255, 190, 10_000_001), "the same frame again");
        assert!(!g.accept(0, 255, 190, 9_999_999), "older");
        assert!(g.accept(0, 255, 190, 10_000_002));
        // Another link id of the same sender is another stream.
        assert!(g.accept(1, 255, 190, 10_000_000));
        // A new stream more than a minute behind the newest known timestamp.
        assert!(!g.accept(0, 1, 1, 10_000_002 - NEW_STREAM_LAG - 1));
        assert!(g.accept(0, 1, 1, 10_000_002 - NEW_STREAM_LAG + 1));
    }

    #[test]
    fn the_verifier_drops_forgeries_and_replays_and_says_so_rarely() {
        let key = SigningKey::from_passphrase("depthhold");
        let mut v = Verifier::new(key.clone(), 1_000);
        let at = Duration::from_secs;
        let f = signed_heartbeat(&key, 2_000);
        assert_eq!(v.check(&f, 1, 192, at(0)), (Checked::Signed, None));
        let (c, report) = v.check(&f, 1, 192, at(1));
        assert_eq!(c, Checked::Dropped);
        assert!(report.unwrap().contains("replayed"));
        let forged = signed_heartbeat(&SigningKey::from_passphrase("guess"), 3_000);
        assert_eq!(v.check(&forged, 1, 192, at(2)), (Checked::Dropped, None));
        let (_, report) = v.check(&forged, 1, 192, at(12));
        let report = report.unwrap();
        assert!(
            report.contains("dropped 2 frame(s): 2 not signed with our key (last from 1/192)"),
            "{report}"
        );
        assert_eq!(v.dropped(), (2, 1));
    }

    #[test]
    fn a_burst_just_after_a_report_is_said_once_the_interval_has_passed() {
        let key = SigningKey::from_passphrase("depthhold");
        let mut v = Verifier::new(key.clone(), 1_000);
        let at = Duration::from_millis;
        let forged = signed_heartbeat(&SigningKey::from_passphrase("guess"), 3_000);
        let (_, first) = v.check(&forged, 255, 190, at(0));
        assert!(first.unwrap().contains("1 not signed"));
        let f = signed_heartbeat(&key, 2_000);
        assert_eq!(v.check(&f, 255, 190, at(100)).0, Checked::Signed);
        for i in 0..3 {
            assert_eq!(
                v.check(&forged, 255, 190, at(200 + i)),
                (Checked::Dropped, None)
            );
            assert_eq!(v.check(&f, 255, 190, at(300 + i)), (Checked::Dropped, None));
        }
        assert_eq!(v.flush(at(9_999)), None, "not due yet");
        let report = v.flush(at(10_000)).expect("due, with no further drop");
        assert!(
            report.contains("dropped 6 frame(s): 3 not signed with our key, 3 replayed"),
            "{report}"
        );
        assert_eq!(v.flush(at(30_000)), None, "said once");
        assert_eq!(v.dropped(), (4, 3));
    }

    #[test]
    fn timestamps_count_ten_microseconds_since_2015() {
        assert_eq!(timestamp_at(UNIX_EPOCH), 0);
        let t = UNIX_EPOCH + Duration::from_secs(EPOCH_2015 + 2);
        assert_eq!(timestamp_at(t), 2 * TICKS_PER_S);
    }
}
