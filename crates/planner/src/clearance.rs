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
/// `origin + [gy, gy + 1) x [gz, gz + 1) * cell` and lists the obstacles
/// whose stems lie in it (each obstacle in exactly one cell), with their
/// stem and squared inflated radius alongside. A query for the footprints
/// that reach a point or a segment scans the cells within `reach` (the
/// largest inflated radius) of it.
#[derive(Debug, Clone)]
struct Grid {
    origin: Yz,
    cell: f64,
    reach: f64,
    ny: i64,
    nz: i64,
    /// Entries of cell `c = gy * nz + gz`: `start[c]..start[c + 1]`.
    start: Vec<u32>,
    /// Obstacle index per entry.
    items: Vec<u32>,
    /// Stem y, z and squared inflated radius per entry.
    geo: Vec<[f64; 3]>,
}

impl Grid {
    fn new(obstacles: &[Obstacle]) -> Self {
        let reach = obstacles.iter().map(|o| o.inflated_r).fold(0.0, f64::max);
        let (mut y0, mut y1, mut z0, mut z1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for o in obstacles {
            y0 = y0.min(o.centre.y);
            y1 = y1.max(o.centre.y);
            z0 = z0.min(o.centre.z);
            z1 = z1.max(o.centre.z);
        }
        if obstacles.is_empty() {
            (y0, y1, z0, z1) = (0.0, 0.0, 0.0, 0.0);
        }
        // Cells of a footprint's diameter; coarser when the plants are
        // so spread out that the grid would hold far more cells than plants
        // (the cell size only changes the speed, never an answer).
        let mut cell = (2.0 * reach).max(1.0);
        let cells = |cell: f64| ((y1 - y0) / cell + 1.0) * ((z1 - z0) / cell + 1.0);
        let cap = 4.0 * obstacles.len() as f64 + 64.0;
        while cells(cell) > cap {
            cell *= 2.0;
        }
        let ny = ((y1 - y0) / cell).floor() as i64 + 1;
        let nz = ((z1 - z0) / cell).floor() as i64 + 1;
        let mut g = Self {
            origin: Yz::new(y0, z0),
            cell,
            reach,
            ny,
            nz,
            start: Vec::new(),
            items: Vec::new(),
            geo: Vec::new(),
        };
        let home = |o: &Obstacle| {
            let (gy, gz) = g.key(o.centre);
            (gy.clamp(0, ny - 1) * nz + gz.clamp(0, nz - 1)) as usize
        };
        let mut start = vec![0u32; (ny * nz) as usize + 1];
        for o in obstacles {
            start[home(o) + 1] += 1;
        }
        for c in 1..start.len() {
            start[c] += start[c - 1];
        }
        let mut fill = start.clone();
        let mut items = vec![0u32; obstacles.len()];
        let mut geo = vec![[0.0; 3]; obstacles.len()];
        for (i, o) in obstacles.iter().enumerate() {
            let c = home(o);
            let k = fill[c] as usize;
            items[k] = i as u32;
            geo[k] = [o.centre.y, o.centre.z, o.inflated_r * o.inflated_r];
            fill[c] += 1;
        }
        g.start = start;
        g.items = items;
        g.geo = geo;
        g
    }

    /// The (unclamped) cell of a point.
    fn key(&self, p: Yz) -> (i64, i64) {
        (
            floor_i64((p.y - self.origin.y) / self.cell),
            floor_i64((p.z - self.origin.z) / self.cell),
        )
    }

    /// The entries of the cells `gz0..=gz1` of row `gy` (clamped to the
    /// grid): they are contiguous.
    fn row(&self, gy: i64, gz0: i64, gz1: i64) -> std::ops::Range<usize> {
        let (gz0, gz1) = (gz0.max(0), gz1.min(self.nz - 1));
        if gy < 0 || gy >= self.ny || gz0 > gz1 {
            return 0..0;
        }
        let c = gy * self.nz;
        self.start[(c + gz0) as usize] as usize..self.start[(c + gz1) as usize + 1] as usize
    }

    /// The entries whose stems lie in the square of half-side `r` around `p`.
    fn around(&self, p: Yz, r: f64, mut f: impl FnMut(usize)) {
        let (gy0, gz0) = self.key(p.offset(Yz::new(1.0, 1.0), -r));
        let (gy1, gz1) = self.key(p.offset(Yz::new(1.0, 1.0), r));
        for gy in gy0.max(0)..=gy1.min(self.ny - 1) {
            for k in self.row(gy, gz0, gz1) {
                f(k);
            }
        }
    }

    /// The entries whose stems lie within `reach` of the segment `a`-`b`
    /// (a superset: per grid row, the z-range of the part of the segment
    /// within `reach` of the row, widened by `reach` and a hair against
    /// rounding), each once.
    fn along(&self, a: Yz, b: Yz, mut f: impl FnMut(usize)) {
        let r = self.reach + 1e-9 * (self.cell + self.reach) + 1e-9;
        let gy0 = floor_i64((a.y.min(b.y) - r - self.origin.y) / self.cell);
        let gy1 = floor_i64((a.y.max(b.y) + r - self.origin.y) / self.cell);
        let dy = b.y - a.y;
        for gy in gy0.max(0)..=gy1.min(self.ny - 1) {
            // The part of the segment within `r` of this row's band of y.
            let lo = self.origin.y + gy as f64 * self.cell - r;
            let hi = self.origin.y + (gy + 1) as f64 * self.cell + r;
            let (t0, t1) = if dy == 0.0 {
                (0.0, 1.0)
            } else {
                let (ta, tb) = ((lo - a.y) / dy, (hi - a.y) / dy);
                (ta.min(tb).clamp(0.0, 1.0), ta.max(tb).clamp(0.0, 1.0))
            };
            let (za, zb) = (a.z + t0 * (b.z - a.z), a.z + t1 * (b.z - a.z));
            let gz0 = floor_i64((za.min(zb) - r - self.origin.z) / self.cell);
            let gz1 = floor_i64((za.max(zb) + r - self.origin.z) / self.cell);
            for k in self.row(gy, gz0, gz1) {
                f(k);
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
        let mut hit: Option<usize> = None;
        self.grid.around(p, self.grid.reach, |k| {
            let i = self.grid.items[k] as usize;
            if Some(i) == own || hit.is_some_and(|h| h < i) {
                return;
            }
            let [y, z, r2] = self.grid.geo[k];
            let d2 = p.dist2(Yz::new(y, z));
            if d2 >= r2 {
                return;
            }
            let o = &self.obstacles[i];
            let rp = o.pot_r + self.pot_margin;
            if x < o.top_x + self.margin || (d2 < rp * rp && x < o.rim_x + self.pot_margin) {
                hit = Some(i);
            }
        });
        hit
    }

    /// Plants whose inflated footprint the segment `a`-`b` crosses, each
    /// fed to `f` once.
    fn for_each_crossed(&self, a: Yz, b: Yz, mut f: impl FnMut(usize)) {
        // The segment's direction and squared length, once for all plants.
        let (dy, dz) = (b.y - a.y, b.z - a.z);
        let len2 = dy * dy + dz * dz;
        self.grid.along(a, b, |k| {
            let [y, z, r2] = self.grid.geo[k];
            if seg_dist2(a, dy, dz, len2, Yz::new(y, z)) < r2 {
                f(self.grid.items[k] as usize);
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

    /// The highest canopy top (plus the margin) among the plants whose
    /// inflated footprints hold the point `p` well inside (by a relative
    /// hair, so that every segment from `p` is sure to cross them, rounding
    /// and all): never above [`Clearance::segment_clear_height`] of a
    /// segment from `p`. `None` when there is none.
    pub fn point_clear_height(&self, p: Yz) -> Option<f64> {
        let mut best: Option<f64> = None;
        self.grid.around(p, self.grid.reach, |k| {
            let [y, z, r2] = self.grid.geo[k];
            if p.dist2(Yz::new(y, z)) < r2 * (1.0 - 1e-9) {
                let t = self.obstacles[self.grid.items[k] as usize].top_x + self.margin;
                best = Some(best.map_or(t, |b: f64| b.max(t)));
            }
        });
        best
    }

    /// The first plant other than `own` that a horizontal move from `a` to
    /// `b` at height x runs into.
    pub fn segment_conflict(&self, a: Yz, b: Yz, x: f64, own: Option<usize>) -> Option<usize> {
        // The lowest index when several: independent of the grid.
        let mut hit: Option<usize> = None;
        self.for_each_crossed(a, b, |i| {
            if Some(i) != own
                && hit.is_none_or(|h| i < h)
                && x < self.obstacles[i].top_x + self.margin
            {
                hit = Some(i);
            }
        });
        hit
    }

    /// Indices of the plants whose stems lie within `radius` of `p`, ascending.
    pub fn near(&self, p: Yz, radius: f64) -> Vec<usize> {
        let mut out = Vec::new();
        let r2 = radius * radius;
        self.grid.around(p, radius, |k| {
            let [y, z, _] = self.grid.geo[k];
            if Yz::new(y, z).dist2(p) <= r2 {
                out.push(self.grid.items[k] as usize);
            }
        });
        out.sort_unstable();
        out
    }
}

/// `v.floor() as i64` without the library call (x86-64's baseline has no
/// rounding instruction): the same for every f64, NaN and infinities included.
fn floor_i64(v: f64) -> i64 {
    let t = v as i64;
    if (t as f64) > v {
        t.saturating_sub(1)
    } else {
        t
    }
}

/// Distance from point `p` to the segment `a`-`b` (mm).
pub fn seg_point_dist(a: Yz, b: Yz, p: Yz) -> f64 {
    seg_point_dist2(a, b, p).sqrt()
}

/// Squared distance from point `p` to the segment `a`-`b` (mm^2).
pub fn seg_point_dist2(a: Yz, b: Yz, p: Yz) -> f64 {
    let (dy, dz) = (b.y - a.y, b.z - a.z);
    seg_dist2(a, dy, dz, dy * dy + dz * dz, p)
}

/// [`seg_point_dist2`] with the segment given by its start, direction
/// (`b - a`) and squared length.
fn seg_dist2(a: Yz, dy: f64, dz: f64, len2: f64, p: Yz) -> f64 {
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
    use proptest::prelude::{
        prop, prop_assert, prop_assert_eq, proptest, ProptestConfig, Strategy,
    };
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
            position_sigma_mm: None,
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
                // The point's floor never exceeds a segment's height from it.
                if let Some(f) = c.point_clear_height(a) {
                    prop_assert!(want_h.is_some_and(|h| f <= h), "floor {} above {:?}", f, want_h);
                }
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
    fn floor_i64_is_floor() {
        for v in [
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.0,
            -1.0,
            2.999,
            -2.999,
            1e15 + 0.5,
            -1e15 - 0.5,
            9.3e18,
            -9.3e18,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            f64::MIN_POSITIVE,
            -f64::MIN_POSITIVE,
        ] {
            assert_eq!(floor_i64(v), v.floor() as i64, "{v}");
        }
        let mut x = -1000.0;
        while x < 1000.0 {
            assert_eq!(floor_i64(x), x.floor() as i64, "{x}");
            x += 0.37;
        }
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
