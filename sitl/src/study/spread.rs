//! The linearised depth loop (`stability.rs`) over the Monte-Carlo's coefficient spread: each
//! draw of `montecarlo.rs` (its perturbed hull, buoyancy, current, fin lag and DH_U0) held
//! level at 10 m, settled and linearised, and labelled by the trim solver for level flight.
//! Owns the per-draw verdict and its summary; the operating point and the modes are
//! `stability::analyse`'s.
//!
//! A linearisation is the loop's only where the loop has settled onto an equilibrium: the
//! plane inside its travel and the depth on the reference. Where the settling flight ended
//! with the plane at a limit (a draw that cannot trim level, or a loop still cycling), the
//! Jacobian is that of an open loop and says nothing of the law; those draws are counted
//! apart, as are those whose eigenvalues the solver does not find.

use super::feasibility::{self, Class};
use super::montecarlo::{Draw, Reference, scenario};
use super::stability::{Analysis, analyse};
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
pub fn draw_modes(seed: u64, index: usize) -> DrawModes {
    let draw = Draw::new(seed, index, Coefficients::KEYS);
    let failed = |why| DrawModes {
        draw: index,
        u0_mps: draw.u0_mps,
        class: Class::InfeasibleLevel,
        verdict: Verdict::Failed(why),
    };
    let Ok(s) = scenario(seed, &draw, Reference::Sine, Law::Backstepping) else {
        return failed("scenario");
    };
    let class = feasibility::judge(&s, 0.0, false).class;
    let verdict = match analyse(&s.vehicle, &s.control.params, DEPTH_M) {
        Ok(a) => verdict_of(&a),
        Err(super::stability::StabilityError::Eigenvalues) => Verdict::Failed("eigenvalues"),
        Err(_) => Verdict::Failed("operating point"),
    };
    DrawModes {
        class,
        verdict,
        ..failed("")
    }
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
    /// cannot pass on an empty set).
    #[test]
    fn every_settled_vehicle_of_the_spread_that_can_fly_level_is_linearly_stable() {
        let all: Vec<DrawModes> = (0..100).map(|i| draw_modes(SEED, i)).collect();
        let flyable = [Class::Marginal, Class::Feasible];
        let s = summarise(&all, &flyable);
        println!("first 100 draws, level flight within the travel: {s:?}");
        for d in &all {
            if let Verdict::Settled { stable: false, .. } = d.verdict {
                assert!(!flyable.contains(&d.class), "{d:?}");
            }
        }
        assert_eq!(s.unstable, 0, "{s:?}");
        assert!(s.draws >= 70 && s.settled * 10 >= s.draws * 7, "{s:?}");
        assert!(s.zeta_min > 0.0 && s.zeta_median > 0.3, "{s:?}");
    }
}
