//! `serra calibrate`: the paper's kinematic calibration (section 6):
//! simulate the experiment on a perturbed robot, and identify the
//! parameters from measurements.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use serra_motion::calibration::measurements::{self, LoadOptions};
use serra_motion::calibration::report::plot_histogram;
use serra_motion::calibration::simulate::{perturbed_truth, simulate, SimulateOptions};
use serra_motion::calibration::solver::errors;
use serra_motion::calibration::two_wire::{parse_pair, DEFAULT_ANCHORS};
use serra_motion::calibration::{
    calibrate, robot_for_approach, Approach, BacklashMode, CalibModel, CalibrateOptions,
    FitOptions, Loss,
};
use serra_motion::RobotModel;

use super::input_error;
use super::robot::{load_robot, load_tool, write_stdout};

/// Subcommands of `serra calibrate`.
#[derive(clap::Subcommand)]
pub enum Command {
    /// Simulate the paper's calibration experiment on a perturbed robot.
    ///
    /// A perturbed "true" robot, ~100 grid points on the horizontal plane,
    /// each visited from several sides (backlash), measured by the two-wire
    /// system (noise).
    Simulate(SimulateArgs),
    /// Identify the kinematic parameters from a measurements CSV.
    ///
    /// The paper's (a2, y0, z0, c0, k1, k2, f0), k3 when heights are
    /// measured, and backlash per actuator when the approach directions are
    /// known.
    Kinematics(KinematicsArgs),
}

/// Arguments of `serra calibrate simulate`.
#[derive(clap::Args)]
pub struct SimulateArgs {
    /// Measurements CSV to write (header point,u1,u2,u3,y,z,l1,l2,dir1,dir2,dir3,y_true,z_true).
    #[arg(long, value_name = "FILE.csv")]
    pub out: PathBuf,
    /// Random seed (perturbation, starting points, noise).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Write the true robot as a robot TOML (its backlash as a comment).
    #[arg(long, value_name = "FILE")]
    pub truth: Option<PathBuf>,
    /// Standard deviation of each wire-length reading (mm).
    #[arg(long, default_value_t = 0.5)]
    pub noise_mm: f64,
    /// Mean dead band of actuators 1, 2 and joint 3 (mm of actuator
    /// length; each drawn within +-25 %); one value for all or three.
    #[arg(long, value_name = "B | B1,B2,B3", default_value = "0.4,0.4,0.2")]
    pub backlash_mm: String,
    /// The geometric perturbation is scaled so that the nominal model's
    /// largest per-axis error over the grid is this (mm; the paper: +-26).
    #[arg(long, default_value_t = 26.0)]
    pub error_class_mm: f64,
    /// Grid points along y and z, as NYxNZ.
    #[arg(long, default_value = "10x10")]
    pub grid: String,
    /// Visits per grid point, from different sides.
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u32).range(1..=100))]
    pub visits: u32,
    /// Command u3 at which the plane is measured.
    #[arg(long, default_value_t = 50.0)]
    pub u3: f64,
    /// Gross errors to add (a wire slipping by 10-30 mm).
    #[arg(long, default_value_t = 0)]
    pub outliers: usize,
    /// Write only the raw wire lengths l1,l2 (no y,z): the calibration
    /// converts them itself.
    #[arg(long)]
    pub raw_wires: bool,
    /// Anchor of wire 1 (y,z mm).
    #[arg(long, value_name = "Y,Z", allow_hyphen_values = true)]
    pub anchor1: Option<String>,
    /// Anchor of wire 2 (y,z mm).
    #[arg(long, value_name = "Y,Z", allow_hyphen_values = true)]
    pub anchor2: Option<String>,
    /// Nominal robot (what the controller believes); the paper's when absent.
    #[arg(long, value_name = "FILE")]
    pub robot: Option<PathBuf>,
    /// Tool whose point is measured.
    #[arg(long, value_name = "NAME")]
    pub tool: Option<String>,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `serra calibrate kinematics`.
