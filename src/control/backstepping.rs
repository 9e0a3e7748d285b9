//! Li & Lee's adaptive backstepping depth law (the paper's law, DH_LAW = 0) and the linearised
//! "existing method" (44)–(46) (DH_LAW = 1), which shares step 3. Owns step 3 — the stern
//! command (29) with boundary layer and fin limit — Θ̂ through [`Adaptation`], the
//! heave-bias estimate d̂ through [`HeaveBias`], the dive-speed factor κ̂ through
//! [`DiveSpeed`], the pitch barrier on α2, the plane moved toward its stop against a pitch
//! past its limit, and the pitch limit's integral on α1's clip ([`Backstepping::limit_trim`]);
//! steps 1–2 are in `stabilising.rs`, Φ in `regressor.rs`.
//! Pure: no I/O, no clock, no allocation.
//!
//! ```text
//! x1 = z − z_d,  x2 = θ − α1,  x3 = q − α2                                         (10)
//! δs = [m_q α̇2 − x2 − k3 x3 − ΦᵀΘ̂ − c_q sat(x3/ε)] / (F_s u0²)                     (29)
//! dΘ̂/dt = Γ (x3 Φ − σ (Θ̂ − Θ0))                                                   (30)
//! dd̂/dt = γ_z σ(x1)          (beyond the paper: step 1's heave bias, γ_z = 0 = the paper)
//! ```
//! `F_s` is signed (negative on REMUS, where δs > 0 noses down); ε = 0 gives the paper's
//! sgn(x3). The command is clipped to ±fin_max afterwards and, with DH_FIN_TAU = τ > 0, passed
//! through a first-order low-pass `δ⁺ = δ + h/(τ + h) (δ_clipped − δ)` (beyond the paper: it
//! takes the tick-to-tick sensor noise out of the servo command; saturation and anti-wind-up are
//! judged on the law's own command). The paper's law uses the nominal `u0` (the speed the
//! surge loop holds) in (14), (24) and (29); steps 1–2 here dive at the speed
//! [`Backstepping::dive_speed_at`] gives — by default the one fitted to the depth rate
//! (DH_DIVE_FIT), with u0 as its prior; DH_KALPHA, DH_UW_DIVE, DH_GAMMA_U change the prior —
//! while (29)'s `F_s u0²` keeps u0 except while the vehicle is still changing speed to a new
//! u0 (`fin_speed.rs`: the speed measured, between where the change began and the new, for
//! 30 s at most); the measured `u`
//! feeds Φ (the `u q` term), the pitch barrier and the speed floor of the safe output. Past
//! the pitch limit and still turning away, the command moves toward the plane's stop against
//! the pitch (`toward_the_stop`).
//!
//! Order within a step: errors and Φ from the measurement; the unsaturated command with the
//! current Θ̂ and d̂ decides whether the fin is saturated; Θ̂ and d̂ are integrated over the
//! elapsed interval with that information (anti-wind-up); steps 1–2 are re-evaluated with the
//! new d̂ and the command is recomputed with the new Θ̂; last, the pitch limit's integral is
//! carried on from that evaluation (it sets the next step's clip). With γ_z = 0, d̂ stays 0 and
//! steps 1–2 are evaluated once; with τ = 0 too, and the pitch never past its limits (the
//! integral stays 0, the plane is not moved toward its stop), the barrier never bounding α2
//! and DH_U0 not changed in flight, the command is the paper's law's, bit for bit.

use super::adaptation::{Adaptation, AdaptationConfig};
use super::dive_fit::FitSample;
use super::dive_speed::{DiveSpeed, DiveSpeedConfig, FACTOR_MAX, FACTOR_MIN};
use super::fin_speed::SpeedChange;
use super::heave_bias::{HeaveBias, HeaveBiasConfig};
use super::reference::LemmaLimits;
use super::regressor::{N_PHI, Regressor, dot};
use super::stabilising::{Stabilising, StabilisingConfig, StabilisingInput};
use super::{
    DepthOutput, Fault, MIN_AUTHORITY, Measurement, RefSample, StepClock, check_core,
    check_reference,
};
use crate::params::ParamStore;
use crate::params::{Key, key};

