//! Plants under a neighbour's canopy, found by their rim.
//!
//! Where two canopies close over each other the density has one peak for
//! both and the watershed gives them one region, so the hidden plant gets
//! no seed; but its rim often still shows between the leaves (on the
//! fixtures and ten other seeds, 28 % of the plants missed that way had at
//! least 30 % of their rim in sight). A rim candidate (see
//! [`pot::rim_candidates`]) with canopy over its middle, away from every
//! plant found, whose rim fit is well supported, is such a plant. Its
//! canopy is the part of the canopy mask nearer its stem than any other
//! plant's, within [`REACH`] pot radii, and so are its flowers; it has no
//! outline of its own (it shares its region with the neighbour).
//!
//! Where a pot grid was fitted, a node whose pot lies wholly under canopy,
//! away from every plant, is a plant too even when no rim shows: under a
//! closed canopy an empty pot is rare (its neighbours' leaves seldom
//! cover its whole middle) and a hidden plant common. Its stem is the node.

use opencv::prelude::*;

use super::extent;
use super::lattice::Lattice;
use super::masks::Masks;
use super::measure;
use super::{parallax, pot, DetectError, DetectParams, PlantDetection};

/// What a rim fitted from a candidate must show to be a hidden plant.
#[derive(Debug, Clone, Copy)]
struct RimTest {
    /// Octants of the rim the fit covers.
    octants: u32,
    /// Supporting edge points per pixel of circumference.
    support: f64,
    /// Canopy share of the inner half of the rim, more than this: a
    /// plant's crown covers its pot's middle, a neighbour's leaf over an
    /// empty pot seldom does.
    inner_canopy: f64,
    /// How far (pot radii) the fit may lie from the candidate.
    max_shift: f64,
    /// Whether the candidate is a node of the pot grid.
    is_node: bool,
}

/// For a Hough circle (a rim found from a plant's own canopy needs 3
/// octants): 5 octants, 0.25 support and 0.4 inner canopy found the most
/// plants for the fewest false ones on the fixtures and ten other seeds,
/// of 0.2-0.35 and 0.2-0.6; the fit may go anywhere.
const FROM_CIRCLE: RimTest = RimTest {
    octants: 5,
    support: 0.25,
    inner_canopy: 0.4,
    max_shift: f64::INFINITY,
    is_node: false,
};

/// For a node of the pot grid (see [`Lattice`]), which predicts a pot within
/// a tenth of the pitch, a stronger prior than a Hough circle: of 3-5
/// octants, 0.15-0.25 support, 0.3-0.4 inner canopy and 0.5-0.6 radii of
/// shift on the fixtures, five standard and five held-out seeds, these
/// raised recall most (0.924 -> 0.927, 0.906 -> 0.912 and 0.887 -> 0.890
/// over the circle's test at the nodes, precision within 0.001).
const FROM_NODE: RimTest = RimTest {
    octants: 4,
    support: 0.15,
    inner_canopy: 0.3,
    max_shift: 0.6,
    is_node: true,
};

/// A candidate whose centre lies within [`EDGE_BAND`] pot radii of the
/// frame's edge, or beyond it, is judged by [`RimTest::at_frame_edge`].
const EDGE_BAND: f64 = 0.3;

impl RimTest {
    /// The test of a rim cut by the frame's edge. A pot centred within
    /// [`EDGE_BAND`] radii of the edge shows at most 60 % of its rim (half
    /// of it when centred on the edge), four or five octants, so it needs
    /// 3 of them (with a quarter of the whole circumference on the circle,
    /// two thirds of those 3 octants); and its crown, imaged away from the
    /// principal point by the parallax, leans out of the frame, so that the
    /// half of the pot's middle in view shows soil where the crown would
    /// be: 12 % of canopy there is enough. Of the plants missed on the
    /// fixtures and ten other sets, 22 stood within 0.3 radii of the edge,
    /// most with a rim fitted in the right place whose middle in view held
    /// 15-35 % canopy.
    ///
    /// Against no such test (plants found / false plants), on the fixtures
    /// 313 / 3 -> 314 / 3; five standard seeds 1681 / 34 unchanged; five
    /// held-out seeds 1634 / 25 -> 1642 / 24; unseen standard seeds 300
    /// and 301 665 / 18 unchanged; unseen held-out seed 300 347 / 2 -> 348
    /// / 2; 1280 x 960 standard seeds 31 and 41 653 / 15 -> 655 / 15,
    /// held-out 32 and 42 692 / 8 unchanged (2026-12-22). A band of 0.5
    /// radii added a false plant on the standard seeds and 0.7 lost a plant
    /// on the unseen ones; 4 octants found 2 held-out plants fewer; 20 % of
    /// canopy, 3 fewer; a support of 0.2 added a false plant.
    fn at_frame_edge(self) -> RimTest {
        RimTest {
            octants: 3,
            support: 0.25,
            inner_canopy: 0.12,
            ..self
        }
    }
}

