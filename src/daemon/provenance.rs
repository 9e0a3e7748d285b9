//! Is this frame really the autopilot's? A second program can claim the autopilot's (sysid,
//! compid) on a link that carries several sources (a router, a shared serial bus, TCP through
//! a forwarder), where the transport cannot tell them apart by address. Two signs give it
//! away, and a frame showing either is dropped before anything uses it:
//! - **sequence**: the autopilot numbers its frames on our link one by one (ArduPilot keeps a
//!   counter per channel), so the next frame's `seq` is the last one's + 1, or a little more
//!   after losses ([`SEQ_GAP_MAX`]); a frame behind, repeated, or far ahead is another source's;
//! - **time**: its `time_boot_ms` runs forward with the vehicle's clock: never more than
//!   [`BACK_MS`] behind the newest accepted stamp (streams are stamped at slightly different
//!   moments), never further ahead than the wall time since then allows at the measured pace
//!   of vehicle time.
//!
//! Losses: a timed frame whose counter jumped further ahead than [`SEQ_GAP_MAX`] is still the
//! autopilot's when its clock moved on by at least [`MS_PER_LOST_FRAME`] per frame skipped —
//! a congested or noisy serial line loses runs of frames, and the time they took comes with
//! them; a second source interleaved with the autopilot cannot show that time, so it is still
//! caught. Otherwise, frames whose time continues the clock but whose counter jumped start a
//! new sequence once [`RESYNC_CHAIN`] of them follow one another in
//! order, or after [`RESYNC_SILENCE`] without an accepted frame (a stall); after
//! [`REBOOT_SILENCE`] any timed frame does (the autopilot rebooted: its clock and counter
//! restarted). An impostor that does not keep the autopilot's clock cannot take over.
//!
//! Suspicious frames are counted and reported at most once per [`REPORT_EVERY`]. This finds an
//! impostor that does not know the autopilot's counter and clock; one that reads and mimics
//! them is stopped only by MAVLink 2 signing. Pure: the caller passes wall time and the pace.

use mavlink::MavHeader;
use mavlink::dialects::ardupilotmega::MavMessage;

/// Largest forward step of the sequence accepted as frames lost in between.
pub const SEQ_GAP_MAX: u8 = 16;
/// Vehicle milliseconds each frame skipped by a forward jump of the counter must account for
/// (an autopilot sends at most ~300 frames a second on a link, 3 ms apart: 1 ms is lenient).
pub const MS_PER_LOST_FRAME: f64 = 1.0;
/// Largest forward jump taken as a loss rather than as behind (the rest of the 256 is).
pub const LOSS_MAX: u8 = 200;
/// How far behind the newest accepted `time_boot_ms` a stamp may be (ms).
pub const BACK_MS: f64 = 250.0;
/// Slack on the forward bound of `time_boot_ms` (ms), for jitter of the wall clock.
pub const AHEAD_SLACK_MS: f64 = 500.0;
/// Frames in sequence among themselves (and on the clock) that start a new sequence.
pub const RESYNC_CHAIN: u32 = 3;
/// Wall seconds without an accepted frame after which a frame continuing the clock starts a
/// new sequence.
pub const RESYNC_SILENCE: f64 = 0.5;
/// Wall seconds without an accepted frame after which any timed frame does (a reboot).
pub const REBOOT_SILENCE: f64 = 3.0;
/// Shortest wall time between two reports.
pub const REPORT_EVERY: f64 = 10.0;

/// The `time_boot_ms` of the messages that carry one.
pub fn time_boot_ms(msg: &MavMessage) -> Option<u32> {
    Some(match msg {
        MavMessage::ATTITUDE(m) => m.time_boot_ms,
        MavMessage::ATTITUDE_QUATERNION(m) => m.time_boot_ms,
        MavMessage::SCALED_PRESSURE(m) => m.time_boot_ms,
        MavMessage::SCALED_PRESSURE2(m) => m.time_boot_ms,
        MavMessage::SCALED_PRESSURE3(m) => m.time_boot_ms,
        MavMessage::GLOBAL_POSITION_INT(m) => m.time_boot_ms,
        MavMessage::LOCAL_POSITION_NED(m) => m.time_boot_ms,
        MavMessage::SYSTEM_TIME(m) => m.time_boot_ms,
        MavMessage::RC_CHANNELS(m) => m.time_boot_ms,
        MavMessage::SCALED_IMU(m) => m.time_boot_ms,
        MavMessage::SCALED_IMU2(m) => m.time_boot_ms,
        MavMessage::NAMED_VALUE_FLOAT(m) => m.time_boot_ms,
        _ => return None,
    })
}

