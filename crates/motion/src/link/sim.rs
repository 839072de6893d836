//! The in-process simulated link (`sim`): the simulated board stepped in
//! this process, behind the same framing, CRC and session code as the
//! real transports. Time is simulated: each [`HardwareLink::cycle`]
//! advances the board by one cycle period, so tests run as fast as the
//! CPU allows and are deterministic for a seed.

use std::collections::VecDeque;
use std::time::Duration;

use super::session::{Session, Transport};
use super::{BoardInfo, BoardStatus, HardwareLink, HostCommand, LinkError, LinkOptions, LinkStats};
use crate::sim::faults::FaultInjector;
use crate::sim::{SimBoard, SimConfig};

/// The byte transport to an in-process [`SimBoard`], with link fault injection.
pub struct SimTransport {
    board: SimBoard,
    up: FaultInjector,
    down: FaultInjector,
    inbox: VecDeque<(u64, Vec<u8>)>,
    partial: Vec<u8>,
    connected_at_us: u64,
    closed: bool,
}

impl SimTransport {
    /// A transport to a new board built from `cfg`.
    pub fn new(cfg: SimConfig) -> Result<Self, LinkError> {
        let lf = cfg.link_faults;
        let seed = cfg.seed;
        let board = SimBoard::new(cfg).map_err(|reason| LinkError::Open {
            target: "sim".into(),
            reason,
        })?;
        Ok(Self {
            board,
            up: FaultInjector::new(lf, seed.wrapping_add(1)),
            down: FaultInjector::new(lf, seed.wrapping_add(2)),
            inbox: VecDeque::new(),
            partial: Vec::new(),
            connected_at_us: 0,
            closed: false,
        })
    }

    /// The simulated board.
    pub fn board(&self) -> &SimBoard {
        &self.board
    }

    /// The simulated board, mutably.
    pub fn board_mut(&mut self) -> &mut SimBoard {
        &mut self.board
    }

    fn check_disconnect(&mut self) -> Result<(), String> {
        if self.closed {
            return Err("the simulated board closed the connection".into());
        }
        if let Some(s) = self.up.faults().disconnect_after_s {
            let limit = self.connected_at_us + (s * 1e6) as u64;
            if self.board.now_us() >= limit {
                self.closed = true;
                self.inbox.clear();
                return Err(format!(
                    "the simulated board closed the connection (disconnect after {s} s)"
                ));
            }
        }
        Ok(())
    }

    /// Step the board alone (no frames) for `seconds` of simulated time.
    pub fn advance(&mut self, seconds: f64) {
        let end = self.board.now_us() + (seconds * 1e6).round() as u64;
        while self.board.now_us() < end {
            self.board.step();
        }
    }
}

impl Transport for SimTransport {
    fn send(&mut self, bytes: &[u8]) -> Result<(), String> {
        self.check_disconnect()?;
        let Some(bytes) = self.up.apply(bytes.to_vec()) else {
            return Ok(());
        };
        let mut replies = Vec::new();
        self.board.receive_bytes(&bytes, &mut replies);
        let delay_us = (self.down.faults().delay_ms * 1000.0).round() as u64;
        for r in replies {
            if let Some(r) = self.down.apply(r) {
                self.inbox.push_back((self.board.now_us() + delay_us, r));
            }
        }
        Ok(())
    }

    fn recv(&mut self, buf: &mut [u8], _timeout: Duration) -> Result<usize, String> {
        self.check_disconnect()?;
        if self.partial.is_empty() {
            if let Some((at, _)) = self.inbox.front() {
                if *at <= self.board.now_us() {
                    if let Some((_, b)) = self.inbox.pop_front() {
                        self.partial = b;
                    }
                }
            }
        }
        if !self.partial.is_empty() {
            let n = self.partial.len().min(buf.len());
            buf[..n].copy_from_slice(&self.partial[..n]);
            self.partial.drain(..n);
            return Ok(n);
        }
        // Nothing due: let simulated time pass by one physics step.
        self.board.step();
        Ok(0)
    }

