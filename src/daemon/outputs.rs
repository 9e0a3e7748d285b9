//! The actuators as the autopilot sees them: stern plane, rudder and propeller commands turned
//! into PWM (per-channel trim, µs/rad scale and reverse for the fins; DH_PROP_PWM0 +
//! DH_PROP_US_N·T for the propeller), sent as MAV_CMD_DO_SET_SERVO (DH_OUT_MODE 0, only when
//! a PWM changed or at the keep-alive rate), one RC_CHANNELS_OVERRIDE (DH_OUT_MODE 1) or one
//! SET_ACTUATOR_CONTROL_TARGET for the autopilot's depthhold-watchdog.lua (DH_OUT_MODE 2) per
//! call.
//!
//! COMMAND_ACK tracking (DO_SET_SERVO): an ACK names the command but not the channel, so
//! ACKs are matched in order against the commands in flight, and commands older than a few
//! round-trip times are given up (a lost command or ACK cannot shift the matching for long).
//! A channel is declared refused — reported, and never commanded again — after
//! [`REFUSALS_TO_STOP`] refusals in a row matched to it, or at once when the autopilot says so
//! in its own words ("ServoRelayEvent: Channel N is already in use", ardusub-mavlink.md §2.1).
//!
//! SET_ACTUATOR_CONTROL_TARGET in depthhold's convention, which the script reads: group_mlx
//! [`SCRIPT_GROUP`] (outside the spec's 0–3, so no autopilot takes it for normalised controls),
//! controls[0..3] the stern, rudder and propeller PWM (µs), controls[3..6] their output numbers
//! (1-based; 0 = not driven), the rest NaN. One message per tick and no ACK; the script applies
//! each PWM as an override that lapses after its DHW_TIMEOUT.
//!
//! RC_CHANNELS_OVERRIDE is sent at every call (every control tick): the autopilot drops an
//! override RC_OVERRIDE_TIME after its last refresh *in its own time*, so a wall-clock
//! keep-alive would let it lapse on a sped-up SITL; one small message per tick is no flood.
//! It carries channels 1–18 (MAVLink 2 extensions); ArduPilot obeys 1–16 and
//! reads "leave unchanged" as UINT16_MAX on 1–8 and 0 on 9–16 (ardusub-mavlink.md §2.2); the
//! channel parameters stop at 16.
//!
//! Pure: wall time is passed in, messages are returned. Knows nothing of the laws or states.

use super::pilot::Commands;
use crate::link::messages::command_long;
use crate::params::ParamStore;
use mavlink::dialects::ardupilotmega::{self as apm, MavCmd, MavMessage, MavResult};
use std::collections::VecDeque;

/// Lowest and highest PWM ever sent (µs), whatever the mapping says.
pub const PWM_MIN: f64 = 800.0;
pub const PWM_MAX: f64 = 2200.0;
/// Consecutive refusals matched to one channel that stop it being commanded.
pub const REFUSALS_TO_STOP: u8 = 3;
/// Highest channel ArduPilot takes from RC_CHANNELS_OVERRIDE.
const RC_OVERRIDE_CHANNELS: u8 = 16;
/// Commands in flight kept for ACK matching at most.
const MAX_PENDING: usize = 64;
/// SET_ACTUATOR_CONTROL_TARGET.group_mlx of depthhold's PWM convention (DH_OUT_MODE 2).
pub const SCRIPT_GROUP: u8 = 200;

/// Which actuator.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    Stern,
    Rudder,
    Prop,
}

pub const ROLES: [Role; 3] = [Role::Stern, Role::Rudder, Role::Prop];

impl Role {
    pub fn index(self) -> usize {
        match self {
            Self::Stern => 0,
            Self::Rudder => 1,
            Self::Prop => 2,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::Stern => "stern plane",
            Self::Rudder => "rudder",
            Self::Prop => "propeller",
        }
    }
}

/// DH_OUT_MODE.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OutMode {
    /// 0: MAV_CMD_DO_SET_SERVO per channel.
    Servo,
    /// 1: RC_CHANNELS_OVERRIDE (accepted only from a GCS system id).
    RcOverride,
    /// 2: SET_ACTUATOR_CONTROL_TARGET for the autopilot's depthhold-watchdog.lua.
    Script,
}

