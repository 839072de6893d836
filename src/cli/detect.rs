//! `serra detect`: pots, canopies, flowers, free directions and the laser
//! spot in top-down images, as JSON (one object per image).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use serde_json::{json, Value};
use serra_vision::detect::{self, DetectParams, Detector, FrameDetections};

use super::input_error;
use super::vision::{expand_images, parse_pose, progress, BaseMapper, DEFAULT_RIM_X};
use serra_motion::RobotModel;
use serra_vision::camera_model::CameraModel;
use serra_vision::pallet::PotGrid;

/// Arguments of `serra detect`.
#[derive(clap::Args)]
pub struct Args {
    /// Image files (PNG/JPEG) or folders of them.
    #[arg(required = true)]
    pub images: Vec<PathBuf>,
    /// Print the JSON array (one object per image); otherwise a summary.
    #[arg(long)]
    pub json: bool,
    /// Image scale at the pot rims (mm per pixel), for the expected pot size.
    #[arg(long)]
    pub mm_per_px: Option<f64>,
    /// Pot rim diameter (mm); with --mm-per-px or --camera it sets the
    /// expected pot radius in pixels (default 130 mm).
    #[arg(long)]
    pub pot_diameter_mm: Option<f64>,
    /// Camera calibration file (TOML) for base-frame positions.
    #[arg(long)]
    pub camera: Option<PathBuf>,
    /// Robot commands u1,u2,u3 (revolutions) of the images, when they have
    /// no sidecar JSON with a pose.
    #[arg(long, value_name = "U1,U2,U3")]
    pub pose: Option<String>,
    /// Write an overlay PNG per image into this folder.
    #[arg(long, value_name = "DIR")]
    pub overlay: Option<PathBuf>,
    /// Robot model file (TOML) for the poses (default: the nominal robot).
    #[arg(long)]
    pub robot: Option<PathBuf>,
    /// Base-frame height (x, mm) of the pot rims for `center_mm`.
    #[arg(long, default_value_t = DEFAULT_RIM_X, allow_negative_numbers = true)]
    pub rim_x: f64,
    /// Pallet pot patterns.
    #[command(flatten)]
    pub pallet: PalletArgs,
    /// Worker threads over images.
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// The light's colour to undo.
    #[command(flatten)]
    pub light: super::vision::LightArgs,
}

pub use serra_vision::detect::DEFAULT_POT_DIAMETER_MM;

/// One image's result: the detections (or why not) and its base mapper.
pub struct ImageResult {
    /// The image path.
    pub path: PathBuf,
    /// Detections or the error message.
    pub result: Result<FrameDetections, String>,
    /// Mapping to the base frame, when camera and pose are known.
    pub mapper: Option<BaseMapper>,
}

/// Detect in every image, in parallel over `threads`, in input order.
pub fn detect_all(
    images: &[PathBuf],
    params: &DetectParams,
    geo: &Geometry,
    threads: usize,
) -> anyhow::Result<Vec<ImageResult>> {
    let n = images.len();
    let bar = progress(n as u64, "detect");
    let mut slots: Vec<Option<ImageResult>> = (0..n).map(|_| None).collect();
    let out = std::sync::Mutex::new(&mut slots);
    over_indices(
        n,
        threads,
        || None::<Detector>,
        |det, i| {
            let r = one_image(&images[i], params, geo, det);
            bar.inc(1);
            if let Ok(mut o) = out.lock() {
                o[i] = Some(r);
            }
        },
    );
    bar.finish_and_clear();
    Ok(slots.into_iter().flatten().collect())
}

/// Run `f(state, i)` for every index below `n` over `threads` workers
/// (1..=16, no more than `n`), each worker taking the next index and
/// keeping its own `state` from `init` (a detector, reused from image to
/// image).
pub fn over_indices<S>(
    n: usize,
    threads: usize,
    init: impl Fn() -> S + Sync,
    f: impl Fn(&mut S, usize) + Sync,
) {
    let next = std::sync::atomic::AtomicUsize::new(0);
    std::thread::scope(|s| {
        for _ in 0..threads.clamp(1, 16).min(n.max(1)) {
            s.spawn(|| {
                let mut state = init();
                loop {
                    let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    if i >= n {
                        break;
                    }
                    f(&mut state, i);
                }
            });
        }
    });
}

/// What places images in the base frame.
pub struct Geometry {
    /// The camera model, when given.
    pub camera: Option<CameraModel>,
    /// The robot model.
    pub robot: RobotModel,
    /// Commands for every image without a sidecar pose.
    pub pose: Option<[f64; 3]>,
    /// Pot rim diameter (mm).
    pub pot_diameter_mm: f64,
    /// The rim plane (base-frame x, mm).
    pub rim_x: f64,
    /// The pallets' pot patterns (see `serra_vision::pallet`).
    pub patterns: Vec<PotGrid>,
}

