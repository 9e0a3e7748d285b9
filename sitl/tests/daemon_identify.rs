//! `depthhold identify` on a vehicle that is not REMUS: the bundled SITL flies the NPS AUV II
//! (`sitl/scenarios/nps-auv2-sine.toml`'s plant and sensors), the daemon starts from REMUS's
//! pitch and yaw model (the wrong vehicle), flies the identification manoeuvre (DH_IDENT 1),
//! the tick CSV is fitted, the identified parameters are loaded into the running daemon and
//! it holds with them, and, flown from trim as a `.parm` on a fresh rig, they hold
//! trajectory 2 (10 + 5 sin 0.1 t) through the SITL within 1.5x of the hand-entered true
//! ones (`params/nps-auv2.parm`, flown the same way), and far better than REMUS's (offline).
//!
//! Flown on in the daemon they were loaded into, from the transient the wrong model leaves
//! (fins hard over, 0.5 m off), the identified set fell into a fin-saturated pitch cycle
//! (±5°, 9 s, fins at ±20°, thrust at its limit) on 5 of 7 runs beside two busy
//! loops, at x5 as at x10 and in the build before the envelope work too; the hand-entered
//! set never did. That is the law's, not the machine's (docs/control-law.md, "The
//! envelope"), and this test does not hide it behind the comparison: the live load is
//! asserted to engage and hold, the comparison is flown from the same start for both sets.
//! REMUS itself, the fit giving Prestero's m_q and F_s back, is flown over pymavlink
//! (`tests/python/test_identify.py`).

use crate::daemon_support::{Rig, SURFACE_HPA, report, serial};
use depthhold::params::ParamStore;
use depthhold::params::key;
use depthhold_vehicle::serve::{Sitl, SitlConfig};
use std::path::{Path, PathBuf};
use std::time::Duration;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn parm(path: &Path) -> Vec<(String, f32)> {
    let text = std::fs::read_to_string(path).unwrap();
    depthhold::params::file::parse(&text)
        .expect("parm")
        .into_iter()
        .map(|a| (a.name, a.value))
        .collect()
}

/// params/nps-auv2.parm with its pitch and yaw model replaced by REMUS's (params/remus100.parm
/// and the daemon's defaults), its robust gain REMUS's, and the gains that scale with m_q
/// scaled to REMUS's m_q: the same tuning for the wrong vehicle. The actuator wiring and the surge numbers stay the
/// vehicle's (they are what a team knows of its own propulsion and fins).
fn wrong_vehicle() -> Vec<(String, f32)> {
    let remus = ParamStore::daemon();
    let mut out = parm(&root().join("../params/nps-auv2.parm"));
    let ratio = remus.get(key::DH_MQ) / 50022.0;
    for (name, value) in out.iter_mut() {
        // DH_CQ too: the file's is set by its own plane's moment, not scaled with m_q.
        if name == "DH_MQ"
            || name == "DH_FS"
            || name == "DH_BR"
            || name == "DH_NRR"
            || name == "DH_CQ"
            || name.starts_with("DH_TH0_")
        {
            *value = remus.get(name.as_str());
        } else if ["DH_K3", "DH_GAMMA", "DH_TH_RADIUS"].contains(&name.as_str()) {
            *value *= ratio;
        }
    }
    out
}

/// The NPS AUV II scenario the identification and the holds fly (seed 3): its plant and
/// sensors (the daemon makes the reference). At ×4: the SITL keeps its pace by the wall clock,
/// so a loaded machine's 10 ms stall is a tenth of a second of the vehicle's at ×10 — in the
/// manoeuvre the fits read and in the sine flown after them (a run beside two busy loops
/// identified a model that flew the sine at 16.5 cm where the same test had given 3.2 cm).
const SPEEDUP: f64 = 4.0;

fn nps_sitl() -> SitlConfig {
    SitlConfig {
        listen: std::net::SocketAddr::from(([127, 0, 0, 1], 0)),
        speedup: SPEEDUP,
        scenario: Some(root().join("scenarios/nps-auv2-sine.toml")),
        seed: Some(3),
        ..SitlConfig::default()
    }
}

/// A SITL of `config` and the daemon beside it with `params`, holding 10 m.
fn spawn(config: SitlConfig, params: &[(String, f32)]) -> Rig {
    let dir = tempfile::tempdir().unwrap();
    let sitl = Sitl::spawn(config).expect("SITL starts");
    let mut all: Vec<(&str, f32)> = params.iter().map(|(n, v)| (n.as_str(), *v)).collect();
    all.extend([("DH_DEPTH", 10.0), ("DH_SURF_PRESS", SURFACE_HPA)]);
    let daemon = depthhold::daemon::run::spawn(crate::daemon_support::daemon_options(
        sitl.local_addr(),
        dir.path(),
        &all,
    ))
    .expect("daemon starts");
    Rig::from_parts(sitl, daemon, dir)
}

