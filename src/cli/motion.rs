//! `serra motion`: drive the arm over a hardware link (the real board, the
//! TCP simulator `serra sim`, or the in-process simulator `sim`).

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

use anyhow::Context;
use serde_json::json;

use serra_motion::controller::metrics::{axis_points, step_metrics, StepMetrics, StepSpec};
use serra_motion::controller::plot::plot_step;
use serra_motion::controller::{
    Action, ControlConfig, Controller, ControllerHandle, JobOutcome, Pacer, PathKind, SharedLink,
    State, Target, Waypoint,
};
use serra_motion::kinematics::Position;
use serra_motion::link::{self, HardwareLink, LinkError, LinkOptions, LinkUri, SimLink};
use serra_motion::robot::{RobotModel, ToolOffset};
use serra_motion::scenario::Scenario;
use serra_motion::sim::SimConfig;

use super::input_error;
use super::robot::{load_robot, load_tool};

mod bench;

/// Subcommands of `serra motion`.
#[derive(clap::Subcommand)]
pub enum Command {
    /// Home if needed, move to a target, report where the arm ended.
    Move(MoveArgs),
    /// Step one axis's command and measure and plot the response.
    Step(StepArgs),
    /// Execute a planner plan's waypoints with their tool actions.
    Run(RunArgs),
    /// Measure the controller on the simulator and print the figures.
    Bench(bench::BenchArgs),
}

/// Options shared by the subcommands that open a link.
#[derive(clap::Args, Clone)]
pub struct LinkArgs {
    /// Hardware link: tcp://HOST:PORT, serial:///dev/ttyUSB0?baud=N, or
    /// `sim` for the simulator in this process.
    #[arg(long, default_value = "sim")]
    pub link: String,
    /// Robot file (TOML, as `serra robot --json`); the nominal robot if absent.
    #[arg(long)]
    pub robot: Option<PathBuf>,
    /// Control configuration (TOML with a `[control]` table); defaults if absent.
    #[arg(long)]
    pub control: Option<PathBuf>,
}

/// `serra motion move`.
#[derive(clap::Args)]
pub struct MoveArgs {
    #[command(flatten)]
    link: LinkArgs,
    /// Target tool-centre point X,Y,Z (mm, base frame).
    #[arg(
        long,
        allow_hyphen_values = true,
        conflicts_with = "commands",
        required_unless_present = "commands"
    )]
    position: Option<String>,
    /// Target commands U1,U2,U3 (screw revolutions).
    #[arg(long, allow_hyphen_values = true)]
    commands: Option<String>,
    /// Tool whose centre point --position means (flange, sprayer, dispenser, ...).
    #[arg(long)]
    tool: Option<String>,
    /// Move in a straight line of the tool-centre point instead of the
    /// faster joint-space move.
    #[arg(long)]
    line: bool,
    /// Give up after this many seconds (wall clock).
    #[arg(long, default_value_t = 300.0)]
    timeout: f64,
    /// Print the result as JSON.
    #[arg(long)]
    json: bool,
}

/// `serra motion step`.
#[derive(clap::Args)]
pub struct StepArgs {
    #[command(flatten)]
    link: LinkArgs,
    /// Axis 1, 2 or 3.
    #[arg(long)]
    axis: usize,
    /// Commanded value after the step (screw revolutions).
    #[arg(long, allow_hyphen_values = true)]
    to: f64,
    /// Write the step-response plot here (PNG).
    #[arg(long)]
    plot: Option<PathBuf>,
    /// How long to record after the step (s).
    #[arg(long, default_value_t = 2.5)]
    duration: f64,
    /// Settling band (+- mm of actuator stroke).
    #[arg(long, default_value_t = 0.2)]
    band_mm: f64,
    /// Print the metrics as JSON.
    #[arg(long)]
    json: bool,
}

/// `serra motion run`.
#[derive(clap::Args)]
pub struct RunArgs {
    #[command(flatten)]
    link: LinkArgs,
    /// The planner's plan (JSON with visits[].waypoints[]).
    #[arg(long)]
    plan: PathBuf,
    /// Give up after this many seconds (wall clock).
    #[arg(long, default_value_t = 1800.0)]
    timeout: f64,
    /// Print the result as JSON.
    #[arg(long)]
    json: bool,
}

