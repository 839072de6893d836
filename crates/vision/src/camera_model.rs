//! The camera model: pinhole intrinsics with Brown-Conrady distortion (the
//! OpenCV model), the mount of the camera on link 2, and the laser pointer
//! beside it; the mapping of pixels to base-frame points on a horizontal
//! plane and back, for any robot pose.
//!
//! Frames (all mm):
//! - base frame: x up, y along the belt, z across it;
//! - link-2 frame: `RobotModel::link2_frame(&joints)` (frame 3 at d3 = 0):
//!   its z axis points straight down, x3/y3 turn with theta2;
//! - camera frame (OpenCV convention): x to the right of the image, y down
//!   the image, z along the optical axis (forward, i.e. down at the bench).
//!
//! The camera frame in the link-2 frame is `T(offset) * Rz(yaw) * Rx(tilt_x)
//! * Ry(tilt_y)`: with zero angles the camera axes coincide with x3, y3, z3.
//!
//! Projection of a camera-frame point `(X, Y, Z)`, Z > 0:
//! ```text
//! x = X/Z, y = Y/Z, r2 = x^2 + y^2
//! radial = 1 + k1 r2 + k2 r2^2 + k3 r2^3
//! xd = x radial + 2 p1 x y + p2 (r2 + 2 x^2)
//! yd = y radial + p1 (r2 + 2 y^2) + 2 p2 x y
//! u = fx xd + cx,  v = fy yd + cy
//! ```
//! The inverse (undistortion) is solved by Newton's method on the 2x2
//! Jacobian of the distortion.

use std::path::Path;

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use serra_motion::kinematics::{Joints, KinematicsError, Position};
use serra_motion::robot::ToolOffset;
use serra_motion::RobotModel;

/// Why a camera model cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum CameraModelError {
    /// The file could not be read.
    #[error("cannot read camera file {path}: {source}")]
    Read {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The file does not parse.
    #[error("camera file {path}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// The parser's message (with line and column).
        message: String,
    },
    /// A value is impossible.
    #[error("camera field {field}: {reason}")]
    Invalid {
        /// The field (`intrinsics.fx`, `laser.direction`...).
        field: String,
        /// What is wrong.
        reason: String,
    },
    /// The robot pose cannot be computed.
    #[error("robot pose: {0}")]
    Pose(#[from] KinematicsError),
}

/// Pinhole intrinsics (pixels) and the image size they belong to.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    /// Focal length along the image x axis (px).
    pub fx: f64,
    /// Focal length along the image y axis (px).
    pub fy: f64,
    /// Principal point, x (px, from the left edge of the image).
    pub cx: f64,
    /// Principal point, y (px, from the top edge).
    pub cy: f64,
    /// Image width (px).
    pub width: u32,
    /// Image height (px).
    pub height: u32,
}

/// Brown-Conrady distortion coefficients (OpenCV's k1, k2, p1, p2, k3).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Distortion {
    /// Radial, r^2 term.
    pub k1: f64,
    /// Radial, r^4 term.
    pub k2: f64,
    /// Tangential p1.
    pub p1: f64,
    /// Tangential p2.
    pub p2: f64,
    /// Radial, r^6 term (optional in files, default 0).
    #[serde(default)]
    pub k3: f64,
}

/// Where the camera sits on link 2.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CameraMount {
    /// Optical centre in the link-2 frame (x3, y3, z3; mm). z3 points
    /// down, so a camera 130 mm above the link-2 origin has z3 = -130.
    pub offset_mm: [f64; 3],
    /// Rotation of the image about the optical axis (deg): positive turns
    /// the camera x axis from x3 towards y3.
    pub yaw_deg: f64,
    /// Small tilt about the camera x axis (deg).
    #[serde(default)]
    pub tilt_x_deg: f64,
    /// Small tilt about the camera y axis (deg).
    #[serde(default)]
    pub tilt_y_deg: f64,
}

/// The laser pointer fixed beside the camera on link 2.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LaserMount {
    /// Exit point of the beam in the link-2 frame (mm).
    pub origin_mm: [f64; 3],
    /// Beam direction in the link-2 frame (need not be unit; z3 > 0 is down).
    pub direction: [f64; 3],
}

/// The whole camera model: intrinsics, distortion, mount and laser.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CameraModel {
    /// Pinhole intrinsics and image size.
    pub intrinsics: Intrinsics,
    /// Lens distortion.
    #[serde(default)]
    pub distortion: Distortion,
    /// The camera on link 2.
    pub mount: CameraMount,
    /// The laser pointer on link 2.
    pub laser: LaserMount,
}

