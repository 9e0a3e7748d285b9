//! The SITL routes like ArduPilot: a ground station on the SITL's port sees a companion's
//! heartbeat and reads and sets the companion's parameters (a `ParamServer` on compid 192)
//! through the vehicle, frames forwarded byte for byte; broadcasts reach everyone but their
//! sender; the vehicle's own parameters stay its own.

use crate::serve_support::{Client, sitl_at};
use depthhold::link::dialect::{self as apm, MavMessage, MavType, PARAM_REQUEST_LIST_DATA};
use depthhold::link::frame::{FrameEncoder, decode_datagram};
use depthhold::link::messages::{DAEMON_COMPID, companion_heartbeat, field_text, header};
use depthhold::link::param_server::ParamServer;
use depthhold::params::ParamStore;
use depthhold::params::key;
use mavlink::types::CharArray;
use std::net::{SocketAddr, UdpSocket};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// A companion on the SITL's port: heartbeats every 100 ms, answers PARAM_* for sysid 1,
/// compid 192. Returns the sequence numbers it used for PARAM_VALUE frames.
fn companion(sitl: SocketAddr, stop: Arc<AtomicBool>) -> std::thread::JoinHandle<Vec<u8>> {
    std::thread::spawn(move || {
        let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
        socket
            .set_read_timeout(Some(Duration::from_millis(10)))
            .unwrap();
        let me = header(1, DAEMON_COMPID);
        let mut encoder = FrameEncoder::default();
        let mut server = ParamServer::new(ParamStore::daemon(), 1, DAEMON_COMPID).unwrap();
        let mut buf = vec![0u8; 65_536];
        let mut last_beat = Instant::now() - Duration::from_secs(1);
        let mut sequences = Vec::new();
        let mut send = |m: &MavMessage, socket: &UdpSocket, seqs: &mut Vec<u8>| {
            if matches!(m, MavMessage::PARAM_VALUE(_)) {
                seqs.push(encoder.next_sequence());
            }
            let bytes = encoder.encode(&me, m).unwrap();
            socket.send_to(&bytes, sitl).unwrap();
        };
        while !stop.load(Ordering::Relaxed) {
            if last_beat.elapsed() >= Duration::from_millis(100) {
                let hb = companion_heartbeat(apm::MavState::MAV_STATE_ACTIVE);
                send(&hb, &socket, &mut sequences);
                last_beat = Instant::now();
            }
            if let Ok((n, _)) = socket.recv_from(&mut buf) {
                for d in decode_datagram(&buf[..n]) {
                    assert_ne!(
                        (d.header.system_id, d.header.component_id),
                        (1, DAEMON_COMPID),
                        "our own frames never come back"
                    );
                    for m in server.handle(&d.header, &d.msg).send {
                        send(&m, &socket, &mut sequences);
                    }
                }
            }
            for m in server.poll(10) {
                send(&m, &socket, &mut sequences);
            }
        }
        sequences
    })
}

#[test]
fn a_gcs_reaches_a_companions_parameters_through_the_sitl() {
    let sitl = sitl_at(3.0, 10.0);
    let stop = Arc::new(AtomicBool::new(false));
    let daemon = companion(sitl.local_addr(), stop.clone());
    let mut gcs = Client::gcs(sitl.local_addr());

    // The companion's heartbeat is forwarded to the GCS.
    let kind = gcs.wait_for("the companion's HEARTBEAT", |d| match &d.msg {
        MavMessage::HEARTBEAT(h) if d.header.component_id == DAEMON_COMPID => Some(h.mavtype),
        _ => None,
    });
    assert_eq!(kind, MavType::MAV_TYPE_ONBOARD_CONTROLLER);

    // Read one of its parameters by name through the SITL.
    gcs.send(&MavMessage::PARAM_REQUEST_READ(
        apm::PARAM_REQUEST_READ_DATA {
            param_index: -1,
            target_system: 1,
            target_component: DAEMON_COMPID,
            param_id: CharArray::from("DH_K1"),
        },
    ));
    let (value, seq) = gcs.wait_for("DH_K1 from compid 192", |d| match &d.msg {
        MavMessage::PARAM_VALUE(v)
            if d.header.component_id == DAEMON_COMPID && field_text(&v.param_id) == "DH_K1" =>
        {
            Some((v.param_value, d.header.sequence))
        }
        _ => None,
    });
    assert_eq!(
        value,
        depthhold::params::ParamStore::daemon().get(key::DH_K1)
    );

    // Set it: the companion's echo comes back; the vehicle has no DH_K1 and says nothing.
    gcs.send(&MavMessage::PARAM_SET(apm::PARAM_SET_DATA {
        param_value: 2.5,
        target_system: 1,
        target_component: DAEMON_COMPID,
        param_id: CharArray::from("DH_K1"),
        param_type: apm::MavParamType::MAV_PARAM_TYPE_REAL32,
    }));
    let echo = gcs.wait_for("the DH_K1 echo", |d| match &d.msg {
        MavMessage::PARAM_VALUE(v) if field_text(&v.param_id) == "DH_K1" => {
            Some((d.header.component_id, v.param_value))
        }
        MavMessage::STATUSTEXT(t) => panic!("unexpected text: {}", field_text(&t.text)),
        _ => None,
    });
    assert_eq!(echo, (DAEMON_COMPID, 2.5));

    // A list for every component of system 1: the vehicle and the companion both answer.
    gcs.send(&MavMessage::PARAM_REQUEST_LIST(PARAM_REQUEST_LIST_DATA {
        target_system: 1,
        target_component: 0,
    }));
    let (mut from_vehicle, mut from_daemon) = (false, false);
    while !(from_vehicle && from_daemon) {
        let d = gcs.next(crate::serve_support::LIMIT).expect("two lists");
        if let MavMessage::PARAM_VALUE(v) = &d.msg {
            let name = field_text(&v.param_id);
            from_vehicle |= d.header.component_id == 1 && name.starts_with("SIM_");
            from_daemon |= d.header.component_id == DAEMON_COMPID && name.starts_with("DH_");
        }
    }
    stop.store(true, Ordering::Relaxed);
    let sequences = daemon.join().unwrap();
    assert!(
        sequences.contains(&seq),
        "forwarded byte for byte: the GCS saw the companion's own sequence number {seq}"
    );
}

#[test]
fn broadcasts_reach_every_other_client_never_the_sender() {
    let sitl = sitl_at(3.0, 10.0);
    let mut a = Client::new(sitl.local_addr(), 200, 1);
    let mut b = Client::new(sitl.local_addr(), 201, 1);
    // Both known to the SITL; a heartbeat from A goes to B only.
    a.vehicle_ms();
    b.vehicle_ms();
    a.heartbeat();
    b.wait_for("A's heartbeat", |d| {
        (d.header.system_id == 200 && matches!(d.msg, MavMessage::HEARTBEAT(_))).then_some(())
    });
    let t = a.vehicle_ms();
    let end = t + 2_000;
    loop {
        let d = a.next(crate::serve_support::LIMIT).expect("telemetry");
        assert_ne!(
            d.header.system_id, 200,
            "a broadcast came back to its sender"
        );
        if let MavMessage::ATTITUDE(x) = &d.msg
            && x.time_boot_ms >= end
        {
            break;
        }
    }
}
