//! The hardware link to the I/O board: one protocol, three transports.
//!
//! - [`protocol`]: the frames (HELLO, HELLO-ACK, COMMAND, STATUS) and
//!   their little-endian byte layouts;
//! - [`codec`]: CRC-32C and COBS framing, and a streaming decoder;
//! - [`scale`]: raw sensor counts to screw revolutions ([`SensorScale`]);
//! - [`session`]: the host side of a session over any byte transport
//!   (handshake, sequence numbers, cyclic exchange, health statistics);
//! - transports: [`tcp`] (`tcp://HOST:PORT`), [`serial`]
//!   (`serial:///dev/ttyUSB0?baud=N`) and [`sim`] (the simulated board in
//!   this process, `sim`);
//! - [`connect`]: open a link from its URI.
//!
//! `docs/hardware-link.md` describes the protocol for firmware writers.

pub mod codec;
pub mod protocol;
pub mod scale;
pub mod serial;
pub mod session;
pub mod sim;
pub mod stats;
pub mod tcp;
pub mod uri;

use std::time::Duration;

pub use protocol::{
    BoardInfo, BoardStatus, Frame, Hello, HostCommand, ToolOutputs, ToolStates, AXES,
    PROTOCOL_VERSION,
};
pub use scale::{PotScale, SensorScale};
pub use session::Session;
pub use sim::SimLink;
pub use stats::LinkStats;
pub use uri::LinkUri;

/// Default cycle rate of the exchange (Hz).
pub const DEFAULT_CYCLE_HZ: u16 = 250;
/// Default board watchdog (cycles): 10 cycles at 250 Hz = 40 ms (<= 50 ms).
pub const DEFAULT_WATCHDOG_FRAMES: u16 = 10;

/// Why the link failed. Each variant says what happened and where.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    /// The link URI cannot be used.
    #[error("bad link URI {uri:?}: {reason} (expected tcp://HOST:PORT, serial:///dev/ttyUSB0?baud=N or sim)")]
    BadUri {
        /// The URI as given.
        uri: String,
        /// What is wrong with it.
        reason: String,
    },
    /// The transport could not be opened.
    #[error("cannot open {target}: {reason}")]
    Open {
        /// What we tried to open.
        target: String,
        /// The cause.
        reason: String,
    },
    /// The handshake failed (no answer, or the board refused).
    #[error("handshake with {target} failed: {reason}")]
    Handshake {
        /// The board.
        target: String,
        /// The cause.
        reason: String,
    },
    /// The link was lost during the cyclic exchange; `reconnect` may recover it.
    #[error("link to {target} lost: {reason}")]
    Lost {
        /// The board.
        target: String,
        /// The cause (connection closed, I/O error, no valid frame for N ms).
        reason: String,
    },
    /// A configuration value is out of range.
    #[error("link option {field}: {reason}")]
    Config {
        /// The option.
        field: &'static str,
        /// What is wrong.
        reason: String,
    },
}

/// Options of the host side of a session.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkOptions {
    /// Requested cycle rate (Hz).
    pub cycle_hz: u16,
    /// Requested board watchdog (cycles without a command before the board stops).
    pub watchdog_frames: u16,
    /// How long one cycle waits for the status answering its command
    /// (default 80 % of the period).
    pub reply_timeout: Duration,
    /// How long without any valid frame before the link counts as lost.
    pub lost_after: Duration,
    /// How long the handshake waits for HELLO-ACK (per attempt; 3 attempts).
    pub handshake_timeout: Duration,
}

impl Default for LinkOptions {
    fn default() -> Self {
        Self::with_rate(DEFAULT_CYCLE_HZ)
    }
}

impl LinkOptions {
    /// Options for a cycle rate, the other values derived from it.
    pub fn with_rate(cycle_hz: u16) -> Self {
        let period = 1.0 / f64::from(cycle_hz.max(1));
        Self {
            cycle_hz,
            watchdog_frames: DEFAULT_WATCHDOG_FRAMES,
            reply_timeout: Duration::from_secs_f64(period * 0.8),
            lost_after: Duration::from_millis(500),
            handshake_timeout: Duration::from_millis(300),
        }
    }

