//! `serra sim` (in progress).

use std::process::ExitCode;

/// Arguments of `serra sim`.
#[derive(clap::Args)]
pub struct Args {}

/// Run `serra sim`.
pub fn run(_args: Args) -> anyhow::Result<ExitCode> {
    anyhow::bail!("serra sim: not built yet")
}
