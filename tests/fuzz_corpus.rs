//! The fuzz corpora replayed (`fuzz/corpus/TARGET/`, and `fuzz/regressions/TARGET/` where a
//! crash the fuzzer once found is kept): every input through the same entry point the fuzz
//! harness drives (`depthhold_testkit::fuzz`), none may panic. The corpora are what cargo-afl kept
//! as covering something new, so this replays the fuzzer's reach in seconds on stable Rust,
//! without AFL.

use depthhold_testkit::fuzz::{self as fuzzing, replay_corpus};

#[test]
fn datagrams_into_a_live_engaged_daemon() {
    assert!(fuzzing::live_state_is_engaged());
    let n = replay_corpus("datagram", fuzzing::datagram);
    crate::support::report(&format!("fuzz corpus datagram: {n} inputs replayed"));
}

#[test]
fn parameter_request_sequences() {
    let n = replay_corpus("param_messages", fuzzing::param_messages);
    crate::support::report(&format!("fuzz corpus param_messages: {n} inputs replayed"));
}

#[test]
fn parameter_files() {
    let n = replay_corpus("parm_file", fuzzing::parm_file);
    crate::support::report(&format!("fuzz corpus parm_file: {n} inputs replayed"));
}
