//! Fuzz target `json_packets`: see `depthhold_sitl::fuzzing::json_packets`.
fn main() {
    afl::fuzz!(|data: &[u8]| depthhold_sitl::fuzzing::json_packets(data));
}