impl OutMode {
    /// One message per call rather than per changed channel.
    fn per_tick(self) -> bool {
        matches!(self, Self::RcOverride | Self::Script)
    }
}

/// One fin's PWM mapping.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FinMap {
    pub trim: f64,
    /// µs per radian.
    pub scale: f64,
    pub reverse: bool,
}

impl FinMap {
    pub fn pwm(&self, angle: f64) -> u16 {
        let sign = if self.reverse { -1.0 } else { 1.0 };
        let angle = if angle.is_finite() { angle } else { 0.0 };
        clamp_pwm(self.trim + sign * self.scale * angle)
    }
}

/// Everything the outputs need from the parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OutputConfig {
    pub mode: OutMode,
    /// Output channel per role (1-based; 0 = not driven).
    pub channels: [u8; 3],
    pub stern: FinMap,
    pub rudder: FinMap,
    /// Propeller PWM at zero thrust (µs) and per newton (µs/N).
    pub prop_pwm0: f64,
    pub prop_us_per_n: f64,
    /// Longest time an unchanged command goes unsent (wall s).
    pub keepalive: f64,
}

impl OutputConfig {
    pub fn from_params(p: &ParamStore) -> Self {
        let g = |n: &str| f64::from(p.get(n));
        let ch = |n: &str| u8::try_from(p.get_int(n)).unwrap_or(0);
        Self {
            mode: match p.get_int("DH_OUT_MODE") {
                1 => OutMode::RcOverride,
                2 => OutMode::Script,
                _ => OutMode::Servo,
            },
            channels: [ch("DH_SRV_S_CH"), ch("DH_SRV_R_CH"), ch("DH_SRV_T_CH")],
            stern: FinMap {
                trim: g("DH_SRV_S_TRIM"),
                scale: g("DH_SRV_S_SCALE"),
                reverse: p.get_int("DH_SRV_S_REV") == 1,
            },
            rudder: FinMap {
                trim: g("DH_SRV_R_TRIM"),
                scale: g("DH_SRV_R_SCALE"),
                reverse: p.get_int("DH_SRV_R_REV") == 1,
            },
            prop_pwm0: g("DH_PROP_PWM0"),
            prop_us_per_n: g("DH_PROP_US_N"),
            keepalive: 1.0 / g("DH_SRV_KEEP_HZ"),
        }
    }

    /// PWM per role for these commands.
    pub fn pwm(&self, c: &Commands) -> [u16; 3] {
        let thrust = if c.thrust.is_finite() { c.thrust } else { 0.0 };
        [
            self.stern.pwm(c.stern),
            self.rudder.pwm(c.rudder),
            clamp_pwm(self.prop_pwm0 + self.prop_us_per_n * thrust),
        ]
    }

    /// Fins at trim, propeller at zero thrust.
    pub fn neutral(&self) -> [u16; 3] {
        self.pwm(&Commands::NEUTRAL)
    }
}

fn clamp_pwm(us: f64) -> u16 {
    us.round().clamp(PWM_MIN, PWM_MAX) as u16
}

/// How a refusal was learned.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RefusedBy {
    /// COMMAND_ACK results (the last one given).
    Ack(MavResult),
    /// The autopilot's STATUSTEXT named the channel.
    Text,
}

