//! Time `plan` on a synthetic pallet (the bench's pallets), outside
//! criterion: for profiling (`perf`, `valgrind --tool=callgrind`) and quick
//! comparisons. Prints the median and fastest wall time and the tour.
//!
//! `cargo run -p serra-planner --example plan_synthetic -- [PLANTS] [RUNS] [SEED] [spray|fertilise]`
//! (defaults 1000, 20, 42, spray; the dev profile builds the planner at opt-level 3).

use std::time::Instant;

use serra_planner::plan::{plan, PlanInput};
use serra_planner::{synthetic, PlanParams, Task};

fn main() {
    let arg = |i: usize, d: u64| -> u64 {
        std::env::args()
            .nth(i)
            .map_or(d, |s| s.parse().expect("a whole number"))
    };
    let (n, runs, seed) = (
        arg(1, 1000) as usize,
        arg(2, 20).max(1) as usize,
        arg(3, 42),
    );
    let task = match std::env::args().nth(4).as_deref() {
        None | Some("spray") => Task::Spray,
        Some("fertilise") => Task::Fertilise,
        Some(t) => panic!("task {t:?}: spray or fertilise"),
    };
    let (map, pallet, robot) = synthetic::pallet(n, seed);
    let params = PlanParams {
        pallet,
        ..Default::default()
    };
    let input = PlanInput {
        map: &map,
        task,
        params: &params,
        robot: &robot,
        timer: None,
        camera: None,
    };
    let mut ms = Vec::with_capacity(runs);
    let mut last = None;
    for _ in 0..runs {
        let t0 = Instant::now();
        let p = plan(&input).expect("plan");
        ms.push(t0.elapsed().as_secs_f64() * 1000.0);
        last = Some(p);
    }
    ms.sort_by(f64::total_cmp);
    let p = last.expect("one run");
    println!(
        "plan {task:?} {n} plants (seed {seed}), {runs} runs: median {:.1} ms, fastest {:.1} ms; {} visits, {} kicks, tour {:.3} s, serpentine {:.3} s",
        ms[ms.len() / 2],
        ms[0],
        p.visits.len(),
        p.search.kicks,
        p.total_s,
        p.baseline_serpentine_s
    );
}
