//! One depth for everyone (DH_BARO_AP = 1): the daemon takes its depth zero and its water
//! density from the autopilot's own barometer calibration — ArduPilot's volatile, internal
//! parameters `BARO{n}_GND_PRESS` (Pa) of the barometer the depth source reads
//! (SCALED_PRESSURE → 1, SCALED_PRESSURE2 → 2, SCALED_PRESSURE3 → 3) and `BARO_SPEC_GRAV`
//! (docs/reference/ardusub-mavlink.md §1.4) — so the daemon's depth and the one the ground station shows
//! from the autopilot are the same number, and a vehicle armed before the daemon could
//! calibrate on its own still holds.
//!
//! ArduSub calibrates at boot and re-zeroes whenever its depth reads above the surface
//! (`Sub::read_barometer` → `AP_Baro::update_calibration`), telling the links only every 10 s:
//! so the values are asked for on adoption and again every [`REFRESH`] of vehicle time,
//! and every PARAM_VALUE of those names, asked for or not, is taken. An autopilot that has no
//! such parameters (not ArduPilot) gets [`ANSWER_WAIT`] of vehicle time, then is asked only
//! every [`RETRY_ABSENT`]; until it answers the daemon calibrates on its own.
//! Pure: times in, requests and values out.

use crate::link::messages::{field_text, param_id};
use mavlink::dialects::ardupilotmega::{self as apm, MavMessage};

/// Vehicle seconds between two requests once the autopilot has answered.
pub const REFRESH: f64 = 1.0;
/// Vehicle seconds to wait for a first answer.
pub const ANSWER_WAIT: f64 = 3.0;
/// Vehicle seconds between requests to an autopilot that never answered.
pub const RETRY_ABSENT: f64 = 30.0;
/// Plausible ground pressures (Pa): anything else is not taken.
pub const GROUND_PA: std::ops::RangeInclusive<f64> = 10_000.0..=2_000_000.0;
/// Plausible specific gravities (ArduPilot's range of BARO_SPEC_GRAV).
pub const SPEC_GRAV: std::ops::RangeInclusive<f64> = 0.9..=1.1;

/// The autopilot's zero as the daemon uses it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Zero {
    /// Ground pressure of the depth sensor (hPa).
    pub surface_hpa: f64,
    /// BARO_SPEC_GRAV, when the autopilot has said it.
    pub spec_grav: Option<f64>,
}

/// Something that changes the daemon's depth, or is worth telling the operator.
#[derive(Debug, Clone, PartialEq)]
pub enum ZeroEvent {
    /// The ground pressure is known (`first`), or it moved (the autopilot re-zeroed).
    Ground { zero: Zero, first: bool },
    /// The autopilot's BARO_SPEC_GRAV is known, or changed.
    SpecGrav { zero: Option<Zero>, spec_grav: f64 },
    /// No answer within [`ANSWER_WAIT`]: the daemon calibrates on its own.
    Absent,
}

#[derive(Debug, Clone)]
pub struct AutopilotZero {
    /// `BAROn_GND_PRESS` of the depth source's barometer.
    ground_name: String,
    target: (u8, u8),
    ground_pa: Option<f64>,
    spec_grav: Option<f64>,
    /// Asked at least once; vehicle time of the first poll with a clock; next request due.
    asked: bool,
    first_t: Option<f64>,
    next: Option<f64>,
    absent_said: bool,
}

impl AutopilotZero {
    /// For the barometer `instance` (1-based, as ArduPilot names them) of the autopilot
    /// `target` (sysid, compid).
    pub fn new(instance: u8, target: (u8, u8)) -> Self {
        Self {
            ground_name: format!("BARO{instance}_GND_PRESS"),
            target,
            ground_pa: None,
            spec_grav: None,
            asked: false,
            first_t: None,
            next: None,
            absent_said: false,
        }
    }

    /// The name of the ground-pressure parameter asked for.
    pub fn ground_name(&self) -> &str {
        &self.ground_name
    }

