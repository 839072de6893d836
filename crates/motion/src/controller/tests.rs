//! Controller tests against the in-process simulated cell (simulated
//! time: deterministic, no sleeping).

use super::*;
use crate::link::{LinkOptions, SimLink};
use crate::robot::RobotModel;
use crate::sim::SimConfig;

pub(crate) fn sim_controller(cfg_sim: SimConfig) -> Controller {
    let link = SimLink::open(cfg_sim, LinkOptions::default()).unwrap();
    Controller::new(
        Box::new(link),
        RobotModel::nominal(),
        Default::default(),
        ControlConfig::default(),
    )
    .unwrap()
}

pub(crate) fn run_job(c: &mut Controller, w: Vec<Waypoint>, max_s: f64) -> JobOutcome {
    let id = c.submit(w).unwrap();
    let n = (max_s / c.period_s()) as usize;
    for _ in 0..n {
        c.tick();
        if let Some(o) = c.last_outcome() {
            if o.id == id {
                return o.clone();
            }
        }
    }
    panic!("job did not end in {max_s} s: state {:?}", c.state());
}

fn to(u: [f64; 3]) -> Vec<Waypoint> {
    vec![Waypoint {
        target: Target::Commands(u),
        path: PathKind::Joint,
        action: Action::None,
    }]
}

#[test]
fn homes_then_moves_to_target_within_tolerance() {
    let mut c = sim_controller(SimConfig::default());
    assert_eq!(c.state(), State::Disabled);
    let o = run_job(&mut c, to([30.0, 20.0, 50.0]), 60.0);
    println!("{o:?}");
    assert!(o.reached, "{o:?}");
    assert!(c.homed());
    for i in 0..3 {
        assert!((o.final_commands[i] - [30.0, 20.0, 50.0][i]).abs() <= 0.05);
    }
    assert_eq!(c.state(), State::Idle);
}

fn ticks(c: &mut Controller, seconds: f64) {
    for _ in 0..(seconds / c.period_s()) as usize {
        c.tick();
    }
}

#[test]
fn unreachable_target_is_refused_naming_the_limit() {
    let mut c = sim_controller(SimConfig::default());
    let err = c.submit(to([30.0, 20.0, 150.0])).unwrap_err().to_string();
    assert!(err.contains("u3") && err.contains("command box"), "{err}");
    assert_eq!(c.state(), State::Disabled);
}

#[test]
fn spray_and_dose_actions_run_in_step_with_the_motion() {
    let mut c = sim_controller(SimConfig::default());
    let w = vec![
        Waypoint {
            target: Target::Commands([20.0, 30.0, 40.0]),
            path: PathKind::Joint,
            action: Action::Spray { ms: 300 },
        },
        Waypoint {
            target: Target::Commands([22.0, 30.0, 40.0]),
            path: PathKind::Joint,
            action: Action::Dose { steps: 50 },
        },
    ];
    let done0 = c.last_status().unwrap().dispenser_done;
    let id = c.submit(w).unwrap();
    let mut open_time = 0.0;
    let mut open_far_from_waypoint = false;
    for _ in 0..(60.0 / c.period_s()) as usize {
        c.tick();
        let s = c.last_status().copied().unwrap();
        if s.tools.spray_valve {
            open_time += c.period_s();
            let u = c.position_u();
            if (u[0] - 20.0).abs() > 0.1 {
                open_far_from_waypoint = true;
            }
        }
        if c.last_outcome().is_some_and(|o| o.id == id) {
            break;
        }
    }
    let o = c.last_outcome().unwrap();
    assert!(o.reached, "{o:?}");
    assert_eq!(o.waypoints_done, 2);
    assert!(!open_far_from_waypoint, "valve open away from the waypoint");
    assert!((open_time - 0.3).abs() <= 0.02, "valve open {open_time} s");
    assert_eq!(c.last_status().unwrap().dispenser_done, done0 + 50);
}