fn csv_of(dir: &Path) -> PathBuf {
    std::fs::read_dir(dir.join("logs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| {
            let name = p.file_name().unwrap().to_string_lossy().to_string();
            name.starts_with("depthhold-") && name.ends_with(".csv") && !name.contains("latency")
        })
        .expect("a tick CSV")
}

/// Fly the manoeuvre (DH_IDENT 1, phases of `phase_s`) on `rig` until it ends; whether it
/// completed.
fn fly_manoeuvre(rig: &mut Rig, phase_s: f64) -> bool {
    let said = |r: &Rig, what: &str| r.all_texts().replace(" DH: ", " ").contains(what);
    let before = rig
        .all_texts()
        .replace(" DH: ", " ")
        .matches("identification")
        .count();
    assert_eq!(rig.set_daemon_param("DH_IDENT", 1.0), 1.0);
    rig.wait_until("the manoeuvre's start", Duration::from_secs(10), |r| {
        said(r, "identification: stern, rudder, thrust relays")
    });
    let t1 = rig.sim_time();
    let ended = |r: &Rig| {
        let t = r.all_texts().replace(" DH: ", " ");
        t.matches("identification").count() > before + 1
            && (t.contains("identification done") || t.contains("identification aborted"))
    };
    // Six times the wall time the manoeuvre takes at SPEEDUP, and at least 120 s.
    let limit = Duration::from_secs_f64((6.0 * (3.0 * phase_s + 20.0) / SPEEDUP).max(120.0));
    rig.wait_until("the manoeuvre's end", limit, |r| {
        ended(r) || r.sim_time() > t1 + 3.0 * phase_s + 20.0
    });
    let texts = rig.all_texts().replace(" DH: ", " ");
    // 15 s more (4 s of wall at x4): the daemon's log, flushed every wall second, then
    // holds the manoeuvre's end.
    let t2 = rig.sim_time();
    rig.record_until(t2 + 15.0);
    let last = texts
        .rsplit("identification")
        .next()
        .unwrap_or("")
        .to_string();
    report(&format!(
        "identify: manoeuvre from t = {t1:.0} s: identification{last} (longest wall gap \
         between ticks {:.1} ms)",
        longest_gap(rig.dir.path(), t1) * 1e3
    ));
    last.starts_with(" done")
}

/// The longest wall-clock gap (s) between two ticks of the daemon's CSV in `dir` from vehicle
/// time `from` on (the CSV read while the daemon writes it: a part-written last line is
/// skipped).
fn longest_gap(dir: &Path, from: f64) -> f64 {
    let text = std::fs::read_to_string(csv_of(dir)).unwrap_or_default();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let col = |name: &str| head.iter().position(|h| *h == name);
    let (Some(t), Some(wall)) = (col("t"), col("wall")) else {
        return f64::NAN;
    };
    let ticks: Vec<(f64, f64)> = lines
        .filter_map(|line| {
            let f: Vec<&str> = line.split(',').collect();
            Some((f.get(t)?.parse().ok()?, f.get(wall)?.parse().ok()?))
        })
        .filter(|&(tick, _)| tick >= from)
        .collect();
    ticks
        .windows(2)
        .map(|w| w[1].1 - w[0].1)
        .fold(0.0, f64::max)
}

/// The NPS AUV II's fit options: its restoring moment z_g W (the model file's 0.061 m ×
/// 53 400 N).
fn nps_options() -> depthhold::ident::Options {
    depthhold::ident::Options {
        restoring_nm: Some(0.061 * 53400.0),
        ..Default::default()
    }
}

/// Identify the whole log of `dir` with `opts`, report it under `name` (and keep the CSV as
/// `name`.csv under DEPTHHOLD_IDENT_KEEP).
fn identified(
    dir: &Path,
    name: &str,
    opts: &depthhold::ident::Options,
) -> Result<depthhold::ident::Identified, depthhold::ident::IdentError> {
    let csv = csv_of(dir);
    if let Ok(keep) = std::env::var("DEPTHHOLD_IDENT_KEEP") {
        std::fs::copy(&csv, Path::new(&keep).join(format!("{name}.csv"))).unwrap();
    }
    let samples = depthhold::ident::log::read(&csv).expect("log");
    let id = depthhold::ident::identify(&samples, opts)?;
    report(&format!(
        "identify, {name}:\n{}",
        depthhold::ident::report(&id)
    ));
    Ok(id)
}