/// Run `serra motion`.
pub fn run(cmd: Command) -> anyhow::Result<ExitCode> {
    match cmd {
        Command::Move(a) => run_move(a),
        Command::Step(a) => run_step(a),
        Command::Run(a) => run_plan(a),
        Command::Bench(a) => bench::run(a),
    }
}

/// Load `--control`, or the defaults.
pub fn load_control(path: Option<&Path>) -> anyhow::Result<ControlConfig> {
    match path {
        None => Ok(ControlConfig::default()),
        Some(p) => ControlConfig::from_toml_file(p).map_err(|e| input_error(e.to_string())),
    }
}

/// An open link, and for the in-process simulator a handle to observe it.
pub struct OpenLink {
    /// The link for the controller.
    pub link: Box<dyn HardwareLink>,
    /// The in-process simulator, when the URI was `sim`.
    pub sim: Option<SharedLink<SimLink>>,
}

/// Open a link from its URI: `sim` builds the in-process simulator for
/// `robot` (with `tune` applied to its configuration).
pub fn open_link(
    uri: &str,
    robot: &RobotModel,
    rate_hz: u16,
    tune: impl FnOnce(&mut SimConfig),
) -> anyhow::Result<OpenLink> {
    let opts = LinkOptions::with_rate(rate_hz);
    let parsed = LinkUri::parse(uri).map_err(|e| input_error(format!("--link: {e}")))?;
    if parsed == LinkUri::Sim {
        let mut cfg = SimConfig::new(robot.clone(), Scenario::builtin());
        tune(&mut cfg);
        let l = SimLink::open(cfg, opts).context("opening the in-process simulator")?;
        let shared = SharedLink::new(l);
        let obs = shared.observer();
        return Ok(OpenLink {
            link: Box::new(shared),
            sim: Some(obs),
        });
    }
    let l = link::connect_with(uri, opts).map_err(|e| match e {
        LinkError::BadUri { .. } | LinkError::Config { .. } => input_error(e.to_string()),
        other => anyhow::Error::new(other).context(format!("opening the link {uri}")),
    })?;
    Ok(OpenLink { link: l, sim: None })
}

fn parse3(text: &str, flag: &str) -> anyhow::Result<[f64; 3]> {
    let bad = || {
        input_error(format!(
            "{flag} needs three finite numbers separated by commas, got {text:?}"
        ))
    };
    let v: Vec<f64> = text
        .split(',')
        .map(|s| s.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| bad())?;
    if v.len() != 3 || v.iter().any(|x| !x.is_finite()) {
        return Err(bad());
    }
    Ok([v[0], v[1], v[2]])
}

fn outcome_json(
    o: &JobOutcome,
    ctrl_state: &serra_motion::controller::ControllerStatus,
) -> serde_json::Value {
    let p = o.final_position.unwrap_or_default();
    json!({
        "reached": o.reached,
        "final_position": {"x": p.x, "y": p.y, "z": p.z},
        "final_commands": o.final_commands,
        "max_following_error_mm": o.max_following_error_mm,
        "duration_s": o.duration_s,
        "rms_following_error_mm": o.rms_following_error_mm,
        "homing_s": o.homing_s,
        "waypoints_done": o.waypoints_done,
        "cancelled": o.cancelled,
        "error": o.error,
        "state": ctrl_state.state,
        "fault": ctrl_state.fault,
        "board_faults": ctrl_state.board_faults,
        "link": ctrl_state.link,
    })
}

