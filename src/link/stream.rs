//! The link's byte streams: a serial device (`serial:DEVICE:BAUD`, 8N1, no flow control) or a
//! TCP connection (`tcpin`, `tcpout`), framed by our own decoder (`frame.rs`), so they sign
//! and check like UDP (`inbox.rs`) and count what the line damaged. A frame cut by a read
//! waits for the rest; a damaged one costs a byte and the search resumes, so the stream
//! re-synchronises on the next good frame. Frames dropped by their checksum are counted and
//! said at most once per [`REPORT_EVERY`] ("serial: 3 frame(s) damaged on the line …").
//!
//! A batch (a control tick's commands and reports) is encoded into one buffer and written
//! with one call. A serial line is only as fast as its baud: the budget is the daemon's
//! (`daemon/budget.rs`); this only moves the bytes.

use super::frame::{Decoded, EncodeError, decode_stream_into};
use super::inbox::{Delivered, Framing, lock};
use super::signing::SigningKey;
use mavlink::MavHeader;
use mavlink::dialects::ardupilotmega::MavMessage;
use std::io;
use std::pin::Pin;
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};
use tokio::io::{AsyncRead, AsyncReadExt, AsyncWrite, AsyncWriteExt};

/// Shortest time between two reports of damaged frames (seconds).
pub const REPORT_EVERY: f64 = 10.0;
/// Bytes read at a time.
const READ_CHUNK: usize = 4096;

type Reader = Pin<Box<dyn AsyncRead + Send>>;
type Writer = Pin<Box<dyn AsyncWrite + Send>>;

/// What the reader keeps between reads: bytes not yet decoded, and scratch.
struct ReadSide {
    reader: Reader,
    pending: Vec<u8>,
    decoded: Vec<Decoded>,
}

/// One byte stream speaking MAVLink 2 (and accepting 1).
pub struct StreamConn {
    /// `serial` or `tcp`, for reports.
    kind: &'static str,
    read: tokio::sync::Mutex<ReadSide>,
    write: tokio::sync::Mutex<Writer>,
    framing: Framing,
    bad_crc: AtomicU64,
    damage: Mutex<DamageReport>,
    /// Bytes received and sent since the connection opened.
    rx_bytes: AtomicU64,
    tx_bytes: AtomicU64,
}

#[derive(Debug, Default)]
struct DamageReport {
    unreported: u64,
    last: Option<f64>,
    last_id: Option<u32>,
}

impl StreamConn {
    /// Open a serial device at `baud`, 8N1, no flow control.
    pub fn serial(device: &str, baud: u32) -> io::Result<Self> {
        let port = tokio_serial::SerialStream::open(
            &tokio_serial::new(device, baud)
                .data_bits(tokio_serial::DataBits::Eight)
                .parity(tokio_serial::Parity::None)
                .stop_bits(tokio_serial::StopBits::One)
                .flow_control(tokio_serial::FlowControl::None),
        )
        .map_err(|e| io::Error::other(format!("{device}: {e}")))?;
        let (r, w) = tokio::io::split(port);
        Ok(Self::with("serial", Box::pin(r), Box::pin(w)))
    }

    /// A connected TCP stream (either side of `tcpin` / `tcpout`).
    pub fn tcp(stream: tokio::net::TcpStream) -> Self {
        let _ = stream.set_nodelay(true);
        let (r, w) = stream.into_split();
        Self::with("tcp", Box::pin(r), Box::pin(w))
    }

    fn with(kind: &'static str, reader: Reader, writer: Writer) -> Self {
        Self {
            kind,
            read: tokio::sync::Mutex::new(ReadSide {
                reader,
                pending: Vec::with_capacity(2 * READ_CHUNK),
                decoded: Vec::new(),
            }),
            write: tokio::sync::Mutex::new(writer),
            framing: Framing::default(),
            bad_crc: AtomicU64::new(0),
            damage: Mutex::new(DamageReport::default()),
            rx_bytes: AtomicU64::new(0),
            tx_bytes: AtomicU64::new(0),
        }
    }

    /// Sign what is sent with `key` as link `link_id`, timestamps from `floor` up, and check
    /// what is received.
    pub fn with_signing(mut self, key: SigningKey, link_id: u8, floor: u64) -> Self {
        self.framing = self.framing.with_signing(key, link_id, floor);
        self
    }

    /// The next signing timestamp, to persist (`None` without a key).
    pub fn signing_timestamp(&self) -> Option<u64> {
        self.framing.signing_timestamp()
    }

