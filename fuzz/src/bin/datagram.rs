//! Fuzz target `datagram`: see `depthhold::fuzzing::datagram`.
fn main() {
    afl::fuzz!(|data: &[u8]| depthhold::fuzzing::datagram(data));
}
