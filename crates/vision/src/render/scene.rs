//! The 3D scene of one frame: pots (rim, soil, walls), leaves and flowers
//! of the plants of the pallets in view, built deterministically from the
//! scenario (each plant's `seed` sets its leaves and flowers), and the
//! first surface a ray meets (for the laser spot and for visibility).

use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serra_motion::scenario::{FlowerColour, LeafLook, Plant, PotColour, Scenario};

use super::noise::str_seed;
use crate::camera_model::Ray;
use crate::ground_truth::SurfaceKind;

type V3 = Vector3<f64>;

/// The base-frame up axis.
pub fn up() -> V3 {
    V3::new(1.0, 0.0, 0.0)
}

/// Horizontal unit vector at azimuth `az` (rad; 0 = +z, pi/2 = +y).
pub fn horizontal(az: f64) -> V3 {
    V3::new(0.0, az.sin(), az.cos())
}

/// A pallet's footprint on the bench.
#[derive(Debug, Clone)]
pub struct PalletArea {
    /// Pallet id.
    pub id: String,
    /// Centre along the belt (y, mm).
    pub y: f64,
    /// Centre across the belt (z, mm).
    pub z: f64,
    /// Half extent along y.
    pub half_y: f64,
    /// Half extent along z.
    pub half_z: f64,
}

/// A pot and what the renderer needs to draw it.
#[derive(Debug, Clone)]
pub struct PotGeom {
    /// Plant id.
    pub id: String,
    /// The pallet's id.
    pub pallet: String,
    /// Pot centre at rim height (base frame).
    pub rim_centre: V3,
    /// Outer rim radius (mm).
    pub rim_r: f64,
    /// Width of the rim's top lip (mm).
    pub lip: f64,
    /// Radius at the pot's foot (mm).
    pub foot_r: f64,
    /// Height of the pot's foot (the pallet surface).
    pub foot_x: f64,
    /// Height of the soil surface.
    pub soil_x: f64,
    /// Soil radius at its surface.
    pub soil_r: f64,
    /// The pot colour (kind).
    pub colour: PotColour,
    /// The pot's own tone (linear RGB 0..1).
    pub tone: [f32; 3],
    /// Texture seed.
    pub seed: u32,
    /// The plant, if any.
    pub plant: Option<Plant>,
    /// Pot height (mm).
    pub height: f64,
    /// Moss or algae on the soil (0 none .. 1 much).
    pub moss: f32,
    /// Whether fertiliser prills lie on the soil.
    pub prills: bool,
}

impl PotGeom {
    /// Inner radius of the rim (the opening).
    pub fn inner_r(&self) -> f64 {
        self.rim_r - self.lip
    }
}

/// A cordate leaf: a planar blade with a polar outline about its centre.
#[derive(Debug, Clone)]
pub struct Leaf {
    /// Index of the pot it belongs to.
    pub owner: usize,
    /// Blade centre.
    pub centre: V3,
    /// In-plane axis from the sinus towards the tip.
    pub e1: V3,
    /// In-plane lateral axis.
    pub e2: V3,
    /// Normal (upwards).
    pub n: V3,
    /// Half length along e1 (mm).
    pub half_len: f64,
    /// Half width along e2 (mm).
    pub half_wid: f64,
    /// Depth of the basal sinus (0..1).
    pub notch: f64,
    /// Pointedness of the tip.
    pub tip: f64,
    /// Amplitude of the marginal teeth.
    pub teeth: f64,
    /// Phase of the teeth.
    pub teeth_phase: f64,
    /// Leaf green (0..1).
    pub green: [f32; 3],
    /// Silver of the marbling.
    pub silver: [f32; 3],
    /// Strength of the marbling (0 plain .. 1 strongly marbled).
    pub marbling: f32,
    /// Texture seed.
    pub seed: u32,
    /// Ambient occlusion factor (lower leaves darker).
    pub ao: f32,
}

/// The outline of a cordate leaf in normalised polar coordinates: the
/// radius (in units of the half axes) at angle `theta` from the tip.
pub fn leaf_shape(theta: f64, notch: f64, tip: f64, teeth: f64, phase: f64) -> f64 {
    let back = theta.abs() - std::f64::consts::PI;
    (1.0 - notch * (-(back / 0.33).powi(2)).exp())
        * (1.0 + tip * (-(theta / 0.32).powi(2)).exp())
        * (1.0 + teeth * (9.0 * theta + phase).sin())
}

