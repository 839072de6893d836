//! The simulated board on TCP in real time (`serra sim`).
//!
//! One thread runs everything at the physics rate (1 kHz by default),
//! locked to the wall clock: accept a host (a new connection replaces the
//! old one), read its bytes, split them into frames, pass each through the
//! fault injector to the board, send the board's replies (after the
//! injected delay, through the injector again), step the physics, sleep to
//! the next tick. The truth file is written by its own thread.

use std::collections::VecDeque;
use std::io::{ErrorKind, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use tracing::{info, warn};

use super::board::SimBoard;
use super::faults::{FaultInjector, InjectorStats, LinkFaults};
use crate::link::codec::DELIMITER;

/// Largest backlog of physics steps run at once after a stall of the host
/// machine; beyond it simulated time skips ahead (logged).
const MAX_CATCH_UP_STEPS: u64 = 100;

/// What the server did, for the final log line and tests.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ServerStats {
    /// Connections accepted.
    pub connections: u64,
    /// Connections closed by `--disconnect-after`.
    pub injected_disconnects: u64,
    /// Host-to-board injector counts.
    pub up: InjectorStats,
    /// Board-to-host injector counts.
    pub down: InjectorStats,
    /// Times simulated time had to skip ahead.
    pub overruns: u64,
}

struct Conn {
    stream: TcpStream,
    peer: SocketAddr,
    opened: Instant,
    rx: Vec<u8>,
    tx: VecDeque<u8>,
    pending: VecDeque<(u64, Vec<u8>)>,
}

/// The real-time server around a board.
pub struct SimServer {
    board: SimBoard,
    listener: TcpListener,
    up: FaultInjector,
    down: FaultInjector,
    faults: LinkFaults,
    conn: Option<Conn>,
    /// What happened so far.
    pub stats: ServerStats,
}

impl SimServer {
    /// A server for `board` on a bound listener.
    pub fn new(
        board: SimBoard,
        listener: TcpListener,
        faults: LinkFaults,
        seed: u64,
    ) -> Result<Self, String> {
        faults.validate()?;
        listener
            .set_nonblocking(true)
            .map_err(|e| format!("listener: {e}"))?;
        Ok(Self {
            board,
            listener,
            up: FaultInjector::new(faults, seed.wrapping_add(11)),
            down: FaultInjector::new(faults, seed.wrapping_add(12)),
            faults,
            conn: None,
            stats: ServerStats::default(),
        })
    }

    /// The address listened on.
    pub fn local_addr(&self) -> Option<SocketAddr> {
        self.listener.local_addr().ok()
    }

    /// The board.
    pub fn board(&self) -> &SimBoard {
        &self.board
    }

    /// Run until `stop` is set (for ever from the CLI).
    pub fn run(&mut self, stop: &AtomicBool) {
        let dt = self.board.cell.config().dt();
        let tick = Duration::from_secs_f64(dt);
        let start = Instant::now();
        let mut steps_done: u64 = 0;
        let mut last_log = Instant::now();
        while !stop.load(Ordering::Relaxed) {
            self.accept();
            self.pump_input();
            let due = (start.elapsed().as_secs_f64() / dt).floor() as u64;
            let mut behind = due.saturating_sub(steps_done);
            if behind > MAX_CATCH_UP_STEPS {
                self.stats.overruns += 1;
                warn!("simulation fell {behind} steps behind real time; skipping ahead");
                steps_done = due - MAX_CATCH_UP_STEPS;
                behind = MAX_CATCH_UP_STEPS;
            }
            for _ in 0..behind {
                self.board.step();
                steps_done += 1;
            }
            self.pump_output();
            if last_log.elapsed() > Duration::from_secs(5) {
                last_log = Instant::now();
                let c = self.board.counters;
                info!(
                    "t = {:.1} s, commands {}, bad frames {}, watchdog trips {}, faults 0x{:04x}",
                    self.board.cell.time_s,
                    c.commands_applied,
                    c.frames_bad,
                    c.watchdog_trips,
                    self.board.latched_faults()
                );
            }
            // Poll the socket at four times the physics rate, so a reply
            // leaves within a quarter of a step of its command.
            let next_step = start + tick.mul_f64((steps_done + 1) as f64);
            let now = Instant::now();
            if next_step > now {
                std::thread::sleep((next_step - now).min(tick / 4));
            }
        }
        self.stats.up = self.up.stats;
        self.stats.down = self.down.stats;
        if let Err(e) = self.board.flush_truth() {
            warn!("truth file: {e}");
        }
    }

    fn accept(&mut self) {
        match self.listener.accept() {
            Ok((stream, peer)) => {
                if stream.set_nodelay(true).is_err() || stream.set_nonblocking(true).is_err() {
                    warn!("cannot configure the connection from {peer}; dropped");
                    return;
                }
                if let Some(old) = self.conn.take() {
                    info!("new host {peer} replaces {}", old.peer);
                    let _ = old.stream.shutdown(std::net::Shutdown::Both);
                }
                info!("host connected from {peer}");
                self.stats.connections += 1;
                self.board.reset_decoder();
                self.conn = Some(Conn {
                    stream,
                    peer,
                    opened: Instant::now(),
                    rx: Vec::new(),
                    tx: VecDeque::new(),
                    pending: VecDeque::new(),
                });
            }
            Err(e) if e.kind() == ErrorKind::WouldBlock => {}
            Err(e) => warn!("accept: {e}"),
        }
    }