    fn reopen(&mut self) -> Result<(), String> {
        self.inbox.clear();
        self.partial.clear();
        self.board.reset_decoder();
        self.closed = false;
        self.connected_at_us = self.board.now_us();
        Ok(())
    }

    fn describe(&self) -> String {
        "sim".into()
    }

    fn now_us(&self) -> Option<u64> {
        Some(self.board.now_us())
    }

    fn end_cycle(&mut self, next_cycle_us: u64) {
        while self.board.now_us() < next_cycle_us {
            self.board.step();
        }
    }
}

/// The in-process simulated link: a [`Session`] over a [`SimTransport`].
pub struct SimLink {
    session: Session<SimTransport>,
}

impl SimLink {
    /// Build the simulated board from `cfg` and handshake with it.
    pub fn open(cfg: SimConfig, opts: LinkOptions) -> Result<Self, LinkError> {
        let t = SimTransport::new(cfg)?;
        Ok(Self {
            session: Session::open(t, opts)?,
        })
    }

    /// The simulated board (truth, true positions, counters).
    pub fn sim(&self) -> &SimBoard {
        self.session.transport().board()
    }

    /// The simulated board, mutably.
    pub fn sim_mut(&mut self) -> &mut SimBoard {
        self.session.transport_mut().board_mut()
    }

    /// Let `seconds` of simulated time pass with no frames (a host that went silent).
    pub fn advance(&mut self, seconds: f64) {
        self.session.transport_mut().advance(seconds);
    }
}

