//! Pot rims: the stem point from the rim edges visible between the leaves,
//! and empty pots.
//!
//! The frame's edges (Canny and Sobel) are computed once, reduced so that a
//! rim is about `RIM_RADIUS_PX` in radius ([`RimEdges`]). Around a first
//! guess of the centre, the edge pixels off the canopy's interior (see
//! [`Masks::canopy_interior`]) vote for a first
//! circle; those within a band around it whose gradient points along the
//! radius (a rim edge, not a leaf margin) are fitted by an algebraic
//! least-squares fit re-weighted with Tukey's biweight, once per gradient
//! polarity (a lip's two concentric edges), so that leaf edges and the pot
//! wall seen in perspective drop out. The fit is trusted only with enough
//! points spread over enough of the circle.

use std::cmp::Ordering;

use nalgebra::{Matrix3, Vector3};
use opencv::core::{self, Mat, Vector, CV_16S};
use opencv::imgproc;
use opencv::prelude::*;

use super::masks::Masks;
use super::{DetectError, EmptyPot};

/// A fitted rim.
#[derive(Debug, Clone, Copy)]
pub struct Rim {
    /// Centre (u, v) full-resolution px.
    pub center: [f64; 2],
    /// Radius (px).
    pub radius: f64,
    /// Octants of the circle with support (0..8).
    pub coverage: u32,
    /// Points that support the fit.
    pub support: usize,
    /// Supporting points per pixel of circumference (edge-image px).
    pub support_frac: f64,
}

/// How far (edge-image px) from a circle an edge point counts for its
/// arc (see [`RimEdges::arc_support`]): the fitted lip and a pixel either
/// side (1.0 and 2.5 moved the plants given a blocked free direction by
/// -1.4 to +2.1 points, those given a free one by -3.2 to +2.1).
pub const ARC_BAND_PX: f64 = 1.5;

/// Rim radius (px) the edge image is reduced to: enough for a sub-pixel
/// fit, and the cost of the edges and of the voting falls with its square.
const RIM_RADIUS_PX: f64 = 40.0;

/// The 3 x 3 Sobel derivatives (16-bit) of `src` along u and v, replicated
/// at the border: the rim edges' gradients.
fn sobel_xy(src: &Mat, gx: &mut Mat, gy: &mut Mat) -> Result<(), opencv::Error> {
    for (dx, dy, out) in [(1, 0, gx), (0, 1, gy)] {
        imgproc::sobel(
            src,
            out,
            CV_16S,
            dx,
            dy,
            3,
            1.0,
            0.0,
            core::BORDER_REPLICATE,
        )?;
    }
    Ok(())
}

/// The frame's edges for the rim fits, computed once per frame at a scale
/// where the expected rim radius is about `RIM_RADIUS_PX`: a Gaussian
/// blur (sigma 1.2), the Sobel gradients and Canny (25, 70, L2) on them.
/// [`RimEdges::update`] reuses the buffers from frame to frame.
#[derive(Default)]
pub struct RimEdges {
    /// Full-resolution px per edge-image px.
    pub scale: f64,
    /// The full-resolution frame's width and height (px).
    pub frame_size: [f64; 2],
    w: usize,
    h: usize,
    /// The edge pixels with a gradient (norm at least 1), row by row, left
    /// to right: column and unit gradient. Found once per frame: the rim
    /// fits' windows overlap, and most of their pixels are not edges.
    pts: Vec<EdgePoint>,
    /// Where each row's points start in `pts` (`h + 1` entries).
    row_start: Vec<usize>,
    /// The points of `pts` off a canopy interior (see
    /// [`RimEdges::mark_off_canopy`]) and where each row's start, with the
    /// mask and grid they were found for.
    off_canopy: Option<OffCanopy>,
    /// The camera whose lens imaged the frame: each rim is fitted where
    /// its lens's distortion is undone (see `UndoneLens`).
    pub lens: Option<crate::camera_model::CameraModel>,
    buf: [Mat; 5],
    canny: Canny,
}

/// The edge points off one canopy interior, found once per frame: each of
/// the frame's rim fits tested its window's points against the mask, and
/// the windows overlap (17 fits a frame on the 1280 x 960 bench frames).
struct OffCanopy {
    /// The mask's data address and size, and the edge-to-mask scales'
    /// bits: the fits take these points only for the same mask and grid.
    key: (usize, usize, usize, u64, u64),
    pts: Vec<EdgePoint>,
    row_start: Vec<usize>,
}

/// An edge pixel of [`RimEdges`]: its column and unit gradient.
#[derive(Debug, Clone, Copy)]
struct EdgePoint {
    x: usize,
    g: [f64; 2],
}

impl RimEdges {
    /// The edges of a full-resolution BGR frame for rims of radius `r` px,
    /// in place of the last frame's.
    pub fn update(&mut self, bgr: &Mat, r: f64) -> Result<(), DetectError> {
        let mut grey = std::mem::take(&mut self.buf[0]);
        imgproc::cvt_color(bgr, &mut grey, imgproc::COLOR_BGR2GRAY, 0)?;
        let done = self.update_from_grey(&grey, r);
        self.buf[0] = grey;
        done
    }

    /// As [`RimEdges::update`], from the frame's grey image (OpenCV's
    /// `COLOR_BGR2GRAY` of the full-resolution frame).
    pub fn update_from_grey(&mut self, grey: &Mat, r: f64) -> Result<(), DetectError> {
        let f = (r / RIM_RADIUS_PX).floor().clamp(1.0, 4.0) as i32;
        let [_, small, blur, gx, gy] = &mut self.buf;
        let full = grey;
        let grey = if f > 1 {
            imgproc::resize(
                full,
                small,
                core::Size::new(full.cols() / f, full.rows() / f),
                0.0,
                0.0,
                imgproc::INTER_AREA,
            )?;
            &*small
        } else {
            full
        };
        imgproc::gaussian_blur(
            grey,
            blur,
            core::Size::new(5, 5),
            1.2,
            1.2,
            core::BORDER_REPLICATE,
        )?;
        sobel_xy(blur, gx, gy)?;
        // The frame's own width and height over the integer factor: the
        // edge image covers (w / f) f full-resolution pixels.
        self.scale = f64::from(full.cols()) / f64::from(blur.cols().max(1));
        self.frame_size = [f64::from(full.cols()), f64::from(full.rows())];
        self.w = blur.cols().max(0) as usize;
        self.h = blur.rows().max(0) as usize;
        let (gx, gy) = (gx.data_typed::<i16>()?, gy.data_typed::<i16>()?);
        // Canny from these gradients: the same edges as from the image
        // (its own Sobel is this one), without computing them again.
        self.canny.run(gx, gy, self.w, self.h, 25.0, 70.0);
        let e = &self.canny.map;
        let pw = self.w + 2;
        self.off_canopy = None;
        self.pts.clear();
        self.row_start.clear();
        for y in 0..self.h {
            self.row_start.push(self.pts.len());
            let row = y * self.w;
            let pts = &mut self.pts;
            Canny::each_edge(&e[(y + 1) * pw + 1..(y + 1) * pw + 1 + self.w], |x| {
                let (g0, g1) = (f64::from(gx[row + x]), f64::from(gy[row + x]));
                let gn = dist(g0, g1);
                if gn >= 1.0 {
                    pts.push(EdgePoint {
                        x,
                        g: [g0 / gn, g1 / gn],
                    });
                }
            });
        }
        self.row_start.push(self.pts.len());
        Ok(())
    }

    /// Find once the edge points that the rim fits with masks `m` keep
    /// (those off `m`'s canopy interior, see [`refine_centre`]), for a
    /// working frame `sx` x `sy` full-resolution px per px; fits with
    /// other masks test their points themselves.
    pub fn mark_off_canopy(&mut self, m: &Masks, (sx, sy): (f64, f64)) -> Result<(), DetectError> {
        let c = m.canopy_interior.data_bytes()?;
        let (cw, ch) = (
            m.canopy_interior.cols().max(0) as usize,
            m.canopy_interior.rows().max(0) as usize,
        );
        let (ex, ey) = (self.scale / sx, self.scale / sy);
        let key = (c.as_ptr() as usize, cw, ch, ex.to_bits(), ey.to_bits());
        let mut off = OffCanopy {
            key,
            pts: Vec::with_capacity(self.pts.len()),
            row_start: Vec::with_capacity(self.h + 1),
        };
        for y in 0..self.h {
            off.row_start.push(off.pts.len());
            for p in &self.pts[self.row_start[y]..self.row_start[y + 1]] {
                if !near_canopy(c, cw, ch, (ex, ey), p.x as f64, y as f64) {
                    off.pts.push(*p);
                }
            }
        }
        off.row_start.push(off.pts.len());
        self.off_canopy = Some(off);
        Ok(())
    }

