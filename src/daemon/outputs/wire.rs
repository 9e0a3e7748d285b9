//! The three modes' messages: MAV_CMD_DO_SET_SERVO per output (DH_OUT_MODE 0),
//! RC_CHANNELS_OVERRIDE (1), SET_ACTUATOR_CONTROL_TARGET for the watchdog script (2).

use super::*;

pub(super) fn set_servo(target: (u8, u8), channel: u8, pwm: u16) -> MavMessage {
    command_long(
        target.0,
        target.1,
        MavCmd::MAV_CMD_DO_SET_SERVO,
        [f32::from(channel), f32::from(pwm), 0.0, 0.0, 0.0, 0.0, 0.0],
    )
}

/// One RC_CHANNELS_OVERRIDE: our channels set, every other one "leave unchanged"
/// (UINT16_MAX on 1–8, 0 on 9–18).
pub(super) fn rc_override(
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
pub(super) fn actuator_target(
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
