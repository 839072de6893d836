//! `serra vision calibrate`: the camera's mount on link 2 from known
//! targets seen at several robot poses, against the simulated camera
//! (`--simulate`) or from an observations file of the real one.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use serra_motion::kinematics::Position;
use serra_motion::RobotModel;
use serra_vision::calibration::{self, TargetObservation};
use serra_vision::camera_model::CameraModel;

use super::load_camera;
use crate::cli::input_error;

/// Arguments of `serra vision calibrate`.
#[derive(clap::Args)]
pub struct CalibrateArgs {
    /// Starting camera file (TOML); default: the nominal camera.
    #[arg(long)]
    pub camera: Option<PathBuf>,
    /// Output camera file (TOML).
    #[arg(long)]
    pub out: PathBuf,
    /// Observations CSV: `u1,u2,u3,u,v,x,y,z` per line (robot commands,
    /// the target's pixel, its base-frame position in mm).
    #[arg(long, conflicts_with = "simulate")]
    pub observations: Option<PathBuf>,
    /// Calibrate against the simulated camera: render empty pots with a
    /// camera whose mount is perturbed by these amounts, then recover it.
    #[arg(long)]
    pub simulate: bool,
    /// Mount perturbation of the simulated camera: dx3,dy3,dz3 (mm),dyaw (deg).
    #[arg(long, default_value = "6,-4,3,1.5", allow_hyphen_values = true)]
    pub perturb: String,
    /// Image width of the simulated frames (height keeps 4:3).
    #[arg(long, default_value_t = 640)]
    pub width: u32,
    /// Folder of chessboard views (PNG/JPEG) for the intrinsics (OpenCV
    /// calibrateCamera); without it the intrinsics stay as in --camera.
    /// Runs before the mount step, which then uses them.
    #[arg(long)]
    pub chessboard: Option<PathBuf>,
    /// The chessboard's inner corners, COLSxROWS.
    #[arg(long, default_value = "9x6")]
    pub board: String,
    /// The chessboard's square side (mm).
    #[arg(long, default_value_t = 25.0)]
    pub square_mm: f64,
    /// Also fit the r^6 distortion term (k3; needs many wide views).
    #[arg(long)]
    pub with_k3: bool,
    /// Prove the intrinsics step: render chessboard views through a camera
    /// whose intrinsics differ from the starting one (fx +3 %, fy +2.8 %,
    /// cx +7 px, cy -5 px, k1 -0.02, k2 +0.01; 640 x 480) and recover them.
    #[arg(long, conflicts_with = "chessboard")]
    pub simulate_chessboard: bool,
    /// Write the simulated chessboard views into this folder (PNG).
    #[arg(long, requires = "simulate_chessboard")]
    pub save_views: Option<PathBuf>,
}

fn read_observations(path: &std::path::Path) -> anyhow::Result<Vec<TargetObservation>> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read {}", path.display()))
        .map_err(|e| input_error(format!("{e:#}")))?;
    let mut out = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') || line.starts_with('u') {
            continue;
        }
        let v: Result<Vec<f64>, _> = line.split(',').map(|t| t.trim().parse::<f64>()).collect();
        match v {
            Ok(v) if v.len() == 8 && v.iter().all(|x| x.is_finite()) => {
                out.push(TargetObservation {
                    commands: [v[0], v[1], v[2]],
                    pixel: [v[3], v[4]],
                    target: Position::new(v[5], v[6], v[7]),
                })
            }
            _ => {
                return Err(input_error(format!(
                    "{} line {}: expected u1,u2,u3,u,v,x,y,z",
                    path.display(),
                    n + 1
                )))
            }
        }
    }
    Ok(out)
}

/// Run `serra vision calibrate`.
pub fn run(a: CalibrateArgs) -> anyhow::Result<ExitCode> {
    let start = match &a.camera {
        Some(p) => load_camera(p)?,
        None => CameraModel::nominal(),
    };
    let board = if a.chessboard.is_some() || a.simulate_chessboard {
        Some(
            serra_vision::intrinsics::Chessboard::parse(&a.board, a.square_mm)
                .map_err(|e| input_error(format!("--board/--square-mm: {e}")))?,
        )
    } else {
        None
    };
    let start = match (&a.chessboard, &board) {
        (Some(dir), Some(b)) => super::intrinsics::from_folder(&start, dir, b, a.with_k3)?,
        (None, Some(b)) => {
            super::intrinsics::simulate(&start, b, a.with_k3, a.save_views.as_deref())?
        }
        _ => start,
    };
    let robot = RobotModel::nominal();
    let model = if a.simulate {
        let d: Vec<f64> = a
            .perturb
            .split(',')
            .map(|t| t.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .ok()
            .filter(|v: &Vec<f64>| v.len() == 4)
            .ok_or_else(|| {
                input_error(format!("--perturb {:?}: expected dx,dy,dz,dyaw", a.perturb))
            })?;
        if !(160..=4096).contains(&a.width) {
            return Err(input_error(format!(
                "--width {}: expected 160..4096",
                a.width
            )));
        }
        let (w, h) = (a.width, a.width * 3 / 4);
        let start = start.scaled_to(w, h);
        let mut truth = start;
        for (o, dk) in truth.mount.offset_mm.iter_mut().zip(&d) {
            *o += dk;
        }
        truth.mount.yaw_deg += d[3];
        let poses = calibration::survey_poses(&start, &robot);
        let r = calibration::calibrate_with_renderer(&truth, &start, &robot, &poses)?;
        println!(
            "poses {}, observations {}, rms {:.3} px, max {:.3} px",
            poses.len(),
            r.fit.observations,
            r.fit.rms_px,
            r.fit.max_px
        );
        println!(
            "mount offset error after calibration: {:.3}, {:.3}, {:.3} mm; yaw {:.4} deg",
            r.offset_err_mm[0], r.offset_err_mm[1], r.offset_err_mm[2], r.yaw_err_deg
        );
        println!(
            "scale: {:.4} mm/px at the bench, {:.4} mm/px 200 mm above it",
            r.scales.0, r.scales.1
        );
        if !r.laser_height_err_mm.is_empty() {
            println!(
                "laser spot height on the bench minus the bench: {:?} mm",
                r.laser_height_err_mm
            );
        }
        r.fit.model
    } else {
        let Some(p) = &a.observations else {
            if board.is_some() {
                // The intrinsics alone: the mount stays as it was.
                let text = start.to_toml_string();
                std::fs::write(&a.out, text)
                    .with_context(|| format!("cannot write {}", a.out.display()))?;
                println!("camera file written: {}", a.out.display());
                return Ok(ExitCode::SUCCESS);
            }
            return Err(input_error(
                "give --observations FILE or --simulate (the mount), --chessboard DIR or --simulate-chessboard (the intrinsics)",
            ));
        };
        let obs = read_observations(p)?;
        let fit = calibration::fit_mount_robust(&start, &robot, &obs)
            .map_err(|e| input_error(e.to_string()))?;
        println!(
            "observations {}, rms {:.3} px, max {:.3} px; mount offset {:?} mm, yaw {:.4} deg",
            fit.observations,
            fit.rms_px,
            fit.max_px,
            fit.model.mount.offset_mm,
            fit.model.mount.yaw_deg
        );
        fit.model
    };
    let text = model.to_toml_string();
    std::fs::write(&a.out, text).with_context(|| format!("cannot write {}", a.out.display()))?;
    println!("camera file written: {}", a.out.display());
    Ok(ExitCode::SUCCESS)
}
