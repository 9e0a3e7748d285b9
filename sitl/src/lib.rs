//! depthhold-sitl: everything simulated — the REMUS 100 plant, its sensors, the ArduSub-like
//! vehicle over MAVLink, the ArduPilot JSON physics backend, the offline closed loop and the
//! demo (the SITL and the real daemon over loopback MAVLink).
//! Depends on `depthhold` (never the other way round).

pub mod bathymetry;
pub mod bench;
pub mod demo;
pub mod fuzzing;
pub mod plant;
pub mod rng;
pub mod runlog;
pub mod scenario;
pub mod sensors;
pub mod serve;
pub mod sim;
pub mod study;
pub mod uart;
pub mod vehicle;
