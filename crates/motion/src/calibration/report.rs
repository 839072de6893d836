//! A whole calibration: choose the parameters the data can carry, split
//! off held-out points, fit, cross-validate, and report errors before and
//! after (the paper's Fig. 7 as a histogram PNG).

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use super::measurements::{Measurement, MeasurementSet};
use super::model::{CalibModel, Param};
use super::solver::{errors, fit, truth_errors, CalibrationError, Fit, FitOptions, Loss};
use crate::robot::RobotModel;

/// Whether to identify a dead band per actuator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum BacklashMode {
    /// When the direction columns show both approach sides for an actuator.
    Auto,
    /// For actuators 1 and 2 always (refused if the data cannot carry it).
    On,
    /// Never: the paper's seven parameters only.
    Off,
}

impl std::str::FromStr for BacklashMode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "auto" => Ok(Self::Auto),
            "on" => Ok(Self::On),
            "off" => Ok(Self::Off),
            o => Err(format!("unknown backlash mode {o:?}: use auto, on or off")),
        }
    }
}

/// Which approach side the written robot file is for. The dead band is
/// not part of the robot model; a controller that always ends its moves
/// on one side sees it as a constant offset of c0 and f0, which the file
/// can carry.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Approach {
    /// The middle of the dead band (no side assumed).
    Mean,
    /// Moves that end lengthening the actuators (dir = +1).
    Lengthening,
    /// Moves that end shortening them (dir = -1).
    Shortening,
}

impl Approach {
    /// The direction sign (0 for the mean).
    pub fn sign(self) -> f64 {
        match self {
            Approach::Mean => 0.0,
            Approach::Lengthening => 1.0,
            Approach::Shortening => -1.0,
        }
    }
}

impl std::str::FromStr for Approach {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "mean" => Ok(Self::Mean),
            "lengthening" | "+" | "+1" => Ok(Self::Lengthening),
            "shortening" | "-" | "-1" => Ok(Self::Shortening),
            o => Err(format!(
                "unknown approach {o:?}: use mean, lengthening or shortening"
            )),
        }
    }
}

/// The robot file for moves that end on one side: the identified
/// geometry with half the dead band folded into c0 and f0
/// (c = c0 + k1 u1 - s beta1 / 2).
pub fn robot_for_approach(model: &CalibModel, approach: Approach) -> RobotModel {
    let s = approach.sign();
    let mut r = model.robot.clone();
    r.c0 -= 0.5 * s * model.backlash[0];
    r.f0 -= 0.5 * s * model.backlash[1];
    r
}

/// Options of a calibration.
#[derive(Debug, Clone)]
pub struct CalibrateOptions {
    /// The fit itself.
    pub fit: FitOptions,
    /// Backlash parameters.
    pub backlash: BacklashMode,
    /// Fraction of grid points held out of the fit and used to judge it.
    pub holdout: Option<f64>,
    /// k-fold cross-validation (by grid point), reported alongside.
    pub folds: Option<usize>,
    /// Seed of the held-out split and of the folds.
    pub seed: u64,
    /// Approach side the written robot file is for.
    pub approach: Approach,
}

impl Default for CalibrateOptions {
    fn default() -> Self {
        Self {
            fit: FitOptions::default(),
            backlash: BacklashMode::Auto,
            holdout: None,
            folds: None,
            seed: 1,
            approach: Approach::Mean,
        }
    }
}

/// Error statistics of a set of measurements (mm).
#[derive(Debug, Clone, Serialize)]
pub struct ErrorStats {
    /// Measurements counted.
    pub count: usize,
    /// Root mean square error distance.
    pub rms_mm: f64,
    /// Largest error distance.
    pub max_mm: f64,
    /// Mean error distance.
    pub mean_mm: f64,
}

impl ErrorStats {
    fn of(e: &[f64]) -> Self {
        let n = e.len().max(1) as f64;
        Self {
            count: e.len(),
            rms_mm: (e.iter().map(|v| v * v).sum::<f64>() / n).sqrt(),
            max_mm: e.iter().copied().fold(0.0, f64::max),
            mean_mm: e.iter().sum::<f64>() / n,
        }
    }
}

