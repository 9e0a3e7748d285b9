//! The pure pieces composed the way the simulated vehicle composes them: one owned UDP socket,
//! `Router<SocketAddr>` for the clients, `frame` for the bytes, `ParamServer` for PARAM_*.
//! Two ground stations and a companion on loopback: a PARAM_SET's echo reaches every client,
//! a list request is served to the asker, a packet for the companion is forwarded to it only,
//! and broadcast traffic is never sent back to its sender.

use depthhold::link::dialect::{self as apm, MavMessage, MavState};
use depthhold::link::frame::{FrameEncoder, decode_datagram};
use depthhold::link::messages::{companion_heartbeat, field_text, header};
use depthhold::link::param_server::ParamServer;
use depthhold::params::ParamStore;
use depthhold::params::key;
use depthhold_vehicle::serve::router::Router;
use mavlink::types::CharArray;
use std::net::SocketAddr;
use std::time::Duration;
use tokio::net::UdpSocket;
use tokio::time::timeout;

const LIMIT: Duration = Duration::from_secs(10);

/// The vehicle side: what the SITL's server does per datagram.
struct Vehicle {
    socket: UdpSocket,
    router: Router<SocketAddr>,
    params: ParamServer,
    encoder: FrameEncoder,
    started: tokio::time::Instant,
}

impl Vehicle {
    async fn new() -> Self {
        Self {
            socket: UdpSocket::bind("127.0.0.1:0").await.unwrap(),
            router: Router::new(1, 1, Duration::from_secs(10)),
            params: ParamServer::new(ParamStore::daemon(), 1, 1).unwrap(),
            encoder: FrameEncoder::default(),
            started: tokio::time::Instant::now(),
        }
    }

    fn addr(&self) -> SocketAddr {
        self.socket.local_addr().unwrap()
    }

    /// Receive one datagram, forward what the router says, answer what is ours.
    async fn serve_one(&mut self) {
        let mut buf = [0u8; 2048];
        let (n, from) = timeout(LIMIT, self.socket.recv_from(&mut buf))
            .await
            .unwrap()
            .unwrap();
        let now = self.started.elapsed();
        for d in decode_datagram(&buf[..n]) {
            let route = self.router.route(from, &d.header, &d.msg, now);
            for to in &route.forward_to {
                // Forwarded byte for byte.
                self.socket.send_to(&buf[d.span.clone()], to).await.unwrap();
            }
            if route.handle_locally {
                let reply = self.params.handle(&d.header, &d.msg);
                for m in reply.send {
                    self.broadcast(&m).await;
                }
            }
        }
    }

    async fn broadcast(&mut self, m: &MavMessage) {
        let bytes = self.encoder.encode(&header(1, 1), m).unwrap();
        for to in self.router.outgoing(m) {
            self.socket.send_to(&bytes, to).await.unwrap();
        }
    }
}

struct Client {
    socket: UdpSocket,
    sysid: u8,
    compid: u8,
    encoder: FrameEncoder,
}

impl Client {
    async fn new(sysid: u8, compid: u8) -> Self {
        Self {
            socket: UdpSocket::bind("127.0.0.1:0").await.unwrap(),
            sysid,
            compid,
            encoder: FrameEncoder::default(),
        }
    }

    async fn send(&mut self, to: SocketAddr, m: &MavMessage) {
        let bytes = self
            .encoder
            .encode(&header(self.sysid, self.compid), m)
            .unwrap();
        self.socket.send_to(&bytes, to).await.unwrap();
    }

    async fn recv(&self) -> Vec<MavMessage> {
        let mut buf = [0u8; 2048];
        let (n, _) = timeout(LIMIT, self.socket.recv_from(&mut buf))
            .await
            .expect("a datagram within the limit")
            .unwrap();
        decode_datagram(&buf[..n])
            .into_iter()
            .map(|d| d.msg)
            .collect()
    }

    /// No further datagram arrives within a short while (everything sent to this client was
    /// sent before the call, so a late one would be a routing error, not a slow one).
    async fn nothing_more(&self) -> bool {
        let mut buf = [0u8; 2048];
        timeout(Duration::from_millis(100), self.socket.recv_from(&mut buf))
            .await
            .is_err()
    }
}

fn param_set(name: &str, value: f32) -> MavMessage {
    MavMessage::PARAM_SET(apm::PARAM_SET_DATA {
        param_value: value,
        target_system: 1,
        target_component: 0,
        param_id: CharArray::from(name),
        param_type: apm::MavParamType::MAV_PARAM_TYPE_REAL32,
    })
}

#[tokio::test]
async fn param_echo_reaches_every_client_and_routing_keeps_packets_off_their_senders() {
    let mut v = Vehicle::new().await;
    let mut gcs_a = Client::new(255, 190).await;
    let mut gcs_b = Client::new(254, 190).await;
    let mut companion = Client::new(1, 192).await;
    let hb = companion_heartbeat(MavState::MAV_STATE_ACTIVE);

    // Everyone says hello; each heartbeat reaches the clients already known, not its sender.
    gcs_a.send(v.addr(), &hb).await;
    v.serve_one().await;
    gcs_b.send(v.addr(), &hb).await;
    v.serve_one().await;
    assert_eq!(gcs_a.recv().await, std::slice::from_ref(&hb));
    companion.send(v.addr(), &hb).await;
    v.serve_one().await;
    assert_eq!(gcs_a.recv().await, std::slice::from_ref(&hb));
    assert_eq!(gcs_b.recv().await, std::slice::from_ref(&hb));

    // A sets a parameter on the vehicle (compid 0: all components of system 1). The echo
    // goes to A, B and the companion; the companion, being of system 1, is also passed the
    // set itself, first.
    gcs_a.send(v.addr(), &param_set("DH_K2", 6.0)).await;
    v.serve_one().await;
    let is_echo = |got: Vec<MavMessage>| match &got[..] {
        [MavMessage::PARAM_VALUE(p)] => {
            assert_eq!(
                (field_text(&p.param_id).as_ref(), p.param_value),
                ("DH_K2", 6.0)
            );
        }
        other => panic!("expected the PARAM_VALUE echo, got {other:?}"),
    };
    is_echo(gcs_a.recv().await);
    is_echo(gcs_b.recv().await);
    assert!(matches!(
        &companion.recv().await[..],
        [MavMessage::PARAM_SET(_)]
    ));
    is_echo(companion.recv().await);
    assert_eq!(v.params.store().get(key::DH_K2), 6.0);

    // B asks for something addressed to the companion: forwarded there only, not handled.
    let for_companion = MavMessage::PARAM_REQUEST_READ(apm::PARAM_REQUEST_READ_DATA {
        param_index: 0,
        target_system: 1,
        target_component: 192,
        param_id: CharArray::from(""),
    });
    gcs_b.send(v.addr(), &for_companion).await;
    v.serve_one().await;
    assert_eq!(companion.recv().await, [for_companion]);

    // Nobody got anything more: no packet went back to its sender or twice to a client.
    for c in [&gcs_a, &gcs_b, &companion] {
        assert!(
            c.nothing_more().await,
            "client {}/{} got more",
            c.sysid,
            c.compid
        );
    }
}