impl Default for CameraModel {
    fn default() -> Self {
        Self::nominal()
    }
}

/// A ray in the base frame: origin and unit direction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ray {
    /// Start point (mm, base frame).
    pub origin: Vector3<f64>,
    /// Unit direction.
    pub dir: Vector3<f64>,
}

impl Ray {
    /// The point at distance `t` along the ray.
    pub fn at(&self, t: f64) -> Vector3<f64> {
        self.origin + self.dir * t
    }

    /// Where the ray meets the horizontal plane `x = plane_x` (base frame),
    /// or `None` when it runs parallel or away from it.
    pub fn hit_plane_x(&self, plane_x: f64) -> Option<(f64, Vector3<f64>)> {
        if self.dir.x.abs() < 1e-12 {
            return None;
        }
        let t = (plane_x - self.origin.x) / self.dir.x;
        (t > 0.0).then(|| (t, self.at(t)))
    }
}

fn vec3(a: [f64; 3]) -> Vector3<f64> {
    Vector3::new(a[0], a[1], a[2])
}

impl CameraModel {
    /// The nominal camera at 1280 x 960: fx = fy = 1100 px (about 0.58
    /// mm/px at the pot rims, 0.68 mm/px at the bench of the built-in
    /// scenario), mild barrel distortion, the optical centre 130 mm above
    /// the link-2 origin (750 mm above the bench at x = -620) and 60 mm out
    /// along x3; the laser 110 mm from it along -x3, tilted 8.5 deg towards
    /// the optical axis so that its spot moves with the height it hits.
    pub fn nominal() -> Self {
        Self {
            intrinsics: Intrinsics {
                fx: 1100.0,
                fy: 1100.0,
                cx: 640.0,
                cy: 480.0,
                width: 1280,
                height: 960,
            },
            distortion: Distortion {
                k1: -0.12,
                k2: 0.05,
                p1: 0.0005,
                p2: -0.0003,
                k3: 0.0,
            },
            mount: CameraMount {
                offset_mm: [60.0, 0.0, -130.0],
                yaw_deg: 0.0,
                tilt_x_deg: 0.0,
                tilt_y_deg: 0.0,
            },
            laser: LaserMount {
                origin_mm: [-50.0, 0.0, -120.0],
                direction: [0.15, 0.0, 1.0],
            },
        }
    }

    /// The same camera for an image of another size (the sensor binned or
    /// cropped to the same field of view): intrinsics scale with the width
    /// and height; distortion and mounts stay.
    pub fn scaled_to(&self, width: u32, height: u32) -> Self {
        let sx = width as f64 / self.intrinsics.width as f64;
        let sy = height as f64 / self.intrinsics.height as f64;
        let i = self.intrinsics;
        Self {
            intrinsics: Intrinsics {
                fx: i.fx * sx,
                fy: i.fy * sy,
                cx: i.cx * sx,
                cy: i.cy * sy,
                width,
                height,
            },
            ..*self
        }
    }

    /// Read a camera file: TOML (`.toml`) or JSON (anything else), then
    /// validate it.
    pub fn from_file(path: &Path) -> Result<Self, CameraModelError> {
        let text = std::fs::read_to_string(path).map_err(|source| CameraModelError::Read {
            path: path.display().to_string(),
            source,
        })?;
        let parse_err = |message: String| CameraModelError::Parse {
            path: path.display().to_string(),
            message,
        };
        let model: CameraModel = if path.extension().and_then(|e| e.to_str()) == Some("toml") {
            toml::from_str(&text).map_err(|e| parse_err(e.to_string()))?
        } else {
            serde_json::from_str(&text).map_err(|e| parse_err(e.to_string()))?
        };
        model.validate()?;
        Ok(model)
    }

    /// The model as a TOML camera file.
    pub fn to_toml_string(&self) -> String {
        toml::to_string_pretty(self).unwrap_or_default()
    }

