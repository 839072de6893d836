//! The workspace W = F(Omega): the image of the command box under the
//! forward chain, sampled on a grid, with its extents, the area of its
//! horizontal footprint, and a picture like the paper's Fig. 6 (top view in
//! the y-z plane, side view in the z-x plane, dimensions annotated).
//!
//! y and z do not depend on u3 and x depends on u3 alone, so the footprint
//! is the image of the (u1, u2) rectangle. On the linkages' branches the map
//! (u1, u2) -> (y, z) is one-to-one (theta2 fixes y, then d1 moves z), so
//! the footprint's area is the shoelace area of the image of the
//! rectangle's boundary.

use std::path::Path;

use serde::Serialize;

use crate::kinematics::KinematicsError;
use crate::robot::{RobotModel, ToolOffset};

/// Why a workspace plot could not be written.
#[derive(Debug, thiserror::Error)]
pub enum WorkspaceError {
    /// Drawing or encoding the PNG failed.
    #[error("plot {path}: {message}")]
    Plot {
        /// The file.
        path: String,
        /// The cause.
        message: String,
    },
}

/// A sampled workspace.
#[derive(Debug, Clone)]
pub struct Workspace {
    /// Samples per command axis.
    pub samples: usize,
    /// Boundary of the horizontal footprint, (y, z) in mm, counter-clockwise
    /// in the commands (u2 = min, u1 = max, u2 = max, u1 = min).
    pub boundary: Vec<(f64, f64)>,
    /// Lines of constant u1 (one per sample of u1), (y, z) points along u2.
    pub iso_u1: Vec<Vec<(f64, f64)>>,
    /// Lines of constant u2 (one per sample of u2), (y, z) points along u1.
    pub iso_u2: Vec<Vec<(f64, f64)>>,
    /// Every sampled point (x at u3 = u_min[2] and u_max[2] only matters
    /// for the x range).
    pub points: Vec<(f64, f64)>,
    /// [min, max] of x (mm), over u3's range.
    pub x_range: [f64; 2],
    /// [min, max] of y (mm).
    pub y_range: [f64; 2],
    /// [min, max] of z (mm).
    pub z_range: [f64; 2],
    /// [min, max] of d1 (mm).
    pub d1_range: [f64; 2],
    /// [min, max] of theta2 (deg).
    pub theta2_range_deg: [f64; 2],
    /// [min, max] of d3 (mm).
    pub d3_range: [f64; 2],
    /// Area of the horizontal footprint (mm^2).
    pub footprint_area_mm2: f64,
    /// Link-2 length a2 of the robot sampled (mm).
    pub a2_mm: f64,
}

/// The workspace's numbers, for `--json` and the text report.
#[derive(Debug, Clone, Serialize)]
pub struct WorkspaceSummary {
    /// Samples per command axis.
    pub samples: usize,
    /// [min, max] of x (mm).
    pub x_range: [f64; 2],
    /// [min, max] of y (mm).
    pub y_range: [f64; 2],
    /// [min, max] of z (mm).
    pub z_range: [f64; 2],
    /// Extent along x (mm): the vertical stroke.
    pub x_extent_mm: f64,
    /// Extent along y (mm): along the belt.
    pub y_extent_mm: f64,
    /// Extent along z (mm): across the belt.
    pub z_extent_mm: f64,
    /// [min, max] of d1 (mm).
    pub d1_range: [f64; 2],
    /// d1 stroke (mm).
    pub d1_stroke_mm: f64,
    /// [min, max] of theta2 (deg).
    pub theta2_range_deg: [f64; 2],
    /// [min, max] of d3 (mm).
    pub d3_range: [f64; 2],
    /// Link-2 length a2 (mm).
    pub a2_mm: f64,
    /// Horizontal footprint area (mm^2).
    pub footprint_area_mm2: f64,
    /// Horizontal footprint area (m^2).
    pub footprint_area_m2: f64,
    /// Working volume (footprint times vertical stroke, m^3).
    pub volume_m3: f64,
}

