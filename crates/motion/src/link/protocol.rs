//! The messages of the hardware link and their byte layouts.
//!
//! Every frame payload starts with a one-byte frame type and a `u32`
//! sequence number, then a body of a fixed length per type; all integers
//! are little endian. The framing (CRC-32C and COBS) is in
//! [`super::codec`]; `docs/hardware-link.md` is the firmware-facing
//! description of the same layouts.

use super::scale::{PotScale, SensorScale};

/// Protocol version spoken by this host and by `serra sim`.
pub const PROTOCOL_VERSION: u16 = 1;
/// Number of axes (joints 1-3).
pub const AXES: usize = 3;
/// PWM duty full scale on the wire: duty 1.0 is 32767.
pub const PWM_FULL_SCALE: f64 = 32767.0;

/// Frame type bytes.
pub mod frame_type {
    /// Host to board: open a session.
    pub const HELLO: u8 = 0x01;
    /// Host to board: the cyclic command.
    pub const COMMAND: u8 = 0x02;
    /// Board to host: answer to HELLO.
    pub const HELLO_ACK: u8 = 0x81;
    /// Board to host: the cyclic status, one per command applied.
    pub const STATUS: u8 = 0x82;
}

/// Bits of the host's tool outputs and of the board's tool states.
pub mod tool_bit {
    /// Spray valve open.
    pub const SPRAY_VALVE: u8 = 1 << 0;
    /// Laser pointer on.
    pub const LASER: u8 = 1 << 1;
    /// Lamp on.
    pub const LAMP: u8 = 1 << 2;
    /// Conveyor belt running.
    pub const CONVEYOR: u8 = 1 << 3;
    /// (states only) the dispenser stepper is turning.
    pub const DISPENSER_BUSY: u8 = 1 << 4;
}

/// Bits of the board's switch word.
pub mod switch_bit {
    /// Limit switch at the minimum end of axis `i` (0-based): bit `2 i`.
    pub const fn limit_min(axis: usize) -> u16 {
        1 << (2 * axis)
    }
    /// Limit switch at the maximum end of axis `i` (0-based): bit `2 i + 1`.
    pub const fn limit_max(axis: usize) -> u16 {
        1 << (2 * axis + 1)
    }
    /// Joint-1 home switch (active below the home edge).
    pub const HOME1: u16 = 1 << 6;
    /// Pallet-in-place sensor.
    pub const PALLET_IN_PLACE: u16 = 1 << 7;
    /// E-stop input pressed.
    pub const ESTOP: u16 = 1 << 8;
}

/// Bits of the board's fault word.
pub mod fault_bit {
    /// Watchdog: command frames stopped coming (latched).
    pub const WATCHDOG: u16 = 1 << 0;
    /// E-stop input was pressed (latched).
    pub const ESTOP: u16 = 1 << 1;
    /// Overcurrent / stall on axis `i` (0-based): bit `2 + i` (latched).
    pub const fn stall(axis: usize) -> u16 {
        1 << (2 + axis)
    }
    /// A limit switch of axis `i` (0-based) is active and drive into it is
    /// blocked: bit `5 + i` (live, not latched).
    pub const fn limit(axis: usize) -> u16 {
        1 << (5 + axis)
    }
    /// Every latched fault.
    pub const LATCHED: u16 = WATCHDOG | ESTOP | stall(0) | stall(1) | stall(2);
}

/// Bits of the board's capability word (HELLO-ACK).
pub mod capability_bit {
    /// Spray valve output.
    pub const SPRAY: u32 = 1 << 0;
    /// Laser pointer output.
    pub const LASER: u32 = 1 << 1;
    /// Lamp output.
    pub const LAMP: u32 = 1 << 2;
    /// Conveyor output and pallet-in-place sensor.
    pub const CONVEYOR: u32 = 1 << 3;
    /// Dispenser stepper.
    pub const DISPENSER: u32 = 1 << 4;
    /// E-stop input.
    pub const ESTOP: u32 = 1 << 5;
    /// Motor current sensing (stall detection).
    pub const CURRENT_SENSE: u32 = 1 << 6;
    /// This is a simulator.
    pub const SIMULATED: u32 = 1 << 31;
}

/// Host outputs to the tools.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ToolOutputs {
    /// Spray valve open.
    pub spray_valve: bool,
    /// Laser pointer on.
    pub laser: bool,
    /// Lamp on.
    pub lamp: bool,
    /// Conveyor belt running.
    pub conveyor_run: bool,
}

