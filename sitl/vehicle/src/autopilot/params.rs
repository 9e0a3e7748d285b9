//! The SITL vehicle's parameter table: the ArduPilot parameters the simulated ArduSub serves
//! (SERVOn_*, RC_OVERRIDE_TIME, MAV_GCS_SYSID, BARO_*), and the `SIM_*` parameters of the
//! simulated hardware (which output drives which surface, fin and propeller scaling, buoyancy,
//! current, baro noise, speed-up) and of fault injection (telemetry stall, depth glitch, stuck
//! fin, packet loss, latency, bad or lost rangefinder readings). Owns the table and the resolved indices the vehicle reads each
//! step; knows nothing of MAVLink or sockets.
//!
//! Rules (AP_Param style, as the daemon's table): a row's `index` is its position and its
//! MAVLink `param_index`; rows are only appended. The 16 SERVOn groups come first (five rows
//! each, n = 1..16), then the rest. Ranges are enforced (a refused PARAM_SET echoes the old
//! value), which is stricter than ArduPilot, whose `@Range` is advisory.

use depthhold::params::{ParamDef, ParamKind, ParamStore, ParamTable};

/// Outputs (SERVOn) and RC inputs the vehicle has.
pub const CHANNELS: usize = 16;

/// Rows per SERVOn group: FUNCTION, MIN, MAX, TRIM, REVERSED.
const SERVO_ROWS: usize = 5;

macro_rules! servo_names {
    ($($n:literal)*) => {
        [$([
            concat!("SERVO", $n, "_FUNCTION"),
            concat!("SERVO", $n, "_MIN"),
            concat!("SERVO", $n, "_MAX"),
            concat!("SERVO", $n, "_TRIM"),
            concat!("SERVO", $n, "_REVERSED"),
        ]),*]
    };
}

const SERVO_NAMES: [[&str; SERVO_ROWS]; CHANNELS] =
    servo_names!(1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16);

const fn row(
    index: usize,
    name: &'static str,
    kind: ParamKind,
    (default, min, max): (f32, f32, f32),
    units: &'static str,
    description: &'static str,
) -> ParamDef {
    ParamDef {
        name,
        index: index as u16,
        kind,
        default,
        min,
        max,
        units,
        description,
        read_only: false,
    }
}

const fn read_only(mut d: ParamDef) -> ParamDef {
    d.read_only = true;
    d
}

/// SERVOn_FUNCTION defaults: outputs 1..8 are the thrusters (Motor1..8 = 33..40, as ArduSub's
/// vectored frame), 9..16 are free (0 = Disabled), ready for DO_SET_SERVO.
const fn servo_function_default(n: usize) -> f32 {
    if n < 8 { (33 + n) as f32 } else { 0.0 }
}

const fn servo_group(n: usize) -> [ParamDef; SERVO_ROWS] {
    let base = n * SERVO_ROWS;
    let names = SERVO_NAMES[n];
    [
        row(
            base,
            names[0],
            ParamKind::Int,
            (servo_function_default(n), -1.0, 255.0),
            "",
            "output function: 0 Disabled, 1 RCPassThru, 33..40 Motor1..8, 51..66 RCIN1..16",
        ),
        row(
            base + 1,
            names[1],
            ParamKind::Int,
            (1100.0, 500.0, 2200.0),
            "us",
            "minimum PWM (raw DO_SET_SERVO writes are not clamped to it, as ArduPilot)",
        ),
        row(
            base + 2,
            names[2],
            ParamKind::Int,
            (1900.0, 800.0, 2200.0),
            "us",
            "maximum PWM",
        ),
        row(
            base + 3,
            names[3],
            ParamKind::Int,
            (1500.0, 800.0, 2200.0),
            "us",
            "trim PWM; what outputs of functions the SITL does not simulate show",
        ),
        row(
            base + 4,
            names[4],
            ParamKind::Int,
            (0.0, 0.0, 1.0),
            "",
            "1 = reversed (affects computed outputs only, never raw PWM)",
        ),
    ]
}

/// Index of the first row after the SERVOn groups.
const REST: usize = CHANNELS * SERVO_ROWS;

