//! Fuzz target `param_messages`: see `depthhold::fuzzing::param_messages`.
fn main() {
    afl::fuzz!(|data: &[u8]| depthhold::fuzzing::param_messages(data));
}
