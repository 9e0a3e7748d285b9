//! The link's own UDP: one tokio socket, every frame of each datagram decoded (`frame.rs`), and
//! the messages of one batch (a control tick's commands and reports) sent as one datagram, as
//! ArduPilot's own UDP ports carry several frames per datagram. One datagram per tick instead
//! of one per message is half the daemon's system calls at 50 Hz.
//!
//! - `udpin:ADDR:PORT` binds ADDR and listens to the autopilot only: the first address that
//!   sends it an autopilot's HEARTBEAT is pinned, datagrams from other addresses are dropped
//!   and counted, and replies go to the pinned address (`pin.rs`: the rules, re-pinning).
//! - With a signing key (`with_signing`), every frame sent is signed and every frame received
//!   checked (`inbox.rs`).
//! - `udpout:HOST:PORT` resolves HOST once, binds an ephemeral port on the loopback when the peer
//!   is on it (else on every interface of the peer's family) and connects the socket to the
//!   peer, so the kernel drops datagrams from any other address. A peer that is not up yet
//!   makes the kernel report "connection refused" on the next call: that is not an error of
//!   the link, only of that call, and is ignored.

use super::frame::{Decoded, EncodeError, decode_datagram_into};
use super::inbox::{Delivered, Framing, lock};
use super::pin::Pin;
use super::signing::SigningKey;
use mavlink::MavHeader;
use mavlink::dialects::ardupilotmega::MavMessage;
use std::io;
use std::net::{IpAddr, Ipv4Addr, Ipv6Addr, SocketAddr};
use std::sync::Mutex;
use std::time::Instant;
use tokio::net::UdpSocket;

/// Largest datagram a batch is packed into (bytes): under a 1500-byte Ethernet MTU less the IP
/// and UDP headers, so no batch is fragmented.
pub const MAX_DATAGRAM: usize = 1400;
/// The receive buffer: the largest UDP payload.
pub const RECV_BUFFER: usize = 65_536;

/// How the socket finds its peer.
#[derive(Debug)]
enum Peer {
    /// `udpin`: the pinned autopilot, none before.
    Pinned { pin: Mutex<Pin>, since: Instant },
    /// `udpout`: connected to this address.
    Connected(SocketAddr),
}

/// One UDP socket speaking MAVLink 2 (and accepting 1).
#[derive(Debug)]
pub struct UdpConn {
    socket: UdpSocket,
    peer: Peer,
    /// Our encoder, and the frames decoded from a datagram but not yet returned by `recv`
    /// (with the reports).
    framing: Framing,
}

/// What [`UdpConn::recv_datagram`] found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Received {
    /// This many frames are now in the inbox.
    Frames(usize),
    /// A datagram with no valid frame (garbage, bad CRC, unknown message): skipped.
    Nothing,
    /// `udpin`: a datagram from an address other than the pinned autopilot's: dropped.
    Stranger,
    /// The kernel reported the connected peer unreachable (not up yet): nothing received.
    PeerUnreachable,
}