    /// Check the options: rate 10..=2000 Hz, watchdog 1..=1000 cycles, timeouts > 0.
    pub fn validate(&self) -> Result<(), LinkError> {
        if !(10..=2000).contains(&self.cycle_hz) {
            return Err(LinkError::Config {
                field: "cycle_hz",
                reason: format!("{} Hz is outside 10..=2000 Hz", self.cycle_hz),
            });
        }
        if !(1..=1000).contains(&self.watchdog_frames) {
            return Err(LinkError::Config {
                field: "watchdog_frames",
                reason: format!("{} is outside 1..=1000", self.watchdog_frames),
            });
        }
        if self.reply_timeout.is_zero() || self.lost_after.is_zero() {
            return Err(LinkError::Config {
                field: "reply_timeout/lost_after",
                reason: "must be > 0".into(),
            });
        }
        Ok(())
    }

    /// The cycle period.
    pub fn period(&self) -> Duration {
        Duration::from_secs_f64(1.0 / f64::from(self.cycle_hz.max(1)))
    }
}

/// A hardware link: blocking, used from the controller's fixed-rate thread.
///
/// One call to [`HardwareLink::cycle`] per control period: it sends the
/// command (with the next sequence number) and waits up to the reply
/// timeout for the status that answers it.
pub trait HardwareLink: Send {
    /// What the board said about itself in the handshake (rate, watchdog, scale).
    fn board(&self) -> &BoardInfo;

    /// One cyclic exchange. `Ok(Some(status))`: the newest valid status
    /// received this cycle (its `echo_seq` says which command it answers;
    /// normally this one). `Ok(None)`: nothing valid arrived this cycle
    /// (dropped or corrupted frames; the caller holds its estimate).
    /// `Err(LinkError::Lost)`: the connection closed, failed, or stayed
    /// silent for `lost_after`; call [`HardwareLink::reconnect`].
    fn cycle(&mut self, cmd: &HostCommand) -> Result<Option<BoardStatus>, LinkError>;

    /// Reopen the transport and handshake again (sequence numbers restart;
    /// latched board faults stay latched until cleared).
    fn reconnect(&mut self) -> Result<(), LinkError>;

    /// Link health since the link was opened.
    fn stats(&self) -> LinkStats;

    /// Report a cycle the caller could not run on time (counted in `missed_cycles`).
    fn note_missed_cycle(&mut self);

    /// The link's URI, for messages.
    fn describe(&self) -> String;

    /// Whether time on this link is simulated (the in-process sim: each
    /// `cycle` advances the board by one period, so the caller need not
    /// sleep to hold the rate).
    fn simulated_time(&self) -> bool {
        false
    }

    /// Sequence number of the last COMMAND sent (match it with a status's
    /// `echo_seq`); `None` before the first.
    fn last_command_seq(&self) -> Option<u32> {
        None
    }

    /// The sensor scale in force (from the handshake).
    fn scale(&self) -> SensorScale {
        self.board().scale
    }
}

/// Open a link from its URI with default options and handshake.
pub fn connect(uri: &str) -> Result<Box<dyn HardwareLink>, LinkError> {
    connect_with(uri, LinkOptions::default())
}

/// Open a link from its URI with options, and handshake. `sim` builds the
/// reference cell (nominal robot, built-in scenario, no truth file).
pub fn connect_with(uri: &str, opts: LinkOptions) -> Result<Box<dyn HardwareLink>, LinkError> {
    connect_with_sim(uri, opts, crate::sim::SimConfig::reference())
}

/// Open a link from its URI with options; a `sim` URI builds its in-process
/// board from `sim` (robot, scenario, truth file, faults), other URIs ignore it.
pub fn connect_with_sim(
    uri: &str,
    opts: LinkOptions,
    sim: crate::sim::SimConfig,
) -> Result<Box<dyn HardwareLink>, LinkError> {
    opts.validate()?;
    match LinkUri::parse(uri)? {
        LinkUri::Tcp { host, port } => {
            let t = tcp::TcpTransport::open(&host, port)?;
            Ok(Box::new(Session::open(t, opts)?))
        }
        LinkUri::Serial { path, baud } => {
            let t = serial::SerialTransport::open(&path, baud)?;
            Ok(Box::new(Session::open(t, opts)?))
        }
        LinkUri::Sim => Ok(Box::new(SimLink::open(sim, opts)?)),
    }
}
