//! Step-response plot: position and reference, and PWM duty, against time.

use std::path::Path;

use super::engine::TraceSample;
use super::metrics::StepMetrics;

/// Draw the step response of `axis` (0-based) to a PNG: the measured
/// position (and the true one when known, from the simulator), the
/// reference, and the PWM duty below. Positions in mm of actuator stroke
/// (revolutions times `k`).
pub fn plot_step(
    path: &Path,
    trace: &[TraceSample],
    truth: Option<&[(f64, f64)]>,
    axis: usize,
    k: f64,
    t_step: f64,
    m: &StepMetrics,
) -> Result<(), String> {
    use plotters::prelude::*;
    let e = |x: &dyn std::fmt::Display| format!("cannot draw {}: {x}", path.display());
    if trace.is_empty() {
        return Err(format!("cannot draw {}: no samples", path.display()));
    }
    let root = BitMapBackend::new(path, (1400, 900)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let (top, bottom) = root.split_vertically(560);
    let t0 = trace[0].t;
    let t1 = trace[trace.len() - 1].t;
    let ts = |t: f64| t - t_step;
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for s in trace {
        for v in [s.u[axis], s.reference[axis]] {
            lo = lo.min(v * k);
            hi = hi.max(v * k);
        }
    }
    let pad = ((hi - lo) * 0.08).max(0.5);
    let mut chart = ChartBuilder::on(&top)
        .caption(
            format!(
                "Step response, axis u{}: {:.1} mm; rise {:.3} s, overshoot {:.2} %, settling (+-{} mm) {:.3} s, steady-state error {:.3} mm",
                axis + 1,
                m.step_mm,
                m.rise_time_s,
                m.overshoot_pct,
                m.band_mm,
                m.settling_time_s,
                m.steady_state_error_mm
            ),
            ("sans-serif", 20),
        )
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(80)
        .build_cartesian_2d(ts(t0)..ts(t1), (lo - pad)..(hi + pad))
        .map_err(|x| e(&x))?;
    chart
        .configure_mesh()
        .x_desc("time since the step (s)")
        .y_desc("actuator stroke (mm)")
        .label_style(("sans-serif", 16))
        .draw()
        .map_err(|x| e(&x))?;
    chart
        .draw_series(LineSeries::new(
            trace.iter().map(|s| (ts(s.t), s.reference[axis] * k)),
            BLACK.stroke_width(2),
        ))
        .map_err(|x| e(&x))?
        .label("command (reference)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2)));
    chart
        .draw_series(LineSeries::new(
            trace
                .iter()
                .filter(|s| s.fresh)
                .map(|s| (ts(s.t), s.u[axis] * k)),
            BLUE.stroke_width(2),
        ))
        .map_err(|x| e(&x))?
        .label("position (measured)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE.stroke_width(2)));
    if let Some(tr) = truth {
        chart
            .draw_series(LineSeries::new(
                tr.iter().map(|&(t, u)| (ts(t), u * k)),
                RED.mix(0.7),
            ))
            .map_err(|x| e(&x))?
            .label("position (simulator truth)")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED.mix(0.7)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 16))
        .position(SeriesLabelPosition::LowerRight)
        .draw()
        .map_err(|x| e(&x))?;
    let mut pwm = ChartBuilder::on(&bottom)
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(80)
        .build_cartesian_2d(ts(t0)..ts(t1), -1.05f64..1.05f64)
        .map_err(|x| e(&x))?;
    pwm.configure_mesh()
        .x_desc("time since the step (s)")
        .y_desc("PWM duty")
        .label_style(("sans-serif", 16))
        .draw()
        .map_err(|x| e(&x))?;
    pwm.draw_series(LineSeries::new(
        trace.iter().map(|s| (ts(s.t), s.pwm[axis])),
        GREEN.stroke_width(2),
    ))
    .map_err(|x| e(&x))?;
    root.present().map_err(|x| e(&x))?;
    Ok(())
}
