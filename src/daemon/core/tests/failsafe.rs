//! Stale, frozen and stalled telemetry, the latched limits, the stern-plane check.

use super::*;
use crate::daemon::supervisor::FIN_AGAINST;

#[test]
fn telemetry_that_stops_goes_neutral_by_the_wall_clock_and_recovers_after_a_second() {
    // Not the speed gate's business (it would freeze the adaptation while the surge model has
    // the vehicle, engaged from rest, still slow).
    let mut r = Rig::new(&[("DH_SPD_GATE", 0.0)]);
    r.boot();
    r.heartbeat(true);
    r.steps(100, 5.0, 0.0);
    assert_eq!(r.core.state(), State::Engaged);
    r.take_sent();
    r.silence(0.4);
    assert_eq!(r.core.state(), State::Engaged, "not before DH_FS_TIMEOUT");
    r.silence(0.2);
    assert_eq!(r.core.state(), State::Failsafe(Failsafe::Stale));
    let sent = r.take_sent();
    assert_eq!(last_pwm(&sent, 9), Some(1500));
    assert_eq!(last_pwm(&sent, 10), Some(1500));
    assert_eq!(last_pwm(&sent, 11), Some(1500), "propeller neutral too");
    assert!(statustexts(&sent).iter().any(|t| t.contains("FAILSAFE")));
    assert!(r.core.pilot().depth_controller().adaptation_frozen());
    // Data again: neutral for DH_FS_RECOVER, then engaged.
    r.steps(45, 5.0, 0.0);
    assert_eq!(r.core.state(), State::Failsafe(Failsafe::Stale));
    assert!(servos(&r.take_sent()).iter().all(|(_, p)| *p == 1500));
    r.steps(10, 5.0, 0.0);
    assert_eq!(r.core.state(), State::Engaged);
    assert!(!r.core.pilot().depth_controller().adaptation_frozen());
}

#[test]
fn a_gap_in_vehicle_time_is_stale_even_when_the_wall_clock_hardly_moved() {
    // A SITL at ×50: 0.8 s of vehicle time pass (its frames lost) in 16 ms of wall time,
    // less than the wall-clock watchdog's 20 ms.
    let mut r = Rig::new(&[]);
    r.wall_per_s = 1.0 / 50.0;
    r.boot();
    r.heartbeat(true);
    r.steps(100, 5.0, 0.0);
    assert_eq!(r.core.state(), State::Engaged);
    r.ms += 800;
    r.wall += 0.016;
    r.seq = r.seq.wrapping_add(80);
    // The counter jumped with the lost frames: the third frame in order after it is taken.
    r.steps(2, 5.0, 0.0);
    assert_eq!(
        r.core.state(),
        State::Failsafe(Failsafe::Stale),
        "the data was 0.8 s old before these samples came"
    );
    r.steps(55, 5.0, 0.0);
    assert_eq!(r.core.state(), State::Engaged, "1 s of fresh data");
    // Depth stops while attitude goes on: stale in vehicle time at the next ticks.
    for _ in 0..30 {
        r.ms += 20;
        let ms = r.ms;
        r.msg(MavMessage::ATTITUDE(apm::ATTITUDE_DATA {
            time_boot_ms: ms,
            ..apm::ATTITUDE_DATA::DEFAULT
        }));
    }
    assert_eq!(r.core.state(), State::Failsafe(Failsafe::Stale));
}

#[test]
fn the_depth_limit_latches_and_surfaces_until_enable_is_toggled() {
    let mut r = Rig::new(&[("DH_DEPTH_MAX", 12.0)]);
    r.boot();
    r.heartbeat(true);
    r.steps(50, 10.0, 0.0);
    r.take_sent();
    r.steps(10, 12.5, -0.1);
    assert_eq!(r.core.state(), State::Failsafe(Failsafe::DepthLimit));
    assert!(
        statustexts(&r.sent)
            .iter()
            .any(|t| t.contains("DH_DEPTH_MAX"))
    );
    // Nose down: the surfacing command pitches up (δs < 0 → below trim) with the propeller on.
    let sent = r.take_sent();
    assert!(last_pwm(&sent, 9).unwrap() < 1500);
    assert!(last_pwm(&sent, 11).unwrap() > 1500);
    // Shallow again: still latched.
    r.steps(200, 3.0, 0.0);
    assert_eq!(r.core.state(), State::Failsafe(Failsafe::DepthLimit));
    r.set_param("DH_ENABLE", 0.0);
    r.step(3.0, 0.0);
    assert_eq!(r.core.state(), State::Idle);
    r.set_param("DH_ENABLE", 1.0);
    r.step(3.0, 0.0);
    assert_eq!(r.core.state(), State::Engaged);
}

