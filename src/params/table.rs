//! The daemon's parameter table: every `DH_*` parameter, in stable index order.
//!
//! Rules of this table (AP_Param style): a row's `index` is its position and its MAVLink
//! `param_index`; rows are appended only; a retired row keeps its place (renamed `DH_RSVD_n`,
//! read-only) rather than being removed, so every index keeps its meaning. Defaults are the
//! `realistic` preset (REMUS 100, ±15° fins): `params/remus100.parm` holds the same values.
//! Sign conventions (docs/architecture.md): δs > 0 pitches the nose down, so `DH_FS` is negative on REMUS.

use super::{ParamDef, ParamKind, ParamStore, ParamTable};

const fn f(
    index: u16,
    name: &'static str,
    default: f32,
    min: f32,
    max: f32,
    units: &'static str,
    description: &'static str,
) -> ParamDef {
    ParamDef {
        name,
        index,
        kind: ParamKind::Float,
        default,
        min,
        max,
        units,
        description,
        read_only: false,
    }
}

const fn i(
    index: u16,
    name: &'static str,
    default: i32,
    min: i32,
    max: i32,
    units: &'static str,
    description: &'static str,
) -> ParamDef {
    ParamDef {
        name,
        index,
        kind: ParamKind::Int,
        default: default as f32,
        min: min as f32,
        max: max as f32,
        units,
        description,
        read_only: false,
    }
}

const fn ro(mut d: ParamDef) -> ParamDef {
    d.read_only = true;
    d
}

/// The table and its keys from one list: each row `kind NAME = (index, default, min, max,
/// units, description)` (kind `f` float, `i` integer, `ri` a read-only integer) becomes a row of
/// [`DAEMON_DEFS`] and a constant [`key`]`::NAME`, so code names a parameter by a key that
/// exists only if the row does (a typo does not compile) and reads it by index.
macro_rules! daemon_table {
    ($($kind:ident $name:ident = ($index:literal, $($arg:expr),* $(,)?)),* $(,)?) => {
        /// Every `DH_*` parameter, in index order.
        pub const DAEMON_DEFS: &[ParamDef] = &[$($kind($index, stringify!($name), $($arg),*)),*];

        /// A key per parameter of [`DAEMON_DEFS`], named as the parameter.
        pub mod key {
            use crate::params::Key;
            $(
                #[doc = concat!("`", stringify!($name), "`, index ", stringify!($index), ".")]
                pub const $name: Key = Key::new($index, stringify!($name));
            )*
        }
    };
}

const fn ri(
    index: u16,
    name: &'static str,
    default: i32,
    min: i32,
    max: i32,
    units: &'static str,
    description: &'static str,
) -> ParamDef {
    ro(i(index, name, default, min, max, units, description))
}

/// Bit `n` of `DH_PHI_MASK` switches term `n` of the regressor Φ of (36), in the paper's order:
/// u̇, ẇ, uq, vp, vr, w, w|w|, wq, q, q|q|, rp, sin θ, cos θ cos φ.
pub const PHI_TERMS: [&str; 13] = [
    "udot",
    "wdot",
    "uq",
    "vp",
    "vr",
    "w",
    "wabsw",
    "wq",
    "q",
    "qabsq",
    "rp",
    "sin_theta",
    "cos_theta_cos_phi",
];

/// The terms the daemon can feed from ArduSub telemetry without a DVL or accelerometer
/// differencing: uq (u = DH_U0 or DVL), w (kinematic estimate), w|w|, wq, q, q|q|, rp,
/// sin θ, cos θ cos φ. u̇, ẇ (differentiated, too noisy) and vp, vr (need sway v) are off.
pub const PHI_MASK_DAEMON: i32 = 0b1_1111_1110_0100;

