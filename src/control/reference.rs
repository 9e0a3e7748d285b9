//! The depth reference generator: turns a target — a set-point, a sine, a ramp or a waypoint
//! list — into a smooth `z_d(t)` with `ż_d, z̈_d, z⃛_d` under the limits DH_DZ_MAX, DH_DZ_ACC
//! and DH_DZ_JERK. Owns the follower state; pure (vehicle time is passed in).
//!
//! **Limited mode (default).** A third-order follower chases the target's own signal
//! `(p*, ṗ*, p̈*)`. Its state `(z_d, ż_d, z̈_d)` is integrated exactly under a jerk that is
//! constant over internal sub-steps of at most [`SUBSTEP`] s, so the four outputs are exact
//! derivatives of each other (finite differences agree to rounding). Each sub-step's jerk is
//! the one, among those the limits allow (|z⃛| ≤ DH_DZ_JERK, |z̈| ≤ DH_DZ_ACC after the sub-step,
//! and a rate that could still be held under DH_DZ_MAX), after which a stop at full
//! acceleration and jerk would bring the follower to rest relative to the target exactly on
//! it (found by bisection; a time-optimal, overshoot-free approach). Close to the target a
//! linear law with a triple pole takes over, so the jerk does not chatter at rest. A target
//! with a known end (a ramp, the last leg of waypoints: [`Target::final_leg`]) is a plan: the
//! follower also never takes a jerk past the one that would bring it to rest on the end depth,
//! so it brakes in time for the corner as it does for a new DH_DEPTH, instead of chasing the
//! target through it and overshooting by the stopping distance (0.44 m from 0.25 m/s under
//! DH_DZ_ACC 0.1, DH_DZ_JERK 0.1). The follower **starts from the measured depth and rate**
//! ([`ReferenceGenerator::engage`], and every [`ReferenceGenerator::set_target`]), so x1 of
//! (10) starts near zero and β of (14) stays inside the pitch clip. Its acceleration starts at
//! 0 on engage and carries over on a target change, so z̈_d does not jump. It never starts
//! above the surface, nor climbing faster than it could stop before the surface under
//! DH_DZ_ACC (a vehicle awash reads noisy depths around 0 and rates of either sign: a
//! reference that climbs out of the water cannot be flown and only pitches the nose up).
//!
//! A sine is entered the same way: the limited follower starts at the measured state and
//! converges onto `mean + A sin(ω (t − t_start))`; if the sine asks for more than the limits
//! allow (the paper's trajectory 3 on REMUS) it follows at the limits and lags — the
//! generator never hands the law a rate the pitch limit cannot fly.
//!
//! **Raw mode** ([`ReferenceGenerator::set_raw`]) bypasses the follower and outputs the
//! target's own signal and analytic derivatives — a step jumps, a sine starts at its phase 0
//! — which is what the offline simulator needs to reproduce the paper's runs exactly.
//!
//! The configuration is refused unless `DH_DZ_MAX < u0 sin θ_max` (Lemma 1 with the pitch
//! clip needs `|ż_d| < u0 s`, docs/control-law.md, "Step 1") and every limit is positive.

use super::RefSample;
use crate::params::ParamStore;
use crate::params::{Key, key};

/// Longest internal integration step of the follower (s).
pub const SUBSTEP: f64 = 0.005;
/// Longest interval one call advances; a longer gap advances the follower this much only.
pub const MAX_ADVANCE: f64 = 10.0;
/// Closer than this to a held depth and at rest (m, m/s, m/s²), the follower is on it.
const REST: f64 = 1e-9;

/// Why a configuration or a target was refused. Each names the input and the rule.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RefError {
    #[error(
        "dive-rate limit {dz_max} m/s must stay below u0 sin(pitch_max) = {limit:.4} m/s (Lemma 1)"
    )]
    RateAbovePitchLimit { dz_max: f64, limit: f64 },
    #[error("{name} = {value} must be a positive finite number")]
    NonPositive { name: &'static str, value: f64 },
    #[error("pitch limit {value} rad must lie in (0, pi/2]")]
    PitchLimit { value: f64 },
    #[error("{what} is not a finite number")]
    NonFinite { what: &'static str },
    #[error(
        "{what} would put the reference at {depth} m, above the surface (depth is positive down)"
    )]
    AboveSurface { what: &'static str, depth: f64 },
    #[error("waypoints: {reason}")]
    Waypoints { reason: String },
}

