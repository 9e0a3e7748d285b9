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
//! in its own words ("ServoRelayEvent: Channel N is already in use", docs/reference/ardusub-mavlink.md §2.1).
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
//! reads "leave unchanged" as UINT16_MAX on 1–8 and 0 on 9–16 (docs/reference/ardusub-mavlink.md §2.2); the
//! channel parameters stop at 16.
//!
//! Pure: wall time is passed in, messages are returned. Knows nothing of the laws or states.
//! `wire` builds the three modes' messages, `acks` matches the ACKs and learns refusals.

mod acks;
mod wire;

pub use acks::channel_in_use;
use wire::{actuator_target, rc_override, set_servo};

use super::pilot::Commands;
use crate::link::messages::command_long;
use crate::params::ParamStore;
use crate::params::{Key, key};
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
        let g = |n: Key| f64::from(p.get(n));
        let ch = |n: Key| u8::try_from(p.get_int(n)).unwrap_or(0);
        Self {
            mode: match p.get_int(key::DH_OUT_MODE) {
                1 => OutMode::RcOverride,
                2 => OutMode::Script,
                _ => OutMode::Servo,
            },
            channels: [
                ch(key::DH_SRV_S_CH),
                ch(key::DH_SRV_R_CH),
                ch(key::DH_SRV_T_CH),
            ],
            stern: FinMap {
                trim: g(key::DH_SRV_S_TRIM),
                scale: g(key::DH_SRV_S_SCALE),
                reverse: p.get_int(key::DH_SRV_S_REV) == 1,
            },
            rudder: FinMap {
                trim: g(key::DH_SRV_R_TRIM),
                scale: g(key::DH_SRV_R_SCALE),
                reverse: p.get_int(key::DH_SRV_R_REV) == 1,
            },
            prop_pwm0: g(key::DH_PROP_PWM0),
            prop_us_per_n: g(key::DH_PROP_US_N),
            keepalive: 1.0 / g(key::DH_SRV_KEEP_HZ),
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
}

#[cfg(test)]
mod tests;
