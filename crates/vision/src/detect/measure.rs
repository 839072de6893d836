//! Per-plant measures from the segmentation: canopy area, centre, outline,
//! radius from the stem point, flowers, free directions, confidence.

use std::cmp::Ordering;

use opencv::core::{self, Mat, Point, Rect, Vector};
use opencv::imgproc;
use opencv::prelude::*;

use super::grid_prior::{
    self, grid_agrees, grid_from_bases, grid_through_stems, stem_on_grid, Stem,
    SEARCH_GRID_SPREAD_MAX, STEM_GRID_SPREAD_MAX,
};
use super::lattice::Lattice;
use super::masks::Masks;
use super::segment::Segmentation;
use super::{extent, hidden, masks, parallax, pot};
use super::{DetectError, DetectParams, PlantDetection};

/// Working pixels at the frame's edge where the mask's morphology (zero
/// outside the frame) may have eaten the canopy: a region this close to the
/// edge is cut by it.
pub(crate) const EDGE: usize = 2;

/// Rim fits farther than this many rim radii from the canopy's stem guess
/// need [`RIM_STRONG_SUPPORT`].
const RIM_SHIFT_TRUST: f64 = 0.4;
/// Supporting edge points per pixel of circumference that make a far rim
/// fit believable.
const RIM_STRONG_SUPPORT: f64 = 0.48;

/// Angular sectors used for the canopy extent and the free directions.
pub const SECTORS: usize = 72;

#[derive(Default, Clone)]
struct Acc {
    area: f64,
    sx: f64,
    sy: f64,
    x0: i32,
    y0: i32,
    x1: i32,
    y1: i32,
    border: bool,
}

impl Acc {
    /// No pixel yet: an empty bounding box.
    fn empty() -> Self {
        Acc {
            x0: i32::MAX,
            y0: i32::MAX,
            x1: -1,
            y1: -1,
            ..Default::default()
        }
    }
}