#[test]
fn cancel_stops_smoothly_on_the_path_and_holds() {
    let mut c = sim_controller(SimConfig::default());
    run_job(&mut c, to([10.0, 30.0, 30.0]), 60.0);
    let id = c.submit(to([60.0, 30.0, 30.0])).unwrap();
    ticks(&mut c, 3.0);
    assert_eq!(c.state(), State::Moving);
    let at_cancel = c.position_u()[0];
    c.cancel();
    let mut max_jump = 0.0f64;
    let mut prev = c.reference().v[0];
    for _ in 0..(10.0 / c.period_s()) as usize {
        c.tick();
        let v = c.reference().v[0];
        max_jump = max_jump.max((v - prev).abs());
        prev = v;
        if c.last_outcome().is_some_and(|o| o.id == id) {
            break;
        }
    }
    let o = c.last_outcome().unwrap().clone();
    assert!(o.cancelled && !o.reached, "{o:?}");
    // Decelerated: no velocity jump larger than a_max * 1.5 * dt.
    assert!(max_jump <= 50.0 * 1.5 * c.period_s() + 1e-9, "{max_jump}");
    let end = c.position_u()[0];
    assert!(end > at_cancel && end < 60.0, "stopped at {end}");
    ticks(&mut c, 1.0);
    assert_eq!(c.state(), State::Idle);
    assert!((c.position_u()[0] - end).abs() < 0.1, "did not hold");
}

#[test]
fn estop_zeroes_pwm_at_once_and_latches() {
    let mut c = sim_controller(SimConfig::default());
    run_job(&mut c, to([10.0, 30.0, 30.0]), 60.0);
    c.submit(to([60.0, 30.0, 30.0])).unwrap();
    ticks(&mut c, 2.0);
    c.estop();
    c.tick();
    assert_eq!(c.last_sent().unwrap().pwm, [0.0; 3]);
    assert!(!c.last_sent().unwrap().tools.spray_valve);
    assert!(c.last_status().unwrap().motors_stopped());
    assert_eq!(c.state(), State::Fault);
    assert!(matches!(c.fault(), Some(Fault::EStop { .. })));
    assert!(c.submit(to([20.0, 30.0, 30.0])).is_err());
    ticks(&mut c, 1.0);
    assert_eq!(c.state(), State::Fault, "e-stop must stay latched");
    c.clear_fault().unwrap();
    ticks(&mut c, 0.2);
    assert_eq!(c.state(), State::Idle);
    let o = run_job(&mut c, to([20.0, 30.0, 30.0]), 60.0);
    assert!(o.reached);
}

#[test]
fn a_jammed_axis_trips_the_following_error_or_stall_fault() {
    let mut cfg = SimConfig::default();
    cfg.faults.stall_axis = Some(1);
    cfg.faults.fault_after_s = 4.0;
    let mut c = sim_controller(cfg);
    let id = c.submit(to([10.0, 60.0, 30.0])).unwrap();
    for _ in 0..(60.0 / c.period_s()) as usize {
        c.tick();
        if c.last_outcome().is_some_and(|o| o.id == id) {
            break;
        }
    }
    let o = c.last_outcome().unwrap();
    assert!(!o.reached);
    assert_eq!(c.state(), State::Fault);
    match c.fault() {
        Some(Fault::FollowingError { axis, .. }) => assert_eq!(*axis, 2),
        Some(Fault::Board { what, .. }) => assert!(what.contains("axis 2"), "{what}"),
        other => panic!("unexpected fault {other:?}"),
    }
    // The frame after the fault carries zero duty.
    c.tick();
    assert_eq!(c.last_sent().unwrap().pwm, [0.0; 3]);
}

#[test]
fn following_error_limit_grows_with_speed_above_the_floor() {
    let fe = FollowingErrorConfig::default();
    let lim = |v: f64| fe.floor_rev.max(fe.per_speed_s * v.abs());
    assert_eq!(lim(0.0), fe.floor_rev);
    assert!(lim(10.0) > fe.floor_rev);
    assert_eq!(lim(10.0), fe.per_speed_s * 10.0);
}

#[test]
fn link_loss_faults_with_its_reason_then_reconnects_after_clear() {
    let mut cfg = SimConfig::default();
    cfg.link_faults.disconnect_after_s = Some(3.0);
    let mut c = sim_controller(cfg);
    let id = c.submit(to([40.0, 30.0, 30.0])).unwrap();
    for _ in 0..(20.0 / c.period_s()) as usize {
        c.tick();
        if c.state() == State::Fault {
            break;
        }
    }
    assert!(
        matches!(c.fault(), Some(Fault::LinkLost { .. })),
        "{:?}",
        c.fault()
    );
    let o = c.last_outcome().unwrap().clone();
    assert_eq!(o.id, id);
    assert!(
        !o.reached && o.error.as_deref().unwrap_or("").contains("link"),
        "{o:?}"
    );
    c.clear_fault().unwrap();
    ticks(&mut c, 0.2);
    assert_ne!(c.state(), State::Fault, "{:?}", c.fault());
    assert_eq!(c.link().stats().sessions, 2);
    // The simulator closes every connection after 3 s: a short move fits.
    let mut u = c.position_u();
    u[0] += 1.0;
    let o = run_job(&mut c, to(u), 2.5);
    assert!(o.reached, "{o:?}");
}

