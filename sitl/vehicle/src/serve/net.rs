//! The UDP side of `serve`: one socket the SITL owns, every peer that sends a valid frame is a
//! client (dropped after [`super::CLIENT_TIMEOUT`] of silence), routing with ArduPilot's rules
//! (`router`), frames forwarded byte for byte, and the vehicle's messages encoded per
//! client (each client sees its own gap-free sequence, as ArduPilot numbers per channel) with
//! the link faults applied per datagram (loss both ways, duplication, reordering:
//! [`LinkFaults`]); MAVLink 2 signing once a ground station has set a key (`signing.rs`). Owns
//! the socket's I/O; decides nothing about the vehicle.

use super::router::Router;
use super::signing::{self, Judged, SharedSigning};
use crate::autopilot::output::{Outgoing, To};
use crate::rng::Rng;
use depthhold::link::frame::{FrameEncoder, decode_datagram};
use depthhold::link::messages::{AUTOPILOT_COMPID, header};
use depthhold::link::{MavHeader, MavMessage};
use std::collections::HashMap;
use std::io::ErrorKind;
use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::Sender;
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};

/// How often the receive loop wakes to check for a stop when no datagram arrives.
pub const POLL: Duration = Duration::from_millis(20);

/// The routing table the receiver and the sender share.
pub type SharedRouter = Arc<Mutex<Router<SocketAddr>>>;

/// Something that arrived for the vehicle.
pub type Inbound = (MavHeader, MavMessage);

/// Lock the router, whatever a panicking thread left behind (the table stays consistent:
/// every method leaves it whole).
pub fn lock(router: &SharedRouter) -> std::sync::MutexGuard<'_, Router<SocketAddr>> {
    router.lock().unwrap_or_else(PoisonError::into_inner)
}

/// Errors a UDP receive reports that are not the socket failing: a timeout, a signal, or an
/// ICMP port-unreachable from a client that went away.
pub fn transient_recv_error(kind: ErrorKind) -> bool {
    matches!(
        kind,
        ErrorKind::WouldBlock
            | ErrorKind::TimedOut
            | ErrorKind::Interrupted
            | ErrorKind::ConnectionRefused
            | ErrorKind::ConnectionReset
    )
}

/// Receive until `stop`: route every frame of every datagram, forward what goes to other
/// clients, hand what is the vehicle's to `inbox`. Garbage and truncated frames are skipped
/// by the decoder and cost nothing else.
pub fn receive_loop(
    socket: &UdpSocket,
    router: &SharedRouter,
    signing: &SharedSigning,
    inbox: &Sender<Inbound>,
    stop: &AtomicBool,
    started: Instant,
) {
    let mut buf = vec![0u8; 65_536];
    let mut last_expiry = Duration::ZERO;
    while !stop.load(Ordering::Relaxed) {
        match socket.recv_from(&mut buf) {
            Ok((n, from)) => {
                let datagram = &buf[..n];
                let now = started.elapsed();
                let mut table = lock(router);
                for frame in decode_datagram(datagram) {
                    let bytes = &datagram[frame.span.clone()];
                    let Judged::Pass { handle } =
                        signing::lock(signing).judge(bytes, &frame.header, &frame.msg)
                    else {
                        continue;
                    };
                    let route = table.route(from, &frame.header, &frame.msg, now);
                    for to in &route.forward_to {
                        // A client that vanished is the router's to expire, not an error.
                        let _ = socket.send_to(&datagram[frame.span.clone()], to);
                    }
                    if route.handle_locally
                        && handle
                        && inbox.send((frame.header, frame.msg)).is_err()
                    {
                        return; // the vehicle is gone
                    }
                }
            }
            Err(e) if transient_recv_error(e.kind()) => {}
            Err(e) => {
                eprintln!("depthhold-sitl: UDP receive failed: {e}");
                std::thread::sleep(POLL);
            }
        }
        let now = started.elapsed();
        if now.saturating_sub(last_expiry) >= Duration::from_secs(1) {
            lock(router).expire(now);
            last_expiry = now;
        }
    }
}

/// Seed streams of the link faults' draws (each its own, so one fault's setting never moves
/// another's draws).
const STREAM_PACKET_LOSS: u64 = 301;
const STREAM_PACKET_LOSS_IN: u64 = 303;
const STREAM_PACKET_DUP: u64 = 304;
const STREAM_PACKET_REORDER: u64 = 305;