/// How far past DH_PITCH_MAX the pitch barrier stops the pitch (rad): 1°.
pub const PITCH_MARGIN: f64 = std::f64::consts::PI / 180.0;
/// The pitch barrier's rate λ at the least (1/s): the pitch-rate command may be λ × the pitch
/// still left before the limit. Loose away from it — the law's own α2 is noisy on a slow,
/// heavy vehicle (the NPS AUV II's reaches 28°/s at 8° of pitch), and at λ = 1 the barrier
/// clipped it on 6 % of the ticks of a sine and doubled its error (3.6 → 8.8 cm).
pub const BARRIER_RATE: f64 = 4.0;
/// The time (s) the plane takes to reverse before it brakes (its lag and slew).
pub const BRAKE_DELAY_S: f64 = 0.6;
/// The share of the whole plane's angular deceleration `|F_s| u² δ_max / m_q` the pitch
/// barrier counts on to stop the pitch. The plane brakes against the hull's own moments too: a
/// light hull breaking free of the surface at 1.2 m/s, the plane at its stop, slowed its pitch
/// at 4°/s² against the 17°/s² of the plane alone (Monte-Carlo draw 144 with DH_SPD_AUTO 1);
/// counted whole (and the plane not moved toward its stop past the limit, `toward_the_stop`),
/// the pitch stood 3.4° past DH_PITCH_MAX; now 1.9°.
pub const BRAKE_SHARE: f64 = 0.3;
/// Past the pitch limit and turning away from level, the stern command moves toward the
/// plane's stop against the pitch by `min(1, past / STOP_PAST) · min(1, rate / (a TURN_S))`,
/// `a` the whole plane's angular deceleration: all of the way 2° past (a degree inside the
/// DH_PITCH_MAX + 3° the envelope allows) ...
pub const STOP_PAST: f64 = 2.0 * std::f64::consts::PI / 180.0;
/// ... turning at the rate the whole plane takes away in this time (s) or faster: 0.8°/s on
/// REMUS at 1.2 m/s. A rate scale of its own (0.5°/s, tried) is a gain the plane's authority
/// does not enter: on the paper's vehicle, ±60° of plane, it made the pitch diverge.
pub const TURN_S: f64 = 0.05;
/// The pitch limit's integral: how fast (1/s) α1's clip is pulled in per radian that the pitch
/// sits past DH_PITCH_MAX while the command is at the clip on that side.
pub const LIMIT_TRIM_RATE: f64 = 0.5;
/// The most it pulls the clip in (rad): 10°, and never more than half of DH_PITCH_MAX.
pub const LIMIT_TRIM_MAX: f64 = 10.0 * std::f64::consts::PI / 180.0;
/// Off the clip it fades with this time constant (s): soon enough that a reference started
/// after a clipped dive finds the whole limit (Lemma 1's room) within seconds.
pub const LIMIT_TRIM_FADE_S: f64 = 2.0;
/// Below this share of u0 the nose-up pitch limit falls with the speed (stall protection).
pub const STALL_SHARE: f64 = 0.7;
/// The nose-up limit's sine never falls below this share of sin θ_max.
pub const STALL_MIN: f64 = 0.2;

/// The pitch limits in force at a step and the plane's authority against them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct PitchEdge {
    /// Nose up (rad, ≥ 0): `asin(sin θ_max · clamp(u/(0.7 u_f), 0.2, 1))`, lower at low speed
    /// (stall protection), `u_f` = [`Backstepping::fin_speed`].
    pub up: f64,
    /// Nose down (rad, ≥ 0): DH_PITCH_MAX.
    pub down: f64,
    /// The whole plane's angular deceleration `|F_s| u² δ_max / m_q` (rad/s²) at the speed
    /// measured (within 0.5–1.5 u_f); the pitch barrier counts on [`BRAKE_SHARE`] of it.
    pub deceleration: f64,
}

/// Which design model steps 1 and 2 use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Variant {
    /// The paper's law on `ż = −u0 sin θ` (14), (24).
    Sin,
    /// The linearised existing method on `ż = −u0 θ` (44)–(46).
    Linearised,
}

/// Everything the law needs, in SI and radians.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BacksteppingConfig {
    pub variant: Variant,
    pub k1: f64,
    pub k2: f64,
    /// k3 (N m s/rad).
    pub k3: f64,
    /// c_q, bound of the unstructured uncertainty (N m).
    pub cq: f64,
    /// Boundary layer ε of sat(x3/ε) (rad/s); 0 = sgn.
    pub eps: f64,
    /// m_q > 0 (kg m²).
    pub mq: f64,
    /// Signed F_s (kg/rad).
    pub fs: f64,
    /// Nominal speed u0 (m/s).
    pub u0: f64,
    /// Pitch-command limit (rad).
    pub pitch_max: f64,
    /// Stern-plane limit (rad); `f64::INFINITY` for none.
    pub fin_max: f64,
    /// L of the bounded cross term (m); 0 = unbounded.
    pub x1_bound: f64,
    /// Bits of the regressor terms in use.
    pub phi_mask: u32,
    pub adaptation: AdaptationConfig,
    /// γ_z and the bound of the heave-bias estimate d̂ (beyond the paper).
    pub heave_bias: HeaveBiasConfig,
    /// γ_u of the dive-speed estimate û (beyond the paper).
    pub dive_speed: DiveSpeedConfig,
    /// K = k_α u² (m²/s², DH_KALPHA), k_α the share of the dive speed the hull's angle of
    /// attack takes back: steps 1–2 run at `(1 − K/u²) κ̂ u` (beyond the paper; 0 = no share).
    pub k_alpha: f64,
    /// Steps 1–2 at the measured water speed `Measurement::u_water` instead of u0
    /// (DH_UW_DIVE; beyond the paper).
    pub water_dive: bool,
    /// Time constant of the first-order low-pass on the stern command (s); 0 = off.
    pub fin_tau: f64,
}