/// What to do with one of the autopilot's frames.
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict {
    Accept,
    /// Dropped; `report` is the sentence for the log and the ground station when one is due.
    Drop {
        report: Option<String>,
    },
}

/// The autopilot's sequence and clock as accepted so far.
#[derive(Debug, Clone, Default)]
pub struct Provenance {
    seq: Option<u8>,
    /// Newest accepted `time_boot_ms` and the wall time it came.
    clock: Option<(f64, f64)>,
    /// Wall time of the last accepted frame, and of the last accepted timed one.
    accepted_at: Option<f64>,
    timed_accepted_at: Option<f64>,
    /// A new sequence in the making: the last refused frame that kept the clock, and how
    /// many such frames in a row followed one another.
    candidate: Option<(u8, u32)>,
    dropped: u64,
    unreported: u64,
    last_report: Option<f64>,
}

impl Provenance {
    /// Forget everything (another autopilot was adopted).
    pub fn reset(&mut self) {
        *self = Self {
            dropped: self.dropped,
            ..Self::default()
        };
    }

    /// Frames dropped since start.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Judge a frame of the autopilot received at `wall`; `pace` is the measured vehicle
    /// seconds per wall second (`None` until measured).
    pub fn judge(
        &mut self,
        wall: f64,
        h: &MavHeader,
        msg: &MavMessage,
        pace: Option<f64>,
    ) -> Verdict {
        let ms = time_boot_ms(msg).map(f64::from);
        let silence = self.accepted_at.map_or(f64::INFINITY, |t| wall - t);
        // The autopilot's untimed frames (HEARTBEAT) may go on being accepted while its
        // timed ones are all refused: a reboot shorter than REBOOT_SILENCE restarts the
        // clock behind the last one. Timed silence that long lets a timed frame start afresh.
        let timed_silence = self.timed_accepted_at.map_or(f64::INFINITY, |t| wall - t);
        let time_ok = |clock: Option<(f64, f64)>| match (ms, clock) {
            (Some(ms), Some((last, at))) => {
                let factor = pace.map_or(crate::daemon::clock::PACE_MAX, |p| 2.0 * p.max(1.0));
                ms >= last - BACK_MS && ms <= last + (wall - at) * 1000.0 * factor + AHEAD_SLACK_MS
            }
            _ => true,
        };
        let follows = |last: u8| (1..=SEQ_GAP_MAX).contains(&h.sequence.wrapping_sub(last));
        // A longer run lost, with the time it took: only for a timed frame ahead of the clock.
        let lost_run = |last: u8, clock: Option<(f64, f64)>| {
            let gap = h.sequence.wrapping_sub(last);
            match (ms, clock) {
                (Some(ms), Some((last_ms, _))) => {
                    (1..=LOSS_MAX).contains(&gap)
                        && ms - last_ms >= f64::from(gap - 1) * MS_PER_LOST_FRAME
                }
                _ => false,
            }
        };
        let restart = silence >= REBOOT_SILENCE
            || (ms.is_some() && self.clock.is_some() && timed_silence >= REBOOT_SILENCE);
        let accept = if restart {
            // Nothing accepted for long (or ever): any timed frame starts afresh; an untimed
            // one only when there is no clock to continue.
            ms.is_some() || self.clock.is_none()
        } else if !time_ok(self.clock) {
            false
        } else if self
            .seq
            .is_none_or(|last| follows(last) || lost_run(last, self.clock))
        {
            true
        } else {
            let chain = match self.candidate {
                Some((c, n)) if follows(c) => n + 1,
                _ => 1,
            };
            self.candidate = Some((h.sequence, chain));
            chain >= RESYNC_CHAIN || (silence >= RESYNC_SILENCE && ms.is_some())
        };
        if !accept {
            return self.dropped_frame(wall, h);
        }
        if restart {
            self.clock = None;
        }
        if ms.is_some() {
            self.timed_accepted_at = Some(wall);
        }
        self.seq = Some(h.sequence);
        self.candidate = None;
        self.accepted_at = Some(wall);
        if let Some(ms) = ms
            && self.clock.is_none_or(|(last, _)| ms >= last)
        {
            self.clock = Some((ms, wall));
        }
        Verdict::Accept
    }

