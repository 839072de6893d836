//! End-to-end tests of `serra robot` and `serra kinematics`, running the
//! real binary. FK is checked against an independent implementation of the
//! paper's chain (Eqs. 6-20) written here from the paper, on hundreds of
//! random commands.

use std::path::Path;
use std::process::{Command, Output};

fn serra(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_serra"))
        .args(args)
        .output()
        .expect("run serra")
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The paper's chain, Eqs. 6-20, written independently of the library:
/// (x, y, z) = (-d3, a2 sin(delta) + y0, 2 r sin(rho) - a2 cos(delta) + z0).
fn paper_fk(p: &serde_json::Value, u: [f64; 3]) -> [f64; 3] {
    let g = |k: &str| p[k].as_f64().unwrap();
    let c = g("c0") + g("k1") * u[0];
    let rho = ((g("e").powi(2) + g("b").powi(2) - c * c) / (2.0 * g("e") * g("b"))).acos()
        - g("beta0_deg").to_radians();
    let f = g("f0") + g("k2") * u[1];
    let phi = ((g("g").powi(2) + g("h").powi(2) - f * f) / (2.0 * g("g") * g("h"))).acos();
    let delta = phi + g("lambda_deg").to_radians() + g("gamma_deg").to_radians();
    let d3 = g("k3") * u[2];
    [
        -d3,
        g("a2") * delta.sin() + g("y0"),
        2.0 * g("r") * rho.sin() - g("a2") * delta.cos() + g("z0"),
    ]
}

/// A small deterministic generator (no dependency on the crate's RNG).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn robot_json(extra: &[&str]) -> serde_json::Value {
    let mut args = vec!["robot", "--json"];
    args.extend_from_slice(extra);
    let o = serra(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    serde_json::from_str(&stdout(&o)).unwrap()
}

#[test]
fn robot_json_has_the_contract_keys() {
    let v = robot_json(&[]);
    for k in [
        "a2",
        "b",
        "c0",
        "e",
        "r",
        "beta0_deg",
        "f0",
        "g",
        "h",
        "lambda_deg",
        "gamma_deg",
        "k1",
        "k2",
        "k3",
        "y0",
        "z0",
    ] {
        assert!(v[k].is_f64(), "key {k} missing or not a number: {v}");
    }
    assert_eq!(v["u_min"].as_array().unwrap().len(), 3);
    assert_eq!(v["u_max"].as_array().unwrap().len(), 3);
    assert!(v["tools"]["sprayer"]["z3"].is_f64());
    assert_eq!(v["a2"], 390.0);
    // The table form is readable and names the parameters.
    let o = serra(&["robot"]);
    assert!(o.status.success());
    assert!(stdout(&o).contains("beta0_deg") && stdout(&o).contains("command box"));
}

#[test]
fn robot_file_round_trips_and_bad_files_are_named() {
    let dir = tempfile::tempdir().unwrap();
    // JSON -> TOML with the same names -> --robot gives the same JSON.
    let mut v = robot_json(&[]);
    v["a2"] = serde_json::json!(401.5);
    v["z0"] = serde_json::json!(-12.25);
    let toml_text = toml::to_string(&v).unwrap();
    let path = dir.path().join("r.toml");
    std::fs::write(&path, &toml_text).unwrap();
    let back = robot_json(&["--robot", path.to_str().unwrap()]);
    assert_eq!(back, v);

    // An impossible value: exit 2, names file and field.
    let bad = toml_text.replace("k2 = 4.0", "k2 = -1.0");
    let p = dir.path().join("bad.toml");
    std::fs::write(&p, bad).unwrap();
    let o = serra(&["robot", "--robot", p.to_str().unwrap(), "--json"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("bad.toml")
            && stderr(&o).contains("k2")
            && stderr(&o).contains("line "),
        "{}",
        stderr(&o)
    );

    // A missing field and a syntax error: file, field / line.
    let p = dir.path().join("missing.toml");
    std::fs::write(&p, toml_text.replace("f0 = 460.0\n", "")).unwrap();
    let o = serra(&["robot", "--robot", p.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("missing.toml") && stderr(&o).contains("f0"),
        "{}",
        stderr(&o)
    );
    let p = dir.path().join("syntax.toml");
    std::fs::write(&p, format!("{toml_text}\nbroken = = 3\n")).unwrap();
    let o = serra(&["robot", "--robot", p.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("syntax.toml") && stderr(&o).contains("line"),
        "{}",
        stderr(&o)
    );
    // A file that is not there.
    let o = serra(&["robot", "--robot", "/nonexistent/robot.toml"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("/nonexistent/robot.toml"));
    // An unknown tool.
    let o = serra(&["robot", "--tool", "welder"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("welder"));
}

fn pose(line: &str) -> serde_json::Value {
    let v: serde_json::Value = serde_json::from_str(line).unwrap();
    // Exactly the contract's shape.
    let keys: Vec<&String> = v.as_object().unwrap().keys().collect();
    assert_eq!(keys, ["actuators", "commands", "joints", "position"]);
    for (group, names) in [
        ("actuators", &["c", "d3", "f"][..]),
        ("joints", &["d1", "d3", "theta2_deg"][..]),
        ("position", &["x", "y", "z"][..]),
    ] {
        let got: Vec<&String> = v[group].as_object().unwrap().keys().collect();
        assert_eq!(got, names, "{group}");
    }
    v
}

#[test]
fn fk_agrees_with_an_independent_chain_on_random_commands() {
    let dir = tempfile::tempdir().unwrap();
    // A non-nominal robot, so that every parameter matters.
    let mut params = robot_json(&[]);
    for (k, v) in [
        ("a2", 395.0),
        ("c0", 463.0),
        ("k1", 4.05),
        ("k2", 3.97),
        ("f0", 457.0),
        ("y0", 7.5),
        ("z0", -11.0),
        ("beta0_deg", 19.3),
    ] {
        params[k] = serde_json::json!(v);
    }
    let robot = dir.path().join("r.toml");
    std::fs::write(&robot, toml::to_string(&params).unwrap()).unwrap();
    let mut rng = Lcg(42);
    let (lo, hi) = (params["u_min"].clone(), params["u_max"].clone());
    let mut rows = String::from("u1,u2,u3\n");
    let mut us = Vec::new();
    for _ in 0..400 {
        let u: Vec<f64> = (0..3)
            .map(|i| {
                let (a, b) = (lo[i].as_f64().unwrap(), hi[i].as_f64().unwrap());
                a + (b - a) * rng.next()
            })
            .collect();
        rows.push_str(&format!("{},{},{}\n", u[0], u[1], u[2]));
        us.push([u[0], u[1], u[2]]);
    }
    let csv = dir.path().join("u.csv");
    std::fs::write(&csv, rows).unwrap();
    let o = serra(&[
        "kinematics",
        "fk",
        "--csv",
        csv.to_str().unwrap(),
        "--robot",
        robot.to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let lines: Vec<String> = stdout(&o).lines().map(str::to_string).collect();
    assert_eq!(lines.len(), us.len());
    let mut ik_rows = String::from("x,y,z\n");
    for (line, u) in lines.iter().zip(&us) {
        let v = pose(line);
        let want = paper_fk(&params, *u);
        for (k, name) in ["x", "y", "z"].iter().enumerate() {
            let got = v["position"][name].as_f64().unwrap();
            assert!(
                (got - want[k]).abs() < 1e-6,
                "u {u:?}: {name} {got} vs paper {}",
                want[k]
            );
        }
        ik_rows.push_str(&format!("{},{},{}\n", want[0], want[1], want[2]));
    }
    // IK of the independent chain's points returns the commands.
    let csv = dir.path().join("p.csv");
    std::fs::write(&csv, ik_rows).unwrap();
    let o = serra(&[
        "kinematics",
        "ik",
        "--csv",
        csv.to_str().unwrap(),
        "--robot",
        robot.to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    for (line, u) in stdout(&o).lines().zip(&us) {
        let v = pose(line);
        for k in 0..3 {
            let got = v["commands"][k].as_f64().unwrap();
            assert!(
                (got - u[k]).abs() < 1e-6,
                "ik u{}: {got} vs {}",
                k + 1,
                u[k]
            );
        }
    }
}

#[test]
fn fk_single_point_forms_agree() {
    let a = serra(&["kinematics", "fk", "--commands", "30,40,10", "--json"]);
    assert!(a.status.success(), "{}", stderr(&a));
    let pa = pose(stdout(&a).trim());
    let c = pa["actuators"]["c"].as_f64().unwrap();
    let f = pa["actuators"]["f"].as_f64().unwrap();
    let d3 = pa["actuators"]["d3"].as_f64().unwrap();
    let b = serra(&[
        "kinematics",
        "fk",
        "--actuators",
        &format!("{c},{f},{d3}"),
        "--json",
    ]);
    assert!(b.status.success(), "{}", stderr(&b));
    let pb = pose(stdout(&b).trim());
    for n in ["x", "y", "z"] {
        let d = pa["position"][n].as_f64().unwrap() - pb["position"][n].as_f64().unwrap();
        assert!(d.abs() < 1e-9);
    }
    // Tool offsets move x down by z3.
    let s = serra(&[
        "kinematics",
        "fk",
        "--commands",
        "30,40,10",
        "--tool",
        "sprayer",
        "--json",
    ]);
    let ps = pose(stdout(&s).trim());
    let dx = pa["position"]["x"].as_f64().unwrap() - ps["position"]["x"].as_f64().unwrap();
    assert!((dx - 180.0).abs() < 1e-9);
    // Negative coordinates parse as values, not flags.
    let o = serra(&["kinematics", "ik", "--position", "-40,-100,900", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn out_of_box_and_unreachable_exit_2_naming_the_limit() {
    let o = serra(&["kinematics", "fk", "--commands", "30,80,10", "--json"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("u2") && stderr(&o).contains("75.25"),
        "{}",
        stderr(&o)
    );
    let o = serra(&["kinematics", "ik", "--position=-40,800,900", "--json"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("reach"), "{}", stderr(&o));
    let o = serra(&["kinematics", "ik", "--position=-40,0,2100", "--json"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("u1"), "{}", stderr(&o));
    let o = serra(&["kinematics", "ik", "--position=-450,0,900", "--json"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("u3"), "{}", stderr(&o));
    let o = serra(&["kinematics", "fk", "--commands", "1,2", "--json"]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn csv_errors_name_file_line_field() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("in.csv");
    std::fs::write(&p, "u1,u2,u3\n10,10,10\n10,zz,10\n").unwrap();
    let o = serra(&["kinematics", "fk", "--csv", p.to_str().unwrap(), "--json"]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(
        e.contains("in.csv") && e.contains("line 3") && e.contains("u2"),
        "{e}"
    );
    // An out-of-box row: the good rows are still printed, the bad one named.
    std::fs::write(&p, "c,f,d3\n500,600,10\n500,2000,10\n520,610,20\n").unwrap();
    let o = serra(&["kinematics", "fk", "--csv", p.to_str().unwrap(), "--json"]);
    assert_eq!(o.status.code(), Some(2));
    assert_eq!(stdout(&o).lines().count(), 2);
    assert!(stderr(&o).contains("line 3"), "{}", stderr(&o));
    // Wrong header.
    std::fs::write(&p, "a,b,c\n1,2,3\n").unwrap();
    let o = serra(&["kinematics", "ik", "--csv", p.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("x"), "{}", stderr(&o));
    let o = serra(&["kinematics", "ik", "--csv", "/nonexistent.csv"]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn workspace_reports_fig_6_dimensions_and_plots() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("w.png");
    let o = serra(&[
        "kinematics",
        "workspace",
        "--plot",
        png.to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert!((v["d1_stroke_mm"].as_f64().unwrap() - 1680.0).abs() < 1.0);
    assert!((v["x_extent_mm"].as_f64().unwrap() - 400.0).abs() < 1e-6);
    let along = v["y_extent_mm"].as_f64().unwrap();
    assert!(along > 550.0 && along < 620.0, "{along}");
    assert!(Path::new(&png).exists());
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[1..4], b"PNG");
}