    fn to_edge(&self, p: [f64; 2]) -> [f64; 2] {
        [
            (p[0] + 0.5) / self.scale - 0.5,
            (p[1] + 0.5) / self.scale - 0.5,
        ]
    }

    /// Per sector of `measure::SECTORS` about the circle (`c`, `r`)
    /// (full-res px; the sectors of `measure::sector_at`), the share of its
    /// arc that shows a rim edge: edge points within [`ARC_BAND_PX`] of the
    /// circle with a radial gradient, per edge-image px of arc, at most 1.
    pub fn arc_support(&self, c: [f64; 2], r: f64) -> Vec<f64> {
        use super::measure::{sector_at, SECTORS};
        let mut hits = vec![0u32; SECTORS];
        let ce = self.to_edge(c);
        let re = r / self.scale;
        let (r0, r1) = (re - ARC_BAND_PX, re + ARC_BAND_PX);
        if self.h == 0 || re.is_nan() || re <= ARC_BAND_PX || !ce.iter().all(|v| v.is_finite()) {
            return vec![0.0; SECTORS];
        }
        let y0 = (ce[1] - r1).floor().max(0.0) as usize;
        let y1 = ((ce[1] + r1).ceil().max(0.0) as usize).min(self.h - 1);
        let (x0, x1) = (
            (ce[0] - r1).floor().max(0.0) as usize,
            (ce[0] + r1).ceil().max(0.0) as usize,
        );
        for y in y0..=y1 {
            let row = &self.pts[self.row_start[y]..self.row_start[y + 1]];
            let from = row.partition_point(|p| p.x < x0);
            for p in row[from..].iter().take_while(|p| p.x <= x1) {
                let (dx, dy) = (p.x as f64 - ce[0], y as f64 - ce[1]);
                let d = dist(dx, dy);
                if d < r0 || d > r1 || (p.g[0] * dx + p.g[1] * dy).abs() < 0.85 * d {
                    continue;
                }
                hits[sector_at(dx, dy)] += 1;
            }
        }
        let arc = std::f64::consts::TAU * re / SECTORS as f64;
        hits.iter()
            .map(|h| (f64::from(*h) / arc).min(1.0))
            .collect()
    }

    fn to_full(&self, p: [f64; 2]) -> [f64; 2] {
        [
            (p[0] + 0.5) * self.scale - 0.5,
            (p[1] + 0.5) * self.scale - 0.5,
        ]
    }
}

/// OpenCV's Canny from Sobel derivatives with the L2 norm
/// (`imgproc::canny_derivative(gx, gy, _, low, high, true)`, as OpenCV 4
/// computes it: the squared norms, the non-maximum suppression along the
/// gradient's sector with its integer tangent tests, and the hysteresis
/// over the 8-neighbours), into a map with a one-pixel frame; the same
/// edges (tested against OpenCV's on random images). Written out because
/// OpenCV's took 1.4 ms of a 1280 x 960 frame's 15 on its 640 x 480 edge
/// image, most of it in branches on each pixel's gradient sector: here the
/// suppression selects the neighbours without branches and vectorises
/// (rim_edges 2.95 -> 2.48 ms).
#[derive(Default)]
struct Canny {
    /// Squared gradient norms, `(w + 2) x (h + 2)`, 0 on the frame.
    mag: Vec<i32>,
    /// Per pixel (same grid): [`Canny::EDGE`], 0 (a candidate not reached
    /// by the hysteresis) or 1 (no edge; the frame).
    map: Vec<u8>,
    stack: Vec<usize>,
}

impl Canny {
    /// An edge pixel in [`Canny::map`].
    const EDGE: u8 = 2;