impl HardwareLink for SimLink {
    fn board(&self) -> &BoardInfo {
        self.session.board()
    }
    fn cycle(&mut self, cmd: &HostCommand) -> Result<Option<BoardStatus>, LinkError> {
        self.session.cycle(cmd)
    }
    fn reconnect(&mut self) -> Result<(), LinkError> {
        self.session.reconnect()
    }
    fn stats(&self) -> LinkStats {
        self.session.stats()
    }
    fn note_missed_cycle(&mut self) {
        self.session.note_missed_cycle()
    }
    fn describe(&self) -> String {
        self.session.describe()
    }
    fn simulated_time(&self) -> bool {
        true
    }
    fn last_command_seq(&self) -> Option<u32> {
        self.session.last_command_seq()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::protocol::fault_bit;
    use crate::link::ToolOutputs;
    use crate::sim::LinkFaults;

    fn link(faults: LinkFaults) -> SimLink {
        let mut cfg = SimConfig::reference();
        cfg.link_faults = faults;
        SimLink::open(cfg, LinkOptions::default()).unwrap()
    }

    #[test]
    fn handshake_reports_rate_watchdog_and_scale() {
        let l = link(LinkFaults::default());
        let b = l.board();
        assert_eq!(b.cycle_hz, 250);
        assert_eq!(b.watchdog_frames, 10);
        assert!(b.watchdog_s() <= 0.050);
        assert_eq!(b.scale, crate::link::SensorScale::default());
        assert!(l.simulated_time());
    }

    #[test]
    fn driving_an_axis_moves_it_and_the_encoder_follows() {
        let mut l = link(LinkFaults::default());
        let scale = l.scale();
        let cmd = HostCommand {
            pwm: [1.0, 0.0, 0.0],
            ..HostCommand::default()
        };
        let first = l.cycle(&cmd).unwrap().unwrap();
        let mut last = first;
        for _ in 0..250 {
            last = l.cycle(&cmd).unwrap().unwrap();
        }
        let du = scale.u1_from_encoder(last.encoder) - scale.u1_from_encoder(first.encoder);
        // About 1 s at the no-load speed of 7.3 rev/s, less the start.
        assert!(du > 6.5 && du < 7.6, "{du}");
        let dt = (last.timestamp_us - first.timestamp_us) as f64 / 1e6;
        assert!((dt - 1.0).abs() < 0.01, "{dt}");
        assert_eq!(last.echo_seq, first.echo_seq + 250);
        let st = l.stats();
        assert_eq!(st.timeouts, 0);
        assert_eq!(st.crc_errors, 0);
        assert_eq!(st.frames_sent, 252);
    }

    #[test]
    fn lossy_link_counts_errors_and_never_applies_a_corrupted_command() {
        let mut l = link(LinkFaults {
            drop_rate: 0.05,
            corrupt_rate: 0.05,
            ..LinkFaults::default()
        });
        let mut got = 0;
        for k in 0..2000u32 {
            // Alternate commands; a corrupted frame must never turn into a third.
            let d = if k % 2 == 0 { 0.25 } else { -0.25 };
            let cmd = HostCommand {
                pwm: [d, 0.0, 0.0],
                tools: ToolOutputs::default(),
                ..HostCommand::default()
            };
            if let Some(s) = l.cycle(&cmd).unwrap() {
                got += 1;
                let applied = s.pwm_duty(0);
                assert!(
                    applied == 0.0 || (applied.abs() - 0.25).abs() < 1e-4,
                    "applied {applied}"
                );
            }
            let c = l.sim().command();
            assert!((c.pwm[0].abs() - 0.25).abs() < 1e-4 || c.pwm[0] == 0.0);
            assert_eq!(c.pwm[1], 0.0);
            assert_eq!(c.pwm[2], 0.0);
        }
        let st = l.stats();
        assert!(got > 1600, "{got}");
        assert!(st.crc_errors + st.decode_errors > 20, "{st:?}");
        assert!(st.timeouts > 100, "{st:?}");
        assert!(l.sim().counters.frames_bad > 20);
        assert_eq!(l.sim().latched_faults() & fault_bit::WATCHDOG, 0);
    }

    #[test]
    fn silence_trips_the_watchdog_within_its_time_and_clear_recovers() {
        let mut l = link(LinkFaults::default());
        let cmd = HostCommand {
            pwm: [0.8, 0.0, 0.0],
            tools: ToolOutputs {
                spray_valve: true,
                ..ToolOutputs::default()
            },
            ..HostCommand::default()
        };
        let mut last = None;
        for _ in 0..100 {
            last = l.cycle(&cmd).unwrap();
        }
        let last = last.unwrap();
        assert!(!last.motors_stopped());
        l.advance(0.2);
        let trip = l.sim().latched_faults();
        assert!(trip & fault_bit::WATCHDOG != 0);
        assert_eq!(l.sim().applied_pwm(), [0.0; 3]);
        let s = l.cycle(&cmd).unwrap().unwrap();
        let ms = (s.watchdog_trip_us - last.timestamp_us) as f64 / 1000.0;
        assert!(ms <= 50.0, "tripped {ms} ms after the last command");
        assert!(s.motors_stopped() && !s.tools.spray_valve);
        let clear = HostCommand {
            clear_faults: true,
            ..cmd
        };
        let s = l.cycle(&clear).unwrap().unwrap();
        assert!(!s.fault(fault_bit::WATCHDOG));
        assert!(!s.motors_stopped());
    }

    #[test]
    fn disconnect_is_a_clean_loss_and_reconnect_recovers() {
        let mut l = link(LinkFaults {
            disconnect_after_s: Some(0.5),
            ..LinkFaults::default()
        });
        let cmd = HostCommand::default();
        let mut err = None;
        for _ in 0..200 {
            if let Err(e) = l.cycle(&cmd) {
                err = Some(e);
                break;
            }
        }
        let e = err.expect("no loss").to_string();
        assert!(e.contains("lost") && e.contains("disconnect after"), "{e}");
        l.reconnect().unwrap();
        assert!(l.cycle(&cmd).unwrap().is_some());
        assert_eq!(l.stats().sessions, 2);
    }
}

#[cfg(test)]
mod tool_tests {
    use super::*;
    use crate::sim::LinkFaults;

