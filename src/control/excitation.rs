//! The identification manoeuvre of DH_IDENT (`depthhold identify` fits its log): three
//! relay phases that excite the pitch, yaw and surge dynamics within limits the user sets,
//! with no model of the vehicle beyond the signs of its fins.
//!
//! 1. **Pitch**: the stern plane at trim ± DH_IDENT_DS, switched by a relay on the pitch: it
//!    drives the nose up until the pitch reaches +DH_IDENT_PITCH, then down until −DH_IDENT_PITCH,
//!    and so on — a square-wave moment whose switching the vehicle's own response times, so it
//!    excites q̇ at the vehicle's pace whatever its inertia. The pitch the relay swings about
//!    leans with the depth off the start (all of DH_IDENT_PITCH at half the band), so the
//!    depth stays centred. The rudder is held neutral, the surge loop holds the speed.
//! 2. **Yaw**: the same relay on the rudder between yaw rates ±DH_IDENT_R.
//! 3. **Surge**: the thrust stepped between 70 % and 130 % of its trim every tenth of the
//!    phase, the rudder neutral.
//!
//! In phases 2 and 3 the stern plane keeps the vehicle near level with the same relay at a
//! quarter of the pitch and half the deflection: the manoeuvre needs no law, so it flies as
//! well on a vehicle whose model the daemon does not know yet (the laws tuned for another
//! vehicle may not hold it).
//!
//! Each phase lasts DH_IDENT_S. The manoeuvre aborts when the depth leaves the band
//! ±DH_IDENT_BAND around its start or the pitch passes DH_IDENT_PITCH by 10° (a relay that
//! drives the pitch the wrong way: a fin wired backwards, or F_s's sign wrong). Pure: vehicle
//! time and the measurement are passed in.

use super::Measurement;
use crate::params::ParamStore;
use crate::params::{Key, key};

/// The manoeuvre's settings (DH_IDENT_*), radians and seconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExcitationConfig {
    /// Fin deflection about trim (rad), stern plane and rudder.
    pub fin: f64,
    /// Pitch at which the stern relay switches (rad).
    pub pitch: f64,
    /// Yaw rate at which the rudder relay switches (rad/s).
    pub yaw_rate: f64,
    /// Depth band about the start (m).
    pub band: f64,
    /// Length of each phase (s).
    pub phase_s: f64,
    /// The fin limit (rad): trim ± fin is clipped to it.
    pub fin_max: f64,
    /// Sign of F_s: a positive stern plane pitches the nose up when > 0.
    pub stern_sign: f64,
    /// Sign of the yaw model's b_r: a positive rudder turns to starboard when > 0.
    pub rudder_sign: f64,
    /// Thrust limit (N).
    pub thrust_max: f64,
    /// The shallowest depth it may start at (m), DH_IDENT_MINZ.
    pub min_depth: f64,
}

impl ExcitationConfig {
    pub fn from_params(p: &ParamStore) -> Self {
        let g = |n: Key| f64::from(p.get(n));
        Self {
            fin: g(key::DH_IDENT_DS).to_radians(),
            pitch: g(key::DH_IDENT_PITCH).to_radians(),
            yaw_rate: g(key::DH_IDENT_R).to_radians(),
            band: g(key::DH_IDENT_BAND),
            phase_s: g(key::DH_IDENT_S),
            fin_max: g(key::DH_FIN_MAX).to_radians(),
            stern_sign: if g(key::DH_FS) < 0.0 { -1.0 } else { 1.0 },
            rudder_sign: if g(key::DH_BR) < 0.0 { -1.0 } else { 1.0 },
            thrust_max: g(key::DH_THR_MAX),
            min_depth: g(key::DH_IDENT_MINZ),
        }
    }
}

/// Which part of the manoeuvre is flying.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    Pitch,
    Yaw,
    Surge,
}

impl Phase {
    /// The phase's number in the tick log (1, 2, 3; 0 = no manoeuvre).
    pub fn number(self) -> u8 {
        match self {
            Self::Pitch => 1,
            Self::Yaw => 2,
            Self::Surge => 3,
        }
    }
}

/// Why a manoeuvre ended before its time.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum Abort {
    #[error("depth {depth:.2} m left the band of ±{band} m around {start:.2} m")]
    Band { depth: f64, start: f64, band: f64 },
    #[error(
        "pitch {pitch_deg:.1}° passed DH_IDENT_PITCH by 10° (the stern plane drives it the wrong way? check DH_FS's sign)"
    )]
    Pitch { pitch_deg: f64 },
    #[error("a non-finite measurement")]
    NoState,
}

/// What the manoeuvre asks this tick: `None` for a channel the ordinary loop keeps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Excite {
    pub phase: Phase,
    pub stern: Option<f64>,
    pub rudder: Option<f64>,
    pub thrust: Option<f64>,
}

