//! Painting the scene into a float RGB canvas, front to back: every pixel
//! is shaded once, by the highest surface over it (flowers, stalks, leaves
//! and pots sorted by height; the bench last), with a label buffer saying
//! what was drawn where (used by the ground truth and the tests).

use nalgebra::Vector3;

use super::noise::{fbm, hash2, value_noise};
use super::raster::fill_rings;
use super::scene::{horizontal, up, Leaf, Petal, Scene, Stalk, Tag};
use crate::camera_model::CameraView;
use serra_motion::scenario::PotColour;

type V3 = Vector3<f64>;

/// What a pixel shows (high byte of a label; the low 24 bits hold the pot
/// index + 1, or 0).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Label {
    /// Nothing drawn yet.
    None = 0,
    /// The pallet surface.
    Pallet = 1,
    /// The belt, rails or floor beside the pallet.
    Belt = 2,
    /// A pot's outer wall.
    PotWall = 3,
    /// The top of a pot's rim.
    Rim = 4,
    /// The inner wall of a pot.
    InnerWall = 5,
    /// Soil.
    Soil = 6,
    /// A leaf.
    Leaf = 7,
    /// A petal.
    Flower = 8,
    /// A flower stalk.
    Stalk = 9,
    /// A plant label.
    Tag = 10,
}

impl Label {
    /// The label of a packed value.
    pub fn of(packed: u32) -> Label {
        match packed >> 24 {
            1 => Label::Pallet,
            2 => Label::Belt,
            3 => Label::PotWall,
            4 => Label::Rim,
            5 => Label::InnerWall,
            6 => Label::Soil,
            7 => Label::Leaf,
            8 => Label::Flower,
            9 => Label::Stalk,
            10 => Label::Tag,
            _ => Label::None,
        }
    }

    /// Whether this is something of a plant that stands over a rim and
    /// hides it (and that a nozzle lowered there would meet): leaves,
    /// petals, flower stalks and plant labels.
    pub fn covers_rim(self) -> bool {
        matches!(
            self,
            Label::Leaf | Label::Flower | Label::Stalk | Label::Tag
        )
    }

    /// The pot index of a packed value, if any.
    pub fn owner(packed: u32) -> Option<usize> {
        let o = packed & 0x00FF_FFFF;
        (o > 0).then(|| o as usize - 1)
    }

    fn pack(self, owner: Option<usize>) -> u32 {
        ((self as u32) << 24) | owner.map_or(0, |o| (o as u32 + 1) & 0x00FF_FFFF)
    }
}

/// Background of the pallet surface.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Background {
    /// Wooden slats with gaps.
    WoodPallet,
    /// A dark plastic tray with ribs.
    PlasticTray,
    /// An expanded-metal bench.
    BenchMesh,
    /// Black woven ground cover.
    Cloth,
}

impl Background {
    /// All kinds, with their names in the ground truth.
    pub const ALL: [(Background, &'static str); 4] = [
        (Background::WoodPallet, "wood_pallet"),
        (Background::PlasticTray, "plastic_tray"),
        (Background::BenchMesh, "bench_mesh"),
        (Background::Cloth, "cloth"),
    ];

    /// By name (unknown names give the plastic tray).
    pub fn from_name(name: &str) -> Background {
        Self::ALL
            .iter()
            .find(|(_, n)| *n == name)
            .map_or(Background::PlasticTray, |(b, _)| *b)
    }
}

/// Per-pixel ray directions, interpolated from a coarse grid of exactly
/// undistorted rays.
pub struct RayGrid {
    step: usize,
    gw: usize,
    dirs: Vec<V3>,
}

impl RayGrid {
    /// The grid for a view.
    pub fn new(view: &CameraView, step: usize) -> Self {
        let i = view.model.intrinsics;
        let (w, h) = (i.width as usize, i.height as usize);
        let gw = w / step + 2;
        let gh = h / step + 2;
        let mut dirs = Vec::with_capacity(gw * gh);
        for gy in 0..gh {
            for gx in 0..gw {
                let px = [(gx * step) as f64, (gy * step) as f64];
                let d = view.pixel_ray(px).map(|r| r.dir).unwrap_or_else(|| {
                    view.normalised_ray((px[0] - i.cx) / i.fx, (px[1] - i.cy) / i.fy)
                        .dir
                });
                dirs.push(d);
            }
        }
        RayGrid { step, gw, dirs }
    }

