//! Garbage on the SITL's port — random bytes, truncated frames, frames with a bad CRC, an
//! empty datagram, a huge one — is ignored: the streams keep their rate in vehicle time, a
//! valid frame behind the garbage in the same datagram is still answered, and a peer that
//! sends only garbage is no client (it gets no telemetry).

use crate::serve_support::{Client, sitl_at};
use depthhold::link::dialect::{MavCmd, MavMessage, MavResult};
use depthhold::link::frame::FrameEncoder;
use depthhold::link::messages::{command_long, header};
use depthhold_vehicle::rng::Rng;
use std::net::UdpSocket;
use std::time::Duration;

#[test]
fn garbage_and_truncated_frames_do_not_disturb_the_streams() {
    let sitl = sitl_at(4.0, 20.0);
    let mut gcs = Client::gcs(sitl.local_addr());
    assert_eq!(
        gcs.set_interval(30, 20_000.0),
        MavResult::MAV_RESULT_ACCEPTED
    );
    let noise = UdpSocket::bind("127.0.0.1:0").unwrap();
    noise
        .set_read_timeout(Some(Duration::from_millis(50)))
        .unwrap();
    // Fixed seed: the garbage is the same on every run.
    let mut rng = Rng::new(0x2545_F491_4F6C_DD1D);
    let mut enc = FrameEncoder::default();
    let valid = enc
        .encode(
            &header(255, 190),
            &command_long(
                1,
                1,
                MavCmd::MAV_CMD_REQUEST_MESSAGE,
                [148.0, 0., 0., 0., 0., 0., 0.],
            ),
        )
        .unwrap();

    let start = gcs.vehicle_ms();
    let mut attitudes = 0;
    let mut last = start;
    let mut sent = 0;
    while last < start + 5_000 {
        // Between every two telemetry messages, a burst of bad datagrams from both peers.
        for k in 0..4 {
            let len = (rng.next_u64() % 300) as usize;
            let mut junk: Vec<u8> = (0..len).map(|_| rng.next_u64() as u8).collect();
            match k {
                0 => {
                    // A frame cut short, then garbage.
                    junk.splice(0..0, valid[..valid.len() / 2].iter().copied());
                }
                1 => {
                    // A frame with one bit flipped (bad CRC).
                    let mut bad = valid.clone();
                    let i = (rng.next_u64() as usize) % bad.len();
                    bad[i] ^= 1 << (rng.next_u64() % 8);
                    junk = bad;
                }
                2 => junk.clear(),
                _ => {
                    for i in (0..junk.len()).step_by(11) {
                        junk[i] = 0xFD; // many false start markers
                    }
                }
            }
            noise.send_to(&junk, sitl.local_addr()).unwrap();
            gcs.send_raw(&junk);
            sent += 2;
        }
        let d = gcs
            .next(crate::serve_support::LIMIT)
            .expect("telemetry goes on");
        if let MavMessage::ATTITUDE(a) = &d.msg {
            attitudes += 1;
            assert!(a.time_boot_ms > last || attitudes == 1);
            last = a.time_boot_ms;
        }
    }
    assert!(sent > 100);
    assert!(
        (249..=251).contains(&attitudes),
        "{attitudes} ATTITUDE in 5 s at 50 Hz"
    );
    // The garbage-only peer never became a client.
    let mut buf = [0u8; 2048];
    assert!(
        noise.recv_from(&mut buf).is_err(),
        "a garbage-only peer got telemetry"
    );

    // Garbage, a truncated frame, then a valid command, all in one datagram: answered.
    let mut dgram = vec![0x00, 0xFD, 0x09, 0x42];
    dgram.extend_from_slice(&valid[..7]);
    dgram.extend_from_slice(&valid);
    gcs.send_raw(&dgram);
    let ack = gcs.wait_for("the ack behind the garbage", |d| match &d.msg {
        MavMessage::COMMAND_ACK(a) if a.command == MavCmd::MAV_CMD_REQUEST_MESSAGE => {
            Some(a.result)
        }
        _ => None,
    });
    assert_eq!(ack, MavResult::MAV_RESULT_ACCEPTED);
    assert!(sitl.is_running());
}
