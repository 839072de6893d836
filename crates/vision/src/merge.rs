//! Merging detections from overlapping views of one pallet into one plant
//! map in the base frame.
//!
//! 1. Every plant detection's pot centre is mapped through its view's
//!    camera to the rim plane (a first position) and kept with its ray.
//! 2. Detections are clustered by base-frame distance (single linkage with a
//!    gate of [`MergeParams::gate_factor`] times the pot radius; two
//!    detections of the same view never join), so no plant appears twice
//!    and none is lost at the seams.
//! 3. A cluster seen from two or more camera positions is triangulated
//!    (the point nearest to all rays, weighted), which gives the rim height
//!    as well; a single view keeps the rim-plane point.
//! 4. The canopy radius comes from the views where the plant is not
//!    clipped by the image border (a clipped canopy never shrinks the
//!    radius: unclipped views win, and among clipped ones the largest);
//!    the free directions from the most central unclipped view that saw
//!    the rim at them, else from the view where the plant is most central
//!    and unclipped. Positions are confidence-weighted.
//! 5. The canopy height comes from the laser where its spot hit a plant's
//!    canopy (triangulated against the laser beam), else from a default.

use nalgebra::{Matrix3, Point3, Vector3};
use serra_motion::kinematics::Position;

use crate::camera_model::CameraView;
use crate::detect::FrameDetections;
use crate::laser::triangulate;
use crate::plant_map::{MappedPlant, PlantMap};

/// Parameters of the merge.
#[derive(Debug, Clone)]
pub struct MergeParams {
    /// The rim plane (base-frame x, mm) used before triangulation.
    pub rim_x: f64,
    /// Pot rim radius (mm) when a view did not measure it.
    pub pot_radius_mm: f64,
    /// Canopy height above the rim (mm) when the laser did not measure it.
    pub canopy_height_mm: f64,
    /// Cluster gate as a multiple of the pot radius.
    pub gate_factor: f64,
    /// Accept a triangulated rim height only within this band around
    /// `rim_x` (mm).
    pub rim_band_mm: f64,
    /// How far real rims stray from `rim_x` (1 sigma, mm): the prior that
    /// a triangulated height is weighed against.
    pub rim_sigma_mm: f64,
    /// Pot-centre error of a view that fitted the rim (1 sigma, mm): the
    /// fixtures' rim-fitted centres are 1.6 px off at the median (about
    /// 1.6 mm), but a quarter of the fits are off by over a tenth of the
    /// radius.
    pub rim_fit_sigma_mm: f64,
    /// Pot-centre error of a view that placed the stem from the canopy
    /// alone (1 sigma, mm): about 15 mm off at the median on the fixtures.
    pub canopy_fit_sigma_mm: f64,
    /// The detector's pot-centre error in the rim plane (1 sigma, mm): with
    /// the views' baseline it sets how much a triangulated height is worth.
    pub centre_sigma_mm: f64,
    /// Prefix of the plant ids (`<prefix>-NN`).
    pub id_prefix: String,
}

impl Default for MergeParams {
    fn default() -> Self {
        Self {
            rim_x: -510.0,
            pot_radius_mm: 65.0,
            canopy_height_mm: 100.0,
            gate_factor: 1.0,
            rim_band_mm: 60.0,
            rim_sigma_mm: 10.0,
            rim_fit_sigma_mm: 4.0,
            canopy_fit_sigma_mm: 12.0,
            centre_sigma_mm: 8.0,
            id_prefix: "P".into(),
        }
    }
}

/// One view: its camera placement and its detections.
#[derive(Debug, Clone)]
pub struct View {
    /// Name (the image file), for reports.
    pub name: String,
    /// The camera at the view's pose.
    pub camera: CameraView,
    /// What was detected.
    pub detections: FrameDetections,
}

#[derive(Debug, Clone)]
struct Obs {
    view: usize,
    plant: usize,
    at_rim: Vector3<f64>,
    ray_o: Vector3<f64>,
    ray_d: Vector3<f64>,
    weight: f64,
    /// Its view fitted the pot rim (else the stem came from the canopy).
    rim_fit: bool,
    centrality: f64,
    clipped: bool,
}

/// Map a pixel offset direction at `c` (image deg) to a base-frame azimuth
/// (deg, 0 = +z, 90 = +y) on the plane `x`.
pub fn base_azimuth(view: &CameraView, c: [f64; 2], image_deg: f64, x: f64) -> Option<f64> {
    let a = image_deg.to_radians();
    let q = [c[0] + 20.0 * a.cos(), c[1] + 20.0 * a.sin()];
    let p0 = view.pixel_to_plane(c, x)?;
    let p1 = view.pixel_to_plane(q, x)?;
    let (dy, dz) = (p1.y - p0.y, p1.z - p0.z);
    Some(dy.atan2(dz).to_degrees().rem_euclid(360.0))
}

