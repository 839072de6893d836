//! `serra vision bench`: the detector against a FarmBot-style baseline
//! (median blur 15, HSV in-range, closing, contours) on the same images.
//!
//! Two measures: per frame (frames decoded beforehand, one thread, one
//! OpenCV thread, medians over the repetitions), and over the folder as
//! `serra detect` runs it (decoding included, `--threads` workers over the
//! images, one OpenCV thread each), the baseline run over the same images
//! by the same workers. With `--camera`, each image's detector is set up as
//! `serra detect --camera` sets it (pot radius, the laser beam's image,
//! parallax from the image's pose).

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use serra_vision::detect::{self, baseline, DetectParams, Detector};

use super::{expand_images, progress, DEFAULT_RIM_X};
use crate::cli::detect::{detect_all, image_params, over_indices, params_from, Geometry};
use crate::cli::input_error;

/// Arguments of `serra vision bench`.
#[derive(clap::Args)]
pub struct BenchArgs {
    /// Images or folders.
    #[arg(required = true)]
    pub images: Vec<PathBuf>,
    /// Repetitions over the set.
    #[arg(long, default_value_t = 3)]
    pub reps: usize,
    /// Image scale at the rims (mm/px) for the expected pot size.
    #[arg(long)]
    pub mm_per_px: Option<f64>,
    /// Pot rim diameter (mm).
    #[arg(long)]
    pub pot_diameter_mm: Option<f64>,
    /// Camera calibration file (TOML), as for `serra detect`.
    #[arg(long)]
    pub camera: Option<PathBuf>,
    /// Robot model file (TOML) for the poses (default: the nominal robot).
    #[arg(long)]
    pub robot: Option<PathBuf>,
    /// Worker threads over images for the folder runs (as `serra detect`).
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// Pallet pot patterns.
    #[command(flatten)]
    pub pallet: crate::cli::detect::PalletArgs,
}

/// The median of a sample (NaN when empty).
fn median(v: Vec<f64>) -> f64 {
    serra_vision::eval::Stats::of(&v).median
}

/// Run `serra vision bench`.
pub fn run(a: BenchArgs) -> anyhow::Result<ExitCode> {
    detect::set_opencv_threads(1).map_err(|e| input_error(e.to_string()))?;
    let paths = expand_images(&a.images)?;
    let params = params_from(a.mm_per_px, a.pot_diameter_mm)?;
    let geo = Geometry::from_flags(
        a.camera.as_deref(),
        a.robot.as_deref(),
        None,
        a.pot_diameter_mm,
        (DEFAULT_RIM_X, &a.pallet),
    )?;
    let mut frames = Vec::new();
    for p in &paths {
        let img = detect::read_image(p).map_err(|e| input_error(e.to_string()))?;
        let (ip, _) = image_params(p, detect::frame_size(&img), &params, &geo)
            .map_err(|e| input_error(format!("{}: {e}", p.display())))?;
        frames.push((img, ip));
    }
    let reps = a.reps.max(1);
    let bar = progress((2 * reps * frames.len()) as u64, "bench");
    let (mut ours, mut base) = (Vec::new(), Vec::new());
    let mut plants = (0usize, 0usize);
    let stage_names = detect::StageTimes::default().named().map(|(name, _)| name);
    let mut stages: Vec<Vec<f64>> = vec![Vec::new(); stage_names.len()];
    let mut dets = frames
        .iter()
        .map(|(_, p)| Detector::new(p.clone()))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| input_error(e.to_string()))?;
    for _ in 0..reps {
        for ((f, _), det) in frames.iter().zip(&mut dets) {
            let t = Instant::now();
            let d = det.detect(f)?;
            ours.push(t.elapsed().as_secs_f64() * 1e3);
            for (v, (_, ms)) in stages.iter_mut().zip(det.stage_times().named()) {
                v.push(ms);
            }
            plants.0 += d.plants.len();
            bar.inc(1);
            let t = Instant::now();
            let b = baseline::detect(f)?;
            base.push(t.elapsed().as_secs_f64() * 1e3);
            plants.1 += b.len();
            bar.inc(1);
        }
    }
    bar.finish_and_clear();
    drop(dets);
    let (sum_o, sum_b): (f64, f64) = (ours.iter().sum(), base.iter().sum());
    let (mo, mb) = (median(ours), median(base));
    println!("frames             {} x {} reps", frames.len(), reps);
    println!("serra detect       median {mo:.2} ms/frame, total {sum_o:.0} ms");
    println!("farmbot baseline   median {mb:.2} ms/frame, total {sum_b:.0} ms");
    println!(
        "speed-up           {:.1}x per frame (median), {:.1}x over the set",
        mb / mo,
        sum_b / sum_o
    );
    let stage_line: Vec<String> = stage_names
        .iter()
        .zip(stages)
        .map(|(name, v)| format!("{name} {:.2}", median(v)))
        .collect();
    println!("stages (median ms) {}", stage_line.join(", "));
    println!(
        "plants per frame   serra {:.1}, baseline {:.1}",
        plants.0 as f64 / (reps * frames.len()) as f64,
        plants.1 as f64 / (reps * frames.len()) as f64
    );
    drop(frames);
    folder(&paths, &params, &geo, a.threads, reps)?;
    Ok(ExitCode::SUCCESS)
}

/// The folder runs: `serra detect`'s own loop against the baseline's over
/// the same images and workers, each the best of `reps` runs.
fn folder(
    paths: &[PathBuf],
    params: &DetectParams,
    geo: &Geometry,
    threads: usize,
    reps: usize,
) -> anyhow::Result<()> {
    let (mut ours, mut base) = (f64::INFINITY, f64::INFINITY);
    for _ in 0..reps {
        let t = Instant::now();
        let r = detect_all(paths, params, geo, threads)?;
        ours = ours.min(t.elapsed().as_secs_f64() * 1e3);
        if let Some(e) = r.iter().find_map(|r| r.result.as_ref().err()) {
            return Err(input_error(e.clone()));
        }
        let failed = AtomicUsize::new(0);
        let t = Instant::now();
        over_indices(
            paths.len(),
            threads,
            || (),
            |_, i| {
                let ok = detect::read_image(Path::new(&paths[i]))
                    .and_then(|m| baseline::detect(&m))
                    .is_ok();
                if !ok {
                    failed.fetch_add(1, Ordering::Relaxed);
                }
            },
        );
        let ms = t.elapsed().as_secs_f64() * 1e3;
        if failed.load(Ordering::Relaxed) > 0 {
            return Err(input_error("the baseline failed on an image"));
        }
        base = base.min(ms);
    }
    println!(
        "folder             {} images, {threads} threads, decoding included, best of {reps}",
        paths.len()
    );
    println!("serra detect       {ours:.0} ms");
    println!("farmbot baseline   {base:.0} ms");
    println!("speed-up           {:.1}x over the folder", base / ours);
    Ok(())
}
