//! The pot grid as a prior on the stems (see [`Lattice`]): when a grid
//! fitted to the rim-fitted stems, or through all of them, is believed,
//! and how far it moves the stems the canopy placed.

use super::lattice::{self, Lattice};
use super::masks::Masks;
use super::measure::{trusted, upper_median};
use super::{pot, DetectError};

/// The stems within this many rim radii of a node are the ones the grid's
/// agreement tests judge. Until 2026-12-21 it was also how far a
/// canopy-placed stem moved to a node (now [`NODE_SNAP`]): nodes predict
/// stems better than the canopy (in a Python replay over the fixtures and
/// seven other sets, 0.30 -> 0.19 pot radii at the median over the 219
/// stems within 1.3 radii of one); of 0.9-1.5, 1.2 did best then. With the
/// grid's nodes as candidates for hidden plants and the agreement test, on
/// the fixtures, five standard and five held-out seeds: recall 0.921 ->
/// 0.927, 0.896 -> 0.911 and 0.888 -> 0.890; precision 0.948 -> 0.951,
/// 0.931 -> 0.933 and 0.959 -> 0.956; centre medians 7.6 -> 7.2, 8.6 ->
/// 8.2 and 6.5 -> 5.8 mm.
pub(super) const LATTICE_SNAP: f64 = 1.2;

/// How far (rim radii) a canopy-placed stem may be from a node and still
/// move to it ([`LATTICE_SNAP`] until 2026-12-21). With the grids through
/// the stems and the plants at covered nodes, a stem 1.2-1.8 radii off is
/// more often a plant placed off its pot than a plant between nodes: 1.8
/// against 1.2, on the fixtures / standard / held-out seeds / 1280 x 960
/// standard seeds, recall +0 / +3 / +2 / -3 for false plants 0 / -5 / -3 /
/// -2 (1.5: +0 / +3 / +2 / -2 for 0 / -3 / -2 / -2; 2.2: standard recall
/// 2 lower than 1.8).
pub(super) const NODE_SNAP: f64 = 1.8;

/// A grid whose nodes sit, on the median, farther than this many rim radii
/// from the canopy-placed stems near them is off as a whole. At 0.6 the
/// brassica tray of `../shared/real-images` put a row of plants out of
/// their cells; at 0.5 none, and the renders lose nothing against no test
/// (0.35 cost 0.003-0.004 of recall on the fixtures and five seeds).
const GRID_BIAS_MAX: f64 = 0.5;

/// Whether the canopy-placed stems within [`LATTICE_SNAP`] of a node agree
/// with `grid`: their offsets to the nodes have, per axis, a median under
/// [`GRID_BIAS_MAX`] rim radii and, in length, a median under
/// [`GRID_SPREAD_MAX`] (with fewer than three such stems it is not
/// questioned). Anchors biased in one direction (the square cells of a
/// real tray, where rims fit to a cell's side) put every node of the rows
/// beyond them off by the same amount; on a pallet the stems' own errors
/// point every way.
pub(super) fn grid_agrees(grid: &Lattice, stems: &[Stem], r_frame: f64) -> bool {
    let offsets: Vec<[f64; 2]> = stems
        .iter()
        .filter(|st| st.1.is_none())
        .map(|st| {
            let q = grid.nearest_node(st.0);
            [q[0] - st.0[0], q[1] - st.0[1]]
        })
        .filter(|d| d[0].hypot(d[1]) <= LATTICE_SNAP * r_frame)
        .collect();
    if offsets.len() < 3 {
        return true;
    }
    let median = |v: Vec<f64>| upper_median(&mut { v });
    let bias = median(offsets.iter().map(|d| d[0]).collect())
        .hypot(median(offsets.iter().map(|d| d[1]).collect()));
    let spread = median(offsets.iter().map(|d| d[0].hypot(d[1])).collect());
    bias <= GRID_BIAS_MAX * r_frame && spread <= GRID_SPREAD_MAX * r_frame
}

/// A grid whose nodes sit, on the median, farther than this many rim radii
/// from the canopy-placed stems near them does not explain them: on the
/// real brassica tray, given a pot radius of 30 px, a grid skewed to the
/// tray's uneven cells (65-77 px apart) passed the bias test and moved
/// stems out of their cells; at 0.8 no given radius of 30-35 px does, and
/// the renders score as without the test (at 0.7 the held-out centre
/// median rose 5.8 -> 6.3 mm; at 1.0 the tray failed).
const GRID_SPREAD_MAX: f64 = 0.8;

