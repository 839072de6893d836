//! Renderer speed: one 1280 x 960 frame of the built-in scenario from a
//! survey pose (what the `sim` camera does per grab), with the laser on,
//! blur and noise; and the frame at the fixtures' 800 x 600.
//!
//! `cargo bench -p serra-vision --bench render`

use criterion::{criterion_group, criterion_main, Criterion};
use serra_motion::scenario::Scenario;
use serra_motion::RobotModel;
use serra_vision::camera_model::CameraModel;
use serra_vision::render::{nominal_conditions, render, RenderRequest};

fn bench(c: &mut Criterion) {
    let scenario = Scenario::builtin();
    let robot = RobotModel::nominal();
    let conditions = nominal_conditions();
    for (w, h) in [(1280u32, 960u32), (800, 600)] {
        let camera = CameraModel::nominal().scaled_to(w, h);
        let commands = camera
            .survey_commands(&robot, 0.0, 1000.0)
            .expect("survey pose");
        let req = RenderRequest {
            scenario: &scenario,
            pallets: vec![(0, 0.0)],
            robot: &robot,
            camera: &camera,
            commands,
            laser_on: true,
            conditions: &conditions,
            noise_seed: 1,
        };
        c.bench_function(&format!("render {w}x{h}"), |b| {
            b.iter(|| render(&req).expect("render"))
        });
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10);
    targets = bench
}
criterion_main!(benches);
