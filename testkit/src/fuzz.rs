//! The entry points of the daemon's fuzz harnesses (`fuzz/`, run with cargo-afl) and of the
//! test that replays their corpora (`tests/fuzz_corpus.rs`, [`replay_corpus`]): each takes arbitrary bytes down
//! the real code path — no copy of it — and checks what must hold whatever the bytes are. A
//! panic (or an abort on a broken invariant) is the finding; returning is a pass.
//!
//! - [`datagram`]: one UDP datagram → the frame decoder → the daemon's routing of each frame
//!   (`daemon::core::route`: the parameter task, the core, or dropped) → `Core` in a live state (the
//!   autopilot adopted, armed, DH_ENABLE on, engaged and mid-hold at 10 m), its timers run. Every
//!   servo command it sends is a PWM within the outputs' clamp.
//! - [`param_messages`]: a sequence of PARAM_REQUEST_LIST / _READ / PARAM_SET (structured from
//!   the bytes, so that names the daemon knows are reached) into the parameter server, as the
//!   parameter task feeds it. Every stored value passes its own rule, and the file a save would
//!   write loads back to the same store.
//! - [`parm_file`]: the `.parm` parser and loader on arbitrary text; a file that loads
//!   renders and loads again to the same store.

use depthhold::daemon::core::{Core, Out, Route, route};
use depthhold::daemon::outputs::{PWM_MAX, PWM_MIN};
use depthhold::estimate::PA_PER_M_FRESH;
use depthhold::link::frame::decode_datagram;
use depthhold::link::messages::{self, DAEMON_COMPID, PARAM_ID_LEN};
use depthhold::link::param_server::ParamServer;
use depthhold::params::key;
use depthhold::params::{ParamStore, file};
use mavlink::Message;
use mavlink::dialects::ardupilotmega::{self as apm, MavCmd, MavMessage, MavResult, MavState};
use std::path::Path;
use std::sync::OnceLock;

/// Wall seconds between control ticks of the live state (50 Hz).
const TICK_S: f64 = 0.02;

/// The live state the datagram harness starts every input from, made once.
struct Live {
    core: Core,
    server: ParamServer,
    wall: f64,
    ms: u32,
}

/// Feed the autopilot's side of a boot, an arm and a few seconds of hold at 10 m.
fn live() -> &'static Live {
    static LIVE: OnceLock<Live> = OnceLock::new();
    LIVE.get_or_init(|| {
        let mut store = ParamStore::daemon();
        store.set(key::DH_ENABLE, 1.0).expect("DH_ENABLE");
        store.set(key::DH_DEPTH, 10.0).expect("DH_DEPTH");
        let grav = store.get(key::DH_SPEC_GRAV);
        let (core, _) = Core::new(store.clone(), DAEMON_COMPID).expect("default parameters");
        let server = ParamServer::new(store, 1, DAEMON_COMPID).expect("the daemon's table");
        let mut live = Live {
            core,
            server,
            wall: 0.0,
            ms: 1000,
        };
        let mut ap = messages::header(1, messages::AUTOPILOT_COMPID);
        let mut out = Out::default();
        let heartbeat = |armed: bool| crate::ardusub_heartbeat(armed, MavState::MAV_STATE_ACTIVE);
        // The autopilot's answers to what the daemon sent: its barometer's zero for the
        // parameter reads, an ACCEPTED for each command (the stream-rate requests).
        let answers = |out: &mut Out| -> Vec<MavMessage> {
            let sent: Vec<MavMessage> = out.send.drain(..).map(|o| o.msg).collect();
            out.clear();
            sent.into_iter()
                .filter_map(|m| match m {
                    MavMessage::PARAM_REQUEST_READ(r) => {
                        let name = messages::field_text(&r.param_id).into_owned();
                        let value = match name.as_str() {
                            "BARO2_GND_PRESS" => (crate::SURFACE_HPA * 100.0) as f32,
                            "BARO_SPEC_GRAV" => grav,
                            _ => return None,
                        };
                        Some(MavMessage::PARAM_VALUE(apm::PARAM_VALUE_DATA {
                            param_value: value,
                            param_count: 1,
                            param_index: 0,
                            param_id: messages::param_id(&name).expect("short name"),
                            param_type: apm::MavParamType::MAV_PARAM_TYPE_REAL32,
                        }))
                    }
                    MavMessage::COMMAND_LONG(c) => Some(messages::command_ack(
                        c.command,
                        MavResult::MAV_RESULT_ACCEPTED,
                    )),
                    _ => None,
                })
                .collect()
        };
        // Each message with the autopilot's next sequence number (a repeated one is dropped as
        // a duplicate), then its answers to what the daemon sent back.
        let mut feed = |live: &mut Live, out: &mut Out, m: MavMessage| {
            let mut pending = vec![m];
            while let Some(m) = pending.pop() {
                ap.sequence = ap.sequence.wrapping_add(1);
                live.core.on_message(live.wall, &ap, &m, out);
                pending.extend(answers(out));
            }
        };
        let timer = |live: &mut Live, out: &mut Out| {
            live.core.on_timer(live.wall, out);
            answers(out)
        };
        feed(&mut live, &mut out, heartbeat(false));
        for k in 0..400u32 {
            if k % 50 == 0 || k == 100 {
                feed(&mut live, &mut out, heartbeat(k >= 100));
            }
            live.ms += 20;
            live.wall += TICK_S;
            for m in timer(&mut live, &mut out) {
                feed(&mut live, &mut out, m);
            }
            // At the surface, then armed (from tick 100) and settled on 10 m, pitching a little;
            // the pressure with a live sensor's noise (a still reading is a hung sensor).
            let z = if k < 100 { 0.0 } else { 10.0 } + 1e-4 * f64::from(k % 3);
            let pitch = 0.01 * (f64::from(k) * 0.05).sin();
            let pressure = MavMessage::SCALED_PRESSURE2(apm::SCALED_PRESSURE2_DATA {
                time_boot_ms: live.ms,
                press_abs: (crate::SURFACE_HPA + z * PA_PER_M_FRESH * f64::from(grav) / 100.0)
                    as f32,
                temperature: 1500,
                ..apm::SCALED_PRESSURE2_DATA::DEFAULT
            });
            feed(&mut live, &mut out, pressure);
            let attitude = MavMessage::ATTITUDE(apm::ATTITUDE_DATA {
                time_boot_ms: live.ms,
                pitch: pitch as f32,
                ..apm::ATTITUDE_DATA::DEFAULT
            });
            feed(&mut live, &mut out, attitude);
        }
        live
    })
}