fn run_waypoints(
    la: &LinkArgs,
    tool_name: Option<&str>,
    waypoints: Vec<Waypoint>,
    timeout: f64,
    json_out: bool,
) -> anyhow::Result<ExitCode> {
    let robot = load_robot(la.robot.as_deref())?;
    let tool = load_tool(&robot, tool_name)?;
    let cfg = load_control(la.control.as_deref())?;
    // Check every target before opening anything: bad input is exit 2.
    for (i, w) in waypoints.iter().enumerate() {
        let res = match w.target {
            Target::Commands(u) => robot.check_box(u).map(|_| ()),
            Target::Position(p) => robot.ik(&p, &tool.offset).map(|_| ()),
        };
        if let Err(e) = res {
            let what = if waypoints.len() == 1 {
                "target".to_string()
            } else {
                format!("waypoint {i}")
            };
            return Err(input_error(format!("{what} cannot be reached: {e}")));
        }
    }
    let open = open_link(&la.link, &robot, cfg.rate_hz, |_| {})?;
    let ctrl = Controller::new(open.link, robot, tool.offset, cfg)
        .map_err(|e| input_error(e.to_string()))?;
    let handle = ControllerHandle::spawn(ctrl);
    let id = handle
        .submit_blocking(waypoints)
        .map_err(|e| anyhow::anyhow!("the controller refused the job: {e}"))?;
    let outcome = handle.wait_outcome_blocking(id, Duration::from_secs_f64(timeout.max(0.1)));
    let status = handle.status();
    let Some(o) = outcome else {
        handle.estop();
        std::thread::sleep(Duration::from_millis(20));
        anyhow::bail!(
            "the job did not finish within {timeout} s (state {:?}); e-stop sent",
            status.state
        );
    };
    drop(handle);
    if json_out {
        println!("{}", serde_json::to_string(&outcome_json(&o, &status))?);
    } else {
        let p = o.final_position.unwrap_or_default();
        println!(
            "reached: {}\nfinal position: x {:.3} y {:.3} z {:.3} mm\nfinal commands: {:.4} {:.4} {:.4} rev\nmax following error: {:.3} mm (rms {:.3})\nduration: {:.3} s (homing {:.3} s)",
            o.reached, p.x, p.y, p.z, o.final_commands[0], o.final_commands[1], o.final_commands[2],
            o.max_following_error_mm, o.rms_following_error_mm, o.duration_s, o.homing_s
        );
    }
    if o.reached {
        Ok(ExitCode::SUCCESS)
    } else {
        eprintln!(
            "serra: error: the move did not reach its target: {}",
            o.error.as_deref().unwrap_or("unknown reason")
        );
        Ok(ExitCode::from(1))
    }
}

fn run_move(a: MoveArgs) -> anyhow::Result<ExitCode> {
    let target = match (&a.position, &a.commands) {
        (Some(p), None) => {
            let p = parse3(p, "--position")?;
            Target::Position(Position::new(p[0], p[1], p[2]))
        }
        (None, Some(u)) => Target::Commands(parse3(u, "--commands")?),
        _ => return Err(input_error("give exactly one of --position or --commands")),
    };
    let w = Waypoint {
        target,
        path: if a.line {
            PathKind::Line
        } else {
            PathKind::Joint
        },
        action: Action::None,
    };
    run_waypoints(&a.link, a.tool.as_deref(), vec![w], a.timeout, a.json)
}

/// Drive a controller synchronously for `seconds` of board time, pacing on
/// the host clock unless time is simulated; `observe` runs after each cycle.
pub fn drive(ctrl: &mut Controller, seconds: f64, mut observe: impl FnMut(&Controller)) {
    let period = ctrl.period_s();
    let mut pacer = Pacer::new(Duration::from_secs_f64(period));
    let n = (seconds / period).ceil() as usize;
    for _ in 0..n {
        if !ctrl.simulated_time() && pacer.wait() {
            ctrl.link_mut().note_missed_cycle();
        }
        ctrl.tick();
        observe(ctrl);
    }
}

/// Home joint 1 synchronously (at most `max_s` of board time).
pub fn home_sync(ctrl: &mut Controller, max_s: f64) -> anyhow::Result<()> {
    ctrl.home()
        .map_err(|e| anyhow::anyhow!("homing refused: {e}"))?;
    let period = ctrl.period_s();
    let mut pacer = Pacer::new(Duration::from_secs_f64(period));
    let n = (max_s / period) as usize;
    for _ in 0..n {
        if !ctrl.simulated_time() && pacer.wait() {
            ctrl.link_mut().note_missed_cycle();
        }
        ctrl.tick();
        if let Some(f) = ctrl.fault() {
            anyhow::bail!("homing failed: {f}");
        }
        if ctrl.homed() && ctrl.state() == State::Idle {
            return Ok(());
        }
    }
    anyhow::bail!("homing did not finish within {max_s} s")
}

/// The result of one step-response measurement.
pub struct StepResult {
    /// Metrics on the measured position.
    pub measured: StepMetrics,
    /// Metrics on the simulator's true position (in-process sim only).
    pub truth: Option<StepMetrics>,
}

