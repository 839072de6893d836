//! End-to-end: the real `serra plan` on plant maps written here (from the
//! built-in scenario's true plants, and by hand), checking the plan JSON
//! contract, every waypoint against an independent forward kinematics of
//! the paper's chain, the spray points under the plant's own canopy, no
//! waypoint inside another plant's canopy, the order no slower than the
//! serpentine, and bad inputs refused with exit code 2 naming file and field.

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;

fn serra() -> Command {
    Command::new(env!("CARGO_BIN_EXE_serra"))
}

/// The paper's chain (Eqs. 6-20) with the nominal dimensions, written
/// again here: commands to the tool-centre point.
fn fk(u: [f64; 3], tool: [f64; 3]) -> Option<[f64; 3]> {
    let (a2, b, c0, e, r) = (390.0f64, 300.0f64, 460.0f64, 740.0f64, 900.0f64);
    let (beta0, f0, g, h) = (19f64.to_radians(), 460.0f64, 600.0f64, 200.0f64);
    let (lambda, gamma) = (20f64.to_radians(), 74f64.to_radians());
    let k = 4.0;
    let (umin, umax) = ([0.0, 0.0, 0.0], [74.14, 75.25, 100.0]);
    for i in 0..3 {
        if !(u[i] >= umin[i] - 1e-9 && u[i] <= umax[i] + 1e-9) {
            return None;
        }
    }
    let c = c0 + k * u[0];
    let rho = ((e * e + b * b - c * c) / (2.0 * e * b)).acos() - beta0;
    let d1 = 2.0 * r * rho.sin();
    let f = f0 + k * u[1];
    let phi = ((g * g + h * h - f * f) / (2.0 * g * h)).acos();
    let theta2 = phi + lambda + gamma - std::f64::consts::FRAC_PI_2;
    let d3 = k * u[2];
    let [x3, y3, z3] = tool;
    let (s, co) = theta2.sin_cos();
    Some([
        -z3 - d3,
        -x3 * s + (a2 + y3) * co,
        x3 * co + (a2 + y3) * s + d1,
    ])
}

