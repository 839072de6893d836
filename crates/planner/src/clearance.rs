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
        self.dist2(o).sqrt()
    }

    /// Squared distance (mm^2): for comparisons, without a square root.
    pub fn dist2(self, o: Yz) -> f64 {
        let (dy, dz) = (self.y - o.y, self.z - o.z);
        dy * dy + dz * dz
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
    grid: Grid,
}

/// A uniform grid over the horizontal plane (a bucket hash in CSR form):
/// cell `(gy, gz)` with `0 <= gy < ny`, `0 <= gz < nz` covers
/// `origin + [gy, gy + 1) x [gz, gz + 1) * cell` and lists every obstacle
/// whose inflated footprint's bounding box overlaps it. Points outside the
/// grid lie outside every footprint.
#[derive(Debug, Clone)]
struct Grid {
    origin: Yz,
    cell: f64,
    ny: i64,
    nz: i64,
    /// Items of cell `c = gy * nz + gz`: `items[start[c]..start[c + 1]]`.
    start: Vec<u32>,
    items: Vec<u32>,
}

impl Grid {
    fn new(obstacles: &[Obstacle]) -> Self {
        let max_r = obstacles.iter().map(|o| o.inflated_r).fold(1.0, f64::max);
        let (mut y0, mut y1, mut z0, mut z1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for o in obstacles {
            y0 = y0.min(o.centre.y - o.inflated_r);
            y1 = y1.max(o.centre.y + o.inflated_r);
            z0 = z0.min(o.centre.z - o.inflated_r);
            z1 = z1.max(o.centre.z + o.inflated_r);
        }
        if obstacles.is_empty() {
            (y0, y1, z0, z1) = (0.0, 0.0, 0.0, 0.0);
        }
        // Cells of a footprint's diameter; coarser when the plants are so
        // spread out that the grid would hold far more cells than plants
        // (the cell size only changes the speed, never an answer).
        let mut cell = 2.0 * max_r;
        let cells = |cell: f64| ((y1 - y0) / cell + 1.0) * ((z1 - z0) / cell + 1.0);
        let cap = 4.0 * obstacles.len() as f64 + 64.0;
        while cells(cell) > cap {
            cell *= 2.0;
        }
        let origin = Yz::new(y0, z0);
        let ny = ((y1 - y0) / cell).floor() as i64 + 1;
        let nz = ((z1 - z0) / cell).floor() as i64 + 1;
        let mut g = Self {
            origin,
            cell,
            ny,
            nz,
            start: Vec::new(),
            items: Vec::new(),
        };
        let span = |o: &Obstacle| {
            let (gy0, gz0) = g.key(o.centre.offset(Yz::new(1.0, 1.0), -o.inflated_r));
            let (gy1, gz1) = g.key(o.centre.offset(Yz::new(1.0, 1.0), o.inflated_r));
            (gy0.max(0), gy1.min(ny - 1), gz0.max(0), gz1.min(nz - 1))
        };
        let mut count = vec![0u32; (ny * nz) as usize + 1];
        for o in obstacles {
            let (gy0, gy1, gz0, gz1) = span(o);
            for gy in gy0..=gy1 {
                for gz in gz0..=gz1 {
                    count[(gy * nz + gz) as usize + 1] += 1;
                }
            }
        }
        for c in 1..count.len() {
            count[c] += count[c - 1];
        }
        let mut fill = count.clone();
        let mut items = vec![0u32; count[count.len() - 1] as usize];
        for (i, o) in obstacles.iter().enumerate() {
            let (gy0, gy1, gz0, gz1) = span(o);
            for gy in gy0..=gy1 {
                for gz in gz0..=gz1 {
                    let c = (gy * nz + gz) as usize;
                    items[fill[c] as usize] = i as u32;
                    fill[c] += 1;
                }
            }
        }
        g.start = count;
        g.items = items;
        g
    }

    /// The (unclamped) cell of a point.
    fn key(&self, p: Yz) -> (i64, i64) {
        (
            ((p.y - self.origin.y) / self.cell).floor() as i64,
            ((p.z - self.origin.z) / self.cell).floor() as i64,
        )
    }

    /// The obstacles listed in cell (gy, gz); none outside the grid.
    fn items(&self, gy: i64, gz: i64) -> &[u32] {
        if gy < 0 || gz < 0 || gy >= self.ny || gz >= self.nz {
            return &[];
        }
        let c = (gy * self.nz + gz) as usize;
        &self.items[self.start[c] as usize..self.start[c + 1] as usize]
    }

    /// Every cell the segment `a`-`b` passes through (a superset: each grid
    /// row's z-range of the segment, widened by a hair against rounding),
    /// clamped to the grid, fed to `f` row by row.
    fn for_each_cell_on(&self, a: Yz, b: Yz, mut f: impl FnMut(i64, i64)) {
        let eps = 1e-9 * self.cell.max(1.0) + 1e-9;
        let (ka, kb) = (self.key(a), self.key(b));
        let gy0 = ka.0.min(kb.0).max(0);
        let gy1 = ka.0.max(kb.0).min(self.ny - 1);
        let dy = b.y - a.y;
        for gy in gy0..=gy1 {
            // The part of the segment inside this row's band of y.
            let (lo, hi) = (
                self.origin.y + gy as f64 * self.cell - eps,
                self.origin.y + (gy + 1) as f64 * self.cell + eps,
            );
            let (t0, t1) = if dy.abs() <= f64::EPSILON * (a.y.abs() + b.y.abs() + 1.0) {
                (0.0, 1.0)
            } else {
                let (ta, tb) = ((lo - a.y) / dy, (hi - a.y) / dy);
                (ta.min(tb).clamp(0.0, 1.0), ta.max(tb).clamp(0.0, 1.0))
            };
            let (za, zb) = (a.z + t0 * (b.z - a.z), a.z + t1 * (b.z - a.z));
            let gz0 = (((za.min(zb) - eps - self.origin.z) / self.cell).floor() as i64).max(0);
            let gz1 =
                (((za.max(zb) + eps - self.origin.z) / self.cell).floor() as i64).min(self.nz - 1);
            for gz in gz0..=gz1 {
                f(gy, gz);
            }
        }
    }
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
        let grid = Grid::new(&obstacles);
        Self {
            obstacles,
            margin,
            pot_margin,
            grid,
        }
    }

