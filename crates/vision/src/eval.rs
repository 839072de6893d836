//! Evaluation of the detector against the ground truth beside each image.
//!
//! Per frame, detections are matched to the true pots greedily by pixel
//! distance (gate: the true pot radius). A match to a plant whose centre is
//! in view is a true positive; a detection on an empty pot or on nothing is
//! a false positive; a detection of a plant whose centre lies outside the
//! image is ignored (it may or may not be seen; a detection flagged as
//! clipped by the frame's edge counts as that plant anywhere on its canopy,
//! since its pot centre cannot be measured); an unmatched plant in view
//! is a miss. Centre errors are in mm through the frame's camera at the true
//! rim height (the detector's error, not the rim-height guess); canopy
//! radius errors are relative, over canopies not clipped by the border.

pub mod free_directions;

use serde::Serialize;
use serra_motion::RobotModel;

use free_directions::FreeScore;

use crate::detect::{DetectParams, FrameDetections};
use crate::ground_truth::GroundTruth;

/// Pot height above the bench (mm) that puts the expected rim plane of a
/// rendered frame, unless told.
pub const DEFAULT_POT_HEIGHT_MM: f64 = 110.0;

/// The detector's parameters for a rendered frame of `size` px (width,
/// height), as `serra vision eval` sets them from the frame's ground truth
/// (its camera, scaled to the frame, and the commands of its pose; never
/// its plants or its spot): `base` set up by [`DetectParams::for_view`] for
/// rims `pot_diameter_mm` across in the plane `pot_height_mm` above the
/// bench, the laser beam from 40 mm under the bench to 400 mm over it, and
/// the pallets' `patterns`. `None` when the pose places no camera.
pub fn detect_params_for_truth(
    base: &DetectParams,
    gt: &GroundTruth,
    robot: &RobotModel,
    size: (u32, u32),
    (pot_diameter_mm, pot_height_mm): (f64, f64),
    patterns: &[crate::pallet::PotGrid],
) -> Option<DetectParams> {
    let view = gt
        .camera
        .scaled_to(size.0, size.1)
        .view_for_commands(robot, gt.pose.commands)
        .ok()?;
    Some(base.clone().for_view(
        &view,
        gt.bench_x + pot_height_mm,
        pot_diameter_mm,
        (gt.bench_x - 40.0, gt.bench_x + 400.0),
        patterns,
    ))
}

/// One frame's comparison.
#[derive(Debug, Clone, Default, Serialize)]
pub struct FrameEval {
    /// Image name.
    pub image: String,
    /// The pallet's layout in the ground truth (`grid`, `dense`, ...).
    pub layout: String,
    /// Plants found.
    pub true_positives: usize,
    /// Detections of nothing or of empty pots.
    pub false_positives: usize,
    /// Plants in view not found.
    pub misses: usize,
    /// Pot-centre errors (mm) of the true positives.
    pub centre_err_mm: Vec<f64>,
    /// Pot-centre errors (px).
    pub centre_err_px: Vec<f64>,
    /// Relative canopy-radius errors of unclipped true positives.
    pub canopy_radius_rel_err: Vec<f64>,
    /// Flower-count errors (found less true) of unclipped true positives.
    pub flower_count_err: Vec<i64>,
    /// Laser spot error (px), when both exist.
    pub laser_err_px: Option<f64>,
    /// Laser spot error (mm at the hit), when both exist.
    pub laser_err_mm: Option<f64>,
    /// A visible spot was not found.
    pub laser_missed: bool,
    /// A spot was reported where none is visible.
    pub laser_false: bool,
    /// Empty pots found / in view.
    pub empty_found: usize,
    /// Empty pots in view.
    pub empty_in_view: usize,
    /// Empty pots reported where no empty pot is (within half its radius).
    pub empty_false: usize,
    /// Ids of missed plants (for reports).
    pub missed_ids: Vec<String>,
    /// Each true positive: how its centre was placed and how far off.
    pub matches: Vec<Match>,
    /// The free directions of unclipped true positives against the truth's
    /// rim cover (see [`free_directions`]).
    pub free_directions: FreeScore,
    /// The true pot centres (u, v px) of the missed plants.
    pub missed_px: Vec<[f64; 2]>,
    /// The true pot centres (u, v px) of the empty pots in view.
    pub empty_px: Vec<[f64; 2]>,
    /// The pot grid the detector fitted, when it fitted one.
    pub pot_grid: Option<crate::detect::lattice::Lattice>,
    /// The false positives (u, v px): the detections matched to no plant,
    /// and those matched to an empty pot (a plant reported where there is
    /// none), in the detections' order.
    pub false_px: Vec<[f64; 2]>,
}

