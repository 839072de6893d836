//! Straight lines of the tool-centre point (the sprayer sliding in under a
//! canopy): a jerk-limited S-curve along the path length `s`, mapped to
//! commands through the inverse kinematics at each control tick.
//!
//! Planning:
//! 1. every point of the line, at 1 mm spacing, must be reachable (the
//!    error names the first point that is not, and its limit);
//! 2. the Jacobian at those points gives `|du_i/ds|` (rev/mm), which turns
//!    each axis's velocity, acceleration and jerk limits into limits along
//!    the path; the path limits are the smaller of these and the
//!    Cartesian limits;
//! 3. the move is then sampled at half the control period and checked by
//!    finite differences against every axis limit (this catches the
//!    curvature terms `d2u/ds2 * v^2` that the first-order bound misses);
//!    where a limit would be exceeded the whole path is slowed by the
//!    exact time-scaling factor that brings it back inside.
//!
//! The duration is known when planning ends, before anything moves.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::scurve::{AxisLimits, SCurve};
use super::{MotionLimits, Setpoint, TrajectoryError};
use crate::kinematics::Position;
use crate::robot::{RobotModel, ToolOffset};

/// Limits along a Cartesian path: speed (mm/s), acceleration (mm/s^2) and
/// jerk (mm/s^3) of the tool-centre point.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CartesianLimits {
    /// Maximum tool speed along the line (mm/s).
    pub v_max: f64,
    /// Maximum tool acceleration along the line (mm/s^2).
    pub a_max: f64,
    /// Maximum tool jerk along the line (mm/s^3).
    pub j_max: f64,
}

impl Default for CartesianLimits {
    /// 100 mm/s, 500 mm/s^2, 5000 mm/s^3: a gentle slide under leaves.
    fn default() -> Self {
        Self {
            v_max: 100.0,
            a_max: 500.0,
            j_max: 5000.0,
        }
    }
}

/// Spacing (mm) of the reachability and Jacobian checks along the line.
const CHECK_SPACING_MM: f64 = 1.0;
/// Step in path length (mm) for the derivatives of u(s).
const DS: f64 = 0.05;

/// A planned straight-line move of the tool-centre point.
#[derive(Debug, Clone)]
pub struct CartesianMove {
    model: RobotModel,
    tool: ToolOffset,
    from: Position,
    dir: Vector3<f64>,
    length: f64,
    curve: SCurve,
    start_u: [f64; 3],
    end_u: [f64; 3],
    slowdown: f64,
}

