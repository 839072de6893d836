//! The scene renderer: top-down views of pallets of potted cyclamens from
//! the camera on link 2, for the fixtures and the simulated camera.
//!
//! A frame is made in four steps:
//! 1. [`scene`]: the 3D scene of the pallets in view, from the scenario
//!    (each plant's `seed` fixes its leaves and flowers): pots as rim,
//!    opening, soil and wall facets; cordate leaves with silver marbling;
//!    flowers of five reflexed petals on stalks above the leaves.
//! 2. [`draw`]: every pixel's ray (through the full camera model,
//!    distortion included) shaded by the highest surface over it, front to
//!    back, with sun shading, highlights, soft shadows on the bench.
//! 3. [`post`]: exposure, lighting gradient, vignetting, colour cast, the
//!    laser spot where the beam first meets the scene, blur, sensor noise,
//!    8-bit quantisation (JPEG when saved).
//! 4. The ground truth of the frame ([`crate::ground_truth`]).
//!
//! Deterministic: the same request gives the same bytes.

pub mod draw;
pub mod noise;
pub mod pallets;
pub mod post;
pub mod raster;
pub mod scene;

use image::RgbImage;
use nalgebra::Vector3;
use rand::Rng;
use serra_motion::scenario::Scenario;
use serra_motion::RobotModel;

use crate::camera_model::{CameraModel, CameraModelError, CameraView};
use crate::ground_truth::{
    Conditions, GroundTruth, JointsTruth, LaserTruth, PlantTruth, PoseTruth, FORMAT,
};
use draw::{Background, Canvas, Label};
use scene::{horizontal, Scene};

/// Why a frame cannot be rendered.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// The camera or the pose is wrong.
    #[error(transparent)]
    Camera(#[from] CameraModelError),
    /// The conditions are impossible.
    #[error("render conditions: {0}")]
    Conditions(String),
    /// A requested pallet is not in the scenario.
    #[error("pallet index {0} is not in the scenario")]
    NoPallet(usize),
}

/// What to render.
#[derive(Debug, Clone)]
pub struct RenderRequest<'a> {
    /// The scenario (bench, pallets).
    pub scenario: &'a Scenario,
    /// Pallets on the bench: (index in the scenario, belt position y of its centre).
    pub pallets: Vec<(usize, f64)>,
    /// The robot (for FK of the commands).
    pub robot: &'a RobotModel,
    /// The camera.
    pub camera: &'a CameraModel,
    /// Robot commands [u1, u2, u3] at capture.
    pub commands: [f64; 3],
    /// Laser pointer on.
    pub laser_on: bool,
    /// Imaging conditions.
    pub conditions: &'a Conditions,
    /// Seed of the sensor noise (and laser speckle).
    pub noise_seed: u64,
}

/// A rendered frame.
#[derive(Debug, Clone)]
pub struct Rendered {
    /// The image (before any JPEG compression).
    pub image: RgbImage,
    /// Its ground truth (`image`, `seed`, `index`, `pair` left for the caller).
    pub truth: GroundTruth,
    /// Per-pixel labels: what surface each pixel shows (see [`draw::Label`]).
    pub labels: Vec<u32>,
}

/// Nominal conditions: even light, little blur and noise.
pub fn nominal_conditions() -> Conditions {
    Conditions {
        light: 1.0,
        light_gradient: 0.0,
        light_gradient_deg: 0.0,
        vignetting: 0.15,
        sun_azimuth_deg: 30.0,
        sun_elevation_deg: 65.0,
        shadow_strength: 0.35,
        blur_sigma_px: 0.6,
        noise_sigma: 2.0,
        jpeg_quality: None,
        colour_cast: [1.0, 1.0, 1.0],
        background: "plastic_tray".into(),
        structure_shadow: 0.0,
        structure_shadow_deg: 0.0,
    }
}