/// The held-out evaluation.
#[derive(Debug, Clone, Serialize)]
pub struct Holdout {
    /// Fraction of grid points held out.
    pub fraction: f64,
    /// Grid points held out.
    pub points: usize,
    /// Against the measurements, before (start robot) and after.
    pub before: ErrorStats,
    /// After calibration, against the measurements.
    pub after: ErrorStats,
    /// After, with the geometry only (backlash not compensated), when
    /// backlash was identified.
    pub after_geometry_only: Option<ErrorStats>,
    /// After, against the true positions (simulated data only).
    pub after_vs_truth: Option<ErrorStats>,
    /// Geometry only, against the true positions.
    pub after_geometry_only_vs_truth: Option<ErrorStats>,
    /// The written robot file against the true positions, on the held-out
    /// visits whose actuators 1 and 2 both ended on its approach side
    /// (simulated data, `--approach lengthening|shortening`).
    pub file_matching_approach_vs_truth: Option<ErrorStats>,
}

/// k-fold cross-validation: every grid point predicted by a fit that did
/// not see it.
#[derive(Debug, Clone, Serialize)]
pub struct CrossValidation {
    /// Folds.
    pub folds: usize,
    /// Errors of all points, each from the fold that held it out.
    pub after: ErrorStats,
    /// The same against the true positions (simulated data only).
    pub after_vs_truth: Option<ErrorStats>,
}

/// One measurement's errors before and after.
#[derive(Debug, Clone, Serialize)]
pub struct Residual {
    /// CSV line.
    pub line: u64,
    /// Grid point, when given.
    pub point: Option<i64>,
    /// Held out of the fit.
    pub heldout: bool,
    /// Final weight in the fit (0 for an outlier; absent if held out).
    pub weight: Option<f64>,
    /// Error distance with the start robot (mm).
    pub before_mm: f64,
    /// Error distance after calibration (mm).
    pub after_mm: f64,
    /// After-calibration residual in y (predicted - measured, mm).
    pub dy_mm: f64,
    /// After-calibration residual in z (mm).
    pub dz_mm: f64,
}

/// One grid point's visits: the paper evaluated the error variability by
/// averaging over the visits of each target point.
#[derive(Debug, Clone, Serialize)]
pub struct PointSummary {
    /// Grid-point id.
    pub point: i64,
    /// Visits measured.
    pub visits: usize,
    /// Held out of the fit.
    pub heldout: bool,
    /// Mean error vector before, (y, z) mm: the systematic part.
    pub mean_before_yz_mm: [f64; 2],
    /// Largest error distance before (mm).
    pub max_before_mm: f64,
    /// Mean error vector after, (y, z) mm.
    pub mean_after_yz_mm: [f64; 2],
    /// Largest error distance after (mm).
    pub max_after_mm: f64,
}

/// The report of `serra calibrate kinematics`.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// Identified values by name.
    pub parameters: BTreeMap<String, f64>,
    /// Standard errors by name (same units).
    pub std_errors: BTreeMap<String, f64>,
    /// Start values by name.
    pub start_parameters: BTreeMap<String, f64>,
    /// RMS error of all measurements with the start robot (mm).
    pub rms_before_mm: f64,
    /// Largest error with the start robot (mm).
    pub max_before_mm: f64,
    /// RMS error of all measurements after calibration (mm).
    pub rms_after_mm: f64,
    /// Largest error after calibration (mm).
    pub max_after_mm: f64,
    /// RMS and max after, over inliers only (outliers excluded).
    pub after_inliers: ErrorStats,
    /// After, with the geometry of the written robot file only (backlash
    /// not compensated), when backlash was identified.
    pub after_geometry_only: Option<ErrorStats>,
    /// Condition number of the weighted, column-scaled Jacobian.
    pub condition_number: f64,
    /// Its numerical rank.
    pub rank: usize,
    /// Its singular values, descending.
    pub singular_values: Vec<f64>,
    /// Identified parameters, in order.
    pub identified: Vec<String>,
    /// Measurements in the file.
    pub measurements: usize,
    /// Measurements in the fit.
    pub training_measurements: usize,
    /// Robust loss used.
    pub loss: Loss,
    /// Robust sigma of the residuals per axis (mm).
    pub sigma_mm: f64,
    /// LM iterations in total.
    pub iterations: usize,
    /// IRLS rounds.
    pub reweightings: usize,
    /// CSV lines of rejected outliers.
    pub outliers: Vec<u64>,
    /// Held-out evaluation.
    pub holdout: Option<Holdout>,
    /// Cross-validation.
    pub cross_validation: Option<CrossValidation>,
    /// Against the true positions (simulated data only): before, after.
    pub truth: Option<[ErrorStats; 2]>,
    /// Whether y, z came from raw wire lengths.
    pub from_wires: bool,
    /// The approach side the written robot file is for.
    pub file_approach: Approach,
    /// Warnings (correlations, conditioning).
    pub warnings: Vec<String>,
    /// Per-measurement errors.
    pub residuals: Vec<Residual>,
    /// Per grid point (when the CSV has a `point` column).
    pub points: Vec<PointSummary>,
}

