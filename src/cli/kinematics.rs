//! `serra kinematics`: forward and inverse kinematics of the paper's chain
//! for single points or CSV files, and the workspace (extents, footprint,
//! a picture like the paper's Fig. 6).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use serra_motion::calibration::table::read_table;
use serra_motion::kinematics::{Actuators, KinematicsError, Pose, Position};
use serra_motion::robot::ToolOffset;
use serra_motion::{workspace, RobotModel};

use super::input_error;
use super::robot::{load_robot, load_tool, write_stdout};

/// Robot and tool selection shared by the kinematics subcommands.
#[derive(clap::Args, Clone)]
pub struct RobotArgs {
    /// Robot file (TOML); the nominal robot when absent.
    #[arg(long, value_name = "FILE")]
    pub robot: Option<PathBuf>,
    /// Tool in use (flange, sprayer, dispenser, or one from the robot file).
    #[arg(long, value_name = "NAME")]
    pub tool: Option<String>,
}

/// Subcommands of `serra kinematics`.
#[derive(clap::Subcommand)]
pub enum Command {
    /// Forward kinematics: commands (or actuator lengths) to the pose.
    Fk(FkArgs),
    /// Inverse kinematics: a tool-centre point to commands.
    Ik(IkArgs),
    /// The workspace W = F(Omega): extents, footprint, top and side views.
    Workspace(WorkspaceArgs),
}

