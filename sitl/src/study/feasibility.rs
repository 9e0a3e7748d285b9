//! What a Monte-Carlo draw asks of its vehicle, judged by the plant's own trim solver before it
//! is flown: can the perturbed hull, at the draw's speed through the water, carry its buoyancy
//! and mean pitch moment in level flight, and dive (and, for a sine, climb) at the rate the
//! reference asks, within the stern plane's travel and the daemon's pitch limit? Owns the
//! classes and the judgement; the trims are `plant::trim_steady_dive`'s.
//!
//! The rate a reference asks is its own, not the shaped one: the sine's A ω, the ramp's rate,
//! and for the dive (a step) the dive-rate limit the daemon has in force at that speed
//! (`LemmaLimits`), since a step is flown at that rate. A trim is taken through the water, with
//! the draw's buoyancy and the mean of its pitch disturbance, at the speed the fins see: the
//! surge loop holds DH_U0 over ground (the DVL's), so a current along the track (the vehicle
//! heads north) takes its component off the water speed — a following current leaves a slow
//! vehicle's fins little to work with — and a cross current only adds a crab angle.
//!
//! A draw that starts afloat (the dive) must first leave the surface: a floating hull resists
//! being pitched under (its nose-down pitch puts the buoyancy forward, `plant::submersion`),
//! and a light, slow vehicle's stern plane cannot overcome it. That is tried on the plant
//! itself: from afloat at the water speed, the stern plane held at full dive and the propeller
//! holding that speed (the one the surge loop aims at), does the hull get [`SURFACE_CLEAR_M`]
//! down within [`SURFACE_TRIAL_S`]? The speed is held, not the level trim's thrust: a light
//! hull afloat needs less thrust than trimmed at depth, where the trim's nose-down pitch tilts
//! its excess buoyancy aft along the hull, and that thrust ran it 7–8 % faster than the speed
//! judged — fast enough to break free
//! where at the speed itself it floats with the plane at its limit (draws 207 and 245). A
//! trial, not a bound: a law may do better by pulsing the plane. A trial the plant refuses to
//! fly (an error) labels nothing.

use depthhold::control::LemmaLimits;
use depthhold::params::key;
use depthhold_vehicle::plant::{ActuatorCommand, Environment, Plant, Trim, trim_steady_dive};
use depthhold_vehicle::scenario::Scenario;

/// Margin (°) of stern plane, or of pitch under DH_PITCH_MAX, under which a feasible draw is
/// counted apart: noise, the paper's random moment and every transient must fit in it.
pub const MARGIN_DEG: f64 = 3.0;

/// The slowest water speed trimmed at (m/s): a current as fast as the vehicle leaves it none.
const MIN_WATER_SPEED: f64 = 0.1;

/// The depth (m) a hull started afloat must reach, at full dive plane, to have left the surface.
pub const SURFACE_CLEAR_M: f64 = 1.0;
/// How long (s) the stern plane is given to take it there.
pub const SURFACE_TRIAL_S: f64 = 30.0;
/// The trial's propeller: thrust per m/s of speed short (N s/m), beyond the hull's drag.
const SPEED_HOLD_N_S_PER_M: f64 = 200.0;

/// What the trim solver says of a draw on a reference, from the hardest to the easiest.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Class {
    /// No level trim within the stern plane's travel, the thrust's and DH_PITCH_MAX (or none
    /// at all).
    InfeasibleLevel,
    /// Afloat at the start, the stern plane held at full dive does not take the hull under at
    /// its speed (the trial of the module's text).
    InfeasibleSurface,
    /// Level flight is trimmable, the reference's dive or climb rate is not (the stern plane,
    /// or a pitch beyond DH_PITCH_MAX).
    InfeasibleAtRate,
    /// Feasible with less than [`MARGIN_DEG`] of stern plane, or of pitch, to spare.
    Marginal,
    Feasible,
}

impl Class {
    pub const ALL: [Self; 5] = [
        Self::InfeasibleLevel,
        Self::InfeasibleSurface,
        Self::InfeasibleAtRate,
        Self::Marginal,
        Self::Feasible,
    ];

