//! Fault injection through the SIM_ parameters, measured the way a companion would notice it:
//! a telemetry stall (silence for that long in vehicle time, then SIM_TLM_STALL back to 0), a
//! one-off depth glitch on the water sensor, a stuck stern plane, packet loss and latency,
//! duplication, reordering, incoming loss and latency jitter. (The sensor faults' effect on
//! the messages is `vehicle::faults`' unit tests; the daemon's reaction to each fault is
//! `daemon_faults.rs`.)

use crate::serve_support::{Client, sitl_at};
use depthhold::link::dialect::{MavCmd, MavMessage, MavResult};

const ATTITUDE: u32 = 30;
const SCALED_PRESSURE2: u32 = 137;

#[test]
fn a_telemetry_stall_silences_the_streams_for_its_length() {
    let sitl = sitl_at(4.0, 20.0);
    let mut gcs = Client::gcs(sitl.local_addr());
    assert_eq!(
        gcs.set_interval(ATTITUDE, 20_000.0),
        MavResult::MAV_RESULT_ACCEPTED
    );
    let mut last = gcs.vehicle_ms();
    let end = last + 6_000;
    gcs.param_set_send("SIM_TLM_STALL", 2.0);
    // The longest gap between two ATTITUDEs is the stall; the parameter is echoed at 2, then
    // announced back at 0 when the stall is over.
    let mut longest = 0;
    let mut values = Vec::new();
    while last < end {
        let d = gcs
            .next(crate::serve_support::LIMIT)
            .expect("telemetry returns");
        match &d.msg {
            MavMessage::ATTITUDE(a) => {
                longest = longest.max(a.time_boot_ms - last);
                last = a.time_boot_ms;
            }
            MavMessage::PARAM_VALUE(v)
                if depthhold::link::messages::field_text(&v.param_id) == "SIM_TLM_STALL" =>
            {
                values.push(v.param_value);
            }
            _ => {}
        }
    }
    assert_eq!(values, [2.0, 0.0]);
    assert!(
        (1_980..=2_040).contains(&longest),
        "silent for {longest} ms"
    );
}

#[test]
fn a_depth_glitch_is_one_deep_sample_then_gone() {
    let sitl = sitl_at(4.0, 20.0);
    let mut gcs = Client::gcs(sitl.local_addr());
    assert_eq!(
        gcs.set_interval(SCALED_PRESSURE2, 20_000.0),
        MavResult::MAV_RESULT_ACCEPTED
    );
    let depth = |p: f32| (f64::from(p) - 1013.25) * 100.0 / (1030.0 * 9.80665);
    gcs.vehicle_ms();
    sitl.set_param("SIM_DEPTH_GLITCH", 3.0).unwrap();
    let mut samples = Vec::new();
    while samples.len() < 100 {
        if let Some(d) = gcs.next(crate::serve_support::LIMIT)
            && let MavMessage::SCALED_PRESSURE2(p) = &d.msg
        {
            samples.push(depth(p.press_abs));
        }
    }
    let deep: Vec<usize> = (0..samples.len()).filter(|&i| samples[i] > 5.0).collect();
    assert_eq!(deep.len(), 1, "{samples:?}");
    assert!(
        (samples[deep[0]] - 7.0).abs() < 0.02,
        "{}",
        samples[deep[0]]
    );
    assert_eq!(sitl.param("SIM_DEPTH_GLITCH").unwrap(), Some(0.0));
}

