//! The real `depthhold` binary as a child process against an in-process SITL: SIGTERM while
//! holding depth puts the fins and the propeller neutral — the SITL's SERVO_OUTPUT_RAW shows
//! 1500 on the fin channels — and the process exits 0.

use crate::daemon_support::{SURFACE_HPA, serial, sitl, spawn_daemon_process};
use crate::serve_support::{Client, servo_outputs};
use depthhold::link::dialect::{MavMessage, MavResult};
use std::process::Command;
use std::time::{Duration, Instant};

#[test]
fn sigterm_puts_the_fins_neutral_and_exits_zero() {
    let _one = serial();
    let sitl = sitl(10.0, 5.0, None);
    let dir = tempfile::tempdir().unwrap();
    let mut child = spawn_daemon_process(
        sitl.local_addr(),
        dir.path(),
        &format!("DH_ENABLE 1\nDH_DEPTH 12\nDH_SURF_PRESS {SURFACE_HPA}\n"),
    );
    let mut gcs = Client::gcs(sitl.local_addr());
    assert_eq!(
        gcs.set_interval(36, 50_000.0),
        MavResult::MAV_RESULT_ACCEPTED,
        "SERVO_OUTPUT_RAW at 20 Hz"
    );
    crate::daemon_support::arm(&mut gcs, true);
    // Holding (heading for 12 m): the stern plane is away from neutral.
    let end = Instant::now() + Duration::from_secs(30);
    loop {
        let s = sitl.true_state().servo_pwm;
        if s[8] != 0 && s[8] != 1500 && s[10] > 1500 {
            break;
        }
        assert!(
            Instant::now() < end,
            "the daemon never drove the fins: {s:?}"
        );
        gcs.heartbeat();
        std::thread::sleep(Duration::from_millis(20));
    }
    let ok = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap()
        .success();
    assert!(ok);
    let end = Instant::now() + Duration::from_secs(10);
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(Instant::now() < end, "depthhold did not exit after SIGTERM");
        std::thread::sleep(Duration::from_millis(10));
    };
    assert!(status.success(), "exit status {status:?}");
    // The last word the autopilot reports: fins (9, 10) and propeller (11) at 1500.
    gcs.drain();
    let outputs = gcs.wait_for("SERVO_OUTPUT_RAW", |d| match &d.msg {
        MavMessage::SERVO_OUTPUT_RAW(s) => Some(servo_outputs(s)),
        _ => None,
    });
    assert_eq!(&outputs[8..11], &[1500, 1500, 1500], "{outputs:?}");
    // And it stays there (nothing is commanding any more).
    std::thread::sleep(Duration::from_millis(300));
    assert_eq!(&sitl.true_state().servo_pwm[8..11], &[1500, 1500, 1500]);
}
