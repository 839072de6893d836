//! `serra vision`: evaluation against ground truth, camera calibration with
//! the laser pointer, and the speed benchmark; plus the helpers `serra
//! detect` and `serra map` share (image lists, poses, the base mapping).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::Value;
use serra_motion::kinematics::Position;
use serra_motion::RobotModel;
use serra_vision::camera_model::{CameraModel, CameraView};

use super::input_error;

mod bench;
mod calibrate;
mod eval;
mod intrinsics;
mod white_balance;

/// Subcommands of `serra vision`.
#[derive(clap::Subcommand)]
pub enum Command {
    /// Score the detector against ground truth.
    ///
    /// Recall, precision, centre and canopy-radius errors and the laser
    /// spot error against the ground-truth JSON beside each image.
    Eval(eval::EvalArgs),
    /// Calibrate the camera with the laser pointer.
    ///
    /// Intrinsics from chessboard images, the mount on link 2 and the pixel
    /// scale from laser-spot views at known poses.
    Calibrate(calibrate::CalibrateArgs),
    /// Time the detector against a baseline.
    ///
    /// A FarmBot-style pipeline on the same images, one thread each.
    Bench(bench::BenchArgs),
    /// Measure the cell's light colour from a grey reference.
    ///
    /// The gains (R:G:B) that make a grey card, a white label or the bench
    /// in a region of an image grey, for `serra detect --white-balance`.
    WhiteBalance(white_balance::WhiteBalanceArgs),
}

/// Run `serra vision`.
pub fn run(cmd: Command) -> anyhow::Result<ExitCode> {
    match cmd {
        Command::Eval(a) => eval::run(a),
        Command::Calibrate(a) => calibrate::run(a),
        Command::Bench(a) => bench::run(a),
        Command::WhiteBalance(a) => white_balance::run(a),
    }
}

/// Default rim plane (base-frame x, mm) when nothing better is known: the
/// bench of the built-in scenario (-620) plus a 110 mm pot.
pub const DEFAULT_RIM_X: f64 = -510.0;

/// Files given, with folders expanded to their PNG/JPEG files (sorted).
/// A path that does not exist is kept, so that it is reported per file.
pub fn expand_images(paths: &[PathBuf]) -> anyhow::Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for p in paths {
        if p.is_dir() {
            let mut v: Vec<PathBuf> = std::fs::read_dir(p)
                .with_context(|| format!("cannot list {}", p.display()))
                .map_err(|e| input_error(format!("{e:#}")))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|f| is_image(f) && !is_laser_off(f))
                .collect();
            v.sort();
            out.extend(v);
        } else {
            out.push(p.clone());
        }
    }
    if out.is_empty() {
        return Err(input_error(
            "no images given (folders had no PNG/JPEG files)",
        ));
    }
    Ok(out)
}

/// A PNG or JPEG by its extension.
pub fn is_image(p: &Path) -> bool {
    matches!(
        p.extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref(),
        Some("png" | "jpg" | "jpeg")
    )
}

/// The laser-off partner frame of a pair (`*_laser_off.*`), not a view.
pub fn is_laser_off(p: &Path) -> bool {
    p.file_stem()
        .and_then(|s| s.to_str())
        .map(|s| s.ends_with("_laser_off"))
        .unwrap_or(false)
}

/// Parse `U1,U2,U3`.
pub fn parse_pose(s: &str) -> anyhow::Result<[f64; 3]> {
    super::numbers(s, ',').map_err(|e| match e {
        super::NumbersError::Count => {
            input_error(format!("--pose {s:?}: expected three commands U1,U2,U3"))
        }
        super::NumbersError::NotANumber(k, t) => {
            input_error(format!("--pose {s:?}: u{} = {t:?} is not a number", k + 1))
        }
    })
}

/// The light's colour to undo, as `serra detect`, `serra map` and `serra
/// vision eval` take it.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct LightArgs {
    /// Gains R:G:B that undo the colour of the cell's light, measured with
    /// `serra vision white-balance` (e.g. under LED grow lights).
    #[arg(long, value_name = "R:G:B")]
    pub white_balance: Option<String>,
}

impl LightArgs {
    /// The gains, or an input error naming what is wrong.
    pub fn gains(&self) -> anyhow::Result<Option<[f64; 3]>> {
        self.white_balance
            .as_deref()
            .map(parse_white_balance)
            .transpose()
    }
}

