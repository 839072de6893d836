//! `serra motion bench`: the controller's figures on the simulator, each
//! measured here and printed (no pass/fail assertion; the targets are shown
//! beside the figures).

use std::collections::VecDeque;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::Context;
use serde_json::json;

use serra_motion::controller::handle::Pacing;
use serra_motion::controller::metrics::following_error_stats;
use serra_motion::controller::{
    Action, ControlConfig, Controller, ControllerHandle, PathKind, SharedLink, Target, Waypoint,
};
use serra_motion::kinematics::Position;
use serra_motion::link::protocol::duty_to_raw;
use serra_motion::link::{HostCommand, LinkOptions, SimLink};
use serra_motion::robot::RobotModel;
use serra_motion::scenario::Scenario;
use serra_motion::sim::{LinkFaults, SimConfig};

use super::{home_sync, measure_step};

/// `serra motion bench`.
#[derive(clap::Args)]
pub struct BenchArgs {
    /// Seconds of the real-time jitter run.
    #[arg(long, default_value_t = 6.0)]
    jitter_s: f64,
    /// Busy threads to load the machine during the jitter run.
    #[arg(long, default_value_t = 1)]
    load_threads: usize,
    /// Real-time priority (SCHED_FIFO) for a second jitter run; 0 skips it.
    #[arg(long, default_value_t = 50)]
    rt_priority: u8,
    /// Seed of the simulator (sensor noise, link faults).
    #[arg(long, default_value_t = 7)]
    seed: u64,
    /// Print the figures as JSON.
    #[arg(long)]
    json: bool,
}

fn sim_ctrl(
    seed: u64,
    faults: LinkFaults,
    tool: &str,
) -> anyhow::Result<(Controller, SharedLink<SimLink>)> {
    sim_ctrl_with(seed, faults, tool, ControlConfig::default())
}

fn sim_ctrl_with(
    seed: u64,
    faults: LinkFaults,
    tool: &str,
    control: ControlConfig,
) -> anyhow::Result<(Controller, SharedLink<SimLink>)> {
    let robot = RobotModel::nominal();
    let mut cfg = SimConfig::new(robot.clone(), Scenario::builtin());
    cfg.seed = seed;
    cfg.link_faults = faults;
    let l = SimLink::open(cfg, LinkOptions::default()).context("opening the simulator")?;
    let shared = SharedLink::new(l);
    let obs = shared.observer();
    let tool = robot.tool(tool)?.offset;
    let c = Controller::new(Box::new(shared), robot, tool, control)
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok((c, obs))
}

fn run_sync(
    c: &mut Controller,
    w: Vec<Waypoint>,
    max_s: f64,
    mut each: impl FnMut(&Controller),
) -> anyhow::Result<serra_motion::controller::JobOutcome> {
    let id = c.submit(w).map_err(|e| anyhow::anyhow!("{e}"))?;
    let n = (max_s / c.period_s()) as usize;
    for _ in 0..n {
        c.tick();
        each(c);
        if let Some(o) = c.last_outcome() {
            if o.id == id {
                return Ok(o.clone());
            }
        }
    }
    anyhow::bail!("job did not end within {max_s} s of simulated time")
}

/// The pallet-crossing move: the sprayer at clearance height, across the
/// first pallet of the built-in scenario from one edge to the other.
fn pallet_crossing(robot: &RobotModel) -> anyhow::Result<(Position, Position)> {
    let s = Scenario::builtin();
    let tool = robot.tool("sprayer")?.offset;
    let mid = robot.fk([37.0, 37.6, 20.0], &tool)?.position;
    let p = s
        .pallets
        .first()
        .context("the built-in scenario has no pallet")?;
    let x = s.bench_x + 300.0;
    let mut half = p.width_z_mm / 2.0;
    let dy = (p.length_y_mm / 2.0 - 50.0).clamp(0.0, 150.0);
    for _ in 0..20 {
        let a = Position::new(x, mid.y - dy, p.centre_z - half);
        let b = Position::new(x, mid.y + dy, p.centre_z + half);
        if robot.ik(&a, &tool).is_ok() && robot.ik(&b, &tool).is_ok() {
            return Ok((a, b));
        }
        half *= 0.9;
    }
    anyhow::bail!("no reachable pallet crossing")
}

