//! The main job end to end through the real binary: `serra demo` on the
//! in-process simulated cell surveys, maps, plans, treats and reads the
//! simulator's truth file back, and what the truth says is checked against
//! what the controller reported.

use std::process::Command;

#[test]
fn demo_surveys_maps_plans_and_treats_the_pallet() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = Command::new(env!("CARGO_BIN_EXE_serra"))
        .args(["demo", "--json", "--out"])
        .arg(dir.path())
        .output()
        .expect("serra demo runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    // 0: everything found and treated; 1: the job ran but the map or the
    // treatment fell short of the scenario. Anything else is a failure.
    assert!(
        matches!(out.status.code(), Some(0) | Some(1)),
        "serra demo exited {:?}: {stderr}",
        out.status.code()
    );
    let report: serde_json::Value =
        serde_json::from_slice(&out.stdout).expect("the report is JSON");
    for f in ["plant_map.json", "plan.json", "report.json", "truth.json"] {
        assert!(dir.path().join(f).exists(), "{f} missing");
    }
    assert!(report["survey"]["frames"].as_u64().unwrap_or(0) >= 2);
    let mapped = report["map"]["plants_mapped"].as_u64().unwrap();
    let visits = report["plan"]["visits"].as_u64().unwrap();
    let skipped = report["plan"]["skipped"].as_array().unwrap().len() as u64;
    assert_eq!(
        visits + skipped,
        mapped,
        "every mapped plant visited or skipped"
    );
    let done = report["treatment"]["visits_done"].as_u64().unwrap();
    assert_eq!(done, visits, "every planned visit completed: {stderr}");
    // The truth file, written by the simulated board, against the plan.
    // Perfect agreement (every true plant treated exactly once) needs the
    // vision targets of issue 4; until then this guards the chain against
    // regressions: most plants found and treated once, double treatments
    // rare, the arm on its path.
    let truth = &report["truth"];
    let plants_true = report["map"]["plants_true"].as_u64().unwrap();
    let once = truth["plants_treated_once"].as_u64().unwrap();
    let twice = truth["plants_treated_more_than_once"].as_u64().unwrap();
    assert!(once <= done, "{once} plants treated once by {done} visits");
    assert!(
        2 * once >= plants_true,
        "only {once} of {plants_true} plants treated once"
    );
    // The in-process board keeps running in real time between jobs, so
    // runs differ slightly; a double treatment comes from a plant mapped
    // off its pot (issue 4).
    assert!(
        4 * twice <= plants_true,
        "{twice} of {plants_true} plants treated more than once"
    );
    let fe = report["treatment"]["max_following_error_mm"].as_f64();
    assert!(fe.unwrap_or(f64::INFINITY) < 3.0, "following error {fe:?}");
}

#[test]
fn demo_rejects_a_bad_scenario_with_exit_2() {
    let dir = tempfile::tempdir().expect("temp dir");
    let bad = dir.path().join("bad.json");
    std::fs::write(&bad, "{\"bench_x\": 1").unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_serra"))
        .args(["demo", "--scenario"])
        .arg(&bad)
        .arg("--out")
        .arg(dir.path())
        .output()
        .expect("serra demo runs");
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("bad.json"));
}

#[test]
fn demo_rejects_a_bad_pallet_pattern_with_exit_2_before_writing() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out_dir = dir.path().join("out");
    let out = Command::new(env!("CARGO_BIN_EXE_serra"))
        .args(["demo", "--pallet", "rows:140xabc", "--out"])
        .arg(&out_dir)
        .output()
        .expect("serra demo runs");
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--pallet") && err.contains("abc"), "{err}");
    assert!(!out_dir.exists(), "nothing written for a refused run");
}
