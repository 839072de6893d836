//! The planner on the simulated cell's true plants: every plant visited
//! once or skipped with a reason, every waypoint reachable and clear.

use proptest::prelude::*;
use serra_motion::kinematics::Position;
use serra_motion::robot::RobotModel;
use serra_motion::scenario::Scenario;
use serra_planner::plan::{plan, PlanInput};
use serra_planner::plant_map::from_scenario;
use serra_planner::visit::Action;
use serra_planner::{PlanParams, Task};
use serra_vision::plant_map::{MappedPlant, PlantMap};

fn run(map: &PlantMap, task: Task, params: &PlanParams) -> serra_planner::Plan {
    let robot = RobotModel::nominal();
    plan(&PlanInput {
        map,
        task,
        params,
        robot: &robot,
        timer: None,
        camera: None,
    })
    .unwrap()
}

/// Whether `p` is inside another plant's canopy footprint below its top.
fn inside_other(map: &PlantMap, own: &str, p: &Position) -> Option<String> {
    map.plants.iter().find_map(|q| {
        let d = (p.y - q.position.y).hypot(p.z - q.position.z);
        (q.id != own && d < q.canopy_radius_mm && p.x < q.position.x + q.canopy_height_mm)
            .then(|| q.id.clone())
    })
}

fn check(map: &PlantMap, plan: &serra_planner::Plan, task: Task) {
    let robot = RobotModel::nominal();
    let tool = robot.tool(task.tool_name()).unwrap();
    let mut seen: Vec<&str> = plan.visits.iter().map(|v| v.plant_id.as_str()).collect();
    seen.extend(plan.skipped.iter().map(|s| s.plant_id.as_str()));
    seen.sort_unstable();
    let mut ids: Vec<&str> = map.plants.iter().map(|p| p.id.as_str()).collect();
    ids.sort_unstable();
    assert_eq!(seen, ids, "every plant visited once or skipped");
    for s in &plan.skipped {
        assert!(!s.reason.is_empty());
    }
    for v in &plan.visits {
        let pl = map.plants.iter().find(|p| p.id == v.plant_id).unwrap();
        for w in &v.waypoints {
            let pose = robot.fk(w.commands, &tool.offset).unwrap();
            assert!(
                pose.position.distance(&w.position) < 1e-6,
                "{} FK mismatch",
                v.plant_id
            );
            if let Some(o) = inside_other(map, &v.plant_id, &w.position) {
                panic!(
                    "{}: waypoint {:?} inside canopy of {o}",
                    v.plant_id, w.position
                );
            }
            if w.action == Action::Spray {
                let d = (w.position.y - pl.position.y).hypot(w.position.z - pl.position.z);
                assert!(d < pl.canopy_radius_mm);
                assert!(
                    w.position.x > pl.position.x
                        && w.position.x < pl.position.x + pl.canopy_height_mm
                );
            }
        }
    }
    assert!(plan.total_s <= plan.baseline_serpentine_s + 1e-9);
}

#[test]
fn builtin_spray_and_fertilise() {
    let s = Scenario::builtin();
    for pallet in 0..s.pallets.len() {
        let map = from_scenario(&s, pallet, 10.0);
        for task in [Task::Spray, Task::Fertilise] {
            let p = run(&map, task, &PlanParams::default());
            println!(
                "pallet {pallet} {task:?}: {} visits, {} skipped, total {:.1} s, {:.0} plants/h, serpentine {:.1} s",
                p.visits.len(),
                p.skipped.len(),
                p.total_s,
                p.plants_per_hour,
                p.baseline_serpentine_s
            );
            for s in &p.skipped {
                println!("  skipped {}: {}", s.plant_id, s.reason);
            }
            check(&map, &p, task);
        }
    }
}

