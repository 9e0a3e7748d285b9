//! `.tlog` telemetry logs as pymavlink's `mavlogdump.py` and MAVProxy read them: per message an
//! 8-byte big-endian timestamp (microseconds since the Unix epoch) followed by the raw MAVLink
//! frame. Owns the file format only; the caller chooses the file and supplies the timestamps
//! (see [`unix_micros`]), so this module reads no clock by itself.

use super::frame::EncodeError;
use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::{MavHeader, MavlinkVersion, Message};
use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

/// Why a log could not be written.
#[derive(Debug, thiserror::Error)]
pub enum TlogError {
    #[error("{path}: {source}")]
    Create { path: PathBuf, source: io::Error },
    #[error("tlog write: {0}")]
    Io(#[from] io::Error),
    #[error("tlog: {0}")]
    Encode(#[from] EncodeError),
}

/// The records of a `.tlog`: (Unix microseconds, frame) in order. A record whose frame does
/// not decode (a log cut short, a message this dialect lacks) ends the reading there, since
/// the next record's start is then unknown; the count of bytes left is returned with them.
pub fn read_tlog(bytes: &[u8]) -> (Vec<(u64, super::frame::Decoded)>, usize) {
    let mut out = Vec::new();
    let mut pos = 0;
    while bytes.len() >= pos + 8 {
        let mut ts = [0u8; 8];
        ts.copy_from_slice(&bytes[pos..pos + 8]);
        let Some(d) = super::frame::decode_frame_at(&bytes[pos + 8..]) else {
            break;
        };
        pos += 8 + d.span.end;
        out.push((u64::from_be_bytes(ts), d));
    }
    (out, bytes.len() - pos)
}

/// Microseconds since the Unix epoch of `t` (0 for a time before 1970).
pub fn unix_micros(t: SystemTime) -> u64 {
    t.duration_since(UNIX_EPOCH)
        .map_or(0, |d| u64::try_from(d.as_micros()).unwrap_or(u64::MAX))
}

/// Writes a `.tlog`. Buffered when made with [`TlogWriter::create`]; call
/// [`TlogWriter::flush`] before reading the file back.
#[derive(Debug)]
pub struct TlogWriter<W: Write> {
    out: W,
    scratch: Vec<u8>,
}

impl TlogWriter<BufWriter<File>> {
    /// Create (truncate) the file at `path`.
    pub fn create(path: impl AsRef<Path>) -> Result<Self, TlogError> {
        let path = path.as_ref();
        let file = File::create(path).map_err(|source| TlogError::Create {
            path: path.to_path_buf(),
            source,
        })?;
        Ok(Self::new(BufWriter::new(file)))
    }
}

impl<W: Write> TlogWriter<W> {
    pub fn new(out: W) -> Self {
        Self {
            out,
            scratch: Vec::with_capacity(mavlink::consts::MAX_FRAME_SIZE),
        }
    }

    /// One entry from a frame's raw bytes (e.g. what [`super::frame::FrameEncoder`] produced
    /// or a datagram held exactly one of).
    pub fn write_frame(&mut self, unix_micros: u64, frame: &[u8]) -> io::Result<()> {
        self.out.write_all(&unix_micros.to_be_bytes())?;
        self.out.write_all(frame)
    }

    /// One entry for a message as it travelled: `header` is kept as is (its sequence number
    /// too), encoded as MAVLink 2.
    pub fn write_message(
        &mut self,
        unix_micros: u64,
        header: &MavHeader,
        msg: &MavMessage,
    ) -> Result<(), TlogError> {
        self.scratch.clear();
        mavlink::write_versioned_msg(&mut self.scratch, MavlinkVersion::V2, *header, msg).map_err(
            |source| EncodeError::Write {
                message: msg.message_name(),
                version: MavlinkVersion::V2,
                source,
            },
        )?;
        self.out.write_all(&unix_micros.to_be_bytes())?;
        self.out.write_all(&self.scratch)?;
        Ok(())
    }

    pub fn flush(&mut self) -> io::Result<()> {
        self.out.flush()
    }

    pub fn into_inner(self) -> W {
        self.out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::frame::{FrameEncoder, decode_datagram};
    use crate::link::messages::{companion_heartbeat, header, named_value_float, statustext};
    use mavlink::MavConnection;
    use mavlink::dialects::ardupilotmega::{MavSeverity, MavState};

    fn msgs() -> Vec<MavMessage> {
        vec![
            companion_heartbeat(MavState::MAV_STATE_ACTIVE),
            named_value_float(1000, "DH_Z", 4.75).unwrap(),
            statustext(MavSeverity::MAV_SEVERITY_INFO, "engaged").remove(0),
        ]
    }

    /// Parse a tlog strictly: timestamp, then one frame whose length its header gives.
    fn entries(bytes: &[u8]) -> Vec<(u64, MavMessage)> {
        let mut out = Vec::new();
        let mut pos = 0;
        while pos < bytes.len() {
            let t = u64::from_be_bytes(bytes[pos..pos + 8].try_into().unwrap());
            pos += 8;
            assert_eq!(
                bytes[pos],
                mavlink::MAV_STX_V2,
                "a frame follows each timestamp"
            );
            let len = 12 + usize::from(bytes[pos + 1]);
            let d = decode_datagram(&bytes[pos..pos + len]);
            assert_eq!(d.len(), 1);
            out.push((t, d[0].msg.clone()));
            pos += len;
        }
        out
    }

    #[test]
    fn timestamps_are_big_endian_micros_before_each_frame() {
        let mut w = TlogWriter::new(Vec::new());
        let t0 = 1_700_000_000_000_000u64;
        for (i, m) in msgs().iter().enumerate() {
            w.write_message(t0 + i as u64 * 20_000, &header(1, 192), m)
                .unwrap();
        }
        let mut enc = FrameEncoder::default();
        let raw = enc.encode(&header(1, 1), &msgs()[0]).unwrap();
        w.write_frame(t0 + 100_000, &raw).unwrap();
        let bytes = w.into_inner();
        assert_eq!(&bytes[..8], &t0.to_be_bytes());
        let got = entries(&bytes);
        let times: Vec<u64> = got.iter().map(|(t, _)| *t).collect();
        assert_eq!(times, [t0, t0 + 20_000, t0 + 40_000, t0 + 100_000]);
        let mut want = msgs();
        want.push(msgs()[0].clone());
        assert_eq!(got.into_iter().map(|(_, m)| m).collect::<Vec<_>>(), want);
        // Our own reader agrees, and a log cut short ends at its last whole record.
        let (records, left) = read_tlog(&bytes);
        assert_eq!(left, 0);
        assert_eq!(records.iter().map(|(t, _)| *t).collect::<Vec<_>>(), times);
        let (cut, left) = read_tlog(&bytes[..bytes.len() - 3]);
        assert_eq!(cut.len(), 3);
        assert!(left > 0);
    }

    #[test]
    fn the_crates_file_reader_replays_the_log() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.tlog");
        let mut w = TlogWriter::create(&path).unwrap();
        let t0 = unix_micros(SystemTime::now());
        let mut h = header(1, 192);
        for (i, m) in msgs().iter().cycle().take(30).enumerate() {
            h.sequence = i as u8;
            w.write_message(t0 + i as u64 * 1000, &h, m).unwrap();
        }
        w.flush().unwrap();
        drop(w);

        let conn = mavlink::connect::<MavMessage>(&format!("file:{}", path.display())).unwrap();
        let mut got = Vec::new();
        loop {
            match conn.recv() {
                Ok((h, m)) => got.push((h.sequence, m)),
                Err(mavlink::error::MessageReadError::Io(e))
                    if e.kind() == io::ErrorKind::UnexpectedEof =>
                {
                    break;
                }
                Err(e) => panic!("{e}"),
            }
        }
        assert_eq!(got.len(), 30);
        for (i, (seq, m)) in got.iter().enumerate() {
            assert_eq!(usize::from(*seq), i, "the logged header is kept");
            assert_eq!(m, &msgs()[i % 3]);
        }
    }

    #[test]
    fn create_names_the_path_on_failure() {
        let e = TlogWriter::create("/nonexistent-dir/x.tlog").unwrap_err();
        assert!(e.to_string().contains("/nonexistent-dir/x.tlog"), "{e}");
    }

    #[test]
    fn micros_of_the_epoch_and_before() {
        assert_eq!(unix_micros(UNIX_EPOCH), 0);
        assert_eq!(
            unix_micros(UNIX_EPOCH + std::time::Duration::from_millis(1500)),
            1_500_000
        );
        assert_eq!(
            unix_micros(UNIX_EPOCH - std::time::Duration::from_secs(1)),
            0
        );
    }
}
