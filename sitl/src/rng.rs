//! The simulator's one random-number generator: xoshiro256** seeded through SplitMix64, with
//! uniform and Gaussian (Box–Muller) draws. Everything random in the SITL (sensor noise, dropout,
//! disturbance moments) draws from a `Rng` made from a seed, so a seed names a run.
//!
//! Bit-for-bit reproducibility across machines: the generator is integer arithmetic, and the
//! Gaussian transform uses only IEEE-754 `+ − × ÷` and `sqrt` (correctly rounded everywhere) —
//! its logarithm and sine/cosine are evaluated here by series rather than by the platform's libm,
//! whose last bit differs between C libraries. Owns nothing else; touches no clock or OS entropy.

use std::f64::consts::{FRAC_PI_2, LN_2, SQRT_2};

/// SplitMix64 (Steele, Lea & Flood 2014): used to expand a 64-bit seed into generator state.
#[derive(Debug, Clone)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    pub fn new(seed: u64) -> Self {
        Self { state: seed }
    }

    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
}

/// xoshiro256** (Blackman & Vigna 2018) with a cached second Box–Muller deviate.
#[derive(Debug, Clone)]
pub struct Rng {
    s: [u64; 4],
    spare_gaussian: Option<f64>,
}

impl Rng {
    /// A generator whose whole future is fixed by `seed`.
    pub fn new(seed: u64) -> Self {
        let mut mix = SplitMix64::new(seed);
        let s = [
            mix.next_u64(),
            mix.next_u64(),
            mix.next_u64(),
            mix.next_u64(),
        ];
        Self::from_state(s)
    }

    /// An independent stream `stream` of the run named by `seed` (one per sensor, one per noise
    /// source), so that switching one source on or off does not shift the draws of another.
    pub fn stream(seed: u64, stream: u64) -> Self {
        let mut mix = SplitMix64::new(stream ^ 0xD1B5_4A32_D192_ED03);
        Self::new(seed ^ mix.next_u64())
    }

    /// A generator with the raw state `s` (not all zero; an all-zero state is replaced by the
    /// state of seed 0, since xoshiro would otherwise emit zeros forever).
    pub fn from_state(s: [u64; 4]) -> Self {
        if s == [0; 4] {
            return Self::new(0);
        }
        Self {
            s,
            spare_gaussian: None,
        }
    }

    pub fn next_u64(&mut self) -> u64 {
        let result = self.s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = self.s[1] << 17;
        self.s[2] ^= self.s[0];
        self.s[3] ^= self.s[1];
        self.s[1] ^= self.s[2];
        self.s[0] ^= self.s[3];
        self.s[2] ^= t;
        self.s[3] = self.s[3].rotate_left(45);
        result
    }

    /// Uniform on [0, 1) with 53 random bits.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform on [lo, hi).
    pub fn uniform_range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// True with probability `p` (p ≤ 0: never, p ≥ 1: always).
    pub fn chance(&mut self, p: f64) -> bool {
        self.uniform() < p
    }

    /// Standard normal deviate (mean 0, variance 1) by the Box–Muller transform.
    pub fn gaussian(&mut self) -> f64 {
        if let Some(z) = self.spare_gaussian.take() {
            return z;
        }
        let u1 = 1.0 - self.uniform(); // (0, 1]: ln never sees 0
        let u2 = self.uniform();
        let radius = (-2.0 * ln(u1)).sqrt();
        let (sin, cos) = sin_cos_turns(u2);
        self.spare_gaussian = Some(radius * sin);
        radius * cos
    }

    /// Normal deviate with standard deviation `std` (0 gives exactly 0, still consuming a draw).
    pub fn normal(&mut self, std: f64) -> f64 {
        std * self.gaussian()
    }
}

/// 1/(2k + 1), k = 0..=12: the atanh series of [`ln`].
const INV_ODD: [f64; 13] = {
    let mut c = [0.0; 13];
    let mut k = 0;
    while k < 13 {
        c[k] = 1.0 / (2 * k + 1) as f64;
        k += 1;
    }
    c
};

/// 1/((2k + 2)(2k + 3)) and 1/((2k + 1)(2k + 2)), k = 0..13: the nested Taylor series of
/// [`sin_cos_turns`] (multiplies instead of divisions: the draws cost a third as much).
const INV_SIN_STEP: [f64; 13] = {
    let mut c = [0.0; 13];
    let mut k = 0;
    while k < 13 {
        c[k] = 1.0 / ((2 * k + 2) * (2 * k + 3)) as f64;
        k += 1;
    }
    c
};
const INV_COS_STEP: [f64; 13] = {
    let mut c = [0.0; 13];
    let mut k = 0;
    while k < 13 {
        c[k] = 1.0 / ((2 * k + 1) * (2 * k + 2)) as f64;
        k += 1;
    }
    c
};

