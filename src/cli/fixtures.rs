//! `serra fixtures` (in progress).

use std::process::ExitCode;

/// Subcommands of `serra fixtures`.
#[derive(clap::Subcommand)]
pub enum Command {
    /// Placeholder until this part lands.
    Todo,
}

/// Run `serra fixtures`.
pub fn run(_cmd: Command) -> anyhow::Result<ExitCode> {
    anyhow::bail!("serra fixtures: not built yet")
}