/// `--pallet`, the same in every command that has it.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct PalletArgs {
    /// A pallet pot pattern the cell handles: square-180, square-176,
    /// offset-rows-140x160, square:PITCH_MM, rows:ROW_MMxPLACE_MM, or none;
    /// repeat for several (default: the three named). With a camera and a
    /// pose, the pattern gives the pot grid where leaves hide the rims.
    #[arg(long = "pallet", value_name = "PATTERN")]
    pub pallets: Vec<String>,
}

impl PalletArgs {
    /// The patterns, or an input error naming the one that is wrong.
    pub fn patterns(&self) -> anyhow::Result<Vec<PotGrid>> {
        PotGrid::parse_all(&self.pallets).map_err(|e| input_error(format!("--pallet: {e}")))
    }
}

impl Geometry {
    /// From the shared flags.
    pub fn from_flags(
        camera: Option<&Path>,
        robot: Option<&Path>,
        pose: Option<&str>,
        pot_diameter_mm: Option<f64>,
        (rim_x, pallet): (f64, &PalletArgs),
    ) -> anyhow::Result<Self> {
        let camera = camera.map(super::vision::load_camera).transpose()?;
        let robot = match robot {
            Some(p) => RobotModel::from_toml_file(p).map_err(|e| input_error(e.to_string()))?,
            None => RobotModel::nominal(),
        };
        let pose = pose.map(parse_pose).transpose()?;
        if !rim_x.is_finite() {
            return Err(input_error("--rim-x must be a number of mm"));
        }
        let patterns = pallet.patterns()?;
        Ok(Self {
            camera,
            robot,
            pose,
            pot_diameter_mm: pot_diameter_mm.unwrap_or(DEFAULT_POT_DIAMETER_MM),
            rim_x,
            patterns,
        })
    }
}

/// The detector parameters of an image of `size` (width, height px) and
/// its base mapper: the
/// pot radius from the camera when none is given, the beam's image and the
/// parallax from the camera and the image's pose (sidecar or `geo.pose`).
pub fn image_params(
    path: &Path,
    size: (u32, u32),
    params: &DetectParams,
    geo: &Geometry,
) -> Result<(DetectParams, Option<BaseMapper>), String> {
    let pose = match super::vision::sidecar_pose(path) {
        Ok(Some(p)) => Some(p),
        Ok(None) => geo.pose,
        Err(e) => return Err(format!("{e:#}")),
    };
    let mapper = match (&geo.camera, pose) {
        (Some(c), Some(u)) => match BaseMapper::new(c, &geo.robot, u, size, geo.rim_x) {
            Ok(m) => Some(m),
            Err(e) => return Err(format!("{}: {e:#}", path.display())),
        },
        _ => None,
    };
    let p = match &mapper {
        // The beam from below the bench to well above the canopies.
        Some(m) => m.detect_params(
            params,
            geo.pot_diameter_mm,
            (geo.rim_x - 150.0, geo.rim_x + 300.0),
            &geo.patterns,
        ),
        None => params.clone(),
    };
    Ok((p, mapper))
}

fn one_image(
    path: &Path,
    params: &DetectParams,
    geo: &Geometry,
    det: &mut Option<Detector>,
) -> ImageResult {
    let fail = |m: String| ImageResult {
        path: path.to_path_buf(),
        result: Err(m),
        mapper: None,
    };
    let img = match detect::read_image(path) {
        Ok(m) => m,
        Err(e) => return fail(e.to_string()),
    };
    let (p, mapper) = match image_params(path, detect::frame_size(&img), params, geo) {
        Ok(v) => v,
        Err(e) => return fail(e),
    };
    if p.pot_radius_px.is_none() {
        static NO_SCALE: std::sync::Once = std::sync::Once::new();
        NO_SCALE.call_once(|| {
            tracing::warn!(
                image = %path.display(),
                "no scale: the pot radius is probed from the frame (a dozen readings, and on \
                 closed canopies far less sure than a scale); give --camera with a pose (sidecar \
                 or --pose), or --mm-per-px"
            )
        });
    }
    // One detector per worker, its parameters set per image (each image
    // may have its own pose), its buffers kept.
    let d = match Detector::reuse(det, p) {
        Ok(d) => d,
        Err(e) => return fail(e.to_string()),
    };
    let result = d
        .detect(&img)
        .map_err(|e| format!("{}: {e}", path.display()));
    ImageResult {
        path: path.to_path_buf(),
        result,
        mapper,
    }
}

/// Plant ids of one image: `<stem>-NN` in reading order.
pub fn plant_ids(path: &Path, n: usize) -> Vec<String> {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "img".into());
    (0..n).map(|k| format!("{stem}-{:02}", k + 1)).collect()
}

