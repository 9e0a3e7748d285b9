//! The entry points of the SITL's fuzz harnesses (`fuzz/`, run with cargo-afl) and of the test
//! that replays their corpora (`tests/fuzz_corpus.rs`): arbitrary bytes down the real code
//! path, with what must hold whatever they are. A panic is the finding; returning is a pass.
//!
//! - [`scenario`]: scenario text into `Scenario::parse` (relative paths anchored in a directory
//!   that does not exist); a scenario that parses is flown for at most 0.5 s of vehicle time.
//! - [`json_packets`]: a sequence of datagrams — each a length byte, then that many bytes — into
//!   the JSON-physics backend as ArduPilot's SITL sends them (servo packets, repeats, gaps,
//!   restarts). Every reply is one line of JSON framed by newlines with finite numbers.

use crate::sim;
use depthhold_vehicle::autopilot::params::sitl_store;
use depthhold_vehicle::autopilot::world::WorldConfig;
use depthhold_vehicle::scenario::Scenario;
use depthhold_vehicle::serve::JsonBackend;
use std::path::Path;
use std::sync::OnceLock;

/// Vehicle time a parsed scenario is flown for (s): enough to step every part (25 ticks at
/// the default 50 Hz; a fault or an event must come within it to be reached).
const FLY_S: f64 = 0.5;

/// Scenario text into the parser, and a short flight of what parses.
pub fn scenario(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(mut s) = Scenario::parse(text, Path::new("/nonexistent-fuzz-dir/fuzz.toml")) else {
        return;
    };
    s.duration_s = s.duration_s.min(FLY_S);
    s.score_from_s = s.score_from_s.min(0.5 * s.duration_s);
    // A refused flight (a rate of 0, a plant that cannot start) is an error, not a panic.
    if let Ok(run) = sim::run(&s) {
        assert!(
            !run.rows.is_empty(),
            "a flight of {} s with no tick",
            s.duration_s
        );
    }
}

/// The backend every input starts from: REMUS at 2 m, the SITL's default parameters.
fn backend() -> &'static JsonBackend {
    static BACKEND: OnceLock<JsonBackend> = OnceLock::new();
    BACKEND.get_or_init(|| {
        JsonBackend::new(WorldConfig::remus100().at_depth(2.0), sitl_store())
            .expect("the default world")
    })
}

/// Length-prefixed datagrams into the JSON-physics backend (see the module comment).
pub fn json_packets(data: &[u8]) {
    let mut b = backend().clone();
    let mut rest = data;
    while let [len, tail @ ..] = rest {
        let n = usize::from(*len).min(tail.len());
        let (datagram, next) = tail.split_at(n);
        rest = next;
        let Some(reply) = b.handle(datagram) else {
            continue;
        };
        assert!(
            reply.starts_with('\n') && reply.ends_with('\n') && reply.trim().lines().count() == 1,
            "reply not framed as one line: {reply:?}"
        );
        let json: serde_json::Value = serde_json::from_str(reply.trim())
            .unwrap_or_else(|e| panic!("reply is not JSON ({e}): {reply:?}"));
        assert!(
            all_finite(&json),
            "a reply with a non-finite number: {reply}"
        );
    }
}

fn all_finite(v: &serde_json::Value) -> bool {
    match v {
        serde_json::Value::Number(n) => n.as_f64().is_some_and(f64::is_finite),
        serde_json::Value::Array(a) => a.iter().all(all_finite),
        serde_json::Value::Object(o) => o.values().all(all_finite),
        _ => true,
    }
}
