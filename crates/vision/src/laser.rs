//! The laser pointer's spot: detection, sub-pixel centre, triangulation.
//!
//! Two detectors:
//!
//! - [`find_spot_difference`]: with a laser-off frame of the same view, the
//!   spot is the compact blob where the red channel rose; nothing else in
//!   the scene changes between the frames, so flowers cannot fool it.
//! - [`find_spot`]: a single frame. A laser spot saturates the sensor: a
//!   small, round, near-white core (red *and* green/blue channels high),
//!   with a red halo around it where the beam's fringe is not saturated,
//!   and brightness falling off from the centre. Red and pink flowers are
//!   larger, not saturated in green and blue, and have no falloff; white
//!   flowers are larger and have no red halo. Each candidate core (pixels
//!   with R >= 245 and G, B >= 130) is scored on size, roundness, core whiteness, halo
//!   redness and the radial profile; the best one above a floor wins.
//!
//! The centre is an intensity-weighted centroid over the spot above the
//! local background (sub-pixel). [`triangulate`] intersects the camera ray
//! through the spot with the laser beam to give the 3-D point, hence the
//! height of the surface under the spot.

use nalgebra::{Point3, Vector3};
use opencv::core::{self, Mat, Rect};
use opencv::imgproc;
use opencv::prelude::*;
use serde::{Deserialize, Serialize};

use crate::detect::DetectError;

/// A laser spot in an image.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LaserSpot {
    /// Sub-pixel centre (u, v) px.
    pub center_px: [f64; 2],
    /// Radius of the saturated core (px).
    pub radius_px: f64,
    /// Detection score (higher is surer; >= 1 accepted).
    pub score: f64,
}

/// Largest core radius accepted (px).
const MAX_CORE_R: f64 = 14.0;

/// Single-frame laser spot detection (see the module docs).
pub fn find_spot(bgr: &Mat) -> Result<Option<LaserSpot>, DetectError> {
    find_spot_near(bgr, None, 0.0)
}

/// [`find_spot`] near the image of the laser beam (two end points, px):
/// only the cores whose centre lies within `band_px` of that segment count,
/// and only the band's bounding box (widened by a largest core's diameter,
/// so that every core centred in the band is seen whole) is searched.
/// Without `beam`, the whole frame.
pub fn find_spot_near(
    bgr: &Mat,
    beam: Option<([f64; 2], [f64; 2])>,
    band_px: f64,
) -> Result<Option<LaserSpot>, DetectError> {
    let (w, h) = (bgr.cols(), bgr.rows());
    let rect = match beam {
        // A core that reaches past the box is wider than a core may be.
        Some((a, b)) => match band_rect(a, b, band_px + 2.0 * MAX_CORE_R + 2.0, w, h) {
            Some(r) => r,
            None => return Ok(None),
        },
        None => Rect::new(0, 0, w, h),
    };
    let roi = Mat::roi(bgr, rect)?;
    // Saturated red with green and blue well up: a near-white core.
    let mut core_mask = Mat::default();
    core::in_range(
        &roi,
        &core::Scalar::new(130.0, 130.0, 245.0, 0.0),
        &core::Scalar::new(255.0, 255.0, 255.0, 0.0),
        &mut core_mask,
    )?;
    if core::count_non_zero(&core_mask)? == 0 {
        return Ok(None);
    }
    // Connected components only over the cores' bounding box (the labels
    // of a full frame cost far more than the few cores in it).
    let nz = imgproc::bounding_rect(&core_mask)?;
    let sub = Mat::roi(&core_mask, nz)?;
    let (ox, oy) = (rect.x + nz.x, rect.y + nz.y);
    let mut labels = Mat::default();
    let mut stats = Mat::default();
    let mut cents = Mat::default();
    let n = imgproc::connected_components_with_stats(
        &sub,
        &mut labels,
        &mut stats,
        &mut cents,
        8,
        core::CV_32S,
    )?;
    let frame = Frame::of(bgr)?;
    let mut best: Option<LaserSpot> = None;
    for i in 1..n {
        let st = |k| stats.at_2d::<i32>(i, k).copied();
        let (x, y, bw, bh, area) = (
            st(imgproc::CC_STAT_LEFT)? + ox,
            st(imgproc::CC_STAT_TOP)? + oy,
            st(imgproc::CC_STAT_WIDTH)?,
            st(imgproc::CC_STAT_HEIGHT)?,
            st(imgproc::CC_STAT_AREA)?,
        );
        let rad = 0.5 * f64::from(bw.max(bh));
        if rad > MAX_CORE_R || area < 2 {
            continue;
        }
        let roundness = f64::from(area) / (std::f64::consts::PI * rad * rad).max(1.0);
        let aspect = f64::from(bw.min(bh)) / f64::from(bw.max(bh));
        if roundness < 0.45 || aspect < 0.55 {
            continue;
        }
        let c = [
            *cents.at_2d::<f64>(i, 0)? + f64::from(ox),
            *cents.at_2d::<f64>(i, 1)? + f64::from(oy),
        ];
        if let Some((a, b)) = beam {
            if dist_to_segment(c, a, b) > band_px {
                continue;
            }
        }
        let Some(score) = score_candidate(&frame, c, rad.max(1.0), Rect::new(x, y, bw, bh)) else {
            continue;
        };
        if score >= 1.0 && best.map(|b| score > b.score).unwrap_or(true) {
            let center = weighted_centre(&frame, None, c, rad.max(1.0) * 2.0 + 2.0);
            best = Some(LaserSpot {
                center_px: center,
                radius_px: rad,
                score,
            });
        }
    }
    Ok(best)
}

