//! `serra vision` (in progress).

use std::process::ExitCode;

/// Subcommands of `serra vision`.
#[derive(clap::Subcommand)]
pub enum Command {
    /// Placeholder until this part lands.
    Todo,
}

/// Run `serra vision`.
pub fn run(_cmd: Command) -> anyhow::Result<ExitCode> {
    anyhow::bail!("serra vision: not built yet")
}
