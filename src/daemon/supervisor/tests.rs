//! The supervisor's state machine: engagement, failsafes, latches and recovery, each transition
//! driven by the inputs a tick would see.

use super::*;

fn limits() -> Limits {
    Limits {
        depth_max: 50.0,
        pitch_max: 60f64.to_radians(),
        recover: 1.0,
        track: 2.0,
        track_s: 5.0,
        fin_s: 2.0,
    }
}

fn good() -> Inputs {
    Inputs {
        armed: true,
        enabled: true,
        fresh: true,
        finite: true,
        depth: 10.0,
        pitch: 0.05,
        depth_error: 0.0,
        fin_push: 0.0,
        pitch_rate: 0.0,
        pitch_model: None,
        range_lost: false,
    }
}

#[test]
fn arming_and_enabling_engages_at_once() {
    let mut s = Supervisor::new(limits());
    let off = Inputs {
        armed: false,
        ..good()
    };
    let st = s.step(Some(0.0), &off);
    assert_eq!(
        (st.state, st.output, st.transition),
        (State::Idle, Output::Off, None)
    );
    let st = s.step(Some(0.02), &good());
    assert_eq!(st.state, State::Engaged);
    assert!(st.engage);
    assert_eq!(st.output, Output::Control);
    let tr = st.transition.unwrap();
    assert_eq!(
        (tr.from, tr.to, tr.cause),
        (State::Idle, State::Engaged, Cause::Engage)
    );
    let st = s.step(Some(0.04), &good());
    assert!(!st.engage && st.transition.is_none());
}

#[test]
fn disabled_means_idle_even_when_armed() {
    let mut s = Supervisor::new(limits());
    let st = s.step(
        Some(0.0),
        &Inputs {
            enabled: false,
            ..good()
        },
    );
    assert_eq!(st.state, State::Idle);
    assert_eq!(st.output, Output::Off);
}

#[test]
fn stale_telemetry_goes_neutral_and_recovers_after_a_second_of_fresh_data() {
    let mut s = Supervisor::new(limits());
    s.step(Some(0.0), &good());
    let stale = Inputs {
        fresh: false,
        ..good()
    };
    // The watchdog (no vehicle time) can leave ENGAGED.
    let st = s.step(None, &stale);
    assert_eq!(st.state, State::Failsafe(Failsafe::Stale));
    assert_eq!(st.output, Output::Neutral);
    assert!(
        !st.transition.unwrap().neutralise(),
        "neutral, but not IDLE"
    );
    // Fresh again: 1 s of it is needed, in vehicle time.
    for k in 0..50 {
        let st = s.step(Some(10.0 + k as f64 * 0.02), &good());
        assert_eq!(st.state, State::Failsafe(Failsafe::Stale), "k = {k}");
    }
    // A stale blip restarts the count.
    s.step(Some(11.0), &stale);
    let st = s.step(Some(11.02), &good());
    assert_eq!(st.state, State::Failsafe(Failsafe::Stale));
    let st = s.step(Some(12.0), &good());
    assert_eq!(st.state, State::Failsafe(Failsafe::Stale), "0.98 s only");
    let st = s.step(Some(12.02), &good());
    assert_eq!(st.state, State::Engaged);
    assert!(st.engage);
    assert_eq!(st.transition.unwrap().cause, Cause::Recovered);
}

#[test]
fn the_watchdog_never_starts_a_recovery() {
    let mut s = Supervisor::new(limits());
    s.step(
        None,
        &Inputs {
            fresh: false,
            ..good()
        },
    );
    for _ in 0..10 {
        let st = s.step(None, &good());
        assert_eq!(st.state, State::Failsafe(Failsafe::Stale));
    }
}

#[test]
fn armed_and_enabled_without_telemetry_is_a_failsafe() {
    let mut s = Supervisor::new(limits());
    let st = s.step(
        None,
        &Inputs {
            fresh: false,
            ..good()
        },
    );
    assert_eq!(st.state, State::Failsafe(Failsafe::Stale));
    assert_eq!(st.output, Output::Neutral);
}

#[test]
fn a_non_finite_estimate_is_neutral_and_recovers() {
    let mut s = Supervisor::new(limits());
    s.step(Some(0.0), &good());
    let st = s.step(
        Some(0.02),
        &Inputs {
            finite: false,
            ..good()
        },
    );
    assert_eq!(st.state, State::Failsafe(Failsafe::NonFinite));
    assert_eq!(st.output, Output::Neutral);
    // A NaN depth counts as non-finite even if the flag says otherwise.
    let st = s.step(
        Some(0.04),
        &Inputs {
            depth: f64::NAN,
            ..good()
        },
    );
    assert_eq!(st.state, State::Failsafe(Failsafe::NonFinite));
    s.step(Some(1.0), &good());
    let st = s.step(Some(2.0), &good());
    assert_eq!(st.state, State::Engaged);
}

