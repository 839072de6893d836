//! Clearance against the plants on the pallet: pots are vertical cylinders
//! from the bench up to the rim, canopies are circular footprints inflated
//! by a margin and reaching up to the canopy top (plus the margin). A
//! uniform grid over the horizontal plane (y, z) keeps every query local,
//! so ten thousand plants cost no more per query than ten.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

use serra_vision::plant_map::MappedPlant;

/// A fast hasher for small integer keys (grid cells, node pairs): the
/// FxHash mix; not DoS-resistant, which these internal maps do not need.
#[derive(Debug, Default, Clone, Copy)]
pub struct FastHasher(u64);

const FX: u64 = 0x51_7c_c1_b7_27_22_0a_95;

impl Hasher for FastHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.0 = (self.0.rotate_left(5) ^ *b as u64).wrapping_mul(FX);
        }
    }
    fn write_u64(&mut self, i: u64) {
        self.0 = (self.0.rotate_left(5) ^ i).wrapping_mul(FX);
    }
    fn write_i64(&mut self, i: i64) {
        self.write_u64(i as u64);
    }
}

/// A hash map with [`FastHasher`].
pub type FastMap<K, V> = HashMap<K, V, BuildHasherDefault<FastHasher>>;

/// A point of the horizontal plane of the base frame: y along the belt, z across it (mm).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Yz {
    /// Along the belt (mm).
    pub y: f64,
    /// Across the belt (mm).
    pub z: f64,
}

impl Yz {
    /// A point from its coordinates.
    pub fn new(y: f64, z: f64) -> Self {
        Self { y, z }
    }

    /// The unit vector of azimuth `deg` (0 deg = +z, 90 deg = +y).
    pub fn azimuth(deg: f64) -> Self {
        let (s, c) = deg.to_radians().sin_cos();
        Self { y: s, z: c }
    }

    /// `self + k * d`.
    pub fn offset(self, d: Yz, k: f64) -> Self {
        Self::new(self.y + k * d.y, self.z + k * d.z)
    }

    /// Distance (mm).
    pub fn dist(self, o: Yz) -> f64 {
        (self.y - o.y).hypot(self.z - o.z)
    }
}

/// One plant as an obstacle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Obstacle {
    /// Stem point (pot centre) in the horizontal plane.
    pub centre: Yz,
    /// Canopy radius (mm).
    pub canopy_r: f64,
    /// Canopy radius plus the margin (mm).
    pub inflated_r: f64,
    /// Canopy top (x, mm).
    pub top_x: f64,
    /// Pot rim radius (mm).
    pub pot_r: f64,
    /// Rim height (x, mm).
    pub rim_x: f64,
}

/// All plants of a map as obstacles, with a spatial grid.
#[derive(Debug, Clone)]
pub struct Clearance {
    /// The obstacles, in plant-map order.
    pub obstacles: Vec<Obstacle>,
    /// Footprint inflation and margin above tops (mm).
    pub margin: f64,
    /// Margin around pots (mm).
    pub pot_margin: f64,
    cell: f64,
    grid: FastMap<(i64, i64), Vec<u32>>,
}

impl Clearance {
    /// Build from the plants of a map.
    pub fn new(plants: &[MappedPlant], margin: f64, pot_margin: f64) -> Self {
        let obstacles: Vec<Obstacle> = plants
            .iter()
            .map(|p| Obstacle {
                centre: Yz::new(p.position.y, p.position.z),
                canopy_r: p.canopy_radius_mm,
                inflated_r: p
                    .canopy_radius_mm
                    .max(p.pot_radius_mm + pot_margin - margin)
                    + margin,
                top_x: p.position.x + p.canopy_height_mm,
                pot_r: p.pot_radius_mm,
                rim_x: p.position.x,
            })
            .collect();
        let max_r = obstacles.iter().map(|o| o.inflated_r).fold(1.0, f64::max);
        let cell = 2.0 * max_r;
        let mut grid: FastMap<(i64, i64), Vec<u32>> = FastMap::default();
        for (i, o) in obstacles.iter().enumerate() {
            let (lo_y, hi_y) = (o.centre.y - o.inflated_r, o.centre.y + o.inflated_r);
            let (lo_z, hi_z) = (o.centre.z - o.inflated_r, o.centre.z + o.inflated_r);
            for gy in key(lo_y, cell)..=key(hi_y, cell) {
                for gz in key(lo_z, cell)..=key(hi_z, cell) {
                    grid.entry((gy, gz)).or_default().push(i as u32);
                }
            }
        }
        Self {
            obstacles,
            margin,
            pot_margin,
            cell,
            grid,
        }
    }

    fn cell_items(&self, gy: i64, gz: i64) -> &[u32] {
        self.grid
            .get(&(gy, gz))
            .map(|v| v.as_slice())
            .unwrap_or(&[])
    }

    /// The first plant other than `own` whose space holds the point (y, z)
    /// at height x: inside its inflated canopy footprint below its top plus
    /// the margin, or inside its pot cylinder (plus margin) below the rim plus the margin.
    pub fn point_conflict(&self, p: Yz, x: f64, own: Option<usize>) -> Option<usize> {
        for &i in self.cell_items(key(p.y, self.cell), key(p.z, self.cell)) {
            let i = i as usize;
            if Some(i) == own {
                continue;
            }
            let o = &self.obstacles[i];
            let d = p.dist(o.centre);
            if d < o.inflated_r && x < o.top_x + self.margin {
                return Some(i);
            }
            if d < o.pot_r + self.pot_margin && x < o.rim_x + self.pot_margin {
                return Some(i);
            }
        }
        None
    }