/// A grid through stems mostly placed from their canopies needs this many
/// of them on it, and this share of those it was fitted to (a pallet's
/// grid holds nearly every pot; a chance lattice through scattered stems
/// holds some)...
const STEM_GRID_MIN_INLIERS: usize = 5;
const STEM_GRID_MIN_SHARE: f64 = 0.7;
/// ... and the stems within [`LATTICE_SNAP`] of a node must lie, on the
/// median, within this many rim radii of it. Canopy-placed stems are off
/// by about a fifth of a pitch each, but a least-squares lattice through
/// ten of them is off by much less; where they scatter more than this about
/// it, the pots are not on one grid (mixed pallets). Measured on the
/// fixtures, five standard and five held-out seeds against no such grid:
/// recall +1 / +7 / +3 plants, false plants 0 / -2 / +1, centre median
/// 7.15 -> 6.78 / 7.69 -> 6.95 / 5.51 -> 5.47 mm; at 0.35 or without the
/// share, precision fell on one look; at 0.2 the centre gain halved.
pub(super) const STEM_GRID_SPREAD_MAX: f64 = 0.25;

/// A grid through the stems that explains them only within this many rim
/// radii (dense pallets, whose canopy-placed stems are off by 0.4 rim
/// radii on the median) moves no stem but is searched for hidden plants
/// at its nodes (see [`super::hidden`]): recall +3 / +2 / +3 plants on the
/// fixtures / standard / held-out seeds for false plants +1 / +1 / 0
/// (dense pallets 0.786 -> 0.803); at 0.45, +3 / +4 / +3 for +1 / +5 / 0.
pub(super) const SEARCH_GRID_SPREAD_MAX: f64 = 0.35;

/// The pot grid through all the `stems` (see [`Lattice::fit`]), for frames
/// whose rim-fitted stems are too few for one, with [`STEM_GRID_MIN_INLIERS`]
/// stems on it and [`STEM_GRID_MIN_SHARE`] of those tried, and its spread:
/// the median distance (rim radii of `r_frame` px) to its nodes of the
/// stems within [`LATTICE_SNAP`] of one (see [`STEM_GRID_SPREAD_MAX`]).
pub(super) fn grid_through_stems(stems: &[Stem], r_frame: f64) -> Option<(Lattice, f64)> {
    let pts: Vec<[f64; 2]> = stems.iter().map(|st| st.0).collect();
    let tried = pts.len().min(lattice::MAX_ANCHORS);
    let grid = Lattice::fit(&pts, r_frame)?;
    if grid.inliers < STEM_GRID_MIN_INLIERS
        || (grid.inliers as f64) < STEM_GRID_MIN_SHARE * tried as f64
    {
        return None;
    }
    let (n, spread) = spread_near_nodes(&grid, &pts, r_frame);
    (n >= 3).then_some((grid, spread / r_frame))
}

/// How many of `pts` (px) lie within [`LATTICE_SNAP`] rim radii (`r_frame`
/// px) of a node of `grid`, and the median of their distances to it (px;
/// infinite when none do).
fn spread_near_nodes(grid: &Lattice, pts: &[[f64; 2]], r_frame: f64) -> (usize, f64) {
    let mut near: Vec<f64> = pts
        .iter()
        .map(|p| {
            let q = grid.nearest_node(*p);
            pot::dist(q[0] - p[0], q[1] - p[1])
        })
        .filter(|d| *d <= LATTICE_SNAP * r_frame)
        .collect();
    match near.len() {
        0 => (0, f64::INFINITY),
        n => (n, upper_median(&mut near)),
    }
}

/// A grid of a known basis (see [`Lattice::fit_to_basis`]) needs this many
/// stems on it, and this share of the frame's stems.
const BASIS_GRID_MIN_INLIERS: usize = 3;
const BASIS_GRID_MIN_SHARE: f64 = 0.6;

/// A rim-fitted stem farther than this many pitches from its node of a
/// grid from the pallet's pattern is not believed. Under closed canopies
/// few rims show, and the fits there are mostly leaf edges: on dense
/// pallets they were 20-38 mm off at the median, against 2-5 mm for the
/// rims of other layouts.
const RIM_OFF_NODE: f64 = 0.22;