    fn run(&mut self, gx: &[i16], gy: &[i16], w: usize, h: usize, low: f64, high: f64) {
        let (low, high) = if low > high { (high, low) } else { (low, high) };
        // The thresholds on the squared norm, as OpenCV rounds them (the
        // norms are at most 2 x 2^30, which an i64 holds).
        let sq = |t: f64| {
            let t = t.min(32767.0);
            (if t > 0.0 { t * t } else { t }).floor() as i64
        };
        let (low, high) = (sq(low), sq(high));
        let pw = w + 2;
        // The frame rows and columns stay 0 (norms) and 1 (map) from frame
        // to frame of one size; everything else is written below.
        if self.mag.len() != pw * (h + 2) {
            self.mag.clear();
            self.mag.resize(pw * (h + 2), 0);
            self.map.clear();
            self.map.resize(pw * (h + 2), 1);
        }
        self.stack.clear();
        if w == 0 || h == 0 || gx.len() < w * h || gy.len() < w * h {
            return;
        }
        // Thresholds beyond the norms' range decide the same as the
        // clamped ones.
        let clamp = |t: i64| t.clamp(-1, i64::from(i32::MAX)) as i32;
        let (low, high) = (clamp(low), clamp(high));
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2.
            unsafe { self.suppress_avx2(gx, gy, w, h, low, high) };
        } else {
            self.suppress(gx, gy, w, h, low, high);
        }
        #[cfg(not(target_arch = "x86_64"))]
        self.suppress(gx, gy, w, h, low, high);
        let map = &mut self.map;
        for (y, row) in map.chunks_exact(pw).enumerate().skip(1).take(h) {
            Self::each_edge(row, |x| self.stack.push(y * pw + x));
        }
        while let Some(i) = self.stack.pop() {
            for j in [
                i - 1,
                i + 1,
                i - pw - 1,
                i - pw,
                i - pw + 1,
                i + pw - 1,
                i + pw,
                i + pw + 1,
            ] {
                if map[j] == 0 {
                    map[j] = Self::EDGE;
                    self.stack.push(j);
                }
            }
        }
    }

    /// `f(x)` for each [`Canny::EDGE`] of a row of the map, left to right.
    /// The map holds 0, 1 and 2 only, so an edge is a byte with bit 1 set:
    /// eight bytes without one are passed over at once (most of a row).
    fn each_edge(row: &[u8], mut f: impl FnMut(usize)) {
        const BIT1: u64 = 0x0202_0202_0202_0202;
        let mut words = row.chunks_exact(8);
        for (k, word) in words.by_ref().enumerate() {
            let v = u64::from_le_bytes(word.try_into().expect("8 bytes"));
            if v & BIT1 != 0 {
                for (j, b) in word.iter().enumerate() {
                    if *b == Self::EDGE {
                        f(8 * k + j);
                    }
                }
            }
        }
        let tail = row.len() - words.remainder().len();
        for (j, b) in words.remainder().iter().enumerate() {
            if *b == Self::EDGE {
                f(tail + j);
            }
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn suppress_avx2(
        &mut self,
        gx: &[i16],
        gy: &[i16],
        w: usize,
        h: usize,
        low: i32,
        high: i32,
    ) {
        self.suppress(gx, gy, w, h, low, high);
    }

    /// The squared norms, then each pixel's state before the hysteresis:
    /// [`Canny::EDGE`] for a local maximum along its gradient above
    /// `high`, 0 for one above `low`, 1 otherwise. Without branches (the
    /// sector's neighbours selected, not jumped to), so that the rows
    /// vectorise; the same tests as OpenCV's.
    #[inline(always)]
    fn suppress(&mut self, gx: &[i16], gy: &[i16], w: usize, h: usize, low: i32, high: i32) {
        let pw = w + 2;
        for y in 0..h {
            let (rx, ry) = (&gx[y * w..(y + 1) * w], &gy[y * w..(y + 1) * w]);
            let out = &mut self.mag[(y + 1) * pw + 1..(y + 1) * pw + 1 + w];
            for ((m, a), b) in out.iter_mut().zip(rx).zip(ry) {
                let (a, b) = (i32::from(*a), i32::from(*b));
                // At most 2 x 32768^2 - 1: wrapping as OpenCV's int would.
                *m = a.wrapping_mul(a).wrapping_add(b.wrapping_mul(b));
            }
        }
        for y in 0..h {
            // The rows above, at and below `y` in the framed grid.
            let (rows, map) = (&self.mag[y * pw..(y + 3) * pw], &mut self.map);
            let (up, rest) = rows.split_at(pw);
            let (mid, down) = rest.split_at(pw);
            nms_row(
                &gx[y * w..(y + 1) * w],
                &gy[y * w..(y + 1) * w],
                [up, mid, down],
                &mut map[(y + 1) * pw + 1..(y + 1) * pw + 1 + w],
                (low, high),
            );
        }
    }
}

/// One row of [`Canny::suppress`]: `rows` the norms of the rows above, at
/// and below it (`w + 2` each, from the frame's column left of x = 0).
#[inline(always)]
fn nms_row(rx: &[i16], ry: &[i16], rows: [&[i32]; 3], map: &mut [u8], (low, high): (i32, i32)) {
    // tan(22.5 deg) in 15-bit fixed point.
    const SHIFT: i32 = 15;
    const TG22: i32 = 13573;
    let w = map.len();
    let [up, mid, down] = rows;
    // `[x]`, `[x + 1]`, `[x + 2]` of a framed row are the left, middle and
    // right neighbours; all slices of length `w`, so that the loop has no
    // bounds checks and vectorises.
    let (ul, uc, ur) = (&up[..w], &up[1..w + 1], &up[2..w + 2]);
    let (ml, mc, mr) = (&mid[..w], &mid[1..w + 1], &mid[2..w + 2]);
    let (dl, dc, dr) = (&down[..w], &down[1..w + 1], &down[2..w + 2]);
    let (rx, ry) = (&rx[..w], &ry[..w]);
    for x in 0..w {
        let m = mc[x];
        // Wrapping: |gradient| < 2^15, so none of these overflow, and the
        // dev profile's overflow checks would keep the loop from
        // vectorising.
        let (xs, ys) = (i32::from(rx[x]), i32::from(ry[x]));
        let (ax, ay) = (xs.wrapping_abs(), ys.wrapping_abs() << SHIFT);
        let tg22x = ax.wrapping_mul(TG22);
        let tg67x = tg22x.wrapping_add(ax << (SHIFT + 1));
        let (horiz, vert) = (ay < tg22x, ay > tg67x);
        // On a diagonal, the neighbours along +x +y or +x -y. All eight
        // read, then selected: branches on the sector (random from pixel
        // to pixel) were most of the time.
        let anti = (xs ^ ys) < 0;
        let (l, r, u, d) = (ml[x], mr[x], uc[x], dc[x]);
        let (nw, ne, sw, se) = (ul[x], ur[x], dl[x], dr[x]);
        let (diag_behind, diag_ahead) = if anti { (ne, sw) } else { (nw, se) };
        let (line_behind, line_ahead) = if horiz { (l, r) } else { (u, d) };
        let diag = !(horiz | vert);
        let (behind, ahead) = if diag {
            (diag_behind, diag_ahead)
        } else {
            (line_behind, line_ahead)
        };
        // Strictly above the neighbour behind and at least the one ahead,
        // except on diagonals (strictly both).
        let max = (m > low) & (m > behind) & ((m > ahead) | (!diag & (m == ahead)));
        // 1 (no edge), else EDGE above `high`, else 0.
        map[x] = u8::from(!max) | (u8::from(max & (m > high)) << 1);
    }
}

/// Refine a pot centre from the rim edges around `guess` (full-res px);
/// `r` is the expected rim radius (full-res px).
pub fn refine_centre(
    edges: &RimEdges,
    m: &Masks,
    guess: [f64; 2],
    r: f64,
    (sx, sy): (f64, f64),
) -> Result<Option<Rim>, DetectError> {
    fit_rim(edges, Some(m), guess, r, (sx, sy), 3)
}

pub(crate) fn fit_rim(
    im: &RimEdges,
    m: Option<&Masks>,
    guess_full: [f64; 2],
    r_full: f64,
    (sx, sy): (f64, f64),
    min_octants: u32,
) -> Result<Option<Rim>, DetectError> {
    let (w, h) = (im.w as i32, im.h as i32);
    if w < 8 || h < 8 {
        return Ok(None);
    }
    let guess = im.to_edge(guess_full);
    let r = r_full / im.scale;
    let reach = 1.95 * r + 2.0;
    let x0 = ((guess[0] - reach).floor() as i32).clamp(0, w - 1);
    let y0 = ((guess[1] - reach).floor() as i32).clamp(0, h - 1);
    let x1 = ((guess[0] + reach).ceil() as i32).clamp(0, w - 1);
    let y1 = ((guess[1] + reach).ceil() as i32).clamp(0, h - 1);
    if x1 - x0 < 8 || y1 - y0 < 8 {
        return Ok(None);
    }
    let mut canopy = match m {
        Some(m) => Some((
            m.canopy_interior.data_bytes()?,
            m.canopy_interior.cols() as usize,
            m.canopy_interior.rows() as usize,
        )),
        None => None,
    };
    // Edge-image px to working px (the canopy mask's grid).
    let (ex, ey) = (im.scale / sx, im.scale / sy);
    // The points already found off this canopy, when they were.
    let (pts, row_start) = match (&canopy, &im.off_canopy) {
        (Some((c, cw, ch)), Some(off))
            if off.key == (c.as_ptr() as usize, *cw, *ch, ex.to_bits(), ey.to_bits()) =>
        {
            canopy = None;
            (&off.pts, &off.row_start)
        }
        _ => (&im.pts, &im.row_start),
    };
    // Edge pixels off the canopy, with their unit gradient.
    let mut edge_pts: Vec<(f64, f64, f64, f64)> = Vec::new();
    for ly in y0 as usize..=y1 as usize {
        let row = &pts[row_start[ly]..row_start[ly + 1]];
        let from = row.partition_point(|p| p.x < x0 as usize);
        for p in row[from..].iter().take_while(|p| p.x <= x1 as usize) {
            let (u, vv) = (p.x as f64, ly as f64);
            if let Some((c, cw, ch)) = canopy {
                if near_canopy(c, cw, ch, (ex, ey), u, vv) {
                    continue;
                }
            }
            edge_pts.push((u, vv, p.g[0], p.g[1]));
        }
    }
    // A first circle by gradient voting near the guess, so that a guess a
    // third of a radius off still finds its rim; the robust fit follows.
    let (seed, seed_r) = vote(&edge_pts, guess, r).unwrap_or((guess, r));
    // Edges with radial gradients near the seed circle, split by polarity:
    // a rim's lip has two concentric edges (to the soil and to the ground
    // outside) whose mix would pull the fit by up to half the lip; each
    // polarity alone is one edge.
    let mut outward: Vec<(f64, f64)> = Vec::new();
    let mut inward: Vec<(f64, f64)> = Vec::new();
    for &(u, vv, g0, g1) in &edge_pts {
        let (dx, dy) = (u - seed[0], vv - seed[1]);
        if surely_outside(dx * dx + dy * dy, 0.8 * seed_r, 1.2 * seed_r) {
            continue;
        }
        let d = dist(dx, dy);
        if d < 0.8 * seed_r || d > 1.2 * seed_r {
            continue;
        }
        let along = g0 * dx + g1 * dy;
        if along.abs() < 0.85 * d {
            continue;
        }
        if along > 0.0 {
            outward.push((u, vv));
        } else {
            inward.push((u, vv));
        }
    }
    // The points where the lens's distortion is undone (see `UndoneLens`).
    let undone = UndoneLens::about(im, guess);
    if let Some(l) = &undone {
        for set in [&mut outward, &mut inward] {
            *set = set.iter().filter_map(|q| l.undo(im, *q)).collect();
        }
    }
    let all: Vec<(f64, f64)> = outward.iter().chain(&inward).copied().collect();
    let start = match undone.as_ref().and_then(|l| l.undo(im, (seed[0], seed[1]))) {
        Some(s) => (s.0, s.1, seed_r),
        None => (seed[0], seed[1], seed_r),
    };
    let mut best: Option<CircleFit> = None;
    for pts in [&outward, &inward] {
        if let Some(f) = robust_circle(pts, start, r) {
            if f.coverage >= min_octants && best.as_ref().is_none_or(|b| f.support > b.support) {
                best = Some(f);
            }
        }
    }
    let Some(CircleFit {
        c,
        coverage,
        support,
    }) = best.or_else(|| robust_circle(&all, start, r))
    else {
        return Ok(None);
    };
    // Back through the lens; the undone radius is the oval's mean.
    let c = match &undone {
        Some(l) => {
            let q = l.redo(im, (c.0, c.1));
            (q.0, q.1, c.2)
        }
        None => c,
    };
    let shift = (c.0 - guess[0]).hypot(c.1 - guess[1]);
    let min_support = ((0.5 * r) as usize).max(12);
    if coverage < min_octants
        || support < min_support
        || !(0.7 * r..=1.3 * r).contains(&c.2)
        || shift > 0.6 * r
    {
        return Ok(None);
    }
    Ok(Some(Rim {
        center: im.to_full([c.0, c.1]),
        radius: c.2 * im.scale,
        coverage,
        support,
        support_frac: support as f64 / (std::f64::consts::TAU * c.2).max(1.0),
    }))
}

/// A rim's edge points where the lens's distortion is undone: off the axis
/// the lens images a rim as an oval, shorter along the radius from the
/// principal point than across it (6 % for the nominal lens 300 px off the
/// axis of an 800 x 600 frame), and a circle fitted to the arcs of one side
/// (the other often under leaves) ran outward by up to 4 % of a radius and
/// came out long. Each point goes through the lens's inverse into ideal
/// (pinhole) pixels, about the guess, scaled by the lens's mean local
/// stretch so that lengths stay those of the frame; the fitted centre goes
/// back through the lens.
#[derive(Debug, Clone, Copy)]
struct UndoneLens<'a> {
    lens: &'a crate::camera_model::CameraModel,
    /// The guess (edge-image px), and where it is in ideal full-res px.
    o: (f64, f64),
    o_ideal: [f64; 2],
    /// Ideal full-res px to undone edge-image px: the lens's mean local
    /// stretch (`sqrt(det J)`) over the edge image's scale.
    k: f64,
}