/// One true positive of a frame.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Match {
    /// The plant's id in the ground truth.
    pub id: String,
    /// Whether the detector fitted the plant's rim (else its centre was
    /// placed from the canopy or the pot grid).
    pub rim_fitted: bool,
    /// The share of the true rim hidden by leaves (0..1).
    pub rim_occluded: f64,
    /// The detected rim radius (px), when fitted.
    pub pot_radius_px: Option<f64>,
    /// The true rim radius (px).
    pub true_pot_radius_px: f64,
    /// The detection's confidence.
    pub confidence: f64,
    /// The detected pot centre less the true one (u, v px).
    pub offset_px: [f64; 2],
    /// The true pot centre (u, v px).
    pub true_px: [f64; 2],
    /// Pot-centre error (mm), when the frame's camera maps it.
    pub err_mm: Option<f64>,
    /// Detected canopy radius less the true one, over the true one (signed;
    /// none for clipped detections and empty truths).
    pub canopy_radius_rel_err: Option<f64>,
    /// The true canopy radius (px).
    pub true_canopy_radius_px: f64,
    /// Detected flowers less true ones (none for clipped detections).
    pub flower_err: Option<i64>,
    /// The true flower count.
    pub true_flowers: u32,
    /// Its free directions against the truth's rim cover (unclipped
    /// detections of truths with a recorded cover).
    pub free_directions: Option<FreeScore>,
    /// The truth's rim cover (%) at each reported free direction.
    pub free_direction_cover_pct: Vec<Option<u8>>,
}