fn both_sides(rows: &[&Measurement], k: usize) -> bool {
    rows.iter().any(|r| r.dir[k] > 0.0) && rows.iter().any(|r| r.dir[k] < 0.0)
}

/// The parameters to identify from these rows.
pub fn choose_params(rows: &[&Measurement], mode: BacklashMode) -> Vec<Param> {
    let mut p = Param::PAPER.to_vec();
    let has_x = rows.iter().any(|r| r.x.is_some());
    if has_x {
        p.push(Param::K3);
    }
    let bl = [Param::Backlash1, Param::Backlash2, Param::Backlash3];
    for (k, param) in bl.iter().enumerate() {
        if k == 2 && !has_x {
            continue; // d3 backlash only shows in x
        }
        let add = match mode {
            BacklashMode::Off => false,
            BacklashMode::On => true,
            BacklashMode::Auto => both_sides(rows, k),
        };
        if add {
            p.push(*param);
        }
    }
    p
}

/// Group ids: the grid point, or each row on its own.
fn groups(rows: &[Measurement]) -> Vec<i64> {
    rows.iter()
        .enumerate()
        .map(|(i, r)| r.point.unwrap_or(-1 - i as i64))
        .collect()
}

fn flat(v: &[Option<f64>]) -> Vec<f64> {
    v.iter().map(|e| e.unwrap_or(f64::INFINITY)).collect()
}

