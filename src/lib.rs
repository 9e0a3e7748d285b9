//! depthhold: an adaptive backstepping depth-hold module (Li & Lee 2005) for fin-controlled
//! AUVs beside an ArduSub-style autopilot. The library holds everything; `main.rs` is a thin CLI.
//!
//! Modules and the direction of their dependencies (docs/architecture.md, checked by
//! `tests/architecture.rs`): `daemon → control, estimate, params, link`; `estimate → control,
//! params`; `control` and `link` import nothing of ours but `params`; `ident` (the model fit
//! of `depthhold identify`) reads the daemon's tick CSV (`daemon::tick_csv`) and `params`.

pub mod control;
pub mod daemon;
pub mod estimate;
pub mod ident;
pub mod link;
pub mod params;