impl ToolOutputs {
    /// The wire byte.
    pub fn to_bits(self) -> u8 {
        (self.spray_valve as u8 * tool_bit::SPRAY_VALVE)
            | (self.laser as u8 * tool_bit::LASER)
            | (self.lamp as u8 * tool_bit::LAMP)
            | (self.conveyor_run as u8 * tool_bit::CONVEYOR)
    }

    /// From the wire byte (unknown bits ignored).
    pub fn from_bits(b: u8) -> Self {
        Self {
            spray_valve: b & tool_bit::SPRAY_VALVE != 0,
            laser: b & tool_bit::LASER != 0,
            lamp: b & tool_bit::LAMP != 0,
            conveyor_run: b & tool_bit::CONVEYOR != 0,
        }
    }
}

/// The board's actual tool states.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ToolStates {
    /// Spray valve open.
    pub spray_valve: bool,
    /// Laser pointer on.
    pub laser: bool,
    /// Lamp on.
    pub lamp: bool,
    /// Conveyor belt running.
    pub conveyor_running: bool,
    /// Dispenser stepper turning (steps done below target).
    pub dispenser_busy: bool,
}

impl ToolStates {
    /// The wire byte.
    pub fn to_bits(self) -> u8 {
        (self.spray_valve as u8 * tool_bit::SPRAY_VALVE)
            | (self.laser as u8 * tool_bit::LASER)
            | (self.lamp as u8 * tool_bit::LAMP)
            | (self.conveyor_running as u8 * tool_bit::CONVEYOR)
            | (self.dispenser_busy as u8 * tool_bit::DISPENSER_BUSY)
    }

    /// From the wire byte.
    pub fn from_bits(b: u8) -> Self {
        Self {
            spray_valve: b & tool_bit::SPRAY_VALVE != 0,
            laser: b & tool_bit::LASER != 0,
            lamp: b & tool_bit::LAMP != 0,
            conveyor_running: b & tool_bit::CONVEYOR != 0,
            dispenser_busy: b & tool_bit::DISPENSER_BUSY != 0,
        }
    }
}

/// The host's cyclic command (without its sequence number, which the link adds).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HostCommand {
    /// PWM duty per axis in [-1, 1] (positive extends the actuator, u grows).
    /// Sent as `i16` (duty * 32767, clamped); NaN is sent as 0.
    pub pwm: [f64; AXES],
    /// Tool outputs.
    pub tools: ToolOutputs,
    /// Cumulative dispenser step target: the board steps until its count of
    /// steps done equals this (never backwards), so a lost or repeated
    /// frame cannot add or lose steps. To dose n steps: target = done + n.
    pub dispenser_target: u32,
    /// Ask the board to clear latched faults (cleared only if their cause is gone).
    pub clear_faults: bool,
}

/// Flag bits of the command.
pub mod command_flag {
    /// Clear latched faults.
    pub const CLEAR_FAULTS: u8 = 1 << 0;
}

impl HostCommand {
    /// All motors stopped, every tool off, dispenser target kept.
    pub fn idle(dispenser_target: u32) -> Self {
        Self {
            dispenser_target,
            ..Self::default()
        }
    }
}

/// Convert a duty in [-1, 1] to its wire value.
pub fn duty_to_raw(d: f64) -> i16 {
    if d.is_nan() {
        return 0;
    }
    (d.clamp(-1.0, 1.0) * PWM_FULL_SCALE).round() as i16
}

/// Convert a wire PWM value to a duty in [-1, 1].
pub fn raw_to_duty(r: i16) -> f64 {
    (f64::from(r) / PWM_FULL_SCALE).clamp(-1.0, 1.0)
}

/// The host's session request.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Hello {
    /// The host's protocol version.
    pub version: u16,
    /// Requested cycle rate (Hz); 0 = the board's default.
    pub cycle_hz: u16,
    /// Requested watchdog (missed cycles before the board stops); 0 = default.
    pub watchdog_frames: u16,
}

/// What the board says about itself in HELLO-ACK.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoardInfo {
    /// The board's protocol version.
    pub version: u16,
    /// Whether the board accepted the session (same major version, rates in range).
    pub accepted: bool,
    /// Number of axes.
    pub axes: u8,
    /// Cycle rate in force (Hz).
    pub cycle_hz: u16,
    /// Watchdog in force: cycles without a valid command before the board
    /// zeroes the PWMs and closes the valve.
    pub watchdog_frames: u16,
    /// Capability bits ([`capability_bit`]).
    pub capabilities: u32,
    /// Dispenser stepper steps per vane-wheel turn.
    pub dispenser_steps_per_turn: u16,
    /// Sensor scaling.
    pub scale: SensorScale,
}