/// The result of one tick of the manoeuvre.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Step {
    Run(Excite),
    Done,
    Aborted(Abort),
}

/// The manoeuvre in flight.
#[derive(Debug, Clone, PartialEq)]
pub struct Excitation {
    config: ExcitationConfig,
    start_t: f64,
    start_z: f64,
    /// The trims (the hold's commands when the manoeuvre began).
    stern_trim: f64,
    rudder_trim: f64,
    thrust_trim: f64,
    /// Where each relay drives now: +1 nose up / turn to starboard, −1 the other way.
    pitch_way: f64,
    yaw_way: f64,
}

impl Excitation {
    /// Start at `t` from the measured state `m` with the hold's commands as trims.
    pub fn start(
        config: ExcitationConfig,
        t: f64,
        m: &Measurement,
        stern_trim: f64,
        rudder_trim: f64,
        thrust_trim: f64,
    ) -> Self {
        Self {
            config,
            start_t: t,
            start_z: m.z,
            stern_trim,
            rudder_trim,
            thrust_trim,
            pitch_way: if m.theta > 0.0 { -1.0 } else { 1.0 },
            yaw_way: if m.r > 0.0 { -1.0 } else { 1.0 },
        }
    }

    pub fn config(&self) -> &ExcitationConfig {
        &self.config
    }

    /// The phase at `t`, or `None` after the last.
    pub fn phase_at(&self, t: f64) -> Option<Phase> {
        let n = ((t - self.start_t) / self.config.phase_s).floor();
        match n as i64 {
            i64::MIN..=0 => Some(Phase::Pitch),
            1 => Some(Phase::Yaw),
            2 => Some(Phase::Surge),
            _ => None,
        }
    }