#[test]
fn a_stuck_stern_plane_ignores_its_servo() {
    let sitl = sitl_at(4.0, 20.0);
    let mut gcs = Client::gcs(sitl.local_addr());
    assert_eq!(gcs.param_set("SIM_FIN_STUCK", 1.0), 1.0);
    let nose_down = [9.0, 1800.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    assert_eq!(
        gcs.command(MavCmd::MAV_CMD_DO_SET_SERVO, nose_down),
        MavResult::MAV_RESULT_ACCEPTED
    );
    let t = gcs.vehicle_ms();
    gcs.wait_vehicle_ms(t + 2_000);
    let s = sitl.true_state();
    assert_eq!(s.servo_pwm[8], 1800, "the output moved");
    assert_eq!(s.plant.stern_rad, 0.0, "the fin did not");
    assert_eq!(gcs.param_set("SIM_FIN_STUCK", 0.0), 0.0);
    let t = gcs.vehicle_ms();
    gcs.wait_vehicle_ms(t + 2_000);
    assert!(sitl.true_state().plant.stern_rad > 0.15);
}

#[test]
fn packet_loss_drops_about_its_share_and_latency_delays_in_vehicle_time() {
    let sitl = sitl_at(4.0, 10.0);
    let mut gcs = Client::gcs(sitl.local_addr());
    assert_eq!(
        gcs.set_interval(ATTITUDE, 20_000.0),
        MavResult::MAV_RESULT_ACCEPTED
    );
    gcs.vehicle_ms();
    sitl.set_param("SIM_PKT_LOSS", 30.0).unwrap();
    let start = gcs.vehicle_ms() + 500;
    gcs.wait_vehicle_ms(start);
    let (mut got, mut last) = (0u32, start);
    while last < start + 20_000 {
        if let Some(d) = gcs.next(crate::serve_support::LIMIT)
            && let MavMessage::ATTITUDE(a) = &d.msg
        {
            got += 1;
            last = a.time_boot_ms;
        }
    }
    let share = f64::from(got) / 1000.0;
    assert!(
        (0.64..=0.76).contains(&share),
        "{got} of 1000 arrived with 30 % loss"
    );
    let (_, dropped) = sitl.datagrams();
    assert!(dropped > 250, "{dropped}");
    sitl.set_param("SIM_PKT_LOSS", 0.0).unwrap();

    // 400 ms of latency: a message stamped t arrives when the vehicle clock reads t + 400 ms.
    sitl.set_param("SIM_LATENCY_MS", 400.0).unwrap();
    let t = gcs.vehicle_ms();
    gcs.wait_vehicle_ms(t + 1_000);
    gcs.drain();
    let mut lags = Vec::new();
    while lags.len() < 50 {
        if let Some(d) = gcs.next(crate::serve_support::LIMIT)
            && let MavMessage::ATTITUDE(a) = &d.msg
        {
            let now_ms = sitl.sim_time().as_millis() as f64;
            lags.push(now_ms - f64::from(a.time_boot_ms));
        }
    }
    let mean = lags.iter().sum::<f64>() / lags.len() as f64;
    assert!(
        (390.0..=440.0).contains(&mean),
        "latency {mean} ms: {lags:?}"
    );
}

/// `n` ATTITUDE messages as they arrive: (header sequence, time_boot_ms).
fn attitudes(gcs: &mut Client, n: usize) -> Vec<(u8, u32)> {
    let mut out = Vec::new();
    while out.len() < n {
        if let Some(d) = gcs.next(crate::serve_support::LIMIT)
            && let MavMessage::ATTITUDE(a) = &d.msg
        {
            out.push((d.header.sequence, a.time_boot_ms));
        }
    }
    out
}

#[test]
fn duplication_reordering_incoming_loss_and_jitter_do_what_they_say() {
    let sitl = sitl_at(4.0, 10.0);
    let mut gcs = Client::gcs(sitl.local_addr());
    assert_eq!(
        gcs.set_interval(ATTITUDE, 20_000.0),
        MavResult::MAV_RESULT_ACCEPTED
    );
    // Every datagram twice: each ATTITUDE comes twice, with its own sequence number.
    sitl.set_param("SIM_PKT_DUP", 100.0).unwrap();
    let t = gcs.vehicle_ms();
    gcs.wait_vehicle_ms(t + 200);
    gcs.drain();
    let got = attitudes(&mut gcs, 200);
    let twice = got.windows(2).filter(|w| w[0] == w[1]).count();
    assert!(twice >= 90, "{twice} of 100 ATTITUDEs came twice");
    sitl.set_param("SIM_PKT_DUP", 0.0).unwrap();

    // Reordering: some datagrams arrive after a later one (their sequence number steps back).
    sitl.set_param("SIM_PKT_REORDER", 30.0).unwrap();
    let t = gcs.vehicle_ms();
    gcs.wait_vehicle_ms(t + 200);
    gcs.drain();
    let mut seqs = Vec::new();
    while seqs.len() < 500 {
        if let Some(d) = gcs.next(crate::serve_support::LIMIT)
            && d.header.system_id == 1
        {
            seqs.push(d.header.sequence);
        }
    }
    let back = seqs
        .windows(2)
        .filter(|w| (129..=255).contains(&w[1].wrapping_sub(w[0])))
        .count();
    assert!((50..=250).contains(&back), "{back} of 500 frames overtaken");
    sitl.set_param("SIM_PKT_REORDER", 0.0).unwrap();

    // Incoming loss: what the ground station sends never reaches the vehicle.
    sitl.set_param("SIM_PKT_LOSS_IN", 100.0).unwrap();
    gcs.param_set_send("SIM_BUOYANCY", 3.0);
    let t = gcs.vehicle_ms();
    gcs.wait_vehicle_ms(t + 1_000);
    assert_eq!(sitl.param("SIM_BUOYANCY").unwrap(), Some(0.0));
    sitl.set_param("SIM_PKT_LOSS_IN", 0.0).unwrap();
    assert_eq!(gcs.param_set("SIM_BUOYANCY", 3.0), 3.0);

    // Jitter: 100 ± 50 ms, never out of order.
    sitl.set_param("SIM_LATENCY_MS", 100.0).unwrap();
    sitl.set_param("SIM_LATENCY_JIT", 50.0).unwrap();
    let t = gcs.vehicle_ms();
    gcs.wait_vehicle_ms(t + 500);
    gcs.drain();
    let mut lags = Vec::new();
    let mut last = 0;
    while lags.len() < 200 {
        if let Some(d) = gcs.next(crate::serve_support::LIMIT)
            && let MavMessage::ATTITUDE(a) = &d.msg
        {
            assert!(a.time_boot_ms > last, "out of order");
            last = a.time_boot_ms;
            lags.push(sitl.sim_time().as_millis() as f64 - f64::from(a.time_boot_ms));
        }
    }
    let (lo, hi) = lags
        .iter()
        .fold((f64::MAX, f64::MIN), |(l, h), &x| (l.min(x), h.max(x)));
    // (In-order release pushes a short draw behind a long one: the spread skews late.)
    assert!(
        hi - lo > 40.0 && lo >= 40.0 && hi <= 260.0,
        "lags {lo}..{hi} ms"
    );
}