/// Random but plausible greenhouse conditions: dim to bright, gradients,
/// vignetting, warm/cool/green casts, defocus, noisy sensors, JPEG.
pub fn sample_conditions(rng: &mut impl Rng) -> Conditions {
    let cast = match rng.gen_range(0..5) {
        0 => [1.0, 1.0, 1.0],
        1 => [1.08, 1.0, 0.88],  // warm (sodium lamps, evening)
        2 => [0.92, 1.0, 1.1],   // cool (overcast, LED)
        3 => [0.94, 1.06, 0.92], // green (light through the canopy, shade cloth)
        _ => [1.05, 0.97, 1.04], // magenta LED grow light
    };
    let jitter = |rng: &mut dyn rand::RngCore, v: f64| v * (1.0 + rng.gen_range(-0.03..0.03));
    let blur = if rng.gen_bool(0.2) {
        rng.gen_range(1.4..2.6)
    } else {
        rng.gen_range(0.4..1.1)
    };
    Conditions {
        light: rng.gen_range(0.62..1.3),
        light_gradient: rng.gen_range(0.0..0.4),
        light_gradient_deg: rng.gen_range(0.0..360.0),
        vignetting: rng.gen_range(0.0..0.5),
        sun_azimuth_deg: rng.gen_range(0.0..360.0),
        sun_elevation_deg: rng.gen_range(35.0..85.0),
        shadow_strength: rng.gen_range(0.15..0.65),
        blur_sigma_px: blur,
        noise_sigma: rng.gen_range(1.0..7.0),
        jpeg_quality: Some(rng.gen_range(62..=90)),
        colour_cast: [
            jitter(rng, cast[0]),
            jitter(rng, cast[1]),
            jitter(rng, cast[2]),
        ],
        background: Background::ALL[rng.gen_range(0..Background::ALL.len())]
            .1
            .to_string(),
        structure_shadow: if rng.gen_bool(0.3) {
            rng.gen_range(0.15..0.45)
        } else {
            0.0
        },
        structure_shadow_deg: rng.gen_range(0.0..180.0),
    }
}

fn check_conditions(c: &Conditions) -> Result<(), RenderError> {
    let bad = |f: &str| Err(RenderError::Conditions(format!("{f} out of range")));
    if !(c.light.is_finite() && c.light > 0.0 && c.light < 10.0) {
        return bad("light");
    }
    if !(c.blur_sigma_px.is_finite() && (0.0..=20.0).contains(&c.blur_sigma_px)) {
        return bad("blur_sigma_px");
    }
    if !(c.noise_sigma.is_finite() && (0.0..=100.0).contains(&c.noise_sigma)) {
        return bad("noise_sigma");
    }
    for v in [
        c.light_gradient,
        c.light_gradient_deg,
        c.vignetting,
        c.sun_azimuth_deg,
        c.sun_elevation_deg,
        c.shadow_strength,
    ] {
        if !v.is_finite() {
            return bad("a lighting value");
        }
    }
    if c.colour_cast.iter().any(|v| !v.is_finite() || *v < 0.0) {
        return bad("colour_cast");
    }
    Ok(())
}

/// The sun direction (unit, towards the sun) in the base frame.
pub fn sun_direction(c: &Conditions) -> Vector3<f64> {
    let el = c.sun_elevation_deg.clamp(1.0, 90.0).to_radians();
    let az = c.sun_azimuth_deg.to_radians();
    (Vector3::new(el.sin(), 0.0, 0.0) + horizontal(az) * el.cos()).normalize()
}

