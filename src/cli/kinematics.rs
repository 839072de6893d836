//! `serra kinematics` (in progress).

use std::process::ExitCode;

/// Subcommands of `serra kinematics`.
#[derive(clap::Subcommand)]
pub enum Command {
    /// Placeholder until this part lands.
    Todo,
}

/// Run `serra kinematics`.
pub fn run(_cmd: Command) -> anyhow::Result<ExitCode> {
    anyhow::bail!("serra kinematics: not built yet")
}
