//! Which telemetry messages the vehicle streams and when, in simulated time: ArduSub's default
//! rates per stream group (docs/reference/ardusub-mavlink.md §1.5), MAV_CMD_SET_MESSAGE_INTERVAL per message
//! and REQUEST_DATA_STREAM per group (§1.6). Rates belong to the vehicle's one link, so a
//! request from any client changes them for every client, as behind a router.
//!
//! Due times lie on a grid of the interval (k · interval since boot), so messages of equal or
//! commensurate rates fall in the same physics step, and within a step they are sent in
//! [`Stream::ORDER`]: the depth messages before ATTITUDE (a companion closes its control tick
//! on ATTITUDE). A message that fell behind (a slower step) is sent once, never in a burst.
//! Owns no I/O and no clock: the caller passes simulated microseconds.

// REQUEST_DATA_STREAM, SET_MODE and their enums are deprecated in MAVLink, and ArduSub still
// serves them (so do QGC and MAVProxy): the SITL must too.
#![allow(deprecated)]

use depthhold::link::dialect::MavDataStream;

/// A message the vehicle streams.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    Heartbeat,
    SysStatus,
    SystemTime,
    ServoOutputRaw,
    RcChannels,
    ScaledPressure,
    ScaledPressure2,
    GlobalPositionInt,
    LocalPositionNed,
    VfrHud,
    DistanceSensor,
    Attitude,
}

const COUNT: usize = 12;

/// ArduSub's default stream-group rates (Hz): SR*_RAW_SENS 2, EXT_STAT 2, RC_CHAN 2,
/// POSITION 3, EXTRA1 10, EXTRA2 10, EXTRA3 3.
const fn group_default_hz(group: MavDataStream) -> u64 {
    match group {
        MavDataStream::MAV_DATA_STREAM_RAW_SENSORS
        | MavDataStream::MAV_DATA_STREAM_EXTENDED_STATUS
        | MavDataStream::MAV_DATA_STREAM_RC_CHANNELS => 2,
        MavDataStream::MAV_DATA_STREAM_POSITION | MavDataStream::MAV_DATA_STREAM_EXTRA3 => 3,
        MavDataStream::MAV_DATA_STREAM_EXTRA1 | MavDataStream::MAV_DATA_STREAM_EXTRA2 => 10,
        _ => 0,
    }
}

impl Stream {
    /// Every stream, in the order one instant sends them: status first, the depth sources and
    /// the rangefinder, then ATTITUDE last.
    pub const ORDER: [Self; COUNT] = [
        Self::Heartbeat,
        Self::SysStatus,
        Self::SystemTime,
        Self::ServoOutputRaw,
        Self::RcChannels,
        Self::ScaledPressure,
        Self::ScaledPressure2,
        Self::GlobalPositionInt,
        Self::LocalPositionNed,
        Self::VfrHud,
        Self::DistanceSensor,
        Self::Attitude,
    ];

    fn slot(self) -> usize {
        self as usize
    }

    /// MAVLink message id.
    pub fn message_id(self) -> u32 {
        match self {
            Self::Heartbeat => 0,
            Self::SysStatus => 1,
            Self::SystemTime => 2,
            Self::ServoOutputRaw => 36,
            Self::RcChannels => 65,
            Self::ScaledPressure => 29,
            Self::ScaledPressure2 => 137,
            Self::GlobalPositionInt => 33,
            Self::LocalPositionNed => 32,
            Self::VfrHud => 74,
            Self::DistanceSensor => 132,
            Self::Attitude => 30,
        }
    }

    pub fn from_message_id(id: u32) -> Option<Self> {
        Self::ORDER.into_iter().find(|s| s.message_id() == id)
    }

    /// The REQUEST_DATA_STREAM group the message belongs to (`None`: HEARTBEAT, which no
    /// group holds).
    pub fn group(self) -> Option<MavDataStream> {
        Some(match self {
            Self::Heartbeat => return None,
            Self::ScaledPressure | Self::ScaledPressure2 => {
                MavDataStream::MAV_DATA_STREAM_RAW_SENSORS
            }
            Self::SysStatus => MavDataStream::MAV_DATA_STREAM_EXTENDED_STATUS,
            Self::ServoOutputRaw | Self::RcChannels => MavDataStream::MAV_DATA_STREAM_RC_CHANNELS,
            Self::GlobalPositionInt | Self::LocalPositionNed => {
                MavDataStream::MAV_DATA_STREAM_POSITION
            }
            Self::Attitude => MavDataStream::MAV_DATA_STREAM_EXTRA1,
            Self::VfrHud => MavDataStream::MAV_DATA_STREAM_EXTRA2,
            Self::SystemTime | Self::DistanceSensor => MavDataStream::MAV_DATA_STREAM_EXTRA3,
        })
    }

