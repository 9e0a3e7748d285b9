//! The daemon's `Link` over real loopback sockets and pseudo-terminals: a udpin round trip
//! with a raw UDP peer, tcpout/tcpin surviving the peer going away and coming back, a signed
//! serial link surviving its device vanishing and coming back (a USB autopilot rebooting),
//! and shutdown waking a reader.
//! Every wait is bounded (10 s) so a broken link fails the test instead of hanging it; no
//! assertion depends on how fast anything is.

use depthhold::link::dialect::{self as apm, MavMessage, MavState};
use depthhold::link::frame::{FrameEncoder, decode_datagram};
use depthhold::link::messages::{companion_heartbeat, header, param_id};
use depthhold::link::transport::{Link, LinkOptions, SendError};
use depthhold::link::url::ConnectUrl;
use depthhold::link::{MavHeader, MavlinkVersion};
use std::sync::Arc;
use std::time::Duration;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream, UdpSocket};
use tokio::sync::mpsc;
use tokio::time::timeout;

const LIMIT: Duration = Duration::from_secs(10);

fn quick() -> LinkOptions {
    LinkOptions {
        initial_backoff: Duration::from_millis(50),
        max_backoff: Duration::from_millis(400),
        connect_timeout: Duration::from_secs(2),
    }
}

fn free_udp_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

fn free_tcp_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

fn link(url: &str) -> Arc<Link> {
    let url: ConnectUrl = url.parse().unwrap();
    Arc::new(Link::new(url, quick()))
}

/// Run the one reader task; everything it receives comes out of the channel.
fn spawn_reader(
    link: &Arc<Link>,
) -> (
    mpsc::UnboundedReceiver<(MavHeader, MavMessage)>,
    tokio::task::JoinHandle<()>,
) {
    let (tx, rx) = mpsc::unbounded_channel();
    let link = link.clone();
    let task = tokio::spawn(async move {
        while let Ok(m) = link.recv().await {
            if tx.send(m).is_err() {
                break;
            }
        }
    });
    (rx, task)
}