#[test]
fn a_non_finite_command_is_a_failsafe() {
    let mut s = Supervisor::new(limits());
    s.step(Some(0.0), &good());
    let st = s.command_fault();
    assert_eq!(st.state, State::Failsafe(Failsafe::NonFinite));
    assert_eq!(st.output, Output::Neutral);
    assert!(st.transition.is_some());
}

#[test]
fn depth_limit_latches_until_enable_is_toggled() {
    let mut s = Supervisor::new(limits());
    s.step(Some(0.0), &good());
    let deep = Inputs {
        depth: 50.5,
        ..good()
    };
    let st = s.step(Some(0.02), &deep);
    assert_eq!(st.state, State::Failsafe(Failsafe::DepthLimit));
    assert_eq!(st.output, Output::Surface);
    assert_eq!(s.latch(), Some(Failsafe::DepthLimit));
    // Back above the limit for a long time: still latched, still surfacing.
    for k in 0..200 {
        let st = s.step(Some(1.0 + k as f64 * 0.1), &good());
        assert_eq!(st.output, Output::Surface);
    }
    // Stale telemetry does not unlatch either.
    let st = s.step(
        None,
        &Inputs {
            fresh: false,
            ..good()
        },
    );
    assert_eq!(st.state, State::Failsafe(Failsafe::DepthLimit));
    // Disarm: IDLE, neutral once; re-arm: straight back to the latch.
    let st = s.step(
        Some(30.0),
        &Inputs {
            armed: false,
            ..good()
        },
    );
    assert_eq!(st.state, State::Idle);
    assert!(st.transition.unwrap().neutralise());
    let st = s.step(Some(31.0), &good());
    assert_eq!(st.state, State::Failsafe(Failsafe::DepthLimit));
    assert!(!st.engage);
    // Toggle DH_ENABLE: 0 clears, 1 engages.
    let st = s.step(
        Some(32.0),
        &Inputs {
            enabled: false,
            ..good()
        },
    );
    assert_eq!(st.state, State::Idle);
    assert!(st.transition.unwrap().neutralise());
    assert_eq!(s.latch(), None);
    let st = s.step(Some(32.02), &good());
    assert_eq!(st.state, State::Engaged);
    assert!(st.engage);
}

#[test]
fn pitch_limit_latches_both_ways() {
    for pitch in [61f64.to_radians(), -61f64.to_radians()] {
        let mut s = Supervisor::new(limits());
        s.step(Some(0.0), &good());
        let st = s.step(Some(0.02), &Inputs { pitch, ..good() });
        assert_eq!(st.state, State::Failsafe(Failsafe::PitchLimit));
        assert_eq!(st.output, Output::Surface);
        let st = s.step(Some(5.0), &good());
        assert_eq!(st.state, State::Failsafe(Failsafe::PitchLimit));
    }
}

#[test]
fn engaging_deeper_than_the_limit_latches_at_once() {
    let mut s = Supervisor::new(limits());
    let st = s.step(
        Some(0.0),
        &Inputs {
            depth: 80.0,
            ..good()
        },
    );
    assert_eq!(st.state, State::Failsafe(Failsafe::DepthLimit));
    assert!(!st.engage);
}

#[test]
fn a_stale_failsafe_can_latch_when_data_returns_beyond_a_limit() {
    let mut s = Supervisor::new(limits());
    s.step(Some(0.0), &good());
    s.step(
        None,
        &Inputs {
            fresh: false,
            ..good()
        },
    );
    let st = s.step(
        Some(3.0),
        &Inputs {
            depth: 60.0,
            ..good()
        },
    );
    assert_eq!(st.state, State::Failsafe(Failsafe::DepthLimit));
}

#[test]
fn every_state_change_is_one_transition() {
    let mut s = Supervisor::new(limits());
    let seq = [
        good(),
        Inputs {
            fresh: false,
            ..good()
        },
        Inputs {
            armed: false,
            ..good()
        },
        good(),
        Inputs {
            enabled: false,
            ..good()
        },
    ];
    let mut transitions = 0;
    let mut prev = s.state();
    for (k, i) in seq.iter().enumerate() {
        let st = s.step(Some(k as f64), i);
        if st.state != prev {
            transitions += 1;
            assert!(st.transition.is_some());
        } else {
            assert!(st.transition.is_none());
        }
        prev = st.state;
    }
    assert_eq!(transitions, 5);
    assert_eq!(State::Failsafe(Failsafe::Stale).param_value(), 2.0);
}