#[test]
fn the_pitch_limit_latches() {
    let mut r = Rig::new(&[("DH_FS_PITCH", 30.0)]);
    r.boot();
    r.heartbeat(true);
    r.steps(20, 10.0, 0.0);
    r.step(10.0, 35f64.to_radians());
    assert_eq!(r.core.state(), State::Failsafe(Failsafe::PitchLimit));
    r.steps(100, 10.0, 0.0);
    assert_eq!(r.core.state(), State::Failsafe(Failsafe::PitchLimit));
}

#[test]
fn a_reading_that_stands_still_is_stale_and_comes_back_when_it_moves() {
    let mut r = Rig::new(&[("DH_FS_FROZEN", 1.0)]);
    r.boot();
    r.heartbeat(true);
    // Live readings: depth and pitch change every sample.
    let live = |k: u32| (5.0 + 1e-3 * f64::from(k % 7), 1e-4 * f64::from(k % 5));
    for k in 0..100 {
        let (z, p) = live(k);
        r.step(z, p);
    }
    assert_eq!(r.core.state(), State::Engaged);
    // The pressure sensor hangs (the same value, new stamps) while attitude goes on.
    for k in 0..60 {
        r.step(5.0, live(k).1);
    }
    assert_eq!(
        r.core.state(),
        State::Failsafe(Failsafe::Stale),
        "1.2 s frozen"
    );
    assert!(
        r.texts()
            .iter()
            .any(|t| t.contains("depth has not changed"))
    );
    for k in 0..30 {
        let (z, p) = live(k);
        r.step(z, p);
    }
    assert_eq!(
        r.core.state(),
        State::Failsafe(Failsafe::Stale),
        "0.6 s < DH_FS_RECOVER"
    );
    for k in 0..30 {
        let (z, p) = live(k);
        r.step(z, p);
    }
    assert_eq!(r.core.state(), State::Engaged, "recovered");
    // Attitude hangs while depth moves: stale as well.
    for k in 0..45 {
        r.step(live(k).0, 0.0);
    }
    assert_eq!(r.core.state(), State::Engaged, "0.9 s frozen: not yet");
    for k in 0..15 {
        r.step(live(k).0, 0.0);
    }
    assert_eq!(r.core.state(), State::Failsafe(Failsafe::Stale));
    assert!(
        r.texts()
            .iter()
            .any(|t| t.contains("attitude has not changed"))
    );
}

/// Engaged at 10 m, level, with a 1° fin limit; then 4 s of the script's pitch `pitch_deg(t)`.
/// The law asks for level pitch: a pitch off level puts the plane at its limit. The law's
/// pitch model is the fins' moment alone (no regressor term), so a pitch turning against the
/// plane is one the model does not explain (the vehicle's own moments judged:
/// `a_plane_at_its_limit_against_a_moment_the_model_knows_…`).
fn a_plane_at_its_limit(pitch_deg: impl Fn(f64) -> f64) -> Rig {
    let mut r = Rig::new(&[
        ("DH_FS_FIN_S", 2.0),
        ("DH_FIN_MAX", 1.0),
        ("DH_PHI_MASK", 0.0),
    ]);
    r.boot();
    // At 10 m before arming, so the hold starts there (the surge model, from rest, has the
    // speed gate hold the depth it engaged at for the first seconds).
    r.steps(100, 10.0, 0.0);
    r.heartbeat(true);
    r.steps(100, 10.0, 0.0);
    assert_eq!(r.core.state(), State::Engaged);
    r.take_sent();
    for k in 0..200 {
        r.step(10.0, pitch_deg(0.02 * f64::from(k + 1)).to_radians());
    }
    r
}

/// A dive engaged while the vehicle coasts slowly (a DVL measures 0.4 m/s, under the speed
/// gate): the plane at its limit with the pitch not answering is no jam — the fins have no
/// authority at that speed — so the fin check does not latch; the same vehicle at speed would.
#[test]
fn a_plane_at_its_limit_below_the_speed_gate_is_not_taken_for_a_jam() {
    let mut r = Rig::new(&[("DH_FS_FIN_S", 2.0), ("DH_FIN_MAX", 1.0)]);
    r.boot();
    r.steps(100, 10.0, 0.0);
    r.heartbeat(true);
    for k in 0..400 {
        let pitch = if k < 100 {
            0.0
        } else {
            0.7 * 0.02 * f64::from(k - 99)
        };
        r.step(10.0, pitch.to_radians());
        let ms = r.ms;
        r.msg(MavMessage::LOCAL_POSITION_NED(
            apm::LOCAL_POSITION_NED_DATA {
                time_boot_ms: ms,
                vx: 0.4,
                z: 10.0,
                ..apm::LOCAL_POSITION_NED_DATA::DEFAULT
            },
        ));
    }
    let at_limit = r.rows[r.rows.len() - 200..]
        .iter()
        .filter(|row| row.stern.abs() >= 0.95_f64.to_radians())
        .count();
    assert!(at_limit > 150, "at the limit {at_limit} of 200 ticks");
    assert_eq!(r.core.state(), State::Engaged, "{:?}", r.texts());
}