async fn wait_until(what: &str, mut cond: impl FnMut() -> bool) {
    let deadline = tokio::time::Instant::now() + LIMIT;
    while !cond() {
        assert!(
            tokio::time::Instant::now() < deadline,
            "timed out waiting for {what}"
        );
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
}

async fn next(
    rx: &mut mpsc::UnboundedReceiver<(MavHeader, MavMessage)>,
) -> (MavHeader, MavMessage) {
    timeout(LIMIT, rx.recv())
        .await
        .expect("a message within the limit")
        .expect("the reader is running")
}

/// An autopilot's HEARTBEAT (`udpin` pins the address that sends one).
fn heartbeat_with_mode(custom_mode: u32) -> MavMessage {
    depthhold::link::messages::heartbeat(
        apm::MavType::MAV_TYPE_SUBMARINE,
        apm::MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
        apm::MavModeFlag::empty(),
        custom_mode,
        MavState::MAV_STATE_STANDBY,
    )
}

fn mode_of(m: &MavMessage) -> u32 {
    match m {
        MavMessage::HEARTBEAT(h) => h.custom_mode,
        other => panic!("expected a HEARTBEAT, got {other:?}"),
    }
}

fn param_value() -> MavMessage {
    MavMessage::PARAM_VALUE(apm::PARAM_VALUE_DATA {
        param_value: 2.5,
        param_count: 74,
        param_index: 0,
        param_id: param_id("DH_K1").unwrap(),
        param_type: apm::MavParamType::MAV_PARAM_TYPE_REAL32,
    })
}

/// Read from a TCP stream until one whole frame decodes.
async fn read_frame(stream: &mut TcpStream) -> MavMessage {
    let mut buf = Vec::new();
    let mut chunk = [0u8; 512];
    loop {
        let n = timeout(LIMIT, stream.read(&mut chunk))
            .await
            .expect("bytes within the limit")
            .unwrap();
        assert!(n > 0, "the link closed the stream");
        buf.extend_from_slice(&chunk[..n]);
        if let Some(d) = decode_datagram(&buf).pop() {
            return d.msg;
        }
    }
}

#[tokio::test]
async fn udpin_round_trip_with_a_raw_socket() {
    let port = free_udp_port();
    let link = link(&format!("udpin:127.0.0.1:{port}"));
    let hb = companion_heartbeat(MavState::MAV_STATE_ACTIVE);
    assert!(matches!(
        link.send(&header(1, 192), &hb).await,
        Err(SendError::NotConnected { .. })
    ));
    let (mut rx, reader) = spawn_reader(&link);
    wait_until("the udpin socket to be bound", || link.is_connected()).await;
    assert!(
        matches!(
            link.send(&header(1, 192), &hb).await,
            Err(SendError::NoPeer { .. })
        ),
        "udpin has nobody to answer before the first datagram"
    );

    let peer = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let to = format!("127.0.0.1:{port}");
    let mut v2 = FrameEncoder::new(MavlinkVersion::V2);
    let mut v1 = FrameEncoder::new(MavlinkVersion::V1);
    peer.send_to(&[0xFD, 0x01, 0x02, 0x03, 0xAA], &to)
        .await
        .unwrap(); // garbage
    let f = v2.encode(&header(1, 1), &heartbeat_with_mode(19)).unwrap();
    peer.send_to(&f, &to).await.unwrap();
    let list = MavMessage::PARAM_REQUEST_LIST(apm::PARAM_REQUEST_LIST_DATA {
        target_system: 1,
        target_component: 192,
    });
    let f = v1.encode(&header(255, 190), &list).unwrap();
    peer.send_to(&f, &to).await.unwrap();

    let (h, m) = next(&mut rx).await;
    assert_eq!((h.system_id, h.component_id, mode_of(&m)), (1, 1, 19));
    let (h, m) = next(&mut rx).await;
    assert_eq!((h.system_id, h.component_id), (255, 190));
    assert_eq!(m, list, "a MAVLink 1 frame is accepted");

    let n = link.send(&header(1, 192), &param_value()).await.unwrap();
    assert!(n > 0);
    let mut buf = [0u8; 600];
    let (n, _) = timeout(LIMIT, peer.recv_from(&mut buf))
        .await
        .unwrap()
        .unwrap();
    let got = decode_datagram(&buf[..n]);
    assert_eq!(got.len(), 1);
    assert_eq!(got[0].msg, param_value());
    assert_eq!(got[0].version, MavlinkVersion::V2, "we speak MAVLink 2");
    assert_eq!(
        (got[0].header.system_id, got[0].header.component_id),
        (1, 192)
    );

    link.shutdown();
    timeout(LIMIT, reader).await.unwrap().unwrap();
    assert!(matches!(
        link.send(&header(1, 192), &hb).await,
        Err(SendError::Closed { .. })
    ));
}

#[tokio::test]
async fn tcpout_reconnects_after_the_server_closes_and_reopens() {
    let listener = TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    let link = link(&format!("tcpout:{addr}"));
    let (mut rx, reader) = spawn_reader(&link);
    let mut enc = FrameEncoder::default();

    let (mut s1, _) = timeout(LIMIT, listener.accept()).await.unwrap().unwrap();
    s1.write_all(&enc.encode(&header(1, 1), &heartbeat_with_mode(1)).unwrap())
        .await
        .unwrap();
    assert_eq!(mode_of(&next(&mut rx).await.1), 1);
    link.send(&header(1, 192), &param_value()).await.unwrap();
    assert_eq!(read_frame(&mut s1).await, param_value());

    // The autopilot goes away...
    drop(s1);
    drop(listener);
    wait_until("the link to notice the loss", || link.stats().losses == 1).await;
    assert!(!link.is_connected());
    // ...and comes back on the same port.
    let listener = TcpListener::bind(addr).await.unwrap();
    let (mut s2, _) = timeout(LIMIT, listener.accept()).await.unwrap().unwrap();
    s2.write_all(&enc.encode(&header(1, 1), &heartbeat_with_mode(2)).unwrap())
        .await
        .unwrap();
    assert_eq!(mode_of(&next(&mut rx).await.1), 2);
    link.send(&header(1, 192), &param_value()).await.unwrap();
    assert_eq!(read_frame(&mut s2).await, param_value());
    let stats = link.stats();
    assert_eq!((stats.connects, stats.losses), (2, 1), "{stats:?}");

    link.shutdown();
    timeout(LIMIT, reader).await.unwrap().unwrap();
}

#[tokio::test]
async fn tcpout_waits_for_a_server_that_is_not_up_yet() {
    let port = free_tcp_port();
    let link = link(&format!("tcpout:127.0.0.1:{port}"));
    let (mut rx, reader) = spawn_reader(&link);
    wait_until("two refused attempts", || link.stats().failed_attempts >= 2).await;
    assert!(!reader.is_finished(), "recv does not give up");
    let listener = TcpListener::bind(("127.0.0.1", port)).await.unwrap();
    let (mut s, _) = timeout(LIMIT, listener.accept()).await.unwrap().unwrap();
    let f = FrameEncoder::default()
        .encode(&header(1, 1), &heartbeat_with_mode(7))
        .unwrap();
    s.write_all(&f).await.unwrap();
    assert_eq!(mode_of(&next(&mut rx).await.1), 7);
    link.shutdown();
    timeout(LIMIT, reader).await.unwrap().unwrap();
}

#[tokio::test]
async fn tcpin_serves_a_client_and_the_next_one_after_it_leaves() {
    let port = free_tcp_port();
    let link = link(&format!("tcpin:127.0.0.1:{port}"));
    let (mut rx, reader) = spawn_reader(&link);
    let mut enc = FrameEncoder::default();
    for round in 1..=2u32 {
        // The link re-binds after the first client leaves; connect until it listens.
        let mut client = loop {
            match TcpStream::connect(("127.0.0.1", port)).await {
                Ok(c) => break c,
                Err(_) => tokio::time::sleep(Duration::from_millis(20)).await,
            }
        };
        client
            .write_all(
                &enc.encode(&header(255, 190), &heartbeat_with_mode(round))
                    .unwrap(),
            )
            .await
            .unwrap();
        let (h, m) = next(&mut rx).await;
        assert_eq!((h.system_id, mode_of(&m)), (255, round));
        link.send(&header(1, 192), &param_value()).await.unwrap();
        assert_eq!(read_frame(&mut client).await, param_value());
        drop(client);
    }
    link.shutdown();
    timeout(LIMIT, reader).await.unwrap().unwrap();
}

#[tokio::test]
async fn shutdown_wakes_a_reader_that_waits_for_data_or_for_a_peer() {
    for url in [
        format!("udpin:127.0.0.1:{}", free_udp_port()),
        format!("tcpin:127.0.0.1:{}", free_tcp_port()),
        // Nobody listens: the reader is in its backoff sleep.
        format!("tcpout:127.0.0.1:{}", free_tcp_port()),
    ] {
        let link = link(&url);
        let (_rx, reader) = spawn_reader(&link);
        tokio::time::sleep(Duration::from_millis(100)).await;
        assert!(!reader.is_finished(), "{url}: the reader waits");
        link.shutdown();
        timeout(LIMIT, reader)
            .await
            .unwrap_or_else(|_| panic!("{url}: shutdown did not wake the reader"))
            .unwrap();
        assert!(link.recv().await.is_err(), "{url}: recv after shutdown");
    }
}

#[tokio::test]
async fn a_busy_udp_port_is_retried_until_it_frees_up() {
    let squatter = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let port = squatter.local_addr().unwrap().port();
    let link = link(&format!("udpin:127.0.0.1:{port}"));
    let (mut rx, reader) = spawn_reader(&link);
    wait_until("two failed binds", || link.stats().failed_attempts >= 2).await;
    assert!(!link.is_connected() && !reader.is_finished());
    drop(squatter);
    wait_until("the bind to succeed", || link.is_connected()).await;
    let peer = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let f = FrameEncoder::default()
        .encode(&header(1, 1), &heartbeat_with_mode(3))
        .unwrap();
    peer.send_to(&f, ("127.0.0.1", port)).await.unwrap();
    assert_eq!(mode_of(&next(&mut rx).await.1), 3);
    link.shutdown();
    timeout(LIMIT, reader).await.unwrap().unwrap();
}

#[tokio::test]
async fn a_missing_serial_device_is_retried_not_fatal() {
    let link = link("serial:/dev/depthhold-no-such-tty:57600");
    let (_rx, reader) = spawn_reader(&link);
    wait_until("two failed opens", || link.stats().failed_attempts >= 2).await;
    assert!(!reader.is_finished(), "recv keeps trying");
    assert!(matches!(
        link.send(&header(1, 192), &param_value()).await,
        Err(SendError::NotConnected { .. })
    ));
    link.shutdown();
    timeout(LIMIT, reader).await.unwrap().unwrap();
}

/// The autopilot's end of a pseudo-terminal pair, the link's end behind a stable path (as
/// udev's /dev/serial/by-id names a USB autopilot).
struct Pty {
    master: serialport::TTYPort,
}

impl Pty {
    fn plug(path: &std::path::Path) -> Self {
        let (mut master, slave) = serialport::TTYPort::pair().unwrap();
        use serialport::SerialPort;
        master.set_timeout(Duration::from_millis(50)).unwrap();
        let _ = std::fs::remove_file(path);
        std::os::unix::fs::symlink(slave.name().unwrap(), path).unwrap();
        drop(slave);
        Self { master }
    }

    fn write(&mut self, bytes: &[u8]) {
        use std::io::Write;
        self.master.write_all(bytes).unwrap();
    }

    /// Read until a frame decodes (bounded).
    fn read_frame(&mut self) -> (Vec<u8>, depthhold::link::frame::Decoded) {
        use std::io::Read;
        let mut buf = Vec::new();
        let end = std::time::Instant::now() + LIMIT;
        loop {
            let mut chunk = [0u8; 512];
            if let Ok(n) = self.master.read(&mut chunk) {
                buf.extend_from_slice(&chunk[..n]);
            }
            if let Some(d) = decode_datagram(&buf).into_iter().next() {
                return (buf, d);
            }
            assert!(std::time::Instant::now() < end, "no frame from the link");
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_signed_serial_link_survives_its_device_vanishing_and_coming_back() {
    use depthhold::link::frame::Signer;
    use depthhold::link::signing::{Signature, SigningKey, check_frame, timestamp_at};
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("ttyACM0");
    let key = SigningKey::from_passphrase("depthhold serial");
    let url = format!("serial:{}:57600", path.display());
    let link = Arc::new(Link::new(url.parse().unwrap(), quick()).with_signing(key.clone(), 7, 0));
    let mut autopilot = FrameEncoder::new(MavlinkVersion::V2);
    let now = timestamp_at(std::time::SystemTime::now());
    autopilot.set_signer(Some(Signer::new(key.clone(), 1, now)));
    let mut pty = Pty::plug(&path);
    let reader_link = link.clone();
    let (tx, mut rx) = mpsc::unbounded_channel();
    let reader = tokio::spawn(async move {
        while let Ok(m) = reader_link.recv_signed().await {
            if tx.send(m).is_err() {
                break;
            }
        }
    });
    wait_until("the device opened", || link.is_connected()).await;
    for round in 0..2u32 {
        // The autopilot's signed HEARTBEAT comes out marked signed...
        let frame = autopilot
            .encode(&header(1, 1), &heartbeat_with_mode(19 + round))
            .unwrap();
        pty = tokio::task::spawn_blocking(move || {
            pty.write(&frame);
            pty
        })
        .await
        .unwrap();
        let (h, m, signed) = timeout(LIMIT, rx.recv()).await.unwrap().unwrap();
        assert_eq!((h.system_id, mode_of(&m), signed), (1, 19 + round, true));
        // ...and what the link sends is signed with our key as link 7.
        link.send(&header(1, 192), &param_value()).await.unwrap();
        let (bytes, d, back) = tokio::task::spawn_blocking(move || {
            let (bytes, d) = pty.read_frame();
            (bytes, d, pty)
        })
        .await
        .unwrap();
        pty = back;
        assert_eq!(d.msg, param_value());
        assert!(matches!(
            check_frame(&bytes[d.span.clone()], &key),
            Signature::Valid { link_id: 7, .. }
        ));
        if round == 0 {
            // Unplugged: the device disappears; the link notices, retries, and opens it
            // again once it is back at the same path.
            drop(pty);
            std::fs::remove_file(&path).unwrap();
            wait_until("the loss noticed", || link.stats().losses >= 1).await;
            wait_until("an open refused", || link.stats().failed_attempts >= 1).await;
            pty = Pty::plug(&path);
            wait_until("reopened", || link.stats().connects >= 2).await;
        }
    }
    link.shutdown();
    timeout(LIMIT, reader).await.unwrap().unwrap();
}