struct Tmp(PathBuf);
impl Tmp {
    fn new(name: &str) -> Self {
        let d = std::env::temp_dir().join(format!("serra-plan-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        Tmp(d)
    }
    fn file(&self, name: &str, text: &str) -> PathBuf {
        let p = self.0.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }
}
impl Drop for Tmp {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn builtin_map(pallet: usize) -> String {
    let s = serra_motion::scenario::Scenario::builtin();
    let map = serra_planner::plant_map::from_scenario(&s, pallet, 10.0);
    serde_json::to_string_pretty(&map).unwrap()
}

fn run_plan(map: &Path, task: &str, extra: &[&str]) -> Value {
    let out = serra()
        .args(["plan", "--plants"])
        .arg(map)
        .args(["--task", task, "--json"])
        .args(extra)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "serra plan failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn num(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

fn pos(v: &Value) -> [f64; 3] {
    [num(&v["x"]), num(&v["y"]), num(&v["z"])]
}

/// Check a plan against its map: the contract and the physical rules.
fn check(map_text: &str, plan: &Value, task: &str) {
    let map: Value = serde_json::from_str(map_text).unwrap();
    let plants = map["plants"].as_array().unwrap();
    let tool = if task == "spray" {
        [0.0, 0.0, 180.0]
    } else {
        [0.0, 40.0, 160.0]
    };
    let visits = plan["visits"].as_array().unwrap();
    let skipped = plan["skipped"].as_array().unwrap();
    let mut ids: Vec<String> = visits
        .iter()
        .map(|v| v["plant_id"].as_str().unwrap().to_string())
        .collect();
    for s in skipped {
        ids.push(s["plant_id"].as_str().unwrap().to_string());
        assert!(!s["reason"].as_str().unwrap().is_empty());
    }
    ids.sort();
    let mut want: Vec<String> = plants
        .iter()
        .map(|p| p["id"].as_str().unwrap().to_string())
        .collect();
    want.sort();
    assert_eq!(ids, want, "every plant visited once or skipped");
    for (k, v) in visits.iter().enumerate() {
        assert_eq!(v["order"].as_u64().unwrap() as usize, k + 1);
        let id = v["plant_id"].as_str().unwrap();
        let own = plants.iter().find(|p| p["id"] == id).unwrap();
        let c = pos(&own["position"]);
        let dir = num(&v["entry_direction_deg"]);
        assert!((0.0..360.0).contains(&dir));
        assert!(num(&v["expected_s"]) > 0.0);
        let (dose_g, steps) = (num(&v["dose_g"]), v["steps"].as_u64().unwrap());
        let wps = v["waypoints"].as_array().unwrap();
        assert!(wps.len() >= 3);
        let mut work = 0;
        for w in wps {
            let p = pos(&w["position"]);
            let u: Vec<f64> = w["commands"].as_array().unwrap().iter().map(num).collect();
            let q = fk([u[0], u[1], u[2]], tool)
                .unwrap_or_else(|| panic!("{id}: commands {u:?} outside the box"));
            for i in 0..3 {
                assert!(
                    (q[i] - p[i]).abs() < 1e-6,
                    "{id}: FK {q:?} vs waypoint {p:?}"
                );
            }
            for o in plants {
                if o["id"] == id {
                    continue;
                }
                let oc = pos(&o["position"]);
                let d = (p[1] - oc[1]).hypot(p[2] - oc[2]);
                let top = oc[0] + num(&o["canopy_height_mm"]);
                assert!(
                    !(d < num(&o["canopy_radius_mm"]) && p[0] < top),
                    "{id}: waypoint {p:?} inside the canopy of {}",
                    o["id"]
                );
            }
            let d = (p[1] - c[1]).hypot(p[2] - c[2]);
            match w["action"].as_str().unwrap() {
                "move" => {}
                "spray" => {
                    work += 1;
                    assert!(
                        d < num(&own["canopy_radius_mm"]),
                        "{id}: spray point outside the canopy"
                    );
                    assert!(
                        p[0] > c[0] && p[0] < c[0] + num(&own["canopy_height_mm"]),
                        "{id}: spray height"
                    );
                }
                "dose" => {
                    work += 1;
                    assert!(
                        d < num(&own["pot_radius_mm"]),
                        "{id}: dose not over the soil"
                    );
                    assert!(p[0] > c[0]);
                }
                other => panic!("unknown action {other}"),
            }
        }
        if task == "spray" {
            assert_eq!(work, 4, "{id}: K = 4 spray points");
            assert_eq!((dose_g, steps), (0.0, 0));
        } else {
            assert_eq!(work, 1);
            assert!(dose_g > 0.0 && steps > 0);
        }
    }
    let total = num(&plan["total_s"]);
    let base = num(&plan["baseline_serpentine_s"]);
    assert!(
        total > 0.0 && total <= base + 1e-9,
        "plan {total} vs serpentine {base}"
    );
    let pph = num(&plan["plants_per_hour"]);
    assert!((pph - visits.len() as f64 * 3600.0 / total).abs() < 1e-6);
}

#[test]
fn plans_for_the_builtin_scenario_keep_the_contract_and_the_rules() {
    let tmp = Tmp::new("builtin");
    for pallet in 0..2 {
        let text = builtin_map(pallet);
        let map = tmp.file(&format!("map{pallet}.json"), &text);
        for task in ["spray", "fertilise"] {
            let png = tmp.0.join(format!("route-{pallet}-{task}.png"));
            let plan = run_plan(&map, task, &["--plot", png.to_str().unwrap()]);
            check(&text, &plan, task);
            assert!(
                plan["skipped"].as_array().unwrap().is_empty(),
                "{}",
                plan["skipped"]
            );
            let bytes = std::fs::read(&png).unwrap();
            assert_eq!(&bytes[..4], b"\x89PNG");
        }
    }
}

#[test]
fn a_map_made_elsewhere_with_unreachable_and_crowded_plants() {
    let tmp = Tmp::new("elsewhere");
    let text = r#"{"plants":[
      {"id":"a","position":{"x":-510,"y":-100,"z":800},"pot_radius_mm":65,"canopy_radius_mm":110,"canopy_height_mm":95,"free_directions_deg":[180]},
      {"id":"b","position":{"x":-505,"y":100,"z":820},"pot_radius_mm":60,"canopy_radius_mm":100,"canopy_height_mm":120},
      {"id":"c","position":{"x":-500,"y":0,"z":1050},"pot_radius_mm":70,"canopy_radius_mm":120,"canopy_height_mm":110,"free_directions_deg":[0,90]},
      {"id":"far","position":{"x":-500,"y":0,"z":2600},"pot_radius_mm":70,"canopy_radius_mm":120,"canopy_height_mm":110},
      {"id":"low","position":{"x":-500,"y":-150,"z":1300},"pot_radius_mm":60,"canopy_radius_mm":90,"canopy_height_mm":10}
    ]}"#;
    let map = tmp.file("map.json", text);
    let spray = run_plan(&map, "spray", &[]);
    check(text, &spray, "spray");
    let skipped: Vec<&str> = spray["skipped"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["plant_id"].as_str().unwrap())
        .collect();
    assert!(
        skipped.contains(&"far") && skipped.contains(&"low"),
        "{skipped:?}"
    );
    // The free direction given for plant a is the one used.
    let a = spray["visits"]
        .as_array()
        .unwrap()
        .iter()
        .find(|v| v["plant_id"] == "a")
        .unwrap();
    assert_eq!(num(&a["entry_direction_deg"]), 180.0);
    let params = tmp.file("p.toml", "[fertilise]\nrule = \"canopy_area\"\ngrams_per_dm2 = 1.0\n[fertilise.overrides]\nb = 3.3\n");
    let fert = run_plan(&map, "fertilise", &["--params", params.to_str().unwrap()]);
    check(text, &fert, "fertilise");
    let b = fert["visits"]
        .as_array()
        .unwrap()
        .iter()
        .find(|v| v["plant_id"] == "b")
        .unwrap();
    assert_eq!(b["dose"]["rule"], "override");
    // 3.3 g at 0.8 g per cell: 4 cells = 3.2 g, 100 steps.
    assert_eq!(b["steps"].as_u64(), Some(100));
    assert!((num(&b["dose"]["rounding_error_g"]) + 0.1).abs() < 1e-9);
}

fn expect_input_error(args: &[&str], must: &[&str]) {
    let out = serra().args(args).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    for m in must {
        assert!(err.contains(m), "{args:?}: {err:?} lacks {m:?}");
    }
}

#[test]
fn bad_inputs_exit_2_naming_file_and_field() {
    let tmp = Tmp::new("bad");
    let good = r#"{"id":"a","position":{"x":-500,"y":0,"z":900},"pot_radius_mm":65,"canopy_radius_mm":110,"canopy_height_mm":95}"#;
    let cases = [
        (
            "syntax.json",
            "{\"plants\": [".to_string(),
            vec!["syntax.json"],
        ),
        (
            "nan.json",
            format!("{{\"plants\":[{}]}}", good.replace("-500", "NaN")),
            vec!["nan.json"],
        ),
        (
            "neg.json",
            format!(
                "{{\"plants\":[{}]}}",
                good.replace("\"pot_radius_mm\":65", "\"pot_radius_mm\":-65")
            ),
            vec!["neg.json", "plants[0].pot_radius_mm"],
        ),
        (
            "dup.json",
            format!("{{\"plants\":[{good},{good}]}}"),
            vec!["dup.json", "plants[1].id"],
        ),
        (
            "missing.json",
            format!(
                "{{\"plants\":[{}]}}",
                good.replace("\"canopy_height_mm\":95", "\"x\":1")
            ),
            vec!["missing.json", "canopy_height_mm"],
        ),
    ];
    for (name, text, must) in &cases {
        let f = tmp.file(name, text);
        expect_input_error(
            &["plan", "--plants", f.to_str().unwrap(), "--task", "spray"],
            must,
        );
    }
    let map = tmp.file("ok.json", &format!("{{\"plants\":[{good}]}}"));
    let m = map.to_str().unwrap();
    expect_input_error(
        &[
            "plan",
            "--plants",
            "/nonexistent/map.json",
            "--task",
            "spray",
        ],
        &["/nonexistent/map.json"],
    );
    let p = tmp.file("bad.toml", "[spray]\nazimuths = 0\n");
    expect_input_error(
        &[
            "plan",
            "--plants",
            m,
            "--task",
            "spray",
            "--params",
            p.to_str().unwrap(),
        ],
        &["bad.toml", "spray.azimuths"],
    );
    let p = tmp.file("unknown.toml", "[spray]\npulse = 3\n");
    expect_input_error(
        &[
            "plan",
            "--plants",
            m,
            "--task",
            "spray",
            "--params",
            p.to_str().unwrap(),
        ],
        &["unknown.toml", "pulse"],
    );
    let p = tmp.file("type.toml", "[dispenser]\nsteps_per_turn = \"many\"\n");
    expect_input_error(
        &[
            "plan",
            "--plants",
            m,
            "--task",
            "spray",
            "--params",
            p.to_str().unwrap(),
        ],
        &["type.toml", "steps_per_turn"],
    );
    let r = tmp.file("robot.toml", "a2 = 1\n");
    expect_input_error(
        &[
            "plan",
            "--plants",
            m,
            "--task",
            "spray",
            "--robot",
            r.to_str().unwrap(),
        ],
        &["robot.toml"],
    );
    expect_input_error(&["plan", "--plants", m, "--task", "paint"], &["paint"]);
}
