//! End to end: `serra fixtures generate` writes images with valid ground
//! truth, deterministically, and refuses bad input with exit code 2.

use std::path::Path;
use std::process::Command;

use serra_vision::ground_truth::GroundTruth;

fn serra() -> Command {
    Command::new(env!("CARGO_BIN_EXE_serra"))
}

fn generate(out: &Path, extra: &[&str]) -> std::process::Output {
    serra()
        .args(["fixtures", "generate", "--quiet", "--out"])
        .arg(out)
        .args(extra)
        .output()
        .expect("run serra")
}

#[test]
fn generate_writes_images_and_valid_ground_truth() {
    let dir = tempfile::tempdir().unwrap();
    let size = ["--width", "320", "--height", "240"];
    let mut args = vec!["--seed", "3", "--count", "5"];
    args.extend(size);
    let out = generate(dir.path(), &args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut stems: Vec<String> = (0..5).map(|i| format!("img_{i:04}")).collect();
    stems.push("img_0003_laser_off".into());
    for stem in &stems {
        let img = dir.path().join(format!("{stem}.jpg"));
        let gt = GroundTruth::from_file(&dir.path().join(format!("{stem}.json"))).unwrap();
        let decoded = image::open(&img).unwrap().to_rgb8();
        assert_eq!((decoded.width(), decoded.height()), (320, 240));
        assert_eq!((gt.width, gt.height), (320, 240));
        assert_eq!(gt.camera.intrinsics.width, 320);
        assert_eq!(gt.image, format!("{stem}.jpg"));
        assert_eq!(gt.seed, 3);
        assert!(!gt.plants.is_empty());
        assert!(
            gt.plants.iter().any(|p| p.in_view),
            "{stem}: no plant in view"
        );
        for p in &gt.plants {
            assert!(p.pot_radius_px > 0.0 && p.pot_radius_mm > 0.0);
            assert_eq!(p.empty, p.canopy_outline_px.is_empty());
        }
        assert_eq!(gt.laser_on, gt.laser.is_some());
    }
    let on = GroundTruth::from_file(&dir.path().join("img_0003.json")).unwrap();
    let off = GroundTruth::from_file(&dir.path().join("img_0003_laser_off.json")).unwrap();
    assert!(on.laser_on && !off.laser_on);
    assert_eq!(on.pair.as_deref(), Some("img_0003_laser_off.jpg"));
    assert_eq!(on.pose, off.pose);

    // Image i depends only on the seed and i: a slice reproduces it.
    let again = tempfile::tempdir().unwrap();
    let mut args = vec!["--seed", "3", "--start", "3", "--count", "1"];
    args.extend(size);
    let out = generate(again.path(), &args);
    assert!(out.status.success());
    for f in ["img_0003.jpg", "img_0003_laser_off.jpg", "img_0003.json"] {
        assert_eq!(
            std::fs::read(dir.path().join(f)).unwrap(),
            std::fs::read(again.path().join(f)).unwrap(),
            "{f} differs"
        );
    }
}

#[test]
fn bad_input_exits_with_2_and_names_it() {
    let dir = tempfile::tempdir().unwrap();
    let out = generate(dir.path(), &["--width", "10"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--width"));
    let missing = dir.path().join("nope.json");
    let out = generate(dir.path(), &["--scenario", missing.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("nope.json"));
    let cam = dir.path().join("cam.toml");
    std::fs::write(&cam, "[intrinsics]\nfx = -3\n").unwrap();
    let out = generate(dir.path(), &["--camera", cam.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("cam.toml"));
    let out = generate(dir.path(), &["--style", "glossy"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--style glossy"));
}

#[test]
fn holdout_style_draws_its_own_pots_and_lamps() {
    use serra_motion::scenario::PotColour;
    let dir = tempfile::tempdir().unwrap();
    let args = [
        "--seed", "4", "--count", "3", "--width", "320", "--height", "240", "--style", "holdout",
    ];
    let out = generate(dir.path(), &args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut colours = Vec::new();
    for i in 0..3 {
        let gt = GroundTruth::from_file(&dir.path().join(format!("img_{i:04}.json"))).unwrap();
        colours.extend(gt.plants.iter().map(|p| p.pot_colour));
        // Its own lamps, not the standard set's (jittered) casts.
        let cast = gt.conditions.colour_cast;
        assert!(
            [
                [1.16, 1.0, 0.78],
                [1.1, 0.9, 1.16],
                [0.9, 0.98, 1.15],
                [1.0, 1.0, 1.0]
            ]
            .contains(&cast),
            "{cast:?}"
        );
    }
    assert!(
        colours.iter().all(|c| matches!(
            c,
            PotColour::White | PotColour::Grey | PotColour::Blue | PotColour::Black
        )),
        "{colours:?}"
    );
    assert!(
        colours.iter().any(|c| *c != PotColour::Black),
        "{colours:?}"
    );
}
