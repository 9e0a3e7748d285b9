//! The autopilot goes away and a new one comes up on the same port: the daemon goes neutral
//! when telemetry stops, forgets the silent autopilot, adopts the new one, asks it for
//! telemetry again and holds depth on it once it is armed. It never exits meanwhile.

use crate::daemon_support::{SURFACE_HPA, daemon_options, serial, sitl};
use crate::serve_support::Client;
use depthhold::daemon::run;
use std::time::{Duration, Instant};

fn wait(what: &str, limit: Duration, mut cond: impl FnMut() -> bool) {
    let end = Instant::now() + limit;
    while !cond() {
        assert!(Instant::now() < end, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(2));
    }
}

#[test]
fn a_restarted_sitl_on_the_same_port_is_adopted_and_held() {
    let _one = serial();
    let first = sitl(10.0, 20.0, None);
    let addr = first.local_addr();
    let dir = tempfile::tempdir().unwrap();
    let daemon = run::spawn(daemon_options(
        addr,
        dir.path(),
        &[("DH_DEPTH", 10.0), ("DH_SURF_PRESS", SURFACE_HPA)],
    ))
    .unwrap();
    let stats = daemon.stats().clone();
    let mut gcs = Client::gcs(addr);
    let arm = |gcs: &mut Client| crate::daemon_support::arm(gcs, true);
    arm(&mut gcs);
    wait("ENGAGED on the first SITL", Duration::from_secs(20), || {
        stats.state() == 1
    });
    let t = first.sim_time();
    first.wait_until(t + Duration::from_secs(10), Duration::from_secs(20));

    first.stop();
    wait(
        "FAILSAFE when the telemetry stops",
        Duration::from_secs(5),
        || stats.state() == 2,
    );
    // After AUTOPILOT_TIMEOUT (5 s) of silence the autopilot counts as gone (disarmed): IDLE.
    wait(
        "IDLE when the autopilot is gone",
        Duration::from_secs(15),
        || stats.state() == 0,
    );

    let second = sitl(10.0, 20.0, Some(addr));
    assert_eq!(second.local_addr(), addr);
    gcs.heartbeat();
    // The new vehicle hears the daemon (its HEARTBEAT goes on), and the daemon it.
    gcs.wait_for("the daemon's HEARTBEAT on the new SITL", |d| {
        (d.header.component_id == depthhold::link::messages::DAEMON_COMPID).then_some(())
    });
    arm(&mut gcs);
    wait(
        "ENGAGED on the second SITL",
        Duration::from_secs(20),
        || stats.state() == 1,
    );
    let t0 = second.sim_time();
    let t0_s = t0.as_secs_f64();
    let mut worst: f64 = 0.0;
    let end = Instant::now() + Duration::from_secs(30);
    while second.sim_time() < t0 + Duration::from_secs(40) {
        assert!(Instant::now() < end, "too slow");
        if second.sim_time() > t0 + Duration::from_secs(20) {
            worst = worst.max((second.true_state().plant.depth() - 10.0).abs());
        }
        gcs.heartbeat();
        std::thread::sleep(Duration::from_millis(5));
    }
    assert!(
        worst < 0.1,
        "holding the new vehicle: |error| up to {worst:.3} m"
    );
    // Still holding. On a loaded machine the SITL can stall for longer than the watchdog's
    // wall-clock timeout (0.5 s / ×20 = 25 ms): that is a telemetry FAILSAFE, as it should be,
    // and the daemon comes back after DH_FS_RECOVER of fresh data — so ENGAGED is waited for.
    wait(
        "ENGAGED at the end of the hold",
        Duration::from_secs(5),
        || stats.state() == 1,
    );
    // Its telemetry was asked for again: ATTITUDE at the control rate, not ArduSub's 10 Hz.
    let rows = {
        let csv = stats.csv_path().unwrap();
        daemon.join().unwrap();
        crate::daemon_support::read_csv(&csv)
    };
    // The second vehicle's rows begin where vehicle time went back.
    let restart = rows
        .windows(2)
        .position(|w| w[1].t < w[0].t)
        .expect("vehicle time restarted with the new SITL");
    let second_rows = &rows[restart + 1..];
    let t_end = second_rows.last().unwrap().t;
    let late = second_rows.iter().filter(|r| r.t > t_end - 10.0).count();
    assert!(
        late > 400,
        "{late} ticks in the last 10 s of the new vehicle"
    );
    // Engaged for the whole hold but for such stalls: at least 90 % of its ticks.
    let held: Vec<_> = second_rows.iter().filter(|r| r.t > t0_s + 20.0).collect();
    let engaged = held.iter().filter(|r| r.state == 1).count();
    assert!(held.len() > 800, "{} ticks after 20 s", held.len());
    assert!(
        engaged * 10 >= held.len() * 9,
        "ENGAGED in {engaged} of the {} ticks after 20 s on the new vehicle",
        held.len()
    );
}
