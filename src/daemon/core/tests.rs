//! The core driven by a scripted autopilot: messages in, commands out, no sockets. The depth
//! and pitch the script reports are whatever a test wants; closed-loop behaviour is tested
//! against the simulated vehicle (`sitl/tests/daemon_*.rs`).

use super::*;
use crate::control::altitude::AltitudeGoal;
use crate::estimate::PA_PER_M_FRESH;
use crate::link::messages::{self, DAEMON_COMPID};
use mavlink::dialects::ardupilotmega::{
    self as apm, MavAutopilot, MavFrame, MavModeFlag, MavResult, MavType, PositionTargetTypemask,
};

const SURFACE_HPA: f64 = 1013.25;

struct Rig {
    core: Core,
    store: ParamStore,
    out: Out,
    wall: f64,
    ms: u32,
    /// Wall seconds per vehicle second (1/speed-up).
    wall_per_s: f64,
    sent: Vec<Outgoing>,
    notices: Vec<Notice>,
    states: Vec<f32>,
    depth_cmds: Vec<f32>,
    ident_cmds: Vec<f32>,
    rows: Vec<TickRow>,
    next_timer: f64,
    /// The autopilot's armed flag in its 1 Hz HEARTBEAT (`None`: not heard yet).
    armed: Option<bool>,
    next_heartbeat_ms: u32,
    last_pitch: Option<f64>,
    /// The autopilot's BARO2_GND_PRESS (Pa) and BARO_SPEC_GRAV, answered when asked for as
    /// ArduSub does; `None`: an autopilot without them.
    baro: Option<(f32, f32)>,
    replies: Vec<MavMessage>,
    /// The autopilot's frame counter on this link (ArduPilot numbers them one by one).
    seq: u8,
    /// Every frame the scripted autopilot delivered, in order.
    delivered: Vec<(MavHeader, MavMessage)>,
}

fn ap() -> MavHeader {
    messages::header(1, 1)
}

impl Rig {
    fn new(set: &[(&str, f32)]) -> Self {
        let mut store = ParamStore::daemon();
        store.set("DH_ENABLE", 1.0).unwrap();
        store.set("DH_DEPTH", 10.0).unwrap();
        // The script's readings have no noise: they would stand still like a hung sensor's;
        // and its depth jumps as no vehicle's does, to be followed at the 10th sample.
        store.set("DH_FS_FROZEN", 0.0).unwrap();
        store.set("DH_EST_JUMP", 0.15).unwrap();
        // Nor does its pitch answer the fins (the stern-plane check has its own tests).
        store.set("DH_FS_FIN_S", 0.0).unwrap();
        for (n, v) in set {
            store.set(n, *v).unwrap();
        }
        let (core, _) = Core::new(store.clone(), DAEMON_COMPID).unwrap();
        let grav = store.get("DH_SPEC_GRAV");
        Self {
            core,
            store,
            out: Out::default(),
            wall: 0.0,
            ms: 1000,
            wall_per_s: 1.0,
            sent: Vec::new(),
            notices: Vec::new(),
            states: Vec::new(),
            depth_cmds: Vec::new(),
            ident_cmds: Vec::new(),
            rows: Vec::new(),
            next_timer: 0.0,
            armed: None,
            next_heartbeat_ms: 0,
            last_pitch: None,
            baro: Some(((SURFACE_HPA * 100.0) as f32, grav)),
            replies: Vec::new(),
            seq: 0,
            delivered: Vec::new(),
        }
    }

    /// What the scripted autopilot answers to a message the daemon sent.
    fn answer(&mut self, m: &MavMessage) {
        let (MavMessage::PARAM_REQUEST_READ(r), Some((ground, grav))) = (m, self.baro) else {
            return;
        };
        let name = messages::field_text(&r.param_id).into_owned();
        let value = match name.as_str() {
            "BARO2_GND_PRESS" => ground,
            "BARO_SPEC_GRAV" => grav,
            _ => return,
        };
        self.replies.push(param_value(&name, value));
    }

    fn collect(&mut self) {
        let sent = std::mem::take(&mut self.out.send);
        for o in &sent {
            self.answer(&o.msg);
        }
        self.sent.extend(sent);
        self.notices.append(&mut self.out.notices);
        self.rows.append(&mut self.out.rows);
        for c in self.out.params.drain(..) {
            // What the parameter task does.
            match c {
                ParamCmd::State(v) => {
                    self.store.set_internal("DH_STATE", v).unwrap();
                    self.states.push(v);
                }
                ParamCmd::Depth(d) => {
                    self.depth_cmds.push(d);
                    if self.store.set("DH_DEPTH", d).is_ok() {
                        self.core.queue_params(self.store.clone());
                    }
                }
                ParamCmd::Ident(v) => {
                    self.ident_cmds.push(v);
                    if self.store.set("DH_IDENT", v).is_ok() {
                        self.core.queue_params(self.store.clone());
                    }
                }
                ParamCmd::Sysid(_) => {}
            }
        }
        self.out.clear();
    }

    fn msg_from(&mut self, h: MavHeader, m: MavMessage) {
        self.core.on_message(self.wall, &h, &m, &mut self.out);
        if self.out.tick.is_some() {
            // What the control task does after a tick, before sending its batch.
            self.core.reports(self.wall, &mut self.out);
        }
        self.collect();
        for reply in std::mem::take(&mut self.replies) {
            self.msg(reply);
        }
    }

    fn msg(&mut self, m: MavMessage) {
        let mut h = ap();
        h.sequence = self.seq;
        self.seq = self.seq.wrapping_add(1);
        self.delivered.push((h, m.clone()));
        self.msg_from(h, m);
    }

    fn timers_until(&mut self, wall: f64) {
        while self.next_timer <= wall {
            self.core.on_timer(self.next_timer, &mut self.out);
            self.collect();
            self.next_timer += 0.01;
        }
        self.wall = wall;
    }

    fn heartbeat(&mut self, armed: bool) {
        self.armed = Some(armed);
        self.next_heartbeat_ms = self.ms + 1000;
        self.msg(messages::heartbeat(
            MavType::MAV_TYPE_SUBMARINE,
            MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
            if armed {
                MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED
            } else {
                MavModeFlag::empty()
            },
            19,
            MavState::MAV_STATE_STANDBY,
        ));
    }

    fn set_param(&mut self, name: &str, v: f32) {
        self.store.set(name, v).unwrap();
        self.core.queue_params(self.store.clone());
    }

    /// 20 ms of vehicle time: pressure for depth `z`, then ATTITUDE with `pitch` (closes a tick).
    fn step(&mut self, z: f64, pitch: f64) {
        self.ms += 20;
        let wall = self.wall + 0.02 * self.wall_per_s;
        self.timers_until(wall);
        if let Some(armed) = self.armed
            && self.ms >= self.next_heartbeat_ms
        {
            self.heartbeat(armed);
        }
        let sg = f64::from(self.store.get("DH_SPEC_GRAV"));
        self.msg(MavMessage::SCALED_PRESSURE2(apm::SCALED_PRESSURE2_DATA {
            time_boot_ms: self.ms,
            press_abs: (SURFACE_HPA + z * PA_PER_M_FRESH * sg / 100.0) as f32,
            press_diff: 0.0,
            temperature: 1500,
            ..apm::SCALED_PRESSURE2_DATA::DEFAULT
        }));
        // The pitch rate that goes with the pitch the script reports.
        let q = self.last_pitch.map_or(0.0, |p| (pitch - p) / 0.02);
        self.last_pitch = Some(pitch);
        self.msg(MavMessage::ATTITUDE(apm::ATTITUDE_DATA {
            time_boot_ms: self.ms,
            pitch: pitch as f32,
            pitchspeed: q as f32,
            ..apm::ATTITUDE_DATA::DEFAULT
        }));
    }

    fn steps(&mut self, n: usize, z: f64, pitch: f64) {
        for _ in 0..n {
            self.step(z, pitch);
        }
    }

    /// Wall time passes with no message at all.
    fn silence(&mut self, seconds: f64) {
        self.timers_until(self.wall + seconds);
    }

