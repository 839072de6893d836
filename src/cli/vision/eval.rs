//! `serra vision eval`: the detector against the ground truth of fixtures.

use std::path::PathBuf;
use std::process::ExitCode;

use serra_motion::RobotModel;
use serra_vision::detect::{self, Detector};
use serra_vision::eval::{
    detect_params_for_truth, evaluate_frame, summarise, summarise_by_layout, FrameEval, Stats,
    DEFAULT_POT_HEIGHT_MM,
};
use serra_vision::ground_truth::GroundTruth;
use serra_vision::relight::Relight;

use super::{expand_images, progress, sidecar_path};
use crate::cli::detect::{params_from, DEFAULT_POT_DIAMETER_MM};
use crate::cli::input_error;

/// Arguments of `serra vision eval`.
#[derive(clap::Args)]
pub struct EvalArgs {
    /// Folder of images with ground-truth JSON beside each (same stem).
    #[arg(long)]
    pub fixtures: PathBuf,
    /// Print the summary (and per-frame results) as JSON.
    #[arg(long)]
    pub json: bool,
    /// Pot rim diameter (mm) the detector expects.
    #[arg(long, default_value_t = DEFAULT_POT_DIAMETER_MM)]
    pub pot_diameter_mm: f64,
    /// Pot height (mm) above the bench for the expected rim plane.
    #[arg(long, default_value_t = DEFAULT_POT_HEIGHT_MM)]
    pub pot_height_mm: f64,
    /// Score under other light: the frames relit before detection, e.g.
    /// `gain=0.6`, `gamma=1.4`, `cast=1.2:1:0.8` (R:G:B), `desat=0.4`, or
    /// several comma-separated.
    #[arg(long, value_name = "SPEC")]
    pub relight: Option<String>,
    /// The light's colour to undo (applied by the detector after any
    /// relighting).
    #[command(flatten)]
    pub light: super::LightArgs,
    /// Pallet pot patterns.
    #[command(flatten)]
    pub pallet: crate::cli::detect::PalletArgs,
}

fn fmt_stats(s: &Stats, unit: &str) -> String {
    format!(
        "median {:.3} {unit}, p95 {:.3} {unit}, max {:.3} {unit} (n = {})",
        s.median, s.p95, s.max, s.n
    )
}

