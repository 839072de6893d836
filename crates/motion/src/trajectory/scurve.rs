//! One axis, rest to rest: the time-optimal 7-segment jerk-limited
//! ("S-curve") profile in closed form.
//!
//! Phases (for a positive distance): jerk `+j`, `0`, `-j` while the
//! velocity rises to its peak, a cruise at the peak velocity, then the
//! mirror image `-j`, `0`, `+j`. With `tj` the jerk time, `ta` the whole
//! acceleration phase and `tv` the cruise, the duration is `2 ta + tv`.
//!
//! Three regimes, tried in order:
//! 1. `v_max` is reached (the cruise exists): `ta = v/a + a/j` (or
//!    `2 sqrt(v/j)` when `a_max` cannot be reached before `v_max`),
//!    `tv = (D - v ta) / v`.
//! 2. `a_max` is reached but not `v_max`: the peak velocity `vp` solves
//!    `vp (vp/a + a/j) = D`.
//! 3. Neither: `tj = cbrt(D / (2 j))`, duration `4 tj`.
//!
//! Each regime saturates the limits that bind, which is what makes the
//! profile time-optimal (the property tests compare it to a brute-force
//! search over the whole family of symmetric 7-segment profiles).

use serde::{Deserialize, Serialize};

/// Velocity, acceleration and jerk limits of one axis, in actuator space:
/// screw revolutions per second (rev/s), per second squared (rev/s^2) and
/// per second cubed (rev/s^3). Multiply by the mechanical gain `k` (mm/rev)
/// for the actuator's stroke rate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisLimits {
    /// Maximum speed (rev/s), > 0.
    pub v_max: f64,
    /// Maximum acceleration (rev/s^2), > 0.
    pub a_max: f64,
    /// Maximum jerk (rev/s^3), > 0.
    pub j_max: f64,
}

impl AxisLimits {
    /// Whether all three limits are finite and positive.
    pub fn is_valid(&self) -> bool {
        [self.v_max, self.a_max, self.j_max]
            .iter()
            .all(|x| x.is_finite() && *x > 0.0)
    }

    /// The same limits with time slowed by `s >= 1`: velocity / s,
    /// acceleration / s^2, jerk / s^3.
    pub fn time_scaled(&self, s: f64) -> Self {
        Self {
            v_max: self.v_max / s,
            a_max: self.a_max / (s * s),
            j_max: self.j_max / (s * s * s),
        }
    }
}

/// The minimal duration (s) of a rest-to-rest move of `distance` (either
/// sign) under `lim`, in closed form (no allocation, a few roots).
/// Returns 0 for a zero distance; limits must be valid (see
/// [`AxisLimits::is_valid`]).
#[inline]
pub fn scurve_duration(distance: f64, lim: &AxisLimits) -> f64 {
    let (tj, ta, tv) = phase_times(distance.abs(), lim);
    let _ = tj;
    2.0 * ta + tv
}

/// (tj, ta, tv) for a non-negative distance.
#[inline]
fn phase_times(d: f64, lim: &AxisLimits) -> (f64, f64, f64) {
    if d <= 0.0 || !d.is_finite() {
        return (0.0, 0.0, 0.0);
    }
    let (v, a, j) = (lim.v_max, lim.a_max, lim.j_max);
    // Acceleration phase that reaches v exactly.
    let (tj_v, ta_v) = if v * j >= a * a {
        (a / j, v / a + a / j)
    } else {
        let tj = (v / j).sqrt();
        (tj, 2.0 * tj)
    };
    let d_v = v * ta_v;
    if d >= d_v {
        return (tj_v, ta_v, (d - d_v) / v);
    }
    // v is not reached. Is a reached? The boundary peak velocity is a^2/j
    // with distance 2 a^3 / j^2.
    let d_a = 2.0 * a * a * a / (j * j);
    if d >= d_a {
        // vp^2 / a + vp a / j - d = 0
        let b = a / j;
        let vp = 0.5 * a * (-b + (b * b + 4.0 * d / a).sqrt());
        let ta = vp / a + a / j;
        (a / j, ta, 0.0)
    } else {
        let tj = (d / (2.0 * j)).cbrt();
        (tj, 2.0 * tj, 0.0)
    }
}

/// The kinematic state of one axis at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct AxisState {
    /// Position (rev, or the unit of the profile).
    pub p: f64,
    /// Velocity (per second).
    pub v: f64,
    /// Acceleration (per second squared).
    pub a: f64,
}

/// A planned rest-to-rest S-curve of one axis, optionally stretched in
/// time to last longer than its minimum (for synchronisation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SCurve {
    /// Start position.
    pub start: f64,
    /// Signed distance to travel.
    pub distance: f64,
    /// Jerk magnitude used (per second cubed, before stretching).
    jerk: f64,
    tj: f64,
    ta: f64,
    tv: f64,
    /// Time stretch factor >= 1 (1 = minimal time).
    stretch: f64,
    /// Duration after stretching (s), kept exactly as asked for.
    total: f64,
}