/// Measure every seeded region, then add the plants under a neighbour's
/// canopy found from the rim candidates `circles` (see [`hidden`]) in the
/// working-resolution frame `small`. `r` is
/// the pot radius (working px) and `(sx, sy)` the per-axis
/// working-to-full scales. Also the pot grid the stems were placed on,
/// when one was fitted (full-res px, pixel centres at integers), and
/// whether it is a pallet's pattern (see [`grid_from_bases`]) rather than
/// a lattice fitted freely.
pub fn measure_all(
    edges: &pot::RimEdges,
    m: &Masks,
    seg: &Segmentation,
    (circles, small): (&[(f64, f64, f64)], &Mat),
    r: f64,
    (sx, sy): (f64, f64),
    p: &DetectParams,
) -> Result<(Vec<PlantDetection>, Option<Lattice>, bool), DetectError> {
    let s = 0.5 * (sx + sy);
    let (w, h) = (m.canopy.cols() as usize, m.canopy.rows() as usize);
    let labels = seg.labels.data_typed::<i32>()?;
    let canopy = m.canopy.data_bytes()?;
    let n = seg.seeds.len();
    let mut acc = vec![Acc::empty(); n];
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            let l = labels[i];
            if l < 2 || canopy[i] == 0 {
                continue;
            }
            let a = &mut acc[(l - 2) as usize];
            a.area += 1.0;
            a.sx += x as f64;
            a.sy += y as f64;
            a.x0 = a.x0.min(x as i32);
            a.y0 = a.y0.min(y as i32);
            a.x1 = a.x1.max(x as i32);
            a.y1 = a.y1.max(y as i32);
            if x <= EDGE || y <= EDGE || x + 1 + EDGE >= w || y + 1 + EDGE >= h {
                a.border = true;
            }
        }
    }
    let min_area = p.min_canopy_fraction * std::f64::consts::PI * r * r;
    let to_full = |x: f64, y: f64| work_to_full((sx, sy), x, y);
    let kept: Vec<usize> = (0..n).filter(|&k| acc[k].area >= min_area).collect();
    // The canopy's own centre near the density peak (full-res px), then the
    // stem point behind it (see `parallax`), refined from the rim.
    let mut raw = Vec::with_capacity(kept.len());
    for &k in &kept {
        let (px, py) = weighted_peak(&seg.density, seg.seeds[k].peak, 0.6 * r, w, h)?;
        raw.push(to_full(px, py));
    }
    // Internal pixel convention: pixel centres at integers.
    let pp = p
        .principal_point_px
        .map(|q| [q[0] - 0.5, q[1] - 0.5])
        .unwrap_or([
            0.5 * edges.frame_size[0] - 0.5,
            0.5 * edges.frame_size[1] - 0.5,
        ]);
    let min_radial = 4.0 * r * s;
    let fit_all = |r_full: f64, k: f64| -> Result<Vec<Option<pot::Rim>>, DetectError> {
        raw.iter()
            .map(|c| {
                pot::refine_centre(edges, m, parallax::toward_stem(*c, pp, k), r_full, (sx, sy))
            })
            .collect()
    };
    let mut rims = fit_all(r * s, p.canopy_parallax)?;
    // The frame's own rim radius: the pots of one pallet are alike, and a
    // rim fitted far from their size is usually a canopy's or a shadow's
    // edge. With at least three well-supported rims, every plant is fitted
    // again around their median.
    let mut radii: Vec<f64> = rims
        .iter()
        .flatten()
        .filter(|f| f.coverage >= 5)
        .map(|f| f.radius)
        .collect();
    let mut r_frame = r * s;
    if radii.len() >= 3 {
        let med = upper_median(&mut radii);
        if (med / (r * s) - 1.0).abs() > 0.08 {
            r_frame = med;
            rims = fit_all(r_frame, p.canopy_parallax)?;
        }
    }
    // The frame's own parallax from the fitted rims; plants without a rim
    // get a second try from the better guess.
    let samples: Vec<f64> = raw
        .iter()
        .zip(&rims)
        .filter_map(|(c, f)| {
            f.as_ref()
                .and_then(|f| parallax::sample(*c, f.center, pp, min_radial))
        })
        .collect();
    let k_frame = if p.estimate_parallax {
        parallax::estimate(&samples, 3).unwrap_or(p.canopy_parallax)
    } else {
        p.canopy_parallax
    };
    // Where the canopy puts each stem, with the frame's parallax.
    let guesses: Vec<[f64; 2]> = raw
        .iter()
        .map(|c| parallax::toward_stem(*c, pp, k_frame))
        .collect();
    if (k_frame - p.canopy_parallax).abs() > 1e-3 {
        for (rim, g) in rims.iter_mut().zip(&guesses) {
            if rim.is_none() {
                *rim = pot::refine_centre(edges, m, *g, r_frame, (sx, sy))?;
            }
        }
    }
    // A rim far from where the canopy puts the stem is believed only with
    // strong support: on the fixtures, fits within 0.4 rim radii of the
    // parallax-corrected guess were right 57 times in 67, those beyond it
    // wrong 32 times in 35 unless half their circumference was edge.
    for (rim, g) in rims.iter_mut().zip(&guesses) {
        if rim.is_some_and(|f| !trusted(&f, *g, r_frame)) {
            *rim = None;
        }
    }
    // The pot grid through the rim-fitted stems (see `lattice`).
    let anchors: Vec<[f64; 2]> = rims.iter().flatten().map(|f| f.center).collect();
    let grid = Lattice::fit(&anchors, r_frame);
    // Each plant's stem: its rim, else where its canopy puts it.
    let mut stems: Vec<Stem> = Vec::with_capacity(kept.len());
    for (i, &k) in kept.iter().enumerate() {
        let a = &acc[k];
        stems.push(match rims[i] {
            Some(c) => (c.center, Some(c.radius)),
            None => {
                // Half way to where the canopy's free boundary puts the
                // stem: neither the frame's edge nor a neighbour's cut
                // pulls that one, but a boundary shared with a merged
                // neighbour does (alone it lost plants; half way moved the
                // centre median 9.5 -> 8.4 mm on the fixtures, 10.4 -> 9.4
                // on five other seeds and 7.6 -> 6.9 on five held-out
                // ones, recall and precision within a plant). From there
                // the rim is looked for once more, under the same trust
                // rule (centre median 8.4 -> 7.9, 9.4 -> 8.8, 6.9 -> 6.5).
                let g = guesses[i];
                let gw = full_to_work((sx, sy), g);
                let r0 = (a.area / std::f64::consts::PI).sqrt().max(r);
                let label = seg.seeds[k].label;
                match free_arc_centre(labels, canopy, label, a, (w, h), (gw.0, gw.1, r0), r) {
                    Some((cx, cy)) => {
                        let q = parallax::toward_stem(to_full(cx, cy), pp, k_frame);
                        let b = [0.5 * (q[0] + g[0]), 0.5 * (q[1] + g[1])];
                        match pot::refine_centre(edges, m, b, r_frame, (sx, sy))?
                            .filter(|f| trusted(f, b, r_frame))
                        {
                            Some(f) => (f.center, Some(f.radius)),
                            None => (b, None),
                        }
                    }
                    None => (g, None),
                }
            }
        });
    }
    // The grid: a pallet's pattern through all the stems where the camera
    // gives the patterns (see `grid_from_bases`), else the lattice of the
    // rims; without rims enough for that (closed canopies), the grid
    // through the stems themselves, where it explains them closely; one
    // that explains them less closely still shows where to look for hidden
    // plants.
    let pattern = grid_from_bases(&stems, &p.pot_grid_bases_px, r_frame, edges.frame_size);
    let from_pattern = pattern.is_some();
    let (grid, search_grid) = match pattern.or(grid) {
        Some(g) => (Some(g), None),
        None => {
            let through = grid_through_stems(&stems, r_frame);
            let within = |max: f64| through.filter(|t| t.1 <= max).map(|t| t.0);
            (within(STEM_GRID_SPREAD_MAX), within(SEARCH_GRID_SPREAD_MAX))
        }
    };
    // The canopy-placed stems move to the grid's nodes, unless the grid
    // disagrees with them as a whole (see `grid_agrees`).
    let fitted = grid.is_some();
    let grid = grid.filter(|g| grid_agrees(g, &stems, r_frame));
    tracing::debug!(
        anchors = anchors.len(),
        fitted,
        agrees = grid.is_some(),
        "pot grid"
    );
    let mut anchors = anchors;
    // A grid from the pallet's pattern through every stem: a rim fitted off
    // its node there is most often a neighbour's leaf edge (see
    // `grid_prior::RIM_OFF_NODE`), and its stem is placed again.
    let pattern_grid = from_pattern && grid.is_some();
    if let Some(g) = grid.as_ref().filter(|_| pattern_grid) {
        for st in stems.iter_mut().filter(|st| st.1.is_some()) {
            if grid_prior::off_node(g, st.0) {
                st.1 = None;
            }
        }
        anchors = stems
            .iter()
            .filter(|st| st.1.is_some())
            .map(|st| st.0)
            .collect();
    }
    if let Some(g) = &grid {
        let frame = (edges, m, r_frame, (sx, sy));
        for st in stems.iter_mut().filter(|st| st.1.is_none()) {
            if let Some(q) = stem_on_grid(g, st.0, &anchors, frame)? {
                *st = q;
            }
        }
    }
    // The canopy without its thin parts (a green rim's ring), for
    // `extent::is_green_rim`.
    let thick_mask = masks::morph(&m.canopy, imgproc::MORPH_OPEN, extent::THIN_RADIUS_PX)?;
    let thick = thick_mask.data_bytes()?;
    let mut out = Vec::new();
    for (i, &k) in kept.iter().enumerate() {
        let a = &acc[k];
        let seed = &seg.seeds[k];
        let label = seed.label;
        let (ccx, ccy) = (a.sx / a.area, a.sy / a.area);
        let (center, pot_r) = stems[i];
        let (cwx, cwy) = full_to_work((sx, sy), center);
        // Canopy extent per sector about the plant's axis at the leaves'
        // mean height (the stem raised by the frame's parallax), as the
        // ground truth measures it about the axis at 0.6 of the canopy's
        // height: about the rim-plane stem, an off-axis plant's leaves
        // lean away from the principal point and its radius comes out
        // long (canopy radius median 4.8 -> 4.2 % on the fixtures, 5.7 ->
        // 4.5 % on held-out renders).
        let axis = parallax::from_stem(center, pp, k_frame);
        let (ax, ay) = full_to_work((sx, sy), axis);
        // A green pot's rim is no canopy (see `extent`).
        let green_rim =
            extent::green_rim(canopy, thick, (w, h), (cwx, cwy), pot_r.map(|pr| pr / s));
        let mut ext = extent::SectorExtents::new((ax, ay), green_rim);
        let bx = (
            a.x0.max(0) as usize,
            a.y0.max(0) as usize,
            a.x1 as usize,
            a.y1 as usize,
        );
        let measured = extent::measured_pixels(labels, canopy, thick, label, bx, w);
        let bw = bx.2 + 1 - bx.0;
        for y in bx.1..=bx.3 {
            for x in bx.0..=bx.2 {
                if measured[(y - bx.1) * bw + x - bx.0] {
                    ext.add(x as f64, y as f64);
                }
            }
        }
        let canopy_r = ext
            .radius()
            .unwrap_or((a.area / std::f64::consts::PI).sqrt());
        let outline = outline_of(labels, canopy, label, a, w)?
            .into_iter()
            .map(|(x, y)| to_full(x, y))
            .collect();
        let flowers = count_flowers(m, labels, label, a, w, r)?;
        let sight = RimSight::of(
            edges,
            (center, (cwx, cwy)),
            pot_r.unwrap_or(r_frame),
            pot_r.is_some(),
            (r, s),
        );
        let free = free_directions(canopy, (w, h), &sight, p);
        let clipped = a.border;
        let fill = (a.area / (std::f64::consts::PI * r * r)).min(1.0);
        let mut confidence = 0.45 + 0.35 * fill + if pot_r.is_some() { 0.2 } else { 0.1 };
        if clipped {
            confidence *= 0.8;
        }
        out.push(PlantDetection {
            center_px: center,
            pot_radius_px: pot_r,
            canopy_center_px: to_full(ccx, ccy),
            canopy_radius_px: canopy_r * s,
            canopy_area_px: a.area * sx * sy,
            outline,
            flowers,
            free_directions_deg: free.deg,
            free_directions_rim_seen: free.rim_seen,
            confidence: confidence.clamp(0.0, 1.0),
            clipped,
        });
    }
    // Plants whose region went to a neighbour, found by their rim.
    let frame = hidden::Frame {
        edges,
        small,
        masks: m,
        thick_canopy: thick,
        r,
        scale: (sx, sy),
        pp,
        k: k_frame,
        params: p,
        pattern_grid,
    };
    // The neighbour's leaves over an empty pot are no plant, and do not
    // keep the search below from a plant under them: judged before it (a
    // plant found there was blocked from the pallet pattern's node by a
    // sliver of its own leaves that this rule then took away), and again
    // after it for the plants it finds. Against judging after the search
    // only, plants found: fixtures 314 -> 315 (recall 0.994 -> 0.997),
    // five standard seeds 1681 -> 1682, five held-out 1642 -> 1644,
    // unseen standard 665 -> 666, unseen held-out 348 -> 349, 1280 x 960
    // unchanged; false plants unchanged everywhere (2026-12-22).
    let sliver = |d: &PlantDetection| {
        let axis = parallax::from_stem(d.center_px, pp, k_frame);
        leaves_over_an_empty_pot(d, axis, edges.frame_size)
    };
    out.retain(|d| !sliver(d));
    let found: Vec<[f64; 2]> = out.iter().map(|d| d.center_px).collect();
    out.extend(hidden::under_canopy(
        &frame,
        circles,
        grid.as_ref().or(search_grid.as_ref()),
        &found,
    )?);
    join_split_canopies(&mut out, r * s);
    out.retain(|d| {
        !sliver(d) && beyond_frame(d.center_px, edges.frame_size) <= OUT_OF_VIEW * r * s
    });
    Ok((out, grid, pattern_grid))
}

