//! The pilot: one control tick of the depth hold — estimator state → reference → depth law,
//! surge loop, heading loop → fin and propeller commands. It is the single place where the
//! pieces of `control` and `estimate` are wired, and both the daemon (`depthhold run`) and the
//! offline simulator (`depthhold-sitl sim`) drive it, so the simulator measures exactly what the
//! daemon would do. Pure: vehicle time is passed in; no I/O, no clock.
//!
//! Speed gate (DH_SPD_GATE): the fins' authority grows with u², and the laws are designed at
//! u0. While the vehicle is slower than DH_SPD_GATE·DH_U0 — accelerating from rest, or slowed
//! down — the reference is the present depth, level, within [`GATE_BAND`] of the depth at which
//! the gate closed (beyond, that band's edge), and the adaptation (Θ̂, d̂) is frozen, so the
//! vehicle gets up to speed level and only then follows the set-point; it reopens
//! [`GATE_HYSTERESIS`]·DH_U0 faster, and the reference then starts from the measured depth and
//! rate. Without it a depth change started from rest saturates the
//! fins at low speed and can leave REMUS in a self-sustained pitch limit cycle. The speed it
//! reads is the faster of the measured one (a DVL: over ground) and the surge model's speed
//! through the water (the propeller's thrust against the drag), the latter at most
//! [`GATE_CURRENT`] above the former: a head current slows the vehicle over ground, not
//! through the water its fins work in. Not applied in raw reference
//! mode (the paper's runs) or when the speed is the nominal DH_U0 (no DVL, no surge model).
//! The band keeps a vehicle that cannot get up to speed from wandering with its reference;
//! holding the very depth it closed at instead pitched a heavy REMUS (−6 N) engaged at rest
//! at the surface up to 42° and stalled it there at 0.46 m/s.
//!
//! Besides the normal tick it computes the surfacing command of a latched failsafe
//! ([`Pilot::surfacing`]): which state the daemon is in is the supervisor's business, not the
//! pilot's, so the offline simulator keeps flying the laws alone.
//!
//! Identification (DH_IDENT, [`crate::control::excitation`]): while the manoeuvre flies, its
//! relays take the fins from the loops (the stern plane throughout, with the depth law's
//! adaptation frozen; the rudder; the propeller in its last phase), about trims taken from
//! the hold's own commands. When it ends the depth law restarts from the measured depth, as
//! on engaging, and the heading hold captures the present heading.

use super::envelope::{Envelope, EnvelopeConfig, Shortfall};
use crate::control::altitude::{self, AltitudeConfig, AltitudeGoal};
use crate::control::excitation::{self, Abort, Excitation, ExcitationConfig, Phase};
use crate::control::predictor::{PitchModel, predict};
use crate::control::{
    DepthController, DepthOutput, Fault, HeadingController, HeadingOutput, Law, Measurement,
    RefError, RefSample, ReferenceGenerator, Regressor, SurgeController, SurgeOutput, Target,
};
use crate::estimate::{Attitude, Estimator, EstimatorConfig, VehicleState};
use crate::params::ParamStore;

/// What the pilot asks of the actuators.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Commands {
    /// Stern plane (rad), δs > 0 pitches the nose down.
    pub stern: f64,
    /// Rudder (rad), δr > 0 yaws to port.
    pub rudder: f64,
    /// Propeller thrust (N).
    pub thrust: f64,
}

impl Commands {
    /// Fins neutral, propeller stopped.
    pub const NEUTRAL: Self = Self {
        stern: 0.0,
        rudder: 0.0,
        thrust: 0.0,
    };
}

/// The surfacing command of a latched failsafe (DH_SURF_*): a PD on pitch toward a nose-up
/// attitude with the stern plane, the propeller at a fixed thrust, the rudder neutral.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfacingConfig {
    /// Pitch to hold (rad, nose up positive).
    pub pitch: f64,
    /// Stern plane per radian of pitch error.
    pub kp: f64,
    /// Stern plane per rad/s of pitch rate (s).
    pub kd: f64,
    /// Propeller thrust (N).
    pub thrust: f64,
    /// Fin limit (rad).
    pub fin_max: f64,
}

impl SurfacingConfig {
    pub fn from_params(p: &ParamStore) -> Self {
        let g = |n: &str| f64::from(p.get(n));
        Self {
            pitch: g("DH_SURF_PITCH").to_radians(),
            kp: g("DH_SURF_KP"),
            kd: g("DH_SURF_KD"),
            thrust: g("DH_SURF_THR").clamp(0.0, g("DH_THR_MAX")),
            fin_max: g("DH_FIN_MAX").to_radians(),
        }
    }

    /// `δs = kp (θ − θ_surf) + kd q`, clipped: below the surfacing pitch δs < 0, the nose-up
    /// moment (δs > 0 pitches the nose down). Without an attitude (stale telemetry) the fins
    /// stay neutral and only the propeller works: a blind deflection could loop the vehicle.
    pub fn command(&self, attitude: Option<&Attitude>) -> Commands {
        let stern = match attitude {
            Some(a) if a.pitch.is_finite() && a.q.is_finite() => (self.kp * (a.pitch - self.pitch)
                + self.kd * a.q)
                .clamp(-self.fin_max, self.fin_max),
            _ => 0.0,
        };
        Commands {
            stern,
            rudder: 0.0,
            thrust: self.thrust,
        }
    }
}

