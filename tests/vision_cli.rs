//! End-to-end: the real `serra detect`, `serra map` and `serra vision eval`
//! on synthetic frames written to a temporary folder (and on the committed
//! fixtures when present).

mod common;

use std::path::{Path, PathBuf};

use common::{json, serra, serra_ok};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The committed fixtures' folder, or `None` (saying which check is
/// skipped) when the checkout has none.
fn committed_fixtures(check: &str) -> Option<PathBuf> {
    let fixtures = root().join("fixtures/images");
    if fixtures.is_dir() {
        Some(fixtures)
    } else {
        eprintln!("skipping {check}: {} is absent", fixtures.display());
        None
    }
}

/// A synthetic frame: the vision crate's test pallet, written as PNG by
/// the binary's own dependency chain (`serra fixtures` may not exist yet),
/// so we draw it with plain PNG encoding here.
fn write_pallet(path: &Path, w: u32, h: u32) {
    let mut img = image::RgbImage::from_pixel(w, h, image::Rgb([120, 110, 95]));
    let (pw, ph) = (w / 4, h / 3);
    for r in 0..3 {
        for c in 0..4 {
            let (cx, cy) = ((pw / 2 + c * pw) as f64, (ph / 2 + r * ph) as f64);
            let pot = pw.min(ph) as f64 * 0.3;
            for y in 0..h {
                for x in 0..w {
                    let (dx, dy) = (x as f64 - cx, y as f64 - cy);
                    let d = dx.hypot(dy);
                    let a = dy.atan2(dx);
                    // A rosette of 9 leaves out to 1.6 pot radii.
                    let lobe = 0.75 + 0.25 * (9.0 * a + (r * 4 + c) as f64).cos();
                    if d < 1.6 * pot * lobe {
                        img.put_pixel(
                            x,
                            y,
                            image::Rgb([50, 130 + ((x / 7 + y / 5) % 3) as u8 * 10, 40]),
                        );
                    } else if d < pot {
                        img.put_pixel(x, y, image::Rgb([35, 30, 30]));
                    }
                }
            }
        }
    }
    img.save(path).expect("write the frame");
}

#[test]
fn detect_prints_the_contract_json_and_reports_bad_files_without_losing_others() {
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("pallet.png");
    write_pallet(&good, 640, 480);
    let bad = dir.path().join("broken.png");
    std::fs::write(&bad, b"this is not a PNG").unwrap();
    let missing = dir.path().join("missing.png");
    let overlay = dir.path().join("ov");
    let out = serra(&[
        "detect",
        good.to_str().unwrap(),
        bad.to_str().unwrap(),
        missing.to_str().unwrap(),
        "--json",
        "--overlay",
        overlay.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "bad files must give a non-zero exit");
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("broken.png") && stderr.contains("missing.png"),
        "{stderr}"
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON on stdout");
    let arr = v.as_array().expect("an array");
    assert_eq!(arr.len(), 1, "the good image is still processed");
    let im = &arr[0];
    assert_eq!(im["width"], 640);
    assert_eq!(im["height"], 480);
    assert!(im["image"].as_str().unwrap().ends_with("pallet.png"));
    assert!(im["empty_pots"].is_array());
    assert!(im.get("laser_spot_px").is_some());
    let plants = im["plants"].as_array().unwrap();
    assert_eq!(plants.len(), 12, "{plants:?}");
    for p in plants {
        for k in [
            "id",
            "center_px",
            "pot_radius_px",
            "canopy_center_px",
            "canopy_radius_px",
            "canopy_area_px",
            "flowers",
            "free_directions_deg",
            "free_directions_rim_seen",
            "confidence",
            "center_mm",
        ] {
            assert!(p.get(k).is_some(), "plant lacks {k}: {p}");
        }
        assert!(
            p["center_mm"].is_null(),
            "no camera given: center_mm is null"
        );
        let c = p["confidence"].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&c));
    }
    assert!(overlay.join("pallet.overlay.png").is_file());
}