#[rustfmt::skip]
daemon_table! {
    // --- the depth law (control core) ---
    f DH_K1 = (0, 0.4, 0.001, 20.0, "1/s", "backstepping gain k1 (depth error)"),
    f DH_K2 = (1, 3.0, 0.001, 100.0, "1/s", "backstepping gain k2 (pitch error)"),
    f DH_K3 = (2, 15.0, 0.001, 1.0e6, "N m s/rad", "backstepping gain k3 (pitch-rate error; scales with m_q)"),
    f DH_CQ = (3, 0.5, 0.0, 1.0e6, "N m", "robust gain c_q, bound of the unstructured uncertainty"),
    f DH_BL_EPS = (4, 0.1, 0.0, 10.0, "rad/s", "boundary layer of sat(x3/eps); 0 = the paper's sgn"),
    f DH_SIGMA = (5, 0.1, 0.0, 100.0, "1/s", "sigma-modification of the adaptation (30)"),
    f DH_GAMMA = (6, 1.0, 0.0, 1.0e6, "", "adaptation gain Gamma (scalar; scales with m_q); 0 = no adaptation"),
    f DH_MQ = (7, 8.33, 0.001, 1.0e6, "kg m^2", "pitch inertia m_q incl. added mass (REMUS: Iyy - Mqdot)"),
    f DH_FS = (8, -6.15, -1.0e6, 1.0e6, "kg/rad", "signed fin moment coefficient F_s (REMUS: M_uuds)"),
    f DH_U0 = (9, 1.54, 0.2, 10.0, "m/s", "nominal forward speed u0"),
    f DH_PITCH_MAX = (10, 30.0, 1.0, 90.0, "deg", "pitch-command limit; sin of it clips beta of (14)"),
    f DH_FIN_MAX = (11, 15.0, 1.0, 60.0, "deg", "stern-plane and rudder limit"),
    i DH_LAW = (12, 0, 0, 2, "", "0 backstepping (sin), 1 linearised backstepping (44)-(46), 2 cascaded PID"),
    f DH_DEPTH = (13, 5.0, 0.0, 6000.0, "m", "depth set-point, positive down"),
    f DH_DZ_MAX = (14, 0.5, 0.01, 10.0, "m/s", "ceiling of the reference's dive/climb rate: the rate in force is at most 0.97 of what DH_U0 sin(DH_PITCH_MAX) leaves beside the heave-bias bound (Lemma 1), so a slower vehicle dives slower"),
    f DH_X1_BOUND = (15, 0.1, 0.0, 100.0, "m", "L of the bounded cross term L tanh(x1/L); 0 = unbounded"),
    f DH_DZ_ACC = (16, 0.1, 0.001, 10.0, "m/s^2", "max vertical acceleration of the reference"),
    f DH_DZ_JERK = (17, 0.1, 0.001, 100.0, "m/s^3", "max vertical jerk of the reference"),
    i DH_PHI_MASK = (18, PHI_MASK_DAEMON, 0, 8191, "bits", "regressor terms of (36) in use, bit n = term n"),
    f DH_TH_RADIUS = (19, 500.0, 0.0, 1.0e8, "", "projection: |Theta_hat - Theta0| <= radius; 0 = no bound"),
    f DH_TH0_UDOT = (20, -0.30, -1.0e7, 1.0e7, "kg m", "prior Theta0 for udot (also sigma-mod centre)"),
    f DH_TH0_WDOT = (21, -0.97, -1.0e7, 1.0e7, "kg m", "prior Theta0 for wdot"),
    f DH_TH0_UQ = (22, -1.0, -1.0e7, 1.0e7, "kg m/rad", "prior Theta0 for u q"),
    f DH_TH0_VP = (23, -0.97, -1.0e7, 1.0e7, "kg m/rad", "prior Theta0 for v p"),
    f DH_TH0_VR = (24, 0.30, -1.0e7, 1.0e7, "kg m", "prior Theta0 for v r"),
    f DH_TH0_W = (25, 18.48, -1.0e7, 1.0e7, "kg m/s", "prior Theta0 for w"),
    f DH_TH0_WABSW = (26, 1.59, -1.0e7, 1.0e7, "kg", "prior Theta0 for w|w|"),
    f DH_TH0_WQ = (27, -0.30, -1.0e7, 1.0e7, "kg m", "prior Theta0 for w q"),
    f DH_TH0_Q = (28, 0.0, -1.0e7, 1.0e7, "kg m^2/s", "prior Theta0 for q"),
    f DH_TH0_QABSQ = (29, -94.0, -1.0e7, 1.0e7, "kg m^2", "prior Theta0 for q|q|"),
    f DH_TH0_RP = (30, 4.07, -1.0e7, 1.0e7, "kg m^2", "prior Theta0 for r p"),
    f DH_TH0_SINT = (31, -2.93, -1.0e7, 1.0e7, "N m", "prior Theta0 for sin(theta)"),
    f DH_TH0_CTCP = (32, 0.0, -1.0e7, 1.0e7, "N m", "prior Theta0 for cos(theta)cos(phi)"),
    // --- cascaded PID baseline (DH_LAW = 2), Fossen's depthHeadingAutopilot structure ---
    f DH_PID_KPZ = (33, 1.2, 0.0, 10.0, "rad/m", "PID: depth error to pitch command gain"),
    f DH_PID_TIZ = (34, 50.0, 0.0, 10000.0, "s", "PID: depth integral time; 0 = no integral"),
    f DH_PID_KPT = (35, 10.0, 0.0, 100.0, "", "PID: pitch error to stern plane gain"),
    f DH_PID_KDT = (36, 5.0, 0.0, 100.0, "s", "PID: pitch-rate damping gain"),
    f DH_PID_KIT = (37, 0.3, 0.0, 100.0, "1/s", "PID: pitch integral gain"),
    f DH_PID_KW = (38, 5.0, 0.0, 100.0, "s/m", "PID: heave-velocity feedback gain"),
    // --- surge and heading loops (Sec. 4.1) ---
    f DH_MU = (39, 31.41, 0.001, 1.0e6, "kg", "surge inertia m - Xudot"),
    f DH_XUU = (40, -1.62, -1.0e4, 0.0, "kg/m", "axial drag X_u|u| of the surge model"),
    f DH_KU = (41, 0.5, 0.0, 100.0, "1/s", "surge gain k_u of (39)"),
    f DH_THR_MAX = (42, 12.0, 0.0, 1000.0, "N", "propeller thrust limit"),
    f DH_BR = (43, -0.738, -1.0e4, 1.0e4, "1/(m^2 rad)", "yaw model N_uudr/(Izz - Nrdot): rdot = f_r + b_r u0^2 dr"),
    f DH_NRR = (44, -11.28, -1.0e5, 0.0, "1/rad", "yaw damping N_r|r|/(Izz - Nrdot) of f_r"),
    f DH_KR = (45, 4.0, 0.0, 100.0, "1/s", "yaw-rate gain k_r of (41) at DH_KR_SPD; at DH_U0 it is DH_KR (DH_U0/DH_KR_SPD)"),
    f DH_KPSI = (46, 0.5, 0.0, 100.0, "1/s", "heading gain: yaw-rate command = k_psi * heading error"),
    f DH_HDG = (47, -1.0, -1.0, 360.0, "deg", "heading set-point; -1 = hold the heading at engagement"),
    f DH_YAWR_MAX = (48, 10.0, 0.1, 90.0, "deg/s", "yaw-rate command limit of the heading loop"),
    // --- trajectory parameters of the reference generator ---
    i DH_TRAJ = (49, 0, 0, 1, "", "0 hold DH_DEPTH, 1 sine DH_DEPTH + DH_TRAJ_AMP sin(DH_TRAJ_OMG t)"),
    f DH_TRAJ_AMP = (50, 2.0, 0.0, 1000.0, "m", "sine trajectory amplitude"),
    f DH_TRAJ_OMG = (51, 0.1, 0.0, 10.0, "rad/s", "sine trajectory angular frequency"),
    // --- the daemon: engagement, failsafes, telemetry, outputs ---
    i DH_ENABLE = (52, 0, 0, 1, "", "1 = hold depth while the vehicle is armed"),
    i DH_RATE_HZ = (53, 50, 5, 400, "Hz", "control rate, in vehicle time"),
    f DH_FS_TIMEOUT = (54, 0.5, 0.02, 10.0, "s", "telemetry older than this puts the fins neutral"),
    f DH_DEPTH_MAX = (55, 50.0, 0.5, 6000.0, "m", "deeper than this latches FAILSAFE and surfaces"),
    f DH_FS_PITCH = (56, 60.0, 5.0, 90.0, "deg", "|pitch| beyond this latches FAILSAFE and surfaces"),
    i DH_DEPTH_SRC = (57, 0, 0, 4, "", "0 SCALED_PRESSURE2, 1 SCALED_PRESSURE, 2 SCALED_PRESSURE3, 3 GLOBAL_POSITION_INT, 4 VFR_HUD"),
    f DH_SURF_PRESS = (58, 0.0, 0.0, 2000.0, "hPa", "surface pressure; 0 = the autopilot's (DH_BARO_AP), else calibrate while disarmed"),
    f DH_SPEC_GRAV = (59, 1.0307, 0.9, 1.1, "", "water specific gravity, BARO_SPEC_GRAV convention (dp / 9800 Pa/m)"),
    i DH_OUT_MODE = (60, 0, 0, 2, "", "0 MAV_CMD_DO_SET_SERVO, 1 RC_CHANNELS_OVERRIDE (GCS sysid only), 2 one message per tick to depthhold-watchdog.lua"),
    i DH_SRV_S_CH = (61, 9, 0, 16, "", "stern-plane output channel (SERVOn); 0 = not driven"),
    i DH_SRV_R_CH = (62, 10, 0, 16, "", "rudder output channel; 0 = not driven"),
    i DH_SRV_T_CH = (63, 11, 0, 16, "", "propeller output channel; 0 = not driven"),
    i DH_SRV_S_TRIM = (64, 1500, 800, 2200, "us", "stern-plane PWM at zero deflection"),
    i DH_SRV_R_TRIM = (65, 1500, 800, 2200, "us", "rudder PWM at zero deflection"),
    f DH_SRV_S_SCALE = (66, 1527.9, 1.0, 10000.0, "us/rad", "stern-plane PWM per radian"),
    f DH_SRV_R_SCALE = (67, 1527.9, 1.0, 10000.0, "us/rad", "rudder PWM per radian"),
    i DH_SRV_S_REV = (68, 0, 0, 1, "", "1 = reverse the stern-plane output"),
    i DH_SRV_R_REV = (69, 0, 0, 1, "", "1 = reverse the rudder output"),
    i DH_PROP_PWM0 = (70, 1500, 800, 2200, "us", "propeller PWM at zero thrust"),
    f DH_PROP_US_N = (71, 33.333, -1000.0, 1000.0, "us/N", "propeller PWM per newton of thrust"),
    f DH_NV_RATE = (72, 10.0, 0.0, 50.0, "Hz", "rate of the NAMED_VALUE_FLOAT reports; 0 = off"),
    ri DH_STATE = (73, 0, 0, 2, "", "engagement state: 0 IDLE, 1 ENGAGED, 2 FAILSAFE"),
    // --- rate limits of the PID baseline ---
    f DH_PID_TRATE = (74, 10.0, 0.1, 180.0, "deg/s", "PID: rate limit of the pitch command"),
    f DH_PID_SSLEW = (75, 0.0, 0.0, 1000.0, "deg/s", "PID: stern-plane slew limit; 0 = none"),
    // --- the estimator ---
    f DH_EST_ZNOISE = (76, 0.02, 0.0001, 10.0, "m", "standard deviation of one depth sample"),
    f DH_EST_ACC = (77, 0.3, 0.001, 100.0, "m/s^2", "unmodelled vertical acceleration of the depth filter"),
    f DH_EST_GATE = (78, 6.0, 1.0, 1000.0, "sigma", "depth samples beyond this innovation (and 0.25 m) are glitches"),
    // --- the daemon: recovery, surfacing, output pacing, logging ---
    f DH_FS_RECOVER = (79, 1.0, 0.0, 60.0, "s", "fresh, finite telemetry needed to leave a telemetry FAILSAFE"),
    f DH_SURF_PITCH = (80, 15.0, 0.0, 45.0, "deg", "nose-up pitch held while surfacing in a latched FAILSAFE"),
    f DH_SURF_THR = (81, 5.0, 0.0, 1000.0, "N", "propeller thrust while surfacing in a latched FAILSAFE"),
    f DH_SURF_KP = (82, 1.0, 0.0, 100.0, "rad/rad", "surfacing: stern plane per radian of pitch error"),
    f DH_SURF_KD = (83, 0.5, 0.0, 100.0, "s", "surfacing: stern plane per rad/s of pitch rate"),
    f DH_SRV_KEEP_HZ = (84, 1.0, 0.1, 50.0, "Hz", "resend rate of an unchanged servo command (wall clock)"),
    i DH_LOG_TLOG = (85, 0, 0, 1, "", "1 = also log everything received to a .tlog under --log"),
    f DH_SPD_GATE = (86, 0.8, 0.0, 1.0, "", "speed below this fraction of DH_U0 (the faster of the DVL's over ground and the surge model's through the water) holds the reference level within 1 m of where it closed, the adaptation frozen, until 5 % of DH_U0 faster; 0 = off"),
    // --- the estimator (continued) ---
    f DH_EST_VNOISE = (87, 0.02, 0.0, 10.0, "m/s", "noise of the measured vertical velocity fused into depth; 0 = not fused"),
    // --- the heave-bias estimate of step 1 (beyond the paper) ---
    f DH_GAMMA_Z = (88, 0.4, 0.0, 100.0, "1/s^2", "heave-bias gain gamma_z of d_hat' = gamma_z sigma(x1) in step 1; 0 = the paper's step 1"),
    f DH_DBIAS_MAX = (89, 0.25, 0.0, 2.0, "m/s", "ceiling of |d_hat|: the bound in force is at most half of DH_U0 sin(DH_PITCH_MAX)"),
    f DH_FIN_TAU = (90, 0.02, 0.0, 1.0, "s", "backstepping: low-pass time constant of the stern-plane command; 0 = off"),
    // --- the depth zero ---
    i DH_BARO_AP = (91, 1, 0, 1, "", "1 = depth zero and water density from the autopilot's BAROn_GND_PRESS and BARO_SPEC_GRAV"),
    f DH_EST_DELAY = (92, 0.06, 0.0, 1.0, "s", "age of a depth sample when it is stamped; the estimate is predicted over it"),
    // --- who may change the hold (ArduPilot's MAV_GCS_SYSID, SYSID_ENFORCE) ---
    i DH_GCS_SYSID = (93, 255, 1, 255, "", "the ground station's system id: with DH_SYSID_ENFORCE, only it and the vehicle may change the hold"),
    i DH_SYSID_ENFORCE = (94, 1, 0, 1, "", "1 = PARAM_SET, SET_POSITION_TARGET_* and commands only from DH_GCS_SYSID or the vehicle"),
    i DH_SIGN_TLM = (95, 0, 0, 1, "", "with a signing key: 1 = also use the autopilot's unsigned telemetry (changes must be signed always)"),
    // --- what the autopilot sends on the daemon's link ---
    i DH_TLM_TRIM = (96, -1, -1, 1, "", "1 = stop, on this link, the autopilot's messages the daemon does not read (only on a link of its own: others behind a router lose them too); -1 = on for a serial link (a port of its own), off for a network link"),
    // --- failsafes, continued ---
    f DH_FS_FROZEN = (97, 1.0, 0.0, 60.0, "s", "depth or attitude repeating the very same value this long is stale (a hung sensor); 0 = off"),
    f DH_EST_JUMP = (98, 1.5, 0.02, 60.0, "s", "depth samples beyond the gate for this long are a real jump, not a glitch (meanwhile the depth is stale)"),
    f DH_FS_TRACK = (99, 2.0, 0.0, 100.0, "m", "engaged with the depth this far off its reference for DH_FS_TRACK_S latches FAILSAFE (surfacing); 0 = off"),
    f DH_FS_TRACK_S = (100, 3.0, 0.1, 600.0, "s", "how long the depth may be off its reference by DH_FS_TRACK"),
    f DH_FS_FIN_S = (101, 2.0, 0.0, 60.0, "s", "the stern plane at its limit this long with the pitch turning against it and over half of its moment missing on the law's pitch model latches FAILSAFE (jammed or disconnected: fins neutral, propeller stopped, rise on buoyancy); a plane that gives its moment, too weak for the trim, is no jam; 0 = off"),
    f DH_LAG_S = (102, 0.0, -1.0, 1.0, "s", "the loop's delay from a telemetry sample to the fins acting on it: the laws run on the state and reference predicted that far ahead, over the commands still in flight; 0 = none, -1 = measured with TIMESYNC (no other negative value)"),
    // --- identification manoeuvre (`depthhold identify` fits its log) ---
    i DH_IDENT = (103, 0, 0, 1, "", "1 = fly the identification manoeuvre now (engaged, below DH_IDENT_MINZ): stern-plane, rudder and thrust relays, then back to the hold; the daemon sets it back to 0 when done or aborted"),
    f DH_IDENT_DS = (104, 10.0, 1.0, 30.0, "deg", "identification: stern plane and rudder deflection about trim"),
    f DH_IDENT_PITCH = (105, 8.0, 1.0, 30.0, "deg", "identification: the stern relay switches at this pitch either way (aborts 10 deg past it)"),
    f DH_IDENT_R = (106, 3.0, 0.1, 30.0, "deg/s", "identification: the rudder relay switches at this yaw rate either way"),
    f DH_IDENT_BAND = (107, 3.0, 0.5, 100.0, "m", "identification: aborted when the depth leaves this band around its start"),
    f DH_IDENT_S = (108, 60.0, 5.0, 600.0, "s", "identification: length of each phase (pitch, yaw, surge)"),
    f DH_IDENT_MINZ = (109, 2.0, 0.0, 1000.0, "m", "identification: refused shallower than this, or less than DH_IDENT_BAND deep"),
    // --- altitude hold (bottom following) ---
    i DH_MODE = (110, 0, 0, 1, "", "0 = hold depth (DH_DEPTH, DH_TRAJ); 1 = hold DH_ALT above the seafloor, from a downward DISTANCE_SENSOR (no range for DH_FS_TIMEOUT: FAILSAFE)"),
    f DH_ALT = (111, 5.0, 0.5, 500.0, "m", "altitude hold: height above the seafloor (DH_MODE 1)"),
    f DH_ALT_MIN = (112, 1.5, 0.0, 100.0, "m", "altitude hold: below this altitude (two readings) the reference pulls up to it, over any other target; in depth hold too with DH_ALT_FLOOR 1; 0 = off"),
    f DH_ALT_TAU = (113, 1.0, 0.0, 30.0, "s", "altitude hold: time constant of the seafloor estimate's low-pass"),
    f DH_ALT_GATE = (114, 1.0, 0.05, 100.0, "m", "altitude hold: a reading putting the seafloor deeper than its estimate by more than this is an outlier until it persists DH_ALT_CONFIRM"),
    f DH_ALT_CONFIRM = (115, 3.0, 0.0, 60.0, "s", "altitude hold: how long a deeper seafloor must persist to be believed (a run of long readings shorter than this is ignored)"),
    // --- the surge loop, continued ---
    f DH_KU_I = (116, 0.0, 0.0, 10.0, "1/s^2", "surge integral gain k_i (learns only within 10 % of DH_U0 and while the thrust is not at a limit; at most half the thrust); 0 = the paper's (39)"),
    f DH_GZ_SPD = (117, 1.54, 0.0, 10.0, "m/s", "the speed DH_GAMMA_Z was tuned at: below it the heave-bias gain is DH_GAMMA_Z (DH_U0/DH_GZ_SPD)^2, so the depth loop keeps its damping as it slows with the speed; 0 = DH_GAMMA_Z at every speed"),
    f DH_GAMMA_U = (118, 0.0, 0.0, 100.0, "1/s^2", "dive-speed gain gamma_u of u_hat' = -gamma_u sigma(x1) sin(theta) in step 1: the speed the pitch dives at (angle of attack, speed over ground), as a factor 0.5-1.5 of DH_U0; 0 = DH_U0"),
    i DH_SPD_AUTO = (119, 0, 0, 1, "", "1 = when the stern plane trims beyond 80 % of its travel at the speed flown, raise the speed (at most DH_U_MAX) until it trims at 60 %; the operator is told either way"),
    f DH_U_MAX = (120, 2.0, 0.2, 10.0, "m/s", "the fastest DH_SPD_AUTO may fly"),
    f DH_KR_SPD = (121, 1.54, 0.0, 10.0, "m/s", "the speed DH_KR was tuned at: the yaw-rate gain goes with the speed, DH_KR (DH_U0/DH_KR_SPD), as the hull's sway-yaw dynamics do; 0 = DH_KR at every speed"),
    i DH_ALT_FLOOR = (122, 0, 0, 1, "", "depth hold (DH_MODE 0) with a downward rangefinder: 1 = the reference goes no deeper than DH_ALT_MIN over the seafloor it sees (said once when it cuts the depth asked); 0 = ranges unused in depth hold (an autopilot may stream a rangefinder that sees no seafloor: ArduSub's SITL does)"),
    // --- step 1's dive speed, continued ---
    f DH_KALPHA = (123, 0.0, 0.0, 10.0, "m^2/s^2", "k_a u^2, the angle of attack's share k_a of the dive speed times the speed squared: step 1 models the depth rate the pitch makes as (1 - DH_KALPHA/u^2) u sin(theta), u the water speed (DH_UW_DIVE) or DH_U0 (K, not k_a: REMUS 100's z_g W / (M_uw - M_uuds Z_uw / Z_uuds) = 0.14); 0 = no share"),
    i DH_UW_DIVE = (124, 0, 0, 1, "", "1 = step 1 dives at the surge model's speed through the water (DH_MU, DH_XUU: the propeller's thrust against the drag, started from the DVL's speed), within 0.5-1.5 DH_U0; 0 = at DH_U0"),
    f DH_DIVE_FIT = (125, 20.0, 0.0, 600.0, "s", "window (time constant) of step 1's dive speed fitted to the measured depth rate against sin(theta) while the reference moves, with the speed of DH_U0, DH_KALPHA and DH_UW_DIVE as its prior (the prior while the pitch hardly moves; a hold fades back to it), within 0.5-1.5 DH_U0; 0 = no fit"),
}