    /// The interval (µs) the vehicle boots with; `None` for a message that is off by default.
    pub fn default_interval_us(self) -> Option<u64> {
        let hz = match self.group() {
            None => 1,
            Some(g) => group_default_hz(g),
        };
        (hz > 0).then(|| 1_000_000 / hz)
    }
}

/// A requested interval, as MAV_CMD_SET_MESSAGE_INTERVAL's param2 says it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Interval {
    /// 0: back to the default rate.
    Default,
    /// −1: stop sending.
    Stop,
    /// Every this many µs.
    Every(u64),
}

/// Shortest interval accepted (1 ms, as ArduPilot); the physics step bounds the real rate.
pub const MIN_INTERVAL_US: u64 = 1_000;
/// Longest interval accepted (60 s).
pub const MAX_INTERVAL_US: u64 = 60_000_000;
/// Highest REQUEST_DATA_STREAM rate (Hz), the range of ArduPilot's stream-rate parameters.
pub const MAX_GROUP_RATE_HZ: u16 = 50;

impl Interval {
    /// param2 of SET_MESSAGE_INTERVAL (µs): 0 default, −1 stop, below 1 ms becomes 1 ms, above
    /// 60 s becomes 60 s. `None` (DENIED) for other negative or non-finite values.
    pub fn from_param(interval_us: f32) -> Option<Self> {
        if !interval_us.is_finite() {
            return None;
        }
        let us = interval_us.round();
        if us == 0.0 {
            Some(Self::Default)
        } else if us == -1.0 {
            Some(Self::Stop)
        } else if us < 0.0 {
            None
        } else {
            Some(Self::Every(
                (us as u64).clamp(MIN_INTERVAL_US, MAX_INTERVAL_US),
            ))
        }
    }
}

/// Which streams are due when.
#[derive(Debug, Clone)]
pub struct Schedule {
    interval_us: [Option<u64>; COUNT],
    next_due_us: [u64; COUNT],
}

impl Default for Schedule {
    fn default() -> Self {
        let mut s = Self {
            interval_us: [None; COUNT],
            next_due_us: [0; COUNT],
        };
        for stream in Stream::ORDER {
            s.set(stream, Interval::Default, 0);
        }
        s
    }
}

impl Schedule {
    /// The interval (µs) a stream runs at now; `None` when stopped.
    pub fn interval_us(&self, stream: Stream) -> Option<u64> {
        self.interval_us[stream.slot()]
    }

    /// Change a stream's interval at `now_us`; its next message is due at the next grid
    /// point of the new interval (the instant itself for the boot schedule at 0).
    pub fn set(&mut self, stream: Stream, interval: Interval, now_us: u64) {
        let i = stream.slot();
        self.interval_us[i] = match interval {
            Interval::Default => stream.default_interval_us(),
            Interval::Stop => None,
            Interval::Every(us) => Some(us),
        };
        if let Some(every) = self.interval_us[i] {
            self.next_due_us[i] = if now_us == 0 {
                0
            } else {
                (now_us / every + 1) * every
            };
        }
    }

    /// REQUEST_DATA_STREAM: every message of `group` (or of all groups for
    /// MAV_DATA_STREAM_ALL) at `rate_hz`, 0 stopping them. Returns whether the group exists.
    pub fn request_group(&mut self, group: MavDataStream, rate_hz: u16, now_us: u64) -> bool {
        let mut any = false;
        for stream in Stream::ORDER {
            let Some(g) = stream.group() else { continue };
            if group == MavDataStream::MAV_DATA_STREAM_ALL || g == group {
                any = true;
                let interval = if rate_hz == 0 {
                    Interval::Stop
                } else {
                    Interval::Every(1_000_000 / u64::from(rate_hz))
                };
                self.set(stream, interval, now_us);
            }
        }
        any || group == MavDataStream::MAV_DATA_STREAM_ALL
    }

