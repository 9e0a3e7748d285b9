//! `json-physics` against the servo packets a real ArduSub SITL sent (the capture in
//! `tests/data/ardusub-json-capture.json`, replayed byte for byte from `in_hex`): every reply
//! reads the way ArduPilot's own parser reads it (a port of `SIM_JSON::parse_sensors`:
//! `strstr` for the key, skip two characters, `sscanf("[%f, %f, %f]")` / `atof`), timestamps
//! advance by 1/frame_rate per frame, the physics is the REMUS plant (started 2 m deep with
//! no thrust it stays there, level), bad datagrams get no reply, and a restart resets it.

use depthhold_vehicle::autopilot::params::sitl_store;
use depthhold_vehicle::autopilot::world::WorldConfig;
use depthhold_vehicle::sensors::SensorConfig;
use depthhold_vehicle::serve::{JsonBackend, JsonConfig, JsonPhysics};
use std::net::UdpSocket;
use std::time::Duration;

struct Record {
    bytes: Vec<u8>,
    frame_rate: u32,
    frame_count: u32,
}

fn capture() -> Vec<Record> {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/ardusub-json-capture.json"
    );
    let text = std::fs::read_to_string(path).unwrap();
    let json: serde_json::Value = serde_json::from_str(&text).unwrap();
    json["records"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| {
            let hex = r["in_hex"].as_str().unwrap();
            let bytes = (0..hex.len())
                .step_by(2)
                .map(|i| u8::from_str_radix(&hex[i..i + 2], 16).unwrap())
                .collect();
            Record {
                bytes,
                frame_rate: r["frame_rate"].as_u64().unwrap() as u32,
                frame_count: r["frame_count"].as_u64().unwrap() as u32,
            }
        })
        .collect()
}

/// The capture's vehicle: at rest 2 m deep.
fn world() -> WorldConfig {
    WorldConfig::remus100().at_depth(2.0)
}

// ---- a port of ArduPilot's parser (libraries/SITL/SIM_JSON.cpp) ----

/// C's `strtof`/`atof` prefix rule: leading whitespace, sign, digits, point, exponent. `None`
/// when no number starts there (atof would give 0; sscanf would fail).
fn strtof(s: &[u8]) -> Option<(f64, usize)> {
    let mut i = 0;
    while i < s.len() && s[i].is_ascii_whitespace() {
        i += 1;
    }
    let start = i;
    if i < s.len() && (s[i] == b'+' || s[i] == b'-') {
        i += 1;
    }
    let digits = |i: &mut usize| {
        let from = *i;
        while *i < s.len() && s[*i].is_ascii_digit() {
            *i += 1;
        }
        *i - from
    };
    let mut n = digits(&mut i);
    if i < s.len() && s[i] == b'.' {
        i += 1;
        n += digits(&mut i);
    }
    if n == 0 {
        return None;
    }
    if i < s.len() && (s[i] == b'e' || s[i] == b'E') {
        let mut j = i + 1;
        if j < s.len() && (s[j] == b'+' || s[j] == b'-') {
            j += 1;
        }
        if digits(&mut j) > 0 {
            i = j;
        }
    }
    let text = std::str::from_utf8(&s[start..i]).ok()?;
    Some((text.parse().ok()?, i))
}

/// `sscanf(p, "[%f, %f, %f]")` (or 4 values): '[' must be at `p`; each `%f` skips
/// whitespace; ',' must follow a number at once; the space after it matches any whitespace.
/// Returns the values read if all `n` were.
fn sscanf_vector(p: &[u8], n: usize) -> Option<Vec<f64>> {
    let mut i = 0;
    if p.first() != Some(&b'[') {
        return None;
    }
    i += 1;
    let mut out = Vec::new();
    for k in 0..n {
        let (v, used) = strtof(&p[i..])?;
        out.push(v);
        i += used;
        if k + 1 < n {
            if p.get(i) != Some(&b',') {
                return None;
            }
            i += 1;
            while i < p.len() && p[i].is_ascii_whitespace() {
                i += 1;
            }
        }
    }
    Some(out)
}

/// C's `strstr`: the first occurrence; an empty needle is found at the start.
fn strstr(hay: &[u8], needle: &str) -> Option<usize> {
    if needle.is_empty() {
        return Some(0);
    }
    hay.windows(needle.len())
        .position(|w| w == needle.as_bytes())
}

enum Kind {
    Double,
    Vector3,
    Quaternion,
}

