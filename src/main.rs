//! The `depthhold` command line: a thin layer over the library.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use depthhold::daemon::run::{self, RunOptions, Stats};
use depthhold::link::url::ConnectUrl;
use depthhold::params::{self, ParamStore};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;

#[derive(Parser)]
#[command(
    name = "depthhold",
    version,
    about = "Adaptive backstepping depth hold for AUVs over MAVLink"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run the depth-hold daemon beside the autopilot.
    Run(RunArgs),
    /// Print the parameter table, or check a .parm file.
    Params {
        /// Print the table's rows as Markdown.
        #[arg(long, conflicts_with = "doc")]
        markdown: bool,
        /// Print docs/parameters.md: the Markdown table with its prose.
        #[arg(long)]
        doc: bool,
        #[command(subcommand)]
        action: Option<ParamsAction>,
    },
    /// Fit the vehicle's pitch, surge and yaw models to a tick CSV of `depthhold run` (best
    /// one flown with DH_IDENT 1) and write a .parm to load.
    Identify(IdentifyArgs),
    /// Draw a run's tick CSV (and its .tlog) as one PNG and print a summary: depth against
    /// the reference, error, pitch, stern plane, d̂ and Θ̂, the supervisor's state. Drawn by
    /// `depthhold-sitl plot` (installed beside depthhold: the daemon links no plotting
    /// library); the arguments are passed on.
    Plot {
        /// The tick CSV (logs/depthhold-*.csv).
        log: PathBuf,
        /// The PNG to write (default: the log's name with .png).
        #[arg(long)]
        out: Option<PathBuf>,
        /// The stern plane's travel (deg), for its limit line and saturation share.
        #[arg(long, default_value_t = 15.0)]
        fin_max: f64,
    },
}

#[derive(clap::Args)]
struct IdentifyArgs {
    /// The tick CSV (logs/depthhold-*.csv).
    log: PathBuf,
    /// The .parm to write.
    #[arg(long, value_name = "FILE", default_value = "identified.parm")]
    out: PathBuf,
    /// The hydrostatic restoring moment z_g W - z_b B (N m): sets the scale of m_q.
    #[arg(long, value_name = "N_M")]
    restoring: Option<f64>,
    /// m_q (kg m^2), when known instead of the restoring moment.
    #[arg(long, value_name = "KG_M2")]
    mq: Option<f64>,
    /// The fins' first-order lag between the logged command and the fin (s).
    #[arg(long, value_name = "S", default_value_t = 0.1)]
    fin_lag: f64,
    /// The fins' slew limit (deg/s); 0 = none.
    #[arg(long, value_name = "DEG_S", default_value_t = 0.0)]
    fin_rate: f64,
    /// Width of the smoothing kernel of the derivatives, twice its standard deviation (s);
    /// by default a tenth of the stern relay's half-period (0.5 s without a relay).
    #[arg(long, value_name = "S")]
    window: Option<f64>,
    /// The parameters the run flew with: the gains that scale with m_q are rescaled, and
    /// the written file is checked against them.
    #[arg(long, value_name = "FILE")]
    params: Option<PathBuf>,
}

#[derive(clap::Args)]
struct RunArgs {
    /// The autopilot link: udpin:ADDR:PORT, udpout:HOST:PORT, tcpin:ADDR:PORT,
    /// tcpout:HOST:PORT or serial:DEVICE:BAUD.
    #[arg(long, value_name = "URL")]
    connect: ConnectUrl,
    /// Parameter file (MAVProxy format); created with the defaults when missing.
    #[arg(long, value_name = "FILE", default_value = "depthhold.parm")]
    params: PathBuf,
    /// Our MAVLink component id (191 and 194 are taken on BlueOS).
    #[arg(long, value_name = "N", default_value_t = depthhold::link::messages::DAEMON_COMPID)]
    compid: u8,
    /// Directory of the per-run logs (tick CSV, latency CSV, .tlog).
    #[arg(long, value_name = "DIR", default_value = "logs")]
    log: PathBuf,
    /// Size budget of the log directory's depthhold-* files (MB): the oldest runs are removed,
    /// and this run's files rotated once to NAME.1, to stay within it.
    #[arg(long, value_name = "MB", default_value_t = depthhold::daemon::run::DEFAULT_LOG_MAX_MB,
          value_parser = clap::value_parser!(u64).range(1..))]
    log_max_mb: u64,
    /// Keep parameter changes in memory only; never write the parameter file.
    #[arg(long)]
    no_save: bool,
    /// Also log everything received to a .tlog (as DH_LOG_TLOG = 1).
    #[arg(long)]
    tlog: bool,
    /// MAVLink 2 signing (every kind of link): the key file — 32 bytes, 64 hex digits, or a
    /// passphrase on its first line (hashed as MAVProxy's `signing setup`); mode 600.
    #[arg(long, value_name = "FILE")]
    signing_key: Option<PathBuf>,
}

