//! Camera intrinsics from chessboard views: OpenCV's chessboard corner
//! finder (refined to sub-pixel) and `calibrateCamera`, and a renderer of
//! chessboard views through a known camera model to prove it.
//!
//! Pixel convention: the camera model (and everything else in serra) puts
//! the origin at the top-left corner of the top-left pixel, OpenCV at its
//! centre; the principal point is converted (+0.5 px) on the way out.

use nalgebra::{Rotation3, Vector3};
use opencv::core::{self, Mat, Point2f, Point3f, Size, TermCriteria, Vector};
use opencv::prelude::*;
use opencv::{calib3d, imgproc};

use crate::camera_model::{CameraModel, Distortion, Intrinsics};

/// Why an intrinsics calibration failed.
#[derive(Debug, thiserror::Error)]
pub enum IntrinsicsError {
    /// The board description is impossible.
    #[error("chessboard {0}")]
    Board(String),
    /// Too few views with the whole board found.
    #[error("intrinsics need at least {need} views with the whole chessboard found, got {got}")]
    TooFewViews {
        /// Needed.
        need: usize,
        /// Found.
        got: usize,
    },
    /// The views are not all the same size.
    #[error("view {index} is {got:?}, the first view is {want:?}")]
    Size {
        /// The view.
        index: usize,
        /// Its size.
        got: (i32, i32),
        /// The first view's size.
        want: (i32, i32),
    },
    /// The solver's result is unusable.
    #[error("calibration result unusable: {0}")]
    Result(String),
    /// An OpenCV call failed.
    #[error("opencv: {0}")]
    OpenCv(#[from] opencv::Error),
}

/// A planar chessboard: inner corners per row and per column, square size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Chessboard {
    /// Inner corners along a row (x).
    pub cols: u32,
    /// Inner corners along a column (y).
    pub rows: u32,
    /// Side of a square (mm).
    pub square_mm: f64,
}

impl Chessboard {
    /// Parse `COLSxROWS` (inner corners, e.g. `9x6`) with the square size.
    pub fn parse(spec: &str, square_mm: f64) -> Result<Self, IntrinsicsError> {
        let (c, r) = spec.split_once(['x', 'X']).ok_or_else(|| {
            IntrinsicsError::Board(format!("{spec:?}: expected COLSxROWS, e.g. 9x6"))
        })?;
        let num = |s: &str| {
            s.trim()
                .parse::<u32>()
                .map_err(|_| IntrinsicsError::Board(format!("{spec:?}: {s:?} is not a count")))
        };
        let b = Self {
            cols: num(c)?,
            rows: num(r)?,
            square_mm,
        };
        b.validate()?;
        Ok(b)
    }

    /// At least 3 x 3 inner corners, not square (so the corner order is
    /// unambiguous), a positive square size.
    pub fn validate(&self) -> Result<(), IntrinsicsError> {
        if self.cols < 3 || self.rows < 3 || self.cols > 64 || self.rows > 64 {
            return Err(IntrinsicsError::Board(format!(
                "{}x{}: inner corners must be 3..64 each way",
                self.cols, self.rows
            )));
        }
        if self.cols == self.rows {
            return Err(IntrinsicsError::Board(format!(
                "{}x{}: a square board's corner order is ambiguous; use different counts",
                self.cols, self.rows
            )));
        }
        if !(self.square_mm.is_finite() && self.square_mm > 0.0) {
            return Err(IntrinsicsError::Board(format!(
                "square size {} mm must be positive",
                self.square_mm
            )));
        }
        Ok(())
    }

    fn pattern(&self) -> Size {
        Size::new(self.cols as i32, self.rows as i32)
    }

    /// The inner corners in board coordinates (mm, z = 0), row by row: the
    /// order OpenCV reports them in.
    pub fn object_points(&self) -> Vector<Point3f> {
        let s = self.square_mm as f32;
        (0..self.rows)
            .flat_map(|r| {
                (0..self.cols).map(move |c| Point3f::new(c as f32 * s, r as f32 * s, 0.0))
            })
            .collect()
    }
}