/// Compare one frame's detections with its ground truth.
pub fn evaluate_frame(d: &FrameDetections, gt: &GroundTruth, robot: &RobotModel) -> FrameEval {
    let mut e = FrameEval {
        image: gt.image.clone(),
        layout: gt.layout.clone(),
        ..Default::default()
    };
    let cam = if (gt.camera.intrinsics.width, gt.camera.intrinsics.height) == (d.width, d.height) {
        gt.camera
    } else {
        gt.camera.scaled_to(d.width, d.height)
    };
    let view = cam.view_for_commands(robot, gt.pose.commands).ok();
    // Candidate pairs (distance, det, truth).
    let mut pairs = Vec::new();
    for (i, p) in d.plants.iter().enumerate() {
        for (j, t) in gt.plants.iter().enumerate() {
            let dist =
                (p.center_px[0] - t.pot_centre_px[0]).hypot(p.center_px[1] - t.pot_centre_px[1]);
            // A plant whose pot centre is out of view cannot have it
            // measured: a clipped detection anywhere on its canopy is that
            // plant (and ignored), not a false positive.
            let gate = if !t.in_view && p.clipped && !t.empty {
                t.canopy_radius_px.max(t.pot_radius_px)
            } else {
                t.pot_radius_px
            };
            if dist < gate.max(5.0) {
                pairs.push((dist, i, j));
            }
        }
    }
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    // The truth's free runs from the detector's default smallest gap.
    let min_gap = crate::detect::DetectParams::default().min_free_gap_deg;
    let mut det_used = vec![false; d.plants.len()];
    // Detections matched to an empty pot: false, though matched.
    let mut on_empty = vec![false; d.plants.len()];
    let mut gt_used = vec![false; gt.plants.len()];
    for (dist, i, j) in pairs {
        if det_used[i] || gt_used[j] {
            continue;
        }
        det_used[i] = true;
        gt_used[j] = true;
        let t = &gt.plants[j];
        let p = &d.plants[i];
        if t.empty {
            e.false_positives += 1;
            on_empty[i] = true;
            continue;
        }
        if !t.in_view {
            continue;
        }
        e.true_positives += 1;
        e.centre_err_px.push(dist);
        let err_mm = view
            .as_ref()
            .and_then(|v| v.pixel_to_plane(p.center_px, t.position.x))
            .map(|q| q.distance(&t.position));
        e.centre_err_mm.extend(err_mm);
        let canopy_rel = (!p.clipped && t.canopy_radius_px > 0.0)
            .then(|| (p.canopy_radius_px - t.canopy_radius_px) / t.canopy_radius_px);
        let flower_err = (!p.clipped).then(|| i64::from(p.flowers) - i64::from(t.flowers));
        let free = (!p.clipped)
            .then(|| free_directions::score_plant(t, &p.free_directions_deg, min_gap))
            .flatten()
            .map(|f| f.with_rim_seen(p.free_directions_rim_seen));
        if let Some(f) = free {
            e.free_directions += f;
        }
        e.matches.push(Match {
            id: t.id.clone(),
            rim_fitted: p.pot_radius_px.is_some(),
            rim_occluded: t.rim_occluded,
            pot_radius_px: p.pot_radius_px,
            true_pot_radius_px: t.pot_radius_px,
            confidence: p.confidence,
            offset_px: [
                p.center_px[0] - t.pot_centre_px[0],
                p.center_px[1] - t.pot_centre_px[1],
            ],
            true_px: t.pot_centre_px,
            err_mm,
            canopy_radius_rel_err: canopy_rel,
            true_canopy_radius_px: t.canopy_radius_px,
            flower_err,
            true_flowers: t.flowers,
            free_directions: free,
            free_direction_cover_pct: free_directions::cover_at(
                &t.rim_cover_pct,
                &p.free_directions_deg,
            ),
        });
        e.canopy_radius_rel_err.extend(canopy_rel.map(f64::abs));
        e.flower_count_err.extend(flower_err);
    }
    e.false_positives += det_used.iter().filter(|u| !**u).count();
    e.false_px = d
        .plants
        .iter()
        .zip(det_used.iter().zip(&on_empty))
        .filter(|(_, (used, empty))| !**used || **empty)
        .map(|(p, _)| p.center_px)
        .collect();
    e.pot_grid = d.pot_grid;
    for (j, t) in gt.plants.iter().enumerate() {
        if !t.empty && t.in_view && !gt_used[j] {
            e.misses += 1;
            e.missed_ids.push(t.id.clone());
            e.missed_px.push(t.pot_centre_px);
        }
    }
    for t in gt.plants.iter().filter(|t| t.empty && t.in_view) {
        e.empty_in_view += 1;
        e.empty_px.push(t.pot_centre_px);
        if d.empty_pots.iter().any(|p| {
            (p.center_px[0] - t.pot_centre_px[0]).hypot(p.center_px[1] - t.pot_centre_px[1])
                < t.pot_radius_px * 0.5
        }) {
            e.empty_found += 1;
        }
    }
    e.empty_false = d
        .empty_pots
        .iter()
        .filter(|p| {
            !gt.plants.iter().any(|t| {
                t.empty
                    && (p.center_px[0] - t.pot_centre_px[0])
                        .hypot(p.center_px[1] - t.pot_centre_px[1])
                        < t.pot_radius_px * 0.5
            })
        })
        .count();
    let truth_spot = gt
        .laser
        .as_ref()
        .filter(|l| l.on && l.visible)
        .and_then(|l| l.pixel.map(|px| (px, l.hit)));
    match (truth_spot, d.laser_spot) {
        (Some((px, hit)), Some(s)) => {
            let err = (s.center_px[0] - px[0]).hypot(s.center_px[1] - px[1]);
            e.laser_err_px = Some(err);
            if let Some(v) = &view {
                if let Some(q) = v.pixel_to_plane(s.center_px, hit.x) {
                    e.laser_err_mm = Some(q.distance(&hit));
                }
            }
        }
        (Some(_), None) => e.laser_missed = true,
        (None, Some(_)) => e.laser_false = true,
        (None, None) => {}
    }
    e
}