    /// One tick at `t` with the measurement `m`.
    pub fn step(&mut self, t: f64, m: &Measurement) -> Step {
        let c = self.config;
        if ![m.z, m.theta, m.r].iter().all(|v| v.is_finite()) {
            return Step::Aborted(Abort::NoState);
        }
        if (m.z - self.start_z).abs() > c.band {
            return Step::Aborted(Abort::Band {
                depth: m.z,
                start: self.start_z,
                band: c.band,
            });
        }
        if m.theta.abs() > c.pitch + 10f64.to_radians() {
            return Step::Aborted(Abort::Pitch {
                pitch_deg: m.theta.to_degrees(),
            });
        }
        let Some(phase) = self.phase_at(t) else {
            return Step::Done;
        };
        // The trim is kept where both sides of the relay are distinct fins (a hold at its
        // limit gives a trim there).
        let room = (c.fin_max - c.fin).max(0.0);
        let fin = |trim: f64, way: f64, sign: f64| {
            (trim.clamp(-room, room) + sign * way * c.fin).clamp(-c.fin_max, c.fin_max)
        };
        // Nose up until centre + level, then down until centre − level. The centre leans
        // with the depth off the start (nose up when deeper: a nose-up pitch climbs), all of
        // DH_IDENT_PITCH at half the band, so the depth stays centred whatever the trim.
        let (level, deflection) = match phase {
            Phase::Pitch => (c.pitch, c.fin),
            Phase::Yaw | Phase::Surge => ((0.25 * c.pitch).max(1f64.to_radians()), 0.5 * c.fin),
        };
        let dz = m.z - self.start_z;
        let centre = (2.0 * dz / c.band).clamp(-1.0, 1.0) * c.pitch;
        let up_to = (centre + level).min(c.pitch);
        let down_to = (centre - level).max(-c.pitch);
        if self.pitch_way > 0.0 && m.theta >= up_to {
            self.pitch_way = -1.0;
        } else if self.pitch_way < 0.0 && m.theta <= down_to {
            self.pitch_way = 1.0;
        }
        let room = (c.fin_max - deflection).max(0.0);
        let stern = (self.stern_trim.clamp(-room, room)
            + c.stern_sign * self.pitch_way * deflection)
            .clamp(-c.fin_max, c.fin_max);
        let excite = match phase {
            Phase::Pitch => {
                Excite {
                    phase,
                    stern: Some(stern),
                    // Neutral: a heading hold tuned for another vehicle can saturate the
                    // rudder and couple a turn into the pitch.
                    rudder: Some(0.0),
                    thrust: None,
                }
            }
            Phase::Yaw => {
                if self.yaw_way > 0.0 && m.r >= c.yaw_rate {
                    self.yaw_way = -1.0;
                } else if self.yaw_way < 0.0 && m.r <= -c.yaw_rate {
                    self.yaw_way = 1.0;
                }
                Excite {
                    phase,
                    stern: Some(stern),
                    rudder: Some(fin(self.rudder_trim, self.yaw_way, c.rudder_sign)),
                    thrust: None,
                }
            }
            Phase::Surge => {
                let into = (t - self.start_t - 2.0 * c.phase_s) / (0.1 * c.phase_s);
                let high = (into.floor() as i64).rem_euclid(2) == 0;
                let factor = if high { 1.3 } else { 0.7 };
                Excite {
                    phase,
                    stern: Some(stern),
                    rudder: Some(0.0),
                    thrust: Some((self.thrust_trim * factor).clamp(0.0, c.thrust_max)),
                }
            }
        };
        Step::Run(excite)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config() -> ExcitationConfig {
        ExcitationConfig {
            fin: 10f64.to_radians(),
            pitch: 8f64.to_radians(),
            yaw_rate: 3f64.to_radians(),
            band: 3.0,
            phase_s: 60.0,
            fin_max: 15f64.to_radians(),
            stern_sign: -1.0,
            rudder_sign: -1.0,
            thrust_max: 12.0,
            min_depth: 2.0,
        }
    }

    fn at(z: f64, pitch_deg: f64, r_dps: f64) -> Measurement {
        Measurement {
            z,
            theta: pitch_deg.to_radians(),
            r: r_dps.to_radians(),
            ..Measurement::default()
        }
    }

    #[test]
    fn the_pitch_relay_switches_at_the_pitch_limits_and_the_phases_follow() {
        let mut e = Excitation::start(config(), 0.0, &at(10.0, 0.0, 0.0), 0.01, 0.0, 4.0);
        // Nose up first: F_s < 0, so a negative stern plane (trim − 10°).
        let Step::Run(x) = e.step(0.0, &at(10.0, 0.0, 0.0)) else {
            panic!()
        };
        assert_eq!(x.phase, Phase::Pitch);
        assert!((x.stern.unwrap() - (0.01 - 10f64.to_radians())).abs() < 1e-12);
        assert!(x.rudder == Some(0.0) && x.thrust.is_none());
        // At +8° it turns nose down, and stays so until −8°.
        let Step::Run(x) = e.step(5.0, &at(9.5, 8.0, 0.0)) else {
            panic!()
        };
        assert!(x.stern.unwrap() > 0.0);
        let Step::Run(x) = e.step(6.0, &at(9.4, 2.0, 0.0)) else {
            panic!()
        };
        assert!(x.stern.unwrap() > 0.0);
        let Step::Run(x) = e.step(9.0, &at(9.8, -8.0, 0.0)) else {
            panic!()
        };
        assert!(x.stern.unwrap() < 0.0);
        // Then the rudder relay, then the thrust steps of ±30 %, then done.
        let Step::Run(x) = e.step(61.0, &at(10.0, 0.0, 0.0)) else {
            panic!()
        };
        assert_eq!(x.phase, Phase::Yaw);
        assert!(
            x.stern.is_some() && x.rudder.unwrap() < 0.0,
            "starboard with b_r < 0: δr < 0"
        );
        let Step::Run(x) = e.step(121.0, &at(10.0, 0.0, 0.0)) else {
            panic!()
        };
        assert_eq!((x.phase, x.thrust), (Phase::Surge, Some(4.0 * 1.3)));
        let Step::Run(x) = e.step(127.5, &at(10.0, 0.0, 0.0)) else {
            panic!()
        };
        assert!((x.thrust.unwrap() - 2.8).abs() < 1e-12);
        assert_eq!(e.step(180.5, &at(10.0, 0.0, 0.0)), Step::Done);
    }

    #[test]
    fn it_aborts_out_of_the_band_past_the_pitch_limit_and_without_a_state() {
        let mut e = Excitation::start(config(), 0.0, &at(10.0, 0.0, 0.0), 0.0, 0.0, 4.0);
        assert!(matches!(
            e.step(1.0, &at(13.5, 0.0, 0.0)),
            Step::Aborted(Abort::Band { .. })
        ));
        assert!(matches!(
            e.step(1.0, &at(10.0, 19.0, 0.0)),
            Step::Aborted(Abort::Pitch { .. })
        ));
        assert_eq!(
            e.step(1.0, &at(f64::NAN, 0.0, 0.0)),
            Step::Aborted(Abort::NoState)
        );
        // The fins never pass their limit, and a trim at the limit leaves the relay room.
        let mut e = Excitation::start(config(), 0.0, &at(10.0, 0.0, 0.0), -0.3, 0.0, 4.0);
        let Step::Run(x) = e.step(0.0, &at(10.0, 0.0, 0.0)) else {
            panic!()
        };
        assert!((x.stern.unwrap() - -15f64.to_radians()).abs() < 1e-12);
        let Step::Run(x) = e.step(1.0, &at(10.0, 8.0, 0.0)) else {
            panic!()
        };
        assert!((x.stern.unwrap() - 5f64.to_radians()).abs() < 1e-12);
    }
}
