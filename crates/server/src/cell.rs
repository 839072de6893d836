//! One job on the cell, end to end: home, survey the pallet with the camera
//! on link 2, merge the detections into a plant map, plan the visits, and
//! treat plant by plant through the controller, reporting as it goes.
//!
//! This is what `serra demo` runs on the built-in simulated cell, and what
//! the HTTP job runner will drive: it takes a cancel flag and reports
//! [`JobEvent`]s through a callback, and every stage's result is plain
//! serde data.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use opencv::core::{Mat, Vec3b};
use opencv::prelude::*;
use serde::Serialize;
use serra_motion::controller::{
    Action, ControlConfig, Controller, ControllerHandle, JobOutcome, PathKind, State, Target,
    Waypoint,
};
use serra_motion::link::HardwareLink;
use serra_motion::RobotModel;
use serra_planner::params::{PlanParams, Task};
use serra_planner::plan::{plan, Plan, PlanInput};
use serra_planner::visit::{Action as PlanAction, Phase};
use serra_vision::camera::{Camera, Capture};
use serra_vision::camera_model::CameraModel;
use serra_vision::detect::{DetectParams, Detector};
use serra_vision::merge::{merge, MergeParams, View};
use serra_vision::pallet::{PotGrid, POT_GRIDS};
use serra_vision::plant_map::PlantMap;

/// Why a job stopped.
#[derive(Debug, thiserror::Error)]
pub enum JobError {
    /// The job's inputs do not fit together.
    #[error("job configuration: {0}")]
    Config(String),
    /// The controller refused a request or stopped.
    #[error("controller: {0}")]
    Controller(String),
    /// A move did not finish.
    #[error("move failed during {stage}: {reason}")]
    Move {
        /// What the cell was doing.
        stage: String,
        /// The controller's reason.
        reason: String,
    },
    /// The camera failed.
    #[error("camera: {0}")]
    Camera(String),
    /// Detection failed.
    #[error("detection: {0}")]
    Detect(String),
    /// Planning failed.
    #[error("planning: {0}")]
    Plan(String),
    /// The job was cancelled; the arm was stopped and holds.
    #[error("cancelled during {0}")]
    Cancelled(String),
}

/// What happens, as it happens.
#[derive(Debug, Clone, Serialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum JobEvent {
    /// A stage starts.
    Stage {
        /// `survey` (homing happens in its first move), `mapping`,
        /// `planning`, `treating`, `parking`.
        name: &'static str,
    },
    /// A survey frame was taken and searched.
    Frame {
        /// 0-based frame.
        index: usize,
        /// Frames in the survey.
        total: usize,
        /// Plants detected in it.
        plants: usize,
    },
    /// A plant's treatment starts (written before the arm moves).
    VisitStarted {
        /// 0-based visit.
        index: usize,
        /// Visits in the plan.
        total: usize,
        /// The plant.
        plant_id: String,
    },
    /// A plant's treatment ended (written after the tool action).
    VisitDone {
        /// 0-based visit.
        index: usize,
        /// The plant.
        plant_id: String,
        /// Whether every waypoint and action completed.
        done: bool,
        /// Board time of the visit (s).
        duration_s: f64,
    },
}

/// Everything a job needs besides the link and the camera.
#[derive(Debug, Clone)]
pub struct CellJob {
    /// Spray or fertilise.
    pub task: Task,
    /// The robot model.
    pub robot: RobotModel,
    /// The camera on link 2.
    pub camera: CameraModel,
    /// Planner parameters (pallet place, spray, dose, order, limits).
    pub params: PlanParams,
    /// Controller configuration.
    pub control: ControlConfig,
    /// Detector parameters (the pot radius in px is set per view from the
    /// camera scale when absent).
    pub detect: DetectParams,
    /// Merge parameters.
    pub merge: MergeParams,
    /// The pot patterns of the pallets the cell handles (see
    /// `serra_vision::pallet`): with the camera they give the pot grid
    /// where leaves hide the rims. Empty: none known.
    pub pallets: Vec<PotGrid>,
    /// Turn the laser pointer on for survey frames (canopy heights).
    pub laser: bool,
    /// Longest a single move may take, board time (s).
    pub move_timeout_s: f64,
}

