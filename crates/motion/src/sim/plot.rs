//! A picture of the simulated axes: stroke, speed and current of each
//! actuator over an open-loop duty sequence that runs into the hard stop.

use std::path::Path;

use super::actuator::Actuator;
use super::SimConfig;

/// One sample of the response.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ResponseSample {
    /// Time (s).
    pub t: f64,
    /// Duty applied.
    pub duty: f64,
    /// Actuator stroke from u = 0 (mm).
    pub stroke_mm: f64,
    /// Actuator speed (mm/s).
    pub speed_mm_s: f64,
    /// Motor current (A).
    pub current_a: f64,
}

/// The duty sequence: full extension into the hard stop, rest, half-duty back, rest.
pub fn duty_at(t: f64) -> f64 {
    match t {
        t if t < 1.2 => 1.0,
        t if t < 1.4 => 0.0,
        t if t < 2.6 => -0.5,
        _ => 0.0,
    }
}

/// The open-loop response of axis `axis` (0-based) from 4 revolutions
/// below the top of its box, for 3 s (no board protection: it meets the
/// hard stop 1 revolution beyond the box and stalls).
pub fn response(cfg: &SimConfig, axis: usize) -> Vec<ResponseSample> {
    let i = axis.min(2);
    let p = cfg.actuators[i];
    let mut a = Actuator::new(p, cfg.robot.u_max[i] - 4.0);
    let dt = cfg.dt();
    let n = (3.0 / dt).round() as usize;
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        let t = k as f64 * dt;
        let d = duty_at(t);
        let before = a.pos_rev;
        a.step(dt, d);
        out.push(ResponseSample {
            t: t + dt,
            duty: d,
            stroke_mm: a.pos_rev * p.lead_mm,
            speed_mm_s: (a.pos_rev - before) / dt * p.lead_mm,
            current_a: a.current_a,
        });
    }
    out
}

/// Plot the responses of the three axes into a PNG.
pub fn plot_axes(cfg: &SimConfig, path: &Path) -> Result<(), String> {
    use plotters::prelude::*;
    let e = |x: &dyn std::fmt::Display| format!("{}: {x}", path.display());
    let data: Vec<Vec<ResponseSample>> = (0..3).map(|i| response(cfg, i)).collect();
    let root = BitMapBackend::new(path, (1000, 900)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let root = root
        .titled(
            "Simulated actuators (12 V DC motor, self-locking screw): duty +1 into the hard stop, 0, -0.5, 0",
            ("sans-serif", 18),
        )
        .map_err(|x| e(&x))?;
    let panels = root.split_evenly((3, 1));
    let colours = [RED, BLUE, GREEN];
    type Pick = fn(&ResponseSample) -> f64;
    let picks: [(&str, Pick); 3] = [
        ("stroke from u = 0 (mm)", |s| s.stroke_mm),
        ("speed (mm/s)", |s| s.speed_mm_s),
        ("motor current (A)", |s| s.current_a),
    ];
    for (panel, (label, pick)) in panels.iter().zip(picks) {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for s in data.iter().flatten() {
            lo = lo.min(pick(s));
            hi = hi.max(pick(s));
        }
        let pad = ((hi - lo) * 0.08).max(1e-3);
        let mut chart = ChartBuilder::on(panel)
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..3.0, (lo - pad)..(hi + pad))
            .map_err(|x| e(&x))?;
        chart
            .configure_mesh()
            .x_desc("time (s)")
            .y_desc(label)
            .label_style(("sans-serif", 16))
            .draw()
            .map_err(|x| e(&x))?;
        for (i, d) in data.iter().enumerate() {
            let c = colours[i];
            chart
                .draw_series(LineSeries::new(
                    d.iter().map(|s| (s.t, pick(s))),
                    c.stroke_width(2),
                ))
                .map_err(|x| e(&x))?
                .label(format!("joint {}", i + 1))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 16))
            .draw()
            .map_err(|x| e(&x))?;
    }
    root.present().map_err(|x| e(&x))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn response_reaches_no_load_speed_then_stalls_at_the_stop() {
        let cfg = SimConfig::reference();
        let r = response(&cfg, 0);
        let at = |t: f64| r.iter().find(|s| s.t >= t).copied().unwrap();
        let v = at(0.4).speed_mm_s;
        assert!(
            (v - cfg.actuators[0].no_load_speed_mm_s()).abs() < 1.0,
            "{v}"
        );
        // At the hard stop by 1.1 s: no motion, stall current.
        let s = at(1.1);
        assert!(s.speed_mm_s.abs() < 1e-9 && s.current_a > 5.9, "{s:?}");
        let hard = cfg.actuators[0].hard_max_rev * cfg.actuators[0].lead_mm;
        assert!((s.stroke_mm - hard).abs() < 1e-9);
        // Back at half duty, then at rest it stays put.
        assert!(at(2.0).speed_mm_s < -10.0);
        assert_eq!(at(2.8).stroke_mm, at(2.99).stroke_mm);
    }

    #[test]
    fn plot_writes_a_png() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("axes.png");
        plot_axes(&SimConfig::reference(), &p).unwrap();
        let bytes = std::fs::read(&p).unwrap();
        assert_eq!(&bytes[1..4], b"PNG");
    }
}
