//! One direction of a simulated serial line, without I/O: how many bytes it may carry by now
//! (a baud in 8N1 framing, ten bits a byte, times the speed-up of the vehicle time it serves)
//! and what a long cable does to them (a flipped bit, a lost byte). The relay (`mod.rs`) moves
//! the bytes; this decides how many and in what state.

use crate::rng::Rng;

/// Bits on the wire per byte: a start bit, eight data bits, a stop bit (8N1).
pub const BITS_PER_BYTE: f64 = 10.0;

/// Seconds of the line a late wake-up may still send at once.
pub const CREDIT_S: f64 = 0.05;

/// How a line behaves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineSpec {
    /// Bits per second of vehicle time; 0 = unlimited (a USB CDC link).
    pub baud: u32,
    /// Vehicle seconds per wall second (an autopilot sped up S times needs S × baud).
    pub speedup: f64,
    /// Chance of each data bit arriving flipped.
    pub bit_error_rate: f64,
    /// Chance of each byte being lost.
    pub byte_loss: f64,
}

impl LineSpec {
    /// Bytes per wall second, `None` when unlimited.
    pub fn bytes_per_s(&self) -> Option<f64> {
        (self.baud > 0).then(|| f64::from(self.baud) / BITS_PER_BYTE * self.speedup)
    }
}

/// The budget of one direction: a byte may go once the line has had its ten bit times since
/// the last one. Credit never exceeds `burst` bytes or [`CREDIT_S`] of the line, whichever
/// is more, so an idle line does not save up a second's worth and then flood, and a relay
/// woken late (a loaded machine) still carries the baud.
#[derive(Debug, Clone)]
pub struct Pacer {
    rate: Option<f64>,
    credit: f64,
    burst: f64,
    last: Option<f64>,
}

impl Pacer {
    /// Credit at most `burst` bytes (a UART's FIFO: 16 to 64).
    pub fn new(spec: &LineSpec, burst: usize) -> Self {
        let rate = spec.bytes_per_s();
        Self {
            rate,
            credit: 0.0,
            burst: (burst as f64).max(rate.unwrap_or(0.0) * CREDIT_S),
            last: None,
        }
    }

    /// Bytes the line may carry now (wall time `now`, seconds), at most `wanted`; the caller
    /// sends them and calls [`Self::spend`].
    pub fn allowed(&mut self, now: f64, wanted: usize) -> usize {
        let Some(rate) = self.rate else {
            return wanted;
        };
        if let Some(last) = self.last {
            self.credit = (self.credit + (now - last).max(0.0) * rate).min(self.burst);
        }
        self.last = Some(now);
        (self.credit.floor() as usize).min(wanted)
    }

    pub fn spend(&mut self, n: usize) {
        if self.rate.is_some() {
            self.credit -= n as f64;
        }
    }

    /// Wall seconds until `n` more bytes are allowed (0 when unlimited or already allowed).
    pub fn wait_for(&self, n: usize) -> f64 {
        match self.rate {
            Some(rate) => ((n as f64 - self.credit) / rate).max(0.0),
            None => 0.0,
        }
    }
}

/// What a line did to the bytes it carried, since start.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Impairments {
    pub bits_flipped: u64,
    pub bytes_lost: u64,
}

/// The cable: flips bits and loses bytes at the spec's rates, seeded (a run repeats).
#[derive(Debug, Clone)]
pub struct Cable {
    rng: Rng,
    bit_error_rate: f64,
    byte_loss: f64,
    pub done: Impairments,
}

impl Cable {
    pub fn new(spec: &LineSpec, seed: u64) -> Self {
        Self {
            rng: Rng::new(seed),
            bit_error_rate: spec.bit_error_rate,
            byte_loss: spec.byte_loss,
            done: Impairments::default(),
        }
    }

