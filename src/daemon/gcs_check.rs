//! RC_CHANNELS_OVERRIDE (DH_OUT_MODE 1) is accepted by ArduSub only from a GCS system id:
//! MAV_GCS_SYSID (SYSID_MYGCS before 4.7, default 255) or the range up to MAV_GCS_SYSID_HI
//! (docs/reference/ardusub-mavlink.md §0, §2.2). The daemon speaks with the autopilot's own system id, so it
//! reads those parameters from the autopilot (both spellings) and says plainly whether its
//! overrides will be obeyed. Pure: wall time in, requests and a verdict out.

use crate::link::messages::{field_text, param_id};
use mavlink::dialects::ardupilotmega::{self as apm, MavMessage};

/// The parameter names asked for, old and new spelling.
pub const NAMES: [&str; 3] = ["MAV_GCS_SYSID", "SYSID_MYGCS", "MAV_GCS_SYSID_HI"];
/// Wall seconds to collect answers before judging.
pub const WAIT: f64 = 2.0;

/// The outcome.
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict {
    /// Our sysid is inside the autopilot's GCS range.
    Accepted { lo: u8, hi: u8 },
    /// It is not: overrides will be dropped silently by the autopilot.
    Rejected { lo: u8, hi: u8 },
    /// The autopilot did not answer.
    Unknown,
}

impl Verdict {
    /// A sentence for the log and the ground station.
    pub fn text(&self, sysid: u8) -> String {
        match self {
            Self::Accepted { lo, hi } => format!(
                "RC_CHANNELS_OVERRIDE: sysid {sysid} is a GCS sysid ({lo}..{hi}): overrides accepted"
            ),
            Self::Rejected { lo, hi } => format!(
                "RC_CHANNELS_OVERRIDE ignored: sysid {sysid} is not a GCS sysid ({lo}..{hi}); set MAV_GCS_SYSID or use DH_OUT_MODE 0"
            ),
            Self::Unknown => format!(
                "RC_CHANNELS_OVERRIDE works only from a GCS sysid; could not read MAV_GCS_SYSID/SYSID_MYGCS, ours is {sysid}"
            ),
        }
    }
}

#[derive(Debug, Clone)]
pub struct GcsCheck {
    started: f64,
    lo: Option<f32>,
    hi: Option<f32>,
    done: bool,
}

impl GcsCheck {
    /// Start at wall time `wall`: the PARAM_REQUEST_READs to send to the autopilot.
    pub fn start(wall: f64, target: (u8, u8)) -> (Self, Vec<MavMessage>) {
        let reqs = NAMES
            .iter()
            .filter_map(|n| param_id(n).ok())
            .map(|id| {
                MavMessage::PARAM_REQUEST_READ(apm::PARAM_REQUEST_READ_DATA {
                    param_index: -1,
                    target_system: target.0,
                    target_component: target.1,
                    param_id: id,
                })
            })
            .collect();
        (
            Self {
                started: wall,
                lo: None,
                hi: None,
                done: false,
            },
            reqs,
        )
    }

    /// A PARAM_VALUE from the autopilot.
    pub fn on_param_value(&mut self, p: &apm::PARAM_VALUE_DATA) {
        match field_text(&p.param_id).as_ref() {
            "MAV_GCS_SYSID" | "SYSID_MYGCS" => self.lo = Some(p.param_value),
            "MAV_GCS_SYSID_HI" => self.hi = Some(p.param_value),
            _ => {}
        }
    }

    /// When the verdict is due (wall s); `None` once given.
    pub fn deadline(&self) -> Option<f64> {
        (!self.done).then_some(self.started + WAIT)
    }

    /// The verdict once [`WAIT`] has passed (once only).
    pub fn poll(&mut self, wall: f64, sysid: u8) -> Option<Verdict> {
        if self.done || wall - self.started < WAIT {
            return None;
        }
        self.done = true;
        let Some(lo) = self.lo else {
            return Some(Verdict::Unknown);
        };
        let to_id = |v: f32| v.round().clamp(0.0, 255.0) as u8;
        let lo = to_id(lo);
        let hi = self.hi.map(to_id).filter(|&h| h >= lo).unwrap_or(lo);
        Some(if (lo..=hi).contains(&sysid) {
            Verdict::Accepted { lo, hi }
        } else {
            Verdict::Rejected { lo, hi }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::ardupilotmega::MavParamType;

    fn value(name: &str, v: f32) -> apm::PARAM_VALUE_DATA {
        apm::PARAM_VALUE_DATA {
            param_value: v,
            param_count: 1,
            param_index: 0,
            param_id: param_id(name).unwrap(),
            param_type: MavParamType::MAV_PARAM_TYPE_INT32,
        }
    }

    #[test]
    fn asks_for_both_spellings_and_judges_the_range() {
        let (mut c, reqs) = GcsCheck::start(0.0, (1, 1));
        assert_eq!(reqs.len(), 3);
        c.on_param_value(&value("SYSID_MYGCS", 255.0));
        assert_eq!(c.poll(1.0, 1), None, "still waiting");
        assert_eq!(c.poll(2.5, 1), Some(Verdict::Rejected { lo: 255, hi: 255 }));
        assert_eq!(c.poll(3.0, 1), None, "once");

        let (mut c, _) = GcsCheck::start(0.0, (1, 1));
        c.on_param_value(&value("MAV_GCS_SYSID", 1.0));
        c.on_param_value(&value("MAV_GCS_SYSID_HI", 0.0)); // below lo: ignored
        assert_eq!(c.poll(2.0, 1), Some(Verdict::Accepted { lo: 1, hi: 1 }));

        let (mut c, _) = GcsCheck::start(0.0, (1, 1));
        c.on_param_value(&value("MAV_GCS_SYSID", 250.0));
        c.on_param_value(&value("MAV_GCS_SYSID_HI", 255.0));
        assert_eq!(
            c.poll(2.0, 252),
            Some(Verdict::Accepted { lo: 250, hi: 255 })
        );

        let (mut c, _) = GcsCheck::start(0.0, (1, 1));
        let v = c.poll(2.0, 1).unwrap();
        assert_eq!(v, Verdict::Unknown);
        assert!(v.text(1).contains("GCS sysid"));
    }
}
