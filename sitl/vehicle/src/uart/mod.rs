//! `depthhold-sitl uart`: a serial line between two programs that expect a serial device —
//! ArduSub's SITL on one end (`run_ardusub.sh -P DEV:BAUD`, ArduPilot's `uart:`), the daemon
//! on the other (`depthhold run --connect serial:DEV:BAUD`). Two pseudo-terminals with a relay
//! between them that carries bytes no faster than the baud each way (`line.rs`), so a writer
//! that outruns the line is held back as a real UART holds it: the relay takes from a
//! terminal only what it can send, and the kernel's terminal buffer then refuses the writer.
//! Optional bit errors and lost bytes (a long cable); the companion's end can be unplugged and
//! plugged back (the device disappears and comes back at the same path, as a USB autopilot's
//! does when it reboots) by a line on standard input: `unplug`, `replug`.
//!
//! The two device paths are symbolic links in `--dir` (stable across a replug: a new terminal
//! gets a new `/dev/pts/N`), printed at start: `autopilot PATH` and `companion PATH`. Counters
//! go to `--stats FILE` (JSON, rewritten every wall second) and a line on standard error every
//! `--status-every` seconds.

pub mod line;

use anyhow::{Context, Result};
use line::{Cable, Impairments, LineSpec, Pacer};
use serialport::{SerialPort, TTYPort};
use std::collections::VecDeque;
use std::io::{BufRead, Read, Write};
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// Bytes the line may send back to back after an idle spell (a UART's transmit FIFO).
pub const FIFO: usize = 64;
/// Bytes the relay takes from a terminal ahead of the line; beyond it the writer waits.
pub const QUEUE: usize = 256;
/// Longest sleep of the relay's loop.
const TICK: Duration = Duration::from_micros(500);

/// How to run the line.
#[derive(Debug, Clone)]
pub struct UartOptions {
    pub spec: LineSpec,
    /// Where the two links go.
    pub dir: PathBuf,
    /// JSON counters, rewritten every wall second.
    pub stats: Option<PathBuf>,
    /// Seconds between status lines on standard error (0: none).
    pub status_every: f64,
    pub seed: u64,
    /// Write every byte carried to DIR/autopilot.bin and DIR/companion.bin (by sender), for
    /// a look at what went over the line (e.g. pymavlink's `mavlogdump.py`).
    pub capture: Option<PathBuf>,
}

/// One pseudo-terminal: the relay's master end, the other end's path behind a link. The
/// relay does not hold the other end open: a program that opens it exclusively (as
/// `serialport` does, TIOCEXCL) could not open it again after a reconnect while anyone else
/// held it. While nobody has it open the master reads nothing.
struct Terminal {
    master: TTYPort,
    link: PathBuf,
}

impl Terminal {
    fn open(link: &Path) -> Result<Self> {
        let (mut master, slave) = TTYPort::pair().context("cannot open a pseudo-terminal")?;
        master.set_timeout(Duration::ZERO)?;
        let name = slave
            .name()
            .context("the pseudo-terminal has no device name")?;
        let _ = std::fs::remove_file(link);
        std::os::unix::fs::symlink(&name, link)
            .with_context(|| format!("cannot link {} to {name}", link.display()))?;
        drop(slave);
        Ok(Self {
            master,
            link: link.to_path_buf(),
        })
    }
}

impl Drop for Terminal {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.link);
    }
}

/// One direction: bytes taken from a terminal and not yet on the line.
struct Direction {
    queue: VecDeque<u8>,
    pacer: Pacer,
    cable: Cable,
    /// Bytes carried since the last status line, and since start.
    carried: u64,
    total: u64,
    /// Bytes thrown away because the far end was unplugged.
    discarded: u64,
    out: Vec<u8>,
    capture: Option<std::fs::File>,
}

impl Direction {
    fn new(spec: &LineSpec, seed: u64, capture: Option<std::fs::File>) -> Self {
        Self {
            capture,
            queue: VecDeque::with_capacity(QUEUE),
            pacer: Pacer::new(spec, FIFO),
            cable: Cable::new(spec, seed),
            carried: 0,
            total: 0,
            discarded: 0,
            out: Vec::new(),
        }
    }

    /// Take what fits from `from`, send what the line allows to `to` (`None`: unplugged, the
    /// bytes are lost). Returns whether anything moved.
    fn step(&mut self, now: f64, from: &mut TTYPort, to: Option<&mut TTYPort>) -> bool {
        let mut moved = false;
        let room = QUEUE - self.queue.len();
        if room > 0 {
            let mut buf = [0u8; QUEUE];
            if let Ok(n) = from.read(&mut buf[..room])
                && n > 0
            {
                self.queue.extend(&buf[..n]);
                moved = true;
            }
        }
        let Some(to) = to else {
            self.discarded += self.queue.len() as u64;
            self.queue.clear();
            return moved;
        };
        let n = self.pacer.allowed(now, self.queue.len());
        if n == 0 {
            return moved;
        }
        let bytes: Vec<u8> = self.queue.iter().take(n).copied().collect();
        self.out.clear();
        self.cable.carry(&bytes, &mut self.out);
        // The far end's terminal buffer is full when its reader falls behind: what it did not
        // take stays queued (the line holds back, it does not lose bytes). Only a damaged
        // stretch (the cable lost some of it) is not retried.
        let written = to.write(&self.out).unwrap_or(0);
        let done = if self.out.len() == bytes.len() {
            written
        } else {
            n
        };
        if done == 0 {
            return moved;
        }
        if let Some(f) = self.capture.as_mut() {
            let _ = f.write_all(&self.out[..done.min(self.out.len())]);
        }
        self.queue.drain(..done);
        self.pacer.spend(done);
        self.carried += done as u64;
        self.total += done as u64;
        true
    }

