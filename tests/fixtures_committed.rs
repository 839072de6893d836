//! The committed set in `fixtures/images/`: every image has valid ground
//! truth of its own size, the set is large enough and small enough, and the
//! command in its README reproduces images byte for byte.

use std::path::{Path, PathBuf};
use std::process::Command;

use serra_vision::ground_truth::GroundTruth;

fn images_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/images")
}

#[test]
fn committed_set_is_complete_and_consistent() {
    let dir = images_dir();
    let mut images = 0;
    let mut bytes = 0u64;
    let mut layouts = std::collections::BTreeSet::new();
    let mut pairs = 0;
    for e in std::fs::read_dir(&dir).unwrap() {
        let p = e.unwrap().path();
        bytes += std::fs::metadata(&p).unwrap().len();
        if p.extension().and_then(|x| x.to_str()) != Some("jpg") {
            continue;
        }
        images += 1;
        let gt = GroundTruth::from_file(&p.with_extension("json")).unwrap();
        let img = image::open(&p).unwrap();
        assert_eq!((img.width(), img.height()), (gt.width, gt.height), "{p:?}");
        assert_eq!(
            (gt.camera.intrinsics.width, gt.camera.intrinsics.height),
            (gt.width, gt.height)
        );
        assert_eq!(gt.image, p.file_name().unwrap().to_str().unwrap());
        layouts.insert(gt.layout.clone());
        if gt.pair.is_some() {
            pairs += 1;
        }
    }
    assert!(images >= 40, "only {images} images");
    assert!(bytes < 6_500_000, "the set is {bytes} bytes");
    assert!(layouts.len() >= 4, "{layouts:?}");
    assert!(pairs >= 10, "{pairs} images in laser pairs");
}

#[test]
fn readme_command_reproduces_committed_images_byte_for_byte() {
    let dir = images_dir();
    let readme = std::fs::read_to_string(dir.join("README.md")).unwrap();
    let cmd = "serra fixtures generate --out fixtures/images --seed 2026 --count 40";
    assert!(readme.contains(cmd), "README must give the exact command");
    let out = tempfile::tempdir().unwrap();
    for start in ["3", "18"] {
        let status = Command::new(env!("CARGO_BIN_EXE_serra"))
            .args(["fixtures", "generate", "--quiet", "--seed", "2026"])
            .args(["--start", start, "--count", "1", "--out"])
            .arg(out.path())
            .status()
            .unwrap();
        assert!(status.success());
    }
    for f in [
        "img_0003.jpg",
        "img_0003.json",
        "img_0003_laser_off.jpg",
        "img_0018.jpg",
        "img_0018.json",
    ] {
        assert!(
            std::fs::read(dir.join(f)).unwrap() == std::fs::read(out.path().join(f)).unwrap(),
            "{f} is not reproduced by the README command"
        );
    }
}
