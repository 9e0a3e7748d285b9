//! Fuzz target `param_messages`: see `depthhold_testkit::fuzz::param_messages`.
fn main() {
    afl::fuzz!(|data: &[u8]| depthhold_testkit::fuzz::param_messages(data));
}