    /// A link whose dispenser spout (or sprayer) stands at a plant of pallet 0.
    fn link_at(plant: &str, tool: &str, dx: f64, faults: LinkFaults) -> (SimLink, String) {
        let mut cfg = SimConfig::reference();
        let placed = cfg.scenario.placed(0);
        let p = placed.iter().find(|p| p.pot.id == plant).unwrap();
        let mut target = p.rim_centre;
        target.x += dx;
        let t = cfg.robot.tool(tool).unwrap();
        let u = cfg.robot.ik(&target, &t.offset).unwrap().commands.0;
        let id = p.pot.id.clone();
        cfg.start_u = u;
        cfg.link_faults = faults;
        (SimLink::open(cfg, LinkOptions::default()).unwrap(), id)
    }

    #[test]
    fn dispenser_target_is_idempotent_under_frame_loss() {
        let faults = LinkFaults {
            drop_rate: 0.2,
            corrupt_rate: 0.05,
            ..LinkFaults::default()
        };
        let (mut l, id) = link_at("P1-03", "dispenser", 30.0, faults);
        let cmd = HostCommand {
            dispenser_target: 100,
            ..HostCommand::default()
        };
        // The same target again and again, as a controller resends it each cycle.
        let mut done = 0;
        for _ in 0..250 {
            if let Some(s) = l.cycle(&cmd).unwrap() {
                done = s.dispenser_done;
            }
        }
        assert_eq!(done, 100);
        assert_eq!(l.sim().dispenser_done(), 100);
        let t = l.sim().cell.truth.plant(&id).unwrap().clone();
        // 100 steps of 0.02 g.
        assert!((t.fertiliser_g - 2.0).abs() < 1e-9, "{}", t.fertiliser_g);
        assert_eq!(t.treatments.fertilise, 1);
        assert_eq!(t.treatments.spray, 0);
        // A lower target (a host that restarted) does nothing.
        let back = HostCommand {
            dispenser_target: 0,
            ..HostCommand::default()
        };
        for _ in 0..20 {
            l.cycle(&back).unwrap();
        }
        assert_eq!(l.sim().dispenser_done(), 100);
    }

    #[test]
    fn spray_outside_every_canopy_hits_no_plant() {
        // Far above the plants: the valve opens over no canopy.
        let (mut l, id) = link_at("P1-08", "sprayer", 200.0, LinkFaults::default());
        let cmd = HostCommand {
            tools: crate::link::ToolOutputs {
                spray_valve: true,
                ..Default::default()
            },
            ..HostCommand::default()
        };
        for _ in 0..50 {
            l.cycle(&cmd).unwrap();
        }
        let truth = &l.sim().cell.truth;
        assert_eq!(truth.plant(&id).unwrap().treatments.spray, 0);
        assert!(truth.plants.iter().all(|p| p.spray_ms_under_canopy == 0.0));
        assert!(
            (truth.spray_ms_off_target - 200.0).abs() < 5.0,
            "{}",
            truth.spray_ms_off_target
        );
    }

    #[test]
    fn two_visits_count_two_treatments() {
        let (mut l, id) = link_at("P1-08", "sprayer", 50.0, LinkFaults::default());
        let valve = |open| HostCommand {
            tools: crate::link::ToolOutputs {
                spray_valve: open,
                ..Default::default()
            },
            ..HostCommand::default()
        };
        // Pulses within one visit count once.
        for k in 0..60 {
            l.cycle(&valve(k % 20 < 10)).unwrap();
        }
        assert_eq!(l.sim().cell.truth.plant(&id).unwrap().treatments.spray, 1);
        // Leave upwards (d3 shorter) and come back: a second visit.
        let up = HostCommand {
            pwm: [0.0, 0.0, -1.0],
            ..HostCommand::default()
        };
        for _ in 0..500 {
            l.cycle(&up).unwrap();
        }
        let down = HostCommand {
            pwm: [0.0, 0.0, 1.0],
            ..HostCommand::default()
        };
        for _ in 0..500 {
            l.cycle(&down).unwrap();
        }
        for _ in 0..10 {
            l.cycle(&valve(true)).unwrap();
        }
        let t = l.sim().cell.truth.plant(&id).unwrap();
        assert_eq!(t.treatments.spray, 2, "{t:?}");
    }
}

#[cfg(test)]
mod fault_tests {
    use super::*;
    use crate::link::protocol::{fault_bit, switch_bit};