/// Everything one tick computed (for the actuators, the log and the ground station).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tick {
    pub t: f64,
    /// The estimated state the laws saw (`None`: no depth or attitude yet).
    pub state: Option<VehicleState>,
    pub reference: RefSample,
    /// The reference was held at the present depth: the measured speed is below the gate.
    pub speed_gated: bool,
    pub depth: DepthOutput,
    pub surge: SurgeOutput,
    pub heading: HeadingOutput,
    pub commands: Commands,
    /// The identification manoeuvre's phase this tick (`None`: not flying it).
    pub ident: Option<Phase>,
    /// The manoeuvre ended this tick.
    pub ident_end: Option<IdentEnd>,
    /// Altitude hold (DH_MODE 1): where it sent the reference this tick.
    pub altitude: Option<AltitudeGoal>,
}

/// How an identification manoeuvre ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum IdentEnd {
    Done,
    Aborted(Abort),
}

/// Why the manoeuvre cannot start; nothing changed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IdentRefusal {
    #[error("not engaged (arm, set DH_ENABLE 1 and wait for ENGAGED)")]
    NotEngaged,
    #[error("no depth and attitude")]
    NoState,
    #[error("at {depth:.2} m: needs at least {min:.2} m (DH_IDENT_MINZ and DH_IDENT_BAND)")]
    Shallow { depth: f64, min: f64 },
}

/// Time constant (s) of the trims the manoeuvre starts from: the hold's commands, smoothed.
const TRIM_TAU: f64 = 10.0;

/// The speed gate reopens this share of DH_U0 above where it closes.
pub const GATE_HYSTERESIS: f64 = 0.05;

/// The surge model's speed through the water counts for the speed gate only this far above
/// the DVL's over ground (m/s): the head current it may explain.
pub const GATE_CURRENT: f64 = 0.3;

/// While the speed gate is closed the reference follows the depth level within this far of
/// where it closed (m), and holds the nearer edge beyond.
pub const GATE_BAND: f64 = 1.0;

/// Why the pilot refused a configuration or a target; nothing changed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PilotError {
    #[error("reference: {0}")]
    Reference(#[from] RefError),
    #[error("no depth and attitude yet: cannot engage")]
    NoState,
}

#[derive(Debug, Clone)]
pub struct Pilot {
    estimator: Estimator,
    reference: ReferenceGenerator,
    depth: DepthController,
    surge: SurgeController,
    heading: HeadingController,
    surfacing: SurfacingConfig,
    /// DH_SPD_GATE · DH_U0 (m/s); 0 = off.
    speed_gate: f64,
    /// DH_U0 (m/s), for the gate's hysteresis.
    nominal_speed: f64,
    /// The depth the reference holds while the speed gate is closed (`None`: open).
    gated_at: Option<f64>,
    /// DH_LAG_S (s): the laws run this far ahead of the tick's sample; −1: `measured_lag`.
    lag_param: f64,
    /// The loop delay the daemon measured (s), for DH_LAG_S −1.
    measured_lag: Option<f64>,
    /// The lag in use (s).
    lead: f64,
    /// The stern commands sent, by the sample time of their tick.
    in_flight: InFlight,
    /// The target as the parameters define it (DH_DEPTH, DH_TRAJ*), to notice a change.
    param_target: Target,
    engaged: bool,
    /// The identification manoeuvre in flight, its settings, its last phase.
    ident: Option<Excitation>,
    ident_config: ExcitationConfig,
    ident_phase: Option<Phase>,
    /// The hold's commands low-passed (TRIM_TAU), and the time of the last.
    trim: Option<(f64, Commands)>,
    /// Adaptation frozen from outside (stale telemetry).
    frozen: bool,
    /// DH_MODE 1: the altitude hold's settings (`None`: depth hold).
    altitude: Option<AltitudeConfig>,
    /// DH_ALT_FLOOR 1: DH_ALT_MIN and DH_FS_TIMEOUT for depth hold's floor over the seafloor.
    floor: Option<AltitudeConfig>,
    /// The floor in force while engaged (m): the last one a fresh range gave, kept while the
    /// range is lost (the bottom it saw is still there).
    last_floor: Option<f64>,
    /// The floor's cut has been told since the engagement or the last parameter change.
    floor_told: bool,
    /// The floor cut the depth asked, not yet told: (asked, floor) (m).
    floor_news: Option<(f64, f64)>,
    /// The parameters as set (DH_SPD_AUTO may fly another DH_U0 than theirs).
    base: ParamStore,
    /// The stern plane's authority at the speed flown (`envelope.rs`).
    envelope: Envelope,
    /// A shortfall found and not yet told.
    shortfall: Option<Shortfall>,
}

fn altitude_config(p: &ParamStore) -> Option<AltitudeConfig> {
    (p.get_int("DH_MODE") == 1).then(|| AltitudeConfig::from_params(p))
}

fn floor_config(p: &ParamStore) -> Option<AltitudeConfig> {
    (p.get_int("DH_ALT_FLOOR") == 1).then(|| AltitudeConfig::from_params(p))
}

fn speed_gate(p: &ParamStore) -> f64 {
    f64::from(p.get("DH_SPD_GATE")) * f64::from(p.get("DH_U0"))
}

fn lag_param(p: &ParamStore) -> f64 {
    f64::from(p.get("DH_LAG_S"))
}