/// Measure a step of `axis` (0-based) to `to` (rev), optionally plotting it.
pub fn measure_step(
    ctrl: &mut Controller,
    sim: Option<&SharedLink<SimLink>>,
    axis: usize,
    to: f64,
    duration: f64,
    band_mm: f64,
    plot: Option<&Path>,
) -> anyhow::Result<StepResult> {
    if !ctrl.homed() {
        home_sync(ctrl, 120.0)?;
    }
    drive(ctrl, 0.5, |_| {});
    let k = [ctrl.model().k1, ctrl.model().k2, ctrl.model().k3][axis];
    let from = ctrl.reference().u[axis];
    ctrl.set_following_error_check(false);
    ctrl.set_trace(true);
    let t_step = ctrl.board_time_s();
    ctrl.step_reference(axis, to)
        .map_err(|e| input_error(format!("--to: {e}")))?;
    let mut truth = Vec::new();
    drive(ctrl, duration, |c| {
        if let Some(s) = sim {
            truth.push((c.board_time_s(), s.lock().sim().cell.true_u()[axis]));
        }
    });
    let trace = ctrl.take_trace();
    ctrl.set_trace(false);
    ctrl.set_following_error_check(true);
    if let Some(f) = ctrl.fault() {
        anyhow::bail!("fault during the step: {f}");
    }
    let spec = StepSpec {
        from,
        to,
        t_step,
        k,
        band_mm,
        tail_s: 0.5,
    };
    let measured = step_metrics(&axis_points(&trace, axis), &spec);
    let truth_m = sim.map(|_| step_metrics(&truth, &spec));
    if let Some(p) = plot {
        plot_step(
            p,
            &trace,
            sim.map(|_| truth.as_slice()),
            axis,
            k,
            t_step,
            truth_m.as_ref().unwrap_or(&measured),
        )
        .map_err(anyhow::Error::msg)?;
    }
    Ok(StepResult {
        measured,
        truth: truth_m,
    })
}