/// ArduPilot's keytable entries a physics must satisfy (all but the optional sensors).
const KEYS: [(&str, &str, Kind); 7] = [
    ("", "timestamp", Kind::Double),
    ("imu", "gyro", Kind::Vector3),
    ("imu", "accel_body", Kind::Vector3),
    ("", "position", Kind::Vector3),
    ("", "attitude", Kind::Vector3),
    ("", "quaternion", Kind::Quaternion),
    ("", "velocity", Kind::Vector3),
];

/// What ArduPilot reads from one reply line: key → values. Panics where its parser fails.
fn ardupilot_parse(line: &[u8]) -> std::collections::BTreeMap<String, Vec<f64>> {
    let mut out = std::collections::BTreeMap::new();
    for (section, key, kind) in KEYS {
        let s = strstr(line, section).unwrap_or_else(|| panic!("no section {section}"));
        let p = &line[s + section.len() + 1..];
        let k = strstr(p, key).unwrap_or_else(|| panic!("Failed to find key {section}/{key}"));
        let p = &p[k + key.len() + 2..];
        let values = match kind {
            Kind::Double => vec![strtof(p).unwrap_or_else(|| panic!("atof {key}")).0],
            Kind::Vector3 => sscanf_vector(p, 3)
                .unwrap_or_else(|| panic!("Failed to parse Vector3f for {section}/{key}")),
            Kind::Quaternion => {
                sscanf_vector(p, 4).unwrap_or_else(|| panic!("Failed to parse quaternion"))
            }
        };
        out.insert(format!("{section}/{key}"), values);
    }
    out
}

#[test]
fn the_parser_port_rejects_what_ardupilot_rejects() {
    // Python's json.dumps puts a space after ':' — ArduPilot cannot read that.
    assert!(sscanf_vector(b" [0, 0, 0]", 3).is_none());
    assert_eq!(sscanf_vector(b"[0, 0,-9.8]", 3), Some(vec![0.0, 0.0, -9.8]));
    assert_eq!(sscanf_vector(b"[1e-3,2,3]", 3), Some(vec![0.001, 2.0, 3.0]));
    assert!(sscanf_vector(b"[1 ,2,3]", 3).is_none());
    let r = std::panic::catch_unwind(|| ardupilot_parse(b"{\"timestamp\": 1,\"imu\":{}}"));
    assert!(r.is_err());
}

fn check_reply(reply: &str, record: &Record) -> f64 {
    assert!(
        reply.starts_with('\n') && reply.ends_with('\n'),
        "{reply:?}"
    );
    let line = reply.trim_matches('\n');
    assert!(!line.contains('\n'), "one line: {reply:?}");
    let parsed = ardupilot_parse(line.as_bytes());
    // Real JSON, too, and ArduPilot reads the same numbers.
    let json: serde_json::Value = serde_json::from_str(line).unwrap();
    let t = parsed["/timestamp"][0];
    // (serde_json's float parsing may differ from a correctly rounded one in the last bit.)
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * a.abs().max(1.0);
    assert!(close(json["timestamp"].as_f64().unwrap(), t));
    let accel = &json["imu"]["accel_body"];
    assert!(close(
        accel[2].as_f64().unwrap(),
        parsed["imu/accel_body"][2]
    ));
    assert!(close(
        json["velocity"][0].as_f64().unwrap(),
        parsed["/velocity"][0]
    ));
    let expected = f64::from(record.frame_count + 1) / f64::from(record.frame_rate);
    assert!(
        (t - expected).abs() < 1e-9,
        "frame {}: timestamp {t}, expected {expected}",
        record.frame_count
    );
    let q = &parsed["/quaternion"];
    let norm = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    assert!((norm - 1.0).abs() < 1e-9);
    t
}

#[test]
fn the_captured_packets_get_replies_ardupilot_reads_and_the_plant_stays_put() {
    let records = capture();
    assert_eq!(records.len(), 243);
    let mut backend = JsonBackend::new(world(), sitl_store()).unwrap();
    let mut last_t = 0.0;
    let mut deepest: f64 = 0.0;
    let mut shallowest = f64::MAX;
    for r in &records {
        let reply = backend
            .handle(&r.bytes)
            .expect("a reply to every captured packet");
        let t = check_reply(&reply, r);
        assert!(t > last_t, "timestamps rise");
        last_t = t;
        let depth = backend.world().state().depth();
        deepest = deepest.max(depth);
        shallowest = shallowest.min(depth);
        // The position ArduPilot reads is the plant's.
        let line = reply.trim_matches('\n').as_bytes();
        let position = ardupilot_parse(line)["/position"].clone();
        assert!((position[2] - depth).abs() < 1e-12);
    }
    // 14.3 s at rest, neutral, no thrust (0 and ArduPilot's 1000 µs idle are no pulse): the
    // REMUS stays at 2 m, level, still.
    let s = backend.world().state();
    assert!(
        (1.98..=2.02).contains(&shallowest) && deepest <= 2.02,
        "{shallowest}..{deepest}"
    );
    assert!(s.euler().pitch.abs() < 0.01, "{}", s.euler().pitch);
    assert!(s.velocity_ned().norm() < 0.01);
    assert!(
        (s.specific_force_body.z + 9.81).abs() < 0.01,
        "accel at rest reads -g"
    );
    assert_eq!(backend.resets(), 0);
}

