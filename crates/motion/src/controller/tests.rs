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
