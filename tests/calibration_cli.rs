//! End-to-end tests of `serra calibrate`, running the real binary: the
//! simulate -> calibrate loop judged on held-out points, a calibration on
//! measurements generated here by an independent implementation of the
//! paper's chain (judged through `serra kinematics fk --robot` on held-out
//! commands), the raw two-wire mode, and bad input everywhere.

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

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn json(o: &Output) -> serde_json::Value {
    assert!(
        o.status.success(),
        "exit {:?}: {}",
        o.status.code(),
        stderr(o)
    );
    serde_json::from_str(&stdout(o)).expect("JSON on stdout")
}

#[test]
fn simulate_then_calibrate_meets_the_goal_on_held_out_points() {
    let dir = tempfile::tempdir().unwrap();
    let (m, truth, out, png) = (
        dir.path().join("m.csv"),
        dir.path().join("truth.toml"),
        dir.path().join("cal.toml"),
        dir.path().join("hist.png"),
    );
    let o = serra(&[
        "calibrate",
        "simulate",
        "--out",
        s(&m),
        "--seed",
        "7",
        "--truth",
        s(&truth),
        "--json",
    ]);
    let sim = json(&o);
    assert_eq!(sim["measurements"], 400);
    let header = std::fs::read_to_string(&m).unwrap();
    let header = header
        .lines()
        .find(|l| !l.starts_with('#'))
        .unwrap()
        .to_string();
    for c in ["u1", "u2", "u3", "y", "z"] {
        assert!(header.split(',').any(|h| h == c), "{header}");
    }
    let o = serra(&[
        "calibrate",
        "kinematics",
        "--measurements",
        s(&m),
        "--out",
        s(&out),
        "--json",
        "--holdout",
        "0.25",
        "--histogram",
        s(&png),
    ]);
    let r = json(&o);
    for k in [
        "parameters",
        "std_errors",
        "rms_before_mm",
        "max_before_mm",
        "rms_after_mm",
        "max_after_mm",
        "condition_number",
    ] {
        assert!(!r[k].is_null(), "report lacks {k}");
    }
    for p in ["a2", "y0", "z0", "c0", "k1", "k2", "f0"] {
        assert!(
            r["parameters"][p].is_f64() && r["std_errors"][p].is_f64(),
            "{p}"
        );
    }
    // Errors of the paper's class before, far smaller after.
    assert!(r["max_before_mm"].as_f64().unwrap() > 20.0);
    assert!(r["rms_after_mm"].as_f64().unwrap() < 0.1 * r["rms_before_mm"].as_f64().unwrap());
    // The goal, judged on held-out grid points against where the arm was.
    let h = &r["holdout"];
    assert_eq!(h["points"], 25);
    let max_truth = h["after_vs_truth"]["max_mm"].as_f64().unwrap();
    assert!(
        max_truth <= 1.0,
        "held-out max error vs truth {max_truth} mm"
    );
    // Against the noisy measurements it is bounded by the instrument.
    assert!(h["after"]["rms_mm"].as_f64().unwrap() < 1.2);
    // The identified parameters are near the truth, within a few standard errors.
    let t = serra(&["robot", "--robot", s(&truth), "--json"]);
    let t = json(&t);
    for p in ["a2", "y0", "c0", "k1", "k2", "f0"] {
        let (got, want, se) = (
            r["parameters"][p].as_f64().unwrap(),
            t[p].as_f64().unwrap(),
            r["std_errors"][p].as_f64().unwrap(),
        );
        assert!(
            (got - want).abs() < 5.0 * se + 1e-9,
            "{p}: {got} vs true {want} (se {se})"
        );
    }
    // A robot file for moves that always end lengthening carries the dead
    // band as an offset: judged without directions on such visits.
    let o = serra(&[
        "calibrate",
        "kinematics",
        "--measurements",
        s(&m),
        "--out",
        s(&out),
        "--json",
        "--holdout",
        "0.25",
        "--approach",
        "lengthening",
    ]);
    let ra = json(&o);
    let fm = ra["holdout"]["file_matching_approach_vs_truth"]["max_mm"]
        .as_f64()
        .unwrap();
    assert!(fm <= 1.0, "approach-side robot file: held-out max {fm} mm");
    assert!(ra["parameters"]["backlash1"].as_f64().unwrap() > 0.1);
    // The written file is a complete robot file.
    let back = json(&serra(&["robot", "--robot", s(&out), "--json"]));
    assert_eq!(back["a2"], r["parameters"]["a2"]);
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[1..4], b"PNG");
}

