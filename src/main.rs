//! The `depthhold` command line: a thin layer over the library.

use anyhow::Result;
use clap::{Parser, Subcommand};
use depthhold::params::{self, ParamStore};
use std::path::PathBuf;
use std::process::ExitCode;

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
    /// Print the parameter table, or check a .parm file.
    Params {
        /// Print a Markdown table (the README embeds it).
        #[arg(long)]
        markdown: bool,
        #[command(subcommand)]
        action: Option<ParamsAction>,
    },
}

#[derive(Subcommand)]
enum ParamsAction {
    /// Validate a .parm file: every line parses, every name exists, every value is allowed.
    Check { file: PathBuf },
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("depthhold: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<ExitCode> {
    match cli.command {
        Command::Params {
            markdown,
            action: None,
        } => {
            let defs = ParamStore::daemon().defs();
            let text = if markdown {
                params::render_markdown(defs)
            } else {
                params::render_text(defs)
            };
            print!("{text}");
        }
        Command::Params {
            action: Some(ParamsAction::Check { file }),
            ..
        } => {
            let mut store = ParamStore::daemon();
            params::file::load(&file, &mut store)?;
            println!("{}: ok", file.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}