/// A grid node with no rim is a plant when at least [`COVERED_SHARE`] of
/// the disc of [`COVERED_RADIUS`] pot radii about it is canopy. Measured
/// on the fixtures, five standard and five held-out seeds against no such
/// rule: recall +1 / +10 / +8 plants for false plants 0 / +1 / +3 (dense
/// pallets 0.746 -> 0.786; the new plants' stems 25 mm off on the
/// median); at a share of 0.8, +3 / +12 / +9 for 0 / +3 / +5; at 0.97, +0
/// / +2 / +3; radii of 0.6 and 1.0 did no better. The share was 0.9 until
/// the pallets' patterns gave grids under closed canopies (2026-12-22);
/// with them, 0.7 against 0.9: recall +4 / +11 / +13 plants on the
/// fixtures / standard / held-out seeds and +11 / +4 on the 1280 x 960
/// standard / held-out ones, for false plants 0 / 0 / +3 and 0 / 0 (most
/// of the plants gained stand at the frame's edge, where the disc about a
/// node holds the pot's rim and the bench beside it); 0.8 gained about
/// half as many, 0.6 and 0.5 a plant or two more for as many false ones.
/// Without the patterns (no camera: `--pallet none`, the real photos)
/// grids are fitted freely and the share stays at 0.9
/// ([`COVERED_SHARE_FREE`]): at 0.7, with the planted rule below, the
/// fixtures' precision fell 0.965 -> 0.959 there.
const COVERED_RADIUS: f64 = 0.8;
const COVERED_SHARE: f64 = 0.7;
const COVERED_SHARE_FREE: f64 = 0.9;

/// A node of a grid from the pallets' patterns with no rim is a plant too
/// when at least [`PLANTED_CANOPY`] of that disc is canopy and
/// [`PLANTED_SHARE`] canopy or soil: a pot's
/// middle under a few leaves, its rim hidden by them (the canopy covers
/// too little of the disc for [`COVERED_SHARE`]). An empty pot shows soil
/// but hardly any canopy; the bench between pots is no soil. Against no
/// such rule, on the fixtures / five standard / five held-out seeds / three
/// 1280 x 960 standard / three held-out ones: recall +0 / +2 / +2 / +1 /
/// +3 plants for false plants 0 / 0 / +1 / 0 / 0 (canopy 0.4 and 0.85
/// canopy or soil: +2 on the standard seeds alone; 0.2 and 0.7: +10 for
/// +2).
const PLANTED_CANOPY: f64 = 0.3;
const PLANTED_SHARE: f64 = 0.75;

/// Nodes up to this many pot radii outside the frame are searched too: a
/// pot whose centre is just inside the frame may have its node, off by the
/// grid's own error, just outside. Against nodes in the frame only, on the
/// fixtures / five standard / five held-out seeds / three 1280 x 960
/// standard / three held-out ones: recall +0 / +4 / +4 / +5 / +3 plants for
/// false plants 0 / +1 / +2 / 0 / +1 (0.6 found the same). Only where the
/// camera gives the pallets' patterns: without a scale, on the probe's
/// readings of four fixtures, precision fell 0.97 -> 0.59.
const NODE_MARGIN: f64 = 0.3;