    /// Adopt, calibrate the surface while disarmed, answer the stream requests.
    fn boot(&mut self) {
        self.heartbeat(false);
        for _ in 0..3 {
            self.msg(messages::command_ack(
                MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
                MavResult::MAV_RESULT_ACCEPTED,
            ));
        }
        self.steps(30, 0.0, 0.0);
        assert!(self.core.pilot().estimator().surface_hpa().is_some());
    }

    fn take_sent(&mut self) -> Vec<Outgoing> {
        std::mem::take(&mut self.sent)
    }

    fn texts(&self) -> Vec<String> {
        self.notices.iter().map(|n| n.text.clone()).collect()
    }
}

fn param_value(name: &str, value: f32) -> MavMessage {
    MavMessage::PARAM_VALUE(apm::PARAM_VALUE_DATA {
        param_value: value,
        param_count: 1391,
        param_index: u16::MAX,
        param_id: messages::param_id(name).unwrap(),
        param_type: apm::MavParamType::MAV_PARAM_TYPE_REAL32,
    })
}

fn servos(sent: &[Outgoing]) -> Vec<(u8, u16)> {
    sent.iter()
        .filter_map(|o| match &o.msg {
            MavMessage::COMMAND_LONG(c) if c.command == MavCmd::MAV_CMD_DO_SET_SERVO => {
                assert_eq!((c.target_system, c.target_component), (1, 1));
                assert_eq!(o.header.component_id, DAEMON_COMPID);
                Some((c.param1 as u8, c.param2 as u16))
            }
            _ => None,
        })
        .collect()
}

fn statustexts(sent: &[Outgoing]) -> Vec<String> {
    sent.iter()
        .filter_map(|o| match &o.msg {
            MavMessage::STATUSTEXT(s) => Some(messages::field_text(&s.text).into_owned()),
            _ => None,
        })
        .collect()
}

fn last_pwm(sent: &[Outgoing], ch: u8) -> Option<u16> {
    servos(sent)
        .into_iter()
        .rev()
        .find(|(c, _)| *c == ch)
        .map(|(_, p)| p)
}

#[test]
fn adopts_the_autopilot_and_asks_for_telemetry_one_message_at_a_time() {
    let mut r = Rig::new(&[]);
    r.timers_until(0.0);
    let hb: Vec<_> = r
        .take_sent()
        .into_iter()
        .filter(|o| matches!(o.msg, MavMessage::HEARTBEAT(_)))
        .collect();
    assert_eq!(hb.len(), 1, "a heartbeat before any autopilot is heard");
    r.msg_from(
        messages::header(255, 190),
        messages::heartbeat(
            MavType::MAV_TYPE_GCS,
            MavAutopilot::MAV_AUTOPILOT_INVALID,
            MavModeFlag::empty(),
            0,
            MavState::MAV_STATE_ACTIVE,
        ),
    );
    assert!(r.take_sent().is_empty(), "a GCS is not adopted");
    r.heartbeat(false);
    assert_eq!(r.core.identity().sysid(), 1);
    let mut asked = Vec::new();
    for _ in 0..4 {
        let sent = r.take_sent();
        for o in &sent {
            if let MavMessage::COMMAND_LONG(c) = &o.msg {
                assert_eq!(c.command, MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL);
                asked.push((c.param1 as u32, c.param2));
            }
        }
        let commands = sent
            .iter()
            .filter(|o| matches!(o.msg, MavMessage::COMMAND_LONG(_)))
            .count();
        assert!(commands <= 1, "one request outstanding at a time");
        r.msg(messages::command_ack(
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
            MavResult::MAV_RESULT_ACCEPTED,
        ));
    }
    assert_eq!(asked, vec![(30, 20_000.0), (137, 20_000.0), (32, 20_000.0)]);
}

/// The SET_MESSAGE_INTERVALs in what was sent: (message id, interval µs).
fn intervals(sent: &[Outgoing]) -> Vec<(u32, f32)> {
    sent.iter()
        .filter_map(|o| match &o.msg {
            MavMessage::COMMAND_LONG(c) if c.command == MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => {
                Some((c.param1 as u32, c.param2))
            }
            _ => None,
        })
        .collect()
}

#[test]
fn dh_tlm_trim_stops_what_the_daemon_does_not_read_and_gives_it_back() {
    const SYS_STATUS: u32 = 1;
    const VIBRATION: u32 = 241;
    let dropped = |r: &mut Rig, h: MavHeader, id: u32| {
        r.core.on_dropped(r.wall, &h, id, false, &mut r.out);
        r.collect();
    };
    let ack = |r: &mut Rig| {
        r.msg(messages::command_ack(
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
            MavResult::MAV_RESULT_ACCEPTED,
        ));
    };
    // Off (the default): nothing is stopped.
    let mut r = Rig::new(&[]);
    r.boot();
    r.take_sent();
    dropped(&mut r, ap(), SYS_STATUS);
    assert!(intervals(&r.take_sent()).is_empty());

    let mut r = Rig::new(&[("DH_TLM_TRIM", 1.0)]);
    r.boot();
    r.take_sent();
    dropped(&mut r, ap(), SYS_STATUS);
    dropped(&mut r, ap(), SYS_STATUS);
    // Another sender's messages are not the autopilot's to stop.
    dropped(&mut r, messages::header(255, 190), VIBRATION);
    assert_eq!(intervals(&r.take_sent()), vec![(SYS_STATUS, -1.0)]);
    ack(&mut r);
    dropped(&mut r, ap(), VIBRATION);
    assert_eq!(intervals(&r.take_sent()), vec![(VIBRATION, -1.0)]);
    ack(&mut r);
    assert!(
        r.texts()
            .iter()
            .any(|t| t.contains("VIBRATION") && t.contains("stopped")),
        "{:?}",
        r.texts()
    );
    // The autopilot reboots: asked for its telemetry, and to stop the same again.
    r.heartbeat(false);
    r.silence(3.5);
    r.ms = 100;
    r.seq = 0;
    r.heartbeat(false);
    r.step(0.0, 0.0);
    let mut asked = intervals(&r.take_sent());
    for _ in 0..6 {
        ack(&mut r);
        asked.extend(intervals(&r.take_sent()));
    }
    assert_eq!(
        asked,
        vec![
            (30, 20_000.0),
            (137, 20_000.0),
            (32, 20_000.0),
            (SYS_STATUS, -1.0),
            (VIBRATION, -1.0)
        ]
    );
    // With signing on, an unsigned frame in the autopilot's name stops nothing; a signed one does.
    r.core.set_signing(true);
    dropped(&mut r, ap(), 30_000);
    assert!(
        intervals(&r.take_sent()).is_empty(),
        "unsigned, not the autopilot's"
    );
    r.core.on_dropped(r.wall, &ap(), 242, true, &mut r.out);
    r.collect();
    assert_eq!(intervals(&r.take_sent()), vec![(242, -1.0)]);
    r.core.set_signing(false);
    ack(&mut r);
    // Turned off: every stopped kind back at the autopilot's default rate.
    r.set_param("DH_TLM_TRIM", 0.0);
    r.step(0.0, 0.0);
    let mut asked = intervals(&r.take_sent());
    for _ in 0..2 {
        ack(&mut r);
        asked.extend(intervals(&r.take_sent()));
    }
    assert_eq!(asked, vec![(SYS_STATUS, 0.0), (VIBRATION, 0.0), (242, 0.0)]);
}

#[test]
fn heartbeat_at_one_hertz_reports_the_state() {
    let mut r = Rig::new(&[]);
    r.boot();
    r.heartbeat(true);
    r.steps(150, 5.0, 0.0);
    let status: Vec<MavState> = r
        .take_sent()
        .iter()
        .filter_map(|o| match &o.msg {
            MavMessage::HEARTBEAT(h) => {
                assert_eq!(h.mavtype, MavType::MAV_TYPE_ONBOARD_CONTROLLER);
                assert_eq!(h.autopilot, MavAutopilot::MAV_AUTOPILOT_INVALID);
                Some(h.system_status)
            }
            _ => None,
        })
        .collect();
    assert!(
        (3..=4).contains(&status.len()),
        "{} heartbeats in 3 s",
        status.len()
    );
    assert_eq!(*status.last().unwrap(), MavState::MAV_STATE_ACTIVE);
    r.silence(1.5);
    let last = r
        .take_sent()
        .iter()
        .rev()
        .find_map(|o| match &o.msg {
            MavMessage::HEARTBEAT(h) => Some(h.system_status),
            _ => None,
        })
        .unwrap();
    assert_eq!(
        last,
        MavState::MAV_STATE_CRITICAL,
        "stale telemetry is a failsafe"
    );
}