/// The contract JSON of one image.
pub fn to_json(path: &Path, d: &FrameDetections, mapper: Option<&BaseMapper>) -> Value {
    let ids = plant_ids(path, d.plants.len());
    let mm = |p: [f64; 2]| -> Value {
        match mapper.and_then(|m| m.rim_point(p)) {
            Some(q) => json!({"x": q.x, "y": q.y, "z": q.z}),
            None => Value::Null,
        }
    };
    let plants: Vec<Value> = d
        .plants
        .iter()
        .zip(&ids)
        .map(|(p, id)| {
            json!({
                "id": id,
                "center_px": p.center_px,
                "pot_radius_px": p.pot_radius_px,
                "canopy_center_px": p.canopy_center_px,
                "canopy_radius_px": p.canopy_radius_px,
                "canopy_area_px": p.canopy_area_px,
                "flowers": p.flowers,
                "free_directions_deg": p.free_directions_deg,
                "free_directions_rim_seen": p.free_directions_rim_seen,
                "confidence": p.confidence,
                "center_mm": mm(p.center_px),
                "clipped": p.clipped,
            })
        })
        .collect();
    let empty: Vec<Value> = d
        .empty_pots
        .iter()
        .map(|e| {
            json!({
                "center_px": e.center_px,
                "radius_px": e.radius_px,
                "confidence": e.confidence,
                "center_mm": mm(e.center_px),
            })
        })
        .collect();
    json!({
        "image": path.display().to_string(),
        "width": d.width,
        "height": d.height,
        "plants": plants,
        "empty_pots": empty,
        "laser_spot_px": d.laser_spot.map(|s| s.center_px),
        "laser_spot": d.laser_spot,
        "pot_grid": d.pot_grid,
        "mesh": d.mesh,
    })
}

/// Parameters from the scale flags.
pub fn params_from(
    mm_per_px: Option<f64>,
    pot_diameter_mm: Option<f64>,
) -> anyhow::Result<DetectParams> {
    let mut p = DetectParams::default();
    if let Some(s) = mm_per_px {
        if !s.is_finite() || s <= 0.0 {
            return Err(input_error(format!(
                "--mm-per-px: {s} is not a positive scale"
            )));
        }
        let d = pot_diameter_mm.unwrap_or(DEFAULT_POT_DIAMETER_MM);
        p.pot_radius_px = Some(0.5 * d / s);
    }
    if let Some(d) = pot_diameter_mm {
        if !d.is_finite() || d <= 0.0 {
            return Err(input_error(format!(
                "--pot-diameter-mm: {d} is not a positive diameter"
            )));
        }
    }
    p.validate().map_err(|e| input_error(e.to_string()))?;
    Ok(p)
}

/// Run `serra detect`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let images = expand_images(&args.images)?;
    let mut params = params_from(args.mm_per_px, args.pot_diameter_mm)?;
    params.white_balance_rgb = args.light.gains()?;
    let geo = Geometry::from_flags(
        args.camera.as_deref(),
        args.robot.as_deref(),
        args.pose.as_deref(),
        args.pot_diameter_mm,
        (args.rim_x, &args.pallet),
    )?;
    if let Some(dir) = &args.overlay {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create overlay folder {}", dir.display()))
            .map_err(|e| input_error(format!("{e:#}")))?;
    }
    let results = detect_all(&images, &params, &geo, args.threads)?;
    let mut failed = 0;
    let mut out = Vec::new();
    for r in &results {
        match &r.result {
            Ok(d) => {
                if let Some(dir) = &args.overlay {
                    if let Err(e) = write_overlay(dir, &r.path, d) {
                        eprintln!("serra: error: overlay for {}: {e:#}", r.path.display());
                        failed += 1;
                    }
                }
                out.push(to_json(&r.path, d, r.mapper.as_ref()));
            }
            Err(e) => {
                eprintln!("serra: error: {e}");
                failed += 1;
            }
        }
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&Value::Array(out))?);
    } else {
        for v in &out {
            println!(
                "{}: {} plants, {} empty pots, laser {}",
                v["image"].as_str().unwrap_or("?"),
                v["plants"].as_array().map(Vec::len).unwrap_or(0),
                v["empty_pots"].as_array().map(Vec::len).unwrap_or(0),
                v["laser_spot_px"]
            );
        }
    }
    if failed > 0 {
        eprintln!("serra: {failed} of {} images failed", results.len());
        return Ok(ExitCode::from(2));
    }
    Ok(ExitCode::SUCCESS)
}

fn write_overlay(dir: &Path, path: &Path, d: &FrameDetections) -> anyhow::Result<()> {
    let ids = plant_ids(path, d.plants.len());
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "img".into());
    let out = dir.join(format!("{stem}.overlay.png"));
    detect::overlay::write_png(path, &out, d, &ids)?;
    Ok(())
}