impl Leaf {
    /// Local coordinates (u along e1 / half_len, v along e2 / half_wid) of a point in the blade's plane.
    pub fn local(&self, p: &V3) -> (f64, f64) {
        let d = p - self.centre;
        (
            d.dot(&self.e1) / self.half_len,
            d.dot(&self.e2) / self.half_wid,
        )
    }

    /// The outline radius at angle theta (normalised units).
    pub fn shape(&self, theta: f64) -> f64 {
        leaf_shape(theta, self.notch, self.tip, self.teeth, self.teeth_phase)
    }

    /// Whether normalised local coordinates lie on the blade.
    pub fn contains_local(&self, u: f64, v: f64) -> bool {
        let rho = u.hypot(v);
        rho <= self.shape(v.atan2(u))
    }

    /// The outline in 3D (`n` points).
    pub fn outline(&self, n: usize) -> Vec<V3> {
        (0..n)
            .map(|k| {
                let th =
                    -std::f64::consts::PI + std::f64::consts::TAU * (k as f64 + 0.5) / n as f64;
                let r = self.shape(th);
                self.centre
                    + self.e1 * (r * th.cos() * self.half_len)
                    + self.e2 * (r * th.sin() * self.half_wid)
            })
            .collect()
    }
}

/// A flower petal: a planar ellipse.
#[derive(Debug, Clone)]
pub struct Petal {
    /// Index of the pot it belongs to.
    pub owner: usize,
    /// Centre.
    pub centre: V3,
    /// Axis from base to tip.
    pub e1: V3,
    /// Lateral axis.
    pub e2: V3,
    /// Normal.
    pub n: V3,
    /// Half length (mm).
    pub half_len: f64,
    /// Half width (mm).
    pub half_wid: f64,
    /// Petal colour.
    pub colour: [f32; 3],
    /// Colour of the eye at the base.
    pub eye: [f32; 3],
}

impl Petal {
    /// Normalised local coordinates of a point in the petal's plane.
    pub fn local(&self, p: &V3) -> (f64, f64) {
        let d = p - self.centre;
        (
            d.dot(&self.e1) / self.half_len,
            d.dot(&self.e2) / self.half_wid,
        )
    }

    /// The outline in 3D (`n` points).
    pub fn outline(&self, n: usize) -> Vec<V3> {
        (0..n)
            .map(|k| {
                let th = std::f64::consts::TAU * k as f64 / n as f64;
                // Slightly obovate: wider towards the tip.
                let w = 1.0 + 0.25 * th.cos();
                self.centre
                    + self.e1 * (th.cos() * self.half_len)
                    + self.e2 * (th.sin() * self.half_wid * w)
            })
            .collect()
    }
}

/// A flower stalk: a thin segment from the canopy up to a flower.
#[derive(Debug, Clone)]
pub struct Stalk {
    /// Index of the pot it belongs to.
    pub owner: usize,
    /// Lower end.
    pub a: V3,
    /// Upper end.
    pub b: V3,
    /// Width (mm).
    pub width: f64,
}

/// A white plastic plant label stuck in the soil: a thin upright plate.
#[derive(Debug, Clone)]
pub struct Tag {
    /// Index of the pot it belongs to.
    pub owner: usize,
    /// Bottom centre (in the soil).
    pub a: V3,
    /// Top centre.
    pub b: V3,
    /// Width (mm).
    pub width: f64,
    /// Horizontal direction across the plate.
    pub across: V3,
}

/// Everything in view.
#[derive(Debug, Clone)]
pub struct Scene {
    /// Height of the pallet surface.
    pub bench_x: f64,
    /// Height of the belt beside the pallets.
    pub belt_x: f64,
    /// Pallets on the bench.
    pub pallets: Vec<PalletArea>,
    /// The pots.
    pub pots: Vec<PotGeom>,
    /// The leaves.
    pub leaves: Vec<Leaf>,
    /// The petals.
    pub petals: Vec<Petal>,
    /// The stalks.
    pub stalks: Vec<Stalk>,
    /// Plant labels.
    pub tags: Vec<Tag>,
    /// Wall facets per pot (quads: 4 corners, outward normal).
    pub walls: Vec<Vec<([V3; 4], V3)>>,
}

