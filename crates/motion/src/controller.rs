//! The fixed-rate motion controller: one PID per joint over the hardware
//! link, following jerk-limited trajectories, homing joint 1, switching
//! the tools in step with the motion, and supervising everything
//! (following error, soft limits, board faults, link health, e-stop).
//!
//! * [`engine`]: [`Controller`], one cycle at a time (testable with
//!   simulated time);
//! * [`handle`]: the loop on its own thread at the control rate, driven
//!   through a command channel and observed through a watch snapshot
//!   ([`ControllerHandle`]), for the CLI and the HTTP server;
//! * [`config`]: the `[control]` configuration with defaults;
//! * [`homing`]: the joint-1 homing sequence;
//! * [`pacer`]: holding the rate on the host clock, measuring jitter;
//! * [`types`]: jobs, states, faults, outcomes, status.
//!
//! States: `disabled` (servo off, not homed) -> `homing` -> `idle`
//! (holding) -> `moving` -> `holding` (on a waypoint: settling, tool
//! action) -> `idle`; any -> `fault` (latched, PWM zero, valve closed)
//! -> clear -> `idle`/`disabled`.

// Loops over the three axes index several arrays at once: clearer by index.
#![allow(clippy::needless_range_loop)]

pub mod config;
pub mod engine;
pub mod handle;
pub mod homing;
pub mod metrics;
pub mod pacer;
pub mod plot;
pub mod shared;
pub mod types;

pub use config::{ControlConfig, FollowingErrorConfig, HomingConfig};
pub use engine::{Controller, TraceSample};
pub use handle::ControllerHandle;
pub use pacer::Pacer;
pub use shared::SharedLink;
pub use types::{
    Action, ControllerStatus, Fault, JobOutcome, JobProgress, LinkHealth, PathKind, RequestError,
    State, Target, Waypoint,
};

#[cfg(test)]
mod tests;
