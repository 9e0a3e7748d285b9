//! Fuzz target `parm_file`: see `depthhold_testkit::fuzz::parm_file`.
fn main() {
    afl::fuzz!(|data: &[u8]| depthhold_testkit::fuzz::parm_file(data));
}