    /// Frames dropped by their checksum since the connection opened.
    pub fn bad_crc(&self) -> u64 {
        self.bad_crc.load(Ordering::Relaxed)
    }

    /// Bytes (received, sent) since the connection opened.
    pub fn bytes(&self) -> (u64, u64) {
        (
            self.rx_bytes.load(Ordering::Relaxed),
            self.tx_bytes.load(Ordering::Relaxed),
        )
    }

    /// The next decoded frame, if a read left one.
    pub fn pop(&self) -> Option<Delivered> {
        self.framing.inbox.pop()
    }

    /// The reports since the last call (signing, damaged frames).
    pub fn take_reports(&self) -> Vec<String> {
        self.flush_damage(false);
        self.framing.inbox.take_reports()
    }

    /// Read once and decode what arrived into the inbox; returns the frames queued. End of
    /// stream is an error (`UnexpectedEof`): the peer or the device is gone. Cancel-safe.
    pub async fn recv_some(&self) -> io::Result<usize> {
        let mut side = self.read.lock().await;
        let ReadSide {
            reader,
            pending,
            decoded,
        } = &mut *side;
        // Read into a buffer of its own: a read cancelled half-way (the caller's select)
        // must leave `pending` as it was, or the stream would gain bytes it never carried.
        let mut chunk = [0u8; READ_CHUNK];
        let n = reader.read(&mut chunk).await?;
        if n == 0 {
            return Err(io::Error::new(
                io::ErrorKind::UnexpectedEof,
                format!("the {} peer closed the connection", self.kind),
            ));
        }
        pending.extend_from_slice(&chunk[..n]);
        self.rx_bytes.fetch_add(n as u64, Ordering::Relaxed);
        decoded.clear();
        let result = decode_stream_into(pending, decoded);
        if result.bad_crc > 0 {
            self.bad_crc.fetch_add(result.bad_crc, Ordering::Relaxed);
            let mut d = lock(&self.damage);
            d.unreported += result.bad_crc;
            d.last_id = result.last_bad_id.or(d.last_id);
            drop(d);
            self.flush_damage(false);
        }
        let queued = self.framing.inbox.deliver(pending, decoded);
        pending.drain(..result.consumed);
        Ok(queued)
    }

    /// Say the damaged frames not yet said, once [`REPORT_EVERY`] has passed (or `now`).
    fn flush_damage(&self, now: bool) {
        let t = self.framing.inbox.elapsed_s();
        let mut d = lock(&self.damage);
        let due = now || d.last.is_none_or(|last| t - last >= REPORT_EVERY);
        if d.unreported == 0 || !due {
            return;
        }
        let text = format!(
            "{}: {} frame(s) damaged on the line and dropped by their checksum ({} since connected, the last claiming message {}): a noisy or overrun line",
            self.kind,
            d.unreported,
            self.bad_crc(),
            d.last_id
                .map_or_else(|| "?".to_string(), |id| id.to_string()),
        );
        d.unreported = 0;
        d.last = Some(t);
        drop(d);
        self.framing.inbox.report(text);
    }

    /// Encode `msgs` into one buffer. A message that cannot be encoded fails the batch before
    /// anything is numbered.
    pub fn pack<'a>(
        &self,
        msgs: impl IntoIterator<Item = (&'a MavHeader, &'a MavMessage)>,
    ) -> Result<Vec<u8>, EncodeError> {
        let mut encoder = self.framing.encoder();
        let mut trial = encoder.clone();
        let mut out = Vec::new();
        for (h, m) in msgs {
            trial.encode_into(&mut out, h, m)?;
        }
        *encoder = trial;
        Ok(out)
    }

    /// Write `bytes` whole (waiting while the device or socket is full). Returns the bytes
    /// written.
    pub async fn send(&self, bytes: &[u8]) -> io::Result<usize> {
        let mut w = self.write.lock().await;
        // No flush: a serial port's is tcdrain(), which blocks the thread until the line has
        // sent everything; TCP's does nothing.
        w.write_all(bytes).await?;
        self.tx_bytes
            .fetch_add(bytes.len() as u64, Ordering::Relaxed);
        Ok(bytes.len())
    }
}

impl std::fmt::Debug for StreamConn {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("StreamConn")
            .field("kind", &self.kind)
            .field("bad_crc", &self.bad_crc())
            .finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::messages::{header, named_value_float};

    fn nvf(i: u32) -> MavMessage {
        named_value_float(i, "DH_ZERR", i as f32).unwrap()
    }

