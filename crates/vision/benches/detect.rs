//! The whole per-frame pipeline (masks, split, measures, rim fit, hidden
//! plants, empty pots, laser spot) at 1280 x 960 on one thread, against
//! the FarmBot-style baseline (median blur 15, HSV in-range, closing,
//! contours) on the same frame. Frames: the images of `SERRA_BENCH_FRAMES`
//! (a folder of renders at 1280 x 960 with their ground truth, such as
//! `serra fixtures generate --width 1280 --height 960` writes) when set,
//! else `fixtures/images/*.jpg` scaled to 1280 x 960, else a synthetic
//! pallet. Each frame's detector is set up as `serra vision eval` (and
//! `serra detect --camera`) sets it, `DetectParams::for_view`, from the
//! frame's ground-truth camera and pose (the camera model and the
//! commands, never the truth's plants or spot): the pot radius at the rim
//! plane, the image of the laser beam, the parallax prior and the image
//! bases of the cell's pallet patterns.
//!
//! Before criterion's runs, a table of the median time of each stage of
//! the pipeline and of the whole frame, the baseline's median and their
//! ratio, from a few passes over the frames; after them, the ratio of
//! criterion's own medians.

use criterion::Criterion;
use opencv::core::{Mat, Size};
use opencv::imgproc;
use opencv::prelude::*;
use serra_vision::detect::{self, baseline, DetectParams, Detector, DEFAULT_POT_DIAMETER_MM};
use serra_vision::eval;

/// The frames' size.
const SIZE: (i32, i32) = (1280, 960);

/// The parameters for a frame without a camera: the nominal camera's pot
/// radius at 1280 x 960.
fn nominal() -> DetectParams {
    DetectParams {
        pot_radius_px: Some(112.0),
        ..Default::default()
    }
}

/// A frame's detector parameters as `serra vision eval` sets them
/// (`eval::detect_params_for_truth`, its defaults), from the ground truth
/// beside `jpg`; [`nominal`] when there is none.
fn params_of(jpg: &std::path::Path) -> DetectParams {
    let Ok(gt) = serra_vision::ground_truth::GroundTruth::from_file(&jpg.with_extension("json"))
    else {
        return nominal();
    };
    let Some(p) = eval::detect_params_for_truth(
        &DetectParams::default(),
        &gt,
        &serra_motion::RobotModel::nominal(),
        (SIZE.0 as u32, SIZE.1 as u32),
        (DEFAULT_POT_DIAMETER_MM, eval::DEFAULT_POT_HEIGHT_MM),
        &serra_vision::pallet::POT_GRIDS,
    ) else {
        return nominal();
    };
    DetectParams {
        pot_radius_px: p.pot_radius_px.or(nominal().pot_radius_px),
        ..p
    }
}

fn frames() -> Vec<(Mat, DetectParams)> {
    let dir = std::env::var_os("SERRA_BENCH_FRAMES")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| {
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/images")
        });
    let mut out = Vec::new();
    if let Ok(rd) = std::fs::read_dir(&dir) {
        let mut paths: Vec<_> = rd
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().and_then(|e| e.to_str()) == Some("jpg"))
            .filter(|p| !p.to_string_lossy().contains("_laser_off"))
            .collect();
        paths.sort();
        for p in paths.into_iter().take(8) {
            let Ok(m) = detect::read_image(&p) else {
                continue;
            };
            let mut big = Mat::default();
            let sized = if (m.cols(), m.rows()) == SIZE {
                Ok(m)
            } else {
                imgproc::resize(
                    &m,
                    &mut big,
                    Size::new(SIZE.0, SIZE.1),
                    0.0,
                    0.0,
                    imgproc::INTER_LINEAR,
                )
                .map(|_| big)
            };
            if let Ok(frame) = sized {
                out.push((frame, params_of(&p)));
            }
        }
    }
    if out.is_empty() {
        eprintln!(
            "no frames in {}: benchmarking a synthetic frame",
            dir.display()
        );
        out.push((
            detect::synthetic::pallet(SIZE.0, SIZE.1).expect("synthetic frame"),
            nominal(),
        ));
    }
    eprintln!("{} frames of {}", out.len(), dir.display());
    out
}

