//! The intrinsics step of `serra vision calibrate`: OpenCV's
//! calibrateCamera on chessboard views from a folder, or on views rendered
//! through a known camera (`--simulate-chessboard`) to prove it.

use std::path::Path;

use anyhow::Context;
use serra_vision::camera_model::CameraModel;
use serra_vision::detect;
use serra_vision::intrinsics::{self, Chessboard, IntrinsicsFit};

use super::expand_images;
use crate::cli::input_error;

/// Print a fit.
fn report(fit: &IntrinsicsFit, missed: &[usize]) {
    let (i, d) = (&fit.intrinsics, &fit.distortion);
    println!(
        "intrinsics from {} views ({} without the whole board): fx {:.2} fy {:.2} cx {:.2} cy {:.2} px at {}x{}; k1 {:.4} k2 {:.4} p1 {:.5} p2 {:.5} k3 {:.4}; rms {:.3} px",
        fit.views, missed.len(), i.fx, i.fy, i.cx, i.cy, i.width, i.height, d.k1, d.k2, d.p1, d.p2, d.k3, fit.rms_px
    );
}

/// `start` with the intrinsics and distortion of `fit`.
fn with_fit(start: &CameraModel, fit: &IntrinsicsFit) -> CameraModel {
    let mut m = *start;
    m.intrinsics = fit.intrinsics;
    m.distortion = fit.distortion;
    m
}

/// Calibrate the intrinsics from the chessboard views in `dir`.
pub fn from_folder(
    start: &CameraModel,
    dir: &Path,
    board: &Chessboard,
    with_k3: bool,
) -> anyhow::Result<CameraModel> {
    let paths = expand_images(&[dir.to_path_buf()])?;
    let mut views = Vec::with_capacity(paths.len());
    for p in &paths {
        views.push(detect::read_image(p).map_err(|e| input_error(e.to_string()))?);
    }
    let (fit, missed) = intrinsics::calibrate_views(&views, board, with_k3)
        .map_err(|e| input_error(format!("{}: {e}", dir.display())))?;
    for k in &missed {
        eprintln!(
            "serra: warning: {}: chessboard not found",
            paths[*k].display()
        );
    }
    report(&fit, &missed);
    Ok(with_fit(start, &fit))
}

/// Render the standard views through a camera whose intrinsics differ from
/// `start`'s (at 640 x 480), recover them and print the errors.
pub fn simulate(
    start: &CameraModel,
    board: &Chessboard,
    with_k3: bool,
    save: Option<&Path>,
) -> anyhow::Result<CameraModel> {
    let base = start.scaled_to(640, 480);
    let mut truth = base;
    truth.intrinsics.fx *= 1.03;
    truth.intrinsics.fy *= 1.028;
    truth.intrinsics.cx += 7.0;
    truth.intrinsics.cy -= 5.0;
    truth.distortion.k1 -= 0.02;
    truth.distortion.k2 += 0.01;
    let views = intrinsics::standard_poses(board)
        .iter()
        .map(|p| intrinsics::render_view(&truth, board, p))
        .collect::<Result<Vec<_>, _>>()
        .context("rendering chessboard views")?;
    if let Some(dir) = save {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        for (k, v) in views.iter().enumerate() {
            let p = dir.join(format!("chessboard_{k:02}.png"));
            intrinsics::save_view(&p, v)?;
        }
        println!("{} views written to {}", views.len(), dir.display());
    }
    let (fit, missed) = intrinsics::calibrate_views(&views, board, with_k3)?;
    report(&fit, &missed);
    let (i, t) = (&fit.intrinsics, &truth.intrinsics);
    println!(
        "intrinsics error against the rendering camera: fx {:+.3} % fy {:+.3} % cx {:+.3} px cy {:+.3} px; k1 {:+.5} k2 {:+.5}",
        100.0 * (i.fx / t.fx - 1.0),
        100.0 * (i.fy / t.fy - 1.0),
        i.cx - t.cx,
        i.cy - t.cy,
        fit.distortion.k1 - truth.distortion.k1,
        fit.distortion.k2 - truth.distortion.k2
    );
    Ok(with_fit(&base, &fit))
}