impl Pilot {
    pub fn new(p: &ParamStore) -> Result<Self, PilotError> {
        Ok(Self {
            estimator: Estimator::new(EstimatorConfig::from_params(p)),
            reference: ReferenceGenerator::from_params(p)?,
            depth: DepthController::new(p),
            surge: SurgeController::from_params(p),
            heading: HeadingController::from_params(p),
            surfacing: SurfacingConfig::from_params(p),
            speed_gate: speed_gate(p),
            nominal_speed: f64::from(p.get("DH_U0")),
            gated_at: None,
            lag_param: lag_param(p),
            measured_lag: None,
            lead: lag_param(p).max(0.0),
            in_flight: InFlight::default(),
            param_target: Target::from_params(p),
            engaged: false,
            ident: None,
            ident_config: ExcitationConfig::from_params(p),
            ident_phase: None,
            trim: None,
            frozen: false,
            altitude: altitude_config(p),
            floor: floor_config(p),
            last_floor: None,
            floor_told: false,
            floor_news: None,
            base: p.clone(),
            envelope: Envelope::new(EnvelopeConfig::from_params(p)),
            shortfall: None,
        })
    }

    /// Apply a changed parameter set at vehicle time `t`. Gains take effect at the next tick
    /// without resetting any state; a changed set-point or trajectory restarts the reference
    /// from the measured depth and rate. On `Err` nothing changes.
    pub fn set_params(&mut self, t: f64, p: &ParamStore) -> Result<(), PilotError> {
        self.apply(t, p)?;
        self.base = p.clone();
        self.envelope.cfg = EnvelopeConfig::from_params(p);
        // DH_U0 again (an operator's change wins over DH_SPD_AUTO's), judged afresh.
        if self.engaged {
            self.envelope.start(t);
        }
        Ok(())
    }

    /// Fly at `u` m/s (DH_SPD_AUTO): the parameters as set with that DH_U0.
    fn fly_at(&mut self, t: f64, u: f64) {
        let mut p = self.base.clone();
        if p.set("DH_U0", u as f32).is_ok() {
            let _ = self.apply(t, &p);
        }
    }

    /// The STATUSTEXT for depth hold's floor cutting the depth asked: once per engagement and
    /// parameter change.
    pub fn take_floor_news(&mut self) -> Option<String> {
        self.floor_news.take().map(|(asked, floor)| {
            format!(
                "DH_ALT_FLOOR: the seafloor in sight allows no deeper than {floor:.1} m (DH_ALT_MIN over it), not the {asked:.1} m asked"
            )
        })
    }

    /// A shortfall of authority found since the last call (once per speed flown).
    pub fn take_shortfall(&mut self) -> Option<Shortfall> {
        self.shortfall.take()
    }

    /// [`Self::set_params`]'s work, for the parameters as set or with DH_SPD_AUTO's speed.
    fn apply(&mut self, t: f64, p: &ParamStore) -> Result<(), PilotError> {
        let target = Target::from_params(p);
        let mut reference = self.reference.clone();
        reference.set_params(p)?;
        let altitude = altitude_config(p);
        // Back to depth hold: the parameters' target again, from the measured state.
        let left_altitude = self.altitude.is_some() && altitude.is_none();
        if target != self.param_target || left_altitude {
            self.retarget(&mut reference, t, target.clone())?;
        }
        self.reference = reference;
        self.param_target = target;
        self.estimator.set_config(EstimatorConfig::from_params(p));
        self.depth.set_params(p);
        self.surge.set_params(p);
        self.heading.set_params(p);
        self.surfacing = SurfacingConfig::from_params(p);
        self.speed_gate = speed_gate(p);
        self.nominal_speed = f64::from(p.get("DH_U0"));
        self.lag_param = lag_param(p);
        self.ident_config = ExcitationConfig::from_params(p);
        self.altitude = altitude;
        self.floor = floor_config(p);
        // A new depth asked (or a changed floor) is told afresh if the floor cuts it.
        self.floor_told = false;
        if self.floor.is_none() {
            self.last_floor = None;
        }
        self.update_lead();
        Ok(())
    }

    /// A set-point from outside the parameters (e.g. SET_POSITION_TARGET_*), from time `t`.
    pub fn set_target(&mut self, t: f64, target: Target) -> Result<(), PilotError> {
        let mut reference = self.reference.clone();
        self.retarget(&mut reference, t, target)?;
        self.reference = reference;
        Ok(())
    }

    fn retarget(
        &self,
        reference: &mut ReferenceGenerator,
        t: f64,
        target: Target,
    ) -> Result<(), PilotError> {
        match self.estimator.state(t) {
            Some(s) => reference.set_target(t, target, s.z, s.z_dot)?,
            None => {
                // Not flying yet: the new target starts from itself at the next engage.
                target.validate()?;
                *reference = ReferenceGenerator::new(*reference.limits(), target)?;
            }
        }
        Ok(())
    }

    /// Start holding at vehicle time `t`: the reference starts at the measured depth and rate
    /// (so x1 starts at zero), the heading hold captures the measured heading.
    pub fn engage(&mut self, t: f64) -> Result<(), PilotError> {
        let s = self.estimator.state(t).ok_or(PilotError::NoState)?;
        self.reference.engage(t, s.z, s.z_dot)?;
        if let Some(cfg) = &self.altitude {
            // A seafloor seen before a disarm is no evidence of the bottom now: the hold
            // starts at the present depth and waits for a fresh range.
            if altitude::range_lost(cfg, self.estimator.seafloor(), t) {
                self.estimator.forget_seafloor();
            }
            self.reference.chase(s.z.max(0.0))?;
        }
        self.heading.engage(s.attitude.yaw);
        self.depth.reset();
        self.surge.reset();
        self.gated_at = None;
        self.last_floor = None;
        self.floor_told = false;
        self.envelope.start(t);
        self.engaged = true;
        Ok(())
    }