/// The link faults, as probabilities per datagram (SIM_PKT_LOSS, SIM_PKT_DUP,
/// SIM_PKT_REORDER; SIM_PKT_LOSS_IN is [`Outbox::lose_incoming`]'s).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LinkFaults {
    /// Lost.
    pub loss: f64,
    /// Sent twice.
    pub duplicate: f64,
    /// Held back and sent after the client's next datagram.
    pub reorder: f64,
}

/// Sends the vehicle's messages to the clients the router names.
#[derive(Debug)]
pub struct Outbox {
    socket: Arc<UdpSocket>,
    router: SharedRouter,
    signing: SharedSigning,
    /// Per client: its encoder, the signing key generation it has, its signing link id.
    encoders: HashMap<SocketAddr, (FrameEncoder, u64, u8)>,
    next_link_id: u8,
    loss: Rng,
    loss_in: Rng,
    duplicate: Rng,
    reorder: Rng,
    /// Per client: a datagram held back by the reordering fault.
    held: HashMap<SocketAddr, Vec<u8>>,
    buf: Vec<u8>,
    sent: u64,
    dropped: u64,
}

impl Outbox {
    pub fn new(
        socket: Arc<UdpSocket>,
        router: SharedRouter,
        signing: SharedSigning,
        seed: u64,
    ) -> Self {
        Self {
            socket,
            router,
            signing,
            encoders: HashMap::new(),
            next_link_id: 0,
            loss: Rng::stream(seed, STREAM_PACKET_LOSS),
            loss_in: Rng::stream(seed, STREAM_PACKET_LOSS_IN),
            duplicate: Rng::stream(seed, STREAM_PACKET_DUP),
            reorder: Rng::stream(seed, STREAM_PACKET_REORDER),
            held: HashMap::new(),
            buf: Vec::with_capacity(300),
            sent: 0,
            dropped: 0,
        }
    }

    /// Whether a message that arrived is lost, with probability `loss` (SIM_PKT_LOSS_IN).
    pub fn lose_incoming(&mut self, loss: f64) -> bool {
        loss > 0.0 && self.loss_in.chance(loss)
    }

    /// Send `out` as the vehicle (sysid 1, compid 1) to every client it is for, each datagram
    /// subject to the link `faults`.
    pub fn send(&mut self, out: &Outgoing, faults: LinkFaults) {
        let msg = &out.msg;
        let destinations = match out.to {
            To::Routed => lock(&self.router).outgoing(msg),
            To::Asker(system, component) => lock(&self.router).clients_of(system, component),
        };
        let from = header(crate::autopilot::SYSID, AUTOPILOT_COMPID);
        let mut state = signing::lock(&self.signing);
        if let MavMessage::HEARTBEAT(hb) = msg {
            state.armed = hb.base_mode.contains(
                mavlink::dialects::ardupilotmega::MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED,
            );
        }
        let generation = state.generation();
        for to in destinations {
            let next_link_id = &mut self.next_link_id;
            let (encoder, has, link_id) = self.encoders.entry(to).or_insert_with(|| {
                let id = *next_link_id;
                *next_link_id = next_link_id.wrapping_add(1);
                (FrameEncoder::default(), 0, id)
            });
            if *has != generation {
                encoder.set_signer(state.signer(*link_id));
                *has = generation;
            }
            if let Some(s) = encoder.signer_mut() {
                s.advance_to(depthhold::link::signing::timestamp_at(
                    std::time::SystemTime::now(),
                ));
            }
            self.buf.clear();
            if encoder.encode_into(&mut self.buf, &from, msg).is_err() {
                continue;
            }
            if faults.loss > 0.0 && self.loss.chance(faults.loss) {
                self.dropped += 1;
                continue;
            }
            if faults.reorder > 0.0
                && !self.held.contains_key(&to)
                && self.reorder.chance(faults.reorder)
            {
                self.held.insert(to, self.buf.clone());
                continue;
            }
            let copies = if faults.duplicate > 0.0 && self.duplicate.chance(faults.duplicate) {
                2
            } else {
                1
            };
            for _ in 0..copies {
                let _ = self.socket.send_to(&self.buf, to);
                self.sent += 1;
            }
            if let Some(late) = self.held.remove(&to) {
                let _ = self.socket.send_to(&late, to);
                self.sent += 1;
            }
        }
    }

    /// Forget the sequence counters of clients the router has dropped.
    pub fn prune(&mut self) {
        let table = lock(&self.router);
        let live: Vec<SocketAddr> = table.clients().collect();
        self.encoders.retain(|addr, _| live.contains(addr));
        self.held.retain(|addr, _| live.contains(addr));
    }

    /// (datagrams sent, datagrams dropped by the loss fault).
    pub fn counts(&self) -> (u64, u64) {
        (self.sent, self.dropped)
    }
}