/// How far (px) the point `q` (full-res px, pixel centres at integers)
/// lies beyond the edge of a frame of `[width, height]`; 0 or less inside.
pub(crate) fn beyond_frame(q: [f64; 2], [fw, fh]: [f64; 2]) -> f64 {
    let (x0, y0, x1, y1) = (-0.5, -0.5, fw - 0.5, fh - 0.5);
    (x0 - q[0]).max(y0 - q[1]).max(q[0] - x1).max(q[1] - y1)
}

/// A plant whose stem is placed more than this many pot radii beyond the
/// frame's edge is a fragment of canopy whose pot is not in view (a
/// neighbouring view sees it): it is not reported. Over the fixtures and
/// seventeen other sets, 61 plants found had their stem placed beyond the
/// edge, at most 0.42 radii, and 9 false plants, 3 of them 0.62-0.83 radii
/// beyond (2026-12-22).
const OUT_OF_VIEW: f64 = 0.5;

/// Whether a detection is a neighbour's leaves over an empty pot: its rim
/// was fitted, but its canopy is a sliver (under [`SLIVER_AREA`] of the
/// pot's area) whose centre lies off to one side (over [`SLIVER_OFFSET`]
/// rim radii from the pot's middle); a plant's canopy grows from its stem.
/// On the fixtures and ten other sets this took 9 false plants off (of 92)
/// and lost 1 plant, and 4 more empty pots were found; at 0.3 pot areas it
/// lost 3 plants for the same, at 0.2 it left 4 of the false ones. Both are
/// judged on the part of the pot's disc inside the frame (`frame`: width
/// and height, full-res px), whose canopy is all that can show: against
/// the whole disc, a plant whose pot the frame's edge cuts in half read as
/// a sliver off its stem (4 plants more over eighteen sets, none false,
/// 2026-12-22).
///
/// The canopy is judged against the disc about the plant's `axis` (full-res
/// px): the stem moved by the frame's parallax (see [`parallax`]), where a
/// plant's leaves stand in the image. About the stem itself, a plant near
/// the frame's edge far from the principal point, whose leaves lean out
/// of the frame, read as a sliver: the 7 held-out plants the rule took
/// were all within 75 px of the top edge, their canopies 38-87 px off the
/// stem. Against the stem, on the fixtures / five standard / five held-out
/// seeds / unseen standard 300 and 301 / 1280 x 960 standard / held-out
/// seeds: plants found 313 / 1679 / 1630 / 662 / 652 / 691 -> 313 / 1681 /
/// 1634 / 665 / 653 / 692, false plants unchanged but one fewer on the
/// 1280 x 960 held-out seeds (2026-12-22).
fn leaves_over_an_empty_pot(d: &PlantDetection, axis: [f64; 2], frame: [f64; 2]) -> bool {
    let Some(r) = d.pot_radius_px.filter(|r| *r > 0.0) else {
        return false;
    };
    let Some((share, mid)) = disc_in_frame(axis, r, frame) else {
        return false;
    };
    let off = (d.canopy_center_px[0] - mid[0]).hypot(d.canopy_center_px[1] - mid[1]);
    d.canopy_area_px < SLIVER_AREA * share * std::f64::consts::PI * r * r && off > SLIVER_OFFSET * r
}

/// The share of the disc of centre `c` and radius `r` (full-res px) inside
/// a frame of `[width, height]`, and the centroid of that part, sampled
/// on a grid of `r / 8`; `None` when none of it is inside.
fn disc_in_frame(c: [f64; 2], r: f64, [fw, fh]: [f64; 2]) -> Option<(f64, [f64; 2])> {
    const N: i32 = 8;
    let step = r / f64::from(N);
    let (mut n, mut inside, mut su, mut sv) = (0usize, 0usize, 0.0, 0.0);
    for i in -N..=N {
        for j in -N..=N {
            if i * i + j * j > N * N {
                continue;
            }
            n += 1;
            let (u, v) = (c[0] + f64::from(i) * step, c[1] + f64::from(j) * step);
            if u >= -0.5 && v >= -0.5 && u <= fw - 0.5 && v <= fh - 0.5 {
                inside += 1;
                su += u;
                sv += v;
            }
        }
    }
    (inside > 0).then(|| {
        let k = inside as f64;
        (k / n as f64, [su / k, sv / k])
    })
}

/// See [`leaves_over_an_empty_pot`].
const SLIVER_AREA: f64 = 0.25;
const SLIVER_OFFSET: f64 = 0.7;

/// The upper median of `v` (its element at `len / 2` once sorted), sorting
/// `v`; `v` must not be empty.
pub(crate) fn upper_median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// A working-resolution pixel position in full-resolution px, for the
/// per-axis working-to-full scales `(sx, sy)` (pixel centres at integers
/// on both grids).
pub(crate) fn work_to_full((sx, sy): (f64, f64), x: f64, y: f64) -> [f64; 2] {
    [(x + 0.5) * sx - 0.5, (y + 0.5) * sy - 0.5]
}

/// The inverse of [`work_to_full`].
pub(crate) fn full_to_work((sx, sy): (f64, f64), q: [f64; 2]) -> (f64, f64) {
    ((q[0] + 0.5) / sx - 0.5, (q[1] + 0.5) / sy - 0.5)
}

/// Stems closer than this many pot radii cannot both be pots (pots are
/// solid: rims that touch put their centres two radii apart); unless both
/// rims were fitted, they are one plant whose canopy the watershed split.
const SPLIT_CANOPY_GATE: f64 = 1.3;

