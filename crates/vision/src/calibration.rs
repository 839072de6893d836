//! Camera calibration on the robot: the camera's mount on link 2 (offset
//! and yaw) from known targets seen at several robot poses, the pixel scale
//! at bench and canopy height, and the laser's height check.
//!
//! Procedure ([`calibrate_with_renderer`] against the simulated camera, or
//! [`fit_mount`] on observations from the real one):
//! 1. Move the robot through several poses (commands u1..u3) over a set of
//!    targets whose base-frame positions are known (empty pots on the
//!    bench: their rim centres).
//! 2. In each frame, find the targets' pixels (the detector's rim fit) and
//!    pair each with its target through the current model (nearest
//!    projection).
//! 3. Solve by Levenberg-Marquardt (numeric Jacobian) for the mount offset
//!    (x3, y3, z3) and yaw minimising the reprojection error; the
//!    intrinsics stay (see [`crate::intrinsics`] for OpenCV's
//!    calibrateCamera on chessboard views, run before this step).
//! 4. Report the pixel scale at the bench and at canopy height through the
//!    calibrated model, and the laser spot's triangulated height on the
//!    bench (it must equal the bench height when the laser mount is right).
//!
//! The result is a camera file ([`CameraModel::to_toml_string`]).

use nalgebra::{DMatrix, DVector, Point3};
use serra_motion::kinematics::Position;
use serra_motion::scenario::Scenario;
use serra_motion::RobotModel;

use crate::camera_model::{CameraModel, CameraView};
use crate::detect::{DetectParams, Detector};
use crate::laser::triangulate;

/// Why a calibration failed.
#[derive(Debug, thiserror::Error)]
pub enum CalibrationError {
    /// Too few observations for the unknowns.
    #[error("calibration needs at least {need} target observations, got {got}")]
    TooFew {
        /// Needed.
        need: usize,
        /// Given.
        got: usize,
    },
    /// A pose cannot be computed.
    #[error("pose {commands:?}: {reason}")]
    Pose {
        /// The commands.
        commands: [f64; 3],
        /// Why.
        reason: String,
    },
    /// The solver did not converge.
    #[error("calibration did not converge: {0}")]
    Diverged(String),
    /// Rendering or detection failed.
    #[error("{0}")]
    Pipeline(String),
}

/// A known target seen at a pixel from a robot pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TargetObservation {
    /// Robot commands of the frame.
    pub commands: [f64; 3],
    /// Where the target was found (px, corner-origin convention).
    pub pixel: [f64; 2],
    /// The target's base-frame position (mm).
    pub target: Position,
}

/// The fitted mount and its quality.
#[derive(Debug, Clone)]
pub struct MountFit {
    /// The calibrated camera.
    pub model: CameraModel,
    /// Reprojection error, root mean square (px).
    pub rms_px: f64,
    /// Largest reprojection error (px).
    pub max_px: f64,
    /// Observations used.
    pub observations: usize,
    /// Solver iterations.
    pub iterations: usize,
}

fn with_params(m: &CameraModel, p: &[f64]) -> CameraModel {
    let mut c = *m;
    c.mount.offset_mm = [p[0], p[1], p[2]];
    c.mount.yaw_deg = p[3];
    c
}

fn residuals(
    m: &CameraModel,
    robot: &RobotModel,
    obs: &[TargetObservation],
) -> Result<DVector<f64>, CalibrationError> {
    let mut r = DVector::zeros(2 * obs.len());
    for (k, o) in obs.iter().enumerate() {
        let v = m
            .view_for_commands(robot, o.commands)
            .map_err(|e| CalibrationError::Pose {
                commands: o.commands,
                reason: e.to_string(),
            })?;
        let px = v.project(&o.target).unwrap_or([1e6, 1e6]);
        r[2 * k] = px[0] - o.pixel[0];
        r[2 * k + 1] = px[1] - o.pixel[1];
    }
    Ok(r)
}

/// [`fit_mount`], then again without the observations whose error exceeds
/// three times the median (mismatched or badly detected targets), twice.
pub fn fit_mount_robust(
    start: &CameraModel,
    robot: &RobotModel,
    obs: &[TargetObservation],
) -> Result<MountFit, CalibrationError> {
    let mut keep = obs.to_vec();
    let mut fit = fit_mount(start, robot, &keep)?;
    for _ in 0..2 {
        let r = residuals(&fit.model, robot, &keep)?;
        let mut e: Vec<f64> = (0..keep.len())
            .map(|k| r[2 * k].hypot(r[2 * k + 1]))
            .collect();
        let mut sorted = e.clone();
        sorted.sort_by(f64::total_cmp);
        let gate = (3.0 * sorted[sorted.len() / 2]).max(0.5);
        let mut next = Vec::new();
        for (o, err) in keep.iter().zip(e.drain(..)) {
            if err <= gate {
                next.push(*o);
            }
        }
        if next.len() < 3 || next.len() == keep.len() {
            break;
        }
        keep = next;
        fit = fit_mount(&fit.model, robot, &keep)?;
    }
    Ok(fit)
}