/// The rows after the SERVOn groups, in index order.
#[rustfmt::skip]
const OTHER_DEFS: [ParamDef; 36] = [
    row(REST, "RC_OVERRIDE_TIME", ParamKind::Float, (3.0, -1.0, 120.0), "s", "RC overrides lapse this long after their last refresh; 0 disables them, -1 never lapses"),
    row(REST + 1, "MAV_GCS_SYSID", ParamKind::Int, (255.0, 1.0, 255.0), "", "the ground station's system id: RC_CHANNELS_OVERRIDE is accepted only from it"),
    row(REST + 2, "BARO_SPEC_GRAV", ParamKind::Float, (1.0, 0.9, 1.1), "", "water specific gravity: depth = (ground - p) / (9800 Pa/m * this) (VFR_HUD.alt)"),
    read_only(row(REST + 3, "BARO1_GND_PRESS", ParamKind::Float, (101_325.0, 0.0, 1.0e7), "Pa", "ground pressure of the hull air barometer (set by calibration)")),
    read_only(row(REST + 4, "BARO2_GND_PRESS", ParamKind::Float, (101_325.0, 0.0, 1.0e7), "Pa", "ground pressure of the water-pressure sensor (set at boot and by PREFLIGHT_CALIBRATION)")),
    row(REST + 5, "SIM_FIN_S_CH", ParamKind::Int, (9.0, 0.0, 16.0), "", "output (SERVOn) that drives the stern plane; 0 = not connected"),
    row(REST + 6, "SIM_FIN_R_CH", ParamKind::Int, (10.0, 0.0, 16.0), "", "output that drives the rudder; 0 = not connected"),
    row(REST + 7, "SIM_PROP_CH", ParamKind::Int, (11.0, 0.0, 16.0), "", "output that drives the propeller; 0 = not connected"),
    row(REST + 8, "SIM_FIN_MAX", ParamKind::Float, (15.0, 1.0, 90.0), "deg", "fin travel: PWM 1100..1900 is -max..+max (PWM > 1500: stern plane nose down)"),
    row(REST + 9, "SIM_PROP_MAX", ParamKind::Float, (12.0, 0.0, 1000.0), "N", "propeller thrust at PWM 1900 (linear, 1500 none, below 1500 astern)"),
    row(REST + 10, "SIM_BUOYANCY", ParamKind::Float, (0.0, -1000.0, 1000.0), "N", "buoyancy added to the hull's (positive floats it)"),
    row(REST + 11, "SIM_BARO_RND", ParamKind::Float, (0.02, 0.0, 10.0), "m", "standard deviation of the water-pressure sensor's noise, as metres of water"),
    row(REST + 12, "SIM_CURRENT_N", ParamKind::Float, (0.0, -10.0, 10.0), "m/s", "water current, north component"),
    row(REST + 13, "SIM_CURRENT_E", ParamKind::Float, (0.0, -10.0, 10.0), "m/s", "water current, east component"),
    row(REST + 14, "SIM_CURRENT_D", ParamKind::Float, (0.0, -10.0, 10.0), "m/s", "water current, down component"),
    row(REST + 15, "SIM_TLM_STALL", ParamKind::Float, (0.0, 0.0, 3600.0), "s", "fault: silence every telemetry stream for this long from now; returns to 0 when over"),
    row(REST + 16, "SIM_DEPTH_GLITCH", ParamKind::Float, (0.0, -1000.0, 1000.0), "m", "fault: one water-pressure sample this many metres deeper; returns to 0 once sent"),
    row(REST + 17, "SIM_FIN_STUCK", ParamKind::Int, (0.0, 0.0, 2.0), "", "fault: 1 freezes the stern plane where it is, 2 jams it at SIM_FIN_JAM_DEG"),
    row(REST + 18, "SIM_PKT_LOSS", ParamKind::Float, (0.0, 0.0, 100.0), "%", "fault: share of outgoing packets dropped (seeded)"),
    row(REST + 19, "SIM_LATENCY_MS", ParamKind::Float, (0.0, 0.0, 10_000.0), "ms", "fault: delay of every outgoing vehicle message, in simulated time"),
    row(REST + 20, "SIM_SPEEDUP", ParamKind::Float, (1.0, 0.01, 1000.0), "", "simulated time per wall-clock time (serve only)"),
    read_only(row(REST + 21, "SYSID_THISMAV", ParamKind::Int, (1.0, 1.0, 255.0), "", "this vehicle's system id")),
    row(REST + 22, "SIM_DVL_ENABLE", ParamKind::Int, (1.0, 0.0, 1.0), "", "1 = DVL fitted: LOCAL_POSITION_NED is sent"),
    row(REST + 23, "SIM_WATER_TEMP", ParamKind::Float, (15.0, -2.0, 40.0), "degC", "water temperature the water-pressure sensor reports"),
    row(REST + 24, "SIM_GLITCH_S", ParamKind::Float, (0.0, 0.0, 60.0), "s", "fault: SIM_DEPTH_GLITCH lasts this long (every sample); 0 = one sample"),
    row(REST + 25, "SIM_BARO_FAULT", ParamKind::Int, (0.0, 0.0, 3.0), "", "fault of the water-pressure sensor (SCALED_PRESSURE2): 1 frozen at its last value, 2 NaN, 3 absent; returns to 0 after SIM_BARO_FAULT_S"),
    row(REST + 26, "SIM_BARO_FAULT_S", ParamKind::Float, (0.0, 0.0, 3600.0), "s", "length of SIM_BARO_FAULT from when it is set; 0 = until cleared"),
    row(REST + 27, "SIM_ATT_FREEZE", ParamKind::Float, (0.0, 0.0, 3600.0), "s", "fault: ATTITUDE repeats its last values (its time still running) for this long from now; returns to 0 when over"),
    row(REST + 28, "SIM_PKT_LOSS_IN", ParamKind::Float, (0.0, 0.0, 100.0), "%", "fault: share of incoming messages dropped (seeded)"),
    row(REST + 29, "SIM_PKT_DUP", ParamKind::Float, (0.0, 0.0, 100.0), "%", "fault: share of outgoing datagrams sent twice (seeded)"),
    row(REST + 30, "SIM_PKT_REORDER", ParamKind::Float, (0.0, 0.0, 100.0), "%", "fault: share of outgoing datagrams held back and sent after the client's next one (seeded)"),
    row(REST + 31, "SIM_LATENCY_JIT", ParamKind::Float, (0.0, 0.0, 10_000.0), "ms", "fault: uniform jitter (+/-) on SIM_LATENCY_MS, order kept (seeded)"),
    row(REST + 32, "SIM_REBOOT", ParamKind::Float, (0.0, 0.0, 60.0), "s", "fault: the autopilot reboots now (a watchdog reset), silent this long while it boots, then disarmed with its clock from 0; returns to 0"),
    row(REST + 33, "SIM_FIN_JAM_DEG", ParamKind::Float, (5.0, -90.0, 90.0), "deg", "where SIM_FIN_STUCK 2 jams the stern plane (the plant's sign: + is where PWM > 1500 moves it)"),
    row(REST + 34, "SIM_RNG_BAD", ParamKind::Float, (0.0, -100.0, 100.0), "m", "fault: metres added to every rangefinder reading while nonzero (DISTANCE_SENSOR, rng_1)"),
    row(REST + 35, "SIM_RNG_FAIL", ParamKind::Int, (0.0, 0.0, 1.0), "", "fault: 1 = the rangefinder returns nothing (no DISTANCE_SENSOR, rng_1 -1)"),
];