/// Join the detections that are one plant split in two (see
/// [`SPLIT_CANOPY_GATE`]; `r` is the pot radius, full-res px), closest pair
/// first: the stem is the fitted rim's if one has one, else the
/// area-weighted mean; areas and flowers add up, the canopy radius is the
/// larger. Of 1.0-1.5 radii, 1.3 kept recall and raised precision most on
/// the fixtures and ten other seeds (0.936 -> 0.948, 0.912 -> 0.931 and
/// 0.944 -> 0.959); joining only canopy-placed pairs, or keeping the
/// stronger of a pair instead of joining, did less or lost plants.
fn join_split_canopies(plants: &mut Vec<PlantDetection>, r: f64) {
    loop {
        let mut best: Option<(usize, usize, f64)> = None;
        for i in 0..plants.len() {
            for j in i + 1..plants.len() {
                let (a, b) = (&plants[i], &plants[j]);
                // Two fitted rims nearer than SAME_RIM_GATE radii are one
                // pot's, fitted twice.
                let gate = if a.pot_radius_px.is_some() && b.pot_radius_px.is_some() {
                    SAME_RIM_GATE
                } else {
                    SPLIT_CANOPY_GATE
                };
                let d = (a.center_px[0] - b.center_px[0]).hypot(a.center_px[1] - b.center_px[1]);
                if d < gate * r && best.is_none_or(|q| d < q.2) {
                    best = Some((i, j, d));
                }
            }
        }
        let Some((i, j, _)) = best else {
            return;
        };
        // The survivor is the one with a rim, else (both or neither) the
        // larger canopy.
        let (ri, rj) = (
            plants[i].pot_radius_px.is_some(),
            plants[j].pot_radius_px.is_some(),
        );
        let (keep, gone) =
            if (rj && !ri) || (ri == rj && plants[j].canopy_area_px > plants[i].canopy_area_px) {
                (j, i)
            } else {
                (i, j)
            };
        let b = plants[gone].clone();
        let a = &mut plants[keep];
        if a.pot_radius_px.is_none() {
            let t = b.canopy_area_px / (a.canopy_area_px + b.canopy_area_px).max(1e-9);
            a.center_px = [
                a.center_px[0] + t * (b.center_px[0] - a.center_px[0]),
                a.center_px[1] + t * (b.center_px[1] - a.center_px[1]),
            ];
        }
        a.canopy_area_px += b.canopy_area_px;
        a.canopy_radius_px = a.canopy_radius_px.max(b.canopy_radius_px);
        a.flowers += b.flowers;
        a.clipped |= b.clipped;
        a.confidence = a.confidence.max(b.confidence);
        plants.remove(gone);
    }
}

/// Fitted rims nearer than this many pot radii are one pot's (pots are
/// solid: their centres stand at least two radii apart); joining them took
/// one false plant each off five standard and five held-out sets (0.7 did
/// the same, 1.3 lost a plant).
const SAME_RIM_GATE: f64 = 1.0;

/// Whether a rim fitted from `guess` is believed: near it (see
/// [`RIM_SHIFT_TRUST`]), or with strong support.
pub(super) fn trusted(f: &pot::Rim, guess: [f64; 2], r_frame: f64) -> bool {
    let shift = (f.center[0] - guess[0]).hypot(f.center[1] - guess[1]);
    shift <= RIM_SHIFT_TRUST * r_frame || f.support_frac >= RIM_STRONG_SUPPORT
}

/// The centre (working px) of the circle through a canopy's free boundary:
/// its pixels against the background, away from the frame's edge and from
/// other plants' regions, so that neither the edge nor a neighbour's cut
/// pulls it. Kasa fits re-weighted with Tukey's biweight at 0.3 radii (a
/// canopy's outline is lobed by its leaves), from `start` (u, v, radius);
/// `r` is the pot radius. `None` when the free boundary spans fewer than
/// three octants, or the circle is not 0.6-3 pot radii or lies more than
/// one pot radius from `start`.
fn free_arc_centre(
    labels: &[i32],
    canopy: &[u8],
    label: i32,
    a: &Acc,
    (w, h): (usize, usize),
    start: (f64, f64, f64),
    r: f64,
) -> Option<(f64, f64)> {
    let mut pts = Vec::new();
    let m = EDGE + 1;
    for y in (a.y0.max(0) as usize).max(m)..=(a.y1 as usize).min(h.saturating_sub(m + 1)) {
        for x in (a.x0.max(0) as usize).max(m)..=(a.x1 as usize).min(w.saturating_sub(m + 1)) {
            let i = y * w + x;
            if labels[i] != label || canopy[i] == 0 {
                continue;
            }
            let nb = [i - 1, i + 1, i - w, i + w];
            if nb.iter().any(|&j| canopy[j] == 0)
                && nb.iter().all(|&j| canopy[j] == 0 || labels[j] == label)
            {
                pts.push((x as f64, y as f64));
            }
        }
    }
    if pts.len() < 12 {
        return None;
    }
    let mut oct = [false; 8];
    for p in &pts {
        oct[pot::octant(*p, (start.0, start.1))] = true;
    }
    if oct.iter().filter(|o| **o).count() < 3 {
        return None;
    }
    let mut c = start;
    let mut wts = vec![1.0f64; pts.len()];
    for _ in 0..6 {
        pot::biweights(&pts, c, 0.3 * c.2.max(r), &mut wts);
        c = pot::kasa(&pts, &wts)?;
    }
    let moved = (c.0 - start.0).hypot(c.1 - start.1);
    if !(0.6 * r..=3.0 * r).contains(&c.2) || moved > r {
        return None;
    }
    Some((c.0, c.1))
}

fn sector_of(angle: f64) -> usize {
    let a = angle.rem_euclid(std::f64::consts::TAU);
    ((a / std::f64::consts::TAU * SECTORS as f64) as usize).min(SECTORS - 1)
}

/// `sector_of(dy.atan2(dx))` without the libm call where it is certain.
/// Within an octant the sector is the number of the boundaries' tangents
/// (tan 5, 10, ..., 40 deg) below the ratio of the smaller to the larger
/// coordinate, the octant and quadrant reflect it; where that ratio is
/// within a relative 1e-9 of a boundary's tangent (of 0 or 1 too: the axes
/// and diagonals), and for zero or non-finite input, the exact `atan2`
/// decides. A ratio off the boundaries by that much is off them in angle
/// by far more than the rounding of `atan2` and of the sector's arithmetic.
/// The arctangent was a tenth of the measures' time, a polynomial one
/// (until this) still a twentieth.
pub(crate) fn sector_at(dx: f64, dy: f64) -> usize {
    /// tan(5 k deg), k = 1..8.
    const TAN: [f64; 8] = [
        0.087_488_663_525_924_01,
        0.176_326_980_708_464_98,
        0.267_949_192_431_122_7,
        0.363_970_234_266_202_34,
        0.466_307_658_154_998_6,
        0.577_350_269_189_625_7,
        0.700_207_538_209_709_7,
        0.839_099_631_177_279_9,
    ];
    const MARGIN: f64 = 1e-9;
    let (x, y) = (dx.abs(), dy.abs());
    let (z, steep) = if y <= x {
        (y / x, false)
    } else {
        (x / y, true)
    };
    // False for NaN too.
    if !(z > MARGIN && z < 1.0 - MARGIN) {
        return sector_of(dy.atan2(dx));
    }
    let (mut j, mut near) = (0usize, false);
    for t in TAN {
        j += usize::from(z > t);
        near |= (z - t).abs() < MARGIN * t;
    }
    if near {
        return sector_of(dy.atan2(dx));
    }
    // Octant: 0..45 deg, or 45..90 deg (angle 90 - atan z).
    let s = if steep { 17 - j } else { j };
    // Quadrant: 180 - angle for -x, 360 - angle for -y.
    let s = if dx < 0.0 { 35 - s } else { s };
    if dy < 0.0 {
        71 - s
    } else {
        s
    }
}

/// The density-weighted centre within `radius` of the peak (sub-pixel).
fn weighted_peak(
    density: &Mat,
    peak: (f64, f64),
    radius: f64,
    w: usize,
    h: usize,
) -> Result<(f64, f64), DetectError> {
    let d = density.data_typed::<f32>()?;
    let rr = radius.max(1.0);
    let (x0, x1) = (
        (peak.0 - rr).floor().max(0.0) as usize,
        ((peak.0 + rr).ceil() as usize).min(w - 1),
    );
    let (y0, y1) = (
        (peak.1 - rr).floor().max(0.0) as usize,
        ((peak.1 + rr).ceil() as usize).min(h - 1),
    );
    let pv = d[peak.1 as usize * w + peak.0 as usize];
    let (mut s, mut sx, mut sy) = (0.0, 0.0, 0.0);
    for y in y0..=y1 {
        for x in x0..=x1 {
            if pot::cmp_hypot(x as f64 - peak.0, y as f64 - peak.1, rr) == Some(Ordering::Greater) {
                continue;
            }
            // Weight by how close to the peak value (the top of the hill).
            let v = f64::from(d[y * w + x]) - 0.7 * f64::from(pv);
            if v > 0.0 {
                s += v;
                sx += v * x as f64;
                sy += v * y as f64;
            }
        }
    }
    if s > 0.0 {
        Ok((sx / s, sy / s))
    } else {
        Ok(peak)
    }
}