    /// The autopilot has not answered in time (it may still: it is asked now and then).
    pub fn is_absent(&self) -> bool {
        self.absent_said && self.ground_pa.is_none()
    }

    /// Waiting for a first answer: a calibration of the daemon's own would be replaced.
    pub fn is_pending(&self) -> bool {
        self.ground_pa.is_none() && !self.absent_said
    }

    /// The zero once the autopilot has told its ground pressure.
    pub fn zero(&self) -> Option<Zero> {
        self.ground_pa.map(|pa| Zero {
            surface_hpa: pa / 100.0,
            spec_grav: self.spec_grav,
        })
    }

    /// The requests due at vehicle time `t` (`None` while the vehicle clock is not known
    /// yet: only the first request goes out), pushed to `out`; and [`ZeroEvent::Absent`]
    /// once, when the autopilot has not answered within [`ANSWER_WAIT`] of the first tick.
    pub fn poll(&mut self, t: Option<f64>, out: &mut Vec<MavMessage>) -> Option<ZeroEvent> {
        let Some(now) = t else {
            if !self.asked {
                self.asked = true;
                self.requests(out);
            }
            return None;
        };
        let since = *self.first_t.get_or_insert(now);
        let mut event = None;
        if self.ground_pa.is_none() && !self.absent_said && now - since >= ANSWER_WAIT {
            self.absent_said = true;
            self.next = Some(now + RETRY_ABSENT);
            event = Some(ZeroEvent::Absent);
        }
        let next = *self
            .next
            .get_or_insert(if self.asked { now + REFRESH } else { now });
        if now >= next {
            let period = if self.absent_said && self.ground_pa.is_none() {
                RETRY_ABSENT
            } else {
                REFRESH
            };
            self.asked = true;
            self.next = Some(now + period);
            self.requests(out);
        }
        event
    }

    /// The specific gravity first: ArduSub answers in order, so the first zero is complete.
    fn requests(&self, out: &mut Vec<MavMessage>) {
        for name in ["BARO_SPEC_GRAV", self.ground_name.as_str()] {
            if let Ok(id) = param_id(name) {
                out.push(MavMessage::PARAM_REQUEST_READ(
                    apm::PARAM_REQUEST_READ_DATA {
                        param_index: -1,
                        target_system: self.target.0,
                        target_component: self.target.1,
                        param_id: id,
                    },
                ));
            }
        }
    }