    /// The streams due at `now_us`, in [`Stream::ORDER`], each scheduled for its next grid
    /// point. Call once per physics step with a rising `now_us`.
    pub fn due(&mut self, now_us: u64) -> impl Iterator<Item = Stream> + use<> {
        let mut due = [None; COUNT];
        for (k, stream) in Stream::ORDER.into_iter().enumerate() {
            let i = stream.slot();
            let Some(every) = self.interval_us[i] else {
                continue;
            };
            if now_us >= self.next_due_us[i] {
                due[k] = Some(stream);
                let next = self.next_due_us[i] + every;
                self.next_due_us[i] = if next > now_us {
                    next
                } else {
                    (now_us / every + 1) * every
                };
            }
        }
        due.into_iter().flatten()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const STEP: u64 = 5_000;

    fn count(schedule: &mut Schedule, stream: Stream, from_us: u64, to_us: u64) -> usize {
        (from_us / STEP..to_us / STEP)
            .map(|k| schedule.due(k * STEP).filter(|s| *s == stream).count())
            .sum()
    }

    #[test]
    fn boot_rates_are_ardusubs() {
        let mut s = Schedule::default();
        let n = |s: &mut Schedule, st| count(s, st, 0, 10_000_000);
        let expected = [
            (Stream::Heartbeat, 10),
            (Stream::SysStatus, 20),
            (Stream::ScaledPressure2, 20),
            (Stream::GlobalPositionInt, 30),
            (Stream::LocalPositionNed, 30),
            (Stream::Attitude, 100),
            (Stream::VfrHud, 100),
            (Stream::SystemTime, 30),
            (Stream::DistanceSensor, 30),
            (Stream::ServoOutputRaw, 20),
        ];
        for (stream, want) in expected {
            let mut copy = s.clone();
            assert_eq!(n(&mut copy, stream), want, "{stream:?}");
        }
        assert_eq!(n(&mut s, Stream::Heartbeat), 10);
    }

    #[test]
    fn interval_changes_rate_and_depth_comes_before_attitude() {
        let mut s = Schedule::default();
        s.set(Stream::Attitude, Interval::Every(20_000), 1_000_000);
        s.set(Stream::ScaledPressure2, Interval::Every(20_000), 1_000_000);
        assert_eq!(
            count(&mut s.clone(), Stream::Attitude, 1_005_000, 2_005_000),
            50
        );
        for k in 200..400 {
            let due: Vec<Stream> = s.due(k * STEP).collect();
            let a = due.iter().position(|x| *x == Stream::Attitude);
            let p = due.iter().position(|x| *x == Stream::ScaledPressure2);
            assert_eq!(a.is_some(), p.is_some(), "same instants at equal rates");
            if let (Some(a), Some(p)) = (a, p) {
                assert!(p < a);
            }
        }
    }

    #[test]
    fn stop_default_and_groups() {
        let mut s = Schedule::default();
        s.set(Stream::Attitude, Interval::Stop, 0);
        assert_eq!(count(&mut s, Stream::Attitude, 0, 1_000_000), 0);
        s.set(Stream::Attitude, Interval::Default, 1_000_000);
        assert_eq!(s.interval_us(Stream::Attitude), Some(100_000));
        assert!(s.request_group(MavDataStream::MAV_DATA_STREAM_POSITION, 25, 0));
        assert_eq!(s.interval_us(Stream::GlobalPositionInt), Some(40_000));
        assert_eq!(s.interval_us(Stream::LocalPositionNed), Some(40_000));
        assert!(s.request_group(MavDataStream::MAV_DATA_STREAM_ALL, 0, 0));
        assert_eq!(s.interval_us(Stream::VfrHud), None);
        assert_eq!(
            s.interval_us(Stream::Heartbeat),
            Some(1_000_000),
            "no group holds it"
        );
        assert!(!s.request_group(MavDataStream::MAV_DATA_STREAM_RAW_CONTROLLER, 5, 0));
    }

    #[test]
    fn a_late_step_sends_once_not_a_burst() {
        let mut s = Schedule::default();
        s.set(Stream::Attitude, Interval::Every(5_000), 0);
        assert_eq!(s.due(0).filter(|x| *x == Stream::Attitude).count(), 1);
        // A second later in one jump: one message, then back on the grid.
        assert_eq!(
            s.due(1_000_000).filter(|x| *x == Stream::Attitude).count(),
            1
        );
        assert_eq!(s.due(1_002_000).count(), 0);
        assert_eq!(
            s.due(1_005_000).filter(|x| *x == Stream::Attitude).count(),
            1
        );
    }

    #[test]
    fn interval_parameter_rules() {
        assert_eq!(Interval::from_param(0.0), Some(Interval::Default));
        assert_eq!(Interval::from_param(-1.0), Some(Interval::Stop));
        assert_eq!(Interval::from_param(-5.0), None);
        assert_eq!(Interval::from_param(f32::NAN), None);
        assert_eq!(Interval::from_param(10.0), Some(Interval::Every(1_000)));
        assert_eq!(Interval::from_param(1e9), Some(Interval::Every(60_000_000)));
        assert_eq!(
            Interval::from_param(20_000.0),
            Some(Interval::Every(20_000))
        );
    }
}