/// Whether stem `c` (px) lies off its node of `grid` (see [`RIM_OFF_NODE`]).
pub(super) fn off_node(grid: &Lattice, c: [f64; 2]) -> bool {
    let q = grid.nearest_node(c);
    pot::dist(q[0] - c[0], q[1] - c[1]) > RIM_OFF_NODE * grid.pitch()
}

/// The pot grid of the frame (`frame` px, width and height) from the
/// known bases of the pallets' grids (`bases`, px; see [`crate::pallet`])
/// through all the `stems`, rim-fitted or placed: of the bases, the one
/// with the most stems on it less [`EMPTY_NODE_COST`] per node without one
/// (then the closest, against the side of its cell), when it holds
/// [`BASIS_GRID_MIN_INLIERS`] of them and [`BASIS_GRID_MIN_SHARE`] of all.
///
/// Where the camera gives the patterns this grid comes first, before the
/// lattice fitted to the rims alone: that one, free in shape, can take a
/// wrong lattice (on a held-out mixed pallet, one at 60 degrees through six
/// rims of a square grid, nodes 100 px off across the frame). First only
/// where the rims fit no grid (2026-12-22, b871eb6), against first
/// everywhere, on the fixtures / five standard / five held-out seeds /
/// three 1280 x 960 standard / three held-out ones: misses and false plants
/// 14 / 31 / 59 / 30 / 18 -> 11 / 19 / 54 / 27 / 16. Counting a
/// rim-fitted stem as three placed ones in the vote (they are 1-3 px off
/// where right) did worse: 16 / 24 / 54 / 25 / 16; as ten, worse still.
///
/// The basis is taken as the camera gives it, not rescaled to the stems:
/// through the pallet's pattern over the whole frame it is within 0-2 % of
/// the lattice through the true pots, and a scale fitted to canopy-placed
/// stems moved the nodes more than it mended (on the fixtures, five
/// standard and five held-out seeds, +-6 %: centre medians 6.4 -> 7.4,
/// 6.6 -> 6.8 and 5.3 -> 5.6 mm for misses and false plants 18 -> 15, 52 ->
/// 62 and 71 -> 61). Nor is it fitted to the canopies' centres with their
/// magnification as the frame's parallax: false plants and misses rose to
/// 15 / 71 / 78 and the offset of the whole grid stayed (10-40 px on dense
/// pallets, from the stems' own errors of about 30 px, averaged over 6-10).
pub(super) fn grid_from_bases(
    stems: &[Stem],
    bases: &[[[f64; 2]; 2]],
    r_frame: f64,
    frame: [f64; 2],
) -> Option<Lattice> {
    let pts: Vec<[f64; 2]> = stems.iter().map(|st| st.0).collect();
    let mut best: Option<((f64, f64), Lattice)> = None;
    for [a, b] in bases {
        let Some(g) = Lattice::fit_to_basis(&pts, (*a, *b)) else {
            continue;
        };
        let (_, spread) = spread_near_nodes(&g, &pts, r_frame);
        // A finer grid lies nearer any point: its spread is judged against
        // the side of its cell.
        let cell = lattice::cross(g.a, g.b).abs().sqrt();
        let empty = empty_nodes(&g, &pts, r_frame, frame);
        let score = (
            g.inliers as f64 - EMPTY_NODE_COST * empty as f64,
            -spread / cell,
        );
        if best.is_none_or(|(sc, _)| score.0 > sc.0 || (score.0 == sc.0 && score.1 > sc.1)) {
            best = Some((score, g));
        }
    }
    let (_, g) = best?;
    (g.inliers >= BASIS_GRID_MIN_INLIERS
        && g.inliers as f64 >= BASIS_GRID_MIN_SHARE * stems.len() as f64)
        .then_some(g)
}

