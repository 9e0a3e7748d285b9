//! The daemon (`depthhold run`): the supervisor (engagement/failsafe state machine), the control
//! tick in vehicle time, the outputs, and the tokio tasks that connect them to the autopilot.
//!
//! Pure parts (no socket, no file, no clock — every time is passed in):
//! - `pilot`: the control tick shared with the offline simulator (estimator → reference →
//!   depth law, surge, heading → commands) and the surfacing command.
//! - `supervisor`: IDLE → ENGAGED → FAILSAFE.
//! - `core`: everything the tick task decides, fed with messages and wall time.
//! - `clock`, `telemetry`, `identity`, `authority`, `provenance`, `streams`, `outputs`, `setpoint`,
//!   `gcs_check`, `autopilot_zero`, `report`, `tick_csv`: its parts, one job each.
//! - `log_budget`: which old log files go when the log directory is over its budget.
//! - `line_budget`: what a serial line carries, and whether the daemon's traffic fits in it.
//! - `loop_delay`: the sample-to-fin delay measured with TIMESYNC (DH_LAG_S −1).
//! - `signing_clock`: the signing timestamp's file and the first timestamp after a restart.
//!
//! Impure parts: `run` (the tokio tasks: control, writer, parameters; signals), `logger`
//! (the thread that writes the CSV, the .tlog, the latency log and the parameter file) and
//! `notify` (systemd's readiness and watchdog datagrams).

pub mod authority;
pub mod autopilot_zero;
pub mod clock;
pub mod core;
pub mod envelope;
pub mod gcs_check;
pub mod identity;
pub mod line_budget;
pub mod log_budget;
pub mod logger;
pub mod loop_delay;
pub mod notify;
pub mod outputs;
pub mod pilot;
pub mod provenance;
pub mod report;
pub mod run;
pub mod setpoint;
pub mod signing_clock;
pub mod streams;
pub mod supervisor;
pub mod telemetry;
pub mod tick_csv;
