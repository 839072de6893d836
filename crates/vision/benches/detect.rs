//! The whole per-frame pipeline (masks, split, measures, rim fit, empty
//! pots, laser spot) at 1280 x 960 on one thread, against the FarmBot-style
//! baseline (median blur 15, HSV in-range, closing, contours) on the same
//! frame. Frames: `fixtures/images/*.jpg` scaled to 1280 x 960 when present,
//! else a synthetic pallet.

use criterion::{criterion_group, criterion_main, Criterion};
use opencv::core::{Mat, Size};
use opencv::imgproc;
use serra_vision::detect::{self, baseline, DetectParams, Detector};

fn frames() -> Vec<Mat> {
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
                    out.push(big);
                }
            }
        }
    }
    if out.is_empty() {
        eprintln!(
            "no fixtures in {}: benchmarking a synthetic frame",
            dir.display()
        );
        out.push(detect::synthetic::pallet(1280, 960).expect("synthetic frame"));
    }
    out
}

fn bench(c: &mut Criterion) {
    let _ = opencv::core::set_num_threads(1);
    let frames = frames();
    // The nominal camera at 1280 x 960: 65 mm rims at about 0.58 mm/px.
    let mut det = Detector::new(DetectParams {
        pot_radius_px: Some(112.0),
        ..Default::default()
    })
    .expect("valid parameters");
    let mut i = 0;
    c.bench_function("serra_detect_1280x960", |b| {
        b.iter(|| {
            i = (i + 1) % frames.len();
            det.detect(&frames[i]).expect("detect")
        })
    });
    let mut j = 0;
    c.bench_function("farmbot_baseline_1280x960", |b| {
        b.iter(|| {
            j = (j + 1) % frames.len();
            baseline::detect(&frames[j]).expect("baseline")
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
