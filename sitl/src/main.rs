//! The `depthhold-sitl` command line: a thin layer over the library.

mod bench;

use anyhow::{Context, Result, bail};
use clap::{Args, Parser, Subcommand};
use depthhold::control::Law;
use depthhold::params::ParamStore;
use depthhold::params::key;
use depthhold_sitl::demo::{self, DemoConfig, status::StatusLine};
use depthhold_sitl::sim::{self, SimRun, report};
use depthhold_sitl::study::overrides::parse_one;
use depthhold_vehicle::scenario::Scenario;
use depthhold_vehicle::serve::{JsonConfig, JsonPhysics, Sitl, SitlConfig};
use std::io::{IsTerminal, Write as _};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

#[derive(Parser)]
#[command(
    name = "depthhold-sitl",
    version,
    about = "Simulated REMUS 100 AUV for depthhold"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Fly a scenario offline: the daemon's controller and estimator on the simulated plant.
    Sim(SimArgs),
    /// Fly every combination of a parameter grid on a scenario and rank them.
    Sweep(SweepArgs),
    /// Be an ArduSub autopilot on a REMUS-like vehicle for MAVLink clients (UDP server).
    Serve(ServeArgs),
    /// Be the physics of a real ArduSub SITL (`sim_vehicle.py -v ArduSub --model JSON:IP`).
    JsonPhysics(JsonPhysicsArgs),
    /// The main job: the SITL and the depthhold daemon over MAVLink on loopback UDP, armed
    /// by a ground station; dive to 10 m, hold, follow 10 + 2 sin(0.1 t); summary, CSV, PNG.
    Demo(DemoArgs),
    /// Measure the daemon on loopback against the SITL: tick latency, CPU share, memory.
    Bench(BenchArgs),
    /// Regenerate the report docs/reproduction.md: the Monte-Carlo robustness study (500
    /// perturbed vehicles per law), its figures, its worst draws as scenario files, a ramp's end.
    Reproduce(ReproduceArgs),
    /// The backstepping loop linearised about level flight at each speed: its modes (pole,
    /// damping ratio, natural frequency), the least damped first.
    Modes(ModesArgs),
    /// A serial line between two pseudo-terminals at a baud (ArduSub's `-P DEV:BAUD` on one
    /// end, `depthhold run --connect serial:DEV:BAUD` on the other); prints the two paths.
    /// `unplug` / `replug` on standard input take the companion's device away and back.
    Uart(UartArgs),
    /// Draw a `depthhold run` tick CSV (and its .tlog beside it) as one PNG and print a
    /// summary (what `depthhold plot` runs).
    Plot(PlotArgs),
}

#[derive(Args)]
struct PlotArgs {
    /// The tick CSV (logs/depthhold-*.csv).
    log: PathBuf,
    /// The PNG to write (default: the log's name with .png).
    #[arg(long)]
    out: Option<PathBuf>,
    /// The stern plane's travel (deg), for its limit line and saturation share.
    #[arg(long, default_value_t = 15.0)]
    fin_max: f64,
}

fn cmd_plot(a: &PlotArgs) -> Result<()> {
    let log = depthhold_sitl::runlog::read(&a.log)?;
    print!("{}", depthhold_sitl::runlog::summary(&log, a.fin_max));
    let out = a.out.clone().unwrap_or_else(|| a.log.with_extension("png"));
    depthhold_sitl::runlog::plot::plot(&log, a.fin_max, &out)?;
    println!("plot: {}", out.display());
    Ok(())
}

#[derive(Args)]
struct UartArgs {
    /// Bits per second each way (8N1: baud / 10 bytes a second); 0 = unlimited, like USB.
    #[arg(long, default_value_t = 57_600)]
    baud: u32,
    /// Vehicle seconds per wall second of the autopilot on the line (its `-s`): the line
    /// then carries speedup × baud per wall second.
    #[arg(long, default_value_t = 1.0, value_parser = parse_speedup)]
    speedup: f64,
    /// Chance of each bit arriving flipped (e.g. 1e-5, a long cable).
    #[arg(long, default_value_t = 0.0, value_parser = parse_chance)]
    bit_errors: f64,
    /// Chance of each byte being lost.
    #[arg(long, default_value_t = 0.0, value_parser = parse_chance)]
    byte_loss: f64,
    /// Directory of the two device links `autopilot` and `companion` (default: a new one
    /// under the temporary directory).
    #[arg(long)]
    dir: Option<PathBuf>,
    /// Write the line's counters here as JSON, every wall second.
    #[arg(long)]
    stats: Option<PathBuf>,
    /// Seconds between status lines on standard error (0: none).
    #[arg(long, default_value_t = 10.0)]
    status_every: f64,
    /// Seed of the bit errors and losses.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Write every byte carried to DIR/autopilot.bin and DIR/companion.bin (by sender).
    #[arg(long)]
    capture: Option<PathBuf>,
}

