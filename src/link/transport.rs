//! The daemon's connection to the autopilot: a `Link` owns one connection (`udpin`, `udpout`:
//! a UDP socket, `udp.rs`; `tcpin`, `tcpout`, `serial`: a byte stream, `stream.rs`; both with
//! our own framing, so every kind signs and checks alike),
//! speaks MAVLink 2, accepts 1 and 2, and reconnects with backoff whenever the connection dies,
//! so the daemon never exits because the autopilot went away. Moves messages only: it never
//! looks inside them.
//!
//! Use: one task calls [`Link::recv`] in a loop (it also drives reconnection); any number of
//! tasks call [`Link::send`] / [`Link::send_batch`] through an `Arc<Link>` (a stream keeps
//! its reading and writing halves under separate locks). [`Link::try_send_now`] sends a
//! batch without waiting where the link can (UDP), so a control tick can send its own commands
//! the moment it has them. [`Link::shutdown`] ends everything.
//!
//! Receive errors: a frame that does not decode is skipped (counted); WouldBlock / TimedOut /
//! Interrupted are retried; anything else (end of stream, reset, a vanished serial device —
//! a USB autopilot rebooting) drops the connection and reconnects.
//!
//! Backoff: the first attempt is immediate; after a failed attempt or a lost connection the
//! next waits `initial_backoff`, doubling up to `max_backoff`; the delay resets once a message
//! has been received (a peer that accepts and hangs up at once does not get hammered).

use super::frame::{Decoded, EncodeError};
use super::signing::SigningKey;
use super::stream::StreamConn;
use super::udp::{RECV_BUFFER, Received, UdpConn, UdpSendError};
use super::url::ConnectUrl;
use mavlink::MavHeader;
use mavlink::dialects::ardupilotmega::MavMessage;
use std::io;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::time::Duration;
use tokio::sync::watch;
use tokio::time::Instant;
use tracing::{debug, info, warn};

/// The connection of the moment.
enum Conn {
    Udp(Box<UdpConn>),
    Stream(Box<StreamConn>),
}

/// Timing of reconnection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkOptions {
    /// Wait after the first failure (default 0.2 s).
    pub initial_backoff: Duration,
    /// Longest wait between attempts (default 5 s).
    pub max_backoff: Duration,
    /// Give up one attempt to reach a peer after this long (default 5 s); not applied to
    /// `tcpin`, which waits for its client as long as it takes.
    pub connect_timeout: Duration,
}

impl Default for LinkOptions {
    fn default() -> Self {
        Self {
            initial_backoff: Duration::from_millis(200),
            max_backoff: Duration::from_secs(5),
            connect_timeout: Duration::from_secs(5),
        }
    }
}

/// `recv` ends only when the link is shut down.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("link {url} is shut down")]
pub struct Closed {
    pub url: String,
}

/// Why a message was not sent. None of these harm the link.
#[derive(Debug, thiserror::Error)]
pub enum SendError {
    #[error("link {url}: not connected (reconnecting)")]
    NotConnected { url: String },
    #[error("link {url}: no peer yet (udpin answers whoever sent last; nobody has)")]
    NoPeer { url: String },
    #[error("link {url}: {source}")]
    Encode {
        url: String,
        #[source]
        source: EncodeError,
    },
    #[error("link {url}: {source}")]
    Io {
        url: String,
        #[source]
        source: io::Error,
    },
    #[error("link {url} is shut down")]
    Closed { url: String },
}

/// Counters for status reports.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkStats {
    /// Connections established.
    pub connects: u64,
    /// Connections lost after being established.
    pub losses: u64,
    /// Failed connection attempts.
    pub failed_attempts: u64,
    /// Datagrams skipped because they held no valid frame.
    pub skipped: u64,
    /// Serial / TCP: frames dropped by their checksum (damaged on the line), this connection.
    pub bad_crc: u64,
    /// Serial / TCP: bytes received and sent, this connection (0 on UDP).
    pub rx_bytes: u64,
    pub tx_bytes: u64,
    /// `udpin`: datagrams dropped because they did not come from the pinned autopilot.
    pub strangers: u64,
}