/// Θ0 parameters in the order of (36).
pub const THETA0_PARAMS: [Key; N_PHI] = [
    key::DH_TH0_UDOT,
    key::DH_TH0_WDOT,
    key::DH_TH0_UQ,
    key::DH_TH0_VP,
    key::DH_TH0_VR,
    key::DH_TH0_W,
    key::DH_TH0_WABSW,
    key::DH_TH0_WQ,
    key::DH_TH0_Q,
    key::DH_TH0_QABSQ,
    key::DH_TH0_RP,
    key::DH_TH0_SINT,
    key::DH_TH0_CTCP,
];

/// The heave-bias gain in force at speed `u0`: `γ_z min(1, (u0/u_t)²)` with `u_t` =
/// DH_GZ_SPD, the speed the gain was tuned at (0: γ_z at every speed).
///
/// Why u²: the depth loop that d̂'s integral closes around is only as fast as the vehicle's
/// flight path follows its pitch, and that lag — the angle of attack settling, `(m − Z_ẇ)/(−Z_uw u)`,
/// 1.5 s on REMUS at 1.54 m/s — and the fin's authority `F_s u²` both shrink with speed. With
/// a fixed γ_z the integral's zero `γ_z/k1` stays where it is while the loop around it slows, so
/// the loop's damping falls with speed: linearised about level flight on REMUS with the realistic
/// gains, ζ 0.46 at 1.54 m/s, 0.22 at 1.0 and 0.17 at 0.8 m/s (`depthhold-sitl modes`), and the
/// saturated fin turns that into a limit cycle (43 cm at 1.0 m/s on the paper's pitch moment).
/// Scaled with u², ζ stays at 0.50–0.60 from 0.8 to 1.54 m/s.
pub fn scheduled_gamma_z(gamma_z: f64, u0: f64, tuned_at: f64) -> f64 {
    if tuned_at > 0.0 && u0 < tuned_at {
        gamma_z * (u0 / tuned_at).powi(2)
    } else {
        gamma_z
    }
}

impl BacksteppingConfig {
    /// Read the law's parameters (DH_LAW = 1 selects the linearised variant; any other value
    /// the paper's law).
    pub fn from_params(p: &ParamStore) -> Self {
        let g = |n: Key| f64::from(p.get(n));
        let mut theta0 = [0.0; N_PHI];
        for (t, name) in theta0.iter_mut().zip(THETA0_PARAMS) {
            *t = g(name);
        }
        Self {
            variant: if p.get_int(key::DH_LAW) == 1 {
                Variant::Linearised
            } else {
                Variant::Sin
            },
            k1: g(key::DH_K1),
            k2: g(key::DH_K2),
            k3: g(key::DH_K3),
            cq: g(key::DH_CQ),
            eps: g(key::DH_BL_EPS),
            mq: g(key::DH_MQ),
            fs: g(key::DH_FS),
            u0: g(key::DH_U0),
            pitch_max: g(key::DH_PITCH_MAX).to_radians(),
            fin_max: g(key::DH_FIN_MAX).to_radians(),
            x1_bound: g(key::DH_X1_BOUND),
            phi_mask: p.get_int(key::DH_PHI_MASK).max(0) as u32,
            adaptation: AdaptationConfig {
                gamma: g(key::DH_GAMMA),
                sigma: g(key::DH_SIGMA),
                theta0,
                radius: g(key::DH_TH_RADIUS),
            },
            heave_bias: HeaveBiasConfig {
                gamma: scheduled_gamma_z(g(key::DH_GAMMA_Z), g(key::DH_U0), g(key::DH_GZ_SPD)),
                max: LemmaLimits::from_params(p).bias_max,
            },
            dive_speed: DiveSpeedConfig {
                gamma: g(key::DH_GAMMA_U),
                fit_tau: g(key::DH_DIVE_FIT),
            },
            k_alpha: g(key::DH_KALPHA),
            water_dive: p.get_int(key::DH_UW_DIVE) == 1,
            fin_tau: g(key::DH_FIN_TAU),
        }
    }

    fn stabilising(&self) -> StabilisingConfig {
        StabilisingConfig {
            k1: self.k1,
            k2: self.k2,
            u0: self.u0,
            pitch_max: self.pitch_max,
            x1_bound: self.x1_bound,
            linearised: self.variant == Variant::Linearised,
        }
    }
}

/// The adaptive backstepping law (either variant) with its estimates Θ̂ and d̂.
#[derive(Debug, Clone)]
pub struct Backstepping {
    cfg: BacksteppingConfig,
    steps: StabilisingConfig,
    /// `steps.sin_pitch_max()`, kept with `steps`.
    sin_pitch_max: f64,
    regressor: Regressor,
    adaptation: Adaptation,
    heave_bias: HeaveBias,
    dive_speed: DiveSpeed,
    clock: StepClock,
    /// State of the stern-command low-pass (`None`: passes the next command through).
    fin_filter: Option<f64>,
    /// How far (rad, ≥ 0) α1's clip is pulled inside ±θ_max ([`Self::limit_trim`]).
    limit_trim: f64,
    /// The adaptation is frozen (the speed gate, identification): the trim is held too.
    trim_frozen: bool,
    /// A new DH_U0 the vehicle has not reached yet: (29)'s authority at the speed measured.
    speed_change: SpeedChange,
}