const DEF_COUNT: usize = REST + OTHER_DEFS.len();

const fn build_defs() -> [ParamDef; DEF_COUNT] {
    let mut out = [OTHER_DEFS[0]; DEF_COUNT];
    let mut n = 0;
    while n < CHANNELS {
        let group = servo_group(n);
        let mut k = 0;
        while k < SERVO_ROWS {
            out[n * SERVO_ROWS + k] = group[k];
            k += 1;
        }
        n += 1;
    }
    let mut i = 0;
    while i < OTHER_DEFS.len() {
        out[REST + i] = OTHER_DEFS[i];
        i += 1;
    }
    out
}

const DEFS_ARRAY: [ParamDef; DEF_COUNT] = build_defs();

/// Every parameter of the SITL vehicle, in stable index order.
pub const SITL_DEFS: &[ParamDef] = &DEFS_ARRAY;

/// Cross-parameter rule: two surfaces never share one output.
fn sitl_check(s: &ParamStore) -> Result<(), String> {
    let channels = [
        ("SIM_FIN_S_CH", s.get("SIM_FIN_S_CH")),
        ("SIM_FIN_R_CH", s.get("SIM_FIN_R_CH")),
        ("SIM_PROP_CH", s.get("SIM_PROP_CH")),
    ];
    for (i, (a, ca)) in channels.iter().enumerate() {
        for (b, cb) in &channels[i + 1..] {
            if *ca != 0.0 && ca == cb {
                return Err(format!("{a} and {b} both name output {ca}"));
            }
        }
    }
    Ok(())
}