impl<'a> UndoneLens<'a> {
    /// About the guess `o` (edge-image px) of `im`; `None` without a lens
    /// or where it cannot be undone.
    fn about(im: &'a RimEdges, o: [f64; 2]) -> Option<Self> {
        let lens = im.lens.as_ref()?;
        let o_ideal = Self::ideal(lens, im.to_full(o))?;
        // The lens's local stretch from its derivatives at the guess.
        let i = &lens.intrinsics;
        let n = [(o_ideal[0] - i.cx) / i.fx, (o_ideal[1] - i.cy) / i.fy];
        let h = 1e-5;
        let (ax, ay) = lens.distort(n[0] + h, n[1]);
        let (bx, by) = lens.distort(n[0] - h, n[1]);
        let (cx, cy) = lens.distort(n[0], n[1] + h);
        let (dx, dy) = lens.distort(n[0], n[1] - h);
        let det = ((ax - bx) * (cy - dy) - (cx - dx) * (ay - by)) / (4.0 * h * h);
        if !(det.is_finite() && det > 1e-6) {
            return None;
        }
        Some(UndoneLens {
            lens,
            o: (o[0], o[1]),
            o_ideal,
            k: det.sqrt() / im.scale,
        })
    }

    /// Full-res px `p` in ideal px, or `None` far outside the lens's field.
    fn ideal(lens: &crate::camera_model::CameraModel, p: [f64; 2]) -> Option<[f64; 2]> {
        let i = &lens.intrinsics;
        let (x, y) = lens.undistort((p[0] - i.cx) / i.fx, (p[1] - i.cy) / i.fy)?;
        Some([x * i.fx + i.cx, y * i.fy + i.cy])
    }

    /// An edge-image point, undone.
    fn undo(&self, im: &RimEdges, p: (f64, f64)) -> Option<(f64, f64)> {
        let q = Self::ideal(self.lens, im.to_full([p.0, p.1]))?;
        Some((
            self.o.0 + (q[0] - self.o_ideal[0]) * self.k,
            self.o.1 + (q[1] - self.o_ideal[1]) * self.k,
        ))
    }

    /// An undone point back in the edge image (the inverse of
    /// [`UndoneLens::undo`]).
    fn redo(&self, im: &RimEdges, q: (f64, f64)) -> (f64, f64) {
        let i = &self.lens.intrinsics;
        let ideal = [
            self.o_ideal[0] + (q.0 - self.o.0) / self.k,
            self.o_ideal[1] + (q.1 - self.o.1) / self.k,
        ];
        let (xd, yd) = self
            .lens
            .distort((ideal[0] - i.cx) / i.fx, (ideal[1] - i.cy) / i.fy);
        let e = im.to_edge([xd * i.fx + i.cx, yd * i.fy + i.cy]);
        (e[0], e[1])
    }
}

/// Whether the edge pixel (`u`, `v`) falls on a canopy interior `c` (`cw`
/// x `ch`, working px; `ex`, `ey` edge-image px to working px) or next to
/// it (its four neighbours).
fn near_canopy(c: &[u8], cw: usize, ch: usize, (ex, ey): (f64, f64), u: f64, v: f64) -> bool {
    let cx = (((u + 0.5) * ex) as usize).min(cw - 1);
    let cy = (((v + 0.5) * ey) as usize).min(ch - 1);
    let near = |x: usize, y: usize| c[y * cw + x] != 0;
    near(cx, cy)
        || near(cx.saturating_sub(1), cy)
        || near((cx + 1).min(cw - 1), cy)
        || near(cx, cy.saturating_sub(1))
        || near(cx, (cy + 1).min(ch - 1))
}

/// A robust circle fit and its support.
struct CircleFit {
    /// Centre x, y and radius.
    c: (f64, f64, f64),
    /// Octants with supporting points.
    coverage: u32,
    /// Points within the tolerance of the circle.
    support: usize,
}

/// Kasa fits re-weighted with Tukey's biweight (a wide scale first, then
/// 6 % of the expected radius `r`), from `start`; `None` with fewer than 12
/// points or a degenerate fit.
fn robust_circle(pts: &[(f64, f64)], start: (f64, f64, f64), r: f64) -> Option<CircleFit> {
    if pts.len() < 12 {
        return None;
    }
    let mut c = start;
    let mut weights = vec![1.0f64; pts.len()];
    for it in 0..8 {
        let scale = if it < 2 {
            0.25 * r
        } else {
            (0.06 * r).max(1.5)
        };
        biweights(pts, c, scale, &mut weights);
        c = kasa(pts, &weights)?;
    }
    let tol = (0.06 * r).max(1.5);
    let mut octants = [false; 8];
    let mut support = 0;
    for p in pts {
        if (dist(p.0 - c.0, p.1 - c.1) - c.2).abs() < tol {
            support += 1;
            octants[octant(*p, (c.0, c.1))] = true;
        }
    }
    Some(CircleFit {
        c,
        coverage: octants.iter().filter(|o| **o).count() as u32,
        support,
    })
}

/// The octant (0..8, counter-clockwise in image angles from +u) of point
/// `p` seen from `c`.
pub(crate) fn octant(p: (f64, f64), c: (f64, f64)) -> usize {
    let a = (p.1 - c.1)
        .atan2(p.0 - c.0)
        .rem_euclid(std::f64::consts::TAU);
    ((a / std::f64::consts::TAU * 8.0) as usize).min(7)
}

/// The length of (`dx`, `dy`) as `sqrt(dx^2 + dy^2)`: for the distances
/// of the rim fits (at most a few thousand px, far from overflow and
/// underflow) within an ulp of `hypot`, which glibc computes at several
/// times the cost (a test checks the ulp).
#[inline]
pub(crate) fn dist(dx: f64, dy: f64) -> f64 {
    (dx * dx + dy * dy).sqrt()
}

/// Tukey's biweight of each point's distance from circle `c` (u, v,
/// radius) at `scale`, into `weights`.
pub(crate) fn biweights(pts: &[(f64, f64)], c: (f64, f64, f64), scale: f64, weights: &mut [f64]) {
    for (wk, p) in weights.iter_mut().zip(pts) {
        let res = (dist(p.0 - c.0, p.1 - c.1) - c.2) / scale;
        *wk = if res.abs() < 1.0 {
            (1.0 - res * res).powi(2)
        } else {
            0.0
        };
    }
}