    /// Check every number: finite, focal lengths and size positive, the
    /// laser direction non-zero, tilts small (|tilt| < 30 deg).
    pub fn validate(&self) -> Result<(), CameraModelError> {
        let bad = |field: &str, reason: &str| CameraModelError::Invalid {
            field: field.to_string(),
            reason: reason.to_string(),
        };
        let i = &self.intrinsics;
        for (f, v) in [("intrinsics.fx", i.fx), ("intrinsics.fy", i.fy)] {
            if !v.is_finite() || v <= 0.0 {
                return Err(bad(f, "must be a positive number of pixels"));
            }
        }
        for (f, v) in [("intrinsics.cx", i.cx), ("intrinsics.cy", i.cy)] {
            if !v.is_finite() {
                return Err(bad(f, "not a finite number"));
            }
        }
        if i.width == 0 || i.height == 0 {
            return Err(bad(
                "intrinsics.width/height",
                "image size must be positive",
            ));
        }
        let d = &self.distortion;
        for (f, v) in [
            ("distortion.k1", d.k1),
            ("distortion.k2", d.k2),
            ("distortion.p1", d.p1),
            ("distortion.p2", d.p2),
            ("distortion.k3", d.k3),
        ] {
            if !v.is_finite() || v.abs() > 10.0 {
                return Err(bad(f, "must be a finite number with |value| <= 10"));
            }
        }
        let m = &self.mount;
        if m.offset_mm.iter().any(|v| !v.is_finite()) {
            return Err(bad("mount.offset_mm", "not finite"));
        }
        if !m.yaw_deg.is_finite() {
            return Err(bad("mount.yaw_deg", "not a finite number"));
        }
        for (f, v) in [
            ("mount.tilt_x_deg", m.tilt_x_deg),
            ("mount.tilt_y_deg", m.tilt_y_deg),
        ] {
            if !v.is_finite() || v.abs() >= 30.0 {
                return Err(bad(f, "must be a small angle (|tilt| < 30 deg)"));
            }
        }
        if self.laser.origin_mm.iter().any(|v| !v.is_finite()) {
            return Err(bad("laser.origin_mm", "not finite"));
        }
        let dir = vec3(self.laser.direction);
        if !dir.iter().all(|v| v.is_finite()) || dir.norm() < 1e-9 {
            return Err(bad("laser.direction", "must be a finite, non-zero vector"));
        }
        Ok(())
    }

    /// Distort normalised image coordinates (x, y) = (X/Z, Y/Z).
    pub fn distort(&self, x: f64, y: f64) -> (f64, f64) {
        let d = &self.distortion;
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (d.k1 + r2 * (d.k2 + r2 * d.k3));
        (
            x * radial + 2.0 * d.p1 * x * y + d.p2 * (r2 + 2.0 * x * x),
            y * radial + d.p1 * (r2 + 2.0 * y * y) + 2.0 * d.p2 * x * y,
        )
    }

    /// Undistort: the normalised coordinates whose distortion is (xd, yd),
    /// by Newton's method. `None` if it does not converge (far outside the
    /// lens's useful field).
    pub fn undistort(&self, xd: f64, yd: f64) -> Option<(f64, f64)> {
        let d = &self.distortion;
        let (mut x, mut y) = (xd, yd);
        for _ in 0..30 {
            let (fx, fy) = self.distort(x, y);
            let (ex, ey) = (fx - xd, fy - yd);
            if ex.abs() < 1e-13 && ey.abs() < 1e-13 {
                return Some((x, y));
            }
            let r2 = x * x + y * y;
            let radial = 1.0 + r2 * (d.k1 + r2 * (d.k2 + r2 * d.k3));
            let drad = d.k1 + r2 * (2.0 * d.k2 + 3.0 * r2 * d.k3); // d radial / d r2
            let j11 = radial + 2.0 * x * x * drad + 2.0 * d.p1 * y + 6.0 * d.p2 * x;
            let j12 = 2.0 * x * y * drad + 2.0 * d.p1 * x + 2.0 * d.p2 * y;
            let j21 = 2.0 * x * y * drad + 2.0 * d.p1 * x + 2.0 * d.p2 * y;
            let j22 = radial + 2.0 * y * y * drad + 6.0 * d.p1 * y + 2.0 * d.p2 * x;
            let det = j11 * j22 - j12 * j21;
            if !det.is_finite() || det.abs() < 1e-12 {
                return None;
            }
            x -= (j22 * ex - j12 * ey) / det;
            y -= (-j21 * ex + j11 * ey) / det;
            if !x.is_finite() || !y.is_finite() {
                return None;
            }
        }
        let (fx, fy) = self.distort(x, y);
        ((fx - xd).abs() < 1e-9 && (fy - yd).abs() < 1e-9).then_some((x, y))
    }