impl CellJob {
    /// A job with every default for `task`, the nominal camera, and the
    /// pallet place and rim height taken from the planner's pallet
    /// parameters.
    pub fn new(task: Task, robot: RobotModel) -> Self {
        let params = PlanParams::default();
        let merge = MergeParams {
            rim_x: params.pallet.bench_x + 110.0,
            ..MergeParams::default()
        };
        Self {
            task,
            robot,
            camera: CameraModel::nominal(),
            params,
            control: ControlConfig::default(),
            detect: DetectParams::default(),
            merge,
            pallets: POT_GRIDS.to_vec(),
            laser: true,
            move_timeout_s: 120.0,
        }
    }
}

/// One plant's treatment as the controller reported it.
#[derive(Debug, Clone, Serialize)]
pub struct VisitRecord {
    /// The plant.
    pub plant_id: String,
    /// 1-based place in the tour.
    pub order: usize,
    /// Whether every waypoint and tool action completed.
    pub done: bool,
    /// Why not, when not.
    pub error: Option<String>,
    /// Board time of the visit (s).
    pub duration_s: f64,
    /// Planned time of the visit (s).
    pub expected_s: f64,
    /// Largest tool-centre-point following error (mm).
    pub max_following_error_mm: f64,
    /// Spray pulses commanded.
    pub spray_pulses: usize,
    /// Dispenser steps commanded.
    pub dispenser_steps: u64,
}

/// What a job did.
#[derive(Debug, Clone, Serialize)]
pub struct JobReport {
    /// `spray` or `fertilise`.
    pub task: Task,
    /// Survey frames taken.
    pub frames: usize,
    /// Board time of homing and the survey, frame grabs included (s).
    pub survey_s: f64,
    /// The merged plant map.
    pub plant_map: PlantMap,
    /// The plan.
    pub plan: Plan,
    /// Per-plant treatment records in tour order.
    pub visits: Vec<VisitRecord>,
    /// Board time of the treatments, park move included (s).
    pub treat_s: f64,
    /// Plants treated per hour of board time over the treatments.
    pub plants_per_hour: f64,
    /// Wall-clock time of the whole job (s).
    pub wall_s: f64,
}

fn stage_err(stage: &str, o: &JobOutcome) -> JobError {
    JobError::Move {
        stage: stage.to_string(),
        reason: o.error.clone().unwrap_or_else(|| "not reached".into()),
    }
}

/// Run one job. `link` is the hardware link (real board, `serra sim` over
/// TCP, or the in-process simulator); `camera` grabs frames at the poses
/// the controller actually reached. Returns when the arm is parked again.
pub fn run(
    job: &CellJob,
    link: Box<dyn HardwareLink>,
    camera: &mut dyn Camera,
    cancel: &AtomicBool,
    on_event: &mut dyn FnMut(JobEvent),
) -> Result<JobReport, JobError> {
    let wall = Instant::now();
    let tool = job
        .robot
        .tool(job.task.tool_name())
        .map_err(|e| JobError::Config(e.to_string()))?;
    let ctrl = Controller::new(link, job.robot.clone(), tool.offset, job.control.clone())
        .map_err(|e| JobError::Controller(e.to_string()))?;
    let handle = ControllerHandle::spawn(ctrl);
    let result = run_with(job, &handle, camera, cancel, on_event);
    if result.is_err() {
        // Leave the arm still: a decelerated stop and hold.
        handle.cancel();
    }
    let mut report = result?;
    report.wall_s = wall.elapsed().as_secs_f64();
    Ok(report)
}