/// Circle by gradient voting: each edge point votes along its gradient (both
/// senses) for centres at radii 0.65..1.35 `r`, within 0.6 `r` of `guess`;
/// votes are weighted by 1 / radius so that circles of every size score
/// alike. The radius is then the mode of the distances of the edge points
/// whose gradient points along the radius. `None` when nothing votes.
fn vote(pts: &[(f64, f64, f64, f64)], guess: [f64; 2], r: f64) -> Option<([f64; 2], f64)> {
    let grid = VoteGrid::around(guess, r);
    let VoteGrid {
        ox,
        oy,
        reach,
        n,
        r_lo,
        r_hi,
        ..
    } = grid;
    if pts.is_empty() || n < 3 {
        return None;
    }
    let mut acc = vec![0.0f32; n * n];
    let ws = grid.weights();
    cast_votes(pts, &grid, &ws, &mut acc);
    // 3x3 box smoothing, then the best cell inside the search disc.
    let mut best = (0.0f32, 0usize, 0usize);
    // A row's 3 x 3 sums at once (`sums[ix - 1]`), each added in the order
    // a cell's own loop would add them (from 0, the rows top down, each
    // left to right): the same sums, in passes that vectorise.
    let mut sums = vec![0.0f32; n - 2];
    for iy in 1..n - 1 {
        sums.fill(0.0);
        for jy in iy - 1..=iy + 1 {
            let row = &acc[jy * n..(jy + 1) * n];
            for jx in 0..3 {
                for (s, a) in sums.iter_mut().zip(&row[jx..jx + n - 2]) {
                    *s += *a;
                }
            }
        }
        for ix in 1..n - 1 {
            let (dx, dy) = (ix as f64 - reach, iy as f64 - reach);
            if cmp_hypot(dx, dy, reach) == Some(Ordering::Greater) {
                continue;
            }
            let sum = sums[ix - 1];
            if sum > best.0 {
                best = (sum, ix, iy);
            }
        }
    }
    if best.0 <= 0.0 {
        return None;
    }
    let c = [ox + best.1 as f64, oy + best.2 as f64];
    let bins = (r_hi - r_lo + 1).max(1) as usize;
    let mut hist = vec![0.0f64; bins];
    for &(u, v, g0, g1) in pts {
        let (dx, dy) = (u - c[0], v - c[1]);
        // Only distances that round into the histogram count.
        let (lo, hi) = (f64::from(r_lo) - 0.5, f64::from(r_hi) + 0.5);
        if surely_outside(dx * dx + dy * dy, lo, hi) {
            continue;
        }
        let d = dist(dx, dy);
        if d <= 0.0 || (g0 * dx + g1 * dy).abs() < 0.85 * d {
            continue;
        }
        let b = d.round() as i32 - r_lo;
        if (0..bins as i32).contains(&b) {
            hist[b as usize] += 1.0 / d;
        }
    }
    let smooth = |i: usize| {
        let at = |j: isize| {
            if j < 0 || j as usize >= bins {
                0.0
            } else {
                hist[j as usize]
            }
        };
        let i = i as isize;
        at(i - 1) + 2.0 * at(i) + at(i + 1)
    };
    let (bi, bv) = (0..bins)
        .map(|i| (i, smooth(i)))
        .fold((0, 0.0), |b, x| if x.1 > b.1 { x } else { b });
    if bv <= 0.0 {
        return None;
    }
    Some((c, f64::from(r_lo) + bi as f64))
}

/// The accumulator of [`vote`]: `n` x `n` cells from (`ox`, `oy`) (edge
/// px), a centre `c` landing in the cell `round(c - o)` when `0 <= c - o <
/// lim`; radii `r_lo..=r_hi`, those from `rho0` (at least 1) voting (their
/// weights in [`cast_votes`]' `ws`, see [`VoteGrid::weights`]); only cells
/// within `reach` (and their 3 x 3 sums) are read.
struct VoteGrid {
    ox: f64,
    oy: f64,
    reach: f64,
    n: usize,
    lim: f64,
    r_lo: i32,
    rho0: i32,
    r_hi: i32,
}

impl VoteGrid {
    /// The accumulator for rims of radius about `r` (edge px) whose centre
    /// is within 0.6 `r` of `guess`: radii 0.65-1.35 `r`.
    fn around(guess: [f64; 2], r: f64) -> Self {
        let reach = 0.6 * r;
        let n = (2.0 * reach).ceil() as usize + 1;
        let (r_lo, r_hi) = ((0.65 * r).floor() as i32, (1.35 * r).ceil() as i32);
        VoteGrid {
            ox: guess[0] - reach,
            oy: guess[1] - reach,
            reach,
            n,
            // A centre `c` falls in the accumulator when `0 <= c` and
            // `round(c) < n`, that is `c < n - 0.5`.
            lim: n as f64 - 0.5,
            r_lo,
            rho0: r_lo.max(1),
            r_hi,
        }
    }

    /// The votes' weights, 1 / radius, for radii `rho0..=r_hi`: circles
    /// of every size score alike.
    fn weights(&self) -> Vec<f32> {
        (self.rho0..=self.r_hi)
            .map(|rho| (1.0 / f64::from(rho)) as f32)
            .collect()
    }
}

/// The votes of [`vote`] into `acc`. With AVX2 where the CPU has it: the
/// same arithmetic (no fused operations), so the same sums, in wider
/// vectors (the votes were a sixth of the frame's time).
fn cast_votes(pts: &[(f64, f64, f64, f64)], g: &VoteGrid, ws: &[f32], acc: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2.
        unsafe { cast_votes_avx2(pts, g, ws, acc) };
        return;
    }
    cast_votes_with(pts, g, ws, acc);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn cast_votes_avx2(pts: &[(f64, f64, f64, f64)], g: &VoteGrid, ws: &[f32], acc: &mut [f32]) {
    cast_votes_with(pts, g, ws, acc);
}

#[inline(always)]
fn cast_votes_with(pts: &[(f64, f64, f64, f64)], g: &VoteGrid, ws: &[f32], acc: &mut [f32]) {
    let &VoteGrid {
        ox,
        oy,
        reach,
        n,
        lim,
        rho0,
        r_hi,
        ..
    } = g;
    // Through i32 without the saturating cast's checks (between f64 and
    // u64 the baseline target converts with a branchy sequence): `c` is
    // 0 or in `[0, n - 0.5)` (see below), and n is small.
    let round = |c: f64| -> u32 {
        // SAFETY: `c` is finite and in [0, n), so it fits an i32.
        let t: i32 = unsafe { c.to_int_unchecked() };
        t.wrapping_add(i32::from(c - f64::from(t) >= 0.5)) as u32
    };
    // Only cells within `reach + sqrt 2` of the accumulator's centre are
    // ever read (the search disc and its 3 x 3 sums), and a vote lands in
    // a cell within 0.71 of its centre: votes farther than `reach + 3`
    // from the centre cannot count, so each ray is clipped to that disc
    // (widened by 1 for the rounding, far above that of the reciprocal),
    // which spares the square's corners (a fifth of the votes). The clip
    // only skips radii: the test of each vote decides where it lands (so
    // the few radii between the disc and the square's sides are tested
    // rather than clipped, which cost more per ray than they do).
    let r_read = reach + 3.0;
    let (rho0_f, r_hi_f) = (f64::from(rho0), f64::from(r_hi));
    // One ray's cells (`u32::MAX`: off the accumulator), found first in a
    // pass that vectorises, then added to in order of the radius.
    let mut cells = vec![u32::MAX; ws.len()];
    let nn = n as u32;
    for &(u, v, g0, g1) in pts {
        let (px, py) = (u - ox - reach, v - oy - reach);
        let ss = g0 * g0 + g1 * g1;
        let pq = px * px + py * py - r_read * r_read;
        // |p + t s|^2 <= r_read^2 for t in [t0, t1], s = sgn g: the same
        // discriminant for both senses.
        let b1 = px * g0 + py * g1;
        let disc = b1 * b1 - ss * pq;
        if !(disc >= 0.0 && ss > 0.5) {
            continue;
        }
        let (sq, rss) = (disc.sqrt(), 1.0 / ss);
        for sgn in [-1.0, 1.0] {
            let b = sgn * b1;
            let (t0, t1) = ((-b - sq) * rss - 1.0, (-b + sq) * rss + 1.0);
            // (Plain comparisons: no NaN here, `disc >= 0`.)
            let lo = (if t0 > rho0_f { t0 } else { rho0_f }).ceil() as i32;
            let hi = (if t1 < r_hi_f { t1 } else { r_hi_f }).floor() as i32;
            if lo > hi {
                continue;
            }
            // Within `rho0..=r_hi`: at most `ws.len()` radii.
            let (m, first) = ((hi - lo + 1) as usize, (lo - rho0) as usize);
            for (k, cell) in cells[..m].iter_mut().enumerate() {
                // (Wrapping: `lo + k <= r_hi`; the overflow checks of the
                // dev profile would keep the loop from vectorising.)
                let rho = f64::from(lo.wrapping_add(k as i32));
                let (cx, cy) = (u + sgn * rho * g0 - ox, v + sgn * rho * g1 - oy);
                // A centre `c` falls in the accumulator when `0 <= c` and
                // `round(c) < n`, that is `c < n - 0.5`; rounded by hand
                // (`f64::round` is a libm call on the baseline x86-64
                // target; for `0 <= c < n` this is the same rounding, half
                // away from zero), and only where it lands. Without
                // branches, so that the loop vectorises.
                let land = (cx >= 0.0) & (cx < lim) & (cy >= 0.0) & (cy < lim);
                let (x, y) = (if land { cx } else { 0.0 }, if land { cy } else { 0.0 });
                let at = round(y).wrapping_mul(nn).wrapping_add(round(x));
                *cell = if land { at } else { u32::MAX };
            }
            // Along the ray the centre moves monotonically, so the radii
            // that land are one run, added in order as a loop over the
            // radii would. (No cell gets votes from both senses of one
            // point, so the sums add in the same order as one sense after
            // the other at each radius would.)
            for (&cell, &w) in cells[..m].iter().zip(&ws[first..first + m]) {
                if cell != u32::MAX {
                    acc[cell as usize] += w;
                }
            }
        }
    }
}