/// Why a batch was not sent whole.
#[derive(Debug, thiserror::Error)]
pub enum UdpSendError {
    #[error("no peer yet (udpin answers the autopilot; none has sent a HEARTBEAT)")]
    NoPeer,
    #[error("{0}")]
    Encode(#[from] EncodeError),
    #[error("{0}")]
    Io(#[from] io::Error),
}

impl UdpConn {
    /// `udpin`: bind `addr` (HOST:PORT; HOST resolved).
    pub async fn bind(addr: &str) -> io::Result<Self> {
        let socket = UdpSocket::bind(addr).await?;
        let peer = Peer::Pinned {
            pin: Mutex::new(Pin::default()),
            since: Instant::now(),
        };
        Ok(Self::with(socket, peer))
    }

    /// `udpout`: connect to `addr` (HOST:PORT; HOST resolved, first address taken).
    pub async fn connect(addr: &str) -> io::Result<Self> {
        let peer = tokio::net::lookup_host(addr).await?.next().ok_or_else(|| {
            io::Error::new(io::ErrorKind::NotFound, format!("{addr}: no address"))
        })?;
        let local = local_for(peer.ip());
        let socket = UdpSocket::bind(SocketAddr::new(local, 0)).await?;
        socket.connect(peer).await?;
        Ok(Self::with(socket, Peer::Connected(peer)))
    }

    fn with(socket: UdpSocket, peer: Peer) -> Self {
        Self {
            socket,
            peer,
            framing: Framing::default(),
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

    pub fn local_addr(&self) -> io::Result<SocketAddr> {
        self.socket.local_addr()
    }

    /// The address replies go to, if known.
    pub fn peer(&self) -> Option<SocketAddr> {
        match &self.peer {
            Peer::Pinned { pin, .. } => lock(pin).peer(),
            Peer::Connected(p) => Some(*p),
        }
    }

    /// The reports since the last call: the pin's (pinned, re-pinned, strangers dropped;
    /// none for `udpout`) and the verifier's (frames dropped by signing, a burst said once
    /// [`super::signing::REPORT_EVERY`] has passed even if no further frame is dropped).
    pub fn take_reports(&self) -> Vec<String> {
        self.framing.inbox.take_reports()
    }

    /// The next decoded frame, if a datagram left one, and whether it was validly signed.
    pub fn pop(&self) -> Option<Delivered> {
        self.framing.inbox.pop()
    }

    /// Wait for one datagram and decode it into the inbox. Cancel-safe (nothing is lost if the
    /// future is dropped before a datagram arrives).
    pub async fn recv_datagram(
        &self,
        buf: &mut [u8],
        decoded: &mut Vec<Decoded>,
    ) -> io::Result<Received> {
        let (n, from) = match self.socket.recv_from(buf).await {
            Ok(r) => r,
            Err(e) if unreachable_peer(&e) => return Ok(Received::PeerUnreachable),
            Err(e) => return Err(e),
        };
        decoded.clear();
        let frames = decode_datagram_into(&buf[..n], decoded);
        if frames == 0 {
            return Ok(Received::Nothing);
        }
        if let Peer::Pinned { pin, since } = &self.peer {
            let admit = lock(pin).admit(since.elapsed(), from, decoded);
            if let Some(text) = admit.report {
                self.framing.inbox.report(text);
            }
            if !admit.deliver {
                decoded.clear();
                return Ok(Received::Stranger);
            }
        }
        Ok(Received::Frames(
            self.framing.inbox.deliver(&buf[..n], decoded),
        ))
    }

    /// Encode `msgs` into as few datagrams of at most [`MAX_DATAGRAM`] bytes as they fit.
    /// A message that cannot be encoded fails the batch before anything is numbered.
    pub fn pack<'a>(
        &self,
        msgs: impl IntoIterator<Item = (&'a MavHeader, &'a MavMessage)>,
    ) -> Result<Vec<Vec<u8>>, EncodeError> {
        let mut encoder = self.framing.encoder();
        let mut trial = encoder.clone();
        let mut datagrams: Vec<Vec<u8>> = Vec::new();
        let mut current = Vec::with_capacity(MAX_DATAGRAM);
        for (h, m) in msgs {
            let start = current.len();
            let n = trial.encode_into(&mut current, h, m)?;
            if start > 0 && start + n > MAX_DATAGRAM {
                let frame = current.split_off(start);
                datagrams.push(std::mem::replace(&mut current, frame));
            }
        }
        if !current.is_empty() {
            datagrams.push(current);
        }
        *encoder = trial;
        Ok(datagrams)
    }

    /// Send packed datagrams now, without waiting: `Err(WouldBlock)` when the socket's buffer
    /// is full (the caller may queue them for [`Self::send`]). Returns the bytes sent.
    pub fn try_send(&self, datagrams: &[Vec<u8>]) -> Result<usize, UdpSendError> {
        let mut sent = 0;
        for d in datagrams {
            sent += match &self.peer {
                Peer::Connected(_) => ignore_unreachable(self.socket.try_send(d), d.len())?,
                Peer::Pinned { .. } => {
                    let to = self.peer().ok_or(UdpSendError::NoPeer)?;
                    self.socket.try_send_to(d, to)?
                }
            };
        }
        Ok(sent)
    }

    /// Send packed datagrams, waiting for buffer space if need be. Returns the bytes sent.
    pub async fn send(&self, datagrams: &[Vec<u8>]) -> Result<usize, UdpSendError> {
        let mut sent = 0;
        for d in datagrams {
            sent += match &self.peer {
                Peer::Connected(_) => ignore_unreachable(self.socket.send(d).await, d.len())?,
                Peer::Pinned { .. } => {
                    let to = self.peer().ok_or(UdpSendError::NoPeer)?;
                    self.socket.send_to(d, to).await?
                }
            };
        }
        Ok(sent)
    }
}

/// The local address to bind for a peer at `ip`: the loopback for a loopback peer (nothing off
/// this machine can reach the socket then), else the unspecified address of its family.
fn local_for(ip: IpAddr) -> IpAddr {
    match (ip.is_loopback(), ip) {
        (true, IpAddr::V4(_)) => IpAddr::V4(Ipv4Addr::LOCALHOST),
        (true, IpAddr::V6(_)) => IpAddr::V6(Ipv6Addr::LOCALHOST),
        (false, IpAddr::V4(_)) => IpAddr::V4(Ipv4Addr::UNSPECIFIED),
        (false, IpAddr::V6(_)) => IpAddr::V6(Ipv6Addr::UNSPECIFIED),
    }
}

/// A connected socket's report that an earlier datagram found no listener.
fn unreachable_peer(e: &io::Error) -> bool {
    matches!(
        e.kind(),
        io::ErrorKind::ConnectionRefused | io::ErrorKind::ConnectionReset
    )
}

/// A send that only collected an earlier "unreachable" counts as sent: the datagram is gone
/// either way, as it would be to an unconnected peer that is not listening.
fn ignore_unreachable(r: io::Result<usize>, len: usize) -> io::Result<usize> {
    match r {
        Err(e) if unreachable_peer(&e) => Ok(len),
        r => r,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::frame::{FrameEncoder, decode_datagram};
    use crate::link::messages::{header, named_value_float};

    fn nvf(i: u32) -> MavMessage {
        named_value_float(i, "DH_ZERR", i as f32).unwrap()
    }

    fn autopilot_heartbeat() -> MavMessage {
        use mavlink::dialects::ardupilotmega::{MavAutopilot, MavModeFlag, MavState, MavType};
        crate::link::messages::heartbeat(
            MavType::MAV_TYPE_SUBMARINE,
            MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
            MavModeFlag::empty(),
            19,
            MavState::MAV_STATE_STANDBY,
        )
    }

    #[tokio::test]
    async fn a_batch_goes_as_one_datagram_and_every_frame_comes_back() {
        let a = UdpConn::bind("127.0.0.1:0").await.unwrap();
        let b = UdpConn::connect(&a.local_addr().unwrap().to_string())
            .await
            .unwrap();
        assert_eq!(b.local_addr().unwrap().ip(), Ipv4Addr::LOCALHOST);
        let h = header(1, 192);
        let msgs: Vec<MavMessage> = std::iter::once(autopilot_heartbeat())
            .chain((1..5).map(nvf))
            .collect();
        let datagrams = b.pack(msgs.iter().map(|m| (&h, m))).unwrap();
        assert_eq!(datagrams.len(), 1);
        let seqs: Vec<u8> = decode_datagram(&datagrams[0])
            .iter()
            .map(|d| d.header.sequence)
            .collect();
        assert_eq!(seqs, [0, 1, 2, 3, 4]);
        b.send(&datagrams).await.unwrap();
        let (mut buf, mut scratch) = (vec![0; RECV_BUFFER], Vec::new());
        assert_eq!(
            a.recv_datagram(&mut buf, &mut scratch).await.unwrap(),
            Received::Frames(5)
        );
        let got: Vec<MavMessage> = std::iter::from_fn(|| a.pop()).map(|(_, m, _)| m).collect();
        assert_eq!(got, msgs);
        // a pinned its peer from that datagram (an autopilot's HEARTBEAT) and answers it.
        assert_eq!(a.peer(), Some(b.local_addr().unwrap()));
        assert!(a.take_reports()[0].contains("pinned"));
        let one = a.pack([(&h, &msgs[0])]).unwrap();
        a.try_send(&one).unwrap();
        assert_eq!(
            b.recv_datagram(&mut buf, &mut scratch).await.unwrap(),
            Received::Frames(1)
        );
    }

    #[tokio::test]
    async fn a_big_batch_is_split_at_frame_boundaries() {
        let a = UdpConn::bind("127.0.0.1:0").await.unwrap();
        let h = header(1, 192);
        let msgs: Vec<MavMessage> = (0..100).map(nvf).collect();
        let datagrams = a.pack(msgs.iter().map(|m| (&h, m))).unwrap();
        assert!(datagrams.len() > 1);
        let mut decoded = Vec::new();
        for d in &datagrams {
            assert!(d.len() <= MAX_DATAGRAM, "{}", d.len());
            decoded.extend(decode_datagram(d).into_iter().map(|d| d.msg));
        }
        assert_eq!(decoded, msgs);
    }

    #[tokio::test]
    async fn garbage_does_not_take_the_replies_and_no_peer_is_refused() {
        let a = UdpConn::bind("127.0.0.1:0").await.unwrap();
        let h = header(1, 192);
        let one = a.pack([(&h, &nvf(1))]).unwrap();
        assert!(matches!(a.try_send(&one), Err(UdpSendError::NoPeer)));
        let stranger = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
        stranger
            .send_to(&[0xfd, 9, 0, 0, 1, 2, 3], a.local_addr().unwrap())
            .unwrap();
        let (mut buf, mut scratch) = (vec![0; RECV_BUFFER], Vec::new());
        assert_eq!(
            a.recv_datagram(&mut buf, &mut scratch).await.unwrap(),
            Received::Nothing
        );
        assert_eq!(a.peer(), None);
    }

    #[tokio::test]
    async fn a_peer_not_up_yet_is_not_an_error() {
        // A port nobody listens on: bind one, note it, close it.
        let gone = std::net::UdpSocket::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap();
        let b = UdpConn::connect(&gone.to_string()).await.unwrap();
        let h = header(1, 192);
        let one = b.pack([(&h, &nvf(1))]).unwrap();
        b.send(&one).await.unwrap();
        let (mut buf, mut scratch) = (vec![0; RECV_BUFFER], Vec::new());
        let r = tokio::time::timeout(
            std::time::Duration::from_secs(2),
            b.recv_datagram(&mut buf, &mut scratch),
        )
        .await
        .expect("the refusal is reported at once");
        assert_eq!(r.unwrap(), Received::PeerUnreachable);
        b.send(&one).await.unwrap();
    }

    #[tokio::test]
    async fn udpin_hears_only_the_pinned_autopilot() {
        let a = UdpConn::bind("127.0.0.1:0").await.unwrap();
        let to = a.local_addr().unwrap();
        let ap = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
        let stranger = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
        let (mut buf, mut scratch) = (vec![0; RECV_BUFFER], Vec::new());
        let frame = |sysid: u8, m: &MavMessage| {
            FrameEncoder::default()
                .encode(&header(sysid, 1), m)
                .unwrap()
        };
        // Before any autopilot: a stranger's valid frame is not delivered.
        stranger.send_to(&frame(42, &nvf(1)), to).unwrap();
        assert_eq!(
            a.recv_datagram(&mut buf, &mut scratch).await.unwrap(),
            Received::Stranger
        );
        ap.send_to(&frame(1, &autopilot_heartbeat()), to).unwrap();
        assert_eq!(
            a.recv_datagram(&mut buf, &mut scratch).await.unwrap(),
            Received::Frames(1)
        );
        // The stranger posing as the autopilot, HEARTBEAT and all: dropped, reported.
        stranger
            .send_to(&frame(1, &autopilot_heartbeat()), to)
            .unwrap();
        assert_eq!(
            a.recv_datagram(&mut buf, &mut scratch).await.unwrap(),
            Received::Stranger
        );
        assert_eq!(a.peer(), Some(ap.local_addr().unwrap()));
        let reports = a.take_reports();
        assert_eq!(reports.len(), 2, "{reports:?}");
        assert!(
            reports[1].contains("pinned to the autopilot"),
            "{reports:?}"
        );
        assert!(a.take_reports().is_empty());
    }
}