#[test]
fn a_stern_plane_that_turns_the_pitch_its_way_is_left_alone() {
    // Nose up 10° in a second, then falling back at 2°/s as the plane at its limit asks.
    let r = a_plane_at_its_limit(|t| {
        if t < 1.0 {
            10.0 * t
        } else {
            10.0 - 2.0 * (t - 1.0)
        }
    });
    // The longest run of ticks at the limit: longer than DH_FS_FIN_S, so the pitch's answer
    // is what kept it engaged.
    let (mut run, mut longest) = (0, 0);
    for row in &r.rows[r.rows.len() - 200..] {
        run = if row.stern.abs() >= 0.95_f64.to_radians() {
            run + 1
        } else {
            0
        };
        longest = longest.max(run);
    }
    assert!(longest > 125, "at the limit for {longest} ticks in a row");
    assert_eq!(r.core.state(), State::Engaged, "{:?}", r.texts());
}

/// A heavy vehicle too slow for its fins: the plane at its limit holds the pitch at a trim
/// beyond its travel, turning neither way. That is no jam — latching would stop the
/// propeller and sink it — so the hold stays engaged for twice DH_FS_FIN_S at the limit,
/// whether the pitch answered first or was steady from the start; a pitch turning against
/// the plane for DH_FS_FIN_S latches all the same.
#[test]
fn a_stern_plane_at_its_limit_with_the_pitch_steady_is_no_jam() {
    // Nose up 5° in half a second, back 1° in the next half (the plane's answer), then
    // steady at 4° with the plane still at its limit (the law asks for level).
    let answered = |t: f64| {
        if t < 0.5 {
            10.0 * t
        } else if t < 1.0 {
            5.0 - 2.0 * (t - 0.5)
        } else {
            4.0
        }
    };
    for (name, pitch) in [
        ("answered, then steady", &answered as &dyn Fn(f64) -> f64),
        ("steady throughout", &|_| 4.0),
    ] {
        let r = a_plane_at_its_limit(pitch);
        let at_limit = r.rows[r.rows.len() - 150..]
            .iter()
            .filter(|row| row.stern.abs() >= 0.95_f64.to_radians())
            .count();
        assert_eq!(
            at_limit, 150,
            "{name}: premise: the plane at its limit for 3 s"
        );
        assert_eq!(r.core.state(), State::Engaged, "{name}: {:?}", r.texts());
    }
    // The same, then the pitch turning against the plane at 1°/s: latched.
    let against = |t: f64| {
        if t < 1.0 {
            answered(t)
        } else {
            4.0 + (t - 1.0)
        }
    };
    let r = a_plane_at_its_limit(against);
    assert_eq!(r.core.state(), State::Failsafe(Failsafe::FinResponse));
}

#[test]
fn a_stern_plane_that_does_not_answer_latches_neutral_with_the_propeller_stopped() {
    // The plane at its limit nose-down, the pitch rising on at 0.7°/s all the same.
    let mut r = a_plane_at_its_limit(|t| 0.7 * t);
    assert_eq!(r.core.state(), State::Failsafe(Failsafe::FinResponse));
    let latched = r
        .rows
        .iter()
        .position(|row| row.state == State::Failsafe(Failsafe::FinResponse))
        .unwrap();
    let pushing = r.rows[..latched]
        .iter()
        .rev()
        .take_while(|row| row.stern.abs() >= 0.95_f64.to_radians())
        .count();
    assert!(
        (95..=105).contains(&pushing),
        "latched after {pushing} ticks at the limit (DH_FS_FIN_S 2 s = 100)"
    );
    assert!(
        r.texts().iter().any(|t| t.contains("DH_FS_FIN_S")
            && t.contains("propeller stopped")
            && t.contains("% of its moment missing")),
        "{:?}",
        r.texts()
    );
    // Neutral on every channel it drives, and it stays so (latched) whatever the pitch does.
    r.steps(100, 10.0, 0.0);
    let cmds = servos(&r.take_sent());
    assert!(!cmds.is_empty());
    let last: std::collections::BTreeMap<u8, u16> = cmds.into_iter().collect();
    assert!(last.values().all(|&p| p == 1500), "{last:?}");
    assert_eq!(r.core.state(), State::Failsafe(Failsafe::FinResponse));
}