/// Limits of the limited follower and the speed/pitch they are checked against.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RefLimits {
    /// DH_DZ_MAX (m/s).
    pub dz_max: f64,
    /// DH_DZ_ACC (m/s²).
    pub acc_max: f64,
    /// DH_DZ_JERK (m/s³).
    pub jerk_max: f64,
    /// DH_U0 (m/s).
    pub u0: f64,
    /// DH_PITCH_MAX (rad).
    pub pitch_max: f64,
}

/// Lemma 1's room at the present speed: `|ż_d| + |d̂| < u0 sin θ_max`. d̂'s bound in force is
/// DH_DBIAS_MAX, at most [`BIAS_SHARE`] of `u0 sin θ_max`; the dive rate in force is DH_DZ_MAX
/// (the operator's ceiling), at most [`RATE_SHARE`] of what d̂'s bound leaves. So any DH_U0
/// works alone, in any order with the other two: a slower vehicle dives slower.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LemmaLimits {
    /// The dive-rate limit in force (m/s).
    pub dz_max: f64,
    /// d̂'s bound in force (m/s).
    pub bias_max: f64,
    /// `u0 sin θ_max` (m/s): the room both share.
    room: f64,
}

/// The share of `u0 sin θ_max` d̂'s bound may take.
pub const BIAS_SHARE: f64 = 0.5;
/// The share of what d̂'s bound leaves that the reference's rate may take.
pub const RATE_SHARE: f64 = 0.97;

impl LemmaLimits {
    /// For speed `u0`, pitch limit `pitch_max` (rad), the operator's DH_DZ_MAX and
    /// DH_DBIAS_MAX, with the heave-bias estimate on or off (its gain > 0).
    pub fn at(u0: f64, pitch_max: f64, dz_ceiling: f64, bias_ceiling: f64, bias_on: bool) -> Self {
        let room = u0 * pitch_max.sin().min(1.0);
        let bias_max = bias_ceiling.min(BIAS_SHARE * room).max(0.0);
        let used = if bias_on { bias_max } else { 0.0 };
        Self {
            dz_max: dz_ceiling.min(RATE_SHARE * (room - used)),
            bias_max,
            room,
        }
    }

    /// `u0 sin θ_max` (m/s).
    pub fn room(&self) -> f64 {
        self.room
    }

    pub fn from_params(p: &ParamStore) -> Self {
        let g = |n: Key| f64::from(p.get(n));
        Self::at(
            g(key::DH_U0),
            g(key::DH_PITCH_MAX).to_radians(),
            g(key::DH_DZ_MAX),
            g(key::DH_DBIAS_MAX),
            g(key::DH_GAMMA_Z) > 0.0,
        )
    }
}

impl RefLimits {
    /// The limits in force: DH_DZ_MAX is a ceiling, lowered to what Lemma 1 leaves at DH_U0
    /// ([`LemmaLimits`]).
    pub fn from_params(p: &ParamStore) -> Self {
        let g = |n: Key| f64::from(p.get(n));
        Self {
            dz_max: LemmaLimits::from_params(p).dz_max,
            acc_max: g(key::DH_DZ_ACC),
            jerk_max: g(key::DH_DZ_JERK),
            u0: g(key::DH_U0),
            pitch_max: g(key::DH_PITCH_MAX).to_radians(),
        }
    }

    /// The rules: positive finite limits, a pitch limit in (0, π/2], `dz_max < u0 sin θ_max`.
    pub fn validate(&self) -> Result<(), RefError> {
        for (name, value) in [
            ("dz_max", self.dz_max),
            ("acc_max", self.acc_max),
            ("jerk_max", self.jerk_max),
            ("u0", self.u0),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(RefError::NonPositive { name, value });
            }
        }
        if !(self.pitch_max > 0.0 && self.pitch_max <= std::f64::consts::FRAC_PI_2) {
            return Err(RefError::PitchLimit {
                value: self.pitch_max,
            });
        }
        let limit = self.u0 * self.pitch_max.sin();
        if self.dz_max >= limit {
            return Err(RefError::RateAbovePitchLimit {
                dz_max: self.dz_max,
                limit,
            });
        }
        Ok(())
    }
}