/// A small deterministic generator, independent of the crate's RNG.
struct Lcg(u64);
impl Lcg {
    fn uniform(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn gauss(&mut self) -> f64 {
        let (a, b) = (self.uniform(), self.uniform());
        (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
    }
}

/// The paper's chain (Eqs. 6-20 plus the base offsets), written here.
fn paper_yz(p: &serde_json::Value, u: [f64; 3]) -> [f64; 2] {
    let g = |k: &str| p[k].as_f64().unwrap();
    let c = g("c0") + g("k1") * u[0];
    let rho = ((g("e").powi(2) + g("b").powi(2) - c * c) / (2.0 * g("e") * g("b"))).acos()
        - g("beta0_deg").to_radians();
    let f = g("f0") + g("k2") * u[1];
    let phi = ((g("g").powi(2) + g("h").powi(2) - f * f) / (2.0 * g("g") * g("h"))).acos();
    let delta = phi + g("lambda_deg").to_radians() + g("gamma_deg").to_radians();
    [
        g("a2") * delta.sin() + g("y0"),
        2.0 * g("r") * rho.sin() - g("a2") * delta.cos() + g("z0"),
    ]
}

#[test]
fn calibrates_measurements_generated_elsewhere() {
    let dir = tempfile::tempdir().unwrap();
    let nominal = json(&serra(&["robot", "--json"]));
    let mut truth = nominal.clone();
    for (k, d) in [
        ("a2", 3.1),
        ("y0", -7.0),
        ("z0", 5.5),
        ("c0", -2.2),
        ("f0", 2.8),
    ] {
        truth[k] = serde_json::json!(truth[k].as_f64().unwrap() + d);
    }
    truth["k1"] = serde_json::json!(4.0 * 1.004);
    truth["k2"] = serde_json::json!(4.0 * 0.996);
    let mut rng = Lcg(2024);
    let (lo, hi) = (&nominal["u_min"], &nominal["u_max"]);
    let mut train = String::from("u1,u2,u3,y,z\n");
    let mut held = String::from("u1,u2,u3\n");
    let mut held_truth = Vec::new();
    for i in 0..160 {
        let u: Vec<f64> = (0..3)
            .map(|k| {
                let (a, b) = (lo[k].as_f64().unwrap(), hi[k].as_f64().unwrap());
                a + (b - a) * (0.02 + 0.96 * rng.uniform())
            })
            .collect();
        let u = [u[0], u[1], u[2]];
        let p = paper_yz(&truth, u);
        if i % 5 == 0 {
            held.push_str(&format!("{},{},{}\n", u[0], u[1], u[2]));
            held_truth.push(p);
        } else {
            let (y, z) = (p[0] + 0.3 * rng.gauss(), p[1] + 0.3 * rng.gauss());
            train.push_str(&format!("{},{},{},{y},{z}\n", u[0], u[1], u[2]));
        }
    }
    let (tcsv, hcsv, out) = (
        dir.path().join("t.csv"),
        dir.path().join("h.csv"),
        dir.path().join("cal.toml"),
    );
    std::fs::write(&tcsv, train).unwrap();
    std::fs::write(&hcsv, held).unwrap();
    let r = json(&serra(&[
        "calibrate",
        "kinematics",
        "--measurements",
        s(&tcsv),
        "--out",
        s(&out),
        "--json",
    ]));
    assert!(r["max_before_mm"].as_f64().unwrap() > 10.0);
    // Judge the written robot file on the held-out commands, through FK.
    let o = serra(&[
        "kinematics",
        "fk",
        "--csv",
        s(&hcsv),
        "--robot",
        s(&out),
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let mut worst: f64 = 0.0;
    for (line, t) in stdout(&o).lines().zip(&held_truth) {
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        let (y, z) = (
            v["position"]["y"].as_f64().unwrap(),
            v["position"]["z"].as_f64().unwrap(),
        );
        worst = worst.max((y - t[0]).hypot(z - t[1]));
    }
    assert_eq!(stdout(&o).lines().count(), held_truth.len());
    assert!(worst <= 1.0, "held-out max error {worst} mm");
}

#[test]
fn raw_wire_lengths_give_the_same_calibration() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a.csv"), dir.path().join("b.csv"));
    assert!(serra(&[
        "calibrate",
        "simulate",
        "--out",
        s(&a),
        "--seed",
        "3",
        "--grid",
        "6x6"
    ])
    .status
    .success());
    assert!(serra(&[
        "calibrate",
        "simulate",
        "--out",
        s(&b),
        "--seed",
        "3",
        "--grid",
        "6x6",
        "--raw-wires"
    ])
    .status
    .success());
    let text = std::fs::read_to_string(&b).unwrap();
    assert!(text.contains("# anchors:") && !text.lines().any(|l| l.split(',').any(|c| c == "y")));
    let out = dir.path().join("c.toml");
    let ra = json(&serra(&[
        "calibrate",
        "kinematics",
        "--measurements",
        s(&a),
        "--out",
        s(&out),
        "--json",
    ]));
    let rb = json(&serra(&[
        "calibrate",
        "kinematics",
        "--measurements",
        s(&b),
        "--out",
        s(&out),
        "--json",
    ]));
    assert_eq!(rb["from_wires"], true);
    for p in ["a2", "y0", "z0", "c0", "k1", "k2", "f0"] {
        let (x, y) = (
            ra["parameters"][p].as_f64().unwrap(),
            rb["parameters"][p].as_f64().unwrap(),
        );
        assert!((x - y).abs() < 1e-6 * (1.0 + x.abs()), "{p}: {x} vs {y}");
    }
    // Without the anchors the wires cannot be read.
    let stripped: String = text
        .lines()
        .filter(|l| !l.starts_with("# anchors"))
        .map(|l| format!("{l}\n"))
        .collect();
    std::fs::write(&b, stripped).unwrap();
    let o = serra(&[
        "calibrate",
        "kinematics",
        "--measurements",
        s(&b),
        "--out",
        s(&out),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("anchors"), "{}", stderr(&o));
    let o = serra(&[
        "calibrate",
        "kinematics",
        "--measurements",
        s(&b),
        "--out",
        s(&out),
        "--anchor1=-700,0",
        "--anchor2=-700,1900",
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn bad_input_exits_2_naming_file_line_field() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("c.toml");
    let m = dir.path().join("m.csv");
    let run = |file: &Path, extra: &[&str]| {
        let mut args = vec![
            "calibrate",
            "kinematics",
            "--measurements",
            s(file),
            "--out",
            s(&out),
        ];
        args.extend_from_slice(extra);
        serra(&args)
    };
    // Missing file.
    let o = run(&dir.path().join("none.csv"), &[]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("none.csv"));
    // A row that does not parse.
    std::fs::write(&m, "u1,u2,u3,y,z\n1,2,3,4,5\n1,2,x3,4,5\n").unwrap();
    let o = run(&m, &[]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(
        e.contains("m.csv") && e.contains("line 3") && e.contains("u3"),
        "{e}"
    );
    // Too few points.
    std::fs::write(&m, "u1,u2,u3,y,z\n1,2,3,4,5\n10,20,3,40,500\n").unwrap();
    let o = run(&m, &[]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("at least"), "{}", stderr(&o));
    // Unidentifiable: every point at one u1.
    let mut rows = String::from("u1,u2,u3,y,z\n");
    for i in 0..30 {
        let u2 = 5.0 + 2.0 * i as f64;
        let p = json(&serra(&[
            "kinematics",
            "fk",
            "--commands",
            &format!("30,{u2},10"),
            "--json",
        ]));
        rows.push_str(&format!(
            "30,{u2},10,{},{}\n",
            p["position"]["y"], p["position"]["z"]
        ));
    }
    std::fs::write(&m, rows).unwrap();
    let o = run(&m, &[]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(
        e.contains("c0") && e.contains("k1") && e.contains("u1 = 30"),
        "{e}"
    );
    // Options out of range, a bad start robot.
    let o = run(&m, &["--holdout", "1.5"]);
    assert_eq!(o.status.code(), Some(2));
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "a2 = 1\n").unwrap();
    let o = run(&m, &["--robot", s(&bad)]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("bad.toml"));
    // Simulation options.
    let o = serra(&["calibrate", "simulate", "--out", s(&m), "--grid", "ten"]);
    assert_eq!(o.status.code(), Some(2));
    let o = serra(&["calibrate", "simulate", "--out", s(&m), "--noise-mm", "-1"]);
    assert_eq!(o.status.code(), Some(2));
}