    /// Short name, for the CSV.
    pub fn key(self) -> &'static str {
        match self {
            Self::InfeasibleLevel => "infeasible-level",
            Self::InfeasibleSurface => "infeasible-surface",
            Self::InfeasibleAtRate => "infeasible-rate",
            Self::Marginal => "margin-under-3deg",
            Self::Feasible => "feasible",
        }
    }

    /// What it is, for tables.
    pub fn label(self) -> &'static str {
        match self {
            Self::InfeasibleLevel => "infeasible level",
            Self::InfeasibleSurface => "not under at full dive plane",
            Self::InfeasibleAtRate => "infeasible at the reference's rate",
            Self::Marginal => "margin under 3°",
            Self::Feasible => "feasible",
        }
    }
}

/// The judgement and the numbers it rests on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Feasibility {
    pub class: Class,
    /// The level trim's stern plane (°; NaN: no trim).
    pub stern_level_deg: f64,
    /// The largest |stern plane| (°) of level flight and the steady dive/climb at the rate.
    pub stern_worst_deg: f64,
    /// The largest |pitch| (°) of the steady dive/climb at the rate.
    pub pitch_at_rate_deg: f64,
    /// The rate judged (m/s).
    pub rate_mps: f64,
    /// The dive-rate limit the daemon has in force (m/s; [`dive_rate_in_force`]).
    pub limit_mps: f64,
}

impl Feasibility {
    /// Whether the daemon's own rate limit lets the reference be flown as given.
    pub fn within_rate_limit(&self) -> bool {
        self.rate_mps <= self.limit_mps + 1e-9
    }
}

/// Judge `scenario` (a draw as its file loads) flying `rate_mps` down and, when `climbs`, up.
pub fn judge(scenario: &Scenario, rate_mps: f64, climbs: bool) -> Feasibility {
    let v = &scenario.vehicle;
    let params = &scenario.control.params;
    let ground = f64::from(params.get(key::DH_U0));
    let speed = (ground - v.environment.current_ned_m_s.x).max(MIN_WATER_SPEED);
    let pitch_max = f64::from(params.get(key::DH_PITCH_MAX));
    let mut environment = Environment {
        current_ned_m_s: nalgebra::Vector3::zeros(),
        moment_noise_std_nm: nalgebra::Vector3::zeros(),
        ..v.environment
    };
    if let Some(d) = v.pitch_disturbance {
        environment.external_moment_nm[1] += d.offset_nm - d.uniform_nm / 2.0;
    }
    let infeasible = Feasibility {
        class: Class::InfeasibleLevel,
        stern_level_deg: f64::NAN,
        stern_worst_deg: f64::NAN,
        pitch_at_rate_deg: f64::NAN,
        rate_mps,
        limit_mps: dive_rate_in_force(scenario),
    };
    let Ok(plant) = Plant::new(v.model.clone(), v.plant, v.initial) else {
        return infeasible;
    };
    let trim = |rate: f64| trim_steady_dive(&plant, speed, 50.0, rate, &environment).ok();
    let flyable = |t: &Trim| {
        t.stern_within_limit && t.thrust_within_limit && t.pitch_rad.to_degrees().abs() <= pitch_max
    };
    let Some(level) = trim(0.0).filter(flyable) else {
        return Feasibility {
            stern_level_deg: trim(0.0).map_or(f64::NAN, |t| t.stern_rad.to_degrees()),
            ..infeasible
        };
    };
    let rates: &[f64] = if climbs {
        &[rate_mps, -rate_mps]
    } else {
        &[rate_mps]
    };
    let at_rate: Vec<Option<Trim>> = rates.iter().map(|&r| trim(r)).collect();
    let deg = |t: &Option<Trim>, f: fn(&Trim) -> f64| t.as_ref().map_or(f64::NAN, f);
    let stern_worst = at_rate
        .iter()
        .map(|t| deg(t, |t| t.stern_rad.to_degrees().abs()))
        .fold(level.stern_rad.to_degrees().abs(), f64::max);
    let pitch_at_rate = at_rate
        .iter()
        .map(|t| deg(t, |t| t.pitch_rad.to_degrees().abs()))
        .fold(0.0, f64::max);
    let reachable = at_rate.iter().all(|t| t.as_ref().is_some_and(flyable));
    let travel = v.plant.stern.max.min(-v.plant.stern.min).to_degrees();
    let afloat = v.initial.position_ned.z <= 0.5 * v.model.diameter();
    let class = if afloat && !leaves_the_surface(&plant, speed, &environment) {
        Class::InfeasibleSurface
    } else if !reachable {
        Class::InfeasibleAtRate
    } else if stern_worst > travel - MARGIN_DEG || pitch_at_rate > pitch_max - MARGIN_DEG {
        Class::Marginal
    } else {
        Class::Feasible
    };
    Feasibility {
        class,
        stern_level_deg: level.stern_rad.to_degrees(),
        stern_worst_deg: stern_worst,
        pitch_at_rate_deg: pitch_at_rate,
        ..infeasible
    }
}

