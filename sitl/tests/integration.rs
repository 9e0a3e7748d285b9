//! Every integration test of this crate in one binary (one link of tokio and mavlink instead
//! of one per file): a module per concern, the shared rigs beside them.

mod daemon_support;
mod serve_support;

mod altitude;
mod daemon_altitude;
mod daemon_failsafe;
mod daemon_faults;
mod daemon_hold;
mod daemon_identify;
mod daemon_outputs;
mod daemon_params;
mod daemon_process;
mod daemon_reconnect;
mod daemon_setpoint;
mod daemon_soak;
mod demo;
mod fuzz_corpus;
mod json_capture;
mod link_param_udp;
mod model_file;
mod nps_auv2;
mod plant_api;
mod rangefinder;
mod reproduce;
mod scenario;
mod sensors;
mod serve_faults;
mod serve_garbage;
mod serve_identity;
mod serve_params;
mod serve_routing;
mod serve_servo;
mod serve_speedup;
mod serve_streams;
mod sim_closed_loop;
mod validation;
