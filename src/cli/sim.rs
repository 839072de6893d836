//! `serra sim`: the simulated I/O board and cell on TCP, in real time.

use std::io::Write;
use std::net::TcpListener;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;

use anyhow::Context;
use serra_motion::scenario::Scenario;
use serra_motion::sim::server::SimServer;
use serra_motion::sim::{LinkFaults, SimBoard, SimConfig};

use super::input_error;

/// Arguments of `serra sim`.
///
/// Runs until killed. Prints `listening on ADDR` on stdout once the port is
/// bound (use `--listen 127.0.0.1:0` for a free port). The truth file is
/// loaded if it exists and rewritten atomically on every change.
#[derive(clap::Args)]
pub struct Args {
    /// Address to listen on (HOST:PORT; port 0 picks a free one).
    #[arg(long, required_unless_present = "plot_axes")]
    listen: Option<String>,
    /// Scenario file (JSON); default: the built-in scenario
    /// (fixtures/scenarios/default.json).
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Truth file: what the tools physically applied to each plant.
    #[arg(long, required_unless_present = "plot_axes")]
    truth: Option<PathBuf>,
    /// Robot file (TOML); default: the nominal robot.
    #[arg(long)]
    robot: Option<PathBuf>,
    /// Seed of sensor noise and fault injection.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Probability that a frame (either direction) is dropped.
    #[arg(long, default_value_t = 0.0)]
    drop_rate: f64,
    /// Probability that a frame (either direction) gets a bit flipped.
    #[arg(long, default_value_t = 0.0)]
    corrupt_rate: f64,
    /// Extra delay of every board reply (ms).
    #[arg(long, default_value_t = 0.0)]
    delay_ms: f64,
    /// Close each connection this many seconds after it opened.
    #[arg(long)]
    disconnect_after: Option<f64>,
    /// Freeze the position sensor of this axis (1-3).
    #[arg(long)]
    stuck_sensor: Option<usize>,
    /// Jam this axis mechanically (1-3): its motor stalls.
    #[arg(long)]
    stall_axis: Option<usize>,
    /// Seconds after start at which the stuck sensor and the stall begin.
    #[arg(long, default_value_t = 0.0)]
    fault_after: f64,
    /// Press the e-stop this many seconds after start.
    #[arg(long)]
    estop_after: Option<f64>,
    /// Start position of the axes, "U1,U2,U3" (screw revolutions).
    #[arg(long)]
    start: Option<String>,
    /// Start with the first pallet one pitch upstream instead of in place.
    #[arg(long)]
    first_pallet_upstream: bool,
    /// Physics rate (Hz).
    #[arg(long, default_value_t = 1000)]
    physics_hz: u32,
    /// Instead of serving: plot the open-loop response of the three
    /// simulated axes (stroke, speed, current) into this PNG and exit.
    #[arg(long, value_name = "PNG")]
    plot_axes: Option<PathBuf>,
}

fn axis(flag: &str, a: Option<usize>) -> anyhow::Result<Option<usize>> {
    match a {
        None => Ok(None),
        Some(n @ 1..=3) => Ok(Some(n - 1)),
        Some(n) => Err(input_error(format!("--{flag} {n}: axes are 1, 2 and 3"))),
    }
}

fn start_u(s: &str) -> anyhow::Result<[f64; 3]> {
    super::numbers(s, ',').map_err(|e| match e {
        super::NumbersError::Count => {
            input_error(format!("--start {s:?}: expected three numbers U1,U2,U3"))
        }
        super::NumbersError::NotANumber(i, p) => {
            input_error(format!("--start: u{} = {p:?} is not a number", i + 1))
        }
    })
}

/// Run `serra sim`.
pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    let robot = super::robot::load_robot(a.robot.as_deref())?;
    let scenario = match &a.scenario {
        None => Scenario::builtin(),
        Some(p) => Scenario::from_file(p).map_err(|e| input_error(e.to_string()))?,
    };
    let mut cfg = SimConfig::new(robot, scenario);
    cfg.seed = a.seed;
    cfg.physics_hz = a.physics_hz;
    if let Some(png) = &a.plot_axes {
        cfg.validate()
            .map_err(|e| input_error(format!("simulator configuration: {e}")))?;
        serra_motion::sim::plot::plot_axes(&cfg, png).map_err(input_error)?;
        println!("wrote {}", png.display());
        return Ok(ExitCode::SUCCESS);
    }
    let (Some(listen), Some(truth)) = (a.listen.clone(), a.truth.clone()) else {
        return Err(input_error("--listen and --truth are required"));
    };
    cfg.truth_path = Some(truth.clone());
    cfg.first_pallet_in_place = !a.first_pallet_upstream;
    cfg.faults.stuck_sensor = axis("stuck-sensor", a.stuck_sensor)?;
    cfg.faults.stall_axis = axis("stall-axis", a.stall_axis)?;
    if !(a.fault_after.is_finite() && a.fault_after >= 0.0) {
        return Err(input_error(format!(
            "--fault-after {}: must be >= 0 s",
            a.fault_after
        )));
    }
    cfg.faults.fault_after_s = a.fault_after;
    if let Some(t) = a.estop_after {
        if !(t.is_finite() && t >= 0.0) {
            return Err(input_error(format!("--estop-after {t}: must be >= 0 s")));
        }
    }
    cfg.faults.estop_at_s = a.estop_after;
    if let Some(s) = &a.start {
        cfg.start_u = start_u(s)?;
    }
    let faults = LinkFaults {
        drop_rate: a.drop_rate,
        corrupt_rate: a.corrupt_rate,
        delay_ms: a.delay_ms,
        disconnect_after_s: a.disconnect_after,
    };
    faults
        .validate()
        .map_err(|e| input_error(format!("fault flags: {e}")))?;
    cfg.link_faults = faults;
    cfg.validate()
        .map_err(|e| input_error(format!("simulator configuration: {e}")))?;
    // The truth file: a bad existing one is bad input (nothing is overwritten).
    if truth.exists() {
        serra_motion::sim::Truth::load(&truth).map_err(|e| input_error(e.to_string()))?;
    }
    let board = SimBoard::new(cfg).map_err(input_error)?;
    let listener = TcpListener::bind(&listen)
        .map_err(|e| input_error(format!("--listen {listen}: cannot bind: {e}")))?;
    let addr = listener.local_addr().context("local address")?;
    let mut server = SimServer::new(board, listener, faults, a.seed).map_err(input_error)?;
    println!("listening on {addr}");
    std::io::stdout().flush().ok();
    tracing::info!(
        "serra sim on {addr}, truth {}, watchdog {:.0} ms",
        truth.display(),
        server.board().watchdog_s() * 1000.0
    );
    let stop = AtomicBool::new(false);
    server.run(&stop);
    Ok(ExitCode::SUCCESS)
}