/// Millimetres per pixel near pixel `c` on the plane `x`.
pub fn local_scale(view: &CameraView, c: [f64; 2], x: f64) -> Option<f64> {
    let p0 = view.pixel_to_plane(c, x)?;
    let p1 = view.pixel_to_plane([c[0] + 1.0, c[1]], x)?;
    let p2 = view.pixel_to_plane([c[0], c[1] + 1.0], x)?;
    Some(0.5 * (p0.distance(&p1) + p0.distance(&p2)))
}

/// Merge the views into one plant map.
pub fn merge(views: &[View], p: &MergeParams) -> PlantMap {
    let mut obs = Vec::new();
    for (vi, v) in views.iter().enumerate() {
        let d = &v.detections;
        let (w, h) = (f64::from(d.width), f64::from(d.height));
        for (pi, det) in d.plants.iter().enumerate() {
            let Some(ray) = v.camera.pixel_ray(det.center_px) else {
                continue;
            };
            let Some((_, at_rim)) = ray.hit_plane_x(p.rim_x) else {
                continue;
            };
            let (du, dv) = (det.center_px[0] / w - 0.5, det.center_px[1] / h - 0.5);
            let centrality = 1.0 - (du.hypot(dv) / std::f64::consts::FRAC_1_SQRT_2).min(1.0);
            obs.push(Obs {
                view: vi,
                plant: pi,
                at_rim,
                ray_o: ray.origin,
                ray_d: ray.dir,
                // A canopy cut by the border places its stem from part of
                // the canopy: such a view counts little beside a whole one.
                weight: det.confidence.max(0.05)
                    * (0.2 + centrality)
                    * if det.clipped { CLIPPED_WEIGHT } else { 1.0 },
                rim_fit: det.pot_radius_px.is_some(),
                centrality,
                clipped: det.clipped,
            });
        }
    }
    let gate = p.gate_factor * p.pot_radius_mm;
    let mut clusters = cluster(&obs, gate);
    let summary = |c: &Vec<usize>| {
        let members: Vec<&Obs> = c.iter().map(|&i| &obs[i]).collect();
        summarise(views, &members, p)
    };
    let mut plants: Vec<MappedPlant> = clusters.iter().map(summary).collect();
    // Pots are solid: two plants whose rims would interpenetrate are one
    // plant seen split (in one view, or placed apart by two views). Merge
    // the closest such pair until none is left.
    while let Some((i, j)) = overlapping_pair(&plants) {
        let moved = clusters.remove(j);
        clusters[i].extend(moved);
        plants.remove(j);
        plants[i] = summary(&clusters[i]);
    }
    // A plant that one view saw, where another view held the same spot
    // well inside its frame and saw no plant near it, is that one view's
    // mistake (a seed between four canopies, a shadow); so is one that one
    // view saw with a canopy about half its rim's radius or less (a scrap
    // of a neighbour's leaves over a rim-like edge at the survey's margin).
    let mut plants: Vec<MappedPlant> = clusters
        .iter()
        .zip(plants)
        .filter_map(|(c, m)| {
            (confirmed(views, &obs, c, p) && !scrap(views, &obs, c, m.position.x, p)).then_some(m)
        })
        .collect();
    // Reading order: along the belt (y), then across it (z).
    plants.sort_by(|a: &MappedPlant, b| {
        let row = |m: &MappedPlant| (m.position.y / (2.0 * p.pot_radius_mm)).round();
        row(a)
            .total_cmp(&row(b))
            .then(a.position.z.total_cmp(&b.position.z))
    });
    for (k, m) in plants.iter_mut().enumerate() {
        m.id = format!("{}-{:02}", p.id_prefix, k + 1);
    }
    let empty_pots = merge_empty(views, p, &plants);
    PlantMap { plants, empty_pots }
}

/// The expected error of a fused position across the rim plane (1 sigma,
/// mm): the best single view's, since views that saw only the canopy share
/// its lean and their errors do not average out; and at least the scatter
/// (RMS, unweighted) of the views' own points about it, so that one view's
/// rim fit that the others contradict is not trusted to its nominal error.
fn position_sigma(members: &[&Obs], pos: &Vector3<f64>, p: &MergeParams) -> f64 {
    let best = members
        .iter()
        .map(|o| o.sigma_mm(p))
        .fold(f64::INFINITY, f64::min);
    let n = members.len().max(1) as f64;
    let scatter = (members
        .iter()
        .map(|o| {
            let d = o.at_rim - pos;
            d.y * d.y + d.z * d.z
        })
        .sum::<f64>()
        / n)
        .sqrt();
    // A cluster is never empty: `best` is some member's.
    best.max(scatter)
}

