//! Figures of merit from a recorded trace: step-response metrics and
//! following-error statistics.

use serde::Serialize;

use super::engine::TraceSample;

/// Step-response metrics of one axis, in mm of actuator stroke (the axis's
/// revolutions times its mechanical gain k).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StepMetrics {
    /// Step size (mm).
    pub step_mm: f64,
    /// 10 % to 90 % rise time (s); NaN if never reached.
    pub rise_time_s: f64,
    /// Overshoot beyond the target, percent of the step.
    pub overshoot_pct: f64,
    /// Time from the step until the position stays within the band (s);
    /// NaN if it never settles.
    pub settling_time_s: f64,
    /// The settling band (+- mm).
    pub band_mm: f64,
    /// Mean |target - position| over the last `tail_s` of the record (mm).
    pub steady_state_error_mm: f64,
    /// Length of that tail (s).
    pub tail_s: f64,
}

/// The (time, measured position) points of `axis` (0-based) in a trace.
pub fn axis_points(trace: &[TraceSample], axis: usize) -> Vec<(f64, f64)> {
    trace
        .iter()
        .filter(|s| s.fresh)
        .map(|s| (s.t, s.u[axis]))
        .collect()
}

/// What a step was: from and to (rev), at which board time (s), on an
/// axis of mechanical gain `k` (mm/rev).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepSpec {
    /// Start position (rev).
    pub from: f64,
    /// Target (rev).
    pub to: f64,
    /// Board time of the step (s).
    pub t_step: f64,
    /// Mechanical gain (mm/rev).
    pub k: f64,
    /// Settling band (+- mm).
    pub band_mm: f64,
    /// Tail over which the steady-state error is averaged (s).
    pub tail_s: f64,
}

/// Step metrics from (time, position) points.
pub fn step_metrics(points: &[(f64, f64)], spec: &StepSpec) -> StepMetrics {
    let StepSpec {
        from,
        to,
        t_step,
        k,
        band_mm,
        tail_s,
    } = *spec;
    let pts: Vec<(f64, f64)> = points
        .iter()
        .filter(|p| p.0 >= t_step)
        .map(|p| (p.0 - t_step, p.1))
        .collect();
    let d = to - from;
    let frac = |u: f64| if d != 0.0 { (u - from) / d } else { 1.0 };
    let t10 = pts.iter().find(|p| frac(p.1) >= 0.1).map(|p| p.0);
    let t90 = pts.iter().find(|p| frac(p.1) >= 0.9).map(|p| p.0);
    let rise = match (t10, t90) {
        (Some(a), Some(b)) => b - a,
        _ => f64::NAN,
    };
    let peak = pts
        .iter()
        .map(|p| frac(p.1))
        .fold(f64::NEG_INFINITY, f64::max);
    let overshoot = ((peak - 1.0) * 100.0).max(0.0);
    let band_rev = band_mm / k;
    let mut settle = f64::NAN;
    for (i, p) in pts.iter().enumerate().rev() {
        if (p.1 - to).abs() > band_rev {
            settle = pts.get(i + 1).map(|q| q.0).unwrap_or(f64::NAN);
            break;
        }
        if i == 0 {
            settle = 0.0;
        }
    }
    let t_end = pts.last().map(|p| p.0).unwrap_or(0.0);
    let tail: Vec<f64> = pts
        .iter()
        .filter(|p| p.0 >= t_end - tail_s)
        .map(|p| (to - p.1).abs() * k)
        .collect();
    let _ = &pts;
    let sse = if tail.is_empty() {
        f64::NAN
    } else {
        tail.iter().sum::<f64>() / tail.len() as f64
    };
    StepMetrics {
        step_mm: d.abs() * k,
        rise_time_s: rise,
        overshoot_pct: overshoot,
        settling_time_s: settle,
        band_mm,
        steady_state_error_mm: sse,
        tail_s,
    }
}

/// (RMS, max) of the tool-centre-point following error over the samples
/// with a fresh status (mm).
pub fn following_error_stats(trace: &[TraceSample]) -> (f64, f64) {
    let v: Vec<f64> = trace.iter().filter(|s| s.fresh).map(|s| s.fe_mm).collect();
    if v.is_empty() {
        return (0.0, 0.0);
    }
    let rms = (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
    (rms, v.iter().cloned().fold(0.0, f64::max))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_order_step_has_known_metrics() {
        // u = 1 - exp(-t / tau): rise 10-90 % = tau ln 9, no overshoot.
        let tau = 0.1;
        let pts: Vec<(f64, f64)> = (0..2000)
            .map(|i| {
                let t = i as f64 * 0.001;
                (t, 1.0 - (-t / tau).exp())
            })
            .collect();
        let m = step_metrics(
            &pts,
            &StepSpec {
                from: 0.0,
                to: 1.0,
                t_step: 0.0,
                k: 4.0,
                band_mm: 0.2,
                tail_s: 0.5,
            },
        );
        assert!((m.rise_time_s - tau * 9f64.ln()).abs() < 0.003, "{m:?}");
        assert_eq!(m.overshoot_pct, 0.0);
        // within 0.05 rev (0.2 mm / 4) when exp(-t/tau) < 0.05: t = tau ln 20.
        assert!(
            (m.settling_time_s - tau * 20f64.ln()).abs() < 0.003,
            "{m:?}"
        );
        assert!(m.steady_state_error_mm < 1e-3);
    }
}
