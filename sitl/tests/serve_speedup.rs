//! `--speedup 50`: simulated time never runs more than 1 % ahead of 50× the wall clock over
//! 10 s of wall time (up to 500 s of physics at 200 Hz), with a client receiving ATTITUDE at
//! 50 Hz of vehicle time; what the client sees is paced too (no bursts: the vehicle clock in
//! its messages advances with the wall clock). How close to ×50 the machine keeps it is a
//! speed, printed here and measured by `depthhold-sitl bench`, not asserted. It takes the
//! daemon tests' lock, so no other SITL shares the cores meanwhile.

use crate::serve_support::{Client, sitl_at};
use depthhold::link::dialect::{MavMessage, MavResult};
use std::time::{Duration, Instant};

#[test]
fn speedup_50_holds_within_one_percent_over_ten_seconds() {
    let _one = crate::daemon_support::serial();
    let sitl = sitl_at(5.0, 50.0);
    let mut gcs = Client::gcs(sitl.local_addr());
    assert_eq!(
        gcs.set_interval(30, 20_000.0),
        MavResult::MAV_RESULT_ACCEPTED
    );
    gcs.vehicle_ms();
    let wall0 = Instant::now();
    let sim0 = sitl.sim_time();
    let mut received = 0u64;
    let mut worst_lead_ms = 0.0f64;
    let mut last_beat = Instant::now();
    while wall0.elapsed() < Duration::from_secs(10) {
        if last_beat.elapsed() > Duration::from_secs(1) {
            gcs.heartbeat();
            last_beat = Instant::now();
        }
        if let Some(d) = gcs.next(Duration::from_millis(5))
            && let MavMessage::ATTITUDE(a) = &d.msg
        {
            received += 1;
            // Vehicle time of the message vs what the wall clock allows at 50×.
            let allowed_ms = sim0.as_secs_f64() * 1e3 + wall0.elapsed().as_secs_f64() * 50e3;
            worst_lead_ms = worst_lead_ms.max(f64::from(a.time_boot_ms) - allowed_ms);
        }
    }
    let wall = wall0.elapsed().as_secs_f64();
    let sim = (sitl.sim_time() - sim0).as_secs_f64();
    let achieved = sim / wall;
    eprintln!(
        "speedup 50: {sim:.2} s simulated in {wall:.3} s wall = {achieved:.3}x; \
         {received} ATTITUDE received; {:.1} ms of lag given up; worst lead {worst_lead_ms:.1} ms",
        sitl.lag_given_up().as_secs_f64() * 1e3
    );
    // The pacer never runs faster than asked (1 %); how close it comes from below is the
    // machine's (50.000x alone, less beside other work).
    assert!(achieved <= 50.5, "achieved {achieved:.3}x, faster than 50x");
    // 50 Hz of vehicle time for ~500 s (a few may be lost in the socket buffer).
    assert!(
        received as f64 > 0.98 * sim * 50.0,
        "{received} ATTITUDE for {sim} s"
    );
    // Never ahead of the wall clock by more than a step and the scheduling noise: 5 ms of
    // wall time. The reference is the SITL's time read once at the start; had the pacer been
    // a few wall milliseconds behind its own schedule then (a busy machine), catching up
    // shows here as lead (measured up to 144 ms of vehicle time, 2.9 ms of wall time, beside
    // other tests).
    assert!(
        worst_lead_ms < 250.0,
        "telemetry ran {worst_lead_ms} ms ahead"
    );
}
