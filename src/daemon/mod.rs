//! The supervisor: engagement and failsafe state machine, the control tick in vehicle time,
//! and the outputs. `pilot` is the pure tick shared with the offline simulator.

pub mod pilot;
