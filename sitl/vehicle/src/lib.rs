//! depthhold-vehicle: the simulated vehicle — the REMUS 100 and NPS AUV II plants, their
//! sensors and the seafloor, the ArduSub-like autopilot (`autopilot`: modes, arming, servo
//! functions, its parameters, its streams), the scenario files that describe a vehicle and
//! its world, its faces to the outside (`serve`: MAVLink over UDP paced at a speed-up, and
//! ArduPilot's JSON physics for a real ArduSub SITL) and a serial line between two
//! pseudo-terminals (`uart`). Depends on `depthhold` for MAVLink and the parameter store, never
//! the other way round; links no plotting or batch crate (the lab, `depthhold-sitl`, does).

pub mod autopilot;
pub mod bathymetry;
pub mod plant;
pub mod rng;
pub mod scenario;
pub mod sensors;
pub mod serve;
pub mod uart;
