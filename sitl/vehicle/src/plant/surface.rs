//! The free surface: how much of the hull is under water. The hull is treated as a horizontal
//! circular cylinder of the model's diameter, and the submerged fraction is the fraction of its
//! cross-section below z = 0 given the depth of its centre (smooth: C¹, flat at both ends).
//! Pitch is ignored (the ends of a pitched hull leave the water earlier; the vehicle does not
//! operate there). Pure arithmetic and `sqrt` only, so it is bit-reproducible across machines.

use std::f64::consts::{FRAC_PI_2, PI};

/// Fraction (0…1) of the hull's cross-section under water with its centre at depth `z` (m,
/// positive down) and radius `radius` (m): 1 − (acos(x) − x√(1 − x²))/π with x = z/radius.
pub fn submerged_fraction(z: f64, radius: f64) -> f64 {
    let x = z / radius;
    if x >= 1.0 {
        return 1.0;
    }
    if x <= -1.0 || x.is_nan() {
        return 0.0;
    }
    0.5 + (asin(x) + x * (1.0 - x * x).sqrt()) / PI
}

/// Depth (m) of the hull's centre at which a hull of buoyancy `buoyancy` (fully submerged)
/// floats with weight `weight`: where the submerged fraction equals weight/buoyancy. A hull
/// that is not positively buoyant has no floating depth; this returns `radius` (just awash).
pub fn floating_depth(weight: f64, buoyancy: f64, radius: f64) -> f64 {
    if buoyancy <= weight {
        return radius;
    }
    let target = weight / buoyancy;
    let (mut lo, mut hi) = (-radius, radius);
    for _ in 0..80 {
        let mid = 0.5 * (lo + hi);
        if submerged_fraction(mid, radius) < target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// arcsin on [−1, 1] by its Taylor series on |x| ≤ ½ and asin x = π/2 − 2 asin √((1 − x)/2)
/// above; accurate to a few ulp.
fn asin(x: f64) -> f64 {
    let magnitude = x.abs();
    let value = if magnitude <= 0.5 {
        asin_series(magnitude)
    } else {
        FRAC_PI_2 - 2.0 * asin_series(((1.0 - magnitude) * 0.5).sqrt())
    };
    value.copysign(x)
}

/// Σ (2n)!/(4ⁿ (n!)² (2n+1)) x^(2n+1) for 0 ≤ x ≤ ½ (ratio ≤ ¼, 30 terms: error < 1e-19).
fn asin_series(x: f64) -> f64 {
    let x2 = x * x;
    let mut term = x; // coefficient × x^(2n+1) without the 1/(2n+1)
    let mut sum = x;
    for n in 0..30 {
        let n = n as f64;
        term *= x2 * (2.0 * n + 1.0) / (2.0 * n + 2.0);
        sum += term / (2.0 * n + 3.0);
    }
    sum
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn asin_agrees_with_libm() {
        for i in -1000..=1000 {
            let x = f64::from(i) / 1000.0;
            assert!((asin(x) - x.asin()).abs() < 1e-15, "asin({x})");
        }
    }

    #[test]
    fn fraction_is_half_at_the_waterline_and_saturates() {
        let r = 0.0955;
        assert_eq!(submerged_fraction(0.0, r), 0.5);
        assert_eq!(submerged_fraction(r, r), 1.0);
        assert_eq!(submerged_fraction(-r, r), 0.0);
        assert_eq!(submerged_fraction(5.0, r), 1.0);
        assert_eq!(submerged_fraction(-5.0, r), 0.0);
        // Monotone and continuous through the band.
        let mut previous = 0.0;
        for i in -100..=100 {
            let f = submerged_fraction(r * f64::from(i) / 100.0, r);
            assert!(f >= previous && f - previous < 0.02);
            previous = f;
        }
    }

    #[test]
    fn floating_depth_balances_weight_and_buoyancy() {
        let r = 0.0955;
        let z = floating_depth(299.0, 306.0, r);
        assert!((306.0 * submerged_fraction(z, r) - 299.0).abs() < 1e-9);
        assert!(z > 0.0 && z < r);
        assert_eq!(floating_depth(299.0, 299.0, r), r);
    }
}