/// Calibrate from a measurement set, starting from `start`.
pub fn calibrate(
    set: &MeasurementSet,
    start: &RobotModel,
    opts: &CalibrateOptions,
) -> Result<(Report, CalibModel), CalibrationError> {
    let rows = &set.rows;
    let tool = &opts.fit.tool;
    let gid = groups(rows);
    let distinct: Vec<i64> = gid
        .iter()
        .copied()
        .collect::<BTreeSet<_>>()
        .into_iter()
        .collect();
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
    let mut shuffled = distinct.clone();
    shuffled.shuffle(&mut rng);
    let held: BTreeSet<i64> = match opts.holdout {
        Some(f) if f > 0.0 => {
            let k = ((f * distinct.len() as f64).round() as usize)
                .clamp(1, distinct.len().saturating_sub(1));
            shuffled[..k].iter().copied().collect()
        }
        _ => BTreeSet::new(),
    };
    let train: Vec<&Measurement> = rows
        .iter()
        .zip(&gid)
        .filter(|(_, g)| !held.contains(g))
        .map(|(r, _)| r)
        .collect();
    let test: Vec<&Measurement> = rows
        .iter()
        .zip(&gid)
        .filter(|(_, g)| held.contains(g))
        .map(|(r, _)| r)
        .collect();
    let params = choose_params(&train, opts.backlash);
    let start_model = CalibModel::new(start.clone());
    let f: Fit = fit(&train, &start_model, &params, &opts.fit)?;
    let model = f.model.clone();
    let geometry = CalibModel::new(model.robot.clone());
    let has_backlash = model.backlash.iter().any(|b| *b != 0.0);
    let all: Vec<&Measurement> = rows.iter().collect();
    let before = flat(&errors(&start_model, &all, tool));
    let after = flat(&errors(&model, &all, tool));
    let geom_after = flat(&errors(&geometry, &all, tool));
    let sb = ErrorStats::of(&before);
    let sa = ErrorStats::of(&after);

    // Weights back onto all rows.
    let mut weight_of: BTreeMap<u64, f64> = BTreeMap::new();
    for (r, w) in train.iter().zip(&f.weights) {
        weight_of.insert(r.line, *w);
    }
    let outliers: Vec<u64> = f.outliers.iter().map(|&i| train[i].line).collect();
    let inliers: Vec<f64> = rows
        .iter()
        .zip(&after)
        .filter(|(r, _)| !outliers.contains(&r.line))
        .map(|(_, e)| *e)
        .collect();
    let stats_of =
        |m: &CalibModel, set: &[&Measurement]| ErrorStats::of(&flat(&errors(m, set, tool)));
    let truth_of = |m: &CalibModel, set: &[&Measurement]| {
        let v: Vec<f64> = truth_errors(m, set, tool).into_iter().flatten().collect();
        (!v.is_empty()).then(|| ErrorStats::of(&v))
    };
    let holdout = (!test.is_empty()).then(|| Holdout {
        fraction: opts.holdout.unwrap_or(0.0),
        points: held.len(),
        before: stats_of(&start_model, &test),
        after: stats_of(&model, &test),
        after_geometry_only: has_backlash.then(|| stats_of(&geometry, &test)),
        after_vs_truth: truth_of(&model, &test),
        after_geometry_only_vs_truth: if has_backlash {
            truth_of(&geometry, &test)
        } else {
            None
        },
        file_matching_approach_vs_truth: match opts.approach {
            Approach::Mean => None,
            a => {
                let matching: Vec<&Measurement> = test
                    .iter()
                    .filter(|r| r.dir[0] == a.sign() && r.dir[1] == a.sign())
                    .copied()
                    .collect();
                // The file is used without directions, as a controller would.
                let file = CalibModel::new(robot_for_approach(&model, a));
                let v: Vec<f64> = matching
                    .iter()
                    .filter_map(|m| {
                        let t = m.truth?;
                        file.predict(m.u, [0.0; 3], tool, &[])
                            .ok()
                            .map(|(p, _)| (p[1] - t[0]).hypot(p[2] - t[1]))
                    })
                    .collect();
                (!v.is_empty()).then(|| ErrorStats::of(&v))
            }
        },
    });
    let cross_validation = match opts.folds {
        Some(k) if k >= 2 => Some(cross_validate(rows, &gid, &distinct, start, opts, k)?),
        _ => None,
    };
    let truth = match (truth_of(&start_model, &all), truth_of(&model, &all)) {
        (Some(a), Some(b)) => Some([a, b]),
        _ => None,
    };
    let residuals = rows
        .iter()
        .enumerate()
        .zip(before.iter().zip(&after))
        .map(|((i, r), (b, a))| {
            let (dy, dz) = model
                .predict(r.u, r.dir, tool, &[])
                .map(|(p, _)| (p[1] - r.y, p[2] - r.z))
                .unwrap_or((f64::NAN, f64::NAN));
            Residual {
                line: r.line,
                point: r.point,
                heldout: held.contains(&gid[i]),
                weight: weight_of.get(&r.line).copied(),
                before_mm: *b,
                after_mm: *a,
                dy_mm: dy,
                dz_mm: dz,
            }
        })
        .collect();
    let points = point_summaries(rows, &start_model, &model, &held, tool);
    let names = |m: &CalibModel| -> BTreeMap<String, f64> {
        params
            .iter()
            .map(|p| (p.name().to_string(), m.get(*p)))
            .collect()
    };
    let report = Report {
        parameters: names(&model),
        std_errors: params
            .iter()
            .zip(&f.std_errors)
            .map(|(p, s)| (p.name().to_string(), *s))
            .collect(),
        start_parameters: names(&start_model),
        rms_before_mm: sb.rms_mm,
        max_before_mm: sb.max_mm,
        rms_after_mm: sa.rms_mm,
        max_after_mm: sa.max_mm,
        after_inliers: ErrorStats::of(&inliers),
        after_geometry_only: has_backlash.then(|| ErrorStats::of(&geom_after)),
        condition_number: f.condition_number,
        rank: f.rank,
        singular_values: f.singular_values.clone(),
        identified: params.iter().map(|p| p.name().to_string()).collect(),
        measurements: rows.len(),
        training_measurements: train.len(),
        loss: opts.fit.loss,
        sigma_mm: f.sigma_mm,
        iterations: f.iterations,
        reweightings: f.reweightings,
        outliers,
        holdout,
        cross_validation,
        truth,
        from_wires: set.from_wires,
        file_approach: opts.approach,
        warnings: f.warnings.clone(),
        residuals,
        points,
    };
    Ok((report, model))
}