impl Backstepping {
    /// A law at rest with Θ̂ = Θ0 and d̂ = 0.
    pub fn new(cfg: BacksteppingConfig) -> Self {
        let steps = cfg.stabilising();
        Self {
            steps,
            sin_pitch_max: steps.sin_pitch_max(),
            regressor: Regressor::new(cfg.phi_mask),
            adaptation: Adaptation::new(cfg.adaptation),
            heave_bias: HeaveBias::new(cfg.heave_bias),
            dive_speed: DiveSpeed::new(cfg.dive_speed),
            clock: StepClock::default(),
            fin_filter: None,
            limit_trim: 0.0,
            trim_frozen: false,
            speed_change: SpeedChange::default(),
            cfg,
        }
    }

    pub fn from_params(p: &ParamStore) -> Self {
        Self::new(BacksteppingConfig::from_params(p))
    }

    /// Change gains, limits, variant or Θ0 in flight; Θ̂, d̂ and the clock are kept, so the
    /// next output differs from the old one only by what the new values imply (a smaller
    /// DH_DBIAS_MAX clamps d̂ at once). A new pitch model — m_q or F_s changed, as when
    /// `depthhold identify`'s values are loaded — is a new start: Θ̂, adapted in the old
    /// model's scale, goes back to the new Θ0 and d̂ to 0. A new prior Θ0 carries Θ̂ with it
    /// (`Adaptation::set_config`), so the DH_TH0_* that follow DH_MQ and DH_FS land Θ̂ on them.
    pub fn set_config(&mut self, cfg: BacksteppingConfig) {
        let new_model = cfg.mq != self.cfg.mq || cfg.fs != self.cfg.fs;
        let new_u0 = cfg.u0 != self.cfg.u0;
        if cfg.pitch_max != self.cfg.pitch_max {
            // The trim was integrated against the old limit.
            self.limit_trim = 0.0;
        }
        if new_u0 {
            self.speed_change.begin(self.cfg.u0, cfg.u0);
        }
        self.cfg = cfg;
        self.steps = cfg.stabilising();
        self.sin_pitch_max = self.steps.sin_pitch_max();
        self.regressor = Regressor::new(cfg.phi_mask);
        self.adaptation.set_config(cfg.adaptation);
        self.heave_bias.set_config(cfg.heave_bias);
        // The fitted slope was a speed's: a new DH_U0 starts it again from its prior, and so
        // does a fit switched back on (its statistics are from before).
        let fit_on_again = self.dive_speed.cfg.fit_tau <= 0.0 && cfg.dive_speed.fit_tau > 0.0;
        if new_u0 || fit_on_again {
            self.dive_speed.reset_fit();
        }
        self.dive_speed.cfg = cfg.dive_speed;
        if new_model {
            self.reset_adaptation();
        }
    }

    pub fn set_params(&mut self, p: &ParamStore) {
        self.set_config(BacksteppingConfig::from_params(p));
    }

    pub fn config(&self) -> &BacksteppingConfig {
        &self.cfg
    }

    /// The current estimate Θ̂, in the order of (36).
    pub fn theta_hat(&self) -> &[f64; N_PHI] {
        self.adaptation.theta_hat()
    }

    /// Overwrite Θ̂ (restoring a logged estimate); it is projected onto the ball.
    pub fn set_theta_hat(&mut self, theta: [f64; N_PHI]) {
        self.adaptation.set_theta_hat(theta);
    }

    /// The heave-bias estimate d̂ of step 1 (m/s, positive down like ż): the depth rate the
    /// pitch does not explain. 0 while γ_z = 0.
    pub fn d_hat(&self) -> f64 {
        self.heave_bias.d_hat()
    }

    /// Overwrite d̂ (restoring a logged estimate); it is clamped to ±DH_DBIAS_MAX.
    pub fn set_d_hat(&mut self, d_hat: f64) {
        self.heave_bias.set_d_hat(d_hat);
    }

    /// The dive-speed factor κ̂ = û/u0 of step 1 (1 while γ_u = 0).
    pub fn dive_speed_factor(&self) -> f64 {
        self.dive_speed.factor()
    }

    /// Overwrite κ̂ (restoring a logged estimate, a linearisation); projected onto its bounds.
    pub fn set_dive_speed_factor(&mut self, factor: f64) {
        self.dive_speed.set_factor(factor);
    }

    /// Θ̂ back to Θ0, d̂ back to 0, κ̂ back to 1, the dive-speed fit back to its prior, the
    /// pitch limit's integral back to 0.
    pub fn reset_adaptation(&mut self) {
        self.adaptation.reset_to_prior();
        self.heave_bias.reset();
        self.dive_speed.reset();
        self.limit_trim = 0.0;
    }