fn run_with(
    job: &CellJob,
    handle: &ControllerHandle,
    camera: &mut dyn Camera,
    cancel: &AtomicBool,
    on_event: &mut dyn FnMut(JobEvent),
) -> Result<JobReport, JobError> {
    let check = |stage: &str| -> Result<(), JobError> {
        if cancel.load(Ordering::Relaxed) {
            Err(JobError::Cancelled(stage.to_string()))
        } else {
            Ok(())
        }
    };
    let t0 = handle.status().board_time_s;

    // Survey poses come from the planner, so plan the survey first.
    on_event(JobEvent::Stage { name: "survey" });
    let timer = serra_planner::timer::TrajectoryTimer {
        limits: job.params.limits.motion_limits(),
    };
    let survey = serra_planner::survey::plan_survey(
        &job.robot,
        &job.camera,
        &job.params.survey,
        &job.params.pallet,
        &timer,
    );
    if survey.poses.is_empty() {
        return Err(JobError::Plan("no survey pose reaches the pallet".into()));
    }
    let mut views = Vec::with_capacity(survey.poses.len());
    for (index, pose) in survey.poses.iter().enumerate() {
        check("survey")?;
        let o = move_to(handle, vec![joint_move(pose.commands)], job.move_timeout_s)?;
        if !o.reached {
            return Err(stage_err("survey", &o));
        }
        // Measured commands can sit a hair outside the box (sensor noise at
        // the top of the tool axis); the camera pose is taken inside it.
        let mut reached = o.final_commands;
        for (i, u) in reached.iter_mut().enumerate() {
            *u = u.clamp(job.robot.u_min[i], job.robot.u_max[i]);
        }
        let frame = camera
            .grab(&Capture {
                commands: Some(reached),
                laser_on: job.laser,
            })
            .map_err(|e| JobError::Camera(e.to_string()))?;
        let view = job
            .camera
            .view_for_commands(&job.robot, reached)
            .map_err(|e| JobError::Config(format!("camera pose at survey frame {index}: {e}")))?;
        let mut params = job.detect.clone();
        serra_vision::detect::parallax::apply_view(
            &mut params,
            &view,
            job.merge.rim_x,
            &job.pallets,
        );
        if params.pot_radius_px.is_none() {
            let mm_per_px = view.mm_per_px(job.merge.rim_x);
            if mm_per_px.is_finite() && mm_per_px > 0.0 {
                params.pot_radius_px = Some(job.merge.pot_radius_mm / mm_per_px);
            }
        }
        let mut detector = Detector::new(params).map_err(|e| JobError::Detect(e.to_string()))?;
        let bgr = rgb_to_bgr_mat(&frame.image)?;
        let detections = detector
            .detect(&bgr)
            .map_err(|e| JobError::Detect(format!("survey frame {index}: {e}")))?;
        on_event(JobEvent::Frame {
            index,
            total: survey.poses.len(),
            plants: detections.plants.len(),
        });
        views.push(View {
            name: format!("survey_{index:02}"),
            camera: view,
            detections,
        });
    }
    let survey_s = handle.status().board_time_s - t0;

    on_event(JobEvent::Stage { name: "mapping" });
    let plant_map = merge(&views, &job.merge);

    on_event(JobEvent::Stage { name: "planning" });
    check("planning")?;
    let plan = plan(&PlanInput {
        map: &plant_map,
        task: job.task,
        params: &job.params,
        robot: &job.robot,
        timer: None,
        camera: Some(&job.camera),
    })
    .map_err(|e| JobError::Plan(e.to_string()))?;

    on_event(JobEvent::Stage { name: "treating" });
    let t_treat = handle.status().board_time_s;
    let mut visits = Vec::with_capacity(plan.visits.len());
    let total = plan.visits.len();
    for (index, visit) in plan.visits.iter().enumerate() {
        check("treating")?;
        on_event(JobEvent::VisitStarted {
            index,
            total,
            plant_id: visit.plant_id.clone(),
        });
        let waypoints = visit_waypoints(visit);
        let o = move_to(handle, waypoints, job.move_timeout_s)?;
        let record = VisitRecord {
            plant_id: visit.plant_id.clone(),
            order: visit.order,
            done: o.reached,
            error: o.error.clone(),
            duration_s: o.duration_s,
            expected_s: visit.expected_s,
            max_following_error_mm: o.max_following_error_mm,
            spray_pulses: visit
                .waypoints
                .iter()
                .filter(|w| w.action == PlanAction::Spray)
                .count(),
            dispenser_steps: visit.steps,
        };
        on_event(JobEvent::VisitDone {
            index,
            plant_id: visit.plant_id.clone(),
            done: record.done,
            duration_s: record.duration_s,
        });
        let failed = !record.done;
        visits.push(record);
        if failed {
            // A visit that did not finish leaves the arm where the
            // controller stopped it; carry on only if it holds without a fault.
            let st = handle.status();
            if st.fault.is_some() || st.state == State::Fault {
                return Err(stage_err("treating", &o));
            }
        }
    }
    on_event(JobEvent::Stage { name: "parking" });
    let park = move_to(
        handle,
        vec![joint_move(plan.home.commands)],
        job.move_timeout_s,
    )?;
    if !park.reached {
        return Err(stage_err("parking", &park));
    }
    let treat_s = handle.status().board_time_s - t_treat;
    let done = visits.iter().filter(|v| v.done).count();
    Ok(JobReport {
        task: job.task,
        frames: views.len(),
        survey_s,
        plant_map,
        plan,
        visits,
        treat_s,
        plants_per_hour: if treat_s > 0.0 {
            done as f64 * 3600.0 / treat_s
        } else {
            0.0
        },
        wall_s: 0.0,
    })
}

