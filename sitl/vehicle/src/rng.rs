//! The simulator's one random-number generator: xoshiro256** seeded through SplitMix64, with
//! uniform and Gaussian (a 128-layer ziggurat) draws. Everything random in the SITL (sensor noise, dropout,
//! disturbance moments) draws from a `Rng` made from a seed, so a seed names a run.
//!
//! Bit-for-bit reproducibility across machines: the generator is integer arithmetic, and the
//! Gaussian transform uses only IEEE-754 `+ − × ÷` and `sqrt` (correctly rounded everywhere) —
//! its tables, exponential and logarithm are evaluated here by series rather than by the
//! platform's libm, whose last bit differs between C libraries. Owns nothing else; touches no clock or OS entropy.

use std::f64::consts::{LN_2, SQRT_2};
use std::sync::OnceLock;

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

/// xoshiro256** (Blackman & Vigna 2018).
#[derive(Debug, Clone)]
pub struct Rng {
    s: [u64; 4],
    /// The Gaussian's tables, looked up once here rather than at every draw.
    ziggurat: &'static Ziggurat,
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
            ziggurat: ziggurat(),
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

    /// Standard normal deviate (mean 0, variance 1) by the ziggurat of Marsaglia & Tsang
    /// (2000) in Doornik's form (2005): one 64-bit draw picks a layer (its 7 low bits) and a
    /// signed point across it (its 53 high bits); 98.8 % of draws end there, the rest test the
    /// wedge against the density or draw from the tail beyond [`ZIGGURAT_R`].
    #[inline(always)]
    pub fn gaussian(&mut self) -> f64 {
        let (layer, u, x) = self.ziggurat_point();
        if x.abs() < self.ziggurat.x[layer + 1] {
            return x;
        }
        self.gaussian_edge(layer, u, x)
    }

    /// One draw's layer, its signed point u ∈ [−1, 1) and x = u · the layer's edge.
    #[inline(always)]
    fn ziggurat_point(&mut self) -> (usize, f64, f64) {
        let bits = self.next_u64();
        let layer = (bits & 0x7f) as usize;
        let u = (bits >> 11) as f64 * (2.0 / (1u64 << 53) as f64) - 1.0;
        (layer, u, u * self.ziggurat.x[layer])
    }

    /// The 1.2 % of draws that land outside a layer's rectangle: the base layer's tail, or a
    /// wedge tested against the density (rejected points draw again from the start).
    #[cold]
    #[inline(never)]
    fn gaussian_edge(&mut self, mut layer: usize, mut u: f64, mut x: f64) -> f64 {
        let z = self.ziggurat;
        loop {
            if layer == 0 {
                return self.gaussian_tail(u < 0.0);
            }
            let y = z.f[layer] + self.uniform() * (z.f[layer + 1] - z.f[layer]);
            if y < exp(-0.5 * x * x) {
                return x;
            }
            (layer, u, x) = self.ziggurat_point();
            if x.abs() < z.x[layer + 1] {
                return x;
            }
        }
    }

    /// A deviate beyond ±[`ZIGGURAT_R`] (Marsaglia 1964).
    fn gaussian_tail(&mut self, negative: bool) -> f64 {
        loop {
            let x = -ln(1.0 - self.uniform()) / ZIGGURAT_R;
            let y = -ln(1.0 - self.uniform());
            if 2.0 * y >= x * x {
                let z = ZIGGURAT_R + x;
                return if negative { -z } else { z };
            }
        }
    }

    /// Normal deviate with standard deviation `std` (0 gives exactly 0, still consuming a draw).
    #[inline]
    pub fn normal(&mut self, std: f64) -> f64 {
        std * self.gaussian()
    }
}

/// Where the ziggurat's tail begins, and the area of each of its 128 layers (Marsaglia & Tsang
/// 2000, for the unnormalised density e^(−x²/2)).
const ZIGGURAT_R: f64 = 3.442_619_855_899;
const ZIGGURAT_AREA: f64 = 9.912_563_035_262_17e-3;
const LAYERS: usize = 128;

/// The layers' edges x[i] (x[0] = area / f(r) for the base layer and its tail, x[1] = r,
/// falling to x[128] = 0) and the density at each, f[i] = e^(−x[i]²/2).
struct Ziggurat {
    x: [f64; LAYERS + 1],
    f: [f64; LAYERS + 1],
}

impl std::fmt::Debug for Ziggurat {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Ziggurat { .. }")
    }
}