    /// A camera-frame point to its pixel (u, v), or `None` behind the camera.
    pub fn project_camera(&self, p: &Vector3<f64>) -> Option<[f64; 2]> {
        if p.z <= 1e-9 {
            return None;
        }
        let (xd, yd) = self.distort(p.x / p.z, p.y / p.z);
        let i = &self.intrinsics;
        Some([i.fx * xd + i.cx, i.fy * yd + i.cy])
    }

    /// The unit ray (camera frame) through pixel (u, v).
    pub fn pixel_ray_camera(&self, px: [f64; 2]) -> Option<Vector3<f64>> {
        let i = &self.intrinsics;
        let (x, y) = self.undistort((px[0] - i.cx) / i.fx, (px[1] - i.cy) / i.fy)?;
        Some(Vector3::new(x, y, 1.0).normalize())
    }

    /// Whether a pixel lies inside the image.
    pub fn in_image(&self, px: [f64; 2]) -> bool {
        px[0] >= 0.0
            && px[1] >= 0.0
            && px[0] < self.intrinsics.width as f64
            && px[1] < self.intrinsics.height as f64
    }

    /// The camera frame in the link-2 frame.
    pub fn camera_in_link2(&self) -> Isometry3<f64> {
        let m = &self.mount;
        let rot = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), m.yaw_deg.to_radians())
            * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), m.tilt_x_deg.to_radians())
            * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), m.tilt_y_deg.to_radians());
        Isometry3::from_parts(Translation3::from(vec3(m.offset_mm)), rot)
    }

    /// The camera's view for a link-2 frame (base frame from link 2).
    pub fn view_from_link2(&self, link2: Isometry3<f64>) -> CameraView {
        CameraView {
            model: *self,
            link2,
            camera: link2 * self.camera_in_link2(),
        }
    }

    /// The camera's view for joint values.
    pub fn view_for_joints(&self, robot: &RobotModel, joints: &Joints) -> CameraView {
        self.view_from_link2(robot.link2_frame(joints))
    }

    /// The camera's view for robot commands (u1, u2, u3): FK, then link 2
    /// (the commands must lie in the box).
    pub fn view_for_commands(
        &self,
        robot: &RobotModel,
        commands: [f64; 3],
    ) -> Result<CameraView, CameraModelError> {
        let pose = robot.fk(commands, &ToolOffset::default())?;
        Ok(self.view_for_joints(robot, &pose.joints))
    }

    /// Commands (with u3 = 0, the tool axis up) that put the optical centre
    /// above the base-frame point (y, z), by the inverse kinematics with
    /// the camera offset as the tool.
    pub fn survey_commands(
        &self,
        robot: &RobotModel,
        y: f64,
        z: f64,
    ) -> Result<[f64; 3], CameraModelError> {
        let tool = ToolOffset {
            x3: self.mount.offset_mm[0],
            y3: self.mount.offset_mm[1],
            z3: 0.0,
        };
        let pose = robot.ik(&Position::new(0.0, y, z), &tool)?;
        Ok(pose.commands.0)
    }
}

/// A camera placed in the base frame: the model and the camera pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraView {
    /// The camera model.
    pub model: CameraModel,
    /// Link-2 frame in the base frame.
    pub link2: Isometry3<f64>,
    /// Camera frame in the base frame (base from camera).
    pub camera: Isometry3<f64>,
}

impl CameraView {
    /// The optical centre in the base frame.
    pub fn centre(&self) -> Position {
        Position::from_vector(self.camera.translation.vector)
    }

    /// A base-frame point to its pixel, or `None` behind the camera.
    pub fn project(&self, p: &Position) -> Option<[f64; 2]> {
        let pc = self
            .camera
            .inverse_transform_point(&Point3::from(p.to_vector()));
        self.model.project_camera(&pc.coords)
    }

    /// A base-frame vector point to its pixel (see [`CameraView::project`]).
    pub fn project_vec(&self, p: &Vector3<f64>) -> Option<[f64; 2]> {
        let pc = self.camera.inverse_transform_point(&Point3::from(*p));
        self.model.project_camera(&pc.coords)
    }

    /// Depth of a base-frame point along the optical axis (mm).
    pub fn depth(&self, p: &Vector3<f64>) -> f64 {
        self.camera.inverse_transform_point(&Point3::from(*p)).z
    }