fn point_summaries(
    rows: &[Measurement],
    before: &CalibModel,
    after: &CalibModel,
    held: &BTreeSet<i64>,
    tool: &crate::robot::ToolOffset,
) -> Vec<PointSummary> {
    let mut by_point: BTreeMap<i64, Vec<&Measurement>> = BTreeMap::new();
    for r in rows {
        if let Some(p) = r.point {
            by_point.entry(p).or_default().push(r);
        }
    }
    let stats = |m: &CalibModel, visits: &[&Measurement]| {
        let mut mean = [0.0; 2];
        let mut max: f64 = 0.0;
        for v in visits {
            if let Ok((p, _)) = m.predict(v.u, v.dir, tool, &[]) {
                let (dy, dz) = (p[1] - v.y, p[2] - v.z);
                mean[0] += dy / visits.len() as f64;
                mean[1] += dz / visits.len() as f64;
                max = max.max(dy.hypot(dz));
            }
        }
        (mean, max)
    };
    by_point
        .into_iter()
        .map(|(point, visits)| {
            let (mb, xb) = stats(before, &visits);
            let (ma, xa) = stats(after, &visits);
            PointSummary {
                point,
                visits: visits.len(),
                heldout: held.contains(&point),
                mean_before_yz_mm: mb,
                max_before_mm: xb,
                mean_after_yz_mm: ma,
                max_after_mm: xa,
            }
        })
        .collect()
}

fn cross_validate(
    rows: &[Measurement],
    gid: &[i64],
    distinct: &[i64],
    start: &RobotModel,
    opts: &CalibrateOptions,
    k: usize,
) -> Result<CrossValidation, CalibrationError> {
    let tool = &opts.fit.tool;
    let mut order = distinct.to_vec();
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed.wrapping_add(17));
    order.shuffle(&mut rng);
    let k = k.min(order.len()).max(2);
    let mut errs = Vec::new();
    let mut terrs = Vec::new();
    for fold in 0..k {
        let out: BTreeSet<i64> = order.iter().skip(fold).step_by(k).copied().collect();
        let train: Vec<&Measurement> = rows
            .iter()
            .zip(gid)
            .filter(|(_, g)| !out.contains(g))
            .map(|(r, _)| r)
            .collect();
        let test: Vec<&Measurement> = rows
            .iter()
            .zip(gid)
            .filter(|(_, g)| out.contains(g))
            .map(|(r, _)| r)
            .collect();
        let params = choose_params(&train, opts.backlash);
        let f = fit(&train, &CalibModel::new(start.clone()), &params, &opts.fit)?;
        errs.extend(flat(&errors(&f.model, &test, tool)));
        terrs.extend(truth_errors(&f.model, &test, tool).into_iter().flatten());
    }
    Ok(CrossValidation {
        folds: k,
        after: ErrorStats::of(&errs),
        after_vs_truth: (!terrs.is_empty()).then(|| ErrorStats::of(&terrs)),
    })
}