/// Arguments of `serra kinematics fk`.
#[derive(clap::Args)]
#[command(group(clap::ArgGroup::new("input").required(true).args(["commands", "actuators", "csv"])))]
pub struct FkArgs {
    /// Commands u1,u2,u3 (screw revolutions).
    #[arg(long, value_name = "U1,U2,U3", allow_hyphen_values = true)]
    pub commands: Option<String>,
    /// Actuator lengths c,f,d3 (mm).
    #[arg(long, value_name = "C,F,D3", allow_hyphen_values = true)]
    pub actuators: Option<String>,
    /// CSV with a header u1,u2,u3 or c,f,d3; one output line per row.
    #[arg(long, value_name = "FILE")]
    pub csv: Option<PathBuf>,
    #[command(flatten)]
    pub robot: RobotArgs,
    /// One JSON object per point (one per line) instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `serra kinematics ik`.
#[derive(clap::Args)]
#[command(group(clap::ArgGroup::new("input").required(true).args(["position", "csv"])))]
pub struct IkArgs {
    /// Tool-centre point x,y,z (mm; x up, y along the belt, z across it).
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    pub position: Option<String>,
    /// CSV with a header x,y,z; one output line per row.
    #[arg(long, value_name = "FILE")]
    pub csv: Option<PathBuf>,
    #[command(flatten)]
    pub robot: RobotArgs,
    /// One JSON object per point (one per line) instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `serra kinematics workspace`.
#[derive(clap::Args)]
pub struct WorkspaceArgs {
    /// Write the top view (y-z) and side view (z-x) with dimensions as a PNG.
    #[arg(long, value_name = "FILE.png")]
    pub plot: Option<PathBuf>,
    /// Samples per command axis over the box.
    #[arg(long, default_value_t = 61, value_parser = clap::value_parser!(u32).range(3..=2001))]
    pub samples: u32,
    #[command(flatten)]
    pub robot: RobotArgs,
    /// Print the extents as JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Run `serra kinematics`.
pub fn run(cmd: Command) -> anyhow::Result<ExitCode> {
    match cmd {
        Command::Fk(a) => run_fk(a),
        Command::Ik(a) => run_ik(a),
        Command::Workspace(a) => run_workspace(a),
    }
}

/// Parse "A,B,C" into three finite numbers; `flag` names the option.
fn parse_triple(text: &str, flag: &str) -> anyhow::Result<[f64; 3]> {
    super::numbers(text, ',').map_err(|e| match e {
        super::NumbersError::Count => input_error(format!(
            "{flag}: expected three comma-separated numbers, got {text:?}"
        )),
        super::NumbersError::NotANumber(i, p) => input_error(format!(
            "{flag}: value {} ({p:?}) is not a finite number",
            i + 1
        )),
    })
}

fn loaded(args: &RobotArgs) -> anyhow::Result<(RobotModel, ToolOffset)> {
    let robot = load_robot(args.robot.as_deref())?;
    let tool = load_tool(&robot, args.tool.as_deref())?;
    Ok((robot, tool.offset))
}

/// One input point of a batch: where it came from (for messages) and the result.
struct Outcome {
    origin: String,
    result: Result<Pose, KinematicsError>,
}

fn run_fk(a: FkArgs) -> anyhow::Result<ExitCode> {
    let (robot, tool) = loaded(&a.robot)?;
    let outcomes = if let Some(text) = &a.commands {
        let u = parse_triple(text, "--commands")?;
        vec![Outcome {
            origin: "--commands".into(),
            result: robot.fk(u, &tool),
        }]
    } else if let Some(text) = &a.actuators {
        let v = parse_triple(text, "--actuators")?;
        let act = Actuators {
            c: v[0],
            f: v[1],
            d3: v[2],
        };
        vec![Outcome {
            origin: "--actuators".into(),
            result: robot.fk_actuators(&act, &tool),
        }]
    } else if let Some(path) = &a.csv {
        fk_csv(&robot, &tool, path)?
    } else {
        return Err(input_error(
            "one of --commands, --actuators, --csv is required",
        ));
    };
    emit(&outcomes, a.json)
}

fn fk_csv(robot: &RobotModel, tool: &ToolOffset, path: &Path) -> anyhow::Result<Vec<Outcome>> {
    let expected = "u1,u2,u3 (commands) or c,f,d3 (actuator lengths)";
    // Decide the header kind from the header itself.
    let probe = read_table(path, &[], &[], expected).map_err(|e| input_error(e.to_string()))?;
    let by_commands = probe.has_all(&["u1", "u2", "u3"]);
    let names: [&str; 3] = if by_commands {
        ["u1", "u2", "u3"]
    } else {
        ["c", "f", "d3"]
    };
    let table = read_table(path, &names, &[], expected).map_err(|e| input_error(e.to_string()))?;
    let idx = table
        .require(&names, expected)
        .map_err(|e| input_error(e.to_string()))?;
    Ok(table
        .rows
        .iter()
        .map(|(line, v)| {
            let w = [v[idx[0]], v[idx[1]], v[idx[2]]];
            let result = if by_commands {
                robot.fk(w, tool)
            } else {
                robot.fk_actuators(
                    &Actuators {
                        c: w[0],
                        f: w[1],
                        d3: w[2],
                    },
                    tool,
                )
            };
            Outcome {
                origin: format!("{}: line {line}", path.display()),
                result,
            }
        })
        .collect())
}

fn run_ik(a: IkArgs) -> anyhow::Result<ExitCode> {
    let (robot, tool) = loaded(&a.robot)?;
    let outcomes = if let Some(text) = &a.position {
        let p = parse_triple(text, "--position")?;
        vec![Outcome {
            origin: "--position".into(),
            result: robot.ik(&Position::new(p[0], p[1], p[2]), &tool),
        }]
    } else if let Some(path) = &a.csv {
        let names = ["x", "y", "z"];
        let table =
            read_table(path, &names, &[], "x,y,z (mm)").map_err(|e| input_error(e.to_string()))?;
        let idx = table
            .require(&names, "x,y,z")
            .map_err(|e| input_error(e.to_string()))?;
        table
            .rows
            .iter()
            .map(|(line, v)| Outcome {
                origin: format!("{}: line {line}", path.display()),
                result: robot.ik(&Position::new(v[idx[0]], v[idx[1]], v[idx[2]]), &tool),
            })
            .collect()
    } else {
        return Err(input_error("one of --position, --csv is required"));
    };
    emit(&outcomes, a.json)
}

/// Print every good point (JSON lines or a table) and every failure on
/// stderr; bad input (exit 2) when any point failed.
fn emit(outcomes: &[Outcome], json: bool) -> anyhow::Result<ExitCode> {
    use std::fmt::Write;
    let mut out = String::new();
    if !json {
        writeln!(
            out,
            "{:>10} {:>10} {:>10} | {:>9} {:>9} {:>9} | {:>9} {:>9} {:>9} | {:>9} {:>9} {:>9}",
            "u1", "u2", "u3", "c", "f", "d3", "d1", "theta2", "d3", "x", "y", "z"
        )?;
    }
    let mut failures = Vec::new();
    for o in outcomes {
        match &o.result {
            Ok(pose) => {
                let r = pose.report();
                if json {
                    writeln!(
                        out,
                        "{}",
                        serde_json::to_string(&r).context("serialising a pose")?
                    )?;
                } else {
                    writeln!(
                        out,
                        "{:>10.4} {:>10.4} {:>10.4} | {:>9.3} {:>9.3} {:>9.3} | {:>9.3} {:>9.4} {:>9.3} | {:>9.3} {:>9.3} {:>9.3}",
                        r.commands[0], r.commands[1], r.commands[2],
                        r.actuators.c, r.actuators.f, r.actuators.d3,
                        r.joints.d1, r.joints.theta2_deg, r.joints.d3,
                        r.position.x, r.position.y, r.position.z
                    )?;
                }
            }
            Err(e) => failures.push(format!("{}: {e}", o.origin)),
        }
    }
    write_stdout(&out)?;
    match failures.len() {
        0 => Ok(ExitCode::SUCCESS),
        1 => Err(input_error(failures.remove(0))),
        n => {
            for f in &failures[..n - 1] {
                eprintln!("serra: {f}");
            }
            Err(input_error(format!(
                "{} ({n} of {} points failed)",
                failures[n - 1],
                outcomes.len()
            )))
        }
    }
}

fn run_workspace(a: WorkspaceArgs) -> anyhow::Result<ExitCode> {
    let (robot, tool) = loaded(&a.robot)?;
    let ws = workspace::sample(&robot, &tool, a.samples as usize)
        .map_err(|e| input_error(format!("workspace of this robot: {e}")))?;
    if let Some(path) = &a.plot {
        workspace::plot(&robot, &tool, &ws, path)
            .with_context(|| format!("writing the workspace plot {}", path.display()))?;
    }
    if a.json {
        let text = serde_json::to_string_pretty(&ws.summary()).context("serialising")?;
        write_stdout(&format!("{text}\n"))?;
    } else {
        write_stdout(&ws.summary().text())?;
    }
    Ok(ExitCode::SUCCESS)
}