fn joint_move(u: [f64; 3]) -> Waypoint {
    Waypoint {
        target: Target::Commands(u),
        path: PathKind::Joint,
        action: Action::None,
    }
}

/// A plan visit as controller waypoints: joint moves to the approach
/// column, straight lines down and under the leaves (the tool slides in
/// under the canopy), the valve or the dispenser where the plan says.
pub fn visit_waypoints(visit: &serra_planner::plan::Visit) -> Vec<Waypoint> {
    visit
        .waypoints
        .iter()
        .map(|w| Waypoint {
            target: Target::Commands(w.commands),
            path: match w.phase {
                Phase::Approach => PathKind::Joint,
                Phase::Descend | Phase::Work | Phase::Retreat => PathKind::Line,
            },
            action: match w.action {
                PlanAction::Move => Action::None,
                PlanAction::Spray => Action::Spray {
                    ms: w.pulse_ms.unwrap_or(0.0).round().max(0.0) as u32,
                },
                PlanAction::Dose => Action::Dose {
                    steps: u32::try_from(visit.steps).unwrap_or(u32::MAX),
                },
            },
        })
        .collect()
}

fn move_to(
    handle: &ControllerHandle,
    waypoints: Vec<Waypoint>,
    timeout_s: f64,
) -> Result<JobOutcome, JobError> {
    let id = handle
        .submit_blocking(waypoints)
        .map_err(|e| JobError::Controller(e.to_string()))?;
    handle
        .wait_outcome_blocking(id, Duration::from_secs_f64(timeout_s.max(1.0)))
        .ok_or_else(|| JobError::Controller(format!("no outcome within {timeout_s} s")))
}

/// An RGB image as an OpenCV BGR matrix.
pub fn rgb_to_bgr_mat(img: &image::RgbImage) -> Result<Mat, JobError> {
    let (w, h) = img.dimensions();
    let mut mat = Mat::new_rows_cols_with_default(
        h as i32,
        w as i32,
        opencv::core::CV_8UC3,
        opencv::core::Scalar::all(0.0),
    )
    .map_err(|e| JobError::Detect(e.to_string()))?;
    let data = mat
        .data_typed_mut::<Vec3b>()
        .map_err(|e| JobError::Detect(e.to_string()))?;
    for (dst, px) in data.iter_mut().zip(img.pixels()) {
        *dst = Vec3b::from([px[2], px[1], px[0]]);
    }
    Ok(mat)
}
