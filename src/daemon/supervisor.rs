//! The engagement and failsafe state machine: IDLE → ENGAGED → FAILSAFE, decided from what the
//! tick knows (armed, DH_ENABLE, telemetry freshness, a finite estimate, depth and pitch).
//! Pure: vehicle time is passed in (`None` when the wall-clock watchdog evaluates it because no
//! message arrived); it sends nothing and knows nothing of MAVLink or of the laws. The caller
//! turns a [`Step`] into commands and reports every [`Transition`].
//!
//! Rules, checked in this order at every step:
//! 1. DH_ENABLE = 0 → IDLE, and any latch is cleared (the only way to clear it).
//! 2. Disarmed → IDLE. A latch survives: re-arming goes straight back to the latched FAILSAFE.
//! 3. A latch is set → FAILSAFE (that reason): surface until DH_ENABLE is toggled.
//! 4. Telemetry stale → FAILSAFE(Stale): neutral fins, propeller neutral, adaptation frozen.
//! 5. The estimate is not finite → FAILSAFE(NonFinite): neutral. Altitude hold (DH_MODE 1)
//!    with no range for DH_FS_TIMEOUT → FAILSAFE(RangeLost): neutral (rise on buoyancy,
//!    away from a bottom it cannot see); recovers when ranges come back, the hold
//!    restarting at the measured depth.
//! 6. Depth beyond DH_DEPTH_MAX → latch FAILSAFE(DepthLimit): surface.
//! 7. |pitch| beyond DH_FS_PITCH → latch FAILSAFE(PitchLimit): surface.
//! 8. ENGAGED with the depth off its reference by more than DH_FS_TRACK for DH_FS_TRACK_S
//!    → latch FAILSAFE(Tracking): surface (the hold has lost its authority: a stern plane
//!    that does not answer its servo, a vehicle far too heavy).
//! 9. ENGAGED with the stern plane commanded at its limit on one side for DH_FS_FIN_S while
//!    the pitch turns *against* it by FIN_AGAINST all that time, and over the last DH_FS_FIN_S
//!    the law's pitch model finds more than FIN_MISSING of the plane's moment missing (or
//!    cannot tell: `supervisor/fin_check.rs`) → latch FAILSAFE(FinResponse):
//!    fins neutral and the propeller stopped, to rise on the vehicle's buoyancy (a stern plane
//!    jammed or disconnected: the vehicle pitches the other way, so this sees it before the
//!    depth is far off; the fins cannot surface it, and the propeller would drive it along
//!    the jam — 43 m deeper in 60 s behind a plane jammed 5° nose-down). A plane at its limit
//!    that gives its moment is no jam, whichever way the pitch turns: a heavy vehicle too slow
//!    for its fins trims there, and stopping its propeller would sink it (the envelope check
//!    speaks of that one; a plane jammed where the pitch stays put is DH_FS_TRACK's once the
//!    depth runs off).
//! 10. Otherwise all is well: IDLE engages at once; a recoverable FAILSAFE engages only after
//!     DH_FS_RECOVER seconds (vehicle time) of uninterrupted good data; ENGAGED stays.

use crate::params::key;
use std::fmt;

mod fin_check;

use fin_check::FinRun;
pub use fin_check::{FIN_AGAINST, FIN_FLOOR, FIN_MISSING, PitchAccel};

/// Why the supervisor is in FAILSAFE.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Failsafe {
    /// Attitude or depth older than DH_FS_TIMEOUT (or never received). Recovers.
    Stale,
    /// The estimate or the command is not a finite number. Recovers.
    NonFinite,
    /// Altitude hold without a range for DH_FS_TIMEOUT. Recovers.
    RangeLost,
    /// Deeper than DH_DEPTH_MAX. Latched.
    DepthLimit,
    /// |pitch| beyond DH_FS_PITCH. Latched.
    PitchLimit,
    /// Depth off its reference by more than DH_FS_TRACK for DH_FS_TRACK_S. Latched.
    Tracking,
    /// The stern plane at its limit for DH_FS_FIN_S and the pitch not turning its way. Latched;
    /// neutral (rise on buoyancy), not the fin-driven surfacing.
    FinResponse,
}

