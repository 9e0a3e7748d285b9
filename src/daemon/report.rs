//! What the daemon tells people: one row per control tick for the local log (its CSV form is
//! `tick_csv`), and the NAMED_VALUE_FLOAT reports for the ground station (`DH_ZD` reference,
//! `DH_ZERR` = x1 = z − z_d, `DH_DS` stern command in degrees, `DH_THD` pitch command in
//! degrees, `DH_STATE`).
//! Pure formatting: no files, no sockets.

use super::supervisor::State;
use crate::control::Fault;
use crate::control::altitude::AltitudeGoal;
use crate::link::messages::named_value_float;
use mavlink::dialects::ardupilotmega::MavMessage;

/// One control tick, as logged.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickRow {
    /// Sequence number of the tick since start.
    pub seq: u64,
    /// Vehicle time (s).
    pub t: f64,
    /// Wall time since the daemon started (s).
    pub wall: f64,
    pub state: State,
    /// Estimated depth, rate (m, m/s), pitch (rad), pitch rate (rad/s), surge speed (m/s),
    /// heave speed (m/s); NaN when unknown.
    pub z: f64,
    pub z_dot: f64,
    pub pitch: f64,
    pub q: f64,
    pub u: f64,
    pub w: f64,
    /// Reference: the one the law aimed at, for t + DH_LAG_S (t itself without prediction).
    pub z_d: f64,
    pub z_d_dot: f64,
    /// Errors of (10).
    pub x1: f64,
    pub x2: f64,
    pub x3: f64,
    /// Pitch command (rad).
    pub theta_cmd: f64,
    /// Commands sent (rad, rad, N) — neutral in failsafe, NaN when nothing is commanded.
    pub stern: f64,
    pub rudder: f64,
    pub thrust: f64,
    /// PWM per role (0 when nothing is commanded).
    pub pwm: [u16; 3],
    pub fault: Option<Fault>,
    pub adaptation_frozen: bool,
    /// Depth samples rejected as glitches so far.
    pub glitches: u64,
    /// Standard deviation of one depth sample, as the depth filter measures it (m).
    pub z_noise: f64,
    /// Roll (rad), roll and yaw rates (rad/s), heading (rad): the rest of the attitude, for
    /// `depthhold identify`.
    pub roll: f64,
    pub p: f64,
    pub r: f64,
    pub yaw: f64,
    /// The identification manoeuvre's phase (1 pitch, 2 yaw, 3 surge; 0 none).
    pub ident: u8,
    /// The estimated seafloor depth (m; NaN: none) and the altitude hold's goal this tick.
    pub seafloor: f64,
    pub altitude: Option<AltitudeGoal>,
    /// The adaptation: the heave-bias estimate d̂ (m/s) and how far Θ̂ moved from its prior
    /// (|Θ̂ − Θ0| / |Θ0|).
    pub d_hat: f64,
    pub theta_dev: f64,
}

/// NAMED_VALUE_FLOATs in one report of a tick.
pub const NAMED_VALUES: usize = 5;

/// The NAMED_VALUE_FLOAT reports of one tick (`DH_STATE` only when no tick ran yet).
pub fn named_values(time_boot_ms: u32, state: State, row: Option<&TickRow>) -> Vec<MavMessage> {
    let mut values: Vec<(&str, f32)> = Vec::with_capacity(NAMED_VALUES);
    if let Some(r) = row {
        values.extend([
            ("DH_ZD", r.z_d as f32),
            ("DH_ZERR", r.x1 as f32),
            ("DH_DS", r.stern.to_degrees() as f32),
            ("DH_THD", r.theta_cmd.to_degrees() as f32),
        ]);
    }
    values.push(("DH_STATE", state.param_value()));
    values
        .into_iter()
        .filter_map(|(n, v)| named_value_float(time_boot_ms, n, v).ok())
        .collect()
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::link::messages::field_text;

    /// A tick with every field set (the CSV's tests use it too).
    pub(crate) fn row() -> TickRow {
        TickRow {
            seq: 7,
            t: 12.34,
            wall: 1.0,
            state: State::Engaged,
            z: 10.05,
            z_dot: 0.01,
            pitch: 0.02,
            q: 0.0,
            u: 1.54,
            w: 0.0,
            z_d: 10.0,
            z_d_dot: 0.0,
            x1: 0.05,
            x2: 0.0,
            x3: 0.0,
            theta_cmd: 0.01,
            stern: -0.1,
            rudder: 0.0,
            thrust: 3.8,
            pwm: [1347, 1500, 1627],
            fault: Some(Fault::TooSlow { u: 0.05 }),
            adaptation_frozen: false,
            glitches: 2,
            z_noise: 0.02,
            roll: 0.01,
            p: 0.0,
            r: -0.02,
            yaw: 1.0,
            ident: 2,
            seafloor: 20.0,
            altitude: Some(AltitudeGoal::Track { depth: 15.0 }),
            d_hat: -0.012,
            theta_dev: 0.25,
        }
    }

    #[test]
    fn named_values_in_degrees_with_the_state() {
        let m = named_values(1000, State::Engaged, Some(&row()));
        let got: Vec<(String, f32)> = m
            .iter()
            .map(|m| match m {
                MavMessage::NAMED_VALUE_FLOAT(n) => (field_text(&n.name).into_owned(), n.value),
                _ => panic!(),
            })
            .collect();
        assert_eq!(got.len(), 5);
        assert_eq!(got[0], ("DH_ZD".into(), 10.0));
        assert!((got[2].1 + 5.729_578).abs() < 1e-4, "{:?}", got[2]);
        assert_eq!(got[4], ("DH_STATE".into(), 1.0));
        assert_eq!(named_values(0, State::Idle, None).len(), 1);
    }
}