/// The weight of a view whose canopy is cut by the image border, beside
/// one that holds the whole canopy.
const CLIPPED_WEIGHT: f64 = 0.05;

impl Obs {
    /// The expected pot-centre error of this observation (1 sigma, mm).
    fn sigma_mm(&self, p: &MergeParams) -> f64 {
        if self.rim_fit {
            p.rim_fit_sigma_mm
        } else {
            p.canopy_fit_sigma_mm
        }
    }
}

/// Whether a cluster of observations is a plant: seen in two views or
/// more, or in a spot no other view holds at least a pot radius inside its
/// frame, or where such a view saw some plant within
/// [`CONFIRM_GATES`] gates (the same plant, placed apart).
fn confirmed(views: &[View], obs: &[Obs], members: &[usize], p: &MergeParams) -> bool {
    let Some(first) = members.first().map(|&i| &obs[i]) else {
        return false;
    };
    if !single_view(obs, members) {
        return true;
    }
    let at = Position::from_vector(first.at_rim);
    let reach = CONFIRM_GATES * p.gate_factor * p.pot_radius_mm;
    let mut covered = false;
    for (vi, v) in views.iter().enumerate() {
        if vi == first.view {
            continue;
        }
        let Some(px) = v.camera.project(&at) else {
            continue;
        };
        let margin = p.pot_radius_mm / local_scale(&v.camera, px, at.x).unwrap_or(0.6);
        let (w, h) = (
            f64::from(v.detections.width),
            f64::from(v.detections.height),
        );
        if px[0] < margin || px[1] < margin || px[0] > w - margin || px[1] > h - margin {
            continue;
        }
        covered = true;
        if obs
            .iter()
            .any(|o| o.view == vi && (o.at_rim - first.at_rim).norm() < reach)
        {
            return true;
        }
    }
    !covered
}

/// Whether every observation of a cluster comes from one view.
fn single_view(obs: &[Obs], members: &[usize]) -> bool {
    members
        .first()
        .is_none_or(|&f| members.iter().all(|&i| obs[i].view == obs[f].view))
}

/// A plant seen in one view with a canopy radius under this fraction of its
/// rim's radius is a scrap of a neighbour's canopy, not a plant (the
/// smallest rendered canopies are 0.76 of their rim).
const SCRAP_CANOPY: f64 = 0.55;

/// Whether a cluster is such a scrap (see [`SCRAP_CANOPY`]): one view, and
/// each of its detections' canopy radius, in mm at the rim height `x`,
/// under the fraction of its rim's (the fitted one, else the expected
/// one). Judged on the detections, before the map floors canopies at half
/// the rim.
fn scrap(views: &[View], obs: &[Obs], members: &[usize], x: f64, p: &MergeParams) -> bool {
    single_view(obs, members)
        && members.iter().all(|&i| {
            let v = &views[obs[i].view];
            let d = &v.detections.plants[obs[i].plant];
            // Without a scale there, no judgement: the plant stays.
            let Some(s) = local_scale(&v.camera, d.center_px, x) else {
                return false;
            };
            let rim_mm = d.pot_radius_px.map_or(p.pot_radius_mm, |r| r * s);
            d.canopy_radius_px * s < SCRAP_CANOPY * rim_mm
        })
}

/// How near (in gates) another view's plant must be to confirm a plant
/// seen in one view only.
const CONFIRM_GATES: f64 = 1.25;

/// Rims closer than this fraction of the sum of their radii cannot both be
/// real pots (neighbours may touch, not interpenetrate).
const MAX_RIM_OVERLAP: f64 = 0.85;

/// The closest pair of plants whose pot rims interpenetrate, if any.
fn overlapping_pair(plants: &[MappedPlant]) -> Option<(usize, usize)> {
    let mut best: Option<(f64, usize, usize)> = None;
    for i in 0..plants.len() {
        for j in i + 1..plants.len() {
            let (a, b) = (&plants[i], &plants[j]);
            let d = (a.position.y - b.position.y).hypot(a.position.z - b.position.z);
            let limit = MAX_RIM_OVERLAP * (a.pot_radius_mm + b.pot_radius_mm);
            if d < limit && best.is_none_or(|(bd, _, _)| d < bd) {
                best = Some((d, i, j));
            }
        }
    }
    best.map(|(_, i, j)| (i, j))
}