#[test]
fn the_physics_is_the_remus_plant_under_the_sim_channel_map() {
    // The captured header with our own PWM: propeller (output 11) 1900 µs = 12 N ahead,
    // stern plane (output 9) 1700 µs = +7.5°, nose down: it gathers way and dives.
    let records = capture();
    let mut backend = JsonBackend::new(world(), sitl_store()).unwrap();
    let mut packet = records[0].bytes.clone();
    let set = |p: &mut Vec<u8>, channel: usize, pwm: u16| {
        p[8 + 2 * (channel - 1)..10 + 2 * (channel - 1)].copy_from_slice(&pwm.to_le_bytes());
    };
    set(&mut packet, 9, 1700);
    set(&mut packet, 11, 1900);
    for frame in 0..(20 * 1200u32) {
        packet[4..8].copy_from_slice(&frame.to_le_bytes());
        backend.handle(&packet).unwrap();
    }
    let s = backend.world().state();
    assert!(s.nu[0] > 1.0, "surge {}", s.nu[0]);
    assert!(s.depth() > 4.0, "dived to {}", s.depth());
    assert!(
        s.euler().pitch < -0.1,
        "nose down: pitch {}",
        s.euler().pitch
    );
    assert!((s.stern_rad - 7.5f64.to_radians()).abs() < 1e-6);
}

#[test]
fn over_udp_replies_go_to_the_sender_bad_packets_get_none_and_a_restart_resets() {
    let records = capture();
    let physics = JsonPhysics::spawn(JsonConfig {
        listen: "127.0.0.1:0".parse().unwrap(),
        world: world(),
        ..JsonConfig::default()
    })
    .unwrap();
    let sitl = UdpSocket::bind("127.0.0.1:0").unwrap();
    sitl.set_read_timeout(Some(Duration::from_millis(300)))
        .unwrap();
    let mut buf = [0u8; 2048];
    let mut reference = JsonBackend::new(world(), sitl_store()).unwrap();
    let mut exchange = |bytes: &[u8]| -> Option<String> {
        sitl.send_to(bytes, physics.local_addr()).unwrap();
        sitl.recv_from(&mut buf)
            .ok()
            .map(|(n, _)| String::from_utf8(buf[..n].to_vec()).unwrap())
    };
    for r in &records[..50] {
        let reply = exchange(&r.bytes).expect("lockstep reply");
        assert_eq!(Some(reply), reference.handle(&r.bytes), "the same physics");
    }
    // Bad magic, short, long, empty: no reply, and the next good packet is still answered.
    let mut bad_magic = records[50].bytes.clone();
    bad_magic[0] ^= 0xFF;
    for bad in [
        bad_magic,
        records[50].bytes[..39].to_vec(),
        [&records[50].bytes[..], &[0]].concat(),
        Vec::new(),
    ] {
        assert_eq!(exchange(&bad), None);
    }
    let reply = exchange(&records[50].bytes).expect("still answering");
    check_reply(&reply, &records[50]);
    assert_eq!(physics.ignored(), 4);
    // The SITL restarts: frame 0 again resets the world and the clock.
    let reply = exchange(&records[0].bytes).unwrap();
    let line = reply.trim_matches('\n');
    let t = ardupilot_parse(line.as_bytes())["/timestamp"][0];
    assert!((t - 1.0 / 1200.0).abs() < 1e-12, "{t}");
    assert_eq!(physics.resets(), 1);
    physics.stop();
}

#[test]
fn a_noisy_scenario_world_still_answers_the_capture() {
    // Sensor settings do not matter to the JSON backend (ArduPilot simulates its own sensors).
    let mut w = world().with_seed(7);
    w.sensors = SensorConfig::default();
    let mut backend = JsonBackend::new(w, sitl_store()).unwrap();
    for r in capture() {
        check_reply(&backend.handle(&r.bytes).unwrap(), &r);
    }
}