    /// Stop holding (and any identification manoeuvre). Θ̂ is kept for the next engagement.
    pub fn disengage(&mut self) {
        if self.envelope.raised().is_some() {
            // Back to DH_U0 for the next engagement.
            let base = self.base.clone();
            let _ = self.apply(0.0, &base);
        }
        self.envelope.stop();
        self.engaged = false;
        self.last_floor = None;
        self.floor_told = false;
        self.heading.disengage();
        self.ident = None;
        self.ident_phase = None;
        self.trim = None;
    }

    /// Start the identification manoeuvre at `t` (DH_IDENT 1): engaged, with a state, deep
    /// enough that its depth band stays under water.
    pub fn start_identification(&mut self, t: f64) -> Result<(), IdentRefusal> {
        if !self.engaged {
            return Err(IdentRefusal::NotEngaged);
        }
        let s = self.estimator.state(t).ok_or(IdentRefusal::NoState)?;
        let c = self.ident_config;
        let min = f64::max(c.min_depth, c.band + 0.5);
        if s.z < min {
            return Err(IdentRefusal::Shallow { depth: s.z, min });
        }
        let trim = self.trim.map_or(Commands::NEUTRAL, |(_, c)| c);
        self.ident = Some(Excitation::start(
            c,
            t,
            &s.measurement(),
            trim.stern,
            trim.rudder,
            trim.thrust,
        ));
        Ok(())
    }

    /// Stop the manoeuvre (DH_IDENT set back to 0): the loops take their channels back.
    pub fn stop_identification(&mut self, t: f64) {
        if self.ident.take().is_some() {
            let phase = self.ident_phase.take();
            self.resume(t, phase);
        }
    }

    pub fn is_identifying(&self) -> bool {
        self.ident.is_some()
    }

    /// The loops take the fins back after the manoeuvre (that was in `phase`).
    fn resume(&mut self, t: f64, phase: Option<Phase>) {
        let Some(s) = self.estimator.state(t) else {
            return;
        };
        if phase.is_some() {
            let _ = self.reference.engage(t, s.z, s.z_dot);
            self.depth.reset();
            self.heading.engage(s.attitude.yaw);
        }
    }

    pub fn is_engaged(&self) -> bool {
        self.engaged
    }

    /// The speed gate is closed: the vehicle is too slow for the laws (module comment).
    pub fn speed_gated(&self) -> bool {
        self.engaged && self.gated_at.is_some()
    }

    /// An autopilot reboot: forget every sample and the reference state; keep Θ̂.
    pub fn reboot(&mut self) {
        self.estimator.reset();
        self.depth.reset();
        self.engaged = false;
    }

    /// Freeze or release the adaptation (stale telemetry freezes it).
    pub fn freeze_adaptation(&mut self, frozen: bool) {
        self.frozen = frozen;
        self.depth.freeze_adaptation(frozen);
    }

    pub fn estimator(&self) -> &Estimator {
        &self.estimator
    }

    /// Feed telemetry here.
    pub fn estimator_mut(&mut self) -> &mut Estimator {
        &mut self.estimator
    }

    pub fn reference(&self) -> &ReferenceGenerator {
        &self.reference
    }

    /// Raw reference mode and other direct uses (the paper's reproduction).
    pub fn reference_mut(&mut self) -> &mut ReferenceGenerator {
        &mut self.reference
    }

    pub fn depth_controller(&self) -> &DepthController {
        &self.depth
    }

    pub fn law(&self) -> Law {
        self.depth.law()
    }

    /// The surfacing command at vehicle time `t` (a latched failsafe): from the attitude when
    /// `fresh`, else fins neutral with the propeller on. The reference keeps moving, so a later
    /// re-engage starts from a current state.
    pub fn surfacing(&mut self, t: f64, fresh: bool) -> Commands {
        self.reference.step(t);
        let attitude = if fresh {
            self.estimator.state(t).map(|s| s.attitude)
        } else {
            None
        };
        self.surfacing.command(attitude.as_ref())
    }

    pub fn surfacing_config(&self) -> &SurfacingConfig {
        &self.surfacing
    }

    /// The loop delay measured by the daemon (used under DH_LAG_S −1); `None`: unknown.
    pub fn set_measured_lag(&mut self, lag: Option<f64>) {
        self.measured_lag = lag;
        self.update_lead();
    }

    /// The lag the laws run ahead by (s).
    pub fn lead(&self) -> f64 {
        self.lead
    }

    fn update_lead(&mut self) {
        self.lead = if self.lag_param < 0.0 {
            self.measured_lag.unwrap_or(0.0)
        } else {
            self.lag_param
        };
    }

    /// `meas` (sampled at `t`) carried DH_LAG_S forward on the law's pitch model, driven by
    /// the commands in flight: the one of the tick `lag` before each instant.
    fn predicted(&self, t: f64, meas: &Measurement) -> Measurement {
        if self.lead <= 0.0 {
            return *meas;
        }
        let cfg = self.depth.backstepping_config();
        let model = PitchModel {
            mq: cfg.mq,
            fs: cfg.fs,
            theta_hat: self.depth.theta_hat(),
            regressor: Regressor::new(cfg.phi_mask),
        };
        predict(meas, &model, self.lead, |s| {
            self.in_flight.at(t + s - self.lead)
        })
    }

