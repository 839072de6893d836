//! `serra plan`: per-plant spray or fertiliser visits from a plant map.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use serra_motion::robot::RobotModel;
use serra_motion::scenario::Scenario;
use serra_planner::plan::{plan, Plan, PlanInput};
use serra_planner::plant_map::from_scenario;
use serra_planner::{PlanParams, Task};
use serra_vision::plant_map::PlantMap;

use crate::cli::input_error;
use crate::cli::robot::load_robot;

/// The task of the visits.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum TaskArg {
    /// Spray under the leaves (tool `sprayer`).
    Spray,
    /// Dose granular fertiliser over the soil (tool `dispenser`).
    Fertilise,
}

impl From<TaskArg> for Task {
    fn from(t: TaskArg) -> Self {
        match t {
            TaskArg::Spray => Task::Spray,
            TaskArg::Fertilise => Task::Fertilise,
        }
    }
}

/// Arguments of `serra plan`.
#[derive(clap::Args)]
pub struct Args {
    /// Plant map (JSON, as written by `serra map`).
    #[arg(long, value_name = "FILE.json", required_unless_present = "bench")]
    pub plants: Option<PathBuf>,
    /// What the visits do.
    #[arg(long, value_enum, required_unless_present = "bench")]
    pub task: Option<TaskArg>,
    /// Planning parameters (TOML; every field optional, see docs/planner.md).
    #[arg(long, value_name = "FILE.toml")]
    pub params: Option<PathBuf>,
    /// Robot model (TOML, as printed by `serra robot`); default: the nominal robot.
    #[arg(long, value_name = "FILE")]
    pub robot: Option<PathBuf>,
    /// Draw the route over the pallet to this PNG.
    #[arg(long, value_name = "FILE.png")]
    pub plot: Option<PathBuf>,
    /// Print the plan as JSON on stdout.
    #[arg(long)]
    pub json: bool,
    /// Print the simulated cell's figures (built-in scenario, both tasks)
    /// beside the serpentine order and the paper's 400-500 plants/h.
    #[arg(long)]
    pub bench: bool,
}

fn load_params(path: &Option<PathBuf>) -> anyhow::Result<PlanParams> {
    match path {
        Some(p) => PlanParams::from_file(p).map_err(|e| input_error(e.to_string())),
        None => Ok(PlanParams::default()),
    }
}

fn make(
    map: &PlantMap,
    task: Task,
    params: &PlanParams,
    robot: &RobotModel,
) -> anyhow::Result<Plan> {
    plan(&PlanInput {
        map,
        task,
        params,
        robot,
        timer: None,
        camera: None,
    })
    .map_err(|e| input_error(e.to_string()))
}

/// Run `serra plan`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let params = load_params(&args.params)?;
    let robot = load_robot(args.robot.as_deref())?;
    if args.bench {
        return bench(&params, &robot, args.json);
    }
    let (Some(plants), Some(task)) = (&args.plants, args.task) else {
        return Err(input_error(
            "serra plan needs --plants FILE.json and --task spray|fertilise",
        ));
    };
    let map = PlantMap::from_file(plants).map_err(|e| input_error(e.to_string()))?;
    let task: Task = task.into();
    let p = make(&map, task, &params, &robot)?;
    if p.search.stopped_by_time_budget {
        tracing::warn!(
            "order search stopped by order.time_budget_ms: the order may differ between runs"
        );
    }
    if let Some(png) = &args.plot {
        serra_planner::plot::draw(png, &map, &p, &params.pallet)
            .with_context(|| format!("drawing {}", png.display()))?;
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&p)?);
    } else {
        println!(
            "{} plants: {} visits ({:?}, tool {}), {} skipped",
            map.plants.len(),
            p.visits.len(),
            task,
            p.tool,
            p.skipped.len()
        );
        println!(
            "tour {:.1} s = {:.0} plants/h; serpentine {:.1} s = {:.0} plants/h; survey {} poses {:.1} s",
            p.total_s,
            p.plants_per_hour,
            p.baseline_serpentine_s,
            p.baseline_plants_per_hour,
            p.survey.poses.len(),
            p.survey.time_s
        );
        for v in &p.visits {
            println!(
                "  {:>3} {:<10} entry {:>5.1} deg  {:>5.2} s{}",
                v.order,
                v.plant_id,
                v.entry_direction_deg,
                v.expected_s,
                if task == Task::Fertilise {
                    format!("  {:.2} g, {} steps", v.dose_g, v.steps)
                } else {
                    String::new()
                }
            );
        }
        for s in &p.skipped {
            println!("  skipped {}: {}", s.plant_id, s.reason);
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// The simulated cell's figures: built-in scenario, true plants, both tasks.
fn bench(params: &PlanParams, robot: &RobotModel, json: bool) -> anyhow::Result<ExitCode> {
    let s = Scenario::builtin();
    let mut rows = Vec::new();
    for task in [Task::Spray, Task::Fertilise] {
        let (mut plants, mut total, mut serp) = (0usize, 0.0, 0.0);
        let mut skipped = 0;
        for pallet in 0..s.pallets.len() {
            let map = from_scenario(&s, pallet, params.clearance.margin_mm);
            let p = make(&map, task, params, robot)?;
            plants += p.visits.len();
            skipped += p.skipped.len();
            total += p.total_s;
            serp += p.baseline_serpentine_s;
        }
        let (paper_per_min, paper) = match task {
            Task::Spray => (7.0, 420.0),
            Task::Fertilise => (8.0, 480.0),
        };
        rows.push(serde_json::json!({
            "task": task,
            "pallets": s.pallets.len(),
            "plants_visited": plants,
            "plants_skipped": skipped,
            "total_s": total,
            "plants_per_hour": plants as f64 * 3600.0 / total,
            "serpentine_s": serp,
            "serpentine_plants_per_hour": plants as f64 * 3600.0 / serp,
            "paper_pots_per_min": paper_per_min,
            "paper_plants_per_hour": paper,
        }));
    }
    if json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
    } else {
        println!("simulated cell (Scenario::builtin, true plants), nominal robot, default params:");
        for r in &rows {
            println!(
                "  {:<10} {} plants ({} skipped): tour {:.1} s -> {:.0} plants/h; serpentine {:.1} s -> {:.0} plants/h; paper {} pots/min = {} plants/h",
                r["task"].as_str().unwrap_or(""),
                r["plants_visited"],
                r["plants_skipped"],
                r["total_s"].as_f64().unwrap_or(0.0),
                r["plants_per_hour"].as_f64().unwrap_or(0.0),
                r["serpentine_s"].as_f64().unwrap_or(0.0),
                r["serpentine_plants_per_hour"].as_f64().unwrap_or(0.0),
                r["paper_pots_per_min"],
                r["paper_plants_per_hour"],
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}