/// A rig beside a SITL at ×20, engaged at 10 m, after 1.5 s of wall time (the pace is
/// measured over 1 s windows).
fn engaged_at_x20() -> Rig {
    let mut r = Rig::new(&[]);
    r.wall_per_s = 0.05;
    r.heartbeat(false);
    r.steps(200, 0.0, 0.0);
    r.heartbeat(true);
    r.steps(1500, 10.0, 0.0);
    assert_eq!(r.core.state(), State::Engaged);
    r
}

/// The vehicle's clock falls from ×20 to ×0.5 (a SITL starved of its core): every sample
/// comes 40 ms of wall time after the last, more than DH_FS_TIMEOUT at the pace measured (25
/// ms), so each reads as the first after a stall. The hold does not stop ticking on them: the
/// "backlog" ends after DH_FS_TIMEOUT of wall time, the pace is measured on its samples, said,
/// and every tick runs from then on.
#[test]
fn a_vehicle_clock_that_slows_down_is_not_a_backlog_for_ever() {
    let mut r = engaged_at_x20();
    r.wall_per_s = 2.0;
    let before = r.rows.len();
    r.steps(50, 10.0, 0.0); // 2 s of wall time
    let first = r.rows.len() - before;
    let before = r.rows.len();
    r.steps(50, 10.0, 0.0);
    let then = r.rows.len() - before;
    assert!(first >= 30, "{first} of the first 50 ticks ran");
    assert_eq!(then, 50, "every tick once the pace is known");
    assert_eq!(r.core.state(), State::Engaged, "{:?}", r.texts());
    let said: Vec<String> = r
        .texts()
        .into_iter()
        .filter(|t| t.contains("vehicle clock slower"))
        .collect();
    assert_eq!(said.len(), 1, "{:?}", r.texts());
    assert!(!r.texts().iter().any(|t| t.contains("backlog")));
}

/// The daemon stopped for 205 ms of wall time at ×20 (4.1 s of vehicle time; a SIGSTOP, a
/// swapped-out process): the 205 samples buffered meanwhile arrive back to back. It does not
/// command on the old ones — only the last half second's (DH_FS_TIMEOUT) run a tick — and
/// says so once; at ×20 in steady flight nothing is skipped.
#[test]
fn after_a_stall_the_backlog_is_skipped_to_the_newest_samples() {
    let mut r = engaged_at_x20();
    let steady = r.rows.len();
    r.steps(100, 10.0, 0.0);
    assert_eq!(
        r.rows.len() - steady,
        100,
        "every tick runs in steady flight at ×20"
    );
    assert!(!r.texts().iter().any(|t| t.contains("backlog")));
    // The stall: wall time passes, nothing runs (no timer either); then the backlog.
    r.wall += 0.205;
    let before = r.rows.len();
    r.wall_per_s = 1e-5;
    r.steps(205, 10.0, 0.0);
    let ran = r.rows.len() - before;
    assert!(
        (20..=30).contains(&ran),
        "{ran} ticks ran on the 205 buffered samples"
    );
    r.wall_per_s = 0.05;
    r.steps(50, 10.0, 0.0);
    let said: Vec<String> = r
        .texts()
        .into_iter()
        .filter(|t| t.contains("backlog"))
        .collect();
    assert_eq!(said.len(), 1, "{said:?}");
    assert!(said[0].contains("skipped"), "{said:?}");
    // The same stall, the daemon itself preempted for 10 ms half-way through reading the
    // backlog (a loaded machine): it goes on skipping to the newest — to the samples of the
    // last DH_FS_TIMEOUT less the 0.2 s of vehicle time the preemption added (about 15).
    // Read as fresh after the preemption, the second half would make 105 ticks back to back. (After 1.5 s of wall
    // time again: the pace is measured over 1 s windows.)
    r.steps(1500, 10.0, 0.0);
    r.wall += 0.205;
    let before = r.rows.len();
    r.wall_per_s = 1e-5;
    r.steps(100, 10.0, 0.0);
    r.wall += 0.01;
    r.steps(105, 10.0, 0.0);
    let ran = r.rows.len() - before;
    assert!(
        (5..=25).contains(&ran),
        "{ran} ticks ran on the 205 buffered samples, read in two halves"
    );
    r.wall_per_s = 0.05;
    r.steps(50, 10.0, 0.0);
    let said = r.texts().iter().filter(|t| t.contains("backlog")).count();
    assert_eq!(said, 2, "each backlog said once");
    // The vehicle's clock paused instead (a SITL waiting for its physics): wall time
    // passes, then samples come at their usual spacing — at most the first is skipped.
    r.steps(200, 10.0, 0.0);
    r.wall += 0.205;
    let before = r.rows.len();
    r.steps(50, 10.0, 0.0);
    assert!(
        r.rows.len() - before >= 49,
        "{} of 50",
        r.rows.len() - before
    );
    // The socket overflowed instead: 4.8 s of samples lost, the first after them new. The
    // jump is a gap in the telemetry: the failsafe takes it.
    r.steps(300, 10.0, 0.0);
    assert_eq!(r.core.state(), State::Engaged);
    r.wall += 0.205;
    r.ms += 4_800;
    r.step(10.0, 0.0);
    assert_eq!(r.core.state(), State::Failsafe(Failsafe::Stale));
}