/// The SITL vehicle's table.
pub const SITL: ParamTable = ParamTable {
    defs: SITL_DEFS,
    check: sitl_check,
};

/// A store of the SITL table at its defaults.
pub fn sitl_store() -> ParamStore {
    ParamStore::new(SITL)
}

/// Positions of the parameters the vehicle reads every step, resolved once (a lookup by name
/// walks the table).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Indices {
    pub servo_function: [usize; CHANNELS],
    pub servo_trim: [usize; CHANNELS],
    pub rc_override_time: usize,
    pub gcs_sysid: usize,
    pub spec_grav: usize,
    pub baro1_ground: usize,
    pub baro2_ground: usize,
    pub fin_s_ch: usize,
    pub fin_r_ch: usize,
    pub prop_ch: usize,
    pub fin_max: usize,
    pub prop_max: usize,
    pub buoyancy: usize,
    pub baro_rnd: usize,
    pub current: [usize; 3],
    pub tlm_stall: usize,
    pub depth_glitch: usize,
    pub fin_stuck: usize,
    pub pkt_loss: usize,
    pub latency_ms: usize,
    pub speedup: usize,
    pub dvl_enable: usize,
    pub water_temp: usize,
    pub glitch_s: usize,
    pub baro_fault: usize,
    pub baro_fault_s: usize,
    pub att_freeze: usize,
    pub pkt_loss_in: usize,
    pub pkt_dup: usize,
    pub pkt_reorder: usize,
    pub latency_jit: usize,
    pub reboot: usize,
    pub fin_stuck_deg: usize,
    pub rng_bad: usize,
    pub rng_fail: usize,
}

impl Indices {
    pub const fn new() -> Self {
        let mut servo_function = [0; CHANNELS];
        let mut servo_trim = [0; CHANNELS];
        let mut n = 0;
        while n < CHANNELS {
            servo_function[n] = n * SERVO_ROWS;
            servo_trim[n] = n * SERVO_ROWS + 3;
            n += 1;
        }
        Self {
            servo_function,
            servo_trim,
            rc_override_time: REST,
            gcs_sysid: REST + 1,
            spec_grav: REST + 2,
            baro1_ground: REST + 3,
            baro2_ground: REST + 4,
            fin_s_ch: REST + 5,
            fin_r_ch: REST + 6,
            prop_ch: REST + 7,
            fin_max: REST + 8,
            prop_max: REST + 9,
            buoyancy: REST + 10,
            baro_rnd: REST + 11,
            current: [REST + 12, REST + 13, REST + 14],
            tlm_stall: REST + 15,
            depth_glitch: REST + 16,
            fin_stuck: REST + 17,
            pkt_loss: REST + 18,
            latency_ms: REST + 19,
            speedup: REST + 20,
            dvl_enable: REST + 22,
            water_temp: REST + 23,
            glitch_s: REST + 24,
            baro_fault: REST + 25,
            baro_fault_s: REST + 26,
            att_freeze: REST + 27,
            pkt_loss_in: REST + 28,
            pkt_dup: REST + 29,
            pkt_reorder: REST + 30,
            latency_jit: REST + 31,
            reboot: REST + 32,
            fin_stuck_deg: REST + 33,
            rng_bad: REST + 34,
            rng_fail: REST + 35,
        }
    }
}

impl Default for Indices {
    fn default() -> Self {
        Self::new()
    }
}

/// The parameters' indices (a constant: the table never moves).
pub const IDX: Indices = Indices::new();