/// From `plant`'s start (afloat) at water speed `speed`, the stern plane at full dive and the
/// propeller holding `speed` (within its limits): whether the hull reaches [`SURFACE_CLEAR_M`]
/// within [`SURFACE_TRIAL_S`] (true, too, when the plant refuses the trial: no label from an
/// error).
fn leaves_the_surface(plant: &Plant, speed: f64, environment: &Environment) -> bool {
    let mut trial = plant.clone();
    let mut start = *trial.state();
    start.nu[0] = speed;
    if trial.set_state(&start).is_err() {
        return true;
    }
    let config = *trial.config();
    let drag = trial.model().axial_drag();
    let dt = 0.05;
    for _ in 0..(SURFACE_TRIAL_S / dt) as usize {
        // The propeller holds the speed: the thrust that balances the axial drag, plus a stiff
        // correction (it settles within 1 % of `speed`).
        let u = trial.state().nu[0];
        let thrust = (-drag * u * u.abs() + SPEED_HOLD_N_S_PER_M * (speed - u))
            .clamp(config.thrust.min.max(0.0), config.thrust.max);
        let command = ActuatorCommand::thrust(config.stern.max, 0.0, thrust);
        if trial.step(dt, &command, environment).is_err() {
            return true;
        }
        if trial.state().depth() >= SURFACE_CLEAR_M {
            return true;
        }
    }
    false
}