/// A channel that will not be commanded any more.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Refusal {
    pub role: Role,
    pub channel: u8,
    pub by: RefusedBy,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Sent {
    pwm: u16,
    wall: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Pending {
    role: Role,
    channel: u8,
    sent_at: f64,
}

#[derive(Debug, Clone)]
pub struct Outputs {
    cfg: OutputConfig,
    last: [Option<Sent>; 3],
    refused: [bool; 3],
    streak: [u8; 3],
    pending: VecDeque<Pending>,
    /// Smoothed ACK round trip (wall s).
    srtt: Option<f64>,
    /// A per-tick mode: when the last message went out, and what it said.
    tick_last: Option<(f64, [u16; 3])>,
    /// Vehicle seconds per wall second (the keep-alive counts vehicle time).
    pace: f64,
}

impl Outputs {
    pub fn new(cfg: OutputConfig) -> Self {
        Self {
            cfg,
            last: [None; 3],
            refused: [false; 3],
            streak: [0; 3],
            pending: VecDeque::new(),
            srtt: None,
            tick_last: None,
            pace: 1.0,
        }
    }

    pub fn config(&self) -> &OutputConfig {
        &self.cfg
    }

    pub fn is_refused(&self, role: Role) -> bool {
        self.refused[role.index()]
    }

    /// Commands sent and not yet matched to an ACK.
    pub fn in_flight(&self) -> usize {
        self.pending.len()
    }

    /// The measured pace of vehicle time (≥ 1): an unchanged DO_SET_SERVO is resent every
    /// DH_SRV_KEEP_HZ period of *vehicle* time, so an autopilot-side watchdog timing in its
    /// own clock sees the same gaps on a sped-up SITL as on a vehicle.
    pub fn set_pace(&mut self, pace: f64) {
        if pace.is_finite() && pace >= 1.0 {
            self.pace = pace;
        }
    }

    /// Is anything we drive possibly away from neutral (so an exit must neutralise)?
    pub fn needs_neutral(&self) -> bool {
        let n = self.cfg.neutral();
        if self.cfg.mode.per_tick() {
            return self.tick_last.is_some_and(|(_, p)| p != n);
        }
        ROLES
            .iter()
            .any(|r| self.last[r.index()].is_some_and(|s| s.pwm != n[r.index()]))
    }

    /// A new configuration. A channel that moved is neutralised on its old number first
    /// (DO_SET_SERVO would hold it forever); refusals of moved channels are forgotten.
    pub fn set_config(
        &mut self,
        cfg: OutputConfig,
        wall: f64,
        target: (u8, u8),
        out: &mut Vec<MavMessage>,
    ) {
        if cfg == self.cfg {
            return;
        }
        let old = self.cfg;
        let old_neutral = old.neutral();
        for r in ROLES {
            let i = r.index();
            let moved = cfg.channels[i] != old.channels[i] || cfg.mode != old.mode;
            if !moved {
                continue;
            }
            if old.mode == OutMode::Servo
                && old.channels[i] != 0
                && !self.refused[i]
                && self.last[i].is_some_and(|s| s.pwm != old_neutral[i])
            {
                out.push(set_servo(target, old.channels[i], old_neutral[i]));
                self.track(r, old.channels[i], wall);
            }
            self.last[i] = None;
            self.refused[i] = false;
            self.streak[i] = 0;
        }
        if cfg.mode != old.mode {
            if self.tick_last.is_some() {
                match old.mode {
                    OutMode::RcOverride => {
                        out.push(rc_override(target, &old, old_neutral, &self.refused));
                    }
                    OutMode::Script => {
                        out.push(actuator_target(target, &old, old_neutral, &self.refused));
                    }
                    OutMode::Servo => {}
                }
            }
            self.tick_last = None;
        }
        self.cfg = cfg;
    }

    /// Send `pwm` (per role) where it changed, where `force` says so, or where the last
    /// command is older than the keep-alive period. Returns the number of messages added.
    pub fn drive(
        &mut self,
        wall: f64,
        target: (u8, u8),
        pwm: [u16; 3],
        force: bool,
        out: &mut Vec<MavMessage>,
    ) -> usize {
        self.expire(wall);
        match self.cfg.mode {
            OutMode::Servo => {
                let mut n = 0;
                for r in ROLES {
                    let i = r.index();
                    let ch = self.cfg.channels[i];
                    if ch == 0 || self.refused[i] {
                        continue;
                    }
                    let keepalive = self.cfg.keepalive / self.pace;
                    let due = match self.last[i] {
                        None => true,
                        Some(s) => force || s.pwm != pwm[i] || wall - s.wall >= keepalive,
                    };
                    if due {
                        out.push(set_servo(target, ch, pwm[i]));
                        self.track(r, ch, wall);
                        self.last[i] = Some(Sent { pwm: pwm[i], wall });
                        n += 1;
                    }
                }
                n
            }
            mode => {
                if self
                    .cfg
                    .channels
                    .iter()
                    .zip(&self.refused)
                    .all(|(&c, &r)| c == 0 || r)
                {
                    return 0;
                }
                out.push(if mode == OutMode::Script {
                    actuator_target(target, &self.cfg, pwm, &self.refused)
                } else {
                    rc_override(target, &self.cfg, pwm, &self.refused)
                });
                self.tick_last = Some((wall, pwm));
                1
            }
        }
    }

    /// A COMMAND_ACK for MAV_CMD_DO_SET_SERVO.
    pub fn on_ack(&mut self, wall: f64, result: MavResult) -> Option<Refusal> {
        self.expire(wall);
        let p = self.pending.pop_front()?;
        let rtt = (wall - p.sent_at).max(0.0);
        self.srtt = Some(self.srtt.map_or(rtt, |s| 0.875 * s + 0.125 * rtt));
        let i = p.role.index();
        if self.cfg.channels[i] != p.channel || self.refused[i] {
            return None;
        }
        if matches!(
            result,
            MavResult::MAV_RESULT_ACCEPTED | MavResult::MAV_RESULT_IN_PROGRESS
        ) {
            self.streak[i] = 0;
            return None;
        }
        self.streak[i] = self.streak[i].saturating_add(1);
        (self.streak[i] >= REFUSALS_TO_STOP).then(|| self.refuse(p.role, RefusedBy::Ack(result)))
    }

    /// A STATUSTEXT from the autopilot: ArduPilot names a channel it will not move.
    pub fn on_autopilot_text(&mut self, text: &str) -> Option<Refusal> {
        if self.cfg.mode != OutMode::Servo {
            return None;
        }
        let ch = channel_in_use(text)?;
        let role = ROLES
            .into_iter()
            .find(|r| self.cfg.channels[r.index()] == ch && !self.refused[r.index()])?;
        Some(self.refuse(role, RefusedBy::Text))
    }

    fn refuse(&mut self, role: Role, by: RefusedBy) -> Refusal {
        let i = role.index();
        self.refused[i] = true;
        self.pending.retain(|p| p.role != role);
        Refusal {
            role,
            channel: self.cfg.channels[i],
            by,
        }
    }

    fn track(&mut self, role: Role, channel: u8, wall: f64) {
        if self.pending.len() >= MAX_PENDING {
            self.pending.pop_front();
        }
        self.pending.push_back(Pending {
            role,
            channel,
            sent_at: wall,
        });
    }

    /// Give up commands whose ACK is overdue: 4 smoothed round trips, 50 ms .. 1 s.
    fn expire(&mut self, wall: f64) {
        let limit = self.srtt.map_or(0.25, |s| (4.0 * s).clamp(0.05, 1.0));
        while self
            .pending
            .front()
            .is_some_and(|p| wall - p.sent_at > limit)
        {
            self.pending.pop_front();
        }
    }
}

fn set_servo(target: (u8, u8), channel: u8, pwm: u16) -> MavMessage {
    command_long(
        target.0,
        target.1,
        MavCmd::MAV_CMD_DO_SET_SERVO,
        [f32::from(channel), f32::from(pwm), 0.0, 0.0, 0.0, 0.0, 0.0],
    )
}

/// One RC_CHANNELS_OVERRIDE: our channels set, every other one "leave unchanged"
/// (UINT16_MAX on 1–8, 0 on 9–18).
fn rc_override(
    target: (u8, u8),
    cfg: &OutputConfig,
    pwm: [u16; 3],
    refused: &[bool; 3],
) -> MavMessage {
    let mut c = [0u16; 18];
    c[..8].fill(u16::MAX);
    for r in ROLES {
        let i = r.index();
        let ch = cfg.channels[i];
        if (1..=RC_OVERRIDE_CHANNELS).contains(&ch) && !refused[i] {
            c[usize::from(ch) - 1] = pwm[i];
        }
    }
    MavMessage::RC_CHANNELS_OVERRIDE(apm::RC_CHANNELS_OVERRIDE_DATA {
        chan1_raw: c[0],
        chan2_raw: c[1],
        chan3_raw: c[2],
        chan4_raw: c[3],
        chan5_raw: c[4],
        chan6_raw: c[5],
        chan7_raw: c[6],
        chan8_raw: c[7],
        chan9_raw: c[8],
        chan10_raw: c[9],
        chan11_raw: c[10],
        chan12_raw: c[11],
        chan13_raw: c[12],
        chan14_raw: c[13],
        chan15_raw: c[14],
        chan16_raw: c[15],
        chan17_raw: c[16],
        chan18_raw: c[17],
        target_system: target.0,
        target_component: target.1,
    })
}

/// One SET_ACTUATOR_CONTROL_TARGET in depthhold's convention (module comment).
fn actuator_target(
    target: (u8, u8),
    cfg: &OutputConfig,
    pwm: [u16; 3],
    refused: &[bool; 3],
) -> MavMessage {
    let mut controls = [f32::NAN; 8];
    for r in ROLES {
        let i = r.index();
        let ch = if refused[i] { 0 } else { cfg.channels[i] };
        controls[i] = f32::from(pwm[i]);
        controls[3 + i] = f32::from(ch);
    }
    MavMessage::SET_ACTUATOR_CONTROL_TARGET(apm::SET_ACTUATOR_CONTROL_TARGET_DATA {
        time_usec: 0,
        controls,
        group_mlx: SCRIPT_GROUP,
        target_system: target.0,
        target_component: target.1,
    })
}

/// The channel number in ArduPilot's "ServoRelayEvent: Channel N is already in use".
pub fn channel_in_use(text: &str) -> Option<u8> {
    let lower = text.to_ascii_lowercase();
    if !lower.contains("in use") {
        return None;
    }
    let at = lower.find("channel")? + "channel".len();
    let digits: String = lower[at..]
        .trim_start()
        .chars()
        .take_while(char::is_ascii_digit)
        .collect();
    digits.parse().ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg() -> OutputConfig {
        OutputConfig::from_params(&ParamStore::daemon())
    }

    fn servo_of(m: &MavMessage) -> (u8, u16) {
        let MavMessage::COMMAND_LONG(c) = m else {
            panic!("{m:?}")
        };
        assert_eq!(c.command, MavCmd::MAV_CMD_DO_SET_SERVO);
        (c.param1 as u8, c.param2 as u16)
    }

    #[test]
    fn defaults_match_the_simulators_channel_map() {
        let c = cfg();
        assert_eq!(c.channels, [9, 10, 11]);
        // ±15° ↔ 1100..1900 µs; +δs (nose down) above trim.
        let full = 15f64.to_radians();
        let p = c.pwm(&Commands {
            stern: full,
            rudder: -full,
            thrust: 12.0,
        });
        assert_eq!(p, [1900, 1100, 1900]);
        assert_eq!(c.neutral(), [1500, 1500, 1500]);
        // 6 N: 1500 + 400·6/12.
        assert_eq!(
            c.pwm(&Commands {
                thrust: 6.0,
                ..Commands::NEUTRAL
            })[2],
            1700
        );
    }

    #[test]
    fn reverse_and_clamp() {
        let mut p = ParamStore::daemon();
        p.set("DH_SRV_S_REV", 1.0).unwrap();
        p.set("DH_SRV_S_TRIM", 1520.0).unwrap();
        let c = OutputConfig::from_params(&p);
        let pwm = c.pwm(&Commands {
            stern: 0.1,
            rudder: 10.0,
            thrust: f64::NAN,
        });
        assert_eq!(pwm[0], (1520.0 - 152.79f64).round() as u16);
        assert_eq!(pwm[1], PWM_MAX as u16);
        assert_eq!(pwm[2], 1500, "a non-finite thrust is zero thrust");
    }

    #[test]
    fn sends_on_change_and_at_the_keepalive_only() {
        let mut o = Outputs::new(cfg());
        let mut out = Vec::new();
        assert_eq!(o.drive(0.0, (1, 1), [1510, 1500, 1600], false, &mut out), 3);
        assert_eq!(servo_of(&out[0]), (9, 1510));
        assert_eq!(servo_of(&out[2]), (11, 1600));
        out.clear();
        // Stern moved, the others did not.
        assert_eq!(
            o.drive(0.02, (1, 1), [1512, 1500, 1600], false, &mut out),
            1
        );
        assert_eq!(servo_of(&out[0]), (9, 1512));
        out.clear();
        assert_eq!(o.drive(0.5, (1, 1), [1512, 1500, 1600], false, &mut out), 0);
        // 1 s after each was last sent: all resent.
        assert_eq!(
            o.drive(1.03, (1, 1), [1512, 1500, 1600], false, &mut out),
            3
        );
        out.clear();
        assert_eq!(
            o.drive(1.04, (1, 1), [1512, 1500, 1600], true, &mut out),
            3,
            "forced"
        );
        assert!(o.needs_neutral());
        out.clear();
        o.drive(1.05, (1, 1), o.config().neutral(), false, &mut out);
        assert!(!o.needs_neutral());
        // On a SITL at x10 the keep-alive is 1 s of its time: 0.1 s of wall time.
        o.set_pace(10.0);
        out.clear();
        assert_eq!(
            o.drive(1.1, (1, 1), o.config().neutral(), false, &mut out),
            0
        );
        assert_eq!(
            o.drive(1.16, (1, 1), o.config().neutral(), false, &mut out),
            3
        );
    }

    #[test]
    fn a_channel_refused_three_times_in_a_row_is_dropped() {
        let mut o = Outputs::new(cfg());
        let mut out = Vec::new();
        let refused = MavResult::MAV_RESULT_FAILED;
        let ok = MavResult::MAV_RESULT_ACCEPTED;
        for k in 0..3 {
            let w = k as f64 * 0.02;
            o.drive(w, (1, 1), [1500 + k, 1500 + k, 1500 + k], false, &mut out);
            assert_eq!(o.on_ack(w + 0.001, ok), None);
            let r = o.on_ack(w + 0.001, refused);
            assert_eq!(o.on_ack(w + 0.001, ok), None);
            if k < 2 {
                assert_eq!(r, None);
            } else {
                let r = r.expect("refused after three");
                assert_eq!((r.role, r.channel), (Role::Rudder, 10));
                assert_eq!(r.by, RefusedBy::Ack(refused));
            }
        }
        assert!(o.is_refused(Role::Rudder));
        out.clear();
        assert_eq!(o.drive(0.1, (1, 1), [1600, 1600, 1600], false, &mut out), 2);
        assert!(out.iter().all(|m| servo_of(m).0 != 10));
    }

    #[test]
    fn a_lost_ack_does_not_shift_the_matching_for_long() {
        let mut o = Outputs::new(cfg());
        let mut out = Vec::new();
        let ok = MavResult::MAV_RESULT_ACCEPTED;
        let no = MavResult::MAV_RESULT_FAILED;
        // Rudder always refused; in tick 0 the stern's ACK is lost.
        for k in 0..10u16 {
            let w = f64::from(k) * 0.1;
            o.drive(w, (1, 1), [1500 + k, 1500 + k, 1500 + k], false, &mut out);
            if k == 0 {
                o.on_ack(w + 0.001, no);
                o.on_ack(w + 0.001, ok);
            } else if !o.is_refused(Role::Rudder) {
                o.on_ack(w + 0.001, ok);
                o.on_ack(w + 0.001, no);
                o.on_ack(w + 0.001, ok);
            }
        }
        assert!(o.is_refused(Role::Rudder));
        assert!(!o.is_refused(Role::Stern) && !o.is_refused(Role::Prop));
    }

    #[test]
    fn the_autopilots_own_words_refuse_at_once() {
        let mut o = Outputs::new(cfg());
        assert_eq!(
            channel_in_use("ServoRelayEvent: Channel 11 is already in use"),
            Some(11)
        );
        assert_eq!(channel_in_use("Channel 3 ok"), None);
        assert_eq!(
            o.on_autopilot_text("ServoRelayEvent: Channel 4 is already in use"),
            None
        );
        let r = o
            .on_autopilot_text("ServoRelayEvent: Channel 11 is already in use")
            .unwrap();
        assert_eq!((r.role, r.by), (Role::Prop, RefusedBy::Text));
        assert_eq!(
            o.on_autopilot_text("ServoRelayEvent: Channel 11 is already in use"),
            None
        );
    }

    #[test]
    fn rc_override_sets_our_channels_and_leaves_the_rest() {
        let mut p = ParamStore::daemon();
        p.set("DH_OUT_MODE", 1.0).unwrap();
        p.set("DH_SRV_S_CH", 5.0).unwrap();
        p.set("DH_SRV_R_CH", 13.0).unwrap();
        p.set("DH_SRV_T_CH", 0.0).unwrap();
        let mut o = Outputs::new(OutputConfig::from_params(&p));
        let mut out = Vec::new();
        assert_eq!(o.drive(0.0, (1, 1), [1600, 1400, 1700], false, &mut out), 1);
        let MavMessage::RC_CHANNELS_OVERRIDE(rc) = &out[0] else {
            panic!()
        };
        assert_eq!((rc.chan5_raw, rc.chan13_raw), (1600, 1400));
        assert_eq!((rc.chan1_raw, rc.chan8_raw), (u16::MAX, u16::MAX));
        assert_eq!((rc.chan9_raw, rc.chan16_raw, rc.chan17_raw), (0, 0, 0));
        // Refreshed at every call, changed or not (the override lapses in vehicle time).
        assert_eq!(
            o.drive(0.01, (1, 1), [1600, 1400, 1700], false, &mut out),
            1
        );
        assert_eq!(
            o.drive(0.02, (1, 1), [1601, 1400, 1700], false, &mut out),
            1
        );
    }

    #[test]
    fn the_script_gets_one_message_per_tick_with_pwm_and_outputs() {
        let mut p = ParamStore::daemon();
        p.set("DH_OUT_MODE", 2.0).unwrap();
        p.set("DH_SRV_R_CH", 0.0).unwrap();
        let mut o = Outputs::new(OutputConfig::from_params(&p));
        let mut out = Vec::new();
        for (i, wall) in [0.0, 0.02, 0.04].into_iter().enumerate() {
            assert_eq!(
                o.drive(wall, (1, 1), [1650, 1500, 1600], false, &mut out),
                1
            );
            assert_eq!(out.len(), i + 1, "every call, changed or not");
        }
        let MavMessage::SET_ACTUATOR_CONTROL_TARGET(a) = &out[0] else {
            panic!("{:?}", out[0])
        };
        assert_eq!(
            (a.group_mlx, a.target_system, a.target_component),
            (SCRIPT_GROUP, 1, 1)
        );
        assert_eq!(a.controls[..6], [1650.0, 1500.0, 1600.0, 9.0, 0.0, 11.0]);
        assert!(a.controls[6].is_nan() && a.controls[7].is_nan());
        assert_eq!(o.in_flight(), 0, "no ACK is awaited");
        assert!(o.needs_neutral());
        // Back to DO_SET_SERVO: the script is told neutral first.
        out.clear();
        let servo = OutputConfig::from_params(&ParamStore::daemon());
        o.set_config(servo, 0.06, (1, 1), &mut out);
        let MavMessage::SET_ACTUATOR_CONTROL_TARGET(a) = &out[0] else {
            panic!("{:?}", out[0])
        };
        assert_eq!(a.controls[..3], [1500.0, 1500.0, 1500.0]);
    }

    #[test]
    fn a_moved_channel_is_neutralised_on_its_old_number() {
        let mut o = Outputs::new(cfg());
        let mut out = Vec::new();
        o.drive(0.0, (1, 1), [1700, 1500, 1600], false, &mut out);
        out.clear();
        let mut p = ParamStore::daemon();
        p.set("DH_SRV_S_CH", 12.0).unwrap();
        o.set_config(OutputConfig::from_params(&p), 0.1, (1, 1), &mut out);
        assert_eq!(out.len(), 1);
        assert_eq!(servo_of(&out[0]), (9, 1500));
        out.clear();
        o.drive(0.12, (1, 1), [1700, 1500, 1600], false, &mut out);
        assert_eq!(servo_of(&out[0]), (12, 1700));
    }
}
