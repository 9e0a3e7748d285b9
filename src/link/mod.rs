//! MAVLink for both sides of the wire: the daemon and the simulated vehicle share it.
//!
//! Pure parts (no socket, no clock; every decision is a function of its inputs):
//! - `messages`: builders for what we send, name/text helpers, a message's target.
//! - `param_server`: the PARAM_* protocol over a `ParamStore`, ArduPilot style.
//! - `ftp`: MAVLink FTP refused at once (we serve no files; ground stations then use PARAM_*).
//! - `pin`: whom `udpin` listens to (the autopilot's address, pinned; re-pinning).
//! - `signing`: MAVLink 2 signatures (keys, signing, checking, the replay rule).
//! - `frame`: MAVLink frames ↔ bytes for a socket or device we own (a datagram's frames, a
//!   byte stream's), the SITL's multi-client UDP server too.
//! - `inbox`: what a connection decoded and not yet handed out, with the signing verdict; the
//!   encoder beside it (`Framing`).
//! - `tlog`: the `.tlog` format pymavlink reads.
//! - `url`: `--connect` strings.
//!
//! Impure parts: `transport` owns the connection (`udp` for UDP, `stream` for TCP and serial,
//! all with our own framing) and keeps it alive (reconnects with backoff). They move messages
//! and nothing else: they never look inside them.
//!
//! One dialect everywhere: `mavlink::dialects::ardupilotmega` (it contains all of common.xml).
//! The control law, the estimator and the plant never import this module's sockets.

pub mod frame;
pub mod ftp;
pub mod inbox;
pub mod messages;
pub mod param_server;
pub mod pin;
pub mod signing;
pub mod stream;
pub mod tlog;
pub mod transport;
pub mod udp;
pub mod url;

pub use mavlink::dialects::ardupilotmega as dialect;
pub use mavlink::dialects::ardupilotmega::MavMessage;
pub use mavlink::{MavHeader, MavlinkVersion};