/// The chessboard's inner corners in one view (OpenCV pixel convention),
/// refined to sub-pixel; `None` when the whole board is not found.
pub fn find_corners(
    bgr: &Mat,
    board: &Chessboard,
) -> Result<Option<Vector<Point2f>>, IntrinsicsError> {
    let mut grey = Mat::default();
    if bgr.channels() == 1 {
        bgr.copy_to(&mut grey)?;
    } else {
        imgproc::cvt_color(bgr, &mut grey, imgproc::COLOR_BGR2GRAY, 0)?;
    }
    let mut corners = Vector::<Point2f>::new();
    let found = calib3d::find_chessboard_corners(
        &grey,
        board.pattern(),
        &mut corners,
        calib3d::CALIB_CB_ADAPTIVE_THRESH | calib3d::CALIB_CB_NORMALIZE_IMAGE,
    )?;
    if !found || corners.len() != (board.cols * board.rows) as usize {
        return Ok(None);
    }
    imgproc::corner_sub_pix(
        &grey,
        &mut corners,
        Size::new(5, 5),
        Size::new(-1, -1),
        TermCriteria::new(core::TermCriteria_COUNT + core::TermCriteria_EPS, 40, 1e-3)?,
    )?;
    Ok(Some(corners))
}

/// Fewest views with the whole board that a calibration accepts.
const MIN_VIEWS: usize = 3;

/// The result of an intrinsics calibration.
#[derive(Debug, Clone)]
pub struct IntrinsicsFit {
    /// Focal lengths, principal point (serra's convention) and image size.
    pub intrinsics: Intrinsics,
    /// Distortion (k3 fixed at 0 unless asked for).
    pub distortion: Distortion,
    /// RMS reprojection error over all corners (px).
    pub rms_px: f64,
    /// Views used.
    pub views: usize,
}

/// Calibrate from the corners of several views of `board` in frames of
/// `size` (w, h). `with_k3` frees the r^6 term (needs many wide views).
pub fn calibrate(
    corners: &[Vector<Point2f>],
    board: &Chessboard,
    size: (i32, i32),
    with_k3: bool,
) -> Result<IntrinsicsFit, IntrinsicsError> {
    board.validate()?;
    if corners.len() < MIN_VIEWS {
        return Err(IntrinsicsError::TooFewViews {
            need: MIN_VIEWS,
            got: corners.len(),
        });
    }
    let obj: Vector<Vector<Point3f>> = corners.iter().map(|_| board.object_points()).collect();
    let img: Vector<Vector<Point2f>> = corners.iter().cloned().collect();
    let mut k = Mat::default();
    let mut dist = Mat::default();
    let mut rvecs = Vector::<Mat>::new();
    let mut tvecs = Vector::<Mat>::new();
    let flags = if with_k3 { 0 } else { calib3d::CALIB_FIX_K3 };
    let rms = calib3d::calibrate_camera(
        &obj,
        &img,
        Size::new(size.0, size.1),
        &mut k,
        &mut dist,
        &mut rvecs,
        &mut tvecs,
        flags,
        TermCriteria::new(
            core::TermCriteria_COUNT + core::TermCriteria_EPS,
            100,
            f64::EPSILON,
        )?,
    )?;
    let at = |r: i32, c: i32| -> Result<f64, IntrinsicsError> { Ok(*k.at_2d::<f64>(r, c)?) };
    let d: Vec<f64> = (0..dist.total() as i32)
        .map(|i| dist.at::<f64>(i).copied())
        .collect::<Result<_, _>>()?;
    let dk = |i: usize| d.get(i).copied().unwrap_or(0.0);
    let fit = IntrinsicsFit {
        intrinsics: Intrinsics {
            fx: at(0, 0)?,
            fy: at(1, 1)?,
            cx: at(0, 2)? + 0.5,
            cy: at(1, 2)? + 0.5,
            width: size.0.max(0) as u32,
            height: size.1.max(0) as u32,
        },
        distortion: Distortion {
            k1: dk(0),
            k2: dk(1),
            p1: dk(2),
            p2: dk(3),
            k3: dk(4),
        },
        rms_px: rms,
        views: corners.len(),
    };
    let i = &fit.intrinsics;
    let finite = [i.fx, i.fy, i.cx, i.cy, rms].iter().all(|v| v.is_finite());
    if !finite || i.fx <= 0.0 || i.fy <= 0.0 {
        return Err(IntrinsicsError::Result(format!("{fit:?}")));
    }
    Ok(fit)
}