fn tone_for(colour: PotColour, rng: &mut ChaCha8Rng) -> [f32; 3] {
    let j =
        |rng: &mut ChaCha8Rng, v: f32, s: f32| (v * (1.0 + rng.gen_range(-s..s))).clamp(0.0, 1.0);
    match colour {
        PotColour::Black => {
            let g = rng.gen_range(0.05..0.11);
            [g, g, j(rng, g * 1.05, 0.05)]
        }
        PotColour::Terracotta => [j(rng, 0.66, 0.08), j(rng, 0.33, 0.12), j(rng, 0.19, 0.15)],
        PotColour::Green => [j(rng, 0.12, 0.2), j(rng, 0.38, 0.12), j(rng, 0.17, 0.2)],
        PotColour::White => [j(rng, 0.84, 0.03), j(rng, 0.84, 0.03), j(rng, 0.82, 0.03)],
        PotColour::Grey => [j(rng, 0.45, 0.04), j(rng, 0.46, 0.04), j(rng, 0.48, 0.04)],
        PotColour::Blue => [j(rng, 0.10, 0.15), j(rng, 0.22, 0.1), j(rng, 0.52, 0.08)],
    }
}

fn flower_rgb(c: FlowerColour, rng: &mut ChaCha8Rng) -> ([f32; 3], [f32; 3]) {
    let mut j = |v: f32| (v * (1.0 + rng.gen_range(-0.07f32..0.07))).clamp(0.0, 1.0);
    match c {
        FlowerColour::Pink => ([j(0.95), j(0.55), j(0.72)], [j(0.70), j(0.12), j(0.38)]),
        FlowerColour::Magenta => ([j(0.80), j(0.10), j(0.52)], [j(0.45), j(0.04), j(0.30)]),
        FlowerColour::Red => ([j(0.82), j(0.07), j(0.14)], [j(0.50), j(0.03), j(0.10)]),
        FlowerColour::White => ([j(0.96), j(0.95), j(0.93)], [j(0.78), j(0.25), j(0.50)]),
    }
}

fn mix(a: [f32; 3], b: [f32; 3], t: f32) -> [f32; 3] {
    [
        a[0] + (b[0] - a[0]) * t,
        a[1] + (b[1] - a[1]) * t,
        a[2] + (b[2] - a[2]) * t,
    ]
}