/// `--white-balance R:G:B`: the three channel gains, each checked by
/// `WhiteBalance::new` (finite, within its range).
pub fn parse_white_balance(s: &str) -> anyhow::Result<[f64; 3]> {
    let g = super::numbers(s, ':').map_err(|e| match e {
        super::NumbersError::Count => {
            input_error(format!("--white-balance {s:?}: expected three gains R:G:B"))
        }
        super::NumbersError::NotANumber(_, t) => {
            input_error(format!("--white-balance {s:?}: {t:?} is not a number"))
        }
    })?;
    serra_vision::detect::white_balance::WhiteBalance::new(g)
        .map_err(|e| input_error(format!("--white-balance {s:?}: {e}")))?;
    Ok(g)
}

/// The sidecar JSON of an image (same stem, `.json`), if present.
pub fn sidecar_path(image: &Path) -> PathBuf {
    image.with_extension("json")
}

/// The robot commands in an image's sidecar JSON (`pose.commands`), if the
/// sidecar exists. A sidecar that is not JSON or lacks the field is an error
/// naming it.
pub fn sidecar_pose(image: &Path) -> anyhow::Result<Option<[f64; 3]>> {
    let p = sidecar_path(image);
    if !p.is_file() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(&p)
        .with_context(|| format!("cannot read {}", p.display()))
        .map_err(|e| input_error(format!("{e:#}")))?;
    let v: Value = serde_json::from_str(&text)
        .map_err(|e| input_error(format!("{}: not JSON: {e}", p.display())))?;
    let c = v.pointer("/pose/commands").or_else(|| v.get("commands"));
    let Some(c) = c else {
        return Ok(None);
    };
    let arr: Option<Vec<f64>> = c
        .as_array()
        .map(|a| a.iter().filter_map(Value::as_f64).collect());
    match arr {
        Some(a) if a.len() == 3 => Ok(Some([a[0], a[1], a[2]])),
        _ => Err(input_error(format!(
            "{}: pose.commands must be three numbers",
            p.display()
        ))),
    }
}

/// Read a camera file (TOML or JSON camera model).
pub fn load_camera(path: &Path) -> anyhow::Result<CameraModel> {
    CameraModel::from_file(path).map_err(|e| input_error(e.to_string()))
}

/// Pixels to the base frame for one image: the camera (scaled to the image
/// size) at the pose of the robot commands, and the rim plane.
#[derive(Debug, Clone)]
pub struct BaseMapper {
    /// The camera placed at the image's pose.
    pub view: CameraView,
    /// The rim plane (base-frame x, mm).
    pub rim_x: f64,
}

impl BaseMapper {
    /// The mapper for a camera, robot commands and image size.
    pub fn new(
        cam: &CameraModel,
        robot: &RobotModel,
        u: [f64; 3],
        size: (u32, u32),
        rim_x: f64,
    ) -> anyhow::Result<Self> {
        let cam = if (cam.intrinsics.width, cam.intrinsics.height) == size {
            *cam
        } else {
            cam.scaled_to(size.0, size.1)
        };
        let view = cam
            .view_for_commands(robot, u)
            .map_err(|e| input_error(format!("pose {u:?}: {e}")))?;
        Ok(Self { view, rim_x })
    }

    /// The detector's parameters for the image: `base` set up for this
    /// view and its rim plane (see `DetectParams::for_view`), the laser
    /// beam between the planes `beam_x`.
    pub fn detect_params(
        &self,
        base: &serra_vision::detect::DetectParams,
        pot_diameter_mm: f64,
        beam_x: (f64, f64),
        patterns: &[serra_vision::pallet::PotGrid],
    ) -> serra_vision::detect::DetectParams {
        base.clone()
            .for_view(&self.view, self.rim_x, pot_diameter_mm, beam_x, patterns)
    }

    /// A pixel to the base-frame point on the rim plane.
    pub fn rim_point(&self, px: [f64; 2]) -> Option<Position> {
        self.view.pixel_to_plane(px, self.rim_x)
    }
}

/// A progress bar on stderr (hidden when stderr is not a terminal).
pub fn progress(n: u64, what: &str) -> ProgressBar {
    let bar = ProgressBar::new(n);
    if let Ok(style) = ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} {elapsed}") {
        bar.set_style(style.progress_chars("=> "));
    }
    bar.set_message(what.to_string());
    bar
}
