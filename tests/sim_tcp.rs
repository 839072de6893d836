//! End-to-end: the real `serra sim` binary on 127.0.0.1:0, driven over TCP
//! with the serra hardware-link client.

mod common;

use std::time::{Duration, Instant};

use common::Sim;
use serra_motion::link::protocol::fault_bit;
use serra_motion::link::{connect, HardwareLink, HostCommand, ToolOutputs};
use serra_motion::scenario::Scenario;
use serra_motion::sim::Truth;
use serra_motion::RobotModel;

/// Run `n` cycles at about the board's rate with a fixed command.
fn run(
    link: &mut dyn HardwareLink,
    cmd: &HostCommand,
    n: usize,
) -> Vec<serra_motion::link::BoardStatus> {
    let period = Duration::from_secs_f64(link.board().period_s());
    let mut out = Vec::new();
    let mut next = Instant::now();
    for _ in 0..n {
        if let Some(s) = link.cycle(cmd).expect("link") {
            out.push(s);
        }
        next += period;
        if let Some(d) = next.checked_duration_since(Instant::now()) {
            std::thread::sleep(d);
        }
    }
    out
}

#[test]
fn handshake_and_drive_an_axis() {
    let dir = tempfile::tempdir().unwrap();
    let sim = Sim::start(&dir.path().join("truth.json"), &[]);
    let mut link = connect(&sim.uri()).unwrap();
    let b = *link.board();
    assert_eq!(b.cycle_hz, 250);
    assert!(b.watchdog_s() <= 0.050);
    let scale = b.scale;
    let cmd = HostCommand {
        pwm: [1.0, 0.0, 0.0],
        ..HostCommand::default()
    };
    // The speed over the statuses before any watchdog trip, past the first
    // 0.1 s of board time (the start): on a busy machine a host cycle late
    // by more than the watchdog's 50 ms stops the motor (as it must), and a
    // run that did so too early is repeated after clearing the fault.
    let mut measured = None;
    for attempt in 0..4 {
        let st = run(link.as_mut(), &cmd, 125);
        let driven: Vec<_> = st
            .iter()
            .take_while(|s| s.faults & fault_bit::WATCHDOG == 0)
            .collect();
        let t0 = driven.first().map(|s| s.timestamp_us).unwrap_or(0);
        let steady: Vec<_> = driven
            .iter()
            .filter(|s| s.timestamp_us >= t0 + 100_000)
            .collect();
        if let (Some(first), Some(last)) = (steady.first(), steady.last()) {
            let dt = (last.timestamp_us - first.timestamp_us) as f64 / 1e6;
            if dt >= 0.2 {
                let du = scale.u1_from_encoder(last.encoder) - scale.u1_from_encoder(first.encoder);
                measured = Some((du / dt, dt));
                break;
            }
        }
        println!("attempt {attempt}: the watchdog stopped the motor early; clearing it");
        let clear = HostCommand {
            clear_faults: true,
            ..HostCommand::default()
        };
        run(link.as_mut(), &clear, 25);
    }
    let (speed, dt) = measured.expect("0.2 s of driven board time in 4 attempts");
    println!(
        "joint 1 at full duty: {speed:.2} rev/s ({:.1} mm/s) over {dt:.2} s of board time",
        speed * 4.0
    );
    // Board time is the simulator's; the no-load speed is 7.32 rev/s.
    assert!(speed > 5.5 && speed < 7.5, "{speed} rev/s");
    let stats = link.stats();
    println!("link stats: {stats:?}");
    assert_eq!(stats.crc_errors, 0);
    assert!(stats.frames_received >= 100);
}