fn raw(c: &HostCommand) -> ([i16; 3], u8, u32, bool) {
    (
        c.pwm.map(duty_to_raw),
        c.tools.to_bits(),
        c.dispenser_target,
        c.clear_faults,
    )
}

/// Run `serra motion bench`.
pub fn run(a: BenchArgs) -> anyhow::Result<ExitCode> {
    let mut report = serde_json::Map::new();
    let say = |json: bool, s: String| {
        if !json {
            println!("{s}");
        }
    };

    // 1. Step responses.
    let (mut c, obs) = sim_ctrl(a.seed, LinkFaults::default(), "flange")?;
    home_sync(&mut c, 120.0)?;
    let starts = [30.0, 30.0, 40.0];
    let w = vec![Waypoint {
        target: Target::Commands(starts),
        path: PathKind::Joint,
        action: Action::None,
    }];
    run_sync(&mut c, w, 120.0, |_| {})?;
    let mut steps = Vec::new();
    say(a.json, "step response (+5 rev = 20 mm of stroke; targets: settle +-0.2 mm, overshoot <= 2 %, steady-state error <= 0.1 mm):".into());
    for (axis, start) in starts.iter().enumerate() {
        let r = measure_step(&mut c, Some(&obs), axis, start + 5.0, 2.5, 0.2, None)?;
        let t = r.truth.unwrap_or(r.measured);
        say(a.json, format!(
            "  u{}: true position: rise {:.3} s, overshoot {:.2} %, settling {:.3} s, steady-state error {:.3} mm | measured (with ADC noise): overshoot {:.2} %, settling {:.3} s, steady-state error {:.3} mm",
            axis + 1, t.rise_time_s, t.overshoot_pct, t.settling_time_s, t.steady_state_error_mm,
            r.measured.overshoot_pct, r.measured.settling_time_s, r.measured.steady_state_error_mm
        ));
        steps.push(json!({"axis": axis + 1, "truth": t, "measured": r.measured}));
    }
    report.insert("step_response".into(), json!(steps));

    // 2. Pallet crossing.
    let robot = RobotModel::nominal();
    let (pa, pb) = pallet_crossing(&robot)?;
    let mut crossings = Vec::new();
    for (name, path) in [("joint", PathKind::Joint), ("line", PathKind::Line)] {
        let (mut c, _obs) = sim_ctrl(a.seed, LinkFaults::default(), "sprayer")?;
        let to_a = vec![Waypoint {
            target: Target::Position(pa),
            path: PathKind::Joint,
            action: Action::None,
        }];
        run_sync(&mut c, to_a, 200.0, |_| {})?;
        c.set_trace(true);
        let w = vec![Waypoint {
            target: Target::Position(pb),
            path,
            action: Action::None,
        }];
        let o = run_sync(&mut c, w, 200.0, |_| {})?;
        let tr = c.take_trace();
        let (rms, max) = following_error_stats(&tr);
        say(a.json, format!(
            "pallet crossing ({name} move, sprayer, z {:.0} -> {:.0} mm at x {:.0}, y {:.0}): reached {}, {:.2} s, following error rms {:.3} mm, max {:.3} mm (targets rms <= 1, max <= 3)",
            pa.z, pb.z, pa.x, pa.y, o.reached, o.duration_s, rms, max
        ));
        crossings.push(json!({"path": name, "reached": o.reached, "duration_s": o.duration_s, "rms_mm": rms, "max_mm": max}));
    }
    report.insert("pallet_crossing".into(), json!(crossings));

    // 3. Lossy link: 1 % dropped, 1 % corrupted frames each way.
    let faults = LinkFaults {
        drop_rate: 0.01,
        corrupt_rate: 0.01,
        ..LinkFaults::default()
    };
    let (mut c, obs) = sim_ctrl(a.seed, faults, "flange")?;
    let target = [50.0, 55.0, 70.0];
    let mut sent: VecDeque<([i16; 3], u8, u32, bool)> = VecDeque::new();
    let mut foreign = 0u64;
    let mut checked = 0u64;
    let w = vec![Waypoint {
        target: Target::Commands(target),
        path: PathKind::Joint,
        action: Action::None,
    }];
    let o = run_sync(&mut c, w, 300.0, |c| {
        if let Some(cmd) = c.last_sent() {
            sent.push_back(raw(cmd));
            if sent.len() > 64 {
                sent.pop_front();
            }
        }
        let applied = raw(&obs.lock().sim().command());
        checked += 1;
        if applied != ([0; 3], 0, 0, false) && !sent.contains(&applied) {
            foreign += 1;
        }
    })?;
    let st = c.link().stats();
    let err = (0..3)
        .map(|i| (o.final_commands[i] - target[i]).abs())
        .fold(0.0, f64::max);
    say(a.json, format!(
        "lossy link (1 % drop + 1 % corrupt): reached {}, final error {:.4} rev, {} cycles checked, commands applied that were never sent: {}, crc errors {}, timeouts {}, missed {}",
        o.reached, err, checked, foreign, st.crc_errors, st.timeouts, st.missed_cycles
    ));
    report.insert(
        "lossy_link".into(),
        json!({"reached": o.reached, "final_error_rev": err, "cycles": checked, "foreign_commands_applied": foreign, "stats": st}),
    );

    // 4. Real-time loop with load, as an ordinary thread and (if allowed) SCHED_FIFO.
    let mut runs = Vec::new();
    let prios: Vec<u8> = if a.rt_priority > 0 {
        vec![0, a.rt_priority]
    } else {
        vec![0]
    };
    for prio in prios {
        let control = ControlConfig {
            rt_priority: prio,
            ..ControlConfig::default()
        };
        let (c, _obs) = sim_ctrl_with(a.seed, LinkFaults::default(), "flange", control)?;
        let stop = Arc::new(AtomicBool::new(false));
        let loads: Vec<_> = (0..a.load_threads)
            .map(|_| {
                let stop = stop.clone();
                std::thread::spawn(move || {
                    let mut x = 1.0f64;
                    while !stop.load(Ordering::Relaxed) {
                        for _ in 0..10_000 {
                            x = (x * 1.000_001).sin() + 1.0;
                        }
                        std::hint::black_box(x);
                    }
                })
            })
            .collect();
        let h = ControllerHandle::spawn_with(c, Pacing::RealTime);
        let t0 = Instant::now();
        let _ = h.home_blocking();
        let mut moved = false;
        while t0.elapsed() < Duration::from_secs_f64(a.jitter_s) {
            let s = h.status();
            if s.homed && !moved && s.job.is_none() {
                let _ = h.submit_blocking(vec![Waypoint {
                    target: Target::Commands([20.0, 50.0, 60.0]),
                    path: PathKind::Joint,
                    action: Action::None,
                }]);
                moved = true;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let s = h.status();
        stop.store(true, Ordering::Relaxed);
        for l in loads {
            let _ = l.join();
        }
        drop(h);
        let sched = if prio > 0 {
            format!("SCHED_FIFO {prio} (if granted)")
        } else {
            "ordinary thread".into()
        };
        say(a.json, format!(
            "real-time loop at 250 Hz, {sched}, {} busy load thread(s), {:.1} s: {} periods, mean {:.3} ms, jitter p99 {:.3} ms, max {:.3} ms (target p99 <= 1 ms), missed cycles {}",
            a.load_threads, a.jitter_s, s.link.period_samples, s.link.period_mean_ms, s.link.jitter_p99_ms, s.link.jitter_max_ms, s.link.stats.missed_cycles
        ));
        runs.push(json!({"rt_priority": prio, "load_threads": a.load_threads, "seconds": a.jitter_s, "link": s.link}));
    }
    report.insert("jitter".into(), json!(runs));

    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    }
    Ok(ExitCode::SUCCESS)
}
