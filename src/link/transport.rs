//! The daemon's connection to the autopilot: a `Link` owns one rust-mavlink async connection
//! (`udpin`, `udpout`, `tcpin`, `tcpout`, `serial`), speaks MAVLink 2, accepts 1 and 2, and
//! reconnects with backoff whenever the connection dies, so the daemon never exits because the
//! autopilot went away. Moves messages only: it never looks inside them.
//!
//! Use: one reader task calls [`Link::recv`] in a loop (it also drives reconnection); any
//! number of tasks call [`Link::send`] through an `Arc<Link>` (rust-mavlink keeps separate
//! reader and writer locks, rust-mavlink.md §1.3). [`Link::shutdown`] ends both.
//!
//! Receive errors are classified as in rust-mavlink.md §1.5: a frame whose payload does not
//! parse is skipped; WouldBlock / TimedOut / Interrupted are retried; anything else (EOF, reset,
//! a vanished serial device) drops the connection and reconnects. `try_recv` is used rather
//! than `recv`, because the crate's async UDP and serial `recv` retry every error forever,
//! which would spin on a dead serial port.
//!
//! Backoff: the first attempt is immediate; after a failed attempt or a lost connection the
//! next waits `initial_backoff`, doubling up to `max_backoff`; the delay resets once a message
//! has been received (a peer that accepts and hangs up at once does not get hammered).

use super::url::ConnectUrl;
use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::error::{MessageReadError, MessageWriteError};
use mavlink::{AsyncConnectable, AsyncConnection, AsyncMavConnection, MavHeader, MavlinkVersion};
use std::io;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::time::Duration;
use tokio::sync::watch;
use tokio::time::Instant;
use tracing::{debug, info, warn};

type Conn = AsyncConnection<MavMessage>;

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
    Write {
        url: String,
        #[source]
        source: MessageWriteError,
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
    /// Frames skipped because their payload did not parse.
    pub skipped: u64,
}

#[derive(Debug)]
struct Backoff {
    delay: Duration,
    next_attempt: Option<Instant>,
    /// Failures since the last success, for quieter logging of a long outage.
    streak: u32,
}

/// A self-healing MAVLink connection. See the module comment.
pub struct Link {
    url: ConnectUrl,
    url_text: String,
    options: LinkOptions,
    current: Mutex<Option<Arc<Conn>>>,
    /// Held by the one reader; keeps the backoff state across cancelled `recv` calls.
    reader: tokio::sync::Mutex<Backoff>,
    shutdown: watch::Sender<bool>,
    connects: AtomicU64,
    losses: AtomicU64,
    failed_attempts: AtomicU64,
    skipped: AtomicU64,
}

/// What a receive error means for the link.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ErrorAction {
    /// One frame was bad; the connection is fine.
    Skip,
    /// Nothing arrived yet; try again.
    Retry,
    /// The connection is gone.
    Reconnect,
}

fn classify(e: &MessageReadError) -> ErrorAction {
    match e {
        MessageReadError::Parse(_) => ErrorAction::Skip,
        MessageReadError::Io(e)
            if matches!(
                e.kind(),
                io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut | io::ErrorKind::Interrupted
            ) =>
        {
            ErrorAction::Retry
        }
        MessageReadError::Io(_) => ErrorAction::Reconnect,
    }
}