/// A fresh SITL and daemon on the wrong model, engaged, the manoeuvre flown and its log
/// fitted: the rig, whether the manoeuvre completed, and the fit. A fit that fails is said and
/// flown once more from the start: on a loaded machine a stall at a speed-up is a long time
/// of the vehicle's with the fins late (CI once, at x10: m_q's restoring term came out of the
/// wrong sign), and the longest wall gap of each manoeuvre is printed to tell.
fn identified_afresh(start: &[(String, f32)]) -> (Rig, bool, depthhold::ident::Identified) {
    let mut failed = None;
    for attempt in 1..=2 {
        let mut rig = engaged(nps_sitl(), start);
        // With a pitch model 6000 times off the hold of the yaw and surge phases may leave
        // the band; the pitch phase is in the log whatever comes after it.
        let completed = fly_manoeuvre(&mut rig, 60.0);
        match identified(rig.dir.path(), "ident", &nps_options()) {
            Ok(id) => return (rig, completed, id),
            Err(e) => {
                report(&format!(
                    "identify: attempt {attempt}: the manoeuvre's log does not fit: {e:?}"
                ));
                failed = Some(e);
            }
        }
    }
    panic!("two manoeuvres on fresh rigs did not fit: {failed:?}");
}

/// Load what was identified into the running daemon (as `param load` of the written .parm
/// would), the gains that scale with m_q scaled from `current`, which follows, as does
/// `flown` (the parameters a fresh daemon on the identified model starts with).
fn load(
    rig: &mut Rig,
    id: &depthhold::ident::Identified,
    current: &mut ParamStore,
    flown: &mut Vec<(String, f32)>,
) {
    // Not holding while the values change one by one (a mix of two models in between).
    rig.set_daemon_param("DH_ENABLE", 0.0);
    let text = depthhold::ident::render_parm(id, Some(current), "test");
    for a in depthhold::params::file::parse(&text).expect("parm") {
        assert_eq!(
            rig.set_daemon_param(&a.name, a.value),
            a.value,
            "{}",
            a.name
        );
        current.set(&a.name, a.value).expect("identified value");
        flown.retain(|(n, _)| *n != a.name);
        flown.push((a.name, a.value));
    }
}

/// Engaged again (DH_ENABLE 1, after [`load`]'s 0: that also clears a failsafe the laws of
/// the wrong model may have latched meanwhile) and settled on 10 m. A failure names the
/// parameters `flown` (what the identification gave: a latch here is theirs to explain).
fn settle(rig: &mut Rig, flown: &[(String, f32)]) {
    let t = rig.sim_time();
    rig.record_until(t + 1.0);
    rig.set_daemon_param("DH_ENABLE", 1.0);
    rig.wait_until("ENGAGED again", crate::daemon_support::ENGAGE_WAIT, |r| {
        r.state() == 1
    });
    let t = rig.sim_time();
    rig.record_until(t + 90.0);
    if let (false, Ok(keep)) = (rig.state() == 1, std::env::var("DEPTHHOLD_IDENT_KEEP")) {
        std::fs::copy(csv_of(rig.dir.path()), Path::new(&keep).join("ident.csv")).unwrap();
    }
    assert_eq!(rig.state(), 1, "{}\nflown with {flown:?}", rig.all_texts());
}

/// RMS (m) of the depth against the reference the daemon logged, on 10 + `amp` sin(0.1 t)
/// over two periods after 60 s on it, and the longest wall-clock gap between two ticks.
fn sine_rms(rig: &mut Rig, amp: f32) -> (f64, f64) {
    for (n, v) in [("DH_TRAJ_AMP", amp), ("DH_TRAJ_OMG", 0.1), ("DH_TRAJ", 1.0)] {
        rig.set_daemon_param(n, v);
    }
    let t0 = rig.sim_time();
    rig.record_until(t0 + 60.0);
    let from = rig.sim_time();
    rig.record_until(from + 126.0);
    let texts = rig.all_texts().replace(" DH: ", " ");
    let rows = rig.stop_daemon();
    if let Ok(dir) = std::env::var("DEPTHHOLD_IDENT_KEEP") {
        static N: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
        let n = N.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let to = Path::new(&dir).join(format!("sine-{n}.csv"));
        std::fs::copy(csv_of(rig.dir.path()), to).unwrap();
    }
    let late: Vec<&crate::daemon_support::CsvRow> = rows
        .iter()
        .filter(|r| r.t >= from && r.state == 1)
        .collect();
    assert!(
        late.len() > 5000,
        "{} rows engaged from {from:.0} s of {}: {texts}",
        late.len(),
        rows.len(),
    );
    let gap = late
        .windows(2)
        .map(|w| w[1].wall - w[0].wall)
        .fold(0.0, f64::max);
    (crate::daemon_support::rms(late.iter().map(|r| r.x1)), gap)
}