/// No plant found within this many pot radii of the rim.
const SEPARATION: f64 = 1.3;
/// How far (pot radii) a hidden plant's canopy may reach from its stem.
pub const REACH: f64 = 2.2;

/// Everything the measures of a frame's plants share.
pub struct Frame<'a> {
    /// The frame's rim edges.
    pub edges: &'a pot::RimEdges,
    /// The frame at working resolution (BGR).
    pub small: &'a opencv::core::Mat,
    /// The masks at working resolution.
    pub masks: &'a Masks,
    /// The canopy without its thin parts (see [`extent::is_green_rim`]).
    pub thick_canopy: &'a [u8],
    /// The pot radius (working px).
    pub r: f64,
    /// Working-to-full scale per axis.
    pub scale: (f64, f64),
    /// The principal point (full-res px, pixel centres at integers).
    pub pp: [f64; 2],
    /// The frame's canopy parallax.
    pub k: f64,
    /// The detector's parameters.
    pub params: &'a DetectParams,
    /// Whether the grid given to [`under_canopy`] is a pallet's pattern
    /// (see `grid_prior::grid_from_bases`), surer than one fitted freely:
    /// only its nodes get the looser rules.
    pub pattern_grid: bool,
}

/// The plants whose rim shows under a neighbour's canopy, given the
/// frame's rim candidates, the pot grid when one was fitted (its nodes are
/// candidates too) and the stems already found (full-res px).
pub fn under_canopy(
    f: &Frame<'_>,
    circles: &[(f64, f64, f64)],
    grid: Option<&Lattice>,
    found: &[[f64; 2]],
) -> Result<Vec<PlantDetection>, DetectError> {
    let mut candidates: Vec<((f64, f64, f64), &RimTest)> =
        circles.iter().map(|&c| (c, &FROM_CIRCLE)).collect();
    if let Some(grid) = grid {
        let [fw, fh] = f.edges.frame_size;
        let s = 0.5 * (f.scale.0 + f.scale.1);
        let margin = if f.pattern_grid {
            NODE_MARGIN * f.r * s
        } else {
            0.0
        };
        for q in grid.nodes_within(fw, fh, margin) {
            let (x, y) = measure::full_to_work(f.scale, q);
            candidates.push(((x, y, f.r), &FROM_NODE));
        }
    }
    let Found { rims, covered } = search(f, &candidates, found)?;
    let mut stems: Vec<[f64; 2]> = found.to_vec();
    stems.extend(rims.iter().map(|rim| rim.center));
    let mut out = rims
        .iter()
        .map(|rim| cell_measure(f, rim.center, Some(rim.radius), &stems))
        .collect::<Result<Vec<_>, _>>()?;
    // The covered nodes, each away from every stem and from the nodes
    // taken before it.
    let s = 0.5 * (f.scale.0 + f.scale.1);
    let mut nodes: Vec<[f64; 2]> = Vec::new();
    for q in covered {
        if !near(q, &stems, SEPARATION * f.r * s) && !near(q, &nodes, SEPARATION * f.r * s) {
            nodes.push(q);
        }
    }
    stems.extend(&nodes);
    for q in nodes {
        out.push(cell_measure(f, q, None, &stems)?);
    }
    Ok(out)
}

/// Whether a point lies within `d` of any of `list`.
fn near(q: [f64; 2], list: &[[f64; 2]], d: f64) -> bool {
    list.iter().any(|p| (p[0] - q[0]).hypot(p[1] - q[1]) < d)
}

/// What [`search`] found: the rims that pass their test, and the grid
/// nodes (full-res px) without one whose pot lies under canopy.
struct Found {
    rims: Vec<pot::Rim>,
    covered: Vec<[f64; 2]>,
}