    /// Stop (true) or resume (false) the adaptation of Θ̂, d̂, κ̂ and the dive-speed fit; the
    /// law keeps running on the held estimates.
    pub fn freeze_adaptation(&mut self, frozen: bool) {
        self.adaptation.freeze(frozen);
        self.heave_bias.freeze(frozen);
        self.dive_speed.freeze(frozen);
        self.trim_frozen = frozen;
    }

    pub fn adaptation_frozen(&self) -> bool {
        self.adaptation.frozen()
    }

    /// The stern-command low-pass's state (rad; `None`: it passes the next command through).
    pub fn command_filter(&self) -> Option<f64> {
        self.fin_filter
    }

    /// Overwrite the stern-command low-pass's state (a linearisation perturbs it).
    pub fn set_command_filter(&mut self, state: Option<f64>) {
        self.fin_filter = state;
    }

    /// Forget the time base (an autopilot reboot), the command filter's memory, the pitch
    /// limit's integral and a speed change under way; Θ̂, d̂ and the dive-speed fit are kept
    /// (its next samples wait its quiet second).
    pub fn reset(&mut self) {
        self.clock.reset();
        self.fin_filter = None;
        self.limit_trim = 0.0;
        self.speed_change.clear();
        self.dive_speed.interrupt();
    }

    /// How far (rad) α1's clip is pulled inside ±θ_max: the pitch limit's integral (beyond the
    /// paper). At the clip the outer loops no longer steer the pitch, and a moment the design
    /// model does not know (a light hull's buoyancy, a centre of gravity off its nominal, the
    /// Munk moment at a high angle of attack) and the law's own cross term `u0 σ(x1)` of (24)
    /// (about 2.5° on REMUS's gains with |x1| ≫ L) leave steps 2–3 a steady error that stands
    /// the pitch past the clip (3.8° on a light REMUS diving at 34°) with nothing integrating
    /// it. While the command is at the clip on the side the pitch is, the clip moves in at
    /// [`LIMIT_TRIM_RATE`] × the pitch beyond DH_PITCH_MAX (back out as it falls inside), at
    /// most [`LIMIT_TRIM_MAX`] and half of DH_PITCH_MAX; off the clip it fades over
    /// [`LIMIT_TRIM_FADE_S`]; held while the adaptation is frozen; 0 again on a new limit. The
    /// steady pitch is then the limit. One value for both sides: the fade empties it between
    /// a dive and a climb.
    pub fn limit_trim(&self) -> f64 {
        self.limit_trim
    }

    /// [`Self::limit_trim`] `trim` carried over `h` seconds after a step that flew `s` at pitch
    /// `theta`, the limit being `pitch_max`.
    #[inline]
    fn next_limit_trim(trim: f64, h: f64, s: &Stabilising, theta: f64, pitch_max: f64) -> f64 {
        if h.is_nan() || h <= 0.0 || !theta.is_finite() || !pitch_max.is_finite() {
            return trim;
        }
        let at_clip = s.clipped && s.alpha1 * theta > 0.0;
        if !at_clip && trim == 0.0 {
            return 0.0;
        }
        let next = if at_clip {
            trim + h * LIMIT_TRIM_RATE * (theta.abs() - pitch_max)
        } else {
            trim * (-h / LIMIT_TRIM_FADE_S).exp()
        };
        next.clamp(0.0, LIMIT_TRIM_MAX.min(0.5 * pitch_max).max(0.0))
    }

    /// One control step at vehicle time `t`.
    pub fn step(&mut self, t: f64, meas: &Measurement, reference: &RefSample) -> DepthOutput {
        if !t.is_finite() {
            return DepthOutput::safe(Fault::NonFiniteTime);
        }
        // An interval spent in a fault is not integrated afterwards.
        let h = self.clock.advance(t);
        match self.compute(h, meas, reference) {
            Ok(out) => out,
            Err(fault) => {
                // The fin goes neutral; the command filter resumes from there, and the
                // dive-speed fit after its quiet second.
                if self.cfg.fin_tau > 0.0 {
                    self.fin_filter = Some(0.0);
                }
                self.dive_speed.interrupt();
                DepthOutput::safe(fault)
            }
        }
    }