/// The largest outer contour of the plant's canopy (working px).
fn outline_of(
    labels: &[i32],
    canopy: &[u8],
    label: i32,
    a: &Acc,
    w: usize,
) -> Result<Vec<(f64, f64)>, DetectError> {
    let (bw, bh) = (a.x1 - a.x0 + 3, a.y1 - a.y0 + 3);
    let mut roi = Mat::new_rows_cols_with_default(bh, bw, core::CV_8U, core::Scalar::all(0.0))?;
    {
        let buf = roi.data_bytes_mut()?;
        for y in a.y0..=a.y1 {
            for x in a.x0..=a.x1 {
                let i = y as usize * w + x as usize;
                if labels[i] == label && canopy[i] != 0 {
                    buf[((y - a.y0 + 1) * bw + (x - a.x0 + 1)) as usize] = 255;
                }
            }
        }
    }
    let mut contours = Vector::<Vector<Point>>::new();
    imgproc::find_contours(
        &roi,
        &mut contours,
        imgproc::RETR_EXTERNAL,
        imgproc::CHAIN_APPROX_SIMPLE,
        Point::new(a.x0 - 1, a.y0 - 1),
    )?;
    let mut best: Option<(f64, Vector<Point>)> = None;
    for c in contours.iter() {
        let ar = imgproc::contour_area(&c, false)?;
        if best.as_ref().map(|b| ar > b.0).unwrap_or(true) {
            best = Some((ar, c));
        }
    }
    Ok(best
        .map(|(_, c)| c.iter().map(|p| (f64::from(p.x), f64::from(p.y))).collect())
        .unwrap_or_default())
}

/// Flower blobs inside the plant's region; a blob much larger than the
/// typical flower counts as several.
fn count_flowers(
    m: &Masks,
    labels: &[i32],
    label: i32,
    a: &Acc,
    w: usize,
    r: f64,
) -> Result<u32, DetectError> {
    count_flowers_in(m, (a.x0 - 2, a.y0 - 2, a.x1 + 2, a.y1 + 2), r, |x, y| {
        labels[y * w + x] == label
    })
}

/// The largest blob (as a radius, in pot radii) that one flower makes in
/// the flower mask. A plant's flowers that touch make one blob, and when
/// most of them touch the median blob is itself several flowers: the
/// count ran low, by 1.6-2.6 flowers on plants with six or more. The
/// typical flower is therefore the smaller of the plant's median blob and a
/// disc of this radius. Measured (mean absolute count error, share exact;
/// `serra vision eval` matches pooled): fixtures 1.21 -> 1.10, 0.40 ->
/// 0.47; five standard renders 1.54 -> 1.36, 0.36 -> 0.39; five held-out
/// renders 1.70 -> 1.50, 0.34 -> 0.38; at 1280 x 960, three of each, 1.47
/// -> 1.26 and 1.45 -> 1.33. 0.20-0.22 did about as well, below 0.18 the
/// count ran high (0.16: fixtures 1.83, +0.9 signed).
const FLOWER_RADIUS_MAX: f64 = 0.21;

/// The flowers whose blob's centre is owned (`owns(x, y)`, working px)
/// within the box `(x0, y0, x1, y1)` (clamped to the frame); a blob much
/// larger than the typical flower (see [`FLOWER_RADIUS_MAX`]) counts as
/// several. `r` is the pot radius.
pub(crate) fn count_flowers_in(
    m: &Masks,
    (x0, y0, x1, y1): (i32, i32, i32, i32),
    r: f64,
    owns: impl Fn(usize, usize) -> bool,
) -> Result<u32, DetectError> {
    let x0 = x0.max(0);
    let y0 = y0.max(0);
    let x1 = x1.min(m.flower.cols() - 1);
    let y1 = y1.min(m.flower.rows() - 1);
    if x1 < x0 || y1 < y0 {
        return Ok(0);
    }
    let rect = Rect::new(x0, y0, x1 - x0 + 1, y1 - y0 + 1);
    let sub = Mat::roi(&m.flower, rect)?.try_clone()?;
    let mut lab = Mat::default();
    let mut stats = Mat::default();
    let mut cents = Mat::default();
    let n = imgproc::connected_components_with_stats(
        &sub,
        &mut lab,
        &mut stats,
        &mut cents,
        8,
        core::CV_32S,
    )?;
    let min_area = (std::f64::consts::PI * (0.07 * r).powi(2)).max(2.0);
    let mut areas = Vec::new();
    for i in 1..n {
        let area = f64::from(*stats.at_2d::<i32>(i, imgproc::CC_STAT_AREA)?);
        let cx = *cents.at_2d::<f64>(i, 0)? as i32 + x0;
        let cy = *cents.at_2d::<f64>(i, 1)? as i32 + y0;
        if area >= min_area && owns(cx as usize, cy as usize) {
            areas.push(area);
        }
    }
    if areas.is_empty() {
        return Ok(0);
    }
    let mut s = areas.clone();
    s.sort_by(f64::total_cmp);
    let one_flower = std::f64::consts::PI * (FLOWER_RADIUS_MAX * r).powi(2);
    let typical = s[s.len() / 2].min(one_flower).max(min_area * 2.0);
    Ok(areas
        .iter()
        .map(|a| (a / typical).round().max(1.0) as u32)
        .sum())
}

/// How far (pot radii) a rim-fitted stem may be from its pot's centre, for
/// the free directions: the fits' median error is 1-3 mm, and a sector is
/// free by the surest rule of [`free_directions`] only where the sectors a
/// margin either side of it are too. By that rule alone, against no
/// margins (the rim's edge asked for in both), plants given a blocked
/// free direction on the fixtures, five standard and five held-out sets
/// 10.9 / 11.2 / 13.5 % -> 2.9 / 2.5 / 2.1 %, plants with a free gap given
/// one and none blocked 57.5 / 59.7 / 68.3 % -> 45.3 / 49.8 / 68.5 %
/// (2026-12-22): the margin's angular part does it (without it 8-11 %
/// misled), the radial part adds 1-2 points.
pub const STEM_MARGIN_RIM: f64 = 0.05;

/// As [`STEM_MARGIN_RIM`] for a stem put where the canopy or the pot grid
/// puts it (median error about 12 mm): with no rim fitted, most sectors
/// show no rim edge anyway.
pub const STEM_MARGIN_PLACED: f64 = 0.15;

/// The margin (working px) about a stem for its free directions, for a pot
/// radius `r` (working px).
pub fn stem_margin(rim_fitted: bool, r: f64) -> f64 {
    r * if rim_fitted {
        STEM_MARGIN_RIM
    } else {
        STEM_MARGIN_PLACED
    }
}

/// Where a plant's rim is looked at for its free directions.
#[derive(Debug, Clone)]
pub struct RimSight {
    /// The stem (working px).
    pub c: (f64, f64),
    /// The rim radius (working px).
    pub rp: f64,
    /// How far (working px) the stem may be from `c` (see [`stem_margin`]).
    pub margin: f64,
    /// Per sector of [`SECTORS`], the share of the rim's arc whose edge
    /// shows (see `pot::RimEdges::arc_support`).
    pub support: Vec<f64>,
}