/// Single-linkage clusters within `gate` (mm), never two of one view.
fn cluster(obs: &[Obs], gate: f64) -> Vec<Vec<usize>> {
    let mut pairs = Vec::new();
    for i in 0..obs.len() {
        for j in i + 1..obs.len() {
            let d = (obs[i].at_rim - obs[j].at_rim).norm();
            if d < gate && obs[i].view != obs[j].view {
                pairs.push((d, i, j));
            }
        }
    }
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut members: Vec<Vec<usize>> = (0..obs.len()).map(|i| vec![i]).collect();
    let mut owner: Vec<usize> = (0..obs.len()).collect();
    for (_, i, j) in pairs {
        let (a, b) = (owner[i], owner[j]);
        if a == b {
            continue;
        }
        let clash = members[a]
            .iter()
            .any(|&x| members[b].iter().any(|&y| obs[x].view == obs[y].view));
        if clash {
            continue;
        }
        let moved = std::mem::take(&mut members[b]);
        for &m in &moved {
            owner[m] = a;
        }
        members[a].extend(moved);
    }
    members.into_iter().filter(|m| !m.is_empty()).collect()
}

/// The weighted point nearest to all rays, or `None` when they are
/// (nearly) parallel.
fn nearest_to_rays(rays: &[(Vector3<f64>, Vector3<f64>, f64)]) -> Option<Vector3<f64>> {
    let mut a = Matrix3::zeros();
    let mut b = Vector3::zeros();
    for (o, d, w) in rays {
        let m = Matrix3::identity() - d * d.transpose();
        a += *w * m;
        b += *w * m * o;
    }
    let e = a.symmetric_eigen();
    if e.eigenvalues.min() < 1e-4 * e.eigenvalues.max() {
        return None;
    }
    a.lu().solve(&b)
}

