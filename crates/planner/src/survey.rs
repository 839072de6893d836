//! Survey poses: camera poses that cover the pallet with overlap, ordered
//! for time.
//!
//! The camera is the vision crate's model
//! ([`serra_vision::camera_model::CameraModel`]): it rides on link 2 and
//! turns with theta2, so a pose's footprint is whatever bench points
//! project inside the image, through the real projection of that pose
//! (distortion included). A view counts only its core: the image shrunk by
//! `overlap_frac / 2` on every side, so neighbouring views overlap by at
//! least `overlap_frac`, and by at least `whole_plant_mm` (the canopy
//! radius of a large plant) from the border, so that every stem lies in
//! a view that holds its whole canopy.
//!
//! Poses start on a lattice whose pitch is the core's smaller side at the
//! bench (from the mm per pixel there); sample points of the pallet (every
//! 10 mm) not inside any core then get a pose of their own, centred on
//! them, until all are covered or no reachable pose helps. Poses are
//! ordered serpentine along the rows, and the move time between them comes
//! from the same timer as the visits.

use serde::{Deserialize, Serialize};
use serra_motion::kinematics::Position;
use serra_motion::robot::RobotModel;
use serra_vision::camera_model::{CameraModel, CameraView};

use crate::clearance::{FastMap, Yz};
use crate::params::{PalletParams, SurveyParams};
use crate::timer::MoveTimer;

/// One camera pose.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SurveyPose {
    /// The point on the bench under the optical centre (mm).
    pub centre: Position,
    /// Commands [u1, u2, u3] (u3 at the top of the tool axis).
    pub commands: [f64; 3],
    /// theta2 (deg): the footprint's turn.
    pub theta2_deg: f64,
}

/// The survey of one pallet.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct SurveyPlan {
    /// Poses in visiting order.
    pub poses: Vec<SurveyPose>,
    /// Fraction of the pallet's sample points inside some view's core.
    pub coverage: f64,
    /// Moves between poses plus frame grabs (s).
    pub time_s: f64,
}

/// The core's margins (u, v) px of a `w` x `h` image at `mmpx` mm per px
/// on the bench: `overlap_frac / 2` of the image, and at least
/// `whole_plant_mm` while the core keeps a fifth of the image.
fn core_margins_px(sp: &SurveyParams, (w, h): (f64, f64), mmpx: f64) -> (f64, f64) {
    let m = sp.overlap_frac / 2.0;
    let plant = sp.whole_plant_mm / mmpx;
    (
        (m * w).max(plant.min(0.4 * w)),
        (m * h).max(plant.min(0.4 * h)),
    )
}