impl Failsafe {
    /// A latched failsafe holds until DH_ENABLE is toggled.
    pub fn latched(self) -> bool {
        matches!(
            self,
            Self::DepthLimit | Self::PitchLimit | Self::Tracking | Self::FinResponse
        )
    }
}

/// The engagement state (DH_STATE: 0 IDLE, 1 ENGAGED, 2 FAILSAFE).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum State {
    #[default]
    Idle,
    Engaged,
    Failsafe(Failsafe),
}

impl State {
    /// The value of DH_STATE.
    pub fn param_value(self) -> f32 {
        match self {
            Self::Idle => 0.0,
            Self::Engaged => 1.0,
            Self::Failsafe(_) => 2.0,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::Idle => "IDLE",
            Self::Engaged => "ENGAGED",
            Self::Failsafe(_) => "FAILSAFE",
        }
    }
}

impl fmt::Display for State {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// What the actuators do in the state reached by a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Output {
    /// No commands at all (IDLE). Leaving ENGAGED/FAILSAFE for IDLE still neutralises once:
    /// see [`Transition::neutralise`].
    Off,
    /// The pilot's commands.
    Control,
    /// Fins neutral, propeller neutral.
    Neutral,
    /// The surfacing command: fins to rise, propeller on.
    Surface,
}

/// Why a transition happened.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Cause {
    Disabled,
    Disarmed,
    /// Armed and enabled with good telemetry.
    Engage,
    /// Good telemetry for DH_FS_RECOVER after a recoverable failsafe.
    Recovered,
    /// Entered (or re-entered after re-arming) a failsafe for this reason.
    Failsafe(Failsafe),
}

/// A change of state, to report (STATUSTEXT + log) and act on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Transition {
    pub from: State,
    pub to: State,
    pub cause: Cause,
}

impl Transition {
    /// Leaving a commanding state for IDLE: send neutral fins and propeller once, because
    /// DO_SET_SERVO holds its last value forever.
    pub fn neutralise(&self) -> bool {
        self.to == State::Idle && self.from != State::Idle
    }
}

/// The result of one step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Step {
    pub state: State,
    pub output: Output,
    pub transition: Option<Transition>,
    /// The pilot must (re)engage now: the reference restarts at the measured depth.
    pub engage: bool,
}

/// The thresholds (SI units, radians).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// DH_DEPTH_MAX (m).
    pub depth_max: f64,
    /// DH_FS_PITCH (rad).
    pub pitch_max: f64,
    /// DH_FS_RECOVER (s of vehicle time).
    pub recover: f64,
    /// DH_FS_TRACK (m; 0 = off) and DH_FS_TRACK_S (s of vehicle time).
    pub track: f64,
    pub track_s: f64,
    /// DH_FS_FIN_S (s of vehicle time; 0 = off).
    pub fin_s: f64,
}

impl Limits {
    pub fn from_params(p: &crate::params::ParamStore) -> Self {
        Self {
            depth_max: f64::from(p.get(key::DH_DEPTH_MAX)),
            pitch_max: f64::from(p.get(key::DH_FS_PITCH)).to_radians(),
            recover: f64::from(p.get(key::DH_FS_RECOVER)),
            track: f64::from(p.get(key::DH_FS_TRACK)),
            track_s: f64::from(p.get(key::DH_FS_TRACK_S)),
            fin_s: f64::from(p.get(key::DH_FS_FIN_S)),
        }
    }
}