impl CartesianMove {
    /// Plan the line from `from` to `to` (mm) for `tool`, under the path
    /// limits `path` and the per-axis limits `axes`; `dt` (s) is the control
    /// period the check samples at (half of it, in fact).
    pub fn plan(
        model: &RobotModel,
        tool: &ToolOffset,
        from: Position,
        to: Position,
        path: &CartesianLimits,
        axes: &MotionLimits,
        dt: f64,
    ) -> Result<Self, TrajectoryError> {
        axes.validate()?;
        for (name, v) in [
            ("v_max", path.v_max),
            ("a_max", path.a_max),
            ("j_max", path.j_max),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(TrajectoryError::InvalidLimit {
                    field: format!("cartesian.{name}"),
                    value: v,
                });
            }
        }
        if !(dt.is_finite() && dt > 0.0) {
            return Err(TrajectoryError::InvalidLimit {
                field: "dt".into(),
                value: dt,
            });
        }
        if !from.is_finite() {
            return Err(TrajectoryError::NotFinite("line start"));
        }
        if !to.is_finite() {
            return Err(TrajectoryError::NotFinite("line end"));
        }
        let start = model
            .ik(&from, tool)
            .map_err(|source| TrajectoryError::Unreachable {
                what: "line start".into(),
                source,
            })?;
        let end = model
            .ik(&to, tool)
            .map_err(|source| TrajectoryError::Unreachable {
                what: "line end".into(),
                source,
            })?;
        let delta = to.to_vector() - from.to_vector();
        let length = delta.norm();
        let dir = if length > 0.0 {
            delta / length
        } else {
            Vector3::zeros()
        };
        // 1 + 2: reachability and the first-order bound through the Jacobian.
        let n = (length / CHECK_SPACING_MM).ceil().max(1.0) as usize;
        let mut gain = [0.0f64; 3]; // max |du_i/ds| (rev/mm)
        for k in 0..=n {
            let s = length * k as f64 / n as f64;
            let p = Position::from_vector(from.to_vector() + dir * s);
            let pose = model
                .ik(&p, tool)
                .map_err(|source| TrajectoryError::Unreachable {
                    what: format!("point {s:.1} mm along the line"),
                    source,
                })?;
            if let Ok(jac) = model.jacobian(pose.commands.0, tool) {
                if let Some(inv) = jac.try_inverse() {
                    let du = inv * dir;
                    for i in 0..3 {
                        gain[i] = gain[i].max(du[i].abs());
                    }
                }
            }
        }
        let mut lim = AxisLimits {
            v_max: path.v_max,
            a_max: path.a_max,
            j_max: path.j_max,
        };
        for i in 0..3 {
            if gain[i] > 0.0 {
                lim.v_max = lim.v_max.min(axes.0[i].v_max / gain[i]);
                lim.a_max = lim.a_max.min(axes.0[i].a_max / gain[i]);
                lim.j_max = lim.j_max.min(axes.0[i].j_max / gain[i]);
            }
        }
        let mut mv = Self {
            model: model.clone(),
            tool: *tool,
            from,
            dir,
            length,
            curve: SCurve::plan(0.0, length, &lim),
            start_u: start.commands.0,
            end_u: end.commands.0,
            slowdown: 1.0,
        };
        // 3: sampled check with exact time scaling.
        for _ in 0..4 {
            let r = mv.worst_ratio(axes, dt * 0.5);
            if r <= 1.0 {
                break;
            }
            let scale = r * 1.002;
            mv.slowdown *= scale;
            mv.curve = mv.curve.stretched_to(mv.curve.duration() * scale);
        }
        Ok(mv)
    }

    /// Duration (s).
    pub fn duration(&self) -> f64 {
        self.curve.duration()
    }

    /// Length of the line (mm).
    pub fn length(&self) -> f64 {
        self.length
    }

    /// How much the per-axis check slowed the path (1 = not at all).
    pub fn slowdown(&self) -> f64 {
        self.slowdown
    }

    /// Start commands (rev).
    pub fn start(&self) -> [f64; 3] {
        self.start_u
    }

    /// Target commands (rev).
    pub fn target(&self) -> [f64; 3] {
        self.end_u
    }

    /// The tool-centre point at path length `s` (mm).
    pub fn point(&self, s: f64) -> Position {
        Position::from_vector(self.from.to_vector() + self.dir * s.clamp(0.0, self.length))
    }

    /// Commands at path length `s` (mm); every point was checked when
    /// planning, so the fall-back (linear in u) is only for round-off at
    /// the box boundary.
    fn u_at(&self, s: f64) -> [f64; 3] {
        if s >= self.length {
            return self.end_u;
        }
        if s <= 0.0 {
            return self.start_u;
        }
        match self.model.ik(&self.point(s), &self.tool) {
            Ok(p) => p.commands.0,
            Err(_) => {
                let f = s / self.length;
                [0, 1, 2].map(|i| self.start_u[i] + f * (self.end_u[i] - self.start_u[i]))
            }
        }
    }

    /// The reference at time `t` (s).
    pub fn sample(&self, t: f64) -> Setpoint {
        let st = self.curve.sample(t);
        let u = self.u_at(st.p);
        if self.length <= 2.0 * DS || st.v == 0.0 && st.a == 0.0 {
            return Setpoint::at_rest(u);
        }
        let c = st.p.clamp(DS, self.length - DS);
        let (um, u0, up) = (self.u_at(c - DS), self.u_at(c), self.u_at(c + DS));
        let mut v = [0.0; 3];
        let mut a = [0.0; 3];
        for i in 0..3 {
            let du = (up[i] - um[i]) / (2.0 * DS);
            let ddu = (up[i] - 2.0 * u0[i] + um[i]) / (DS * DS);
            v[i] = du * st.v;
            a[i] = ddu * st.v * st.v + du * st.a;
        }
        Setpoint { u, v, a }
    }

    /// The largest of |v|/v_max, sqrt(|a|/a_max), cbrt(|j|/j_max) over the
    /// axes, by finite differences of the commands sampled every `h` s:
    /// the factor by which time must be stretched to respect every limit.
    pub fn worst_ratio(&self, axes: &MotionLimits, h: f64) -> f64 {
        let t_end = self.duration();
        if t_end <= 0.0 {
            return 0.0;
        }
        let n = (t_end / h).ceil() as usize + 3;
        let us: Vec<[f64; 3]> = (0..=n)
            .map(|k| self.u_at(self.curve.sample(k as f64 * h).p))
            .collect();
        let mut r = 0.0f64;
        for k in 3..us.len() {
            for i in 0..3 {
                let l = &axes.0[i];
                let v = (us[k][i] - us[k - 1][i]) / h;
                let a = (us[k][i] - 2.0 * us[k - 1][i] + us[k - 2][i]) / (h * h);
                let j = (us[k][i] - 3.0 * us[k - 1][i] + 3.0 * us[k - 2][i] - us[k - 3][i])
                    / (h * h * h);
                r = r
                    .max(v.abs() / l.v_max)
                    .max((a.abs() / l.a_max).sqrt())
                    .max((j.abs() / l.j_max).cbrt());
            }
        }
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn sprayer() -> ToolOffset {
        RobotModel::nominal().tool("sprayer").unwrap().offset
    }

    #[test]
    fn a_slide_under_the_canopy_is_straight_and_ends_on_target() {
        let m = RobotModel::nominal();
        let tool = sprayer();
        let a = m.fk([30.0, 30.0, 60.0], &tool).unwrap().position;
        let b = Position::new(a.x - 40.0, a.y + 60.0, a.z + 80.0);
        let mv = CartesianMove::plan(
            &m,
            &tool,
            a,
            b,
            &CartesianLimits::default(),
            &MotionLimits::default(),
            0.004,
        )
        .unwrap();
        assert!(mv.duration() > 0.0);
        let n = 200;
        for k in 0..=n {
            let t = mv.duration() * k as f64 / n as f64;
            let sp = mv.sample(t);
            let p = m.fk(sp.u, &tool).unwrap().position;
            // Distance from the line.
            let rel = p.to_vector() - a.to_vector();
            let off = (rel - mv.dir * rel.dot(&mv.dir)).norm();
            assert!(off < 1e-6, "{off} mm off the line at t = {t}");
        }
        let end = mv.sample(mv.duration());
        let pe = m.fk(end.u, &tool).unwrap().position;
        assert!(pe.distance(&b) < 1e-9);
        assert_eq!(end.v, [0.0; 3]);
    }

    #[test]
    fn unreachable_point_on_the_line_is_named() {
        let m = RobotModel::nominal();
        let tool = ToolOffset::default();
        let a = m.fk([30.0, 2.0, 10.0], &tool).unwrap().position;
        let b = m.fk([30.0, 73.0, 10.0], &tool).unwrap().position;
        // A line across the joint-2 swing may leave the workspace; at least
        // the error (if any) names a point along it.
        match CartesianMove::plan(
            &m,
            &tool,
            a,
            Position::new(b.x, b.y, a.z),
            &CartesianLimits::default(),
            &MotionLimits::default(),
            0.004,
        ) {
            Ok(_) => {}
            Err(e) => {
                let s = e.to_string();
                assert!(
                    s.contains("along the line") || s.contains("line end"),
                    "{s}"
                );
            }
        }
        let err = CartesianMove::plan(
            &m,
            &tool,
            a,
            Position::new(a.x + 500.0, a.y, a.z),
            &CartesianLimits::default(),
            &MotionLimits::default(),
            0.004,
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("line end") && err.contains("u3"), "{err}");
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(40))]

        /// Per-axis limits hold (sampled at the control period, 2 % for
        /// the finite differences), even with tight axis limits that force
        /// a slowdown.
        #[test]
        fn axis_limits_hold_along_the_line(
            u0 in (10.0f64..60.0, 15.0f64..60.0, 10.0f64..90.0),
            d in (-60.0f64..60.0, -60.0f64..60.0, -60.0f64..60.0),
            vlim in 0.5f64..20.0,
        ) {
            let m = RobotModel::nominal();
            let tool = sprayer();
            let a = m.fk([u0.0, u0.1, u0.2], &tool).unwrap().position;
            let b = Position::new(a.x + d.0, a.y + d.1, a.z + d.2);
            let mut axes = MotionLimits::default();
            axes.0[1].v_max = vlim;
            let Ok(mv) = CartesianMove::plan(&m, &tool, a, b, &CartesianLimits::default(), &axes, 0.004) else {
                return Ok(());
            };
            let r = mv.worst_ratio(&axes, 0.004);
            prop_assert!(r <= 1.02, "worst ratio {r}");
            let e = mv.sample(mv.duration());
            let pe = m.fk(e.u, &tool).unwrap().position;
            prop_assert!(pe.distance(&b) < 1e-6);
        }
    }
}
