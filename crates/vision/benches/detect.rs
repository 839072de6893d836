//! The whole per-frame pipeline (masks, split, measures, rim fit, empty
//! pots, laser spot) at 1280 x 960 on one thread, against the FarmBot-style
//! baseline (median blur 15, HSV in-range, closing, contours) on the same
//! frame. Frames: `fixtures/images/*.jpg` scaled to 1280 x 960 when present,
//! else a synthetic pallet. As `serra detect` does with a camera file and a
//! pose, each fixture's detector searches the laser spot near the image of
//! the beam (from the frame's ground-truth camera and pose: the camera
//! model and the commands, never the spot itself).

use criterion::{criterion_group, criterion_main, Criterion};
use opencv::core::{Mat, Size};
use opencv::imgproc;
use opencv::prelude::*;
use serra_vision::detect::{self, baseline, DetectParams, Detector};

type Beam = Option<([f64; 2], [f64; 2])>;

/// The image of the laser beam between 40 mm under and 400 mm over the
/// bench, scaled by `k` (the upscaling of the frame).
fn beam_of(jpg: &std::path::Path, k: f64) -> Beam {
    let gt =
        serra_vision::ground_truth::GroundTruth::from_file(&jpg.with_extension("json")).ok()?;
    let robot = serra_motion::RobotModel::nominal();
    let view = gt.camera.view_for_commands(&robot, gt.pose.commands).ok()?;
    let ray = view.laser_ray();
    let end = |x: f64| {
        let (_, p) = ray.hit_plane_x(x)?;
        let q = view.project_vec(&p)?;
        Some([q[0] * k, q[1] * k])
    };
    Some((end(gt.bench_x - 40.0)?, end(gt.bench_x + 400.0)?))
}

fn frames() -> Vec<(Mat, Beam)> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/images");
    let mut out = Vec::new();
    if let Ok(rd) = std::fs::read_dir(&dir) {
        let mut paths: Vec<_> = rd
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().and_then(|e| e.to_str()) == Some("jpg"))
            .collect();
        paths.sort();
        for p in paths.into_iter().take(8) {
            if let Ok(m) = detect::read_image(&p) {
                let beam = beam_of(&p, 1280.0 / f64::from(m.cols().max(1)));
                let mut big = Mat::default();
                if imgproc::resize(
                    &m,
                    &mut big,
                    Size::new(1280, 960),
                    0.0,
                    0.0,
                    imgproc::INTER_LINEAR,
                )
                .is_ok()
                {
                    out.push((big, beam));
                }
            }
        }
    }
    if out.is_empty() {
        eprintln!(
            "no fixtures in {}: benchmarking a synthetic frame",
            dir.display()
        );
        out.push((
            detect::synthetic::pallet(1280, 960).expect("synthetic frame"),
            None,
        ));
    }
    out
}

fn bench(c: &mut Criterion) {
    let _ = opencv::core::set_num_threads(1);
    let frames = frames();
    // The nominal camera at 1280 x 960: 65 mm rims at about 0.58 mm/px.
    let mut dets: Vec<Detector> = frames
        .iter()
        .map(|(_, beam)| {
            Detector::new(DetectParams {
                pot_radius_px: Some(112.0),
                laser_beam_px: *beam,
                ..Default::default()
            })
            .expect("valid parameters")
        })
        .collect();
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

criterion_group!(benches, bench);
criterion_main!(benches);
