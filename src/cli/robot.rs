//! `serra robot` (in progress).

use std::process::ExitCode;

/// Arguments of `serra robot`.
#[derive(clap::Args)]
pub struct Args {}

/// Run `serra robot`.
pub fn run(_args: Args) -> anyhow::Result<ExitCode> {
    anyhow::bail!("serra robot: not built yet")
}
