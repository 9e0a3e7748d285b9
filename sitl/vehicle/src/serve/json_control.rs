//! What `json-physics` tells and takes beside ArduPilot's protocol, sans I/O: the physics'
//! own truth (a CSV row for `--log`, a JSON object for the control channel) and the control
//! channel's requests (`--control ADDR`, one request per UDP datagram, one reply each):
//!
//! - `truth` → one JSON object: time, position, attitude, body speeds, fin angles, thrust and
//!   the pulses the autopilot last sent on the mapped outputs;
//! - `set NAME VALUE` → `ok NAME VALUE`, or `error: …` naming the rule (a SIM_ parameter:
//!   buoyancy, current, a stuck stern plane …; validated as on `serve`);
//! - `get NAME` → `NAME VALUE`, or `error: …`.
//!
//! Tests flying a real ArduSub read the truth here instead of trusting the autopilot's
//! estimate, and change the world (a buoyancy step) without touching the autopilot.

use super::json::JsonBackend;
use std::fmt::Write;

/// The CSV header of [`Truth::csv_row`].
pub const TRUTH_CSV_HEADER: &str = "t,north,east,depth,roll_deg,pitch_deg,yaw_deg,u,v,w,q_dps,stern_deg,rudder_deg,thrust_n,pwm_s,pwm_r,pwm_t";

/// Physics seconds between two rows of the truth log.
pub const TRUTH_LOG_PERIOD: f64 = 0.02;

/// The physics' state at one instant, in the units a person reads.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Truth {
    /// Physics time (s): the `timestamp` ArduPilot was sent.
    pub t: f64,
    pub north: f64,
    pub east: f64,
    pub depth: f64,
    pub roll_deg: f64,
    pub pitch_deg: f64,
    pub yaw_deg: f64,
    /// Body speeds over ground (m/s).
    pub u: f64,
    pub v: f64,
    pub w: f64,
    pub q_dps: f64,
    /// Actual surface positions (deg) and thrust (N).
    pub stern_deg: f64,
    pub rudder_deg: f64,
    pub thrust_n: f64,
    /// Pulses (µs) last received on the stern, rudder and propeller outputs; 0 = none.
    pub pwm: [u16; 3],
}

impl Truth {
    pub fn of(backend: &JsonBackend) -> Self {
        let world = backend.world();
        let s = world.state();
        let e = s.euler();
        let v = s.velocity_body();
        Self {
            t: world.time(),
            north: s.position_ned.x,
            east: s.position_ned.y,
            depth: s.depth(),
            roll_deg: e.roll.to_degrees(),
            pitch_deg: e.pitch.to_degrees(),
            yaw_deg: e.yaw.to_degrees(),
            u: v.x,
            v: v.y,
            w: v.z,
            q_dps: s.rates_body().y.to_degrees(),
            stern_deg: s.stern_rad.to_degrees(),
            rudder_deg: s.rudder_rad.to_degrees(),
            thrust_n: s.thrust_n,
            pwm: backend.surface_pulses(),
        }
    }

    /// One CSV line with its newline, appended to `out`.
    pub fn csv_row(&self, out: &mut String) {
        let _ = writeln!(
            out,
            "{:.4},{:.4},{:.4},{:.5},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.3},{},{},{}",
            self.t,
            self.north,
            self.east,
            self.depth,
            self.roll_deg,
            self.pitch_deg,
            self.yaw_deg,
            self.u,
            self.v,
            self.w,
            self.q_dps,
            self.stern_deg,
            self.rudder_deg,
            self.thrust_n,
            self.pwm[0],
            self.pwm[1],
            self.pwm[2],
        );
    }

    /// The control channel's answer to `truth`.
    pub fn json(&self) -> String {
        let finite = |v: f64| if v.is_finite() { v } else { 0.0 };
        format!(
            "{{\"t\":{},\"north\":{},\"east\":{},\"depth\":{},\"roll_deg\":{},\"pitch_deg\":{},\"yaw_deg\":{},\"u\":{},\"v\":{},\"w\":{},\"q_dps\":{},\"stern_deg\":{},\"rudder_deg\":{},\"thrust_n\":{},\"pwm\":[{},{},{}]}}",
            finite(self.t),
            finite(self.north),
            finite(self.east),
            finite(self.depth),
            finite(self.roll_deg),
            finite(self.pitch_deg),
            finite(self.yaw_deg),
            finite(self.u),
            finite(self.v),
            finite(self.w),
            finite(self.q_dps),
            finite(self.stern_deg),
            finite(self.rudder_deg),
            finite(self.thrust_n),
            self.pwm[0],
            self.pwm[1],
            self.pwm[2],
        )
    }
}

/// The reply to one control request (any text; bad requests get `error: …`).
pub fn handle_request(backend: &mut JsonBackend, request: &str) -> String {
    let words: Vec<&str> = request.split_whitespace().collect();
    match words.as_slice() {
        ["truth"] => Truth::of(backend).json(),
        ["get", name] => match backend.params().get_by_name(name) {
            Some(v) => format!("{name} {v}"),
            None => format!("error: no parameter {name}"),
        },
        ["set", name, value] => match value.parse::<f32>() {
            Ok(v) => match backend.set_param(name, v) {
                Ok(()) => format!("ok {name} {}", backend.params().get(*name)),
                Err(e) => format!("error: {e}"),
            },
            Err(_) => format!("error: {value:?} is not a number"),
        },
        _ => format!(
            "error: unknown request {:?} (truth | get NAME | set NAME VALUE)",
            request.trim()
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::autopilot::params::sitl_store;
    use crate::autopilot::world::WorldConfig;

    fn backend() -> JsonBackend {
        JsonBackend::new(WorldConfig::remus100().at_depth(3.0), sitl_store()).unwrap()
    }

    #[test]
    fn truth_is_json_and_a_csv_row_per_header_column() {
        let mut b = backend();
        let reply = handle_request(&mut b, "truth");
        let json: serde_json::Value = serde_json::from_str(&reply).unwrap();
        assert!(
            (json["depth"].as_f64().unwrap() - 3.0).abs() < 1e-9,
            "{reply}"
        );
        assert_eq!(json["pwm"], serde_json::json!([0, 0, 0]));
        let mut row = String::new();
        Truth::of(&b).csv_row(&mut row);
        assert_eq!(
            row.trim_end().split(',').count(),
            TRUTH_CSV_HEADER.split(',').count()
        );
    }

    #[test]
    fn set_and_get_change_the_world_and_refuse_with_the_rule() {
        let mut b = backend();
        assert_eq!(
            handle_request(&mut b, "set SIM_BUOYANCY 5"),
            "ok SIM_BUOYANCY 5"
        );
        assert_eq!(handle_request(&mut b, "get SIM_BUOYANCY"), "SIM_BUOYANCY 5");
        let refused = handle_request(&mut b, "set SIM_BUOYANCY 1e9");
        assert!(refused.starts_with("error: ") && refused.contains("SIM_BUOYANCY"));
        assert_eq!(handle_request(&mut b, "get SIM_BUOYANCY"), "SIM_BUOYANCY 5");
        assert!(handle_request(&mut b, "set SIM_BUOYANCY five").starts_with("error: "));
        assert!(handle_request(&mut b, "get NOPE").starts_with("error: "));
        assert!(handle_request(&mut b, "reboot now").starts_with("error: unknown"));
        assert!(handle_request(&mut b, "").starts_with("error: unknown"));
    }
}
