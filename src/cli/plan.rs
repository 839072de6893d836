//! `serra plan` (in progress).

use std::process::ExitCode;

/// Arguments of `serra plan`.
#[derive(clap::Args)]
pub struct Args {}

/// Run `serra plan`.
pub fn run(_args: Args) -> anyhow::Result<ExitCode> {
    anyhow::bail!("serra plan: not built yet")
}