    /// One control tick at vehicle time `t`. Not engaged, or no state yet: neutral fins and
    /// no thrust, with the reason in `depth.fault`.
    pub fn tick(&mut self, t: f64) -> Tick {
        let state = self.estimator.state(t);
        let speed_gated = match state {
            Some(s) if self.engaged && !self.reference.is_raw() => self.gate(t, &s),
            _ => false,
        };
        let altitude = self.chase_altitude(t, state.is_some() && !speed_gated);
        // Depth hold with a rangefinder (DH_ALT_FLOOR 1): no deeper than DH_ALT_MIN over the
        // seafloor, said when it starts cutting the depth asked.
        let floor = match (altitude, &self.floor) {
            (None, Some(cfg)) if self.engaged => {
                let fresh = altitude::floor(cfg, self.estimator.seafloor(), t);
                self.last_floor = fresh.or(self.last_floor);
                self.last_floor
            }
            _ => None,
        };
        self.reference.set_deepest(floor);
        if let (Some(cut), false) = (self.reference.cut_by_floor(t), self.floor_told) {
            self.floor_news = Some(cut);
            self.floor_told = true;
        }
        // The fins act DH_LAG_S after the sample: the laws run for that instant, on the
        // state predicted over the commands still in flight.
        let t_act = t + self.lead;
        let reference = match (self.gated_at, state) {
            // Closed: level at the present depth — asked to hold a depth at low speed, a heavy
            // vehicle pitches up into a stall — but never more than GATE_BAND from where it
            // closed (the follower is not stepped).
            (Some(z), Some(s)) if speed_gated => RefSample {
                z: s.z
                    .clamp(z - GATE_BAND, z + GATE_BAND)
                    .min(floor.unwrap_or(f64::INFINITY)),
                ..RefSample::default()
            },
            _ => self.reference.step(t_act),
        };
        let (Some(s), true) = (state, self.engaged) else {
            self.in_flight.push(t, 0.0);
            let fault = if state.is_none() {
                Fault::NoState
            } else {
                Fault::NotEngaged
            };
            return Tick {
                t,
                state,
                reference,
                speed_gated,
                depth: DepthOutput::safe(fault),
                surge: SurgeOutput {
                    thrust: 0.0,
                    error: 0.0,
                    saturated: false,
                    fault: Some(fault),
                },
                heading: HeadingOutput::safe(fault),
                commands: Commands::NEUTRAL,
                ident: None,
                ident_end: None,
                altitude,
            };
        };
        let meas = s.measurement();
        let (excite, ident_end) = self.excite(t, &meas);
        let stern_taken = excite.is_some_and(|x| x.stern.is_some());
        self.depth
            .freeze_adaptation(self.frozen || stern_taken || speed_gated);
        let ahead = self.predicted(t, &meas);
        let depth = self.depth.step(t_act, &ahead, &reference);
        let surge = self.surge.step(t, &meas);
        let heading = self.heading.step(&meas);
        let mut commands = Commands {
            stern: depth.stern,
            rudder: heading.rudder,
            thrust: surge.thrust,
        };
        match excite {
            Some(x) => {
                commands.stern = x.stern.unwrap_or(commands.stern);
                commands.rudder = x.rudder.unwrap_or(commands.rudder);
                commands.thrust = x.thrust.unwrap_or(commands.thrust);
            }
            None => {
                self.update_trim(t, &commands);
                self.check_authority(t, speed_gated);
            }
        }
        self.in_flight.push(t, commands.stern);
        Tick {
            t,
            state,
            reference,
            speed_gated,
            depth,
            surge,
            heading,
            commands,
            ident: excite.map(|x| x.phase),
            ident_end,
            altitude,
        }
    }

    /// The speed gate at `t` for the state `s`: whether it is closed. Closing notes the depth
    /// it closed at (the band's centre); reopening restarts the reference from the measured
    /// depth and rate.
    fn gate(&mut self, t: f64, s: &VehicleState) -> bool {
        if self.speed_gate.is_nan() || self.speed_gate <= 0.0 {
            self.gated_at = None;
            return false;
        }
        // Through the water where the surge model knows it — believed only within
        // GATE_CURRENT of what a DVL measures over ground, the current that can tell them
        // apart: the model is the commanded thrust's guess, and ahead of a vehicle that
        // coasted while the daemon commanded nothing (an autopilot reboot) — over ground where
        // a DVL does.
        let speed = match self.estimator.model_speed(t) {
            Some(model) if s.speed_measured => s.u.max(model.min(s.u + GATE_CURRENT)),
            _ => s.u,
        };
        let u0 = self.nominal_speed;
        match self.gated_at {
            None if speed < self.speed_gate => {
                self.gated_at = Some(s.z);
                true
            }
            Some(_) if speed >= self.speed_gate + GATE_HYSTERESIS * u0 => {
                self.gated_at = None;
                // From the measured state toward the target, as on engaging.
                let _ = self.reference.engage(t, s.z, s.z_dot);
                false
            }
            closed => closed.is_some(),
        }
    }

    /// Altitude hold (DH_MODE 1) without a range for DH_FS_TIMEOUT at `t`. Ranges stream
    /// while disarmed too, so arming over a bottom in sight finds one.
    pub fn range_lost(&self, t: f64) -> bool {
        self.altitude
            .is_some_and(|cfg| altitude::range_lost(&cfg, self.estimator.seafloor(), t))
    }