#[test]
fn idle_sends_no_commands_and_engaging_drives_every_tick() {
    let mut r = Rig::new(&[("DH_ENABLE", 0.0), ("DH_DEPTH", 5.0)]);
    r.boot();
    r.heartbeat(true);
    r.steps(100, 5.0, 0.0);
    assert!(
        servos(&r.take_sent()).is_empty(),
        "DH_ENABLE = 0: no commands at all"
    );
    assert_eq!(r.core.state(), State::Idle);
    r.set_param("DH_ENABLE", 1.0);
    r.step(5.0, 0.0);
    assert_eq!(r.core.state(), State::Engaged);
    assert!(r.texts().iter().any(|t| t.starts_with("ENGAGED")));
    assert!(
        statustexts(&r.sent)
            .iter()
            .any(|t| t.starts_with("DH: ENGAGED"))
    );
    assert_eq!(r.states.last(), Some(&1.0));
    r.take_sent();
    // Holding 5 m, the vehicle pitching a little: the stern plane works both ways.
    r.rows.clear();
    for k in 0..100 {
        let phase = f64::from(k) * 0.05;
        r.step(5.0 + 0.02 * phase.sin(), 0.01 * phase.cos());
    }
    let sent = r.take_sent();
    let stern: Vec<u16> = servos(&sent)
        .iter()
        .filter(|(c, _)| *c == 9)
        .map(|(_, p)| *p)
        .collect();
    // Every tick whose stern PWM changed sent it.
    let changes = r
        .rows
        .windows(2)
        .filter(|w| w[0].pwm[0] != w[1].pwm[0])
        .count();
    assert!(changes > 20, "{changes} changes");
    assert!(
        stern.len() >= changes,
        "{} commands for {changes} changes",
        stern.len()
    );
    assert!(
        stern.len() <= changes + 3,
        "and little more: {}",
        stern.len()
    );
    assert!(stern.iter().any(|&p| p > 1500) && stern.iter().any(|&p| p < 1500));
    let prop = last_pwm(&sent, 11).unwrap();
    assert!(prop > 1500, "propeller on: {prop}");
    assert!(sent.iter().filter(|o| o.from_tick).count() >= stern.len());
}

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
fn disarming_sends_neutral_a_few_times_then_nothing() {
    let mut r = Rig::new(&[]);
    r.boot();
    r.heartbeat(true);
    r.steps(100, 5.0, 0.0);
    r.take_sent();
    r.heartbeat(false);
    r.steps(100, 5.0, 0.0);
    let cmds = servos(&r.take_sent());
    assert_eq!(r.core.state(), State::Idle);
    assert_eq!(cmds.len(), 3 * usize::from(NEUTRAL_REPEATS));
    assert!(cmds.iter().all(|(_, p)| *p == 1500));
    r.steps(100, 5.0, 0.0);
    assert!(servos(&r.take_sent()).is_empty());
}

#[test]
fn a_reboot_restarts_the_estimator_and_keeps_the_adaptation() {
    let mut r = Rig::new(&[]);
    r.boot();
    r.heartbeat(true);
    for k in 0..300 {
        r.step(5.0 + 0.002 * f64::from(k), 0.02);
    }
    let theta = *r.core.pilot().depth_controller().theta_hat();
    r.take_sent();
    // The autopilot reboots: silent while it boots, then its clock and counter restart.
    r.silence(3.5);
    r.ms = 100;
    r.seq = 0;
    r.step(5.6, 0.0);
    assert!(r.texts().iter().any(|t| t.contains("rebooted")));
    assert_eq!(r.core.state(), State::Failsafe(Failsafe::Stale));
    assert_eq!(*r.core.pilot().depth_controller().theta_hat(), theta);
    let asked = r
        .take_sent()
        .iter()
        .filter(|o| matches!(&o.msg, MavMessage::COMMAND_LONG(c) if c.command == MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL))
        .count();
    assert_eq!(
        asked, 1,
        "the rebooted autopilot is asked for telemetry again"
    );
    r.steps(60, 5.6, 0.0);
    assert_eq!(r.core.state(), State::Engaged);
}

#[test]
fn set_points_become_dh_depth_and_too_deep_is_refused() {
    let mut r = Rig::new(&[("DH_DEPTH_MAX", 30.0)]);
    r.boot();
    let local = |z: f32, tc: u8| {
        MavMessage::SET_POSITION_TARGET_LOCAL_NED(apm::SET_POSITION_TARGET_LOCAL_NED_DATA {
            z,
            target_system: 1,
            target_component: tc,
            coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
            type_mask: PositionTargetTypemask::empty(),
            ..apm::SET_POSITION_TARGET_LOCAL_NED_DATA::DEFAULT
        })
    };
    r.msg_from(messages::header(255, 190), local(20.0, DAEMON_COMPID));
    assert_eq!(r.depth_cmds, vec![20.0]);
    r.step(0.0, 0.0);
    assert_eq!(
        r.core.params().get("DH_DEPTH"),
        20.0,
        "applied at the next tick"
    );
    r.msg_from(messages::header(255, 190), local(40.0, DAEMON_COMPID));
    assert_eq!(r.depth_cmds, vec![20.0]);
    assert!(statustexts(&r.sent).iter().any(|t| t.contains("refused")));
    r.msg_from(messages::header(255, 190), local(15.0, 1));
    assert_eq!(r.depth_cmds, vec![20.0], "aimed at the autopilot, not us");
}

#[test]
fn only_the_gcs_and_the_vehicle_may_change_the_hold() {
    let mut r = Rig::new(&[]);
    r.boot();
    let global = |depth: f32| {
        MavMessage::SET_POSITION_TARGET_GLOBAL_INT(apm::SET_POSITION_TARGET_GLOBAL_INT_DATA {
            alt: -depth,
            target_system: 1,
            target_component: DAEMON_COMPID,
            coordinate_frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
            type_mask: PositionTargetTypemask::empty(),
            ..apm::SET_POSITION_TARGET_GLOBAL_INT_DATA::DEFAULT
        })
    };
    let command = MavMessage::COMMAND_LONG(apm::COMMAND_LONG_DATA {
        target_system: 1,
        target_component: DAEMON_COMPID,
        command: MavCmd::MAV_CMD_DO_REPOSITION,
        ..apm::COMMAND_LONG_DATA::DEFAULT
    });
    let acks = |sent: &[Outgoing]| -> Vec<(MavResult, u8)> {
        sent.iter()
            .filter_map(|o| match &o.msg {
                MavMessage::COMMAND_ACK(a) => Some((a.result, a.target_system)),
                _ => None,
            })
            .collect()
    };
    // A stranger (sysid 42): nothing changes, told once.
    for _ in 0..3 {
        r.msg_from(messages::header(42, 190), global(40.0));
    }
    r.msg_from(messages::header(42, 190), command.clone());
    assert!(r.depth_cmds.is_empty(), "{:?}", r.depth_cmds);
    let told: Vec<String> = statustexts(&r.sent)
        .into_iter()
        .filter(|t| t.contains("42/190"))
        .collect();
    assert_eq!(told.len(), 1, "told once: {told:?}");
    assert_eq!(acks(&r.sent), vec![(MavResult::MAV_RESULT_DENIED, 42)]);
    assert_eq!(r.core.refused_changes(), 4);
    r.take_sent();
    // The ground station and the vehicle's own components may.
    r.msg_from(messages::header(255, 190), global(12.0));
    r.msg(global(14.0));
    r.msg_from(messages::header(255, 190), command);
    assert_eq!(r.depth_cmds, vec![12.0, 14.0]);
    assert_eq!(
        acks(&r.sent),
        vec![(MavResult::MAV_RESULT_UNSUPPORTED, 255)]
    );
    // DH_SYSID_ENFORCE 0 (from the ground station) opens it, as ArduSub ships.
    r.store.set("DH_SYSID_ENFORCE", 0.0).unwrap();
    r.core.queue_params(r.store.clone());
    r.step(0.0, 0.0);
    r.msg_from(messages::header(42, 190), global(16.0));
    assert_eq!(r.depth_cmds, vec![12.0, 14.0, 16.0]);
}

