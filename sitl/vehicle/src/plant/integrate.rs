//! Classical fixed-step fourth-order Runge–Kutta on nalgebra vectors. The derivative is told the
//! fraction (0, ½, ½, 1) of the step its stage sits at, so inputs that move inside the step
//! (actuator travel) are seen where they are. Owns the scheme only; knows nothing of the plant.

use nalgebra::SVector;

/// One RK4 step of length `h` from `x`: x + h/6 (k₁ + 2k₂ + 2k₃ + k₄), where
/// `derivative(s, x)` is ẋ at state `x` and fraction `s` of the step.
pub fn rk4_step<const N: usize>(
    x: &SVector<f64, N>,
    h: f64,
    mut derivative: impl FnMut(f64, &SVector<f64, N>) -> SVector<f64, N>,
) -> SVector<f64, N> {
    let k1 = derivative(0.0, x);
    let k2 = derivative(0.5, &(x + k1 * (0.5 * h)));
    let k3 = derivative(0.5, &(x + k2 * (0.5 * h)));
    let k4 = derivative(1.0, &(x + k3 * h));
    x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    #[test]
    fn harmonic_oscillator_is_fourth_order() {
        // ẍ = −x from (1, 0): after 2π the state returns to (1, 0); the error falls ~16× per
        // halving of h.
        let run = |steps: usize| {
            let h = std::f64::consts::TAU / steps as f64;
            let mut x = Vector2::new(1.0, 0.0);
            for _ in 0..steps {
                x = rk4_step(&x, h, |_, s| Vector2::new(s[1], -s[0]));
            }
            (x - Vector2::new(1.0, 0.0)).norm()
        };
        let (coarse, fine) = (run(50), run(100));
        assert!(coarse < 1e-4);
        assert!((coarse / fine) > 14.0 && (coarse / fine) < 18.0);
    }

    #[test]
    fn stage_fractions_are_exact_for_a_ramp_input() {
        // ẋ = s (input ramps 0→1 across the step): x(h) = h/2 exactly.
        let x = SVector::<f64, 1>::new(0.0);
        let next = rk4_step(&x, 0.1, |s, _| SVector::<f64, 1>::new(s));
        assert!((next[0] - 0.05).abs() < 1e-15);
    }
}