    fn impairments(&self) -> Impairments {
        self.cable.done
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Control {
    Unplug,
    Replug,
}

fn read_controls(tx: mpsc::Sender<Control>) {
    let stdin = std::io::stdin();
    for line in stdin.lock().lines() {
        let Ok(line) = line else { return };
        let c = match line.trim() {
            "unplug" => Control::Unplug,
            "replug" => Control::Replug,
            "" => continue,
            other => {
                eprintln!("uart: unknown command {other:?} (unplug, replug)");
                continue;
            }
        };
        if tx.send(c).is_err() {
            return;
        }
    }
}

/// Run the line until killed.
pub fn run(options: &UartOptions) -> Result<()> {
    std::fs::create_dir_all(&options.dir)
        .with_context(|| format!("cannot create {}", options.dir.display()))?;
    let mut autopilot = Terminal::open(&options.dir.join("autopilot"))?;
    let companion_link = options.dir.join("companion");
    let mut companion = Some(Terminal::open(&companion_link)?);
    let mut out = std::io::stdout().lock();
    writeln!(out, "autopilot {}", autopilot.link.display())?;
    writeln!(out, "companion {}", companion_link.display())?;
    out.flush()?;
    drop(out);

    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || read_controls(tx));
    let spec = options.spec;
    let capture = |name: &str| -> Result<Option<std::fs::File>> {
        let Some(dir) = &options.capture else {
            return Ok(None);
        };
        std::fs::create_dir_all(dir)?;
        let path = dir.join(name);
        Ok(Some(std::fs::File::create(&path).with_context(|| {
            format!("cannot create {}", path.display())
        })?))
    };
    let mut down = Direction::new(&spec, options.seed, capture("autopilot.bin")?);
    let mut up = Direction::new(
        &spec,
        options.seed.wrapping_add(1),
        capture("companion.bin")?,
    );
    let start = Instant::now();
    let mut last_stats = 0.0;
    let mut last_status = 0.0;
    let mut unplugs = 0u32;
    loop {
        match rx.try_recv() {
            Ok(Control::Unplug) if companion.is_some() => {
                companion = None;
                unplugs += 1;
                eprintln!("uart: companion unplugged");
            }
            Ok(Control::Replug) if companion.is_none() => {
                companion = Some(Terminal::open(&companion_link)?);
                eprintln!("uart: companion plugged back");
            }
            _ => {}
        }
        let now = start.elapsed().as_secs_f64();
        let mut moved = down.step(
            now,
            &mut autopilot.master,
            companion.as_mut().map(|c| &mut c.master),
        );
        if let Some(c) = companion.as_mut() {
            moved |= up.step(now, &mut c.master, Some(&mut autopilot.master));
        }
        if now - last_stats >= 1.0 {
            last_stats = now;
            if let Some(path) = &options.stats {
                write_stats(path, now, &spec, &down, &up, companion.is_some(), unplugs)?;
            }
        }
        if options.status_every > 0.0 && now - last_status >= options.status_every {
            eprintln!("{}", status_line(now - last_status, &spec, &down, &up));
            last_status = now;
            down.carried = 0;
            up.carried = 0;
        }
        if !moved {
            std::thread::sleep(TICK);
        }
    }
}

fn status_line(dt: f64, spec: &LineSpec, down: &Direction, up: &Direction) -> String {
    let rate = |n: u64| n as f64 / dt.max(1e-9);
    let share = |n: u64| match spec.bytes_per_s() {
        Some(line) => format!(" ({:.0} %)", 100.0 * rate(n) / line),
        None => String::new(),
    };
    let (d, u) = (down.impairments(), up.impairments());
    format!(
        "uart: autopilot→companion {:.0} B/s{}, companion→autopilot {:.0} B/s{}; bits flipped {}, bytes lost {}",
        rate(down.carried),
        share(down.carried),
        rate(up.carried),
        share(up.carried),
        d.bits_flipped + u.bits_flipped,
        d.bytes_lost + u.bytes_lost,
    )
}

/// Totals since start, for tests and scripts.
fn write_stats(
    path: &Path,
    wall_s: f64,
    spec: &LineSpec,
    down: &Direction,
    up: &Direction,
    plugged: bool,
    unplugs: u32,
) -> Result<()> {
    let json = serde_json::json!({
        "wall_s": wall_s,
        "baud": spec.baud,
        "speedup": spec.speedup,
        "plugged": plugged,
        "unplugs": unplugs,
        "autopilot_to_companion": totals(down),
        "companion_to_autopilot": totals(up),
    });
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, json.to_string())?;
    std::fs::rename(&tmp, path)?;
    Ok(())
}

fn totals(d: &Direction) -> serde_json::Value {
    let i = d.impairments();
    serde_json::json!({
        "bytes": d.total,
        "queued": d.queue.len(),
        "discarded": d.discarded,
        "bits_flipped": i.bits_flipped,
        "bytes_lost": i.bytes_lost,
    })
}