/// Find the board in every view and calibrate; views where it is not found
/// are listed by index and skipped.
pub fn calibrate_views(
    views: &[Mat],
    board: &Chessboard,
    with_k3: bool,
) -> Result<(IntrinsicsFit, Vec<usize>), IntrinsicsError> {
    let Some(first) = views.first() else {
        return Err(IntrinsicsError::TooFewViews {
            need: MIN_VIEWS,
            got: 0,
        });
    };
    let want = (first.cols(), first.rows());
    let mut corners = Vec::new();
    let mut missed = Vec::new();
    for (index, v) in views.iter().enumerate() {
        let got = (v.cols(), v.rows());
        if got != want {
            return Err(IntrinsicsError::Size { index, got, want });
        }
        match find_corners(v, board)? {
            Some(c) => corners.push(c),
            None => missed.push(index),
        }
    }
    Ok((calibrate(&corners, board, want, with_k3)?, missed))
}

/// Write a view as an image file (PNG or JPEG by the extension).
pub fn save_view(path: &std::path::Path, view: &Mat) -> Result<(), IntrinsicsError> {
    let shown = path.display().to_string();
    if opencv::imgcodecs::imwrite_def(&shown, view)? {
        Ok(())
    } else {
        Err(IntrinsicsError::Result(format!("cannot write {shown}")))
    }
}

/// A board pose in the camera frame: rotation (roll, pitch, yaw in deg,
/// applied as nalgebra's Euler angles) and the position of the board's
/// first inner corner (mm).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoardPose {
    /// Euler angles (deg).
    pub rpy_deg: [f64; 3],
    /// First inner corner in the camera frame (mm, z forward).
    pub t_mm: [f64; 3],
}

/// Render a view of the board (one white square of margin round it) on a
/// mid-grey background through `model`, 2 x 2 supersampled: what a real
/// camera would see of a printed target, distortion included.
pub fn render_view(
    model: &CameraModel,
    board: &Chessboard,
    pose: &BoardPose,
) -> Result<Mat, IntrinsicsError> {
    let (w, h) = (
        model.intrinsics.width as i32,
        model.intrinsics.height as i32,
    );
    let r = Rotation3::from_euler_angles(
        pose.rpy_deg[0].to_radians(),
        pose.rpy_deg[1].to_radians(),
        pose.rpy_deg[2].to_radians(),
    );
    let t = Vector3::from(pose.t_mm);
    let n = r * Vector3::z();
    // Per frame, not per sample: the board plane's distance along its normal
    // and the rotation back into board coordinates.
    let (tn, r_inv) = (t.dot(&n), r.inverse());
    let s = board.square_mm;
    // Board extent in squares: corners at 0..cols-1, the board one square
    // beyond them, the white margin one more.
    let (bx0, bx1) = (-s, f64::from(board.cols) * s);
    let (by0, by1) = (-s, f64::from(board.rows) * s);
    let (mx0, mx1, my0, my1) = (bx0 - s, bx1 + s, by0 - s, by1 + s);
    let mut img = Mat::new_rows_cols_with_default(h, w, core::CV_8UC1, core::Scalar::all(128.0))?;
    let buf = img.data_bytes_mut()?;
    for y in 0..h {
        for x in 0..w {
            let mut acc = 0.0f64;
            for (ox, oy) in [(0.25, 0.25), (0.75, 0.25), (0.25, 0.75), (0.75, 0.75)] {
                let px = [f64::from(x) + ox, f64::from(y) + oy];
                let value = model
                    .pixel_ray_camera(px)
                    .and_then(|d| {
                        let dn = d.dot(&n);
                        if dn.abs() < 1e-9 {
                            return None;
                        }
                        let k = tn / dn;
                        if k <= 0.0 {
                            return None;
                        }
                        let local = r_inv * (d * k - t);
                        Some((local.x, local.y))
                    })
                    .map(|(bx, by)| {
                        if (bx0..bx1).contains(&bx) && (by0..by1).contains(&by) {
                            let (i, j) = ((bx / s).floor() as i64, (by / s).floor() as i64);
                            if (i + j).rem_euclid(2) == 0 {
                                25.0
                            } else {
                                235.0
                            }
                        } else if (mx0..mx1).contains(&bx) && (my0..my1).contains(&by) {
                            235.0
                        } else {
                            128.0
                        }
                    })
                    .unwrap_or(128.0);
                acc += value;
            }
            buf[(y * w + x) as usize] = (acc / 4.0).round() as u8;
        }
    }
    Ok(img)
}