/// Cross-parameter rules of the daemon table.
fn daemon_check(s: &ParamStore) -> Result<(), String> {
    let kr_spd = s.get(key::DH_KR_SPD);
    if kr_spd != 0.0 && kr_spd < 0.2 {
        return Err(format!(
            "DH_KR_SPD ({kr_spd} m/s) must be 0 (DH_KR at every speed) or a speed of at least 0.2 m/s: the yaw-rate gain goes as DH_U0/DH_KR_SPD"
        ));
    }
    let lag = s.get(key::DH_LAG_S);
    if lag < 0.0 && lag != -1.0 {
        return Err(format!(
            "DH_LAG_S ({lag} s) must be -1 (measured with TIMESYNC) or a delay of 0 to 1 s"
        ));
    }
    let (alt, alt_min) = (s.get(key::DH_ALT), s.get(key::DH_ALT_MIN));
    if alt_min >= alt {
        return Err(format!(
            "DH_ALT_MIN ({alt_min} m) must stay below DH_ALT ({alt} m): the floor would pull up from the altitude held"
        ));
    }
    let (depth, max) = (s.get(key::DH_DEPTH), s.get(key::DH_DEPTH_MAX));
    if depth > max {
        return Err(format!(
            "DH_DEPTH ({depth} m) is deeper than DH_DEPTH_MAX ({max} m)"
        ));
    }
    Ok(())
}

