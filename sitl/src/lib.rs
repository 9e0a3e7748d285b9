//! depthhold-sitl: the lab — the offline closed loop (`sim`: the daemon's own pilot on the
//! simulated vehicle, metrics, sweeps, plots), `reproduce`'s studies and report (`study`), the
//! demo (the SITL and the real daemon over loopback MAVLink), and `depthhold plot`'s reading of
//! a run's log (`runlog`); the `depthhold-sitl` binary, which also serves the vehicle. The
//! vehicle itself is `depthhold-vehicle`; this is the only package with plotters, rayon and
//! indicatif. Depends on both, never the other way round.

pub mod demo;
#[cfg(feature = "testing")]
pub mod fuzzing;
pub mod runlog;
pub mod sim;
pub mod study;