/// A vehicle with a nose-up moment of 2 N m that its model knows (DH_PHI_MASK: the cos θ cos φ
/// term alone, DH_TH0_CTCP 2), more than its stern plane carries at its 5° limit (F_s U² δ =
/// 1.27 N m at 1.54 m/s): flown by a pitch plant `m_q q̇ = M + F_s U² δs` with the plane at
/// the command in effect, or jammed at neutral. Engaged at 10 m, level; a DVL measures the
/// speed. Returns the rig after 6 s and the share of the moment missing it reported, if any.
fn flown_against_a_moment(jammed: bool) -> Rig {
    const U: f64 = 1.54;
    const M: f64 = 2.0;
    const MQ: f64 = 40.0;
    let mut r = Rig::new(&[
        ("DH_FS_FIN_S", 2.0),
        ("DH_FIN_MAX", 5.0),
        ("DH_PHI_MASK", 4096.0),
        ("DH_TH0_CTCP", M as f32),
        ("DH_MQ", MQ as f32),
    ]);
    let fs = f64::from(r.store.get(key::DH_FS));
    let dvl = |r: &mut Rig, theta: f64| {
        let ms = r.ms;
        r.msg(MavMessage::LOCAL_POSITION_NED(
            apm::LOCAL_POSITION_NED_DATA {
                time_boot_ms: ms,
                vx: (U * theta.cos()) as f32,
                vz: (-U * theta.sin()) as f32,
                z: 10.0,
                ..apm::LOCAL_POSITION_NED_DATA::DEFAULT
            },
        ));
    };
    r.boot();
    for _ in 0..100 {
        r.step(10.0, 0.0);
        dvl(&mut r, 0.0);
    }
    r.heartbeat(true);
    for _ in 0..100 {
        r.step(10.0, 0.0);
        dvl(&mut r, 0.0);
    }
    assert_eq!(r.core.state(), State::Engaged);
    let (mut theta, mut q) = (0.0_f64, 0.0_f64);
    for _ in 0..300 {
        let stern = match r.rows.last() {
            Some(row) if !jammed && row.state == State::Engaged => row.stern,
            _ => 0.0,
        };
        q += 0.02 * (M + fs * U * U * stern) / MQ;
        theta += 0.02 * q;
        r.step(10.0, theta);
        dvl(&mut r, theta);
    }
    r
}

/// The pitch turns against the plane at its limit for longer than DH_FS_FIN_S in both
/// flights; only the one whose plane gives none of the moment it is commanded latches (the
/// heavy vehicle's case: a plane that works, too weak for the trim — the propeller stopped
/// would sink it).
#[test]
fn a_plane_at_its_limit_against_a_moment_the_model_knows_is_no_jam_and_a_jammed_one_is() {
    let working = flown_against_a_moment(false);
    let pushing = working.rows[working.rows.len() - 200..]
        .iter()
        .filter(|row| row.stern.abs() >= 0.95 * 5f64.to_radians())
        .count();
    let turning = working.rows[working.rows.len() - 200..]
        .iter()
        .filter(|row| row.q > FIN_AGAINST)
        .count();
    assert_eq!(
        (pushing, turning),
        (200, 200),
        "premise: at the limit and turning against it for the last 4 s"
    );
    assert_eq!(
        working.core.state(),
        State::Engaged,
        "{:?}",
        working.texts()
    );
    let jammed = flown_against_a_moment(true);
    assert_eq!(jammed.core.state(), State::Failsafe(Failsafe::FinResponse));
    let said = jammed.texts().join(" ");
    let missing = depthhold_testkit::moment_missing(&said).unwrap_or_else(|| panic!("{said}"));
    assert!(
        (90.0..=110.0).contains(&missing),
        "{missing} % missing: {said}"
    );
}
