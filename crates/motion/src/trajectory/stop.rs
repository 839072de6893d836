//! A controlled stop: the trajectory being followed is slowed down along
//! its own path (so a tool under a canopy does not swerve) by warping its
//! time. With `w(t) = 1 - 3 x^2 + 2 x^3`, `x = t / T`, the path time runs
//! `tau(t) = t0 + integral of w`, and each axis follows `U(tau(t))`:
//!
//! ```text
//! u' = U'(tau) w        u'' = U''(tau) w^2 + U'(tau) w'
//! ```
//!
//! The stop time `T` is the shortest (within 25 %) for which the sampled
//! velocity stays within `v_max`, the acceleration within
//! [`STOP_ACCEL_FACTOR`] `* a_max` and the jerk within [`STOP_JERK_FACTOR`]
//! `* j_max`, starting from `2 |v| / a_max` of the fastest axis. The
//! factors exist because a time warp cannot respect the limits exactly when
//! the path is already at its acceleration or jerk limit at the moment of
//! the stop (the warp's own deceleration adds to the path's); the default
//! limits are well inside the simulated motors' capability, so the short
//! excess is safe, and it buys a stop in about `2 |v| / a_max` instead of
//! many times that.

use super::{MotionLimits, Setpoint, Trajectory};

/// How far above `a_max` a controlled stop may go, briefly.
pub const STOP_ACCEL_FACTOR: f64 = 1.5;
/// How far above `j_max` a controlled stop may go, briefly.
pub const STOP_JERK_FACTOR: f64 = 3.0;

/// A trajectory brought to a jerk-limited stop along its path.
#[derive(Debug, Clone)]
pub struct StoppingMove {
    inner: Trajectory,
    t0: f64,
    stop_time: f64,
}

impl StoppingMove {
    /// Stop `inner`, which is at time `t0` (s) of its own clock, within the
    /// axis `limits`.
    pub fn new(inner: Trajectory, t0: f64, limits: &MotionLimits) -> Self {
        let s = inner.sample(t0);
        let mut t = 0.02f64;
        for i in 0..3 {
            t = t.max(2.0 * s.v[i].abs() / limits.0[i].a_max);
            t = t.max((6.0 * s.v[i].abs() / limits.0[i].j_max).sqrt());
            t = t.max(4.5 * s.a[i].abs() / limits.0[i].j_max);
        }
        let mut mv = Self {
            inner,
            t0,
            stop_time: t,
        };
        for _ in 0..16 {
            if mv.within(limits) {
                break;
            }
            mv.stop_time *= 1.25;
        }
        mv
    }

    fn within(&self, limits: &MotionLimits) -> bool {
        let n = 200;
        let h = self.stop_time / n as f64;
        let mut prev = self.sample(0.0);
        for k in 1..=n + 1 {
            let s = self.sample(k as f64 * h);
            for i in 0..3 {
                let l = &limits.0[i];
                if s.v[i].abs() > l.v_max * 1.001
                    || s.a[i].abs() > l.a_max * STOP_ACCEL_FACTOR
                    || (s.a[i] - prev.a[i]).abs() > l.j_max * STOP_JERK_FACTOR * h
                {
                    return false;
                }
            }
            prev = s;
        }
        true
    }

    /// How long the stop takes (s).
    pub fn duration(&self) -> f64 {
        self.stop_time
    }

    /// The reference at time `t` (s) since the stop began.
    pub fn sample(&self, t: f64) -> Setpoint {
        let big_t = self.stop_time;
        let x = (t / big_t).clamp(0.0, 1.0);
        let w = 1.0 - 3.0 * x * x + 2.0 * x * x * x;
        let dw = (-6.0 * x + 6.0 * x * x) / big_t;
        let tau = self.t0 + big_t * (x - x * x * x + 0.5 * x * x * x * x);
        let s = self.inner.sample(tau);
        let mut out = Setpoint::at_rest(s.u);
        for i in 0..3 {
            out.v[i] = s.v[i] * w;
            out.a[i] = s.a[i] * w * w + s.v[i] * dw;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::super::JointMove;
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(100))]

        #[test]
        fn stop_stays_on_path_within_limits_and_ends_at_rest(
            to in proptest::array::uniform3(0.0f64..100.0),
            frac in 0.0f64..1.0,
        ) {
            let l = MotionLimits::default();
            let jm = JointMove::plan(&l, [5.0, 5.0, 5.0], to).unwrap();
            let t0 = frac * jm.duration();
            let st = StoppingMove::new(Trajectory::Joint(jm.clone()), t0, &l);
            let end = st.sample(st.duration());
            prop_assert_eq!(end.v, [0.0; 3]);
            prop_assert!(st.within(&l));
            // On the path: the end point is a point the move passes through,
            // between where it was and its target.
            for i in 0..3 {
                let a = jm.sample(t0).u[i];
                let b = to[i];
                let (lo, hi) = if a <= b { (a, b) } else { (b, a) };
                prop_assert!(end.u[i] >= lo - 1e-9 && end.u[i] <= hi + 1e-9);
            }
            // Continuity at the start of the stop.
            let s0 = st.sample(0.0);
            let j0 = jm.sample(t0);
            for i in 0..3 {
                prop_assert!((s0.u[i] - j0.u[i]).abs() < 1e-12);
                prop_assert!((s0.v[i] - j0.v[i]).abs() < 1e-9);
            }
        }
    }
}
