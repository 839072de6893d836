//! `serra`: the command line of the greenhouse cell.
//!
//! Every part of the system is reachable from here, and the output of one
//! command feeds the next: rendered frames -> `serra detect` -> `serra map`
//! -> `serra plan` -> `serra motion` against `serra sim`.

mod cli;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Plant-by-plant greenhouse robot: camera, planner and motion for a 3-DOF
/// cell over a pallet conveyor (Belforte et al., 2006).
#[derive(Parser)]
#[command(name = "serra", version, about, long_about = None, propagate_version = true)]
struct Cli {
    /// Log filter (tracing EnvFilter syntax), also read from SERRA_LOG.
    #[arg(long, global = true, env = "SERRA_LOG", default_value = "warn")]
    log: String,

    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Print the robot model (nominal, or from a robot file).
    Robot(cli::robot::Args),
    /// Forward and inverse kinematics, and the workspace.
    #[command(subcommand)]
    Kinematics(cli::kinematics::Command),
    /// Kinematic calibration: simulate the paper's experiment, identify parameters.
    #[command(subcommand)]
    Calibrate(cli::calibrate::Command),
    /// Run the simulated I/O board and cell on TCP.
    Sim(cli::sim::Args),
    /// Drive the arm over a hardware link (real board or `serra sim`).
    #[command(subcommand)]
    Motion(cli::motion::Command),
    /// Rendered image fixtures with ground truth.
    #[command(subcommand)]
    Fixtures(cli::fixtures::Command),
    /// Detect pots, canopies, flowers and the laser spot in images.
    Detect(cli::detect::Args),
    /// Merge detections from several views into one plant map.
    Map(cli::map::Args),
    /// Vision tools: evaluation against ground truth, camera calibration.
    #[command(subcommand)]
    Vision(cli::vision::Command),
    /// Plan per-plant spray or fertiliser visits from a plant map.
    Plan(cli::plan::Args),
    /// The main job on the simulated cell: survey, map, plan, treat, check the truth.
    Demo(cli::demo::Args),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    if !matches!(
        cli.command,
        Command::Sim(_) | Command::Motion(_) | Command::Demo(_)
    ) {
        quiet_on_closed_pipe();
    }
    init_tracing(&cli.log);
    let result = match cli.command {
        Command::Robot(a) => cli::robot::run(a),
        Command::Kinematics(c) => cli::kinematics::run(c),
        Command::Calibrate(c) => cli::calibrate::run(c),
        Command::Sim(a) => cli::sim::run(a),
        Command::Motion(c) => cli::motion::run(c),
        Command::Fixtures(c) => cli::fixtures::run(c),
        Command::Detect(a) => cli::detect::run(a),
        Command::Map(a) => cli::map::run(a),
        Command::Vision(c) => cli::vision::run(c),
        Command::Plan(a) => cli::plan::run(a),
        Command::Demo(a) => cli::demo::run(a),
    };
    match result {
        Ok(code) => code,
        Err(err) => {
            eprintln!("serra: error: {err:#}");
            ExitCode::from(cli::exit_code_for(&err))
        }
    }
}

fn init_tracing(filter: &str) {
    let filter = tracing_subscriber::EnvFilter::try_new(filter)
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn"));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .init();
}

/// A command whose output is read by another (`serra detect --json | head`)
/// ends quietly when that reader goes away, as Unix tools do: SIGPIPE's
/// default action, where Rust's runtime ignores the signal and `println!`
/// then panics on the broken pipe. Not for the commands that hold a link
/// or a cell for long (`sim`, `motion`, `demo`): they take a closed peer as
/// an error, report it and stop the arm.
fn quiet_on_closed_pipe() {
    #[cfg(unix)]
    // SAFETY: `signal` only sets the disposition of SIGPIPE, at start-up,
    // before any other thread exists; SIG_DFL is a valid disposition.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}
