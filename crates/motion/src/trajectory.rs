//! Trajectories in actuator space: synchronised, jerk-limited,
//! rest-to-rest moves of the three screws, and straight Cartesian segments
//! through the inverse kinematics.
//!
//! Units: commands `u` in screw revolutions (rev), so velocity limits are
//! rev/s, acceleration rev/s^2, jerk rev/s^3 (multiply by the mechanical
//! gain k = 4 mm/rev of the nominal robot for actuator stroke rates).
//!
//! The planner's entry points are [`move_duration`] (commands to commands)
//! and [`move_duration_positions`] (tool-centre points through the inverse
//! kinematics): closed form, no sampling, no allocation, so they can be
//! called millions of times. The controller samples a [`Trajectory`] at its
//! control rate for the set-point and the velocity/acceleration
//! feed-forward.
//!
//! * [`scurve`]: one axis, the time-optimal 7-segment S-curve.
//! * [`joint`]: three axes synchronised (each stretched in time to end with
//!   the slowest).
//! * [`cartesian`]: straight lines of the tool-centre point.
//! * [`stop`]: a jerk-limited controlled stop along the current path.

// Loops over the three axes index several arrays at once: clearer by index.
#![allow(clippy::needless_range_loop)]

pub mod cartesian;
pub mod joint;
pub mod scurve;
pub mod stop;

use serde::{Deserialize, Serialize};

use crate::kinematics::{KinematicsError, Position};
use crate::robot::{RobotModel, ToolOffset};

pub use cartesian::{CartesianLimits, CartesianMove};
pub use joint::JointMove;
pub use scurve::{scurve_duration, AxisLimits, AxisState, SCurve};
pub use stop::StoppingMove;

/// Per-axis limits of the three actuators (index 0 = u1, 1 = u2, 2 = u3),
/// in rev/s, rev/s^2, rev/s^3.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct MotionLimits(pub [AxisLimits; 3]);

/// Default speed of each screw (rev/s): about 70 % of the simulated
/// actuator's no-load screw speed at 12 V (7.32 rev/s = 29.3 mm/s of
/// stroke with the 4 mm/rev leads, `sim::actuator`), and of the speed left
/// with joint 3's tool load and joint 1's guide friction (about 7 rev/s),
/// so the PID keeps about 30 % of the duty for corrections. 20 mm/s of
/// actuator stroke.
pub const DEFAULT_V_MAX: f64 = 5.0;
/// Default acceleration of each screw (rev/s^2): 0 to full speed in 0.1 s;
/// the motor's torque margin at full speed allows several times more.
pub const DEFAULT_A_MAX: f64 = 50.0;
/// Default jerk of each screw (rev/s^3): 0 to full acceleration in 0.1 s.
pub const DEFAULT_J_MAX: f64 = 500.0;

impl Default for MotionLimits {
    /// The simulated actuators' capability, the same on the three screws:
    /// [`DEFAULT_V_MAX`], [`DEFAULT_A_MAX`], [`DEFAULT_J_MAX`].
    fn default() -> Self {
        let a = AxisLimits {
            v_max: DEFAULT_V_MAX,
            a_max: DEFAULT_A_MAX,
            j_max: DEFAULT_J_MAX,
        };
        Self([a; 3])
    }
}

impl MotionLimits {
    /// Check that every limit is finite and positive, naming the first
    /// that is not (`limits[1].a_max`).
    pub fn validate(&self) -> Result<(), TrajectoryError> {
        for (i, l) in self.0.iter().enumerate() {
            for (name, v) in [("v_max", l.v_max), ("a_max", l.a_max), ("j_max", l.j_max)] {
                if !(v.is_finite() && v > 0.0) {
                    return Err(TrajectoryError::InvalidLimit {
                        field: format!("limits[{i}].{name}"),
                        value: v,
                    });
                }
            }
        }
        Ok(())
    }
}

/// Why a trajectory cannot be planned.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrajectoryError {
    /// A limit is zero, negative or not finite.
    #[error("trajectory limit {field} = {value} must be a finite number > 0")]
    InvalidLimit {
        /// The limit's name, e.g. `limits[0].v_max`.
        field: String,
        /// Its value.
        value: f64,
    },
    /// A point of the move (an end, or a point along a Cartesian line) is
    /// out of reach; the kinematic error names the limit.
    #[error("{what}: {source}")]
    Unreachable {
        /// Which point: "target", "start", "point 120.0 mm along the line".
        what: String,
        /// The limit that stops it.
        source: KinematicsError,
    },
    /// A command is not a finite number.
    #[error("{0} is not a finite number")]
    NotFinite(&'static str),
}

