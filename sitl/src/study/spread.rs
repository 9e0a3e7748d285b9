//! The linearised depth loop (`stability.rs`) over the Monte-Carlo's coefficient spread: each
//! draw of `montecarlo.rs` (its perturbed hull, buoyancy, current, fin lag and DH_U0) held
//! level at 10 m, settled and linearised, and labelled by the trim solver for level flight.
//! Owns the per-draw verdict and its summary; the operating point and the modes are
//! `stability::analyse`'s.
//!
//! A linearisation is the loop's only where the settling flight ended with the plane inside
//! its travel and the depth within [`SETTLED_M`] of the reference. Where it ended with the
//! plane at a limit, off the depth, or faulted (a draw that cannot trim level, or a loop that
//! diverged or still cycles at the limit), the Jacobian would be an open loop's: those draws
//! count as not settled — an unstable loop shows there, not as an unstable linearisation, so
//! the test bounds that count too. A loop still cycling inside the travel and within the
//! depth band is linearised where it is, and its growing mode counts as unstable. Draws
//! without an operating point or eigenvalues are counted apart. The analysis flies without the
//! draw's pitch moment (`stability.rs`); the class (`feasibility::judge`) includes its mean.

use super::StudyError;
use super::feasibility::{self, Class};
use super::montecarlo::{Draw, Reference, scenario};
use super::overrides::Overrides;
use super::stability::{Analysis, StabilityError, analyse};
use depthhold::control::Law;
use depthhold_vehicle::plant::Coefficients;

/// Depth held (m).
pub const DEPTH_M: f64 = 10.0;
/// Largest depth error (m) at which the loop counts as settled.
pub const SETTLED_M: f64 = 0.05;
/// Modes above this natural frequency (rad/s) are the fin's and the filters' and are left
/// out of the damping figures (their stability still counts).
pub const OMEGA_MAX: f64 = 3.0;

/// What the linearisation of one draw came to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Verdict {
    /// Settled: every pole's real part is negative (`stable`), and the least damped
    /// oscillating mode under [`OMEGA_MAX`] (`None`: none oscillates there).
    Settled {
        stable: bool,
        least_damped: Option<(f64, f64)>,
    },
    /// The settling flight ended with the plane at a limit or off the depth.
    NotSettled,
    /// No operating point or no eigenvalues (the reason).
    Failed(&'static str),
}

/// One draw's linearisation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DrawModes {
    pub draw: usize,
    pub u0_mps: f64,
    /// The trim solver's class of the draw's level flight.
    pub class: Class,
    pub verdict: Verdict,
}

/// Linearise draw `index` of the study named by `seed`.
pub fn draw_modes(seed: u64, index: usize, overrides: &Overrides) -> Result<DrawModes, StudyError> {
    let draw = Draw::new(seed, index, Coefficients::KEYS);
    let s = scenario(seed, &draw, Reference::Sine, Law::Backstepping, overrides)?;
    let verdict = match analyse(&s.vehicle, &s.control.params, DEPTH_M) {
        Ok(a) => verdict_of(&a),
        // Diverged or faulted while settling: the loop did not settle.
        Err(StabilityError::Fault(_) | StabilityError::Plant(_)) => Verdict::NotSettled,
        Err(StabilityError::Eigenvalues) => Verdict::Failed("eigenvalues"),
        Err(StabilityError::Trim(_) | StabilityError::Rate(_)) => {
            Verdict::Failed("operating point")
        }
    };
    Ok(DrawModes {
        draw: index,
        u0_mps: draw.u0_mps,
        class: feasibility::judge(&s, 0.0, false).class,
        verdict,
    })
}

fn verdict_of(a: &Analysis) -> Verdict {
    if !a.fin_within_limit || a.depth_error > SETTLED_M {
        return Verdict::NotSettled;
    }
    Verdict::Settled {
        stable: a.modes.iter().all(|m| m.re < 0.0),
        least_damped: a.least_damped(OMEGA_MAX).map(|m| (m.zeta(), m.omega_n())),
    }
}

/// The damping figures of the settled draws of the classes `keep`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Summary {
    /// Draws of those classes.
    pub draws: usize,
    pub settled: usize,
    pub not_settled: usize,
    pub failed: usize,
    /// Settled draws with a pole in the right half-plane.
    pub unstable: usize,
    /// Over the settled draws with an oscillating mode under [`OMEGA_MAX`]: their least ζ.
    pub zeta_min: f64,
    pub zeta_median: f64,
    pub zeta_at_least_07: usize,
    pub zeta_counted: usize,
}

/// The figures over the draws of `all` whose class is one of `keep`.
pub fn summarise(all: &[DrawModes], keep: &[Class]) -> Summary {
    let mine: Vec<&DrawModes> = all.iter().filter(|d| keep.contains(&d.class)).collect();
    let mut zetas = Vec::new();
    let (mut settled, mut not_settled, mut failed, mut unstable) = (0, 0, 0, 0);
    for d in &mine {
        match d.verdict {
            Verdict::Settled {
                stable,
                least_damped,
            } => {
                settled += 1;
                unstable += usize::from(!stable);
                if let Some((zeta, _)) = least_damped {
                    zetas.push(zeta);
                }
            }
            Verdict::NotSettled => not_settled += 1,
            Verdict::Failed(_) => failed += 1,
        }
    }
    zetas.sort_by(f64::total_cmp);
    Summary {
        draws: mine.len(),
        settled,
        not_settled,
        failed,
        unstable,
        zeta_min: zetas.first().copied().unwrap_or(f64::NAN),
        zeta_median: super::montecarlo::quantile(&zetas, 0.5),
        zeta_at_least_07: zetas.iter().filter(|&&z| z >= 0.7).count(),
        zeta_counted: zetas.len(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::study::SEED;

    /// The study's first 100 vehicles: every one the trim solver lets fly level and whose
    /// loop settles is linearly stable, and most of them settle and are analysed (so the test
    /// cannot pass on an empty set), and few fail to settle (an unstable loop ends there).
    #[test]
    fn every_settled_vehicle_of_the_spread_that_can_fly_level_is_linearly_stable() {
        let all: Vec<DrawModes> = (0..100)
            .map(|i| draw_modes(SEED, i, &Overrides::none()).unwrap())
            .collect();
        let s = summarise(&all, &[Class::Marginal, Class::Feasible]);
        println!("first 100 draws, level flight within the travel: {s:?}");
        assert_eq!(s.unstable, 0, "{s:?}");
        // Every draw has its operating point and its eigenvalues (the Schur iteration on
        // the tick map itself did not converge on 13 of these 87: 71 were analysed, now 84).
        assert_eq!(s.failed, 0, "{s:?}");
        assert!(s.draws >= 70 && s.settled * 10 >= s.draws * 9, "{s:?}");
        // 3 of 87 today: more is a loop that no longer settles where it can fly.
        assert!(s.not_settled * 20 <= s.draws, "{s:?}");
        assert!(s.zeta_min > 0.0 && s.zeta_median > 0.3, "{s:?}");
    }
}