    #[inline]
    fn compute(
        &mut self,
        h: f64,
        meas: &Measurement,
        reference: &RefSample,
    ) -> Result<DepthOutput, Fault> {
        check_core(meas)?;
        check_reference(reference)?;
        let c = &self.cfg;
        // F_s u0², at the speed measured while the vehicle is still changing to a new u0.
        let u_fin = self.speed_change.speed(c.u0, meas.u, h);
        let authority = c.fs * u_fin * u_fin;
        if authority.is_nan() || authority.abs() < MIN_AUTHORITY {
            return Err(Fault::NoFinAuthority { authority });
        }
        let x1 = meas.z - reference.z; // (10)
        // Steps 1 and 2 at the dive speed û (u0 itself in the paper's law), α1 clipped at the
        // pitch limit less its integral (`limit_trim`).
        let (pitch_max, sin_pitch_max) = if self.limit_trim > 0.0 {
            // Never under half the limit (the trim is bounded so; a limit lowered in flight
            // zeroes it in `set_config`): the clip stays inside (0, π/2].
            let lim = (c.pitch_max - self.limit_trim).max(0.5 * c.pitch_max);
            (lim, lim.sin().min(1.0))
        } else {
            (self.steps.pitch_max, self.sin_pitch_max)
        };
        let steps = StabilisingConfig {
            u0: self.dive_speed_at(meas),
            pitch_max,
            ..self.steps
        };
        // The instant's trigonometry, shared by Φ (36) and steps 1 and 2.
        let terms = steps.terms_given(sin_pitch_max, meas.theta, x1);
        let phi = self.regressor.evaluate_with(meas, terms.sin_cos_theta())?;

        // Steps 1 and 2: (14), (24) and their derivatives, with d̂ adapting (if it may).
        let input = StabilisingInput {
            x1,
            z_d_dot: reference.z_dot,
            z_d_ddot: reference.z_ddot,
            z_d_dddot: reference.z_dddot,
            theta: meas.theta,
            q: meas.q,
            d_hat: self.heave_bias.d_hat(),
            d_hat_gain: 0.0,
        };
        let (sigma_x1, clipped) = steps.sigma_and_clip(&input, &terms);
        let free_gain = self.heave_bias.gain(sigma_x1, clipped, 0.0, authority);
        let s = steps.evaluate_with(
            &StabilisingInput {
                d_hat_gain: free_gain,
                ..input
            },
            &terms,
        );
        let edge = self.pitch_edge(meas);
        let s = self.pitch_barrier(s, meas, &edge);

        let before = Self::command(c, &s, meas.q, &phi, self.adaptation.theta_hat(), authority);
        if !before.is_finite() {
            return Err(Fault::NonFiniteMeasurement("state (command overflowed)"));
        }
        let fin_direction = if before > c.fin_max {
            1.0
        } else if before < -c.fin_max {
            -1.0
        } else {
            0.0
        };
        // (30) with σ-modification, anti-wind-up and projection.
        self.adaptation
            .update(h, s.x3_of(meas.q), &phi, fin_direction, authority);
        // d̂ over the same interval, held if that would wind up the saturated fin. That hold
        // acts on the integration only: the derivatives keep d̂̇ = γ_z σ, or the command would
        // toggle by k3 γ_z σ/(u0 c1 F_s u0²) each time the saturation does (and chatter).
        let gain = self
            .heave_bias
            .gain(s.sigma_x1, s.clipped, fin_direction, authority);
        self.heave_bias.update(h, gain, s.sigma_x1);
        // û over the same interval (dive_speed.rs); steps 1–2 take it as held this tick.
        self.dive_speed.update(
            h,
            c.u0,
            s.sigma_x1,
            terms.sin_cos_theta().0,
            s.beta,
            s.clipped,
            fin_direction,
            authority,
        );
        self.dive_speed.observe(
            h,
            &FitSample {
                sin_theta: terms.sin_cos_theta().0,
                q: meas.q,
                z_dot: meas.z_dot,
                depth: meas.z,
                ref_rate: reference.z_dot,
                z_dot_max: 2.0 * FACTOR_MAX * c.u0.abs(),
            },
        );
        let s = if self.heave_bias.d_hat() == input.d_hat {
            s
        } else {
            // With the new d̂ (rule 3 of heave_bias.rs may now hold it at the bound).
            let s = steps.evaluate_with(
                &StabilisingInput {
                    d_hat: self.heave_bias.d_hat(),
                    d_hat_gain: self.heave_bias.gain(s.sigma_x1, s.clipped, 0.0, authority),
                    ..input
                },
                &terms,
            );
            self.pitch_barrier(s, meas, &edge)
        };
        if !self.trim_frozen {
            self.limit_trim =
                Self::next_limit_trim(self.limit_trim, h, &s, meas.theta, c.pitch_max);
        }
        let x2 = s.x2;
        let x3 = s.x3_of(meas.q); // (10)
        let raw = Self::command(c, &s, meas.q, &phi, self.adaptation.theta_hat(), authority);
        if !raw.is_finite() {
            return Err(Fault::NonFiniteMeasurement("state (command overflowed)"));
        }
        let clipped = raw.clamp(-c.fin_max, c.fin_max);
        let (stop, share) = self.toward_the_stop(meas, &edge);
        let toward = if share >= 1.0 {
            stop
        } else if share > 0.0 {
            clipped + share * (stop - clipped)
        } else {
            clipped
        };
        let stern = low_pass(&mut self.fin_filter, toward, c.fin_tau, h);
        Ok(DepthOutput {
            stern,
            theta_cmd: s.alpha1,
            q_cmd: s.alpha2,
            x1,
            x2,
            x3,
            saturated: raw.abs() > c.fin_max || share >= 1.0,
            adaptive_moment: phi
                .iter()
                .zip(self.adaptation.theta_hat())
                .map(|(a, b)| a * b)
                .sum(),
            fault: None,
        })
    }

