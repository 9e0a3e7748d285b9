//! The core's depth zero: the autopilot's ground pressure asked for and followed
//! (DH_BARO_AP, `autopilot_zero`), kept through the autopilot's reboots and refused when it
//! zeroed underwater, and the daemon's own surface calibration, which waits for the
//! autopilot's zero and is refused while armed. [`ZeroState`] is this part's own state; the
//! methods are the core's (they tell the operator and set the estimator).

use super::*;
use crate::params::key;

/// The autopilot's specific gravity is reported when it differs from DH_SPEC_GRAV by more
/// than this fraction.
pub const SPEC_GRAV_WARN: f64 = 0.002;
/// Metres of water the autopilot's ground pressure may rise above the zero in use and still be
/// the surface (weather moves it by centimetres); more is an autopilot zeroed underwater.
pub const ZERO_JUMP_M: f64 = 0.5;

/// What the core keeps of the depth zero.
#[derive(Debug, Clone, Default)]
pub(super) struct ZeroState {
    /// The autopilot's depth zero (DH_BARO_AP with a pressure source and an autopilot).
    ap: Option<AutopilotZero>,
    /// The autopilot's ground pressure in use (hPa), kept through its reboots, and the last
    /// one refused as zeroed underwater (`refuses_zero`).
    kept_hpa: Option<f64>,
    refused_hpa: Option<f64>,
    /// Told the operator that the surface pressure cannot be calibrated while armed.
    calibration_blocked_said: bool,
}

impl Core {
    /// Whether the daemon may calibrate the surface pressure itself now: not while the
    /// autopilot's zero is on its way (it would only be replaced), and only at the surface —
    /// while an autopilot says disarmed (said once when armed).
    pub(super) fn may_calibrate(&mut self, out: &mut Out) -> bool {
        if self.zero.ap.as_ref().is_some_and(AutopilotZero::is_pending) {
            return false;
        }
        if self.identity.autopilot().is_none() || self.identity.armed() {
            if self.identity.armed() && !self.zero.calibration_blocked_said {
                self.zero.calibration_blocked_said = true;
                self.note(
                    Level::Warn,
                    "surface pressure unknown and the vehicle is armed: set DH_SURF_PRESS or disarm at the surface",
                    true,
                    out,
                );
            }
            return false;
        }
        true
    }

    /// A PARAM_VALUE the zero may be waiting for.
    pub(super) fn zero_param_value(&mut self, p: &PARAM_VALUE_DATA, out: &mut Out) {
        if let Some(e) = self.zero.ap.as_mut().and_then(|z| z.on_param_value(p)) {
            self.on_zero_event(e, out);
        }
    }

    /// Another sensor's zero (DH_BARO_AP or DH_DEPTH_SRC changed): nothing kept from the
    /// last one, and the new one asked for.
    pub(super) fn restart_zero(&mut self, out: &mut Out) {
        self.zero.kept_hpa = None;
        self.start_zero(out);
    }

    /// Ask the autopilot for its depth zero when DH_BARO_AP and a pressure source say so;
    /// forget any zero of an earlier autopilot or setting.
    pub(super) fn start_zero(&mut self, out: &mut Out) {
        self.pilot.estimator_mut().set_autopilot_zero(None, None);
        let instance = self.settings.depth_src.baro_instance();
        self.zero.ap = match (self.settings.baro_ap, instance, self.identity.autopilot()) {
            (true, Some(n), Some(ap)) => Some(AutopilotZero::new(n, (ap.sysid, ap.compid))),
            _ => None,
        };
        self.poll_zero(None, out);
    }

    /// The zero's requests due at vehicle time `t` (`None`: before any tick).
    pub(super) fn poll_zero(&mut self, t: Option<f64>, out: &mut Out) {
        let Some(z) = self.zero.ap.as_mut() else {
            return;
        };
        let mut msgs = Vec::new();
        let event = z.poll(t, &mut msgs);
        self.send_all(msgs, out);
        if let Some(e) = event {
            self.on_zero_event(e, out);
        }
    }