/// Whether a point at squared distance `q` is surely closer than `lo` or
/// farther than `hi` (`lo` <= 0: never closer), with a margin far above
/// the rounding of `q` and of `hypot`: where a test of `hypot` against such
/// bounds is certain, the seed band and the radius histogram skip `hypot`
/// (a libm call). False for NaN.
pub(super) fn surely_outside(q: f64, lo: f64, hi: f64) -> bool {
    (lo > 0.0 && q < lo * lo * (1.0 - 1e-9)) || q > hi * hi * (1.0 + 1e-9)
}

/// Whether a point at squared distance `q` lies in the annulus `lo..=hi`
/// as `hypot` would have it, where that is certain from `q` (margins as
/// in [`surely_outside`]; `lo` <= 0: no inner bound); `None` near a bound,
/// for `hi` <= 0 and for NaN, where `hypot` must decide.
pub(super) fn surely_in_annulus(q: f64, lo: f64, hi: f64) -> Option<bool> {
    if surely_outside(q, lo, hi) {
        return Some(false);
    }
    let above_lo = lo <= 0.0 || q > lo * lo * (1.0 + 1e-9);
    let below_hi = hi > 0.0 && q < hi * hi * (1.0 - 1e-9);
    (above_lo && below_hi).then_some(true)
}

/// `dx.hypot(dy).partial_cmp(&r)`, from the squared distance where that is
/// certain (margins as in [`surely_outside`]): the libm call only near the
/// circle or for non-finite input.
pub(super) fn cmp_hypot(dx: f64, dy: f64, r: f64) -> Option<Ordering> {
    let q = dx * dx + dy * dy;
    if r > 0.0 {
        if q < r * r * (1.0 - 1e-9) {
            return Some(Ordering::Less);
        }
        if q > r * r * (1.0 + 1e-9) {
            return Some(Ordering::Greater);
        }
    }
    dx.hypot(dy).partial_cmp(&r)
}

/// Weighted algebraic (Kasa) circle fit: `x^2 + y^2 + D x + E y + F = 0`.
pub(crate) fn kasa(pts: &[(f64, f64)], w: &[f64]) -> Option<(f64, f64, f64)> {
    let (mut mx, mut my, mut sw) = (0.0, 0.0, 0.0);
    for (p, wk) in pts.iter().zip(w) {
        mx += wk * p.0;
        my += wk * p.1;
        sw += wk;
    }
    if sw < 6.0 {
        return None;
    }
    let (mx, my) = (mx / sw, my / sw);
    let mut a = Matrix3::zeros();
    let mut b = Vector3::zeros();
    for (p, wk) in pts.iter().zip(w) {
        let (x, y) = (p.0 - mx, p.1 - my);
        let row = Vector3::new(x, y, 1.0);
        let z = -(x * x + y * y);
        a += *wk * row * row.transpose();
        b += *wk * z * row;
    }
    let s = a.lu().solve(&b)?;
    let (cx, cy) = (-s[0] / 2.0, -s[1] / 2.0);
    let r2 = cx * cx + cy * cy - s[2];
    if r2 <= 0.0 {
        return None;
    }
    Some((cx + mx, cy + my, r2.sqrt()))
}

/// Smallest share of soil-coloured pixels in an empty pot's middle.
const MIN_SOIL_SHARE: f64 = 0.4;

/// The share of the pixels in a disc of radius `rr` around `c` (working
/// px) of a `w` x `h` grid for which `test(index)` holds; 0 for an empty
/// disc.
pub(crate) fn disc_share(
    w: usize,
    h: usize,
    c: (f64, f64),
    rr: f64,
    test: impl Fn(usize) -> bool,
) -> f64 {
    let (mut n, mut hit) = (0u32, 0u32);
    let (x0, x1) = (
        (c.0 - rr).floor().max(0.0) as usize,
        ((c.0 + rr).ceil().max(0.0) as usize).min(w - 1),
    );
    let (y0, y1) = (
        (c.1 - rr).floor().max(0.0) as usize,
        ((c.1 + rr).ceil().max(0.0) as usize).min(h - 1),
    );
    for y in y0..=y1 {
        for x in x0..=x1 {
            if cmp_hypot(x as f64 - c.0, y as f64 - c.1, rr).is_some_and(Ordering::is_le) {
                n += 1;
                hit += u32::from(test(y * w + x));
            }
        }
    }
    if n == 0 {
        0.0
    } else {
        f64::from(hit) / f64::from(n)
    }
}

/// Whether the BGR pixel `i` of `data` is soil-coloured (brown: R > G > B,
/// R - B > 12).
pub(super) fn is_soil(data: &[u8], i: usize) -> bool {
    let (b, g, r) = (
        i32::from(data[3 * i]),
        i32::from(data[3 * i + 1]),
        i32::from(data[3 * i + 2]),
    );
    r > g && g > b && r - b > 12
}

/// Rim candidates: Hough circles (centre u, v and radius, working px) of
/// 0.7-1.3 pot radii `r` in the working-resolution frame, at least 1.5 `r`
/// apart. Computed once per frame for [`empty_pots`] and for the plants
/// under a neighbour's canopy (see [`super::hidden`]).
pub fn rim_candidates(small: &Mat, r: f64) -> Result<Vec<(f64, f64, f64)>, DetectError> {
    let mut grey = Mat::default();
    imgproc::cvt_color(small, &mut grey, imgproc::COLOR_BGR2GRAY, 0)?;
    let mut blur = Mat::default();
    imgproc::gaussian_blur(
        &grey,
        &mut blur,
        core::Size::new(5, 5),
        1.0,
        1.0,
        core::BORDER_REPLICATE,
    )?;
    let mut circles = Vector::<core::Vec3f>::new();
    imgproc::hough_circles(
        &blur,
        &mut circles,
        imgproc::HOUGH_GRADIENT,
        1.0,
        1.5 * r,
        90.0,
        (0.9 * r).clamp(10.0, 40.0),
        (0.7 * r) as i32,
        (1.3 * r).ceil() as i32,
    )?;
    Ok(circles
        .iter()
        .map(|c| (f64::from(c[0]), f64::from(c[1]), f64::from(c[2])))
        .collect())
}

/// The rim octants an empty pot needs where a Hough circle proposed it.
pub const EMPTY_POT_OCTANTS: u32 = 5;