fn parse_speedup(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && (0.01..=1000.0).contains(&v) => Ok(v),
        _ => Err(format!("{s:?}: want a speed-up from 0.01 to 1000")),
    }
}

fn parse_chance(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if (0.0..=1.0).contains(&v) => Ok(v),
        _ => Err(format!("{s:?}: want a probability from 0 to 1")),
    }
}

fn cmd_uart(a: &UartArgs) -> Result<()> {
    let dir = a.dir.clone().unwrap_or_else(|| {
        std::env::temp_dir().join(format!("depthhold-uart-{}", std::process::id()))
    });
    depthhold_vehicle::uart::run(&depthhold_vehicle::uart::UartOptions {
        spec: depthhold_vehicle::uart::line::LineSpec {
            baud: a.baud,
            speedup: a.speedup,
            bit_error_rate: a.bit_errors,
            byte_loss: a.byte_loss,
        },
        dir,
        stats: a.stats.clone(),
        status_every: a.status_every,
        seed: a.seed,
        capture: a.capture.clone(),
    })
}

#[derive(Args)]
struct ModesArgs {
    #[command(flatten)]
    common: Common,
    /// Speeds (m/s) to linearise at: DH_U0 is set to each (default: the scenario's DH_U0).
    #[arg(long, value_delimiter = ',')]
    speed: Vec<f64>,
    /// Depth held (m).
    #[arg(long, default_value_t = 10.0)]
    depth: f64,
    /// Print every mode, not only the oscillating ones below 5 rad/s.
    #[arg(long)]
    all: bool,
}

#[derive(Args)]
struct ReproduceArgs {
    /// Directory of the figures and files; the report is written beside it as DIR.md.
    #[arg(long, default_value = "docs/reproduction")]
    out: PathBuf,
    /// A reduced set (12 vehicles per law) in well under a minute: for checking, not for
    /// publishing.
    #[arg(long)]
    quick: bool,
    /// Worker threads (default: every core). Results do not depend on it.
    #[arg(long, value_parser = clap::value_parser!(u16).range(1..))]
    jobs: Option<u16>,
    /// Daemon parameter every run takes after its own (repeatable; not DH_LAW nor DH_U0, the
    /// study's own variables): a gain study over the whole evidence. Give --out too, or it
    /// replaces docs/reproduction.
    #[arg(long = "set", value_name = "NAME=VALUE")]
    set: Vec<String>,
}

#[derive(Args)]
struct BenchArgs {
    /// The depthhold binary (default: the one beside this executable).
    #[arg(long)]
    daemon: Option<PathBuf>,
    /// Wall seconds measured, after the hold has started.
    #[arg(long, default_value_t = 30.0)]
    seconds: f64,
    /// DH_RATE_HZ of the daemon.
    #[arg(long, default_value_t = 50)]
    rate: u32,
    /// DH_OUT_MODE of the daemon: 0 three DO_SET_SERVOs per tick, 2 one message per tick
    /// (the SITL takes it as depthhold-watchdog.lua does).
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u8).range(0..=2))]
    mode: u8,
    /// One line of JSON instead of text.
    #[arg(long)]
    json: bool,
}

/// What both `sim` and `sweep` take.
#[derive(Args)]
struct Common {
    /// Scenario file (sitl/scenarios/*.toml).
    scenario: PathBuf,
    /// Depth law: backstepping, linearized or pid (default: the scenario's DH_LAW).
    #[arg(long, value_parser = parse_law_arg)]
    law: Option<Law>,
    /// Daemon parameter override, applied after the scenario's (repeatable).
    #[arg(long = "set", value_name = "NAME=VALUE")]
    set: Vec<String>,
    /// Seed of the plant, sensor and disturbance noise (default: the scenario's).
    #[arg(long)]
    seed: Option<u64>,
}

#[derive(Args)]
struct SimArgs {
    #[command(flatten)]
    common: Common,
    /// Directory for <name>.csv and <name>.png.
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// End with one line of JSON holding the metrics.
    #[arg(long)]
    json: bool,
    /// Fly all three laws on the same scenario and seed and compare them.
    #[arg(long)]
    compare: bool,
    /// Write no PNG.
    #[arg(long)]
    no_plot: bool,
}