    /// The ray direction through the centre of pixel (x, y).
    #[inline]
    pub fn dir(&self, x: usize, y: usize) -> V3 {
        let fx = (x as f64 + 0.5) / self.step as f64;
        let fy = (y as f64 + 0.5) / self.step as f64;
        let (ix, iy) = (fx as usize, fy as usize);
        let (tx, ty) = (fx - ix as f64, fy - iy as f64);
        let k = iy * self.gw + ix;
        let a = self.dirs[k];
        let b = self.dirs[k + 1];
        let c = self.dirs[k + self.gw];
        let d = self.dirs[k + self.gw + 1];
        ((a * (1.0 - tx) + b * tx) * (1.0 - ty) + (c * (1.0 - tx) + d * tx) * ty).normalize()
    }
}

/// The float canvas and label buffer.
pub struct Canvas<'a> {
    /// Width (px).
    pub w: usize,
    /// Height (px).
    pub h: usize,
    /// Linear colour, 0..1 nominal.
    pub col: Vec<[f32; 3]>,
    /// Packed labels.
    pub label: Vec<u32>,
    /// Soft shadow on the bench, 0..1.
    pub shadow: Vec<f32>,
    rays: RayGrid,
    view: &'a CameraView,
    origin: V3,
    sun: V3,
    shadow_strength: f32,
    background: Background,
}

