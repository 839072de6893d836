//! `serra vision calibrate`: camera calibration with the laser pointer.

use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `serra vision calibrate`.
#[derive(clap::Args)]
pub struct CalibrateArgs {
    /// Output camera file (TOML).
    #[arg(long)]
    pub out: PathBuf,
}

/// Run `serra vision calibrate`.
pub fn run(_a: CalibrateArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("serra vision calibrate: not built yet")
}