#[derive(clap::Args)]
pub struct KinematicsArgs {
    /// Measurements CSV: header u1,u2,u3,y,z (x optional), or u1,u2,u3,l1,l2
    /// with anchors; optional point, dir1..dir3, y_true, z_true.
    #[arg(long, value_name = "FILE")]
    pub measurements: PathBuf,
    /// Start robot (the nominal one when absent); its other parameters are kept.
    #[arg(long, value_name = "FILE")]
    pub robot: Option<PathBuf>,
    /// Write the calibrated robot here (a complete robot file for --robot).
    #[arg(long, value_name = "FILE.toml")]
    pub out: PathBuf,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
    /// Histogram PNG of the absolute errors before and after (cf. Fig. 7).
    #[arg(long, value_name = "FILE.png")]
    pub histogram: Option<PathBuf>,
    /// Fraction of grid points held out of the fit and used to judge it.
    #[arg(long, value_name = "F")]
    pub holdout: Option<f64>,
    /// k-fold cross-validation by grid point, reported alongside.
    #[arg(long, value_name = "K")]
    pub folds: Option<usize>,
    /// Seed of the held-out split and folds.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Robust loss: none, huber or cauchy.
    #[arg(long, default_value = "huber")]
    pub loss: Loss,
    /// Backlash per actuator: auto (when dir columns show both sides), on, off.
    #[arg(long, default_value = "auto")]
    pub backlash: BacklashMode,
    /// Approach side the written robot file is for: mean (middle of the
    /// dead band), lengthening or shortening (a controller that always
    /// ends its moves that way sees the backlash as an offset the file
    /// carries in c0 and f0).
    #[arg(long, default_value = "mean")]
    pub approach: Approach,
    /// Use the raw wire lengths l1,l2 even when y,z are present.
    #[arg(long)]
    pub raw_wires: bool,
    /// Anchor of wire 1 (y,z mm), overriding the file's `# anchors:` comment.
    #[arg(long, value_name = "Y,Z", allow_hyphen_values = true)]
    pub anchor1: Option<String>,
    /// Anchor of wire 2 (y,z mm).
    #[arg(long, value_name = "Y,Z", allow_hyphen_values = true)]
    pub anchor2: Option<String>,
    /// Tool whose point was measured.
    #[arg(long, value_name = "NAME")]
    pub tool: Option<String>,
}

/// Run `serra calibrate`.
pub fn run(cmd: Command) -> anyhow::Result<ExitCode> {
    match cmd {
        Command::Simulate(a) => run_simulate(a),
        Command::Kinematics(a) => run_kinematics(a),
    }
}

fn anchors(
    a1: &Option<String>,
    a2: &Option<String>,
) -> anyhow::Result<Option<([f64; 2], [f64; 2])>> {
    match (a1, a2) {
        (None, None) => Ok(None),
        (Some(p), Some(q)) => {
            let p =
                parse_pair(p).ok_or_else(|| input_error(format!("--anchor1: {p:?} is not Y,Z")))?;
            let q =
                parse_pair(q).ok_or_else(|| input_error(format!("--anchor2: {q:?} is not Y,Z")))?;
            Ok(Some((p, q)))
        }
        _ => Err(input_error("--anchor1 and --anchor2 go together")),
    }
}

fn centre(robot: &RobotModel, tool: &serra_motion::robot::ToolOffset) -> [f64; 2] {
    let u = [
        0.5 * (robot.u_min[0] + robot.u_max[0]),
        0.5 * (robot.u_min[1] + robot.u_max[1]),
        robot.u_min[2],
    ];
    robot
        .fk(u, tool)
        .map(|p| [p.position.y, p.position.z])
        .unwrap_or([0.0, 1000.0])
}

/// A robot file with comment lines on top.
fn robot_file(robot: &RobotModel, comments: &[String]) -> String {
    let mut s = String::new();
    for c in comments {
        s.push_str("# ");
        s.push_str(c);
        s.push('\n');
    }
    s.push_str(&robot.to_toml_string());
    s
}