/// Build a plant's leaves, petals and stalks.
fn grow(
    owner: usize,
    pot: &PotGeom,
    plant: &Plant,
    leaves: &mut Vec<Leaf>,
    petals: &mut Vec<Petal>,
    stalks: &mut Vec<Stalk>,
) {
    let mut rng = ChaCha8Rng::seed_from_u64(plant.seed);
    let rc = plant.canopy_radius_mm.max(10.0);
    let hc = plant.canopy_height_mm.max(10.0);
    let stem = pot.rim_centre;
    let n = plant.leaves.max(1) as usize;
    let az0 = rng.gen_range(0.0..std::f64::consts::TAU);
    // Plant-wide look: green, marbling.
    let plain = plant.leaf_look == LeafLook::Plain;
    let base_green = if plain {
        [
            rng.gen_range(0.16f32..0.26),
            rng.gen_range(0.34f32..0.48),
            rng.gen_range(0.06f32..0.12),
        ]
    } else {
        [
            rng.gen_range(0.07f32..0.16),
            rng.gen_range(0.22f32..0.34),
            rng.gen_range(0.08f32..0.16),
        ]
    };
    let marbling = if rng.gen_bool(if plain { 0.85 } else { 0.15 }) {
        rng.gen_range(0.0f32..0.2)
    } else {
        rng.gen_range(0.35f32..1.0)
    };
    let notch = if plain { 0.05..0.15 } else { 0.28..0.45 };
    // The canopy's centre may lean away from the pot centre.
    let lean =
        horizontal(rng.gen_range(0.0..std::f64::consts::TAU)) * rng.gen_range(0.0..0.08 * rc);
    let first = leaves.len();
    for k in 0..n {
        let az = az0 + k as f64 * 2.399_963 + rng.gen_range(-0.25..0.25);
        // Outer leaves reach the canopy edge; inner ones cover the crown.
        let reach = rc
            * if k % 3 == 2 {
                rng.gen_range(0.35..0.7)
            } else {
                rng.gen_range(0.7..1.0)
            };
        let half_len = rc * rng.gen_range(0.22..0.32);
        let half_wid = half_len * rng.gen_range(0.82..1.0);
        let dist = (reach - half_len).max(half_len * 0.4);
        let out = horizontal(az);
        let side = up().cross(&out);
        let radial = (dist / rc).clamp(0.0, 1.0);
        let h = hc * (1.0 - 0.55 * radial * radial) * rng.gen_range(0.82..1.0);
        let slope = rng.gen_range(-28f64..6.0).to_radians();
        let roll = rng.gen_range(-14f64..14.0).to_radians();
        let e1 = (out * slope.cos() + up() * slope.sin()).normalize();
        let side_r = (side * roll.cos() + e1.cross(&side) * roll.sin()).normalize();
        let e2 = (side_r - e1 * side_r.dot(&e1)).normalize();
        let mut nrm = e1.cross(&e2);
        if nrm.x < 0.0 {
            nrm = -nrm;
        }
        let jit = |rng: &mut ChaCha8Rng, v: f32| (v * rng.gen_range(0.85f32..1.15)).clamp(0.0, 1.0);
        leaves.push(Leaf {
            owner,
            centre: stem + lean * radial + out * dist + up() * h,
            e1,
            e2,
            n: nrm,
            half_len,
            half_wid,
            notch: rng.gen_range(notch.clone()),
            tip: rng.gen_range(0.0..0.18),
            teeth: rng.gen_range(0.0..0.035),
            teeth_phase: rng.gen_range(0.0..std::f64::consts::TAU),
            green: [
                jit(&mut rng, base_green[0]),
                jit(&mut rng, base_green[1]),
                jit(&mut rng, base_green[2]),
            ],
            silver: [
                rng.gen_range(0.42f32..0.55),
                rng.gen_range(0.50f32..0.62),
                rng.gen_range(0.44f32..0.55),
            ],
            marbling: (marbling * rng.gen_range(0.7f32..1.2)).clamp(0.0, 1.0),
            seed: rng.gen(),
            ao: 1.0,
        });
    }
    // Now and then an old leaf turns yellow.
    if rng.gen_bool(0.15) && leaves.len() > first {
        let k = first + rng.gen_range(0..leaves.len() - first);
        let t = rng.gen_range(0.5f32..0.9);
        let l = &mut leaves[k];
        l.green = mix(l.green, [0.50, 0.44, 0.12], t);
        l.marbling *= 0.3;
    }
    // Normalise: the farthest leaf point reaches rc, the highest hc.
    let mut max_r: f64 = 0.0;
    let mut max_h: f64 = f64::NEG_INFINITY;
    for leaf in &leaves[first..] {
        for p in leaf.outline(48) {
            let d = p - stem;
            max_r = max_r.max(d.y.hypot(d.z));
            max_h = max_h.max(d.x);
        }
    }
    let sr = if max_r > 1e-6 { rc / max_r } else { 1.0 };
    let dh = hc - max_h * 1.0;
    for leaf in &mut leaves[first..] {
        let d = leaf.centre - stem;
        leaf.centre = stem + V3::new(d.x + dh, d.y * sr, d.z * sr);
        leaf.half_len *= sr;
        leaf.half_wid *= sr;
        let rel = ((leaf.centre.x - stem.x) / hc).clamp(0.0, 1.0) as f32;
        leaf.ao = 0.55 + 0.45 * rel;
    }
    // Flowers: above the leaves, in the inner part of the canopy.
    let (petal_rgb, eye_rgb) = flower_rgb(plant.flower_colour, &mut rng);
    for _ in 0..plant.flowers {
        let r = rc * rng.gen_range(0.0f64..0.6).sqrt() * 0.75;
        let az = rng.gen_range(0.0..std::f64::consts::TAU);
        let centre = stem + horizontal(az) * r + up() * (hc + rng.gen_range(12.0..55.0));
        let plen = rng.gen_range(9.0..15.0);
        let rot = rng.gen_range(0.0..std::f64::consts::TAU);
        let nod = horizontal(rng.gen_range(0.0..std::f64::consts::TAU)) * rng.gen_range(0.0..0.4);
        for q in 0..5 {
            let a = rot + q as f64 * std::f64::consts::TAU / 5.0 + rng.gen_range(-0.2..0.2);
            let out = (horizontal(a) + nod).normalize();
            // Reflexed petals stand up steeply.
            let tilt = rng.gen_range(45f64..72.0).to_radians();
            let e1 = (out * tilt.cos() + up() * tilt.sin()).normalize();
            let e2 = up().cross(&out).normalize();
            let mut nrm = e1.cross(&e2);
            if nrm.dot(&out) < 0.0 && nrm.x < 0.0 {
                nrm = -nrm;
            }
            petals.push(Petal {
                owner,
                centre: centre + e1 * (plen * 0.9),
                e1,
                e2,
                n: nrm.normalize(),
                half_len: plen,
                half_wid: plen * rng.gen_range(0.38..0.5),
                colour: petal_rgb,
                eye: eye_rgb,
            });
        }
        let base = stem + horizontal(az) * (r * 0.5) + up() * (hc * 0.45);
        stalks.push(Stalk {
            owner,
            a: base,
            b: centre,
            width: 2.5,
        });
    }
    // Closed buds (not counted as flowers): small, dark, nodding.
    let buds = if plant.flowers > 0 {
        rng.gen_range(0..4)
    } else {
        rng.gen_range(0..2)
    };
    for _ in 0..buds {
        let r = rc * rng.gen_range(0.0f64..0.5);
        let az = rng.gen_range(0.0..std::f64::consts::TAU);
        let centre = stem + horizontal(az) * r + up() * (hc + rng.gen_range(-5.0..25.0));
        let out = horizontal(rng.gen_range(0.0..std::f64::consts::TAU));
        let tilt = rng.gen_range(20f64..60.0).to_radians();
        let e1 = (out * tilt.cos() + up() * tilt.sin()).normalize();
        let e2 = up().cross(&out).normalize();
        let len = rng.gen_range(5.0..8.0);
        petals.push(Petal {
            owner,
            centre,
            e1,
            e2,
            n: e1.cross(&e2).normalize(),
            half_len: len,
            half_wid: len * 0.42,
            colour: mix(petal_rgb, [0.25, 0.30, 0.12], 0.45),
            eye: mix(eye_rgb, [0.25, 0.30, 0.12], 0.5),
        });
        stalks.push(Stalk {
            owner,
            a: stem + horizontal(az) * (r * 0.5) + up() * (hc * 0.45),
            b: centre,
            width: 2.0,
        });
    }
}

