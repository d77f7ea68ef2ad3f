//! `spoutlab dia ...` commands: parsing and dispatch.

use anyhow::Result;
use clap::Subcommand;
use std::path::PathBuf;

#[derive(Subcommand)]
pub enum Command {
    /// Least-squares A, B of [3.3] from runs with the PIV/DIA emulator;
    /// writes calibration/NAME.toml with the runs' cases and seeds.
    Calibrate {
        /// Run directories (each with report.json and piv/ia_truth.csv).
        #[arg(required = true)]
        runs: Vec<PathBuf>,
        #[arg(long)]
        out: PathBuf,
    },
}

/// The command line as typed, program name `spoutlab` (arguments with
/// spaces quoted).
fn command_line() -> String {
    let args = std::env::args().skip(1).map(|a| if a.contains(char::is_whitespace) { format!("'{a}'") } else { a });
    std::iter::once("spoutlab".to_string()).chain(args).collect::<Vec<_>>().join(" ")
}

pub fn run(cmd: Command) -> Result<()> {
    match cmd {
        Command::Calibrate { runs, out } => super::calibration::calibrate(&runs, &out, &command_line()).map(|_| ()),
    }
}