#[inline]
fn smooth(e0: f64, e1: f64, x: f64) -> f64 {
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

#[inline]
fn mix3(a: [f32; 3], b: [f32; 3], t: f32) -> [f32; 3] {
    [
        a[0] + (b[0] - a[0]) * t,
        a[1] + (b[1] - a[1]) * t,
        a[2] + (b[2] - a[2]) * t,
    ]
}

#[inline]
fn scale3(a: [f32; 3], s: f32) -> [f32; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}

#[inline]
fn add_spec(a: [f32; 3], s: f32) -> [f32; 3] {
    [a[0] + s, a[1] + s, a[2] + s]
}

impl<'a> Canvas<'a> {
    /// A blank canvas for a view, a sun direction (unit, towards the sun),
    /// the shadow strength and the pallet background.
    pub fn new(
        view: &'a CameraView,
        sun: V3,
        shadow_strength: f32,
        background: Background,
    ) -> Self {
        let i = view.model.intrinsics;
        let (w, h) = (i.width as usize, i.height as usize);
        Canvas {
            w,
            h,
            col: vec![[0.0; 3]; w * h],
            label: vec![0; w * h],
            shadow: vec![0.0; w * h],
            rays: RayGrid::new(view, 8),
            view,
            origin: view.camera.translation.vector,
            sun,
            shadow_strength,
            background,
        }
    }

    fn project_ring(&self, pts: &[V3]) -> Option<Vec<[f64; 2]>> {
        pts.iter().map(|p| self.view.project_vec(p)).collect()
    }

    /// Lambert + ambient, and a Blinn-Phong highlight.
    #[inline]
    fn light(&self, n: &V3, d: &V3, ambient: f32, ks: f32, shininess: i32) -> (f32, f32) {
        let ndl = n.dot(&self.sun).max(0.0) as f32;
        let f = ambient + (1.0 - ambient) * ndl;
        if ks <= 0.0 {
            return (f, 0.0);
        }
        let hv = (self.sun - d).normalize();
        let s = n.dot(&hv).max(0.0).powi(shininess) as f32;
        (f, ks * s)
    }

    /// Paint the whole scene.
    pub fn paint(&mut self, scene: &Scene) {
        self.cast_shadows(scene);
        #[derive(Clone, Copy)]
        enum Item {
            Petal(usize),
            Stalk(usize),
            Leaf(usize),
            Pot(usize),
            Tag(usize),
        }
        let mut items: Vec<(f64, Item)> = Vec::new();
        items.extend(
            scene
                .petals
                .iter()
                .enumerate()
                .map(|(i, p)| (p.centre.x, Item::Petal(i))),
        );
        items.extend(
            scene
                .stalks
                .iter()
                .enumerate()
                .map(|(i, s)| (s.a.x, Item::Stalk(i))),
        );
        items.extend(
            scene
                .leaves
                .iter()
                .enumerate()
                .map(|(i, l)| (l.centre.x, Item::Leaf(i))),
        );
        items.extend(
            scene
                .pots
                .iter()
                .enumerate()
                .map(|(i, p)| (p.rim_centre.x, Item::Pot(i))),
        );
        items.extend(
            scene
                .tags
                .iter()
                .enumerate()
                .map(|(i, t)| (t.b.x, Item::Tag(i))),
        );
        items.sort_by(|a, b| b.0.total_cmp(&a.0));
        for (_, item) in items {
            match item {
                Item::Petal(i) => self.petal(&scene.petals[i]),
                Item::Stalk(i) => self.stalk(&scene.stalks[i]),
                Item::Leaf(i) => self.leaf(&scene.leaves[i]),
                Item::Pot(i) => self.pot(scene, i),
                Item::Tag(i) => self.tag(&scene.tags[i]),
            }
        }
        self.bench(scene);
    }

    fn petal(&mut self, p: &Petal) {
        let Some(ring) = self.project_ring(&p.outline(18)) else {
            return;
        };
        let (w, h) = (self.w, self.h);
        let mut hits = Vec::new();
        fill_rings(&[&ring], w, h, |x, y| hits.push((x, y)));
        for (x, y) in hits {
            let k = y * w + x;
            if self.label[k] != 0 {
                continue;
            }
            let d = self.rays.dir(x, y);
            let den = p.n.dot(&d);
            let t = if den.abs() > 1e-9 {
                (p.centre - self.origin).dot(&p.n) / den
            } else {
                0.0
            };
            let (u, v) = p.local(&(self.origin + d * t));
            let c = mix3(p.eye, p.colour, smooth(-0.9, -0.35, u) as f32);
            let n = if den > 0.0 { -p.n } else { p.n };
            let (f, s) = self.light(&n, &d, 0.62, 0.05, 8);
            let tex = 0.94 + 0.08 * value_noise((u * 6.0) as f32, (v * 2.0) as f32, 11);
            let vein = 1.0 - 0.06 * ((v * 9.0).sin().abs() < 0.15) as u8 as f32;
            self.col[k] = add_spec(scale3(c, f * tex * vein), s);
            self.label[k] = Label::Flower.pack(Some(p.owner));
        }
    }

    fn stalk(&mut self, s: &Stalk) {
        let axis = s.b - s.a;
        let mut side = axis.cross(&up());
        if side.norm() < 1e-9 {
            side = V3::new(0.0, 1.0, 0.0);
        }
        let side = side.normalize() * (s.width * 0.5);
        let quad = [s.a - side, s.a + side, s.b + side, s.b - side];
        let Some(ring) = self.project_ring(&quad) else {
            return;
        };
        let (w, h) = (self.w, self.h);
        let owner = s.owner;
        let mut hits = Vec::new();
        fill_rings(&[&ring], w, h, |x, y| hits.push((x, y)));
        for (x, y) in hits {
            let k = y * w + x;
            if self.label[k] == 0 {
                self.col[k] = [0.36, 0.20, 0.17];
                self.label[k] = Label::Stalk.pack(Some(owner));
            }
        }
    }

    fn tag(&mut self, t: &Tag) {
        let side = t.across * (t.width * 0.5);
        let quad = [t.a - side, t.a + side, t.b + side, t.b - side];
        let Some(ring) = self.project_ring(&quad) else {
            return;
        };
        let (w, h) = (self.w, self.h);
        let n = (t.b - t.a).cross(&t.across).normalize();
        let n = if n.dot(&(self.origin - t.b)) < 0.0 {
            -n
        } else {
            n
        };
        let f = 0.55 + 0.45 * n.dot(&self.sun).max(0.0) as f32;
        let mut hits = Vec::new();
        fill_rings(&[&ring], w, h, |x, y| hits.push((x, y)));
        for (x, y) in hits {
            let k = y * w + x;
            if self.label[k] == 0 {
                self.col[k] = scale3([0.88, 0.89, 0.86], f);
                self.label[k] = Label::Tag.pack(Some(t.owner));
            }
        }
    }

    fn leaf(&mut self, leaf: &Leaf) {
        let Some(ring) = self.project_ring(&leaf.outline(44)) else {
            return;
        };
        let (w, h) = (self.w, self.h);
        let mut hits = Vec::new();
        fill_rings(&[&ring], w, h, |x, y| hits.push((x, y)));
        let seed = leaf.seed;
        // Per leaf: the plane offset, the side facing the camera, the diffuse term.
        let num = (leaf.centre - self.origin).dot(&leaf.n);
        let n = if num > 0.0 { -leaf.n } else { leaf.n };
        let diffuse = 0.40 + 0.60 * n.dot(&self.sun).max(0.0) as f32;
        for (x, y) in hits {
            let k = y * w + x;
            if self.label[k] != 0 {
                continue;
            }
            let d = self.rays.dir(x, y);
            let den = leaf.n.dot(&d);
            let t = if den.abs() > 1e-9 { num / den } else { 0.0 };
            let (u, v) = leaf.local(&(self.origin + d * t));
            let rho = u.hypot(v);
            let th = v.atan2(u);
            let q = rho / leaf.shape(th).max(1e-6);
            // Hastate silver zone inside the margin, broken up by noise.
            let qq = q + 0.10 * (2.0 * th).cos();
            let band = smooth(0.36, 0.48, qq) * (1.0 - smooth(0.70, 0.82, qq));
            let brk = smooth(
                0.30,
                0.70,
                value_noise((u * 2.6) as f32, (v * 2.6) as f32, seed) as f64,
            );
            let fleck = (hash2((u * 14.0) as i32, (v * 14.0) as i32, seed ^ 77) > 0.93) as u8
                as f64
                * smooth(0.55, 0.9, q);
            let silver =
                ((band * (0.35 + 0.65 * brk) + 0.5 * fleck) * leaf.marbling as f64).min(1.0);
            let mut c = mix3(leaf.green, leaf.silver, silver as f32);
            if q < 0.3 {
                c = scale3(c, 0.88);
            }
            // Veins radiate from the leaf's centre towards the margin.
            let vein = (7.0 * th).sin().abs() < 0.05 + 0.04 * (1.0 - q);
            if vein {
                c = mix3(c, scale3(leaf.green, 0.8), 0.6);
            }
            if q > 0.94 {
                c = scale3(c, 0.82);
            }
            let tex = 0.9 + 0.2 * value_noise((u * 9.0) as f32, (v * 9.0) as f32, seed ^ 5);
            let hv = (self.sun - d).normalize();
            let s = 0.22 * n.dot(&hv).max(0.0).powi(24) as f32;
            self.col[k] = add_spec(scale3(c, diffuse * tex * leaf.ao), s * leaf.ao);
            self.label[k] = Label::Leaf.pack(Some(leaf.owner));
        }
    }

    fn circle(&self, c: V3, r: f64, n: usize) -> Vec<V3> {
        (0..n)
            .map(|k| {
                let a = std::f64::consts::TAU * k as f64 / n as f64;
                c + horizontal(a) * r
            })
            .collect()
    }

    fn pot(&mut self, scene: &Scene, i: usize) {
        let pot = &scene.pots[i];
        let (w, h) = (self.w, self.h);
        let (ks, shin, texs) = match pot.colour {
            PotColour::Black => (0.30f32, 40, 0.04f32),
            PotColour::Green => (0.22, 30, 0.05),
            PotColour::Terracotta => (0.03, 6, 0.16),
            PotColour::White | PotColour::Blue => (0.25, 30, 0.04),
            PotColour::Grey => (0.18, 20, 0.06),
        };
        let Some(outer) = self.project_ring(&self.circle(pot.rim_centre, pot.rim_r, 72)) else {
            return;
        };
        let Some(inner) = self.project_ring(&self.circle(pot.rim_centre, pot.inner_r(), 72)) else {
            return;
        };
        // Rim top.
        let mut hits = Vec::new();
        fill_rings(&[&outer, &inner], w, h, |x, y| hits.push((x, y)));
        for (x, y) in hits.drain(..) {
            let k = y * w + x;
            if self.label[k] != 0 {
                continue;
            }
            let d = self.rays.dir(x, y);
            let (f, s) = self.light(&up(), &d, 0.45, ks, shin);
            let p = self.origin + d * ((pot.rim_centre.x - self.origin.x) / d.x);
            let tex =
                1.0 - texs + 2.0 * texs * fbm((p.y / 6.0) as f32, (p.z / 6.0) as f32, pot.seed, 2);
            self.col[k] = add_spec(scale3(pot.tone, 1.18 * f * tex), s);
            self.label[k] = Label::Rim.pack(Some(i));
        }
        // The opening: soil, or the inner wall where the soil is hidden.
        let shade_soil = if pot.plant.is_some() { 0.6f32 } else { 0.95 };
        fill_rings(&[&inner], w, h, |x, y| hits.push((x, y)));
        for (x, y) in hits.drain(..) {
            let k = y * w + x;
            if self.label[k] != 0 {
                continue;
            }
            let d = self.rays.dir(x, y);
            let p = self.origin + d * ((pot.soil_x - self.origin.x) / d.x);
            let r = (p.y - pot.rim_centre.y).hypot(p.z - pot.rim_centre.z);
            if r <= pot.soil_r {
                let (f, _) = self.light(&up(), &d, 0.5, 0.0, 1);
                let grain =
                    0.65 + 0.7 * fbm((p.y / 2.5) as f32, (p.z / 2.5) as f32, pot.seed ^ 3, 3);
                let mut c = scale3([0.26, 0.17, 0.11], grain);
                if pot.moss > 0.0 {
                    let m = fbm((p.y / 9.0) as f32, (p.z / 9.0) as f32, pot.seed ^ 9, 2);
                    if m > 1.0 - 0.5 * pot.moss {
                        c = scale3([0.16, 0.30, 0.09], grain);
                    }
                }
                if pot.prills
                    && hash2(
                        (p.y / 2.6).floor() as i32,
                        (p.z / 2.6).floor() as i32,
                        pot.seed ^ 21,
                    ) > 0.985
                {
                    c = [0.50, 0.62, 0.86];
                }
                let perlite = hash2(
                    (p.y / 1.7).floor() as i32,
                    (p.z / 1.7).floor() as i32,
                    pot.seed,
                );
                if perlite > 0.988 {
                    c = [0.80, 0.80, 0.76];
                }
                // Darker near the wall (the rim's shade).
                let edge = 1.0 - 0.35 * smooth(0.75, 1.0, r / pot.soil_r) as f32;
                self.col[k] = scale3(c, f * shade_soil * edge);
                self.label[k] = Label::Soil.pack(Some(i));
            } else {
                self.col[k] = scale3(pot.tone, 0.42 * shade_soil);
                self.label[k] = Label::InnerWall.pack(Some(i));
            }
        }
        // Outer wall facets facing the camera.
        for (quad, n) in &scene.walls[i] {
            if n.dot(&(self.origin - quad[0])) <= 0.0 {
                continue;
            }
            let Some(ring) = self.project_ring(quad) else {
                continue;
            };
            fill_rings(&[&ring], w, h, |x, y| hits.push((x, y)));
            for (x, y) in hits.drain(..) {
                let k = y * w + x;
                if self.label[k] != 0 {
                    continue;
                }
                let d = self.rays.dir(x, y);
                let (f, s) = self.light(n, &d, 0.35, ks, shin);
                self.col[k] = add_spec(scale3(pot.tone, f), s);
                self.label[k] = Label::PotWall.pack(Some(i));
            }
        }
    }

    /// Shadows of leaves and pots on the bench, along the sun direction.
    fn cast_shadows(&mut self, scene: &Scene) {
        if self.shadow_strength <= 0.0 || self.sun.x <= 0.05 {
            return;
        }
        // At half resolution: the shadows are soft anyway.
        let (w, h) = (self.w.div_ceil(2), self.h.div_ceil(2));
        let sun = self.sun;
        let bx = scene.bench_x;
        let drop = |p: &V3| p - sun * ((p.x - bx) / sun.x);
        let mut mask = vec![0u8; w * h];
        let mut stamp = |ring3: Vec<V3>, view: &CameraView| {
            let ring: Option<Vec<[f64; 2]>> = ring3
                .iter()
                .map(|p| view.project_vec(p).map(|q| [q[0] * 0.5, q[1] * 0.5]))
                .collect();
            if let Some(ring) = ring {
                fill_rings(&[&ring], w, h, |x, y| mask[y * w + x] = 1);
            }
        };
        for leaf in &scene.leaves {
            stamp(leaf.outline(20).iter().map(drop).collect(), self.view);
        }
        for pot in &scene.pots {
            // The pot's shadow: the hull of its foot circle and its rim circle's shadow.
            let mut pts: Vec<[f64; 2]> = Vec::new();
            for k in 0..32 {
                let a = std::f64::consts::TAU * k as f64 / 32.0;
                let f = pot.rim_centre + horizontal(a) * pot.foot_r;
                pts.push([f.y, f.z]);
                let r = drop(&(pot.rim_centre + horizontal(a) * pot.rim_r));
                pts.push([r.y, r.z]);
            }
            let hull = convex_hull(pts);
            stamp(
                hull.iter().map(|p| V3::new(bx, p[0], p[1])).collect(),
                self.view,
            );
        }
        let soft: Vec<f32> = mask.iter().map(|&m| m as f32).collect();
        let r = (w / 100).max(1);
        let half = box_blur(&box_blur(&soft, w, h, r), w, h, r);
        for y in 0..self.h {
            for x in 0..self.w {
                self.shadow[y * self.w + x] = half[(y / 2) * w + x / 2];
            }
        }
    }

    fn bench(&mut self, scene: &Scene) {
        let (w, h) = (self.w, self.h);
        for y in 0..h {
            for x in 0..w {
                let k = y * w + x;
                if self.label[k] != 0 {
                    continue;
                }
                let d = self.rays.dir(x, y);
                if d.x >= -1e-6 {
                    self.col[k] = [0.5, 0.5, 0.5];
                    self.label[k] = Label::Belt.pack(None);
                    continue;
                }
                let p = self.origin + d * ((scene.bench_x - self.origin.x) / d.x);
                let sh = 1.0 - self.shadow_strength * self.shadow[k];
                let (f, _) = self.light(&up(), &d, 0.45, 0.0, 1);
                if let Some(area) = scene.on_pallet(p.y, p.z) {
                    let c = self.pallet_colour(p.y - area.y, p.z - area.z);
                    self.col[k] = scale3(c, f * sh);
                    self.label[k] = Label::Pallet.pack(None);
                } else {
                    let p = self.origin + d * ((scene.belt_x - self.origin.x) / d.x);
                    let near = scene
                        .pallets
                        .first()
                        .map_or(0.0, |a| (p.z - a.z).abs() - a.half_z);
                    let c = if near > 120.0 {
                        // The conveyor's side rail.
                        scale3(
                            [0.55, 0.56, 0.58],
                            0.9 + 0.15 * value_noise((p.y / 30.0) as f32, (p.z / 3.0) as f32, 9),
                        )
                    } else {
                        scale3(
                            [0.10, 0.10, 0.11],
                            0.8 + 0.4 * fbm((p.y / 5.0) as f32, (p.z / 5.0) as f32, 17, 2),
                        )
                    };
                    self.col[k] = scale3(c, f * sh);
                    self.label[k] = Label::Belt.pack(None);
                }
            }
        }
    }

    /// The pallet surface at pallet coordinates (dy, dz) mm from its centre.
    fn pallet_colour(&self, dy: f64, dz: f64) -> [f32; 3] {
        match self.background {
            Background::WoodPallet => {
                let pitch = 115.0;
                let s = ((dy + 1000.0) / pitch).floor();
                let within = (dy + 1000.0) - s * pitch;
                if within > 100.0 {
                    return [0.05, 0.04, 0.03];
                }
                let tone = 0.8 + 0.35 * hash2(s as i32, 3, 41);
                let grain =
                    0.75 + 0.45 * fbm((dz / 60.0) as f32, (dy / 1.8) as f32, 23 + s as u32, 3);
                scale3([0.60, 0.46, 0.31], tone * grain)
            }
            Background::PlasticTray => {
                let rib = |v: f64| ((v + 1000.0) % 50.0) < 4.0;
                let base = if rib(dy) || rib(dz) { 0.24 } else { 0.16 };
                let n = 0.88 + 0.24 * fbm((dy / 8.0) as f32, (dz / 8.0) as f32, 31, 2);
                let crumb = hash2((dy / 3.0).floor() as i32, (dz / 3.0).floor() as i32, 5) > 0.985;
                if crumb {
                    return [0.22, 0.15, 0.10];
                }
                [base * n, base * n * 1.04, base * n * 1.1]
            }
            Background::BenchMesh => {
                let (a, b) = ((dy + dz) / 2f64.sqrt(), (dy - dz) / 2f64.sqrt());
                let cell = 22.0;
                let fa = (a + 5000.0) % cell;
                let fb = (b + 5000.0) % cell;
                if fa < 3.0 || fb < 3.0 {
                    scale3(
                        [0.62, 0.63, 0.64],
                        0.85 + 0.25 * value_noise((a / 4.0) as f32, (b / 4.0) as f32, 3),
                    )
                } else {
                    let g = fbm((dy / 40.0) as f32, (dz / 40.0) as f32, 8, 2);
                    [0.05 + 0.05 * g, 0.07 + 0.10 * g, 0.04 + 0.03 * g]
                }
            }
            Background::Cloth => {
                let weave = 0.5 + 0.5 * ((dy * 2.1).sin() * (dz * 2.1).sin()) as f32;
                let n = 0.85 + 0.3 * value_noise((dy / 20.0) as f32, (dz / 20.0) as f32, 19);
                scale3([0.07, 0.08, 0.07], (0.85 + 0.3 * weave) * n)
            }
        }
    }
}

/// Andrew's monotone chain.
fn convex_hull(mut pts: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
    pts.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    let mut lower: Vec<[f64; 2]> = Vec::new();
    for &p in &pts {
        while lower.len() >= 2 && cross(lower[lower.len() - 2], lower[lower.len() - 1], p) <= 0.0 {
            lower.pop();
        }
        lower.push(p);
    }
    let mut upper: Vec<[f64; 2]> = Vec::new();
    for &p in pts.iter().rev() {
        while upper.len() >= 2 && cross(upper[upper.len() - 2], upper[upper.len() - 1], p) <= 0.0 {
            upper.pop();
        }
        upper.push(p);
    }
    lower.pop();
    upper.pop();
    lower.extend(upper);
    lower
}

/// Box blur of radius r (rows then columns), edges clamped.
pub fn box_blur(src: &[f32], w: usize, h: usize, r: usize) -> Vec<f32> {
    let mut tmp = vec![0.0f32; w * h];
    let norm = 1.0 / (2 * r + 1) as f32;
    for y in 0..h {
        let row = &src[y * w..(y + 1) * w];
        let mut acc: f32 = (0..=2 * r)
            .map(|i| row[(i as isize - r as isize).clamp(0, w as isize - 1) as usize])
            .sum();
        for x in 0..w {
            tmp[y * w + x] = acc * norm;
            let add = (x + r + 1).min(w - 1);
            let sub = (x as isize - r as isize).max(0) as usize;
            acc += row[add] - row[sub];
        }
    }
    let mut out = vec![0.0f32; w * h];
    for x in 0..w {
        let at = |y: isize| tmp[(y.clamp(0, h as isize - 1) as usize) * w + x];
        let mut acc: f32 = (0..=2 * r as isize).map(|i| at(i - r as isize)).sum();
        for y in 0..h {
            out[y * w + x] = acc * norm;
            acc += at(y as isize + r as isize + 1) - at(y as isize - r as isize);
        }
    }
    out
}