fn search(
    f: &Frame<'_>,
    candidates: &[((f64, f64, f64), &RimTest)],
    found: &[[f64; 2]],
) -> Result<Found, DetectError> {
    let m = f.masks;
    let canopy = m.canopy.data_bytes()?;
    let small = f.small.data_bytes()?;
    let (w, h) = (m.canopy.cols() as usize, m.canopy.rows() as usize);
    let (sx, sy) = f.scale;
    let s = 0.5 * (sx + sy);
    let covered = |c: (f64, f64), rr: f64| pot::disc_share(w, h, c, rr, |i| canopy[i] != 0);
    let mut out: Vec<pot::Rim> = Vec::new();
    let mut covered_nodes: Vec<[f64; 2]> = Vec::new();
    let [fw, fh] = f.edges.frame_size;
    for &((cx, cy, cr), t) in candidates {
        let full = measure::work_to_full(f.scale, cx, cy);
        let from_edge = full[0].min(full[1]).min(fw - full[0]).min(fh - full[1]);
        let t = if from_edge < EDGE_BAND * f.r * s {
            &t.at_frame_edge()
        } else {
            t
        };
        // Too little canopy over the middle for a rim there to be a
        // plant's. A node of a pattern's grid is still judged by its whole
        // disc (the covered and planted rules): the node is off its pot by
        // the grid's own error, often a third of a rim radius, so the
        // middle it looks at is not the pot's. Against skipping such nodes,
        // on the fixtures / five standard / five held-out seeds / three
        // 1280 x 960 standard / three held-out ones, recall +2 / +0 / +2 /
        // +3 / +1 plants for false plants 0 / +1 / 0 / 0 / 0 (2026-12-22).
        let inner = covered((cx, cy), 0.5 * cr) > t.inner_canopy;
        if !(inner || (t.is_node && f.pattern_grid)) {
            continue;
        }
        if near(full, found, SEPARATION * f.r * s) {
            continue;
        }
        let disc = covered((cx, cy), COVERED_RADIUS * cr);
        let planted = t.is_node
            && f.pattern_grid
            && disc >= PLANTED_CANOPY
            && pot::disc_share(w, h, (cx, cy), COVERED_RADIUS * cr, |i| {
                canopy[i] != 0 || pot::is_soil(small, i)
            }) >= PLANTED_SHARE;
        let share = if f.pattern_grid {
            COVERED_SHARE
        } else {
            COVERED_SHARE_FREE
        };
        let node_covered = t.is_node && (disc >= share || planted);
        if !inner {
            if node_covered {
                covered_nodes.push(full);
            }
            continue;
        }
        let passed =
            pot::fit_rim(f.edges, Some(m), full, f.r * s, (sx, sy), t.octants)?.filter(|rim| {
                let mid = measure::full_to_work(f.scale, rim.center);
                let shift = (rim.center[0] - full[0]).hypot(rim.center[1] - full[1]);
                rim.support_frac >= t.support
                    && shift <= t.max_shift * f.r * s
                    && covered(mid, 0.5 * rim.radius / s) > t.inner_canopy
                    && !near(rim.center, found, SEPARATION * f.r * s)
                    && !out.iter().any(|o| {
                        (o.center[0] - rim.center[0]).hypot(o.center[1] - rim.center[1]) < f.r * s
                    })
            });
        match passed {
            Some(rim) => out.push(rim),
            None if node_covered => covered_nodes.push(full),
            None => {}
        }
    }
    Ok(Found {
        rims: out,
        covered: covered_nodes,
    })
}