impl RimSight {
    /// The rim of radius `rp_full` (full-res px: the fitted one, else the
    /// frame's) about a stem at `stem` (full-res px) and `c` (the same in
    /// working px), fitted or not, in a frame whose pot radius is `r`
    /// (working px) at working-to-full scale `s`.
    pub fn of(
        edges: &pot::RimEdges,
        (stem, c): ([f64; 2], (f64, f64)),
        rp_full: f64,
        rim_fitted: bool,
        (r, s): (f64, f64),
    ) -> Self {
        RimSight {
            c,
            rp: rp_full / s,
            margin: stem_margin(rim_fitted, r),
            support: edges.arc_support(stem, rp_full),
        }
    }
}

/// A plant's free directions (see [`free_directions`]).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FreeDirections {
    /// Image-space azimuths (deg), increasing.
    pub deg: Vec<f64>,
    /// Whether the rim's edge shows at them (else only the leaves' absence
    /// says they are free).
    pub rim_seen: bool,
}

/// The gaps in the canopy over the rim, as the middles (image azimuths,
/// deg) of runs of at least [`DetectParams::min_free_gap_deg`] of rim
/// sectors, surest first: where the rim's edge shows (at least
/// [`DetectParams::free_rim_support`] of the arc) and the leaf occupancy
/// of an annulus about the rim is below [`DetectParams::free_occupancy`],
/// each sector with its neighbours within the stem's margin; failing any,
/// the same without the margin; failing any, where only the occupancy is
/// low.
///
/// A sector whose annulus holds no leaves but shows no rim either is most
/// often one looked at about a stem put off its pot (a neighbour's leaf
/// edge fitted as the rim, or a stem placed from the canopy): the true rim
/// there lies under the leaves. With the occupancy alone, 30-37 % of the
/// directions were in covered sectors on the fixtures and on ten standard
/// and held-out sets, and 37-44 % of the plants were given at least one
/// such. The first rule alone: 2-6 % of the directions and 1.3-3.7 % of
/// the plants, also on unseen seeds and at 1280 x 960, but a third to a
/// half of the plants left to the spray planner's even ring of directions,
/// which knows nothing of the leaves (free 26-30 % of the time): an entry
/// picked at random among a plant's directions would have been free for
/// 45-59 % of the plants, against 52-62 % with the occupancy alone. In
/// turn, the three: 57-69 % (2026-12-22, `serra vision eval`).
pub fn free_directions(
    canopy: &[u8],
    (w, h): (usize, usize),
    sight: &RimSight,
    p: &DetectParams,
) -> FreeDirections {
    let RimSight {
        c,
        rp,
        margin,
        ref support,
    } = *sight;
    let (r0, r1) = ((0.9 * rp - margin).max(0.0), 1.3 * rp + 1.0 + margin);
    let mut hit = [0u32; SECTORS];
    let mut tot = [0u32; SECTORS];
    let x0 = (c.0 - r1).floor().max(0.0) as usize;
    let y0 = (c.1 - r1).floor().max(0.0) as usize;
    let x1 = ((c.0 + r1).ceil().max(0.0) as usize).min(w - 1);
    let y1 = ((c.1 + r1).ceil().max(0.0) as usize).min(h - 1);
    for y in y0..=y1 {
        for x in x0..=x1 {
            let (dx, dy) = (x as f64 - c.0, y as f64 - c.1);
            // Most of the box is surely off the annulus, some surely on
            // it: hypot only near its bounds.
            let on = pot::surely_in_annulus(dx * dx + dy * dy, r0, r1).unwrap_or_else(|| {
                let d = dx.hypot(dy);
                !(d < r0 || d > r1)
            });
            if !on {
                continue;
            }
            let s = sector_at(dx, dy);
            tot[s] += 1;
            if canopy[y * w + x] != 0 {
                hit[s] += 1;
            }
        }
    }
    // Sectors off the image are unknown: not free.
    let leafless: Vec<bool> = (0..SECTORS)
        .map(|s| tot[s] > 0 && f64::from(hit[s]) < p.free_occupancy * f64::from(tot[s]))
        .collect();
    let open: Vec<bool> = (0..SECTORS)
        .map(|s| leafless[s] && support.get(s).is_some_and(|a| *a >= p.free_rim_support))
        .collect();
    // The sectors within the margin either side must be open too.
    let step_rad = std::f64::consts::TAU / SECTORS as f64;
    let k = ((margin / (rp.max(1.0) * step_rad)).ceil() as usize).min(SECTORS / 2);
    let roomy: Vec<bool> = (0..SECTORS)
        .map(|s| (0..=2 * k).all(|j| open[(s + SECTORS + j - k) % SECTORS]))
        .collect();
    let min_run = (p.min_free_gap_deg / (360.0 / SECTORS as f64))
        .ceil()
        .max(1.0) as usize;
    for (free, rim_seen) in [(&roomy, true), (&open, true), (&leafless, false)] {
        let deg = gap_middles(free, min_run);
        if !deg.is_empty() {
            return FreeDirections { deg, rim_seen };
        }
    }
    FreeDirections::default()
}

/// The middles (image azimuth, deg) of the runs of free sectors at least
/// `min_run` long, in increasing order; four directions 90 deg apart when
/// every sector is free.
fn gap_middles(free: &[bool], min_run: usize) -> Vec<f64> {
    let n = free.len();
    if n > 0 && free.iter().all(|f| *f) {
        return (0..4).map(|k| f64::from(k) * 90.0).collect();
    }
    let step = 360.0 / n as f64;
    let mut out: Vec<f64> = circular_runs(free, min_run)
        .into_iter()
        .map(|(first, last)| {
            let run = (last + n - first) % n + 1;
            // Sector `s` spans `s` to `s + 1` steps: the run's middle.
            let mid = last as f64 + 1.0 - run as f64 / 2.0;
            (mid * step).rem_euclid(360.0)
        })
        .collect();
    out.sort_by(f64::total_cmp);
    out
}

/// The runs of `true` in a circular sequence of sectors, as (first, last)
/// indices (inclusive; `first > last` where a run wraps through 0), each at
/// least `min_run` long; the whole circle when every sector is `true`.
pub fn circular_runs(free: &[bool], min_run: usize) -> Vec<(usize, usize)> {
    let n = free.len();
    // Start at a blocked sector so that no run is cut in two.
    let Some(start) = free.iter().position(|f| !*f) else {
        return if n > 0 { vec![(0, n - 1)] } else { Vec::new() };
    };
    let mut runs = Vec::new();
    let mut run = 0usize;
    for k in 1..=n {
        let s = (start + k) % n;
        if free[s] {
            run += 1;
        } else {
            if run >= min_run.max(1) {
                let last = (s + n - 1) % n;
                runs.push(((last + n + 1 - run) % n, last));
            }
            run = 0;
        }
    }
    runs
}

#[cfg(test)]
mod tests {
    use super::*;
    use opencv::core::{Scalar, CV_8U};

    #[test]
    fn beyond_the_frame_is_the_distance_past_its_nearest_edge() {
        let frame = [800.0, 600.0];
        // Inside: negative, the distance to the nearest edge.
        assert_eq!(beyond_frame([400.0, 300.0], frame), -299.5);
        assert_eq!(beyond_frame([10.0, 300.0], frame), -10.5);
        // On the frame's outer border (pixel centres at integers): 0.
        assert_eq!(beyond_frame([-0.5, 300.0], frame), 0.0);
        assert_eq!(beyond_frame([400.0, 599.5], frame), 0.0);
        // Past one edge, and past a corner (the larger of the two).
        assert_eq!(beyond_frame([-48.5, 34.0], frame), 48.0);
        assert_eq!(beyond_frame([820.0, 640.0], frame), 40.5);
    }