    /// A ground pressure well above the zero in use (more than [`ZERO_JUMP_M`] of water) is
    /// an autopilot that zeroed underwater — booted at depth, it calibrates where it is —
    /// not the surface moving: the zero in use is kept (through reboots of the autopilot),
    /// and the operator told once, until the autopilot's zero is near ours again. Returns
    /// whether `hpa` was refused.
    fn refuses_zero(
        &mut self,
        name: &str,
        hpa: f64,
        spec_grav: Option<f64>,
        out: &mut Out,
    ) -> bool {
        let grav = spec_grav.unwrap_or(self.pilot.estimator().spec_grav());
        let Some(kept) = self.zero.kept_hpa else {
            self.zero.kept_hpa = Some(hpa);
            return false;
        };
        let above_m = (hpa - kept) * 100.0 / (PA_PER_M_FRESH * grav);
        if above_m <= ZERO_JUMP_M {
            self.zero.kept_hpa = Some(hpa);
            self.zero.refused_hpa = None;
            return false;
        }
        self.pilot.estimator_mut().set_autopilot_ground(kept);
        if self.zero.refused_hpa.replace(hpa).is_none() {
            self.note(
                Level::Warn,
                &format!(
                    "the autopilot zeroed its depth {above_m:.1} m down ({name} {kept:.1} -> {hpa:.1} hPa: booted underwater?): depthhold keeps {kept:.1} hPa, so its depth and the autopilot's differ by {above_m:.1} m"
                ),
                true,
                out,
            );
        }
        true
    }

    pub(super) fn on_zero_event(&mut self, event: ZeroEvent, out: &mut Out) {
        let Some(name) = self.zero.ap.as_ref().map(|z| z.ground_name().to_string()) else {
            return;
        };
        match event {
            ZeroEvent::Ground { zero, first } => {
                if self.refuses_zero(&name, zero.surface_hpa, zero.spec_grav, out) {
                    return;
                }
                let before = self.pilot.estimator().surface_hpa();
                self.pilot
                    .estimator_mut()
                    .set_autopilot_zero(Some(zero.surface_hpa), zero.spec_grav);
                let est = self.pilot.estimator();
                let grav = est.spec_grav();
                if first {
                    let used = match est.zero_source() {
                        Some(ZeroSource::Parameter) => format!(
                            " (DH_SURF_PRESS {} hPa is used instead)",
                            self.params.get(key::DH_SURF_PRESS)
                        ),
                        _ => String::new(),
                    };
                    self.note(
                        Level::Info,
                        &format!(
                            "surface pressure calibrated: {:.2} hPa by the autopilot ({name}), specific gravity {}{used}",
                            zero.surface_hpa,
                            short(grav)
                        ),
                        true,
                        out,
                    );
                } else if let Some(b) = before {
                    let moved = (b - zero.surface_hpa) * 100.0 / (PA_PER_M_FRESH * grav);
                    self.note(
                        Level::Info,
                        &format!(
                            "the autopilot re-zeroed: {name} {:.2} hPa (depth {:+.1} cm)",
                            zero.surface_hpa,
                            100.0 * moved
                        ),
                        false,
                        out,
                    );
                }
            }
            ZeroEvent::SpecGrav { zero, spec_grav } => {
                // A refused ground pressure stays refused: the kept one goes with the new
                // specific gravity.
                let ground = if self.zero.refused_hpa.is_some() {
                    self.zero.kept_hpa
                } else {
                    zero.map(|z| z.surface_hpa)
                };
                self.pilot
                    .estimator_mut()
                    .set_autopilot_zero(ground, Some(spec_grav));
                let own = self.params.get(key::DH_SPEC_GRAV);
                if (spec_grav / f64::from(own) - 1.0).abs() > SPEC_GRAV_WARN {
                    self.note(
                        Level::Warn,
                        &format!(
                            "the autopilot's BARO_SPEC_GRAV {} is used, not DH_SPEC_GRAV {own}: depths differ by {:.1} %; set BARO_SPEC_GRAV to the water's",
                            short(spec_grav),
                            100.0 * (f64::from(own) / spec_grav - 1.0)
                        ),
                        true,
                        out,
                    );
                }
            }
            ZeroEvent::Absent => self.note(
                Level::Warn,
                &format!(
                    "the autopilot did not tell its {name}: depth zero from our own calibration while disarmed (or DH_SURF_PRESS)"
                ),
                true,
                out,
            ),
        }
    }
}

/// A specific gravity as a person writes it: 1.024, not 1.0240000486 (an f32 widened).
fn short(v: f64) -> String {
    let s = format!("{v:.4}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}
