//! What one call of the core produces: messages to send, notices for the log, tick rows, and
//! the changes the parameter task must make. Plain data, reused between calls.

use crate::daemon::report::TickRow;
use mavlink::MavHeader;
use mavlink::dialects::ardupilotmega::MavMessage;

/// How serious a notice is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Level {
    Info,
    Warn,
    Critical,
}

/// A line for the log (and, when `to_gcs`, a STATUSTEXT that has been queued already).
#[derive(Debug, Clone, PartialEq)]
pub struct Notice {
    pub level: Level,
    pub text: String,
    pub to_gcs: bool,
}

/// A message to send, with its header.
#[derive(Debug, Clone, PartialEq)]
pub struct Outgoing {
    pub header: MavHeader,
    pub msg: MavMessage,
    /// An actuator command computed by the tick closed during this call (for the latency
    /// measurement: receipt of the closing ATTITUDE → the command is on the wire).
    pub from_tick: bool,
}

/// A change the parameter task must make (it owns the store and the file).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ParamCmd {
    /// DH_STATE (read-only) follows the supervisor.
    State(f32),
    /// DH_DEPTH from an accepted set-point.
    Depth(f32),
    /// The adopted system id (the param server answers as it).
    Sysid(u8),
    /// DH_IDENT back to 0: the identification manoeuvre ended, was refused or aborted.
    Ident(f32),
}

/// Everything one call produced. Reused between calls (`clear`) so the tick allocates little.
#[derive(Debug, Default)]
pub struct Out {
    pub send: Vec<Outgoing>,
    pub notices: Vec<Notice>,
    pub rows: Vec<TickRow>,
    pub params: Vec<ParamCmd>,
    /// Sequence number of a tick closed during this call.
    pub tick: Option<u64>,
}

impl Out {
    pub fn clear(&mut self) {
        self.send.clear();
        self.notices.clear();
        self.rows.clear();
        self.params.clear();
        self.tick = None;
    }
}
