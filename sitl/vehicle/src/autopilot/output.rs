//! The vehicle's outgoing side in simulated time: the telemetry-stall fault (SIM_TLM_STALL:
//! every stream silent until it ends; replies to requests still go) and the latency fault
//! (SIM_LATENCY_MS: every message released that much later, in order). Packet loss is the
//! transport's (it drops datagrams per client). Each message carries who it is for: every
//! client the router names for it, or only the one that asked (ArduPilot answers a
//! PARAM_REQUEST_READ on the channel it came in on). Owns no I/O and no clock.

use depthhold::link::MavMessage;
use std::collections::VecDeque;

/// What a message is, for the stall fault.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// A periodic stream (HEARTBEAT included): silenced by a stall.
    Stream,
    /// An answer to a request, or an event (STATUSTEXT, PARAM_VALUE): never silenced.
    Reply,
}

/// Who a message goes to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum To {
    /// Every client the router names for it (by its target, or all for a broadcast).
    Routed,
    /// Only the clients of this (system, component): the answer to its request.
    Asker(u8, u8),
}

/// A message leaving the vehicle, and who it is for.
#[derive(Debug, Clone, PartialEq)]
pub struct Outgoing {
    pub msg: MavMessage,
    pub to: To,
}

/// Messages waiting for their release time.
#[derive(Debug, Clone, Default)]
pub struct OutputStage {
    queue: VecDeque<(u64, Outgoing)>,
    last_release_us: u64,
    stall_until_us: Option<u64>,
}

impl OutputStage {
    /// Start a telemetry stall of `seconds` at `now_us` (0 or less ends one in progress).
    pub fn stall(&mut self, now_us: u64, seconds: f32) {
        self.stall_until_us = (seconds > 0.0).then(|| now_us + (f64::from(seconds) * 1e6) as u64);
    }

    /// Whether a stall is in progress at `now_us`.
    pub fn stalled(&self, now_us: u64) -> bool {
        self.stall_until_us.is_some_and(|end| now_us < end)
    }

    /// If a stall was in progress and is over at `now_us`, forget it and say so (the vehicle
    /// then returns SIM_TLM_STALL to 0).
    pub fn stall_ended(&mut self, now_us: u64) -> bool {
        match self.stall_until_us {
            Some(end) if now_us >= end => {
                self.stall_until_us = None;
                true
            }
            _ => false,
        }
    }

    /// Queue `msg` created at `now_us`, to go out `latency_us` later (never before a message
    /// queued earlier). A stream message during a stall is dropped.
    pub fn push(&mut self, now_us: u64, latency_us: u64, kind: Kind, msg: MavMessage, to: To) {
        if kind == Kind::Stream && self.stalled(now_us) {
            return;
        }
        let release = (now_us + latency_us).max(self.last_release_us);
        self.last_release_us = release;
        self.queue.push_back((release, Outgoing { msg, to }));
    }

    /// Move every message due at `now_us` to `out`, in order.
    pub fn release(&mut self, now_us: u64, out: &mut Vec<Outgoing>) {
        while self.queue.front().is_some_and(|(t, _)| *t <= now_us) {
            if let Some((_, m)) = self.queue.pop_front() {
                out.push(m);
            }
        }
    }

    /// Messages waiting.
    pub fn pending(&self) -> usize {
        self.queue.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use depthhold::link::dialect::{MavState, SYSTEM_TIME_DATA};
    use depthhold::link::messages::companion_heartbeat;

    fn tagged(t: u32) -> MavMessage {
        MavMessage::SYSTEM_TIME(SYSTEM_TIME_DATA {
            time_unix_usec: 0,
            time_boot_ms: t,
        })
    }

    fn released(stage: &mut OutputStage, now: u64) -> Vec<u32> {
        let mut out = Vec::new();
        stage.release(now, &mut out);
        out.iter()
            .map(|o| match &o.msg {
                MavMessage::SYSTEM_TIME(s) => s.time_boot_ms,
                _ => u32::MAX,
            })
            .collect()
    }

    #[test]
    fn no_latency_goes_out_at_once() {
        let mut s = OutputStage::default();
        s.push(10, 0, Kind::Stream, tagged(1), To::Routed);
        s.push(10, 0, Kind::Reply, tagged(2), To::Routed);
        assert_eq!(released(&mut s, 10), [1, 2]);
        assert_eq!(s.pending(), 0);
    }

    #[test]
    fn latency_delays_in_order_even_when_it_shrinks() {
        let mut s = OutputStage::default();
        s.push(0, 100_000, Kind::Stream, tagged(1), To::Routed);
        s.push(5_000, 0, Kind::Stream, tagged(2), To::Routed);
        assert!(released(&mut s, 99_999).is_empty());
        assert_eq!(released(&mut s, 100_000), [1, 2]);
    }

    #[test]
    fn a_stall_silences_streams_not_replies_and_ends() {
        let mut s = OutputStage::default();
        s.stall(1_000_000, 2.0);
        assert!(s.stalled(1_000_000));
        s.push(1_500_000, 0, Kind::Stream, tagged(1), To::Routed);
        s.push(1_500_000, 0, Kind::Reply, tagged(2), To::Routed);
        assert_eq!(released(&mut s, 1_500_000), [2]);
        assert!(!s.stall_ended(2_999_999));
        assert!(s.stall_ended(3_000_000));
        assert!(!s.stall_ended(3_000_001), "reported once");
        s.push(
            3_000_000,
            0,
            Kind::Stream,
            companion_heartbeat(MavState::MAV_STATE_ACTIVE),
            To::Routed,
        );
        assert_eq!(s.pending(), 1);
        s.stall(4_000_000, 5.0);
        s.stall(4_100_000, 0.0);
        assert!(!s.stalled(4_100_000), "0 ends a stall");
    }
}