fn ziggurat() -> &'static Ziggurat {
    static TABLES: OnceLock<Ziggurat> = OnceLock::new();
    TABLES.get_or_init(|| {
        let density = |x: f64| exp(-0.5 * x * x);
        let mut x = [0.0; LAYERS + 1];
        x[0] = ZIGGURAT_AREA / density(ZIGGURAT_R);
        x[1] = ZIGGURAT_R;
        for i in 1..LAYERS - 1 {
            // Each layer has the same area: x[i] (f(x[i+1]) − f(x[i])) = area.
            x[i + 1] = (-2.0 * ln(ZIGGURAT_AREA / x[i] + density(x[i]))).sqrt();
        }
        x[LAYERS] = 0.0;
        let mut f = [0.0; LAYERS + 1];
        for (f, x) in f.iter_mut().zip(&x) {
            *f = density(*x);
        }
        Ziggurat { x, f }
    })
}

/// 1/k!, k = 0..=13: the Taylor series of [`exp`].
const INV_FACTORIAL: [f64; 14] = {
    let mut c = [1.0; 14];
    let mut k = 1;
    while k < 14 {
        c[k] = c[k - 1] / k as f64;
        k += 1;
    }
    c
};

/// e^x for x ≤ 0 down to the smallest normal result (`0` below), by x = k ln 2 + r,
/// |r| ≤ ½ ln 2, and the Taylor series of e^r. Accurate to a few ulp.
pub(crate) fn exp(x: f64) -> f64 {
    debug_assert!(x <= 0.0);
    if x < -708.0 {
        return 0.0;
    }
    // ln 2 in two parts, the first with zeros in its low bits so that k·LN2_HI is exact.
    const LN2_HI: f64 = 6.931_471_803_691_238e-1;
    const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
    let k = (x / LN_2).round();
    let r = (x - k * LN2_HI) - k * LN2_LO;
    let mut series = 0.0;
    for c in INV_FACTORIAL.iter().rev() {
        series = series * r + c;
    }
    series * f64::from_bits(((k as i64 + 1023) as u64) << 52)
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
    fn portable_exp_agrees_with_libm() {
        let mut rng = Rng::new(11);
        for _ in 0..10_000 {
            let x = -40.0 * rng.uniform();
            let (mine, libm) = (exp(x), x.exp());
            assert!((mine - libm).abs() <= 4.0 * f64::EPSILON * libm, "e^{x}");
        }
        assert_eq!(exp(0.0), 1.0);
        assert_eq!(exp(-1000.0), 0.0);
    }

    #[test]
    fn the_ziggurat_layers_have_equal_areas_and_close_at_zero() {
        let z = ziggurat();
        for i in 1..LAYERS - 1 {
            let area = z.x[i] * (z.f[i + 1] - z.f[i]);
            assert!((area - ZIGGURAT_AREA).abs() < 1e-15, "layer {i}: {area}");
        }
        // The top layer's own recursion lands on 0 (to the accuracy of the published r).
        let top = z.x[LAYERS - 1] * (1.0 - z.f[LAYERS - 1]);
        assert!((top - ZIGGURAT_AREA).abs() < 1e-9, "top layer {top}");
    }

    #[test]
    fn uniform_and_gaussian_have_the_right_moments() {
        let mut rng = Rng::new(1);
        // A million draws: the bounds below are six standard errors or more.
        let n = 1_000_000;
        let (mut sum_u, mut sum_g, mut sum_g2) = (0.0, 0.0, 0.0);
        let mut within = [0usize; 3];
        let mut beyond_r = 0usize;
        for _ in 0..n {
            let u = rng.uniform();
            assert!((0.0..1.0).contains(&u));
            sum_u += u;
            let g = rng.gaussian();
            sum_g += g;
            sum_g2 += g * g;
            beyond_r += usize::from(g.abs() > ZIGGURAT_R);
            for (k, count) in within.iter_mut().enumerate() {
                *count += usize::from(g.abs() < (k + 1) as f64);
            }
        }
        let n = n as f64;
        assert!((sum_u / n - 0.5).abs() < 0.005);
        assert!((sum_g / n).abs() < 0.01);
        assert!((sum_g2 / n - 1.0).abs() < 0.01);
        // The normal's mass within 1, 2 and 3 standard deviations.
        for (count, mass) in within.iter().zip([0.682_69, 0.954_50, 0.997_30]) {
            assert!(
                (*count as f64 / n - mass).abs() < 0.003,
                "{count} vs {mass}"
            );
        }
        // The tail beyond r = 3.4426 holds 5.76e-4 of the mass: 576 ± 24 of a million.
        assert!((450..700).contains(&beyond_r), "{beyond_r} beyond r");
    }
}
