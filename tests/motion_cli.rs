//! End-to-end tests of `serra motion` through the real binary: against
//! `serra sim` over TCP, and against the in-process simulator.

mod common;

use common::{json, serra, Sim};

fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn move_over_tcp_homes_reaches_and_reports_the_contract_json() {
    let dir = tempfile::tempdir().unwrap();
    let sim = Sim::start(&dir.path().join("truth.json"), &[]);
    // The simulator starts at u = (1, 37.625, 1): a short move.
    let out = serra(&[
        "motion",
        "move",
        "--link",
        &sim.uri(),
        "--commands",
        "3,36,4",
        "--json",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let v = json(&out);
    assert_eq!(v["reached"], true, "{v}");
    for k in ["x", "y", "z"] {
        assert!(v["final_position"][k].is_f64(), "{v}");
    }
    let u = v["final_commands"].as_array().unwrap();
    for (i, want) in [3.0, 36.0, 4.0].iter().enumerate() {
        let got = u[i].as_f64().unwrap();
        assert!(
            (got - want).abs() <= 0.06,
            "u{} = {got}, wanted {want}",
            i + 1
        );
    }
    let fe = v["max_following_error_mm"].as_f64().unwrap();
    assert!(fe > 0.0 && fe < 3.0, "{fe}");
    assert!(v["duration_s"].as_f64().unwrap() > 0.5);
    assert!(v["homing_s"].as_f64().unwrap() > 0.0);
    assert_eq!(v["fault"], serde_json::Value::Null);
}

#[test]
fn move_to_a_position_matches_the_forward_kinematics() {
    // In-process simulator: simulated time, fast.
    let fk = serra(&["kinematics", "fk", "--commands", "20,30,40", "--json"]);
    assert!(fk.status.success(), "{}", stderr(&fk));
    let p = json(&fk);
    let pos = &p["position"];
    let arg = format!(
        "{},{},{}",
        pos["x"].as_f64().unwrap(),
        pos["y"].as_f64().unwrap(),
        pos["z"].as_f64().unwrap()
    );
    let out = serra(&[
        "motion",
        "move",
        "--link",
        "sim",
        "--position",
        &arg,
        "--json",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let v = json(&out);
    assert_eq!(v["reached"], true);
    let u = v["final_commands"].as_array().unwrap();
    for (i, want) in [20.0, 30.0, 40.0].iter().enumerate() {
        assert!((u[i].as_f64().unwrap() - want).abs() <= 0.06, "{v}");
    }
}

#[test]
fn unreachable_target_exits_2_naming_the_limit() {
    let out = serra(&[
        "motion",
        "move",
        "--link",
        "sim",
        "--commands",
        "10,20,150",
        "--json",
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    let e = stderr(&out);
    assert!(e.contains("u3") && e.contains("command box"), "{e}");
    let out = serra(&["motion", "move", "--link", "sim", "--position", "0,0,99999"]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    let out = serra(&["motion", "move", "--link", "sim", "--commands", "1,2"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("--commands"));
}

#[test]
fn bad_uri_is_input_and_a_dead_link_is_failure() {
    let out = serra(&[
        "motion",
        "move",
        "--link",
        "ftp://x",
        "--commands",
        "3,36,4",
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    // A port nobody listens on: bind one and drop it.
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let uri = format!("tcp://127.0.0.1:{port}");
    let out = serra(&["motion", "move", "--link", &uri, "--commands", "3,36,4"]);
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    assert!(stderr(&out).contains("127.0.0.1"), "{}", stderr(&out));
}

#[test]
fn a_jammed_axis_faults_and_exits_1_with_the_fault_in_the_json() {
    let dir = tempfile::tempdir().unwrap();
    let sim = Sim::start(
        &dir.path().join("truth.json"),
        &["--stall-axis", "2", "--fault-after", "0"],
    );
    let out = serra(&[
        "motion",
        "move",
        "--link",
        &sim.uri(),
        "--commands",
        "2,45,2",
        "--json",
    ]);
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    let v = json(&out);
    assert_eq!(v["reached"], false);
    assert_eq!(v["state"], "fault");
    assert!(v["fault"].is_object(), "{v}");
    assert!(stderr(&out).contains("did not reach"), "{}", stderr(&out));
}

#[test]
fn step_writes_a_plot_and_prints_metrics() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("step.png");
    let out = serra(&[
        "motion",
        "step",
        "--axis",
        "2",
        "--to",
        "45",
        "--plot",
        png.to_str().unwrap(),
        "--json",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let v = json(&out);
    let t = &v["truth"];
    assert!(t["overshoot_pct"].as_f64().unwrap() <= 2.0, "{v}");
    assert!(t["settling_time_s"].as_f64().unwrap() < 2.0, "{v}");
    assert!(t["steady_state_error_mm"].as_f64().unwrap() <= 0.1, "{v}");
    let bytes = std::fs::read(&png).unwrap();
    assert!(bytes.len() > 10_000 && bytes.starts_with(b"\x89PNG"));
    let out = serra(&["motion", "step", "--axis", "4", "--to", "1"]);
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn run_executes_a_plan_with_spray_and_dose_actions() {
    let dir = tempfile::tempdir().unwrap();
    let plan = dir.path().join("plan.json");
    let text = serde_json::json!({
        "visits": [
            {"waypoints": [
                {"commands": [20.0, 30.0, 30.0], "action": "move"},
                {"commands": [20.0, 30.0, 40.0], "action": "spray", "spray_ms": 200}
            ]},
            {"waypoints": [
                {"commands": [25.0, 35.0, 30.0], "action": "dose", "dispenser_steps": 40}
            ]}
        ]
    });
    std::fs::write(&plan, text.to_string()).unwrap();
    let out = serra(&[
        "motion",
        "run",
        "--link",
        "sim",
        "--plan",
        plan.to_str().unwrap(),
        "--json",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let v = json(&out);
    assert_eq!(v["reached"], true, "{v}");
    assert_eq!(v["waypoints_done"], 3);
    std::fs::write(
        &plan,
        r#"{"visits": [{"waypoints": [{"commands": [1,2,3], "action": "weld"}]}]}"#,
    )
    .unwrap();
    let out = serra(&[
        "motion",
        "run",
        "--link",
        "sim",
        "--plan",
        plan.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("weld"), "{}", stderr(&out));
}

/// The end-to-end chain: the scenario's plants as a plant map, `serra plan`
/// makes the visits, `serra motion run` executes them (home, approach,
/// descent, slide under the leaves, spray, retreat) on the simulator.
#[test]
fn plan_then_run_sprays_the_first_plants() {
    use serra_motion::scenario::Scenario;
    use serra_vision::plant_map::{MappedPlant, PlantMap};
    let s = Scenario::builtin();
    let plants: Vec<MappedPlant> = s
        .placed(0)
        .into_iter()
        .filter_map(|p| {
            let plant = p.pot.plant.as_ref()?;
            Some(MappedPlant {
                id: p.pot.id.clone(),
                position: p.rim_centre,
                pot_radius_mm: p.pot.rim_radius_mm,
                canopy_radius_mm: plant.canopy_radius_mm,
                canopy_height_mm: plant.canopy_height_mm,
                free_directions_deg: Vec::new(),
                pallet: Some(p.pallet.to_string()),
                canopy_center: None,
                flowers: None,
                confidence: None,
                views: None,
                position_sigma_mm: None,
            })
        })
        .take(2)
        .collect();
    assert_eq!(plants.len(), 2);
    let dir = tempfile::tempdir().unwrap();
    let map = dir.path().join("map.json");
    std::fs::write(
        &map,
        serde_json::to_string(&PlantMap {
            plants,
            empty_pots: Vec::new(),
        })
        .unwrap(),
    )
    .unwrap();
    let out = serra(&[
        "plan",
        "--plants",
        map.to_str().unwrap(),
        "--task",
        "spray",
        "--json",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let plan = dir.path().join("plan.json");
    std::fs::write(&plan, &out.stdout).unwrap();
    let p = json(&out);
    let n_wp: usize = p["visits"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v["waypoints"].as_array().unwrap().len())
        .sum();
    assert!(n_wp > 0, "{p}");
    let out = serra(&[
        "motion",
        "run",
        "--link",
        "sim",
        "--plan",
        plan.to_str().unwrap(),
        "--json",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let v = json(&out);
    assert_eq!(v["reached"], true, "{v}");
    // Home, every visit's waypoints, home again.
    assert_eq!(
        v["waypoints_done"].as_u64().unwrap() as usize,
        n_wp + 2,
        "{v}"
    );
    assert!(v["max_following_error_mm"].as_f64().unwrap() < 3.0, "{v}");
}