/// What a node of a pallet's pattern with no stem near it costs the
/// pattern, in stems on it (see [`grid_from_bases`]). A finer pattern lies
/// near more of the stems a canopy placed off their pots (on a dense
/// held-out pallet of a 176 mm square grid, the 140 x 160 mm offset rows
/// held more of them, and its nodes put eight false plants between the
/// pots), but it leaves nodes empty that the pallet's own pattern does
/// not. Against no cost, on the fixtures / five standard / five held-out
/// seeds / three unseen seeds (standard 300 and 301, held-out 300) /
/// 1280 x 960 held-out seeds 32 and 42: plants found 311 / 1678 / 1622 /
/// 1004 / 689 -> 313 / 1679 / 1630 / 1009 / 691, false plants 4 / 35 / 39
/// / 32 / 12 -> 3 / 34 / 25 / 20 / 9; the 1280 x 960 standard seeds
/// unchanged. 0.5 gained less on the held-out seeds (1628 found, 29
/// false), 1.0 lost 4 plants on the unseen standard ones and 1.25 three
/// on the five standard ones.
const EMPTY_NODE_COST: f64 = 0.75;

/// The nodes of `grid` at least a rim radius (`r_frame` px) inside a
/// frame of `frame` px (width, height) with none of `pts` within
/// [`lattice::GATHER_TOL`] of them: pots the grid puts where no plant was
/// seen.
fn empty_nodes(grid: &Lattice, pts: &[[f64; 2]], r_frame: f64, frame: [f64; 2]) -> usize {
    let tol = lattice::GATHER_TOL * grid.pitch();
    grid.nodes_within(frame[0], frame[1], -r_frame)
        .iter()
        .filter(|q| {
            !pts.iter()
                .any(|p| pot::dist(p[0] - q[0], p[1] - q[1]) < tol)
        })
        .count()
}

/// A stem point (full-res px) and its rim's radius when one was fitted.
pub(super) type Stem = ([f64; 2], Option<f64>);