    /// The dive speed û of steps 1–2 for `meas`: `(1 − K/u²) κ̂ u`, K = DH_KALPHA, with u the
    /// measured water speed (DH_UW_DIVE, when known) or u0 — or, with DH_DIVE_FIT, the slope
    /// of the measured depth rate against sin θ with that as its prior (`dive_fit.rs`) —
    /// within [`FACTOR_MIN`]..[`FACTOR_MAX`] of u0.
    ///
    /// Why (beyond the paper): what the pitch moves the vehicle up or down by is the speed
    /// through the water, not the nominal one — a current along the track adds `c sin θ` to the
    /// heave over ground and as much to the surge, so `ż ≈ −u_w sin θ + w_w cos θ` — less the
    /// share `k_α = K/u²` the angle of attack takes back (`w_w ≈ k_α u_w sin θ` in a steady dive:
    /// docs/control-law.md, "Step 1 at the dive speed through the water").
    pub fn dive_speed_at(&self, meas: &Measurement) -> f64 {
        let c = &self.cfg;
        let water = meas.u_water;
        let u = if c.water_dive && water.is_finite() && water > 0.0 {
            water
        } else {
            c.u0
        };
        let k_alpha = c.k_alpha / (u * u);
        let share = if k_alpha.is_finite() {
            (1.0 - k_alpha).clamp(0.0, 1.0)
        } else {
            1.0
        };
        let dive = share * self.dive_speed.factor() * u;
        let dive = self.dive_speed.fitted(dive).unwrap_or(dive);
        // max/min, not clamp: no panic on a u0 the authority check let through.
        dive.max(FACTOR_MIN * c.u0).min(FACTOR_MAX * c.u0)
    }

    /// The pitch barrier (beyond the paper): α1's clip keeps the pitch *command* within
    /// ±θ_max, not the pitch, which a transient carries past it (37–46° against 30° in failed
    /// dives, 34.6° on a 9 N light REMUS diving from the surface, before the barrier). The pitch-rate command is
    /// bounded so that the pitch slows to a stop at [`PITCH_MARGIN`] past the limit:
    /// `−λ (θ_dn + θ) ≤ α2 ≤ λ (θ_up − θ)`, λ = max(k2, [`BARRIER_RATE`]); α2 stays continuous and α̇2 is
    /// the law's. Turning toward a limit, the bound falls toward the rate the plane can still
    /// brake to a stop there as the pitch rate grows to it ([`BRAKE_DELAY_S`]; a 9 N light
    /// REMUS breaking free of the surface reached 33.2° without it). Nose up, the limit also falls with
    /// the speed (stall protection): `sin θ_up = sin θ_max · clamp(u/(0.7 u0), 0.2, 1)` with the
    /// measured u — a vehicle slowing with its nose high is pitched down before it stops.
    #[inline]
    fn pitch_barrier(
        &self,
        mut s: Stabilising,
        meas: &Measurement,
        edge: &PitchEdge,
    ) -> Stabilising {
        let c = &self.cfg;
        let lambda = c.k2.max(BARRIER_RATE);
        let (up, down) = (edge.up + PITCH_MARGIN, edge.down + PITCH_MARGIN);
        let (mut hi, mut lo) = (lambda * (up - meas.theta), -lambda * (down + meas.theta));
        // What the plane can brake: a pitch rate q stops within q t + q²/(2a) of pitch, t the
        // plane's reversal ([`BRAKE_DELAY_S`]) and a the share [`BRAKE_SHARE`] of its whole
        // angular deceleration |F_s| u² δ_max / m_q at the speed measured (within 0.5–1.5 u0),
        // the rest left to the hull's own moments and the loop's lag. Turning toward a
        // limit, the bound moves from λ × the pitch left to the rate that stops there as q
        // grows to that rate — continuous in q, and nothing while the pitch sits still near
        // the limit (a bound held there moved the loop's equilibrium off the pitch command).
        let brake = BRAKE_SHARE * edge.deceleration;
        if brake > 0.0 && brake.is_finite() && meas.q.is_finite() {
            let t = BRAKE_DELAY_S;
            let braked = |bound: f64, left: f64, turning: f64| {
                if turning <= 0.0 || bound <= 0.0 {
                    return bound;
                }
                let stoppable = brake * ((t * t + 2.0 * left / brake).sqrt() - t);
                if bound <= stoppable {
                    return bound;
                }
                let w = (turning / stoppable).min(1.0);
                bound - w * (bound - stoppable)
            };
            hi = braked(hi, up - meas.theta, meas.q);
            lo = -braked(-lo, down + meas.theta, -meas.q);
        }
        let bound = if s.alpha2 > hi {
            Some(hi)
        } else if s.alpha2 < lo {
            Some(lo)
        } else {
            None
        };
        if let Some(b) = bound {
            // α̇2 is left as the law's: the bound's own −λ q would make m_q α̇2 in (29) jump
            // where the bound takes over (on the NPS AUV II, m_q 50 000 kg m², into a
            // fin-saturated cycle); α2 itself stays continuous.
            s.alpha2 = b;
        }
        s
    }

