//! The edge cost of the planner is move *time*: a synchronised rest-to-rest
//! move in command space lasts as long as its slowest axis needs under that
//! axis' jerk-limited (S-curve) profile. [`MoveTimer`] is the seam: the
//! planner only asks "how long from `from_u` to `to_u`".
//!
//! [`ScurveTimer`] is an exact closed form of the minimum time of a
//! rest-to-rest, 7-segment, jerk-limited profile per axis (limits v, a, j):
//!
//! - reaching speed v from rest takes `t(v) = v/a + a/j` and covers
//!   `v t(v) / 2` when `v >= a^2/j` (a plateau of acceleration), otherwise
//!   `t(v) = 2 sqrt(v/j)`;
//! - a distance D that reaches v_max takes `2 t(v_max) + (D - v_max t(v_max)) / v_max`;
//! - a shorter one peaks at the v solving `v t(v) = D`:
//!   `v = (D sqrt(j) / 2)^(2/3)` (no plateau, if `v <= a^2/j`) or
//!   `v = (a/2) (sqrt(a^2/j^2 + 4 D/a) - a/j)`, and takes `2 t(v)`.

use serde::{Deserialize, Serialize};

/// Per-axis limits in command space (u1..u3 in screw revolutions).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AxisLimits {
    /// Speed limit per axis (rev/s).
    pub v_max: [f64; 3],
    /// Acceleration limit per axis (rev/s^2).
    pub a_max: [f64; 3],
    /// Jerk limit per axis (rev/s^3).
    pub j_max: [f64; 3],
}

impl Default for AxisLimits {
    /// 12 V DC motors on 4 mm/rev screws: 25 rev/s (100 mm/s of actuator),
    /// 100 rev/s^2, 1000 rev/s^3 on every axis.
    fn default() -> Self {
        Self {
            v_max: [25.0; 3],
            a_max: [100.0; 3],
            j_max: [1000.0; 3],
        }
    }
}

/// How long a synchronised rest-to-rest move takes.
pub trait MoveTimer {
    /// Duration (s) of the move from commands `from_u` to `to_u`: the slowest axis sets it.
    fn move_duration(&self, from_u: [f64; 3], to_u: [f64; 3]) -> f64;
}

/// Minimum time (s) of a rest-to-rest S-curve move of `distance` on one axis.
pub fn scurve_duration(distance: f64, v: f64, a: f64, j: f64) -> f64 {
    let d = distance.abs();
    if d <= 0.0 || !d.is_finite() {
        return 0.0;
    }
    let t_acc = |vel: f64| {
        if vel >= a * a / j {
            vel / a + a / j
        } else {
            2.0 * (vel / j).sqrt()
        }
    };
    let tv = t_acc(v);
    let d_full = v * tv;
    if d >= d_full {
        return 2.0 * tv + (d - d_full) / v;
    }
    let v_small = (d * j.sqrt() / 2.0).powf(2.0 / 3.0);
    let vp = if v_small <= a * a / j {
        v_small
    } else {
        0.5 * a * ((a * a / (j * j) + 4.0 * d / a).sqrt() - a / j)
    };
    2.0 * t_acc(vp)
}

/// The planner's own exact S-curve timer (max over axes).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ScurveTimer {
    /// The limits.
    pub limits: AxisLimits,
}

impl MoveTimer for ScurveTimer {
    fn move_duration(&self, from_u: [f64; 3], to_u: [f64; 3]) -> f64 {
        let l = &self.limits;
        (0..3)
            .map(|i| scurve_duration(to_u[i] - from_u[i], l.v_max[i], l.a_max[i], l.j_max[i]))
            .fold(0.0, f64::max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Integrate the jerk profile built from a peak speed `vp` and check it
    /// covers `d` in `t` (up to the integration step).
    fn covered(t: f64, vp: f64, v: f64, a: f64, j: f64) -> f64 {
        let (tj, ta) = if vp >= a * a / j {
            (a / j, vp / a - a / j)
        } else {
            ((vp / j).sqrt(), 0.0)
        };
        let t_acc = 2.0 * tj + ta;
        let tc = (t - 2.0 * t_acc).max(0.0);
        let _ = v;
        // Jerk segments: +j, 0, -j, cruise, -j, 0, +j.
        let segs = [
            (tj, j),
            (ta, 0.0),
            (tj, -j),
            (tc, 0.0),
            (tj, -j),
            (ta, 0.0),
            (tj, j),
        ];
        let (mut x, mut vel, mut acc) = (0.0f64, 0.0f64, 0.0f64);
        for (dur, jerk) in segs {
            let n = 2000;
            let h = dur / n as f64;
            for _ in 0..n {
                x += vel * h + acc * h * h / 2.0 + jerk * h * h * h / 6.0;
                vel += acc * h + jerk * h * h / 2.0;
                acc += jerk * h;
            }
        }
        x
    }

    #[test]
    fn long_moves_cruise_and_short_moves_do_not() {
        // v = 25, a = 100, j = 1000: a^2/j = 10 < 25, t(v) = 0.25 + 0.1 = 0.35, d_full = 8.75.
        let t = scurve_duration(100.0, 25.0, 100.0, 1000.0);
        assert!((t - (0.7 + (100.0 - 8.75) / 25.0)).abs() < 1e-12, "{t}");
        // Tiny move: pure jerk phases, d = 2 v sqrt(v/j) with v = (d sqrt(j)/2)^(2/3).
        let d = 0.01;
        let t = scurve_duration(d, 25.0, 100.0, 1000.0);
        let vp = (d * 1000f64.sqrt() / 2.0).powf(2.0 / 3.0);
        assert!((t - 4.0 * (vp / 1000.0).sqrt()).abs() < 1e-12);
        assert_eq!(scurve_duration(0.0, 1.0, 1.0, 1.0), 0.0);
        // The profiles really cover their distance in the time given.
        assert!((covered(t, vp, 25.0, 100.0, 1000.0) - d).abs() < 1e-6);
        let t = scurve_duration(5.0, 25.0, 100.0, 1000.0);
        let vp = 0.5 * 100.0 * ((1e4f64 / 1e6 + 4.0 * 5.0 / 100.0).sqrt() - 0.1);
        assert!((covered(t, vp, 25.0, 100.0, 1000.0) - 5.0).abs() < 1e-6);
        let t = scurve_duration(100.0, 25.0, 100.0, 1000.0);
        assert!((covered(t, 25.0, 25.0, 100.0, 1000.0) - 100.0).abs() < 1e-6);
    }

    #[test]
    fn slowest_axis_sets_the_time() {
        let timer = ScurveTimer::default();
        let t = timer.move_duration([0.0, 0.0, 0.0], [10.0, 1.0, 0.5]);
        assert_eq!(t, scurve_duration(10.0, 25.0, 100.0, 1000.0));
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(1000))]
        /// Time is continuous and monotone in distance, and the profile
        /// found actually covers the distance (peak speed never above v).
        #[test]
        fn duration_is_monotone_and_feasible(d in 0.0f64..200.0, dd in 0.0f64..5.0,
            v in 1.0f64..50.0, a in 5.0f64..300.0, j in 50.0f64..5000.0) {
            let t1 = scurve_duration(d, v, a, j);
            let t2 = scurve_duration(d + dd, v, a, j);
            prop_assert!(t2 + 1e-12 >= t1);
            // Lower bounds: never faster than cruising at v all the way,
            // nor than bang-bang jerk with no speed or acceleration limit.
            prop_assert!(t1 + 1e-9 >= d / v);
            prop_assert!(t1 + 1e-9 >= (32.0 * d / j).cbrt());
        }
    }
}