#[derive(Args)]
struct SweepArgs {
    #[command(flatten)]
    common: Common,
    /// NAME=v1,v2,… (repeatable; every combination is flown).
    #[arg(long, value_name = "NAME=V1,V2,...", required = true)]
    grid: Vec<String>,
    /// Metric to sort by, smallest first.
    #[arg(long, default_value = "rms_m", value_parser = clap::builder::PossibleValuesParser::new(sim::SORT_KEYS))]
    sort: String,
    /// Rows to print.
    #[arg(long, default_value_t = 20)]
    top: usize,
}

fn parse_law_arg(s: &str) -> Result<Law, String> {
    sim::parse_law(s).ok_or_else(|| format!("{s:?}: expected backstepping, linearized or pid"))
}

/// The scenario with the command line's seed, law and overrides applied.
fn prepare(c: &Common) -> Result<Scenario> {
    let mut scenario = Scenario::load(&c.scenario)?;
    if let Some(seed) = c.seed {
        scenario.set_seed(seed);
    }
    let params = &mut scenario.control.params;
    let mut values = Vec::new();
    for spec in &c.set {
        let (_, index, value) = parse_one(params, spec)?;
        values.push((index, value));
    }
    if let Some(law) = c.law {
        values.push((key::DH_LAW.index(), law.param_value() as f32));
    }
    params
        .set_all(&values)
        .map_err(|e| anyhow::anyhow!("--set/--law: {e}"))?;
    Ok(scenario)
}

fn with_law(params: &ParamStore, law: Law) -> Result<ParamStore> {
    let mut p = params.clone();
    p.set(key::DH_LAW, law.param_value() as f32)?;
    Ok(p)
}

/// The run's CSV and, with `plot`, its PNG, drawn on another thread meanwhile.
fn write_outputs(run: &SimRun, out: &Path, stem: &str, plot: bool) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let csv = out.join(format!("{stem}.csv"));
    let png = out.join(format!("{stem}.png"));
    std::thread::scope(|s| {
        let drawn = plot.then(|| s.spawn(|| sim::plot_run(run, &png)));
        let file = std::fs::File::create(&csv).with_context(|| csv.display().to_string())?;
        let mut w = std::io::BufWriter::new(file);
        sim::write_csv(&mut w, &run.rows)
            .and_then(|()| w.flush())
            .with_context(|| csv.display().to_string())?;
        let mut written = vec![csv.clone()];
        if let Some(drawn) = drawn {
            join_plot(drawn, &png)?;
            written.push(png.clone());
        }
        Ok(written)
    })
}

/// A run whose CSV is written while it flies (`sim::run_with_csv`), then its PNG. The CSV is
/// written beside its name and renamed once whole: a run that fails leaves the last good
/// CSV of that name as it was.
fn fly_with_outputs(scenario: &Scenario, out: &Path, plot: bool) -> Result<(SimRun, Vec<PathBuf>)> {
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let csv = out.join(format!("{}.csv", scenario.name));
    let partial = out.join(format!(".{}.csv.partial", scenario.name));
    let file = std::fs::File::create(&partial).with_context(|| partial.display().to_string())?;
    let flown = sim::run_with_csv(scenario, &scenario.control.params, &mut &file);
    drop(file);
    let run = match flown {
        Ok(run) => run,
        Err(e) => {
            let _ = std::fs::remove_file(&partial);
            return Err(match e {
                sim::SimError::Csv(_) => anyhow::Error::new(e).context(csv.display().to_string()),
                other => other.into(),
            });
        }
    };
    std::fs::rename(&partial, &csv).with_context(|| csv.display().to_string())?;
    let mut written = vec![csv];
    if plot {
        let png = out.join(format!("{}.png", scenario.name));
        sim::plot_run(&run, &png)?;
        written.push(png);
    }
    Ok((run, written))
}

fn join_plot(
    drawn: std::thread::ScopedJoinHandle<'_, Result<(), sim::PlotError>>,
    png: &Path,
) -> Result<()> {
    drawn
        .join()
        .map_err(|_| anyhow::anyhow!("{}: the plot failed", png.display()))??;
    Ok(())
}

