//! The values of the parameter store the core keeps itself (re-read at every accepted change).

use crate::daemon::telemetry::DepthSource;
use crate::params::ParamStore;
use crate::params::key;

/// The values a parameter change can move that the core keeps itself.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Settings {
    pub(super) enabled: bool,
    pub(super) rate_hz: f64,
    pub(super) fs_timeout: f64,
    /// DH_FS_FROZEN (s; 0 = off).
    pub(super) fs_frozen: f64,
    pub(super) depth_src: DepthSource,
    pub(super) nv_period: Option<f64>,
    /// DH_BARO_AP: the depth zero comes from the autopilot.
    pub(super) baro_ap: bool,
    /// DH_SYSID_ENFORCE and DH_GCS_SYSID.
    pub(super) sysid_enforce: bool,
    pub(super) gcs_sysid: u8,
    /// DH_SIGN_TLM: with a key, the autopilot's unsigned telemetry is used too.
    pub(super) sign_tlm: bool,
    /// DH_TLM_TRIM: stop what the daemon does not read (`None`: −1, on exactly on a serial
    /// line, `Core::trim_on`).
    pub(super) tlm_trim: Option<bool>,
    /// DH_LAG_S −1: the loop delay is measured (TIMESYNC).
    pub(super) lag_measured: bool,
    /// DISTANCE_SENSOR asked for: altitude hold (DH_MODE 1) or depth hold's floor over the
    /// seafloor (DH_ALT_FLOOR 1).
    pub(super) ranges: bool,
}

impl Settings {
    pub(super) fn from_params(p: &ParamStore) -> Self {
        let nv = f64::from(p.get(key::DH_NV_RATE));
        Self {
            enabled: p.get_int(key::DH_ENABLE) == 1,
            rate_hz: f64::from(p.get(key::DH_RATE_HZ)),
            fs_timeout: f64::from(p.get(key::DH_FS_TIMEOUT)),
            fs_frozen: f64::from(p.get(key::DH_FS_FROZEN)),
            depth_src: DepthSource::from_param(p.get_int(key::DH_DEPTH_SRC)),
            nv_period: (nv > 0.0).then(|| 1.0 / nv),
            baro_ap: p.get_int(key::DH_BARO_AP) == 1,
            sysid_enforce: p.get_int(key::DH_SYSID_ENFORCE) == 1,
            gcs_sysid: u8::try_from(p.get_int(key::DH_GCS_SYSID)).unwrap_or(255),
            sign_tlm: p.get_int(key::DH_SIGN_TLM) == 1,
            tlm_trim: match p.get_int(key::DH_TLM_TRIM) {
                1 => Some(true),
                0 => Some(false),
                _ => None,
            },
            lag_measured: p.get(key::DH_LAG_S) < 0.0,
            ranges: p.get_int(key::DH_MODE) == 1 || p.get_int(key::DH_ALT_FLOOR) == 1,
        }
    }
}
