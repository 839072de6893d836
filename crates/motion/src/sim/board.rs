//! The simulated I/O board: the firmware's behaviour in software.
//!
//! - HELLO opens a session (version check, cycle rate and watchdog
//!   negotiated) and is answered by HELLO-ACK;
//! - each COMMAND with a sequence number newer than the last one applied is
//!   applied and answered by a STATUS sampled at that instant; stale or
//!   repeated commands are ignored (no answer);
//! - the watchdog: once commands flow, if none arrives for
//!   `watchdog_frames` cycles the board zeroes every PWM, closes the valve,
//!   stops the belt and the dispenser, and latches the WATCHDOG fault until
//!   a command with `clear_faults` arrives;
//! - the e-stop input does the same and latches ESTOP (clearable once released);
//! - an axis whose current stays above the stall threshold latches its
//!   STALL fault and gets zero PWM until cleared;
//! - an active limit switch blocks drive further into it (live LIMIT bit).

use std::path::Path;

use serde::{Deserialize, Serialize};
use tracing::{info, warn};

use super::cell::Cell;
use super::truth::{Truth, TruthWriter};
use super::SimConfig;
use crate::link::codec::{encode_frame, FrameDecoder};
use crate::link::protocol::{
    capability_bit, duty_to_raw, fault_bit, switch_bit, BoardInfo, BoardStatus, Frame, Hello,
    HostCommand, ToolOutputs, ToolStates, AXES, PROTOCOL_VERSION,
};

/// Firmware settings of the board.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BoardParams {
    /// Cycle rate when the host asks for 0 (Hz).
    pub default_cycle_hz: u16,
    /// Watchdog when the host asks for 0 (cycles).
    pub default_watchdog_frames: u16,
    /// Current above which an axis counts as stalled (A).
    pub stall_current_a: f64,
    /// How long the current must stay above it (s).
    pub stall_time_s: f64,
}

impl Default for BoardParams {
    /// 250 Hz, watchdog 10 cycles (40 ms), stall at 4.5 A for 150 ms.
    fn default() -> Self {
        Self {
            default_cycle_hz: crate::link::DEFAULT_CYCLE_HZ,
            default_watchdog_frames: crate::link::DEFAULT_WATCHDOG_FRAMES,
            stall_current_a: 4.5,
            stall_time_s: 0.15,
        }
    }
}

impl BoardParams {
    /// Check the settings.
    pub fn validate(&self) -> Result<(), String> {
        if !(10..=2000).contains(&self.default_cycle_hz) {
            return Err("default_cycle_hz must be in 10..=2000".into());
        }
        if !(1..=1000).contains(&self.default_watchdog_frames) {
            return Err("default_watchdog_frames must be in 1..=1000".into());
        }
        if !(self.stall_current_a > 0.0 && self.stall_time_s > 0.0) {
            return Err("stall_current_a and stall_time_s must be > 0".into());
        }
        Ok(())
    }
}

/// Counters of what the board saw.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct BoardCounters {
    /// Valid frames received.
    pub frames_ok: u64,
    /// Frames rejected (CRC or decode).
    pub frames_bad: u64,
    /// Commands applied.
    pub commands_applied: u64,
    /// Commands ignored as stale or repeated.
    pub commands_stale: u64,
    /// Commands ignored because no session was open.
    pub commands_without_session: u64,
    /// Watchdog trips.
    pub watchdog_trips: u64,
}

/// The simulated board with its cell.
pub struct SimBoard {
    /// The cell.
    pub cell: Cell,
    params: BoardParams,
    decoder: FrameDecoder,
    session: bool,
    cycle_hz: u16,
    watchdog_frames: u16,
    last_seq: Option<u32>,
    last_cmd_us: u64,
    armed: bool,
    cmd: HostCommand,
    latched: u16,
    watchdog_trip_us: u64,
    status_seq: u32,
    applied: [f64; AXES],
    stall_s: [f64; AXES],
    dispenser_done: u32,
    step_acc: f64,
    tick: u64,
    /// What the board saw.
    pub counters: BoardCounters,
    writer: Option<TruthWriter>,
    last_truth_submit_s: f64,
}