/// Whether the live state is what the datagram harness claims to start from.
pub fn live_state_is_engaged() -> bool {
    live().core.state() == depthhold::daemon::supervisor::State::Engaged
}

/// One datagram into the live daemon (see the module comment).
pub fn datagram(data: &[u8]) {
    let proto = live();
    let mut core = proto.core.clone();
    let mut server = proto.server.clone();
    let mut out = Out::default();
    let mut wall = proto.wall;
    for frame in decode_datagram(data) {
        let (h, msg) = (&frame.header, &frame.msg);
        match route(msg) {
            Route::Params => {
                if core.admits(h, msg, false, &mut out) {
                    let reply = server.handle(h, msg);
                    if reply.changed.is_some() {
                        core.queue_params(server.store().clone());
                    }
                    server.poll(8);
                }
            }
            Route::Core => {
                core.on_signed_message(wall, h, msg, false, &mut out);
                if out.tick.is_some() {
                    core.reports(wall, &mut out);
                }
            }
            Route::Dropped => core.on_dropped(wall, h, msg.message_id(), false, &mut out),
        }
        check_servos(&out);
        out.clear();
        // The wall clock moves a tick per frame: the timers (watchdog, heartbeat) run too.
        wall += TICK_S;
        core.on_timer(wall, &mut out);
        check_servos(&out);
        out.clear();
    }
}

/// Every servo command is a PWM the outputs' clamp allows.
fn check_servos(out: &Out) {
    for o in &out.send {
        if let MavMessage::COMMAND_LONG(c) = &o.msg
            && c.command == MavCmd::MAV_CMD_DO_SET_SERVO
        {
            let pwm = f64::from(c.param2);
            assert!(
                (PWM_MIN..=PWM_MAX).contains(&pwm),
                "servo command {pwm} µs outside [{PWM_MIN}, {PWM_MAX}]"
            );
        }
    }
}

/// Messages of one [`param_messages`] input.
const MAX_MESSAGES: usize = 64;

