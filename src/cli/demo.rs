//! `serra demo`: the main job on the simulated cell, end to end. The arm
//! homes, surveys the pallet in place with the simulated camera on link 2,
//! detects and maps the plants, plans the visits, treats plant by plant
//! through the controller and the hardware link, parks, and the simulator's
//! truth file is read back and compared with what the plan meant to do.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::json;
use serra_motion::link::sim::SimLink;
use serra_motion::link::{self, LinkOptions, LinkUri};
use serra_motion::scenario::Scenario;
use serra_motion::sim::truth::Truth;
use serra_motion::sim::SimConfig;
use serra_planner::params::{PalletParams, Task};
use serra_server::cell::{self, CellJob, JobEvent, JobReport};
use serra_vision::camera::SimCamera;

use super::input_error;
use super::robot::load_robot;

/// Arguments of `serra demo`.
#[derive(clap::Args)]
pub struct Args {
    /// The task: spray under the leaves, or fertilise.
    #[arg(long, value_enum, default_value = "spray")]
    pub task: TaskArg,
    /// Hardware link: `sim` (in-process simulated cell), or `tcp://HOST:PORT`
    /// of a running `serra sim` started with the same scenario.
    #[arg(long, default_value = "sim")]
    pub link: String,
    /// Scenario (JSON); default: the built-in one (fixtures/scenarios/default.json).
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Robot file (TOML); default: the nominal robot.
    #[arg(long)]
    pub robot: Option<PathBuf>,
    /// Truth file to read back at the end. With `--link sim` the in-process
    /// simulator writes it (default: OUT/truth.json); with a TCP link give
    /// the `--truth` file of that `serra sim`.
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// Directory for the plant map, plan, route plot and report.
    #[arg(long, default_value = "out/demo")]
    pub out: PathBuf,
    /// Print the report as JSON on stdout.
    #[arg(long)]
    pub json: bool,
    /// Survey without the laser pointer.
    #[arg(long)]
    pub no_laser: bool,
    /// Pallet pot patterns.
    #[command(flatten)]
    pub pallet: crate::cli::detect::PalletArgs,
}

/// The task, for clap.
#[derive(Clone, Copy, clap::ValueEnum)]
pub enum TaskArg {
    /// Spray under the leaf canopy.
    Spray,
    /// Granular fertiliser into the pot.
    Fertilise,
}

/// Run `serra demo`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let robot = load_robot(args.robot.as_deref())?;
    let pallets = args.pallet.patterns()?;
    let scenario = match &args.scenario {
        Some(p) => Scenario::from_file(p).map_err(|e| input_error(e.to_string()))?,
        None => Scenario::builtin(),
    };
    let pallet = scenario
        .pallets
        .first()
        .ok_or_else(|| input_error("the scenario has no pallet"))?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let task = match args.task {
        TaskArg::Spray => Task::Spray,
        TaskArg::Fertilise => Task::Fertilise,
    };

    let mut job = CellJob::new(task, robot.clone());
    job.laser = !args.no_laser;
    job.pallets = pallets;
    job.params.pallet = PalletParams {
        bench_x: scenario.bench_x,
        centre_y: scenario.conveyor.work_y,
        centre_z: pallet.centre_z,
        length_y_mm: pallet.length_y_mm,
        width_z_mm: pallet.width_z_mm,
    };

    let parsed = LinkUri::parse(&args.link).map_err(|e| input_error(format!("--link: {e}")))?;
    let truth_path = match (&parsed, &args.truth) {
        (_, Some(p)) => Some(p.clone()),
        (LinkUri::Sim, None) => Some(args.out.join("truth.json")),
        _ => None,
    };
    let opts = LinkOptions::with_rate(job.control.rate_hz);
    let link: Box<dyn link::HardwareLink> = if parsed == LinkUri::Sim {
        if let Some(p) = &truth_path {
            // A fresh demo: start from an empty truth.
            let _ = std::fs::remove_file(p);
        }
        let mut cfg = SimConfig::new(robot.clone(), scenario.clone());
        cfg.first_pallet_in_place = true;
        cfg.truth_path = truth_path.clone();
        Box::new(SimLink::open(cfg, opts).context("opening the in-process simulator")?)
    } else {
        link::connect_with(&args.link, opts)
            .with_context(|| format!("opening the link {}", args.link))?
    };
    let mut camera = SimCamera::new(scenario.clone(), robot.clone(), job.camera);

    let bar = ProgressBar::new(1);
    bar.set_style(
        ProgressStyle::with_template("{prefix:>9} [{bar:30}] {pos}/{len} {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    let cancel = AtomicBool::new(false);
    let mut on_event = |e: JobEvent| match e {
        JobEvent::Stage { name } => {
            bar.set_prefix(name);
            bar.set_message("");
        }
        JobEvent::Frame {
            index,
            total,
            plants,
        } => {
            bar.set_length(total as u64);
            bar.set_position(index as u64 + 1);
            bar.set_message(format!("{plants} plants in view"));
        }
        JobEvent::VisitStarted {
            index,
            total,
            plant_id,
        } => {
            bar.set_length(total as u64);
            bar.set_position(index as u64);
            bar.set_message(plant_id);
        }
        JobEvent::VisitDone { index, .. } => bar.set_position(index as u64 + 1),
    };
    let report = cell::run(&job, link, &mut camera, &cancel, &mut on_event)
        .map_err(|e| anyhow::anyhow!("the job stopped: {e}"))?;
    bar.finish_and_clear();

    write_json(&args.out.join("plant_map.json"), &report.plant_map)?;
    write_json(&args.out.join("plan.json"), &report.plan)?;
    let route = args.out.join("route.png");
    if let Err(e) =
        serra_planner::plot::draw(&route, &report.plant_map, &report.plan, &job.params.pallet)
    {
        tracing::warn!("route plot: {e}");
    }
    let truth = match &truth_path {
        Some(p) => Some(read_truth(p)?),
        None => None,
    };
    let summary = summarise(&report, &scenario, truth.as_ref());
    write_json(&args.out.join("report.json"), &summary)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        print_summary(&summary, &args.out);
    }
    let ok = summary["ok"].as_bool().unwrap_or(false);
    Ok(if ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

fn write_json(path: &Path, value: &impl serde::Serialize) -> anyhow::Result<()> {
    let text = serde_json::to_string_pretty(value)?;
    std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))
}

