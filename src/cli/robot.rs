//! `serra robot`: print the robot model (the paper's parameters, the base
//! offsets, the command box and the tools), and the shared `--robot` /
//! `--tool` loading used by every motion-side subcommand.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use serra_motion::robot::RobotError;
use serra_motion::{RobotModel, Tool};

use super::input_error;

/// Arguments of `serra robot`.
#[derive(clap::Args)]
pub struct Args {
    /// Robot file (TOML, the same names as the JSON output); the paper's
    /// nominal robot when absent.
    #[arg(long, value_name = "FILE")]
    pub robot: Option<PathBuf>,
    /// Tool whose offset to show (flange, sprayer, dispenser, or one from
    /// the robot file).
    #[arg(long, value_name = "NAME")]
    pub tool: Option<String>,
    /// Print the model as one JSON object (the robot-file names) instead of
    /// a table.
    #[arg(long)]
    pub json: bool,
}

/// Load the robot: the file given with `--robot`, else the nominal model.
/// A file that cannot be read, does not parse or holds an impossible value
/// is bad input (exit 2); the message names the file, the field and, where
/// the TOML parser gives it, the line.
pub fn load_robot(path: Option<&Path>) -> anyhow::Result<RobotModel> {
    match path {
        None => Ok(RobotModel::nominal()),
        Some(p) => RobotModel::from_toml_file(p).map_err(|e| match e {
            RobotError::Read { path, source } => {
                input_error(format!("cannot read robot file {path}: {source}"))
            }
            RobotError::Parse { path, message } => {
                // A value that parsed but is impossible: add the line it is on.
                let line = message
                    .strip_prefix("field ")
                    .and_then(|rest| rest.split(':').next())
                    .and_then(|field| field_line(p, field));
                match line {
                    Some(n) => input_error(format!("robot file {path}: line {n}: {message}")),
                    None => input_error(format!("robot file {path}: {message}")),
                }
            }
            other => input_error(other.to_string()),
        }),
    }
}

/// The line (1-based) where a top-level field such as `k2` or
/// `u_min[1]` is set in a TOML file, if it can be found.
fn field_line(path: &Path, field: &str) -> Option<usize> {
    let text = std::fs::read_to_string(path).ok()?;
    let key = field.split(['[', '/', '.']).next()?.trim();
    text.lines()
        .position(|l| {
            let l = l.trim_start();
            l.strip_prefix(key)
                .is_some_and(|rest| rest.trim_start().starts_with('='))
        })
        .map(|i| i + 1)
}

/// Look up `--tool NAME` on a loaded robot (`flange` when absent). An
/// unknown name is bad input and lists the known tools.
pub fn load_tool(robot: &RobotModel, name: Option<&str>) -> anyhow::Result<Tool> {
    robot
        .tool(name.unwrap_or("flange"))
        .map_err(|e| input_error(format!("--tool: {e}")))
}

/// Run `serra robot`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let robot = load_robot(args.robot.as_deref())?;
    let tool = load_tool(&robot, args.tool.as_deref())?;
    if args.json {
        let text = serde_json::to_string_pretty(&robot).context("serialising the robot")?;
        write_stdout(&format!("{text}\n"))?;
        return Ok(ExitCode::SUCCESS);
    }
    write_stdout(&table(&robot, &tool))?;
    Ok(ExitCode::SUCCESS)
}

/// Write text to stdout; a closed pipe (`| head`) is not an error.
pub fn write_stdout(text: &str) -> anyhow::Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|_| out.flush()) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        Err(e) => Err(anyhow::Error::new(e).context("writing to stdout")),
    }
}

/// The readable table of `serra robot` without `--json`.
fn table(m: &RobotModel, tool: &Tool) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let rows: [(&str, f64, &str, &str); 16] = [
        ("a2", m.a2, "mm", "link-2 length"),
        ("b", m.b, "mm", "joint-1 linkage side"),
        ("c0", m.c0, "mm", "actuator-1 length, contracted"),
        ("e", m.e, "mm", "joint-1 linkage side"),
        ("r", m.r, "mm", "pantograph arm"),
        (
            "beta0_deg",
            m.beta0_deg,
            "deg",
            "beta, actuator 1 contracted",
        ),
        ("f0", m.f0, "mm", "actuator-2 length, contracted"),
        ("g", m.g, "mm", "joint-2 linkage side"),
        ("h", m.h, "mm", "joint-2 linkage side"),
        ("lambda_deg", m.lambda_deg, "deg", "joint-2 linkage angle"),
        ("gamma_deg", m.gamma_deg, "deg", "joint-2 linkage angle"),
        ("k1", m.k1, "mm/rev", "actuator-1 gain"),
        ("k2", m.k2, "mm/rev", "actuator-2 gain"),
        ("k3", m.k3, "mm/rev", "joint-3 gain"),
        ("y0", m.y0, "mm", "base offset along the belt"),
        ("z0", m.z0, "mm", "base offset across the belt"),
    ];
    let _ = writeln!(
        s,
        "{:<11} {:>12}  {:<7} meaning",
        "parameter", "value", "unit"
    );
    for (name, v, unit, meaning) in rows {
        let _ = writeln!(s, "{name:<11} {v:>12.4}  {unit:<7} {meaning}");
    }
    let _ = writeln!(s, "\ncommand box Omega (revolutions):");
    for i in 0..3 {
        let _ = writeln!(
            s,
            "  u{}  [{:>9.4}, {:>9.4}]",
            i + 1,
            m.u_min[i],
            m.u_max[i]
        );
    }
    if let (Ok(lo), Ok(hi)) = (m.fk(m.u_min, &tool.offset), m.fk(m.u_max, &tool.offset)) {
        let _ = writeln!(
            s,
            "  d1 {:.1} .. {:.1} mm (stroke {:.1}), theta2 {:.2} .. {:.2} deg, d3 {:.1} .. {:.1} mm",
            lo.joints.d1,
            hi.joints.d1,
            hi.joints.d1 - lo.joints.d1,
            lo.joints.theta2.to_degrees(),
            hi.joints.theta2.to_degrees(),
            lo.joints.d3,
            hi.joints.d3
        );
    }
    let _ = writeln!(s, "\ntools (x3, y3, z3 in mm):");
    let _ = writeln!(
        s,
        "  {:<10} {:>8.1} {:>8.1} {:>8.1}",
        "flange", 0.0, 0.0, 0.0
    );
    for (name, o) in &m.tools {
        let _ = writeln!(s, "  {name:<10} {:>8.1} {:>8.1} {:>8.1}", o.x3, o.y3, o.z3);
    }
    let _ = writeln!(s, "selected tool: {}", tool.name);
    s
}