fn cmd_modes(a: &ModesArgs) -> Result<()> {
    let scenario = prepare(&a.common)?;
    let base = &scenario.control.params;
    let speeds = if a.speed.is_empty() {
        vec![f64::from(base.get(key::DH_U0))]
    } else {
        a.speed.clone()
    };
    for speed in speeds {
        let mut params = base.clone();
        params
            .set(key::DH_U0, speed as f32)
            .map_err(|e| anyhow::anyhow!("DH_U0 {speed}: {e}"))?;
        let an = depthhold_sitl::study::stability::analyse(&scenario.vehicle, &params, a.depth)?;
        println!(
            "u0 {speed:.2} m/s: trim pitch {:.2}°, stern {:.2}° (at the operating point {:.2}°{}), d̂ {:+.4} m/s, depth error {:.2e} m, residual {:.1e}; slowest decay {:.3} 1/s",
            an.trim.pitch_rad.to_degrees(),
            an.trim.stern_rad.to_degrees(),
            an.state.stern_rad.to_degrees(),
            if an.fin_within_limit {
                ""
            } else {
                ", AT THE LIMIT"
            },
            an.d_hat,
            an.depth_error,
            an.residual,
            an.decay_rate()
        );
        let mut modes = an.modes.clone();
        modes.sort_by(|x, y| x.zeta().total_cmp(&y.zeta()));
        for m in modes
            .iter()
            .filter(|m| a.all || (m.oscillates() && m.im > 0.0 && m.omega_n() < 5.0))
        {
            println!(
                "    s = {:+.4} {:+.4}i   ζ {:.3}   ω_n {:.3} rad/s",
                m.re,
                m.im,
                m.zeta(),
                m.omega_n()
            );
        }
    }
    Ok(())
}

fn cmd_sim(a: &SimArgs) -> Result<()> {
    let scenario = prepare(&a.common)?;
    if a.compare {
        let laws = [Law::Backstepping, Law::Linearised, Law::Pid];
        let mut runs = Vec::new();
        for law in laws {
            let params = with_law(&scenario.control.params, law)?;
            let run = sim::run_with(&scenario, &params)?;
            let stem = format!("{}-{}", scenario.name, sim::law_name(law));
            write_outputs(&run, &a.out, &stem, !a.no_plot)?;
            runs.push(run);
        }
        println!(
            "{} — seed {}, {}",
            scenario.name,
            scenario.seed(),
            runs[0].followed()
        );
        print!("{}", report::compare_table(&runs));
        if !a.no_plot {
            let png = a.out.join(format!("{}-compare.png", scenario.name));
            sim::plot_compare(&runs, &png)?;
            println!(
                "wrote {} and per-law CSV/PNG in {}",
                png.display(),
                a.out.display()
            );
        }
        if a.json {
            let map: serde_json::Map<String, serde_json::Value> = runs
                .iter()
                .map(|r| (sim::law_name(r.law).to_string(), report::json(r)))
                .collect();
            println!("{}", serde_json::Value::Object(map));
        }
        return Ok(());
    }
    let (run, written) = fly_with_outputs(&scenario, &a.out, !a.no_plot)?;
    println!("{}", report::summary(&run));
    let names: Vec<String> = written.iter().map(|p| p.display().to_string()).collect();
    println!("  wrote {}", names.join(", "));
    if a.json {
        println!("{}", report::json(&run));
    }
    Ok(())
}

fn cmd_sweep(a: &SweepArgs) -> Result<()> {
    let scenario = prepare(&a.common)?;
    let params = &scenario.control.params;
    let axes = a
        .grid
        .iter()
        .map(|g| sim::parse_grid(g, params))
        .collect::<Result<Vec<_>, _>>()
        .map_err(anyhow::Error::msg)?;
    let points: usize = axes.iter().map(|x| x.values.len()).product();
    if points > 20_000 {
        bail!("the grid has {points} points; at most 20000");
    }
    let start = std::time::Instant::now();
    let results = sim::sweep(&scenario, params, &axes, &a.sort)?;
    println!(
        "{} — law {}, seed {}: {points} runs in {:.1} s",
        scenario.name,
        sim::law_name(Law::from_param(params.get_int(key::DH_LAW))),
        scenario.seed(),
        start.elapsed().as_secs_f64()
    );
    print!("{}", report::sweep_table(&results, &a.sort, a.top));
    Ok(())
}