/// What the reference should do. Times of waypoints are seconds after the target was set.
#[derive(Debug, Clone, PartialEq)]
pub enum Target {
    /// Hold a depth (a set-point step).
    Hold { depth: f64 },
    /// `mean + amplitude sin(omega (t − t_start))` (the paper's trajectories 2 and 3).
    Sine {
        mean: f64,
        amplitude: f64,
        omega: f64,
    },
    /// From `from` to `to` at `rate` m/s (> 0), then hold `to`.
    Ramp { from: f64, to: f64, rate: f64 },
    /// Piecewise-linear through `(t, depth)` pairs, times strictly increasing; holds the first
    /// depth before the first time and the last after the last.
    Waypoints(Vec<(f64, f64)>),
}

impl Target {
    /// DH_TRAJ = 0: hold DH_DEPTH; 1: DH_DEPTH + DH_TRAJ_AMP sin(DH_TRAJ_OMG t).
    pub fn from_params(p: &ParamStore) -> Self {
        let depth = f64::from(p.get(key::DH_DEPTH));
        if p.get_int(key::DH_TRAJ) == 1 {
            Self::Sine {
                mean: depth,
                amplitude: f64::from(p.get(key::DH_TRAJ_AMP)),
                omega: f64::from(p.get(key::DH_TRAJ_OMG)),
            }
        } else {
            Self::Hold { depth }
        }
    }

    /// Refuse a target that is not finite, goes above the surface, or is malformed.
    pub fn validate(&self) -> Result<(), RefError> {
        let finite = |what: &'static str, v: f64| {
            if v.is_finite() {
                Ok(())
            } else {
                Err(RefError::NonFinite { what })
            }
        };
        let below = |what: &'static str, depth: f64| {
            if depth >= 0.0 {
                Ok(())
            } else {
                Err(RefError::AboveSurface { what, depth })
            }
        };
        match self {
            Self::Hold { depth } => {
                finite("hold depth", *depth)?;
                below("hold depth", *depth)
            }
            Self::Sine {
                mean,
                amplitude,
                omega,
            } => {
                finite("sine mean", *mean)?;
                finite("sine amplitude", *amplitude)?;
                finite("sine omega", *omega)?;
                below("sine mean - |amplitude|", mean - amplitude.abs())
            }
            Self::Ramp { from, to, rate } => {
                finite("ramp from", *from)?;
                finite("ramp to", *to)?;
                if !(rate.is_finite() && *rate > 0.0) {
                    return Err(RefError::NonPositive {
                        name: "ramp rate",
                        value: *rate,
                    });
                }
                below("ramp from", *from)?;
                below("ramp to", *to)
            }
            Self::Waypoints(points) => {
                if points.is_empty() {
                    return Err(RefError::Waypoints {
                        reason: "the list is empty".into(),
                    });
                }
                for (n, &(t, d)) in points.iter().enumerate() {
                    if !(t.is_finite() && d.is_finite()) {
                        return Err(RefError::Waypoints {
                            reason: format!("point {n} ({t}, {d}) is not finite"),
                        });
                    }
                    if d < 0.0 {
                        return Err(RefError::AboveSurface {
                            what: "a waypoint",
                            depth: d,
                        });
                    }
                    if n > 0 && t <= points[n - 1].0 {
                        return Err(RefError::Waypoints {
                            reason: format!(
                                "point {n} time {t} s does not come after {} s",
                                points[n - 1].0
                            ),
                        });
                    }
                }
                Ok(())
            }
        }
    }

    /// A target with a known end: from `tau` = `.0` on it only moves toward its last depth
    /// `.1`, where it comes to rest (a ramp from its start, waypoints on their last leg).
    pub fn final_leg(&self) -> Option<(f64, f64)> {
        match self {
            Self::Ramp { to, .. } => Some((0.0, *to)),
            Self::Waypoints(points) if points.len() >= 2 => {
                Some((points[points.len() - 2].0, points[points.len() - 1].1))
            }
            _ => None,
        }
    }

    /// The target's own signal at `tau` seconds after it was set.
    pub fn sample(&self, tau: f64) -> RefSample {
        match self {
            Self::Hold { depth } => RefSample {
                z: *depth,
                ..RefSample::default()
            },
            Self::Sine {
                mean,
                amplitude: a,
                omega: w,
            } => {
                let (s, c) = (w * tau).sin_cos();
                RefSample {
                    z: mean + a * s,
                    z_dot: a * w * c,
                    z_ddot: -a * w * w * s,
                    z_dddot: -a * w * w * w * c,
                }
            }
            Self::Ramp { from, to, rate } => {
                let span = to - from;
                let duration = span.abs() / rate;
                if tau <= 0.0 {
                    RefSample {
                        z: *from,
                        ..RefSample::default()
                    }
                } else if tau < duration {
                    let v = rate.copysign(span);
                    RefSample {
                        z: from + v * tau,
                        z_dot: v,
                        ..RefSample::default()
                    }
                } else {
                    RefSample {
                        z: *to,
                        ..RefSample::default()
                    }
                }
            }
            Self::Waypoints(points) => {
                let hold = |d: f64| RefSample {
                    z: d,
                    ..RefSample::default()
                };
                let Some(&(t0, d0)) = points.first() else {
                    return RefSample::default();
                };
                if tau <= t0 {
                    return hold(d0);
                }
                let next = points.partition_point(|&(t, _)| t <= tau);
                if next >= points.len() {
                    return hold(points[points.len() - 1].1);
                }
                let (ta, da) = points[next - 1];
                let (tb, db) = points[next];
                let v = (db - da) / (tb - ta);
                RefSample {
                    z: da + v * (tau - ta),
                    z_dot: v,
                    ..RefSample::default()
                }
            }
        }
    }
}