impl WorkspaceSummary {
    /// A readable multi-line report.
    pub fn text(&self) -> String {
        format!(
            "workspace W = F(Omega), {n} x {n} samples of (u1, u2)\n\
             x (up)           {:>9.1} .. {:>9.1} mm   extent {:>7.1} mm (d3 stroke)\n\
             y (along belt)   {:>9.1} .. {:>9.1} mm   extent {:>7.1} mm\n\
             z (across belt)  {:>9.1} .. {:>9.1} mm   extent {:>7.1} mm\n\
             d1               {:>9.1} .. {:>9.1} mm   stroke {:>7.1} mm\n\
             theta2           {:>9.2} .. {:>9.2} deg  swing  {:>7.2} deg\n\
             a2 {:.1} mm; footprint {:.4} m^2; volume {:.4} m^3\n",
            self.x_range[0],
            self.x_range[1],
            self.x_extent_mm,
            self.y_range[0],
            self.y_range[1],
            self.y_extent_mm,
            self.z_range[0],
            self.z_range[1],
            self.z_extent_mm,
            self.d1_range[0],
            self.d1_range[1],
            self.d1_stroke_mm,
            self.theta2_range_deg[0],
            self.theta2_range_deg[1],
            self.theta2_range_deg[1] - self.theta2_range_deg[0],
            self.a2_mm,
            self.footprint_area_m2,
            self.volume_m3,
            n = self.samples
        )
    }
}

fn lerp(lo: f64, hi: f64, i: usize, n: usize) -> f64 {
    lo + (hi - lo) * i as f64 / (n - 1) as f64
}

fn grow(r: &mut [f64; 2], v: f64) {
    r[0] = r[0].min(v);
    r[1] = r[1].max(v);
}

/// Sample W over the command box with `samples` points per axis (at least
/// 3); the boundary is sampled four times as densely.
pub fn sample(
    robot: &RobotModel,
    tool: &ToolOffset,
    samples: usize,
) -> Result<Workspace, KinematicsError> {
    let n = samples.max(3);
    let (lo, hi) = (robot.u_min, robot.u_max);
    let yz = |u1: f64, u2: f64| -> Result<(f64, f64), KinematicsError> {
        let p = robot.fk([u1, u2, lo[2]], tool)?;
        Ok((p.position.y, p.position.z))
    };
    let empty = [f64::INFINITY, f64::NEG_INFINITY];
    let (mut y_range, mut z_range, mut d1_range, mut th_range) = (empty, empty, empty, empty);
    let mut points = Vec::with_capacity(n * n);
    let mut iso_u1 = Vec::with_capacity(n);
    for i in 0..n {
        let u1 = lerp(lo[0], hi[0], i, n);
        let mut line = Vec::with_capacity(n);
        for j in 0..n {
            let u2 = lerp(lo[1], hi[1], j, n);
            let p = robot.fk([u1, u2, lo[2]], tool)?;
            grow(&mut d1_range, p.joints.d1);
            grow(&mut th_range, p.joints.theta2.to_degrees());
            let q = (p.position.y, p.position.z);
            grow(&mut y_range, q.0);
            grow(&mut z_range, q.1);
            points.push(q);
            line.push(q);
        }
        iso_u1.push(line);
    }
    let iso_u2: Vec<Vec<(f64, f64)>> = (0..n)
        .map(|j| (0..n).map(|i| iso_u1[i][j]).collect())
        .collect();
    let m = 4 * n;
    let mut boundary = Vec::with_capacity(4 * m);
    for i in 0..m - 1 {
        boundary.push(yz(lerp(lo[0], hi[0], i, m), lo[1])?);
    }
    for j in 0..m - 1 {
        boundary.push(yz(hi[0], lerp(lo[1], hi[1], j, m))?);
    }
    for i in (1..m).rev() {
        boundary.push(yz(lerp(lo[0], hi[0], i, m), hi[1])?);
    }
    for j in (1..m).rev() {
        boundary.push(yz(lo[0], lerp(lo[1], hi[1], j, m))?);
    }
    for q in &boundary {
        grow(&mut y_range, q.0);
        grow(&mut z_range, q.1);
    }
    let area = shoelace(&boundary).abs();
    let x_a = robot.fk([lo[0], lo[1], lo[2]], tool)?.position.x;
    let x_b = robot.fk([lo[0], lo[1], hi[2]], tool)?.position.x;
    Ok(Workspace {
        samples: n,
        boundary,
        iso_u1,
        iso_u2,
        points,
        // `+ 0.0` turns -0.0 (x = -d3 at d3 = 0) into 0.0 for the reports.
        x_range: [x_a.min(x_b) + 0.0, x_a.max(x_b) + 0.0],
        y_range,
        z_range,
        d1_range,
        theta2_range_deg: th_range,
        d3_range: [robot.k3 * lo[2], robot.k3 * hi[2]],
        footprint_area_mm2: area,
        a2_mm: robot.a2,
    })
}