impl Scene {
    /// The scene of the given pallets (index in the scenario, belt position
    /// y of the pallet centre).
    pub fn build(scenario: &Scenario, pallets: &[(usize, f64)]) -> Self {
        let mut pots = Vec::new();
        let mut areas = Vec::new();
        let mut leaves = Vec::new();
        let mut petals = Vec::new();
        let mut stalks = Vec::new();
        let mut tags = Vec::new();
        let mut walls = Vec::new();
        for &(index, y) in pallets {
            let Some(pal) = scenario.pallets.get(index) else {
                continue;
            };
            areas.push(PalletArea {
                id: pal.id.clone(),
                y,
                z: pal.centre_z,
                half_y: pal.length_y_mm / 2.0,
                half_z: pal.width_z_mm / 2.0,
            });
            for placed in scenario.placed_at(index, y) {
                let pot = placed.pot;
                let mut rng = ChaCha8Rng::seed_from_u64(str_seed(&pot.id));
                let rim_r = pot.rim_radius_mm;
                let lip = (rim_r * 0.07).clamp(2.5, 7.0);
                let depth = rng.gen_range(8.0..24.0f64).min(pot.height_mm * 0.5);
                let tone = tone_for(pot.colour, &mut rng);
                let g = PotGeom {
                    id: pot.id.clone(),
                    pallet: pal.id.clone(),
                    rim_centre: placed.rim_centre.to_vector(),
                    rim_r,
                    lip,
                    foot_r: rim_r * rng.gen_range(0.68..0.8),
                    foot_x: scenario.bench_x,
                    soil_x: placed.rim_centre.x - depth,
                    soil_r: (rim_r - lip) - depth * 0.12,
                    colour: pot.colour,
                    tone,
                    seed: rng.gen(),
                    plant: pot.plant.clone(),
                    height: pot.height_mm,
                    moss: if rng.gen_bool(0.2) {
                        rng.gen_range(0.2..1.0)
                    } else {
                        0.0
                    },
                    prills: rng.gen_bool(0.15),
                };
                if rng.gen_bool(0.3) {
                    let az = rng.gen_range(0.0..std::f64::consts::TAU);
                    let out = horizontal(az);
                    let foot = g.rim_centre + out * (g.inner_r() * 0.6);
                    let foot = V3::new(g.soil_x, foot.y, foot.z);
                    let lean = rng.gen_range(0.05..0.35);
                    let len = rng.gen_range(60.0..110.0);
                    tags.push(Tag {
                        owner: pots.len(),
                        a: foot,
                        b: foot + (up() + out * lean).normalize() * len,
                        width: rng.gen_range(14.0..20.0),
                        across: up().cross(&out).normalize(),
                    });
                }
                let owner = pots.len();
                walls.push(wall_facets(&g, 64));
                if let Some(plant) = &pot.plant {
                    grow(owner, &g, plant, &mut leaves, &mut petals, &mut stalks);
                }
                pots.push(g);
            }
        }
        Scene {
            bench_x: scenario.bench_x,
            belt_x: scenario.bench_x - 25.0,
            pallets: areas,
            pots,
            leaves,
            petals,
            stalks,
            tags,
            walls,
        }
    }