/// Read the truth file, waiting briefly for the simulator's last atomic
/// rewrite to land.
fn read_truth(path: &Path) -> anyhow::Result<Truth> {
    let mut last = None;
    for _ in 0..50 {
        match Truth::load(path) {
            Ok(t) => return Ok(t),
            Err(e) => last = Some(e),
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    Err(anyhow::anyhow!(
        "cannot read the truth file {}: {}",
        path.display(),
        last.map(|e| e.to_string()).unwrap_or_default()
    ))
}

/// The demo's report: what was seen, planned, done, and what the cell's
/// truth says was applied.
fn summarise(report: &JobReport, scenario: &Scenario, truth: Option<&Truth>) -> serde_json::Value {
    let pallet = &scenario.pallets[0];
    let plants_true: Vec<_> = scenario
        .placed(0)
        .into_iter()
        .filter(|p| p.pot.plant.is_some())
        .collect();
    // Match mapped plants to true plants by nearest pot centre (within a pot radius).
    let mut matched = 0usize;
    let mut centre_err = Vec::new();
    let mut mapped_to_true: HashMap<String, String> = HashMap::new();
    for m in &report.plant_map.plants {
        let best = plants_true
            .iter()
            .map(|t| {
                let dy = t.rim_centre.y - m.position.y;
                let dz = t.rim_centre.z - m.position.z;
                ((dy * dy + dz * dz).sqrt(), t)
            })
            .min_by(|a, b| a.0.total_cmp(&b.0));
        if let Some((d, t)) = best {
            if d <= t.pot.rim_radius_mm {
                matched += 1;
                centre_err.push(d);
                mapped_to_true.insert(m.id.clone(), t.pot.id.clone());
            }
        }
    }
    centre_err.sort_by(f64::total_cmp);
    let median = centre_err.get(centre_err.len() / 2).copied();
    let key = match report.task {
        Task::Spray => "spray",
        Task::Fertilise => "fertilise",
    };
    let done: Vec<&str> = report
        .visits
        .iter()
        .filter(|v| v.done)
        .map(|v| v.plant_id.as_str())
        .collect();
    let truth_json = truth.map(|t| {
        let on_pallet: Vec<_> = t.plants.iter().filter(|p| p.pallet == pallet.id).collect();
        let count = |p: &&serra_motion::sim::truth::PlantTruth| match report.task {
            Task::Spray => p.treatments.spray,
            Task::Fertilise => p.treatments.fertilise,
        };
        let with_plant: std::collections::HashSet<&str> =
            plants_true.iter().map(|p| p.pot.id.as_str()).collect();
        let once = on_pallet
            .iter()
            .filter(|p| with_plant.contains(p.id.as_str()) && count(p) == 1)
            .count();
        let twice = on_pallet.iter().filter(|p| count(p) > 1).count();
        let missed: Vec<&str> = on_pallet
            .iter()
            .filter(|p| with_plant.contains(p.id.as_str()) && count(p) == 0)
            .map(|p| p.id.as_str())
            .collect();
        json!({
            "plants_treated_once": once,
            "plants_treated_more_than_once": twice,
            "plants_missed": missed,
            "spray_ms_off_target": t.spray_ms_off_target,
            "fertiliser_spilled_g": t.fertiliser_spilled_g,
            "fertiliser_g_total": on_pallet.iter().map(|p| p.fertiliser_g).sum::<f64>(),
            "spray_ms_under_canopy_total": on_pallet.iter().map(|p| p.spray_ms_under_canopy).sum::<f64>(),
        })
    });
    let ok = matched == plants_true.len()
        && report.plant_map.plants.len() == plants_true.len()
        && done.len() == report.plan.visits.len()
        && truth_json.as_ref().is_none_or(|t| {
            t["plants_treated_more_than_once"].as_u64() == Some(0)
                && t["plants_treated_once"].as_u64() == Some(done.len() as u64)
        });
    json!({
        "ok": ok,
        "task": key,
        "pallet": pallet.id,
        "survey": {
            "frames": report.frames,
            "board_time_s": report.survey_s,
        },
        "map": {
            "plants_true": plants_true.len(),
            "plants_mapped": report.plant_map.plants.len(),
            "plants_matched": matched,
            "centre_error_median_mm": median,
            "centre_error_max_mm": centre_err.last(),
        },
        "plan": {
            "visits": report.plan.visits.len(),
            "skipped": report.plan.skipped,
            "planned_tour_s": report.plan.total_s,
            "planned_plants_per_hour": report.plan.plants_per_hour,
            "serpentine_tour_s": report.plan.baseline_serpentine_s,
        },
        "treatment": {
            "visits_done": done.len(),
            "board_time_s": report.treat_s,
            "plants_per_hour": report.plants_per_hour,
            "max_following_error_mm": report.visits.iter().map(|v| v.max_following_error_mm).fold(0.0, f64::max),
            "visits": report.visits,
        },
        "truth": truth_json,
        "wall_time_s": report.wall_s,
    })
}

fn print_summary(s: &serde_json::Value, out: &Path) {
    let g = |a: &str, b: &str| s[a][b].clone();
    println!(
        "serra demo: {} on pallet {}",
        s["task"].as_str().unwrap_or("?"),
        s["pallet"]
    );
    println!(
        "  survey     {} frames, {:.1} s board time",
        g("survey", "frames"),
        g("survey", "board_time_s").as_f64().unwrap_or(0.0)
    );
    println!(
        "  map        {} of {} plants found (median centre error {:.1} mm)",
        g("map", "plants_matched"),
        g("map", "plants_true"),
        g("map", "centre_error_median_mm")
            .as_f64()
            .unwrap_or(f64::NAN)
    );
    println!(
        "  plan       {} visits, tour {:.1} s ({:.0} plants/h; serpentine {:.1} s)",
        g("plan", "visits"),
        g("plan", "planned_tour_s").as_f64().unwrap_or(0.0),
        g("plan", "planned_plants_per_hour").as_f64().unwrap_or(0.0),
        g("plan", "serpentine_tour_s").as_f64().unwrap_or(0.0)
    );
    println!(
        "  treatment  {} visits done in {:.1} s board time ({:.0} plants/h), max following error {:.2} mm",
        g("treatment", "visits_done"),
        g("treatment", "board_time_s").as_f64().unwrap_or(0.0),
        g("treatment", "plants_per_hour").as_f64().unwrap_or(0.0),
        g("treatment", "max_following_error_mm").as_f64().unwrap_or(0.0)
    );
    if !s["truth"].is_null() {
        println!(
            "  truth      {} plants treated once, {} more than once, missed {}",
            g("truth", "plants_treated_once"),
            g("truth", "plants_treated_more_than_once"),
            g("truth", "plants_missed")
        );
    }
    println!(
        "  files      {}/{{plant_map.json, plan.json, route.png, report.json, truth.json}}",
        out.display()
    );
    println!(
        "  result     {}",
        if s["ok"].as_bool() == Some(true) {
            "ok"
        } else {
            "NOT ok"
        }
    );
}