/// Order statistics of a sample.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct Stats {
    /// Samples.
    pub n: usize,
    /// Median.
    pub median: f64,
    /// 95th percentile.
    pub p95: f64,
    /// Maximum.
    pub max: f64,
}

impl Stats {
    /// Of a sample (NaN statistics when empty).
    pub fn of(v: &[f64]) -> Self {
        if v.is_empty() {
            return Self {
                n: 0,
                median: f64::NAN,
                p95: f64::NAN,
                max: f64::NAN,
            };
        }
        let mut s = v.to_vec();
        s.sort_by(f64::total_cmp);
        let q = |f: f64| s[((s.len() as f64 - 1.0) * f).round() as usize];
        Self {
            n: s.len(),
            median: q(0.5),
            p95: q(0.95),
            max: s[s.len() - 1],
        }
    }
}

/// The summary over frames.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Frames evaluated.
    pub frames: usize,
    /// TP / (TP + misses).
    pub recall: f64,
    /// TP / (TP + FP).
    pub precision: f64,
    /// True positives.
    pub true_positives: usize,
    /// False positives.
    pub false_positives: usize,
    /// Misses.
    pub misses: usize,
    /// Pot-centre error (mm).
    pub centre_err_mm: Stats,
    /// Pot-centre error (px).
    pub centre_err_px: Stats,
    /// Pot-centre error (mm) of the plants whose rim was fitted.
    pub centre_err_mm_rim_fitted: Stats,
    /// Pot-centre error (mm) of the plants placed without a fitted rim
    /// (from the canopy or the pot grid).
    pub centre_err_mm_placed: Stats,
    /// Canopy radius error (%).
    pub canopy_radius_err_pct: Stats,
    /// Absolute flower-count error per unclipped plant.
    pub flower_count_abs_err: Stats,
    /// Share of unclipped plants whose flowers were counted exactly.
    pub flower_count_exact: f64,
    /// Free directions reported on unclipped plants, and how many of them
    /// point where the true rim is covered (see [`free_directions`]).
    pub free_directions: FreeScore,
    /// The share of reported free directions in free sectors of the true
    /// rim.
    pub free_direction_precision: f64,
    /// The share of the truth's free runs holding a reported direction.
    pub free_run_recall: f64,
    /// The share of the plants with a true free run given at least one
    /// direction and none blocked (see [`free_directions`]).
    pub free_plants_served: f64,
    /// The share of the plants scored given a blocked direction.
    pub free_plants_misled: f64,
    /// [`Summary::free_direction_precision`] of the directions where the
    /// detector saw the rim (`free_directions_rim_seen`).
    pub free_direction_precision_rim_seen: f64,
    /// Laser spot error (px).
    pub laser_err_px: Stats,
    /// Laser spot error (mm).
    pub laser_err_mm: Stats,
    /// Visible spots not found.
    pub laser_missed: usize,
    /// Spots reported where none was visible.
    pub laser_false: usize,
    /// Empty pots found of those in view.
    pub empty_found: usize,
    /// Empty pots in view.
    pub empty_in_view: usize,
    /// Empty pots reported where none is.
    pub empty_false: usize,
}

/// Summarise frame evaluations.
pub fn summarise(frames: &[FrameEval]) -> Summary {
    summarise_refs(&frames.iter().collect::<Vec<_>>())
}