    /// Masks of `w` x `h` with these flower rectangles (x, y, side).
    fn flower_masks(w: i32, h: i32, squares: &[(i32, i32, i32)]) -> Masks {
        let zero = || Mat::new_rows_cols_with_default(h, w, CV_8U, Scalar::all(0.0)).unwrap();
        let mut flower = zero();
        for &(x, y, side) in squares {
            imgproc::rectangle(
                &mut flower,
                Rect::new(x, y, side, side),
                Scalar::all(255.0),
                -1,
                imgproc::LINE_8,
                0,
            )
            .unwrap();
        }
        Masks {
            leaf: zero(),
            flower,
            canopy: zero(),
            canopy_interior: zero(),
            lightness: zero(),
        }
    }

    #[test]
    fn flowers_that_touch_count_as_many() {
        // Pot radius 14 px: one flower's blob is at most pi (0.21 r)^2 =
        // 27.2 px^2. Three apart: three.
        let r = 14.0;
        let apart = flower_masks(60, 60, &[(5, 5, 5), (20, 5, 5), (35, 5, 5)]);
        assert_eq!(
            count_flowers_in(&apart, (0, 0, 59, 59), r, |_, _| true).unwrap(),
            3
        );
        // Six flowers in two blobs of three (81 px^2 each): six, where the
        // median blob alone made them two.
        let merged = flower_masks(60, 60, &[(5, 5, 9), (30, 30, 9)]);
        assert_eq!(
            count_flowers_in(&merged, (0, 0, 59, 59), r, |_, _| true).unwrap(),
            6
        );
        // Only the owned blobs count.
        let owned = count_flowers_in(&merged, (0, 0, 59, 59), r, |x, _| x < 20).unwrap();
        assert_eq!(owned, 3);
    }

    #[test]
    fn free_directions_are_surest_with_the_rim_in_sight_and_room_for_the_stems_margin() {
        // Leaves all round a rim of 30 px at (100, 100) but for a wide gap
        // (sectors 10-19, 50-100 deg) and a narrow one (40-43, 200-220 deg).
        let (w, h) = (200usize, 200usize);
        let gap = |s: usize| (10..20).contains(&s) || (40..44).contains(&s);
        let mut canopy = vec![0u8; w * h];
        for y in 0..h {
            for x in 0..w {
                if !gap(sector_at(x as f64 - 100.0, y as f64 - 100.0)) {
                    canopy[y * w + x] = 255;
                }
            }
        }
        let p = DetectParams::default();
        let all = vec![1.0; SECTORS];
        let none = vec![0.0; SECTORS];
        let unseen: Vec<f64> = (0..SECTORS)
            .map(|s| if (10..20).contains(&s) { 0.1 } else { 1.0 })
            .collect();
        let margin = stem_margin(true, 30.0);
        let free = |canopy: &[u8], margin: f64, support: &[f64]| {
            let sight = RimSight {
                c: (100.0, 100.0),
                rp: 30.0,
                margin,
                support: support.to_vec(),
            };
            let f = free_directions(canopy, (w, h), &sight, &p);
            (f.deg, f.rim_seen)
        };
        // No margin: both gaps, at their middles.
        assert_eq!(free(&canopy, 0.0, &all), (vec![75.0, 210.0], true));
        // A stem 1.5 px uncertain: the wide gap only.
        assert_eq!(free(&canopy, margin, &all), (vec![75.0], true));
        // No rim in sight in the wide gap (the stem likely put off its
        // pot): the narrow gap, where it is, though without the margin.
        assert_eq!(free(&canopy, margin, &unseen), (vec![210.0], true));
        // The rim nowhere in sight: the leaves' gaps, as such.
        assert_eq!(free(&canopy, margin, &none), (vec![75.0, 210.0], false));
        // No leaves at all: four directions.
        let bare = vec![0u8; w * h];
        assert_eq!(
            free(&bare, margin, &all),
            (vec![0.0, 90.0, 180.0, 270.0], true)
        );
        assert!(!free(&bare, margin, &none).1);
        // Leaves all round: none.
        assert_eq!(free(&vec![255u8; w * h], 0.0, &all), (vec![], false));
    }

    #[test]
    fn circular_runs_wrap_through_zero_and_keep_only_long_ones() {
        let mut free = vec![false; 12];
        for s in [10, 11, 0, 1, 5, 6] {
            free[s] = true;
        }
        assert_eq!(circular_runs(&free, 3), vec![(10, 1)]);
        assert_eq!(circular_runs(&free, 2), vec![(5, 6), (10, 1)]);
        assert_eq!(circular_runs(&[true; 5], 3), vec![(0, 4)]);
        assert!(circular_runs(&[false; 5], 1).is_empty());
        assert!(circular_runs(&[], 1).is_empty());
    }

    /// Labels and canopy of a disc (label 2) centred at `c` with radius
    /// `rad` on a `w` x `h` grid, with a second disc (label 3) where given;
    /// where they overlap the second one owns the pixels.
    fn discs(
        w: usize,
        h: usize,
        c: (f64, f64),
        rad: f64,
        other: Option<((f64, f64), f64)>,
    ) -> (Vec<i32>, Vec<u8>, Acc) {
        let mut labels = vec![1i32; w * h];
        let mut canopy = vec![0u8; w * h];
        let mut a = Acc::empty();
        for y in 0..h {
            for x in 0..w {
                let (fx, fy) = (x as f64, y as f64);
                let i = y * w + x;
                if let Some(((ox, oy), orad)) = other {
                    if (fx - ox).hypot(fy - oy) <= orad {
                        labels[i] = 3;
                        canopy[i] = 255;
                        continue;
                    }
                }
                if (fx - c.0).hypot(fy - c.1) <= rad {
                    labels[i] = 2;
                    canopy[i] = 255;
                    a.area += 1.0;
                    a.x0 = a.x0.min(x as i32);
                    a.y0 = a.y0.min(y as i32);
                    a.x1 = a.x1.max(x as i32);
                    a.y1 = a.y1.max(y as i32);
                }
            }
        }
        (labels, canopy, a)
    }

    fn det(u: f64, v: f64, rim: bool, area: f64) -> PlantDetection {
        PlantDetection {
            center_px: [u, v],
            pot_radius_px: rim.then_some(40.0),
            canopy_center_px: [u, v],
            canopy_radius_px: 50.0,
            canopy_area_px: area,
            outline: vec![],
            flowers: 1,
            free_directions_deg: vec![],
            free_directions_rim_seen: false,
            confidence: 0.7,
            clipped: false,
        }
    }

    #[test]
    fn a_sliver_of_leaves_on_a_fitted_rim_is_no_plant() {
        // Rim radius 40 px: a pot area of about 5027 px.
        let sliver = |area: f64, off: f64, rim: bool| {
            let mut d = det(100.0, 100.0, rim, area);
            d.canopy_center_px = [100.0 + off, 100.0];
            leaves_over_an_empty_pot(&d, d.center_px, [640.0, 480.0])
        };
        assert!(sliver(1000.0, 32.0, true));
        // A plant's own canopy: centred on its stem, or large.
        assert!(!sliver(1000.0, 20.0, true));
        assert!(!sliver(2000.0, 32.0, true));
        // No rim: nothing says a pot is there.
        assert!(!sliver(1000.0, 32.0, false));
    }