impl SCurve {
    /// The minimal-time profile from `start` over `distance` under `lim`.
    pub fn plan(start: f64, distance: f64, lim: &AxisLimits) -> Self {
        let (tj, ta, tv) = phase_times(distance.abs(), lim);
        Self {
            start,
            distance,
            jerk: lim.j_max,
            tj,
            ta,
            tv,
            stretch: 1.0,
            total: 2.0 * ta + tv,
        }
    }

    /// The same path stretched to last `duration` (>= its minimum): every
    /// velocity is divided by the stretch, accelerations by its square,
    /// jerks by its cube, so the limits still hold.
    pub fn stretched_to(mut self, duration: f64) -> Self {
        let own = self.min_duration();
        if own > 0.0 && duration > own {
            self.stretch = duration / own;
            self.total = duration;
        }
        self
    }

    /// The unstretched (minimal) duration (s).
    pub fn min_duration(&self) -> f64 {
        2.0 * self.ta + self.tv
    }

    /// The duration after stretching (s).
    pub fn duration(&self) -> f64 {
        self.total
    }

    /// End position.
    pub fn end(&self) -> f64 {
        self.start + self.distance
    }

    /// Peak jerk, acceleration and velocity actually used (after stretch).
    pub fn peaks(&self) -> AxisLimits {
        let s = self.stretch;
        let ap = self.jerk * self.tj;
        let vp = ap * (self.ta - self.tj);
        AxisLimits {
            v_max: vp / s,
            a_max: ap / (s * s),
            j_max: self.jerk / (s * s * s),
        }
    }