#[test]
fn a_second_source_posing_as_the_autopilot_is_never_fused() {
    let mut r = Rig::new(&[]);
    r.boot();
    r.heartbeat(true);
    r.steps(250, 10.0, 0.0);
    assert_eq!(r.core.state(), State::Engaged);
    let glitches = r.rows.last().unwrap().glitches;
    let sg = f64::from(r.store.get("DH_SPEC_GRAV"));
    let mut guess = 7u8;
    for k in 0..500u32 {
        r.step(10.0, 0.0);
        // Same sysid/compid, 3 m shallower, its own counter and its own clock (booted 30 s
        // after the autopilot): what arrives through a router from another program.
        let mut h = ap();
        guess = guess.wrapping_mul(73).wrapping_add(41);
        h.sequence = guess;
        let fake = MavMessage::SCALED_PRESSURE2(apm::SCALED_PRESSURE2_DATA {
            time_boot_ms: r.ms.saturating_sub(30_000) + k % 3,
            press_abs: (SURFACE_HPA + 7.0 * PA_PER_M_FRESH * sg / 100.0) as f32,
            temperature: 1500,
            ..apm::SCALED_PRESSURE2_DATA::DEFAULT
        });
        r.msg_from(h, fake);
    }
    assert_eq!(r.core.impostor_frames(), 500);
    let z = r.rows.last().unwrap().z;
    assert!((z - 10.0).abs() < 0.01, "depth {z}");
    assert_eq!(
        r.rows.last().unwrap().glitches,
        glitches,
        "none reached the estimator"
    );
    let told: Vec<String> = r
        .texts()
        .into_iter()
        .filter(|t| t.contains("second source"))
        .collect();
    assert_eq!(told.len(), 1, "{told:?}");
    assert_eq!(r.core.state(), State::Engaged);
}

#[test]
fn with_signing_only_signed_telemetry_and_changes_count() {
    let mut r = Rig::new(&[]);
    r.core.set_signing(true);
    // Unsigned: the autopilot is not even adopted, and it is said.
    r.heartbeat(false);
    r.steps(10, 0.0, 0.0);
    assert!(r.core.identity().autopilot().is_none());
    assert!(
        r.texts()
            .iter()
            .any(|t| t.contains("unsigned frame(s) of the autopilot"))
    );
    // DH_SIGN_TLM 1: the same frames are used.
    r.set_param("DH_SIGN_TLM", 1.0);
    r.core.on_timer(r.wall + 0.03, &mut r.out);
    r.collect();
    r.boot();
    assert!(r.core.identity().autopilot().is_some());
    // A change still needs a signature, even from the ground station.
    let set = MavMessage::SET_POSITION_TARGET_LOCAL_NED(apm::SET_POSITION_TARGET_LOCAL_NED_DATA {
        z: 20.0,
        target_system: 1,
        target_component: DAEMON_COMPID,
        coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
        type_mask: PositionTargetTypemask::empty(),
        ..apm::SET_POSITION_TARGET_LOCAL_NED_DATA::DEFAULT
    });
    let gcs = messages::header(255, 190);
    r.core
        .on_signed_message(r.wall, &gcs, &set, false, &mut r.out);
    r.collect();
    assert!(r.depth_cmds.is_empty());
    r.core
        .on_signed_message(r.wall, &gcs, &set, true, &mut r.out);
    r.collect();
    assert_eq!(r.depth_cmds, vec![20.0]);
}

#[test]
fn a_refused_channel_is_reported_and_dropped() {
    // Keep-alive at every tick, so each tick sends all three channels.
    let mut r = Rig::new(&[("DH_SRV_KEEP_HZ", 50.0)]);
    r.boot();
    r.heartbeat(true);
    for _ in 0..20 {
        r.step(5.0, 0.0);
        let n = servos(&r.sent).len();
        r.take_sent();
        // The rudder (second command of a tick) is refused.
        for k in 0..n {
            let result = if k == 1 && n == 3 {
                MavResult::MAV_RESULT_FAILED
            } else {
                MavResult::MAV_RESULT_ACCEPTED
            };
            r.msg(messages::command_ack(MavCmd::MAV_CMD_DO_SET_SERVO, result));
        }
    }
    assert!(
        r.core
            .outputs()
            .is_refused(super::super::outputs::Role::Rudder)
    );
    // A refusal addressed to another requester (a GCS's own DO_SET_SERVO) is not ours.
    r.step(5.0, 0.0);
    let before = r.core.outputs().in_flight();
    assert!(before > 0);
    r.msg(MavMessage::COMMAND_ACK(apm::COMMAND_ACK_DATA {
        command: MavCmd::MAV_CMD_DO_SET_SERVO,
        result: MavResult::MAV_RESULT_FAILED,
        target_system: 255,
        target_component: 190,
        ..apm::COMMAND_ACK_DATA::DEFAULT
    }));
    assert_eq!(r.core.outputs().in_flight(), before);
    assert!(
        r.texts().iter().any(|t| t.contains("servo 10")),
        "{:?}",
        r.texts()
    );
    r.take_sent();
    r.steps(100, 5.0, 0.0);
    assert!(servos(&r.sent).iter().all(|(c, _)| *c != 10));
}

#[test]
fn named_values_at_ten_hertz_of_wall_time() {
    let mut r = Rig::new(&[]);
    r.boot();
    r.heartbeat(true);
    r.take_sent();
    r.steps(100, 5.0, 0.0);
    let names: Vec<String> = r
        .sent
        .iter()
        .filter_map(|o| match &o.msg {
            MavMessage::NAMED_VALUE_FLOAT(n) => Some(messages::field_text(&n.name).into_owned()),
            _ => None,
        })
        .collect();
    let zd = names.iter().filter(|n| *n == "DH_ZD").count();
    assert!((19..=21).contains(&zd), "{zd} DH_ZD in 2 s");
    for n in ["DH_ZERR", "DH_DS", "DH_THD", "DH_STATE"] {
        assert!(names.iter().any(|m| m == n), "{n}");
    }
}

#[test]
fn while_ticks_run_the_reports_go_with_them_and_the_timer_sleeps() {
    let mut r = Rig::new(&[]);
    r.boot();
    r.heartbeat(true);
    r.steps(100, 5.0, 0.0);
    // After each tick the timer's next duty is never the next report (they go with the
    // ticks): it is the HEARTBEAT, a time-out, ...
    for _ in 0..50 {
        r.step(5.0, 0.0);
        let next = r.core.next_timer(r.wall);
        assert!(
            next != r.core.next_nv || next == r.core.next_heartbeat,
            "the timer wakes for a report {:.3} s after a tick",
            next - r.wall
        );
    }
    // Without ticks the timer sends them (DH_STATE in failsafe, for the ground station).
    r.take_sent();
    r.silence(2.0);
    let states = r
        .sent
        .iter()
        .filter(|o| {
            matches!(&o.msg, MavMessage::NAMED_VALUE_FLOAT(n)
                if messages::field_text(&n.name) == "DH_STATE")
        })
        .count();
    assert!(
        states >= 10,
        "{states} DH_STATE reports in 2 s without ticks"
    );
}

#[test]
fn a_slow_stream_is_reported() {
    let mut r = Rig::new(&[]);
    r.boot();
    r.notices.clear();
    // ATTITUDE at 10 Hz only.
    for k in 0..70 {
        if k % 10 == 0 {
            r.heartbeat(false);
        }
        r.ms += 100;
        r.timers_until(r.wall + 0.1);
        let ms = r.ms;
        r.msg(MavMessage::ATTITUDE(apm::ATTITUDE_DATA {
            time_boot_ms: ms,
            ..apm::ATTITUDE_DATA::DEFAULT
        }));
    }
    let said = r
        .texts()
        .iter()
        .find_map(|t| {
            t.strip_prefix("ATTITUDE arrives at ")
                .and_then(|rest| rest.split(' ').next())
                .and_then(|hz| hz.parse::<f64>().ok())
        })
        .expect("a warning about ATTITUDE");
    assert!(said < 25.0, "{said} Hz");
}