#[test]
fn lossy_link_still_ends_on_target() {
    let mut cfg = SimConfig::default();
    cfg.link_faults.drop_rate = 0.01;
    cfg.link_faults.corrupt_rate = 0.01;
    let mut c = sim_controller(cfg);
    let o = run_job(&mut c, to([50.0, 55.0, 70.0]), 120.0);
    assert!(o.reached, "{o:?}");
    assert!(c.link().stats().crc_errors > 0);
}

#[test]
fn cartesian_line_keeps_the_tool_near_the_line() {
    let mut c = sim_controller(SimConfig::default());
    let m = RobotModel::nominal();
    let a = m
        .fk([30.0, 30.0, 40.0], &Default::default())
        .unwrap()
        .position;
    let b = crate::kinematics::Position::new(a.x - 60.0, a.y + 80.0, a.z + 120.0);
    run_job(
        &mut c,
        vec![Waypoint {
            target: Target::Position(a),
            path: PathKind::Joint,
            action: Action::None,
        }],
        60.0,
    );
    c.set_trace(true);
    let o = run_job(
        &mut c,
        vec![Waypoint {
            target: Target::Position(b),
            path: PathKind::Line,
            action: Action::None,
        }],
        60.0,
    );
    assert!(o.reached, "{o:?}");
    let dir = (b.to_vector() - a.to_vector()).normalize();
    let mut worst = 0.0f64;
    for s in c.take_trace() {
        let p = m.fk_unchecked(s.u, &Default::default()).unwrap().position;
        let rel = p.to_vector() - a.to_vector();
        worst = worst.max((rel - dir * rel.dot(&dir)).norm());
    }
    assert!(worst < 1.5, "tool left the line by {worst} mm");
}

#[test]
#[ignore]
fn tune() {
    let env = |k: &str, d: f64| {
        std::env::var(k)
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(d)
    };
    let mut cfg = ControlConfig::default();
    for g in cfg.pid.iter_mut() {
        g.kp = env("KP", g.kp);
        g.ki = env("KI", g.ki);
        g.kd = env("KD", g.kd);
        g.kv = env("KV", g.kv);
        g.ka = env("KA", g.ka);
        g.ks = env("KS", g.ks);
        g.d_filter_s = env("DF", g.d_filter_s);
        g.deadband = env("DB", g.deadband);
    }
    let link = SimLink::open(SimConfig::default(), LinkOptions::default()).unwrap();
    let mut c = Controller::new(
        Box::new(link),
        RobotModel::nominal(),
        Default::default(),
        cfg,
    )
    .unwrap();
    let o = run_job(&mut c, to([10.0, 20.0, 20.0]), 60.0);
    assert!(o.reached);
    c.set_trace(true);
    let o = run_job(&mut c, to([60.0, 60.0, 80.0]), 60.0);
    let tr = c.take_trace();
    let (rms, max) = metrics::following_error_stats(&tr);
    println!(
        "move: reached {} rms {rms:.3} max {max:.3} mm dur {:.2}",
        o.reached, o.duration_s
    );
    for axis in 0..3 {
        c.set_following_error_check(false);
        let from = c.reference().u[axis];
        let target = from + 5.0;
        // settle first
        for _ in 0..100 {
            c.tick();
        }
        c.set_trace(true);
        let t0 = c.board_time_s();
        c.step_reference(axis, target).unwrap();
        for _ in 0..750 {
            c.tick();
        }
        let tr = c.take_trace();
        let m = metrics::step_metrics(
            &metrics::axis_points(&tr, axis),
            &metrics::StepSpec {
                from,
                to: target,
                t_step: t0,
                k: 4.0,
                band_mm: 0.2,
                tail_s: 0.5,
            },
        );
        println!(
            "axis {} step: rise {:.3} s overshoot {:.2} % settle {:.3} s sse {:.3} mm",
            axis + 1,
            m.rise_time_s,
            m.overshoot_pct,
            m.settling_time_s,
            m.steady_state_error_mm
        );
    }
}