impl BoardInfo {
    /// Cycle period (s).
    pub fn period_s(&self) -> f64 {
        1.0 / f64::from(self.cycle_hz.max(1))
    }

    /// Watchdog time (s): watchdog frames times the period.
    pub fn watchdog_s(&self) -> f64 {
        f64::from(self.watchdog_frames) * self.period_s()
    }
}

/// The board's cyclic status, sampled when it applied the command it echoes.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BoardStatus {
    /// The board's own sequence number (one per status sent).
    pub seq: u32,
    /// Sequence number of the last host command applied.
    pub echo_seq: u32,
    /// Board clock (microseconds since power-up).
    pub timestamp_us: u64,
    /// Joint-1 encoder count.
    pub encoder: i32,
    /// ADC counts of the joint-2 and joint-3 potentiometers.
    pub adc: [u16; 2],
    /// Switch bits ([`switch_bit`]).
    pub switches: u16,
    /// Tool states.
    pub tools: ToolStates,
    /// Dispenser steps done since power-up.
    pub dispenser_done: u32,
    /// Fault bits ([`fault_bit`]).
    pub faults: u16,
    /// PWM duty actually applied per axis (after watchdog, faults, limits).
    pub pwm_applied: [i16; AXES],
    /// Motor current per axis (mA, signed).
    pub current_ma: [i16; AXES],
    /// Board time of the last watchdog trip (us), 0 if never.
    pub watchdog_trip_us: u64,
}

impl BoardStatus {
    /// Whether a switch bit is set.
    pub fn switch(&self, bit: u16) -> bool {
        self.switches & bit != 0
    }

    /// Whether a fault bit is set.
    pub fn fault(&self, bit: u16) -> bool {
        self.faults & bit != 0
    }

    /// Applied PWM duty of an axis in [-1, 1].
    pub fn pwm_duty(&self, axis: usize) -> f64 {
        raw_to_duty(self.pwm_applied[axis])
    }

    /// Whether every PWM output is zero.
    pub fn motors_stopped(&self) -> bool {
        self.pwm_applied.iter().all(|&p| p == 0)
    }

    /// The three positions (u1, u2, u3, revolutions) through a scale.
    pub fn commands(&self, scale: &SensorScale) -> [f64; 3] {
        scale.commands(self.encoder, self.adc)
    }
}

/// One frame of the link.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Frame {
    /// Host: open a session.
    Hello {
        /// Sequence number.
        seq: u32,
        /// The request.
        hello: Hello,
    },
    /// Board: session answer.
    HelloAck {
        /// Sequence number.
        seq: u32,
        /// The board's description.
        info: BoardInfo,
    },
    /// Host: cyclic command.
    Command {
        /// Sequence number (strictly increasing within a session).
        seq: u32,
        /// The command.
        cmd: HostCommand,
    },
    /// Board: cyclic status.
    Status(BoardStatus),
}

/// Why a payload is not a valid frame (after the CRC passed).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PayloadError {
    /// Unknown frame type byte.
    #[error("unknown frame type 0x{0:02x}")]
    UnknownType(u8),
    /// Body of the wrong length for its type.
    #[error("frame type 0x{kind:02x}: body of {got} bytes, expected {expected}")]
    Length {
        /// Frame type.
        kind: u8,
        /// Bytes present.
        got: usize,
        /// Bytes expected.
        expected: usize,
    },
    /// A field holds an impossible value.
    #[error("frame type 0x{kind:02x}: field {field}: {reason}")]
    Field {
        /// Frame type.
        kind: u8,
        /// Field name.
        field: &'static str,
        /// What is wrong.
        reason: String,
    },
}

/// Body lengths (after type and seq).
pub mod body_len {
    /// HELLO: version u16, cycle_hz u16, watchdog_frames u16.
    pub const HELLO: usize = 6;
    /// COMMAND: pwm 3 x i16, outputs u8, flags u8, dispenser_target u32.
    pub const COMMAND: usize = 12;
    /// HELLO-ACK: see `encode_payload`.
    pub const HELLO_ACK: usize = 56;
    /// STATUS: see `encode_payload`.
    pub const STATUS: usize = 52;
}

/// Header length: type u8 + seq u32.
pub const HEADER_LEN: usize = 5;