/// The bounding box of the segment `a`-`b` widened by `pad` px, clipped to
/// a `w` x `h` frame; `None` when too little of it is in the frame.
fn band_rect(a: [f64; 2], b: [f64; 2], pad: f64, w: i32, h: i32) -> Option<Rect> {
    let x0 = (a[0].min(b[0]) - pad).floor().max(0.0) as i32;
    let y0 = (a[1].min(b[1]) - pad).floor().max(0.0) as i32;
    let x1 = ((a[0].max(b[0]) + pad).ceil() as i32).min(w - 1);
    let y1 = ((a[1].max(b[1]) + pad).ceil() as i32).min(h - 1);
    if x1 <= x0 + 4 || y1 <= y0 + 4 {
        return None;
    }
    Some(Rect::new(x0, y0, x1 - x0 + 1, y1 - y0 + 1))
}

/// An 8-bit BGR frame's pixels as one slice (per-pixel OpenCV access
/// costs a call and its checks per pixel).
struct Frame<'a> {
    data: std::borrow::Cow<'a, [u8]>,
    w: i32,
    h: i32,
}

impl<'a> Frame<'a> {
    fn of(m: &'a Mat) -> Result<Self, DetectError> {
        if m.typ() != core::CV_8UC3 {
            return Err(DetectError::Frame(format!(
                "expected 8-bit 3-channel BGR, got type {}",
                m.typ()
            )));
        }
        let data = if m.is_continuous() {
            std::borrow::Cow::Borrowed(m.data_bytes()?)
        } else {
            std::borrow::Cow::Owned(m.try_clone()?.data_bytes()?.to_vec())
        };
        Ok(Self {
            data,
            w: m.cols(),
            h: m.rows(),
        })
    }

    /// The (B, G, R) pixel at column `x`, row `y` (inside the frame).
    fn px(&self, x: i32, y: i32) -> [u8; 3] {
        let i = 3 * (y as usize * self.w as usize + x as usize);
        [self.data[i], self.data[i + 1], self.data[i + 2]]
    }
}