    /// Whether (y, z) lies on a pallet.
    pub fn on_pallet(&self, y: f64, z: f64) -> Option<&PalletArea> {
        self.pallets
            .iter()
            .find(|a| (y - a.y).abs() <= a.half_y && (z - a.z).abs() <= a.half_z)
    }

    /// The first surface along a ray: distance, point, kind, pot index.
    pub fn first_hit(&self, ray: &Ray) -> Option<(f64, V3, SurfaceKind, Option<usize>)> {
        let mut best: Option<(f64, V3, SurfaceKind, Option<usize>)> = None;
        let mut consider = |t: f64, kind: SurfaceKind, owner: Option<usize>| {
            if t > 1e-6 && best.as_ref().is_none_or(|b| t < b.0) {
                best = Some((t, ray.at(t), kind, owner));
            }
        };
        let plane_t = |o: &V3, n: &V3| -> Option<f64> {
            let den = n.dot(&ray.dir);
            if den.abs() < 1e-12 {
                return None;
            }
            Some((o - ray.origin).dot(n) / den)
        };
        for leaf in &self.leaves {
            if let Some(t) = plane_t(&leaf.centre, &leaf.n) {
                let (u, v) = leaf.local(&ray.at(t));
                if leaf.contains_local(u, v) {
                    consider(t, SurfaceKind::Canopy, Some(leaf.owner));
                }
            }
        }
        for petal in &self.petals {
            if let Some(t) = plane_t(&petal.centre, &petal.n) {
                let (u, v) = petal.local(&ray.at(t));
                let w = 1.0 + 0.25 * u;
                if u * u + (v / w) * (v / w) <= 1.0 {
                    consider(t, SurfaceKind::Flower, Some(petal.owner));
                }
            }
        }
        for (i, pot) in self.pots.iter().enumerate() {
            if let Some((t, p)) = ray.hit_plane_x(pot.rim_centre.x) {
                let d = p - pot.rim_centre;
                let r = d.y.hypot(d.z);
                if r <= pot.rim_r && r >= pot.inner_r() {
                    consider(t, SurfaceKind::Rim, Some(i));
                } else if r < pot.inner_r() {
                    if let Some((ts, ps)) = ray.hit_plane_x(pot.soil_x) {
                        let ds = ps - pot.rim_centre;
                        if ds.y.hypot(ds.z) <= pot.soil_r + 0.5 {
                            consider(ts, SurfaceKind::Soil, Some(i));
                        }
                    }
                }
            }
            for (quad, n) in &self.walls[i] {
                if let Some(t) = plane_t(&quad[0], n) {
                    let p = ray.at(t);
                    if in_quad(quad, n, &p) {
                        let kind = if ray.dir.dot(n) < 0.0 {
                            SurfaceKind::PotWall
                        } else {
                            SurfaceKind::Soil
                        };
                        consider(t, kind, Some(i));
                    }
                }
            }
        }
        if let Some((t, p)) = ray.hit_plane_x(self.bench_x) {
            if self.on_pallet(p.y, p.z).is_some() {
                consider(t, SurfaceKind::Bench, None);
            } else if let Some((t2, _)) = ray.hit_plane_x(self.belt_x) {
                consider(t2, SurfaceKind::Bench, None);
            } else {
                consider(t, SurfaceKind::Bench, None);
            }
        }
        best
    }
}

