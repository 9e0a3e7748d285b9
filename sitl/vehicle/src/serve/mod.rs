//! The SITL's faces to the outside: `serve`, the simulated ArduSub over MAVLink on a
//! multi-client UDP server paced at `--speedup`, and `json-physics`, the REMUS plant as an
//! ArduPilot JSON physics backend for a real ArduSub SITL. Owns the threads, the sockets and
//! the wall clock; the vehicle logic lives in `vehicle` and never sees any of them. `router`
//! routes between the vehicle's clients as ArduPilot does.
//!
//! In-process use (the daemon's integration tests, the demo):
//! ```no_run
//! use depthhold_vehicle::serve::{Sitl, SitlConfig};
//! let sitl = Sitl::spawn(SitlConfig { speedup: 10.0, ..SitlConfig::default() }).unwrap();
//! let addr = sitl.local_addr(); // point a MAVLink client (udpout) here
//! sitl.set_param("SIM_BUOYANCY", 5.0).unwrap();
//! let truth = sitl.true_state();
//! println!("{} s: depth {:.2} m", truth.time_s, truth.plant.depth());
//! sitl.stop();
//! ```

pub(crate) mod json;
pub mod json_control;
mod json_server;
mod net;
pub use net::transient_recv_error;
pub mod pacer;
pub mod router;
mod setup;
mod signing;
mod sitl;

pub use json::{
    JsonBackend, PacketError, RNG_NONE, ServoPacket, format_reply, format_reply_with_range,
    parse_servo_packet,
};
pub use json_server::{JsonConfig, JsonHandle, JsonPhysics};
pub use setup::{SetupError, build_setup};
pub use sitl::{Sitl, SitlConfig, SitlError, SitlHandle, TrueState};

/// A client silent this long (wall time) is dropped.
pub const CLIENT_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(10);