/// Render one frame and its ground truth.
pub fn render(req: &RenderRequest<'_>) -> Result<Rendered, RenderError> {
    check_conditions(req.conditions)?;
    req.camera.validate()?;
    for &(i, _) in &req.pallets {
        if i >= req.scenario.pallets.len() {
            return Err(RenderError::NoPallet(i));
        }
    }
    let pose = req
        .robot
        .fk(req.commands, &serra_motion::robot::ToolOffset::default())
        .map_err(CameraModelError::from)?;
    let view = req.camera.view_for_joints(req.robot, &pose.joints);
    let scene = Scene::build(req.scenario, &req.pallets);
    let c = req.conditions;
    let mut canvas = Canvas::new(
        &view,
        sun_direction(c),
        c.shadow_strength.clamp(0.0, 1.0) as f32,
        Background::from_name(&c.background),
    );
    canvas.paint(&scene);
    let (w, h) = (canvas.w, canvas.h);
    let mut col = std::mem::take(&mut canvas.col);
    let labels = std::mem::take(&mut canvas.label);
    post::apply_light(&mut col, w, h, c);

    let laser = laser_truth(&scene, &view, req.laser_on);
    if let Some(l) = &laser {
        if let (true, Some(px)) = (l.visible, l.pixel) {
            let dist = view.depth(&l.hit.to_vector()).max(1.0);
            let mm_per_px = dist / view.model.intrinsics.fx;
            let sigma = (1.6 / mm_per_px).clamp(1.2, 6.0);
            post::laser_spot(&mut col, w, h, px, sigma, req.noise_seed ^ 0x1A5E);
        }
    }
    post::gaussian_blur(&mut col, w, h, c.blur_sigma_px);
    let image = post::to_image(&col, w, h, c.noise_sigma, req.noise_seed);

    let plants = plant_truth(&scene, &view, &labels);
    let truth = GroundTruth {
        format: FORMAT.to_string(),
        image: String::new(),
        width: w as u32,
        height: h as u32,
        seed: 0,
        index: 0,
        laser_on: req.laser_on,
        pair: None,
        camera: *req.camera,
        pose: PoseTruth {
            commands: req.commands,
            joints: JointsTruth {
                d1: pose.joints.d1,
                theta2_deg: pose.joints.theta2.to_degrees(),
                d3: pose.joints.d3,
            },
            camera_centre: view.centre(),
            link2_origin: serra_motion::kinematics::Position::from_vector(
                view.link2.translation.vector,
            ),
        },
        bench_x: req.scenario.bench_x,
        pallet: scene
            .pallets
            .first()
            .map(|p| p.id.clone())
            .unwrap_or_default(),
        layout: String::new(),
        plants,
        laser,
        conditions: c.clone(),
    };
    Ok(Rendered {
        image,
        truth,
        labels,
    })
}

fn laser_truth(scene: &Scene, view: &CameraView, on: bool) -> Option<LaserTruth> {
    if !on {
        return None;
    }
    let ray = view.laser_ray();
    let (_, hit, surface, owner) = scene.first_hit(&ray)?;
    let pixel = view.project_vec(&hit);
    // Seen by the camera only if nothing stands between them.
    let seen = pixel.is_some_and(|px| view.model.in_image(px)) && {
        let to = hit - view.camera.translation.vector;
        let dist = to.norm();
        let r = crate::camera_model::Ray {
            origin: view.camera.translation.vector,
            dir: to / dist,
        };
        scene
            .first_hit(&r)
            .is_some_and(|(t, _, _, _)| t >= dist - 0.5)
    };
    Some(LaserTruth {
        on,
        pixel: pixel.filter(|px| view.model.in_image(*px)),
        hit: serra_motion::kinematics::Position::from_vector(hit),
        surface,
        plant: owner.map(|i| scene.pots[i].id.clone()),
        visible: seen,
    })
}

fn plant_truth(scene: &Scene, view: &CameraView, labels: &[u32]) -> Vec<PlantTruth> {
    let model = &view.model;
    let (w, h) = (
        model.intrinsics.width as usize,
        model.intrinsics.height as usize,
    );
    let mut out = Vec::with_capacity(scene.pots.len());
    for (i, pot) in scene.pots.iter().enumerate() {
        let centre = view.project_vec(&pot.rim_centre).unwrap_or([f64::NAN; 2]);
        let mut rsum = 0.0;
        let mut n_in = 0usize;
        let mut n_occ = 0usize;
        let n_rim = 72;
        for k in 0..n_rim {
            let a = std::f64::consts::TAU * k as f64 / n_rim as f64;
            // Mid-lip: the middle of the rim's top.
            let p = pot.rim_centre + horizontal(a) * pot.rim_r;
            let pm = pot.rim_centre + horizontal(a) * (pot.rim_r - pot.lip * 0.5);
            if let Some(px) = view.project_vec(&p) {
                rsum += ((px[0] - centre[0]).powi(2) + (px[1] - centre[1]).powi(2)).sqrt();
            }
            if let Some(px) = view.project_vec(&pm) {
                if model.in_image(px) {
                    n_in += 1;
                    let l = labels[(px[1] as usize).min(h - 1) * w + (px[0] as usize).min(w - 1)];
                    if Label::of(l).covers_rim() {
                        n_occ += 1;
                    }
                }
            }
        }
        let pot_radius_px = rsum / n_rim as f64;
        let rim_cover_pct = rim_cover(labels, (w, h), centre, pot_radius_px);
        let plant = pot.plant.as_ref();
        let (outline, c_centre, c_radius) = match plant {
            Some(_) => canopy_outline(scene, view, i),
            None => (Vec::new(), centre, 0.0),
        };
        out.push(PlantTruth {
            id: pot.id.clone(),
            empty: plant.is_none(),
            position: serra_motion::kinematics::Position::from_vector(pot.rim_centre),
            pot_centre_px: centre,
            pot_radius_mm: pot.rim_r,
            pot_radius_px,
            pot_height_mm: pot.height,
            pot_colour: pot.colour,
            in_view: model.in_image(centre),
            rim_in_view: n_in as f64 / n_rim as f64,
            rim_cover_pct,
            rim_occluded: if n_in > 0 {
                n_occ as f64 / n_in as f64
            } else {
                0.0
            },
            canopy_radius_mm: plant.map_or(0.0, |p| p.canopy_radius_mm),
            canopy_height_mm: plant.map_or(0.0, |p| p.canopy_height_mm),
            canopy_radius_px: c_radius,
            canopy_centre_px: c_centre,
            canopy_outline_px: outline,
            leaves: plant.map_or(0, |p| p.leaves),
            flowers: plant.map_or(0, |p| p.flowers),
            flower_colour: plant.map(|p| p.flower_colour),
        });
    }
    out
}