    /// The base-frame ray through a pixel.
    pub fn pixel_ray(&self, px: [f64; 2]) -> Option<Ray> {
        let d = self.model.pixel_ray_camera(px)?;
        Some(Ray {
            origin: self.camera.translation.vector,
            dir: self.camera.rotation * d,
        })
    }

    /// The base-frame ray of a normalised (undistorted) image point.
    pub fn normalised_ray(&self, x: f64, y: f64) -> Ray {
        Ray {
            origin: self.camera.translation.vector,
            dir: self.camera.rotation * Vector3::new(x, y, 1.0).normalize(),
        }
    }

    /// Pixel to the base-frame point on the horizontal plane `x = plane_x`
    /// (e.g. the rim height of a pot), or `None` if the ray misses it.
    pub fn pixel_to_plane(&self, px: [f64; 2], plane_x: f64) -> Option<Position> {
        let ray = self.pixel_ray(px)?;
        ray.hit_plane_x(plane_x)
            .map(|(_, p)| Position::from_vector(p))
    }

    /// Millimetres per pixel on the plane `x = plane_x` at the image centre.
    pub fn mm_per_px(&self, plane_x: f64) -> f64 {
        let i = &self.model.intrinsics;
        let c = [i.cx, i.cy];
        match (
            self.pixel_to_plane(c, plane_x),
            self.pixel_to_plane([c[0] + 1.0, c[1]], plane_x),
        ) {
            (Some(a), Some(b)) => a.distance(&b),
            _ => f64::NAN,
        }
    }

    /// The size in pixels of `mm` on the plane `x = plane_x` at the image
    /// centre (see [`CameraView::mm_per_px`]), when the plane is in view.
    pub fn px_for_mm(&self, mm: f64, plane_x: f64) -> Option<f64> {
        let s = self.mm_per_px(plane_x);
        (s.is_finite() && s > 0.0).then(|| mm / s)
    }

    /// The image of the laser beam between the planes `x = x_lo` and
    /// `x = x_hi` (two end points, px), when both project into the image's
    /// plane.
    pub fn beam_segment(&self, x_lo: f64, x_hi: f64) -> Option<([f64; 2], [f64; 2])> {
        let ray = self.laser_ray();
        let (_, a) = ray.hit_plane_x(x_lo)?;
        let (_, b) = ray.hit_plane_x(x_hi)?;
        Some((self.project_vec(&a)?, self.project_vec(&b)?))
    }

