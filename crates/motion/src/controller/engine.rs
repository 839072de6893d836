//! The controller itself, one cycle at a time: exchange with the board,
//! supervision (board faults, following error, soft limits, link health),
//! the reference from homing or the trajectory, the job's progress through
//! its waypoints and tool actions, and the PID per joint.
//!
//! [`Controller::tick`] runs one cycle; the thread in
//! [`super::handle`] calls it at the fixed rate. Tests and the CLI may
//! drive it directly (with the in-process simulator, time is simulated and
//! `tick` never sleeps).

use crate::kinematics::Position;
use crate::link::protocol::{fault_bit, switch_bit};
use crate::link::{BoardStatus, HardwareLink, HostCommand, ToolOutputs};
use crate::pid::Pid;
use crate::robot::{RobotModel, ToolOffset};
use crate::trajectory::{CartesianMove, JointMove, Setpoint, StoppingMove, Trajectory};

use super::config::ControlConfig;
use super::homing::{Homing, HomingStep};
use super::pacer::Pacer;
use super::types::{
    Action, ControllerStatus, Fault, JobOutcome, JobProgress, LinkHealth, PathKind, RequestError,
    State, Target, Waypoint,
};

/// One recorded control cycle (for plots and benchmarks).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TraceSample {
    /// Board time (s).
    pub t: f64,
    /// Measured commands (rev).
    pub u: [f64; 3],
    /// Reference (rev).
    pub reference: [f64; 3],
    /// PWM duty sent.
    pub pwm: [f64; 3],
    /// Tool-centre-point following error (mm).
    pub fe_mm: f64,
    /// Whether this cycle had a fresh status.
    pub fresh: bool,
}

