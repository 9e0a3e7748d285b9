//! Fuzz target `scenario`: see `depthhold_sitl::fuzzing::scenario`.
fn main() {
    afl::fuzz!(|data: &[u8]| depthhold_sitl::fuzzing::scenario(data));
}