fn random_map(spec: Vec<(f64, f64, f64, f64, f64, bool)>) -> PlantMap {
    // Plants on a 3 x 5 grid of 180 mm (like the scenario) with random
    // jitter, sizes and heights; some with no free directions given.
    let plants = spec
        .into_iter()
        .enumerate()
        .map(|(k, (dy, dz, r, h, pot, free))| {
            let (row, col) = ((k / 5) as f64, (k % 5) as f64);
            MappedPlant {
                id: format!("R{k}"),
                position: Position::new(-510.0, (row - 1.0) * 180.0 + dy, 640.0 + col * 180.0 + dz),
                pot_radius_mm: pot,
                canopy_radius_mm: r,
                canopy_height_mm: h,
                free_directions_deg: if free {
                    vec![0.0, 135.0, 270.0]
                } else {
                    vec![]
                },
                pallet: None,
                canopy_center: None,
                flowers: None,
                confidence: None,
                views: None,
                position_sigma_mm: None,
            }
        })
        .collect();
    PlantMap {
        plants,
        empty_pots: vec![],
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// On random maps: every plant visited once or skipped with a reason,
    /// all waypoints reachable (FK of the commands is the waypoint), spray
    /// points under the plant's own canopy, no waypoint in another canopy,
    /// and the tour no slower than the serpentine.
    #[test]
    fn random_maps_keep_every_rule(
        spec in prop::collection::vec((-30.0f64..30.0, -30.0f64..30.0, 70.0f64..130.0, 5.0f64..150.0, 50.0f64..75.0, any::<bool>()), 1..15),
        fert in any::<bool>(),
        seed in 0u64..100,
    ) {
        let map = random_map(spec);
        let task = if fert { Task::Fertilise } else { Task::Spray };
        let mut params = PlanParams::default();
        params.order.seed = seed;
        params.order.max_kicks = 200;
        let p = run(&map, task, &params);
        check(&map, &p, task);
    }

    /// A dose lands over the soil wherever, within two of the map's own
    /// sigmas, the pot really is: through a gap no farther from the mapped
    /// stem than the rim less `rim_inset_mm` and two sigmas, else at the
    /// stem itself.
    #[test]
    fn doses_keep_inside_the_rim_by_the_maps_error(
        spec in prop::collection::vec((-30.0f64..30.0, -30.0f64..30.0, 70.0f64..130.0, 5.0f64..150.0, 50.0f64..75.0, any::<bool>()), 1..10),
        sigmas in prop::collection::vec(0.0f64..40.0, 10),
    ) {
        let mut map = random_map(spec);
        for (p, s) in map.plants.iter_mut().zip(&sigmas) {
            p.position_sigma_mm = Some(*s);
        }
        let mut params = PlanParams::default();
        params.order.max_kicks = 100;
        let plan = run(&map, Task::Fertilise, &params);
        check(&map, &plan, Task::Fertilise);
        let f = &params.fertilise;
        for v in &plan.visits {
            let pl = map.plants.iter().find(|p| p.id == v.plant_id).unwrap();
            let sigma = pl.position_sigma_mm.unwrap();
            for w in v.waypoints.iter().filter(|w| w.action == Action::Dose) {
                let d = (w.position.y - pl.position.y).hypot(w.position.z - pl.position.z);
                let room = pl.pot_radius_mm - f.rim_inset_mm - f.position_sigmas * sigma;
                prop_assert!(
                    d < 1e-6 || (d <= room + 1e-6 && room >= pl.pot_radius_mm / 3.0 - 1e-6),
                    "{}: dose {d:.1} mm from the stem, room {room:.1} mm (sigma {sigma:.1})",
                    v.plant_id
                );
            }
        }
    }
}

#[test]
fn empty_maps_and_maps_where_every_plant_is_skipped() {
    let p = run(&PlantMap::default(), Task::Spray, &PlanParams::default());
    assert!(p.visits.is_empty() && p.skipped.is_empty());
    let far = random_map(vec![(0.0, 3000.0, 100.0, 100.0, 60.0, false)]);
    let p = run(&far, Task::Fertilise, &PlanParams::default());
    assert!(p.visits.is_empty());
    assert_eq!(p.skipped.len(), 1);
    assert!(
        p.skipped[0].reason.contains("unreachable"),
        "{}",
        p.skipped[0].reason
    );
}