    /// The speed (m/s) (29) counts the plane at: u0, or while the vehicle is still changing
    /// to a new u0 the speed measured (`fin_speed.rs`); the stall protection and the plane's
    /// deceleration are judged against it too, so a DH_U0 raised in flight does not lower the
    /// nose-up limit before the vehicle has had the time to speed up.
    pub fn fin_speed(&self) -> f64 {
        self.speed_change.counted(self.cfg.u0)
    }

    /// The pitch limits in force and what the plane can do about them at `meas`
    /// ([`PitchEdge`]), once per step for the barrier and [`Self::toward_the_stop`].
    pub(crate) fn pitch_edge(&self, meas: &Measurement) -> PitchEdge {
        let c = &self.cfg;
        let at = self.fin_speed();
        let share = (meas.u / (STALL_SHARE * at)).clamp(STALL_MIN, 1.0);
        let share = if share.is_nan() { 1.0 } else { share };
        let u = if meas.u.is_finite() { meas.u } else { at };
        let u = u.max(0.5 * at).min(1.5 * at);
        PitchEdge {
            up: (self.sin_pitch_max * share).min(1.0).asin(),
            down: c.pitch_max.min(std::f64::consts::FRAC_PI_2),
            deceleration: c.fs.abs() * u * u * c.fin_max / c.mq,
        }
    }

    /// The stern plane moved toward its stop against a pitch past its limit that still turns
    /// away from level (beyond the paper): the stop and the share of the way to it,
    /// `min(1, past / STOP_PAST) · min(1, rate / (a TURN_S))` — 0 at the limit and for a pitch
    /// that does not turn away, so the command stays continuous in θ and q. The barrier bounds
    /// the pitch-rate *command*; what the pitch does is step 3's to make, in proportion
    /// (`k3 x3`), against moments the design model knows only in part — a light hull breaking
    /// free of the surface, the Munk moment at the angle of attack of a steep dive — and past
    /// the limit nothing is left to spare. Monte-Carlo draw 396 with DH_SPD_AUTO 1, 7 N light,
    /// breaking free at 1.2 m/s: 34.5° → 33.7° nose down (the limit 30°; the plane was at −8 to
    /// −12° of its 15). The whole plane whenever the pitch passed the limit turning away got it
    /// to 32.8° but put a dive sitting at the clip into a cycle of full-plane bursts (draw 489,
    /// 9 N light: 7.0 → 15.1 cm), and held until the pitch was back a degree inside, 36 cm.
    pub(crate) fn toward_the_stop(&self, meas: &Measurement, edge: &PitchEdge) -> (f64, f64) {
        let c = &self.cfg;
        if !c.fin_max.is_finite() {
            return (0.0, 0.0); // no stop to go to
        }
        let (up, down) = (edge.up, edge.down);
        let turn_rate = edge.deceleration * TURN_S;
        let share = |past: f64, rate: f64| {
            let share = (past / STOP_PAST).min(1.0) * (rate / turn_rate).min(1.0);
            if share > 0.0 { share } else { 0.0 } // and 0 for NaN
        };
        // The plane's moment is F_s u² δs, nose up positive: δs of sign −sgn F_s noses down.
        let nose_down = -c.fs.signum() * c.fin_max;
        if meas.theta > up {
            (nose_down, share(meas.theta - up, meas.q))
        } else if meas.theta < -down {
            (-nose_down, share(-down - meas.theta, -meas.q))
        } else {
            (0.0, 0.0)
        }
    }

    /// The unclipped stern command (29) for steps 1–2 `s` and the estimate `theta_hat`.
    #[inline]
    fn command(
        c: &BacksteppingConfig,
        s: &Stabilising,
        q: f64,
        phi: &[f64; N_PHI],
        theta_hat: &[f64; N_PHI],
        authority: f64,
    ) -> f64 {
        let x3 = s.x3_of(q);
        let layer = if c.eps > 0.0 {
            (x3 / c.eps).clamp(-1.0, 1.0)
        } else if x3 > 0.0 {
            1.0
        } else if x3 < 0.0 {
            -1.0
        } else {
            0.0
        };
        let base = c.mq * s.alpha2_dot - s.x2 - c.k3 * x3 - c.cq * layer;
        (base - dot(phi, theta_hat)) / authority // (29)
    }
}

/// First-order low-pass `y⁺ = y + h/(τ + h) (x − y)` (implicit Euler, stable for any h);
/// the first sample passes through; τ ≤ 0 is no filter.
fn low_pass(state: &mut Option<f64>, x: f64, tau: f64, h: f64) -> f64 {
    if tau <= 0.0 {
        *state = None;
        return x;
    }
    let y = match *state {
        Some(y) if y.is_finite() => y + h / (tau + h) * (x - y),
        _ => x,
    };
    *state = Some(y);
    y
}