/// A sequence of PARAM_* requests into the parameter server (see the module comment). Each
/// request takes 22 bytes: kind, a name selector, 16 name bytes, the f32 value.
pub fn param_messages(data: &[u8]) {
    let mut server = ParamServer::new(ParamStore::daemon(), 1, DAEMON_COMPID).expect("table");
    let gcs = messages::header(255, 190);
    let names: Vec<&'static str> = server.store().defs().iter().map(|d| d.name).collect();
    // At most MAX_MESSAGES a sequence: the fuzzer grows inputs to tens of KB, and a longer
    // sequence reaches no new state while it costs its length in every execution.
    for chunk in data.chunks(22).take(MAX_MESSAGES) {
        let [kind, select, rest @ ..] = chunk else {
            break;
        };
        let mut id = [0u8; PARAM_ID_LEN];
        // Half the time a name the daemon knows (its index from the selector), else raw bytes.
        if select & 0x80 == 0 {
            let name = names[usize::from(*select) % names.len()];
            id[..name.len()].copy_from_slice(name.as_bytes());
        } else {
            let n = rest.len().min(PARAM_ID_LEN);
            id[..n].copy_from_slice(&rest[..n]);
        }
        let value = rest
            .get(PARAM_ID_LEN..PARAM_ID_LEN + 4)
            .map_or(0.0, |b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]));
        let target_component = if kind & 0x10 != 0 { 0 } else { DAEMON_COMPID };
        let msg = match kind % 3 {
            0 => MavMessage::PARAM_SET(apm::PARAM_SET_DATA {
                param_value: value,
                target_system: 1,
                target_component,
                param_id: id.into(),
                param_type: apm::MavParamType::MAV_PARAM_TYPE_REAL32,
            }),
            1 => MavMessage::PARAM_REQUEST_READ(apm::PARAM_REQUEST_READ_DATA {
                param_index: if kind & 0x20 != 0 {
                    i16::from(*select) - 64
                } else {
                    -1
                },
                target_system: 1,
                target_component,
                param_id: id.into(),
            }),
            _ => MavMessage::PARAM_REQUEST_LIST(apm::PARAM_REQUEST_LIST_DATA {
                target_system: 1,
                target_component,
            }),
        };
        let reply = server.handle(&gcs, &msg);
        server.poll(usize::from(*select));
        if let Some(index) = reply.changed {
            let store = server.store();
            let def = store.def(index).expect("changed index");
            let v = store.get_index(index).expect("changed index");
            assert!(
                ParamStore::validate(def, v).is_ok(),
                "{} stored as {v}, which its own rule refuses",
                def.name
            );
        }
    }
    // Once per sequence (it renders and reloads the whole table: per change it was most of
    // the harness's time): whatever the messages did, the saved file loads back identical.
    round_trip(server.store());
}

/// The file a save writes of `store` loads back to the same values.
fn round_trip(store: &ParamStore) {
    let text = file::render(store, "fuzz");
    let mut again = ParamStore::daemon();
    file::load_str(Path::new("fuzz.parm"), &text, &mut again)
        .unwrap_or_else(|e| panic!("a rendered file does not load: {e}\n{text}"));
    for (i, def) in store.defs().iter().enumerate() {
        if def.read_only {
            continue;
        }
        let (a, b) = (store.get_index(i), again.get_index(i));
        assert_eq!(
            a.map(f32::to_bits),
            b.map(f32::to_bits),
            "{} saved as {a:?}, loaded as {b:?}",
            def.name
        );
    }
}

/// A `.parm` file's bytes into the parser and loader (see the module comment).
pub fn parm_file(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let _ = file::parse(text);
    let mut store = ParamStore::daemon();
    let before = store.clone();
    match file::load_str(Path::new("fuzz.parm"), text, &mut store) {
        Ok(()) => round_trip(&store),
        Err(_) => {
            // All or nothing: a refused file changed nothing.
            for i in 0..store.len() {
                assert_eq!(
                    store.get_index(i).map(f32::to_bits),
                    before.get_index(i).map(f32::to_bits),
                    "a refused file changed {}",
                    store.defs()[i].name
                );
            }
        }
    }
}

/// Replay every file of `fuzz/corpus/TARGET/` and `fuzz/regressions/TARGET/` (a crash the
/// fuzzer found, kept) through `run`, for the tests: panics naming the first file that
/// panics, and when the corpus is empty. Returns how many inputs ran.
pub fn replay_corpus(target: &str, run: fn(&[u8])) -> usize {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../fuzz");
    let mut files = Vec::new();
    for dir in ["corpus", "regressions"] {
        if let Ok(entries) = std::fs::read_dir(root.join(dir).join(target)) {
            files.extend(entries.flatten().map(|e| e.path()).filter(|p| p.is_file()));
        }
    }
    assert!(
        !files.is_empty(),
        "no corpus for {target} under {}",
        root.display()
    );
    files.sort();
    for path in &files {
        let bytes = std::fs::read(path).expect("readable corpus file");
        if std::panic::catch_unwind(|| run(&bytes)).is_err() {
            panic!(
                "{target}: {} panicked (replay it: the harness on this file)",
                path.display()
            );
        }
    }
    files.len()
}
