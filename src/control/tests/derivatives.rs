//! Remark 4: the analytic α̇1, α̈1 and α̇2 agree with central finite differences of α1, α̇1
//! and α2 along random trajectories of the design model, for both design models, with and
//! without the bounded cross term, away from the clip.

use crate::control::stabilising::{Stabilising, StabilisingConfig, StabilisingInput};
use proptest::prelude::*;

/// A smooth pitch history θ(t) = θ0 + a sin(ω t + φ) and a sine reference; z(t) follows the
/// design model's kinematics ż = −u0 sin θ (or −u0 θ), integrated by Simpson's rule.
#[derive(Debug, Clone)]
struct Trajectory {
    cfg: StabilisingConfig,
    theta0: f64,
    amp: f64,
    omega: f64,
    phase: f64,
    z0: f64,
    ref_mean: f64,
    ref_amp: f64,
    ref_omega: f64,
}

impl Trajectory {
    fn theta(&self, t: f64) -> (f64, f64) {
        let a = self.omega * t + self.phase;
        (
            self.theta0 + self.amp * a.sin(),
            self.amp * self.omega * a.cos(),
        )
    }

    fn z_dot(&self, t: f64) -> f64 {
        let th = self.theta(t).0;
        if self.cfg.linearised {
            -self.cfg.u0 * th
        } else {
            -self.cfg.u0 * th.sin()
        }
    }

    /// z(t) for t near the evaluation point t0 = 1 (Simpson, fine enough to be exact here).
    fn z(&self, t: f64) -> f64 {
        let (a, b) = (1.0, t);
        let n = 64;
        let h = (b - a) / n as f64;
        let mut sum = self.z_dot(a) + self.z_dot(b);
        for k in 1..n {
            let w = if k % 2 == 1 { 4.0 } else { 2.0 };
            sum += w * self.z_dot(a + k as f64 * h);
        }
        self.z0 + sum * h / 3.0
    }

    fn at(&self, t: f64) -> Stabilising {
        let (theta, q) = self.theta(t);
        let (s, c) = (self.ref_omega * t).sin_cos();
        let (a, w) = (self.ref_amp, self.ref_omega);
        let zd = self.ref_mean + a * s;
        self.cfg.evaluate(&StabilisingInput {
            x1: self.z(t) - zd,
            z_d_dot: a * w * c,
            z_d_ddot: -a * w * w * s,
            z_d_dddot: -a * w * w * w * c,
            theta,
            q,
        })
    }
}

fn trajectories() -> impl Strategy<Value = Trajectory> {
    (
        (
            0.5f64..5.0,
            1.0f64..16.0,
            0.8f64..2.5,
            15.0f64..90.0,
            0usize..3,
            any::<bool>(),
        ),
        (-0.4f64..0.4, 0.0f64..0.3, 0.1f64..2.0, 0.0f64..6.0),
        (-0.5f64..0.5, 0.0f64..3.0, 0.0f64..0.4),
    )
        .prop_map(
            |((k1, k2, u0, pmax, bound, linearised), (theta0, amp, omega, phase), (dz, ra, rw))| {
                Trajectory {
                    cfg: StabilisingConfig {
                        k1,
                        k2,
                        u0,
                        pitch_max: pmax.to_radians(),
                        x1_bound: [0.0, 0.5, 3.0][bound],
                        linearised,
                    },
                    theta0,
                    amp,
                    omega,
                    phase,
                    z0: 10.0 + dz,
                    ref_mean: 10.0,
                    ref_amp: ra,
                    ref_omega: rw,
                }
            },
        )
}

fn close(analytic: f64, numeric: f64) -> bool {
    (analytic - numeric).abs() <= 1e-6 * analytic.abs().max(1e-2)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    #[test]
    fn analytic_derivatives_match_finite_differences(tr in trajectories()) {
        let h = 1e-5;
        let (m, p, c) = (tr.at(1.0 - h), tr.at(1.0 + h), tr.at(1.0));
        // Away from the clip: all three samples strictly inside, with margin.
        let s = if tr.cfg.linearised { tr.cfg.pitch_max } else { tr.cfg.pitch_max.sin() };
        prop_assume!([m.beta, p.beta, c.beta].iter().all(|b| b.abs() < 0.98 * s));
        let fd = |f: fn(&Stabilising) -> f64| (f(&p) - f(&m)) / (2.0 * h);
        let a1 = fd(|s| s.alpha1);
        let a1d = fd(|s| s.alpha1_dot);
        let a2 = fd(|s| s.alpha2);
        prop_assert!(close(c.alpha1_dot, a1), "α̇1 {} vs FD {}", c.alpha1_dot, a1);
        prop_assert!(close(c.alpha1_ddot, a1d), "α̈1 {} vs FD {}", c.alpha1_ddot, a1d);
        prop_assert!(close(c.alpha2_dot, a2), "α̇2 {} vs FD {}", c.alpha2_dot, a2);
    }
}

/// At and beyond the clip the derivatives are 0 (Remark 3) and α1 is ±θ_max.
#[test]
fn beyond_the_clip_alpha1_is_the_pitch_limit_and_still() {
    let cfg = StabilisingConfig {
        k1: 2.0,
        k2: 8.0,
        u0: 1.6,
        pitch_max: 30f64.to_radians(),
        x1_bound: 0.0,
        linearised: false,
    };
    let s = cfg.evaluate(&StabilisingInput {
        x1: 5.0,
        z_d_dot: 0.1,
        z_d_ddot: 0.2,
        z_d_dddot: 0.3,
        theta: 0.1,
        q: 0.2,
    });
    assert!(s.clipped);
    assert!((s.alpha1 - 30f64.to_radians()).abs() < 1e-12);
    assert_eq!((s.alpha1_dot, s.alpha1_ddot), (0.0, 0.0));
    // No pitch limit and β just under 1: still finite.
    let cfg = StabilisingConfig {
        pitch_max: std::f64::consts::FRAC_PI_2,
        ..cfg
    };
    let s = cfg.evaluate(&StabilisingInput {
        x1: (1.6 - 1e-14) / 2.0,
        ..StabilisingInput::default()
    });
    assert!(s.alpha2_dot.is_finite() && s.alpha2.is_finite(), "{s:?}");
}