/// Value of parameter `index` of `store` (a position from [`IDX`], always present).
pub fn value(store: &ParamStore, index: usize) -> f32 {
    store.values()[index]
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashSet;

    #[test]
    fn names_unique_short_and_indices_are_positions() {
        let mut seen = HashSet::new();
        for (pos, d) in SITL_DEFS.iter().enumerate() {
            assert!(d.name.len() <= 16 && d.name.is_ascii(), "{}", d.name);
            assert!(seen.insert(d.name), "{} twice", d.name);
            assert_eq!(usize::from(d.index), pos, "{}", d.name);
            assert!(ParamStore::validate(d, d.default).is_ok(), "{}", d.name);
        }
        assert!(sitl_check(&sitl_store()).is_ok());
    }

    #[test]
    fn resolved_indices_name_the_right_rows() {
        let s = sitl_store();
        let by_name = |n: &str| s.index_of(n).unwrap();
        for n in 0..CHANNELS {
            assert_eq!(
                IDX.servo_function[n],
                by_name(&format!("SERVO{}_FUNCTION", n + 1))
            );
            assert_eq!(IDX.servo_trim[n], by_name(&format!("SERVO{}_TRIM", n + 1)));
        }
        let pairs = [
            (IDX.rc_override_time, "RC_OVERRIDE_TIME"),
            (IDX.gcs_sysid, "MAV_GCS_SYSID"),
            (IDX.spec_grav, "BARO_SPEC_GRAV"),
            (IDX.baro1_ground, "BARO1_GND_PRESS"),
            (IDX.baro2_ground, "BARO2_GND_PRESS"),
            (IDX.fin_s_ch, "SIM_FIN_S_CH"),
            (IDX.fin_r_ch, "SIM_FIN_R_CH"),
            (IDX.prop_ch, "SIM_PROP_CH"),
            (IDX.fin_max, "SIM_FIN_MAX"),
            (IDX.prop_max, "SIM_PROP_MAX"),
            (IDX.buoyancy, "SIM_BUOYANCY"),
            (IDX.baro_rnd, "SIM_BARO_RND"),
            (IDX.current[0], "SIM_CURRENT_N"),
            (IDX.current[1], "SIM_CURRENT_E"),
            (IDX.current[2], "SIM_CURRENT_D"),
            (IDX.tlm_stall, "SIM_TLM_STALL"),
            (IDX.depth_glitch, "SIM_DEPTH_GLITCH"),
            (IDX.fin_stuck, "SIM_FIN_STUCK"),
            (IDX.pkt_loss, "SIM_PKT_LOSS"),
            (IDX.latency_ms, "SIM_LATENCY_MS"),
            (IDX.speedup, "SIM_SPEEDUP"),
            (IDX.dvl_enable, "SIM_DVL_ENABLE"),
            (IDX.water_temp, "SIM_WATER_TEMP"),
            (IDX.glitch_s, "SIM_GLITCH_S"),
            (IDX.baro_fault, "SIM_BARO_FAULT"),
            (IDX.baro_fault_s, "SIM_BARO_FAULT_S"),
            (IDX.att_freeze, "SIM_ATT_FREEZE"),
            (IDX.pkt_loss_in, "SIM_PKT_LOSS_IN"),
            (IDX.pkt_dup, "SIM_PKT_DUP"),
            (IDX.pkt_reorder, "SIM_PKT_REORDER"),
            (IDX.latency_jit, "SIM_LATENCY_JIT"),
            (IDX.reboot, "SIM_REBOOT"),
            (IDX.fin_stuck_deg, "SIM_FIN_JAM_DEG"),
            (IDX.rng_bad, "SIM_RNG_BAD"),
            (IDX.rng_fail, "SIM_RNG_FAIL"),
        ];
        for (i, name) in pairs {
            assert_eq!(i, by_name(name), "{name}");
        }
    }

    #[test]
    fn defaults_are_ardusub_and_the_task_map() {
        let s = sitl_store();
        for n in 1..=8 {
            assert_eq!(s.get(&format!("SERVO{n}_FUNCTION")), (32 + n) as f32);
        }
        for n in 9..=16 {
            assert_eq!(s.get(&format!("SERVO{n}_FUNCTION")), 0.0);
        }
        assert_eq!(s.get("SIM_FIN_S_CH"), 9.0);
        assert_eq!(s.get("SIM_FIN_R_CH"), 10.0);
        assert_eq!(s.get("SIM_PROP_CH"), 11.0);
        assert_eq!(s.get("SIM_PROP_MAX"), 12.0);
        assert_eq!(s.get("SIM_FIN_MAX"), 15.0);
        assert_eq!(s.get("RC_OVERRIDE_TIME"), 3.0);
        assert_eq!(s.get("MAV_GCS_SYSID"), 255.0);
    }

    #[test]
    fn two_surfaces_on_one_output_are_refused() {
        let mut s = sitl_store();
        let e = s.set("SIM_FIN_R_CH", 9.0).unwrap_err();
        assert!(e.to_string().contains("SIM_FIN_S_CH"), "{e}");
        assert_eq!(s.get("SIM_FIN_R_CH"), 10.0);
        // Two disconnected surfaces are fine.
        s.set("SIM_FIN_R_CH", 0.0).unwrap();
        s.set("SIM_PROP_CH", 0.0).unwrap();
    }
}