#[derive(Debug)]
struct Backoff {
    delay: Duration,
    next_attempt: Option<Instant>,
    /// Failures since the last success, for quieter logging of a long outage.
    streak: u32,
}

/// What the one reader keeps across `recv` calls: the backoff and the UDP buffers.
struct Reader {
    backoff: Backoff,
    buf: Vec<u8>,
    decoded: Vec<Decoded>,
}

/// A self-healing MAVLink connection. See the module comment.
pub struct Link {
    url: ConnectUrl,
    url_text: String,
    options: LinkOptions,
    current: Mutex<Option<Arc<Conn>>>,
    /// Held by the one reader; keeps the backoff state across cancelled `recv` calls.
    reader: tokio::sync::Mutex<Reader>,
    shutdown: watch::Sender<bool>,
    connects: AtomicU64,
    losses: AtomicU64,
    failed_attempts: AtomicU64,
    skipped: AtomicU64,
    strangers: AtomicU64,
    /// MAVLink 2 signing: the key, our link id, and the lowest timestamp the next connection
    /// may sign with (raised as timestamps are used).
    signing: Option<(SigningKey, u8)>,
    signing_floor: AtomicU64,
}

/// Whether a receive error leaves the connection usable.
fn retry(e: &io::Error) -> bool {
    matches!(
        e.kind(),
        io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut | io::ErrorKind::Interrupted
    )
}

impl Link {
    /// A link to `url`. No I/O happens here: the first [`Self::recv`] connects.
    pub fn new(url: ConnectUrl, options: LinkOptions) -> Self {
        Self {
            url_text: url.to_string(),
            url,
            reader: tokio::sync::Mutex::new(Reader {
                backoff: Backoff {
                    delay: options.initial_backoff,
                    next_attempt: None,
                    streak: 0,
                },
                buf: Vec::new(),
                decoded: Vec::new(),
            }),
            options,
            current: Mutex::new(None),
            shutdown: watch::Sender::new(false),
            connects: AtomicU64::new(0),
            losses: AtomicU64::new(0),
            failed_attempts: AtomicU64::new(0),
            skipped: AtomicU64::new(0),
            strangers: AtomicU64::new(0),
            signing: None,
            signing_floor: AtomicU64::new(0),
        }
    }

    /// Sign and check every frame with `key`, as link `link_id`, with timestamps from `floor`
    /// up (the last one persisted).
    pub fn with_signing(mut self, key: SigningKey, link_id: u8, floor: u64) -> Self {
        self.signing = Some((key, link_id));
        self.signing_floor = AtomicU64::new(floor);
        self
    }

    /// The next signing timestamp of the connection (to persist), if signing.
    pub fn signing_timestamp(&self) -> Option<u64> {
        let ts = match self.slot().as_deref() {
            Some(Conn::Udp(u)) => u.signing_timestamp(),
            Some(Conn::Stream(s)) => s.signing_timestamp(),
            None => None,
        }?;
        self.signing_floor.fetch_max(ts, Ordering::Relaxed);
        Some(ts)
    }

    pub fn url(&self) -> &ConnectUrl {
        &self.url
    }

    pub fn is_connected(&self) -> bool {
        self.slot().is_some()
    }

    pub fn is_shut_down(&self) -> bool {
        *self.shutdown.borrow()
    }

    pub fn stats(&self) -> LinkStats {
        // One look at the connection (the slot's lock is not re-entrant).
        let (bad_crc, (rx_bytes, tx_bytes)) = match self.slot().as_deref() {
            Some(Conn::Stream(s)) => (s.bad_crc(), s.bytes()),
            _ => (0, (0, 0)),
        };
        LinkStats {
            connects: self.connects.load(Ordering::Relaxed),
            losses: self.losses.load(Ordering::Relaxed),
            failed_attempts: self.failed_attempts.load(Ordering::Relaxed),
            skipped: self.skipped.load(Ordering::Relaxed),
            bad_crc,
            rx_bytes,
            tx_bytes,
            strangers: self.strangers.load(Ordering::Relaxed),
        }
    }