impl SimBoard {
    /// A board for a cell. If the configuration names a truth file that
    /// exists, it is loaded and continued; a bad one is an error naming it.
    pub fn new(cfg: SimConfig) -> Result<Self, String> {
        cfg.validate()?;
        let params = cfg.board;
        let truth_path = cfg.truth_path.clone();
        let mut cell = Cell::new(cfg);
        let writer = match truth_path {
            Some(p) => {
                if Path::new(&p).exists() {
                    let earlier = Truth::load(&p).map_err(|e| e.to_string())?;
                    info!("continuing truth file {}", p.display());
                    cell.continue_truth(earlier);
                }
                let w = TruthWriter::start(p);
                w.submit(cell.truth.clone());
                Some(w)
            }
            None => None,
        };
        Ok(Self {
            cell,
            params,
            decoder: FrameDecoder::new(),
            session: false,
            cycle_hz: params.default_cycle_hz,
            watchdog_frames: params.default_watchdog_frames,
            last_seq: None,
            last_cmd_us: 0,
            armed: false,
            cmd: HostCommand::default(),
            latched: 0,
            watchdog_trip_us: 0,
            status_seq: 0,
            applied: [0.0; AXES],
            stall_s: [0.0; AXES],
            dispenser_done: 0,
            step_acc: 0.0,
            tick: 0,
            counters: BoardCounters::default(),
            writer,
            last_truth_submit_s: 0.0,
        })
    }

    /// Board clock (microseconds since start).
    pub fn now_us(&self) -> u64 {
        (self.cell.time_s * 1e6).round() as u64
    }

    /// Latched fault bits.
    pub fn latched_faults(&self) -> u16 {
        self.latched
    }

    /// The PWM duty applied now per axis.
    pub fn applied_pwm(&self) -> [f64; AXES] {
        self.applied
    }

    /// Dispenser steps done.
    pub fn dispenser_done(&self) -> u32 {
        self.dispenser_done
    }

    /// The last command applied.
    pub fn command(&self) -> HostCommand {
        self.cmd
    }

    /// Cycle rate in force (Hz).
    pub fn cycle_hz(&self) -> u16 {
        self.cycle_hz
    }

    /// Watchdog time in force (s).
    pub fn watchdog_s(&self) -> f64 {
        f64::from(self.watchdog_frames) / f64::from(self.cycle_hz.max(1))
    }

    /// The board's description for HELLO-ACK.
    pub fn info(&self, accepted: bool) -> BoardInfo {
        BoardInfo {
            version: PROTOCOL_VERSION,
            accepted,
            axes: AXES as u8,
            cycle_hz: self.cycle_hz,
            watchdog_frames: self.watchdog_frames,
            capabilities: capability_bit::SPRAY
                | capability_bit::LASER
                | capability_bit::LAMP
                | capability_bit::CONVEYOR
                | capability_bit::DISPENSER
                | capability_bit::ESTOP
                | capability_bit::CURRENT_SENSE
                | capability_bit::SIMULATED,
            dispenser_steps_per_turn: self.cell.config().tools.dispenser_steps_per_turn.min(65535)
                as u16,
            scale: self.cell.config().scale,
        }
    }

    /// Forget a partial frame (a new connection).
    pub fn reset_decoder(&mut self) {
        self.decoder.reset();
    }

    /// Feed received bytes; the encoded replies (delimiters included) are appended to `out`.
    pub fn receive_bytes(&mut self, bytes: &[u8], out: &mut Vec<Vec<u8>>) {
        let mut frames = Vec::new();
        let mut bad = 0;
        self.decoder.feed(bytes, |r| match r {
            Ok(f) => frames.push(f),
            Err(e) => {
                tracing::debug!("board rejected a frame: {e}");
                bad += 1;
            }
        });
        self.counters.frames_bad += bad;
        for f in frames {
            self.counters.frames_ok += 1;
            if let Some(reply) = self.handle(f) {
                out.push(encode_frame(&reply));
            }
        }
    }

    /// Handle one valid frame; the reply, if any.
    pub fn handle(&mut self, f: Frame) -> Option<Frame> {
        match f {
            Frame::Hello { hello, .. } => Some(self.hello(hello)),
            Frame::Command { seq, cmd } => self.command_frame(seq, cmd),
            Frame::HelloAck { .. } | Frame::Status(_) => None,
        }
    }

