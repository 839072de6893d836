//! The host side of a session over any byte transport: handshake,
//! sequence numbers, the cyclic exchange and the health statistics.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use tracing::{debug, warn};

use super::codec::{encode_frame, FrameDecoder};
use super::protocol::{BoardInfo, BoardStatus, Frame, Hello, HostCommand, PROTOCOL_VERSION};
use super::stats::LinkStats;
use super::{HardwareLink, LinkError, LinkOptions};

/// A byte transport under a session (TCP, serial, the in-process sim).
pub trait Transport: Send {
    /// Write all bytes.
    fn send(&mut self, bytes: &[u8]) -> Result<(), String>;
    /// Read what is available, waiting at most `timeout`; `Ok(0)` when
    /// nothing came. An `Err` means the connection is gone.
    fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> Result<usize, String>;
    /// Close and open again.
    fn reopen(&mut self) -> Result<(), String>;
    /// The URI, for messages.
    fn describe(&self) -> String;
    /// The transport's clock (microseconds). Wall clock by default; the
    /// simulator returns its own time, so timeouts are in simulated time.
    fn now_us(&self) -> Option<u64> {
        None
    }
    /// Called at the end of each cycle with the time the next cycle starts
    /// (on the transport's clock); the simulator steps its physics up to it.
    fn end_cycle(&mut self, _next_cycle_us: u64) {}
}

/// How many send times are kept to match replies for latency.
const SENT_RING: usize = 64;

/// A session with a board over a transport.
pub struct Session<T: Transport> {
    transport: T,
    opts: LinkOptions,
    info: BoardInfo,
    decoder: FrameDecoder,
    next_seq: u32,
    last_board_seq: Option<u32>,
    last_valid_us: u64,
    sent: VecDeque<(u32, u64)>,
    stats: LinkStats,
    epoch: Instant,
    broken: Option<String>,
    newest_echo: Option<u32>,
}

impl<T: Transport> Session<T> {
    /// Open a session: handshake over `transport`.
    pub fn open(transport: T, opts: LinkOptions) -> Result<Self, LinkError> {
        opts.validate()?;
        let mut s = Self {
            transport,
            opts,
            info: BoardInfo {
                version: 0,
                accepted: false,
                axes: 0,
                cycle_hz: opts.cycle_hz,
                watchdog_frames: opts.watchdog_frames,
                capabilities: 0,
                dispenser_steps_per_turn: 0,
                scale: Default::default(),
            },
            decoder: FrameDecoder::new(),
            next_seq: 0,
            last_board_seq: None,
            last_valid_us: 0,
            sent: VecDeque::with_capacity(SENT_RING),
            stats: LinkStats::default(),
            epoch: Instant::now(),
            broken: None,
            newest_echo: None,
        };
        s.handshake()?;
        Ok(s)
    }

    /// The transport (for the simulator's inspection in tests).
    pub fn transport(&self) -> &T {
        &self.transport
    }

    /// The transport, mutably.
    pub fn transport_mut(&mut self) -> &mut T {
        &mut self.transport
    }

    fn now_us(&self) -> u64 {
        self.transport
            .now_us()
            .unwrap_or_else(|| self.epoch.elapsed().as_micros() as u64)
    }

    fn send_frame(&mut self, f: &Frame) -> Result<(), String> {
        self.transport.send(&encode_frame(f))?;
        self.stats.frames_sent += 1;
        Ok(())
    }

    /// Read for up to `timeout` (transport clock), decoding frames into `out`.
    /// Stops early when `done` says so.
    fn read_for(
        &mut self,
        timeout_us: u64,
        out: &mut Vec<Frame>,
        mut done: impl FnMut(&Frame) -> bool,
    ) -> Result<(), String> {
        let start = self.now_us();
        let mut buf = [0u8; 512];
        loop {
            let now = self.now_us();
            let left = (start + timeout_us).saturating_sub(now);
            let n = self
                .transport
                .recv(&mut buf, Duration::from_micros(left.max(1)))?;
            let mut finished = false;
            let (mut crc, mut dec) = (0, 0);
            let mut got = Vec::new();
            self.decoder.feed(&buf[..n], |r| match r {
                Ok(f) => got.push(f),
                Err(e) if e.is_crc() => crc += 1,
                Err(e) => {
                    debug!("bad frame from board: {e}");
                    dec += 1
                }
            });
            self.stats.crc_errors += crc;
            self.stats.decode_errors += dec;
            for f in got {
                self.stats.frames_received += 1;
                self.last_valid_us = self.now_us();
                finished |= done(&f);
                out.push(f);
            }
            if finished || self.now_us() >= start + timeout_us {
                return Ok(());
            }
            if n == 0 && self.transport.now_us().is_some() && self.now_us() == now {
                // A simulated transport that did not advance: nothing more will come.
                return Ok(());
            }
        }
    }

