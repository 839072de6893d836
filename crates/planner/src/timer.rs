//! The edge cost of the planner is move *time*: a synchronised rest-to-rest
//! move in command space lasts as long as its slowest axis needs under that
//! axis' jerk-limited (S-curve) profile. [`MoveTimer`] is the seam: the
//! planner only asks "how long from `from_u` to `to_u`". The default timer
//! is the motion layer's own closed form
//! ([`serra_motion::trajectory::move_duration`]), so the plan's times are
//! the times of the trajectories the controller will run.

use serde::{Deserialize, Serialize};
use serra_motion::trajectory::{
    move_duration, AxisLimits, MotionLimits, DEFAULT_A_MAX, DEFAULT_J_MAX, DEFAULT_V_MAX,
};

/// How long a synchronised rest-to-rest move takes.
pub trait MoveTimer {
    /// Duration (s) of the move from commands `from_u` to `to_u`: the slowest axis sets it.
    fn move_duration(&self, from_u: [f64; 3], to_u: [f64; 3]) -> f64;

    /// Whether a move never gets shorter when one axis travels farther
    /// (the others unchanged). When it holds, the order search may rule out
    /// a move with a cheap lower bound of a transit's time (the transit at
    /// the columns' own heights) before pricing its clearance; the result
    /// is the same. `false` (the default) always prices exactly.
    fn monotone(&self) -> bool {
        false
    }
}

/// Per-axis limits in command space as the params file gives them
/// (u1..u3, screw revolutions): `v_max = [5.0, 5.0, 5.0]` and so on.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LimitsParams {
    /// Speed limit per axis (rev/s).
    pub v_max: [f64; 3],
    /// Acceleration limit per axis (rev/s^2).
    pub a_max: [f64; 3],
    /// Jerk limit per axis (rev/s^3).
    pub j_max: [f64; 3],
}

impl Default for LimitsParams {
    /// The motion layer's defaults (the simulated actuators' capability).
    fn default() -> Self {
        Self {
            v_max: [DEFAULT_V_MAX; 3],
            a_max: [DEFAULT_A_MAX; 3],
            j_max: [DEFAULT_J_MAX; 3],
        }
    }
}

impl LimitsParams {
    /// As the motion layer's limits.
    pub fn motion_limits(&self) -> MotionLimits {
        let axis = |i: usize| AxisLimits {
            v_max: self.v_max[i],
            a_max: self.a_max[i],
            j_max: self.j_max[i],
        };
        MotionLimits([axis(0), axis(1), axis(2)])
    }
}

/// The motion layer's synchronised S-curve duration as a [`MoveTimer`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TrajectoryTimer {
    /// The limits.
    pub limits: MotionLimits,
}

impl MoveTimer for TrajectoryTimer {
    fn move_duration(&self, from_u: [f64; 3], to_u: [f64; 3]) -> f64 {
        move_duration(&self.limits, from_u, to_u)
    }

    /// The slowest axis' S-curve duration grows with its distance.
    fn monotone(&self) -> bool {
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn params_shape_maps_to_the_motion_limits() {
        let p = LimitsParams {
            v_max: [1.0, 2.0, 3.0],
            ..Default::default()
        };
        let m = p.motion_limits();
        assert_eq!(m.0[1].v_max, 2.0);
        assert_eq!(m.0[2].a_max, DEFAULT_A_MAX);
        let t = TrajectoryTimer { limits: m };
        // A move of u3 only is timed by axis 3's limits, slower u1 by axis 1's.
        let long = t.move_duration([0.0; 3], [10.0, 0.0, 0.0]);
        let short = t.move_duration([0.0; 3], [0.0, 0.0, 10.0]);
        assert!(long > short, "{long} {short}");
        assert_eq!(t.move_duration([1.0; 3], [1.0; 3]), 0.0);
    }
}