/// Signed area of a closed polygon given as (y, z) points.
pub fn shoelace(poly: &[(f64, f64)]) -> f64 {
    let n = poly.len();
    let mut s = 0.0;
    for i in 0..n {
        let (a, b) = (poly[i], poly[(i + 1) % n]);
        s += a.0 * b.1 - b.0 * a.1;
    }
    0.5 * s
}

impl Workspace {
    /// The numbers of the workspace.
    pub fn summary(&self) -> WorkspaceSummary {
        let x_extent = self.x_range[1] - self.x_range[0];
        WorkspaceSummary {
            samples: self.samples,
            x_range: self.x_range,
            y_range: self.y_range,
            z_range: self.z_range,
            x_extent_mm: x_extent,
            y_extent_mm: self.y_range[1] - self.y_range[0],
            z_extent_mm: self.z_range[1] - self.z_range[0],
            d1_range: self.d1_range,
            d1_stroke_mm: self.d1_range[1] - self.d1_range[0],
            theta2_range_deg: self.theta2_range_deg,
            d3_range: self.d3_range,
            a2_mm: self.a2_mm,
            footprint_area_mm2: self.footprint_area_mm2,
            footprint_area_m2: self.footprint_area_mm2 * 1e-6,
            volume_m3: self.footprint_area_mm2 * x_extent * 1e-9,
        }
    }

    /// Whether a horizontal point (y, z) lies inside the footprint
    /// (even-odd rule on the sampled boundary).
    pub fn contains(&self, y: f64, z: f64) -> bool {
        let poly = &self.boundary;
        let mut inside = false;
        let n = poly.len();
        let mut j = n - 1;
        for i in 0..n {
            let (yi, zi) = poly[i];
            let (yj, zj) = poly[j];
            if (zi > z) != (zj > z) && y < (yj - yi) * (z - zi) / (zj - zi) + yi {
                inside = !inside;
            }
            j = i;
        }
        inside
    }
}

/// Draw the top view (y-z plane: the footprint with lines of constant u1
/// and u2, the d1 stroke, the extent along the belt, link 2) and the side
/// view (z-x plane: the vertical stroke) into a PNG.
pub fn plot(
    robot: &RobotModel,
    tool: &ToolOffset,
    ws: &Workspace,
    path: &Path,
) -> Result<(), WorkspaceError> {
    draw(robot, tool, ws, path).map_err(|message| WorkspaceError::Plot {
        path: path.display().to_string(),
        message,
    })
}