/// Follower state: depth, rate, acceleration of the reference.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Kinematic {
    p: f64,
    v: f64,
    a: f64,
}

/// The generator.
#[derive(Debug, Clone)]
pub struct ReferenceGenerator {
    limits: RefLimits,
    target: Target,
    raw: bool,
    /// Vehicle time the target was set (its phase origin).
    t_start: f64,
    /// Time of the follower state, `None` before the first engage/step.
    t_state: Option<f64>,
    state: Kinematic,
    /// Jerk the next sub-step applies (reported as z⃛_d).
    jerk: f64,
    /// The deepest the follower may go (m; depth hold's floor over the seafloor), if any.
    deepest: Option<f64>,
}

impl ReferenceGenerator {
    /// A generator holding `target`, not yet engaged. Refuses limits that break the rules.
    pub fn new(limits: RefLimits, target: Target) -> Result<Self, RefError> {
        limits.validate()?;
        target.validate()?;
        Ok(Self {
            limits,
            target,
            raw: false,
            t_start: 0.0,
            t_state: None,
            state: Kinematic::default(),
            jerk: 0.0,
            deepest: None,
        })
    }

    /// From DH_DZ_MAX, DH_DZ_ACC, DH_DZ_JERK, DH_U0, DH_PITCH_MAX and the DH_DEPTH/DH_TRAJ* target.
    pub fn from_params(p: &ParamStore) -> Result<Self, RefError> {
        Self::new(RefLimits::from_params(p), Target::from_params(p))
    }

    /// New limits from the store; the target and the follower state are kept. On `Err`
    /// nothing changes.
    pub fn set_params(&mut self, p: &ParamStore) -> Result<(), RefError> {
        self.set_limits(RefLimits::from_params(p))
    }

    pub fn set_limits(&mut self, limits: RefLimits) -> Result<(), RefError> {
        limits.validate()?;
        self.limits = limits;
        Ok(())
    }

    /// Go no deeper than `deepest` (m), whatever the target asks: the follower comes to rest
    /// on it at its limits (from below, it climbs to it). `None`: the target alone.
    pub fn set_deepest(&mut self, deepest: Option<f64>) {
        self.deepest = deepest.filter(|d| d.is_finite());
    }

    /// The depth the target asks at `t` and the floor, when the floor cuts it.
    pub fn cut_by_floor(&self, t: f64) -> Option<(f64, f64)> {
        let floor = self.deepest?;
        let asked = self.target.sample(t - self.t_start).z;
        (asked > floor).then_some((asked, floor))
    }

    /// `z`, or the floor when it is deeper.
    fn at_most_deepest(&self, z: f64) -> f64 {
        self.deepest.map_or(z, |d| z.min(d))
    }

    /// The goal `g` under the floor: at or above it unchanged, below it the floor, at rest.
    fn floored(&self, g: RefSample) -> RefSample {
        match self.deepest {
            Some(d) if g.z > d => RefSample {
                z: d,
                ..RefSample::default()
            },
            _ => g,
        }
    }

    pub fn limits(&self) -> &RefLimits {
        &self.limits
    }