    /// The laser beam in the base frame.
    pub fn laser_ray(&self) -> Ray {
        let l = &self.model.laser;
        Ray {
            origin: self
                .link2
                .transform_point(&Point3::from(vec3(l.origin_mm)))
                .coords,
            dir: (self.link2.rotation * vec3(l.direction)).normalize(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn survey_view() -> CameraView {
        let m = CameraModel::nominal();
        let robot = RobotModel::nominal();
        let u = m.survey_commands(&robot, 0.0, 1000.0).unwrap();
        m.view_for_commands(&robot, u).unwrap()
    }

    #[test]
    fn nominal_is_valid_and_round_trips_toml_and_json() {
        let m = CameraModel::nominal();
        m.validate().unwrap();
        let t = m.to_toml_string();
        let back: CameraModel = toml::from_str(&t).unwrap();
        assert_eq!(m, back);
        let j = serde_json::to_string(&m).unwrap();
        let back: CameraModel = serde_json::from_str(&j).unwrap();
        assert_eq!(m, back);
    }

    #[test]
    fn committed_camera_file_is_the_nominal_camera() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/camera.toml");
        assert_eq!(
            CameraModel::from_file(&path).unwrap(),
            CameraModel::nominal()
        );
    }

    #[test]
    fn bad_fields_are_named() {
        let mut m = CameraModel::nominal();
        m.intrinsics.fx = -1.0;
        assert!(m.validate().unwrap_err().to_string().contains("fx"));
        let mut m = CameraModel::nominal();
        m.laser.direction = [0.0; 3];
        assert!(m
            .validate()
            .unwrap_err()
            .to_string()
            .contains("laser.direction"));
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("cam.toml");
        std::fs::write(&p, "[intrinsics]\nfx = 1\n").unwrap();
        let e = CameraModel::from_file(&p).unwrap_err().to_string();
        assert!(e.contains("cam.toml"), "{e}");
    }

    #[test]
    fn camera_looks_down_from_750_mm_above_the_bench() {
        let v = survey_view();
        let c = v.centre();
        assert!((c.x - 130.0).abs() < 1e-9, "{c:?}");
        assert!(c.y.abs() < 1e-6 && (c.z - 1000.0).abs() < 1e-6, "{c:?}");
        // The optical axis points down (base -x).
        let axis = v.camera.rotation * Vector3::z();
        assert!((axis - Vector3::new(-1.0, 0.0, 0.0)).norm() < 1e-12);
        // The principal point sees the point straight below.
        let i = v.model.intrinsics;
        let p = v.pixel_to_plane([i.cx, i.cy], -620.0).unwrap();
        assert!((p.y - c.y).abs() < 1e-9 && (p.z - c.z).abs() < 1e-9);
        let s = v.mm_per_px(-510.0);
        assert!((0.5..0.7).contains(&s), "{s} mm/px at the rims");
    }

    #[test]
    fn known_point_projects_by_the_pinhole_formula() {
        let mut m = CameraModel::nominal();
        m.distortion = Distortion::default();
        let robot = RobotModel::nominal();
        let u = m.survey_commands(&robot, 0.0, 1000.0).unwrap();
        let v = m.view_for_commands(&robot, u).unwrap();
        // 100 mm along the camera x axis, 640 mm below the camera.
        let cam_x = v.camera.rotation * Vector3::x();
        let p = v.camera.translation.vector + cam_x * 100.0 + Vector3::new(-640.0, 0.0, 0.0);
        let px = v.project_vec(&p).unwrap();
        assert!((px[0] - (640.0 + 1100.0 * 100.0 / 640.0)).abs() < 1e-9);
        assert!((px[1] - 480.0).abs() < 1e-9);
    }

    #[test]
    fn laser_hits_near_the_image_centre_and_moves_with_height() {
        let v = survey_view();
        let ray = v.laser_ray();
        let (_, bench) = ray.hit_plane_x(-620.0).unwrap();
        let (_, canopy) = ray.hit_plane_x(-410.0).unwrap();
        let pb = v.project_vec(&bench).unwrap();
        let pc = v.project_vec(&canopy).unwrap();
        assert!(v.model.in_image(pb) && v.model.in_image(pc));
        assert!((pb[0] - pc[0]).abs() > 30.0, "{pb:?} {pc:?}");
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(500))]

        #[test]
        fn pixel_plane_pixel_round_trips(
            u in 0.0f64..1280.0, v in 0.0f64..960.0,
            plane in -650.0f64..-350.0,
            // k1 >= -0.2: with k1 = -0.25 and k2 = -0.05 the lens folds back
            // (r (1 + k1 r^2 + k2 r^4) peaks at 0.70) before the image corner
            // (0.727 in normalised units), so no ray reaches the corner and
            // there is nothing to round-trip; from -0.2 the peak is 0.755.
            k1 in -0.2f64..0.1, k2 in -0.05f64..0.1, p1 in -0.002f64..0.002, p2 in -0.002f64..0.002,
            yaw in -180.0f64..180.0, tilt in -5.0f64..5.0,
            y in -200.0f64..200.0, z in 500.0f64..1500.0,
        ) {
            let mut m = CameraModel::nominal();
            m.distortion = Distortion { k1, k2, p1, p2, k3: 0.0 };
            m.mount.yaw_deg = yaw;
            m.mount.tilt_x_deg = tilt;
            m.mount.tilt_y_deg = -tilt;
            let robot = RobotModel::nominal();
            let cmd = m.survey_commands(&robot, y, z).unwrap();
            let view = m.view_for_commands(&robot, cmd).unwrap();
            let p = view.pixel_to_plane([u, v], plane).unwrap();
            prop_assert!((p.x - plane).abs() < 1e-9);
            let back = view.project(&p).unwrap();
            prop_assert!((back[0] - u).abs() < 1e-6 && (back[1] - v).abs() < 1e-6,
                "{:?} -> {:?} -> {:?}", [u, v], p, back);
        }

        #[test]
        fn undistort_inverts_distort(x in -0.7f64..0.7, y in -0.55f64..0.55) {
            let m = CameraModel::nominal();
            let (xd, yd) = m.distort(x, y);
            let (ux, uy) = m.undistort(xd, yd).unwrap();
            prop_assert!((ux - x).abs() < 1e-10 && (uy - y).abs() < 1e-10);
        }
    }
}