/// Plan the survey of the pallet.
pub fn plan_survey(
    robot: &RobotModel,
    camera: &CameraModel,
    sp: &SurveyParams,
    pallet: &PalletParams,
    timer: &dyn MoveTimer,
) -> SurveyPlan {
    let (w, h) = (
        camera.intrinsics.width as f64,
        camera.intrinsics.height as f64,
    );
    let pose_at = |c: Yz| -> Option<(SurveyPose, CameraView)> {
        let u = camera.survey_commands(robot, c.y, c.z).ok()?;
        let pose = robot
            .fk(u, &serra_motion::robot::ToolOffset::default())
            .ok()?;
        let view = camera.view_for_joints(robot, &pose.joints);
        Some((
            SurveyPose {
                centre: Position::new(pallet.bench_x, c.y, c.z),
                commands: u,
                theta2_deg: pose.joints.theta2.to_degrees(),
            },
            view,
        ))
    };
    let (y0, z0) = (
        pallet.centre_y - pallet.length_y_mm / 2.0,
        pallet.centre_z - pallet.width_z_mm / 2.0,
    );
    // The core, and the lattice pitch from its size, at the bench under a
    // central pose.
    let mmpx = pose_at(Yz::new(pallet.centre_y, pallet.centre_z))
        .map(|(_, v)| v.mm_per_px(pallet.bench_x))
        .filter(|v| v.is_finite() && *v > 0.0)
        .unwrap_or(0.7);
    let (mu, mv) = core_margins_px(sp, (w, h), mmpx);
    let in_core = |view: &CameraView, p: Yz| -> bool {
        match view.project(&Position::new(pallet.bench_x, p.y, p.z)) {
            Some(px) => px[0] >= mu && px[0] <= w - mu && px[1] >= mv && px[1] <= h - mv,
            None => false,
        }
    };
    let step = mmpx * (w - 2.0 * mu).min(h - 2.0 * mv);
    let ny = ((pallet.length_y_mm / step).ceil() as usize).max(1);
    let nz = ((pallet.width_z_mm / step).ceil() as usize).max(1);
    let mut rows: Vec<Vec<(SurveyPose, CameraView)>> = Vec::new();
    for iy in 0..ny {
        let y = y0 + (iy as f64 + 0.5) * pallet.length_y_mm / ny as f64;
        let mut row = Vec::new();
        for iz in 0..nz {
            let z = z0 + (iz as f64 + 0.5) * pallet.width_z_mm / nz as f64;
            if let Some(p) = pose_at(Yz::new(y, z)) {
                row.push(p);
            }
        }
        rows.push(row);
    }
    // Samples every 10 mm (coarser on huge pallets: at most ~20,000).
    let area = pallet.length_y_mm * pallet.width_z_mm;
    let ds = (area / 20_000.0).sqrt().max(10.0);
    let ns_y = (pallet.length_y_mm / ds).floor() as usize + 1;
    let ns_z = (pallet.width_z_mm / ds).floor() as usize + 1;
    let samples: Vec<Yz> = (0..ns_y)
        .flat_map(|i| (0..ns_z).map(move |j| Yz::new(y0 + ds * i as f64, z0 + ds * j as f64)))
        .collect();
    // Only views whose centre is within a footprint diagonal can see a sample.
    let reach = step * 2.0;
    let near =
        |pose: &SurveyPose, p: Yz| Yz::new(pose.centre.y, pose.centre.z).dist2(p) < reach * reach;
    // The lattice poses in buckets of `reach`: a sample can only be seen
    // from the 3 x 3 buckets around its own.
    let bucket = |p: Yz| {
        (
            ((p.y - y0) / reach).floor() as i64,
            ((p.z - z0) / reach).floor() as i64,
        )
    };
    let mut buckets: FastMap<(i64, i64), Vec<(usize, usize)>> = FastMap::default();
    for (r, row) in rows.iter().enumerate() {
        for (k, (pose, _)) in row.iter().enumerate() {
            buckets
                .entry(bucket(Yz::new(pose.centre.y, pose.centre.z)))
                .or_default()
                .push((r, k));
        }
    }
    // Neighbouring samples mostly fall in the same view: try the view that
    // covered the last one first (only the speed depends on the order).
    let mut last: Option<(usize, usize)> = None;
    let mut covered: Vec<bool> = samples
        .iter()
        .map(|p| {
            let sees = |(r, k): (usize, usize)| {
                let (pose, view) = &rows[r][k];
                near(pose, *p) && in_core(view, *p)
            };
            if last.is_some_and(sees) {
                return true;
            }
            let (by, bz) = bucket(*p);
            let found = (by - 1..=by + 1)
                .flat_map(|gy| (bz - 1..=bz + 1).map(move |gz| (gy, gz)))
                .filter_map(|g| buckets.get(&g))
                .flatten()
                .copied()
                .find(|&rk| sees(rk));
            if found.is_some() {
                last = found;
            }
            found.is_some()
        })
        .collect();
    // Repair: a pose on the first uncovered sample, while it helps.
    let mut extra: Vec<SurveyPose> = Vec::new();
    let mut give_up = vec![false; samples.len()];
    let mut next = 0;
    while extra.len() < 64 {
        let Some(i) = (next..samples.len()).find(|&i| !covered[i] && !give_up[i]) else {
            break;
        };
        // Centred on the sample, or pulled towards the pallet centre when
        // the camera cannot be put right above it.
        let centre = Yz::new(pallet.centre_y, pallet.centre_z);
        let found = [0.0, 0.1, 0.2, 0.3, 0.45, 0.6].iter().find_map(|t| {
            let c = Yz::new(
                samples[i].y + t * (centre.y - samples[i].y),
                samples[i].z + t * (centre.z - samples[i].z),
            );
            pose_at(c).filter(|(_, v)| in_core(v, samples[i]))
        });
        next = i;
        match found {
            Some((pose, view)) => {
                for (k, p) in samples.iter().enumerate() {
                    if !covered[k] && near(&pose, *p) && in_core(&view, *p) {
                        covered[k] = true;
                    }
                }
                extra.push(pose);
            }
            None => give_up[i] = true,
        }
    }
    let covered_n = covered.iter().filter(|c| **c).count();
    let mut poses = Vec::new();
    for (i, row) in rows.into_iter().enumerate() {
        let mut r: Vec<SurveyPose> = row.into_iter().map(|(p, _)| p).collect();
        if i % 2 == 1 {
            r.reverse();
        }
        poses.extend(r);
    }
    poses.extend(extra);
    let time_s = poses
        .windows(2)
        .map(|w| timer.move_duration(w[0].commands, w[1].commands))
        .sum::<f64>()
        + poses.len() as f64 * sp.grab_ms / 1000.0;
    SurveyPlan {
        coverage: if samples.is_empty() {
            1.0
        } else {
            covered_n as f64 / samples.len() as f64
        },
        poses,
        time_s,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::timer::TrajectoryTimer;

    #[test]
    fn covers_the_default_pallet_with_reachable_poses() {
        let robot = RobotModel::nominal();
        let cam = CameraModel::nominal();
        let timer = TrajectoryTimer::default();
        let sp = SurveyParams::default();
        let pallet = PalletParams::default();
        let s = plan_survey(&robot, &cam, &sp, &pallet, &timer);
        assert!(s.coverage > 0.999, "coverage {}", s.coverage);
        assert!(!s.poses.is_empty());
        for p in &s.poses {
            assert!(robot.in_box(p.commands, 1e-9));
        }
        // A longer focal length (narrower view) needs more poses.
        let mut narrow = cam;
        narrow.intrinsics.fx *= 2.0;
        narrow.intrinsics.fy *= 2.0;
        let t = plan_survey(&robot, &narrow, &sp, &pallet, &timer);
        assert!(
            t.poses.len() > s.poses.len(),
            "{} vs {}",
            t.poses.len(),
            s.poses.len()
        );
    }
}