    pub fn target(&self) -> &Target {
        &self.target
    }

    /// Raw mode: output the target's own signal, no limits (paper reproduction).
    pub fn set_raw(&mut self, raw: bool) {
        self.raw = raw;
    }

    pub fn is_raw(&self) -> bool {
        self.raw
    }

    /// Restart the follower at the measured depth and rate, with zero acceleration.
    /// Non-finite inputs are refused and change nothing.
    pub fn engage(&mut self, t: f64, z: f64, z_dot: f64) -> Result<(), RefError> {
        for (what, v) in [
            ("engage time", t),
            ("measured depth", z),
            ("measured rate", z_dot),
        ] {
            if !v.is_finite() {
                return Err(RefError::NonFinite { what });
            }
        }
        let (p, v) = self.start(z, z_dot);
        self.state = Kinematic { p, v, a: 0.0 };
        self.t_state = Some(t);
        self.jerk = self.jerk_for(t, &self.state, SUBSTEP);
        Ok(())
    }

    /// Where the follower starts from a measured depth and rate: at or below the surface,
    /// and not climbing faster than a stop under DH_DZ_ACC and DH_DZ_JERK, from zero
    /// acceleration, allows before reaching it.
    fn start(&self, z: f64, z_dot: f64) -> (f64, f64) {
        let p = z.max(0.0);
        let (acc, jerk) = (self.limits.acc_max, self.limits.jerk_max);
        // An S-curve stop from v: v (v/A + A/J) / 2 long when v ≥ A²/J (acceleration reaches
        // A), else v √(v/J). The largest v whose stop fits in p:
        let ramp = acc / jerk;
        let trapezoid = 0.5 * acc * ((ramp * ramp + 8.0 * p / acc).sqrt() - ramp);
        let climb_max = if trapezoid >= acc * ramp {
            trapezoid
        } else {
            (p * p * jerk).cbrt()
        };
        (p, z_dot.max(-climb_max))
    }

    /// A new target from time `t`, restarting the follower at the measured depth and rate
    /// (the reference's acceleration carries over, clipped to the limit). On `Err` nothing
    /// changes.
    pub fn set_target(
        &mut self,
        t: f64,
        target: Target,
        z: f64,
        z_dot: f64,
    ) -> Result<(), RefError> {
        target.validate()?;
        for (what, v) in [
            ("target time", t),
            ("measured depth", z),
            ("measured rate", z_dot),
        ] {
            if !v.is_finite() {
                return Err(RefError::NonFinite { what });
            }
        }
        let a = if self.t_state.is_some() {
            self.state
                .a
                .clamp(-self.limits.acc_max, self.limits.acc_max)
        } else {
            0.0
        };
        self.target = target;
        self.t_start = t;
        let (p, v) = self.start(z, z_dot);
        // A climb cut to what can still stop before the surface must not be accelerating.
        let a = if v > z_dot { a.max(0.0) } else { a };
        self.state = Kinematic { p, v, a };
        self.t_state = Some(t);
        self.jerk = self.jerk_for(t, &self.state, SUBSTEP);
        Ok(())
    }

    /// Hold `depth` from now on without restarting the follower: it keeps its state and
    /// approaches the new depth under its limits (the altitude hold moves its goal every
    /// tick). On `Err` nothing changes.
    pub fn chase(&mut self, depth: f64) -> Result<(), RefError> {
        let target = Target::Hold { depth };
        target.validate()?;
        self.target = target;
        Ok(())
    }

