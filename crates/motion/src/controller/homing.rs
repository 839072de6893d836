//! Homing of joint 1, whose incremental encoder counts from wherever the
//! board powered up: jog towards u_min until the home switch closes, then
//! leave it slowly in the positive direction; the switch's opening edge is
//! at `home_u1` (from the board's scale), which fixes the encoder offset.
//! Joints 2 and 3 have absolute potentiometers and hold still meanwhile.
//! The jog is a velocity ramp (bounded acceleration); a limit switch, or
//! no edge within the timeout, is a fault.

use crate::link::protocol::switch_bit;
use crate::link::BoardStatus;
use crate::trajectory::Setpoint;

use super::config::HomingConfig;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    /// Moving towards u_min, switch not yet seen.
    Seek,
    /// Moving slowly positive, waiting for the switch to open.
    Latch,
}

/// The homing sequence in progress.
#[derive(Debug, Clone)]
pub struct Homing {
    cfg: HomingConfig,
    phase: Phase,
    v: f64,
    started_s: f64,
}

/// What one homing step found.
#[derive(Debug, Clone, PartialEq)]
pub enum HomingStep {
    /// Still going.
    Running,
    /// The switch edge was found at this raw (un-offset) u1.
    Done {
        /// Raw u1 of the edge (rev).
        raw_edge_u1: f64,
    },
    /// Homing failed.
    Failed(String),
}

impl Homing {
    /// Start homing; `on_switch` says whether the home switch is already
    /// closed (then it only latches).
    pub fn new(cfg: HomingConfig, on_switch: bool, now_s: f64) -> Self {
        Self {
            cfg,
            phase: if on_switch { Phase::Latch } else { Phase::Seek },
            v: 0.0,
            started_s: now_s,
        }
    }

    /// One cycle: move the joint-1 reference (`reference.u[0]`, in the
    /// controller's coordinates), look at the switches.
    pub fn step(
        &mut self,
        reference: &mut Setpoint,
        status: &BoardStatus,
        raw_u1: f64,
        dt: f64,
        now_s: f64,
    ) -> HomingStep {
        if now_s - self.started_s > self.cfg.timeout_s {
            return HomingStep::Failed(format!(
                "the joint-1 home switch was not found within {} s",
                self.cfg.timeout_s
            ));
        }
        let home = status.switch(switch_bit::HOME1);
        match self.phase {
            Phase::Seek => {
                if status.switch(switch_bit::limit_min(0)) && !home {
                    return HomingStep::Failed(
                        "joint 1 reached its minimum limit switch before the home switch".into(),
                    );
                }
                if home {
                    self.phase = Phase::Latch;
                }
            }
            Phase::Latch => {
                if status.switch(switch_bit::limit_max(0)) {
                    return HomingStep::Failed(
                        "joint 1 reached its maximum limit switch while leaving the home switch"
                            .into(),
                    );
                }
                if !home && self.v > 0.0 {
                    return HomingStep::Done {
                        raw_edge_u1: raw_u1,
                    };
                }
            }
        }
        let target_v = match self.phase {
            Phase::Seek => -self.cfg.seek_rev_s,
            Phase::Latch => self.cfg.latch_rev_s,
        };
        let dv = self.cfg.accel_rev_s2 * dt;
        let a;
        if self.v < target_v {
            self.v = (self.v + dv).min(target_v);
            a = if dt > 0.0 { self.cfg.accel_rev_s2 } else { 0.0 };
        } else if self.v > target_v {
            self.v = (self.v - dv).max(target_v);
            a = if dt > 0.0 {
                -self.cfg.accel_rev_s2
            } else {
                0.0
            };
        } else {
            a = 0.0;
        }
        reference.u[0] += self.v * dt;
        reference.v[0] = self.v;
        reference.a[0] = a;
        reference.v[1] = 0.0;
        reference.v[2] = 0.0;
        HomingStep::Running
    }
}