    fn handshake(&mut self) -> Result<(), LinkError> {
        let target = self.transport.describe();
        let hs_err = |reason: String| LinkError::Handshake {
            target: target.clone(),
            reason,
        };
        self.decoder.reset();
        self.next_seq = 0;
        self.last_board_seq = None;
        self.sent.clear();
        self.newest_echo = None;
        let hello = Hello {
            version: PROTOCOL_VERSION,
            cycle_hz: self.opts.cycle_hz,
            watchdog_frames: self.opts.watchdog_frames,
        };
        let timeout = self.opts.handshake_timeout.as_micros() as u64;
        for attempt in 0..3 {
            let seq = self.next_seq;
            self.next_seq = self.next_seq.wrapping_add(1);
            self.send_frame(&Frame::Hello { seq, hello })
                .map_err(&hs_err)?;
            let mut frames = Vec::new();
            self.read_for(timeout, &mut frames, |f| {
                matches!(f, Frame::HelloAck { .. })
            })
            .map_err(&hs_err)?;
            if let Some(info) = frames.iter().find_map(|f| match f {
                Frame::HelloAck { info, .. } => Some(*info),
                _ => None,
            }) {
                if info.version != PROTOCOL_VERSION {
                    return Err(hs_err(format!(
                        "board speaks protocol version {}, this host {}",
                        info.version, PROTOCOL_VERSION
                    )));
                }
                if !info.accepted {
                    return Err(hs_err(format!(
                        "board refused the session (asked {} Hz, watchdog {} cycles)",
                        hello.cycle_hz, hello.watchdog_frames
                    )));
                }
                if usize::from(info.axes) != super::AXES {
                    return Err(hs_err(format!("board has {} axes, expected 3", info.axes)));
                }
                self.info = info;
                self.stats.sessions += 1;
                self.last_valid_us = self.now_us();
                self.broken = None;
                return Ok(());
            }
            warn!("no HELLO-ACK from {target} (attempt {})", attempt + 1);
        }
        Err(hs_err(format!(
            "no HELLO-ACK after 3 attempts of {} ms",
            self.opts.handshake_timeout.as_millis()
        )))
    }

    fn lost(&mut self, reason: String) -> LinkError {
        self.broken = Some(reason.clone());
        LinkError::Lost {
            target: self.transport.describe(),
            reason,
        }
    }
}

impl<T: Transport> HardwareLink for Session<T> {
    fn board(&self) -> &BoardInfo {
        &self.info
    }

    fn cycle(&mut self, cmd: &HostCommand) -> Result<Option<BoardStatus>, LinkError> {
        if let Some(reason) = &self.broken {
            let reason = format!("{reason} (call reconnect)");
            return Err(self.lost(reason));
        }
        let t0 = self.now_us();
        let seq = self.next_seq;
        self.next_seq = self.next_seq.wrapping_add(1);
        if let Err(e) = self.send_frame(&Frame::Command { seq, cmd: *cmd }) {
            return Err(self.lost(format!("send failed: {e}")));
        }
        if self.sent.len() == SENT_RING {
            self.sent.pop_front();
        }
        self.sent.push_back((seq, t0));
        let mut frames = Vec::new();
        let timeout = self.opts.reply_timeout.as_micros() as u64;
        if let Err(e) = self.read_for(
            timeout,
            &mut frames,
            |f| matches!(f, Frame::Status(s) if s.echo_seq == seq),
        ) {
            return Err(self.lost(e));
        }
        let mut newest: Option<BoardStatus> = None;
        for f in frames {
            if let Frame::Status(s) = f {
                self.stats.record_board_seq(self.last_board_seq, s.seq);
                self.last_board_seq = Some(s.seq);
                if let Some(&(_, sent_us)) = self.sent.iter().find(|(q, _)| *q == s.echo_seq) {
                    if s.echo_seq == seq {
                        self.stats
                            .record_latency(self.now_us().saturating_sub(sent_us) as f64);
                    }
                }
                // Only statuses newer than any already returned count.
                let fresh = self
                    .newest_echo
                    .is_none_or(|e| s.echo_seq.wrapping_sub(e) < u32::MAX / 2);
                if fresh {
                    newest = Some(s);
                }
            }
        }
        let period_us = self.opts.period().as_micros() as u64;
        self.transport.end_cycle(t0 + period_us);
        match newest {
            Some(s) => {
                self.newest_echo = Some(s.echo_seq);
                if s.echo_seq != seq {
                    self.stats.timeouts += 1;
                    self.stats.late_replies += 1;
                }
                Ok(Some(s))
            }
            None => {
                self.stats.timeouts += 1;
                self.stats.missed_cycles += 1;
                let silent_us = self.now_us().saturating_sub(self.last_valid_us);
                if silent_us >= self.opts.lost_after.as_micros() as u64 {
                    return Err(self.lost(format!(
                        "no valid frame from the board for {} ms",
                        silent_us / 1000
                    )));
                }
                Ok(None)
            }
        }
    }

    fn reconnect(&mut self) -> Result<(), LinkError> {
        self.transport.reopen().map_err(|reason| LinkError::Open {
            target: self.transport.describe(),
            reason,
        })?;
        self.handshake()
    }

    fn stats(&self) -> LinkStats {
        self.stats
    }

    fn note_missed_cycle(&mut self) {
        self.stats.missed_cycles += 1;
    }

    fn describe(&self) -> String {
        self.transport.describe()
    }

    fn simulated_time(&self) -> bool {
        self.transport.now_us().is_some()
    }

    fn last_command_seq(&self) -> Option<u32> {
        self.sent.back().map(|(s, _)| *s)
    }
}