/// A pot whose rim was fitted is bare (an empty pot, not a plant) when the
/// disc of half its rim radius holds no more than [`BARE_CANOPY_MAX`] of
/// canopy and at least [`BARE_SOIL_MIN`] of soil: a plant's crown covers
/// its pot's middle. Over the fixtures and sixteen other sets (3,581
/// rim-fitted plants), 14 of the 28 reported on an empty pot had a middle
/// so bare, and no true plant did (one did at 3 % of canopy and 80 % of
/// soil; at 90 % of soil, 13 of the 14).
pub const BARE_CANOPY_MAX: f64 = 0.01;
/// The least share of soil in a bare pot's middle (see [`BARE_CANOPY_MAX`]).
pub const BARE_SOIL_MIN: f64 = 0.8;

/// Whether the pot of centre `c` and rim radius `r` (working px) is bare
/// (see [`BARE_CANOPY_MAX`]) in the working frame `small` (BGR) with its
/// canopy mask `canopy` (`w` x `h`).
pub fn is_bare_pot(
    canopy: &[u8],
    small: &[u8],
    (w, h): (usize, usize),
    c: (f64, f64),
    r: f64,
) -> bool {
    let inner = 0.5 * r;
    disc_share(w, h, c, inner, |i| canopy[i] != 0) <= BARE_CANOPY_MAX
        && disc_share(w, h, c, inner, |i| is_soil(small, i)) >= BARE_SOIL_MIN
}

