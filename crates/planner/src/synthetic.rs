//! Synthetic pallets for the tests and benches: `n` plants on a jittered
//! 200 mm grid with varied pots and canopies, and a robot of the paper's
//! shape scaled up (every linkage length and the gains k1, k2 times `s`)
//! so that its workspace covers the grid. The scaled robot keeps the
//! paper's angles and command box, so its kinematics are the same chain;
//! it stands in for a longer cell when timing the planner on thousands of
//! plants, which the real 1680 x 600 mm working volume cannot hold.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serra_motion::kinematics::Position;
use serra_motion::robot::RobotModel;
use serra_vision::plant_map::{MappedPlant, PlantMap};

use crate::params::PalletParams;
use crate::plant_map::set_free_directions;

/// Grid pitch of the synthetic pallets (mm).
pub const PITCH_MM: f64 = 200.0;

/// The nominal robot with every length and the gains k1, k2 scaled by `s`.
pub fn scaled_robot(s: f64) -> RobotModel {
    let mut m = RobotModel::nominal();
    for v in [
        &mut m.a2, &mut m.b, &mut m.c0, &mut m.e, &mut m.r, &mut m.f0, &mut m.g, &mut m.h,
        &mut m.k1, &mut m.k2,
    ] {
        *v *= s;
    }
    m
}

/// A synthetic pallet of `n` plants for a scaled robot: the plant map, the
/// pallet's place, and the robot that reaches all of it.
pub fn pallet(n: usize, seed: u64) -> (PlantMap, PalletParams, RobotModel) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let rows = ((n as f64 / 4.0).sqrt().ceil() as usize).max(1);
    let cols = n.div_ceil(rows);
    let span_y = rows as f64 * PITCH_MM;
    let span_z = cols as f64 * PITCH_MM;
    let s = ((span_y / 2.0 + 300.0) / 280.0)
        .max((span_z / 2.0 + 300.0) / 700.0)
        .max(1.0);
    let robot = scaled_robot(s);
    let centre_z = (390.0 + 757.0) * s;
    let mut plants = Vec::with_capacity(n);
    for k in 0..n {
        let (r, c) = (k / cols, k % cols);
        let y = (r as f64 + 0.5) * PITCH_MM - span_y / 2.0 + rng.gen_range(-10.0..10.0);
        let z = centre_z + (c as f64 + 0.5) * PITCH_MM - span_z / 2.0 + rng.gen_range(-10.0..10.0);
        plants.push(MappedPlant {
            id: format!("S-{k:05}"),
            position: Position::new(-500.0 + rng.gen_range(-10.0..10.0), y, z),
            pot_radius_mm: rng.gen_range(50.0..65.0),
            canopy_radius_mm: rng.gen_range(75.0..110.0),
            canopy_height_mm: rng.gen_range(80.0..140.0),
            free_directions_deg: Vec::new(),
            pallet: Some("S".into()),
            canopy_center: None,
            flowers: None,
            confidence: None,
            views: None,
            position_sigma_mm: None,
        });
    }
    set_free_directions(&mut plants, 10.0);
    let pallet = PalletParams {
        bench_x: -620.0,
        centre_y: 0.0,
        centre_z,
        length_y_mm: span_y,
        width_z_mm: span_z,
    };
    (
        PlantMap {
            plants,
            empty_pots: Vec::new(),
        },
        pallet,
        robot,
    )
}