fn in_quad(q: &[V3; 4], n: &V3, p: &V3) -> bool {
    let mut sign = 0.0;
    for i in 0..4 {
        let a = q[i];
        let b = q[(i + 1) % 4];
        let s = (b - a).cross(&(p - a)).dot(n);
        if sign == 0.0 {
            sign = s.signum();
        } else if s * sign < 0.0 {
            return false;
        }
    }
    true
}

/// The outer wall of a pot as `n` planar facets (from the foot to the rim,
/// with a vertical lip band under the rim).
fn wall_facets(p: &PotGeom, n: usize) -> Vec<([V3; 4], V3)> {
    let c = p.rim_centre;
    let band = (p.rim_r * 0.15).clamp(6.0, 14.0).min(p.height * 0.3);
    let mut out = Vec::with_capacity(2 * n);
    for k in 0..n {
        let a0 = std::f64::consts::TAU * k as f64 / n as f64;
        let a1 = std::f64::consts::TAU * (k + 1) as f64 / n as f64;
        let (h0, h1) = (horizontal(a0), horizontal(a1));
        let top = c.x;
        let band_bot = top - band;
        let under_r = p.rim_r - 3.0;
        let at = |h: V3, r: f64, x: f64| V3::new(x, c.y + h.y * r, c.z + h.z * r);
        // Lip band (vertical).
        let q1 = [
            at(h0, p.rim_r, top),
            at(h1, p.rim_r, top),
            at(h1, p.rim_r, band_bot),
            at(h0, p.rim_r, band_bot),
        ];
        // Tapered body.
        let q2 = [
            at(h0, under_r, band_bot),
            at(h1, under_r, band_bot),
            at(h1, p.foot_r, p.foot_x),
            at(h0, p.foot_r, p.foot_x),
        ];
        for q in [q1, q2] {
            let mut nrm = (q[1] - q[0]).cross(&(q[3] - q[0])).normalize();
            let mid = (q[0] + q[2]) * 0.5 - c;
            if nrm.dot(&V3::new(0.0, mid.y, mid.z)) < 0.0 {
                nrm = -nrm;
            }
            out.push((q, nrm));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn canopy_reaches_its_radius_and_height() {
        let s = Scenario::builtin();
        let scene = Scene::build(&s, &[(0, 0.0)]);
        assert_eq!(scene.pots.len(), 15);
        for (i, pot) in scene.pots.iter().enumerate() {
            let Some(plant) = &pot.plant else { continue };
            let mut max_r: f64 = 0.0;
            let mut max_h: f64 = f64::NEG_INFINITY;
            for leaf in scene.leaves.iter().filter(|l| l.owner == i) {
                for p in leaf.outline(48) {
                    let d = p - pot.rim_centre;
                    max_r = max_r.max(d.y.hypot(d.z));
                    max_h = max_h.max(d.x);
                }
            }
            assert!(
                (max_r - plant.canopy_radius_mm).abs() < 0.5,
                "{max_r} {plant:?}"
            );
            assert!((max_h - plant.canopy_height_mm).abs() < 0.5, "{max_h}");
        }
    }

    #[test]
    fn a_vertical_ray_through_an_empty_pot_hits_soil_and_through_its_rim_hits_the_rim() {
        let mut s = Scenario::builtin();
        for pot in &mut s.pallets[0].pots {
            pot.plant = None;
        }
        let scene = Scene::build(&s, &[(0, 0.0)]);
        let pot = &scene.pots[0];
        let down = V3::new(-1.0, 0.0, 0.0);
        let ray = Ray {
            origin: pot.rim_centre + up() * 600.0,
            dir: down,
        };
        let (_, p, kind, owner) = scene.first_hit(&ray).unwrap();
        assert_eq!((kind, owner), (SurfaceKind::Soil, Some(0)));
        assert!((p.x - pot.soil_x).abs() < 1e-9);
        let edge = pot.rim_centre + horizontal(0.3) * (pot.rim_r - pot.lip * 0.5);
        let ray = Ray {
            origin: edge + up() * 600.0,
            dir: down,
        };
        let (_, _, kind, _) = scene.first_hit(&ray).unwrap();
        assert_eq!(kind, SurfaceKind::Rim);
        // Far from any pot: the bench or the belt.
        let ray = Ray {
            origin: V3::new(0.0, 0.0, 3000.0),
            dir: down,
        };
        let (_, p, kind, _) = scene.first_hit(&ray).unwrap();
        assert_eq!(kind, SurfaceKind::Bench);
        assert!((p.x - scene.belt_x).abs() < 1e-9);
    }
}