pub const DAEMON: ParamTable = ParamTable {
    defs: DAEMON_DEFS,
    check: daemon_check,
};

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Key;
    use std::collections::HashSet;

    #[test]
    fn names_unique_ascii_at_most_16_with_prefix() {
        let mut seen = HashSet::new();
        for d in DAEMON_DEFS {
            assert!(
                d.name.len() <= 16 && d.name.is_ascii(),
                "{} too long or not ASCII",
                d.name
            );
            assert!(d.name.starts_with("DH_"), "{} lacks the DH_ prefix", d.name);
            assert!(seen.insert(d.name), "{} appears twice", d.name);
        }
    }

    #[test]
    fn a_yaw_rate_tuning_speed_near_zero_is_refused_with_the_reason() {
        let mut s = ParamStore::daemon();
        let err = s.set("DH_KR_SPD", 0.01).unwrap_err().to_string();
        assert!(err.contains("DH_KR_SPD") && err.contains("0.2"), "{err}");
        assert_eq!(s.get(key::DH_KR_SPD), 1.54);
        s.set("DH_KR_SPD", 0.0).unwrap();
        s.set("DH_KR_SPD", 0.2).unwrap();
    }

    #[test]
    fn a_floor_at_or_above_the_altitude_held_is_refused_and_the_store_kept() {
        let mut s = ParamStore::daemon();
        let err = s.set("DH_ALT_MIN", 5.0).unwrap_err().to_string();
        assert!(
            err.contains("DH_ALT_MIN") && err.contains("DH_ALT"),
            "{err}"
        );
        assert_eq!(s.get(key::DH_ALT_MIN), 1.5);
        s.set("DH_ALT", 8.0).unwrap();
        s.set("DH_ALT_MIN", 5.0).unwrap();
        assert!(s.set("DH_ALT", 4.0).is_err());
        assert_eq!(s.get(key::DH_ALT), 8.0);
    }

    #[test]
    fn indices_are_positions_and_defaults_in_range() {
        for (pos, d) in DAEMON_DEFS.iter().enumerate() {
            assert_eq!(
                d.index as usize, pos,
                "{} has index {} at position {pos}",
                d.name, d.index
            );
            assert!(
                ParamStore::validate(d, d.default).is_ok(),
                "{} default out of range",
                d.name
            );
            assert!(d.min <= d.max, "{}", d.name);
        }
        assert!(
            (DAEMON.check)(&ParamStore::daemon()).is_ok(),
            "defaults break a cross rule"
        );
    }

    /// The realistic preset is the daemon's default: loading `params/remus100.parm` over the
    /// defaults changes nothing, and every value it names is a default.
    #[test]
    fn the_realistic_preset_file_equals_the_defaults() {
        let text = include_str!("../../params/remus100.parm");
        let path = std::path::Path::new("params/remus100.parm");
        let assignments = super::super::file::parse(text).expect("parses");
        assert!(assignments.len() >= 20, "the preset names the tuned values");
        let defaults = ParamStore::daemon();
        for a in &assignments {
            let def = defaults.def_by_name(&a.name).expect("a known parameter");
            assert_eq!(
                a.value.to_bits(),
                def.default.to_bits(),
                "params/remus100.parm:{}: {} = {} but the default is {}",
                a.line,
                a.name,
                a.value,
                def.default
            );
        }
        let mut loaded = ParamStore::daemon();
        super::super::file::load_str(path, text, &mut loaded).expect("loads");
        assert_eq!(loaded.values(), defaults.values());
    }

    /// The paper preset loads and holds the paper's gains (Li & Lee 2005 Sec. 4).
    #[test]
    fn the_paper_preset_file_loads() {
        let text = include_str!("../../params/paper.parm");
        let mut s = ParamStore::daemon();
        super::super::file::load_str(std::path::Path::new("params/paper.parm"), text, &mut s)
            .expect("loads");
        let get = |n: Key| s.get(n);
        assert_eq!(
            (get(key::DH_K1), get(key::DH_K2), get(key::DH_K3)),
            (2.0, 8.0, 120.0)
        );
        assert_eq!(
            (get(key::DH_CQ), get(key::DH_SIGMA), get(key::DH_FIN_MAX)),
            (5.0, 3.0, 60.0)
        );
        assert_eq!((get(key::DH_MQ), get(key::DH_FS)), (8.33, -6.15));
    }

    /// The contract names keep their indices forever (other tools cache them).
    #[test]
    fn contract_indices_are_stable() {
        let pinned = [
            ("DH_K1", 0),
            ("DH_K2", 1),
            ("DH_K3", 2),
            ("DH_CQ", 3),
            ("DH_BL_EPS", 4),
            ("DH_SIGMA", 5),
            ("DH_GAMMA", 6),
            ("DH_MQ", 7),
            ("DH_FS", 8),
            ("DH_U0", 9),
            ("DH_PITCH_MAX", 10),
            ("DH_FIN_MAX", 11),
            ("DH_LAW", 12),
            ("DH_DEPTH", 13),
            ("DH_DZ_MAX", 14),
            ("DH_X1_BOUND", 15),
            ("DH_ENABLE", 52),
            ("DH_STATE", 73),
        ];
        let s = ParamStore::daemon();
        for (name, idx) in pinned {
            assert_eq!(s.index_of(name), Some(idx), "{name} moved");
        }
    }
}
