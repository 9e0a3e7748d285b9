//! What the daemon tells people: one CSV row per control tick for the local log, and the
//! NAMED_VALUE_FLOAT reports for the ground station (`DH_ZD` reference, `DH_ZERR` = x1 =
//! z − z_d, `DH_DS` stern command in degrees, `DH_THD` pitch command in degrees, `DH_STATE`).
//! Pure formatting: no files, no sockets.

use super::supervisor::State;
use crate::control::Fault;
use crate::control::altitude::AltitudeGoal;
use crate::link::messages::named_value_float;
use mavlink::dialects::ardupilotmega::MavMessage;
use std::fmt::Write as _;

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

/// The altitude hold's goal as the CSV writes it: its name and depth.
fn altitude_fields(g: Option<AltitudeGoal>) -> (&'static str, f64) {
    match g {
        None => ("", f64::NAN),
        Some(AltitudeGoal::Track { depth }) => ("track", depth),
        Some(AltitudeGoal::PullUp { depth }) => ("pull_up", depth),
        Some(AltitudeGoal::Lost) => ("lost", f64::NAN),
    }
}

/// The CSV header matching [`csv_row`].
pub const CSV_HEADER: &str = "seq,t,wall,state,z,z_dot,pitch_deg,q_dps,u,w,z_d,z_d_dot,x1,x2_deg,x3_dps,theta_cmd_deg,stern_deg,rudder_deg,thrust_n,pwm_s,pwm_r,pwm_t,fault,frozen,glitches,z_noise,roll_deg,p_dps,r_dps,yaw_deg,ident,seafloor_m,alt_goal,alt_goal_m,d_hat,theta_dev";

/// One CSV line (with newline) for a tick, appended to `out`.
pub fn csv_row(r: &TickRow, out: &mut String) {
    let d = f64::to_degrees;
    let (goal, goal_m) = altitude_fields(r.altitude);
    let _ = writeln!(
        out,
        "{},{:.3},{:.4},{},{:.4},{:.4},{:.3},{:.3},{:.3},{:.4},{:.4},{:.4},{:.4},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{},{},{},{},{},{},{:.4},{:.3},{:.3},{:.3},{:.3},{},{:.3},{},{:.3},{:.5},{:.4}",
        r.seq,
        r.t,
        r.wall,
        r.state.name(),
        r.z,
        r.z_dot,
        d(r.pitch),
        d(r.q),
        r.u,
        r.w,
        r.z_d,
        r.z_d_dot,
        r.x1,
        d(r.x2),
        d(r.x3),
        d(r.theta_cmd),
        d(r.stern),
        d(r.rudder),
        r.thrust,
        r.pwm[0],
        r.pwm[1],
        r.pwm[2],
        r.fault.map_or("", fault_code),
        u8::from(r.adaptation_frozen),
        r.glitches,
        r.z_noise,
        d(r.roll),
        d(r.p),
        d(r.r),
        d(r.yaw),
        r.ident,
        r.seafloor,
        goal,
        goal_m,
        r.d_hat,
        r.theta_dev,
    );
}

/// A short, comma-free name of a fault for the CSV.
pub fn fault_code(f: Fault) -> &'static str {
    match f {
        Fault::NonFiniteTime => "non_finite_time",
        Fault::NonFiniteMeasurement(_) => "non_finite_measurement",
        Fault::NonFiniteReference(_) => "non_finite_reference",
        Fault::TooSlow { .. } => "too_slow",
        Fault::AttitudeSingular { .. } => "attitude_singular",
        Fault::NoFinAuthority { .. } => "no_fin_authority",
        Fault::NotEngaged => "not_engaged",
        Fault::NoState => "no_state",
    }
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
mod tests {
    use super::*;
    use crate::link::messages::field_text;

    fn row() -> TickRow {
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
    fn csv_row_has_a_field_per_header_column() {
        let mut s = String::new();
        csv_row(&row(), &mut s);
        assert!(s.ends_with('\n'));
        let fields: Vec<&str> = s.trim_end().split(',').collect();
        assert_eq!(fields.len(), CSV_HEADER.split(',').count());
        assert_eq!(fields[3], "ENGAGED");
        assert_eq!(fields[22], "too_slow");
        assert_eq!(fields[19], "1347");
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