    fn dropped_frame(&mut self, wall: f64, h: &MavHeader) -> Verdict {
        self.dropped += 1;
        self.unreported += 1;
        let due = self.last_report.is_none_or(|t| wall - t >= REPORT_EVERY);
        let report = due.then(|| {
            self.last_report = Some(wall);
            format!(
                "second source as the autopilot {}/{} (or a link that duplicates or reorders): {} frame(s) out of its sequence or clock dropped, not used",
                h.system_id,
                h.component_id,
                std::mem::take(&mut self.unreported),
            )
        });
        Verdict::Drop { report }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::messages::header;
    use mavlink::dialects::ardupilotmega as apm;

    fn attitude(ms: u32) -> MavMessage {
        MavMessage::ATTITUDE(apm::ATTITUDE_DATA {
            time_boot_ms: ms,
            ..apm::ATTITUDE_DATA::DEFAULT
        })
    }

    fn seq(s: u8) -> MavHeader {
        let mut h = header(1, 1);
        h.sequence = s;
        h
    }

    const PACE: Option<f64> = Some(1.0);

    #[test]
    fn the_autopilots_stream_passes_losses_included() {
        let mut p = Provenance::default();
        let mut s = 200u8;
        for i in 0..1000u32 {
            // Every 7th frame lost; the counter wraps.
            s = s.wrapping_add(if i % 7 == 0 { 2 } else { 1 });
            let wall = f64::from(i) * 0.02;
            assert_eq!(
                p.judge(wall, &seq(s), &attitude(5000 + i * 20), PACE),
                Verdict::Accept,
                "frame {i}"
            );
        }
        assert_eq!(p.dropped(), 0);
    }

    #[test]
    fn an_interleaved_impostor_is_dropped_and_reported_once() {
        let mut p = Provenance::default();
        let mut rng = 12345u32;
        let mut next = || {
            rng = rng.wrapping_mul(1_103_515_245).wrapping_add(12_345);
            rng >> 16
        };
        let (mut real, mut fused_fake, mut reports) = (0u8, 0, Vec::new());
        for i in 0..2000u32 {
            let wall = f64::from(i) * 0.01;
            real = real.wrapping_add(1);
            assert_eq!(
                p.judge(wall, &seq(real), &attitude(60_000 + i * 10), PACE),
                Verdict::Accept,
                "the autopilot's frame {i}"
            );
            // The impostor: its own counter guesses, its own clock (booted 40 s later).
            let fake = seq((next() & 0xff) as u8);
            match p.judge(wall + 0.005, &fake, &attitude(20_000 + i * 10), PACE) {
                Verdict::Accept => fused_fake += 1,
                Verdict::Drop { report } => reports.extend(report),
            }
        }
        assert_eq!(fused_fake, 0);
        assert_eq!(reports.len(), 2, "{reports:?}");
        assert!(reports[0].contains("1/1"), "{}", reports[0]);
        assert_eq!(p.dropped(), 2000);
    }

    #[test]
    fn after_a_stall_the_clock_continues_and_after_a_reboot_it_restarts() {
        let mut p = Provenance::default();
        for i in 0..10u8 {
            p.judge(
                f64::from(i) * 0.02,
                &seq(i),
                &attitude(10_000 + u32::from(i) * 20),
                PACE,
            );
        }
        // 2 s stall, many frames lost: the counter jumped, the clock continues.
        assert_eq!(
            p.judge(2.2, &seq(150), &attitude(12_200), PACE),
            Verdict::Accept
        );
        // A jump of 40 in the counter in too little time for 40 lost frames (20 ms): the
        // third in order after it resumes.
        for (i, s) in [191u8, 192, 193].into_iter().enumerate() {
            let v = p.judge(
                2.22 + i as f64 * 0.01,
                &seq(s),
                &attitude(12_220 + i as u32 * 10),
                PACE,
            );
            assert_eq!(
                v == Verdict::Accept,
                i == 2,
                "frame {i} after the burst: {v:?}"
            );
        }
        assert_eq!(
            p.judge(2.28, &seq(194), &attitude(12_280), PACE),
            Verdict::Accept
        );
        // A reboot: a frame with a restarted clock is dropped while the old one is recent...
        assert!(matches!(
            p.judge(3.0, &seq(0), &attitude(400), PACE),
            Verdict::Drop { .. }
        ));
        // ... and accepted once the autopilot has been silent for REBOOT_SILENCE.
        assert_eq!(
            p.judge(5.3, &seq(3), &attitude(2_500), PACE),
            Verdict::Accept
        );
        assert_eq!(
            p.judge(5.32, &seq(4), &attitude(2_520), PACE),
            Verdict::Accept
        );
    }

    /// A congested serial line loses runs of 20–60 frames (the autopilot's 150 a second):
    /// every frame after a run is accepted, none taken for a second source; and a second
    /// source on the same lossy line (its own counter and clock) is still dropped, every frame.
    #[test]
    fn runs_of_lost_frames_on_a_congested_line_are_losses_and_an_impostor_is_still_caught() {
        let mut p = Provenance::default();
        let (mut s, mut ms) = (0u8, 50_000.0_f64);
        let mut rng = 99u32;
        let mut fused = 0;
        for i in 0..3000u32 {
            let lost = if i % 50 == 49 { 20 + (i / 50) % 41 } else { 0 };
            // 150 frames a second: each frame, lost or not, takes 6.7 ms.
            s = s.wrapping_add(1 + lost as u8);
            ms += (1.0 + f64::from(lost)) * 6.7;
            assert_eq!(
                p.judge(ms / 1000.0, &seq(s), &attitude(ms as u32), PACE),
                Verdict::Accept,
                "frame {i} (after {lost} lost)"
            );
            if i >= 1000 {
                // From here an impostor too: a guessed counter, a clock booted 30 s later.
                rng = rng.wrapping_mul(1_103_515_245).wrapping_add(12_345);
                let fake = seq((rng >> 16) as u8);
                let fake_ms = (ms - 30_000.0) as u32;
                if p.judge(ms / 1000.0 + 0.001, &fake, &attitude(fake_ms), PACE) == Verdict::Accept
                {
                    fused += 1;
                }
            }
        }
        assert_eq!(fused, 0);
        assert_eq!(p.dropped(), 2000, "the impostor's frames, and only they");
    }

    #[test]
    fn untimed_frames_are_judged_by_their_sequence() {
        let mut p = Provenance::default();
        let hb = MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA::DEFAULT);
        assert_eq!(p.judge(0.0, &seq(10), &hb, PACE), Verdict::Accept);
        assert_eq!(
            p.judge(0.1, &seq(11), &attitude(100), PACE),
            Verdict::Accept
        );
        assert!(matches!(
            p.judge(0.2, &seq(11), &hb, PACE),
            Verdict::Drop { .. }
        ));
        assert!(matches!(
            p.judge(0.2, &seq(5), &hb, PACE),
            Verdict::Drop { .. }
        ));
        assert_eq!(p.judge(0.3, &seq(12), &hb, PACE), Verdict::Accept);
        // A clock far ahead of what 0.1 s of wall time allows at pace 1.
        assert!(matches!(
            p.judge(0.4, &seq(13), &attitude(90_000), PACE),
            Verdict::Drop { .. }
        ));
    }
}