fn run_step(a: StepArgs) -> anyhow::Result<ExitCode> {
    if !(1..=3).contains(&a.axis) {
        return Err(input_error(format!(
            "--axis must be 1, 2 or 3, got {}",
            a.axis
        )));
    }
    if !(a.duration.is_finite() && a.duration > 0.0 && a.duration <= 120.0) {
        return Err(input_error("--duration must be in (0, 120] s"));
    }
    let robot = load_robot(a.link.robot.as_deref())?;
    let axis = a.axis - 1;
    if !a.to.is_finite() || a.to < robot.u_min[axis] || a.to > robot.u_max[axis] {
        return Err(input_error(format!(
            "--to {} is outside the command box of u{}: [{}, {}]",
            a.to, a.axis, robot.u_min[axis], robot.u_max[axis]
        )));
    }
    let cfg = load_control(a.link.control.as_deref())?;
    let open = open_link(&a.link.link, &robot, cfg.rate_hz, |_| {})?;
    let mut ctrl = Controller::new(open.link, robot, ToolOffset::default(), cfg)
        .map_err(|e| input_error(e.to_string()))?;
    let r = measure_step(
        &mut ctrl,
        open.sim.as_ref(),
        axis,
        a.to,
        a.duration,
        a.band_mm,
        a.plot.as_deref(),
    )?;
    if a.json {
        println!(
            "{}",
            serde_json::to_string(
                &json!({"axis": a.axis, "to": a.to, "measured": r.measured, "truth": r.truth, "plot": a.plot})
            )?
        );
    } else {
        let show = |name: &str, m: &StepMetrics| {
            println!(
                "{name}: step {:.2} mm, rise time {:.3} s, overshoot {:.2} %, settling time (+-{} mm) {:.3} s, steady-state error {:.3} mm",
                m.step_mm, m.rise_time_s, m.overshoot_pct, m.band_mm, m.settling_time_s, m.steady_state_error_mm
            )
        };
        show("measured", &r.measured);
        if let Some(t) = &r.truth {
            show("true (simulator)", t);
        }
        if let Some(p) = &a.plot {
            println!("plot: {}", p.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// Read a planner plan: `visits[].waypoints[] {position, commands, action}`.
fn read_plan(path: &Path) -> anyhow::Result<(Option<String>, Vec<Waypoint>)> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| input_error(format!("cannot read plan {}: {e}", path.display())))?;
    let v: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| input_error(format!("plan {}: {e}", path.display())))?;
    let tool = v.get("tool").and_then(|t| t.as_str()).map(str::to_string);
    let visits = v
        .get("visits")
        .and_then(|x| x.as_array())
        .ok_or_else(|| input_error(format!("plan {}: no visits[] array", path.display())))?;
    let mut out = Vec::new();
    let home = match v.get("home") {
        Some(h) if !h.is_null() => Some(plan_waypoint(
            h,
            None,
            &format!("plan {}: home", path.display()),
        )?),
        _ => None,
    };
    if let Some(h) = home {
        out.push(h);
    }
    for (vi, visit) in visits.iter().enumerate() {
        let wps = visit
            .get("waypoints")
            .and_then(|x| x.as_array())
            .ok_or_else(|| {
                input_error(format!(
                    "plan {}: visits[{vi}] has no waypoints[]",
                    path.display()
                ))
            })?;
        let visit_steps = visit.get("steps").and_then(|x| x.as_f64());
        for (wi, w) in wps.iter().enumerate() {
            let at = format!("plan {}: visits[{vi}].waypoints[{wi}]", path.display());
            out.push(plan_waypoint(w, visit_steps, &at)?);
        }
    }
    if let Some(h) = home {
        if !visits.is_empty() {
            out.push(h);
        }
    }
    if out.is_empty() {
        return Err(input_error(format!(
            "plan {}: no waypoints",
            path.display()
        )));
    }
    Ok((tool, out))
}

/// One waypoint of a plan: `commands` (or `position`), `action` (`move`,
/// `spray` with `pulse_ms`, `dose` with the visit's `steps`), and `phase`:
/// `descend`, `work` and `retreat` are straight lines of the tool (down the
/// entry column, under the leaves, back out), `approach` a joint move.
fn plan_waypoint(
    w: &serde_json::Value,
    visit_steps: Option<f64>,
    at: &str,
) -> anyhow::Result<Waypoint> {
    let target = if let Some(c) = w.get("commands").filter(|c| !c.is_null()) {
        let u: [f64; 3] = serde_json::from_value(c.clone())
            .map_err(|e| input_error(format!("{at}.commands: {e}")))?;
        Target::Commands(u)
    } else if let Some(p) = w.get("position") {
        let p: Position = serde_json::from_value(p.clone())
            .map_err(|e| input_error(format!("{at}.position: {e}")))?;
        Target::Position(p)
    } else {
        return Err(input_error(format!("{at}: needs commands or position")));
    };
    let num = |k: &str| w.get(k).and_then(|x| x.as_f64());
    let kind = w.get("action").and_then(|a| a.as_str()).unwrap_or("move");
    let action = match kind {
        "move" => Action::None,
        "spray" => {
            let ms = num("pulse_ms").or(num("spray_ms")).unwrap_or(500.0);
            if !(ms.is_finite() && (0.0..=60_000.0).contains(&ms)) {
                return Err(input_error(format!(
                    "{at}.pulse_ms: {ms} is outside 0..=60000 ms"
                )));
            }
            Action::Spray {
                ms: ms.round() as u32,
            }
        }
        "dose" => {
            let n = num("steps")
                .or(num("dispenser_steps"))
                .or(visit_steps)
                .unwrap_or(0.0);
            if !(n.is_finite() && (0.0..=1_000_000.0).contains(&n)) {
                return Err(input_error(format!(
                    "{at}.steps: {n} is outside 0..=1000000"
                )));
            }
            Action::Dose {
                steps: n.round() as u32,
            }
        }
        other => {
            return Err(input_error(format!(
                "{at}.action: unknown action {other:?} (move, spray, dose)"
            )))
        }
    };
    let path = match w.get("path").and_then(|x| x.as_str()) {
        Some("line") => PathKind::Line,
        Some("joint") => PathKind::Joint,
        _ => match w.get("phase").and_then(|x| x.as_str()) {
            Some("descend" | "work" | "retreat") => PathKind::Line,
            _ => PathKind::Joint,
        },
    };
    Ok(Waypoint {
        target,
        path,
        action,
    })
}

fn run_plan(a: RunArgs) -> anyhow::Result<ExitCode> {
    let (tool, waypoints) = read_plan(&a.plan)?;
    run_waypoints(&a.link, tool.as_deref(), waypoints, a.timeout, a.json)
}
