//! Remark 4: the analytic α̇1, α̈1 and α̇2 agree with central finite differences of α1, α̇1
//! and α2 along random trajectories of the design model, for both design models, with and
//! without the bounded cross term, with and without the heave-bias estimate (γ_z ≠ 0: d̂
//! moving by d̂̇ = γ_z σ(x1)), away from the clip.

use crate::control::stabilising::{Stabilising, StabilisingConfig, StabilisingInput};
use proptest::prelude::*;

/// A smooth pitch history θ(t) = θ0 + a sin(ω t + φ) and a sine reference; z(t) and d̂(t)
/// follow the law's own model `ż = −u0 sin θ + d̂` (or `−u0 θ + d̂`), `d̂̇ = γ_z σ(z − z_d)`,
/// integrated by RK4 from t = 1 (fine enough to be exact over the few 1e-5 s used here).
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
    d_hat0: f64,
    gamma_z: f64,
}

impl Trajectory {
    fn theta(&self, t: f64) -> (f64, f64) {
        let a = self.omega * t + self.phase;
        (
            self.theta0 + self.amp * a.sin(),
            self.amp * self.omega * a.cos(),
        )
    }

    /// z_d and its three derivatives.
    fn reference(&self, t: f64) -> [f64; 4] {
        let (s, c) = (self.ref_omega * t).sin_cos();
        let (a, w) = (self.ref_amp, self.ref_omega);
        [
            self.ref_mean + a * s,
            a * w * c,
            -a * w * w * s,
            -a * w * w * w * c,
        ]
    }

    fn sigma(&self, x1: f64) -> f64 {
        let l = self.cfg.x1_bound;
        if l > 0.0 { l * (x1 / l).tanh() } else { x1 }
    }

    /// (ż, d̂̇) of the law's model at time t and state (z, d̂).
    fn deriv(&self, t: f64, z: f64, d_hat: f64) -> [f64; 2] {
        let th = self.theta(t).0;
        let pitch_part = if self.cfg.linearised {
            -self.cfg.u0 * th
        } else {
            -self.cfg.u0 * th.sin()
        };
        [
            pitch_part + d_hat,
            self.gamma_z * self.sigma(z - self.reference(t)[0]),
        ]
    }