#[test]
fn calibration_waits_for_a_disarmed_vehicle() {
    // An autopilot without BAROn_GND_PRESS: the daemon calibrates on its own, at the
    // surface only.
    let mut r = Rig::new(&[]);
    r.baro = None;
    r.heartbeat(true);
    r.steps(250, 3.0, 0.0);
    assert!(r.core.pilot().estimator().surface_hpa().is_none());
    assert!(
        r.texts()
            .iter()
            .any(|t| t.contains("did not tell its BARO2_GND_PRESS"))
    );
    assert!(r.texts().iter().any(|t| t.contains("DH_SURF_PRESS")));
    assert_eq!(
        r.core.state(),
        State::Failsafe(Failsafe::Stale),
        "armed without depth"
    );
    // With DH_SURF_PRESS set, depth is known at once.
    let mut r = Rig::new(&[("DH_SURF_PRESS", SURFACE_HPA as f32)]);
    r.heartbeat(true);
    r.steps(5, 3.0, 0.0);
    // Armed before any telemetry came: a failsafe, left after DH_FS_RECOVER of good data.
    assert_eq!(r.core.state(), State::Failsafe(Failsafe::Stale));
    r.steps(50, 3.0, 0.0);
    assert_eq!(r.core.state(), State::Engaged);
    let z = r.rows.last().unwrap().z;
    assert!((z - 3.0).abs() < 0.01, "z = {z}");
}

#[test]
fn the_autopilots_zero_holds_a_vehicle_armed_before_any_calibration() {
    // ArduSub calibrated at boot, 10 cm lower than the surface pressure the script starts
    // from, in water of specific gravity 1.024 (not DH_SPEC_GRAV's 1.0307); it is armed
    // before the daemon has seen one pressure sample.
    let mut r = Rig::new(&[]);
    let lower_pa = SURFACE_HPA * 100.0 + 0.1 * PA_PER_M_FRESH * 1.024;
    r.baro = Some((lower_pa as f32, 1.024));
    r.heartbeat(true);
    r.steps(100, 3.0, 0.0);
    assert_eq!(r.core.state(), State::Engaged);
    let texts = r.texts();
    assert!(
        texts
            .iter()
            .any(|t| t.contains("calibrated: 1023.29 hPa by the autopilot (BARO2_GND_PRESS)")),
        "{texts:?}"
    );
    assert!(
        texts
            .iter()
            .any(|t| t.contains("BARO_SPEC_GRAV 1.024 is used")),
        "{texts:?}"
    );
    assert_eq!(
        texts.iter().filter(|t| t.contains("calibrated")).count(),
        1,
        "{texts:?}"
    );
    // The script's pressure is for 3 m at DH_SPEC_GRAV from 1013.25 hPa: in the autopilot's
    // terms that is 3 * 1.0307 / 1.024 - 0.1 m.
    let expect = 3.0 * 1.0307 / 1.024 - 0.1;
    let z = r.rows.last().unwrap().z;
    assert!((z - expect).abs() < 0.005, "z = {z}, expected {expect}");
    // The autopilot re-zeroes 5 cm higher: the depth follows within a second of vehicle time,
    // without a glitch.
    let higher_pa = lower_pa - 0.05 * PA_PER_M_FRESH * 1.024;
    r.baro = Some((higher_pa as f32, 1.024));
    r.steps(60, 3.0, 0.0);
    let z = r.rows.last().unwrap().z;
    assert!((z - (expect + 0.05)).abs() < 0.005, "z = {z}");
    assert_eq!(r.rows.last().unwrap().glitches, 0);
    assert!(r.texts().iter().any(|t| t.contains("re-zeroed")));
}

#[test]
fn shutdown_neutralises_only_what_was_commanded() {
    let mut r = Rig::new(&[]);
    r.boot();
    let mut out = Out::default();
    assert!(!r.core.shutdown(r.wall, &mut out), "nothing commanded yet");
    r.heartbeat(true);
    r.steps(50, 5.0, 0.0);
    assert!(r.core.shutdown(r.wall, &mut out));
    let cmds = servos(&out.send);
    assert_eq!(cmds, vec![(9, 1500), (10, 1500), (11, 1500)]);
}

#[test]
fn a_gain_change_is_applied_at_the_next_tick() {
    let mut r = Rig::new(&[]);
    r.boot();
    r.heartbeat(true);
    r.steps(100, 5.0, 0.02);
    let before = r.rows.last().unwrap().stern;
    let k3 = r.core.params().get("DH_K3");
    r.set_param("DH_K3", 80.0);
    assert_eq!(r.core.params().get("DH_K3"), k3, "queued, not yet applied");
    r.step(5.0, 0.02);
    assert_eq!(r.core.params().get("DH_K3"), 80.0);
    let after = r.rows.last().unwrap().stern;
    assert!(after.is_finite() && before.is_finite());
    assert_eq!(r.core.state(), State::Engaged);
}