    /// DH_MODE 1: the altitude hold's goal at `t`, chased by the reference when `chase`
    /// (engaged with a state, not speed-gated) and there is one.
    fn chase_altitude(&mut self, t: f64, chase: bool) -> Option<AltitudeGoal> {
        let cfg = self.altitude?;
        let goal = altitude::goal(&cfg, self.estimator.seafloor(), t);
        if let (true, true, Some(depth)) = (chase, self.engaged, goal.depth()) {
            // A goal is finite and never above the surface: chase cannot refuse it.
            let _ = self.reference.chase(depth);
        }
        Some(goal)
    }

    /// The manoeuvre's tick: what it takes over, and whether it ended (the loops then take
    /// their channels back).
    fn excite(
        &mut self,
        t: f64,
        meas: &crate::control::Measurement,
    ) -> (Option<excitation::Excite>, Option<IdentEnd>) {
        let Some(e) = self.ident.as_mut() else {
            return (None, None);
        };
        let (excite, end) = match e.step(t, meas) {
            excitation::Step::Run(x) => (Some(x), None),
            excitation::Step::Done => (None, Some(IdentEnd::Done)),
            excitation::Step::Aborted(a) => (None, Some(IdentEnd::Aborted(a))),
        };
        let phase = excite.map(|x| x.phase);
        if phase.is_none() && self.ident_phase.is_some() {
            let previous = self.ident_phase;
            self.resume(t, previous);
        }
        self.ident_phase = phase;
        if end.is_some() {
            self.ident = None;
        }
        (excite, end)
    }

    /// The stern plane's authority at the speed flown, from the hold's trim (`envelope.rs`):
    /// a shortfall is kept for the daemon to tell, and DH_SPD_AUTO's speed is flown.
    fn check_authority(&mut self, t: f64, speed_gated: bool) {
        let Some((_, trim)) = self.trim else {
            return;
        };
        if speed_gated {
            return;
        }
        if let Some(s) = self.envelope.step(t, self.nominal_speed, trim.stern) {
            if let Some(u) = s.raised_to {
                self.fly_at(t, u);
            }
            self.shortfall = Some(s);
        }
    }

    fn update_trim(&mut self, t: f64, c: &Commands) {
        self.trim = Some(match self.trim {
            Some((t0, old)) if t > t0 => {
                let a = ((t - t0) / TRIM_TAU).min(1.0);
                let mix = |o: f64, n: f64| o + a * (n - o);
                (
                    t,
                    Commands {
                        stern: mix(old.stern, c.stern),
                        rudder: mix(old.rudder, c.rudder),
                        thrust: mix(old.thrust, c.thrust),
                    },
                )
            }
            Some(old) => old,
            None => (t, *c),
        });
    }
}

/// Stern commands by the sample time of their tick, over the longest DH_LAG_S (and the one
/// before, still acting at its start) whatever the lag in use, so a lag that changes — the
/// first measurement under DH_LAG_S −1 — finds the commands already sent. Bounded: a tick a
/// millisecond over that second.
#[derive(Debug, Clone, Default)]
struct InFlight {
    commands: std::collections::VecDeque<(f64, f64)>,
}

/// The longest lag (s): DH_LAG_S's maximum.
const LAG_MAX: f64 = 1.0;
/// At most this many commands are kept.
const IN_FLIGHT_MAX: usize = 1024;

impl InFlight {
    fn push(&mut self, t: f64, stern: f64) {
        if self.commands.back().is_some_and(|&(t0, _)| t < t0) {
            // Vehicle time went back (a reboot): those commands are of another clock.
            self.commands.clear();
        }
        self.commands.push_back((t, stern));
        while self.commands.len() > IN_FLIGHT_MAX
            || self
                .commands
                .get(1)
                .is_some_and(|&(t1, _)| t1 <= t - LAG_MAX)
        {
            self.commands.pop_front();
        }
    }

