//! The SITL's fuzz corpora replayed (`fuzz/corpus/TARGET/` and `fuzz/regressions/TARGET/`):
//! every input through the entry point its harness drives (`depthhold_sitl::fuzzing`); none
//! may panic. See the daemon's `tests/fuzz_corpus.rs`.

use depthhold_sitl::fuzzing;
use depthhold_testkit::fuzz::replay_corpus;

#[test]
fn scenario_files() {
    assert!(replay_corpus("scenario", fuzzing::scenario) > 0);
}

#[test]
fn json_physics_datagrams() {
    assert!(replay_corpus("json_packets", fuzzing::json_packets) > 0);
}