#[test]
fn a_hold_off_its_reference_too_long_latches_tracking() {
    let mut s = Supervisor::new(limits());
    s.step(Some(0.0), &good());
    let off = |e: f64| Inputs {
        depth_error: e,
        ..good()
    };
    // Off by 2.5 m for 4.9 s, back for a tick: the timer restarts.
    for k in 0..=49 {
        assert_eq!(
            s.step(Some(1.0 + 0.1 * f64::from(k)), &off(-2.5)).state,
            State::Engaged
        );
    }
    s.step(Some(6.0), &off(0.5));
    for k in 0..50 {
        assert_eq!(
            s.step(Some(6.1 + 0.1 * f64::from(k)), &off(2.5)).state,
            State::Engaged
        );
    }
    let step = s.step(Some(11.2), &off(2.5));
    assert_eq!(step.state, State::Failsafe(Failsafe::Tracking));
    assert_eq!(step.output, Output::Surface);
    // Latched: back on track changes nothing until DH_ENABLE is toggled.
    assert_eq!(
        s.step(Some(12.0), &good()).state,
        State::Failsafe(Failsafe::Tracking)
    );
    s.step(
        Some(12.1),
        &Inputs {
            enabled: false,
            ..good()
        },
    );
    assert_eq!(s.step(Some(12.2), &good()).state, State::Engaged);
    // NaN (no controlling tick) never counts; 0 turns the check off.
    let mut quiet = Supervisor::new(Limits {
        track: 0.0,
        ..limits()
    });
    quiet.step(Some(0.0), &good());
    assert_eq!(quiet.step(Some(100.0), &off(50.0)).state, State::Engaged);
    assert_eq!(s.step(Some(200.0), &off(f64::NAN)).state, State::Engaged);
}

#[test]
fn a_stern_plane_at_its_limit_that_does_not_turn_the_pitch_latches_fin_response() {
    let deg = std::f64::consts::PI / 180.0;
    let pushing = |side: f64, q_deg: f64| Inputs {
        fin_push: side,
        pitch_rate: q_deg * deg,
        ..good()
    };
    let mut s = Supervisor::new(limits());
    s.step(Some(0.0), &good());
    // A healthy plane: at its limit nose-up while the nose still falls, then the pitch
    // turns its way within the span — never a failsafe, however often.
    for round in 0..5 {
        let t0 = 1.0 + 3.0 * f64::from(round);
        for k in 0..15 {
            let q = -3.0 + 0.4 * f64::from(k);
            let st = s.step(Some(t0 + 0.1 * f64::from(k)), &pushing(1.0, q));
            assert_eq!(st.state, State::Engaged, "round {round}, q {q}");
        }
    }
    // Switching sides restarts the span.
    for k in 0..15 {
        s.step(Some(20.0 + 0.1 * f64::from(k)), &pushing(1.0, 0.0));
    }
    for k in 0..15 {
        let st = s.step(Some(21.5 + 0.1 * f64::from(k)), &pushing(-1.0, 0.0));
        assert_eq!(st.state, State::Engaged);
    }
    // At its limit with the pitch steady (a trim beyond the travel): no jam, however long.
    for k in 0..50 {
        let st = s.step(Some(23.0 + 0.08 * f64::from(k)), &pushing(1.0, 0.2));
        assert_eq!(st.state, State::Engaged);
    }
    s.step(Some(27.0), &good());
    // Jammed: at its limit nose-down for 2 s while the pitch rate stays nose-up.
    let mut latched = None;
    for k in 0..30 {
        let t = 30.0 + 0.1 * f64::from(k);
        if s.step(Some(t), &pushing(-1.0, 1.0)).state != State::Engaged {
            latched = Some(t - 30.0);
            break;
        }
    }
    let after = latched.expect("latched");
    assert!((after - 2.0).abs() < 0.15, "{after}");
    assert_eq!(
        s.output(),
        Output::Neutral,
        "the propeller stopped, fins neutral"
    );
    assert_eq!(
        s.step(Some(40.0), &good()).state,
        State::Failsafe(Failsafe::FinResponse),
        "latched"
    );
    // Off with 0; the watchdog (no vehicle time) never judges it.
    let mut off = Supervisor::new(Limits {
        fin_s: 0.0,
        ..limits()
    });
    off.step(Some(0.0), &good());
    for k in 0..100 {
        let st = off.step(Some(0.1 * f64::from(k)), &pushing(1.0, -2.0));
        assert_eq!(st.state, State::Engaged);
        assert_eq!(off.step(None, &pushing(1.0, -2.0)).state, State::Engaged);
    }
}