/// [`summarise`] over borrowed frames.
fn summarise_refs(frames: &[&FrameEval]) -> Summary {
    let sum = |f: fn(&FrameEval) -> usize| frames.iter().map(|e| f(e)).sum::<usize>();
    let cat = |f: fn(&FrameEval) -> &Vec<f64>| {
        frames
            .iter()
            .flat_map(|e| f(e).iter().copied())
            .collect::<Vec<_>>()
    };
    let tp = sum(|e| e.true_positives);
    let fp = sum(|e| e.false_positives);
    let mi = sum(|e| e.misses);
    let ratio = |a: usize, b: usize| if b == 0 { 1.0 } else { a as f64 / b as f64 };
    let flower_abs: Vec<f64> = frames
        .iter()
        .flat_map(|e| e.flower_count_err.iter().map(|d| d.unsigned_abs() as f64))
        .collect();
    let mut free = FreeScore::default();
    for e in frames {
        free += e.free_directions;
    }
    let radius: Vec<f64> = cat(|e| &e.canopy_radius_rel_err)
        .iter()
        .map(|v| v * 100.0)
        .collect();
    Summary {
        frames: frames.len(),
        recall: ratio(tp, tp + mi),
        precision: ratio(tp, tp + fp),
        true_positives: tp,
        false_positives: fp,
        misses: mi,
        centre_err_mm: Stats::of(&cat(|e| &e.centre_err_mm)),
        centre_err_px: Stats::of(&cat(|e| &e.centre_err_px)),
        centre_err_mm_rim_fitted: Stats::of(&match_errs(frames, true)),
        centre_err_mm_placed: Stats::of(&match_errs(frames, false)),
        canopy_radius_err_pct: Stats::of(&radius),
        flower_count_abs_err: Stats::of(&flower_abs),
        flower_count_exact: if flower_abs.is_empty() {
            f64::NAN
        } else {
            flower_abs.iter().filter(|e| **e == 0.0).count() as f64 / flower_abs.len() as f64
        },
        laser_err_px: Stats::of(
            &frames
                .iter()
                .filter_map(|e| e.laser_err_px)
                .collect::<Vec<_>>(),
        ),
        laser_err_mm: Stats::of(
            &frames
                .iter()
                .filter_map(|e| e.laser_err_mm)
                .collect::<Vec<_>>(),
        ),
        free_directions: free,
        free_direction_precision: ratio(free.reported - free.blocked, free.reported),
        free_run_recall: ratio(free.runs_found, free.true_runs),
        free_plants_served: ratio(free.plants_served, free.plants_with_gap),
        free_plants_misled: ratio(free.plants_misled, free.plants),
        free_direction_precision_rim_seen: ratio(
            free.rim_seen_reported - free.rim_seen_blocked,
            free.rim_seen_reported,
        ),
        laser_missed: frames.iter().filter(|e| e.laser_missed).count(),
        laser_false: frames.iter().filter(|e| e.laser_false).count(),
        empty_found: sum(|e| e.empty_found),
        empty_in_view: sum(|e| e.empty_in_view),
        empty_false: sum(|e| e.empty_false),
    }
}

/// The centre errors (mm) of the true positives with (`fitted`) or
/// without a fitted rim.
fn match_errs(frames: &[&FrameEval], fitted: bool) -> Vec<f64> {
    frames
        .iter()
        .flat_map(|e| &e.matches)
        .filter(|m| m.rim_fitted == fitted)
        .filter_map(|m| m.err_mm)
        .collect()
}