    fn close(&mut self, why: &str) {
        if let Some(c) = self.conn.take() {
            info!("host {} disconnected: {why}", c.peer);
            let _ = c.stream.shutdown(std::net::Shutdown::Both);
        }
        self.board.reset_decoder();
    }

    fn pump_input(&mut self) {
        let Some(c) = self.conn.as_mut() else { return };
        if let Some(s) = self.faults.disconnect_after_s {
            if c.opened.elapsed().as_secs_f64() >= s {
                self.stats.injected_disconnects += 1;
                self.close(&format!("--disconnect-after {s} s"));
                return;
            }
        }
        let mut buf = [0u8; 2048];
        let mut frames = Vec::new();
        let mut gone = None;
        loop {
            match c.stream.read(&mut buf) {
                Ok(0) => {
                    gone = Some("closed by the host".to_string());
                    break;
                }
                Ok(n) => {
                    for &b in &buf[..n] {
                        c.rx.push(b);
                        if b == DELIMITER {
                            frames.push(std::mem::take(&mut c.rx));
                        } else if c.rx.len() > 4096 {
                            // Garbage without delimiters: keep the tail only.
                            c.rx.drain(..2048);
                        }
                    }
                }
                Err(e) if e.kind() == ErrorKind::WouldBlock => break,
                Err(e) if e.kind() == ErrorKind::Interrupted => continue,
                Err(e) => {
                    gone = Some(format!("read: {e}"));
                    break;
                }
            }
        }
        let delay_us = (self.faults.delay_ms * 1000.0).round() as u64;
        for f in frames {
            let Some(f) = self.up.apply(f) else { continue };
            let mut replies = Vec::new();
            self.board.receive_bytes(&f, &mut replies);
            let at = self.board.now_us() + delay_us;
            for r in replies {
                if let Some(r) = self.down.apply(r) {
                    c.pending.push_back((at, r));
                }
            }
        }
        if let Some(why) = gone {
            self.close(&why);
        }
    }

    fn pump_output(&mut self) {
        let now = self.board.now_us();
        let Some(c) = self.conn.as_mut() else { return };
        while c.pending.front().is_some_and(|(at, _)| *at <= now) {
            if let Some((_, r)) = c.pending.pop_front() {
                c.tx.extend(r);
            }
        }
        let mut err = None;
        while !c.tx.is_empty() {
            let (a, _) = c.tx.as_slices();
            match c.stream.write(a) {
                Ok(0) => {
                    err = Some("write returned 0".to_string());
                    break;
                }
                Ok(n) => {
                    c.tx.drain(..n);
                }
                Err(e) if e.kind() == ErrorKind::WouldBlock => break,
                Err(e) if e.kind() == ErrorKind::Interrupted => continue,
                Err(e) => {
                    err = Some(format!("write: {e}"));
                    break;
                }
            }
        }
        if c.tx.len() > 1 << 20 {
            err = Some("host does not read its replies".into());
        }
        if let Some(why) = err {
            self.close(&why);
        }
    }
}

/// Run a server on a thread until the returned flag is set (for tests of
/// the library; the CLI runs [`SimServer::run`] on its main thread).
pub fn spawn(mut server: SimServer) -> (Arc<AtomicBool>, std::thread::JoinHandle<SimServer>) {
    let stop = Arc::new(AtomicBool::new(false));
    let s2 = Arc::clone(&stop);
    let h = std::thread::spawn(move || {
        server.run(&s2);
        server
    });
    (stop, h)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::{connect, HostCommand};
    use crate::sim::SimConfig;

    #[test]
    fn tcp_session_with_the_real_time_server() {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let addr = listener.local_addr().unwrap();
        let board = SimBoard::new(SimConfig::reference()).unwrap();
        let server = SimServer::new(board, listener, LinkFaults::default(), 1).unwrap();
        let (stop, h) = spawn(server);
        let mut l = connect(&format!("tcp://{addr}")).unwrap();
        assert_eq!(l.board().cycle_hz, 250);
        let cmd = HostCommand {
            pwm: [0.0, 1.0, 0.0],
            ..HostCommand::default()
        };
        let mut first = None;
        let mut last = None;
        for _ in 0..50 {
            if let Some(s) = l.cycle(&cmd).unwrap() {
                first.get_or_insert(s);
                last = Some(s);
            }
            std::thread::sleep(Duration::from_millis(3));
        }
        let (first, last) = (first.unwrap(), last.unwrap());
        assert!(last.adc[0] > first.adc[0], "joint 2 moved");
        assert!(last.timestamp_us > first.timestamp_us);
        stop.store(true, Ordering::Relaxed);
        let server = h.join().unwrap();
        assert_eq!(server.stats.connections, 1);
        assert!(server.board().counters.commands_applied >= 40);
    }
}