/// The minimal duration (s) of a synchronised rest-to-rest move from
/// commands `from_u` to `to_u` (rev): the slowest axis sets it, the others
/// are stretched to finish with it. Closed form, a few square and cube
/// roots per axis: cheap enough to call millions of times. Limits are
/// assumed valid ([`MotionLimits::validate`]).
#[inline]
pub fn move_duration(limits: &MotionLimits, from_u: [f64; 3], to_u: [f64; 3]) -> f64 {
    let mut t = 0.0f64;
    for i in 0..3 {
        t = t.max(scurve_duration(to_u[i] - from_u[i], &limits.0[i]));
    }
    t
}

/// The duration (s) of the synchronised joint-space move between two
/// tool-centre points, through the inverse kinematics of `model` with the
/// tool `tool` (an error names the limit if an end is out of reach). This
/// is the duration the controller's [`JointMove`] takes between the two
/// points.
pub fn move_duration_positions(
    model: &RobotModel,
    tool: &ToolOffset,
    limits: &MotionLimits,
    from: &Position,
    to: &Position,
) -> Result<f64, TrajectoryError> {
    let a = model
        .ik(from, tool)
        .map_err(|source| TrajectoryError::Unreachable {
            what: "start".into(),
            source,
        })?;
    let b = model
        .ik(to, tool)
        .map_err(|source| TrajectoryError::Unreachable {
            what: "target".into(),
            source,
        })?;
    Ok(move_duration(limits, a.commands.0, b.commands.0))
}

/// The reference of all three axes at one instant: commands, their
/// velocities and accelerations (rev, rev/s, rev/s^2).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Setpoint {
    /// Commanded position of each screw (rev).
    pub u: [f64; 3],
    /// Commanded velocity (rev/s), the velocity feed-forward.
    pub v: [f64; 3],
    /// Commanded acceleration (rev/s^2), the acceleration feed-forward.
    pub a: [f64; 3],
}

impl Setpoint {
    /// At rest at `u`.
    pub fn at_rest(u: [f64; 3]) -> Self {
        Self {
            u,
            v: [0.0; 3],
            a: [0.0; 3],
        }
    }
}

/// Anything the controller can follow: a joint move, a Cartesian line, a
/// controlled stop, or holding still.
#[derive(Debug, Clone)]
pub enum Trajectory {
    /// Stand still at these commands.
    Hold([f64; 3]),
    /// A synchronised joint-space move.
    Joint(JointMove),
    /// A straight line of the tool-centre point.
    Cartesian(Box<CartesianMove>),
    /// A controlled stop of another trajectory.
    Stopping(Box<StoppingMove>),
}

impl Trajectory {
    /// Total duration (s); 0 for a hold.
    pub fn duration(&self) -> f64 {
        match self {
            Trajectory::Hold(_) => 0.0,
            Trajectory::Joint(m) => m.duration(),
            Trajectory::Cartesian(m) => m.duration(),
            Trajectory::Stopping(m) => m.duration(),
        }
    }

    /// The reference at time `t` (s) from the start; clamped to the ends.
    pub fn sample(&self, t: f64) -> Setpoint {
        match self {
            Trajectory::Hold(u) => Setpoint::at_rest(*u),
            Trajectory::Joint(m) => m.sample(t),
            Trajectory::Cartesian(m) => m.sample(t),
            Trajectory::Stopping(m) => m.sample(t),
        }
    }

    /// Where it ends (rev), at rest.
    pub fn end(&self) -> [f64; 3] {
        self.sample(self.duration()).u
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn duration_is_the_slowest_axis() {
        let l = MotionLimits::default();
        let t = move_duration(&l, [0.0, 0.0, 0.0], [10.0, 1.0, -30.0]);
        assert_eq!(t, scurve_duration(30.0, &l.0[2]));
    }

    #[test]
    fn positions_go_through_ik_and_name_the_limit() {
        let m = RobotModel::nominal();
        let tool = ToolOffset::default();
        let l = MotionLimits::default();
        let a = m.fk([10.0, 30.0, 20.0], &tool).unwrap().position;
        let b = m.fk([50.0, 40.0, 70.0], &tool).unwrap().position;
        let t = move_duration_positions(&m, &tool, &l, &a, &b).unwrap();
        let direct = move_duration(&l, [10.0, 30.0, 20.0], [50.0, 40.0, 70.0]);
        assert!((t - direct).abs() < 1e-6, "{t} vs {direct}");
        let far = Position::new(b.x - 1000.0, b.y, b.z);
        let err = move_duration_positions(&m, &tool, &l, &a, &far)
            .unwrap_err()
            .to_string();
        assert!(err.contains("target") && err.contains("u3"), "{err}");
    }

    #[test]
    fn invalid_limits_are_named() {
        let mut l = MotionLimits::default();
        l.0[1].a_max = 0.0;
        let err = l.validate().unwrap_err().to_string();
        assert!(err.contains("limits[1].a_max"), "{err}");
    }
}