/// A hidden plant's measures from its canopy cell: the canopy pixels
/// within [`REACH`] pot radii nearer its `stem` (full-res px; its rim's
/// radius `pot_radius`, when one was fitted) than any of `stems` (all the
/// frame's plants).
fn cell_measure(
    f: &Frame<'_>,
    stem: [f64; 2],
    pot_radius: Option<f64>,
    stems: &[[f64; 2]],
) -> Result<PlantDetection, DetectError> {
    let m = f.masks;
    let canopy = m.canopy.data_bytes()?;
    let (w, h) = (m.canopy.cols() as usize, m.canopy.rows() as usize);
    let (sx, sy) = f.scale;
    let s = 0.5 * (sx + sy);
    let to_work = |q: [f64; 2]| measure::full_to_work(f.scale, q);
    let c = to_work(stem);
    let others: Vec<(f64, f64)> = stems
        .iter()
        .map(|q| to_work(*q))
        .filter(|o| (o.0 - c.0).hypot(o.1 - c.1) > 1e-6)
        .collect();
    let axis = to_work(parallax::from_stem(stem, f.pp, f.k));
    let reach = REACH * f.r;
    let (x0, x1) = (
        (c.0 - reach).floor().max(0.0) as usize,
        ((c.0 + reach).ceil().max(0.0) as usize).min(w.saturating_sub(1)),
    );
    let (y0, y1) = (
        (c.1 - reach).floor().max(0.0) as usize,
        ((c.1 + reach).ceil().max(0.0) as usize).min(h.saturating_sub(1)),
    );
    // The cell: within reach, and nearer this stem than any other.
    let owns = |x: usize, y: usize| {
        let (fx, fy) = (x as f64, y as f64);
        let d2 = (fx - c.0).powi(2) + (fy - c.1).powi(2);
        d2 <= reach * reach
            && others
                .iter()
                .all(|o| (fx - o.0).powi(2) + (fy - o.1).powi(2) >= d2)
    };
    let (mut area, mut su, mut sv, mut border) = (0.0, 0.0, 0.0, false);
    // A green pot's rim is no canopy, as for the plants in their own
    // region.
    let green_rim = extent::green_rim(canopy, f.thick_canopy, (w, h), c, pot_radius.map(|r| r / s));
    let mut ext = extent::SectorExtents::new(axis, green_rim);
    for y in y0..=y1 {
        for x in x0..=x1 {
            if canopy[y * w + x] == 0 || !owns(x, y) {
                continue;
            }
            let (fx, fy) = (x as f64, y as f64);
            area += 1.0;
            su += fx;
            sv += fy;
            border |= x <= measure::EDGE
                || y <= measure::EDGE
                || x + 1 + measure::EDGE >= w
                || y + 1 + measure::EDGE >= h;
            ext.add(fx, fy);
        }
    }
    let rp = pot_radius.map_or(f.r, |r| r / s);
    let canopy_r = ext.radius().unwrap_or(rp);
    let sight = measure::RimSight::of(
        f.edges,
        (stem, c),
        pot_radius.unwrap_or(f.r * s),
        pot_radius.is_some(),
        (f.r, s),
    );
    let free = measure::free_directions(canopy, (w, h), &sight, f.params);
    let centre = if area > 0.0 {
        measure::work_to_full(f.scale, su / area, sv / area)
    } else {
        stem
    };
    let flowers =
        measure::count_flowers_in(m, (x0 as i32, y0 as i32, x1 as i32, y1 as i32), f.r, owns)?;
    let fill = (area / (std::f64::consts::PI * f.r * f.r)).min(1.0);
    // As for the plants measured from their own region (see `measure`).
    let mut confidence = 0.45 + 0.35 * fill + if pot_radius.is_some() { 0.2 } else { 0.1 };
    if border {
        confidence *= 0.8;
    }
    Ok(PlantDetection {
        center_px: stem,
        pot_radius_px: pot_radius,
        canopy_center_px: centre,
        canopy_radius_px: canopy_r * s,
        canopy_area_px: area * sx * sy,
        outline: Vec::new(),
        flowers,
        free_directions_deg: free.deg,
        free_directions_rim_seen: free.rim_seen,
        confidence: confidence.clamp(0.0, 1.0),
        clipped: border,
    })
}

#[cfg(test)]
mod tests {
    use super::super::masks;
    use super::super::synthetic::{frame, Drawn};
    use super::*;

    /// What a frame's measures share, for pots of 40 px at full
    /// resolution: the parameters, the masks (and the canopy opened as
    /// `measure_all` opens it) and the rim edges of `img`.
    struct Parts {
        params: DetectParams,
        small: opencv::core::Mat,
        /// Whether the grid searched is a pallet's pattern.
        pattern_grid: bool,
        masks: Masks,
        thick: Vec<u8>,
        edges: pot::RimEdges,
    }

