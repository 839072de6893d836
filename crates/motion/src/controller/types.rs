//! What goes in and out of the controller: jobs (moves and sequences with
//! tool actions), states, faults, outcomes and the status snapshot.

use serde::{Deserialize, Serialize};

use crate::kinematics::Position;
use crate::link::LinkStats;

/// Where a move goes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Target {
    /// Commands u1, u2, u3 (rev).
    Commands([f64; 3]),
    /// A tool-centre point (mm) of the controller's tool, through the IK.
    Position(Position),
}

/// How the tool gets to a target.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PathKind {
    /// Synchronised joint-space move (fastest).
    #[default]
    Joint,
    /// Straight line of the tool-centre point (under a canopy).
    Line,
}

/// What to do on arrival at a waypoint.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum Action {
    /// Nothing: pass on to the next waypoint.
    #[default]
    None,
    /// Open the spray valve for `ms` milliseconds (timed on the board's
    /// clock from the board's confirmation that it opened).
    Spray {
        /// Valve open time (ms).
        ms: u32,
    },
    /// Turn the dispenser by `steps` steps and wait for the board to
    /// confirm them.
    Dose {
        /// Stepper steps.
        steps: u32,
    },
    /// Stand still for `ms` milliseconds.
    Wait {
        /// Dwell (ms).
        ms: u32,
    },
}

/// One waypoint of a sequence.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Waypoint {
    /// Where.
    pub target: Target,
    /// How to get there.
    #[serde(default)]
    pub path: PathKind,
    /// What to do there.
    #[serde(default)]
    pub action: Action,
}

/// The controller's state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum State {
    /// Servo off (PWM zero), joint 1 not homed.
    Disabled,
    /// Joint 1 is seeking its home switch.
    Homing,
    /// Homed, servo on, holding the last position, no job.
    Idle,
    /// Following a trajectory (or stopping one).
    Moving,
    /// At rest on a waypoint, servo on, while a tool acts or the axes settle.
    Holding,
    /// Latched fault: PWM zero, valve closed; see the fault.
    Fault,
}

/// Why the controller faulted.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, thiserror::Error)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum Fault {
    /// The e-stop (host request or the board's input).
    #[error("e-stop ({source_of})")]
    EStop {
        /// "host" or "board input".
        source_of: String,
    },
    /// An axis fell too far behind its reference.
    #[error("following error on u{axis}: {error_rev:.3} rev exceeds the limit {limit_rev:.3} rev")]
    FollowingError {
        /// 1-based axis.
        axis: usize,
        /// The error (rev).
        error_rev: f64,
        /// The limit in force (rev).
        limit_rev: f64,
    },
    /// A measured position left the command box.
    #[error(
        "soft limit: u{axis} = {value:.3} rev is outside [{min}, {max}] by more than {margin} rev"
    )]
    SoftLimit {
        /// 1-based axis.
        axis: usize,
        /// Measured position (rev).
        value: f64,
        /// Box bound (rev).
        min: f64,
        /// Box bound (rev).
        max: f64,
        /// Allowed margin (rev).
        margin: f64,
    },
    /// The board latched a fault (watchdog, stall).
    #[error("board fault: {what} (fault bits 0x{bits:04x})")]
    Board {
        /// The bits.
        bits: u16,
        /// In words.
        what: String,
    },
    /// The link failed.
    #[error("link lost: {reason}")]
    LinkLost {
        /// What the link said.
        reason: String,
    },
    /// Homing failed.
    #[error("homing failed: {reason}")]
    Homing {
        /// Why.
        reason: String,
    },
    /// A tool did not confirm.
    #[error("tool: {reason}")]
    Tool {
        /// Why.
        reason: String,
    },
}

/// Why a request was refused (nothing was started).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RequestError {
    /// A target is outside the command box or out of reach; names the limit.
    #[error("waypoint {index}: {reason}")]
    Unreachable {
        /// 0-based waypoint index.
        index: usize,
        /// The limit, in words.
        reason: String,
    },
    /// The controller is faulted.
    #[error("the controller is in fault: {0} (clear the fault first)")]
    Faulted(String),
    /// Another job is running.
    #[error("job {0} is still running (cancel it first)")]
    Busy(u64),
    /// The request itself is malformed.
    #[error("{0}")]
    Invalid(String),
    /// The controller thread has stopped.
    #[error("the controller has stopped")]
    Stopped,
}

/// How a job ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JobOutcome {
    /// The job.
    pub id: u64,
    /// Whether the last waypoint was reached (in position) and every action done.
    pub reached: bool,
    /// Whether it was cancelled.
    pub cancelled: bool,
    /// Why it did not finish, if it did not.
    pub error: Option<String>,
    /// Waypoints completed.
    pub waypoints_done: usize,
    /// Measured commands at the end (rev).
    pub final_commands: [f64; 3],
    /// Tool-centre point at the end (mm), from the measured commands.
    pub final_position: Option<Position>,
    /// Largest tool-centre-point following error during the moves (mm).
    pub max_following_error_mm: f64,
    /// RMS of the tool-centre-point following error during the moves (mm).
    pub rms_following_error_mm: f64,
    /// Duration on the board's clock, homing included (s).
    pub duration_s: f64,
    /// Homing time included in the duration (s).
    pub homing_s: f64,
}

/// Link health as the controller sees it.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct LinkHealth {
    /// Whether the link is up.
    pub connected: bool,
    /// The link's counters.
    pub stats: LinkStats,
    /// Cycles in a row without a valid status (now).
    pub missed_in_row: u32,
    /// Loop periods measured (wall clock) and their statistics (ms).
    pub period_samples: u64,
    /// Mean loop period (ms).
    pub period_mean_ms: f64,
    /// 99th percentile of |period - nominal| over the last window (ms).
    pub jitter_p99_ms: f64,
    /// Largest |period - nominal| seen (ms).
    pub jitter_max_ms: f64,
}

/// Progress of the running job.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct JobProgress {
    /// The job.
    pub id: u64,
    /// 0-based waypoint being worked on.
    pub waypoint: usize,
    /// Waypoints in the job.
    pub waypoints: usize,
    /// What it is doing: "homing", "moving", "settling", "spraying",
    /// "dosing", "waiting", "stopping".
    pub phase: &'static str,
}

/// A snapshot of the controller, published every cycle.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ControllerStatus {
    /// The state.
    pub state: State,
    /// The latched fault, if any.
    pub fault: Option<Fault>,
    /// Whether joint 1 is homed.
    pub homed: bool,
    /// Board time (s).
    pub board_time_s: f64,
    /// Control cycles run.
    pub cycles: u64,
    /// Measured commands (rev).
    pub position_u: [f64; 3],
    /// Tool-centre point from the measured commands (mm).
    pub position: Option<Position>,
    /// Reference commands (rev).
    pub reference_u: [f64; 3],
    /// Following error per axis, reference - measured (rev).
    pub following_error_rev: [f64; 3],
    /// Tool-centre-point following error (mm).
    pub following_error_mm: f64,
    /// PWM duty sent (-1..1).
    pub pwm: [f64; 3],
    /// Spray valve state confirmed by the board.
    pub valve_open: bool,
    /// Dispenser steps done (board count).
    pub dispenser_done: u32,
    /// Board fault bits.
    pub board_faults: u16,
    /// The running job.
    pub job: Option<JobProgress>,
    /// The last job that ended.
    pub last_outcome: Option<JobOutcome>,
    /// Link health.
    pub link: LinkHealth,
}