    /// (z, d̂) at t near the evaluation point t0 = 1.
    fn state(&self, t: f64) -> (f64, f64) {
        let n = 16;
        let h = (t - 1.0) / n as f64;
        let (mut tk, mut y) = (1.0, [self.z0, self.d_hat0]);
        let add = |y: [f64; 2], k: [f64; 2], c: f64| [y[0] + c * k[0], y[1] + c * k[1]];
        for _ in 0..n {
            let k1 = self.deriv(tk, y[0], y[1]);
            let a = add(y, k1, h / 2.0);
            let k2 = self.deriv(tk + h / 2.0, a[0], a[1]);
            let b = add(y, k2, h / 2.0);
            let k3 = self.deriv(tk + h / 2.0, b[0], b[1]);
            let c = add(y, k3, h);
            let k4 = self.deriv(tk + h, c[0], c[1]);
            for i in 0..2 {
                y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
            tk += h;
        }
        (y[0], y[1])
    }

    fn at(&self, t: f64) -> Stabilising {
        let (theta, q) = self.theta(t);
        let [zd, zd1, zd2, zd3] = self.reference(t);
        let (z, d_hat) = self.state(t);
        self.cfg.evaluate(&StabilisingInput {
            x1: z - zd,
            z_d_dot: zd1,
            z_d_ddot: zd2,
            z_d_dddot: zd3,
            theta,
            q,
            d_hat,
            d_hat_gain: self.gamma_z,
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
        (
            -0.5f64..0.5,
            0.0f64..3.0,
            0.0f64..0.4,
            -0.3f64..0.3,
            prop_oneof![Just(0.0), 0.01f64..2.0],
        ),
    )
        .prop_map(
            |(
                (k1, k2, u0, pmax, bound, linearised),
                (theta0, amp, omega, phase),
                (dz, ra, rw, d_hat0, gamma_z),
            )| {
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
                    d_hat0,
                    gamma_z,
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
        let Some(checked) = derivative_mismatch(&tr) else {
            prop_assume!(false);
            unreachable!("rejected")
        };
        prop_assert!(checked.is_ok(), "{}", checked.unwrap_err());
    }
}

/// α̇1, α̈1 and α̇2 of `tr` at t = 1 against its numerical derivatives, when all the samples
/// are inside the clip with margin (`None` otherwise): `Err` names the first mismatch.
///
/// Central differences at h and h/2, extrapolated (Richardson): an O(h⁴) error, so h can be
/// 1e-4, where rounding (z ≈ 10 integrated, over h) stays near 1e-9. The plain O(h²)
/// difference at h = 1e-5 reached 2.4e-6 of α̇2 near the clip (asin's steep higher derivatives
/// at β = 0.977 sin θmax), over the 1e-6 asked, and Richardson at 1e-5 met the rounding
/// (1.3e-8 on an α̇2 of 0.009): the two cases of [`derivatives_match_where_plain_differences_fell_short`].
fn derivative_mismatch(tr: &Trajectory) -> Option<Result<(), String>> {
    let h = 1e-4;
    let (m, p, c) = (tr.at(1.0 - h), tr.at(1.0 + h), tr.at(1.0));
    let (m2, p2) = (tr.at(1.0 - h / 2.0), tr.at(1.0 + h / 2.0));
    let s = if tr.cfg.linearised {
        tr.cfg.pitch_max
    } else {
        tr.cfg.pitch_max.sin()
    };
    if ![m.beta, m2.beta, c.beta, p2.beta, p.beta]
        .iter()
        .all(|b| b.abs() < 0.98 * s)
    {
        return None;
    }
    let fd = |f: fn(&Stabilising) -> f64| {
        let coarse = (f(&p) - f(&m)) / (2.0 * h);
        let fine = (f(&p2) - f(&m2)) / h;
        (4.0 * fine - coarse) / 3.0
    };
    let checks = [
        ("α̇1", c.alpha1_dot, fd(|s| s.alpha1)),
        ("α̈1", c.alpha1_ddot, fd(|s| s.alpha1_dot)),
        ("α̇2", c.alpha2_dot, fd(|s| s.alpha2)),
    ];
    Some(match checks.iter().find(|(_, a, n)| !close(*a, *n)) {
        Some((what, a, n)) => Err(format!("{what} {a} vs FD {n}")),
        None => Ok(()),
    })
}

#[test]
fn derivatives_match_where_plain_differences_fell_short() {
    let near_the_clip = Trajectory {
        cfg: StabilisingConfig {
            k1: 4.332691960870066,
            k2: 9.787147711435974,
            u0: 2.4077622648597408,
            pitch_max: 1.4883419479597784,
            x1_bound: 0.0,
            linearised: false,
        },
        theta0: -0.3539033077842562,
        amp: 0.17400131075296102,
        omega: 1.4842844123276608,
        phase: 4.318508457777196,
        z0: 9.546626859557282,
        ref_mean: 10.0,
        ref_amp: 0.1245772752067509,
        ref_omega: 0.33310217589345315,
        d_hat0: 0.01747446783129615,
        gamma_z: 0.7418446445537916,
    };
    let small_rate = Trajectory {
        cfg: StabilisingConfig {
            k1: 1.9244924883426175,
            k2: 5.147944382491973,
            u0: 2.170458112927418,
            pitch_max: 1.0728925343304916,
            x1_bound: 0.0,
            linearised: false,
        },
        theta0: -0.292864779746633,
        amp: 0.11743693310542222,
        omega: 0.9092481512310888,
        phase: 1.6721347988003037,
        z0: 10.387951691509071,
        ref_mean: 10.0,
        ref_amp: 1.4438395891479303,
        ref_omega: 0.26427358483994146,
        d_hat0: -0.23545286842828486,
        gamma_z: 0.8103868803443198,
    };
    for tr in [near_the_clip, small_rate] {
        assert_eq!(derivative_mismatch(&tr), Some(Ok(())), "{tr:?}");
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
        ..StabilisingInput::default()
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

/// The short cut the law takes to the heave-bias gain (σ and the clip without the rest of the
/// evaluation) gives what the full evaluation gives, inside and beyond the clip, for both
/// design models, with and without the bounded cross term.
#[test]
fn sigma_and_clip_are_the_full_evaluations() {
    for linearised in [false, true] {
        for x1_bound in [0.0, 2.0] {
            for pitch_max in [30f64.to_radians(), std::f64::consts::FRAC_PI_2] {
                let cfg = StabilisingConfig {
                    k1: 2.0,
                    k2: 8.0,
                    u0: 1.6,
                    pitch_max,
                    x1_bound,
                    linearised,
                };
                for x1 in [-9.0, -0.8, -0.05, 0.0, 0.3, (1.6 - 1e-14) / 2.0, 0.8, 6.0] {
                    let i = StabilisingInput {
                        x1,
                        z_d_dot: 0.1,
                        theta: 0.2,
                        q: -0.1,
                        d_hat: 0.02,
                        ..StabilisingInput::default()
                    };
                    let terms = cfg.terms(i.theta, i.x1);
                    let full = cfg.evaluate_with(&i, &terms);
                    assert_eq!(
                        cfg.sigma_and_clip(&i, &terms),
                        (full.sigma_x1, full.clipped),
                        "{cfg:?} x1 {x1}"
                    );
                }
            }
        }
    }
}