/// Score a saturated core: whiteness of the core, redness of the halo,
/// falloff from core to halo to surround. `None` when a test fails.
fn score_candidate(bgr: &Frame, c: [f64; 2], rad: f64, bbox: Rect) -> Option<f64> {
    let (w, h) = (bgr.w, bgr.h);
    let outer = rad * 3.0 + 4.0;
    let x0 = ((c[0] - outer).floor() as i32).max(0);
    let y0 = ((c[1] - outer).floor() as i32).max(0);
    let x1 = ((c[0] + outer).ceil() as i32).min(w - 1);
    let y1 = ((c[1] + outer).ceil() as i32).min(h - 1);
    let _ = bbox;
    // Mean (B, G, R) in three rings: core, halo, surround.
    let mut sum = [[0.0f64; 3]; 3];
    let mut cnt = [0.0f64; 3];
    for y in y0..=y1 {
        for x in x0..=x1 {
            let d = (f64::from(x) - c[0]).hypot(f64::from(y) - c[1]);
            let ring = if d <= rad * 0.5 + 0.5 {
                0
            } else if d > rad && d <= rad * 1.5 + 1.0 {
                1
            } else if d > rad * 2.5 + 3.0 && d <= outer {
                2
            } else {
                continue;
            };
            let px = bgr.px(x, y);
            for k in 0..3 {
                sum[ring][k] += f64::from(px[k]);
            }
            cnt[ring] += 1.0;
        }
    }
    if cnt.contains(&0.0) {
        return None;
    }
    let mean = |r: usize, k: usize| sum[r][k] / cnt[r];
    let core_gb = 0.5 * (mean(0, 0) + mean(0, 1));
    let halo_red = mean(1, 2) - 0.5 * (mean(1, 0) + mean(1, 1));
    let lum = |r: usize| (mean(r, 0) + mean(r, 1) + mean(r, 2)) / 3.0;
    let falloff = lum(0) - lum(2);
    // A laser core is near white; the halo is red; the spot stands out.
    if core_gb < 150.0 || halo_red < 20.0 || falloff < 40.0 || mean(1, 2) < 100.0 {
        return None;
    }
    // Halo redness must exceed the surround's (a red flower around a
    // white speck is red everywhere).
    let surround_red = mean(2, 2) - 0.5 * (mean(2, 0) + mean(2, 1));
    if halo_red < surround_red + 20.0 {
        return None;
    }
    let score = (core_gb / 200.0) * (halo_red / 50.0) * (falloff / 80.0);
    Some(score.max(0.0))
}

/// Intensity-weighted centroid of `R + G + B` (or of the difference to
/// `off`) above the local background, within `radius` of `c`.
fn weighted_centre(on: &Frame, off: Option<&Frame>, c: [f64; 2], radius: f64) -> [f64; 2] {
    let (w, h) = (on.w, on.h);
    let x0 = ((c[0] - radius).floor() as i32).max(0);
    let y0 = ((c[1] - radius).floor() as i32).max(0);
    let x1 = ((c[0] + radius).ceil() as i32).min(w - 1);
    let y1 = ((c[1] + radius).ceil() as i32).min(h - 1);
    let mut vals = Vec::new();
    for y in y0..=y1 {
        for x in x0..=x1 {
            let d = (f64::from(x) - c[0]).hypot(f64::from(y) - c[1]);
            if d > radius {
                continue;
            }
            let p = on.px(x, y);
            let mut v = f64::from(p[0]) + f64::from(p[1]) + f64::from(p[2]);
            if let Some(off) = off {
                let q = off.px(x, y);
                v -= f64::from(q[0]) + f64::from(q[1]) + f64::from(q[2]);
            }
            vals.push((x, y, v, d));
        }
    }
    // Background: the median over the outer third of the window.
    let mut ring: Vec<f64> = vals
        .iter()
        .filter(|t| t.3 > radius * 0.66)
        .map(|t| t.2)
        .collect();
    ring.sort_by(f64::total_cmp);
    let bg = ring.get(ring.len() / 2).copied().unwrap_or(0.0);
    let (mut s, mut sx, mut sy) = (0.0, 0.0, 0.0);
    for (x, y, v, _) in vals {
        let wv = (v - bg).max(0.0);
        s += wv;
        sx += wv * f64::from(x);
        sy += wv * f64::from(y);
    }
    if s > 0.0 {
        [sx / s, sy / s]
    } else {
        c
    }
}

/// Single-frame detection of a laser spot that need not saturate: the red
/// channel's white top-hat (the red channel minus its opening by a disc
/// larger than a spot) keeps small bright red features and removes flowers
/// and leaves, which are larger. The strongest compact top-hat blob that is
/// redder than its surround wins. With `beam` (the image of the laser beam
/// over the heights it can hit, two end points), only a band of `band_px`
/// around that segment is searched: the spot can be nowhere else.
pub fn find_spot_tophat(
    bgr: &Mat,
    beam: Option<([f64; 2], [f64; 2])>,
    band_px: f64,
) -> Result<Option<LaserSpot>, DetectError> {
    find_spot_tophat_sized(bgr, beam, band_px, 8)
}