    fn hello(&mut self, h: Hello) -> Frame {
        let hz = if h.cycle_hz == 0 {
            self.params.default_cycle_hz
        } else {
            h.cycle_hz
        };
        let wd = if h.watchdog_frames == 0 {
            self.params.default_watchdog_frames
        } else {
            h.watchdog_frames
        };
        let ok =
            h.version == PROTOCOL_VERSION && (10..=2000).contains(&hz) && (1..=1000).contains(&wd);
        if ok {
            self.session = true;
            self.cycle_hz = hz;
            self.watchdog_frames = wd;
            self.last_seq = None;
            // A new session starts from rest: the old host's command dies with it.
            self.cmd = HostCommand::idle(self.dispenser_done);
            self.armed = false;
            self.refresh_outputs();
            info!("session opened: {hz} Hz, watchdog {wd} cycles");
        } else {
            warn!(
                "session refused: version {}, {hz} Hz, watchdog {wd}",
                h.version
            );
        }
        self.status_seq = self.status_seq.wrapping_add(1);
        Frame::HelloAck {
            seq: self.status_seq,
            info: self.info(ok),
        }
    }

    fn command_frame(&mut self, seq: u32, cmd: HostCommand) -> Option<Frame> {
        if !self.session {
            self.counters.commands_without_session += 1;
            return None;
        }
        if let Some(last) = self.last_seq {
            let ahead = seq.wrapping_sub(last);
            if ahead == 0 || ahead >= u32::MAX / 2 {
                self.counters.commands_stale += 1;
                return None;
            }
        }
        self.last_seq = Some(seq);
        self.counters.commands_applied += 1;
        self.cmd = cmd;
        self.last_cmd_us = self.now_us();
        self.armed = true;
        if cmd.clear_faults && self.latched != 0 {
            let mut clear = fault_bit::WATCHDOG
                | fault_bit::stall(0)
                | fault_bit::stall(1)
                | fault_bit::stall(2);
            if !self.cell.estop_pressed() {
                clear |= fault_bit::ESTOP;
            }
            if self.latched & clear != 0 {
                info!("faults cleared: 0x{:04x}", self.latched & clear);
            }
            self.latched &= !clear;
            self.stall_s = [0.0; AXES];
        }
        self.refresh_outputs();
        Some(Frame::Status(self.status()))
    }

    /// The status as of now.
    pub fn status(&mut self) -> BoardStatus {
        self.status_seq = self.status_seq.wrapping_add(1);
        let raw = self.cell.raw();
        let sw = self.cell.switches();
        let mut faults = self.latched;
        for i in 0..AXES {
            if sw & (switch_bit::limit_min(i) | switch_bit::limit_max(i)) != 0 {
                faults |= fault_bit::limit(i);
            }
        }
        let t = self.cell.tools;
        let cur = self.cell.currents();
        BoardStatus {
            seq: self.status_seq,
            echo_seq: self.last_seq.unwrap_or(0),
            timestamp_us: self.now_us(),
            encoder: raw.encoder,
            adc: raw.adc,
            switches: sw,
            tools: ToolStates {
                spray_valve: t.spray_valve,
                laser: t.laser,
                lamp: t.lamp,
                conveyor_running: t.conveyor_run,
                dispenser_busy: self.dispenser_active(),
            },
            dispenser_done: self.dispenser_done,
            faults,
            pwm_applied: self.applied.map(duty_to_raw),
            current_ma: cur.map(|a| (a * 1000.0).round().clamp(-32767.0, 32767.0) as i16),
            watchdog_trip_us: self.watchdog_trip_us,
        }
    }

    fn halted(&self) -> bool {
        self.latched & (fault_bit::WATCHDOG | fault_bit::ESTOP) != 0
    }

    fn dispenser_active(&self) -> bool {
        !self.halted() && self.cmd.dispenser_target > self.dispenser_done
    }

    /// Outputs after protection: what the drivers get.
    fn refresh_outputs(&mut self) {
        let sw = self.cell.switches();
        for i in 0..AXES {
            let mut d = self.cmd.pwm[i];
            if !d.is_finite() {
                d = 0.0;
            }
            if self.halted() || self.latched & fault_bit::stall(i) != 0 {
                d = 0.0;
            }
            if d < 0.0 && sw & switch_bit::limit_min(i) != 0 {
                d = 0.0;
            }
            if d > 0.0 && sw & switch_bit::limit_max(i) != 0 {
                d = 0.0;
            }
            self.applied[i] = d;
        }
    }