/// Where the pot grid puts a stem the canopy placed at `c` (full-res px):
/// the nearest node of `grid`, when it is within [`NODE_SNAP`] rim radii
/// and no rim-fitted stem (`anchors`) holds it; there the rim is looked for
/// once more under the trust rule. `None` leaves the stem where it is.
pub(super) fn stem_on_grid(
    grid: &Lattice,
    c: [f64; 2],
    anchors: &[[f64; 2]],
    (edges, m, r_frame, scale): (&pot::RimEdges, &Masks, f64, (f64, f64)),
) -> Result<Option<Stem>, DetectError> {
    let node = grid.nearest_node(c);
    let dist = |p: [f64; 2]| (p[0] - node[0]).hypot(p[1] - node[1]);
    if dist(c) > NODE_SNAP * r_frame || anchors.iter().any(|&q| dist(q) < 0.5 * grid.pitch()) {
        return Ok(None);
    }
    Ok(Some(
        match pot::refine_centre(edges, m, node, r_frame, scale)?
            .filter(|f| trusted(f, node, r_frame))
        {
            Some(f) => (f.center, Some(f.radius)),
            None => (node, None),
        },
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::detect::DetectParams;

    /// A square pallet grid of 180 px pitch with 60 px pots.
    fn pallet_grid() -> Lattice {
        let anchors = [
            [100.0, 100.0],
            [280.0, 100.0],
            [460.0, 100.0],
            [100.0, 280.0],
            [460.0, 280.0],
        ];
        Lattice::fit(&anchors, 60.0).expect("a grid")
    }

    #[test]
    fn a_placed_stem_moves_to_a_free_node_up_to_the_snap_distance() {
        // A bare bench (no rim to find at the node), a grid of 200 px.
        let img = crate::detect::synthetic::frame(400, 300, &[], &[]).unwrap();
        let params = DetectParams {
            pot_radius_px: Some(40.0),
            ..Default::default()
        };
        let mut m = crate::detect::masks::compute(&img, &params).unwrap();
        m.set_pot_radius(40.0).unwrap();
        let mut edges = pot::RimEdges::default();
        edges.update(&img, 40.0).unwrap();
        let grid = Lattice {
            origin: [200.0, 150.0],
            a: [200.0, 0.0],
            b: [0.0, 200.0],
            inliers: 5,
        };
        let frame = (&edges, &m, 40.0, (1.0, 1.0));
        let at =
            |c: [f64; 2], anchors: &[[f64; 2]]| stem_on_grid(&grid, c, anchors, frame).unwrap();
        // 1.5 rim radii off: to the node, with no rim.
        assert_eq!(at([260.0, 150.0], &[]), Some(([200.0, 150.0], None)));
        // Just inside and beyond NODE_SNAP radii: moved, then left.
        let inside = [200.0 + (NODE_SNAP - 0.05) * 40.0, 150.0];
        assert!(at(inside, &[]).is_some());
        let beyond = [200.0, 150.0 + (NODE_SNAP + 0.05) * 40.0];
        assert_eq!(at(beyond, &[]), None);
        // A node a rim-fitted stem holds takes no other.
        assert_eq!(at([260.0, 150.0], &[[205.0, 148.0]]), None);
    }

    #[test]
    fn stems_on_a_pallet_grid_give_one_without_rims_and_scattered_ones_do_not() {
        // Nine canopy-placed stems of a 180 px grid, each off its node by
        // 8-14 px (rim radius 60 px): a grid, close to the true one.
        let offs = [
            [8.0, -6.0],
            [-9.0, 5.0],
            [4.0, 11.0],
            [-12.0, -3.0],
            [6.0, 9.0],
            [10.0, -7.0],
            [-5.0, -12.0],
            [11.0, 4.0],
            [-7.0, 8.0],
        ];
        let stems: Vec<Stem> = (0..9)
            .map(|k| {
                let (i, j) = ((k % 3) as f64, (k / 3) as f64);
                let o = offs[k];
                ([100.0 + 180.0 * i + o[0], 90.0 + 180.0 * j + o[1]], None)
            })
            .collect();
        let (g, spread) = grid_through_stems(&stems, 60.0).expect("a grid through the stems");
        assert!(spread <= STEM_GRID_SPREAD_MAX, "spread {spread}");
        let q = g.nearest_node([280.0, 270.0]);
        assert!((q[0] - 280.0).hypot(q[1] - 270.0) < 10.0, "{q:?}");
        assert!((g.pitch() - 180.0).abs() < 8.0, "pitch {}", g.pitch());
        // Stems off their nodes by 0.6 rim radii, every way: no grid
        // explains them closely enough, even to search it.
        let loose: Vec<Stem> = (0..9)
            .map(|k| {
                let (i, j) = ((k % 3) as f64, (k / 3) as f64);
                let a = 2.4 * k as f64;
                let o = [36.0 * a.cos(), 36.0 * a.sin()];
                ([100.0 + 180.0 * i + o[0], 90.0 + 180.0 * j + o[1]], None)
            })
            .collect();
        let lg = grid_through_stems(&loose, 60.0);
        assert!(
            lg.is_none_or(|(_, spread)| spread > SEARCH_GRID_SPREAD_MAX),
            "{lg:?}"
        );
        // Four stems are too few.
        assert!(grid_through_stems(&stems[..4], 60.0).is_none());
    }

    #[test]
    fn the_pallets_pattern_is_told_from_the_others_by_its_stems() {
        // Canopy-placed stems of a 176 px square grid, 15-25 px off their
        // nodes, one rim-fitted; the bases of three patterns offered.
        let offs = [
            [15.0, -10.0],
            [-18.0, 12.0],
            [10.0, 20.0],
            [-22.0, -8.0],
            [12.0, 16.0],
            [20.0, -14.0],
            [-9.0, -21.0],
        ];
        let stems: Vec<Stem> = (0..7)
            .map(|k| {
                let (i, j) = ((k % 4) as f64, (k / 4) as f64);
                let o = offs[k];
                let c = [90.0 + 176.0 * i + o[0], 100.0 + 176.0 * j + o[1]];
                (c, (k == 3).then_some(66.0))
            })
            .collect();
        let square = [[176.0, 0.0], [0.0, 176.0]];
        let larger = [[190.0, 0.0], [0.0, 190.0]];
        let offset_rows = [[140.0, 80.0], [0.0, 160.0]];
        let g = grid_from_bases(&stems, &[offset_rows, larger, square], 66.0, [800.0, 600.0])
            .expect("a grid from the square pattern");
        assert!((g.pitch() - 176.0).abs() < 1e-6, "pitch {}", g.pitch());
        for (i, j) in [(0.0, 0.0), (3.0, 1.0), (1.0, 2.0)] {
            let p = [90.0 + 176.0 * i, 100.0 + 176.0 * j];
            let q = g.nearest_node(p);
            assert!((q[0] - p[0]).hypot(q[1] - p[1]) < 15.0, "{q:?} vs {p:?}");
        }
        // A rim fitted off its node is not believed; one on it is.
        assert!(off_node(&g, [90.0 + 176.0 + 50.0, 100.0]));
        assert!(!off_node(&g, [90.0 + 176.0 + 8.0, 100.0 - 6.0]));
        // Stems scattered off every node of every offered basis: no grid.
        let scattered: Vec<Stem> = (0..7)
            .map(|k| {
                let t = 2.4 * k as f64;
                (
                    [400.0 + 90.0 * k as f64 * t.cos(), 300.0 + 70.0 * t.sin()],
                    None,
                )
            })
            .collect();
        let none = grid_from_bases(&scattered, &[square], 66.0, [800.0, 600.0]);
        assert!(none.is_none(), "{none:?}");
        // No bases (no camera): no grid.
        assert!(grid_from_bases(&stems, &[], 66.0, [800.0, 600.0]).is_none());
    }

    #[test]
    fn a_finer_pattern_that_leaves_its_nodes_empty_loses_to_the_pallets_own() {
        // Twelve stems on the 180 px square pattern of an 800 x 600 frame
        // (pots of 66 px), a few px off their nodes, and two placed half
        // way between two of them: the 90 px square holds all fourteen,
        // the 180 px one twelve, but 21 of the finer one's 35 nodes in
        // the frame have no stem.
        let mut stems: Vec<Stem> = Vec::new();
        for j in 0..3 {
            for i in 0..4 {
                let k = (3 * j + i) as f64;
                let c = [
                    130.0 + 180.0 * f64::from(i) + (k * 1.7).sin() * 6.0,
                    120.0 + 180.0 * f64::from(j) + (k * 2.3).cos() * 6.0,
                ];
                stems.push((c, None));
            }
        }
        stems.push(([220.0, 118.0], None));
        stems.push(([402.0, 300.0], None));
        let coarse = [[180.0, 0.0], [0.0, 180.0]];
        let fine = [[90.0, 0.0], [0.0, 90.0]];
        let frame = [800.0, 600.0];
        let fine_only = grid_from_bases(&stems, &[fine], 66.0, frame).expect("a grid");
        assert_eq!(fine_only.inliers, 14);
        let pts: Vec<[f64; 2]> = stems.iter().map(|st| st.0).collect();
        assert_eq!(empty_nodes(&fine_only, &pts, 66.0, frame), 21);
        let g = grid_from_bases(&stems, &[fine, coarse], 66.0, frame).expect("a grid");
        assert!((g.pitch() - 180.0).abs() < 1e-6, "pitch {}", g.pitch());
        assert_eq!(g.inliers, 12);
        assert_eq!(empty_nodes(&g, &pts, 66.0, frame), 0);
    }

    #[test]
    fn grid_agrees_unless_its_nodes_are_off_or_scattered() {
        let grid = pallet_grid();
        // Canopy-placed stems off their nodes every way: the grid holds.
        let scattered: Vec<Stem> = [
            [300.0, 290.0],
            [270.0, 460.0],
            [95.0, 470.0],
            [470.0, 450.0],
        ]
        .iter()
        .map(|&c| (c, None))
        .collect();
        assert!(grid_agrees(&grid, &scattered, 60.0));
        // All 35 px below their nodes (0.58 rim radii): the grid is off.
        let shifted: Vec<Stem> = [[280.0, 315.0], [100.0, 495.0], [280.0, 495.0]]
            .iter()
            .map(|&c| (c, None))
            .collect();
        assert!(!grid_agrees(&grid, &shifted, 60.0));
        // Off their nodes every way by most of a rim radius: the grid does
        // not explain them (a grid at the wrong pitch or skew).
        let spread: Vec<Stem> = [
            [335.0, 280.0],
            [225.0, 280.0],
            [280.0, 335.0],
            [280.0, 225.0],
        ]
        .iter()
        .map(|&c| (c, None))
        .collect();
        assert!(!grid_agrees(&grid, &spread, 60.0));
        // Rim-fitted stems and fewer than three canopy-placed ones are not
        // a vote.
        let few: Vec<Stem> = vec![([280.0, 315.0], None), ([100.0, 495.0], Some(60.0))];
        assert!(grid_agrees(&grid, &few, 60.0));
    }
}