    impl Parts {
        fn of(img: &opencv::core::Mat) -> Self {
            let params = DetectParams {
                pot_radius_px: Some(40.0),
                ..Default::default()
            };
            let mut masks = masks::compute(img, &params).unwrap();
            masks.set_pot_radius(40.0).unwrap();
            let mut edges = pot::RimEdges::default();
            edges.update(img, 40.0).unwrap();
            let thick = masks::morph(
                &masks.canopy,
                opencv::imgproc::MORPH_OPEN,
                extent::THIN_RADIUS_PX,
            )
            .unwrap()
            .data_bytes()
            .unwrap()
            .to_vec();
            Parts {
                params,
                small: img.clone(),
                pattern_grid: false,
                masks,
                thick,
                edges,
            }
        }

        /// The frame, its principal point at `pp` and no parallax.
        fn frame(&self, pp: [f64; 2]) -> Frame<'_> {
            Frame {
                edges: &self.edges,
                small: &self.small,
                masks: &self.masks,
                thick_canopy: &self.thick,
                r: 40.0,
                scale: (1.0, 1.0),
                pp,
                k: 0.0,
                params: &self.params,
                pattern_grid: self.pattern_grid,
            }
        }
    }

    /// A drawn plant without flowers.
    fn plant(c: (i32, i32), pot_r: i32, canopy_r: i32, leaves: i32, phase: f64) -> Drawn {
        Drawn {
            c,
            pot_r,
            canopy_r,
            leaves,
            flowers: 0,
            phase,
        }
    }

    /// A plant at (150, 150) and, at the next node (262, 150), a disc of
    /// soil of radius `soil_r` px with no rim to fit (its edge blurred into
    /// the bench).
    fn soil_beside_a_plant(soil_r: i32) -> opencv::core::Mat {
        use opencv::core::{Point, Scalar, Size};
        use opencv::imgproc;
        let found = plant((150, 150), 40, 95, 11, 0.3);
        let mut img = frame(420, 300, &[found], &[]).unwrap();
        let soil = Scalar::new(30.0, 50.0, 75.0, 0.0);
        imgproc::circle(
            &mut img,
            Point::new(262, 150),
            soil_r,
            soil,
            -1,
            imgproc::LINE_8,
            0,
        )
        .unwrap();
        let mut out = opencv::core::Mat::default();
        imgproc::gaussian_blur(&img, &mut out, Size::new(9, 9), 3.0, 3.0, 0).unwrap();
        out
    }

    /// A green leaf (an ellipse of half-axes `axes`) `d` px from (262,
    /// 150) at angle `a` (radians), its long axis along `a`.
    fn leaf_by_the_node(img: &mut opencv::core::Mat, a: f64, d: f64, axes: (i32, i32)) {
        leaf_at(img, (262, 150), a, d, axes);
    }

    /// A green leaf (an ellipse of half-axes `axes`) `d` px from `from` at
    /// angle `a` (radians), its long axis along `a`.
    fn leaf_at(img: &mut opencv::core::Mat, from: (i32, i32), a: f64, d: f64, axes: (i32, i32)) {
        use opencv::core::{Point, Scalar, Size};
        let c = Point::new(from.0 + (a.cos() * d) as i32, from.1 + (a.sin() * d) as i32);
        let green = Scalar::new(40.0, 135.0, 50.0, 0.0);
        opencv::imgproc::ellipse(
            img,
            c,
            Size::new(axes.0, axes.1),
            a.to_degrees(),
            0.0,
            360.0,
            green,
            -1,
            opencv::imgproc::LINE_8,
            0,
        )
        .unwrap();
    }

    /// The canopy's share of the disc of radius `rr` (px) about the node
    /// at (262, 150) in `parts`' masks.
    fn canopy_share_at_node(parts: &Parts, rr: f64) -> f64 {
        canopy_share_at(parts, (262.0, 150.0), rr)
    }

    /// The canopy's share of the disc of radius `rr` (px) about `c` in
    /// `parts`' masks.
    fn canopy_share_at(parts: &Parts, c: (f64, f64), rr: f64) -> f64 {
        let m = &parts.masks;
        let (w, h) = (m.canopy.cols() as usize, m.canopy.rows() as usize);
        let canopy = m.canopy.data_bytes().unwrap();
        pot::disc_share(w, h, c, rr, |i| canopy[i] != 0)
    }

    /// The square grid of 112 px through (150, 150).
    fn node_grid() -> Lattice {
        Lattice {
            origin: [150.0, 150.0],
            a: [112.0, 0.0],
            b: [0.0, 112.0],
            inliers: 5,
        }
    }

    #[test]
    fn a_rim_beside_a_large_canopy_is_a_plant_once() {
        let big = plant((150, 150), 40, 120, 11, 0.3);
        let small = plant((262, 150), 40, 34, 7, 0.0);
        let img = frame(400, 300, &[big, small], &[]).unwrap();
        let parts = Parts::of(&img);
        let circles = pot::rim_candidates(&img, 40.0).unwrap();
        let f = parts.frame([199.5, 149.5]);
        let got = under_canopy(&f, &circles, None, &[[150.0, 150.0]]).unwrap();
        assert_eq!(got.len(), 1, "{got:?}");
        let p = &got[0];
        assert!(
            (p.center_px[0] - 262.0).abs() < 2.0 && (p.center_px[1] - 150.0).abs() < 2.0,
            "{p:?}"
        );
        assert!(p.pot_radius_px.is_some() && p.canopy_area_px > 0.0);
        // Found already: not again.
        let none = under_canopy(&f, &circles, None, &[[150.0, 150.0], [262.0, 150.0]]).unwrap();
        assert!(none.is_empty(), "{none:?}");
    }

    #[test]
    fn a_grid_node_under_closed_canopy_is_a_plant_without_a_rim() {
        // A plant found at (150, 150), and a second whose pot (too small
        // for a 40 px rim) lies wholly under its leaves at the next node.
        let found = plant((150, 150), 40, 95, 11, 0.3);
        let hidden = plant((262, 150), 6, 90, 9, 0.1);
        let img = frame(420, 300, &[found, hidden], &[]).unwrap();
        let parts = Parts::of(&img);
        let f = parts.frame([209.5, 149.5]);
        let grid = node_grid();
        let got = under_canopy(&f, &[], Some(&grid), &[[150.0, 150.0]]).unwrap();
        assert_eq!(got.len(), 1, "{got:?}");
        let p = &got[0];
        assert_eq!(p.center_px, [262.0, 150.0]);
        assert!(p.pot_radius_px.is_none() && p.canopy_area_px > 0.0, "{p:?}");
        // Without the grid, or with the node's plant found, nothing.
        assert!(under_canopy(&f, &[], None, &[[150.0, 150.0]])
            .unwrap()
            .is_empty());
        let both = [[150.0, 150.0], [262.0, 150.0]];
        assert!(under_canopy(&f, &[], Some(&grid), &both)
            .unwrap()
            .is_empty());
    }

    #[test]
    fn a_pattern_node_with_bare_soil_in_the_middle_and_leaves_about_it_is_a_plant() {
        // Soil at the next node of the pallet's pattern with leaves all
        // about it but none over its middle (the node off its pot's crown,
        // as a grid is by its own error).
        let mut img = soil_beside_a_plant(30);
        for k in 0..5 {
            let a = 0.4 + f64::from(k) * std::f64::consts::TAU / 5.0;
            leaf_by_the_node(&mut img, a, 27.0, (9, 14));
        }
        let grid = node_grid();
        let mut parts = Parts::of(&img);
        parts.pattern_grid = true;
        // Too little canopy over the middle for a rim test, enough over
        // the disc for the planted rule.
        let share = |rr: f64| canopy_share_at_node(&parts, rr);
        let (inner, disc) = (share(0.5 * 40.0), share(COVERED_RADIUS * 40.0));
        assert!(inner <= FROM_NODE.inner_canopy, "inner share {inner}");
        assert!(
            (PLANTED_CANOPY..COVERED_SHARE).contains(&disc),
            "disc share {disc}"
        );
        let f = parts.frame([209.5, 149.5]);
        let got = under_canopy(&f, &[], Some(&grid), &[[150.0, 150.0]]).unwrap();
        assert_eq!(got.len(), 1, "{got:?}");
        assert_eq!(got[0].center_px, [262.0, 150.0]);
        // A grid fitted freely keeps the middle's test.
        parts.pattern_grid = false;
        let f = parts.frame([209.5, 149.5]);
        assert!(under_canopy(&f, &[], Some(&grid), &[[150.0, 150.0]])
            .unwrap()
            .is_empty());
    }

    #[test]
    fn a_grid_node_of_soil_and_leaves_is_a_plant_and_bare_soil_is_not() {
        // A plant found at (150, 150); at the next node a patch of soil
        // with no rim to fit (smaller than the pots' rims, its edge blurred
        // into the bench), with or without three leaves over part of it.
        let draw = |leaves: bool| {
            let mut img = soil_beside_a_plant(27);
            if leaves {
                for a in [0.2f64, 2.3, 4.4] {
                    leaf_by_the_node(&mut img, a, 16.0, (17, 8));
                }
            }
            img
        };
        let grid = node_grid();
        // The grid is the pallet's pattern.
        let mut parts = Parts::of(&draw(true));
        parts.pattern_grid = true;
        let share = canopy_share_at_node(&parts, COVERED_RADIUS * 40.0);
        // Under the covered share (the rule before), over the planted one.
        assert!(
            (PLANTED_CANOPY..COVERED_SHARE).contains(&share),
            "canopy share {share}"
        );
        let f = parts.frame([209.5, 149.5]);
        let got = under_canopy(&f, &[], Some(&grid), &[[150.0, 150.0]]).unwrap();
        assert_eq!(got.len(), 1, "{got:?}");
        assert_eq!(got[0].center_px, [262.0, 150.0]);
        assert!(got[0].pot_radius_px.is_none(), "{got:?}");
        // A grid fitted freely (no pattern known) is not sure enough.
        parts.pattern_grid = false;
        let f = parts.frame([209.5, 149.5]);
        let got = under_canopy(&f, &[], Some(&grid), &[[150.0, 150.0]]).unwrap();
        assert!(got.is_empty(), "{got:?}");
        // The same soil without its leaves: an empty pot, no plant.
        let mut parts = Parts::of(&draw(false));
        parts.pattern_grid = true;
        let f = parts.frame([209.5, 149.5]);
        let got = under_canopy(&f, &[], Some(&grid), &[[150.0, 150.0]]).unwrap();
        assert!(got.is_empty(), "{got:?}");
    }

    #[test]
    fn a_rim_cut_by_the_frame_edge_is_a_plant_with_less_of_its_middle_in_leaves() {
        // A plant found at (100, 150), and a pot of 40 px with a leaf over
        // part of its middle, centred on the frame's top edge (y = 4)
        // or, the same, in the middle of the frame (y = 150).
        let draw = |y: i32| {
            let found = plant((100, 150), 40, 95, 11, 0.3);
            let mut img = frame(420, 300, &[found], &[(300, y, 40)]).unwrap();
            leaf_at(&mut img, (300, y), 1.4, 14.0, (12, 6));
            img
        };
        let at = |y: i32| {
            let parts = Parts::of(&draw(y));
            let share = canopy_share_at(&parts, (300.0, f64::from(y)), 20.0);
            let f = parts.frame([209.5, 149.5]);
            let circle = [(300.0, f64::from(y), 40.0)];
            let got = under_canopy(&f, &circle, None, &[[100.0, 150.0]]).unwrap();
            (share, got)
        };
        // At the edge: the middle in view is 12-40 % leaves, and the rim
        // (half of it in the frame) is a plant.
        let (share, got) = at(4);
        assert!(
            (0.12..=FROM_CIRCLE.inner_canopy).contains(&share),
            "share {share}"
        );
        assert_eq!(got.len(), 1, "{got:?}");
        let p = &got[0];
        assert!(
            (p.center_px[0] - 300.0).abs() < 3.0 && (p.center_px[1] - 4.0).abs() < 3.0,
            "{p:?}"
        );
        assert!(p.pot_radius_px.is_some(), "{p:?}");
        // In the frame, the same middle is too bare for a plant's crown.
        let (share, got) = at(150);
        assert!(share <= FROM_CIRCLE.inner_canopy, "share {share}");
        assert!(got.is_empty(), "{got:?}");
    }
}