impl Report {
    /// A readable summary.
    pub fn text(&self) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "kinematic calibration: {} measurements ({} in the fit), loss {:?}, robust sigma {:.3} mm",
            self.measurements, self.training_measurements, self.loss, self.sigma_mm
        );
        let _ = writeln!(
            s,
            "{:<10} {:>12} {:>12} {:>10}",
            "parameter", "start", "identified", "std err"
        );
        for (k, v) in &self.parameters {
            let _ = writeln!(
                s,
                "{k:<10} {:>12.4} {:>12.4} {:>10.4}",
                self.start_parameters.get(k).copied().unwrap_or(f64::NAN),
                v,
                self.std_errors.get(k).copied().unwrap_or(f64::NAN)
            );
        }
        let _ = writeln!(
            s,
            "condition number {:.3e}, rank {} of {}; {} LM iterations, {} reweightings; {} outliers",
            self.condition_number,
            self.rank,
            self.identified.len(),
            self.iterations,
            self.reweightings,
            self.outliers.len()
        );
        let _ = writeln!(
            s,
            "all measurements: before rms {:.3} max {:.3} mm; after rms {:.3} max {:.3} mm",
            self.rms_before_mm, self.max_before_mm, self.rms_after_mm, self.max_after_mm
        );
        if let Some(g) = &self.after_geometry_only {
            let _ = writeln!(
                s,
                "  robot file alone (backlash not compensated): rms {:.3} max {:.3} mm",
                g.rms_mm, g.max_mm
            );
        }
        if let Some(t) = &self.truth {
            let _ = writeln!(
                s,
                "against the true positions: before rms {:.3} max {:.3} mm; after rms {:.3} max {:.3} mm",
                t[0].rms_mm, t[0].max_mm, t[1].rms_mm, t[1].max_mm
            );
        }
        if let Some(h) = &self.holdout {
            let _ = writeln!(
                s,
                "held out {} points ({} measurements): before rms {:.3} max {:.3}; after rms {:.3} max {:.3} mm",
                h.points, h.after.count, h.before.rms_mm, h.before.max_mm, h.after.rms_mm, h.after.max_mm
            );
            if let Some(t) = &h.after_vs_truth {
                let _ = writeln!(
                    s,
                    "  held out vs truth: rms {:.3} max {:.3} mm",
                    t.rms_mm, t.max_mm
                );
            }
            if let Some(t) = &h.file_matching_approach_vs_truth {
                let _ = writeln!(
                    s,
                    "  held out vs truth, robot file for {:?} approach, visits ending that way: rms {:.3} max {:.3} mm",
                    self.file_approach, t.rms_mm, t.max_mm
                );
            }
            if let Some(t) = &h.after_geometry_only_vs_truth {
                let _ = writeln!(
                    s,
                    "  held out vs truth, robot file alone: rms {:.3} max {:.3} mm",
                    t.rms_mm, t.max_mm
                );
            }
        }
        if let Some(c) = &self.cross_validation {
            let _ = writeln!(
                s,
                "{}-fold cross-validation: rms {:.3} max {:.3} mm",
                c.folds, c.after.rms_mm, c.after.max_mm
            );
            if let Some(t) = &c.after_vs_truth {
                let _ = writeln!(s, "  vs truth: rms {:.3} max {:.3} mm", t.rms_mm, t.max_mm);
            }
        }
        for w in &self.warnings {
            let _ = writeln!(s, "warning: {w}");
        }
        s
    }
}

/// Why the histogram could not be drawn.
#[derive(Debug, thiserror::Error)]
#[error("histogram {path}: {message}")]
pub struct PlotError {
    /// The file.
    pub path: String,
    /// The cause.
    pub message: String,
}

/// Histograms of the absolute errors before and after calibration (the
/// paper's Fig. 7 shows the after).
pub fn plot_histogram(report: &Report, path: &Path) -> Result<(), PlotError> {
    let before: Vec<f64> = report
        .residuals
        .iter()
        .map(|r| r.before_mm)
        .filter(|v| v.is_finite())
        .collect();
    let after: Vec<f64> = report
        .residuals
        .iter()
        .map(|r| r.after_mm)
        .filter(|v| v.is_finite())
        .collect();
    draw_histograms(&before, &after, path).map_err(|message| PlotError {
        path: path.display().to_string(),
        message,
    })
}

fn nice_width(max: f64, bins: f64) -> f64 {
    let raw = (max / bins).max(1e-6);
    let mag = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 2.5, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|w| *w >= raw)
        .unwrap_or(10.0 * mag)
}