#[derive(Args)]
struct ServeArgs {
    /// UDP address to serve on; every peer that sends to it is a client.
    #[arg(long, default_value = "127.0.0.1:14550")]
    listen: SocketAddr,
    /// Simulated time per wall-clock time.
    #[arg(long, default_value_t = 1.0)]
    speedup: f64,
    /// Scenario file: plant, environment, sensors and initial state (its vehicle part).
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Vehicle parameter file (.parm) loaded at start.
    #[arg(long)]
    params: Option<PathBuf>,
    /// Seed of every random stream (default: the scenario's, else 0).
    #[arg(long)]
    seed: Option<u64>,
    /// Stop after this many simulated seconds (default: run until stopped).
    #[arg(long)]
    duration: Option<f64>,
    /// Wall seconds between status lines on stderr (0: none).
    #[arg(long, default_value_t = 10.0)]
    status_every: f64,
}

#[derive(Args)]
struct JsonPhysicsArgs {
    /// UDP address ArduPilot sends its servo packets to (port 9002 for instance 0).
    #[arg(long, default_value = "127.0.0.1:9002")]
    listen: SocketAddr,
    /// Scenario file: plant, environment and initial state (its vehicle part).
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// SITL parameter file (.parm): the SIM_ channel map and scales.
    #[arg(long)]
    params: Option<PathBuf>,
    /// Seed of the plant's random streams (default: the scenario's, else 0).
    #[arg(long)]
    seed: Option<u64>,
    /// Wall seconds between status lines on stderr (0: none).
    #[arg(long, default_value_t = 10.0)]
    status_every: f64,
    /// CSV of the physics' true state, a row every 20 ms of physics time.
    #[arg(long, value_name = "FILE")]
    log: Option<PathBuf>,
    /// UDP address of the control channel: `truth`, `get NAME`, `set NAME VALUE`.
    #[arg(long, value_name = "ADDR")]
    control: Option<SocketAddr>,
    /// A restarted ArduPilot (a reboot) finds the vehicle where it was, physics time running
    /// on, instead of a new vehicle at the surface.
    #[arg(long)]
    keep_on_restart: bool,
}

#[derive(Args)]
struct DemoArgs {
    /// Simulated time per wall-clock time.
    #[arg(long, default_value_t = 10.0)]
    speedup: f64,
    /// Simulated seconds from the SITL's boot to the end.
    #[arg(long, default_value_t = 180.0)]
    duration: f64,
    /// Directory for demo.csv, demo.png and the daemon's files (demo-daemon/).
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// Depth law: backstepping, linearized or pid.
    #[arg(long, default_value = "backstepping", value_parser = parse_law_arg)]
    law: Law,
    /// Seed of the SITL's sensor and plant noise.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Daemon parameter the ground station sets by PARAM_SET before arming (repeatable).
    #[arg(long = "set", value_name = "NAME=VALUE")]
    set: Vec<String>,
}