    /// What the connection had to say since the last call (`udpin`: pinned, re-pinned,
    /// strangers dropped; signing; a stream's damaged frames), for the log and the ground
    /// station.
    pub fn take_reports(&self) -> Vec<String> {
        match self.slot().as_deref() {
            Some(Conn::Udp(u)) => u.take_reports(),
            Some(Conn::Stream(s)) => s.take_reports(),
            None => Vec::new(),
        }
    }

    /// End the link: a pending or later `recv` returns [`Closed`], `send` refuses, and the
    /// connection is dropped.
    pub fn shutdown(&self) {
        self.shutdown.send_replace(true);
        self.slot().take();
    }

    /// The next message from the peer, connecting and reconnecting as needed. Returns an error
    /// only after [`Self::shutdown`]. Cancel-safe: dropping the future loses no received
    /// message and keeps the backoff schedule.
    pub async fn recv(&self) -> Result<(MavHeader, MavMessage), Closed> {
        self.recv_signed().await.map(|(h, m, _)| (h, m))
    }

    /// Like [`Self::recv`], with whether the frame was validly signed (never, without a key;
    /// forged and replayed frames never come out).
    pub async fn recv_signed(&self) -> Result<(MavHeader, MavMessage, bool), Closed> {
        let closed = || Closed {
            url: self.url_text.clone(),
        };
        // A frame left over from the last read comes first, without waiting.
        let left = match self.slot().as_deref() {
            Some(Conn::Udp(u)) => u.pop(),
            Some(Conn::Stream(s)) => s.pop(),
            None => None,
        };
        if let Some(m) = left {
            return Ok(m);
        }
        let mut stop = self.shutdown.subscribe();
        let mut reader = tokio::select! {
            b = self.reader.lock() => b,
            _ = stop.wait_for(|&s| s) => return Err(closed()),
        };
        let Reader {
            backoff,
            buf,
            decoded,
        } = &mut *reader;
        loop {
            if *stop.borrow() {
                return Err(closed());
            }
            let current = self.slot().clone();
            let Some(conn) = current else {
                tokio::select! {
                    () = self.connect(backoff) => {}
                    _ = stop.wait_for(|&s| s) => return Err(closed()),
                }
                continue;
            };
            let e = match &*conn {
                Conn::Udp(u) => {
                    if let Some(m) = u.pop() {
                        return Ok(m);
                    }
                    if buf.len() < RECV_BUFFER {
                        buf.resize(RECV_BUFFER, 0);
                    }
                    let r = tokio::select! {
                        r = u.recv_datagram(buf, decoded) => r,
                        _ = stop.wait_for(|&s| s) => return Err(closed()),
                    };
                    match r {
                        Ok(Received::Frames(_)) => {
                            backoff.delay = self.options.initial_backoff;
                            continue;
                        }
                        Ok(Received::Nothing) => {
                            self.skipped.fetch_add(1, Ordering::Relaxed);
                            debug!(url = %self.url_text, "skipped a datagram with no valid frame");
                            continue;
                        }
                        Ok(Received::Stranger) => {
                            self.strangers.fetch_add(1, Ordering::Relaxed);
                            continue;
                        }
                        Ok(Received::PeerUnreachable) => continue,
                        Err(e) => e,
                    }
                }
                Conn::Stream(c) => {
                    if let Some(m) = c.pop() {
                        return Ok(m);
                    }
                    let r = tokio::select! {
                        r = c.recv_some() => r,
                        _ = stop.wait_for(|&s| s) => return Err(closed()),
                    };
                    match r {
                        Ok(n) => {
                            if n > 0 {
                                backoff.delay = self.options.initial_backoff;
                            }
                            continue;
                        }
                        Err(e) => e,
                    }
                }
            };
            if retry(&e) {
                tokio::task::yield_now().await;
            } else {
                self.losses.fetch_add(1, Ordering::Relaxed);
                warn!(url = %self.url_text, error = %e, "link lost; reconnecting");
                self.drop_connection(&conn);
                schedule_retry(backoff, &self.options);
            }
        }
    }

