//! Planner benchmarks that print their figures:
//!
//! 1. tour quality against the exact optimum (Held-Karp) for N <= 12, and
//!    against a long multi-start ILS reference on larger pallets, on the
//!    planner's own cost matrix (move times);
//! 2. plants per hour on the simulated cell (built-in scenario, true
//!    plants) beside the serpentine order and the paper's 400-500 plants/h;
//! 3. criterion timings of the whole `plan` for 1,000 and 10,000 plants.
//!
//! Run: `cargo bench -p serra-planner --bench planner`.

use std::time::Instant;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use serra_motion::robot::RobotModel;
use serra_motion::scenario::Scenario;
use serra_planner::order::{self, held_karp, optimise, tour_cost, DenseCosts, SearchOptions};
use serra_planner::plan::{plan, with_tour_costs, PlanInput};
use serra_planner::plant_map::from_scenario;
use serra_planner::synthetic;
use serra_planner::{PlanParams, Task};
use serra_vision::plant_map::PlantMap;

fn input<'a>(
    map: &'a PlantMap,
    params: &'a PlanParams,
    robot: &'a RobotModel,
    task: Task,
) -> PlanInput<'a> {
    PlanInput {
        map,
        task,
        params,
        robot,
        timer: None,
        camera: None,
    }
}

fn synthetic_params(pallet: serra_planner::params::PalletParams) -> PlanParams {
    PlanParams {
        pallet,
        ..Default::default()
    }
}

fn quality() {
    // Small pallets: the search against Held-Karp on the same matrix.
    let mut worst: f64 = 0.0;
    let mut sum = 0.0;
    let trials = 30;
    for seed in 0..trials {
        let n = 6 + (seed as usize % 7); // 6..=12 plants
        let (map, pallet, robot) = synthetic::pallet(n, 100 + seed);
        let params = synthetic_params(pallet);
        let r = with_tour_costs(&input(&map, &params, &robot, Task::Spray), |c, start| {
            let m = (0..c.len())
                .map(|a| (0..c.len()).map(|b| c.cost(a, b)).collect())
                .collect();
            let pts = (0..c.len()).map(|a| c.point(a)).collect();
            let dense = DenseCosts::new(m, pts, params.order.neighbours);
            let (t, _) = optimise(
                &dense,
                start,
                SearchOptions {
                    seed: params.order.seed,
                    max_kicks: params.order.kicks(c.len() - 1),
                    time_budget_ms: params.order.time_budget_ms,
                },
            );
            let (opt, _) = held_karp(&dense);
            tour_cost(&dense, &t) / opt - 1.0
        })
        .expect("plan");
        worst = worst.max(r);
        sum += r;
    }
    println!(
        "quality N<=12 ({trials} pallets of 6..12 plants): mean gap to Held-Karp {:.3} %, worst {:.3} %",
        100.0 * sum / trials as f64,
        100.0 * worst
    );
    // Larger pallets: default search against a long multi-start reference.
    for (n, seed) in [(100usize, 7u64), (300, 8), (1000, 9), (3000, 10)] {
        let (map, pallet, robot) = synthetic::pallet(n, seed);
        let params = synthetic_params(pallet);
        let mut kicks = 0;
        let (got, reference) =
            with_tour_costs(&input(&map, &params, &robot, Task::Spray), |c, start| {
                // The planner's own kick count for this pallet.
                kicks = params.order.kicks(c.len() - 1);
                let o = |seed, kicks| SearchOptions {
                    seed,
                    max_kicks: kicks,
                    time_budget_ms: 600_000,
                };
                let got = tour_cost(
                    c,
                    &optimise(c, start.clone(), o(params.order.seed, kicks)).0,
                );
                let mut best = f64::INFINITY;
                for s in 0..4 {
                    let t = optimise(c, start.clone(), o(1000 + s, 10 * kicks)).0;
                    best = best.min(tour_cost(c, &t));
                }
                // The greedy start and the serpentine are references too.
                let serp = order::serpentine(c, 200.0);
                best = best.min(tour_cost(c, &optimise(c, serp, o(77, 10 * kicks)).0));
                (got, best)
            })
            .expect("plan");
        println!(
            "quality N={n}: default search ({kicks} kicks) {got:.1} s, reference (best of 5 runs x {} kicks) {reference:.1} s, gap {:.2} %",
            10 * kicks,
            100.0 * (got / reference - 1.0)
        );
    }
}

fn cell_figures() {
    let s = Scenario::builtin();
    let robot = RobotModel::nominal();
    let params = PlanParams::default();
    for (task, paper) in [(Task::Spray, 420.0), (Task::Fertilise, 480.0)] {
        let (mut n, mut total, mut serp, mut dwell) = (0, 0.0, 0.0, 0.0);
        for i in 0..s.pallets.len() {
            let map = from_scenario(&s, i, params.clearance.margin_mm);
            let p = plan(&input(&map, &params, &robot, task)).expect("plan");
            n += p.visits.len();
            total += p.total_s;
            serp += p.baseline_serpentine_s;
            dwell += p.visits.iter().map(|v| v.dwell_s).sum::<f64>();
        }
        println!(
            "simulated cell {task:?}: {n} plants, tour {total:.1} s = {:.0} plants/h ({:.2} s/plant, dwell {:.2} s/plant); serpentine {serp:.1} s = {:.0} plants/h; paper {paper} plants/h",
            n as f64 * 3600.0 / total,
            total / n as f64,
            dwell / n as f64,
            n as f64 * 3600.0 / serp,
        );
    }
}

fn bench(c: &mut Criterion) {
    quality();
    cell_figures();
    let mut g = c.benchmark_group("plan_spray");
    g.sample_size(10);
    for n in [1000usize, 10_000] {
        let (map, pallet, robot) = synthetic::pallet(n, 42);
        let params = synthetic_params(pallet);
        let t0 = Instant::now();
        let p = plan(&input(&map, &params, &robot, Task::Spray)).expect("plan");
        println!(
            "plan {n} plants: {} visits, {} skipped, one run {:.0} ms, kicks {}, stopped by time budget: {}, tour {:.0} s vs serpentine {:.0} s",
            p.visits.len(),
            p.skipped.len(),
            t0.elapsed().as_secs_f64() * 1000.0,
            p.search.kicks,
            p.search.stopped_by_time_budget,
            p.total_s,
            p.baseline_serpentine_s
        );
        g.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(|| plan(&input(&map, &params, &robot, Task::Spray)).expect("plan"))
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
