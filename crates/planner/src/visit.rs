//! What every visit is made of: waypoints in the tool-centre point of the
//! tool in use with their commands (IK checked against the command box),
//! and the candidate ways of visiting one plant (one per entry direction).
//! [`Cell`] bundles the robot, the tool, the timer and the obstacles.

use serde::{Deserialize, Serialize};
use serra_motion::kinematics::Position;
use serra_motion::robot::{RobotModel, ToolOffset};

use crate::clearance::{Clearance, Yz};
use crate::timer::MoveTimer;

/// What happens at a waypoint.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Action {
    /// Pass through (rest-to-rest in the time model).
    Move,
    /// Open the spray valve for `pulse_ms` here.
    Spray,
    /// Turn the dispenser by `steps` here.
    Dose,
}

/// Which part of a visit a waypoint belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    /// Top of the entry column, at the clearance height of the path from the previous stop.
    Approach,
    /// Bottom of the straight vertical descent.
    Descend,
    /// Under the leaves or over the soil, doing the work.
    Work,
    /// Back along the entry path.
    Retreat,
}

/// One waypoint of a visit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Waypoint {
    /// Tool-centre point, base frame (mm).
    pub position: Position,
    /// Commands [u1, u2, u3] (revolutions) from the inverse kinematics, inside the box.
    pub commands: [f64; 3],
    /// `move`, `spray` (the valve opens here) or `dose`.
    pub action: Action,
    /// Which part of the visit.
    pub phase: Phase,
    /// Valve-open time for `spray` waypoints (ms).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pulse_ms: Option<f64>,
}

/// One way of visiting a plant.
#[derive(Debug, Clone, PartialEq)]
pub struct Candidate {
    /// Azimuth of the entry (deg, 0 = +z, 90 = +y).
    pub direction_deg: f64,
    /// Where the tool goes down and up (horizontal plane).
    pub column: Yz,
    /// u1, u2 at the column (u3 follows from the height alone).
    pub column_u: [f64; 2],
    /// Height of the column's bottom (x, mm).
    pub low_x: f64,
    /// Waypoints from the column's bottom and back to it (first and last are the bottom).
    pub inner: Vec<Waypoint>,
    /// Time of the inner moves (s).
    pub inner_move_s: f64,
    /// Dwell: pulses or dose (s).
    pub dwell_s: f64,
    /// Free margin of the column to the nearest other canopy (mm), for ranking.
    pub margin_mm: f64,
    /// Whether the entry is one of the map's free directions.
    pub from_free_direction: bool,
}

impl Candidate {
    /// Inner moves plus dwell (s).
    pub fn inner_s(&self) -> f64 {
        self.inner_move_s + self.dwell_s
    }
}

/// A vertical column the tool travels through between stops (a plant's
/// entry, or home).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Column {
    /// Horizontal position.
    pub at: Yz,
    /// u1, u2 there.
    pub u: [f64; 2],
    /// Bottom height (x, mm).
    pub low_x: f64,
}

impl Candidate {
    /// This candidate's column.
    pub fn column(&self) -> Column {
        Column {
            at: self.column,
            u: self.column_u,
            low_x: self.low_x,
        }
    }
}

/// The robot, the tool, the timer and the obstacles.
pub struct Cell<'a> {
    /// The robot model.
    pub robot: &'a RobotModel,
    /// The tool-centre point offset of the tool in use.
    pub tool: ToolOffset,
    /// Move-time model.
    pub timer: &'a dyn MoveTimer,
    /// All plants as obstacles.
    pub clearance: &'a Clearance,
}

