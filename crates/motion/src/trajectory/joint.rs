//! Synchronised rest-to-rest moves of the three screws: each axis gets its
//! own minimal-time S-curve, then every axis is stretched in time to end
//! with the slowest one. Stretching by `s` divides velocity by `s`,
//! acceleration by `s^2` and jerk by `s^3`, so no limit can be exceeded,
//! and all axes start and stop together.

use super::scurve::SCurve;
use super::{MotionLimits, Setpoint, TrajectoryError};

/// A planned synchronised joint-space move.
#[derive(Debug, Clone, PartialEq)]
pub struct JointMove {
    curves: [SCurve; 3],
    duration: f64,
}

impl JointMove {
    /// Plan the move from `from` to `to` (rev) under `limits`.
    pub fn plan(
        limits: &MotionLimits,
        from: [f64; 3],
        to: [f64; 3],
    ) -> Result<Self, TrajectoryError> {
        limits.validate()?;
        for (i, (a, b)) in from.iter().zip(to.iter()).enumerate() {
            if !a.is_finite() {
                return Err(TrajectoryError::NotFinite(
                    ["from u1", "from u2", "from u3"][i],
                ));
            }
            if !b.is_finite() {
                return Err(TrajectoryError::NotFinite(["to u1", "to u2", "to u3"][i]));
            }
        }
        let curves = [0, 1, 2].map(|i| SCurve::plan(from[i], to[i] - from[i], &limits.0[i]));
        let duration = curves.iter().map(|c| c.min_duration()).fold(0.0, f64::max);
        Ok(Self {
            curves: curves.map(|c| c.stretched_to(duration)),
            duration,
        })
    }

    /// Duration (s), equal to [`super::move_duration`] for the same ends.
    pub fn duration(&self) -> f64 {
        self.duration
    }

    /// Start commands (rev).
    pub fn start(&self) -> [f64; 3] {
        self.curves.map(|c| c.start)
    }

    /// Target commands (rev).
    pub fn target(&self) -> [f64; 3] {
        self.curves.map(|c| c.end())
    }

    /// The per-axis curves (after stretching).
    pub fn curves(&self) -> &[SCurve; 3] {
        &self.curves
    }

    /// The reference at time `t` (s).
    pub fn sample(&self, t: f64) -> Setpoint {
        let s = self.curves.map(|c| c.sample(t));
        Setpoint {
            u: s.map(|x| x.p),
            v: s.map(|x| x.v),
            a: s.map(|x| x.a),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::{move_duration, AxisLimits};
    use super::*;
    use proptest::prelude::*;

    fn limits() -> impl Strategy<Value = MotionLimits> {
        proptest::array::uniform3((1.0f64..40.0, 5.0f64..300.0, 20.0f64..5000.0)).prop_map(|a| {
            MotionLimits(a.map(|(v, ac, j)| AxisLimits {
                v_max: v,
                a_max: ac,
                j_max: j,
            }))
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(300))]

        #[test]
        fn synchronised_within_limits_rest_to_rest(
            l in limits(),
            from in proptest::array::uniform3(0.0f64..100.0),
            to in proptest::array::uniform3(0.0f64..100.0),
        ) {
            let m = JointMove::plan(&l, from, to).unwrap();
            let t = m.duration();
            prop_assert_eq!(t, move_duration(&l, from, to));
            // Every axis ends exactly at the common end time.
            for c in m.curves() {
                if c.distance != 0.0 {
                    prop_assert!((c.duration() - t).abs() < 1e-9 * (1.0 + t));
                }
            }
            let s0 = m.sample(0.0);
            prop_assert_eq!(s0.u, from);
            prop_assert_eq!(s0.v, [0.0; 3]);
            let n = 300;
            let h = t / n as f64;
            let mut prev = s0;
            for k in 1..=n {
                let s = m.sample(k as f64 * h);
                for i in 0..3 {
                    prop_assert!(s.v[i].abs() <= l.0[i].v_max * (1.0 + 1e-9));
                    prop_assert!(s.a[i].abs() <= l.0[i].a_max * (1.0 + 1e-9));
                    prop_assert!((s.a[i] - prev.a[i]).abs() <= l.0[i].j_max * h * (1.0 + 1e-6) + 1e-9);
                }
                prev = s;
            }
            let e = m.sample(t);
            for i in 0..3 {
                prop_assert!((e.u[i] - to[i]).abs() < 1e-9 * (1.0 + to[i].abs()));
                prop_assert_eq!(e.v[i], 0.0);
                prop_assert_eq!(e.a[i], 0.0);
            }
            // Synchronised: no axis is at rest on its target early, unless it does not move.
            if t > 0.0 {
                let late = m.sample(0.9 * t);
                for i in 0..3 {
                    if (to[i] - from[i]).abs() > 1e-6 {
                        prop_assert!(late.v[i] != 0.0, "axis {} stopped before the end", i);
                    }
                }
            }
        }
    }

    #[test]
    fn nan_is_refused_by_name() {
        let err = JointMove::plan(&MotionLimits::default(), [0.0; 3], [0.0, f64::NAN, 0.0])
            .unwrap_err()
            .to_string();
        assert!(err.contains("to u2"), "{err}");
    }
}