fn detectors(frames: &[(Mat, DetectParams)]) -> Vec<Detector> {
    frames
        .iter()
        .map(|(_, p)| Detector::new(p.clone()).expect("valid parameters"))
        .collect()
}

/// The median of a sample (NaN when empty).
fn median(v: Vec<f64>) -> f64 {
    serra_vision::eval::Stats::of(&v).median
}

/// Median per stage and per frame over `passes` passes (after one warm-up
/// pass), and the baseline's median over the same frames.
fn stage_table(frames: &[(Mat, DetectParams)], passes: usize) {
    let mut dets = detectors(frames);
    for (d, (f, _)) in dets.iter_mut().zip(frames) {
        d.detect(f).expect("detect");
    }
    let mut stages: Vec<Vec<f64>> = vec![Vec::new(); 7];
    let mut total = Vec::new();
    let mut base = Vec::new();
    for _ in 0..passes {
        for (d, (f, _)) in dets.iter_mut().zip(frames) {
            let t = std::time::Instant::now();
            d.detect(f).expect("detect");
            total.push(t.elapsed().as_secs_f64() * 1e3);
            for (k, (_, ms)) in d.stage_times().named().iter().enumerate() {
                stages[k].push(*ms);
            }
            if std::env::var_os("SERRA_BENCH_NO_BASELINE").is_none() {
                let t = std::time::Instant::now();
                baseline::detect(f).expect("baseline");
                base.push(t.elapsed().as_secs_f64() * 1e3);
            }
        }
    }
    let names = detect::StageTimes::default().named();
    println!(
        "stages, median ms over {} frames of 1280 x 960, one thread:",
        total.len()
    );
    for ((name, _), v) in names.iter().zip(stages) {
        println!("  {name:<12} {:7.2}", median(v));
    }
    let (t, b) = (median(total), median(base));
    println!("  {:<12} {t:7.2}", "frame");
    println!("  {:<12} {b:7.2}", "baseline");
    println!("  {:<12} {:7.2}x", "ratio", b / t);
}

fn bench(c: &mut Criterion, frames: &[(Mat, DetectParams)]) {
    let mut dets = detectors(frames);
    let mut i = 0;
    c.bench_function("serra_detect_1280x960", |b| {
        b.iter(|| {
            i = (i + 1) % frames.len();
            dets[i].detect(&frames[i].0).expect("detect")
        })
    });
    let mut j = 0;
    c.bench_function("farmbot_baseline_1280x960", |b| {
        b.iter(|| {
            j = (j + 1) % frames.len();
            baseline::detect(&frames[j].0).expect("baseline")
        })
    });
}

/// Criterion's median estimate (ms) of a benchmark, from its output folder,
/// when written since `since`.
fn criterion_median(name: &str, since: std::time::SystemTime) -> Option<f64> {
    let root = std::env::var_os("CRITERION_HOME")
        .map(std::path::PathBuf::from)
        .or_else(|| {
            std::env::var_os("CARGO_TARGET_DIR")
                .map(|t| std::path::PathBuf::from(t).join("criterion"))
        })
        .unwrap_or_else(|| {
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target/criterion")
        });
    let file = root.join(name).join("new/estimates.json");
    if std::fs::metadata(&file).ok()?.modified().ok()? < since {
        return None;
    }
    let text = std::fs::read_to_string(file).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    Some(v["median"]["point_estimate"].as_f64()? / 1e6)
}

fn main() {
    let start = std::time::SystemTime::now();
    let _ = opencv::core::set_num_threads(1);
    let frames = frames();
    // `cargo test --benches` runs this with `--bench` absent: nothing to time.
    let timing = std::env::args().any(|a| a == "--bench");
    if timing {
        // SERRA_BENCH_PASSES: passes over the frames for the table (3).
        let passes = std::env::var("SERRA_BENCH_PASSES")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(3);
        stage_table(&frames, passes);
    }
    let mut c = Criterion::default().configure_from_args();
    bench(&mut c, &frames);
    c.final_summary();
    if timing {
        if let (Some(s), Some(b)) = (
            criterion_median("serra_detect_1280x960", start),
            criterion_median("farmbot_baseline_1280x960", start),
        ) {
            println!(
                "criterion medians: serra {s:.2} ms, baseline {b:.2} ms, ratio {:.2}x",
                b / s
            );
        }
    }
}