/// What the supervisor is told at each step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inputs {
    pub armed: bool,
    pub enabled: bool,
    /// Attitude and depth are both younger than DH_FS_TIMEOUT.
    pub fresh: bool,
    /// The estimate (depth, rate, attitude) is finite.
    pub finite: bool,
    /// Estimated depth (m); read only when `fresh && finite`.
    pub depth: f64,
    /// Pitch (rad); read only when `fresh && finite`.
    pub pitch: f64,
    /// Depth minus its reference at the last tick (m); NaN when unknown.
    pub depth_error: f64,
    /// The stern plane's command in effect: the sign of the pitch acceleration it asks for
    /// (+1 or −1, in the law's frame, the sign of F_s·δs) when at its limit, else 0.
    pub fin_push: f64,
    /// Pitch rate q (rad/s, the law's frame); read only when `fresh && finite`.
    pub pitch_rate: f64,
    /// The law's pitch model with the stern command in effect (the fin check's judge);
    /// `None` without one.
    pub pitch_model: Option<PitchAccel>,
    /// Altitude hold with no range for DH_FS_TIMEOUT.
    pub range_lost: bool,
}

#[derive(Debug, Clone)]
pub struct Supervisor {
    limits: Limits,
    state: State,
    latch: Option<Failsafe>,
    /// Vehicle time since which all inputs have been good (recoverable failsafe only).
    good_since: Option<f64>,
    /// Vehicle time since which the depth has been off its reference beyond DH_FS_TRACK.
    off_track_since: Option<f64>,
    /// The run of ticks the stern plane has been at its limit on one side with the pitch
    /// rate never turning that way.
    fin_against: Option<FinRun>,
    /// The share of the plane's moment missing when the fin check last latched (`None`: the
    /// pitch alone judged).
    fin_missing: Option<f64>,
}

impl Supervisor {
    pub fn new(limits: Limits) -> Self {
        Self {
            limits,
            state: State::Idle,
            latch: None,
            good_since: None,
            off_track_since: None,
            fin_against: None,
            fin_missing: None,
        }
    }

    pub fn set_limits(&mut self, limits: Limits) {
        self.limits = limits;
    }

    pub fn limits(&self) -> &Limits {
        &self.limits
    }

    pub fn state(&self) -> State {
        self.state
    }

    /// The latched failsafe waiting for DH_ENABLE to be toggled, if any.
    pub fn latch(&self) -> Option<Failsafe> {
        self.latch
    }

    /// The share of the stern plane's moment the pitch model found missing when the fin check
    /// latched; `None` when the pitch alone judged (no model).
    pub fn fin_missing(&self) -> Option<f64> {
        self.fin_missing
    }

    /// The output of the current state.
    pub fn output(&self) -> Output {
        output_of(self.state)
    }

    /// Forget the recovery progress (an autopilot reboot restarts vehicle time).
    pub fn reset_clock(&mut self) {
        self.good_since = None;
    }

    /// One evaluation. `t` is the vehicle time of a control tick, `None` for a wall-clock
    /// watchdog evaluation (it can leave ENGAGED but never starts a recovery timer).
    pub fn step(&mut self, t: Option<f64>, i: &Inputs) -> Step {
        let (next, cause) = self.decide(t, i);
        self.finish(next, cause)
    }

    /// The pilot's command came out non-finite although the inputs were: neutral now
    /// (FAILSAFE(NonFinite)), recover like stale telemetry.
    pub fn command_fault(&mut self) -> Step {
        self.good_since = None;
        if matches!(self.state, State::Engaged) {
            self.finish(
                State::Failsafe(Failsafe::NonFinite),
                Cause::Failsafe(Failsafe::NonFinite),
            )
        } else {
            self.finish(self.state, Cause::Failsafe(Failsafe::NonFinite))
        }
    }