/// Board poses for a calibration set: tilted up to about 35 degrees each
/// way, turned, at 350-600 mm, spread over the image.
pub fn standard_poses(board: &Chessboard) -> Vec<BoardPose> {
    let (bw, bh) = (
        f64::from(board.cols - 1) * board.square_mm,
        f64::from(board.rows - 1) * board.square_mm,
    );
    let centred = |rpy: [f64; 3], off: [f64; 3]| {
        let r = Rotation3::from_euler_angles(
            rpy[0].to_radians(),
            rpy[1].to_radians(),
            rpy[2].to_radians(),
        );
        let c = r * Vector3::new(0.5 * bw, 0.5 * bh, 0.0);
        BoardPose {
            rpy_deg: rpy,
            t_mm: [off[0] - c.x, off[1] - c.y, off[2] - c.z],
        }
    };
    vec![
        centred([0.0, 0.0, 0.0], [0.0, 0.0, 450.0]),
        centred([25.0, 0.0, 5.0], [-40.0, 20.0, 420.0]),
        centred([-25.0, 10.0, -8.0], [40.0, -30.0, 480.0]),
        centred([0.0, 30.0, 12.0], [60.0, 30.0, 430.0]),
        centred([8.0, -30.0, -15.0], [-70.0, -20.0, 460.0]),
        centred([30.0, 25.0, 20.0], [20.0, 40.0, 520.0]),
        centred([-20.0, -25.0, 30.0], [-30.0, 50.0, 400.0]),
        centred([12.0, 15.0, -25.0], [90.0, -60.0, 560.0]),
        centred([-15.0, 20.0, 40.0], [-90.0, 60.0, 580.0]),
        centred([35.0, -10.0, -35.0], [0.0, -50.0, 500.0]),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn board() -> Chessboard {
        Chessboard {
            cols: 9,
            rows: 6,
            square_mm: 25.0,
        }
    }

    /// A camera unlike the nominal one, at 640 x 480.
    fn truth() -> CameraModel {
        let mut m = CameraModel::nominal().scaled_to(640, 480);
        m.intrinsics.fx = 571.3;
        m.intrinsics.fy = 569.8;
        m.intrinsics.cx = 327.4;
        m.intrinsics.cy = 236.9;
        m.distortion = Distortion {
            k1: -0.14,
            k2: 0.06,
            p1: 0.0008,
            p2: -0.0005,
            k3: 0.0,
        };
        m
    }

    #[test]
    fn rendered_views_give_back_the_camera() {
        let (cam, b) = (truth(), board());
        let views: Vec<Mat> = standard_poses(&b)
            .iter()
            .map(|p| render_view(&cam, &b, p).unwrap())
            .collect();
        let (fit, missed) = calibrate_views(&views, &b, false).unwrap();
        assert!(missed.len() <= 2, "board missed in views {missed:?}");
        let (i, t) = (&fit.intrinsics, &cam.intrinsics);
        assert!(fit.rms_px < 0.3, "rms {}", fit.rms_px);
        assert!((i.fx / t.fx - 1.0).abs() < 0.005, "fx {} vs {}", i.fx, t.fx);
        assert!((i.fy / t.fy - 1.0).abs() < 0.005, "fy {} vs {}", i.fy, t.fy);
        assert!((i.cx - t.cx).abs() < 2.0, "cx {} vs {}", i.cx, t.cx);
        assert!((i.cy - t.cy).abs() < 2.0, "cy {} vs {}", i.cy, t.cy);
        assert!(
            (fit.distortion.k1 - cam.distortion.k1).abs() < 0.02,
            "{:?}",
            fit.distortion
        );
    }

    #[test]
    fn a_view_without_the_board_finds_nothing() {
        let blank =
            Mat::new_rows_cols_with_default(480, 640, core::CV_8UC1, core::Scalar::all(128.0))
                .unwrap();
        assert!(find_corners(&blank, &board()).unwrap().is_none());
    }

    #[test]
    fn too_few_views_are_refused() {
        let err = calibrate(&[], &board(), (640, 480), false)
            .unwrap_err()
            .to_string();
        assert!(err.contains("at least 3"), "{err}");
    }

    #[test]
    fn bad_boards_are_refused_by_name() {
        assert!(Chessboard::parse("9x6", 25.0).is_ok());
        for (spec, sq) in [
            ("9by6", 25.0),
            ("7x7", 25.0),
            ("2x6", 25.0),
            ("9x6", -1.0),
            ("ax6", 25.0),
        ] {
            let e = Chessboard::parse(spec, sq).unwrap_err().to_string();
            assert!(e.starts_with("chessboard"), "{spec}: {e}");
        }
    }
}
