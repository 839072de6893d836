//! `serra motion` (in progress).

use std::process::ExitCode;

/// Subcommands of `serra motion`.
#[derive(clap::Subcommand)]
pub enum Command {
    /// Placeholder until this part lands.
    Todo,
}

/// Run `serra motion`.
pub fn run(_cmd: Command) -> anyhow::Result<ExitCode> {
    anyhow::bail!("serra motion: not built yet")
}
