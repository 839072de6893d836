//! `serra detect` (in progress).

use std::process::ExitCode;

/// Arguments of `serra detect`.
#[derive(clap::Args)]
pub struct Args {}

/// Run `serra detect`.
pub fn run(_args: Args) -> anyhow::Result<ExitCode> {
    anyhow::bail!("serra detect: not built yet")
}