/// Fit the mount offset and yaw to target observations, starting from
/// `start` (intrinsics and laser kept).
pub fn fit_mount(
    start: &CameraModel,
    robot: &RobotModel,
    obs: &[TargetObservation],
) -> Result<MountFit, CalibrationError> {
    if obs.len() < 3 {
        return Err(CalibrationError::TooFew {
            need: 3,
            got: obs.len(),
        });
    }
    let mut p = vec![
        start.mount.offset_mm[0],
        start.mount.offset_mm[1],
        start.mount.offset_mm[2],
        start.mount.yaw_deg,
    ];
    let steps = [1e-3, 1e-3, 1e-3, 1e-4];
    let mut lambda = 1e-3;
    let mut r = residuals(&with_params(start, &p), robot, obs)?;
    let mut cost = r.norm_squared();
    let mut iterations = 0;
    for it in 0..100 {
        iterations = it + 1;
        let mut j = DMatrix::zeros(r.len(), 4);
        for k in 0..4 {
            let mut a = p.clone();
            let mut b = p.clone();
            a[k] += steps[k];
            b[k] -= steps[k];
            let ra = residuals(&with_params(start, &a), robot, obs)?;
            let rb = residuals(&with_params(start, &b), robot, obs)?;
            j.set_column(k, &((ra - rb) / (2.0 * steps[k])));
        }
        let jt = j.transpose();
        let g = &jt * &r;
        let mut improved = false;
        for _ in 0..10 {
            let mut a = &jt * &j;
            for d in 0..4 {
                a[(d, d)] *= 1.0 + lambda;
            }
            let Some(delta) = a.lu().solve(&(-&g)) else {
                lambda *= 10.0;
                continue;
            };
            let trial: Vec<f64> = p.iter().zip(delta.iter()).map(|(x, d)| x + d).collect();
            let rt = residuals(&with_params(start, &trial), robot, obs)?;
            let ct = rt.norm_squared();
            if ct < cost {
                let small = delta.norm() < 1e-7;
                p = trial;
                r = rt;
                cost = ct;
                lambda = (lambda / 10.0).max(1e-9);
                improved = true;
                if small {
                    break;
                }
                break;
            }
            lambda *= 10.0;
        }
        if !improved || g.norm() < 1e-9 {
            break;
        }
    }
    if !cost.is_finite() {
        return Err(CalibrationError::Diverged(format!("cost {cost}")));
    }
    let n = obs.len();
    let per: Vec<f64> = (0..n).map(|k| r[2 * k].hypot(r[2 * k + 1])).collect();
    let mut model = with_params(start, &p);
    model.mount.yaw_deg = (model.mount.yaw_deg + 180.0).rem_euclid(360.0) - 180.0;
    Ok(MountFit {
        model,
        rms_px: (cost / n as f64).sqrt(),
        max_px: per.iter().copied().fold(0.0, f64::max),
        observations: n,
        iterations,
    })
}

/// Pixel scale (mm/px at the image centre) at the bench and at a canopy
/// height above it, for a view.
pub fn pixel_scales(view: &CameraView, bench_x: f64, canopy_above_bench_mm: f64) -> (f64, f64) {
    (
        view.mm_per_px(bench_x),
        view.mm_per_px(bench_x + canopy_above_bench_mm),
    )
}

/// The surface height (base-frame x) under a laser spot: the pixel ray
/// triangulated with the beam, and the gap between the two rays (mm).
pub fn laser_height(view: &CameraView, spot_px: [f64; 2]) -> Option<(f64, f64)> {
    let ray = view.pixel_ray(spot_px)?;
    let beam = view.laser_ray();
    let (p, gap) = triangulate(
        Point3::from(ray.origin),
        ray.dir,
        Point3::from(beam.origin),
        beam.dir,
    )?;
    Some((p.x, gap))
}

/// Pair detected pixels with known targets: each pixel to the target whose
/// projection through `guess` is nearest, within `gate_px`.
pub fn pair_targets(
    guess: &CameraView,
    commands: [f64; 3],
    pixels: &[[f64; 2]],
    targets: &[Position],
    gate_px: f64,
) -> Vec<TargetObservation> {
    let mut out = Vec::new();
    for px in pixels {
        let best = targets
            .iter()
            .filter_map(|t| {
                guess
                    .project(t)
                    .map(|q| ((q[0] - px[0]).hypot(q[1] - px[1]), *t))
            })
            .min_by(|a, b| a.0.total_cmp(&b.0));
        if let Some((d, t)) = best {
            if d < gate_px {
                out.push(TargetObservation {
                    commands,
                    pixel: *px,
                    target: t,
                });
            }
        }
    }
    out
}

