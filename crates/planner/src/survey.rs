//! Survey poses: camera poses that cover the pallet with overlap, ordered
//! for time.
//!
//! The camera rides on link 2 (at `camera_x3_mm`, `camera_y3_mm` in the
//! link-2 frame, looking straight down), so its footprint on the bench is a
//! rectangle `fov_x3_mm` x `fov_y3_mm` (the field of view at bench height,
//! a simple pinhole footprint model) centred under the camera and turned
//! with theta2: the x3 axis points along (y, z) = (-sin theta2, cos theta2).
//! Each view counts only its core, the footprint shrunk by
//! `overlap_frac / 2` on every side, so neighbouring views overlap by at
//! least `overlap_frac`.
//!
//! Poses start on a lattice of the core's smaller side; sample points of
//! the pallet (every 10 mm) not covered by any core then get a pose of
//! their own, centred on them, until all are covered or no reachable pose
//! helps. Poses are ordered serpentine along the belt rows, and the move
//! time between them comes from the same timer as the visits.

use serde::{Deserialize, Serialize};
use serra_motion::kinematics::Position;
use serra_motion::robot::{RobotModel, ToolOffset};

use crate::clearance::Yz;
use crate::params::{PalletParams, SurveyParams};
use crate::timer::MoveTimer;

/// One camera pose.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SurveyPose {
    /// Footprint centre on the bench (y, z in mm; x is the bench).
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

struct Footprint {
    c: Yz,
    ax: Yz,
    half_x: f64,
    half_y: f64,
}

impl Footprint {
    fn contains(&self, p: Yz) -> bool {
        let (dy, dz) = (p.y - self.c.y, p.z - self.c.z);
        let along_x = dy * self.ax.y + dz * self.ax.z;
        let along_y = -dy * self.ax.z + dz * self.ax.y;
        along_x.abs() <= self.half_x && along_y.abs() <= self.half_y
    }
}

/// Plan the survey of the pallet.
pub fn plan_survey(
    robot: &RobotModel,
    sp: &SurveyParams,
    pallet: &PalletParams,
    timer: &dyn MoveTimer,
) -> SurveyPlan {
    let cam = ToolOffset {
        x3: sp.camera_x3_mm,
        y3: sp.camera_y3_mm,
        z3: 0.0,
    };
    let shrink = 1.0 - sp.overlap_frac;
    let (hx, hy) = (0.5 * sp.fov_x3_mm * shrink, 0.5 * sp.fov_y3_mm * shrink);
    // A pose whose footprint centre is at (y, z), if reachable.
    let pose_at = |c: Yz| -> Option<(SurveyPose, Footprint)> {
        let top = Position::new(-robot.k3 * robot.u_min[2], c.y, c.z);
        let pose = robot.ik(&top, &cam).ok()?;
        let th = pose.joints.theta2;
        Some((
            SurveyPose {
                centre: Position::new(pallet.bench_x, c.y, c.z),
                commands: pose.commands.0,
                theta2_deg: th.to_degrees(),
            },
            Footprint {
                c,
                ax: Yz::new(-th.sin(), th.cos()),
                half_x: hx,
                half_y: hy,
            },
        ))
    };
    let (y0, y1) = (
        pallet.centre_y - pallet.length_y_mm / 2.0,
        pallet.centre_y + pallet.length_y_mm / 2.0,
    );
    let (z0, z1) = (
        pallet.centre_z - pallet.width_z_mm / 2.0,
        pallet.centre_z + pallet.width_z_mm / 2.0,
    );
    let step = 2.0 * hx.min(hy);
    let ny = ((pallet.length_y_mm / step).ceil() as usize).max(1);
    let nz = ((pallet.width_z_mm / step).ceil() as usize).max(1);
    let mut rows: Vec<Vec<(SurveyPose, Footprint)>> = Vec::new();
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
    let mut samples = Vec::new();
    let mut y = y0;
    while y <= y1 + 1e-9 {
        let mut z = z0;
        while z <= z1 + 1e-9 {
            samples.push(Yz::new(y, z));
            z += 10.0;
        }
        y += 10.0;
    }
    // Repair: a pose on the first uncovered sample, while it helps.
    let mut extra: Vec<(SurveyPose, Footprint)> = Vec::new();
    let mut unhelpful: Vec<usize> = Vec::new();
    loop {
        let covered = |p: Yz,
                       rows: &Vec<Vec<(SurveyPose, Footprint)>>,
                       extra: &Vec<(SurveyPose, Footprint)>| {
            rows.iter()
                .flatten()
                .chain(extra.iter())
                .any(|(_, f)| f.contains(p))
        };
        let miss = samples
            .iter()
            .enumerate()
            .find(|(i, p)| !unhelpful.contains(i) && !covered(**p, &rows, &extra));
        let Some((i, p)) = miss else { break };
        match pose_at(*p) {
            Some(pf) if extra.len() < 64 => extra.push(pf),
            _ => unhelpful.push(i),
        }
        if unhelpful.len() > samples.len() / 2 {
            break;
        }
    }
    let covered_n = samples
        .iter()
        .filter(|p| {
            rows.iter()
                .flatten()
                .chain(extra.iter())
                .any(|(_, f)| f.contains(**p))
        })
        .count();
    // Serpentine over the lattice rows, then the repair poses.
    let mut poses = Vec::new();
    for (i, row) in rows.into_iter().enumerate() {
        let mut r: Vec<SurveyPose> = row.into_iter().map(|(p, _)| p).collect();
        if i % 2 == 1 {
            r.reverse();
        }
        poses.extend(r);
    }
    poses.extend(extra.into_iter().map(|(p, _)| p));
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
    use crate::timer::ScurveTimer;

    #[test]
    fn covers_the_default_pallet_with_reachable_poses() {
        let robot = RobotModel::nominal();
        let s = plan_survey(
            &robot,
            &SurveyParams::default(),
            &PalletParams::default(),
            &ScurveTimer::default(),
        );
        assert!(s.coverage > 0.999, "coverage {}", s.coverage);
        assert!(!s.poses.is_empty());
        for p in &s.poses {
            assert!(robot.in_box(p.commands, 1e-9));
        }
        // A narrower camera needs more views.
        let narrow = SurveyParams {
            fov_x3_mm: 300.0,
            fov_y3_mm: 225.0,
            ..Default::default()
        };
        let t = plan_survey(
            &robot,
            &narrow,
            &PalletParams::default(),
            &ScurveTimer::default(),
        );
        assert!(t.poses.len() > s.poses.len());
    }
}