/// [`find_spot_tophat`] with the top-hat disc radius `k_r` (px) and the
/// largest blob radius scaled with it (for reduced frames).
pub fn find_spot_tophat_sized(
    bgr: &Mat,
    beam: Option<([f64; 2], [f64; 2])>,
    band_px: f64,
    k_r: i32,
) -> Result<Option<LaserSpot>, DetectError> {
    let (w, h) = (bgr.cols(), bgr.rows());
    let rect = match beam {
        Some((a, b)) => match band_rect(a, b, band_px + 12.0, w, h) {
            Some(r) => r,
            None => return Ok(None),
        },
        None => Rect::new(0, 0, w, h),
    };
    let roi = Mat::roi(bgr, rect)?;
    let mut ch = core::Vector::<Mat>::new();
    core::split(&roi, &mut ch)?;
    let (b, g, r) = (ch.get(0)?, ch.get(1)?, ch.get(2)?);
    // Redness: R - (G + B) / 2, saturating at 0.
    let mut gb = Mat::default();
    core::add_weighted(&g, 0.5, &b, 0.5, 0.0, &mut gb, -1)?;
    let mut red = Mat::default();
    core::subtract(&r, &gb, &mut red, &core::no_array(), -1)?;
    let mut bright = Mat::default();
    core::add_weighted(&r, 0.5, &red, 0.5, 0.0, &mut bright, -1)?;
    let k = imgproc::get_structuring_element(
        imgproc::MORPH_ELLIPSE,
        core::Size::new(2 * k_r + 1, 2 * k_r + 1),
        core::Point::new(-1, -1),
    )?;
    let mut th = Mat::default();
    imgproc::morphology_ex(
        &bright,
        &mut th,
        imgproc::MORPH_TOPHAT,
        &k,
        core::Point::new(-1, -1),
        1,
        core::BORDER_REPLICATE,
        core::Scalar::all(0.0),
    )?;
    let mut mask = Mat::default();
    imgproc::threshold(&th, &mut mask, 35.0, 255.0, imgproc::THRESH_BINARY)?;
    let mut labels = Mat::default();
    let mut stats = Mat::default();
    let mut cents = Mat::default();
    let n = imgproc::connected_components_with_stats(
        &mask,
        &mut labels,
        &mut stats,
        &mut cents,
        8,
        core::CV_32S,
    )?;
    let tv = th.data_bytes()?.to_vec();
    let rw = rect.width as usize;
    let mut best: Option<(f64, [f64; 2], f64)> = None;
    for i in 1..n {
        let st = |k| stats.at_2d::<i32>(i, k).copied();
        let (bw, bh, area) = (
            st(imgproc::CC_STAT_WIDTH)?,
            st(imgproc::CC_STAT_HEIGHT)?,
            st(imgproc::CC_STAT_AREA)?,
        );
        let rad = 0.5 * f64::from(bw.max(bh));
        if rad > f64::from(k_r) || area < 3.min(k_r) {
            continue;
        }
        let aspect = f64::from(bw.min(bh)) / f64::from(bw.max(bh));
        let fill = f64::from(area) / (std::f64::consts::PI * rad * rad).max(1.0);
        if aspect < 0.5 || fill < 0.45 {
            continue;
        }
        let c = [*cents.at_2d::<f64>(i, 0)?, *cents.at_2d::<f64>(i, 1)?];
        let full = [c[0] + f64::from(rect.x), c[1] + f64::from(rect.y)];
        if let Some((a, b)) = beam {
            if dist_to_segment(full, a, b) > band_px {
                continue;
            }
        }
        // Peak top-hat value in the blob.
        let (x0, y0) = (
            st(imgproc::CC_STAT_LEFT)? as usize,
            st(imgproc::CC_STAT_TOP)? as usize,
        );
        let mut peak = 0u8;
        for y in y0..y0 + bh as usize {
            for x in x0..x0 + bw as usize {
                peak = peak.max(tv[y * rw + x]);
            }
        }
        let score = f64::from(peak) * aspect * fill.min(1.0);
        if best.map(|b| score > b.0).unwrap_or(true) {
            best = Some((score, full, rad));
        }
    }
    let Some((score, c, rad)) = best else {
        return Ok(None);
    };
    // Sub-pixel: top-hat-weighted centroid above half the local peak.
    let (cx, cy) = (c[0] - f64::from(rect.x), c[1] - f64::from(rect.y));
    let rr = rad + 3.0;
    let (mut s, mut sx, mut sy, mut pk) = (0.0, 0.0, 0.0, 0.0f64);
    let rh = rect.height as usize;
    let xr = ((cx - rr).floor().max(0.0) as usize)..=((cx + rr).ceil() as usize).min(rw - 1);
    let yr = ((cy - rr).floor().max(0.0) as usize)..=((cy + rr).ceil() as usize).min(rh - 1);
    for y in yr.clone() {
        for x in xr.clone() {
            pk = pk.max(f64::from(tv[y * rw + x]));
        }
    }
    for y in yr {
        for x in xr.clone() {
            let v = f64::from(tv[y * rw + x]) - 0.3 * pk;
            if v > 0.0 && (x as f64 - cx).hypot(y as f64 - cy) <= rr {
                s += v;
                sx += v * x as f64;
                sy += v * y as f64;
            }
        }
    }
    let center = if s > 0.0 {
        [sx / s + f64::from(rect.x), sy / s + f64::from(rect.y)]
    } else {
        c
    };
    Ok(Some(LaserSpot {
        center_px: center,
        radius_px: rad,
        score: score / 40.0,
    }))
}