impl Frame {
    /// The frame's sequence number.
    pub fn seq(&self) -> u32 {
        match self {
            Frame::Hello { seq, .. } | Frame::HelloAck { seq, .. } | Frame::Command { seq, .. } => {
                *seq
            }
            Frame::Status(s) => s.seq,
        }
    }

    /// The frame type byte.
    pub fn kind(&self) -> u8 {
        match self {
            Frame::Hello { .. } => frame_type::HELLO,
            Frame::HelloAck { .. } => frame_type::HELLO_ACK,
            Frame::Command { .. } => frame_type::COMMAND,
            Frame::Status(_) => frame_type::STATUS,
        }
    }

    /// The payload bytes (type, seq, body), before CRC and COBS.
    pub fn encode_payload(&self) -> Vec<u8> {
        let mut w = Vec::with_capacity(HEADER_LEN + body_len::STATUS);
        w.push(self.kind());
        w.extend_from_slice(&self.seq().to_le_bytes());
        match self {
            Frame::Hello { hello, .. } => {
                w.extend_from_slice(&hello.version.to_le_bytes());
                w.extend_from_slice(&hello.cycle_hz.to_le_bytes());
                w.extend_from_slice(&hello.watchdog_frames.to_le_bytes());
            }
            Frame::HelloAck { info, .. } => {
                w.extend_from_slice(&info.version.to_le_bytes()); // 2
                w.push(info.accepted as u8); // 3
                w.push(info.axes); // 4
                w.extend_from_slice(&info.cycle_hz.to_le_bytes()); // 6
                w.extend_from_slice(&info.watchdog_frames.to_le_bytes()); // 8
                w.extend_from_slice(&info.capabilities.to_le_bytes()); // 12
                w.extend_from_slice(&info.dispenser_steps_per_turn.to_le_bytes()); // 14
                let s = &info.scale;
                w.extend_from_slice(&(s.encoder_counts_per_rev as f32).to_le_bytes()); // 18
                w.push(s.adc_bits); // 19
                w.push(0); // 20 reserved
                for p in &s.pot {
                    w.extend_from_slice(&p.u_at_zero.to_le_bytes()); // +8
                    w.extend_from_slice(&p.revs_per_count.to_le_bytes()); // +8
                } // 52
                w.extend_from_slice(&(s.home_u1 as f32).to_le_bytes()); // 56
            }
            Frame::Command { cmd, .. } => {
                for d in cmd.pwm {
                    w.extend_from_slice(&duty_to_raw(d).to_le_bytes());
                }
                w.push(cmd.tools.to_bits());
                w.push(if cmd.clear_faults {
                    command_flag::CLEAR_FAULTS
                } else {
                    0
                });
                w.extend_from_slice(&cmd.dispenser_target.to_le_bytes());
            }
            Frame::Status(s) => {
                w.extend_from_slice(&s.echo_seq.to_le_bytes()); // 4
                w.extend_from_slice(&s.timestamp_us.to_le_bytes()); // 12
                w.extend_from_slice(&s.encoder.to_le_bytes()); // 16
                for a in s.adc {
                    w.extend_from_slice(&a.to_le_bytes()); // 20
                }
                w.extend_from_slice(&s.switches.to_le_bytes()); // 22
                w.push(s.tools.to_bits()); // 23
                w.push(0); // 24 reserved
                w.extend_from_slice(&s.dispenser_done.to_le_bytes()); // 28
                w.extend_from_slice(&s.faults.to_le_bytes()); // 30
                for p in s.pwm_applied {
                    w.extend_from_slice(&p.to_le_bytes()); // 36
                }
                for c in s.current_ma {
                    w.extend_from_slice(&c.to_le_bytes()); // 42
                }
                w.extend_from_slice(&[0, 0]); // 44 reserved
                w.extend_from_slice(&s.watchdog_trip_us.to_le_bytes()); // 52
            }
        }
        w
    }