fn run_simulate(a: SimulateArgs) -> anyhow::Result<ExitCode> {
    let nominal = load_robot(a.robot.as_deref())?;
    let tool = load_tool(&nominal, a.tool.as_deref())?.offset;
    let bl: Vec<f64> = a
        .backlash_mm
        .split(',')
        .map(|s| s.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| {
            input_error(format!(
                "--backlash-mm: {:?} is not B or B1,B2,B3",
                a.backlash_mm
            ))
        })?;
    let backlash_mm = match bl.as_slice() {
        [b] => [*b; 3],
        [b1, b2, b3] => [*b1, *b2, *b3],
        _ => return Err(input_error("--backlash-mm: give one value or three")),
    };
    let grid: Vec<usize> = a
        .grid
        .split('x')
        .map(|s| s.trim().parse::<usize>())
        .collect::<Result<_, _>>()
        .map_err(|_| input_error(format!("--grid: {:?} is not NYxNZ", a.grid)))?;
    let [gy, gz] = grid[..] else {
        return Err(input_error(format!("--grid: {:?} is not NYxNZ", a.grid)));
    };
    if !(a.error_class_mm.is_finite() && a.error_class_mm >= 0.0) {
        return Err(input_error("--error-class-mm must be a number >= 0"));
    }
    let opts = SimulateOptions {
        seed: a.seed,
        noise_mm: a.noise_mm,
        backlash_mm,
        error_class_mm: a.error_class_mm,
        grid: [gy, gz],
        visits: a.visits as usize,
        u3: a.u3,
        anchors: anchors(&a.anchor1, &a.anchor2)?.unwrap_or(DEFAULT_ANCHORS),
        outliers: a.outliers,
        ..SimulateOptions::default()
    };
    let truth = perturbed_truth(&nominal, &tool, &opts).map_err(|e| input_error(e.to_string()))?;
    truth
        .robot
        .validate()
        .map_err(|e| input_error(format!("the perturbed robot is impossible: {e}")))?;
    let sim = simulate(&nominal, &truth, &tool, &opts).map_err(|e| input_error(e.to_string()))?;
    let bl_comment = format!(
        "backlash_mm = [{:.4}, {:.4}, {:.4}] (dead band per actuator; not part of the robot model)",
        truth.backlash[0], truth.backlash[1], truth.backlash[2]
    );
    let comments = vec![
        format!(
            "serra calibrate simulate --seed {} --noise-mm {} --backlash-mm {} --error-class-mm {} --grid {}x{} --visits {}",
            a.seed, a.noise_mm, a.backlash_mm, a.error_class_mm, gy, gz, a.visits
        ),
        bl_comment.clone(),
    ];
    measurements::write_csv(
        &a.out,
        &sim.rows,
        Some(&sim.two_wire),
        a.raw_wires,
        &comments,
    )
    .with_context(|| format!("writing {}", a.out.display()))?;
    if let Some(p) = &a.truth {
        std::fs::write(
            p,
            robot_file(
                &truth.robot,
                &[
                    "the true robot of a simulated calibration experiment".into(),
                    bl_comment,
                ],
            ),
        )
        .with_context(|| format!("writing {}", p.display()))?;
    }
    // Errors of the nominal model against the measurements: the "before".
    let rows: Vec<_> = sim.rows.iter().collect();
    let before: Vec<f64> = errors(&CalibModel::new(nominal.clone()), &rows, &tool)
        .into_iter()
        .flatten()
        .collect();
    let n = before.len().max(1) as f64;
    let rms = (before.iter().map(|e| e * e).sum::<f64>() / n).sqrt();
    let max = before.iter().copied().fold(0.0, f64::max);
    let summary = serde_json::json!({
        "out": a.out.display().to_string(),
        "measurements": sim.rows.len(),
        "points": gy * gz,
        "visits": a.visits,
        "noise_mm": a.noise_mm,
        "anchors": [sim.two_wire.anchor1, sim.two_wire.anchor2],
        "truth": {
            "a2": truth.robot.a2, "y0": truth.robot.y0, "z0": truth.robot.z0,
            "c0": truth.robot.c0, "k1": truth.robot.k1, "k2": truth.robot.k2, "f0": truth.robot.f0,
            "backlash_mm": truth.backlash,
        },
        "nominal_rms_error_mm": rms,
        "nominal_max_error_mm": max,
    });
    if a.json {
        write_stdout(&format!("{}\n", serde_json::to_string_pretty(&summary)?))?;
    } else {
        write_stdout(&format!(
            "wrote {} measurements of {} points to {}; nominal model error rms {:.2} mm, max {:.2} mm\n",
            sim.rows.len(),
            gy * gz,
            a.out.display(),
            rms,
            max
        ))?;
    }
    Ok(ExitCode::SUCCESS)
}

