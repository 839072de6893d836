//! `serra map`: detections from overlapping views of a pallet merged into
//! one plant map in the base frame (the planner's input).

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use serra_vision::camera_model::CameraModel;
use serra_vision::merge::{self, MergeParams, View};

use super::detect::{detect_all, params_from, Geometry, DEFAULT_POT_DIAMETER_MM};
use super::input_error;
use super::vision::{expand_images, DEFAULT_RIM_X};

/// Arguments of `serra map`.
#[derive(clap::Args)]
pub struct Args {
    /// Image files or folders; each image's pose comes from its sidecar
    /// JSON (`pose.commands`) or from --poses.
    #[arg(required = true)]
    pub images: Vec<PathBuf>,
    /// Output plant map (JSON).
    #[arg(long)]
    pub out: PathBuf,
    /// Camera calibration file (TOML); default: the camera in each image's
    /// sidecar JSON, else the nominal camera.
    #[arg(long)]
    pub camera: Option<PathBuf>,
    /// Poses file: CSV lines `image,u1,u2,u3` or a JSON object
    /// `{"image": [u1, u2, u3]}` (image by file name).
    #[arg(long)]
    pub poses: Option<PathBuf>,
    /// Robot model file (TOML; default: the nominal robot).
    #[arg(long)]
    pub robot: Option<PathBuf>,
    /// Pot rim diameter (mm) where not measured.
    #[arg(long, default_value_t = DEFAULT_POT_DIAMETER_MM)]
    pub pot_diameter_mm: f64,
    /// Rim plane (base-frame x, mm) before triangulation.
    #[arg(long, default_value_t = DEFAULT_RIM_X, allow_negative_numbers = true)]
    pub rim_x: f64,
    /// Pallet pot patterns.
    #[command(flatten)]
    pub pallet: crate::cli::detect::PalletArgs,
    /// Canopy height above the rim (mm) where the laser did not measure it.
    #[arg(long, default_value_t = 100.0)]
    pub canopy_height_mm: f64,
    /// Plant id prefix (ids are `<prefix>-NN`).
    #[arg(long, default_value = "P")]
    pub id_prefix: String,
    /// Worker threads over images.
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// The light's colour to undo.
    #[command(flatten)]
    pub light: super::vision::LightArgs,
}

/// Read a poses file: image file name -> commands.
pub fn read_poses(path: &Path) -> anyhow::Result<HashMap<String, [f64; 3]>> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read poses file {}", path.display()))
        .map_err(|e| input_error(format!("{e:#}")))?;
    let mut out = HashMap::new();
    if path.extension().and_then(|e| e.to_str()) == Some("json") {
        let v: HashMap<String, Vec<f64>> = serde_json::from_str(&text)
            .map_err(|e| input_error(format!("{}: {e}", path.display())))?;
        for (k, u) in v {
            if u.len() != 3 {
                return Err(input_error(format!(
                    "{}: {k:?}: expected [u1, u2, u3]",
                    path.display()
                )));
            }
            out.insert(k, [u[0], u[1], u[2]]);
        }
        return Ok(out);
    }
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') || line.starts_with("image") {
            continue;
        }
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        let bad = || {
            input_error(format!(
                "{} line {}: expected image,u1,u2,u3",
                path.display(),
                n + 1
            ))
        };
        if f.len() != 4 {
            return Err(bad());
        }
        let mut u = [0.0; 3];
        for k in 0..3 {
            u[k] = f[k + 1].parse().map_err(|_| bad())?;
        }
        out.insert(f[0].to_string(), u);
    }
    Ok(out)
}

/// The camera in an image's sidecar JSON (`camera`), if any.
fn sidecar_camera(image: &Path) -> Option<CameraModel> {
    let text = std::fs::read_to_string(super::vision::sidecar_path(image)).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    serde_json::from_value(v.get("camera")?.clone()).ok()
}

/// Run `serra map`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let images = expand_images(&args.images)?;
    let poses = args.poses.as_deref().map(read_poses).transpose()?;
    let mut params = params_from(None, Some(args.pot_diameter_mm))?;
    params.white_balance_rgb = args.light.gains()?;
    let mut geo = Geometry::from_flags(
        args.camera.as_deref(),
        args.robot.as_deref(),
        None,
        Some(args.pot_diameter_mm),
        (args.rim_x, &args.pallet),
    )?;
    let camera_given = geo.camera.is_some();
    if !camera_given {
        geo.camera = images
            .iter()
            .find_map(|p| sidecar_camera(p))
            .or_else(|| Some(CameraModel::nominal()));
    }
    // Poses from the file override nothing: sidecars first, then the file.
    let mut failed = 0;
    let mut views = Vec::new();
    let mut todo = Vec::new();
    for img in &images {
        let name = img
            .file_name()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let side = super::vision::sidecar_pose(img);
        let pose = match side {
            Ok(Some(u)) => Some(u),
            Ok(None) => poses.as_ref().and_then(|m| m.get(&name).copied()),
            Err(e) => {
                eprintln!("serra: error: {e:#}");
                failed += 1;
                continue;
            }
        };
        match pose {
            Some(u) => todo.push((img.clone(), u)),
            None => {
                eprintln!(
                    "serra: error: {}: no pose (no sidecar JSON with pose.commands, not in --poses)",
                    img.display()
                );
                failed += 1;
            }
        }
    }
    // Detect per image with its own pose.
    let paths: Vec<PathBuf> = todo.iter().map(|t| t.0.clone()).collect();
    let by_pose: HashMap<PathBuf, [f64; 3]> = todo.iter().cloned().collect();
    let results = detect_all(&paths, &params, &geo, args.threads)?;
    for r in results {
        match r.result {
            Ok(d) => {
                let mapper = match r.mapper {
                    Some(m) => m,
                    None => {
                        let cam = geo.camera.unwrap_or_else(CameraModel::nominal);
                        let u = by_pose.get(&r.path).copied().unwrap_or([0.0; 3]);
                        match super::vision::BaseMapper::new(
                            &cam,
                            &geo.robot,
                            u,
                            (d.width, d.height),
                            args.rim_x,
                        ) {
                            Ok(m) => m,
                            Err(e) => {
                                eprintln!("serra: error: {}: {e:#}", r.path.display());
                                failed += 1;
                                continue;
                            }
                        }
                    }
                };
                views.push(View {
                    name: r.path.display().to_string(),
                    camera: mapper.view,
                    detections: d,
                });
            }
            Err(e) => {
                eprintln!("serra: error: {e}");
                failed += 1;
            }
        }
    }
    let mp = MergeParams {
        rim_x: args.rim_x,
        pot_radius_mm: 0.5 * args.pot_diameter_mm,
        canopy_height_mm: args.canopy_height_mm,
        id_prefix: args.id_prefix.clone(),
        ..Default::default()
    };
    let map = merge::merge(&views, &mp);
    map.validate(&args.out.display().to_string())
        .context("merged plant map is invalid")?;
    let text = serde_json::to_string_pretty(&map)?;
    std::fs::write(&args.out, text + "\n")
        .with_context(|| format!("cannot write {}", args.out.display()))?;
    eprintln!(
        "serra map: {} plants, {} empty pots from {} views -> {}",
        map.plants.len(),
        map.empty_pots.len(),
        views.len(),
        args.out.display()
    );
    if failed > 0 {
        eprintln!("serra: {failed} of {} images failed", images.len());
        return Ok(ExitCode::from(2));
    }
    Ok(ExitCode::SUCCESS)
}