    /// One physics step of the board and its cell.
    pub fn step(&mut self) {
        let dt = self.cell.config().dt();
        self.tick += 1;
        let now = self.now_us();
        // Watchdog.
        let wd_us = (self.watchdog_s() * 1e6).round() as u64;
        if self.armed && now.saturating_sub(self.last_cmd_us) >= wd_us {
            self.armed = false;
            if self.latched & fault_bit::WATCHDOG == 0 {
                self.counters.watchdog_trips += 1;
                warn!(
                    "watchdog: no command for {} ms, motors stopped, valve closed",
                    (now - self.last_cmd_us) / 1000
                );
            }
            self.latched |= fault_bit::WATCHDOG;
            self.watchdog_trip_us = now;
        }
        if self.cell.estop_pressed() && self.latched & fault_bit::ESTOP == 0 {
            warn!("e-stop pressed");
            self.latched |= fault_bit::ESTOP;
        }
        self.refresh_outputs();
        let tools = if self.halted() {
            ToolOutputs {
                lamp: self.cmd.tools.lamp,
                ..ToolOutputs::default()
            }
        } else {
            self.cmd.tools
        };
        // Dispenser: step towards the cumulative target.
        let mut steps = 0;
        if self.dispenser_active() {
            self.step_acc += self.cell.config().tools.dispenser_step_hz * dt;
            let n = self.step_acc.floor();
            self.step_acc -= n;
            let left = self.cmd.dispenser_target - self.dispenser_done;
            steps = (n as u32).min(left);
            self.dispenser_done += steps;
        } else {
            self.step_acc = 0.0;
        }
        self.cell.step(self.applied, tools, steps);
        // Stall detection.
        let cur = self.cell.currents();
        for (i, c) in cur.iter().enumerate() {
            if c.abs() > self.params.stall_current_a {
                self.stall_s[i] += dt;
                if self.stall_s[i] >= self.params.stall_time_s
                    && self.latched & fault_bit::stall(i) == 0
                {
                    warn!("axis {} stalled ({c:.2} A), PWM cut", i + 1);
                    self.latched |= fault_bit::stall(i);
                }
            } else {
                self.stall_s[i] = 0.0;
            }
        }
        self.refresh_outputs();
        self.flush_truth_if_due(false);
    }

    /// Submit the truth to the writer if it changed (counts at once,
    /// accumulations at most every 50 ms of simulated time).
    pub fn flush_truth_if_due(&mut self, force: bool) {
        let Some(w) = &self.writer else {
            self.cell.take_truth_change();
            return;
        };
        let t = self.cell.time_s;
        if !force && t - self.last_truth_submit_s < 0.05 {
            // Count changes go out at once; let accumulations wait.
            let (changed, count) = self.peek_truth_change();
            if !(changed && count) {
                return;
            }
        }
        let (changed, _) = self.cell.take_truth_change();
        if changed || force {
            w.submit(self.cell.truth.clone());
            self.last_truth_submit_s = t;
        }
    }

    fn peek_truth_change(&self) -> (bool, bool) {
        self.cell.truth_change()
    }

