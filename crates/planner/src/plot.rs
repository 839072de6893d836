//! A picture of the plan: the pallet seen from above (z across the belt to
//! the right, y along the belt up), pots and canopies of every plant, the
//! entry points, the route from home with the visit numbers, and the
//! skipped plants crossed out.

use std::path::Path;

use plotters::prelude::*;
use serra_vision::plant_map::PlantMap;

use crate::params::PalletParams;
use crate::plan::Plan;

/// Why the picture could not be drawn.
#[derive(Debug, thiserror::Error)]
#[error("cannot draw {path}: {message}")]
pub struct PlotError {
    /// The file.
    pub path: String,
    /// What went wrong.
    pub message: String,
}

fn circle(cy: f64, cz: f64, r: f64) -> Vec<(f64, f64)> {
    (0..=48)
        .map(|k| {
            let a = k as f64 / 48.0 * std::f64::consts::TAU;
            (cz + r * a.cos(), cy + r * a.sin())
        })
        .collect()
}

/// Draw the plan over the pallet to a PNG file.
pub fn draw(
    path: &Path,
    map: &PlantMap,
    plan: &Plan,
    pallet: &PalletParams,
) -> Result<(), PlotError> {
    let err = |e: &dyn std::fmt::Display| PlotError {
        path: path.display().to_string(),
        message: e.to_string(),
    };
    let (mut z0, mut z1) = (
        pallet.centre_z - pallet.width_z_mm / 2.0,
        pallet.centre_z + pallet.width_z_mm / 2.0,
    );
    let (mut y0, mut y1) = (
        pallet.centre_y - pallet.length_y_mm / 2.0,
        pallet.centre_y + pallet.length_y_mm / 2.0,
    );
    let mut grow = |y: f64, z: f64, r: f64| {
        z0 = z0.min(z - r);
        z1 = z1.max(z + r);
        y0 = y0.min(y - r);
        y1 = y1.max(y + r);
    };
    for p in &map.plants {
        grow(p.position.y, p.position.z, p.canopy_radius_mm);
    }
    grow(plan.home.position.y, plan.home.position.z, 30.0);
    let pad = 40.0;
    let (z0, z1, y0, y1) = (z0 - pad, z1 + pad, y0 - pad, y1 + pad);
    let w = 1200u32;
    let h = ((w as f64) * (y1 - y0) / (z1 - z0)).clamp(300.0, 2400.0) as u32 + 60;
    let root = BitMapBackend::new(path, (w, h)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let title = format!(
        "serra plan: {:?}, {} visits, {} skipped, {:.1} s ({:.0} plants/h), serpentine {:.1} s",
        plan.task,
        plan.visits.len(),
        plan.skipped.len(),
        plan.total_s,
        plan.plants_per_hour,
        plan.baseline_serpentine_s
    );
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(50)
        .build_cartesian_2d(z0..z1, y0..y1)
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc("z across the belt (mm)")
        .y_desc("y along the belt (mm)")
        .draw()
        .map_err(|e| err(&e))?;
    let pz0 = pallet.centre_z - pallet.width_z_mm / 2.0;
    let py0 = pallet.centre_y - pallet.length_y_mm / 2.0;
    chart
        .draw_series(std::iter::once(Rectangle::new(
            [
                (pz0, py0),
                (pz0 + pallet.width_z_mm, py0 + pallet.length_y_mm),
            ],
            RGBColor(230, 220, 200).filled(),
        )))
        .map_err(|e| err(&e))?;
    for p in &map.plants {
        let (y, z) = (p.position.y, p.position.z);
        chart
            .draw_series(std::iter::once(Polygon::new(
                circle(y, z, p.canopy_radius_mm),
                RGBColor(60, 160, 60).mix(0.35),
            )))
            .map_err(|e| err(&e))?;
        chart
            .draw_series(std::iter::once(PathElement::new(
                circle(y, z, p.pot_radius_mm),
                RGBColor(120, 70, 30),
            )))
            .map_err(|e| err(&e))?;
    }
    for s in &plan.skipped {
        if let Some(p) = map.plants.iter().find(|p| p.id == s.plant_id) {
            let (y, z, r) = (p.position.y, p.position.z, p.pot_radius_mm);
            for seg in [
                [(z - r, y - r), (z + r, y + r)],
                [(z - r, y + r), (z + r, y - r)],
            ] {
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        seg.to_vec(),
                        RED.stroke_width(3),
                    )))
                    .map_err(|e| err(&e))?;
            }
        }
    }
    // The route through the column tops, from home and back.
    let mut route = vec![(plan.home.position.z, plan.home.position.y)];
    for v in &plan.visits {
        if let Some(w) = v.waypoints.first() {
            route.push((w.position.z, w.position.y));
        }
    }
    route.push((plan.home.position.z, plan.home.position.y));
    chart
        .draw_series(std::iter::once(PathElement::new(
            route,
            BLUE.stroke_width(2),
        )))
        .map_err(|e| err(&e))?;
    for v in &plan.visits {
        let Some(w) = v.waypoints.first() else {
            continue;
        };
        let (z, y) = (w.position.z, w.position.y);
        chart
            .draw_series(std::iter::once(Circle::new((z, y), 5, RED.filled())))
            .map_err(|e| err(&e))?;
        chart
            .draw_series(std::iter::once(Text::new(
                format!("{}", v.order),
                (z + 6.0, y + 6.0),
                ("sans-serif", 16).into_font().color(&BLACK),
            )))
            .map_err(|e| err(&e))?;
        // Work points (spray ring or dose point).
        let pts: Vec<(f64, f64)> = v
            .waypoints
            .iter()
            .filter(|w| w.action != crate::visit::Action::Move)
            .map(|w| (w.position.z, w.position.y))
            .collect();
        chart
            .draw_series(pts.into_iter().map(|p| Circle::new(p, 3, MAGENTA.filled())))
            .map_err(|e| err(&e))?;
    }
    chart
        .draw_series(std::iter::once(Circle::new(
            (plan.home.position.z, plan.home.position.y),
            7,
            BLACK.filled(),
        )))
        .map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))?;
    Ok(())
}