    /// The reference at vehicle time `t`. Before any engage the follower starts on the target
    /// itself. A `t` that does not advance (or is not finite) returns the current sample.
    pub fn step(&mut self, t: f64) -> RefSample {
        if self.raw {
            let tau = if t.is_finite() { t - self.t_start } else { 0.0 };
            let s = self.target.sample(tau);
            if t.is_finite() {
                self.state = Kinematic {
                    p: s.z,
                    v: s.z_dot,
                    a: s.z_ddot,
                };
                self.t_state = Some(t);
                self.jerk = s.z_dddot;
            }
            return s;
        }
        let Some(t_state) = self.t_state else {
            if t.is_finite() {
                let s = self.target.sample(t - self.t_start);
                self.state = Kinematic {
                    p: s.z,
                    v: s.z_dot.clamp(-self.limits.dz_max, self.limits.dz_max),
                    a: 0.0,
                };
                self.t_state = Some(t);
                self.jerk = self.jerk_for(t, &self.state, SUBSTEP);
            }
            return self.sample();
        };
        if t.is_finite() && t > t_state && self.at_rest_on_hold() {
            // At rest on a held depth every sub-step's jerk is 0 and the state stays put.
            self.t_state = Some(t);
            self.jerk = 0.0;
        } else if t.is_finite() && t > t_state {
            let span = (t - t_state).min(MAX_ADVANCE);
            let n = (span / SUBSTEP).ceil().max(1.0);
            let h = span / n;
            let mut time = t - span;
            for _ in 0..n as usize {
                let j = self.jerk_for(time, &self.state, h);
                let Kinematic { p, v, a } = self.state;
                self.state = Kinematic {
                    p: p + h * (v + h * (a / 2.0 + h * j / 6.0)),
                    v: v + h * (a + h * j / 2.0),
                    a: a + h * j,
                };
                time += h;
            }
            self.t_state = Some(t);
            self.jerk = self.jerk_for(t, &self.state, SUBSTEP);
        }
        self.sample()
    }

    /// The follower has come to rest on a held depth: within [`REST`] of it in position,
    /// rate and acceleration, it is put exactly there. (The linear law's approach ends in a
    /// floating-point stall — 4·10⁻¹⁴ m off at 10 m with a rate of −6·10⁻¹⁴ m/s that p + h v
    /// can no longer resolve — which would keep every sub-step running for ever.)
    fn at_rest_on_hold(&mut self) -> bool {
        let Target::Hold { depth } = self.target else {
            return false;
        };
        let depth = self.at_most_deepest(depth);
        let k = &self.state;
        let rest = (k.p - depth).abs() <= REST && k.v.abs() <= REST && k.a.abs() <= REST;
        if rest {
            self.state = Kinematic {
                p: depth,
                v: 0.0,
                a: 0.0,
            };
        }
        rest
    }

    fn sample(&self) -> RefSample {
        RefSample {
            z: self.state.p,
            z_dot: self.state.v,
            z_ddot: self.state.a,
            z_dddot: self.jerk,
        }
    }

    /// The follower's jerk for state `k` at time `t` over a sub-step `h`: the jerk, within the
    /// limits, after which the follower — braking as hard as the limits allow — would come to
    /// rest relative to the target exactly on it (the module comment); on a target's final
    /// leg, no more toward its end than would bring it to rest there.
    fn jerk_for(&self, t: f64, k: &Kinematic, h: f64) -> f64 {
        let RefLimits {
            dz_max,
            acc_max,
            jerk_max,
            ..
        } = self.limits;
        let tau = t - self.t_start;
        let goal = self.floored(self.target.sample(tau));
        // The rate reached if the acceleration were taken to 0 at once (rate limit check).
        let v_pred = |j: f64| {
            let n = advance(k, h, j);
            n.v + n.a * n.a.abs() / (2.0 * jerk_max)
        };
        // Feasible jerks: |j| ≤ J, |a| ≤ A after the sub-step, |v_pred| ≤ V.
        let mut hi = jerk_max.min((acc_max - k.a) / h);
        let mut lo = (-jerk_max).max((-acc_max - k.a) / h);
        if lo > hi {
            // Only after a limit change: recover the acceleration limit first.
            return if k.a > 0.0 { -jerk_max } else { jerk_max };
        }
        if v_pred(hi) > dz_max {
            hi = if v_pred(lo) > dz_max {
                lo
            } else {
                bisect(lo, hi, |j| v_pred(j) > dz_max)
            };
        }
        if v_pred(lo) < -dz_max {
            lo = if v_pred(hi) < -dz_max {
                hi
            } else {
                bisect(lo, hi, |j| v_pred(j) >= -dz_max)
            };
        }
        let chase = self.jerk_toward(&goal, k, h, lo, hi);
        // Braking to rest on `end` bounds the jerk toward it: no overshoot of a known end.
        let brake_for = |j: f64, end: f64| {
            let rest = RefSample {
                z: end,
                ..RefSample::default()
            };
            let stop = self.jerk_toward(&rest, k, h, lo, hi);
            if end > k.p { j.min(stop) } else { j.max(stop) }
        };
        let j = match self.target.final_leg() {
            Some((from, end)) if tau >= from && self.at_most_deepest(end) != k.p => {
                brake_for(chase, self.at_most_deepest(end))
            }
            _ => chase,
        };
        // A moving target cut at the floor: brake for the floor before reaching it.
        match self.deepest {
            Some(d) if d > k.p => brake_for(j, d),
            _ => j,
        }
    }