/// Natural logarithm of a positive, finite, normal `x`, by exponent split and the atanh series
/// ln m = 2 atanh((m − 1)/(m + 1)) on m ∈ [√½, √2]. Accurate to a few ulp.
pub(crate) fn ln(x: f64) -> f64 {
    debug_assert!(x > 0.0 && x.is_finite());
    let bits = x.to_bits();
    let mut exponent = ((bits >> 52) & 0x7ff) as i64 - 1023;
    let mut mantissa = f64::from_bits((bits & 0x000F_FFFF_FFFF_FFFF) | (1023u64 << 52));
    if mantissa > SQRT_2 {
        mantissa *= 0.5;
        exponent += 1;
    }
    let s = (mantissa - 1.0) / (mantissa + 1.0);
    let s2 = s * s;
    // Horner over 1 + s²/3 + s⁴/5 + … + s²⁴/25; |s| ≤ 0.1716 so the tail is below 1e-19.
    let mut series = 0.0;
    for c in INV_ODD.iter().rev() {
        series = series * s2 + c;
    }
    exponent as f64 * LN_2 + 2.0 * s * series
}

/// (sin 2πt, cos 2πt) for t ∈ [0, 1), by quadrant reduction (exact: t·4 and its integer part)
/// and Taylor series on [0, π/2).
pub(crate) fn sin_cos_turns(t: f64) -> (f64, f64) {
    let quarter_turns = t * 4.0;
    let quadrant = quarter_turns.floor();
    let angle = (quarter_turns - quadrant) * FRAC_PI_2;
    let a2 = angle * angle;
    // sin a = a Σ (−a²)^k/(2k+1)!, cos a = Σ (−a²)^k/(2k)!, 13 terms each: error < 1e-20.
    // Nested: 1 − a²/(2·3) (1 − a²/(4·5) (…)), each step a multiply by a constant reciprocal.
    let (mut sin_series, mut cos_series) = (0.0, 0.0);
    for (inv_sin, inv_cos) in INV_SIN_STEP.iter().zip(&INV_COS_STEP).rev() {
        sin_series = 1.0 - sin_series * a2 * inv_sin;
        cos_series = 1.0 - cos_series * a2 * inv_cos;
    }
    let (s, c) = (angle * sin_series, cos_series);
    match quadrant as i64 & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn xoshiro_matches_the_reference_sequence() {
        // Reference output of xoshiro256** from state {1, 2, 3, 4} (Vigna's C code).
        let mut rng = Rng::from_state([1, 2, 3, 4]);
        assert_eq!(rng.next_u64(), 11520);
        assert_eq!(rng.next_u64(), 0);
        assert_eq!(rng.next_u64(), 1_509_978_240);
        assert_eq!(rng.next_u64(), 1_215_971_899_390_074_240);
    }

    #[test]
    fn splitmix_matches_the_reference_sequence() {
        let mut mix = SplitMix64::new(0);
        assert_eq!(mix.next_u64(), 0xE220_A839_7B1D_CDAF);
        assert_eq!(mix.next_u64(), 0x6E78_9E6A_A1B9_65F4);
    }

    #[test]
    fn same_seed_same_stream_other_seed_other_stream() {
        let a: Vec<u64> = (0..8)
            .scan(Rng::new(42), |r, _| Some(r.next_u64()))
            .collect();
        let b: Vec<u64> = (0..8)
            .scan(Rng::new(42), |r, _| Some(r.next_u64()))
            .collect();
        let c: Vec<u64> = (0..8)
            .scan(Rng::new(43), |r, _| Some(r.next_u64()))
            .collect();
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert_ne!(Rng::stream(42, 0).next_u64(), Rng::stream(42, 1).next_u64());
    }

    #[test]
    fn portable_ln_agrees_with_libm() {
        let mut rng = Rng::new(7);
        for _ in 0..10_000 {
            let x = 1.0 - rng.uniform();
            let (mine, libm) = (ln(x), x.ln());
            assert!((mine - libm).abs() <= 4.0 * f64::EPSILON * libm.abs().max(1.0));
        }
        assert_eq!(ln(1.0), 0.0);
        assert!((ln(1e300) - 1e300f64.ln()).abs() < 1e-12);
    }

    #[test]
    fn portable_sin_cos_agree_with_libm() {
        for i in 0..4096 {
            let t = i as f64 / 4096.0;
            let (s, c) = sin_cos_turns(t);
            // τ·t itself rounds (≈ 4e-16 near π), so compare to within that.
            let a = std::f64::consts::TAU * t;
            assert!((s - a.sin()).abs() < 1e-15, "sin at {t}");
            assert!((c - a.cos()).abs() < 1e-15, "cos at {t}");
        }
    }

    #[test]
    fn uniform_and_gaussian_have_the_right_moments() {
        let mut rng = Rng::new(1);
        let n = 200_000;
        let (mut sum_u, mut sum_g, mut sum_g2) = (0.0, 0.0, 0.0);
        for _ in 0..n {
            let u = rng.uniform();
            assert!((0.0..1.0).contains(&u));
            sum_u += u;
            let g = rng.gaussian();
            sum_g += g;
            sum_g2 += g * g;
        }
        let n = n as f64;
        assert!((sum_u / n - 0.5).abs() < 0.005);
        assert!((sum_g / n).abs() < 0.01);
        assert!((sum_g2 / n - 1.0).abs() < 0.01);
    }
}