    /// Send one message as `header`'s (sysid, compid); the connection numbers the sequence.
    /// Returns the bytes written. A failure is reported, never fatal to the link.
    pub async fn send(&self, header: &MavHeader, msg: &MavMessage) -> Result<usize, SendError> {
        self.send_batch(std::slice::from_ref(&(*header, msg.clone())))
            .await
    }

    /// Send `msgs` in order: on UDP packed into as few datagrams as they fit, on a stream in
    /// one write. Returns the bytes written.
    pub async fn send_batch(&self, msgs: &[(MavHeader, MavMessage)]) -> Result<usize, SendError> {
        let conn = self.current_for_send()?;
        match &*conn {
            Conn::Udp(u) => {
                let datagrams = u
                    .pack(msgs.iter().map(|(h, m)| (h, m)))
                    .map_err(|source| self.encode_error(source))?;
                u.send(&datagrams).await.map_err(|e| self.udp_error(e))
            }
            Conn::Stream(c) => {
                let bytes = c
                    .pack(msgs.iter().map(|(h, m)| (h, m)))
                    .map_err(|source| self.encode_error(source))?;
                c.send(&bytes).await.map_err(|source| SendError::Io {
                    url: self.url_text.clone(),
                    source,
                })
            }
        }
    }

    /// Send `msgs` now if that needs no waiting (UDP with room in the socket's buffer);
    /// `None` when it would have to wait (a stream link, or a full buffer): nothing was sent,
    /// give them to [`Self::send_batch`].
    pub fn try_send_now(
        &self,
        msgs: &[(MavHeader, MavMessage)],
    ) -> Option<Result<usize, SendError>> {
        let conn = match self.current_for_send() {
            Ok(c) => c,
            Err(e) => return Some(Err(e)),
        };
        let Conn::Udp(u) = &*conn else {
            return None;
        };
        let datagrams = match u.pack(msgs.iter().map(|(h, m)| (h, m))) {
            Ok(d) => d,
            Err(source) => return Some(Err(self.encode_error(source))),
        };
        match u.try_send(&datagrams) {
            Err(UdpSendError::Io(e)) if e.kind() == io::ErrorKind::WouldBlock => None,
            r => Some(r.map_err(|e| self.udp_error(e))),
        }
    }

    fn current_for_send(&self) -> Result<Arc<Conn>, SendError> {
        let url = || self.url_text.clone();
        if self.is_shut_down() {
            return Err(SendError::Closed { url: url() });
        }
        self.slot()
            .clone()
            .ok_or_else(|| SendError::NotConnected { url: url() })
    }

    fn encode_error(&self, source: EncodeError) -> SendError {
        SendError::Encode {
            url: self.url_text.clone(),
            source,
        }
    }

    fn udp_error(&self, e: UdpSendError) -> SendError {
        let url = self.url_text.clone();
        match e {
            UdpSendError::NoPeer => SendError::NoPeer { url },
            UdpSendError::Encode(source) => SendError::Encode { url, source },
            UdpSendError::Io(source) => SendError::Io { url, source },
        }
    }

    /// One connection attempt, after waiting out the backoff.
    async fn connect(&self, backoff: &mut Backoff) {
        if let Some(at) = backoff.next_attempt {
            tokio::time::sleep_until(at).await;
        }
        let result = match &self.url {
            ConnectUrl::UdpIn { addr } => UdpConn::bind(addr).await.map(|u| self.udp(u)),
            ConnectUrl::UdpOut { addr } => {
                // Name resolution can hang: bounded like a TCP connect.
                match tokio::time::timeout(self.options.connect_timeout, UdpConn::connect(addr))
                    .await
                {
                    Ok(r) => r.map(|u| self.udp(u)),
                    Err(_) => Err(timed_out(self.options.connect_timeout)),
                }
            }
            _ => self
                .connect_stream()
                .await
                .map(|c| Conn::Stream(Box::new(c))),
        };
        match result {
            Ok(conn) => {
                *self.slot() = Some(Arc::new(conn));
                self.connects.fetch_add(1, Ordering::Relaxed);
                info!(url = %self.url_text, "link connected");
                backoff.streak = 0;
                backoff.next_attempt = None;
            }
            Err(e) => {
                self.failed_attempts.fetch_add(1, Ordering::Relaxed);
                if backoff.streak == 0 {
                    warn!(url = %self.url_text, error = %e, "cannot connect; retrying with backoff");
                } else {
                    debug!(url = %self.url_text, error = %e, retry_in = ?backoff.delay, "still cannot connect");
                }
                backoff.streak = backoff.streak.saturating_add(1);
                schedule_retry(backoff, &self.options);
            }
        }
    }