#[derive(Subcommand)]
enum ParamsAction {
    /// Validate a .parm file: every line parses, every name exists, every value is allowed.
    Check { file: PathBuf },
}

fn main() -> ExitCode {
    match run_cli(Cli::parse()) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("depthhold: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run_cli(cli: Cli) -> Result<ExitCode> {
    match cli.command {
        Command::Run(args) => run_daemon(args),
        Command::Identify(args) => identify(args),
        Command::Plot { log, out, fin_max } => plot(&log, out.as_deref(), fin_max),
        Command::Params {
            markdown,
            doc,
            action: None,
        } => {
            let defs = ParamStore::daemon().defs();
            let text = if doc {
                params::render_document(defs)
            } else if markdown {
                params::render_markdown(defs)
            } else {
                params::render_text(defs)
            };
            print!("{text}");
            Ok(ExitCode::SUCCESS)
        }
        Command::Params {
            action: Some(ParamsAction::Check { file }),
            ..
        } => {
            let mut store = ParamStore::daemon();
            params::file::load(&file, &mut store)?;
            println!("{}: ok", file.display());
            Ok(ExitCode::SUCCESS)
        }
    }
}

/// `depthhold plot`: `depthhold-sitl plot` beside this executable (or on PATH) does it.
fn plot(log: &std::path::Path, out: Option<&std::path::Path>, fin_max: f64) -> Result<ExitCode> {
    let beside = std::env::current_exe()
        .ok()
        .and_then(|e| e.parent().map(|d| d.join("depthhold-sitl")))
        .filter(|p| p.is_file());
    let program = beside.unwrap_or_else(|| PathBuf::from("depthhold-sitl"));
    let mut cmd = std::process::Command::new(&program);
    cmd.arg("plot")
        .arg(log)
        .arg("--fin-max")
        .arg(fin_max.to_string());
    if let Some(out) = out {
        cmd.arg("--out").arg(out);
    }
    let status = cmd.status().map_err(|e| {
        anyhow::anyhow!(
            "depthhold plot draws with depthhold-sitl (the lab's binary, which has the plotting library the daemon does not link), not found beside {} nor on PATH ({e}): build it (`cargo build --release -p depthhold-sitl`) or run `depthhold-sitl plot LOG`",
            std::env::current_exe().map_or_else(|_| "depthhold".into(), |p| p.display().to_string())
        )
    })?;
    Ok(if status.success() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

fn identify(args: IdentifyArgs) -> Result<ExitCode> {
    use depthhold::ident;
    let samples = ident::log::read(&args.log)?;
    let opts = ident::Options {
        restoring_nm: args.restoring,
        mq: args.mq,
        fin_lag_s: args.fin_lag,
        fin_rate: args.fin_rate.to_radians(),
        window_s: args.window,
    };
    let id = ident::identify(&samples, &opts)?;
    print!("{}", ident::report(&id));
    let current = match &args.params {
        Some(path) => {
            let mut store = ParamStore::daemon();
            params::file::load(path, &mut store)?;
            Some(store)
        }
        None => None,
    };
    let text = ident::render_parm(&id, current.as_ref(), &args.log.display().to_string());
    // What is written must load: over the run's parameters (or the defaults), every value
    // within its range and every cross rule kept.
    let mut check = current.unwrap_or_else(ParamStore::daemon);
    params::file::load_str(&args.out, &text, &mut check)
        .context("the identified values do not load")?;
    std::fs::write(&args.out, text)
        .with_context(|| format!("cannot write {}", args.out.display()))?;
    println!("wrote {}", args.out.display());
    Ok(ExitCode::SUCCESS)
}

fn run_daemon(args: RunArgs) -> Result<ExitCode> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .with_writer(std::io::stderr)
        .init();
    let opts = RunOptions {
        params_path: args.params,
        compid: args.compid,
        log_dir: args.log,
        log_max_mb: args.log_max_mb,
        save: !args.no_save,
        tlog: args.tlog,
        signing_key: args.signing_key,
        ..RunOptions::new(args.connect)
    };
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("cannot start the runtime")?;
    rt.block_on(async {
        // Listen for the signals before anything starts, so an early SIGTERM is not fatal.
        let stop = stop_signal()?;
        run::run(opts, Arc::new(Stats::default()), stop).await?;
        anyhow::Ok(())
    })?;
    Ok(ExitCode::SUCCESS)
}

/// A future that completes on SIGINT or SIGTERM (registered now, inside the runtime).
fn stop_signal() -> Result<impl std::future::Future<Output = ()>> {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{SignalKind, signal};
        let mut term = signal(SignalKind::terminate()).context("cannot listen for SIGTERM")?;
        let mut int = signal(SignalKind::interrupt()).context("cannot listen for SIGINT")?;
        Ok(async move {
            tokio::select! {
                _ = int.recv() => {}
                _ = term.recv() => {}
            }
        })
    }
    #[cfg(not(unix))]
    {
        Ok(async {
            let _ = tokio::signal::ctrl_c().await;
        })
    }
}
