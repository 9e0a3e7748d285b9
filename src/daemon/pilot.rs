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
//! through the water (the propeller's thrust against the drag, started from the DVL's speed
//! when the daemon began commanding it; not counted if there was no DVL reading then), the
//! latter at most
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

mod in_flight;
mod surfacing;

use super::envelope::{Envelope, EnvelopeConfig, Shortfall};
use crate::control::altitude::{self, AltitudeConfig, AltitudeGoal};
use crate::control::excitation::{self, Abort, Excitation, ExcitationConfig, Phase};
use crate::control::predictor::{PitchModel, predict};
use crate::control::{
    DepthController, DepthOutput, Fault, HeadingController, HeadingOutput, Law, Measurement,
    RefError, RefSample, ReferenceGenerator, Regressor, SurgeController, SurgeOutput, Target,
};
use crate::estimate::{Estimator, EstimatorConfig, VehicleState};
use crate::params::ParamStore;
use crate::params::key;
use in_flight::InFlight;
pub use surfacing::SurfacingConfig;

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
    (p.get_int(key::DH_MODE) == 1).then(|| AltitudeConfig::from_params(p))
}

fn floor_config(p: &ParamStore) -> Option<AltitudeConfig> {
    (p.get_int(key::DH_ALT_FLOOR) == 1).then(|| AltitudeConfig::from_params(p))
}

fn speed_gate(p: &ParamStore) -> f64 {
    f64::from(p.get(key::DH_SPD_GATE)) * f64::from(p.get(key::DH_U0))
}

fn lag_param(p: &ParamStore) -> f64 {
    f64::from(p.get(key::DH_LAG_S))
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
            nominal_speed: f64::from(p.get(key::DH_U0)),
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
        if p.set(key::DH_U0, u as f32).is_ok() {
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
        self.nominal_speed = f64::from(p.get(key::DH_U0));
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

    /// The backstepping law's pitch model as it stands: its m_q, F_s, regressor and Θ̂ (what
    /// it last adapted to, or the prior after a reset; the PID does not adapt it).
    pub fn pitch_model(&self) -> PitchModel<'_> {
        let cfg = self.depth.backstepping_config();
        PitchModel {
            mq: cfg.mq,
            fs: cfg.fs,
            theta_hat: self.depth.theta_hat(),
            regressor: Regressor::new(cfg.phi_mask),
        }
    }

    /// The stern command acting on the vehicle at sample time `t`: the one of the newest tick
    /// at or before `t` − DH_LAG_S (the previous tick's when there is no delay).
    pub fn stern_acting(&self, t: f64) -> f64 {
        self.in_flight.at(t - self.lead)
    }

    /// `meas` (sampled at `t`) carried DH_LAG_S forward on the law's pitch model, driven by
    /// the commands in flight: the one of the tick `lag` before each instant.
    fn predicted(&self, t: f64, meas: &Measurement) -> Measurement {
        if self.lead <= 0.0 {
            return *meas;
        }
        predict(meas, &self.pitch_model(), self.lead, |s| {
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
        let meas = Measurement {
            u_water: self.estimator.water_speed(t).unwrap_or(0.0),
            ..s.measurement()
        };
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
        // Through the water where the surge model knows it: started from the DVL's speed when
        // the daemon began commanding the propeller (again after an autopilot reboot or
        // DIVE_RESTART_S of no thrust) — from rest, a hold engaged at speed read the DVL alone
        // for the model's time constant, and a light vehicle slowed over ground by its first
        // pitch-down in a head current closed the gate; with no DVL reading then, the model
        // says nothing of a vehicle getting up to speed and the DVL alone counts. Believed only
        // within GATE_CURRENT of what a DVL measures over ground, the current that can tell
        // them apart: the model is the commanded thrust's guess. Over ground where a DVL does.
        let speed = match self.estimator.measured_water_speed(t) {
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

#[cfg(test)]
mod tests;