/// Distance from `p` to the segment `a`-`b` (px).
pub fn dist_to_segment(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let l2 = dx * dx + dy * dy;
    let t = if l2 > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p[0] - a[0] - t * dx).hypot(p[1] - a[1] - t * dy)
}

/// Laser spot from a laser-on and a laser-off frame of the same view.
pub fn find_spot_difference(on: &Mat, off: &Mat) -> Result<Option<LaserSpot>, DetectError> {
    if on.size()? != off.size()? || on.typ() != off.typ() {
        return Err(DetectError::Frame(
            "laser-on and laser-off frames differ in size or type".into(),
        ));
    }
    let mut diff = Mat::default();
    core::subtract(on, off, &mut diff, &core::no_array(), -1)?;
    let mut grey = Mat::default();
    imgproc::cvt_color(&diff, &mut grey, imgproc::COLOR_BGR2GRAY, 0)?;
    let mut mask = Mat::default();
    imgproc::threshold(&grey, &mut mask, 30.0, 255.0, imgproc::THRESH_BINARY)?;
    let mut labels = Mat::default();
    let mut stats = Mat::default();
    let mut cents = Mat::default();
    let n = imgproc::connected_components_with_stats(
        &mask,
        &mut labels,
        &mut stats,
        &mut cents,
        8,
        core::CV_32S,
    )?;
    let mut best: Option<(f64, [f64; 2], f64)> = None;
    for i in 1..n {
        let area = f64::from(*stats.at_2d::<i32>(i, imgproc::CC_STAT_AREA)?);
        let bw = *stats.at_2d::<i32>(i, imgproc::CC_STAT_WIDTH)?;
        let bh = *stats.at_2d::<i32>(i, imgproc::CC_STAT_HEIGHT)?;
        let rad = 0.5 * f64::from(bw.max(bh));
        if rad > 3.0 * MAX_CORE_R {
            continue;
        }
        let c = [*cents.at_2d::<f64>(i, 0)?, *cents.at_2d::<f64>(i, 1)?];
        if best.map(|b| area > b.0).unwrap_or(true) {
            best = Some((area, c, rad));
        }
    }
    let Some((_, c, rad)) = best else {
        return Ok(None);
    };
    let center = weighted_centre(&Frame::of(on)?, Some(&Frame::of(off)?), c, rad + 3.0);
    Ok(Some(LaserSpot {
        center_px: center,
        radius_px: rad,
        score: 10.0,
    }))
}