    /// Position, velocity and acceleration at time `t` (s) from the start;
    /// before 0 it is at the start, after the end at rest on the target.
    pub fn sample(&self, t: f64) -> AxisState {
        let s = self.stretch;
        let tt = t / s;
        if self.distance == 0.0 || tt <= 0.0 {
            return AxisState {
                p: self.start,
                v: 0.0,
                a: 0.0,
            };
        }
        if t >= self.duration() || tt >= self.min_duration() {
            return AxisState {
                p: self.end(),
                v: 0.0,
                a: 0.0,
            };
        }
        let sign = self.distance.signum();
        let j = self.jerk;
        let tc = self.ta - 2.0 * self.tj;
        let segs = [
            (self.tj, j),
            (tc, 0.0),
            (self.tj, -j),
            (self.tv, 0.0),
            (self.tj, -j),
            (tc, 0.0),
            (self.tj, j),
        ];
        let (mut p, mut v, mut a) = (0.0f64, 0.0f64, 0.0f64);
        let mut rem = tt;
        for (dt, jk) in segs {
            let h = rem.min(dt);
            p += v * h + a * h * h / 2.0 + jk * h * h * h / 6.0;
            v += a * h + jk * h * h / 2.0;
            a += jk * h;
            rem -= h;
            if rem <= 0.0 {
                break;
            }
        }
        AxisState {
            p: self.start + sign * p,
            v: sign * v / s,
            a: sign * a / (s * s),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn lim(v: f64, a: f64, j: f64) -> AxisLimits {
        AxisLimits {
            v_max: v,
            a_max: a,
            j_max: j,
        }
    }

    /// Brute force over the family of symmetric 7-segment profiles: jerk
    /// time tj in (0, a/j], constant-acceleration time tc >= 0, with the
    /// peak velocity j tj (tj + tc) <= v; the cruise fills the rest of the
    /// distance. Returns the smallest duration found: for each tj the best
    /// tc ([`best_over`] on a grid refined about its best point), and over
    /// tj the same. Searched one variable at a time: a grid refined in a box
    /// about the best (tj, tc) locked onto the wrong stretch of the valley
    /// of near-optimal profiles, which runs diagonally (a short move whose
    /// optimum has tc = 0 came out 1.2 % long, the saved case `a9ece224`).
    fn brute_force(d: f64, l: &AxisLimits, n: usize) -> f64 {
        let tj_max = l.a_max / l.j_max;
        // Upper bound of tc: the peak velocity reaching v, or the distance.
        let tc_max = (l.v_max / l.a_max).min((d / l.a_max).sqrt()) * 1.01;
        let best_tc = |tj: f64| best_over(0.0, tc_max, n, |tc| family(d, l, tj, tc));
        best_over(0.0, tj_max, n, |tj| (tj > 0.0).then(|| best_tc(tj)))
    }

    /// The smallest finite value of `f` over `[lo, hi]` on a grid of `n`
    /// steps, refined three times to 2 steps either side of the best point
    /// (infinite when `f` is nowhere finite).
    fn best_over(lo: f64, hi: f64, n: usize, f: impl Fn(f64) -> Option<f64>) -> f64 {
        let (mut lo, mut hi) = (lo, hi);
        let (mut best, mut at) = (f64::INFINITY, None);
        for _round in 0..4 {
            for i in 0..=n {
                let x = lo + (hi - lo) * i as f64 / n as f64;
                if let Some(t) = f(x).filter(|t| t.is_finite() && *t < best) {
                    best = t;
                    at = Some(x);
                }
            }
            let Some(x) = at else { break };
            let w = (hi - lo) * 2.0 / n as f64;
            (lo, hi) = ((x - w).max(lo), (x + w).min(hi));
        }
        best
    }

    /// Duration of the family member (tj, tc) that covers d, if feasible.
    fn family(d: f64, l: &AxisLimits, tj: f64, tc: f64) -> Option<f64> {
        let vp = l.j_max * tj * (tj + tc);
        if vp > l.v_max * (1.0 + 1e-12) || tj <= 0.0 {
            return None;
        }
        let ta = 2.0 * tj + tc;
        let d_acc = vp * ta; // accel + decel
        if d_acc > d {
            return None;
        }
        let tv = (d - d_acc) / vp;
        Some(2.0 * ta + tv)
    }

    #[test]
    fn known_case_reaches_all_limits() {
        let l = lim(10.0, 20.0, 100.0);
        // tj = 0.2, ta = 0.5 + 0.2 = 0.7, d_v = 7, d = 17 -> tv = 1.
        let t = scurve_duration(17.0, &l);
        assert!((t - 2.4).abs() < 1e-12, "{t}");
        let c = SCurve::plan(0.0, 17.0, &l);
        let pk = c.peaks();
        assert!((pk.v_max - 10.0).abs() < 1e-9 && (pk.a_max - 20.0).abs() < 1e-9);
        assert!((c.sample(1.2).v - 10.0).abs() < 1e-9);
        assert!((c.sample(1.2).p - 8.5).abs() < 1e-9);
    }

    #[test]
    fn zero_distance_is_instant() {
        let l = lim(1.0, 1.0, 1.0);
        assert_eq!(scurve_duration(0.0, &l), 0.0);
        let c = SCurve::plan(3.0, 0.0, &l);
        assert_eq!(c.sample(1.0).p, 3.0);
    }

    fn limits() -> impl Strategy<Value = AxisLimits> {
        (0.5f64..50.0, 1.0f64..500.0, 5.0f64..20000.0).prop_map(|(v, a, j)| lim(v, a, j))
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(300))]

        #[test]
        fn duration_is_minimal_against_brute_force(l in limits(), d in 0.01f64..80.0) {
            let t = scurve_duration(d, &l);
            let bf = brute_force(d, &l, 60);
            // Where the grid search finds no feasible profile at all (very
            // short moves with extreme acceleration limits) there is nothing
            // to compare against.
            prop_assume!(bf.is_finite());
            // The grid can only be as good as or worse than the optimum.
            prop_assert!(t <= bf * (1.0 + 1e-9), "closed form {t} > brute force {bf}");
            prop_assert!(bf <= t * 1.01 + 1e-6, "brute force {bf} far above {t}: grid too coarse?");
        }

        #[test]
        fn limits_hold_and_it_ends_at_rest_on_target(
            l in limits(), start in -50.0f64..50.0, d in -80.0f64..80.0, stretch in 1.0f64..3.0,
        ) {
            let c0 = SCurve::plan(start, d, &l);
            let c = c0.stretched_to(c0.min_duration() * stretch);
            let tt = c.duration();
            prop_assert!((tt - scurve_duration(d, &l) * stretch).abs() < 1e-9 * (1.0 + tt));
            let n = 400;
            let mut prev = c.sample(0.0);
            prop_assert_eq!(prev.p, start);
            for i in 1..=n {
                let t = tt * i as f64 / n as f64;
                let s = c.sample(t);
                prop_assert!(s.v.abs() <= l.v_max * (1.0 + 1e-9) + 1e-12, "v {} > {}", s.v, l.v_max);
                prop_assert!(s.a.abs() <= l.a_max * (1.0 + 1e-9) + 1e-12, "a {} > {}", s.a, l.a_max);
                let h = tt / n as f64;
                // Jerk between samples (finite difference of acceleration).
                prop_assert!((s.a - prev.a).abs() <= l.j_max * h * (1.0 + 1e-6) + 1e-9);
                // Monotone in the direction of travel.
                prop_assert!((s.p - prev.p) * d.signum() >= -1e-9);
                prev = s;
            }
            let end = c.sample(tt);
            prop_assert!((end.p - (start + d)).abs() < 1e-9 * (1.0 + d.abs()));
            prop_assert_eq!(end.v, 0.0);
            // Just before the end the state is continuous with rest.
            let near = c.sample(tt * (1.0 - 1e-9));
            prop_assert!((near.p - (start + d)).abs() < 1e-6 * (1.0 + d.abs()));
            prop_assert!(near.v.abs() < 1e-4 * l.v_max);
        }
    }
}