fn draw(robot: &RobotModel, tool: &ToolOffset, ws: &Workspace, path: &Path) -> Result<(), String> {
    use plotters::prelude::*;
    let e = |x: &dyn std::fmt::Display| x.to_string();
    let (w, h) = (1600u32, 1100u32);
    let root = BitMapBackend::new(path, (w, h)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let (top, side) = root.split_vertically(680);
    let s = ws.summary();
    let pad = 160.0;
    let (z_lo, z_hi) = (s.z_range[0] - pad, s.z_range[1] + pad);
    let (y_lo, y_hi) = (s.y_range[0] - pad, s.y_range[1] + pad);

    // Top view: z across (horizontal axis), y along the belt (vertical).
    let mut chart = ChartBuilder::on(&top)
        .caption(
            "Workspace, top view (y-z plane): footprint of W = F(Omega)",
            ("sans-serif", 28),
        )
        .margin(18)
        .x_label_area_size(50)
        .y_label_area_size(85)
        .build_cartesian_2d(z_lo..z_hi, y_lo..y_hi)
        .map_err(|x| e(&x))?;
    chart
        .configure_mesh()
        .x_desc("z across the belt (mm)")
        .y_desc("y along the belt (mm)")
        .label_style(("sans-serif", 18))
        .axis_desc_style(("sans-serif", 20))
        .light_line_style(WHITE.mix(0.0))
        .draw()
        .map_err(|x| e(&x))?;
    let fill: Vec<(f64, f64)> = ws.boundary.iter().map(|&(y, z)| (z, y)).collect();
    chart
        .draw_series(std::iter::once(Polygon::new(fill.clone(), GREEN.mix(0.15))))
        .map_err(|x| e(&x))?;
    let step = (ws.samples / 10).max(1);
    for (k, line) in ws.iso_u1.iter().enumerate() {
        if k % step == 0 || k + 1 == ws.iso_u1.len() {
            chart
                .draw_series(LineSeries::new(
                    line.iter().map(|&(y, z)| (z, y)),
                    BLUE.mix(0.35),
                ))
                .map_err(|x| e(&x))?;
        }
    }
    for (k, line) in ws.iso_u2.iter().enumerate() {
        if k % step == 0 || k + 1 == ws.iso_u2.len() {
            chart
                .draw_series(LineSeries::new(
                    line.iter().map(|&(y, z)| (z, y)),
                    RED.mix(0.35),
                ))
                .map_err(|x| e(&x))?;
        }
    }
    let mut closed = fill.clone();
    closed.push(fill[0]);
    chart
        .draw_series(LineSeries::new(closed, BLACK.stroke_width(2)))
        .map_err(|x| e(&x))?;
    let font = ("sans-serif", 20).into_font();
    let dark = RGBColor(30, 30, 30);
    // d1 stroke along z: at constant theta2 the footprint is exactly the
    // d1 stroke wide; drawn along the edge u2 = u_max, just below it.
    let edge = |u1: f64| robot.fk([u1, robot.u_max[1], robot.u_min[2]], tool);
    if let (Ok(pa), Ok(pb)) = (edge(robot.u_min[0]), edge(robot.u_max[0])) {
        let yb = pa.position.y - 55.0;
        dimension(
            &mut chart,
            (pa.position.z, yb),
            (pb.position.z, yb),
            &format!("d1 stroke {:.0} mm, joint 1 pantograph", s.d1_stroke_mm),
            &font,
            dark,
        )?;
    }
    // total extent across, above.
    let yt = s.y_range[1] + 70.0;
    dimension(
        &mut chart,
        (s.z_range[0], yt),
        (s.z_range[1], yt),
        &format!("{:.0} mm across the belt", s.z_extent_mm),
        &font,
        dark,
    )?;
    // extent along the belt, left of the footprint.
    let zl = s.z_range[0] - 60.0;
    dimension(
        &mut chart,
        (zl, s.y_range[0]),
        (zl, s.y_range[1]),
        "",
        &font,
        dark,
    )?;
    chart
        .draw_series(std::iter::once(Text::new(
            format!("{:.0} mm along", s.y_extent_mm),
            (zl + 15.0, 0.5 * (s.y_range[0] + s.y_range[1])),
            font.clone().color(&dark),
        )))
        .map_err(|x| e(&x))?;
    // Link 2 drawn at mid stroke and mid swing: from the joint-2 axis to the flange.
    let mid = [
        0.5 * (robot.u_min[0] + robot.u_max[0]),
        0.5 * (robot.u_min[1] + robot.u_max[1]),
        robot.u_min[2],
    ];
    if let Ok(p) = robot.fk(mid, tool) {
        let axis = (p.joints.d1 + robot.z0, robot.y0);
        let (sn, cs) = p.joints.theta2.sin_cos();
        let flange = (axis.0 + robot.a2 * sn, axis.1 + robot.a2 * cs);
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![axis, flange],
                BLACK.stroke_width(4),
            )))
            .map_err(|x| e(&x))?;
        chart
            .draw_series([
                Circle::new(axis, 7, BLACK.filled()),
                Circle::new(flange, 6, RED.filled()),
            ])
            .map_err(|x| e(&x))?;
        chart
            .draw_series(std::iter::once(Text::new(
                format!("link 2, a2 = {:.0} mm", robot.a2),
                (axis.0 - 40.0, axis.1 - 25.0),
                font.clone().color(&BLACK),
            )))
            .map_err(|x| e(&x))?;
    }
    chart
        .draw_series(std::iter::once(Text::new(
            format!(
                "theta2 {:.1}..{:.1} deg; footprint {:.3} m^2; blue: constant u1, red: constant u2",
                s.theta2_range_deg[0], s.theta2_range_deg[1], s.footprint_area_m2
            ),
            (z_lo + 20.0, y_hi - 25.0),
            ("sans-serif", 18).into_font().color(&dark),
        )))
        .map_err(|x| e(&x))?;

    // Side view: z across (horizontal), x up (vertical).
    let (x_lo, x_hi) = (s.x_range[0] - 120.0, s.x_range[1] + 140.0);
    let mut side_chart = ChartBuilder::on(&side)
        .caption(
            "Side view (z-x plane): vertical stroke of the tool axis",
            ("sans-serif", 26),
        )
        .margin(18)
        .x_label_area_size(50)
        .y_label_area_size(85)
        .build_cartesian_2d(z_lo..z_hi, x_lo..x_hi)
        .map_err(|x| e(&x))?;
    side_chart
        .configure_mesh()
        .x_desc("z across the belt (mm)")
        .y_desc("x up (mm)")
        .label_style(("sans-serif", 18))
        .axis_desc_style(("sans-serif", 20))
        .light_line_style(WHITE.mix(0.0))
        .draw()
        .map_err(|x| e(&x))?;
    side_chart
        .draw_series(std::iter::once(Rectangle::new(
            [(s.z_range[0], s.x_range[0]), (s.z_range[1], s.x_range[1])],
            GREEN.mix(0.15).filled(),
        )))
        .map_err(|x| e(&x))?;
    side_chart
        .draw_series(std::iter::once(Rectangle::new(
            [(s.z_range[0], s.x_range[0]), (s.z_range[1], s.x_range[1])],
            BLACK.stroke_width(2),
        )))
        .map_err(|x| e(&x))?;
    let zr = s.z_range[1] + 60.0;
    dimension(
        &mut side_chart,
        (zr, s.x_range[0]),
        (zr, s.x_range[1]),
        "",
        &font,
        dark,
    )?;
    side_chart
        .draw_series(std::iter::once(Text::new(
            format!("d3 {:.0} mm", s.x_extent_mm),
            (zr - 150.0, 0.5 * (s.x_range[0] + s.x_range[1])),
            font.clone().color(&dark),
        )))
        .map_err(|x| e(&x))?;
    dimension(
        &mut side_chart,
        (s.z_range[0], s.x_range[1] + 60.0),
        (s.z_range[1], s.x_range[1] + 60.0),
        &format!("{:.0} mm across", s.z_extent_mm),
        &font,
        dark,
    )?;
    root.present().map_err(|x| e(&x))?;
    Ok(())
}