    /// The first plant other than `own` whose space holds the point (y, z)
    /// at height x: inside its inflated canopy footprint below its top plus
    /// the margin, or inside its pot cylinder (plus margin) below the rim plus the margin.
    pub fn point_conflict(&self, p: Yz, x: f64, own: Option<usize>) -> Option<usize> {
        let (gy, gz) = self.grid.key(p);
        for &i in self.grid.items(gy, gz) {
            let i = i as usize;
            if Some(i) == own {
                continue;
            }
            let o = &self.obstacles[i];
            let d2 = p.dist2(o.centre);
            if d2 < o.inflated_r * o.inflated_r && x < o.top_x + self.margin {
                return Some(i);
            }
            let rp = o.pot_r + self.pot_margin;
            if d2 < rp * rp && x < o.rim_x + self.pot_margin {
                return Some(i);
            }
        }
        None
    }

    /// Plants whose inflated footprint the segment `a`-`b` crosses, each
    /// fed to `f` once.
    fn for_each_crossed(&self, a: Yz, b: Yz, mut f: impl FnMut(usize)) {
        // Few plants cross one move: a short list beats a set.
        let mut seen: Vec<u32> = Vec::new();
        self.grid.for_each_cell_on(a, b, |gy, gz| {
            for &i in self.grid.items(gy, gz) {
                let o = &self.obstacles[i as usize];
                if seg_point_dist2(a, b, o.centre) < o.inflated_r * o.inflated_r
                    && !seen.contains(&i)
                {
                    seen.push(i);
                    f(i as usize);
                }
            }
        });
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

    /// Indices of the plants whose stems lie within `radius` of `p`, ascending.
    pub fn near(&self, p: Yz, radius: f64) -> Vec<usize> {
        let mut out = Vec::new();
        let r2 = radius * radius;
        let (gy0, gz0) = self.grid.key(p.offset(Yz::new(1.0, 1.0), -radius));
        let (gy1, gz1) = self.grid.key(p.offset(Yz::new(1.0, 1.0), radius));
        for gy in gy0.max(0)..=gy1.min(self.grid.ny - 1) {
            for gz in gz0.max(0)..=gz1.min(self.grid.nz - 1) {
                for &i in self.grid.items(gy, gz) {
                    let o = &self.obstacles[i as usize];
                    // Each plant is listed in several cells: take it from
                    // the one holding its stem only.
                    if self.grid.key(o.centre) == (gy, gz) && o.centre.dist2(p) <= r2 {
                        out.push(i as usize);
                    }
                }
            }
        }
        out.sort_unstable();
        out
    }
}

/// Distance from point `p` to the segment `a`-`b` (mm).
pub fn seg_point_dist(a: Yz, b: Yz, p: Yz) -> f64 {
    seg_point_dist2(a, b, p).sqrt()
}

/// Squared distance from point `p` to the segment `a`-`b` (mm^2).
pub fn seg_point_dist2(a: Yz, b: Yz, p: Yz) -> f64 {
    let (dy, dz) = (b.y - a.y, b.z - a.z);
    let len2 = dy * dy + dz * dz;
    let t = if len2 > 0.0 {
        (((p.y - a.y) * dy + (p.z - a.z) * dz) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    Yz::new(a.y + t * dy, a.z + t * dz).dist2(p)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::{prop, prop_assert_eq, proptest, ProptestConfig, Strategy};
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

    /// Random plants (some far apart, so the grid coarsens), and segments
    /// and points anywhere around them, also outside the grid.
    type Scene = (Vec<MappedPlant>, Vec<(f64, f64, f64, f64)>);

    fn scatter() -> impl Strategy<Value = Scene> {
        (
            prop::collection::vec(
                (
                    -800.0f64..800.0,
                    -800.0f64..800.0,
                    40.0f64..150.0,
                    30.0f64..200.0,
                    0u8..10,
                ),
                1..40,
            ),
            prop::collection::vec(
                (
                    -1200.0f64..1200.0,
                    -1200.0f64..1200.0,
                    -1200.0f64..1200.0,
                    -1200.0f64..1200.0,
                ),
                1..20,
            ),
        )
            .prop_map(|(ps, segs)| {
                let plants = ps
                    .into_iter()
                    .enumerate()
                    .map(|(i, (y, z, r, h, far))| {
                        // One plant in ten far away.
                        let k = if far == 0 { 40.0 } else { 1.0 };
                        plant(&format!("p{i}"), y * k, z, r, h)
                    })
                    .collect();
                (plants, segs)
            })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(128))]

        /// The grid's queries return exactly what a scan of every plant returns.
        #[test]
        fn grid_queries_equal_brute_force((plants, segs) in scatter(), axis in 0u8..3) {
            let c = Clearance::new(&plants, 10.0, 5.0);
            for (y0, z0, y1, z1) in segs {
                let a = Yz::new(y0, z0);
                // Also segments along an axis and single points.
                let b = match axis {
                    0 => Yz::new(y1, z1),
                    1 => Yz::new(y0, z1),
                    _ => Yz::new(y1, z0),
                };
                let mut got = Vec::new();
                c.for_each_crossed(a, b, |i| got.push(i));
                got.sort_unstable();
                let want: Vec<usize> = (0..c.obstacles.len())
                    .filter(|&i| {
                        let o = &c.obstacles[i];
                        seg_point_dist(a, b, o.centre) < o.inflated_r
                    })
                    .collect();
                prop_assert_eq!(&got, &want, "segment {:?} {:?}", a, b);
                let mut got = Vec::new();
                c.for_each_crossed(a, a, |i| got.push(i));
                got.sort_unstable();
                let want: Vec<usize> = (0..c.obstacles.len())
                    .filter(|&i| c.obstacles[i].centre.dist(a) < c.obstacles[i].inflated_r)
                    .collect();
                prop_assert_eq!(&got, &want, "point segment {:?}", a);
                let want_h = want_height(&c, a, b);
                prop_assert_eq!(c.segment_clear_height(a, b), want_h);
                for r in [0.0, 50.0, 300.0, 1000.0] {
                    let want: Vec<usize> = (0..c.obstacles.len())
                        .filter(|&i| c.obstacles[i].centre.dist(a) <= r)
                        .collect();
                    prop_assert_eq!(c.near(a, r), want, "near {:?} {}", a, r);
                }
                for x in [-560.0, -450.0, -300.0] {
                    let hit = c.point_conflict(a, x, None);
                    let any = (0..c.obstacles.len()).any(|i| {
                        let o = &c.obstacles[i];
                        let d = o.centre.dist(a);
                        (d < o.inflated_r && x < o.top_x + c.margin)
                            || (d < o.pot_r + c.pot_margin && x < o.rim_x + c.pot_margin)
                    });
                    prop_assert_eq!(hit.is_some(), any, "point {:?} at x {}", a, x);
                }
            }
        }
    }

    fn want_height(c: &Clearance, a: Yz, b: Yz) -> Option<f64> {
        (0..c.obstacles.len())
            .filter(|&i| seg_point_dist(a, b, c.obstacles[i].centre) < c.obstacles[i].inflated_r)
            .map(|i| c.obstacles[i].top_x + c.margin)
            .reduce(f64::max)
    }

    #[test]
    fn an_empty_map_blocks_nothing() {
        let c = Clearance::new(&[], 10.0, 5.0);
        assert_eq!(c.point_conflict(Yz::new(0.0, 0.0), -500.0, None), None);
        assert_eq!(
            c.segment_clear_height(Yz::new(-1e4, 0.0), Yz::new(1e4, 5.0)),
            None
        );
        assert!(c.near(Yz::new(0.0, 0.0), 1e6).is_empty());
    }
}
