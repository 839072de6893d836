//! `serra calibrate` (in progress).

use std::process::ExitCode;

/// Subcommands of `serra calibrate`.
#[derive(clap::Subcommand)]
pub enum Command {
    /// Placeholder until this part lands.
    Todo,
}

/// Run `serra calibrate`.
pub fn run(_cmd: Command) -> anyhow::Result<ExitCode> {
    anyhow::bail!("serra calibrate: not built yet")
}
