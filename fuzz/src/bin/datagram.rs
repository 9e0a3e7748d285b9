//! Fuzz target `datagram`: see `depthhold_testkit::fuzz::datagram`.
fn main() {
    afl::fuzz!(|data: &[u8]| depthhold_testkit::fuzz::datagram(data));
}