impl Cell<'_> {
    /// Commands for a tool-centre point, or why it cannot be reached.
    pub fn ik(&self, p: &Position) -> Result<[f64; 3], String> {
        self.robot
            .ik(p, &self.tool)
            .map(|pose| pose.commands.0)
            .map_err(|e| e.to_string())
    }

    /// u3 for a tool-centre height x (d3 = -x - z3, u3 = d3 / k3).
    pub fn u3_at(&self, x: f64) -> f64 {
        (-x - self.tool.z3) / self.robot.k3
    }

    /// Highest tool-centre height the tool reaches (x, mm).
    pub fn top_reach_x(&self) -> f64 {
        -self.tool.z3 - self.robot.k3 * self.robot.u_min[2]
    }

    /// A waypoint with its commands, or why it cannot be reached.
    pub fn waypoint(
        &self,
        position: Position,
        action: Action,
        phase: Phase,
    ) -> Result<Waypoint, String> {
        let commands = self.ik(&position)?;
        Ok(Waypoint {
            position,
            commands,
            action,
            phase,
            pulse_ms: None,
        })
    }

    /// The waypoint at height `x` on the vertical column through `base`:
    /// the same as [`Cell::waypoint`] there (the same u1, u2, since they
    /// depend on y, z alone, and u3 linear in x, inside the box), without
    /// another IK.
    pub fn waypoint_on_column(
        &self,
        base: &Waypoint,
        x: f64,
        action: Action,
        phase: Phase,
    ) -> Result<Waypoint, String> {
        let position = Position::new(x, base.position.y, base.position.z);
        // d3 = -x - z3 and u3 = d3 / k3, as the IK computes them.
        let u3 = (-x - self.tool.z3) / self.robot.k3;
        let u = [base.commands[0], base.commands[1], u3];
        if !x.is_finite() || self.robot.check_box(u).is_err() {
            // Out of reach: the IK's own answer and message.
            return self.waypoint(position, action, phase);
        }
        Ok(Waypoint {
            position,
            commands: [
                u[0],
                u[1],
                u3.clamp(self.robot.u_min[2], self.robot.u_max[2]),
            ],
            action,
            phase,
            pulse_ms: None,
        })
    }

    /// Sum of rest-to-rest move times along waypoints (s).
    pub fn path_s(&self, w: &[Waypoint]) -> f64 {
        w.windows(2)
            .map(|p| self.timer.move_duration(p[0].commands, p[1].commands))
            .sum()
    }

    /// The height at which the tool crosses from column `a` to column `b`:
    /// above both bottoms and above every canopy (plus margin) the path passes over.
    pub fn transit_height(&self, a: &Column, b: &Column) -> f64 {
        let h = a.low_x.max(b.low_x);
        match self.clearance.segment_clear_height(a.at, b.at) {
            Some(t) => h.max(t),
            None => h,
        }
    }

    /// Time (s) of rise, traverse and descent from column `a` to column `b`.
    pub fn transit_s(&self, a: &Column, b: &Column) -> f64 {
        self.transit_at_s(a, b, self.transit_height(a, b))
    }

    /// The lowest transit height of any move from or to column `a`: its
    /// bottom, and the canopies (plus margin) whose footprints hold the
    /// column itself, since every move from it crosses them.
    pub fn floor_x(&self, a: &Column) -> f64 {
        match self.clearance.point_clear_height(a.at) {
            Some(t) => a.low_x.max(t),
            None => a.low_x,
        }
    }

    /// A lower bound of [`Cell::transit_s`] when the timer is
    /// [`MoveTimer::monotone`], from the columns' [`Cell::floor_x`]
    /// (`floor_a`, `floor_b`): the transit at the higher of the two, as if
    /// nothing else lay in between (the real transit height is never lower,
    /// and a higher one only lengthens the rise and the descent; the
    /// traverse does not depend on it). No segment query.
    pub fn transit_floor_s(&self, a: &Column, b: &Column, floor_a: f64, floor_b: f64) -> f64 {
        self.transit_at_s(a, b, floor_a.max(floor_b))
    }

    fn transit_at_s(&self, a: &Column, b: &Column, h: f64) -> f64 {
        let uh = self.u3_at(h);
        let ua = [a.u[0], a.u[1], self.u3_at(a.low_x)];
        let uat = [a.u[0], a.u[1], uh];
        let ubt = [b.u[0], b.u[1], uh];
        let ub = [b.u[0], b.u[1], self.u3_at(b.low_x)];
        let t = self.timer;
        let s = t.move_duration(ua, uat) + t.move_duration(uat, ubt) + t.move_duration(ubt, ub);
        if h > self.top_reach_x() + 1e-9 {
            // Cannot pass over: priced out of any tour.
            s + 1.0e6
        } else {
            s
        }
    }
}

/// Wrap an angle into [0, 360) deg.
pub fn wrap_deg(a: f64) -> f64 {
    let w = a.rem_euclid(360.0);
    if w >= 360.0 {
        0.0
    } else {
        w
    }
}

/// Smallest angle between two azimuths (deg).
pub fn angle_between(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(360.0);
    d.min(360.0 - d)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::timer::TrajectoryTimer;

    #[test]
    fn a_column_waypoint_equals_the_ik_one_at_every_height() {
        let robot = RobotModel::nominal();
        let clearance = Clearance::new(&[], 10.0, 5.0);
        let timer = TrajectoryTimer::default();
        let cell = Cell {
            robot: &robot,
            tool: robot.tool("sprayer").unwrap().offset,
            timer: &timer,
            clearance: &clearance,
        };
        let mut checked = (0, 0);
        for (y, z) in [(0.0, 900.0), (-150.0, 1100.0), (200.0, 700.0)] {
            let Ok(base) = cell.waypoint(Position::new(-500.0, y, z), Action::Move, Phase::Descend)
            else {
                continue;
            };
            for k in 0..200 {
                // From well below to well above the tool's reach.
                let x = -1200.0 + 6.0 * k as f64;
                let got = cell.waypoint_on_column(&base, x, Action::Spray, Phase::Work);
                let want = cell.waypoint(Position::new(x, y, z), Action::Spray, Phase::Work);
                assert_eq!(got, want, "y {y} z {z} x {x}");
                if want.is_ok() {
                    checked.0 += 1;
                } else {
                    checked.1 += 1;
                }
            }
        }
        assert!(checked.0 > 50 && checked.1 > 50, "{checked:?}");
    }
}