/// A dimension line with arrow heads between two points, labelled at its
/// middle (just above it).
fn dimension<DB: plotters::prelude::DrawingBackend>(
    chart: &mut plotters::prelude::ChartContext<
        '_,
        DB,
        plotters::prelude::Cartesian2d<
            plotters::coord::types::RangedCoordf64,
            plotters::coord::types::RangedCoordf64,
        >,
    >,
    a: (f64, f64),
    b: (f64, f64),
    label: &str,
    font: &plotters::style::FontDesc<'_>,
    color: plotters::style::RGBColor,
) -> Result<(), String> {
    use plotters::prelude::*;
    let e = |x: &dyn std::fmt::Display| x.to_string();
    chart
        .draw_series(std::iter::once(PathElement::new(
            vec![a, b],
            color.stroke_width(2),
        )))
        .map_err(|x| e(&x))?;
    // Pixels per data unit on each axis (y pixels grow downwards).
    let p0 = chart.backend_coord(&a);
    let px = chart.backend_coord(&(a.0 + 100.0, a.1));
    let py = chart.backend_coord(&(a.0, a.1 + 100.0));
    let sx = (px.0 - p0.0) as f64 / 100.0;
    let sy = (py.1 - p0.1) as f64 / 100.0;
    if sx == 0.0 || sy == 0.0 {
        return Ok(());
    }
    // Direction in pixel space.
    let (dx, dy) = ((b.0 - a.0) * sx, (b.1 - a.1) * sy);
    let len = dx.hypot(dy).max(1e-9);
    let (ux, uy) = (dx / len, dy / len);
    let head = |tip: (f64, f64), dir: f64| -> Vec<(f64, f64)> {
        let back = (-dir * 16.0 * ux, -dir * 16.0 * uy);
        let side = (-uy * 6.0, ux * 6.0);
        let to_data = |p: (f64, f64)| (tip.0 + p.0 / sx, tip.1 + p.1 / sy);
        vec![
            tip,
            to_data((back.0 + side.0, back.1 + side.1)),
            to_data((back.0 - side.0, back.1 - side.1)),
        ]
    };
    chart
        .draw_series([
            Polygon::new(head(b, 1.0), color.filled()),
            Polygon::new(head(a, -1.0), color.filled()),
        ])
        .map_err(|x| e(&x))?;
    if !label.is_empty() {
        let mid = (0.5 * (a.0 + b.0), 0.5 * (a.1 + b.1));
        let half = label.len() as f64 * 4.8;
        let at = (mid.0 - half / sx, mid.1 + (-28.0) / sy);
        chart
            .draw_series(std::iter::once(Text::new(
                label.to_string(),
                at,
                font.clone().color(&color),
            )))
            .map_err(|x| e(&x))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nominal_extents_match_fig_6() {
        let m = RobotModel::nominal();
        let ws = sample(&m, &ToolOffset::default(), 41).unwrap();
        let s = ws.summary();
        assert!((s.d1_stroke_mm - 1680.0).abs() < 1.0, "{}", s.d1_stroke_mm);
        assert!((s.x_extent_mm - 400.0).abs() < 1e-9);
        // Along the belt: a2 (cos th_lo - cos th_hi), the "560-ish" of Fig. 6.
        assert!(
            s.y_extent_mm > 550.0 && s.y_extent_mm < 620.0,
            "{}",
            s.y_extent_mm
        );
    }

    #[test]
    fn footprint_area_matches_the_closed_form() {
        // For each theta2 the z extent is the d1 stroke, and y = a2 cos(theta2)
        // is monotonic on the swing: area = stroke * (y_max - y_min).
        let m = RobotModel::nominal();
        let ws = sample(&m, &ToolOffset::default(), 61).unwrap();
        let (lo, hi) = m.theta2_range().unwrap();
        let stroke = ws.d1_range[1] - ws.d1_range[0];
        let exact = stroke * m.a2 * (lo.cos() - hi.cos());
        let rel = (ws.footprint_area_mm2 - exact).abs() / exact;
        assert!(rel < 1e-3, "area {} vs {exact}", ws.footprint_area_mm2);
    }

    #[test]
    fn contains_agrees_with_ik() {
        let m = RobotModel::nominal();
        let tool = ToolOffset::default();
        let ws = sample(&m, &tool, 61).unwrap();
        let mut checked = 0;
        for i in 0..40 {
            for j in 0..40 {
                let y = -450.0 + 900.0 * i as f64 / 39.0;
                let z = -300.0 + 2600.0 * j as f64 / 39.0;
                let reach = m
                    .ik(&crate::kinematics::Position::new(-10.0, y, z), &tool)
                    .is_ok();
                // Skip points within a few mm of the boundary (sampling).
                let near = ws
                    .boundary
                    .iter()
                    .any(|&(by, bz)| (by - y).hypot(bz - z) < 15.0);
                if !near {
                    assert_eq!(ws.contains(y, z), reach, "({y}, {z})");
                    checked += 1;
                }
            }
        }
        assert!(checked > 1000);
    }

    #[test]
    fn plot_writes_a_png() {
        let m = RobotModel::nominal();
        let ws = sample(&m, &ToolOffset::default(), 21).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("w.png");
        plot(&m, &ToolOffset::default(), &ws, &p).unwrap();
        let bytes = std::fs::read(&p).unwrap();
        assert_eq!(&bytes[1..4], b"PNG");
    }
}
