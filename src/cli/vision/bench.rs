//! `serra vision bench`: the detector against a FarmBot-style baseline.

use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `serra vision bench`.
#[derive(clap::Args)]
pub struct BenchArgs {
    /// Images or folders.
    #[arg(required = true)]
    pub images: Vec<PathBuf>,
}

/// Run `serra vision bench`.
pub fn run(_a: BenchArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("serra vision bench: not built yet")
}