/// The offline simulator on `sitl/scenarios/nps-auv2-sine.toml` (10 + 5 sin 0.1 t) with
/// `params` instead of the scenario's: RMS (m).
fn sim_sine(params: Option<&ParamStore>) -> f64 {
    use depthhold_vehicle::scenario::Scenario;
    let s = Scenario::load(&root().join("scenarios/nps-auv2-sine.toml")).expect("scenario");
    let run = match params {
        None => depthhold_sitl::sim::run(&s),
        Some(p) => {
            let mut p = p.clone();
            for key in ["DH_SURF_PRESS", "DH_SPEC_GRAV"] {
                p.set(key, s.control.params.get(key)).expect("calibration");
            }
            depthhold_sitl::sim::run_with(&s, &p)
        }
    };
    let m = run.expect("run").metrics;
    if m.diverged { f64::INFINITY } else { m.rms_m }
}

/// [`spawn`], armed, engaged and 30 s on.
fn engaged(config: SitlConfig, params: &[(String, f32)]) -> Rig {
    let mut rig = spawn(config, params);
    rig.arm(true);
    rig.wait_until("ENGAGED", crate::daemon_support::ENGAGE_WAIT, |r| {
        r.state() == 1
    });
    let t0 = rig.sim_time();
    rig.record_until(t0 + 30.0);
    rig
}

#[test]
fn identified_on_the_nps_auv2_from_remus_parameters_it_holds_as_the_true_ones_do() {
    let _one = serial();
    let start = wrong_vehicle();
    let (mut rig, first, id) = identified_afresh(&start);
    let mut current = ParamStore::daemon();
    let text: String = start.iter().map(|(n, v)| format!("{n} {v}\n")).collect();
    depthhold::params::file::load_str(Path::new("start.parm"), &text, &mut current)
        .expect("start parameters");
    let mut flown = start.clone();
    load(&mut rig, &id, &mut current, &mut flown);
    settle(&mut rig, &flown);
    if !first || id.yaw.is_none() || id.surge.is_none() {
        // Again, now holding with the identified pitch model.
        assert!(fly_manoeuvre(&mut rig, 60.0), "{}", rig.all_texts());
        let id = identified(rig.dir.path(), "ident", &nps_options()).expect("identified");
        assert!(id.yaw.is_some() && id.surge.is_some(), "{:?}", id.skipped);
        load(&mut rig, &id, &mut current, &mut flown);
        settle(&mut rig, &flown);
    }
    drop(rig);
    // Through the SITL over MAVLink, as flown: a fresh daemon on the identified model and a
    // fresh one on the hand-entered true model (params/nps-auv2.parm), each on a fresh SITL
    // engaged at 10 m, fly 10 + 5 sin 0.1 t (sine_rms asserts they stay engaged).
    let mut rig = engaged(nps_sitl(), &flown);
    let (rms_loaded, gap) = sine_rms(&mut rig, 5.0);
    drop(rig);
    let mut rig = engaged(nps_sitl(), &parm(&root().join("../params/nps-auv2.parm")));
    let (rms_true, gap_true) = sine_rms(&mut rig, 5.0);
    report(&format!(
        "identify: 10 + 5 sin 0.1 t through the SITL at x{SPEEDUP}: identified {:.2} cm, \
         hand-entered {:.2} cm (longest wall gaps between ticks {:.1} / {:.1} ms)",
        rms_loaded * 100.0,
        rms_true * 100.0,
        gap * 1e3,
        gap_true * 1e3
    ));
    assert!(
        rms_loaded < 1.5 * rms_true,
        "through the SITL: identified {rms_loaded} m, hand-entered {rms_true} m"
    );
    // The same comparison in the offline simulator (deterministic), with REMUS's model too:
    // flown through the SITL it diverges, and its failsafes would end the flight.
    let mut wrong = ParamStore::daemon();
    let text: String = start.iter().map(|(n, v)| format!("{n} {v}\n")).collect();
    depthhold::params::file::load_str(Path::new("start.parm"), &text, &mut wrong).unwrap();
    let (sim_identified, sim_true, sim_wrong) = (
        sim_sine(Some(&current)),
        sim_sine(None),
        sim_sine(Some(&wrong)),
    );
    report(&format!(
        "identify: 10 + 5 sin 0.1 t in the offline sim: identified {:.2} cm, hand-entered {:.2} cm, REMUS's {:.2} cm",
        sim_identified * 100.0,
        sim_true * 100.0,
        sim_wrong * 100.0
    ));
    assert!(
        sim_identified < 1.5 * sim_true,
        "{sim_identified} vs {sim_true}"
    );
    assert!(
        sim_wrong > 10.0 * sim_identified,
        "{sim_wrong} vs {sim_identified}"
    );
}
