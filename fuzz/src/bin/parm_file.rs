//! Fuzz target `parm_file`: see `depthhold::fuzzing::parm_file`.
fn main() {
    afl::fuzz!(|data: &[u8]| depthhold::fuzzing::parm_file(data));
}