impl Link {
    /// A link to `url`. No I/O happens here: the first [`Self::recv`] connects.
    pub fn new(url: ConnectUrl, options: LinkOptions) -> Self {
        Self {
            url_text: url.to_string(),
            url,
            reader: tokio::sync::Mutex::new(Backoff {
                delay: options.initial_backoff,
                next_attempt: None,
                streak: 0,
            }),
            options,
            current: Mutex::new(None),
            shutdown: watch::Sender::new(false),
            connects: AtomicU64::new(0),
            losses: AtomicU64::new(0),
            failed_attempts: AtomicU64::new(0),
            skipped: AtomicU64::new(0),
        }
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
        LinkStats {
            connects: self.connects.load(Ordering::Relaxed),
            losses: self.losses.load(Ordering::Relaxed),
            failed_attempts: self.failed_attempts.load(Ordering::Relaxed),
            skipped: self.skipped.load(Ordering::Relaxed),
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
        let mut stop = self.shutdown.subscribe();
        let closed = || Closed {
            url: self.url_text.clone(),
        };
        let mut backoff = tokio::select! {
            b = self.reader.lock() => b,
            _ = stop.wait_for(|&s| s) => return Err(closed()),
        };
        loop {
            if *stop.borrow() {
                return Err(closed());
            }
            let current = self.slot().clone();
            let Some(conn) = current else {
                tokio::select! {
                    () = self.connect(&mut backoff) => {}
                    _ = stop.wait_for(|&s| s) => return Err(closed()),
                }
                continue;
            };
            let r = tokio::select! {
                r = conn.try_recv() => r,
                _ = stop.wait_for(|&s| s) => return Err(closed()),
            };
            let e = match r {
                Ok(message) => {
                    backoff.delay = self.options.initial_backoff;
                    return Ok(message);
                }
                Err(e) => e,
            };
            match classify(&e) {
                ErrorAction::Skip => {
                    self.skipped.fetch_add(1, Ordering::Relaxed);
                    debug!(url = %self.url_text, error = %e, "skipped a frame that does not parse");
                }
                ErrorAction::Retry => tokio::task::yield_now().await,
                ErrorAction::Reconnect => {
                    self.losses.fetch_add(1, Ordering::Relaxed);
                    warn!(url = %self.url_text, error = %e, "link lost; reconnecting");
                    self.drop_connection(&conn);
                    schedule_retry(&mut backoff, &self.options);
                }
            }
        }
    }

    /// Send one message as `header`'s (sysid, compid); the connection numbers the sequence.
    /// Returns the bytes written. A failure is reported, never fatal to the link.
    pub async fn send(&self, header: &MavHeader, msg: &MavMessage) -> Result<usize, SendError> {
        let url = || self.url_text.clone();
        if self.is_shut_down() {
            return Err(SendError::Closed { url: url() });
        }
        let conn = self
            .slot()
            .clone()
            .ok_or_else(|| SendError::NotConnected { url: url() })?;
        match conn.send(header, msg).await {
            // rust-mavlink's udpin drops the message (Ok(0)) until a peer has spoken.
            Ok(0) => Err(SendError::NoPeer { url: url() }),
            Ok(n) => Ok(n),
            Err(source) => Err(SendError::Write { url: url(), source }),
        }
    }

    /// One connection attempt, after waiting out the backoff.
    async fn connect(&self, backoff: &mut Backoff) {
        if let Some(at) = backoff.next_attempt {
            tokio::time::sleep_until(at).await;
        }
        let address = self.url.connection_address();
        let attempt = address.connect_async::<MavMessage>();
        let result = if self.url.waits_for_peer() {
            attempt.await
        } else {
            match tokio::time::timeout(self.options.connect_timeout, attempt).await {
                Ok(r) => r,
                Err(_) => Err(io::Error::new(
                    io::ErrorKind::TimedOut,
                    format!("no answer within {:?}", self.options.connect_timeout),
                )),
            }
        };
        match result {
            Ok(mut conn) => {
                conn.set_protocol_version(MavlinkVersion::V2);
                conn.set_allow_recv_any_version(true);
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
    fn receive_errors_are_classified() {
        use mavlink::error::ParserError;
        let parse = MessageReadError::Parse(ParserError::InvalidEnum {
            enum_type: "MavCmd",
            value: 60_000,
        });
        assert_eq!(classify(&parse), ErrorAction::Skip);
        for kind in [
            io::ErrorKind::WouldBlock,
            io::ErrorKind::TimedOut,
            io::ErrorKind::Interrupted,
        ] {
            assert_eq!(
                classify(&MessageReadError::Io(kind.into())),
                ErrorAction::Retry
            );
        }
        for kind in [
            io::ErrorKind::UnexpectedEof,
            io::ErrorKind::ConnectionReset,
            io::ErrorKind::BrokenPipe,
            io::ErrorKind::NotFound,
            io::ErrorKind::Other,
        ] {
            assert_eq!(
                classify(&MessageReadError::Io(kind.into())),
                ErrorAction::Reconnect,
                "{kind:?}"
            );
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