    /// The stern command of the newest tick at or before sample time `t`; before the oldest
    /// kept, the oldest (neutral before any).
    fn at(&self, t: f64) -> f64 {
        self.commands
            .iter()
            .rev()
            .find(|&&(tk, _)| tk <= t)
            .or(self.commands.front())
            .map_or(0.0, |&(_, stern)| stern)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimate::Attitude;

    fn feed(p: &mut Pilot, t: f64, z: f64, pitch: f64) {
        p.estimator_mut().on_depth(t, z);
        p.estimator_mut().on_attitude(
            t,
            Attitude {
                pitch,
                ..Attitude::default()
            },
        );
    }

    #[test]
    fn idle_and_stateless_ticks_are_neutral() {
        let params = ParamStore::daemon();
        let mut p = Pilot::new(&params).unwrap();
        assert_eq!(p.tick(0.0).commands, Commands::NEUTRAL);
        assert!(p.engage(0.0).is_err(), "engaged without a state");
        feed(&mut p, 0.0, 5.0, 0.0);
        let t = p.tick(0.0);
        assert_eq!(t.commands, Commands::NEUTRAL);
        assert!(t.depth.fault.is_some());
    }

    /// DH_ALT_FLOOR 1: a seafloor 2 m under a vehicle asked for 15 m stops the reference at
    /// DH_ALT_MIN (1.5 m) over it, and says so once, though the range comes and goes (every
    /// other second it is lost: the last floor is kept); DH_ALT_FLOOR 0 ignores the ranges.
    #[test]
    fn depth_holds_floor_cuts_the_depth_asked_and_says_so_once() {
        for floor_on in [true, false] {
            let mut params = ParamStore::daemon();
            params.set("DH_DEPTH", 15.0).unwrap();
            params
                .set("DH_ALT_FLOOR", f32::from(u8::from(floor_on)))
                .unwrap();
            let mut p = Pilot::new(&params).unwrap();
            feed(&mut p, 0.0, 10.0, 0.0);
            p.engage(0.0).unwrap();
            let mut told = Vec::new();
            let mut deepest = 0.0f64;
            for i in 1..3000 {
                let t = i as f64 * 0.02;
                feed(&mut p, t, 10.0, 0.0);
                let lost = (i / 50) % 2 == 1;
                if i % 5 == 0 && !lost {
                    p.estimator_mut().on_range(t, 2.0);
                }
                deepest = deepest.max(p.tick(t).reference.z);
                told.extend(p.take_floor_news());
            }
            if floor_on {
                assert_eq!(told.len(), 1, "{told:?}");
                assert!(
                    told[0].contains("10.5 m") && told[0].contains("15.0 m"),
                    "{told:?}"
                );
                assert!((deepest - 10.5).abs() < 1e-3, "{deepest}");
            } else {
                assert!(told.is_empty(), "{told:?}");
                assert!((deepest - 15.0).abs() < 1e-3, "{deepest}");
            }
        }
    }

    #[test]
    fn engaging_starts_the_reference_at_the_measured_depth() {
        let mut params = ParamStore::daemon();
        params.set("DH_DEPTH", 10.0).unwrap();
        let mut p = Pilot::new(&params).unwrap();
        feed(&mut p, 1.0, 3.0, 0.0);
        p.engage(1.0).unwrap();
        let t = p.tick(1.0);
        assert!(
            (t.reference.z - 3.0).abs() < 1e-9,
            "z_d = {}",
            t.reference.z
        );
        assert!(t.depth.x1.abs() < 1e-9);
        assert!(t.depth.fault.is_none() && t.commands.thrust > 0.0);
    }

    #[test]
    fn a_new_depth_parameter_restarts_the_reference_from_the_measured_state() {
        let mut params = ParamStore::daemon();
        params.set("DH_DEPTH", 10.0).unwrap();
        let mut p = Pilot::new(&params).unwrap();
        feed(&mut p, 0.0, 4.0, 0.0);
        p.engage(0.0).unwrap();
        for i in 1..100 {
            let t = i as f64 * 0.02;
            feed(&mut p, t, 4.0, 0.0);
            p.tick(t);
        }
        params.set("DH_DEPTH", 2.0).unwrap();
        p.set_params(2.0, &params).unwrap();
        let t = p.tick(2.0);
        assert!(
            (t.reference.z - 4.0).abs() < 0.02,
            "z_d = {}",
            t.reference.z
        );
        // It heads for the new set-point (up).
        let later = (1..200)
            .map(|i| p.tick(2.0 + i as f64 * 0.02))
            .last()
            .unwrap();
        assert!(later.reference.z < 4.0 && later.reference.z_dot < 0.0);
    }

    #[test]
    fn surfacing_pitches_the_nose_up_and_runs_the_propeller() {
        let params = ParamStore::daemon();
        let mut p = Pilot::new(&params).unwrap();
        // Nose down 20°: full nose-up fin (negative δs), propeller at DH_SURF_THR.
        feed(&mut p, 0.0, 30.0, -20f64.to_radians());
        let c = p.surfacing(0.0, true);
        assert!(c.stern < 0.0, "stern {}", c.stern);
        assert!(
            (c.stern + 15f64.to_radians()).abs() < 1e-9,
            "clipped at the fin limit"
        );
        assert_eq!(c.thrust, 5.0);
        assert_eq!(c.rudder, 0.0);
        // At the surfacing pitch and still: neutral fin.
        feed(&mut p, 0.1, 30.0, 15f64.to_radians());
        assert!(p.surfacing(0.1, true).stern.abs() < 1e-9);
        // Too nose-up: nose-down fin.
        feed(&mut p, 0.2, 30.0, 40f64.to_radians());
        assert!(p.surfacing(0.2, true).stern > 0.0);
        // Blind: fins neutral, propeller on.
        let c = p.surfacing(0.3, false);
        assert_eq!((c.stern, c.thrust), (0.0, 5.0));
    }

    #[test]
    fn the_reference_waits_at_the_present_depth_until_the_vehicle_is_up_to_speed() {
        let mut params = ParamStore::daemon();
        params.set("DH_DEPTH", 10.0).unwrap();
        let mut p = Pilot::new(&params).unwrap();
        let dvl = |p: &mut Pilot, t: f64, u: f64| {
            p.estimator_mut().on_velocity_ned(t, [u, 0.0, 0.0]);
        };
        feed(&mut p, 0.0, 4.0, 0.0);
        dvl(&mut p, 0.0, 0.0);
        p.engage(0.0).unwrap();
        // Slow (0.5 m/s < 0.8 · 1.54): the reference is the present depth, level, while the
        // vehicle sinks less than GATE_BAND from where the gate closed, then that band's edge;
        // the adaptation is frozen.
        let mut closed = None;
        for i in 1..1500 {
            let t = f64::from(i) * 0.02;
            feed(&mut p, t, 4.0 + 0.001 * f64::from(i), 0.0);
            dvl(&mut p, t, 0.5);
            let k = p.tick(t);
            assert!(k.speed_gated && p.speed_gated());
            let z0 = *closed.get_or_insert(k.state.unwrap().z);
            let want = k.state.unwrap().z.min(z0 + GATE_BAND);
            assert!(
                (k.reference.z - want).abs() < 1e-9 && k.reference.z_dot == 0.0,
                "{k:?}"
            );
            assert!(p.depth_controller().adaptation_frozen());
        }
        // Up to speed: it heads for 10 m from where the vehicle is.
        let mut last = None;
        for i in 1500..1750 {
            let t = f64::from(i) * 0.02;
            feed(&mut p, t, 4.1, 0.0);
            dvl(&mut p, t, 1.5);
            last = Some(p.tick(t));
        }
        let k = last.unwrap();
        assert!(!k.speed_gated && k.reference.z > 4.2 && k.reference.z_dot > 0.0);
        assert!(!p.depth_controller().adaptation_frozen());
        // Without a DVL or a surge model the speed is the nominal u0: never gated.
        let mut p = Pilot::new(&params).unwrap();
        feed(&mut p, 0.0, 4.0, 0.0);
        p.engage(0.0).unwrap();
        feed(&mut p, 0.02, 4.0, 0.0);
        assert!(!p.tick(0.02).speed_gated);
    }

    #[test]
    fn the_speed_gate_has_hysteresis_and_reads_the_water_speed_of_the_surge_model() {
        let mut params = ParamStore::daemon();
        params.set("DH_DEPTH", 10.0).unwrap();
        let gate = 0.8 * 1.54;
        let fly = |p: &mut Pilot, from: i32, to: i32, u: &dyn Fn(i32) -> f64| {
            let mut gated = Vec::new();
            for i in from..to {
                let t = f64::from(i) * 0.02;
                feed(p, t, 10.0, 0.0);
                p.estimator_mut().on_velocity_ned(t, [u(i), 0.0, 0.0]);
                gated.push(p.tick(t).speed_gated);
            }
            gated
        };
        let mut p = Pilot::new(&params).unwrap();
        feed(&mut p, 0.0, 10.0, 0.0);
        p.engage(0.0).unwrap();
        // A speed dithering 2 cm/s about the gate: it closes once and stays closed (reopening
        // needs 5 % of DH_U0 more).
        let gated = fly(&mut p, 1, 500, &|i| {
            gate + if i % 2 == 0 { 0.02 } else { -0.02 }
        });
        let switches = gated.windows(2).filter(|w| w[0] != w[1]).count();
        assert!(switches <= 1, "{switches} switches");
        assert!(gated.last() == Some(&true));
        // Above gate + 5 % of u0 it reopens.
        assert!(
            !fly(&mut p, 500, 510, &|_| gate + 0.06 * 1.54)
                .last()
                .unwrap()
        );
        // Slow over ground in a head current, but the propeller's thrust keeps the surge model
        // at cruise speed through the water: not gated.
        let mut p = Pilot::new(&params).unwrap();
        feed(&mut p, 0.0, 10.0, 0.0);
        let cruise = 1.62 * 1.54 * 1.54; // -X_u|u| u0^2 (N)
        p.estimator_mut().on_thrust(-600.0, cruise);
        p.engage(0.0).unwrap();
        p.estimator_mut().on_thrust(0.0, cruise);
        let model = p.estimator().model_speed(0.0).unwrap();
        assert!((model - 1.54).abs() < 0.01, "surge model {model} m/s");
        assert!(!fly(&mut p, 1, 100, &|_| 1.0).iter().any(|&g| g));
        // But the model is believed only GATE_CURRENT above the DVL: at 0.5 m/s over ground
        // (a vehicle coasting after the daemon commanded nothing) it closes.
        assert!(fly(&mut p, 100, 200, &|_| 0.5).iter().all(|&g| g));
    }

    #[test]
    fn a_gain_change_keeps_the_adaptation() {
        let mut params = ParamStore::daemon();
        let mut p = Pilot::new(&params).unwrap();
        feed(&mut p, 0.0, 5.0, 0.05);
        p.engage(0.0).unwrap();
        for i in 1..50 {
            let t = i as f64 * 0.02;
            feed(&mut p, t, 5.0 + 0.01 * t, 0.05);
            p.tick(t);
        }
        let before = *p.depth_controller().theta_hat();
        params.set("DH_K3", 30.0).unwrap();
        p.set_params(1.0, &params).unwrap();
        assert_eq!(p.depth_controller().theta_hat(), &before);
        assert!(p.is_engaged());
    }

    #[test]
    fn the_commands_in_flight_are_kept_over_the_longest_lag_and_forgotten_on_a_reboot() {
        let mut f = InFlight::default();
        assert_eq!(f.at(5.0), 0.0, "neutral before any");
        for k in 0..200 {
            f.push(f64::from(k) * 0.02, f64::from(k));
        }
        // 4 s of ticks at 50 Hz: the last second and the one before it are kept.
        assert_eq!(f.at(3.99), 199.0);
        assert_eq!(f.at(3.5), 175.0);
        assert_eq!(f.at(3.0), 150.0);
        assert_eq!(f.at(0.5), f.at(2.9), "before the oldest kept: the oldest");
        assert!(f.commands.len() <= 52, "{}", f.commands.len());
        // Vehicle time restarts: the old clock's commands go.
        f.push(0.1, -1.0);
        assert_eq!((f.at(0.1), f.at(0.0), f.commands.len()), (-1.0, -1.0, 1));
    }
}