/// Summaries per pallet layout (where a detector fails is mostly a matter
/// of how the pallet is planted), in the layouts' name order.
pub fn summarise_by_layout(frames: &[FrameEval]) -> std::collections::BTreeMap<String, Summary> {
    let mut groups: std::collections::BTreeMap<&str, Vec<&FrameEval>> = Default::default();
    for f in frames {
        groups.entry(f.layout.as_str()).or_default().push(f);
    }
    groups
        .into_iter()
        .map(|(k, v)| (k.to_string(), summarise_refs(&v)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stats_are_order_statistics() {
        let s = Stats::of(&[3.0, 1.0, 2.0, 10.0, 4.0]);
        assert_eq!((s.n, s.median, s.max), (5, 3.0, 10.0));
        assert!(Stats::of(&[]).median.is_nan());
    }

    #[test]
    fn every_false_positive_is_listed_with_its_position() {
        // A committed fixture's truth; detections at a plant's pot, at an
        // empty pot's and on the bench far from every pot.
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/images");
        let gt = GroundTruth::from_file(&dir.join("img_0002.json")).unwrap();
        let empty = gt.plants.iter().find(|t| t.empty && t.in_view).unwrap();
        let plant = gt.plants.iter().find(|t| !t.empty && t.in_view).unwrap();
        let far = (0..gt.width)
            .step_by(8)
            .flat_map(|u| {
                (0..gt.height)
                    .step_by(8)
                    .map(move |v| [f64::from(u), f64::from(v)])
            })
            .find(|q| {
                gt.plants.iter().all(|t| {
                    let d = (q[0] - t.pot_centre_px[0]).hypot(q[1] - t.pot_centre_px[1]);
                    d > 2.0 * t.canopy_radius_px.max(t.pot_radius_px)
                })
            })
            .expect("bench far from every pot");
        let at = |c: [f64; 2]| crate::detect::PlantDetection {
            center_px: c,
            pot_radius_px: None,
            canopy_center_px: c,
            canopy_radius_px: 40.0,
            canopy_area_px: 5000.0,
            outline: Vec::new(),
            flowers: 0,
            free_directions_deg: Vec::new(),
            free_directions_rim_seen: false,
            confidence: 0.5,
            clipped: false,
        };
        let d = FrameDetections {
            width: gt.width,
            height: gt.height,
            pot_radius_px_used: plant.pot_radius_px,
            plants: vec![at(plant.pot_centre_px), at(empty.pot_centre_px), at(far)],
            empty_pots: Vec::new(),
            laser_spot: None,
            pot_grid: None,
            mesh: None,
        };
        let e = evaluate_frame(&d, &gt, &RobotModel::nominal());
        assert_eq!((e.true_positives, e.false_positives), (1, 2));
        assert_eq!(e.false_px, vec![empty.pot_centre_px, far]);
        assert_eq!(e.false_px.len(), e.false_positives);
    }

    #[test]
    fn summary_counts_recall_and_precision() {
        let a = FrameEval {
            true_positives: 9,
            false_positives: 1,
            misses: 1,
            ..Default::default()
        };
        let s = summarise(&[a]);
        assert!((s.recall - 0.9).abs() < 1e-12 && (s.precision - 0.9).abs() < 1e-12);
    }

    #[test]
    fn centre_errors_split_by_how_the_centre_was_placed() {
        let m = |fitted, err| Match {
            rim_fitted: fitted,
            err_mm: Some(err),
            ..Default::default()
        };
        let a = FrameEval {
            true_positives: 4,
            matches: vec![m(true, 1.0), m(false, 20.0), m(true, 3.0), m(true, 2.0)],
            ..Default::default()
        };
        let s = summarise(&[a]);
        assert_eq!(s.centre_err_mm_rim_fitted.n, 3);
        assert_eq!(s.centre_err_mm_rim_fitted.median, 2.0);
        assert_eq!(
            (s.centre_err_mm_placed.n, s.centre_err_mm_placed.max),
            (1, 20.0)
        );
    }

    #[test]
    fn flower_counts_are_scored_per_plant() {
        let a = FrameEval {
            flower_count_err: vec![0, -2, 1, 0],
            ..Default::default()
        };
        let s = summarise(&[a]);
        assert_eq!(
            (s.flower_count_abs_err.n, s.flower_count_abs_err.max),
            (4, 2.0)
        );
        assert!((s.flower_count_exact - 0.5).abs() < 1e-12);
    }

    #[test]
    fn summaries_per_layout_split_the_frames() {
        let f = |layout: &str, tp, fp, mi| FrameEval {
            layout: layout.into(),
            true_positives: tp,
            false_positives: fp,
            misses: mi,
            ..Default::default()
        };
        let by =
            summarise_by_layout(&[f("dense", 6, 2, 4), f("grid", 9, 0, 1), f("dense", 4, 0, 1)]);
        assert_eq!(by.keys().collect::<Vec<_>>(), ["dense", "grid"]);
        assert_eq!((by["dense"].frames, by["dense"].true_positives), (2, 10));
        assert!((by["dense"].recall - 10.0 / 15.0).abs() < 1e-12);
        assert!((by["grid"].precision - 1.0).abs() < 1e-12);
    }
}