/// Sectors of [`PlantTruth::rim_cover_pct`].
const RIM_COVER_SECTORS: usize = 72;

/// [`PlantTruth::rim_cover_pct`]: per 5 deg sector about the projected pot
/// centre `c`, the covered share of 3 azimuths x 5 radii (0.9-1.3 `r`) of
/// the label image; `None` where a sample is off the image, and no sectors
/// at all when every one is.
fn rim_cover(labels: &[u32], (w, h): (usize, usize), c: [f64; 2], r: f64) -> Vec<Option<u8>> {
    if !(c[0].is_finite() && c[1].is_finite() && r > 0.0) {
        return Vec::new();
    }
    let step = 360.0 / RIM_COVER_SECTORS as f64;
    let cover: Vec<Option<u8>> = (0..RIM_COVER_SECTORS)
        .map(|k| {
            let (mut n, mut covered) = (0u32, 0u32);
            for a in [0.2, 0.5, 0.8] {
                let (s, co) = ((k as f64 + a) * step).to_radians().sin_cos();
                for f in [0.9, 1.0, 1.1, 1.2, 1.3] {
                    let (u, v) = (c[0] + f * r * co, c[1] + f * r * s);
                    if !(u >= 0.0 && v >= 0.0 && u < w as f64 && v < h as f64) {
                        return None;
                    }
                    n += 1;
                    let l = labels[v as usize * w + u as usize];
                    if Label::of(l).covers_rim() {
                        covered += 1;
                    }
                }
            }
            Some((100.0 * f64::from(covered) / f64::from(n)).round() as u8)
        })
        .collect();
    // A rim wholly off the image: nothing to record.
    if cover.iter().all(Option::is_none) {
        return Vec::new();
    }
    cover
}