    /// The jerk in `[lo, hi]` after which the follower in state `k`, braking at the limits,
    /// comes to rest relative to `goal` (moving at its own rate and acceleration) exactly on it.
    fn jerk_toward(&self, goal: &RefSample, k: &Kinematic, h: f64, lo: f64, hi: f64) -> f64 {
        let RefLimits {
            dz_max,
            acc_max,
            jerk_max,
            ..
        } = self.limits;
        // Close to the goal a linear law of bandwidth ω (a triple pole at −ω) takes over:
        // the time-optimal rule alone would chatter ±J around rest.
        let omega = (4.0 * jerk_max / acc_max)
            .max(4.0 * (jerk_max / dz_max).sqrt())
            .min(0.2 / SUBSTEP);
        let (e, ev, ea) = (k.p - goal.z, k.v - goal.z_dot, k.a - goal.z_ddot);
        let w2 = omega * omega;
        if e.abs() * w2 * omega <= jerk_max
            && ev.abs() * w2 <= jerk_max
            && ea.abs() * omega <= jerk_max
        {
            let linear = goal.z_dddot - (w2 * omega * e + 3.0 * w2 * ev + 3.0 * omega * ea);
            return linear.clamp(lo, hi);
        }
        // Where the follower would come to rest relative to the goal after jerk j.
        let tail = |j: f64| {
            let n = advance(k, h, j);
            let rel_p = n.p - (goal.z + h * (goal.z_dot + h * goal.z_ddot / 2.0));
            let rel_v = n.v - (goal.z_dot + h * goal.z_ddot);
            let rel_a = n.a - goal.z_ddot;
            rel_p + stop_offset(rel_v, rel_a, acc_max, jerk_max)
        };
        if tail(lo) >= 0.0 {
            lo
        } else if tail(hi) <= 0.0 {
            hi
        } else {
            bisect(lo, hi, |j| tail(j) > 0.0)
        }
    }
}

/// The follower state `k` after `h` seconds at jerk `j`.
fn advance(k: &Kinematic, h: f64, j: f64) -> Kinematic {
    Kinematic {
        p: k.p + h * (k.v + h * (k.a / 2.0 + h * j / 6.0)),
        v: k.v + h * (k.a + h * j / 2.0),
        a: k.a + h * j,
    }
}

/// The boundary of a monotone predicate on `[lo, hi]` (false at `lo`, true at `hi`).
fn bisect(mut lo: f64, mut hi: f64, above: impl Fn(f64) -> bool) -> f64 {
    for _ in 0..32 {
        let mid = 0.5 * (lo + hi);
        if above(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Displacement while bringing rate `v` and acceleration `a` to rest as fast as the limits
/// `|a| ≤ A`, `|j| ≤ J` allow: jerk toward a peak acceleration, hold it, jerk back to 0.
fn stop_offset(v: f64, a: f64, acc_max: f64, jerk_max: f64) -> f64 {
    let mut k = Kinematic { p: 0.0, v, a };
    let mut phase = |j: f64, dt: f64| {
        let dt = dt.max(0.0);
        k = Kinematic {
            p: k.p + dt * (k.v + dt * (k.a / 2.0 + dt * j / 6.0)),
            v: k.v + dt * (k.a + dt * j / 2.0),
            a: k.a + dt * j,
        };
    };
    let v_pred = v + a * a.abs() / (2.0 * jerk_max);
    if v_pred == 0.0 {
        phase(-a.signum() * jerk_max, a.abs() / jerk_max);
        return k.p;
    }
    let s = -v_pred.signum();
    let peak2 = (a * a - 2.0 * s * jerk_max * v) / 2.0;
    let peak = s * peak2.max(0.0).sqrt().min(acc_max);
    let t1 = (peak - a) / (s * jerk_max);
    let t2 = if peak.abs() < acc_max {
        0.0
    } else {
        (-v - (2.0 * peak * peak - a * a) / (2.0 * s * jerk_max)) / peak
    };
    phase(s * jerk_max, t1);
    phase(0.0, t2);
    phase(-s * jerk_max, peak.abs() / jerk_max);
    k.p
}
