//! The `depthhold-sitl` command line: a thin layer over the library.

use anyhow::{Context, Result, bail};
use clap::{Args, Parser, Subcommand};
use depthhold::control::Law;
use depthhold::params::ParamStore;
use depthhold_sitl::scenario::Scenario;
use depthhold_sitl::sim::{self, SimRun, report};
use std::path::{Path, PathBuf};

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
        let (name, value) = spec
            .split_once('=')
            .with_context(|| format!("--set {spec:?}: expected NAME=VALUE"))?;
        let name = name.trim();
        let index = params
            .index_of(name)
            .with_context(|| format!("--set {spec:?}: {name} is not a daemon parameter"))?;
        let value: f32 = value
            .trim()
            .parse()
            .with_context(|| format!("--set {spec:?}: {value:?} is not a number"))?;
        values.push((index, value));
    }
    if let Some(law) = c.law {
        values.push((
            params.index_of("DH_LAW").expect("DH_LAW exists"),
            law.param_value() as f32,
        ));
    }
    params
        .set_all(&values)
        .map_err(|e| anyhow::anyhow!("--set/--law: {e}"))?;
    Ok(scenario)
}

fn with_law(params: &ParamStore, law: Law) -> Result<ParamStore> {
    let mut p = params.clone();
    p.set("DH_LAW", law.param_value() as f32)?;
    Ok(p)
}

fn write_outputs(run: &SimRun, out: &Path, stem: &str, plot: bool) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let csv = out.join(format!("{stem}.csv"));
    let file = std::fs::File::create(&csv).with_context(|| csv.display().to_string())?;
    let mut w = std::io::BufWriter::new(file);
    sim::write_csv(&mut w, &run.rows).with_context(|| csv.display().to_string())?;
    let mut written = vec![csv];
    if plot {
        let png = out.join(format!("{stem}.png"));
        sim::plot_run(run, &png)?;
        written.push(png);
    }
    Ok(written)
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
            "{} — seed {}, reference {}",
            scenario.name,
            scenario.seed(),
            runs[0].reference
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
    let run = sim::run(&scenario)?;
    let written = write_outputs(&run, &a.out, &scenario.name, !a.no_plot)?;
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
        sim::law_name(Law::from_param(params.get_int("DH_LAW"))),
        scenario.seed(),
        start.elapsed().as_secs_f64()
    );
    print!("{}", report::sweep_table(&results, &a.sort, a.top));
    Ok(())
}

fn main() -> Result<()> {
    match Cli::parse().command {
        Command::Sim(a) => cmd_sim(&a),
        Command::Sweep(a) => cmd_sweep(&a),
    }
}