#[test]
fn detect_reports_a_mesh_bench_and_warns_without_a_scale() {
    // A committed view of pots on a mesh bench (22 mm cells, about 20 px
    // at this scale), and one on a plastic tray.
    let fixtures = root().join("fixtures/images");
    let (mesh, tray) = (fixtures.join("img_0022.jpg"), fixtures.join("img_0002.jpg"));
    let out = serra_ok(&[
        "detect",
        mesh.to_str().unwrap(),
        tray.to_str().unwrap(),
        "--json",
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("no scale"), "{stderr}");
    assert_eq!(
        stderr.matches("no scale").count(),
        1,
        "once per run: {stderr}"
    );
    let v = json(&out);
    let m = &v[0]["mesh"];
    let period = m["period_px"].as_f64().expect("a mesh on the bench");
    assert!((15.0..25.0).contains(&period), "{m}");
    for s in m["strength"].as_array().unwrap() {
        assert!(s.as_f64().unwrap() >= 5.0, "{m}");
    }
    assert!((0.0..=1.0).contains(&m["share"].as_f64().unwrap()), "{m}");
    assert!(
        v[1]["mesh"].is_null(),
        "no mesh on the tray: {}",
        v[1]["mesh"]
    );
}

#[test]
fn detect_with_camera_and_pose_gives_base_frame_positions() {
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("pallet.png");
    write_pallet(&good, 640, 480);
    let cam = root().join("fixtures/camera.toml");
    let out = serra_ok(&[
        "detect",
        good.to_str().unwrap(),
        "--json",
        "--camera",
        cam.to_str().unwrap(),
        "--pose",
        "10,20,0",
    ]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for p in v[0]["plants"].as_array().unwrap() {
        let m = &p["center_mm"];
        assert!(m["x"].as_f64().unwrap() < 0.0, "{m}");
        assert!(m["y"].is_f64() && m["z"].is_f64());
    }
    let bad = serra(&["detect", good.to_str().unwrap(), "--pose", "1,2"]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--pose"));
}

#[test]
fn map_merges_views_into_a_valid_plant_map() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a.png");
    let b = dir.path().join("b.png");
    write_pallet(&a, 640, 480);
    write_pallet(&b, 640, 480);
    let poses = dir.path().join("poses.csv");
    std::fs::write(&poses, "image,u1,u2,u3\na.png,10,20,0\nb.png,10,20,0\n").unwrap();
    let out_map = dir.path().join("map.json");
    serra_ok(&[
        "map",
        a.to_str().unwrap(),
        b.to_str().unwrap(),
        "--poses",
        poses.to_str().unwrap(),
        "--out",
        out_map.to_str().unwrap(),
    ]);
    let map = serra_vision::plant_map::PlantMap::from_file(&out_map).expect("a valid plant map");
    // The same view twice: every plant once.
    assert_eq!(map.plants.len(), 12, "{:?}", map.plants);
    let text = std::fs::read_to_string(&out_map).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    for p in v["plants"].as_array().unwrap() {
        for k in [
            "id",
            "position",
            "pot_radius_mm",
            "canopy_radius_mm",
            "canopy_height_mm",
            "free_directions_deg",
        ] {
            assert!(p.get(k).is_some(), "{k} missing: {p}");
        }
    }
    // An image without a pose is an error for that image only.
    let c = dir.path().join("c.png");
    write_pallet(&c, 640, 480);
    let out = serra(&[
        "map",
        a.to_str().unwrap(),
        c.to_str().unwrap(),
        "--poses",
        poses.to_str().unwrap(),
        "--out",
        out_map.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("c.png"));
    assert!(out_map.is_file());
}

#[test]
fn eval_refuses_a_missing_folder_and_scores_the_committed_fixtures() {
    let out = serra(&["vision", "eval", "--fixtures", "/nonexistent/fixtures"]);
    assert_eq!(out.status.code(), Some(2));
    let Some(fixtures) = committed_fixtures("the fixture evaluation") else {
        return;
    };
    let s = eval_summary(&fixtures, &[]);
    for k in [
        "recall",
        "precision",
        "flower_count_abs_err",
        "flower_count_exact",
        "centre_err_mm",
        "canopy_radius_err_pct",
        "laser_err_px",
    ] {
        assert!(s.get(k).is_some(), "summary lacks {k}");
    }
    // Regression floors a little under what the committed fixtures score
    // (2026-12-22, with the pallets' patterns as the grid under closed
    // canopies: recall 0.981, precision 0.984, centre median 6.8 mm, 2.6
    // mm where the rim was fitted, canopy radius 3.0 %; before them 0.946,
    // 0.965, 7.1 mm and 3.7 %; with the nodes of a pattern judged by their
    // whole disc, recall 0.987; with marbled leaves closed before their
    // opening, recall 0.984, precision 0.987, canopy radius 3.98 %, where
    // five standard and five held-out sets gained 22 plants for 10 false
    // ones; with the canopy's far sectors and thin strays left out of its
    // radius, 3.05 %; with a pattern's empty nodes counted against it,
    // recall and precision 0.991, centre median 6.9 mm; with the rims cut
    // by the frame's edge judged as such, recall 0.994; see
    // docs/vision.md); the laser spot meets its target.
    assert!(s["laser_err_px"]["median"].as_f64().unwrap() <= 0.5, "{s}");
    assert!(s["recall"].as_f64().unwrap() >= 0.99, "{s}");
    // Flowers counted within one of the truth on the median (1 measured),
    // exactly on 46.7 % of the plants (40.4 % before one flower's blob was
    // capped, see `measure::FLOWER_RADIUS_MAX`).
    assert!(
        s["flower_count_abs_err"]["median"].as_f64().unwrap() <= 2.0,
        "{s}"
    );
    assert!(s["flower_count_exact"].as_f64().unwrap() >= 0.44, "{s}");
    // Free directions scored against the truth's rim cover: the rim in
    // sight and room for the stem's margin first (see
    // `measure::free_directions`), 76.0 % of 154 in free sectors (69.3 % of
    // 251 with the leaves' absence alone), 31 of 139 plants given a blocked
    // one (56 of 138 before), 70 of the 106 with a free gap given one and
    // none blocked (51 before); 47.1 % of the free runs found (67.2 %
    // before), measured with the lens-undone rims.
    let free = &s["free_directions"];
    assert!(free["reported"].as_u64().unwrap() >= 140, "{s}");
    assert!(
        s["free_direction_precision"].as_f64().unwrap() >= 0.69,
        "{s}"
    );
    assert!(s["free_plants_misled"].as_f64().unwrap() <= 0.25, "{s}");
    assert!(s["free_plants_served"].as_f64().unwrap() >= 0.62, "{s}");
    assert!(s["free_run_recall"].as_f64().unwrap() >= 0.45, "{s}");
    let fitted = &s["centre_err_mm_rim_fitted"];
    assert!(fitted["n"].as_u64().unwrap() >= 150, "{s}");
    // 2.86 mm before the rims were fitted with the lens's distortion
    // undone (see `pot::UndoneLens`), 0.98 mm since.
    assert!(fitted["median"].as_f64().unwrap() <= 1.5, "{s}");
    // Precision 0.990 since rims fitted around bare soil are empty pots
    // (0.984 before); 0.991 with a pattern's empty nodes counted against
    // it; 0.994 with stems placed well beyond the frame left out.
    assert!(s["precision"].as_f64().unwrap() >= 0.99, "{s}");
    assert!(s["centre_err_mm"]["median"].as_f64().unwrap() <= 7.5, "{s}");
    assert!(
        s["canopy_radius_err_pct"]["median"].as_f64().unwrap() <= 4.0,
        "{s}"
    );
    // Empty pots: 31 of 41 found, 2 false (32 and 2 before the rims were
    // fitted with the lens undone; 27 and 2 before the grid's
    // nodes were searched for them, 30 and 2 before the bare rims, 32 and
    // 2 before the leaves' closing, 31 and 1 before a pattern's empty
    // nodes counted against it, 31 and 2 before rim-less stems on bare
    // soil were taken for empty pots).
    assert!(s["empty_found"].as_u64().unwrap() >= 31, "{s}");
    assert!(s["empty_false"].as_u64().unwrap() <= 3, "{s}");
}

#[test]
fn the_pallet_patterns_find_plants_under_closed_canopies_and_bad_ones_are_refused() {
    // A pattern that is none of the forms, or a spacing that is no
    // spacing: exit 2, the pattern named, before any image is read.
    let img = root().join("fixtures/images/img_0000.jpg");
    for (bad, says) in [
        ("hexagonal", "\"hexagonal\""),
        ("square:5", "outside 20-2000 mm"),
        ("rows:140", "\"rows:140\""),
    ] {
        let out = serra(&["detect", img.to_str().unwrap(), "--json", "--pallet", bad]);
        assert_eq!(out.status.code(), Some(2), "{bad}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains("--pallet") && err.contains(says),
            "{bad}: {err}"
        );
        assert!(out.stdout.is_empty(), "{bad}");
    }
    let Some(fixtures) = committed_fixtures("the pattern evaluation") else {
        return;
    };
    // Without the patterns the grid comes from the rims alone, as before
    // them (2026-12-22: recall 0.946 and precision 0.965 without, 0.981
    // and 0.984 with the cell's three; the dense pallets 0.825 -> 0.982).
    let with = eval_summary(&fixtures, &[]);
    let without = eval_summary(&fixtures, &["--pallet", "none"]);
    let recall = |s: &serde_json::Value| s["recall"].as_f64().unwrap();
    let precision = |s: &serde_json::Value| s["precision"].as_f64().unwrap();
    assert!(
        recall(&with) >= recall(&without) + 0.02,
        "{with} / {without}"
    );
    assert!(
        precision(&with) >= precision(&without) + 0.01,
        "{with} / {without}"
    );
    // The pattern of the pallets at hand alone does as well.
    let square = eval_summary(
        &fixtures,
        &["--pallet", "square-176", "--pallet", "square:180"],
    );
    assert!(recall(&square) >= recall(&with) - 0.01, "{square} / {with}");
}

#[test]
fn eval_relights_the_fixtures_and_refuses_a_bad_relighting_by_name() {
    let fixtures = root().join("fixtures/images");
    let out = serra(&[
        "vision",
        "eval",
        "--fixtures",
        fixtures.to_str().unwrap(),
        "--relight",
        "gain=0.6,cast=1.2:1:x",
    ]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("relight cast"), "{err}");
    if committed_fixtures("the relit evaluation").is_none() {
        return;
    }
    // A frame at 0.6 of the exposure: still most plants (0.899 measured).
    let s = eval_summary(&fixtures, &["--relight", "gain=0.6"]);
    assert!(s["recall"].as_f64().unwrap() >= 0.85, "{s}");
}

#[test]
fn a_grey_card_measures_the_light_and_its_gains_restore_the_plants_under_it() {
    // A grey card (left) beside leaves under a magenta LED light (red 1.2,
    // green 0.85, blue 1.25 of white), as `serra vision white-balance`
    // measures it from the card's region.
    let dir = tempfile::tempdir().unwrap();
    let card = dir.path().join("card.png");
    let cast = [1.2f64, 0.85, 1.25];
    let img = image::RgbImage::from_fn(80, 60, |x, y| {
        let base = if x < 40 {
            [140.0, 140.0, 140.0]
        } else {
            [50.0, 130.0, 45.0]
        };
        let n = f64::from((x * 7 + y * 3) % 5) - 2.0;
        image::Rgb([0, 1, 2].map(|c| ((base[c] + n) * cast[c]).round().clamp(0.0, 255.0) as u8))
    });
    img.save(&card).unwrap();
    let v = json(&serra_ok(&[
        "vision",
        "white-balance",
        card.to_str().unwrap(),
        "--region",
        "4,4,32,52",
        "--json",
    ]));
    let gains: Vec<f64> = v["gains_rgb"]
        .as_array()
        .unwrap()
        .iter()
        .map(|g| g.as_f64().unwrap())
        .collect();
    // The gains undo the light, up to brightness.
    let undone: Vec<f64> = gains.iter().zip(cast).map(|(g, c)| g * c).collect();
    let m = undone.iter().sum::<f64>() / 3.0;
    for u in &undone {
        assert!((u / m - 1.0).abs() < 0.02, "{v}");
    }
    // A region off the image, or not four numbers: exit 2, named.
    for (region, says) in [("70,50,20,20", "not inside"), ("4,4,32", "--region")] {
        let out = serra(&[
            "vision",
            "white-balance",
            card.to_str().unwrap(),
            "--region",
            region,
        ]);
        assert_eq!(out.status.code(), Some(2), "{region}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(says), "{region}: {err}");
    }
    let out = serra(&[
        "vision",
        "eval",
        "--fixtures",
        ".",
        "--white-balance",
        "1:0:1",
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--white-balance"));
    let Some(fixtures) = committed_fixtures("the relit fixtures") else {
        return;
    };
    // The fixtures under that light: recall 0.744 as they come, 0.997
    // with the gains that undo it (2026-12-22, lens-undone rims).
    let wb = v["white_balance"].as_str().unwrap().to_string();
    let relight = "cast=1.2:0.85:1.25";
    let without = eval_summary(&fixtures, &["--relight", relight]);
    let with = eval_summary(&fixtures, &["--relight", relight, "--white-balance", &wb]);
    let recall = |s: &serde_json::Value| s["recall"].as_f64().unwrap();
    assert!(recall(&with) >= 0.98, "{with}");
    assert!(recall(&with) > recall(&without), "{with} / {without}");
    assert!(with["precision"].as_f64().unwrap() >= 0.98, "{with}");
}

#[test]
fn eval_holds_up_on_a_held_out_look() {
    // Pots, leaves and light the detector was not tuned on (white, grey
    // and blue pots, plain rounder leaves, other lamps): 12 views of seed
    // 77 scored recall 0.956, precision 0.982 and centre median 4.1 mm
    // (2026-12-15).
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    serra_ok(&[
        "fixtures", "generate", "--out", out, "--seed", "77", "--count", "12", "--style",
        "holdout", "--quiet",
    ]);
    let s = eval_summary(dir.path(), &[]);
    assert!(s["recall"].as_f64().unwrap() >= 0.92, "{s}");
    assert!(s["precision"].as_f64().unwrap() >= 0.95, "{s}");
    assert!(
        s["centre_err_mm"]["median"].as_f64().unwrap() <= 10.0,
        "{s}"
    );
}

/// The summary of `serra vision eval --fixtures DIR --json` with `extra`
/// arguments; its per-layout summaries are checked to add up to it.
fn eval_summary(fixtures: &std::path::Path, extra: &[&str]) -> serde_json::Value {
    let mut args = vec![
        "vision",
        "eval",
        "--fixtures",
        fixtures.to_str().unwrap(),
        "--json",
    ];
    args.extend_from_slice(extra);
    let v = json(&serra_ok(&args));
    let by = v["by_layout"].as_object().expect("by_layout");
    for k in ["frames", "true_positives", "false_positives", "misses"] {
        let parts: u64 = by.values().map(|l| l[k].as_u64().unwrap()).sum();
        assert_eq!(Some(parts), v["summary"][k].as_u64(), "by_layout {k}");
    }
    v["summary"].clone()
}

#[test]
fn calibrate_recovers_a_simulated_mount_and_writes_a_camera_file() {
    let dir = tempfile::tempdir().unwrap();
    let out_cam = dir.path().join("cam.toml");
    serra_ok(&[
        "vision",
        "calibrate",
        "--simulate",
        "--width",
        "480",
        "--out",
        out_cam.to_str().unwrap(),
    ]);
    let cam = serra_vision::camera_model::CameraModel::from_file(&out_cam).expect("a camera file");
    // The default perturbation is +6 mm on x3: recovered within 1.5 mm.
    assert!(
        (cam.mount.offset_mm[0] - 66.0).abs() < 1.5,
        "{:?}",
        cam.mount
    );
    let bad = dir.path().join("obs.csv");
    std::fs::write(&bad, "1,2,3\n").unwrap();
    let out = serra(&[
        "vision",
        "calibrate",
        "--observations",
        bad.to_str().unwrap(),
        "--out",
        out_cam.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("obs.csv line 1"));
}

#[test]
fn calibrate_recovers_intrinsics_from_chessboard_views() {
    use serra_vision::camera_model::CameraModel;
    let dir = tempfile::tempdir().unwrap();
    let views = dir.path().join("views");
    let (a, b) = (dir.path().join("a.toml"), dir.path().join("b.toml"));
    // Views rendered through a camera unlike the nominal one, then the
    // folder path on the written files.
    serra_ok(&[
        "vision",
        "calibrate",
        "--simulate-chessboard",
        "--save-views",
        views.to_str().unwrap(),
        "--out",
        a.to_str().unwrap(),
    ]);
    let mut truth = CameraModel::nominal().scaled_to(640, 480);
    truth.intrinsics.fx *= 1.03;
    truth.intrinsics.cx += 7.0;
    truth.intrinsics.cy -= 5.0;
    truth.distortion.k1 -= 0.02;
    let fit = CameraModel::from_file(&a).expect("a camera file");
    assert!(
        (fit.intrinsics.fx / truth.intrinsics.fx - 1.0).abs() < 0.005,
        "{:?}",
        fit.intrinsics
    );
    assert!(
        (fit.intrinsics.cx - truth.intrinsics.cx).abs() < 1.5,
        "{:?}",
        fit.intrinsics
    );
    assert!(
        (fit.intrinsics.cy - truth.intrinsics.cy).abs() < 1.5,
        "{:?}",
        fit.intrinsics
    );
    assert!(
        (fit.distortion.k1 - truth.distortion.k1).abs() < 0.01,
        "{:?}",
        fit.distortion
    );
    serra_ok(&[
        "vision",
        "calibrate",
        "--chessboard",
        views.to_str().unwrap(),
        "--out",
        b.to_str().unwrap(),
    ]);
    let again = CameraModel::from_file(&b).expect("a camera file");
    assert!((again.intrinsics.fx - fit.intrinsics.fx).abs() < 0.05);
    // Bad input: a square board, and a folder without enough views.
    let out = serra(&[
        "vision",
        "calibrate",
        "--simulate-chessboard",
        "--board",
        "7x7",
        "--out",
        b.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--board"));
    let few = dir.path().join("few");
    std::fs::create_dir_all(&few).unwrap();
    write_pallet(&few.join("not_a_board.png"), 320, 240);
    let out = serra(&[
        "vision",
        "calibrate",
        "--chessboard",
        few.to_str().unwrap(),
        "--out",
        b.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("at least 3 views") && err.contains("few"),
        "{err}"
    );
}

#[test]
fn bench_times_detector_and_baseline_per_frame_and_over_the_folder() {
    let img = root().join("fixtures/images/img_0000.jpg");
    if !img.is_file() {
        eprintln!("skipping: {} is absent", img.display());
        return;
    }
    let cam = root().join("fixtures/camera.toml");
    let out = serra(&[
        "vision",
        "bench",
        img.to_str().unwrap(),
        "--reps",
        "1",
        "--camera",
        cam.to_str().unwrap(),
    ]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for want in ["per frame (median)", "over the folder", "farmbot baseline"] {
        assert!(text.contains(want), "no {want:?} in:\n{text}");
    }
    // The stage table: every stage of the pipeline, each with a time.
    let stages = text
        .lines()
        .find_map(|l| l.strip_prefix("stages (median ms) "))
        .unwrap_or_else(|| panic!("no stage line in:\n{text}"));
    for stage in [
        "resize",
        "masks",
        "split",
        "rim_edges",
        "measure",
        "empty_pots",
        "laser",
    ] {
        let ms = stages
            .split(", ")
            .find_map(|p| p.split_once(' ').filter(|(n, _)| *n == stage))
            .and_then(|(_, v)| v.parse::<f64>().ok());
        assert!(ms.is_some_and(|v| v >= 0.0), "{stage} in {stages:?}");
    }
}

#[test]
fn a_reader_that_stops_early_ends_serra_detect_quietly() {
    // `serra detect --json | head`: the JSON of the committed fixtures
    // (about 300 kB) is far more than a pipe holds, so serra is still
    // writing when its reader goes away; it must end without a panic.
    use std::io::Read;
    use std::process::{Command, Stdio};
    let Some(fixtures) = committed_fixtures("the streamed detection") else {
        return;
    };
    let cam = root().join("fixtures/camera.toml");
    let mut child = Command::new(env!("CARGO_BIN_EXE_serra"))
        .args(["detect", "--json", "--camera"])
        .arg(&cam)
        .arg(&fixtures)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run serra");
    let mut head = [0u8; 16];
    child
        .stdout
        .take()
        .expect("stdout")
        .read_exact(&mut head)
        .expect("the start of the JSON");
    // The reader is gone (its end of the pipe dropped above).
    let out = child.wait_with_output().expect("serra ends");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        head.starts_with(b"["),
        "{:?}",
        String::from_utf8_lossy(&head)
    );
    assert!(!err.contains("panicked"), "{err}");
    assert_ne!(out.status.code(), Some(101), "{err}");
}
