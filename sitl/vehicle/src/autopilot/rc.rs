//! RC input of the simulated vehicle: no receiver is fitted, so the only input is
//! RC_CHANNELS_OVERRIDE, with ArduPilot's semantics (`GCS_Common.cpp`
//! `handle_rc_channels_override`, `RC_Channel::has_override`; docs/reference/ardusub-mavlink.md §2.2):
//! - accepted only from the GCS system id (MAV_GCS_SYSID), anything else is dropped silently;
//! - channels 1–8: 65535 leaves a channel unchanged, any other value (0 included) is set, and
//!   0 releases the channel;
//! - channels 9–16: 0 and 65535 leave a channel unchanged, 65534 releases it;
//! - channels 17–18 are ignored;
//! - each channel's override lapses RC_OVERRIDE_TIME seconds after it was last set; 0 disables
//!   overrides, a negative time never lapses.
//!
//! A channel without a live override reads 0 (no receiver). Times are simulated microseconds.
//! Owns no I/O.

use super::params::CHANNELS;
use depthhold::link::dialect::RC_CHANNELS_OVERRIDE_DATA;

/// One channel's override: its value (0 = none) and when it was last set.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
struct Override {
    value: u16,
    set_at_us: u64,
}

/// The RC inputs.
#[derive(Debug, Clone, Default)]
pub struct RcInput {
    overrides: [Override; CHANNELS],
}

impl RcInput {
    /// Apply an RC_CHANNELS_OVERRIDE from system `sender` at `now_us`; `gcs_sysid` is
    /// MAV_GCS_SYSID. Returns whether it was accepted.
    pub fn apply(
        &mut self,
        sender: Option<u8>,
        gcs_sysid: u8,
        o: &RC_CHANNELS_OVERRIDE_DATA,
        now_us: u64,
    ) -> bool {
        if sender != Some(gcs_sysid) {
            return false;
        }
        let values = [
            o.chan1_raw,
            o.chan2_raw,
            o.chan3_raw,
            o.chan4_raw,
            o.chan5_raw,
            o.chan6_raw,
            o.chan7_raw,
            o.chan8_raw,
            o.chan9_raw,
            o.chan10_raw,
            o.chan11_raw,
            o.chan12_raw,
            o.chan13_raw,
            o.chan14_raw,
            o.chan15_raw,
            o.chan16_raw,
        ];
        for (i, &v) in values.iter().enumerate() {
            let value = if i < 8 {
                if v == u16::MAX {
                    continue;
                }
                v
            } else {
                match v {
                    0 | u16::MAX => continue,
                    0xFFFE => 0,
                    v => v,
                }
            };
            self.overrides[i] = Override {
                value,
                set_at_us: now_us,
            };
        }
        true
    }

    /// RC input `channel` (1-based) at `now_us` with overrides lasting `override_time_s`:
    /// the override if live, else 0 (no receiver). 0 for a channel out of range.
    pub fn radio_in(&self, channel: usize, now_us: u64, override_time_s: f32) -> u16 {
        let Some(o) = channel.checked_sub(1).and_then(|i| self.overrides.get(i)) else {
            return 0;
        };
        if o.value == 0 {
            return 0;
        }
        let live = if override_time_s > 0.0 {
            let timeout_us = f64::from(override_time_s) * 1e6;
            (now_us.saturating_sub(o.set_at_us) as f64) < timeout_us
        } else {
            override_time_s < 0.0
        };
        if live { o.value } else { 0 }
    }

    /// Every channel's input (index 0 = channel 1).
    pub fn all(&self, now_us: u64, override_time_s: f32) -> [u16; CHANNELS] {
        let mut out = [0; CHANNELS];
        for (i, v) in out.iter_mut().enumerate() {
            *v = self.radio_in(i + 1, now_us, override_time_s);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn msg(values: [u16; 18]) -> RC_CHANNELS_OVERRIDE_DATA {
        RC_CHANNELS_OVERRIDE_DATA {
            chan1_raw: values[0],
            chan2_raw: values[1],
            chan3_raw: values[2],
            chan4_raw: values[3],
            chan5_raw: values[4],
            chan6_raw: values[5],
            chan7_raw: values[6],
            chan8_raw: values[7],
            target_system: 1,
            target_component: 1,
            chan9_raw: values[8],
            chan10_raw: values[9],
            chan11_raw: values[10],
            chan12_raw: values[11],
            chan13_raw: values[12],
            chan14_raw: values[13],
            chan15_raw: values[14],
            chan16_raw: values[15],
            chan17_raw: values[16],
            chan18_raw: values[17],
        }
    }

    const S: u64 = 1_000_000;

    #[test]
    fn only_the_gcs_sysid_is_heard() {
        let mut rc = RcInput::default();
        let mut v = [u16::MAX; 18];
        v[0] = 1600;
        assert!(!rc.apply(Some(1), 255, &msg(v), 0));
        assert!(!rc.apply(None, 255, &msg(v), 0));
        assert_eq!(rc.radio_in(1, 0, 3.0), 0);
        assert!(rc.apply(Some(255), 255, &msg(v), 0));
        assert_eq!(rc.radio_in(1, 0, 3.0), 1600);
    }

    #[test]
    fn channel_range_rules() {
        let mut rc = RcInput::default();
        let mut v = [1700u16; 18];
        rc.apply(Some(255), 255, &msg(v), 0);
        assert_eq!(rc.all(0, 3.0), [1700; 16]);
        // 1..8: 65535 unchanged, 0 releases. 9..16: 0 and 65535 unchanged, 65534 releases.
        v = [u16::MAX; 18];
        v[1] = 0;
        v[9] = 0;
        v[10] = 0xFFFE;
        v[11] = 1234;
        rc.apply(Some(255), 255, &msg(v), S);
        let all = rc.all(S, 3.0);
        assert_eq!(all[0], 1700);
        assert_eq!(all[1], 0, "0 on channel 2 releases it");
        assert_eq!(all[9], 1700, "0 on channel 10 is 'unchanged'");
        assert_eq!(all[10], 0, "65534 on channel 11 releases it");
        assert_eq!(all[11], 1234);
    }

    #[test]
    fn overrides_lapse_per_channel_and_by_the_parameter() {
        let mut rc = RcInput::default();
        let mut v = [u16::MAX; 18];
        v[11] = 1800;
        rc.apply(Some(255), 255, &msg(v), 0);
        v[11] = u16::MAX;
        v[12] = 1200;
        rc.apply(Some(255), 255, &msg(v), 2 * S);
        // Channel 12 was not refreshed by the second message.
        assert_eq!(rc.radio_in(12, 3 * S - 1, 3.0), 1800);
        assert_eq!(rc.radio_in(12, 3 * S, 3.0), 0);
        assert_eq!(rc.radio_in(13, 3 * S, 3.0), 1200);
        assert_eq!(
            rc.radio_in(13, 100 * S, -1.0),
            1200,
            "negative: never lapses"
        );
        assert_eq!(rc.radio_in(13, 2 * S, 0.0), 0, "0 disables overrides");
        assert_eq!(rc.radio_in(0, 0, 3.0), 0);
        assert_eq!(rc.radio_in(17, 0, 3.0), 0);
    }
}