/// The calibration report of [`calibrate_with_renderer`].
#[derive(Debug, Clone)]
pub struct SimulatedCalibration {
    /// The fit.
    pub fit: MountFit,
    /// Mount offset error after calibration (mm), per axis.
    pub offset_err_mm: [f64; 3],
    /// Yaw error after calibration (deg).
    pub yaw_err_deg: f64,
    /// mm/px at the bench and at 200 mm above it (first pose).
    pub scales: (f64, f64),
    /// Laser spot height on the bench minus the bench height (mm), per
    /// frame where the spot was found.
    pub laser_height_err_mm: Vec<f64>,
}

/// The whole procedure against the simulated camera: render a pallet of
/// empty pots with the `truth` camera at `poses`, detect the rims, pair
/// them with the known rim centres through `start`, fit the mount, and
/// compare with `truth`.
pub fn calibrate_with_renderer(
    truth: &CameraModel,
    start: &CameraModel,
    robot: &RobotModel,
    poses: &[[f64; 3]],
) -> Result<SimulatedCalibration, CalibrationError> {
    let mut scenario = Scenario::generate(11, 1);
    for pot in &mut scenario.pallets[0].pots {
        pot.plant = None;
    }
    let y = scenario.conveyor.work_y;
    let targets: Vec<Position> = scenario
        .placed_at(0, y)
        .iter()
        .map(|p| p.rim_centre)
        .collect();
    let conditions = crate::render::nominal_conditions();
    let mut obs = Vec::new();
    let mut laser_err = Vec::new();
    let pot_mm = 65.0;
    for (k, u) in poses.iter().enumerate() {
        let req = crate::render::RenderRequest {
            scenario: &scenario,
            pallets: vec![(0, y)],
            robot,
            camera: truth,
            commands: *u,
            laser_on: true,
            conditions: &conditions,
            noise_seed: 1000 + k as u64,
        };
        let frame =
            crate::render::render(&req).map_err(|e| CalibrationError::Pipeline(e.to_string()))?;
        let mat = rgb_to_mat(&frame.image)?;
        let guess = start
            .view_for_commands(robot, *u)
            .map_err(|e| CalibrationError::Pose {
                commands: *u,
                reason: e.to_string(),
            })?;
        let mut det = Detector::new(DetectParams {
            pot_radius_px: Some(pot_mm / guess.mm_per_px(scenario.bench_x + 110.0)),
            ..Default::default()
        })
        .map_err(|e| CalibrationError::Pipeline(e.to_string()))?;
        let d = det
            .detect(&mat)
            .map_err(|e| CalibrationError::Pipeline(e.to_string()))?;
        let pixels: Vec<[f64; 2]> = d.empty_pots.iter().map(|e| e.center_px).collect();
        let gate = 0.8 * pot_mm / guess.mm_per_px(scenario.bench_x + 110.0);
        obs.extend(pair_targets(&guess, *u, &pixels, &targets, gate));
        if let Some(s) = d.laser_spot {
            if let Ok(v) = truth.view_for_commands(robot, *u) {
                if let Some((x, gap)) = laser_height(&v, s.center_px) {
                    if gap < 5.0
                        && frame.truth.laser.as_ref().map(|l| l.surface)
                            == Some(crate::ground_truth::SurfaceKind::Bench)
                    {
                        laser_err.push(x - scenario.bench_x);
                    }
                }
            }
        }
    }
    let fit = fit_mount_robust(start, robot, &obs)?;
    let t = truth.mount;
    let f = fit.model.mount;
    let view =
        fit.model
            .view_for_commands(robot, poses[0])
            .map_err(|e| CalibrationError::Pose {
                commands: poses[0],
                reason: e.to_string(),
            })?;
    Ok(SimulatedCalibration {
        offset_err_mm: [
            f.offset_mm[0] - t.offset_mm[0],
            f.offset_mm[1] - t.offset_mm[1],
            f.offset_mm[2] - t.offset_mm[2],
        ],
        yaw_err_deg: f.yaw_deg - t.yaw_deg,
        scales: pixel_scales(&view, scenario.bench_x, 200.0),
        laser_height_err_mm: laser_err,
        fit,
    })
}

