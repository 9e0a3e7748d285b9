//! The free surface: how much of the hull is under water, and where the buoyancy of the part
//! under water acts. The hull is a horizontal circular cylinder of the model's diameter `d` and
//! length `L`, its volume spread evenly over ±L/2 about the centre of buoyancy (the NPS AUV II
//! form's strips span the same). The submerged fraction of a cross-section follows from the
//! depth of its centre (smooth: C¹, flat at both ends); a pitched hull's sections sit at
//! different depths (z − x sin θ), so the nose of a vehicle pitched up at the surface leaves the
//! water first and the buoyancy that is left acts aft of the centre of buoyancy — the moment
//! that brings the nose back down. Level (or deep) it is exactly the one-section answer. Pure
//! arithmetic and `sqrt` only, so it is bit-reproducible across machines.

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

/// Sections of the hull the pitched submersion sums (each C¹ in depth).
const SECTIONS: usize = 24;

/// How much of a (possibly pitched) hull is under water.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Submersion {
    /// Fraction (0…1) of the hull's volume under water.
    pub fraction: f64,
    /// Where along the body x axis the buoyancy of that volume acts, from the centre of
    /// buoyancy of the whole hull (m; negative aft). 0 when the hull is level or under water.
    pub centroid_x: f64,
}

/// The submersion of a hull of radius `radius` and half-length `half_length` (m) with its
/// centre of buoyancy at depth `z` (m, positive down), whose body x axis descends `slope` m
/// per m along it (−sin θ: the body x axis's NED down component). A section at body x sits at
/// `z + slope x`.
pub fn submersion(z: f64, slope: f64, radius: f64, half_length: f64) -> Submersion {
    let reach = (slope * half_length).abs();
    let whole = |fraction| Submersion {
        fraction,
        centroid_x: 0.0,
    };
    if reach.is_nan() || reach == 0.0 || z - reach >= radius {
        // Level (or a NaN slope), or every section under water: the one-section answer.
        return whole(submerged_fraction(z, radius));
    }
    let (mut volume, mut moment) = (0.0, 0.0);
    for i in 0..SECTIONS {
        let x = half_length * ((2 * i + 1) as f64 / SECTIONS as f64 - 1.0);
        let f = submerged_fraction(z + slope * x, radius);
        volume += f;
        moment += f * x;
    }
    if volume <= 0.0 {
        return whole(0.0);
    }
    if volume == SECTIONS as f64 {
        // Every section under water (deep enough only pitched): the one-section answer.
        return whole(1.0);
    }
    Submersion {
        fraction: volume / SECTIONS as f64,
        centroid_x: moment / volume,
    }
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
    fn a_pitched_hull_at_the_surface_leaves_the_water_nose_first() {
        let (r, half) = (0.0955, 0.665);
        // Level, or deep whatever the pitch: the one-section answer, bit for bit.
        for z in [-0.2, -0.05, 0.0, 0.03, 0.09, 0.5] {
            let level = submersion(z, 0.0, r, half);
            assert_eq!(level.fraction, submerged_fraction(z, r));
            assert_eq!(level.centroid_x, 0.0);
        }
        assert_eq!(
            submersion(2.0, -0.5, r, half),
            Submersion {
                fraction: 1.0,
                centroid_x: 0.0
            }
        );
        // Nose up 20° with the centre at 5 cm: the nose is out, the tail under; the buoyancy
        // left acts aft (x < 0), less of the hull is under water than level.
        let up = submersion(0.05, -20f64.to_radians().sin(), r, half);
        assert!(up.centroid_x < -0.1, "{up:?}");
        assert!(up.fraction < 1.0 && up.fraction > 0.3, "{up:?}");
        // Nose down: forward.
        let down = submersion(0.05, 20f64.to_radians().sin(), r, half);
        assert!((down.centroid_x + up.centroid_x).abs() < 1e-12);
        assert!((down.fraction - up.fraction).abs() < 1e-12);
        // Out of the water entirely, and a NaN slope: no panic, a defined answer.
        assert_eq!(submersion(-1.0, -0.3, r, half).fraction, 0.0);
        assert_eq!(
            submersion(0.05, f64::NAN, r, half).fraction,
            submerged_fraction(0.05, r)
        );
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
