//! A FarmBot-style plant detector, the speed baseline: median blur 15,
//! HSV in-range for green, morphological closing, external contours, one
//! plant per contour above a minimum area (the classic OpenCV recipe of
//! FarmBot's plant-detection script). Full resolution, no splitting.

use opencv::core::{self, Mat, Point, Scalar, Size, Vector};
use opencv::imgproc;

use super::DetectError;

/// A baseline plant: contour centre and enclosing radius (px).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BaselinePlant {
    /// Centre (u, v) px.
    pub center_px: [f64; 2],
    /// Enclosing-circle radius (px).
    pub radius_px: f64,
}

/// Run the baseline on one BGR frame.
pub fn detect(bgr: &Mat) -> Result<Vec<BaselinePlant>, DetectError> {
    let mut blur = Mat::default();
    imgproc::median_blur(bgr, &mut blur, 15)?;
    let mut hsv = Mat::default();
    imgproc::cvt_color(&blur, &mut hsv, imgproc::COLOR_BGR2HSV, 0)?;
    let mut mask = Mat::default();
    core::in_range(
        &hsv,
        &Scalar::new(30.0, 20.0, 20.0, 0.0),
        &Scalar::new(90.0, 255.0, 255.0, 0.0),
        &mut mask,
    )?;
    let k = imgproc::get_structuring_element(
        imgproc::MORPH_ELLIPSE,
        Size::new(9, 9),
        Point::new(-1, -1),
    )?;
    let mut closed = Mat::default();
    imgproc::morphology_ex(
        &mask,
        &mut closed,
        imgproc::MORPH_CLOSE,
        &k,
        Point::new(-1, -1),
        2,
        core::BORDER_CONSTANT,
        Scalar::all(0.0),
    )?;
    let mut contours = Vector::<Vector<Point>>::new();
    imgproc::find_contours(
        &closed,
        &mut contours,
        imgproc::RETR_EXTERNAL,
        imgproc::CHAIN_APPROX_SIMPLE,
        Point::new(0, 0),
    )?;
    let mut out = Vec::new();
    for c in contours.iter() {
        if imgproc::contour_area(&c, false)? < 200.0 {
            continue;
        }
        let mut centre = core::Point2f::default();
        let mut r = 0f32;
        imgproc::min_enclosing_circle(&c, &mut centre, &mut r)?;
        out.push(BaselinePlant {
            center_px: [f64::from(centre.x), f64::from(centre.y)],
            radius_px: f64::from(r),
        });
    }
    Ok(out)
}