#[test]
fn duplicated_and_reordered_datagrams_change_nothing() {
    // The same hold twice: once clean, once with every datagram of a step delivered twice
    // and, every 7th step, the step before delivered again after it (overtaken on the way).
    let fly = |dirty: bool| {
        let mut r = Rig::new(&[]);
        r.boot();
        r.heartbeat(true);
        let mut previous = Vec::new();
        for k in 0..400 {
            let z = 5.0 + 0.3 * (0.05 * f64::from(k)).sin();
            let pitch = 0.02 * (0.03 * f64::from(k)).cos();
            let from = r.delivered.len();
            r.step(z, pitch);
            if !dirty {
                continue;
            }
            let frames = r.delivered[from..].to_vec();
            for (h, m) in &frames {
                r.msg_from(*h, m.clone());
            }
            if k % 7 == 3 {
                for (h, m) in std::mem::take(&mut previous) {
                    r.msg_from(h, m);
                }
            }
            previous = frames;
        }
        r
    };
    let clean = fly(false);
    let dirty = fly(true);
    assert_eq!(clean.core.dropped_samples(), 0);
    // Most are dropped by their sequence number (provenance); a run of overtaken frames in
    // sequence among themselves gets through it, and their streams' clocks drop them.
    assert!(dirty.core.dropped_samples() > 0);
    assert!(!dirty.texts().iter().any(|t| t.contains("rebooted")));
    assert_eq!(dirty.core.state(), State::Engaged);
    assert!(
        dirty.rows.windows(2).all(|w| w[1].t > w[0].t),
        "a tick ran backwards"
    );
    // (NaN before engagement: compared bit for bit.)
    let commands = |r: &Rig| -> Vec<(u64, u64)> {
        r.rows
            .iter()
            .map(|x| (x.t.to_bits(), x.stern.to_bits()))
            .collect()
    };
    assert_eq!(
        commands(&clean),
        commands(&dirty),
        "a repeated sample changed a command"
    );
    assert_eq!(
        clean.core.pilot().depth_controller().theta_hat(),
        dirty.core.pilot().depth_controller().theta_hat()
    );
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
/// The law asks for level pitch: a pitch off level puts the plane at its limit.
fn a_plane_at_its_limit(pitch_deg: impl Fn(f64) -> f64) -> Rig {
    let mut r = Rig::new(&[("DH_FS_FIN_S", 2.0), ("DH_FIN_MAX", 1.0)]);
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
        r.texts()
            .iter()
            .any(|t| t.contains("DH_FS_FIN_S") && t.contains("propeller stopped")),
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

/// The TIMESYNC requests the daemon sent: (ts1, target system, target component).
fn timesync_requests(sent: &[Outgoing]) -> Vec<(i64, u8, u8)> {
    sent.iter()
        .filter_map(|o| match &o.msg {
            MavMessage::TIMESYNC(t) if t.tc1 == 0 => {
                Some((t.ts1, t.target_system, t.target_component))
            }
            _ => None,
        })
        .collect()
}

#[test]
fn a_measured_loop_delay_is_asked_with_timesync_and_predicted_over() {
    let mut r = Rig::new(&[]);
    r.boot();
    r.heartbeat(true);
    r.steps(50, 10.0, 0.0);
    assert!(
        timesync_requests(&r.take_sent()).is_empty(),
        "DH_LAG_S 0: no TIMESYNC"
    );

    r.set_param("DH_LAG_S", -1.0);
    let mut request = None;
    for _ in 0..50 {
        r.step(10.0, 0.0);
        if let Some(&q) = timesync_requests(&r.take_sent()).first() {
            request = Some((q, r.ms));
            break;
        }
    }
    let ((ts1, sys, comp), sample_ms) = request.expect("a TIMESYNC request with the commands");
    assert_eq!((sys, comp), (1, 1), "addressed to the autopilot");
    let reply = |tc1_ms: u32, ts1| {
        MavMessage::TIMESYNC(apm::TIMESYNC_DATA {
            tc1: i64::from(tc1_ms) * 1_000_000,
            ts1,
            target_system: 1,
            target_component: DAEMON_COMPID,
        })
    };
    // Another system's answer, or one to another request, is not ours.
    r.msg_from(messages::header(7, 1), reply(sample_ms + 180, ts1));
    r.msg(reply(sample_ms + 180, ts1 + 1));
    assert_eq!(r.core.pilot().lead(), 0.0);
    // The autopilot read it 180 ms after the sample its tick ran on.
    r.msg(reply(sample_ms + 180, ts1));
    assert!(
        (r.core.pilot().lead() - 0.18).abs() < 1e-9,
        "{}",
        r.core.pilot().lead()
    );
    assert!(
        r.texts().iter().any(|t| t.contains("loop delay 180 ms")),
        "{:?}",
        r.texts()
    );
    // Still holding with the predictor on.
    r.steps(50, 10.0, 0.0);
    assert_eq!(r.core.state(), State::Engaged);
    // A fixed DH_LAG_S wins over the measurement.
    r.set_param("DH_LAG_S", 0.05);
    r.step(10.0, 0.0);
    assert!((r.core.pilot().lead() - 0.05).abs() < 1e-6);
}

#[test]
fn the_identification_manoeuvre_is_refused_shallow_and_aborted_by_a_failsafe() {
    // At 2 m (DH_IDENT_BAND 3 would reach the surface): refused, the reason said, DH_IDENT
    // back to 0, nothing else changes.
    let mut r = Rig::new(&[("DH_FS_FIN_S", 0.0)]);
    r.boot();
    r.heartbeat(true);
    r.steps(100, 2.0, 0.0);
    assert_eq!(r.core.state(), State::Engaged);
    r.set_param("DH_IDENT", 1.0);
    r.steps(5, 2.0, 0.0);
    assert!(
        r.texts()
            .iter()
            .any(|t| t.contains("identification refused") && t.contains("needs at least 3.50 m")),
        "{:?}",
        r.texts()
    );
    assert_eq!(r.ident_cmds, vec![0.0]);
    assert!(r.rows.iter().all(|row| row.ident == 0));
    assert_eq!(r.core.state(), State::Engaged);

    // At 10 m it flies: the stern relay takes the plane (a full DH_IDENT_DS about trim) and
    // the rows say phase 1; stale telemetry latches the failsafe, which aborts it.
    let mut r = Rig::new(&[("DH_FS_FIN_S", 0.0), ("DH_FIN_MAX", 20.0)]);
    r.boot();
    r.heartbeat(true);
    r.steps(200, 10.0, 0.0);
    assert_eq!(r.core.state(), State::Engaged);
    r.set_param("DH_IDENT", 1.0);
    r.steps(50, 10.0, 0.0);
    assert!(
        r.texts()
            .iter()
            .any(|t| t.contains("identification: stern"))
    );
    let flying: Vec<_> = r.rows.iter().filter(|row| row.ident == 1).collect();
    assert!(flying.len() > 40, "{} rows in phase 1", flying.len());
    // The pitch stays level in this script, so the relay keeps driving nose up: F_s < 0,
    // so the stern plane is 10° below its trim.
    let last = flying.last().unwrap();
    assert!(
        last.stern < -9f64.to_radians(),
        "stern {}",
        last.stern.to_degrees()
    );
    assert!(r.ident_cmds.is_empty());
    r.silence(1.0);
    assert_eq!(r.core.state(), State::Failsafe(Failsafe::Stale));
    assert!(
        r.texts()
            .iter()
            .any(|t| t.contains("identification aborted")),
        "{:?}",
        r.texts()
    );
    assert_eq!(r.ident_cmds, vec![0.0]);
    assert!(!r.core.pilot().is_identifying());
}

#[test]
fn a_daemon_started_with_dh_ident_one_sets_it_back_to_zero_and_flies_nothing() {
    // The parameter file of a daemon stopped mid-manoeuvre.
    let mut r = Rig::new(&[("DH_IDENT", 1.0), ("DH_FS_FIN_S", 0.0)]);
    r.boot();
    r.heartbeat(true);
    r.steps(200, 10.0, 0.0);
    assert_eq!(r.ident_cmds, vec![0.0]);
    assert!(
        r.texts()
            .iter()
            .any(|t| t.contains("DH_IDENT was 1 at start")),
        "{:?}",
        r.texts()
    );
    assert!(r.rows.iter().all(|row| row.ident == 0));
    // Set again, it flies.
    r.set_param("DH_IDENT", 1.0);
    r.steps(10, 10.0, 0.0);
    assert!(r.rows.iter().rev().take(5).all(|row| row.ident == 1));
}

/// A downward DISTANCE_SENSOR reading (m) at the script's present time, as ArduSub sends it.
fn range(r: &mut Rig, m: f64) {
    r.msg(MavMessage::DISTANCE_SENSOR(apm::DISTANCE_SENSOR_DATA {
        time_boot_ms: r.ms,
        min_distance: 20,
        max_distance: 3000,
        current_distance: (m * 100.0).round().clamp(0.0, 3000.0) as u16,
        orientation: apm::MavSensorOrientation::MAV_SENSOR_ROTATION_PITCH_270,
        ..apm::DISTANCE_SENSOR_DATA::DEFAULT
    }));
}

/// The goal of a row is `kind` at `depth` (to a centimetre).
fn goal_is(row: &TickRow, kind: fn(f64) -> AltitudeGoal, depth: f64) -> bool {
    match (row.altitude, kind(0.0)) {
        (Some(AltitudeGoal::Track { depth: d }), AltitudeGoal::Track { .. })
        | (Some(AltitudeGoal::PullUp { depth: d }), AltitudeGoal::PullUp { .. }) => {
            (d - depth).abs() < 0.01
        }
        _ => false,
    }
}

fn track(depth: f64) -> AltitudeGoal {
    AltitudeGoal::Track { depth }
}

fn pull_up(depth: f64) -> AltitudeGoal {
    AltitudeGoal::PullUp { depth }
}

/// Whether DISTANCE_SENSOR (132) was asked for at the sensor's 10 Hz since the last look.
fn asked_for_ranges(r: &mut Rig) -> bool {
    r.take_sent().iter().any(|o| {
        matches!(&o.msg, MavMessage::COMMAND_LONG(c)
            if c.command == MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL
                && c.param1 == 132.0 && c.param2 == 100_000.0)
    })
}

/// `n` ticks at depth `z`, level, a range every fifth (10 Hz) from `range_m` (`None`: none).
fn steps_ranged(r: &mut Rig, n: usize, z: f64, range_m: Option<f64>) {
    for k in 0..n {
        r.step(z, 0.0);
        if let (0, Some(m)) = (k % 5, range_m) {
            range(r, m);
        }
    }
}

/// Depth hold with DH_ALT_FLOOR 1: DISTANCE_SENSOR is asked for as in altitude hold, and a
/// seafloor 2 m under the vehicle asked for 15 m stops the reference 1.5 m over it, told once.
#[test]
fn depth_holds_floor_asks_for_ranges_and_tells_the_ground_station_once() {
    let mut r = Rig::new(&[
        ("DH_DEPTH", 15.0),
        ("DH_ALT_FLOOR", 1.0),
        ("DH_ALT_MIN", 1.5),
        ("DH_FS_TRACK", 0.0),
        ("DH_SPD_GATE", 0.0),
    ]);
    r.boot();
    r.steps(100, 10.0, 0.0);
    assert!(asked_for_ranges(&mut r), "DISTANCE_SENSOR at 10 Hz");
    r.heartbeat(true);
    steps_ranged(&mut r, 1500, 10.0, Some(2.0));
    assert_eq!(r.core.state(), State::Engaged);
    let told: Vec<String> = r
        .texts()
        .into_iter()
        .filter(|t| t.contains("DH_ALT_FLOOR"))
        .collect();
    assert_eq!(told.len(), 1, "{told:?}");
    assert!(
        told[0].contains("10.5 m") && told[0].contains("15.0 m"),
        "{told:?}"
    );
}

#[test]
fn altitude_hold_chases_the_seafloor_ignores_a_run_of_long_readings_and_fails_safe_without_range() {
    let mut r = Rig::new(&[
        ("DH_MODE", 1.0),
        ("DH_ALT", 5.0),
        ("DH_ALT_MIN", 1.5),
        ("DH_FS_TRACK", 0.0),
        ("DH_ALT_TAU", 0.5),
        // The script's vehicle does not speed up: no speed gate.
        ("DH_SPD_GATE", 0.0),
    ]);
    r.boot();
    // Disarmed at 10 m until the depth has settled there, then the sonar streaming.
    r.steps(100, 10.0, 0.0);
    steps_ranged(&mut r, 50, 10.0, Some(10.0));
    r.msg(messages::command_ack(
        MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
        MavResult::MAV_RESULT_ACCEPTED,
    ));
    // DISTANCE_SENSOR is asked for at the sensor's 10 Hz, not the control rate.
    assert!(asked_for_ranges(&mut r), "DISTANCE_SENSOR at 10 Hz");
    r.heartbeat(true);
    // 10 m deep over a seafloor at 20 m: the reference heads for 15 m.
    steps_ranged(&mut r, 100, 10.0, Some(10.0));
    assert_eq!(r.core.state(), State::Engaged);
    let last = *r.rows.last().unwrap();
    assert!(goal_is(&last, track, 15.0), "{:?}", last.altitude);
    assert!((last.seafloor - 20.0).abs() < 0.01, "{}", last.seafloor);
    assert!(
        last.z_d > 10.0 && last.z_d_dot > 0.0,
        "{} {}",
        last.z_d,
        last.z_d_dot
    );
    // Two seconds of readings 15 m long (a multipath run, shorter than DH_ALT_CONFIRM): the
    // seafloor estimate does not move and the goal stays.
    steps_ranged(&mut r, 100, 10.0, Some(25.0));
    let last = *r.rows.last().unwrap();
    assert!(goal_is(&last, track, 15.0), "{:?}", last.altitude);
    // Below DH_ALT_MIN (two readings at 1 m): pull up to 1.5 m over that bottom.
    steps_ranged(&mut r, 10, 10.0, Some(1.0));
    let last = *r.rows.last().unwrap();
    assert!(goal_is(&last, pull_up, 9.5), "{:?}", last.altitude);
    // The range stops: the hold keeps its last goal for DH_FS_TIMEOUT, then fails safe,
    // fins neutral, saying why.
    steps_ranged(&mut r, 40, 10.0, None);
    assert_eq!(r.core.state(), State::Failsafe(Failsafe::RangeLost));
    assert!(
        r.texts()
            .iter()
            .any(|t| t.contains("FAILSAFE: no range for 0.5 s")),
        "{:?}",
        r.texts()
    );
    // Until then it kept a goal (the last readings' own); the failsafe's rows say lost.
    let pulled = r
        .rows
        .iter()
        .rposition(|row| goal_is(row, pull_up, 9.5))
        .unwrap();
    let failsafe = pulled
        + r.rows[pulled..]
            .iter()
            .position(|row| row.state == State::Failsafe(Failsafe::RangeLost))
            .unwrap();
    assert!(
        r.rows[failsafe - 20..failsafe].iter().all(
            |row| row.state == State::Engaged && row.altitude.and_then(|g| g.depth()).is_some()
        )
    );
    assert_eq!(r.rows[failsafe].altitude, Some(AltitudeGoal::Lost));
    // Ranges again: it recovers after DH_FS_RECOVER, restarting at the measured depth.
    steps_ranged(&mut r, 200, 10.0, Some(10.0));
    assert_eq!(r.core.state(), State::Engaged);
    let back = r
        .rows
        .iter()
        .rev()
        .take_while(|row| row.state == State::Engaged)
        .last()
        .copied()
        .unwrap();
    assert!((back.z_d - 10.0).abs() < 0.01, "restarts at {}", back.z_d);
}

#[test]
fn rearming_in_altitude_mode_starts_at_the_present_depth_with_a_fresh_range() {
    let mut r = Rig::new(&[("DH_MODE", 1.0), ("DH_FS_TRACK", 0.0)]);
    r.boot();
    r.steps(100, 10.0, 0.0);
    r.heartbeat(true);
    steps_ranged(&mut r, 100, 10.0, Some(10.0));
    assert_eq!(r.core.state(), State::Engaged);
    // Disarmed for a minute while the vehicle drifts up to 4 m with no range; re-armed there
    // over a bottom now 6 m below it: the hold starts at 4 m and chases 5 m, not the 15 m of
    // the seafloor it saw before.
    r.heartbeat(false);
    steps_ranged(&mut r, 3000, 4.0, None);
    assert_eq!(r.core.state(), State::Idle);
    // The sonar sees the bottom again before the arming, as it streams while disarmed.
    steps_ranged(&mut r, 10, 4.0, Some(6.0));
    r.heartbeat(true);
    steps_ranged(&mut r, 50, 4.0, Some(6.0));
    let rows: Vec<_> = r.rows.iter().rev().take(45).collect();
    assert!(rows.iter().all(|row| row.state == State::Engaged));
    assert!(
        rows.iter().all(|row| row.z_d < 4.3),
        "{:?}",
        rows.iter().map(|row| row.z_d).collect::<Vec<_>>()
    );
    assert!(goal_is(rows[0], track, 5.0), "{:?}", rows[0].altitude);
}

/// DH_U0 set alone to 0.9 m/s in flight: taken (Lemma 1's limits follow it), and the operator
/// is told once that the reference now dives slower than DH_DZ_MAX, with the numbers, and the
/// rate in force comes as DH_DZEFF; back at 1.54 m/s, told that DH_DZ_MAX is in force again.
#[test]
fn a_slower_speed_lowers_the_dive_rate_in_force_and_says_so_once() {
    let mut r = Rig::new(&[]);
    r.boot();
    r.heartbeat(true);
    r.steps(50, 5.0, 0.0);
    r.take_sent();
    let dzeff = |sent: &[Outgoing]| -> Vec<f32> {
        sent.iter()
            .filter_map(|o| match &o.msg {
                MavMessage::NAMED_VALUE_FLOAT(v) if field_text(&v.name) == "DH_DZEFF" => {
                    Some(v.value)
                }
                _ => None,
            })
            .collect()
    };
    r.set_param("DH_U0", 0.9);
    r.steps(5, 5.0, 0.0);
    r.set_param("DH_K1", 0.5); // another change: nothing more said
    r.steps(5, 5.0, 0.0);
    let sent = r.take_sent();
    let said: Vec<String> = r
        .texts()
        .into_iter()
        .filter(|t| t.contains("reference dives"))
        .collect();
    assert_eq!(said.len(), 1, "{said:?}");
    assert!(
        said[0].contains("at 0.9 m/s")
            && said[0].contains("0.218")
            && said[0].contains("DH_DZ_MAX 0.5"),
        "{said:?}"
    );
    assert_eq!(dzeff(&sent).len(), 1);
    assert!(
        (dzeff(&sent)[0] - 0.218).abs() < 0.001,
        "{:?}",
        dzeff(&sent)
    );
    assert_eq!(r.core.state(), State::Engaged);
    r.set_param("DH_U0", 1.54);
    r.steps(5, 5.0, 0.0);
    let sent = r.take_sent();
    assert!(
        r.texts()
            .iter()
            .any(|t| t.contains("at DH_DZ_MAX 0.5 m/s again"))
    );
    assert_eq!(dzeff(&sent), vec![0.5]);
}

/// Started with DH_U0 0.9 in its parameter file, the daemon says at its first tick that the
/// reference dives slower than DH_DZ_MAX, once.
#[test]
fn a_slow_speed_in_the_parameter_file_is_said_at_the_first_tick() {
    let mut r = Rig::new(&[("DH_U0", 0.9)]);
    r.boot();
    r.heartbeat(true);
    r.steps(50, 5.0, 0.0);
    let said: Vec<String> = r
        .texts()
        .into_iter()
        .filter(|t| t.contains("reference dives at most"))
        .collect();
    assert_eq!(said.len(), 1, "{said:?}");
    assert!(
        said[0].contains("at 0.9 m/s") && said[0].contains("0.218"),
        "{said:?}"
    );
}

/// On a serial line (`--connect serial:…:BAUD`) the traffic is fitted to the baud and said:
/// at 57 600 the default traffic fits as asked, LOCAL_POSITION_NED at 10 Hz and what the
/// daemon does not read stopped (DH_TLM_TRIM −1 is on for a serial port, a link of its own);
/// signed at 57 600 it does not, and the telemetry is asked at the rate that fits, told with
/// what to set. On a network link nothing changes.
#[test]
fn a_serial_line_gets_the_traffic_that_fits_and_is_told_so() {
    const SYS_STATUS: u32 = 1;
    let rig = |baud: Option<u32>, signed: bool| {
        // The scripted autopilot does not sign: its telemetry taken all the same.
        let mut r = Rig::new(&[("DH_OUT_MODE", 2.0), ("DH_SIGN_TLM", 1.0)]);
        r.core.set_line(baud);
        r.core.set_signing(signed);
        r.boot();
        let mut asked = intervals(&r.take_sent());
        for _ in 0..4 {
            r.msg(messages::command_ack(
                MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
                MavResult::MAV_RESULT_ACCEPTED,
            ));
            asked.extend(intervals(&r.take_sent()));
        }
        (r, asked)
    };
    let (mut r, asked) = rig(Some(57_600), false);
    assert_eq!(
        asked,
        vec![(30, 20_000.0), (137, 20_000.0), (32, 100_000.0)]
    );
    let said = r.texts().join(" | ");
    assert!(
        said.contains("serial 57600 baud carries 5760 B/s each way"),
        "{said}"
    );
    assert!(!said.contains("once fitted"), "{said}");
    r.core
        .on_dropped(r.wall, &ap(), SYS_STATUS, false, &mut r.out);
    r.collect();
    assert_eq!(
        intervals(&r.take_sent()),
        vec![(SYS_STATUS, -1.0)],
        "trimmed"
    );

    let (r, asked) = rig(Some(57_600), true);
    let said = r.texts().join(" | ");
    let hz = 1e6 / f64::from(asked[0].1);
    assert!((30.0..50.0).contains(&hz), "{asked:?}");
    assert_eq!(asked[1].1, asked[0].1, "the depth at the same rate");
    assert!(
        said.contains("once fitted") && said.contains("not DH_RATE_HZ 50"),
        "{said}"
    );

    let (mut r, asked) = rig(None, false);
    assert_eq!(asked, vec![(30, 20_000.0), (137, 20_000.0), (32, 20_000.0)]);
    assert!(!r.texts().join(" ").contains("baud"));
    r.core
        .on_dropped(r.wall, &ap(), SYS_STATUS, false, &mut r.out);
    r.collect();
    assert!(intervals(&r.take_sent()).is_empty(), "not trimmed on UDP");
}

/// The autopilot reboots at 10 m and, as ArduSub does, calibrates its depth sensor where it
/// is: its BARO2_GND_PRESS is now the pressure at 10 m. The daemon keeps the zero it had
/// (its depth stays 10 m, not 0), says so once, and does not let ArduSub's own depth
/// (GLOBAL_POSITION_INT, now 10 m shallower) pull it along.
#[test]
fn an_autopilot_that_zeroes_underwater_after_a_reboot_does_not_move_the_depth() {
    let mut r = Rig::new(&[]);
    r.baro = Some(((SURFACE_HPA * 100.0) as f32, 1.0307));
    r.heartbeat(true);
    r.steps(150, 10.0, 0.0);
    let z = r.rows.last().unwrap().z;
    assert!((z - 10.0).abs() < 0.01, "z = {z}");
    // The reboot: silence, the clock and counter start again, and its zero is 10 m down.
    r.silence(3.5);
    r.ms = 100;
    r.seq = 0;
    let deep_pa = SURFACE_HPA * 100.0 + 10.0 * PA_PER_M_FRESH * 1.0307;
    r.baro = Some((deep_pa as f32, 1.0307));
    r.heartbeat(false);
    for i in 0..200 {
        r.step(10.0, 0.0);
        if i % 10 == 0 {
            // ArduSub's own depth from its new zero: about 0 m.
            let gpi = MavMessage::GLOBAL_POSITION_INT(
                mavlink::dialects::ardupilotmega::GLOBAL_POSITION_INT_DATA {
                    time_boot_ms: r.ms,
                    relative_alt: 0,
                    alt: 0,
                    ..Default::default()
                },
            );
            r.msg(gpi);
        }
    }
    let z = r.rows.last().unwrap().z;
    assert!(
        (z - 10.0).abs() < 0.02,
        "the depth followed the moved zero: z = {z}"
    );
    let texts = r.texts();
    let said: Vec<_> = texts
        .iter()
        .filter(|t| t.contains("zeroed its depth 10.0 m down"))
        .collect();
    assert_eq!(said.len(), 1, "{texts:?}");
    // ArduSub tells a new BARO_SPEC_GRAV (its ground pressure unchanged): the kept zero goes
    // with the new specific gravity, not the refused one.
    r.baro = Some((deep_pa as f32, 1.024));
    r.steps(100, 10.0, 0.0);
    let expect = 10.0 * 1.0307 / 1.024;
    let z = r.rows.last().unwrap().z;
    assert!((z - expect).abs() < 0.02, "z = {z}, expected {expect}");
    // Rising a little, ArduSub re-zeroes a little shallower (still 9.9 m down): kept, and
    // nothing said again.
    let shallower_pa = deep_pa - 0.1 * PA_PER_M_FRESH * 1.0307;
    r.baro = Some((shallower_pa as f32, 1.024));
    r.steps(100, 10.0, 0.0);
    let z = r.rows.last().unwrap().z;
    assert!((z - expect).abs() < 0.02, "z = {z}, expected {expect}");
    let again = r
        .texts()
        .iter()
        .filter(|t| t.contains("zeroed its depth"))
        .count();
    assert_eq!(again, 1, "said once, not at every re-zero");
    r.baro = Some((deep_pa as f32, 1.0307));
    r.steps(60, 10.0, 0.0);
    // Back at the surface the autopilot re-zeroes a few centimetres off: that is followed.
    let near_pa = SURFACE_HPA * 100.0 - 0.03 * PA_PER_M_FRESH * 1.0307;
    r.baro = Some((near_pa as f32, 1.0307));
    r.steps(60, 10.0, 0.0);
    let z = r.rows.last().unwrap().z;
    assert!((z - 10.03).abs() < 0.01, "z = {z}");
}

/// The daemon stopped for 205 ms of wall time at ×20 (4.1 s of vehicle time; a SIGSTOP, a
/// swapped-out process): the 205 samples buffered meanwhile arrive back to back. It does not
/// command on the old ones — only the last half second's (DH_FS_TIMEOUT) run a tick — and
/// says so once; at ×20 in steady flight nothing is skipped.
#[test]
fn after_a_stall_the_backlog_is_skipped_to_the_newest_samples() {
    let mut r = Rig::new(&[]);
    r.wall_per_s = 0.05;
    r.heartbeat(false);
    r.steps(200, 0.0, 0.0);
    r.heartbeat(true);
    // 1.5 s of wall time: the pace (×20) is measured over 1 s windows.
    r.steps(1500, 10.0, 0.0);
    assert_eq!(r.core.state(), State::Engaged);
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