fn summarise(views: &[View], members: &[&Obs], p: &MergeParams) -> MappedPlant {
    let wsum: f64 = members.iter().map(|o| o.weight).sum();
    let mut pos = members
        .iter()
        .fold(Vector3::zeros(), |acc, o| acc + o.at_rim * o.weight)
        / wsum;
    // Only views that fitted the rim saw a point at rim height: a stem
    // placed from the canopy carries a parallax that differs from view to
    // view, and rays through it meet at no real height.
    let rim_views: Vec<&&Obs> = members.iter().filter(|o| o.rim_fit).collect();
    if rim_views.len() >= 2 {
        let rays: Vec<_> = rim_views
            .iter()
            .map(|o| (o.ray_o, o.ray_d, o.weight))
            .collect();
        let spread = rim_views
            .iter()
            .map(|o| (o.ray_o - rim_views[0].ray_o).norm())
            .fold(0.0, f64::max);
        if spread > 20.0 {
            if let Some(x) = nearest_to_rays(&rays) {
                if (x.x - p.rim_x).abs() <= p.rim_band_mm {
                    // A height from a short baseline is only as good as the
                    // centres over the baseline (sigma_xy Z / b): weigh it
                    // against the rim plane, then take every ray at the
                    // fused height.
                    let depth = (rim_views[0].ray_o - x).norm();
                    let s_tri = p.centre_sigma_mm * depth / spread;
                    let (wt, wp) = (s_tri.powi(-2), p.rim_sigma_mm.max(1e-3).powi(-2));
                    let h = (wt * x.x + wp * p.rim_x) / (wt + wp);
                    let mut acc = Vector3::zeros();
                    let mut wsum_h = 0.0;
                    for o in members {
                        if o.ray_d.x.abs() > 1e-9 {
                            let t = (h - o.ray_o.x) / o.ray_d.x;
                            acc += (o.ray_o + o.ray_d * t) * o.weight;
                            wsum_h += o.weight;
                        }
                    }
                    if wsum_h > 0.0 {
                        pos = acc / wsum_h;
                    }
                }
            }
        }
    }
    // The best view: unclipped first, then the most central.
    let best = members
        .iter()
        .max_by(|a, b| {
            (!a.clipped, a.centrality)
                .partial_cmp(&(!b.clipped, b.centrality))
                .unwrap_or(std::cmp::Ordering::Equal)
        })
        .copied()
        .unwrap_or(members[0]);
    let det = |o: &Obs| &views[o.view].detections.plants[o.plant];
    let cam = |o: &Obs| &views[o.view].camera;
    let scale = |o: &Obs| local_scale(cam(o), det(o).center_px, pos.x).unwrap_or(0.6);
    let unclipped: Vec<&&Obs> = members.iter().filter(|o| !o.clipped).collect();
    let canopy_r = if unclipped.is_empty() {
        members
            .iter()
            .map(|o| det(o).canopy_radius_px * scale(o))
            .fold(0.0, f64::max)
    } else {
        let mut v: Vec<f64> = unclipped
            .iter()
            .map(|o| det(o).canopy_radius_px * scale(o))
            .collect();
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let pot_rs: Vec<f64> = members
        .iter()
        .filter_map(|o| det(o).pot_radius_px.map(|r| r * scale(o)))
        .collect();
    let pot_r = if pot_rs.is_empty() {
        p.pot_radius_mm
    } else {
        pot_rs.iter().sum::<f64>() / pot_rs.len() as f64
    };
    let bd = det(best);
    // The free directions from the best view that saw the rim at them
    // (`free_directions_rim_seen`: 88-97 % of those in free sectors in
    // the images' own truth, against 64-86 % of all; see
    // `measure::free_directions`), else from the best view.
    let free_from = members
        .iter()
        .filter(|o| {
            let d = det(o);
            !o.clipped && d.free_directions_rim_seen && !d.free_directions_deg.is_empty()
        })
        .max_by(|a, b| a.centrality.total_cmp(&b.centrality))
        .copied()
        .unwrap_or(best);
    let fd = det(free_from);
    let free: Vec<f64> = fd
        .free_directions_deg
        .iter()
        .filter_map(|a| base_azimuth(cam(free_from), fd.center_px, *a, pos.x))
        .collect();
    let canopy_center = cam(best)
        .pixel_to_plane(bd.canopy_center_px, pos.x)
        .filter(Position::is_finite);
    let canopy_h = canopy_height_from_laser(views, members, pos.x).unwrap_or(p.canopy_height_mm);
    let conf = members
        .iter()
        .map(|o| det(o).confidence)
        .fold(0.0, f64::max);
    let mut views_seen: Vec<usize> = members.iter().map(|o| o.view).collect();
    views_seen.dedup();
    MappedPlant {
        id: String::new(),
        position: Position::from_vector(pos),
        pot_radius_mm: pot_r.max(1.0),
        canopy_radius_mm: canopy_r.max(pot_r * 0.5).max(1.0),
        canopy_height_mm: canopy_h.max(0.0),
        free_directions_deg: free,
        pallet: None,
        canopy_center,
        flowers: Some(bd.flowers),
        confidence: Some(conf.clamp(0.0, 1.0)),
        views: Some(views_seen.len() as u32),
        position_sigma_mm: Some(position_sigma(members, &pos, p)),
    }
}

/// Canopy height above the rim from a laser spot that fell on this plant's
/// canopy in one of its views (triangulated), if any.
fn canopy_height_from_laser(views: &[View], members: &[&Obs], rim_x: f64) -> Option<f64> {
    let mut best: Option<f64> = None;
    for o in members {
        let v = &views[o.view];
        let Some(spot) = v.detections.laser_spot else {
            continue;
        };
        let d = &v.detections.plants[o.plant];
        let du = spot.center_px[0] - d.center_px[0];
        let dv = spot.center_px[1] - d.center_px[1];
        if du.hypot(dv) > 0.8 * d.canopy_radius_px || !inside(&d.outline, spot.center_px) {
            continue;
        }
        let Some(ray) = v.camera.pixel_ray(spot.center_px) else {
            continue;
        };
        let beam = v.camera.laser_ray();
        let Some((pt, gap)) = triangulate(
            Point3::from(ray.origin),
            ray.dir,
            Point3::from(beam.origin),
            beam.dir,
        ) else {
            continue;
        };
        if gap > 10.0 {
            continue;
        }
        let h = pt.x - rim_x;
        if h > 5.0 && best.map(|b| h > b).unwrap_or(true) {
            best = Some(h);
        }
    }
    best
}

/// Point in polygon (even-odd rule).
fn inside(poly: &[[f64; 2]], p: [f64; 2]) -> bool {
    let mut c = false;
    let n = poly.len();
    for i in 0..n {
        let (a, b) = (poly[i], poly[(i + n - 1) % n]);
        if (a[1] > p[1]) != (b[1] > p[1]) {
            let x = a[0] + (p[1] - a[1]) * (b[0] - a[0]) / (b[1] - a[1]);
            if p[0] < x {
                c = !c;
            }
        }
    }
    c
}

/// Empty pots of all views, clustered, away from every plant.
fn merge_empty(views: &[View], p: &MergeParams, plants: &[MappedPlant]) -> Vec<Position> {
    let mut pts: Vec<Vector3<f64>> = Vec::new();
    for v in views {
        for e in &v.detections.empty_pots {
            if let Some(q) = v.camera.pixel_to_plane(e.center_px, p.rim_x) {
                pts.push(q.to_vector());
            }
        }
    }
    let gate = p.gate_factor * p.pot_radius_mm;
    let mut out: Vec<(Vector3<f64>, usize)> = Vec::new();
    for q in pts {
        if plants
            .iter()
            .any(|m| (m.position.y - q.y).hypot(m.position.z - q.z) < gate)
        {
            continue;
        }
        match out.iter_mut().find(|(c, _)| (c - q).norm() < gate) {
            Some((c, n)) => {
                *c = (*c * *n as f64 + q) / (*n as f64 + 1.0);
                *n += 1;
            }
            None => out.push((q, 1)),
        }
    }
    out.into_iter()
        .map(|(c, _)| Position::from_vector(c))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera_model::CameraModel;
    use crate::detect::PlantDetection;
    use serra_motion::RobotModel;

    fn view_at(y: f64, z: f64) -> CameraView {
        let m = CameraModel::nominal();
        let robot = RobotModel::nominal();
        let u = m.survey_commands(&robot, y, z).unwrap();
        m.view_for_commands(&robot, u).unwrap()
    }

    fn detection(v: &CameraView, p: &Position, r_mm: f64) -> Option<PlantDetection> {
        let px = v.project(p)?;
        if !v.model.in_image(px) {
            return None;
        }
        let s = local_scale(v, px, p.x).unwrap();
        let (w, h) = (
            f64::from(v.model.intrinsics.width),
            f64::from(v.model.intrinsics.height),
        );
        let cr = r_mm / s;
        let clipped = px[0] < cr || px[1] < cr || px[0] > w - cr || px[1] > h - cr;
        // A clipped canopy looks smaller.
        let seen = if clipped { cr * 0.6 } else { cr };
        Some(PlantDetection {
            center_px: px,
            pot_radius_px: Some(65.0 / s),
            canopy_center_px: px,
            canopy_radius_px: seen,
            canopy_area_px: std::f64::consts::PI * seen * seen,
            outline: vec![],
            flowers: 1,
            free_directions_deg: vec![0.0],
            free_directions_rim_seen: true,
            confidence: 0.9,
            clipped,
        })
    }

    /// Views from camera positions `at` (y, z) of the plants at `truth`,
    /// each detection's pixel moved by `shift(plant, view)`.
    fn views_of(
        truth: &[Position],
        at: &[(f64, f64)],
        shift: impl Fn(usize, usize) -> [f64; 2],
    ) -> Vec<View> {
        at.iter()
            .enumerate()
            .map(|(k, &(y, z))| {
                let cam = view_at(y, z);
                let plants: Vec<PlantDetection> = truth
                    .iter()
                    .enumerate()
                    .filter_map(|(i, p)| {
                        let mut d = detection(&cam, p, 110.0)?;
                        let e = shift(i, k);
                        d.center_px[0] += e[0];
                        d.center_px[1] += e[1];
                        Some(d)
                    })
                    .collect();
                View {
                    name: format!("v{k}"),
                    camera: cam,
                    detections: FrameDetections {
                        width: 1280,
                        height: 960,
                        pot_radius_px_used: 110.0,
                        plants,
                        empty_pots: vec![],
                        laser_spot: None,
                        pot_grid: None,
                        mesh: None,
                    },
                }
            })
            .collect()
    }

    #[test]
    fn a_scrap_of_canopy_seen_once_is_no_plant() {
        // One view of one plant, and beside it a small canopy over a
        // rim-sized edge (a neighbour's leaves at the survey's margin).
        let truth = [Position::new(-510.0, 0.0, 1000.0)];
        let mut views = views_of(&truth, &[(0.0, 1000.0)], |_, _| [0.0, 0.0]);
        let det = &mut views[0].detections.plants;
        assert_eq!(det.len(), 1);
        let mut scrap = det[0].clone();
        scrap.center_px[0] += 350.0;
        let rim_px = scrap.pot_radius_px.unwrap();
        for (radius, kept) in [(0.3 * rim_px, 1), (0.8 * rim_px, 2)] {
            let mut v = views.clone();
            let mut s = scrap.clone();
            s.canopy_radius_px = radius;
            v[0].detections.plants.push(s);
            let map = merge(&v, &MergeParams::default());
            assert_eq!(map.plants.len(), kept, "canopy {radius} px: {map:?}");
        }
    }

    #[test]
    fn noisy_centres_over_a_short_baseline_keep_heights_near_the_rim_plane() {
        // Rims at -505 and -515; the detector's centres a few pixels off.
        let truth: Vec<Position> = (0..5)
            .map(|c| {
                Position::new(
                    if c % 2 == 0 { -505.0 } else { -515.0 },
                    0.0,
                    800.0 + c as f64 * 180.0,
                )
            })
            .collect();
        // +-4 px, alternating by plant and view.
        let views = views_of(&truth, &[(0.0, 1000.0), (0.0, 1120.0)], |i, k| {
            let e = if (i + k) % 2 == 0 { 4.0 } else { -4.0 };
            [e, -e]
        });
        let map = merge(&views, &MergeParams::default());
        let triangulated: Vec<_> = map
            .plants
            .iter()
            .filter(|m| m.views.unwrap_or(0) >= 2)
            .collect();
        // The two middle plants are in both views.
        assert!(
            triangulated.len() >= 2,
            "too few plants seen twice: {map:?}"
        );
        for m in triangulated {
            let t = truth
                .iter()
                .min_by(|a, b| a.distance(&m.position).total_cmp(&b.distance(&m.position)))
                .unwrap();
            assert!(
                (m.position.x - t.x).abs() < 12.0,
                "height {} vs {} (rim plane -510)",
                m.position.x,
                t.x
            );
        }
    }

    #[test]
    fn canopy_only_views_keep_the_rim_plane_and_their_scatter_is_the_error() {
        // Two plants at rim height -470 seen from two views whose stems
        // came from the canopy (no rim fitted), each view's stem 20 px off
        // in its own direction: rays through them meet at no real height.
        let truth: Vec<Position> = (0..2)
            .map(|c| Position::new(-470.0, 0.0, 1000.0 + c as f64 * 120.0))
            .collect();
        let mut views = views_of(&truth, &[(0.0, 1000.0), (0.0, 1120.0)], |_, k| {
            [if k == 0 { 20.0 } else { -20.0 }, 0.0]
        });
        for v in &mut views {
            for d in &mut v.detections.plants {
                d.pot_radius_px = None;
            }
        }
        let p = MergeParams::default();
        let map = merge(&views, &p);
        let twice: Vec<_> = map
            .plants
            .iter()
            .filter(|m| m.views.unwrap_or(0) >= 2)
            .collect();
        assert!(!twice.is_empty(), "{map:?}");
        for m in twice {
            assert!(
                (m.position.x - p.rim_x).abs() < 1e-6,
                "canopy-only views moved the rim to {}",
                m.position.x
            );
            let s = m.position_sigma_mm.unwrap();
            assert!(s >= p.canopy_fit_sigma_mm, "sigma {s}");
        }
        // The same views with rims fitted and agreeing: the small error.
        let exact = views_of(&truth, &[(0.0, 1000.0), (0.0, 1120.0)], |_, _| [0.0, 0.0]);
        let map = merge(&exact, &p);
        for m in &map.plants {
            let s = m.position_sigma_mm.unwrap();
            assert!(
                s <= p.rim_fit_sigma_mm + 1.0,
                "sigma {s} for agreeing rim fits"
            );
        }
    }

    #[test]
    fn a_plant_one_view_saw_where_another_saw_nothing_is_dropped() {
        // Two plants in both views; view 0 also "sees" a plant between
        // them, 150 mm off the row, where view 1 sees nothing.
        let truth = vec![
            Position::new(-510.0, 0.0, 1000.0),
            Position::new(-510.0, 0.0, 1180.0),
        ];
        let mut views = views_of(&truth, &[(0.0, 1040.0), (0.0, 1140.0)], |_, _| [0.0, 0.0]);
        let ghost = Position::new(-510.0, 150.0, 1090.0);
        let extra = detection(&views[0].camera, &ghost, 110.0).unwrap();
        assert!(detection(&views[1].camera, &ghost, 110.0).is_some());
        views[0].detections.plants.push(extra);
        let map = merge(&views, &MergeParams::default());
        assert_eq!(map.plants.len(), 2, "{map:?}");
        // Seen by one view only, and no other view holds that spot: kept.
        let lone = views_of(
            &[Position::new(-510.0, 0.0, 1000.0)],
            &[(0.0, 1000.0)],
            |_, _| [0.0, 0.0],
        );
        assert_eq!(merge(&lone, &MergeParams::default()).plants.len(), 1);
    }

    #[test]
    fn overlapping_views_give_each_plant_once_with_its_height() {
        // A 3 x 5 grid at rim height -505, seen from 4 overlapping views.
        let truth: Vec<Position> = (0..3)
            .flat_map(|r| {
                (0..5).map(move |c| {
                    Position::new(-505.0, (r as f64 - 1.0) * 180.0, 640.0 + c as f64 * 180.0)
                })
            })
            .collect();
        let views = views_of(
            &truth,
            &[(0.0, 800.0), (0.0, 1050.0), (0.0, 1200.0), (60.0, 950.0)],
            |_, _| [0.0, 0.0],
        );
        let seen: usize = views.iter().map(|v| v.detections.plants.len()).sum();
        assert!(seen > truth.len(), "views must overlap");
        // Exact detections: the triangulation is trusted.
        let exact = MergeParams {
            centre_sigma_mm: 0.01,
            ..MergeParams::default()
        };
        let map = merge(&views, &exact);
        map.validate("merged").unwrap();
        let covered: Vec<&Position> = truth
            .iter()
            .filter(|p| {
                views
                    .iter()
                    .any(|v| detection(&v.camera, p, 110.0).is_some())
            })
            .collect();
        assert_eq!(map.plants.len(), covered.len());
        for t in covered {
            let m = map
                .plants
                .iter()
                .min_by(|a, b| a.position.distance(t).total_cmp(&b.position.distance(t)))
                .unwrap();
            // Triangulated where seen twice; on the assumed rim plane otherwise.
            let err = if m.views.unwrap_or(0) >= 2 {
                m.position.distance(t)
            } else {
                0.1 * (m.position.y - t.y).hypot(m.position.z - t.z)
            };
            assert!(err < 0.5, "{:?} vs {t:?} ({:?} views)", m.position, m.views);
            // A clipped view must not shrink the radius when any view has it whole.
            let whole = views.iter().any(|v| {
                detection(&v.camera, t, 110.0)
                    .map(|d| !d.clipped)
                    .unwrap_or(false)
            });
            if whole {
                assert!(
                    (m.canopy_radius_mm - 110.0).abs() < 2.0,
                    "{}",
                    m.canopy_radius_mm
                );
            }
        }
    }

    #[test]
    fn free_directions_come_from_a_view_that_saw_the_rim() {
        // One plant in two views: the more central one found its free
        // direction from the leaves alone, the other with the rim in sight.
        let truth = [Position::new(-505.0, 0.0, 1000.0)];
        let mut views = views_of(&truth, &[(0.0, 1000.0), (0.0, 1100.0)], |_, _| [0.0, 0.0]);
        assert!(views.iter().all(|v| v.detections.plants.len() == 1));
        let unsure = &mut views[0].detections.plants[0];
        unsure.free_directions_deg = vec![90.0];
        unsure.free_directions_rim_seen = false;
        let sure = &views[1].detections.plants[0];
        let want = base_azimuth(&views[1].camera, sure.center_px, 0.0, -505.0).unwrap();
        let map = merge(&views, &MergeParams::default());
        assert_eq!(map.plants.len(), 1);
        let got = &map.plants[0].free_directions_deg;
        assert_eq!(got.len(), 1, "{got:?}");
        assert!((got[0] - want).abs() < 1.0, "{got:?} vs {want}");
        // Neither saw the rim: the best (most central) view's.
        views[1].detections.plants[0].free_directions_rim_seen = false;
        let map = merge(&views, &MergeParams::default());
        let c = views[0].detections.plants[0].center_px;
        let want = base_azimuth(&views[0].camera, c, 90.0, -505.0).unwrap();
        let got = &map.plants[0].free_directions_deg;
        assert!((got[0] - want).abs() < 1.0, "{got:?} vs {want}");
    }

    #[test]
    fn azimuth_follows_the_base_frame_convention() {
        let v = view_at(0.0, 1000.0);
        let c = v.project(&Position::new(-510.0, 0.0, 1000.0)).unwrap();
        // Find the image direction of +z and of +y.
        let pz = v.project(&Position::new(-510.0, 0.0, 1050.0)).unwrap();
        let py = v.project(&Position::new(-510.0, 50.0, 1000.0)).unwrap();
        let az = (pz[1] - c[1]).atan2(pz[0] - c[0]).to_degrees();
        let ay = (py[1] - c[1]).atan2(py[0] - c[0]).to_degrees();
        let bz = base_azimuth(&v, c, az, -510.0).unwrap();
        let by = base_azimuth(&v, c, ay, -510.0).unwrap();
        assert!(bz.min(360.0 - bz) < 0.5, "{bz}");
        assert!((by - 90.0).abs() < 0.5, "{by}");
    }
}
