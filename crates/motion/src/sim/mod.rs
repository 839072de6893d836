//! The simulated cell and its I/O board, the stand-in for the hardware.
//!
//! - [`actuator`]: a 12 V DC motor on an endless screw, per axis;
//! - [`sensors`]: encoder and potentiometers with quantisation, noise, latency;
//! - [`cell`]: the three axes, the conveyor with the scenario's pallets, the
//!   tools (spray valve, laser, lamp, dispenser) and the truth of what they
//!   applied to each plant ([`truth`]);
//! - [`board`]: the I/O board's firmware in software: session, sequence
//!   check, watchdog, fault latching, limit and stall protection;
//! - [`faults`]: link fault injection (drop, corrupt, delay);
//! - [`server`]: the board on TCP in real time (`serra sim`).
//!
//! Everything is deterministic for a seed: noise and fault injection come
//! from seeded ChaCha RNGs, and physics steps are fixed.

pub mod actuator;
pub mod board;
pub mod cell;
pub mod faults;
pub mod plot;
pub mod sensors;
pub mod server;
pub mod truth;

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::link::SensorScale;
use crate::robot::RobotModel;
use crate::scenario::Scenario;

pub use actuator::{Actuator, ActuatorParams};
pub use board::{BoardParams, SimBoard};
pub use cell::{Cell, ToolParams};
pub use faults::LinkFaults;
pub use sensors::SensorParams;
pub use truth::{PlantTruth, Treatments, Truth};

/// Faults of the cell itself (not of the link).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct CellFaults {
    /// Axis (0-based) whose position sensor freezes.
    pub stuck_sensor: Option<usize>,
    /// Axis (0-based) that jams mechanically (the motor stalls).
    pub stall_axis: Option<usize>,
    /// Simulated time (s) at which the stuck sensor and the stall begin.
    pub fault_after_s: f64,
    /// Simulated time (s) at which the e-stop button is pressed (stays pressed).
    pub estop_at_s: Option<f64>,
}

/// Everything that defines a simulated cell.
#[derive(Debug, Clone)]
pub struct SimConfig {
    /// The robot (screw leads k1..k3, command box, tools for the FK).
    pub robot: RobotModel,
    /// Bench, conveyor and pallets.
    pub scenario: Scenario,
    /// Seed of every RNG (sensor noise, link faults).
    pub seed: u64,
    /// Physics rate (Hz).
    pub physics_hz: u32,
    /// Per-axis actuator physics.
    pub actuators: [ActuatorParams; 3],
    /// Sensor noise and latency.
    pub sensors: SensorParams,
    /// Sensor scaling (reported in the handshake).
    pub scale: SensorScale,
    /// Limit switches: this far (revolutions) beyond the box, inside the hard stops.
    pub limit_beyond_rev: f64,
    /// Start position (u1, u2, u3, revolutions).
    pub start_u: [f64; 3],
    /// Tools.
    pub tools: ToolParams,
    /// The board's firmware settings.
    pub board: BoardParams,
    /// Cell faults.
    pub faults: CellFaults,
    /// Link faults (applied by the transport).
    pub link_faults: LinkFaults,
    /// Whether the first pallet stands in place at start (else it is one pitch upstream).
    pub first_pallet_in_place: bool,
    /// Truth file (loaded if it exists, rewritten on each change).
    pub truth_path: Option<PathBuf>,
}

impl SimConfig {
    /// The reference cell for a robot and a scenario.
    pub fn new(robot: RobotModel, scenario: Scenario) -> Self {
        let mut actuators = [0, 1, 2].map(|i| {
            let k = [robot.k1, robot.k2, robot.k3][i];
            ActuatorParams::reference(k, robot.u_min[i], robot.u_max[i])
        });
        // Joint 3 carries the tool head (about 4 kg) down with gravity:
        // the load helps extension (d3 grows downwards).
        actuators[2].load_n = -40.0;
        // The pantograph and the arm drag a little in their guides.
        actuators[0].coulomb_nm = 0.05;
        actuators[1].coulomb_nm = 0.04;
        let start_u = [
            robot.u_min[0] + 1.0,
            0.5 * (robot.u_min[1] + robot.u_max[1]),
            robot.u_min[2] + 1.0,
        ];
        Self {
            robot,
            scenario,
            seed: 1,
            physics_hz: 1000,
            actuators,
            sensors: SensorParams::default(),
            scale: SensorScale::default(),
            limit_beyond_rev: 0.5,
            start_u,
            tools: ToolParams::default(),
            board: BoardParams::default(),
            faults: CellFaults::default(),
            link_faults: LinkFaults::default(),
            first_pallet_in_place: true,
            truth_path: None,
        }
    }

    /// The reference cell: the nominal robot over the built-in scenario.
    pub fn reference() -> Self {
        Self::new(RobotModel::nominal(), Scenario::builtin())
    }

    /// Physics step (s).
    pub fn dt(&self) -> f64 {
        1.0 / f64::from(self.physics_hz.max(1))
    }

    /// Check the configuration; the message names the field.
    pub fn validate(&self) -> Result<(), String> {
        self.robot.validate().map_err(|e| e.to_string())?;
        self.scenario.validate().map_err(|e| e.to_string())?;
        if !(100..=20_000).contains(&self.physics_hz) {
            return Err(format!(
                "physics_hz {} outside 100..=20000",
                self.physics_hz
            ));
        }
        for (i, a) in self.actuators.iter().enumerate() {
            a.validate().map_err(|e| format!("actuators[{i}]: {e}"))?;
        }
        self.scale.validate().map_err(|e| format!("scale: {e}"))?;
        self.tools.validate().map_err(|e| format!("tools: {e}"))?;
        self.board.validate().map_err(|e| format!("board: {e}"))?;
        self.link_faults
            .validate()
            .map_err(|e| format!("link faults: {e}"))?;
        for (f, ax) in [
            ("stuck_sensor", self.faults.stuck_sensor),
            ("stall_axis", self.faults.stall_axis),
        ] {
            if let Some(a) = ax {
                if a > 2 {
                    return Err(format!("{f}: axis {} does not exist (1..=3)", a + 1));
                }
            }
        }
        if !(self.limit_beyond_rev.is_finite() && self.limit_beyond_rev >= 0.0) {
            return Err("limit_beyond_rev must be >= 0".into());
        }
        for (i, u) in self.start_u.iter().enumerate() {
            if !u.is_finite() {
                return Err(format!("start_u[{i}] is not finite"));
            }
        }
        Ok(())
    }
}

impl Default for SimConfig {
    fn default() -> Self {
        Self::new(RobotModel::nominal(), Scenario::builtin())
    }
}
