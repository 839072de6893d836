//! Overlay pictures of a frame's detections: pots, canopy outlines, canopy
//! radius, flowers, free directions, ids, the laser spot, the pot grid's
//! nodes.

use opencv::core::{Mat, Point, Scalar, Vector};
use opencv::imgproc;
use opencv::prelude::*;

use super::{DetectError, FrameDetections};

fn pt(p: [f64; 2]) -> Point {
    Point::new(p[0].round() as i32, p[1].round() as i32)
}

/// Draw the detections on a copy of `bgr`; `ids` label the plants.
pub fn draw(bgr: &Mat, d: &FrameDetections, ids: &[String]) -> Result<Mat, DetectError> {
    let mut m = bgr.try_clone()?;
    let th = ((f64::from(m.cols()) / 640.0).round() as i32).max(1);
    let yellow = Scalar::new(0.0, 255.0, 255.0, 0.0);
    let cyan = Scalar::new(255.0, 255.0, 0.0, 0.0);
    let magenta = Scalar::new(255.0, 0.0, 255.0, 0.0);
    let white = Scalar::new(255.0, 255.0, 255.0, 0.0);
    let red = Scalar::new(0.0, 0.0, 255.0, 0.0);
    let green = Scalar::new(80.0, 255.0, 80.0, 0.0);
    let grey = Scalar::new(170.0, 170.0, 170.0, 0.0);
    for (k, p) in d.plants.iter().enumerate() {
        if p.outline.len() > 2 {
            let poly: Vector<Point> = p.outline.iter().map(|q| pt(*q)).collect();
            let polys = Vector::<Vector<Point>>::from_iter([poly]);
            imgproc::polylines(&mut m, &polys, true, cyan, th, imgproc::LINE_AA, 0)?;
        }
        let c = pt(p.center_px);
        let pr = p.pot_radius_px.unwrap_or(d.pot_radius_px_used);
        imgproc::circle(
            &mut m,
            c,
            pr.round() as i32,
            yellow,
            th,
            imgproc::LINE_AA,
            0,
        )?;
        imgproc::circle(
            &mut m,
            c,
            p.canopy_radius_px.round() as i32,
            magenta,
            th,
            imgproc::LINE_AA,
            0,
        )?;
        imgproc::draw_marker(
            &mut m,
            c,
            yellow,
            imgproc::MARKER_CROSS,
            8 * th,
            th,
            imgproc::LINE_AA,
        )?;
        // Free directions seen with the rim in green, those only the
        // leaves' absence gives in grey (see `measure::free_directions`).
        let (arrow, arrow_th) = if p.free_directions_rim_seen {
            (green, th + 1)
        } else {
            (grey, th)
        };
        for a in &p.free_directions_deg {
            let r = a.to_radians();
            let tip = [
                p.center_px[0] + 1.4 * pr * r.cos(),
                p.center_px[1] + 1.4 * pr * r.sin(),
            ];
            imgproc::arrowed_line(
                &mut m,
                c,
                pt(tip),
                arrow,
                arrow_th,
                imgproc::LINE_AA,
                0,
                0.2,
            )?;
        }
        // The short id: its last dash-separated part.
        let id = ids.get(k).map(String::as_str).unwrap_or("?");
        let short = id.rsplit('-').next().unwrap_or(id);
        let label = format!("{short} f{}", p.flowers);
        imgproc::put_text(
            &mut m,
            &label,
            Point::new(c.x + 6, c.y - 6),
            imgproc::FONT_HERSHEY_SIMPLEX,
            0.4 * f64::from(th),
            white,
            th,
            imgproc::LINE_AA,
            false,
        )?;
    }
    for e in &d.empty_pots {
        imgproc::circle(
            &mut m,
            pt(e.center_px),
            e.radius_px.round() as i32,
            red,
            th,
            imgproc::LINE_AA,
            0,
        )?;
        imgproc::put_text(
            &mut m,
            "empty",
            pt(e.center_px),
            imgproc::FONT_HERSHEY_SIMPLEX,
            0.4 * f64::from(th),
            red,
            th,
            imgproc::LINE_AA,
            false,
        )?;
    }
    if let Some(g) = &d.pot_grid {
        let grey = Scalar::new(200.0, 200.0, 200.0, 0.0);
        for q in g.nodes_in(f64::from(d.width), f64::from(d.height)) {
            imgproc::draw_marker(
                &mut m,
                pt(q),
                grey,
                imgproc::MARKER_DIAMOND,
                6 * th,
                th,
                imgproc::LINE_AA,
            )?;
        }
    }
    if let Some(s) = &d.laser_spot {
        imgproc::draw_marker(
            &mut m,
            pt(s.center_px),
            red,
            imgproc::MARKER_TILTED_CROSS,
            14 * th,
            th,
            imgproc::LINE_AA,
        )?;
    }
    Ok(m)
}

/// Read `image`, draw the detections and write the overlay PNG to `out`.
pub fn write_png(
    image: &std::path::Path,
    out: &std::path::Path,
    d: &FrameDetections,
    ids: &[String],
) -> Result<(), DetectError> {
    let img = super::read_image(image)?;
    let m = draw(&img, d, ids)?;
    let shown = out.display().to_string();
    let ok = opencv::imgcodecs::imwrite(&shown, &m, &Vector::new())?;
    if !ok {
        return Err(DetectError::Read {
            path: shown,
            reason: "cannot write the overlay".into(),
        });
    }
    Ok(())
}