    /// Parse a payload (type, seq, body) whose CRC has been checked.
    pub fn decode_payload(p: &[u8]) -> Result<Frame, PayloadError> {
        let Some(&kind) = p.first() else {
            return Err(PayloadError::Length {
                kind: 0,
                got: 0,
                expected: HEADER_LEN,
            });
        };
        let expected = match kind {
            frame_type::HELLO => body_len::HELLO,
            frame_type::COMMAND => body_len::COMMAND,
            frame_type::HELLO_ACK => body_len::HELLO_ACK,
            frame_type::STATUS => body_len::STATUS,
            other => return Err(PayloadError::UnknownType(other)),
        };
        if p.len() != HEADER_LEN + expected {
            return Err(PayloadError::Length {
                kind,
                got: p.len().saturating_sub(HEADER_LEN),
                expected,
            });
        }
        let mut r = Reader { b: p, at: 1 };
        let seq = r.u32();
        let frame = match kind {
            frame_type::HELLO => Frame::Hello {
                seq,
                hello: Hello {
                    version: r.u16(),
                    cycle_hz: r.u16(),
                    watchdog_frames: r.u16(),
                },
            },
            frame_type::COMMAND => {
                let mut pwm = [0.0; AXES];
                for d in pwm.iter_mut() {
                    let raw = r.i16();
                    if raw == i16::MIN {
                        return Err(PayloadError::Field {
                            kind,
                            field: "pwm",
                            reason: "-32768 is outside the duty scale +-32767".into(),
                        });
                    }
                    *d = raw_to_duty(raw);
                }
                let tools = ToolOutputs::from_bits(r.u8());
                let flags = r.u8();
                Frame::Command {
                    seq,
                    cmd: HostCommand {
                        pwm,
                        tools,
                        dispenser_target: r.u32(),
                        clear_faults: flags & command_flag::CLEAR_FAULTS != 0,
                    },
                }
            }
            frame_type::HELLO_ACK => {
                let version = r.u16();
                let accepted = r.u8() != 0;
                let axes = r.u8();
                let cycle_hz = r.u16();
                let watchdog_frames = r.u16();
                let capabilities = r.u32();
                let dispenser_steps_per_turn = r.u16();
                let encoder_counts_per_rev = f64::from(r.f32());
                let adc_bits = r.u8();
                let _reserved = r.u8();
                let mut pot = [PotScale {
                    u_at_zero: 0.0,
                    revs_per_count: 1.0,
                }; 2];
                for q in pot.iter_mut() {
                    q.u_at_zero = r.f64();
                    q.revs_per_count = r.f64();
                }
                let home_u1 = f64::from(r.f32());
                let scale = SensorScale {
                    encoder_counts_per_rev,
                    adc_bits,
                    pot,
                    home_u1,
                };
                scale.validate().map_err(|reason| PayloadError::Field {
                    kind,
                    field: "scale",
                    reason,
                })?;
                Frame::HelloAck {
                    seq,
                    info: BoardInfo {
                        version,
                        accepted,
                        axes,
                        cycle_hz,
                        watchdog_frames,
                        capabilities,
                        dispenser_steps_per_turn,
                        scale,
                    },
                }
            }
            _ => {
                let echo_seq = r.u32();
                let timestamp_us = r.u64();
                let encoder = r.i32();
                let adc = [r.u16(), r.u16()];
                let switches = r.u16();
                let tools = ToolStates::from_bits(r.u8());
                let _reserved = r.u8();
                let dispenser_done = r.u32();
                let faults = r.u16();
                let pwm_applied = [r.i16(), r.i16(), r.i16()];
                let current_ma = [r.i16(), r.i16(), r.i16()];
                let _reserved2 = r.u16();
                let watchdog_trip_us = r.u64();
                Frame::Status(BoardStatus {
                    seq,
                    echo_seq,
                    timestamp_us,
                    encoder,
                    adc,
                    switches,
                    tools,
                    dispenser_done,
                    faults,
                    pwm_applied,
                    current_ma,
                    watchdog_trip_us,
                })
            }
        };
        Ok(frame)
    }
}

/// A little-endian reader over a slice whose length was checked.
struct Reader<'a> {
    b: &'a [u8],
    at: usize,
}

impl Reader<'_> {
    fn take<const N: usize>(&mut self) -> [u8; N] {
        let mut out = [0u8; N];
        if let Some(s) = self.b.get(self.at..self.at + N) {
            out.copy_from_slice(s);
        }
        self.at += N;
        out
    }
    fn u8(&mut self) -> u8 {
        self.take::<1>()[0]
    }
    fn u16(&mut self) -> u16 {
        u16::from_le_bytes(self.take())
    }
    fn i16(&mut self) -> i16 {
        i16::from_le_bytes(self.take())
    }
    fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.take())
    }
    fn i32(&mut self) -> i32 {
        i32::from_le_bytes(self.take())
    }
    fn u64(&mut self) -> u64 {
        u64::from_le_bytes(self.take())
    }
    fn f32(&mut self) -> f32 {
        f32::from_le_bytes(self.take())
    }
    fn f64(&mut self) -> f64 {
        f64::from_le_bytes(self.take())
    }
}