#[test]
fn spray_under_a_plant_shows_in_the_truth_file() {
    let dir = tempfile::tempdir().unwrap();
    let truth_path = dir.path().join("truth.json");
    // Park the sprayer under the canopy of a plant of the first pallet.
    let robot = RobotModel::nominal();
    let scenario = Scenario::builtin();
    let placed = scenario.placed(0);
    let p = placed
        .iter()
        .find(|p| p.pot.plant.is_some() && p.pot.id.ends_with("-08"))
        .expect("plant 8");
    let plant = p.pot.plant.as_ref().unwrap();
    let mut target = p.rim_centre;
    target.x += plant.canopy_height_mm * 0.4;
    target.y += plant.canopy_radius_mm * 0.3;
    let tool = robot.tool("sprayer").unwrap();
    let pose = robot.ik(&target, &tool.offset).unwrap();
    let u = pose.commands.0;
    let start = format!("{},{},{}", u[0], u[1], u[2]);
    let sim = Sim::start(&truth_path, &["--start", &start]);
    let mut link = connect(&sim.uri()).unwrap();
    let spray = HostCommand {
        tools: ToolOutputs {
            spray_valve: true,
            ..ToolOutputs::default()
        },
        ..HostCommand::default()
    };
    let on = run(link.as_mut(), &spray, 75);
    assert!(on.last().unwrap().tools.spray_valve);
    let off = run(link.as_mut(), &HostCommand::default(), 50);
    assert!(!off.last().unwrap().tools.spray_valve);
    // The writer runs in the simulator; give it a moment.
    let mut truth = Truth::default();
    for _ in 0..50 {
        truth = Truth::load(&truth_path).unwrap();
        if truth.plant(&p.pot.id).unwrap().spray_ms_under_canopy > 200.0 {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let hit = truth.plant(&p.pot.id).unwrap();
    println!(
        "{}: spray {} visit(s), {:.0} ms under the canopy, {:.2} ml",
        hit.id, hit.treatments.spray, hit.spray_ms_under_canopy, hit.spray_ml
    );
    assert_eq!(hit.treatments.spray, 1);
    assert_eq!(hit.treatments.fertilise, 0);
    // Board time with the valve open: about 300 ms when the host keeps pace.
    assert!(hit.spray_ms_under_canopy > 50.0 && hit.spray_ms_under_canopy < 1500.0);
    for other in truth.plants.iter().filter(|q| q.id != hit.id) {
        assert_eq!(other.treatments.spray, 0, "{}", other.id);
    }
    // The contract's fields, exactly.
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&truth_path).unwrap()).unwrap();
    let first = &v["plants"][0];
    for k in [
        "id",
        "pallet",
        "position",
        "treatments",
        "spray_ms_under_canopy",
        "fertiliser_g",
    ] {
        assert!(first.get(k).is_some(), "truth lacks {k}");
    }
    // A restarted simulator continues the same truth.
    drop(link);
    drop(sim);
    let sim = Sim::start(&truth_path, &["--start", &start]);
    let mut link = connect(&sim.uri()).unwrap();
    run(link.as_mut(), &spray, 25);
    run(link.as_mut(), &HostCommand::default(), 25);
    let mut again = 0;
    for _ in 0..50 {
        again = Truth::load(&truth_path)
            .unwrap()
            .plant(&p.pot.id)
            .unwrap()
            .treatments
            .spray;
        if again == 2 {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    assert_eq!(again, 2, "the second visit adds to the first");
}

#[test]
fn a_disconnect_stops_the_motors_within_the_watchdog_time() {
    // On a loaded machine the host loop itself can stall past the watchdog
    // before the disconnect; such an attempt measures nothing, so it is
    // repeated (a few times at most) rather than judged.
    for attempt in 1..=4 {
        if disconnect_attempt() {
            return;
        }
        eprintln!("attempt {attempt}: the host was starved before the disconnect; again");
    }
    panic!("the host loop was starved past the watchdog in every attempt");
}

/// One disconnect measurement; `false` when the host missed the watchdog
/// before the disconnect (nothing measured).
fn disconnect_attempt() -> bool {
    let dir = tempfile::tempdir().unwrap();
    let sim = Sim::start(
        &dir.path().join("truth.json"),
        &["--disconnect-after", "0.5"],
    );
    let mut link = connect(&sim.uri()).unwrap();
    let watchdog_ms = link.board().watchdog_s() * 1000.0;
    let cmd = HostCommand {
        pwm: [0.6, 0.0, 0.0],
        tools: ToolOutputs {
            spray_valve: true,
            ..ToolOutputs::default()
        },
        ..HostCommand::default()
    };
    let period = Duration::from_secs_f64(link.board().period_s());
    let mut last = None;
    let mut starved = false;
    let err = loop {
        match link.cycle(&cmd) {
            Ok(Some(s)) => {
                starved |= s.fault(fault_bit::WATCHDOG);
                last = Some(s)
            }
            Ok(None) => {}
            Err(e) => break e,
        }
        std::thread::sleep(period);
    };
    let msg = err.to_string();
    assert!(msg.contains("lost"), "{msg}");
    if starved {
        return false;
    }
    let last = last.expect("statuses before the disconnect");
    assert!(!last.motors_stopped());
    // The host stays away for longer than the watchdog, then comes back.
    std::thread::sleep(Duration::from_millis(150));
    link.reconnect().expect("reconnect");
    let after = loop {
        if let Some(s) = link.cycle(&HostCommand::default()).unwrap() {
            break s;
        }
    };
    assert!(after.fault(fault_bit::WATCHDOG), "watchdog latched");
    assert!(after.motors_stopped() && !after.tools.spray_valve);
    let ms = after.watchdog_trip_us.saturating_sub(last.timestamp_us) as f64 / 1000.0;
    println!(
        "disconnect: motors at zero {ms:.1} ms (simulated board time) after the last command applied; watchdog {watchdog_ms:.0} ms"
    );
    // The watchdog counts from the last command the board applied; the last
    // status the host saw may be one cycle older than that.
    let period_ms = link.board().period_s() * 1000.0;
    assert!(ms <= watchdog_ms + period_ms + 1.0 && ms <= 50.0, "{ms} ms");
    // Latched until cleared, then the axis drives again.
    let s = run(link.as_mut(), &cmd, 5);
    assert!(s.iter().all(|s| s.motors_stopped()));
    let clear = HostCommand {
        clear_faults: true,
        ..cmd
    };
    let s = run(link.as_mut(), &clear, 5);
    assert!(!s.last().unwrap().fault(fault_bit::WATCHDOG));
    assert!(!s.last().unwrap().motors_stopped());
    true
}

#[test]
fn bad_flags_and_files_exit_2_naming_them() {
    let dir = tempfile::tempdir().unwrap();
    let bad_truth = dir.path().join("truth.json");
    std::fs::write(&bad_truth, "{ not json").unwrap();
    let bin = env!("CARGO_BIN_EXE_serra");
    let cases: Vec<(Vec<String>, &str)> = vec![
        (
            vec!["--truth".into(), bad_truth.display().to_string()],
            "truth.json",
        ),
        (
            vec![
                "--truth".into(),
                dir.path().join("t.json").display().to_string(),
                "--drop-rate".into(),
                "1.5".into(),
            ],
            "drop_rate",
        ),
        (
            vec![
                "--truth".into(),
                dir.path().join("t.json").display().to_string(),
                "--stall-axis".into(),
                "4".into(),
            ],
            "stall-axis",
        ),
        (
            vec![
                "--truth".into(),
                dir.path().join("t.json").display().to_string(),
                "--scenario".into(),
                "/nonexistent/s.json".into(),
            ],
            "s.json",
        ),
    ];
    for (args, needle) in cases {
        let out = std::process::Command::new(bin)
            .args(["sim", "--listen", "127.0.0.1:0"])
            .args(&args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
    // The bad truth file was not overwritten.
    assert_eq!(std::fs::read_to_string(&bad_truth).unwrap(), "{ not json");
}

#[test]
fn lossy_link_never_applies_a_corrupted_command() {
    let dir = tempfile::tempdir().unwrap();
    let sim = Sim::start(
        &dir.path().join("truth.json"),
        &[
            "--drop-rate",
            "0.01",
            "--corrupt-rate",
            "0.01",
            "--seed",
            "5",
        ],
    );
    let mut link = connect(&sim.uri()).unwrap();
    let period = Duration::from_secs_f64(link.board().period_s());
    // Every command differs, so a corrupted one applied would show as a
    // PWM that matches none sent with its echo.
    let mut sent = std::collections::HashMap::new();
    let mut checked = 0;
    let mut next = Instant::now();
    for k in 0..750u32 {
        let d = f64::from(k % 97) / 1000.0 - 0.05;
        // On a loaded machine the host can stall past the watchdog; the
        // board then zeroes the PWM (correctly) and latches the fault, so
        // every command also clears it and such statuses are not compared.
        let cmd = HostCommand {
            pwm: [d, -d, d / 2.0],
            clear_faults: true,
            ..HostCommand::default()
        };
        let st = link.cycle(&cmd).expect("link stays up");
        sent.insert(link.last_command_seq().unwrap(), cmd);
        if let Some(s) = st {
            if s.fault(fault_bit::WATCHDOG) {
                continue;
            }
            let c = sent.get(&s.echo_seq).expect("echo of a command sent");
            for i in 0..3 {
                assert_eq!(
                    s.pwm_applied[i],
                    serra_motion::link::protocol::duty_to_raw(c.pwm[i]),
                    "axis {i} at echo {}",
                    s.echo_seq
                );
            }
            checked += 1;
        }
        next += period;
        if let Some(w) = next.checked_duration_since(Instant::now()) {
            std::thread::sleep(w);
        }
    }
    let st = link.stats();
    println!("1 % drop + 1 % corrupt, 750 cycles: {checked} statuses checked, {st:?}");
    assert!(checked > 375, "{checked} of 750");
    assert!(st.timeouts > 0, "losses must show");
}

#[test]
fn a_killed_simulator_is_a_clean_loss_with_its_reason() {
    let dir = tempfile::tempdir().unwrap();
    let sim = Sim::start(&dir.path().join("truth.json"), &[]);
    let uri = sim.uri();
    let mut link = connect(&uri).unwrap();
    run(link.as_mut(), &HostCommand::default(), 10);
    drop(sim); // kills the process
    let err = loop {
        match link.cycle(&HostCommand::default()) {
            Ok(_) => std::thread::sleep(Duration::from_millis(4)),
            Err(e) => break e.to_string(),
        }
    };
    println!("{err}");
    assert!(err.contains("lost") && err.contains(&uri), "{err}");
    let again = link.reconnect().unwrap_err().to_string();
    assert!(again.contains("cannot open"), "{again}");
}
