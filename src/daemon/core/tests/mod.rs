//! The core driven by a scripted autopilot: messages in, commands out, no sockets. The depth
//! and pitch the script reports are whatever a test wants; closed-loop behaviour is tested
//! against the simulated vehicle (`sitl/tests/daemon_*.rs`).

use super::*;
use crate::control::altitude::AltitudeGoal;
use crate::estimate::PA_PER_M_FRESH;
use crate::link::messages::{self, DAEMON_COMPID};
use crate::params::key;
use mavlink::dialects::ardupilotmega::{
    self as apm, MavAutopilot, MavFrame, MavModeFlag, MavResult, MavType, PositionTargetTypemask,
};

mod altitude;
mod authority;
mod engagement;
mod failsafe;
mod lag_and_ident;
mod link;
mod zero;

use depthhold_testkit::SURFACE_HPA;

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
        store.set(key::DH_ENABLE, 1.0).unwrap();
        store.set(key::DH_DEPTH, 10.0).unwrap();
        // The script's readings have no noise: they would stand still like a hung sensor's;
        // and its depth jumps as no vehicle's does, to be followed at the 10th sample.
        store.set(key::DH_FS_FROZEN, 0.0).unwrap();
        store.set(key::DH_EST_JUMP, 0.15).unwrap();
        // Nor does its pitch answer the fins (the stern-plane check has its own tests).
        store.set(key::DH_FS_FIN_S, 0.0).unwrap();
        for (n, v) in set {
            store.set(*n, *v).unwrap();
        }
        let (core, _) = Core::new(store.clone(), DAEMON_COMPID).unwrap();
        let grav = store.get(key::DH_SPEC_GRAV);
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
                    if self.store.set(key::DH_DEPTH, d).is_ok() {
                        self.core.queue_params(self.store.clone());
                    }
                }
                ParamCmd::Ident(v) => {
                    self.ident_cmds.push(v);
                    if self.store.set(key::DH_IDENT, v).is_ok() {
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
        self.msg(depthhold_testkit::ardusub_heartbeat(
            armed,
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
        let sg = f64::from(self.store.get(key::DH_SPEC_GRAV));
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