    #[test]
    fn leaves_that_lean_with_the_parallax_are_the_plants_own() {
        // A rim of 56 px near the top edge, 270 px above the principal
        // point: at a parallax of 0.15 its leaves stand 40 px higher, and
        // the frame's edge cuts them; the canopy that shows is centred
        // 45 px above the stem.
        let mut d = det(400.0, 60.0, true, 1700.0);
        d.pot_radius_px = Some(56.0);
        d.canopy_center_px = [400.0, 15.0];
        let axis = parallax::from_stem(d.center_px, [400.0, 330.0], 0.15);
        assert!((axis[1] - 19.5).abs() < 1e-9, "{axis:?}");
        assert!(!leaves_over_an_empty_pot(&d, axis, [800.0, 600.0]));
        // About the stem itself the same leaves are a sliver off it.
        assert!(leaves_over_an_empty_pot(&d, d.center_px, [800.0, 600.0]));
    }

    #[test]
    fn a_plant_whose_pot_the_frame_cuts_is_judged_on_what_shows() {
        // A rim of 40 px centred on the frame's top edge: half the pot in
        // view, its canopy's visible half centred 17 px below the stem
        // with half a full canopy's area.
        let mut d = det(300.0, -0.5, true, 1200.0);
        d.canopy_center_px = [300.0, 16.5];
        d.clipped = true;
        assert!(!leaves_over_an_empty_pot(&d, d.center_px, [640.0, 480.0]));
        // The same canopy about a pot wholly in view is a sliver off it.
        let mut inside = d.clone();
        inside.center_px = [300.0, 100.0];
        inside.canopy_center_px = [300.0, 133.0];
        assert!(leaves_over_an_empty_pot(
            &inside,
            inside.center_px,
            [640.0, 480.0]
        ));
        // The in-frame part of a disc: half of it, centred 4 r / 3 pi in.
        let (share, mid) = disc_in_frame([300.0, -0.5], 40.0, [640.0, 480.0]).unwrap();
        assert!((share - 0.5).abs() < 0.05, "{share}");
        assert!((mid[1] - (-0.5 + 4.0 * 40.0 / (3.0 * std::f64::consts::PI))).abs() < 2.0);
        assert!(disc_in_frame([300.0, -100.0], 40.0, [640.0, 480.0]).is_none());
    }

    #[test]
    fn one_pot_fitted_twice_is_one_plant() {
        let r = 40.0;
        let mut v = vec![
            det(100.0, 100.0, true, 3000.0),
            det(130.0, 100.0, true, 5000.0),
        ];
        join_split_canopies(&mut v, r);
        assert_eq!(v.len(), 1);
        assert_eq!(v[0].center_px, [130.0, 100.0], "the larger canopy's rim");
        assert_eq!(v[0].canopy_area_px, 8000.0);
        // Two rims two radii apart are two pots.
        let mut v = vec![
            det(100.0, 100.0, true, 3000.0),
            det(180.0, 100.0, true, 5000.0),
        ];
        join_split_canopies(&mut v, r);
        assert_eq!(v.len(), 2);
    }

    #[test]
    fn a_canopy_split_in_two_is_one_plant() {
        let r = 40.0;
        // Two canopy-placed stems 0.75 radii apart: one, at the
        // area-weighted mean, with both areas and flowers.
        let mut p = vec![
            det(100.0, 100.0, false, 3000.0),
            det(130.0, 100.0, false, 1000.0),
        ];
        join_split_canopies(&mut p, r);
        assert_eq!(p.len(), 1);
        assert!(
            (p[0].center_px[0] - 107.5).abs() < 1e-9,
            "{:?}",
            p[0].center_px
        );
        assert_eq!((p[0].canopy_area_px, p[0].flowers), (4000.0, 2));
        // A fitted rim keeps its place.
        let mut p = vec![
            det(100.0, 100.0, false, 3000.0),
            det(140.0, 100.0, true, 1000.0),
        ];
        join_split_canopies(&mut p, r);
        assert_eq!(p.len(), 1);
        assert_eq!(p[0].center_px, [140.0, 100.0]);
        // Two fitted rims, or stems two radii apart, are two pots.
        let mut p = vec![
            det(100.0, 100.0, true, 3000.0),
            det(140.0, 100.0, true, 1000.0),
        ];
        join_split_canopies(&mut p, r);
        assert_eq!(p.len(), 2);
        let mut p = vec![
            det(100.0, 100.0, false, 3000.0),
            det(180.0, 100.0, false, 1000.0),
        ];
        join_split_canopies(&mut p, r);
        assert_eq!(p.len(), 2);
    }

    #[test]
    fn the_free_arc_ignores_the_frames_edge_and_a_neighbours_cut() {
        let r = 14.0;
        // Cut by the left edge: the centre lies 10 px inside the frame.
        let (l, c, a) = discs(200, 150, (10.0, 70.0), 30.0, None);
        let (cx, cy) = free_arc_centre(&l, &c, 2, &a, (200, 150), (20.0, 70.0, 25.0), r).unwrap();
        assert!(
            (cx - 10.0).abs() < 1.0 && (cy - 70.0).abs() < 1.0,
            "{cx} {cy}"
        );
        // Cut by a neighbour on its right.
        let (l, c, a) = discs(200, 150, (70.0, 70.0), 30.0, Some(((110.0, 70.0), 30.0)));
        let (cx, cy) = free_arc_centre(&l, &c, 2, &a, (200, 150), (62.0, 70.0, 25.0), r).unwrap();
        assert!(
            (cx - 70.0).abs() < 1.0 && (cy - 70.0).abs() < 1.0,
            "{cx} {cy}"
        );
        // Mostly outside the frame: too little arc to trust.
        let (l, c, a) = discs(200, 150, (-24.0, 70.0), 30.0, None);
        assert_eq!(
            free_arc_centre(&l, &c, 2, &a, (200, 150), (2.0, 70.0, 20.0), r),
            None
        );
    }

    #[test]
    fn the_boundary_tangents_are_tan_5k_deg() {
        // The constants in `sector_at`, against tan: a ratio just above
        // (below) tan 5k deg is in sector k (k - 1).
        for k in 1..=8usize {
            let t = (5.0 * k as f64).to_radians().tan();
            assert_eq!(
                sector_at(1.0, t * (1.0 + 1e-7)),
                k,
                "above tan {} deg",
                5 * k
            );
            assert_eq!(
                sector_at(1.0, t * (1.0 - 1e-7)),
                k - 1,
                "below tan {} deg",
                5 * k
            );
        }
    }

    #[test]
    fn sectors_are_those_of_atan2() {
        // Pixel offsets from centres on and off the grid, the boundaries
        // (axes, diagonals) included.
        for (cx, cy) in [(0.0, 0.0), (0.5, 0.5), (0.3, 0.7), (0.123_456, 0.987_654)] {
            for y in -120..=120 {
                for x in -120..=120 {
                    let (dx, dy) = (f64::from(x) - cx, f64::from(y) - cy);
                    assert_eq!(sector_at(dx, dy), sector_of(dy.atan2(dx)), "{dx} {dy}");
                }
            }
        }
        // Random offsets over the plane.
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x2545_f491_4f6c_dd1d);
        for _ in 0..200_000 {
            let (dx, dy) = (rng.gen_range(-150.0..150.0), rng.gen_range(-150.0..150.0));
            assert_eq!(sector_at(dx, dy), sector_of(dy.atan2(dx)), "{dx} {dy}");
        }
        for (dx, dy) in [
            (f64::NAN, 1.0),
            (0.0, 0.0),
            (-0.0, -0.0),
            (f64::INFINITY, 1.0),
            (f64::INFINITY, f64::INFINITY),
            (-1.0, 0.0),
            (-1.0, -0.0),
            (0.0, -1.0),
            (1e-300, 1.0),
        ] {
            assert_eq!(sector_at(dx, dy), sector_of(dy.atan2(dx)), "{dx} {dy}");
        }
    }
}