fn cmd_demo(a: &DemoArgs) -> Result<ExitCode> {
    let table = ParamStore::daemon();
    let mut sets = Vec::new();
    for spec in &a.set {
        let (name, _, value) = parse_one(&table, spec)?;
        sets.push((name.to_string(), value));
    }
    let config = DemoConfig {
        speedup: a.speedup,
        duration_s: a.duration,
        out: a.out.clone(),
        law: a.law,
        seed: a.seed,
        sets,
    };
    let stdout = std::io::stdout();
    let tty = stdout.is_terminal();
    println!(
        "depthhold-sitl demo: {} law, {} simulated s at x{} (about {:.0} s of wall time)",
        sim::law_name(a.law),
        a.duration,
        a.speedup,
        a.duration / a.speedup
    );
    let outcome = demo::run(&config, StatusLine::new(stdout, tty))?;
    println!();
    print!("{}", outcome.report());
    Ok(if outcome.success() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

/// Sleep in short slices until `period` passed or `done` says stop; false if `done` did.
fn sleep_unless(period: Duration, mut done: impl FnMut() -> bool) -> bool {
    let end = Instant::now() + period;
    while Instant::now() < end {
        if done() {
            return false;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    true
}

fn cmd_serve(a: &ServeArgs) -> Result<()> {
    let sitl = Sitl::spawn(SitlConfig {
        listen: a.listen,
        speedup: a.speedup,
        scenario: a.scenario.clone(),
        params: a.params.clone(),
        seed: a.seed,
        ..SitlConfig::default()
    })?;
    println!(
        "depthhold-sitl: ArduSub-like vehicle (sysid 1, compid 1) on udp {} at {}x",
        sitl.local_addr(),
        a.speedup
    );
    let limit = a.duration.map(Duration::from_secs_f64);
    let status = Duration::from_secs_f64(if a.status_every > 0.0 {
        a.status_every
    } else {
        3600.0
    });
    let finished = || !sitl.is_running() || limit.is_some_and(|l| sitl.sim_time() >= l);
    let report = || {
        let (sent, dropped) = sitl.datagrams();
        eprintln!(
            "depthhold-sitl: sim {:.1} s, achieved {:.2}x (asked {}x, {:.0} ms given up), \
             {sent} datagrams sent, {dropped} dropped",
            sitl.sim_time().as_secs_f64(),
            sitl.achieved_speedup(),
            a.speedup,
            sitl.lag_given_up().as_secs_f64() * 1e3,
        );
    };
    while sleep_unless(status, finished) && !finished() {
        if a.status_every > 0.0 {
            report();
        }
    }
    report();
    if let Some(why) = sitl.failure() {
        bail!("{why}");
    }
    sitl.stop();
    Ok(())
}

fn cmd_json_physics(a: &JsonPhysicsArgs) -> Result<()> {
    let physics = JsonPhysics::spawn(JsonConfig {
        listen: a.listen,
        scenario: a.scenario.clone(),
        params: a.params.clone(),
        seed: a.seed,
        log: a.log.clone(),
        control: a.control,
        keep_on_restart: a.keep_on_restart,
        ..JsonConfig::default()
    })?;
    println!(
        "depthhold-sitl json-physics: REMUS physics on udp {}, waiting for ArduPilot servo packets",
        physics.local_addr()
    );
    if let Some(c) = physics.control_addr() {
        println!("depthhold-sitl json-physics: control channel on udp {c}");
    }
    let period = Duration::from_secs_f64(if a.status_every > 0.0 {
        a.status_every
    } else {
        3600.0
    });
    loop {
        std::thread::sleep(period);
        if a.status_every > 0.0 {
            eprintln!(
                "json-physics: {} frames, physics {:.1} s, depth {:.2} m, {} resets, {} ignored",
                physics.frames(),
                physics.physics_time().as_secs_f64(),
                physics.depth(),
                physics.resets(),
                physics.ignored()
            );
        }
    }
}

fn main() -> Result<ExitCode> {
    match Cli::parse().command {
        Command::Sim(a) => cmd_sim(&a).map(|()| ExitCode::SUCCESS),
        Command::Sweep(a) => cmd_sweep(&a).map(|()| ExitCode::SUCCESS),
        Command::Serve(a) => cmd_serve(&a).map(|()| ExitCode::SUCCESS),
        Command::JsonPhysics(a) => cmd_json_physics(&a).map(|()| ExitCode::SUCCESS),
        Command::Bench(a) => cmd_bench(&a).map(|()| ExitCode::SUCCESS),
        Command::Demo(a) => cmd_demo(&a),
        Command::Reproduce(a) => cmd_reproduce(&a).map(|()| ExitCode::SUCCESS),
        Command::Modes(a) => cmd_modes(&a).map(|()| ExitCode::SUCCESS),
        Command::Uart(a) => cmd_uart(&a).map(|()| ExitCode::SUCCESS),
        Command::Plot(a) => cmd_plot(&a).map(|()| ExitCode::SUCCESS),
    }
}

fn cmd_reproduce(a: &ReproduceArgs) -> Result<()> {
    let jobs = a.jobs.map_or_else(
        || std::thread::available_parallelism().map_or(1, usize::from),
        usize::from,
    );
    let overrides = depthhold_sitl::study::overrides::Overrides::parse(&a.set)?;
    let started = Instant::now();
    let written = depthhold_sitl::study::reproduce(&depthhold_sitl::study::Options {
        out: a.out.clone(),
        quick: a.quick,
        jobs,
        overrides,
    })?;
    println!(
        "wrote {} and {} files under {} in {:.1} s ({jobs} jobs)",
        written.report.display(),
        written.files.len(),
        a.out.display(),
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

fn cmd_bench(a: &BenchArgs) -> Result<()> {
    let daemon = match &a.daemon {
        Some(p) => p.clone(),
        None => std::env::current_exe()?
            .parent()
            .context("no directory of this executable")?
            .join("depthhold"),
    };
    if !daemon.exists() {
        bail!(
            "{} not found: build it (cargo build --release -p depthhold) or pass --daemon",
            daemon.display()
        );
    }
    let report = bench::run(&bench::BenchConfig {
        daemon,
        seconds: a.seconds,
        rate_hz: a.rate,
        out_mode: a.mode,
    })?;
    if a.json {
        println!("{}", report.json());
    } else {
        println!("{}", report.text(a.rate));
    }
    Ok(())
}
