//! `serra map` (in progress).

use std::process::ExitCode;

/// Arguments of `serra map`.
#[derive(clap::Args)]
pub struct Args {}

/// Run `serra map`.
pub fn run(_args: Args) -> anyhow::Result<ExitCode> {
    anyhow::bail!("serra map: not built yet")
}