/// What produces the reference.
#[derive(Debug, Clone)]
enum Activity {
    /// Servo off.
    Off,
    /// Hold the reference where it is.
    Hold,
    /// Homing joint 1.
    Homing(Homing),
    /// Follow a trajectory started at board time `t0`.
    Follow { traj: Trajectory, t0: f64 },
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum ActionPhase {
    SprayOpening { since: f64 },
    SprayOpen { opened_at: f64, ms: u32 },
    SprayClosing { since: f64 },
    Dosing { target: u32, since: f64 },
    Waiting { until: f64 },
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum JobPhase {
    Homing,
    Moving,
    Settling { since: f64, count: u32 },
    Acting(ActionPhase),
    Stopping,
}

#[derive(Debug, Clone)]
struct Job {
    id: u64,
    waypoints: Vec<(Waypoint, [f64; 3])>,
    index: usize,
    phase: JobPhase,
    start_s: f64,
    homing_s: f64,
    fe_max: f64,
    fe_sq: f64,
    fe_n: u64,
}

/// The motion controller of the three joints over one hardware link.
pub struct Controller {
    link: Box<dyn HardwareLink>,
    model: RobotModel,
    tool: ToolOffset,
    cfg: ControlConfig,
    pids: [Pid; 3],
    fault: Option<Fault>,
    homed: bool,
    u1_offset: f64,
    link_up: bool,
    status: Option<BoardStatus>,
    fresh: bool,
    u_meas: [f64; 3],
    board_time_s: f64,
    prev_ts_us: Option<u64>,
    missed_in_row: u32,
    reference: Setpoint,
    pwm: [f64; 3],
    valve_cmd: bool,
    dispenser_target: u32,
    clear_cycles: u32,
    activity: Activity,
    job: Option<Job>,
    last_outcome: Option<JobOutcome>,
    next_id: u64,
    cycles: u64,
    fe_mm: f64,
    fe_check: bool,
    trace: Option<Vec<TraceSample>>,
    last_sent: Option<HostCommand>,
    /// Wall-clock pacing statistics, filled by the loop thread.
    pub(crate) pacer_stats: Option<Pacer>,
}

impl Controller {
    /// A controller over an open link, for a robot and the tool it carries.
    /// The configuration must be valid; the first status is read at once.
    pub fn new(
        link: Box<dyn HardwareLink>,
        model: RobotModel,
        tool: ToolOffset,
        cfg: ControlConfig,
    ) -> Result<Self, RequestError> {
        cfg.validate()
            .map_err(|e| RequestError::Invalid(e.to_string()))?;
        let pids = cfg.pid.map(Pid::new);
        let mut c = Self {
            link,
            model,
            tool,
            cfg,
            pids,
            fault: None,
            homed: false,
            u1_offset: 0.0,
            link_up: true,
            status: None,
            fresh: false,
            u_meas: [0.0; 3],
            board_time_s: 0.0,
            prev_ts_us: None,
            missed_in_row: 0,
            reference: Setpoint::default(),
            pwm: [0.0; 3],
            valve_cmd: false,
            dispenser_target: 0,
            clear_cycles: 0,
            activity: Activity::Off,
            job: None,
            last_outcome: None,
            next_id: 1,
            cycles: 0,
            fe_mm: 0.0,
            fe_check: true,
            trace: None,
            last_sent: None,
            pacer_stats: None,
        };
        // Read the board once (motors off) so that positions and the
        // dispenser count are known before anything moves.
        for _ in 0..20 {
            c.tick();
            if c.status.is_some() {
                break;
            }
        }
        if let Some(s) = c.status {
            c.dispenser_target = s.dispenser_done;
        }
        c.reference = Setpoint::at_rest(c.u_meas);
        Ok(c)
    }

    /// The robot model.
    pub fn model(&self) -> &RobotModel {
        &self.model
    }

    /// The configuration.
    pub fn config(&self) -> &ControlConfig {
        &self.cfg
    }

    /// The link (for its statistics, or the simulator behind it).
    pub fn link(&self) -> &dyn HardwareLink {
        self.link.as_ref()
    }

    /// The link, mutably.
    pub fn link_mut(&mut self) -> &mut dyn HardwareLink {
        self.link.as_mut()
    }

    /// Take the link back (the controller is consumed).
    pub fn into_link(self) -> Box<dyn HardwareLink> {
        self.link
    }

    /// Whether time on the link is simulated (the loop need not sleep).
    pub fn simulated_time(&self) -> bool {
        self.link.simulated_time()
    }

    /// The control period (s).
    pub fn period_s(&self) -> f64 {
        self.cfg.period_s()
    }

    /// Start or stop recording every cycle.
    pub fn set_trace(&mut self, on: bool) {
        self.trace = if on { Some(Vec::new()) } else { None };
    }

    /// The recorded cycles (recording continues).
    pub fn take_trace(&mut self) -> Vec<TraceSample> {
        self.trace.as_mut().map(std::mem::take).unwrap_or_default()
    }

    /// Switch the following-error fault off (only for step-response
    /// measurements, where the reference jumps on purpose) or back on.
    pub fn set_following_error_check(&mut self, on: bool) {
        self.fe_check = on;
    }

    /// The state, derived from the fault, the activity and the job.
    pub fn state(&self) -> State {
        if self.fault.is_some() {
            return State::Fault;
        }
        if matches!(self.activity, Activity::Homing(_)) {
            return State::Homing;
        }
        match self.job.as_ref().map(|j| j.phase) {
            Some(JobPhase::Moving | JobPhase::Stopping) => State::Moving,
            Some(JobPhase::Settling { .. } | JobPhase::Acting(_)) => State::Holding,
            Some(JobPhase::Homing) => State::Homing,
            None => {
                if matches!(self.activity, Activity::Follow { .. }) {
                    State::Moving
                } else if self.homed {
                    State::Idle
                } else {
                    State::Disabled
                }
            }
        }
    }

    /// The latched fault.
    pub fn fault(&self) -> Option<&Fault> {
        self.fault.as_ref()
    }

    /// Whether joint 1 is homed.
    pub fn homed(&self) -> bool {
        self.homed
    }

    /// Measured commands (rev).
    pub fn position_u(&self) -> [f64; 3] {
        self.u_meas
    }

    /// The reference (rev).
    pub fn reference(&self) -> Setpoint {
        self.reference
    }

    /// Board time (s).
    pub fn board_time_s(&self) -> f64 {
        self.board_time_s
    }

    /// The last valid board status.
    pub fn last_status(&self) -> Option<&BoardStatus> {
        self.status.as_ref()
    }

    /// The command sent in the last cycle (None before the first, or
    /// while the link is down).
    pub fn last_sent(&self) -> Option<&HostCommand> {
        self.last_sent.as_ref()
    }

    /// The last job outcome.
    pub fn last_outcome(&self) -> Option<&JobOutcome> {
        self.last_outcome.as_ref()
    }

    /// Whether a job is running.
    pub fn busy(&self) -> bool {
        self.job.is_some()
    }

    fn tcp(&self, u: [f64; 3]) -> Option<Position> {
        self.model
            .fk_unchecked(u, &self.tool)
            .ok()
            .map(|p| p.position)
    }

    /// A snapshot for observers.
    pub fn status(&self) -> ControllerStatus {
        let e = [0, 1, 2].map(|i| self.reference.u[i] - self.u_meas[i]);
        let mut link = LinkHealth {
            connected: self.link_up,
            stats: self.link.stats(),
            missed_in_row: self.missed_in_row,
            ..LinkHealth::default()
        };
        if let Some(p) = &self.pacer_stats {
            link.period_samples = p.samples();
            link.period_mean_ms = p.mean_period_ms();
            link.jitter_p99_ms = p.jitter_p99_ms();
            link.jitter_max_ms = p.max_jitter_ms();
        }
        ControllerStatus {
            state: self.state(),
            fault: self.fault.clone(),
            homed: self.homed,
            board_time_s: self.board_time_s,
            cycles: self.cycles,
            position_u: self.u_meas,
            position: self.tcp(self.u_meas),
            reference_u: self.reference.u,
            following_error_rev: e,
            following_error_mm: self.fe_mm,
            pwm: self.pwm,
            valve_open: self.status.map(|s| s.tools.spray_valve).unwrap_or(false),
            dispenser_done: self.status.map(|s| s.dispenser_done).unwrap_or(0),
            board_faults: self.status.map(|s| s.faults).unwrap_or(0),
            job: self.job.as_ref().map(|j| JobProgress {
                id: j.id,
                waypoint: j.index,
                waypoints: j.waypoints.len(),
                phase: match j.phase {
                    JobPhase::Homing => "homing",
                    JobPhase::Moving => "moving",
                    JobPhase::Settling { .. } => "settling",
                    JobPhase::Acting(ActionPhase::Dosing { .. }) => "dosing",
                    JobPhase::Acting(ActionPhase::Waiting { .. }) => "waiting",
                    JobPhase::Acting(_) => "spraying",
                    JobPhase::Stopping => "stopping",
                },
            }),
            last_outcome: self.last_outcome.clone(),
            link,
        }
    }

    // ----- requests -----

    /// Check a target and turn it into commands, naming the limit.
    pub fn resolve(&self, target: &Target) -> Result<[f64; 3], String> {
        match target {
            Target::Commands(u) => {
                self.model.check_box(*u).map_err(|e| e.to_string())?;
                Ok(*u)
            }
            Target::Position(p) => self
                .model
                .ik(p, &self.tool)
                .map(|pose| pose.commands.0)
                .map_err(|e| e.to_string()),
        }
    }

    /// Start a job: home joint 1 first if needed, then each waypoint in
    /// turn. Every target is checked before anything moves.
    pub fn submit(&mut self, waypoints: Vec<Waypoint>) -> Result<u64, RequestError> {
        if let Some(f) = &self.fault {
            return Err(RequestError::Faulted(f.to_string()));
        }
        if let Some(j) = &self.job {
            return Err(RequestError::Busy(j.id));
        }
        if waypoints.is_empty() {
            return Err(RequestError::Invalid(
                "a job needs at least one waypoint".into(),
            ));
        }
        let mut resolved = Vec::with_capacity(waypoints.len());
        for (index, w) in waypoints.into_iter().enumerate() {
            let u = self
                .resolve(&w.target)
                .map_err(|reason| RequestError::Unreachable { index, reason })?;
            resolved.push((w, u));
        }
        let id = self.next_id;
        self.next_id += 1;
        let mut job = Job {
            id,
            waypoints: resolved,
            index: 0,
            phase: JobPhase::Homing,
            start_s: self.board_time_s,
            homing_s: 0.0,
            fe_max: 0.0,
            fe_sq: 0.0,
            fe_n: 0,
        };
        if self.homed {
            self.job = Some(job);
            self.start_move();
        } else {
            job.phase = JobPhase::Homing;
            self.job = Some(job);
            self.start_homing();
        }
        Ok(id)
    }

    /// Home joint 1 without moving afterwards (a job of no waypoints).
    pub fn home(&mut self) -> Result<(), RequestError> {
        if let Some(f) = &self.fault {
            return Err(RequestError::Faulted(f.to_string()));
        }
        if let Some(j) = &self.job {
            return Err(RequestError::Busy(j.id));
        }
        self.start_homing();
        Ok(())
    }

    /// Put a step on one axis's reference (0-based axis), holding the
    /// others: for step-response measurements. Needs no job.
    pub fn step_reference(&mut self, axis: usize, value: f64) -> Result<(), RequestError> {
        if let Some(f) = &self.fault {
            return Err(RequestError::Faulted(f.to_string()));
        }
        if axis > 2 || !value.is_finite() {
            return Err(RequestError::Invalid(format!(
                "step on axis {} to {value}: axis must be 1..=3 and the value finite",
                axis + 1
            )));
        }
        let mut u = self.reference.u;
        if matches!(self.activity, Activity::Off) {
            u = self.u_meas;
        }
        u[axis] = value;
        self.model
            .check_box(u)
            .map_err(|e| RequestError::Unreachable {
                index: 0,
                reason: e.to_string(),
            })?;
        self.reference = Setpoint::at_rest(u);
        self.activity = Activity::Hold;
        Ok(())
    }

    /// Cancel: a jerk-limited stop along the current path, then hold.
    pub fn cancel(&mut self) {
        if let Activity::Homing(_) = self.activity {
            self.reference = Setpoint::at_rest(self.u_meas);
            self.activity = Activity::Off;
            self.finish_job(false, true, Some("cancelled during homing".into()));
            return;
        }
        let Some(job) = &mut self.job else {
            if let Activity::Follow { traj, t0 } = &self.activity {
                let t = self.board_time_s - t0;
                let stop = StoppingMove::new(traj.clone(), t, &self.cfg.limits);
                self.activity = Activity::Follow {
                    traj: Trajectory::Stopping(Box::new(stop)),
                    t0: self.board_time_s,
                };
            }
            return;
        };
        match job.phase {
            JobPhase::Moving => {
                if let Activity::Follow { traj, t0 } = &self.activity {
                    let t = self.board_time_s - t0;
                    let stop = StoppingMove::new(traj.clone(), t, &self.cfg.limits);
                    self.activity = Activity::Follow {
                        traj: Trajectory::Stopping(Box::new(stop)),
                        t0: self.board_time_s,
                    };
                }
                job.phase = JobPhase::Stopping;
            }
            JobPhase::Stopping => {}
            _ => {
                self.valve_cmd = false;
                self.finish_job(false, true, Some("cancelled".into()));
            }
        }
    }

    /// E-stop: PWM zero and the valve closed from the next frame on,
    /// latched until [`Controller::clear_fault`].
    pub fn estop(&mut self) {
        self.enter_fault(Fault::EStop {
            source_of: "host".into(),
        });
    }

    /// Clear a latched fault: reconnect the link if it was lost, ask the
    /// board to clear its latched faults, then hold where the axes are.
    /// The fault stays if its cause is still there (the next cycles tell).
    pub fn clear_fault(&mut self) -> Result<(), RequestError> {
        if self.fault.is_none() {
            return Ok(());
        }
        if !self.link_up {
            let before = self.u_meas;
            match self.link.reconnect() {
                Ok(()) => {
                    self.link_up = true;
                    self.prev_ts_us = None;
                    self.missed_in_row = 0;
                    self.status = None;
                    // Read the board again; an incremental encoder that
                    // jumped means the board restarted: home again.
                    for _ in 0..20 {
                        self.exchange();
                        if self.status.is_some() {
                            break;
                        }
                    }
                    if (self.u_meas[0] - before[0]).abs() > 1.0 {
                        self.homed = false;
                    }
                }
                Err(e) => {
                    let reason = format!("reconnect failed: {e}");
                    self.fault = Some(Fault::LinkLost {
                        reason: reason.clone(),
                    });
                    return Err(RequestError::Faulted(reason));
                }
            }
        }
        self.clear_cycles = 10;
        Ok(())
    }

    // ----- the cycle -----

    fn host_command(&self) -> HostCommand {
        let off = self.fault.is_some() || matches!(self.activity, Activity::Off);
        HostCommand {
            pwm: if off { [0.0; 3] } else { self.pwm },
            tools: ToolOutputs {
                spray_valve: self.valve_cmd && self.fault.is_none(),
                ..ToolOutputs::default()
            },
            dispenser_target: self.dispenser_target,
            clear_faults: self.clear_cycles > 0,
        }
    }

    /// Send the command, read the status; false when the link is down.
    fn exchange(&mut self) -> bool {
        let period = self.period_s();
        if !self.link_up {
            self.board_time_s += period;
            self.fresh = false;
            return false;
        }
        let cmd = self.host_command();
        self.last_sent = Some(cmd);
        match self.link.cycle(&cmd) {
            Err(e) => {
                self.link_up = false;
                self.fresh = false;
                self.enter_fault(Fault::LinkLost {
                    reason: e.to_string(),
                });
                false
            }
            Ok(None) => {
                self.fresh = false;
                self.missed_in_row += 1;
                self.board_time_s += period;
                if self.missed_in_row >= self.cfg.max_missed_status && self.fault.is_none() {
                    self.enter_fault(Fault::LinkLost {
                        reason: format!(
                            "no valid status for {} cycles ({:.0} ms) from {}",
                            self.missed_in_row,
                            f64::from(self.missed_in_row) * period * 1e3,
                            self.link.describe()
                        ),
                    });
                }
                true
            }
            Ok(Some(s)) => {
                self.fresh = true;
                self.missed_in_row = 0;
                self.board_time_s = s.timestamp_us as f64 * 1e-6;
                let raw = s.commands(&self.link.scale());
                self.u_meas = [raw[0] + self.u1_offset, raw[1], raw[2]];
                self.status = Some(s);
                true
            }
        }
    }

    /// One control cycle.
    pub fn tick(&mut self) {
        self.cycles += 1;
        let prev_ts = self.prev_ts_us;
        if !self.exchange() {
            self.record();
            return;
        }
        let dt = match (self.fresh, self.status, prev_ts) {
            (true, Some(s), Some(p)) if s.timestamp_us > p => (s.timestamp_us - p) as f64 * 1e-6,
            (true, _, _) => self.period_s(),
            _ => 0.0,
        };
        if self.fresh {
            self.prev_ts_us = self.status.map(|s| s.timestamp_us);
        }
        self.supervise_board();
        if self.fault.is_none() {
            self.advance_reference(dt);
        }
        if self.fault.is_none() {
            self.supervise_motion();
        }
        if self.fault.is_none() {
            self.advance_job();
        }
        self.control(dt);
        self.record();
    }

    fn record(&mut self) {
        if let Some(tr) = &mut self.trace {
            tr.push(TraceSample {
                t: self.board_time_s,
                u: self.u_meas,
                reference: self.reference.u,
                pwm: if self.fault.is_some() || matches!(self.activity, Activity::Off) {
                    [0.0; 3]
                } else {
                    self.pwm
                },
                fe_mm: self.fe_mm,
                fresh: self.fresh,
            });
        }
    }

    fn supervise_board(&mut self) {
        let Some(s) = self.status else { return };
        if !self.fresh {
            return;
        }
        if self.clear_cycles > 0 {
            self.clear_cycles -= 1;
            if self.clear_cycles == 0 {
                let latched = s.faults & fault_bit::LATCHED;
                if latched == 0 && !s.switch(switch_bit::ESTOP) {
                    self.fault = None;
                    for p in &mut self.pids {
                        p.reset();
                    }
                    self.reference = Setpoint::at_rest(self.u_meas);
                    self.activity = if self.homed {
                        Activity::Hold
                    } else {
                        Activity::Off
                    };
                    self.dispenser_target = s.dispenser_done;
                } else {
                    self.fault = Some(board_fault(s.faults, s.switch(switch_bit::ESTOP)));
                }
            }
            return;
        }
        if self.fault.is_some() {
            return;
        }
        if s.switch(switch_bit::ESTOP) || s.fault(fault_bit::ESTOP) {
            self.enter_fault(Fault::EStop {
                source_of: "board input".into(),
            });
        } else if s.faults & fault_bit::LATCHED != 0 {
            self.enter_fault(board_fault(s.faults, false));
        }
    }

    fn advance_reference(&mut self, dt: f64) {
        match &mut self.activity {
            Activity::Off | Activity::Hold => {}
            Activity::Follow { traj, t0 } => {
                let t = self.board_time_s - *t0;
                self.reference = traj.sample(t);
            }
            Activity::Homing(h) => {
                let Some(s) = self.status else { return };
                let raw_u1 = self.u_meas[0] - self.u1_offset;
                match h.step(&mut self.reference, &s, raw_u1, dt, self.board_time_s) {
                    HomingStep::Running => {}
                    HomingStep::Done { raw_edge_u1 } => {
                        let new_offset = self.link.scale().home_u1 - raw_edge_u1;
                        let shift = new_offset - self.u1_offset;
                        self.u1_offset = new_offset;
                        self.u_meas[0] += shift;
                        self.homed = true;
                        self.reference = Setpoint::at_rest(self.u_meas);
                        self.pids[0].reset();
                        self.activity = Activity::Hold;
                        if let Some(j) = &mut self.job {
                            j.homing_s = self.board_time_s - j.start_s;
                        }
                        if self.job.is_some() {
                            self.start_move();
                        }
                    }
                    HomingStep::Failed(reason) => self.enter_fault(Fault::Homing { reason }),
                }
            }
        }
    }

    fn supervise_motion(&mut self) {
        if matches!(self.activity, Activity::Off) {
            self.fe_mm = 0.0;
            return;
        }
        // Following error.
        let fe = &self.cfg.following_error;
        for i in 0..3 {
            let e = self.reference.u[i] - self.u_meas[i];
            let limit = fe.floor_rev.max(fe.per_speed_s * self.reference.v[i].abs());
            if self.fe_check && e.abs() > limit && self.fresh {
                self.enter_fault(Fault::FollowingError {
                    axis: i + 1,
                    error_rev: e.abs(),
                    limit_rev: limit,
                });
                return;
            }
        }
        self.fe_mm = match (self.tcp(self.reference.u), self.tcp(self.u_meas)) {
            (Some(a), Some(b)) => a.distance(&b),
            _ => 0.0,
        };
        // Soft limits (joint 1 only once homed).
        let m = self.cfg.soft_limit_margin_rev;
        for i in 0..3 {
            if i == 0 && !self.homed {
                continue;
            }
            let (lo, hi) = (self.model.u_min[i], self.model.u_max[i]);
            let v = self.u_meas[i];
            if v < lo - m || v > hi + m {
                self.enter_fault(Fault::SoftLimit {
                    axis: i + 1,
                    value: v,
                    min: lo,
                    max: hi,
                    margin: m,
                });
                return;
            }
        }
    }

    fn control(&mut self, dt: f64) {
        if self.fault.is_some() || matches!(self.activity, Activity::Off) {
            self.pwm = [0.0; 3];
            return;
        }
        if !self.fresh {
            return; // keep the last duty; the board's watchdog guards longer losses
        }
        let r = self.reference;
        for i in 0..3 {
            let t = self.pids[i].update(r.u[i], r.v[i], r.a[i], self.u_meas[i], dt);
            self.pwm[i] = t.duty;
        }
    }

    fn enter_fault(&mut self, f: Fault) {
        tracing::warn!(fault = %f, "controller fault");
        if self.fault.is_none() {
            self.fault = Some(f.clone());
        }
        self.clear_cycles = 0;
        self.pwm = [0.0; 3];
        self.valve_cmd = false;
        if let Some(s) = self.status {
            // Never ask for more dispenser steps than are done.
            self.dispenser_target = s.dispenser_done;
        }
        for p in &mut self.pids {
            p.reset();
        }
        self.activity = Activity::Off;
        if self.job.is_some() {
            self.finish_job(false, false, Some(f.to_string()));
        }
    }

    fn start_homing(&mut self) {
        let s = self.status.unwrap_or_default();
        self.reference = Setpoint::at_rest(self.u_meas);
        for p in &mut self.pids {
            p.reset();
        }
        self.activity = Activity::Homing(Homing::new(
            self.cfg.homing,
            s.switch(switch_bit::HOME1),
            self.board_time_s,
        ));
    }

    fn start_move(&mut self) {
        let Some(job) = &mut self.job else { return };
        let Some(&(w, target_u)) = job.waypoints.get(job.index) else {
            return;
        };
        let from = self.reference.u;
        let planned = match w.path {
            PathKind::Joint => JointMove::plan(&self.cfg.limits, from, target_u)
                .map(Trajectory::Joint)
                .map_err(|e| e.to_string()),
            PathKind::Line => {
                let a = self.model.fk_unchecked(from, &self.tool);
                let b = self.model.fk_unchecked(target_u, &self.tool);
                match (a, b) {
                    (Ok(a), Ok(b)) => CartesianMove::plan(
                        &self.model,
                        &self.tool,
                        a.position,
                        b.position,
                        &self.cfg.cartesian,
                        &self.cfg.limits,
                        self.cfg.period_s(),
                    )
                    .map(|m| Trajectory::Cartesian(Box::new(m)))
                    .map_err(|e| e.to_string()),
                    (Err(e), _) | (_, Err(e)) => Err(e.to_string()),
                }
            }
        };
        match planned {
            Ok(traj) => {
                job.phase = JobPhase::Moving;
                self.activity = Activity::Follow {
                    traj,
                    t0: self.board_time_s,
                };
            }
            Err(e) => {
                let msg = format!("waypoint {}: {e}", job.index);
                self.finish_job(false, false, Some(msg));
            }
        }
    }

    fn advance_job(&mut self) {
        let now = self.board_time_s;
        let cfg_in_pos = self.cfg.in_position_rev;
        let Some(job) = &mut self.job else {
            // A stop outside any job ends in a hold.
            if let Activity::Follow { traj, t0 } = &self.activity {
                if now - *t0 >= traj.duration() {
                    self.reference = Setpoint::at_rest(traj.end());
                    self.activity = Activity::Hold;
                }
            }
            return;
        };
        if matches!(
            job.phase,
            JobPhase::Moving | JobPhase::Settling { .. } | JobPhase::Stopping
        ) && self.fresh
        {
            job.fe_max = job.fe_max.max(self.fe_mm);
            job.fe_sq += self.fe_mm * self.fe_mm;
            job.fe_n += 1;
        }
        let status = self.status.unwrap_or_default();
        match job.phase {
            JobPhase::Homing => {}
            JobPhase::Moving | JobPhase::Stopping => {
                if let Activity::Follow { traj, t0 } = &self.activity {
                    if now - *t0 >= traj.duration() {
                        self.reference = Setpoint::at_rest(traj.end());
                        let stopping = job.phase == JobPhase::Stopping;
                        self.activity = Activity::Hold;
                        if stopping {
                            self.finish_job(false, true, Some("cancelled".into()));
                        } else {
                            job.phase = JobPhase::Settling {
                                since: now,
                                count: 0,
                            };
                        }
                    }
                }
            }
            JobPhase::Settling { since, count } => {
                let target = job.waypoints[job.index].1;
                let worst = (0..3)
                    .map(|i| (i, (target[i] - self.u_meas[i]).abs()))
                    .fold((0, 0.0f64), |a, b| if b.1 > a.1 { b } else { a });
                let count = if worst.1 <= cfg_in_pos && self.fresh {
                    count + 1
                } else if self.fresh {
                    0
                } else {
                    count
                };
                if count >= self.cfg.in_position_cycles {
                    let action = job.waypoints[job.index].0.action;
                    job.phase = match action {
                        Action::None => {
                            self.next_waypoint();
                            return;
                        }
                        Action::Spray { ms } => {
                            self.valve_cmd = true;
                            let _ = ms;
                            JobPhase::Acting(ActionPhase::SprayOpening { since: now })
                        }
                        Action::Dose { steps } => {
                            let target = status.dispenser_done.wrapping_add(steps);
                            self.dispenser_target = target;
                            JobPhase::Acting(ActionPhase::Dosing { target, since: now })
                        }
                        Action::Wait { ms } => JobPhase::Acting(ActionPhase::Waiting {
                            until: now + f64::from(ms) * 1e-3,
                        }),
                    };
                } else if now - since > self.cfg.settle_timeout_s {
                    let msg = format!(
                        "waypoint {}: not in position {:.1} s after the trajectory ended (u{} off by {:.3} rev > {:.3})",
                        job.index,
                        self.cfg.settle_timeout_s,
                        worst.0 + 1,
                        worst.1,
                        cfg_in_pos
                    );
                    self.finish_job(false, false, Some(msg));
                } else {
                    job.phase = JobPhase::Settling { since, count };
                }
            }
            JobPhase::Acting(a) => {
                let timeout = self.cfg.tool_confirm_timeout_s;
                match a {
                    ActionPhase::SprayOpening { since } => {
                        if self.fresh && status.tools.spray_valve {
                            let ms = match job.waypoints[job.index].0.action {
                                Action::Spray { ms } => ms,
                                _ => 0,
                            };
                            job.phase =
                                JobPhase::Acting(ActionPhase::SprayOpen { opened_at: now, ms });
                        } else if now - since > timeout {
                            self.enter_fault(Fault::Tool {
                                reason: format!(
                                    "the spray valve did not confirm opening within {timeout} s"
                                ),
                            });
                        }
                    }
                    ActionPhase::SprayOpen { opened_at, ms } => {
                        if now - opened_at >= f64::from(ms) * 1e-3 {
                            self.valve_cmd = false;
                            job.phase = JobPhase::Acting(ActionPhase::SprayClosing { since: now });
                        }
                    }
                    ActionPhase::SprayClosing { since } => {
                        if self.fresh && !status.tools.spray_valve {
                            self.next_waypoint();
                        } else if now - since > timeout {
                            self.enter_fault(Fault::Tool {
                                reason: format!(
                                    "the spray valve did not confirm closing within {timeout} s"
                                ),
                            });
                        }
                    }
                    ActionPhase::Dosing { target, since } => {
                        let steps = job.waypoints[job.index].0.action;
                        let n = match steps {
                            Action::Dose { steps } => steps,
                            _ => 0,
                        };
                        let allowed = timeout + 2.0 + f64::from(n) / 50.0;
                        if self.fresh
                            && status.dispenser_done.wrapping_sub(target) < u32::MAX / 2
                            && !status.tools.dispenser_busy
                        {
                            self.next_waypoint();
                        } else if now - since > allowed {
                            let done = status.dispenser_done;
                            self.enter_fault(Fault::Tool {
                                reason: format!(
                                    "the dispenser confirmed {done} of target {target} steps after {allowed:.1} s"
                                ),
                            });
                        }
                    }
                    ActionPhase::Waiting { until } => {
                        if now >= until {
                            self.next_waypoint();
                        }
                    }
                }
            }
        }
    }

    fn next_waypoint(&mut self) {
        let Some(job) = &mut self.job else { return };
        job.index += 1;
        if job.index >= job.waypoints.len() {
            self.finish_job(true, false, None);
        } else {
            self.start_move();
        }
    }

    fn finish_job(&mut self, reached: bool, cancelled: bool, error: Option<String>) {
        let Some(job) = self.job.take() else { return };
        let rms = if job.fe_n > 0 {
            (job.fe_sq / job.fe_n as f64).sqrt()
        } else {
            0.0
        };
        if matches!(self.activity, Activity::Follow { .. } | Activity::Homing(_))
            && self.fault.is_none()
        {
            // Never leave a trajectory running without its job.
            self.reference = Setpoint::at_rest(self.reference.u);
            self.activity = if self.homed {
                Activity::Hold
            } else {
                Activity::Off
            };
        }
        self.last_outcome = Some(JobOutcome {
            id: job.id,
            reached,
            cancelled,
            error,
            waypoints_done: job.index.min(job.waypoints.len()),
            final_commands: self.u_meas,
            final_position: self.tcp(self.u_meas),
            max_following_error_mm: job.fe_max,
            rms_following_error_mm: rms,
            duration_s: self.board_time_s - job.start_s,
            homing_s: job.homing_s,
        });
    }
}

fn board_fault(bits: u16, estop_pressed: bool) -> Fault {
    if estop_pressed || bits & fault_bit::ESTOP != 0 {
        return Fault::EStop {
            source_of: "board input".into(),
        };
    }
    let mut what = Vec::new();
    if bits & fault_bit::WATCHDOG != 0 {
        what.push("watchdog (commands stopped coming)".to_string());
    }
    for i in 0..3 {
        if bits & fault_bit::stall(i) != 0 {
            what.push(format!("stall on axis {}", i + 1));
        }
    }
    if what.is_empty() {
        what.push("unknown".into());
    }
    Fault::Board {
        bits,
        what: what.join(", "),
    }
}
