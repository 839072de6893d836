//! `serra fixtures`: rendered image fixtures with ground truth.
//!
//! `serra fixtures generate --out DIR --seed N --count K` writes images
//! `img_0000.jpg` .. with their ground truth (`img_0000.json`); every
//! fourth index also gets a laser-off twin (`img_0003_laser_off.jpg`).
//! Image i depends only on the seed and i, so a larger `--count` extends a
//! set and `--start` renders any slice of it. `--style holdout` renders
//! other pots, leaves and light than the committed set's, for judging the
//! detector on a look it was not tuned on.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use serra_motion::scenario::Scenario;
use serra_motion::RobotModel;
use serra_vision::camera_model::CameraModel;
use serra_vision::render::pallets::{fixture_frames, SetSpec, Style};

use super::input_error;

/// Subcommands of `serra fixtures`.
#[derive(clap::Subcommand)]
pub enum Command {
    /// Render a deterministic set of images with ground truth JSON.
    Generate(GenerateArgs),
}

/// Arguments of `serra fixtures generate`.
#[derive(clap::Args)]
pub struct GenerateArgs {
    /// Output directory (created if missing).
    #[arg(long)]
    pub out: PathBuf,
    /// Seed of the set.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Number of fixture indices to render (pairs count once).
    #[arg(long, default_value_t = 40)]
    pub count: u64,
    /// First index (to extend or slice a set).
    #[arg(long, default_value_t = 0)]
    pub start: u64,
    /// Image width (px).
    #[arg(long, default_value_t = 800)]
    pub width: u32,
    /// Image height (px).
    #[arg(long, default_value_t = 600)]
    pub height: u32,
    /// Scenario file (JSON) to take pallets from, cycled; default: generated pallets.
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Camera file (TOML or JSON); default: the nominal camera.
    #[arg(long)]
    pub camera: Option<PathBuf>,
    /// Robot file (TOML); default: the nominal robot.
    #[arg(long)]
    pub robot: Option<PathBuf>,
    /// Write lossless PNG images instead of JPEG.
    #[arg(long)]
    pub png: bool,
    /// The look: `standard` (the committed fixtures') or `holdout` (white,
    /// grey and blue pots, plain rounder leaves, other lamps).
    #[arg(long, default_value = "standard")]
    pub style: String,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// Run `serra fixtures`.
pub fn run(cmd: Command) -> anyhow::Result<ExitCode> {
    match cmd {
        Command::Generate(a) => generate(a),
    }
}

fn generate(a: GenerateArgs) -> anyhow::Result<ExitCode> {
    if a.width < 64 || a.height < 48 || a.width > 8192 || a.height > 8192 {
        return Err(input_error(format!(
            "--width/--height {}x{}: must be between 64x48 and 8192x8192",
            a.width, a.height
        )));
    }
    let style = Style::from_name(&a.style)
        .ok_or_else(|| input_error(format!("--style {}: expected standard or holdout", a.style)))?;
    if a.count == 0 {
        return Err(input_error("--count must be at least 1"));
    }
    let scenario = match &a.scenario {
        Some(p) => {
            let s = Scenario::from_file(p).map_err(|e| input_error(e.to_string()))?;
            if s.pallets.is_empty() {
                return Err(input_error(format!(
                    "scenario {}: has no pallets",
                    p.display()
                )));
            }
            Some(s)
        }
        None => None,
    };
    let camera = match &a.camera {
        Some(p) => CameraModel::from_file(p).map_err(|e| input_error(e.to_string()))?,
        None => CameraModel::nominal(),
    };
    let robot = match &a.robot {
        Some(p) => RobotModel::from_toml_file(p).map_err(|e| input_error(e.to_string()))?,
        None => RobotModel::nominal(),
    };
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create output directory {}", a.out.display()))?;
    let spec = SetSpec {
        seed: a.seed,
        width: a.width,
        height: a.height,
        camera,
        robot,
        scenario,
        png: a.png,
        style,
    };
    let bar = if a.quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(a.count)
    };
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} images [{elapsed_precise} < {eta}]")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let mut files = 0usize;
    let mut bytes = 0usize;
    for i in a.start..a.start + a.count {
        let frames = fixture_frames(&spec, i).with_context(|| format!("rendering image {i}"))?;
        for f in frames {
            let img = a.out.join(&f.file);
            std::fs::write(&img, &f.bytes)
                .with_context(|| format!("cannot write {}", img.display()))?;
            f.truth
                .write(&a.out.join(format!("{}.json", f.stem)))
                .context("writing ground truth")?;
            files += 1;
            bytes += f.bytes.len();
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    println!(
        "wrote {files} images ({:.2} MB) with ground truth to {}",
        bytes as f64 / 1e6,
        a.out.display()
    );
    Ok(ExitCode::SUCCESS)
}
