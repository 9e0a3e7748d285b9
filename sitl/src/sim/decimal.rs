//! Fixed-point decimals for the run's CSV, byte for byte what `format!("{v:.N}")` writes, at a
//! fraction of its cost: the value scaled by 10^N and rounded as an integer when that rounding
//! is certain, the standard formatter otherwise (ties, huge values, NaN, infinities). The
//! record of a 600 s run is 30 000 rows of 35 numbers; formatted by `{:.6}` it took longer than
//! the flight.

use std::io::Write as _;

const POW10: [f64; 10] = [1.0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9];

/// "00" "01" … "99": two digits per division.
const PAIRS: &[u8; 200] = b"\
0001020304050607080910111213141516171819\
2021222324252627282930313233343536373839\
4041424344454647484950515253545556575859\
6061626364656667686970717273747576777879\
8081828384858687888990919293949596979899";

/// Append `v` with `places` decimals (at most 9), as `{:.places}` would.
pub fn push_fixed(out: &mut Vec<u8>, v: f64, places: usize) {
    debug_assert!(places < POW10.len());
    let scaled = v.abs() * POW10[places];
    // Below 2^52 the scaled value has a fractional part to judge; its rounding error is at most
    // half an ulp of the product, so away from .5 by more than a safe margin the exact decimal
    // value rounds to the same integer. (NaN fails the comparison and takes the slow path.)
    if scaled < 4.0e15 {
        let whole = scaled as u64;
        let frac = scaled - whole as f64;
        let margin = 1e-6 + scaled * 4e-16;
        if (frac - 0.5).abs() > margin {
            let n = whole + u64::from(frac > 0.5);
            push_scaled(out, v.is_sign_negative(), n, places);
            return;
        }
    }
    let _ = write!(out, "{v:.places$}");
}

/// `n / 10^places` with its sign, every decimal written.
fn push_scaled(out: &mut Vec<u8>, negative: bool, mut n: u64, places: usize) {
    // Digits from the right: at most 20 of them, a point, and zeros to reach `places` + 1.
    let mut buf = [b'0'; 32];
    let mut at = buf.len();
    while n >= 100 {
        let pair = (n % 100) as usize * 2;
        n /= 100;
        at -= 2;
        buf[at..at + 2].copy_from_slice(&PAIRS[pair..pair + 2]);
    }
    if n >= 10 {
        let pair = n as usize * 2;
        at -= 2;
        buf[at..at + 2].copy_from_slice(&PAIRS[pair..pair + 2]);
    } else {
        at -= 1;
        buf[at] = b'0' + n as u8;
    }
    // At least one digit before the point (the buffer is zeros already).
    let digits = buf.len() - at;
    if digits <= places {
        at = buf.len() - places - 1;
    }
    if negative {
        out.push(b'-');
    }
    let point = buf.len() - places;
    out.extend_from_slice(&buf[at..point]);
    if places > 0 {
        out.push(b'.');
        out.extend_from_slice(&buf[point..]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn same(v: f64, places: usize) {
        let mut s = Vec::new();
        push_fixed(&mut s, v, places);
        assert_eq!(
            String::from_utf8(s).unwrap(),
            format!("{v:.places$}"),
            "{v:e} at {places}"
        );
    }

    #[test]
    fn the_edges_write_what_the_standard_formatter_writes() {
        for places in [0, 1, 3, 4, 6, 9] {
            for v in [
                0.0,
                -0.0,
                1e-12,
                -1e-12,
                0.5,
                1.5,
                2.5,
                -2.5,
                0.0078125, // 1/128: a tie at six places
                0.125,
                0.0000005,
                0.9999995,
                -0.9999995,
                123456.0000005,
                1e15,
                -3.999e15,
                4.1e15,
                1e300,
                f64::MAX,
                f64::MIN_POSITIVE,
                f64::NAN,
                f64::INFINITY,
                f64::NEG_INFINITY,
            ] {
                same(v, places);
            }
        }
    }

    #[test]
    fn a_million_values_write_what_the_standard_formatter_writes() {
        // A deterministic spread over the magnitudes a record holds, and their neighbours.
        let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
        for _ in 0..1_000_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let mantissa = (x >> 11) as f64 / (1u64 << 53) as f64;
            let exponent = ((x & 0x3f) as i32) - 40;
            let v = (mantissa - 0.5) * 2f64.powi(exponent);
            same(v, 6);
            same(v, 4);
            same(f64::from_bits(v.to_bits().wrapping_add(1)), 6);
        }
    }
}