/// The dive-rate limit the daemon has in force for `scenario`'s parameters (m/s).
pub fn dive_rate_in_force(scenario: &Scenario) -> f64 {
    LemmaLimits::from_params(&scenario.control.params).dz_max
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::study::overrides::Overrides;
    use crate::study::{load, scenario_file};

    fn shipped(name: &str, u0: Option<f32>) -> Scenario {
        let mut s = load(&scenario_file(name), &Overrides::none()).unwrap();
        if let Some(u) = u0 {
            s.control.params.set(key::DH_U0, u).unwrap();
        }
        s
    }

    #[test]
    fn remus_at_its_speed_flies_the_sine_and_a_slow_or_heavy_one_cannot() {
        let nominal = judge(&shipped("realistic-traj2", None), 0.5, true);
        assert_eq!(nominal.class, Class::Feasible, "{nominal:?}");
        assert!(nominal.stern_worst_deg < 12.0 && nominal.pitch_at_rate_deg < 30.0);
        // 0.5 m/s at 0.8 m/s is a 39° flight path: beyond DH_PITCH_MAX's 30°.
        let slow = judge(&shipped("realistic-traj2", Some(0.8)), 0.5, true);
        assert_eq!(slow.class, Class::InfeasibleAtRate, "{slow:?}");
        assert!(slow.pitch_at_rate_deg > 30.0);
        // 6 N heavy at 1.0 m/s trims level at 14.9° of its 15 (it sinks, fins at the limit,
        // until DH_SPD_AUTO speeds it up), and cannot dive at 0.3 m/s; at 0.8 m/s not even
        // level flight is within the travel.
        let heavy = judge(&shipped("realistic-slow-heavy", None), 0.3, false);
        assert_eq!(heavy.class, Class::InfeasibleAtRate, "{heavy:?}");
        assert!((14.0..15.0).contains(&heavy.stern_level_deg.abs()));
        let slower = judge(&shipped("realistic-slow-heavy", Some(0.8)), 0.3, false);
        assert_eq!(slower.class, Class::InfeasibleLevel, "{slower:?}");
        assert!(slower.stern_level_deg.abs() > 15.0);
        let dive = dive_rate_in_force(&shipped("realistic-traj2", Some(0.8)));
        assert!(dive < 0.5 && dive > 0.1, "{dive}");
    }

    #[test]
    fn a_light_vehicle_afloat_needs_the_speed_to_pitch_its_hull_under() {
        // realistic-light-dive made 4 N light (afloat at the start). At 1.54 m/s its stern
        // plane pitches the floating hull under; at 1.0 m/s it cannot — the hull's pitch
        // stiffness afloat is more than the plane's moment — though level flight at depth
        // trims with room to spare.
        let path = scenario_file("realistic-light-dive");
        let text = std::fs::read_to_string(&path).unwrap();
        let light = |u0: f32| {
            let mut s =
                Scenario::parse(&text.replace("buoyancy_n = 9.0", "buoyancy_n = 4.0"), &path)
                    .unwrap();
            s.control.params.set(key::DH_U0, u0).unwrap();
            s
        };
        let nominal = judge(&light(1.54), 0.3, false);
        assert_eq!(nominal.class, Class::Feasible, "{nominal:?}");
        let slow = judge(&light(1.0), 0.3, false);
        assert_eq!(slow.class, Class::InfeasibleSurface, "{slow:?}");
        assert!(slow.stern_level_deg.abs() < 15.0 - MARGIN_DEG, "{slow:?}");
        // Started at depth, the same vehicle is judged on its trims alone.
        let mut deep = light(1.0);
        deep.vehicle.initial.position_ned.z = 10.0;
        assert_ne!(judge(&deep, 0.3, false).class, Class::InfeasibleSurface);
    }

    #[test]
    fn the_surface_trial_holds_the_speed_judged_not_the_thrust_of_a_trim_at_depth() {
        // Monte-Carlo draw 207: 6.7 N light, DH_U0 0.82 m/s over ground into a 0.28 m/s head
        // current (1.10 m/s through the water). Its level trim at depth (10° of plane, the
        // nose 5.5° down, the excess buoyancy tilted aft) needs 3.0 N, which afloat runs it up
        // to 1.18 m/s and under; at 1.10 m/s itself it floats with the plane at its limit, and
        // so it does flown by the daemon.
        use crate::study::SEED;
        use crate::study::montecarlo::{Draw, Reference, fly, scenario};
        use depthhold::control::Law;
        use depthhold_vehicle::plant::Coefficients;
        let (draw, none) = (Draw::new(SEED, 207, Coefficients::KEYS), Overrides::none());
        let (dive, law) = (Reference::Dive, Law::Backstepping);
        let s = scenario(SEED, &draw, dive, law, &none).unwrap();
        let judged = judge(&s, dive_rate_in_force(&s), false);
        assert_eq!(judged.class, Class::InfeasibleSurface, "{judged:?}");
        assert!(
            judged.stern_level_deg.abs() < 15.0 - MARGIN_DEG,
            "{judged:?}"
        );
        let flown = fly(SEED, &draw, dive, law, &none).unwrap();
        assert!(flown.failed() && flown.rms_m > 9.0, "{flown:?}");
        // Started at depth, the same draw is feasible.
        let mut deep = s.clone();
        deep.vehicle.initial.position_ned.z = 10.0;
        assert_eq!(
            judge(&deep, dive_rate_in_force(&s), false).class,
            Class::Feasible
        );
    }

    #[test]
    fn a_rate_that_takes_the_pitch_within_three_degrees_of_its_limit_is_marginal() {
        // 0.5 m/s down and up: about 25° of pitch at 1.2 m/s, more at 1.1, past 30° at 1.0.
        let judged: Vec<Feasibility> = [1.2, 1.1, 1.05, 1.0]
            .iter()
            .map(|&u| judge(&shipped("realistic-traj2", Some(u)), 0.5, true))
            .collect();
        let near = judged
            .iter()
            .find(|j| (30.0 - MARGIN_DEG..30.0).contains(&j.pitch_at_rate_deg))
            .expect("a speed whose sine takes the pitch within 3° of DH_PITCH_MAX");
        assert!(near.stern_worst_deg < 15.0 - MARGIN_DEG, "{near:?}");
        assert_eq!(near.class, Class::Marginal, "{near:?}");
        let far = &judged[0];
        assert!(far.pitch_at_rate_deg < 30.0 - MARGIN_DEG, "{far:?}");
        assert_eq!(far.class, Class::Feasible, "{far:?}");
    }
}