/// The closest point between the camera ray `(o1, d1)` and the laser beam
/// `(o2, d2)` (base frame, mm), and the gap between the rays (mm). `None`
/// when the rays are parallel.
pub fn triangulate(
    o1: Point3<f64>,
    d1: Vector3<f64>,
    o2: Point3<f64>,
    d2: Vector3<f64>,
) -> Option<(Point3<f64>, f64)> {
    let (d1, d2) = (d1.try_normalize(1e-12)?, d2.try_normalize(1e-12)?);
    let w0 = o1 - o2;
    let b = d1.dot(&d2);
    let den = 1.0 - b * b;
    if den < 1e-9 {
        return None;
    }
    let (d, e) = (d1.dot(&w0), d2.dot(&w0));
    let s = (b * e - d) / den;
    let t = (e - b * d) / den;
    let p1 = o1 + d1 * s;
    let p2 = o2 + d2 * t;
    Some((
        Point3::from((p1.coords + p2.coords) / 2.0),
        (p1 - p2).norm(),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use opencv::core::{Point, Scalar, Size, CV_8UC3};

    fn scene() -> Mat {
        let mut m = Mat::new_size_with_default(
            Size::new(320, 240),
            CV_8UC3,
            Scalar::new(60.0, 120.0, 60.0, 0.0),
        )
        .unwrap();
        // A red flower, a pink flower, a white flower.
        for (c, col) in [
            ((60, 60), Scalar::new(40.0, 30.0, 250.0, 0.0)),
            ((150, 60), Scalar::new(200.0, 120.0, 255.0, 0.0)),
            ((240, 60), Scalar::new(250.0, 250.0, 250.0, 0.0)),
        ] {
            imgproc::circle(
                &mut m,
                Point::new(c.0, c.1),
                16,
                col,
                -1,
                imgproc::LINE_8,
                0,
            )
            .unwrap();
        }
        m
    }

    /// Draw a laser spot with a sub-pixel centre: a Gaussian core that
    /// saturates, on a red fringe.
    fn draw_spot(m: &mut Mat, c: (f64, f64), sigma: f64) {
        for y in 0..m.rows() {
            for x in 0..m.cols() {
                let d2 = (f64::from(x) - c.0).powi(2) + (f64::from(y) - c.1).powi(2);
                let g = (-d2 / (2.0 * sigma * sigma)).exp();
                if g < 0.01 {
                    continue;
                }
                let p = m.at_2d_mut::<core::Vec3b>(y, x).unwrap();
                let red = (f64::from(p[2]) + 900.0 * g).min(255.0);
                let wht = 450.0 * (g - 0.3).max(0.0);
                p[2] = red as u8;
                p[1] = (f64::from(p[1]) * (1.0 - g) + wht).min(255.0) as u8;
                p[0] = (f64::from(p[0]) * (1.0 - g) + wht).min(255.0) as u8;
            }
        }
    }

    #[test]
    fn flowers_alone_are_not_a_spot() {
        assert_eq!(find_spot(&scene()).unwrap(), None);
    }

    #[test]
    fn the_spot_is_found_among_flowers_with_subpixel_centre() {
        for &(cx, cy) in &[(100.3, 170.6), (200.75, 150.2), (62.4, 79.9)] {
            let mut m = scene();
            draw_spot(&mut m, (cx, cy), 2.5);
            let s = find_spot(&m).unwrap().expect("spot");
            let err = (s.center_px[0] - cx).hypot(s.center_px[1] - cy);
            assert!(err < 0.35, "spot at ({cx},{cy}) found at {:?}", s.center_px);
        }
    }

    #[test]
    fn difference_method_finds_the_spot() {
        let off = scene();
        let mut on = off.clone();
        draw_spot(&mut on, (150.4, 64.7), 2.0);
        let s = find_spot_difference(&on, &off).unwrap().expect("spot");
        let err = (s.center_px[0] - 150.4).hypot(s.center_px[1] - 64.7);
        assert!(err < 0.3, "{:?}", s.center_px);
    }

    #[test]
    fn triangulation_meets_at_the_surface() {
        let target = Point3::new(-600.0, 20.0, 900.0);
        let o1 = Point3::new(0.0, 0.0, 1000.0);
        let o2 = Point3::new(0.0, 80.0, 1000.0);
        let (p, gap) = triangulate(o1, target - o1, o2, target - o2).unwrap();
        assert!((p - target).norm() < 1e-6 && gap < 1e-6);
        assert!(triangulate(o1, Vector3::x(), o2, Vector3::x()).is_none());
    }
}