    /// Plants whose inflated footprint the segment `a`-`b` crosses, fed to `f`.
    fn for_each_crossed(&self, a: Yz, b: Yz, mut f: impl FnMut(usize)) {
        let (gy0, gy1) = (key(a.y.min(b.y), self.cell), key(a.y.max(b.y), self.cell));
        let (gz0, gz1) = (key(a.z.min(b.z), self.cell), key(a.z.max(b.z), self.cell));
        let cells = (gy1 - gy0 + 1) * (gz1 - gz0 + 1);
        let mut seen: Vec<u32> = Vec::new();
        let mut visit = |i: u32, seen: &mut Vec<u32>| {
            let o = &self.obstacles[i as usize];
            if seg_point_dist(a, b, o.centre) < o.inflated_r && !seen.contains(&i) {
                seen.push(i);
                f(i as usize);
            }
        };
        if cells > 4 * self.grid.len() as i64 {
            for i in 0..self.obstacles.len() as u32 {
                visit(i, &mut seen);
            }
            return;
        }
        for gy in gy0..=gy1 {
            for gz in gz0..=gz1 {
                // Skip cells far from the segment.
                let c = Yz::new((gy as f64 + 0.5) * self.cell, (gz as f64 + 0.5) * self.cell);
                if seg_point_dist(a, b, c) > self.cell {
                    continue;
                }
                for &i in self.cell_items(gy, gz) {
                    visit(i, &mut seen);
                }
            }
        }
    }

    /// The lowest height (x, mm) at which a horizontal move from `a` to `b`
    /// clears every canopy it passes over: the highest canopy top among the
    /// plants whose inflated footprints it crosses, plus the margin; `None`
    /// when it crosses none.
    pub fn segment_clear_height(&self, a: Yz, b: Yz) -> Option<f64> {
        let mut best: Option<f64> = None;
        self.for_each_crossed(a, b, |i| {
            let t = self.obstacles[i].top_x + self.margin;
            best = Some(best.map_or(t, |b: f64| b.max(t)));
        });
        best
    }

    /// The first plant other than `own` that a horizontal move from `a` to
    /// `b` at height x runs into.
    pub fn segment_conflict(&self, a: Yz, b: Yz, x: f64, own: Option<usize>) -> Option<usize> {
        let mut hit = None;
        self.for_each_crossed(a, b, |i| {
            if hit.is_none() && Some(i) != own && x < self.obstacles[i].top_x + self.margin {
                hit = Some(i);
            }
        });
        hit
    }

    /// Indices of the plants whose stems lie within `radius` of `p`.
    pub fn near(&self, p: Yz, radius: f64) -> Vec<usize> {
        let mut out = Vec::new();
        let r = radius + self.cell;
        for gy in key(p.y - r, self.cell)..=key(p.y + r, self.cell) {
            for gz in key(p.z - r, self.cell)..=key(p.z + r, self.cell) {
                for &i in self.cell_items(gy, gz) {
                    let i = i as usize;
                    if self.obstacles[i].centre.dist(p) <= radius && !out.contains(&i) {
                        out.push(i);
                    }
                }
            }
        }
        out.sort_unstable();
        out
    }
}

fn key(v: f64, cell: f64) -> i64 {
    (v / cell).floor() as i64
}

/// Distance from point `p` to the segment `a`-`b` (mm).
pub fn seg_point_dist(a: Yz, b: Yz, p: Yz) -> f64 {
    let (dy, dz) = (b.y - a.y, b.z - a.z);
    let len2 = dy * dy + dz * dz;
    let t = if len2 > 0.0 {
        (((p.y - a.y) * dy + (p.z - a.z) * dz) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    Yz::new(a.y + t * dy, a.z + t * dz).dist(p)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serra_motion::kinematics::Position;

    fn plant(id: &str, y: f64, z: f64, r: f64, h: f64) -> MappedPlant {
        MappedPlant {
            id: id.into(),
            position: Position::new(-500.0, y, z),
            pot_radius_mm: 60.0,
            canopy_radius_mm: r,
            canopy_height_mm: h,
            free_directions_deg: vec![],
            pallet: None,
            canopy_center: None,
            flowers: None,
            confidence: None,
            views: None,
        }
    }

    #[test]
    fn points_and_segments() {
        let plants = vec![
            plant("a", 0.0, 0.0, 100.0, 100.0),
            plant("b", 0.0, 300.0, 100.0, 150.0),
        ];
        let c = Clearance::new(&plants, 10.0, 5.0);
        assert_eq!(c.point_conflict(Yz::new(0.0, 105.0), -450.0, None), Some(0));
        assert_eq!(c.point_conflict(Yz::new(0.0, 105.0), -450.0, Some(0)), None);
        assert_eq!(c.point_conflict(Yz::new(0.0, 105.0), -385.0, None), None);
        assert_eq!(c.point_conflict(Yz::new(0.0, 150.0), -450.0, None), None);
        let h = c
            .segment_clear_height(Yz::new(0.0, -200.0), Yz::new(0.0, 500.0))
            .unwrap();
        assert_eq!(h, -500.0 + 150.0 + 10.0);
        let h = c
            .segment_clear_height(Yz::new(0.0, -200.0), Yz::new(0.0, 150.0))
            .unwrap();
        assert_eq!(h, -500.0 + 100.0 + 10.0);
        assert!(c
            .segment_clear_height(Yz::new(200.0, -200.0), Yz::new(200.0, 500.0))
            .is_none());
        assert_eq!(c.near(Yz::new(0.0, 10.0), 50.0), vec![0]);
    }
}