    #[test]
    fn delayed_replies_arrive_late_in_order() {
        let mut cfg = SimConfig::reference();
        cfg.link_faults.delay_ms = 10.0;
        let mut l = SimLink::open(cfg, LinkOptions::default()).unwrap();
        let mut last_echo = None;
        let mut none = 0;
        for _ in 0..200 {
            match l.cycle(&HostCommand::default()).unwrap() {
                Some(s) => {
                    let seq = l.last_command_seq().unwrap();
                    // 10 ms late at 4 ms per cycle: two or three cycles behind.
                    assert!(
                        (2..=3).contains(&seq.wrapping_sub(s.echo_seq)),
                        "{seq} {}",
                        s.echo_seq
                    );
                    if let Some(e) = last_echo {
                        assert!(s.echo_seq > e, "never an older status than before");
                    }
                    last_echo = Some(s.echo_seq);
                }
                None => none += 1,
            }
        }
        assert!(none <= 3, "{none} cycles without any status");
        assert!(l.stats().late_replies > 190);
    }

    #[test]
    fn stuck_sensor_freezes_the_reading_while_the_axis_moves() {
        let mut cfg = SimConfig::reference();
        cfg.faults.stuck_sensor = Some(1);
        cfg.faults.fault_after_s = 0.1;
        let mut l = SimLink::open(cfg, LinkOptions::default()).unwrap();
        let cmd = HostCommand {
            pwm: [0.0, 1.0, 0.0],
            ..HostCommand::default()
        };
        let mut adc = Vec::new();
        for _ in 0..200 {
            if let Some(s) = l.cycle(&cmd).unwrap() {
                if s.timestamp_us > 150_000 {
                    adc.push(s.adc[0]);
                }
            }
        }
        assert!(adc.windows(2).all(|w| w[0] == w[1]), "reading frozen");
        assert!(
            l.sim().cell.true_u()[1] > 37.6 + 3.0,
            "while the axis moved"
        );
    }

    #[test]
    fn estop_stops_everything_and_clears_only_when_released() {
        let mut cfg = SimConfig::reference();
        cfg.faults.estop_at_s = Some(0.2);
        let mut l = SimLink::open(cfg, LinkOptions::default()).unwrap();
        let cmd = HostCommand {
            pwm: [0.5, 0.5, 0.5],
            clear_faults: true,
            ..HostCommand::default()
        };
        let mut last = None;
        for _ in 0..100 {
            last = l.cycle(&cmd).unwrap().or(last);
        }
        let s = last.unwrap();
        assert!(s.switch(switch_bit::ESTOP));
        assert!(s.fault(fault_bit::ESTOP), "clear refused while pressed");
        assert!(s.motors_stopped());
    }
}

#[cfg(test)]
mod determinism_tests {
    use super::*;

    fn trace(seed: u64) -> Vec<BoardStatus> {
        let mut cfg = SimConfig::reference();
        cfg.seed = seed;
        cfg.link_faults.drop_rate = 0.05;
        cfg.link_faults.corrupt_rate = 0.05;
        let mut l = SimLink::open(cfg, LinkOptions::default()).unwrap();
        let cmd = HostCommand {
            pwm: [0.7, -0.4, 0.3],
            ..HostCommand::default()
        };
        (0..300).filter_map(|_| l.cycle(&cmd).unwrap()).collect()
    }

    #[test]
    fn same_seed_same_run_other_seed_other_noise() {
        let a = trace(9);
        assert_eq!(a, trace(9));
        assert_ne!(a, trace(10));
    }
}
