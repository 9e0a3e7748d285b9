//! The parameter file survives what a companion computer does to it, with the real `depthhold`
//! binary against a scripted vehicle on loopback: SIGKILLs at random instants while a ground
//! station writes at 100 Hz never leave it torn, empty or holding a value that was never
//! acknowledged, and leave no temporary files behind; a full disk and a read-only file keep
//! the old file, the change in memory, and tell the ground station.
//!
//! `DEPTHHOLD_KILLS` sets the number of kills (default [`DEFAULT_KILLS`]; the README's
//! Reliability row is measured with 1000).

use crate::support::*;
use depthhold::params::key;
use depthhold::params::{ParamStore, file};
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const DEFAULT_KILLS: usize = 100;

fn spawn(url: &str, params: &Path, logs: &Path) -> Child {
    Command::new(daemon_bin())
        .args(["run", "--connect", url, "--params"])
        .arg(params)
        .arg("--log")
        .arg(logs)
        .env("RUST_LOG", "warn")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("start depthhold")
}

/// Every STATUSTEXT since `from`, chunks joined.
fn texts(v: &FakeVehicle, from: usize) -> String {
    v.received_since(from, statustext).concat()
}

/// Wait until the STATUSTEXTs since `from` contain `needle`.
async fn wait_text(v: &FakeVehicle, from: usize, needle: &str) -> String {
    let deadline = Instant::now() + LIMIT;
    loop {
        let all = texts(v, from);
        if all.contains(needle) {
            return all;
        }
        assert!(
            Instant::now() < deadline,
            "no STATUSTEXT with {needle:?}: {all}"
        );
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
}

async fn set_and_ack(v: &FakeVehicle, name: &str, value: f32) -> usize {
    let m = v.mark();
    v.send_as_gcs(param_set(name, value));
    let (acked, ..) = v.wait_msg("PARAM_VALUE", m, value_of(name)).await;
    assert_eq!(acked, value, "the change is applied in memory");
    m
}

/// Start the daemon on `params` and change DH_K1 to 3 where the file cannot take it: the
/// change is acknowledged and the failure said; the vehicle, the daemon and what it said.
async fn unsaved_change(params: &Path, logs: &Path) -> (FakeVehicle, Child, String) {
    let v = FakeVehicle::start().await;
    let m = v.mark();
    let child = spawn(&v.url(), params, logs);
    v.wait_msg("the daemon up", m, |_| Some(())).await;
    let m = set_and_ack(&v, "DH_K1", 3.0).await;
    let said = wait_text(&v, m, "kept in memory").await;
    (v, child, said)
}

/// Once the cause is gone, the next change (DH_K1 4) is saved, and said so.
async fn saved_again(v: &FakeVehicle, params: &Path) {
    let m = set_and_ack(v, "DH_K1", 4.0).await;
    wait_text(v, m, "saved again").await;
    assert_eq!(k1_of(params), 4.0);
}

fn k1_of(path: &Path) -> f32 {
    let mut s = ParamStore::daemon();
    file::load(path, &mut s).unwrap_or_else(|e| panic!("{e}"));
    s.get(key::DH_K1)
}

fn stop(mut child: Child) {
    let _ = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status();
    let deadline = Instant::now() + LIMIT;
    while child.try_wait().unwrap().is_none() {
        assert!(Instant::now() < deadline, "depthhold did not stop");
        std::thread::sleep(Duration::from_millis(10));
    }
    assert!(child.wait().unwrap().success(), "exit status");
}

fn temps(dir: &Path) -> usize {
    std::fs::read_dir(dir)
        .unwrap()
        .filter_map(Result::ok)
        .filter(|e| e.file_name().to_string_lossy().starts_with(".dh.parm.tmp"))
        .count()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn kills_at_random_instants_never_tear_the_parameter_file() {
    let kills: usize = std::env::var("DEPTHHOLD_KILLS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(DEFAULT_KILLS);
    let dir = tempdir();
    let params = dir.path().join("dh.parm");
    let logs = tempdir();
    std::fs::write(&params, "DH_K1 0.5\n").unwrap();
    let v = FakeVehicle::start().await;
    // The kill instants: a fixed xorshift sequence, 0–600 ms after the daemon is up (its
    // logger saves at most every 200 ms).
    let mut rng: u64 = 2005;
    let mut next_ms = move || {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        rng % 600
    };
    // Every value the file may hold: the first, and each one the daemon acknowledged.
    let mut acked = vec![0.5f32];
    let (mut sent, mut mid_save, mut states) = (0u32, 0usize, std::collections::BTreeSet::new());
    let started = Instant::now();
    for kill in 0..kills {
        let m = v.mark();
        let mut child = Guard(spawn(&v.url(), &params, logs.path()));
        v.wait_msg("the daemon up", m, |_| Some(())).await;
        let run_for = Duration::from_millis(next_ms());
        let t0 = Instant::now();
        loop {
            sent += 1;
            v.send_as_gcs(param_set("DH_K1", 0.5 + sent as f32 * 1e-4));
            if t0.elapsed() >= run_for {
                break;
            }
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
        child.0.kill().unwrap(); // SIGKILL: no clean-up of any kind
        let _ = child.0.wait();
        mid_save += usize::from(temps(dir.path()) > 0);
        // What the daemon had sent before it died is in the vehicle's socket: let it land.
        tokio::time::sleep(Duration::from_millis(20)).await;
        acked.extend(
            v.received_since(m, value_of("DH_K1"))
                .into_iter()
                .map(|a| a.0),
        );
        let text = read(&params);
        assert!(!text.trim().is_empty(), "kill {kill}: the file is empty");
        let mut s = ParamStore::daemon();
        file::load(&params, &mut s).unwrap_or_else(|e| panic!("kill {kill}: {e}\n{text}"));
        let k1 = s.get(key::DH_K1);
        assert!(
            acked.contains(&k1),
            "kill {kill}: the file holds DH_K1 {k1}, which was never acknowledged"
        );
        states.insert(k1.to_bits());
    }
    // The next start removes what the last kill left.
    let m = v.mark();
    let child = spawn(&v.url(), &params, logs.path());
    v.wait_msg("the daemon up", m, |_| Some(())).await;
    assert_eq!(temps(dir.path()), 0, "temporary files left behind");
    stop(child);
    report(&format!(
        "{kills} SIGKILLs in {:.0} s: {sent} PARAM_SETs at 100 Hz, {} acknowledged; the file \
         parsed every time and held an acknowledged value ({} distinct); {mid_save} kills \
         landed mid-save (a temporary file beside it), all removed by the next start",
        started.elapsed().as_secs_f64(),
        acked.len() - 1,
        states.len()
    ));
    assert!(
        states.len() > kills / 4,
        "the file hardly changed: {}",
        states.len()
    );
}

/// Kills the child if the test panics before it does.
struct Guard(Child);

impl Drop for Guard {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_read_only_file_is_kept_and_the_change_lives_in_memory() {
    let dir = tempdir();
    let params = dir.path().join("dh.parm");
    let old = "# the operator's, locked\nDH_K1 2\n";
    std::fs::write(&params, old).unwrap();
    std::fs::set_permissions(&params, std::fs::Permissions::from_mode(0o444)).unwrap();
    let (v, child, said) = unsaved_change(&params, &dir.path().join("logs")).await;
    assert!(said.contains("read-only"), "{said}");
    assert_eq!(read(&params), old, "the file is untouched");
    // Unlocked, the next change is saved and said so.
    std::fs::set_permissions(&params, std::fs::Permissions::from_mode(0o644)).unwrap();
    saved_again(&v, &params).await;
    stop(child);
}

/// A tmpfs of a few pages mounted for the test, unmounted at the end.
struct SmallDisk(PathBuf);

impl Drop for SmallDisk {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.0).status();
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_full_disk_keeps_the_old_file_and_the_change_in_memory() {
    let dir = tempdir();
    let mount = dir.path().join("small");
    std::fs::create_dir(&mount).unwrap();
    let out = Command::new("mount")
        .args(["-t", "tmpfs", "-o", "size=64k", "tmpfs"])
        .arg(&mount)
        .output();
    let mounted = matches!(&out, Ok(o) if o.status.success());
    if !mounted {
        let why = out.map_or_else(
            |e| e.to_string(),
            |o| String::from_utf8_lossy(&o.stderr).trim().to_string(),
        );
        report(&format!(
            "SKIPPED: cannot mount a tmpfs here to fill ({why}); the full-disk case did not run"
        ));
        return;
    }
    let _disk = SmallDisk(mount.clone());
    let params = mount.join("dh.parm");
    let old = "DH_K1 2\n";
    std::fs::write(&params, old).unwrap();
    // Fill what is left.
    let filler = mount.join("filler");
    {
        use std::io::Write as _;
        let mut f = std::fs::File::create(&filler).unwrap();
        let block = [0u8; 4096];
        while f.write_all(&block).and_then(|()| f.sync_all()).is_ok() {}
    }
    let (v, child, said) = unsaved_change(&params, &dir.path().join("logs")).await;
    assert!(said.contains("No space left"), "{said}");
    assert_eq!(read(&params), old, "the old file, intact");
    assert_eq!(temps(&mount), 0, "the failed temporary file is removed");
    // Space again: the next change is saved.
    std::fs::remove_file(&filler).unwrap();
    saved_again(&v, &params).await;
    stop(child);
}