    /// `bytes` as they arrive at the far end (fewer when some were lost).
    pub fn carry(&mut self, bytes: &[u8], out: &mut Vec<u8>) {
        if self.bit_error_rate <= 0.0 && self.byte_loss <= 0.0 {
            out.extend_from_slice(bytes);
            return;
        }
        for &b in bytes {
            if self.byte_loss > 0.0 && self.rng.chance(self.byte_loss) {
                self.done.bytes_lost += 1;
                continue;
            }
            let mut b = b;
            if self.bit_error_rate > 0.0 {
                for bit in 0..8 {
                    if self.rng.chance(self.bit_error_rate) {
                        b ^= 1 << bit;
                        self.done.bits_flipped += 1;
                    }
                }
            }
            out.push(b);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(baud: u32, speedup: f64) -> LineSpec {
        LineSpec {
            baud,
            speedup,
            bit_error_rate: 0.0,
            byte_loss: 0.0,
        }
    }

    /// Over ten seconds, the pacer lets through baud / 10 bytes a second, whatever the step
    /// (a relay woken every half millisecond, or late, every 13 to 40 ms).
    #[test]
    fn a_57600_baud_line_carries_5760_bytes_a_second() {
        for step in [0.0005, 0.001, 0.004, 0.013, 0.04] {
            let mut p = Pacer::new(&spec(57_600, 1.0), 64);
            let mut sent = 0;
            let mut t = 0.0;
            p.allowed(t, 0);
            while t < 10.0 {
                t += step;
                let n = p.allowed(t, 10_000);
                p.spend(n);
                sent += n;
            }
            let per_s = sent as f64 / t;
            assert!((per_s - 5760.0).abs() < 10.0, "step {step}: {per_s} B/s");
        }
    }

    #[test]
    fn speedup_scales_the_wall_rate_and_idle_time_saves_no_more_than_50_ms() {
        let mut p = Pacer::new(&spec(115_200, 4.0), 64);
        assert_eq!(spec(115_200, 4.0).bytes_per_s(), Some(46_080.0));
        p.allowed(0.0, 0);
        let n = p.allowed(5.0, 100_000);
        assert_eq!(n, 2304, "an idle line sends 50 ms of 46 080 B/s, not 5 s");
        p.spend(n);
        let n = p.allowed(5.01, 100_000);
        assert!((n as i64 - 461).abs() <= 1, "{n}: 10 ms at 4 × 11 520 B/s");
        p.spend(n);
        assert!(p.wait_for(1000) > 0.0);
        // A slow line still sends a FIFO's worth at once.
        let mut slow = Pacer::new(&spec(300, 1.0), 64);
        slow.allowed(0.0, 0);
        assert_eq!(slow.allowed(10.0, 1000), 64);
    }

    #[test]
    fn unlimited_lets_everything_through() {
        let mut p = Pacer::new(&spec(0, 1.0), 64);
        assert_eq!(p.allowed(0.0, 12_345), 12_345);
        assert_eq!(p.wait_for(1_000_000), 0.0);
    }

    #[test]
    fn the_cable_flips_and_loses_at_its_rates() {
        let s = LineSpec {
            bit_error_rate: 1e-3,
            byte_loss: 1e-3,
            ..spec(57_600, 1.0)
        };
        let mut c = Cable::new(&s, 7);
        let bytes = vec![0u8; 1_000_000];
        let mut out = Vec::new();
        c.carry(&bytes, &mut out);
        assert_eq!(out.len() as u64 + c.done.bytes_lost, 1_000_000);
        assert!((800..1200).contains(&c.done.bytes_lost), "{:?}", c.done);
        assert!(
            (7_000..9_000).contains(&c.done.bits_flipped),
            "{:?}",
            c.done
        );
        let flipped: u64 = out.iter().map(|b| u64::from(b.count_ones())).sum();
        assert_eq!(flipped, c.done.bits_flipped);
        let mut clean = Cable::new(&spec(57_600, 1.0), 7);
        let mut out = Vec::new();
        clean.carry(&[1, 2, 3], &mut out);
        assert_eq!(out, [1, 2, 3]);
    }
}