    async fn pair() -> (StreamConn, StreamConn) {
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
        let addr = listener.local_addr().unwrap();
        let (a, b) = tokio::join!(listener.accept(), tokio::net::TcpStream::connect(addr));
        (StreamConn::tcp(a.unwrap().0), StreamConn::tcp(b.unwrap()))
    }

    async fn recv_n(c: &StreamConn, n: usize) -> Vec<Delivered> {
        let mut got = Vec::new();
        while got.len() < n {
            while let Some(m) = c.pop() {
                got.push(m);
            }
            if got.len() < n {
                c.recv_some().await.unwrap();
            }
        }
        got
    }

    /// Frames cut anywhere by the reads come out whole, and a damaged one is counted and
    /// said while the frames around it still arrive.
    #[tokio::test]
    async fn frames_cut_by_reads_arrive_whole_and_a_damaged_one_is_counted() {
        let (a, b) = pair().await;
        let h = header(1, 1);
        let msgs: Vec<MavMessage> = (0..40).map(nvf).collect();
        let mut bytes = b.pack(msgs.iter().map(|m| (&h, m))).unwrap();
        // Damage the 10th frame's payload (frames are all the same length here).
        let len = bytes.len() / 40;
        bytes[9 * len + 15] ^= 0x40;
        // In odd-sized pieces, so the reads really cut frames.
        for piece in bytes.chunks(7) {
            b.send(piece).await.unwrap();
            tokio::task::yield_now().await;
        }
        let got = recv_n(&a, 39).await;
        let values: Vec<MavMessage> = got.into_iter().map(|(_, m, _)| m).collect();
        let want: Vec<MavMessage> = msgs
            .iter()
            .enumerate()
            .filter(|(i, _)| *i != 9)
            .map(|(_, m)| m.clone())
            .collect();
        assert_eq!(values, want);
        assert_eq!(a.bad_crc(), 1);
        let reports = a.take_reports();
        assert!(
            reports.iter().any(|r| r.contains("1 frame(s) damaged")),
            "{reports:?}"
        );
    }

    #[tokio::test]
    async fn a_signed_stream_delivers_frames_marked_signed_and_drops_forged_ones() {
        let key = SigningKey::from_passphrase("depthhold");
        let (a, b) = pair().await;
        let a = a.with_signing(key.clone(), 1, 0);
        let b = b.with_signing(key, 2, 0);
        let h = header(1, 1);
        let signed = b.pack([(&h, &nvf(1))]).unwrap();
        b.send(&signed).await.unwrap();
        let got = recv_n(&a, 1).await;
        assert!(got[0].2, "validly signed");
        assert!(b.signing_timestamp().is_some());
        // Signed with another key: dropped, and reported.
        let (c, d) = pair().await;
        let c = c.with_signing(SigningKey::from_passphrase("depthhold"), 1, 0);
        let d = d.with_signing(SigningKey::from_passphrase("someone else"), 2, 0);
        let forged = d.pack([(&h, &nvf(2))]).unwrap();
        let good = d.pack([(&h, &nvf(3))]).unwrap();
        d.send(&forged).await.unwrap();
        d.send(&good).await.unwrap();
        while c.recv_some().await.unwrap() == 0 && c.take_reports().is_empty() {}
        assert!(c.pop().is_none(), "nothing signed with our key arrived");
    }

    /// A read cancelled by the caller's select (its timer) between the two halves of a frame
    /// leaves the stream as it was: the frame arrives whole.
    #[tokio::test]
    async fn a_cancelled_read_between_two_halves_of_a_frame_loses_nothing() {
        let (a, b) = pair().await;
        let bytes = b.pack([(&header(1, 1), &nvf(7))]).unwrap();
        let (first, second) = bytes.split_at(bytes.len() / 2);
        b.send(first).await.unwrap();
        assert_eq!(a.recv_some().await.unwrap(), 0, "half a frame");
        let cancelled =
            tokio::time::timeout(std::time::Duration::from_millis(20), a.recv_some()).await;
        assert!(
            cancelled.is_err(),
            "nothing arrived, the read was cancelled"
        );
        b.send(second).await.unwrap();
        let got = recv_n(&a, 1).await;
        assert_eq!(got[0].1, nvf(7));
        assert_eq!(a.bad_crc(), 0);
    }

    #[tokio::test]
    async fn the_peer_hanging_up_is_an_end_of_stream() {
        let (a, b) = pair().await;
        drop(b);
        let e = a.recv_some().await.unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::UnexpectedEof);
    }
}