/// Run `serra vision eval`.
pub fn run(a: EvalArgs) -> anyhow::Result<ExitCode> {
    if !a.fixtures.is_dir() {
        return Err(input_error(format!(
            "--fixtures {}: not a folder",
            a.fixtures.display()
        )));
    }
    let patterns = a.pallet.patterns()?;
    let relight = a
        .relight
        .as_deref()
        .map(Relight::parse)
        .transpose()
        .map_err(|e| input_error(format!("--relight: {e}")))?
        .filter(|r| !r.is_identity());
    let white_balance = a.light.gains()?;
    let images = expand_images(std::slice::from_ref(&a.fixtures))?;
    let robot = RobotModel::nominal();
    let mut base = params_from(None, Some(a.pot_diameter_mm))?;
    base.white_balance_rgb = white_balance;
    let bar = progress(images.len() as u64, "eval");
    let mut frames: Vec<FrameEval> = Vec::new();
    let mut failed = 0;
    // One detector over the frames, its parameters set per frame.
    let mut det: Option<Detector> = None;
    for img in &images {
        bar.inc(1);
        let gt_path = sidecar_path(img);
        let gt = match GroundTruth::from_file(&gt_path) {
            Ok(g) => g,
            Err(e) => {
                bar.suspend(|| eprintln!("serra: error: {e}"));
                failed += 1;
                continue;
            }
        };
        let frame = match detect::read_image(img) {
            Ok(f) => f,
            Err(e) => {
                bar.suspend(|| eprintln!("serra: error: {e}"));
                failed += 1;
                continue;
            }
        };
        let off = gt
            .pair
            .as_ref()
            .map(|name| img.with_file_name(name))
            .filter(|p| p.is_file())
            .and_then(|p| detect::read_image(&p).ok());
        let relit = match &relight {
            None => Ok((frame, off)),
            Some(r) => r.apply(&frame).and_then(|f| {
                let o = off.map(|o| r.apply(&o)).transpose()?;
                Ok((f, o))
            }),
        };
        let (frame, off) = match relit {
            Ok(f) => f,
            Err(e) => {
                bar.suspend(|| eprintln!("serra: error: {}: {e}", img.display()));
                failed += 1;
                continue;
            }
        };
        let p = detect_params_for_truth(
            &base,
            &gt,
            &robot,
            detect::frame_size(&frame),
            (a.pot_diameter_mm, a.pot_height_mm),
            &patterns,
        )
        .unwrap_or_else(|| base.clone());
        let det = Detector::reuse(&mut det, p).map_err(|e| input_error(e.to_string()))?;
        let d = match det.detect_with_reference(&frame, off.as_ref()) {
            Ok(d) => d,
            Err(e) => {
                bar.suspend(|| eprintln!("serra: error: {}: {e}", img.display()));
                failed += 1;
                continue;
            }
        };
        let mut e = evaluate_frame(&d, &gt, &robot);
        e.image = img.display().to_string();
        frames.push(e);
    }
    bar.finish_and_clear();
    let s = summarise(&frames);
    let layouts = summarise_by_layout(&frames);
    if a.json {
        let v = serde_json::json!({"summary": s, "by_layout": layouts, "frames": frames});
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!("frames            {}", s.frames);
        println!(
            "recall            {:.4} ({} of {})",
            s.recall,
            s.true_positives,
            s.true_positives + s.misses
        );
        println!(
            "precision         {:.4} ({} false positives)",
            s.precision, s.false_positives
        );
        println!("pot centre        {}", fmt_stats(&s.centre_err_mm, "mm"));
        println!("pot centre        {}", fmt_stats(&s.centre_err_px, "px"));
        println!(
            "  rim fitted      {}",
            fmt_stats(&s.centre_err_mm_rim_fitted, "mm")
        );
        println!(
            "  placed          {}",
            fmt_stats(&s.centre_err_mm_placed, "mm")
        );
        println!(
            "canopy radius     {}",
            fmt_stats(&s.canopy_radius_err_pct, "%")
        );
        println!(
            "flower count      {}; exact on {:.1} % of plants",
            fmt_stats(&s.flower_count_abs_err, "flowers"),
            100.0 * s.flower_count_exact
        );
        println!(
            "free directions   {} reported, {:.1} % in free sectors of the true rim; {:.1} % of its free runs found",
            s.free_directions.reported,
            100.0 * s.free_direction_precision,
            100.0 * s.free_run_recall
        );
        println!(
            "free, rim seen    {} reported, {:.1} % in free sectors of the true rim",
            s.free_directions.rim_seen_reported,
            100.0 * s.free_direction_precision_rim_seen
        );
        println!(
            "free per plant    {:.1} % of the {} plants with a free gap given one and none blocked; {:.1} % of {} given a blocked one",
            100.0 * s.free_plants_served,
            s.free_directions.plants_with_gap,
            100.0 * s.free_plants_misled,
            s.free_directions.plants
        );
        println!("laser spot        {}", fmt_stats(&s.laser_err_px, "px"));
        println!("laser spot        {}", fmt_stats(&s.laser_err_mm, "mm"));
        println!(
            "laser             {} missed, {} false",
            s.laser_missed, s.laser_false
        );
        println!(
            "empty pots        {} of {} found, {} false",
            s.empty_found, s.empty_in_view, s.empty_false
        );
        println!("by layout         frames  recall  precision  centre median  canopy median");
        for (name, l) in &layouts {
            println!(
                "  {name:<15} {:>6}  {:>6.3}  {:>9.3}  {:>10.1} mm  {:>11.1} %",
                l.frames,
                l.recall,
                l.precision,
                l.centre_err_mm.median,
                l.canopy_radius_err_pct.median
            );
        }
        for f in &frames {
            if !f.missed_ids.is_empty() || f.false_positives > 0 {
                println!(
                    "  {}: missed {:?}, {} false positives",
                    f.image, f.missed_ids, f.false_positives
                );
            }
        }
    }
    if failed > 0 {
        eprintln!("serra: {failed} of {} images failed", images.len());
        return Ok(ExitCode::from(2));
    }
    Ok(ExitCode::SUCCESS)
}