/// The canopy outline in the image: for 72 directions about the projected
/// stem point, the farthest projected leaf point (a star-shaped polygon).
fn canopy_outline(
    scene: &Scene,
    view: &CameraView,
    owner: usize,
) -> (Vec<[f64; 2]>, [f64; 2], f64) {
    const N: usize = 72;
    let pot = &scene.pots[owner];
    let hc = pot.plant.as_ref().map_or(0.0, |p| p.canopy_height_mm);
    let Some(c) = view.project_vec(&(pot.rim_centre + scene::up() * (0.6 * hc))) else {
        return (Vec::new(), [f64::NAN; 2], 0.0);
    };
    let mut best = [0.0f64; N];
    for leaf in scene.leaves.iter().filter(|l| l.owner == owner) {
        for p in leaf.outline(64) {
            if let Some(px) = view.project_vec(&p) {
                let (dx, dy) = (px[0] - c[0], px[1] - c[1]);
                let a = dy.atan2(dx).rem_euclid(std::f64::consts::TAU);
                let b = ((a / std::f64::consts::TAU * N as f64) as usize).min(N - 1);
                best[b] = best[b].max(dx.hypot(dy));
            }
        }
    }
    // Fill empty directions from their neighbours.
    for _ in 0..N {
        for b in 0..N {
            if best[b] == 0.0 {
                best[b] = best[(b + N - 1) % N].max(best[(b + 1) % N]);
            }
        }
    }
    let pts: Vec<[f64; 2]> = (0..N)
        .map(|b| {
            let a = (b as f64 + 0.5) / N as f64 * std::f64::consts::TAU;
            [c[0] + best[b] * a.cos(), c[1] + best[b] * a.sin()]
        })
        .collect();
    // Area centroid of the polygon.
    let (mut area, mut sx, mut sy) = (0.0, 0.0, 0.0);
    for k in 0..N {
        let p = pts[k];
        let q = pts[(k + 1) % N];
        let cr = p[0] * q[1] - q[0] * p[1];
        area += cr;
        sx += (p[0] + q[0]) * cr;
        sy += (p[1] + q[1]) * cr;
    }
    let centroid = if area.abs() > 1e-9 {
        [sx / (3.0 * area), sy / (3.0 * area)]
    } else {
        c
    };
    let mean_r = best.iter().sum::<f64>() / N as f64;
    (pts, centroid, mean_r)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ground_truth::SurfaceKind;
    use rand::SeedableRng;

    struct Fixture {
        scenario: Scenario,
        robot: RobotModel,
        camera: CameraModel,
        conditions: Conditions,
    }

    fn fixture(layout: &str, seed: u64) -> Fixture {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        Fixture {
            scenario: pallets::generate_pallet(&mut rng, "T", layout),
            robot: RobotModel::nominal(),
            camera: CameraModel::nominal().scaled_to(400, 300),
            conditions: Conditions {
                blur_sigma_px: 0.0,
                noise_sigma: 0.0,
                ..nominal_conditions()
            },
        }
    }

    fn request<'a>(f: &'a Fixture, y: f64, z: f64, laser: bool) -> RenderRequest<'a> {
        RenderRequest {
            scenario: &f.scenario,
            pallets: vec![(0, 0.0)],
            robot: &f.robot,
            camera: &f.camera,
            commands: f.camera.survey_commands(&f.robot, y, z).unwrap(),
            laser_on: laser,
            conditions: &f.conditions,
            noise_seed: 5,
        }
    }

    #[test]
    fn rendering_is_deterministic_and_noise_follows_its_seed() {
        let mut f = fixture("grid", 1);
        f.conditions.noise_sigma = 4.0;
        let a = render(&request(&f, 0.0, 1000.0, true)).unwrap();
        let b = render(&request(&f, 0.0, 1000.0, true)).unwrap();
        assert_eq!(a.image.as_raw(), b.image.as_raw());
        assert_eq!(a.truth, b.truth);
        let mut r = request(&f, 0.0, 1000.0, true);
        r.noise_seed = 6;
        let c = render(&r).unwrap();
        assert_ne!(a.image.as_raw(), c.image.as_raw());
    }

    #[test]
    fn pots_are_drawn_where_the_ground_truth_says() {
        for (layout, seed) in [("grid", 2), ("sparse", 3), ("mixed", 4)] {
            let mut f = fixture(layout, seed);
            // Make a few pots empty so that their soil shows at the centre.
            for (k, pot) in f.scenario.pallets[0].pots.iter_mut().enumerate() {
                if k % 3 == 0 {
                    pot.plant = None;
                }
            }
            let out = render(&request(&f, 30.0, 950.0, false)).unwrap();
            let w = out.truth.width as usize;
            let label_at = |px: [f64; 2]| out.labels[px[1] as usize * w + px[0] as usize];
            let mut checked = 0;
            for (i, p) in out.truth.plants.iter().enumerate() {
                if !p.in_view {
                    continue;
                }
                // The rim: where it is in view and not under leaves, it is this pot's rim.
                let view = f
                    .camera
                    .view_for_commands(&f.robot, out.truth.pose.commands)
                    .unwrap();
                let (mut rim, mut seen) = (0, 0);
                for k in 0..72 {
                    let a = std::f64::consts::TAU * k as f64 / 72.0;
                    let q = p.position.to_vector() + horizontal(a) * (p.pot_radius_mm - 1.5);
                    let Some(px) = view.project_vec(&q) else {
                        continue;
                    };
                    if !f.camera.in_image(px) {
                        continue;
                    }
                    let l = label_at(px);
                    if !Label::of(l).covers_rim() {
                        seen += 1;
                        if Label::of(l) == Label::Rim && Label::owner(l) == Some(i) {
                            rim += 1;
                        }
                    }
                }
                if seen > 10 {
                    assert!(
                        rim as f64 >= 0.9 * seen as f64,
                        "{layout} {}: {rim}/{seen}",
                        p.id
                    );
                    checked += 1;
                }
                if p.empty {
                    // The centre of an empty pot shows its soil: dark brown.
                    let l = label_at(p.pot_centre_px);
                    if Label::of(l) == Label::Tag {
                        continue;
                    }
                    assert_eq!(Label::of(l), Label::Soil, "{}", p.id);
                    assert_eq!(Label::owner(l), Some(i));
                    let c = out
                        .image
                        .get_pixel(p.pot_centre_px[0] as u32, p.pot_centre_px[1] as u32)
                        .0;
                    assert!(c[0] > c[2] && c[0] < 140, "soil colour {c:?}");
                }
            }
            assert!(checked >= 3, "{layout}: only {checked} rims checked");
        }
    }

    #[test]
    fn canopy_outline_holds_the_plants_leaves() {
        let f = fixture("dense", 5);
        let out = render(&request(&f, 0.0, 1000.0, false)).unwrap();
        let w = out.truth.width as usize;
        for (i, p) in out.truth.plants.iter().enumerate() {
            if p.empty || !p.in_view {
                continue;
            }
            let (mut inside, mut total) = (0, 0);
            for (k, &l) in out.labels.iter().enumerate() {
                if Label::of(l) == Label::Leaf && Label::owner(l) == Some(i) {
                    total += 1;
                    let px = [(k % w) as f64 + 0.5, (k / w) as f64 + 0.5];
                    if raster::inside(&p.canopy_outline_px, px) {
                        inside += 1;
                    }
                }
            }
            assert!(total > 0, "{} has no visible leaves", p.id);
            assert!(
                inside as f64 >= 0.97 * total as f64,
                "{}: {inside}/{total}",
                p.id
            );
            assert!(p.canopy_radius_px > p.pot_radius_px * 0.8, "{p:?}");
        }
    }

    #[test]
    fn laser_spot_is_red_where_the_ground_truth_puts_it() {
        let f = fixture("sparse", 7);
        let mut found = 0;
        for (y, z) in [
            (0.0, 1000.0),
            (60.0, 900.0),
            (-80.0, 1150.0),
            (100.0, 1200.0),
        ] {
            let on = render(&request(&f, y, z, true)).unwrap();
            let off = render(&request(&f, y, z, false)).unwrap();
            let l = on.truth.laser.clone().unwrap();
            assert!(off.truth.laser.is_none());
            // The hit lies on the beam.
            let view = f
                .camera
                .view_for_commands(&f.robot, on.truth.pose.commands)
                .unwrap();
            let beam = view.laser_ray();
            let v = l.hit.to_vector() - beam.origin;
            assert!((v - beam.dir * v.dot(&beam.dir)).norm() < 1e-6);
            if l.surface == SurfaceKind::Bench {
                assert!(
                    (l.hit.x - f.scenario.bench_x).abs() < 1e-6
                        || (l.hit.x - (f.scenario.bench_x - 25.0)).abs() < 1e-6
                );
            }
            if !l.visible {
                continue;
            }
            let px = l.pixel.unwrap();
            let a = on.image.get_pixel(px[0] as u32, px[1] as u32).0;
            let b = off.image.get_pixel(px[0] as u32, px[1] as u32).0;
            assert!(
                a[0] >= 230 && a[0] as i32 - b[0] as i32 > 60,
                "on {a:?} off {b:?}"
            );
            found += 1;
        }
        assert!(found >= 2);
    }

    #[test]
    fn bad_conditions_and_pallets_are_refused() {
        let mut f = fixture("grid", 1);
        f.conditions.light = f64::NAN;
        assert!(render(&request(&f, 0.0, 1000.0, false)).is_err());
        let f = fixture("grid", 1);
        let mut r = request(&f, 0.0, 1000.0, false);
        r.pallets = vec![(3, 0.0)];
        assert!(matches!(render(&r), Err(RenderError::NoPallet(3))));
    }
}