/// Empty pots: candidates (`circles`: centre and radius, working px, such
/// as the rim candidates of [`rim_candidates`], each confirmed by a rim
/// fit over `min_octants` octants on the frame's rim edges) with almost
/// no canopy in their inner part, soil in their middle and no plant or
/// other pot (`plants_full`, full-res px) nearby.
pub fn empty_pots(
    edges: &RimEdges,
    small: &Mat,
    m: &Masks,
    (circles, min_octants): (&[(f64, f64, f64)], u32),
    plants_full: &[[f64; 2]],
    r: f64,
    (sx, sy): (f64, f64),
) -> Result<Vec<EmptyPot>, DetectError> {
    let canopy = m.canopy.data_bytes()?;
    let colours = small.data_bytes()?;
    let (w, h) = (m.canopy.cols() as usize, m.canopy.rows() as usize);
    let s = 0.5 * (sx + sy);
    let mut out: Vec<EmptyPot> = Vec::new();
    for &(cx, cy, cr) in circles {
        // Canopy in the inner part of the rim (a green pot's own wall and
        // rim are outside it).
        if disc_share(w, h, (cx, cy), 0.7 * cr, |i| canopy[i] != 0) > 0.1 {
            continue;
        }
        // An empty pot holds soil in its middle; a ring in a mesh bench or
        // a tray's pattern does not.
        if disc_share(w, h, (cx, cy), 0.6 * cr, |i| is_soil(colours, i)) < MIN_SOIL_SHARE {
            continue;
        }
        let full = super::measure::work_to_full((sx, sy), cx, cy);
        if plants_full
            .iter()
            .any(|p| (p[0] - full[0]).hypot(p[1] - full[1]) < 1.3 * r * s)
        {
            continue;
        }
        let Some(rim) = fit_rim(edges, None, full, cr * s, (sx, sy), min_octants)? else {
            continue;
        };
        if out
            .iter()
            .any(|e| (e.center_px[0] - rim.center[0]).hypot(e.center_px[1] - rim.center[1]) < r * s)
        {
            continue;
        }
        out.push(EmptyPot {
            center_px: rim.center,
            radius_px: rim.radius,
            confidence: (0.5 + 0.5 * f64::from(rim.coverage) / 8.0).min(1.0),
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_edge_finds_every_edge_in_order() {
        for len in [0usize, 1, 7, 8, 9, 16, 23, 642] {
            let row: Vec<u8> = (0..len).map(|i| ((i * i + 3 * i) % 7 % 3) as u8).collect();
            let mut got = Vec::new();
            Canny::each_edge(&row, |x| got.push(x));
            let want: Vec<usize> = (0..len).filter(|&i| row[i] == Canny::EDGE).collect();
            assert_eq!(got, want, "len {len}");
        }
    }

    #[test]
    fn canny_is_opencvs() {
        use opencv::core::{Scalar, CV_8UC1};
        for (k, (w, h)) in [(640, 480), (37, 23), (1, 9), (9, 1), (200, 150)]
            .into_iter()
            .enumerate()
        {
            for blur_sigma in [0.0, 1.2, 3.0] {
                let mut img =
                    Mat::new_rows_cols_with_default(h, w, CV_8UC1, Scalar::all(0.0)).unwrap();
                core::set_rng_seed(k as i32 + 17).unwrap();
                core::randu(&mut img, &Scalar::all(0.0), &Scalar::all(256.0)).unwrap();
                // Rims and leaves: a few discs and lines over the noise.
                for c in 0..6 {
                    imgproc::circle(
                        &mut img,
                        core::Point::new((c * 53) % w.max(1), (c * 31) % h.max(1)),
                        9 + 7 * c,
                        Scalar::all(f64::from(40 * c)),
                        if c % 2 == 0 { -1 } else { 3 },
                        imgproc::LINE_8,
                        0,
                    )
                    .unwrap();
                }
                let mut blur = img.clone();
                if blur_sigma > 0.0 {
                    imgproc::gaussian_blur(
                        &img,
                        &mut blur,
                        core::Size::new(0, 0),
                        blur_sigma,
                        blur_sigma,
                        core::BORDER_REPLICATE,
                    )
                    .unwrap();
                }
                let (mut gx, mut gy) = (Mat::default(), Mat::default());
                sobel_xy(&blur, &mut gx, &mut gy).unwrap();
                for (lo, hi) in [(25.0, 70.0), (70.0, 25.0), (0.0, 10.0), (100.0, 400.0)] {
                    let mut cv = Mat::default();
                    imgproc::canny_derivative(&gx, &gy, &mut cv, lo, hi, true).unwrap();
                    let mut ours = Canny::default();
                    let (w, h) = (w as usize, h as usize);
                    ours.run(
                        gx.data_typed::<i16>().unwrap(),
                        gy.data_typed::<i16>().unwrap(),
                        w,
                        h,
                        lo,
                        hi,
                    );
                    let cv = cv.data_bytes().unwrap();
                    let mut n = 0;
                    for y in 0..h {
                        for x in 0..w {
                            let edge = ours.map[(y + 1) * (w + 2) + x + 1] == Canny::EDGE;
                            assert_eq!(edge, cv[y * w + x] != 0, "{w}x{h} {lo}/{hi} at {x},{y}");
                            n += usize::from(edge);
                        }
                    }
                    if w * h > 1000 && lo == 25.0 {
                        assert!(n > 0, "{w}x{h}: no edges");
                    }
                }
            }
        }
    }

    #[test]
    fn a_rim_off_the_axis_is_fitted_where_it_is_with_the_lens_undone() {
        use crate::camera_model::CameraModel;
        use opencv::core::{Point, Scalar, Vector, CV_8UC3};
        // A rim of 50 ideal px 300 px right of and below the axis of the
        // nominal lens (barrel, k1 -0.12), imaged through it: a light
        // ring on a dark bench, whose lower right half is under leaves.
        let lens = CameraModel::nominal().scaled_to(800, 600);
        let i = lens.intrinsics;
        let c_ideal = [i.cx + 260.0, i.cy + 150.0];
        let image = |a: f64, rr: f64| {
            let p = [c_ideal[0] + rr * a.cos(), c_ideal[1] + rr * a.sin()];
            let (x, y) = lens.distort((p[0] - i.cx) / i.fx, (p[1] - i.cy) / i.fy);
            Point::new(
                (x * i.fx + i.cx).round() as i32,
                (y * i.fy + i.cy).round() as i32,
            )
        };
        let ring = |rr: f64| -> Vector<Point> {
            (0..360)
                .map(|k| image(f64::from(k).to_radians(), rr))
                .collect()
        };
        let mut img =
            Mat::new_rows_cols_with_default(600, 800, CV_8UC3, Scalar::all(40.0)).unwrap();
        let rings = Vector::<Vector<Point>>::from_iter([ring(50.0), ring(46.0)]);
        imgproc::fill_poly(
            &mut img,
            &rings,
            Scalar::all(200.0),
            imgproc::LINE_8,
            0,
            Point::default(),
        )
        .unwrap();
        let leaf: Vector<Point> = (-40..=130)
            .map(|k| image(f64::from(k).to_radians(), 62.0))
            .chain([image(0.0, 0.0)])
            .collect();
        imgproc::fill_poly(
            &mut img,
            &Vector::<Vector<Point>>::from_iter([leaf]),
            Scalar::new(40.0, 120.0, 40.0, 0.0),
            imgproc::LINE_8,
            0,
            Point::default(),
        )
        .unwrap();
        let (xd, yd) = lens.distort((c_ideal[0] - i.cx) / i.fx, (c_ideal[1] - i.cy) / i.fy);
        let truth = [xd * i.fx + i.cx, yd * i.fy + i.cy];
        let err = |with_lens: bool| {
            let mut edges = RimEdges::default();
            edges.update(&img, 48.0).unwrap();
            edges.lens = with_lens.then_some(lens);
            let guess = [truth[0] - 4.0, truth[1] + 3.0];
            let rim = fit_rim(&edges, None, guess, 48.0, (1.0, 1.0), 3)
                .unwrap()
                .unwrap();
            (rim.center[0] - truth[0]).hypot(rim.center[1] - truth[1])
        };
        let (with, without) = (err(true), err(false));
        assert!(with < 0.6, "{with} px with the lens undone");
        assert!(without > 2.0 * with, "{without} px without, {with} px with");
    }

    #[test]
    fn the_arc_support_shows_where_the_rim_is_in_sight() {
        use opencv::core::{Point, Scalar, Size, CV_8UC3};
        // A light rim of radius 60 px at (150, 120) on a dark bench, its
        // upper half (image azimuths 180-360 deg) under a dark leaf.
        let mut img =
            Mat::new_rows_cols_with_default(240, 300, CV_8UC3, Scalar::all(40.0)).unwrap();
        imgproc::circle(
            &mut img,
            Point::new(150, 120),
            60,
            Scalar::all(200.0),
            4,
            imgproc::LINE_AA,
            0,
        )
        .unwrap();
        imgproc::ellipse(
            &mut img,
            Point::new(150, 120),
            Size::new(75, 75),
            0.0,
            180.0,
            360.0,
            Scalar::new(30.0, 60.0, 30.0, 0.0),
            -1,
            imgproc::LINE_8,
            0,
        )
        .unwrap();
        let mut edges = RimEdges::default();
        edges.update(&img, 60.0).unwrap();
        let n = crate::detect::measure::SECTORS;
        // Either edge of the drawn lip, also about a centre 1 px off: in
        // sight (one 2 px off loses the sectors where the offset is
        // radial).
        for c in [[150.0, 120.0], [151.0, 120.0]] {
            for r in [58.0, 62.0] {
                let a = edges.arc_support(c, r);
                assert_eq!(a.len(), n);
                // Sectors 5-30 (25-155 deg) are in sight, 41-66 under the
                // leaf (the leaf's own edge is at 75 px).
                let seen = (5..31).filter(|k| a[*k] >= 0.5).count();
                assert!(seen >= 24, "{c:?} {r}: {seen} of 26 in sight, {a:?}");
                assert!((41..67).all(|k| a[k] == 0.0), "{c:?} {r}: {a:?}");
            }
        }
        // A circle about a point off the pot finds no rim; nor do bad
        // arguments.
        assert!(edges
            .arc_support([60.0, 60.0], 40.0)
            .iter()
            .all(|v| *v < 0.5));
        assert!(edges
            .arc_support([f64::NAN, 60.0], 40.0)
            .iter()
            .all(|v| *v == 0.0));
        assert!(edges
            .arc_support([150.0, 120.0], 0.5)
            .iter()
            .all(|v| *v == 0.0));
    }

    #[test]
    fn a_pot_is_bare_only_with_soil_and_no_canopy_in_its_middle() {
        // A 60 x 60 working frame: a pot of rim radius 20 px at (30, 30)
        // full of peat (BGR 30, 50, 75) on a grey bench.
        let (w, h) = (60usize, 60usize);
        let mut small = vec![110u8; 3 * w * h];
        for y in 0..h {
            for x in 0..w {
                if (x as f64 - 30.0).hypot(y as f64 - 30.0) < 18.0 {
                    small[3 * (y * w + x)..3 * (y * w + x) + 3].copy_from_slice(&[30, 50, 75]);
                }
            }
        }
        let mut canopy = vec![0u8; w * h];
        let bare =
            |canopy: &[u8], small: &[u8]| is_bare_pot(canopy, small, (w, h), (30.0, 30.0), 20.0);
        assert!(bare(&canopy, &small));
        // A neighbour's leaf over the rim but not over the middle: bare.
        for y in 5..14 {
            for x in 20..40 {
                canopy[y * w + x] = 255;
            }
        }
        assert!(bare(&canopy, &small));
        // A crown over the middle: a plant.
        for y in 27..33 {
            for x in 27..33 {
                canopy[y * w + x] = 255;
            }
        }
        assert!(!bare(&canopy, &small));
        // No soil in the middle (the bench seen through a pot): not bare.
        let bench = vec![110u8; 3 * w * h];
        assert!(!bare(&vec![0u8; w * h], &bench));
    }

    #[test]
    fn votes_are_the_same_on_every_path() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for r in [12.0f64, 40.0, 56.0, 83.3] {
            let g = VoteGrid::around([100.25, 80.5], r);
            let (n, ws) = (g.n, g.weights());
            let pts: Vec<(f64, f64, f64, f64)> = (0..3000)
                .map(|k| {
                    let a: f64 = rng.gen_range(0.0..std::f64::consts::TAU);
                    // Some axis-aligned gradients, as edges often have.
                    let a = if k % 7 == 0 {
                        (a / std::f64::consts::FRAC_PI_2).round() * std::f64::consts::FRAC_PI_2
                    } else {
                        a
                    };
                    (
                        f64::from(rng.gen_range(0..200)),
                        f64::from(rng.gen_range(0..160)),
                        a.cos(),
                        a.sin(),
                    )
                })
                .collect();
            let (mut a, mut b) = (vec![0.0f32; n * n], vec![0.0f32; n * n]);
            cast_votes(&pts, &g, &ws, &mut a);
            cast_votes_with(&pts, &g, &ws, &mut b);
            assert!(a.iter().any(|x| *x > 0.0));
            assert!(
                a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()),
                "r {r}"
            );
        }
    }

    #[test]
    fn dist_is_hypot_within_an_ulp() {
        // The 3 x 3 Sobel derivatives of 8-bit images (-1020..=1020), then
        // distances of the size the rim fits meet, with fractions.
        let ulp = |x: f64| f64::from_bits(x.to_bits() + 1) - x;
        let check = |a: f64, b: f64| {
            let (d, h) = (dist(a, b), a.hypot(b));
            assert!((d - h).abs() <= ulp(h), "{a} {b}: {d} against {h}");
        };
        for g0 in -1020i32..=1020 {
            for g1 in (-1020i32..=1020).step_by(7) {
                check(f64::from(g0), f64::from(g1));
            }
        }
        for i in 0..100_000u32 {
            let t = f64::from(i) * 0.618_033_988_75;
            check((t * 7.3).sin() * 3000.0 + 0.1, (t * 3.1).cos() * 2000.0);
        }
    }

    #[test]
    fn hypot_comparisons_are_those_of_hypot() {
        let rs = [
            0.0,
            1e-300,
            0.5,
            1.0,
            5.0,
            16.8,
            33.6,
            112.0,
            1e200,
            -3.0,
            f64::NAN,
        ];
        for r in rs {
            for y in -130..=130 {
                for x in -130..=130 {
                    for (ox, oy) in [(0.0, 0.0), (0.5, 0.25), (0.1234, 0.8765)] {
                        let (dx, dy) = (f64::from(x) - ox, f64::from(y) - oy);
                        assert_eq!(cmp_hypot(dx, dy, r), dx.hypot(dy).partial_cmp(&r));
                    }
                }
            }
        }
        for (dx, dy) in [(f64::NAN, 0.0), (f64::INFINITY, 1.0), (1e200, 1e200)] {
            assert_eq!(cmp_hypot(dx, dy, 2.0), dx.hypot(dy).partial_cmp(&2.0));
        }
    }
}
