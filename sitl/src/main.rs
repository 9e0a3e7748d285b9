//! The `depthhold-sitl` command line: a thin layer over the library.

use clap::Parser;

#[derive(Parser)]
#[command(
    name = "depthhold-sitl",
    version,
    about = "Simulated REMUS 100 AUV for depthhold"
)]
struct Cli {}

fn main() {
    let _ = Cli::parse();
}
