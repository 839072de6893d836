//! Speed of the motion layer's hot paths: the planner's move timer
//! (`move_duration`, called millions of times), sampling a synchronised
//! move, planning a Cartesian line, one controller cycle against the
//! in-process simulator, and one PID update.

use criterion::{black_box, criterion_group, criterion_main, Criterion};

use serra_motion::controller::{ControlConfig, Controller};
use serra_motion::link::{LinkOptions, SimLink};
use serra_motion::pid::{Pid, PidGains};
use serra_motion::robot::RobotModel;
use serra_motion::sim::SimConfig;
use serra_motion::trajectory::{
    move_duration, CartesianLimits, CartesianMove, JointMove, MotionLimits,
};

fn bench(c: &mut Criterion) {
    let l = MotionLimits::default();
    let mut k = 0u64;
    c.bench_function("move_duration", |b| {
        b.iter(|| {
            k = k.wrapping_add(1);
            let f = (k % 97) as f64;
            black_box(move_duration(
                &l,
                black_box([f, 10.0, 20.0]),
                black_box([60.0 - f * 0.5, 50.0, 3.0 + f]),
            ))
        })
    });
    let m = JointMove::plan(&l, [1.0, 2.0, 3.0], [60.0, 40.0, 90.0]).unwrap();
    c.bench_function("joint_move_sample", |b| {
        b.iter(|| black_box(m.sample(black_box(5.3))))
    });
    let robot = RobotModel::nominal();
    let tool = robot.tool("sprayer").unwrap().offset;
    let a = robot.fk([30.0, 30.0, 60.0], &tool).unwrap().position;
    let bpos = serra_motion::kinematics::Position::new(a.x - 40.0, a.y + 60.0, a.z + 80.0);
    c.bench_function("cartesian_line_plan_110mm", |b| {
        b.iter(|| {
            black_box(
                CartesianMove::plan(
                    &robot,
                    &tool,
                    a,
                    bpos,
                    &CartesianLimits::default(),
                    &l,
                    0.004,
                )
                .unwrap()
                .duration(),
            )
        })
    });
    let mut pid = Pid::new(PidGains::default());
    c.bench_function("pid_update", |b| {
        b.iter(|| black_box(pid.update(black_box(1.0), 0.5, 0.0, black_box(0.99), 0.004)))
    });
    let link = SimLink::open(SimConfig::default(), LinkOptions::default()).unwrap();
    let mut ctrl = Controller::new(
        Box::new(link),
        RobotModel::nominal(),
        Default::default(),
        ControlConfig::default(),
    )
    .unwrap();
    c.bench_function("controller_tick_with_in_process_sim", |b| {
        b.iter(|| ctrl.tick())
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
