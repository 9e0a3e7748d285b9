//! Every integration test of this crate in one binary (one link of tokio and mavlink instead
//! of one per file): a module per concern, the shared rigs beside them.

mod support;

mod architecture;
mod citations;
mod daemon_param_durability;
mod daemon_params;
mod daemon_process;
mod fuzz_corpus;
mod identify_cli;
mod link_transport;
mod parameters_doc;
mod service;