    /// A PARAM_VALUE from the autopilot: what changed, when it is one of ours and changed
    /// anything. Implausible or non-finite values are not taken.
    pub fn on_param_value(&mut self, p: &apm::PARAM_VALUE_DATA) -> Option<ZeroEvent> {
        let name = field_text(&p.param_id);
        let v = f64::from(p.param_value);
        if name == self.ground_name {
            if !GROUND_PA.contains(&v) || self.ground_pa == Some(v) {
                return None;
            }
            let first = self.ground_pa.is_none();
            self.ground_pa = Some(v);
            self.zero().map(|zero| ZeroEvent::Ground { zero, first })
        } else if name == "BARO_SPEC_GRAV" {
            if !SPEC_GRAV.contains(&v) || self.spec_grav == Some(v) {
                return None;
            }
            self.spec_grav = Some(v);
            Some(ZeroEvent::SpecGrav {
                zero: self.zero(),
                spec_grav: v,
            })
        } else {
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::ardupilotmega::MavParamType;

    fn value(name: &str, v: f32) -> apm::PARAM_VALUE_DATA {
        apm::PARAM_VALUE_DATA {
            param_value: v,
            param_count: 1391,
            param_index: u16::MAX,
            param_id: param_id(name).unwrap(),
            param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
        }
    }

    fn names(msgs: &[MavMessage]) -> Vec<String> {
        msgs.iter()
            .filter_map(|m| match m {
                MavMessage::PARAM_REQUEST_READ(r) => {
                    assert_eq!((r.target_system, r.target_component), (1, 1));
                    Some(field_text(&r.param_id).into_owned())
                }
                _ => None,
            })
            .collect()
    }

    #[test]
    fn asks_at_once_then_every_refresh_of_vehicle_time() {
        let mut z = AutopilotZero::new(2, (1, 1));
        let mut out = Vec::new();
        assert_eq!(z.poll(None, &mut out), None);
        assert_eq!(names(&out), ["BARO_SPEC_GRAV", "BARO2_GND_PRESS"]);
        out.clear();
        z.poll(None, &mut out);
        assert!(out.is_empty(), "once until the clock is known");
        z.on_param_value(&value("BARO2_GND_PRESS", 102_465.84));
        // The vehicle has been up for a while: that is no reason to ask again at once.
        z.poll(Some(500.0), &mut out);
        z.poll(Some(500.5), &mut out);
        assert!(out.is_empty(), "not yet");
        z.poll(Some(501.0), &mut out);
        assert_eq!(out.len(), 2, "{REFRESH} s later");
    }

    #[test]
    fn takes_the_ground_pressure_and_the_specific_gravity_and_follows_a_re_zero() {
        let mut z = AutopilotZero::new(2, (1, 1));
        z.poll(None, &mut Vec::new());
        let Some(ZeroEvent::SpecGrav {
            zero: None,
            spec_grav,
        }) = z.on_param_value(&value("BARO_SPEC_GRAV", 1.024))
        else {
            panic!("no specific gravity");
        };
        assert!((spec_grav - 1.024).abs() < 1e-6);
        let Some(ZeroEvent::Ground { zero, first }) =
            z.on_param_value(&value("BARO2_GND_PRESS", 102_465.84))
        else {
            panic!("no zero");
        };
        assert!(first && (zero.surface_hpa - 1024.6584).abs() < 1e-3);
        assert!((zero.spec_grav.unwrap() - 1.024).abs() < 1e-6);
        // The same value again is no news; another barometer's is not ours.
        assert_eq!(
            z.on_param_value(&value("BARO2_GND_PRESS", 102_465.84)),
            None
        );
        assert_eq!(z.on_param_value(&value("BARO_SPEC_GRAV", 1.024)), None);
        assert_eq!(z.on_param_value(&value("BARO1_GND_PRESS", 99_000.0)), None);
        // A re-zero moves it.
        let Some(ZeroEvent::Ground { zero, first }) =
            z.on_param_value(&value("BARO2_GND_PRESS", 102_400.0))
        else {
            panic!("no change");
        };
        assert!(!first && (zero.surface_hpa - 1024.0).abs() < 1e-3);
    }

    #[test]
    fn implausible_values_are_not_taken() {
        let mut z = AutopilotZero::new(2, (1, 1));
        for bad in [f32::NAN, f32::INFINITY, 0.0, -5.0, 1.0e9] {
            assert_eq!(z.on_param_value(&value("BARO2_GND_PRESS", bad)), None);
            assert_eq!(z.on_param_value(&value("BARO_SPEC_GRAV", bad)), None);
        }
        assert_eq!(z.on_param_value(&value("BARO_SPEC_GRAV", 2.0)), None);
        assert_eq!(z.zero(), None);
    }

    #[test]
    fn an_autopilot_without_the_parameters_is_reported_once_and_asked_rarely() {
        let mut z = AutopilotZero::new(1, (1, 1));
        let mut out = Vec::new();
        z.poll(Some(10.0), &mut out);
        assert_eq!(names(&out)[1], "BARO1_GND_PRESS");
        assert_eq!(z.poll(Some(11.0), &mut out), None);
        assert_eq!(z.poll(Some(13.0), &mut out), Some(ZeroEvent::Absent));
        out.clear();
        for t in 14..40 {
            assert_eq!(z.poll(Some(f64::from(t)), &mut out), None);
        }
        assert!(out.is_empty(), "asked again too soon");
        z.poll(Some(43.0), &mut out);
        assert_eq!(out.len(), 2, "asked again after {RETRY_ABSENT} s");
        // A late answer is still taken.
        assert!(matches!(
            z.on_param_value(&value("BARO1_GND_PRESS", 101_325.0)),
            Some(ZeroEvent::Ground { first: true, .. })
        ));
    }
}