fn run_kinematics(a: KinematicsArgs) -> anyhow::Result<ExitCode> {
    let start = load_robot(a.robot.as_deref())?;
    let tool = load_tool(&start, a.tool.as_deref())?.offset;
    if let Some(f) = a.holdout {
        if !(f > 0.0 && f < 1.0) {
            return Err(input_error(format!(
                "--holdout {f}: must lie strictly between 0 and 1"
            )));
        }
    }
    if let Some(k) = a.folds {
        if k < 2 {
            return Err(input_error("--folds must be at least 2"));
        }
    }
    let load_opts = LoadOptions {
        anchors: anchors(&a.anchor1, &a.anchor2)?,
        raw_wires: a.raw_wires,
        workspace_point: centre(&start, &tool),
    };
    let set =
        measurements::load(&a.measurements, &load_opts).map_err(|e| input_error(e.to_string()))?;
    let opts = CalibrateOptions {
        fit: FitOptions {
            loss: a.loss,
            tool,
            ..FitOptions::default()
        },
        backlash: a.backlash,
        holdout: a.holdout,
        folds: a.folds,
        seed: a.seed,
        approach: a.approach,
    };
    let (report, model) = calibrate(&set, &start, &opts)
        .map_err(|e| input_error(format!("{}: {e}", a.measurements.display())))?;
    model
        .robot
        .validate()
        .map_err(|e| anyhow::anyhow!("the calibrated robot fails validation: {e}"))?;
    let mut comments = vec![
        format!(
            "calibrated by serra calibrate kinematics from {} ({} measurements)",
            a.measurements.display(),
            report.measurements
        ),
        format!(
            "errors: before rms {:.3} max {:.3} mm; after rms {:.3} max {:.3} mm",
            report.rms_before_mm, report.max_before_mm, report.rms_after_mm, report.max_after_mm
        ),
    ];
    if model.backlash.iter().any(|b| *b != 0.0) {
        comments.push(format!(
            "backlash_mm = [{:.4}, {:.4}, {:.4}] identified (dead band per actuator; not part of the robot model)",
            model.backlash[0], model.backlash[1], model.backlash[2]
        ));
    }
    let written = robot_for_approach(&model, a.approach);
    if a.approach != Approach::Mean {
        comments.push(format!(
            "for moves ending {:?}: half the dead band folded into c0 and f0",
            a.approach
        ));
    }
    written
        .validate()
        .map_err(|e| anyhow::anyhow!("the calibrated robot fails validation: {e}"))?;
    std::fs::write(&a.out, robot_file(&written, &comments))
        .with_context(|| format!("writing {}", a.out.display()))?;
    if let Some(p) = &a.histogram {
        plot_histogram(&report, p)?;
    }
    if a.json {
        write_stdout(&format!("{}\n", serde_json::to_string_pretty(&report)?))?;
    } else {
        write_stdout(&report.text())?;
    }
    Ok(ExitCode::SUCCESS)
}