    fn udp(&self, u: UdpConn) -> Conn {
        Conn::Udp(Box::new(match &self.signing {
            Some((key, link_id)) => u.with_signing(
                key.clone(),
                *link_id,
                self.signing_floor.load(Ordering::Relaxed),
            ),
            None => u,
        }))
    }

    /// A byte stream (TCP, serial), within the connect timeout (`tcpin` waits for its
    /// client as long as it takes), signing if there is a key.
    async fn connect_stream(&self) -> io::Result<StreamConn> {
        let within = |f| async move {
            match tokio::time::timeout(self.options.connect_timeout, f).await {
                Ok(r) => r,
                Err(_) => Err(timed_out(self.options.connect_timeout)),
            }
        };
        let conn = match &self.url {
            ConnectUrl::TcpIn { addr } => {
                let listener = tokio::net::TcpListener::bind(addr).await?;
                let (stream, from) = listener.accept().await?;
                info!(url = %self.url_text, %from, "TCP client connected");
                StreamConn::tcp(stream)
            }
            ConnectUrl::TcpOut { addr } => StreamConn::tcp(
                within(Box::pin(tokio::net::TcpStream::connect(addr.clone()))).await?,
            ),
            ConnectUrl::Serial { device, baud } => StreamConn::serial(device, *baud)?,
            ConnectUrl::UdpIn { .. } | ConnectUrl::UdpOut { .. } => {
                unreachable!("UDP is connected by connect()")
            }
        };
        Ok(match &self.signing {
            Some((key, link_id)) => conn.with_signing(
                key.clone(),
                *link_id,
                self.signing_floor.load(Ordering::Relaxed),
            ),
            None => conn,
        })
    }

    /// Forget `conn` if it is still the current connection.
    fn drop_connection(&self, conn: &Arc<Conn>) {
        let mut slot = self.slot();
        if slot.as_ref().is_some_and(|c| Arc::ptr_eq(c, conn)) {
            *slot = None;
        }
    }

    fn slot(&self) -> MutexGuard<'_, Option<Arc<Conn>>> {
        self.current.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

fn timed_out(after: Duration) -> io::Error {
    io::Error::new(
        io::ErrorKind::TimedOut,
        format!("no answer within {after:?}"),
    )
}

fn schedule_retry(backoff: &mut Backoff, options: &LinkOptions) {
    backoff.next_attempt = Some(Instant::now() + backoff.delay);
    backoff.delay = (backoff.delay * 2).min(options.max_backoff);
}

impl std::fmt::Debug for Link {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Link")
            .field("url", &self.url_text)
            .field("connected", &self.is_connected())
            .field("stats", &self.stats())
            .finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn receive_errors_are_retried_or_end_the_connection() {
        for kind in [
            io::ErrorKind::WouldBlock,
            io::ErrorKind::TimedOut,
            io::ErrorKind::Interrupted,
        ] {
            assert!(retry(&kind.into()), "{kind:?}");
        }
        for kind in [
            io::ErrorKind::UnexpectedEof,
            io::ErrorKind::ConnectionReset,
            io::ErrorKind::BrokenPipe,
            io::ErrorKind::NotFound,
            io::ErrorKind::Other,
        ] {
            assert!(!retry(&kind.into()), "{kind:?}");
        }
    }

    #[test]
    fn backoff_doubles_to_the_cap() {
        let options = LinkOptions::default();
        let mut b = Backoff {
            delay: options.initial_backoff,
            next_attempt: None,
            streak: 0,
        };
        let mut delays = Vec::new();
        for _ in 0..8 {
            delays.push(b.delay.as_millis());
            schedule_retry(&mut b, &options);
        }
        assert_eq!(delays, [200, 400, 800, 1600, 3200, 5000, 5000, 5000]);
    }
}