/// An RGB image as an 8-bit BGR OpenCV frame.
pub fn rgb_to_mat(img: &image::RgbImage) -> Result<opencv::core::Mat, CalibrationError> {
    use opencv::prelude::*;
    let (w, h) = (img.width() as i32, img.height() as i32);
    let mut bgr: Vec<u8> = Vec::with_capacity(img.as_raw().len());
    for p in img.as_raw().chunks_exact(3) {
        bgr.extend_from_slice(&[p[2], p[1], p[0]]);
    }
    let flat = opencv::core::Mat::from_slice(&bgr)
        .map_err(|e| CalibrationError::Pipeline(e.to_string()))?;
    let m = flat
        .reshape(3, h)
        .and_then(|m| m.try_clone())
        .map_err(|e| CalibrationError::Pipeline(e.to_string()))?;
    debug_assert_eq!(m.cols(), w);
    Ok(m)
}

/// Survey poses over the built-in pallet: a 3 x 3 pattern of camera
/// positions (y, z) around the pallet centre.
pub fn survey_poses(model: &CameraModel, robot: &RobotModel) -> Vec<[f64; 3]> {
    let mut out = Vec::new();
    for dy in [-120.0, 0.0, 120.0] {
        for dz in [850.0, 1000.0, 1150.0] {
            if let Ok(u) = model.survey_commands(robot, dy, dz) {
                out.push(u);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn perturbed() -> CameraModel {
        let mut m = CameraModel::nominal();
        m.mount.offset_mm[0] += 6.0;
        m.mount.offset_mm[1] -= 4.0;
        m.mount.offset_mm[2] += 3.0;
        m.mount.yaw_deg += 1.5;
        m
    }

    #[test]
    fn exact_observations_recover_the_mount() {
        let truth = perturbed();
        let robot = RobotModel::nominal();
        let poses = survey_poses(&truth, &robot);
        let targets: Vec<Position> = (0..3)
            .flat_map(|r| {
                (0..5).map(move |c| {
                    Position::new(-510.0, (r as f64 - 1.0) * 180.0, 640.0 + c as f64 * 180.0)
                })
            })
            .collect();
        let mut obs = Vec::new();
        for u in &poses {
            let v = truth.view_for_commands(&robot, *u).unwrap();
            for t in &targets {
                if let Some(px) = v.project(t).filter(|p| v.model.in_image(*p)) {
                    obs.push(TargetObservation {
                        commands: *u,
                        pixel: px,
                        target: *t,
                    });
                }
            }
        }
        let fit = fit_mount(&CameraModel::nominal(), &robot, &obs).unwrap();
        let (f, t) = (fit.model.mount, truth.mount);
        for k in 0..3 {
            assert!(
                (f.offset_mm[k] - t.offset_mm[k]).abs() < 1e-3,
                "{:?} vs {:?}",
                f,
                t
            );
        }
        assert!((f.yaw_deg - t.yaw_deg).abs() < 1e-4);
        assert!(fit.rms_px < 1e-3);
    }

    #[test]
    fn too_few_observations_are_refused() {
        let e = fit_mount(&CameraModel::nominal(), &RobotModel::nominal(), &[]).unwrap_err();
        assert!(e.to_string().contains("at least 3"));
    }

    #[test]
    fn rendered_views_of_empty_pots_recover_a_perturbed_mount() {
        // Small frames keep the render fast; the camera scales with them.
        let truth = perturbed().scaled_to(640, 480);
        let start = CameraModel::nominal().scaled_to(640, 480);
        let robot = RobotModel::nominal();
        let poses: Vec<[f64; 3]> = survey_poses(&start, &robot)
            .into_iter()
            .step_by(2)
            .collect();
        let r = calibrate_with_renderer(&truth, &start, &robot, &poses).unwrap();
        assert!(
            r.fit.observations >= 10,
            "{} observations",
            r.fit.observations
        );
        // Across the image (x3, y3) and yaw are well determined; the height
        // z3 only through the target spacing (scale), which the rim
        // detection's perspective bias limits to several mm. Started from
        // errors of 6, 4, 3 mm and 1.5 deg.
        let e = r.offset_err_mm;
        assert!(
            e[0].abs() < 1.5 && e[1].abs() < 1.5,
            "offset error {e:?} mm ({:?})",
            r.fit
        );
        assert!(e[2].abs() < 10.0, "height error {} mm", e[2]);
        assert!(r.yaw_err_deg.abs() < 0.2, "yaw error {} deg", r.yaw_err_deg);
        assert!(r.fit.rms_px < 3.0, "rms {} px", r.fit.rms_px);
        let (bench, canopy) = r.scales;
        assert!(
            canopy < bench && bench > 0.5 && bench < 2.0,
            "{bench} {canopy}"
        );
    }
}