    fn decide(&mut self, t: Option<f64>, i: &Inputs) -> (State, Cause) {
        if !i.enabled {
            self.latch = None;
            self.good_since = None;
            return (State::Idle, Cause::Disabled);
        }
        if !i.armed {
            self.good_since = None;
            return (State::Idle, Cause::Disarmed);
        }
        if let Some(l) = self.latch {
            return (State::Failsafe(l), Cause::Failsafe(l));
        }
        let bad = if !i.fresh {
            Some(Failsafe::Stale)
        } else if !i.finite || !i.depth.is_finite() || !i.pitch.is_finite() {
            Some(Failsafe::NonFinite)
        } else if i.range_lost {
            Some(Failsafe::RangeLost)
        } else if i.depth > self.limits.depth_max {
            Some(Failsafe::DepthLimit)
        } else if i.pitch.abs() > self.limits.pitch_max {
            Some(Failsafe::PitchLimit)
        } else if self.off_track(t, i) {
            Some(Failsafe::Tracking)
        } else if self.fin_against(t, i) {
            Some(Failsafe::FinResponse)
        } else {
            None
        };
        if let Some(f) = bad {
            self.good_since = None;
            if f.latched() {
                self.latch = Some(f);
            }
            return (State::Failsafe(f), Cause::Failsafe(f));
        }
        match self.state {
            State::Engaged => (State::Engaged, Cause::Engage),
            State::Idle => (State::Engaged, Cause::Engage),
            State::Failsafe(f) => {
                let Some(t) = t else {
                    return (self.state, Cause::Failsafe(f));
                };
                let since = *self.good_since.get_or_insert(t);
                if t - since >= self.limits.recover {
                    self.good_since = None;
                    (State::Engaged, Cause::Recovered)
                } else {
                    (self.state, Cause::Failsafe(f))
                }
            }
        }
    }

    /// Whether an engaged hold has been off its reference beyond DH_FS_TRACK for
    /// DH_FS_TRACK_S (judged at ticks only).
    fn off_track(&mut self, t: Option<f64>, i: &Inputs) -> bool {
        let Some(t) = t else {
            return false;
        };
        let off = self.state == State::Engaged
            && self.limits.track > 0.0
            && i.depth_error.abs() > self.limits.track;
        if !off {
            self.off_track_since = None;
            return false;
        }
        let since = *self.off_track_since.get_or_insert(t);
        t - since >= self.limits.track_s
    }

    /// Whether an engaged hold has had its stern plane at its limit on one side for
    /// DH_FS_FIN_S with the pitch turning against it by FIN_AGAINST all that time, and the
    /// pitch model finds the plane's moment missing (judged at ticks only; `fin_check`).
    fn fin_against(&mut self, t: Option<f64>, i: &Inputs) -> bool {
        let Some(t) = t else {
            return false;
        };
        let side = i.fin_push;
        let pushing = self.state == State::Engaged && self.limits.fin_s > 0.0 && side != 0.0;
        let against = i.pitch_rate * side <= -FIN_AGAINST;
        if !pushing || !against {
            self.fin_against = None;
            return false;
        }
        match &mut self.fin_against {
            Some(run) if run.side == side => {
                run.extend(t, i.pitch_rate, i.pitch_model, self.limits.fin_s);
                let jammed = run.jammed(t, self.limits.fin_s);
                if jammed {
                    self.fin_missing = run.missing();
                }
                jammed
            }
            _ => {
                self.fin_against = Some(FinRun::start(t, side, i.pitch_rate, i.pitch_model));
                false
            }
        }
    }

    fn finish(&mut self, next: State, cause: Cause) -> Step {
        let from = self.state;
        self.state = next;
        let transition = (next != from).then_some(Transition {
            from,
            to: next,
            cause,
        });
        Step {
            state: next,
            output: output_of(next),
            transition,
            engage: next == State::Engaged && from != State::Engaged,
        }
    }
}

fn output_of(s: State) -> Output {
    match s {
        State::Idle => Output::Off,
        State::Engaged => Output::Control,
        State::Failsafe(Failsafe::FinResponse) => Output::Neutral,
        State::Failsafe(f) if f.latched() => Output::Surface,
        State::Failsafe(_) => Output::Neutral,
    }
}

#[cfg(test)]
mod tests;