fn draw_histograms(before: &[f64], after: &[f64], path: &Path) -> Result<(), String> {
    use plotters::prelude::*;
    let e = |x: &dyn std::fmt::Display| x.to_string();
    let root = BitMapBackend::new(path, (1400, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let (left, right) = root.split_horizontally(700);
    for (area, data, title, color) in [
        (&left, before, "Absolute error before calibration", RED),
        (
            &right,
            after,
            "Absolute error after calibration (cf. Fig. 7)",
            BLUE,
        ),
    ] {
        let max = data.iter().copied().fold(0.0, f64::max).max(1e-3);
        let w = nice_width(max, 20.0);
        let nb = (max / w).floor() as usize + 1;
        let mut counts = vec![0u32; nb];
        for v in data {
            counts[((v / w).floor() as usize).min(nb - 1)] += 1;
        }
        let top = counts.iter().copied().max().unwrap_or(1).max(1);
        let n = data.len().max(1) as f64;
        let rms = (data.iter().map(|v| v * v).sum::<f64>() / n).sqrt();
        let mut chart = ChartBuilder::on(area)
            .caption(title, ("sans-serif", 24))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..(nb as f64 * w), 0u32..(top + top / 8 + 1))
            .map_err(|x| e(&x))?;
        chart
            .configure_mesh()
            .x_desc("error distance (mm)")
            .y_desc("measurements")
            .label_style(("sans-serif", 16))
            .axis_desc_style(("sans-serif", 18))
            .draw()
            .map_err(|x| e(&x))?;
        chart
            .draw_series(counts.iter().enumerate().map(|(i, &c)| {
                let x0 = i as f64 * w;
                Rectangle::new([(x0, 0), (x0 + w, c)], color.mix(0.6).filled())
            }))
            .map_err(|x| e(&x))?;
        chart
            .draw_series(std::iter::once(Text::new(
                format!(
                    "n = {}, rms {:.2} mm, max {:.2} mm, bin {} mm",
                    data.len(),
                    rms,
                    max,
                    w
                ),
                (0.35 * nb as f64 * w, top + top / 16),
                ("sans-serif", 16).into_font(),
            )))
            .map_err(|x| e(&x))?;
    }
    root.present().map_err(|x| e(&x))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calibration::simulate::{perturbed_truth, simulate, SimulateOptions};
    use crate::robot::ToolOffset;
    use proptest::prelude::*;

    fn sim(
        seed: u64,
        noise: f64,
        backlash: f64,
        grid: usize,
        visits: usize,
    ) -> (MeasurementSet, CalibModel) {
        let nominal = RobotModel::nominal();
        let tool = ToolOffset::default();
        let opts = SimulateOptions {
            seed,
            noise_mm: noise,
            backlash_mm: [backlash, backlash, 0.0],
            grid: [grid, grid],
            visits,
            ..SimulateOptions::default()
        };
        let truth = perturbed_truth(&nominal, &tool, &opts).unwrap();
        let s = simulate(&nominal, &truth, &tool, &opts).unwrap();
        let set = MeasurementSet {
            path: "sim".into(),
            rows: s.rows,
            has_x: false,
            has_dirs: true,
            has_truth: true,
            from_wires: false,
            two_wire: Some(s.two_wire),
        };
        (set, truth)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(12))]

        #[test]
        fn recovers_a_perturbed_robot_from_noiseless_data(seed in 0u64..10_000, backlash in 0.0f64..0.8) {
            let (set, truth) = sim(seed, 0.0, backlash, 6, 4);
            let opts = CalibrateOptions { backlash: BacklashMode::On, holdout: Some(0.25), ..Default::default() };
            let (report, model) = calibrate(&set, &RobotModel::nominal(), &opts).unwrap();
            for p in Param::PAPER.iter().chain(&[Param::Backlash1, Param::Backlash2]) {
                let (got, want) = (model.get(*p), truth.get(*p));
                prop_assert!((got - want).abs() < 1e-6 * (1.0 + want.abs()),
                    "{}: identified {} true {}", p.name(), got, want);
            }
            prop_assert!(report.max_before_mm > 10.0);
            let h = report.holdout.unwrap();
            prop_assert!(h.after.max_mm < 1e-6, "held-out max {}", h.after.max_mm);
            prop_assert!(report.rank == 9);
        }
    }

    #[test]
    fn noisy_estimates_lie_within_their_standard_errors() {
        let (set, truth) = sim(11, 0.5, 0.4, 10, 4);
        let (report, model) =
            calibrate(&set, &RobotModel::nominal(), &CalibrateOptions::default()).unwrap();
        let mut outside = 0;
        for (name, se) in &report.std_errors {
            let p = report.identified.iter().position(|n| n == name).unwrap();
            let param = [
                Param::A2,
                Param::Y0,
                Param::Z0,
                Param::C0,
                Param::K1,
                Param::K2,
                Param::F0,
                Param::Backlash1,
                Param::Backlash2,
            ][p];
            let err = (model.get(param) - truth.get(param)).abs();
            assert!(*se > 0.0 && se.is_finite());
            if err > 3.0 * se {
                outside += 1;
            }
        }
        assert!(
            outside <= 1,
            "{outside} parameters off by more than 3 standard errors: {:?}",
            report.std_errors
        );
        // Against the truth the calibrated model is far better than the noise.
        let t = report.truth.unwrap();
        assert!(t[1].max_mm < 0.5, "{}", t[1].max_mm);
    }

    #[test]
    fn one_u1_value_names_c0_and_k1() {
        let (mut set, _) = sim(3, 0.0, 0.0, 6, 1);
        for r in &mut set.rows {
            r.u[0] = 30.0;
        }
        let opts = CalibrateOptions {
            backlash: BacklashMode::Off,
            ..Default::default()
        };
        let err = calibrate(&set, &RobotModel::nominal(), &opts).unwrap_err();
        let text = err.to_string();
        match err {
            CalibrationError::Unidentifiable { params, .. } => {
                assert!(
                    params.contains(&"c0".to_string()) && params.contains(&"k1".to_string()),
                    "{text}"
                );
            }
            other => panic!("expected unidentifiable, got {other}"),
        }
        assert!(text.contains("u1 = 30"), "{text}");
    }

    #[test]
    fn one_sided_approach_names_the_backlash() {
        let (mut set, _) = sim(4, 0.0, 0.3, 6, 2);
        for r in &mut set.rows {
            r.dir[1] = 1.0;
        }
        let opts = CalibrateOptions {
            backlash: BacklashMode::On,
            ..Default::default()
        };
        let text = calibrate(&set, &RobotModel::nominal(), &opts)
            .unwrap_err()
            .to_string();
        assert!(text.contains("backlash2") && text.contains("f0"), "{text}");
        // Auto leaves it out instead.
        let opts = CalibrateOptions {
            backlash: BacklashMode::Auto,
            ..Default::default()
        };
        let (report, _) = calibrate(&set, &RobotModel::nominal(), &opts).unwrap();
        assert!(!report.identified.contains(&"backlash2".to_string()));
        assert!(report.identified.contains(&"backlash1".to_string()));
    }

    #[test]
    fn too_few_points_are_refused() {
        let (mut set, _) = sim(5, 0.0, 0.0, 2, 1);
        set.rows.truncate(3);
        let err =
            calibrate(&set, &RobotModel::nominal(), &CalibrateOptions::default()).unwrap_err();
        assert!(
            matches!(err, CalibrationError::TooFew { have: 3, .. }),
            "{err}"
        );
    }

    #[test]
    fn robust_loss_rejects_gross_errors() {
        let nominal = RobotModel::nominal();
        let tool = ToolOffset::default();
        let opts = SimulateOptions {
            seed: 8,
            outliers: 6,
            ..SimulateOptions::default()
        };
        let truth = perturbed_truth(&nominal, &tool, &opts).unwrap();
        let s = simulate(&nominal, &truth, &tool, &opts).unwrap();
        let set = MeasurementSet {
            path: "sim".into(),
            rows: s.rows,
            has_x: false,
            has_dirs: true,
            has_truth: true,
            from_wires: false,
            two_wire: None,
        };
        let (robust, _) = calibrate(&set, &nominal, &CalibrateOptions::default()).unwrap();
        let plain_opts = CalibrateOptions {
            fit: FitOptions {
                loss: Loss::None,
                ..FitOptions::default()
            },
            ..Default::default()
        };
        let (plain, _) = calibrate(&set, &nominal, &plain_opts).unwrap();
        let t_robust = robust.truth.as_ref().unwrap()[1].max_mm;
        let t_plain = plain.truth.as_ref().unwrap()[1].max_mm;
        assert!(robust.outliers.len() >= 5, "{:?}", robust.outliers);
        assert!(
            t_robust < 0.5 && t_robust < t_plain,
            "robust {t_robust} plain {t_plain}"
        );
    }

    #[test]
    fn measured_heights_add_k3() {
        let (mut set, mut truth) = sim(12, 0.0, 0.3, 6, 4);
        truth.robot.k3 = 4.02;
        for r in &mut set.rows {
            let (p, _) = truth
                .predict(r.u, r.dir, &ToolOffset::default(), &[])
                .unwrap();
            r.x = Some(p[0]);
        }
        let (report, model) =
            calibrate(&set, &RobotModel::nominal(), &CalibrateOptions::default()).unwrap();
        assert!(report.identified.contains(&"k3".to_string()));
        assert!((model.robot.k3 - 4.02).abs() < 1e-9, "{}", model.robot.k3);
        assert!(report.max_after_mm < 1e-6);
    }
}