    /// Wait until the truth file holds the latest truth.
    pub fn flush_truth(&mut self) -> Result<(), String> {
        self.flush_truth_if_due(true);
        match &self.writer {
            Some(w) => w.flush(),
            None => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::protocol::Hello;

    fn board() -> SimBoard {
        SimBoard::new(SimConfig::default()).unwrap()
    }

    fn open(b: &mut SimBoard) {
        let r = b.handle(Frame::Hello {
            seq: 0,
            hello: Hello {
                version: PROTOCOL_VERSION,
                cycle_hz: 250,
                watchdog_frames: 10,
            },
        });
        assert!(matches!(r, Some(Frame::HelloAck { info, .. }) if info.accepted));
    }

    fn drive(
        b: &mut SimBoard,
        seq: u32,
        pwm: [f64; 3],
        valve: bool,
        clear: bool,
    ) -> Option<BoardStatus> {
        match b.handle(Frame::Command {
            seq,
            cmd: HostCommand {
                pwm,
                tools: ToolOutputs {
                    spray_valve: valve,
                    ..ToolOutputs::default()
                },
                dispenser_target: 0,
                clear_faults: clear,
            },
        }) {
            Some(Frame::Status(s)) => Some(s),
            _ => None,
        }
    }

    #[test]
    fn watchdog_zeroes_pwm_closes_valve_and_latches_until_cleared() {
        let mut b = board();
        open(&mut b);
        let mut seq = 1;
        let mut last_cmd = 0;
        for _ in 0..50 {
            for _ in 0..4 {
                b.step();
            }
            drive(&mut b, seq, [0.5, 0.0, -0.3], true, false).unwrap();
            last_cmd = b.now_us();
            seq += 1;
        }
        b.step();
        assert!(b.cell.tools.spray_valve);
        assert!(b.applied_pwm()[0] > 0.4);
        // Frames stop.
        let mut zero_at = None;
        for _ in 0..200 {
            b.step();
            if zero_at.is_none() && b.applied_pwm() == [0.0; 3] && !b.cell.tools.spray_valve {
                zero_at = Some(b.now_us());
            }
        }
        let zero_at = zero_at.expect("watchdog never tripped");
        let ms = (zero_at - last_cmd) as f64 / 1000.0;
        println!("watchdog: PWM zero and valve closed {ms:.1} ms after the last command");
        assert!((39.0..=41.0).contains(&ms), "{ms} ms");
        assert!(b.latched_faults() & fault_bit::WATCHDOG != 0);
        // Commands come back: still latched, PWM still zero.
        let s = drive(&mut b, seq, [0.5, 0.0, 0.0], true, false).unwrap();
        seq += 1;
        assert!(s.fault(fault_bit::WATCHDOG));
        assert!(s.motors_stopped());
        b.step();
        assert_eq!(b.applied_pwm(), [0.0; 3]);
        assert!(!b.cell.tools.spray_valve);
        // Cleared: drive resumes.
        let s = drive(&mut b, seq, [0.5, 0.0, 0.0], false, true).unwrap();
        assert!(!s.fault(fault_bit::WATCHDOG));
        assert!(s.pwm_duty(0) > 0.4);
        assert!(s.watchdog_trip_us <= zero_at && zero_at - s.watchdog_trip_us <= 1000);
        assert_eq!(s.watchdog_trip_us - last_cmd, 40_000);
    }

    #[test]
    fn stale_and_repeated_commands_are_not_applied() {
        let mut b = board();
        open(&mut b);
        assert!(drive(&mut b, 10, [0.2, 0.0, 0.0], false, false).is_some());
        assert!(drive(&mut b, 10, [0.9, 0.0, 0.0], false, false).is_none());
        assert!(drive(&mut b, 9, [0.9, 0.0, 0.0], false, false).is_none());
        assert!((b.command().pwm[0] - 0.2).abs() < 1e-9);
        assert_eq!(b.counters.commands_stale, 2);
    }

    #[test]
    fn commands_without_a_session_are_ignored() {
        let mut b = board();
        assert!(drive(&mut b, 1, [1.0, 0.0, 0.0], false, false).is_none());
        assert_eq!(b.applied_pwm(), [0.0; 3]);
    }

    #[test]
    fn driving_into_a_limit_is_blocked_and_reported() {
        let mut cfg = SimConfig::reference();
        cfg.start_u[1] = 75.25 + 0.3;
        let mut b = SimBoard::new(cfg).unwrap();
        open(&mut b);
        let mut seq = 1;
        while seq <= 250 {
            drive(&mut b, seq, [0.0, 0.5, 0.0], false, false);
            seq += 1;
            for _ in 0..4 {
                b.step();
            }
        }
        let s = drive(&mut b, seq, [0.0, 0.5, 0.0], false, false).unwrap();
        assert!(s.switch(switch_bit::limit_max(1)));
        assert!(s.fault(fault_bit::limit(1)));
        assert_eq!(s.pwm_applied[1], 0);
        let u2 = b.cell.true_u()[1];
        assert!(u2 < 75.25 + 1.0, "stopped before the hard stop: {u2}");
    }

    #[test]
    fn a_stalled_axis_latches_its_fault() {
        let mut cfg = SimConfig::reference();
        cfg.faults.stall_axis = Some(2);
        let mut b = SimBoard::new(cfg).unwrap();
        open(&mut b);
        for seq in 1..=100 {
            drive(&mut b, seq, [0.0, 0.0, 1.0], false, false);
            for _ in 0..4 {
                b.step();
            }
        }
        assert!(b.latched_faults() & fault_bit::stall(2) != 0);
        assert_eq!(b.applied_pwm()[2], 0.0);
    }
}
