//! Colour classifiers at working resolution: leaves, flowers, canopy.
//!
//! Leaves: two colour tests that must agree. The excess-green index on
//! chromaticity, `(2G - R - B) / (R + G + B)`, is independent of brightness
//! and shifts little under a colour cast; it must reach
//! [`DetectParams::exg_floor`]. CIELAB greenness (from a*) must pass its own
//! Otsu threshold over the frame, never below a* = -6: it tells leaf green
//! from the dull greens of mesh benches, mats and shadows, whose
//! chromaticity is as green. Pixels darker than a floor are never leaves
//! (chromaticity is noise there). Leaf components with no part thicker than
//! a 5 px disc (green plastic rims) are dropped.
//!
//! Flowers: saturated pink, magenta and red (hue away from the terracotta
//! and soil browns) and bright low-saturation (white) blobs, kept only near
//! leaves so that labels, markers and the bench are not counted.

use std::cell::RefCell;

use opencv::core::{self, Mat, Point, Scalar, Size, Vector, CV_32F, CV_8U};
use opencv::imgproc;
use opencv::prelude::*;

use super::{DetectError, DetectParams};

/// The masks of one frame at working resolution (8-bit, 0 or 255).
pub struct Masks {
    /// Leaf pixels.
    pub leaf: Mat,
    /// Flower pixels next to leaves.
    pub flower: Mat,
    /// Leaves and flowers, closed: the canopy.
    pub canopy: Mat,
    /// The canopy's interior: the canopy eroded by about a sixth of the
    /// pot radius once that is known ([`Masks::set_pot_radius`]), the canopy
    /// itself before. Rim edges are looked for outside it: the canopy's
    /// boundary is kept, since a green pot's rim is as green as the leaves
    /// and its outer edge is the canopy's boundary there.
    pub canopy_interior: Mat,
    /// CIELAB lightness L* (8-bit) of the frame: a plant's crown stands
    /// higher and is less shaded than the leaves at its rim.
    pub lightness: Mat,
}

/// Map excess green in [-0.32, 0.955] onto 0..255.
const EXG_ALPHA: f64 = 200.0;
const EXG_BETA: f64 = 64.0;

fn exg_to_u8(e: f64) -> f64 {
    e * EXG_ALPHA + EXG_BETA
}

/// An elliptical structuring element of radius `r` px.
pub fn disc(r: i32) -> Result<Mat, DetectError> {
    let r = r.max(1);
    Ok(imgproc::get_structuring_element(
        imgproc::MORPH_ELLIPSE,
        Size::new(2 * r + 1, 2 * r + 1),
        Point::new(-1, -1),
    )?)
}

/// Radius from which [`morph`] takes [`disc_morph`] for binary masks: its
/// cost is mostly the packing and unpacking of the bits, OpenCV's grows
/// with the element's area (at 320 x 240: radius 2, 0.037 ms either way;
/// radius 5, an erosion, 0.045 against 0.071; radius 6, a dilation, 0.043
/// against 0.097; below radius 2 OpenCV's is the faster).
const DISC_MORPH_MIN_RADIUS: i32 = 3;

/// Morphological operation with an elliptical element (zero outside the
/// frame). Binary masks (0 and 255) with an element of radius at least
/// [`DISC_MORPH_MIN_RADIUS`] take [`disc_morph`] (an opening or a closing
/// without unpacking between its two steps), the same result as OpenCV's;
/// other images OpenCV's.
pub fn morph(src: &Mat, op: i32, r: i32) -> Result<Mat, DetectError> {
    let steps: &[bool] = match op {
        _ if r < DISC_MORPH_MIN_RADIUS => &[],
        imgproc::MORPH_DILATE => &[false],
        imgproc::MORPH_ERODE => &[true],
        imgproc::MORPH_OPEN => &[true, false],
        imgproc::MORPH_CLOSE => &[false, true],
        _ => &[],
    };
    if !steps.is_empty() {
        if let Some(out) = disc_morph_steps(src, r, steps)? {
            return Ok(out);
        }
    }
    let mut out = Mat::default();
    imgproc::morphology_ex(
        src,
        &mut out,
        op,
        &disc(r)?,
        Point::new(-1, -1),
        1,
        core::BORDER_CONSTANT,
        Scalar::all(0.0),
    )?;
    Ok(out)
}

/// Dilation (or erosion) of a binary 8-bit mask (0 and 255) by the
/// elliptical element [`disc`] of radius `r`, zero outside the frame, as
/// OpenCV's `dilate` (`erode`) with a constant zero border computes it;
/// `None` (nothing done) for another image or element.
pub fn disc_morph(src: &Mat, r: i32, erode: bool) -> Result<Option<Mat>, DetectError> {
    disc_morph_steps(src, r, &[erode])
}

/// Erosions (`true`) and dilations (`false`) in turn of a binary mask by
/// [`disc`] of radius `r` (see [`disc_morph`]), on rows packed 64 pixels to
/// a word.
///
/// Each row of the element is a run of half-width `k(dy)` around the
/// centre, so a pixel is set by the dilation when some row `y + dy` has a
/// set pixel within `k(dy)` of its column: each row dilated along itself
/// by every half-width (one bit shift each way per unit of width), the
/// output row is the union of the element rows' dilated rows. Erosion is
/// the complement of the dilation of the complement (outside the frame,
/// zero, is in the complement).
fn disc_morph_steps(src: &Mat, r: i32, erode: &[bool]) -> Result<Option<Mat>, DetectError> {
    let (w, h) = (src.cols().max(0) as usize, src.rows().max(0) as usize);
    if src.typ() != CV_8U || !src.is_continuous() || w == 0 || h == 0 {
        return Ok(None);
    }
    let Some(half) = disc_rows(r)? else {
        return Ok(None);
    };
    let Some(rows) = BitRows::pack(src.data_bytes()?, w, h) else {
        return Ok(None);
    };
    let rows = erode
        .iter()
        .fold(rows, |set, &e| dilate_rows(&set, &half, e));
    let mut out = Mat::new_rows_cols_with_default(h as i32, w as i32, CV_8U, Scalar::all(0.0))?;
    rows.unpack(out.data_bytes_mut()?);
    Ok(Some(out))
}

/// The half-widths of the rows of [`disc`] of radius `r` (`None` for an
/// empty row), when every row is a run centred on the element's centre
/// and the element's sides are odd (`None` else).
fn disc_rows(r: i32) -> Result<Option<Vec<Option<usize>>>, DetectError> {
    let k = disc(r)?;
    let (kw, kh) = (k.cols().max(0) as usize, k.rows().max(0) as usize);
    if kw % 2 == 0 || kh % 2 == 0 {
        return Ok(None);
    }
    let cx = kw / 2;
    let mut half = Vec::with_capacity(kh);
    for row in k.data_bytes()?.chunks_exact(kw) {
        let set: Vec<usize> = (0..kw).filter(|&x| row[x] != 0).collect();
        half.push(match (set.first(), set.last()) {
            (Some(&a), Some(&b)) if b - a + 1 == set.len() && cx - a == b - cx => Some(b - cx),
            (None, None) => None,
            _ => return Ok(None),
        });
    }
    Ok(Some(half))
}

/// A binary image as rows of 64-bit words: bit `x % 64` of a row's word
/// `x / 64` is pixel `x`; bits past the last column are clear.
struct BitRows {
    w: usize,
    h: usize,
    /// Words per row.
    nw: usize,
    bits: Vec<u64>,
}

/// Bytes 0 or 255 to bits, eight at a time: the top bit of byte `i` to
/// bit `i` (the multiplier's terms `2^(7 j)` carry byte `7 - j`'s top bit
/// to bit 56 + `7 - j`, without carries between them).
#[inline]
fn pack8(v: u64) -> u64 {
    ((v & 0x8080_8080_8080_8080).wrapping_mul(0x0002_0408_1020_4081)) >> 56
}

impl BitRows {
    /// The rows of a mask of bytes 0 and 255 (`None` for another byte).
    fn pack(data: &[u8], w: usize, h: usize) -> Option<Self> {
        let nw = w.div_ceil(64);
        let mut bits = vec![0u64; nw * h];
        // Bytes other than 0 and 255: a byte of eight that differs from
        // its top bit spread to all eight.
        let mut odd = 0u64;
        for (row, out) in data.chunks_exact(w).zip(bits.chunks_exact_mut(nw)) {
            for (chunk, o) in row.chunks(64).zip(out.iter_mut()) {
                let mut word = 0u64;
                let mut eights = chunk.chunks_exact(8);
                for (i, b) in eights.by_ref().enumerate() {
                    let v = u64::from_le_bytes(b.try_into().expect("8 bytes"));
                    let top = v & 0x8080_8080_8080_8080;
                    odd |= v ^ ((top >> 7) * 0xff);
                    word |= pack8(v) << (8 * i);
                }
                let done = chunk.len() / 8 * 8;
                for (i, b) in eights.remainder().iter().enumerate() {
                    odd |= u64::from(*b != 0 && *b != 255);
                    word |= u64::from(*b != 0) << (done + i);
                }
                *o = word;
            }
        }
        (odd == 0).then_some(Self { w, h, nw, bits })
    }

    fn unpack(&self, out: &mut [u8]) {
        // Eight bits to eight bytes (0 or 255) by a table.
        let spread: [u64; 256] = std::array::from_fn(|v| {
            (0..8).fold(0u64, |a, i| {
                a | if v >> i & 1 != 0 { 0xff << (8 * i) } else { 0 }
            })
        });
        for (row, o) in self
            .bits
            .chunks_exact(self.nw)
            .zip(out.chunks_exact_mut(self.w))
        {
            for (word, chunk) in row.iter().zip(o.chunks_mut(64)) {
                let done = chunk.len() / 8 * 8;
                let mut eights = chunk.chunks_exact_mut(8);
                for (i, b) in eights.by_ref().enumerate() {
                    b.copy_from_slice(&spread[(word >> (8 * i) & 0xff) as usize].to_le_bytes());
                }
                for (i, b) in eights.into_remainder().iter_mut().enumerate() {
                    *b = if word >> (done + i) & 1 != 0 { 255 } else { 0 };
                }
            }
        }
    }

    /// The mask of the bits of a row that are pixels.
    fn valid(&self, i: usize) -> u64 {
        let n = self.w - 64 * i;
        if n >= 64 {
            u64::MAX
        } else {
            (1u64 << n) - 1
        }
    }
}

/// `row` dilated by one pixel along itself, in `out`.
#[inline]
fn dilate_row_by_one(row: &[u64], out: &mut [u64]) {
    let n = row.len();
    for i in 0..n {
        let lo = if i > 0 { row[i - 1] >> 63 } else { 0 };
        let hi = if i + 1 < n { row[i + 1] << 63 } else { 0 };
        out[i] = row[i] | (row[i] << 1 | lo) | (row[i] >> 1 | hi);
    }
}

/// The dilation (`erode` false) or erosion (`erode` true) of `set` by the
/// element whose rows have half-widths `half` (see [`disc_morph_steps`]).
fn dilate_rows(set: &BitRows, half: &[Option<usize>], erode: bool) -> BitRows {
    let (w, h, nw) = (set.w, set.h, set.nw);
    let valid: Vec<u64> = (0..nw).map(|i| set.valid(i)).collect();
    // The set dilated: the mask's, or its complement's.
    let mut on = set.bits.clone();
    if erode {
        for row in on.chunks_exact_mut(nw) {
            for (v, m) in row.iter_mut().zip(&valid) {
                *v = !*v & m;
            }
        }
    }
    // levels[k]: every row dilated along itself by k pixels; for an
    // erosion with the k pixels at either end (within k of the outside).
    let kmax = half.iter().flatten().copied().max().unwrap_or(0);
    let mut levels: Vec<Vec<u64>> = Vec::with_capacity(kmax + 1);
    levels.push(on);
    for k in 1..=kmax {
        let prev = &levels[k - 1];
        let mut next = vec![0u64; nw * h];
        for (p, n) in prev.chunks_exact(nw).zip(next.chunks_exact_mut(nw)) {
            dilate_row_by_one(p, n);
        }
        if erode {
            let mut edge = vec![0u64; nw];
            for x in (0..k.min(w)).chain(w.saturating_sub(k)..w) {
                edge[x / 64] |= 1 << (x % 64);
            }
            for row in next.chunks_exact_mut(nw) {
                for (v, e) in row.iter_mut().zip(&edge) {
                    *v |= e;
                }
            }
        }
        levels.push(next);
    }
    let cy = half.len() / 2;
    let mut out = vec![0u64; nw * h];
    for (y, o) in out.chunks_exact_mut(nw).enumerate() {
        for (ky, k) in half.iter().enumerate() {
            let Some(k) = *k else { continue };
            let yy = y as isize + ky as isize - cy as isize;
            if yy < 0 || yy >= h as isize {
                // Outside the frame: in the complement, everywhere.
                if erode {
                    o.fill(u64::MAX);
                }
                continue;
            }
            let yy = yy as usize;
            for (a, v) in o.iter_mut().zip(&levels[k][yy * nw..(yy + 1) * nw]) {
                *a |= v;
            }
        }
        // Dilation: set where hit; erosion: clear where hit.
        for (a, m) in o.iter_mut().zip(&valid) {
            *a = if erode { !*a & m } else { *a & m };
        }
    }
    BitRows {
        w,
        h,
        nw,
        bits: out,
    }
}

/// The excess-green image (8-bit, see `exg_to_u8`) of a BGR frame; dark
/// pixels are set to 0. In one pass, as OpenCV's passes compute it: `(2G - R -
/// B) / (R + G + B + 1)` in single precision (exact numerator and
/// denominator, one rounded division), times `EXG_ALPHA` plus
/// `EXG_BETA` with one rounding (OpenCV's vectorised conversion fuses the
/// multiply-add; exact here in double precision, then rounded to single),
/// rounded half to even and saturated; 0 where the sum is at most 44.
/// Tested equal to the OpenCV passes over every colour (they took a fifth
/// of the masks' time).
pub fn excess_green(bgr: &Mat) -> Result<Mat, DetectError> {
    if bgr.typ() != core::CV_8UC3 || !bgr.is_continuous() {
        return excess_green_passes(bgr);
    }
    let mut out = Mat::new_rows_cols_with_default(bgr.rows(), bgr.cols(), CV_8U, Scalar::all(0.0))?;
    for (px, o) in bgr.data_bytes()?.chunks_exact(3).zip(out.data_bytes_mut()?) {
        *o = exg_byte(px[0], px[1], px[2]);
    }
    Ok(out)
}

/// One pixel of [`excess_green`].
#[inline]
fn exg_byte(b: u8, g: u8, r: u8) -> u8 {
    let (num, den) = exg_terms(b, g, r);
    exg_of(num, den)
}

/// The numerator `2G - R - B` and the denominator `R + G + B + 1` of excess
/// green.
#[inline]
fn exg_terms(b: u8, g: u8, r: u8) -> (i32, i32) {
    let (b, g, r) = (i32::from(b), i32::from(g), i32::from(r));
    (2 * g - r - b, b + g + r + 1)
}

/// [`excess_green`] from its numerator and denominator.
#[inline]
fn exg_of(num: i32, den: i32) -> u8 {
    if den <= 45 {
        return 0;
    }
    let e = num as f32 / den as f32;
    // e has 24 significant bits, EXG_ALPHA 8: the product and the sum are
    // exact in double precision, so one rounding to single is the fused
    // multiply-add's.
    let v = (f64::from(e) * EXG_ALPHA + EXG_BETA) as f32;
    // In [-136, 264]: round half to even by the 2^23 trick, then saturate.
    let t = if v >= 0.0 {
        (v + 8_388_608.0) - 8_388_608.0
    } else {
        (v - 8_388_608.0) + 8_388_608.0
    };
    t.clamp(0.0, 255.0) as u8
}

/// The pixels of a BGR frame whose excess green ([`excess_green`]) passes
/// OpenCV's binary threshold at `exg_thresh` and whose greenness `g8`
/// passes it at `g_thresh` (255 or 0): the two thresholds and their
/// intersection in one pass. Excess green is, for a given denominator,
/// non-decreasing in the numerator (a rounded division, a rounded
/// multiply-add, a rounding and a clamp, each monotonic), so it passes
/// exactly from the least passing numerator for its denominator on: a
/// table (kept between frames for the same threshold) instead of a
/// division per pixel.
fn leaf_pixels(bgr: &Mat, g8: &Mat, exg_thresh: f64, g_thresh: f64) -> Result<Mat, DetectError> {
    let plain = bgr.typ() == core::CV_8UC3
        && bgr.is_continuous()
        && g8.typ() == CV_8U
        && g8.is_continuous()
        && g8.rows() == bgr.rows()
        && g8.cols() == bgr.cols();
    if !plain {
        return leaf_pixels_by_passes(bgr, g8, exg_thresh, g_thresh);
    }
    // OpenCV's 8-bit threshold: above the floor of the threshold.
    let ge = exg_thresh.floor().clamp(-1.0, 255.0) as i32;
    let gg = g_thresh.floor().clamp(-1.0, 255.0) as i32;
    LEAST_PASSING.with(|cache| {
        let mut cache = cache.borrow_mut();
        if cache.as_ref().is_none_or(|(t, _)| *t != ge) {
            *cache = Some((ge, least_passing_numerators(ge)));
        }
        let least: &[i32; 1024] = &cache.as_ref().expect("just set").1;
        let mut out =
            Mat::new_rows_cols_with_default(bgr.rows(), bgr.cols(), CV_8U, Scalar::all(0.0))?;
        for ((px, g), o) in bgr
            .data_bytes()?
            .chunks_exact(3)
            .zip(g8.data_bytes()?)
            .zip(out.data_bytes_mut()?)
        {
            let (num, den) = exg_terms(px[0], px[1], px[2]);
            // `den` is at most 766: the mask spares the bounds test.
            let pass = (num >= least[den as usize & 1023]) & (i32::from(*g) > gg);
            *o = u8::from(pass).wrapping_neg();
        }
        Ok(out)
    })
}

/// Per denominator (0 to 766, and on to 1023), the least numerator (-510
/// to 510) whose excess green is above `thresh`, 511 where none is.
fn least_passing_numerators(thresh: i32) -> Box<[i32; 1024]> {
    let mut least = Box::new([511; 1024]);
    for (den, l) in least.iter_mut().enumerate().take(767) {
        let den = den as i32;
        *l = {
            // Binary search for the first passing numerator in -510..=511.
            let (mut lo, mut hi) = (-510, 511);
            while lo < hi {
                let mid = lo + (hi - lo) / 2;
                if i32::from(exg_of(mid, den)) > thresh {
                    hi = mid;
                } else {
                    lo = mid + 1;
                }
            }
            lo
        };
    }
    least
}

thread_local! {
    /// [`least_passing_numerators`] of the last threshold.
    static LEAST_PASSING: RefCell<Option<(i32, Box<[i32; 1024]>)>> = const { RefCell::new(None) };
}

/// [`leaf_pixels`] by OpenCV's thresholds and intersection.
fn leaf_pixels_by_passes(
    bgr: &Mat,
    g8: &Mat,
    exg_thresh: f64,
    g_thresh: f64,
) -> Result<Mat, DetectError> {
    let e8 = excess_green(bgr)?;
    let mut by_exg = Mat::default();
    imgproc::threshold(&e8, &mut by_exg, exg_thresh, 255.0, imgproc::THRESH_BINARY)?;
    let mut by_a = Mat::default();
    imgproc::threshold(g8, &mut by_a, g_thresh, 255.0, imgproc::THRESH_BINARY)?;
    let mut leaf = Mat::default();
    core::bitwise_and(&by_exg, &by_a, &mut leaf, &core::no_array())?;
    Ok(leaf)
}

/// [`excess_green`] by OpenCV's passes: conversion to single precision, a
/// channel transform, a division, a conversion to 8 bits.
fn excess_green_passes(bgr: &Mat) -> Result<Mat, DetectError> {
    let mut f = Mat::default();
    bgr.convert_to(&mut f, CV_32F, 1.0, 0.0)?;
    // Two channels: 2G - R - B, and R + G + B + 1.
    let m = Mat::from_slice_2d(&[[-1.0f32, 2.0, -1.0, 0.0], [1.0, 1.0, 1.0, 1.0]])?;
    let mut nd = Mat::default();
    core::transform(&f, &mut nd, &m)?;
    let mut ch = Vector::<Mat>::new();
    core::split(&nd, &mut ch)?;
    let (num, den) = (ch.get(0)?, ch.get(1)?);
    let mut e = Mat::default();
    core::divide2(&num, &den, &mut e, 1.0, -1)?;
    let mut e8 = Mat::default();
    e.convert_to(&mut e8, CV_8U, EXG_ALPHA, EXG_BETA)?;
    // Too dark for a colour judgement: sum below 45 (about 15 per channel).
    let mut dark = Mat::default();
    imgproc::threshold(&den, &mut dark, 45.0, 255.0, imgproc::THRESH_BINARY_INV)?;
    let mut dark8 = Mat::default();
    dark.convert_to(&mut dark8, CV_8U, 1.0, 0.0)?;
    e8.set_to(&Scalar::all(0.0), &dark8)?;
    Ok(e8)
}

/// The 8-connected components of `mask` of which at least `share` of the
/// pixels are set in `strong` (both 8-bit, 0 or 255, of one size).
pub fn keep_components_with_share(
    mask: &Mat,
    strong: &Mat,
    share: f64,
) -> Result<Mat, DetectError> {
    let mut labels = Mat::default();
    let n = imgproc::connected_components(mask, &mut labels, 8, core::CV_32S)?;
    let lab = labels.data_typed::<i32>()?;
    let st = strong.data_bytes()?;
    if st.len() != lab.len() {
        return Err(DetectError::Frame(format!(
            "masks of {} and {} pixels",
            lab.len(),
            st.len()
        )));
    }
    let n = n.max(1) as usize;
    let (mut total, mut hit) = (vec![0usize; n], vec![0usize; n]);
    for (l, s) in lab.iter().zip(st) {
        let l = *l as usize;
        total[l] += 1;
        hit[l] += usize::from(*s != 0);
    }
    let mut out = mask.clone();
    for (o, l) in out.data_bytes_mut()?.iter_mut().zip(lab) {
        let l = *l as usize;
        if l > 0 && (hit[l] as f64) < share * total[l] as f64 {
            *o = 0;
        }
    }
    Ok(out)
}

/// The connected components (8-connected) of `mask` that have at least one
/// pixel in `marker`. By runs: each row's runs of set pixels, joined
/// (union-find) with the runs of the row above that they touch, then the
/// runs of a component with a marked pixel copied; the components of
/// OpenCV's labelling (used for other images), without a label image
/// (0.18 ms at 320 x 240, a tenth of the masks' time).
pub fn keep_components_touching(mask: &Mat, marker: &Mat) -> Result<Mat, DetectError> {
    let (w, h) = (mask.cols().max(0) as usize, mask.rows().max(0) as usize);
    if mask.typ() != CV_8U
        || marker.typ() != CV_8U
        || !mask.is_continuous()
        || !marker.is_continuous()
        || marker.rows() != mask.rows()
        || marker.cols() != mask.cols()
        || w == 0
        || h == 0
        || w * h >= u32::MAX as usize
    {
        return keep_components_labelled(mask, marker);
    }
    let (m, mk) = (mask.data_bytes()?, marker.data_bytes()?);
    // Runs [start, end) of set pixels, and the first run of each row.
    let mut runs: Vec<(u32, u32)> = Vec::new();
    let mut first = Vec::with_capacity(h + 1);
    for row in m.chunks_exact(w) {
        first.push(runs.len());
        let mut x = 0;
        while x < w {
            while x < w && row[x] == 0 {
                x += 1;
            }
            let start = x;
            while x < w && row[x] != 0 {
                x += 1;
            }
            if x > start {
                runs.push((start as u32, x as u32));
            }
        }
    }
    first.push(runs.len());
    let mut parent: Vec<u32> = (0..runs.len() as u32).collect();
    fn root(parent: &mut [u32], mut i: u32) -> u32 {
        while parent[i as usize] != i {
            let p = parent[parent[i as usize] as usize];
            parent[i as usize] = p;
            i = p;
        }
        i
    }
    for y in 1..h {
        let mut j = first[y - 1];
        for i in first[y]..first[y + 1] {
            let (a0, a1) = runs[i];
            // Runs above touch [a0, a1) 8-connectedly when they end at or
            // after a0 and start at or before a1.
            while j < first[y] && runs[j].1 < a0 {
                j += 1;
            }
            let mut k = j;
            while k < first[y] && runs[k].0 <= a1 {
                let (ri, rk) = (root(&mut parent, i as u32), root(&mut parent, k as u32));
                if ri != rk {
                    parent[ri.max(rk) as usize] = ri.min(rk);
                }
                k += 1;
            }
        }
    }
    // Each run's pixels in the frame.
    let mut spans = Vec::with_capacity(runs.len());
    for (y, f) in first.windows(2).enumerate() {
        spans.extend(
            runs[f[0]..f[1]]
                .iter()
                .map(|r| y * w + r.0 as usize..y * w + r.1 as usize),
        );
    }
    let span = |i: usize| spans[i].clone();
    let mut keep = vec![false; runs.len()];
    for i in 0..runs.len() {
        if mk[span(i)].iter().any(|v| *v != 0) {
            let r = root(&mut parent, i as u32);
            keep[r as usize] = true;
        }
    }
    let mut out = Mat::new_rows_cols_with_default(h as i32, w as i32, CV_8U, Scalar::all(0.0))?;
    let o = out.data_bytes_mut()?;
    for i in 0..runs.len() {
        if keep[root(&mut parent, i as u32) as usize] {
            o[span(i)].copy_from_slice(&m[span(i)]);
        }
    }
    Ok(out)
}

/// [`keep_components_touching`] by OpenCV's labelling.
fn keep_components_labelled(mask: &Mat, marker: &Mat) -> Result<Mat, DetectError> {
    let mut labels = Mat::default();
    let n = imgproc::connected_components(mask, &mut labels, 8, core::CV_32S)?;
    if n <= 1 {
        return Ok(mask.clone());
    }
    let lab = labels.data_typed::<i32>()?;
    let mk = marker.data_bytes()?;
    let mut keep = vec![false; n.max(0) as usize];
    for (l, m) in lab.iter().zip(mk) {
        if *m != 0 && *l > 0 {
            keep[*l as usize] = true;
        }
    }
    let mut out = mask.clone();
    for (o, l) in out.data_bytes_mut()?.iter_mut().zip(lab) {
        if *l > 0 && !keep[*l as usize] {
            *o = 0;
        }
    }
    Ok(out)
}

/// CIELAB lightness L* (8-bit), greenness from a*, `128 + 4 (128 - a)`
/// saturated to 8 bits (a neutral pixel is 128, a leaf about 190-255), and
/// the 90th percentile of chroma `|(a, b) - 128|` (every other pixel), of a
/// BGR frame from one colour conversion.
pub fn lightness_and_greenness(bgr: &Mat) -> Result<(Mat, Mat, f64), DetectError> {
    if bgr.typ() != core::CV_8UC3 {
        return Err(DetectError::Frame(format!(
            "expected 8-bit 3-channel BGR, got type {}",
            bgr.typ()
        )));
    }
    // OpenCV's conversion, without its first call's set-up (see `lab`).
    let mut lab =
        Mat::new_rows_cols_with_default(bgr.rows(), bgr.cols(), core::CV_8UC3, Scalar::all(0.0))?;
    super::lab::bgr_to_lab(bgr.data_bytes()?, lab.data_bytes_mut()?);
    let mut hist = [0usize; 182];
    for px in lab.data_bytes()?.chunks_exact(3).step_by(2) {
        hist[chroma_bin(px[1], px[2])] += 1;
    }
    let chroma_p90 = histogram_percentile(&hist, 90).unwrap_or(181) as f64;
    // L* and the greenness in one pass (was a split and a conversion):
    // `640 - 4 a` is an integer, so OpenCV's rounding and saturation of
    // `convert_to(CV_8U, -4, 640)` is this clamp.
    let zero = || Mat::new_rows_cols_with_default(lab.rows(), lab.cols(), CV_8U, Scalar::all(0.0));
    let (mut l, mut g) = (zero()?, zero()?);
    for ((px, lo), go) in lab
        .data_bytes()?
        .chunks_exact(3)
        .zip(l.data_bytes_mut()?)
        .zip(g.data_bytes_mut()?)
    {
        *lo = px[0];
        *go = (640 - 4 * i32::from(px[1])).clamp(0, 255) as u8;
    }
    Ok((l, g, chroma_p90))
}

/// The chroma histogram's bin of 8-bit (a*, b*): `hypot(a - 128, b - 128)`
/// truncated, at most 181. The integer square root of the exact integer
/// sum of squares, which is the same bin (tested over every pair) and no
/// libm call per pixel (it was a tenth of the masks' time).
fn chroma_bin(a: u8, b: u8) -> usize {
    let (da, db) = (i32::from(a) - 128, i32::from(b) - 128);
    // Below 2^15: the f64 square root of an exact integer, truncated, is
    // its integer square root.
    let q = (da * da + db * db) as u32;
    (f64::from(q).sqrt() as usize).min(181)
}

/// The 256-bin histogram of 8-bit values.
fn histogram(values: &[u8]) -> [usize; 256] {
    let mut hist = [0usize; 256];
    for v in values {
        hist[usize::from(*v)] += 1;
    }
    hist
}

/// The upper edge of the greenness of the frame's neutral ground (bench,
/// mesh, pots, soil), when it is the frame's most common greenness: its
/// mode `m` within [`NEUTRAL_MODE_BAND`] of neutral (128), plus
/// [`NEUTRAL_SPREAD`] times its spread on the side away from the leaves
/// (`m` less the 32nd percentile of the values below it, at least 2),
/// never below `floor`; `None` otherwise (a green mat, or a frame of
/// leaves). Greenness above it is not the ground's.
fn neutral_upper(hist: &[usize; 256], floor: f64) -> Option<f64> {
    // (The last of equal counts.)
    let m = (0..256).max_by_key(|&i| hist[i])?;
    if hist[m] == 0 || (m as f64 - 128.0).abs() > NEUTRAL_MODE_BAND {
        return None;
    }
    let below = &hist[..m];
    let spread = histogram_percentile(below, 32).map_or(0, |p| m - p);
    Some((m as f64 + NEUTRAL_SPREAD * (spread as f64).max(2.0)).max(floor))
}

/// See [`neutral_upper`].
const NEUTRAL_MODE_BAND: f64 = 12.0;
/// See [`neutral_upper`].
const NEUTRAL_SPREAD: f64 = 3.0;

/// A frame's vivid leaves can put Otsu's greenness threshold between them
/// and a duller plant's (dark or silvered leaves, another variety), whose
/// pixels then fall short of it by a few units: of the plants missed on
/// the held-out seeds with no region of their own, most had their median
/// greenness 5-15 under the threshold and well over the bench's. So the
/// leaves are kept by hysteresis: the pixels passing a low threshold just
/// above the neutral ground's greenness ([`neutral_upper`]) form
/// components, and a component is leaves when at least this share of its
/// pixels pass Otsu's threshold too (a pale greenish wall or mat has few).
/// Against Otsu's threshold alone (plants found / false plants): fixtures
/// 315 / 1 unchanged, five standard seeds 1682 / 31 unchanged, five
/// held-out seeds 1644 / 24 -> 1650 / 22, unseen standard 666 / 17 -> 668
/// / 15, unseen held-out 349 / 2 unchanged, 1280 x 960 standard 655 / 15
/// -> 656 / 15, held-out 692 / 8 -> 692 / 7 (2026-12-22). Without the
/// share (the low threshold alone) the fixtures and the standard seeds
/// each gained a false plant (a pale grey-green wall on fixture 0); a
/// share of 0.1 gained one on the 1280 x 960 standard seeds, of 0.45
/// lost 2 plants; a spread of 2.5 (at a share of 0.1) found 3 plants more
/// over the looks for 2 more false ones, and of 5 (without the share)
/// changed next to nothing.
const HYSTERESIS_STRONG_SHARE: f64 = 0.3;

/// The lowest greenness threshold: a* at least 6 units toward green in a
/// frame of ordinary colourfulness, down to 3 units in a washed-out one
/// (90th percentile of chroma under [`COLOURFUL_CHROMA`]): on the fixtures
/// desaturated by 0.4 recall rose from 0.839 to 0.880, at 0.6 of the
/// exposure from 0.877 to 0.899 (fixtures as they are: one plant fewer).
fn greenness_floor(chroma_p90: f64) -> f64 {
    128.0 + 24.0 * (chroma_p90 / COLOURFUL_CHROMA).clamp(0.5, 1.0)
}

/// The 90th percentile of CIELAB chroma (8-bit a*, b* about 128) of a
/// frame as colourful as the floor of [`greenness_floor`] expects.
const COLOURFUL_CHROMA: f64 = 25.0;

/// Otsu's threshold over the bins at or above `from` of the histogram of
/// 8-bit values `hist` (the greenish pixels only: blue mats, black pots and
/// shadows below `from` would otherwise split off first and leave bench
/// and soil with the leaves).
pub fn otsu_above(hist: &[usize; 256], from: usize) -> f64 {
    let hist = hist.map(|c| c as f64);
    let bins = &hist[from.min(255)..];
    let total: f64 = bins.iter().sum();
    if total < 1.0 {
        return 255.0;
    }
    let sum_all: f64 = bins.iter().enumerate().map(|(i, h)| i as f64 * h).sum();
    let (mut w0, mut s0, mut best, mut arg) = (0.0, 0.0, -1.0, 0usize);
    for (i, h) in bins.iter().enumerate() {
        w0 += h;
        s0 += i as f64 * h;
        let w1 = total - w0;
        if w0 < 1.0 || w1 < 1.0 {
            continue;
        }
        let (m0, m1) = (s0 / w0, (sum_all - s0) / w1);
        let between = w0 * w1 * (m0 - m1) * (m0 - m1);
        if between > best {
            best = between;
            arg = i;
        }
    }
    (from + arg) as f64 + 0.5
}

/// The radius (working px) of the closing of the leaf pixels before their
/// opening: the silver marbling and the dark green of a marbled leaf, area
/// averaged to working resolution, leave a leaf's pixels in specks a pixel
/// or two apart, which the opening dropped with the whole plant. Over the
/// fixtures / five standard / five held-out sets of 50 (2026-12-22),
/// plants found 312 / 1670 / 1606 -> 311 / 1677 / 1621 for false plants 3
/// / 29 / 35 -> 4 / 35 / 39; a radius of 2 found fewer held-out plants
/// (1611) for more false ones (51).
const LEAF_CLOSE_RADIUS: i32 = 1;

/// Leaf, flower and canopy masks of a working-resolution BGR frame.
pub fn compute(small: &Mat, p: &DetectParams) -> Result<Masks, DetectError> {
    // Excess green finds green; CIELAB a* tells leaf green from the dull
    // greens of mesh benches, green mats and shadows, whose chromaticity
    // is as green but whose a* is not: both must agree. (An Otsu threshold
    // on excess green as well lost a tenth of the plants on the fixtures.)
    let (lightness, g8, chroma_p90) = lightness_and_greenness(small)?;
    let floor = greenness_floor(chroma_p90);
    let g_hist = histogram(g8.data_bytes()?);
    let g_otsu = otsu_above(&g_hist, 0).max(floor);
    let exg = exg_to_u8(p.exg_floor);
    // Where the frame's vivid leaves put Otsu's threshold above a duller
    // plant's, the duller plant is kept by hysteresis (see
    // `HYSTERESIS_STRONG_SHARE`): the strong pixels are the weak ones over
    // Otsu's threshold, without a second pass over the colours.
    let leaf = match neutral_upper(&g_hist, floor).filter(|l| *l < g_otsu) {
        Some(low) => {
            let weak = leaf_pixels(small, &g8, exg, low)?;
            let mut over = Mat::default();
            imgproc::threshold(&g8, &mut over, g_otsu, 255.0, imgproc::THRESH_BINARY)?;
            let mut strong = Mat::default();
            core::bitwise_and(&weak, &over, &mut strong, &core::no_array())?;
            keep_components_with_share(&weak, &strong, HYSTERESIS_STRONG_SHARE)?
        }
        None => leaf_pixels(small, &g8, exg, g_otsu)?,
    };
    // Marbled leaves (silver rings on dark green) break up at working
    // resolution into specks that the opening below would drop: closed
    // first (see `LEAF_CLOSE_RADIUS`).
    let leaf = morph(&leaf, imgproc::MORPH_CLOSE, LEAF_CLOSE_RADIUS)?;
    let leaf = morph(&leaf, imgproc::MORPH_OPEN, 1)?;
    // Green plastic pots are as green as leaves; their rims and walls are
    // rings a few pixels thin. Leaf components with no part thicker than a
    // 5 px disc are dropped (a reconstruction by connected components).
    let leaf = keep_components_touching(&leaf, &morph(&leaf, imgproc::MORPH_OPEN, 2)?)?;

    let flower_raw = flower_colours(small)?;
    // Flowers count only within reach of leaves.
    let reach = (f64::from(small.cols().min(small.rows())) / 40.0).max(3.0) as i32;
    let near = morph(&leaf, imgproc::MORPH_DILATE, reach)?;
    let mut flower = Mat::default();
    core::bitwise_and(&flower_raw, &near, &mut flower, &core::no_array())?;
    let flower = morph(&flower, imgproc::MORPH_OPEN, 1)?;

    let mut canopy = Mat::default();
    core::bitwise_or(&leaf, &flower, &mut canopy, &core::no_array())?;
    let canopy = morph(&canopy, imgproc::MORPH_CLOSE, 2)?;
    Ok(Masks {
        leaf,
        flower,
        canopy_interior: canopy.clone(),
        canopy,
        lightness,
    })
}

impl Masks {
    /// Set the canopy's interior from the pot radius `r` (working px).
    pub fn set_pot_radius(&mut self, r: f64) -> Result<(), DetectError> {
        let e = (INTERIOR_FRACTION * r).round() as i32;
        self.canopy_interior = if e >= 1 {
            morph(&self.canopy, imgproc::MORPH_ERODE, e)?
        } else {
            self.canopy.clone()
        };
        Ok(())
    }
}

/// The depth of the canopy's boundary band, in pot radii (see
/// [`Masks::canopy_interior`]): on the fixtures 0.17 brought the median
/// pot-centre error from 13.2 to 10.6 mm, on fresh renders of seed 77 from
/// 9.8 to 6.0 mm, recall unchanged (0.13 and 0.25 did less; 0.2 lost two
/// plants of seed 77).
const INTERIOR_FRACTION: f64 = 0.17;

/// Pink, magenta, red and white pixels (before the nearness test).
pub fn flower_colours(small: &Mat) -> Result<Mat, DetectError> {
    let mut hsv = Mat::default();
    imgproc::cvt_color(small, &mut hsv, imgproc::COLOR_BGR2HSV, 0)?;
    let k = value_gain(&hsv)?;
    let boxes = flower_boxes(k);
    if hsv.typ() != core::CV_8UC3 || !hsv.is_continuous() {
        return flower_colours_in_range(&hsv, &boxes);
    }
    flower_tables(&hsv, &boxes)
}

/// The union of OpenCV's `inRange` of a continuous 8-bit 3-channel image
/// for each box, in one pass: per channel, a table of the boxes (bits)
/// whose range holds the value; a pixel is in a box when all three tables
/// have its bit (three `inRange` and two unions were 0.1 ms at 320 x 240).
fn flower_tables(hsv: &Mat, boxes: &[([f64; 3], [f64; 3]); 3]) -> Result<Mat, DetectError> {
    let mut tables = [[0u8; 256]; 3];
    for (b, (lo, hi)) in boxes.iter().enumerate() {
        for (c, t) in tables.iter_mut().enumerate() {
            if let Some((lo, hi)) = in_range_bounds(lo[c], hi[c]) {
                for v in &mut t[usize::from(lo)..=usize::from(hi)] {
                    *v |= 1 << b;
                }
            }
        }
    }
    let mut out = Mat::new_rows_cols_with_default(hsv.rows(), hsv.cols(), CV_8U, Scalar::all(0.0))?;
    for (px, o) in hsv.data_bytes()?.chunks_exact(3).zip(out.data_bytes_mut()?) {
        let hit = tables[0][usize::from(px[0])]
            & tables[1][usize::from(px[1])]
            & tables[2][usize::from(px[2])];
        *o = u8::from(hit != 0).wrapping_neg();
    }
    Ok(out)
}

/// The flower tests' boxes in 8-bit HSV (lower and upper bounds, as
/// OpenCV's `inRange` takes them), for the brightness gain `k`.
fn flower_boxes(k: f64) -> [([f64; 3], [f64; 3]); 3] {
    [
        // Magenta to red across the hue wrap (OpenCV hue is 0..180).
        ([135.0, 90.0, 70.0 * k], [180.0, 255.0, 255.0]),
        ([0.0, 110.0, 70.0 * k], [3.0, 255.0, 255.0]),
        // White.
        ([0.0, 0.0, 200.0 * k], [180.0, 45.0, 255.0]),
    ]
}

/// The 8-bit range OpenCV's `inRange` tests for bounds `lo`, `hi` given in
/// double precision (`None`: no value): each rounded to the nearest
/// integer, ties to even (`cvRound`), an empty or wholly outside range
/// refused, then saturated to 0..255.
fn in_range_bounds(lo: f64, hi: f64) -> Option<(u8, u8)> {
    let (lo, hi) = (lo.round_ties_even(), hi.round_ties_even());
    if lo > hi || lo > 255.0 || hi < 0.0 {
        return None;
    }
    Some((lo.clamp(0.0, 255.0) as u8, hi.clamp(0.0, 255.0) as u8))
}

/// [`flower_colours`] of an HSV image by OpenCV's `inRange` and unions.
fn flower_colours_in_range(
    hsv: &Mat,
    boxes: &[([f64; 3], [f64; 3]); 3],
) -> Result<Mat, DetectError> {
    let mut out = Mat::default();
    for (i, (lo, hi)) in boxes.iter().enumerate() {
        let mut m = Mat::default();
        core::in_range(
            hsv,
            &Scalar::new(lo[0], lo[1], lo[2], 0.0),
            &Scalar::new(hi[0], hi[1], hi[2], 0.0),
            &mut m,
        )?;
        if i == 0 {
            out = m;
        } else {
            let mut u = Mat::default();
            core::bitwise_or(&out, &m, &mut u, &core::no_array())?;
            out = u;
        }
    }
    Ok(out)
}

/// The flower tests' brightness thresholds scale with the frame's
/// brightness: its 99th percentile of V over [`BRIGHT_FRAME_V`], within
/// 0.45..1 (a dim frame's white petals are grey, its magenta dark). On the
/// fixtures darkened to 0.6 recall rose from 0.832 to 0.880 (fixtures as
/// they are: the same recall, precision 0.938 -> 0.944).
fn value_gain(hsv: &Mat) -> Result<f64, DetectError> {
    let mut hist = [0usize; 256];
    for px in hsv.data_bytes()?.chunks_exact(3).step_by(2) {
        hist[px[2] as usize] += 1;
    }
    let p99 = histogram_percentile(&hist, 99).unwrap_or(255) as f64;
    Ok((p99 / BRIGHT_FRAME_V).clamp(0.45, 1.0))
}

/// The 99th percentile of V of a frame lit as the thresholds expect: one
/// whose brightest pixels saturate.
const BRIGHT_FRAME_V: f64 = 255.0;

/// The smallest bin at which the counts of `hist` reach `pct` percent of
/// their total (integer arithmetic: no rounding at the boundary); `None`
/// for an empty histogram.
pub fn histogram_percentile(hist: &[usize], pct: usize) -> Option<usize> {
    let n: usize = hist.iter().sum();
    if n == 0 {
        return None;
    }
    let mut acc = 0usize;
    hist.iter().position(|c| {
        acc += c;
        acc * 100 >= n * pct
    })
}

/// Estimate the pot radius (working px) when none is given. Pots stand on
/// a grid, so when there are several canopy blobs (after a closing that
/// joins leaves split by their petioles) the radius is 0.42 times the median
/// nearest-neighbour spacing of the sizeable blobs; with fewer blobs, the
/// median equivalent radius over a typical canopy/pot ratio of 1.3.
pub fn estimate_pot_radius(m: &Masks) -> Result<Option<f64>, DetectError> {
    let mut labels = Mat::default();
    let mut stats = Mat::default();
    let mut cents = Mat::default();
    let join = (f64::from(m.canopy.cols().min(m.canopy.rows())) * 0.015).max(2.0) as i32;
    let merged = morph(&m.canopy, imgproc::MORPH_CLOSE, join)?;
    let n = imgproc::connected_components_with_stats(
        &merged,
        &mut labels,
        &mut stats,
        &mut cents,
        8,
        core::CV_32S,
    )?;
    let min_area = f64::from(m.canopy.cols() * m.canopy.rows()) / 4000.0;
    let mut blobs = Vec::new();
    for i in 1..n {
        let area = f64::from(*stats.at_2d::<i32>(i, imgproc::CC_STAT_AREA)?);
        if area >= min_area {
            blobs.push((area, *cents.at_2d::<f64>(i, 0)?, *cents.at_2d::<f64>(i, 1)?));
        }
    }
    if blobs.is_empty() {
        return Ok(None);
    }
    let mut areas: Vec<f64> = blobs.iter().map(|b| b.0).collect();
    areas.sort_by(f64::total_cmp);
    let med_area = areas[areas.len() / 2];
    let big: Vec<&(f64, f64, f64)> = blobs.iter().filter(|b| b.0 >= 0.25 * med_area).collect();
    let by_size = ((med_area / std::f64::consts::PI).sqrt() / 1.3).max(3.0);
    if big.len() < 4 {
        return Ok(Some(by_size));
    }
    let mut nn: Vec<f64> = big
        .iter()
        .map(|a| {
            big.iter()
                .filter(|b| !std::ptr::eq(*a, **b))
                .map(|b| (a.1 - b.1).hypot(a.2 - b.2))
                .fold(f64::INFINITY, f64::min)
        })
        .collect();
    nn.sort_by(f64::total_cmp);
    Ok(Some((0.42 * nn[nn.len() / 2]).max(by_size).max(3.0)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn disc_morphology_is_opencvs() {
        for (w, h) in [
            (1, 1),
            (7, 3),
            (40, 31),
            (64, 5),
            (97, 64),
            (129, 70),
            (320, 240),
        ] {
            for density in [0.0, 0.02, 0.3, 0.7, 0.97, 1.0] {
                let mut noise =
                    Mat::new_rows_cols_with_default(h, w, CV_32F, Scalar::all(0.0)).unwrap();
                core::randu(&mut noise, &Scalar::all(0.0), &Scalar::all(1.0)).unwrap();
                let mut m = Mat::default();
                imgproc::threshold(&noise, &mut m, 1.0 - density, 255.0, imgproc::THRESH_BINARY)
                    .unwrap();
                let mut m8 = Mat::default();
                m.convert_to(&mut m8, CV_8U, 1.0, 0.0).unwrap();
                for r in [1, 2, 3, 4, 5, 6, 7, 8, 14, 20, 40] {
                    for op in [
                        imgproc::MORPH_DILATE,
                        imgproc::MORPH_ERODE,
                        imgproc::MORPH_OPEN,
                        imgproc::MORPH_CLOSE,
                    ] {
                        let steps: &[bool] = match op {
                            imgproc::MORPH_DILATE => &[false],
                            imgproc::MORPH_ERODE => &[true],
                            imgproc::MORPH_OPEN => &[true, false],
                            _ => &[false, true],
                        };
                        let ours = disc_morph_steps(&m8, r, steps).unwrap().unwrap();
                        assert_eq!(
                            morph(&m8, op, r).unwrap().data_bytes().unwrap(),
                            ours.data_bytes().unwrap()
                        );
                        let mut cv = Mat::default();
                        imgproc::morphology_ex(
                            &m8,
                            &mut cv,
                            op,
                            &disc(r).unwrap(),
                            Point::new(-1, -1),
                            1,
                            core::BORDER_CONSTANT,
                            Scalar::all(0.0),
                        )
                        .unwrap();
                        assert_eq!(
                            ours.data_bytes().unwrap(),
                            cv.data_bytes().unwrap(),
                            "{w}x{h} density {density} r {r} op {op}"
                        );
                    }
                }
            }
        }
        // Not binary: OpenCV's own.
        let grey = Mat::new_rows_cols_with_default(5, 5, CV_8U, Scalar::all(7.0)).unwrap();
        assert!(disc_morph(&grey, 2, false).unwrap().is_none());
    }

    #[test]
    fn components_by_runs_are_opencvs() {
        for (w, h) in [
            (1, 1),
            (1, 9),
            (9, 1),
            (7, 3),
            (40, 31),
            (97, 64),
            (320, 240),
        ] {
            for density in [0.0, 0.05, 0.3, 0.5, 0.6, 0.9, 1.0] {
                for marks in [0.0, 0.001, 0.02, 0.3] {
                    let mut noise =
                        Mat::new_rows_cols_with_default(h, w, CV_32F, Scalar::all(0.0)).unwrap();
                    core::randu(&mut noise, &Scalar::all(0.0), &Scalar::all(1.0)).unwrap();
                    // Set pixels of any value (kept as they are), marks
                    // anywhere.
                    let mut mask =
                        Mat::new_rows_cols_with_default(h, w, CV_8U, Scalar::all(0.0)).unwrap();
                    let mut mk8 = mask.clone();
                    let n = noise.data_typed::<f32>().unwrap();
                    let mb = mask.data_bytes_mut().unwrap();
                    for (i, (o, v)) in mb.iter_mut().zip(n).enumerate() {
                        let v = f64::from(*v);
                        if v < density {
                            *o = 1 + (v / density * 254.0) as u8;
                        }
                        let u = (i as f64 * 0.618_034).fract();
                        mk8.data_bytes_mut().unwrap()[i] = if u < marks { 255 } else { 0 };
                    }
                    let ours = keep_components_touching(&mask, &mk8).unwrap();
                    let cv = keep_components_labelled(&mask, &mk8).unwrap();
                    assert_eq!(
                        ours.data_bytes().unwrap(),
                        cv.data_bytes().unwrap(),
                        "{w}x{h} density {density} marks {marks}"
                    );
                }
            }
        }
    }

    /// A 4096 x 4096 frame holding each of the 2^24 8-bit triples once.
    fn every_colour() -> Mat {
        let mut all =
            Mat::new_rows_cols_with_default(4096, 4096, core::CV_8UC3, Scalar::all(0.0)).unwrap();
        for (i, px) in all
            .data_bytes_mut()
            .unwrap()
            .chunks_exact_mut(3)
            .enumerate()
        {
            px.copy_from_slice(&[i as u8, (i >> 8) as u8, (i >> 16) as u8]);
        }
        all
    }

    /// Every 8-bit HSV triple (hue beyond 180 too), at every brightness
    /// gain a frame can have (its 99th percentile of V is a byte).
    #[test]
    fn flower_tables_are_opencvs_in_range() {
        let all = every_colour();
        // A row per value of V, for each gain: the thresholds on V.
        let mut vs =
            Mat::new_rows_cols_with_default(3, 256, core::CV_8UC3, Scalar::all(0.0)).unwrap();
        for (i, px) in vs.data_bytes_mut().unwrap().chunks_exact_mut(3).enumerate() {
            let (box_, v) = (i / 256, (i % 256) as u8);
            px.copy_from_slice(&[[150, 200, v], [1, 200, v], [90, 20, v]][box_]);
        }
        for p99 in 0..=255u32 {
            let k = (f64::from(p99) / BRIGHT_FRAME_V).clamp(0.45, 1.0);
            let boxes = flower_boxes(k);
            let images: &[&Mat] = if p99 % 64 == 0 || p99 == 115 {
                &[&vs, &all]
            } else {
                &[&vs]
            };
            for img in images {
                let cv = flower_colours_in_range(img, &boxes).unwrap();
                let ours = flower_tables(img, &boxes).unwrap();
                assert_eq!(
                    cv.data_bytes().unwrap(),
                    ours.data_bytes().unwrap(),
                    "p99 {p99}"
                );
            }
        }
    }

    /// Every colour, against random greenness, at thresholds across the
    /// range (and beyond it).
    #[test]
    fn fused_leaf_test_is_opencvs_thresholds_for_every_colour() {
        let all = every_colour();
        let mut g8 = Mat::new_rows_cols_with_default(4096, 4096, CV_8U, Scalar::all(0.0)).unwrap();
        core::randu(&mut g8, &Scalar::all(0.0), &Scalar::all(256.0)).unwrap();
        for (exg_floor, g) in [
            (0.05, 150.5),
            (-0.49, 128.0),
            (0.0, 0.0),
            (0.2, 200.7),
            (0.999, 255.0),
            (-2.0, -1.5),
            (1.5, 300.0),
            (0.13, 140.2),
        ] {
            let t = exg_to_u8(exg_floor);
            let ours = leaf_pixels(&all, &g8, t, g).unwrap();
            let cv = leaf_pixels_by_passes(&all, &g8, t, g).unwrap();
            assert!(
                ours.data_bytes().unwrap() == cv.data_bytes().unwrap(),
                "exg floor {exg_floor}, greenness {g}"
            );
        }
    }

    #[test]
    fn fused_excess_green_is_opencvs_for_every_colour() {
        let all = every_colour();
        let ours = excess_green(&all).unwrap();
        let cv = excess_green_passes(&all).unwrap();
        let (a, b) = (ours.data_bytes().unwrap(), cv.data_bytes().unwrap());
        let bad: Vec<usize> = (0..a.len()).filter(|&i| a[i] != b[i]).take(5).collect();
        let n = (0..a.len()).filter(|&i| a[i] != b[i]).count();
        assert!(
            bad.is_empty(),
            "{n} differ, e.g. {:?}",
            bad.iter()
                .map(|&i| (i & 255, (i >> 8) & 255, i >> 16, a[i], b[i]))
                .collect::<Vec<_>>()
        );
    }

    #[test]
    fn the_neutral_grounds_upper_edge_is_its_mode_and_spread() {
        // A bench about 130 (spread 4 below its mode), leaves at 200.
        let mut hist = [0usize; 256];
        for (v, n) in [(124, 300), (126, 600), (128, 900), (130, 1000), (200, 700)] {
            hist[v] = n;
        }
        // 32nd percentile of the values below 130: 126; 130 + 3 * 4.
        assert_eq!(neutral_upper(&hist, 100.0), Some(142.0));
        // Never below the floor.
        assert_eq!(neutral_upper(&hist, 152.0), Some(152.0));
        // A green mat (mode 170) or a frame of leaves: none.
        hist[170] = 5000;
        assert_eq!(neutral_upper(&hist, 152.0), None);
        assert_eq!(neutral_upper(&[0; 256], 152.0), None);
    }

    #[test]
    fn components_are_kept_by_their_share_of_strong_pixels() {
        // Two blobs: the left one half strong, the right one a tenth.
        let mut weak = Mat::new_rows_cols_with_default(20, 40, CV_8U, Scalar::all(0.0)).unwrap();
        let mut strong = weak.clone();
        for y in 5..15 {
            for x in 2..12 {
                *weak.at_2d_mut::<u8>(y, x).unwrap() = 255;
                if x < 7 {
                    *strong.at_2d_mut::<u8>(y, x).unwrap() = 255;
                }
            }
            for x in 25..35 {
                *weak.at_2d_mut::<u8>(y, x).unwrap() = 255;
                if x == 25 {
                    *strong.at_2d_mut::<u8>(y, x).unwrap() = 255;
                }
            }
        }
        let kept = keep_components_with_share(&weak, &strong, 0.3).unwrap();
        assert_eq!(*kept.at_2d::<u8>(10, 5).unwrap(), 255);
        assert_eq!(*kept.at_2d::<u8>(10, 30).unwrap(), 0);
        let all = keep_components_with_share(&weak, &strong, 0.05).unwrap();
        assert_eq!(*all.at_2d::<u8>(10, 30).unwrap(), 255);
    }

    #[test]
    fn chroma_bins_are_those_of_hypot() {
        for a in 0..=255u8 {
            for b in 0..=255u8 {
                let c = (f64::from(a) - 128.0).hypot(f64::from(b) - 128.0);
                assert_eq!(chroma_bin(a, b), (c as usize).min(181), "{a} {b}");
            }
        }
    }

    #[test]
    fn lightness_and_greenness_are_opencvs_split_and_conversion() {
        let mut img =
            Mat::new_rows_cols_with_default(97, 131, core::CV_8UC3, Scalar::all(0.0)).unwrap();
        core::randu(&mut img, &Scalar::all(0.0), &Scalar::all(256.0)).unwrap();
        let (l, g, _) = lightness_and_greenness(&img).unwrap();
        let mut lab = Mat::default();
        imgproc::cvt_color(&img, &mut lab, imgproc::COLOR_BGR2Lab, 0).unwrap();
        let mut ch = Vector::<Mat>::new();
        core::split(&lab, &mut ch).unwrap();
        let mut g_cv = Mat::default();
        ch.get(1)
            .unwrap()
            .convert_to(&mut g_cv, CV_8U, -4.0, 640.0)
            .unwrap();
        assert_eq!(
            l.data_bytes().unwrap(),
            ch.get(0).unwrap().data_bytes().unwrap()
        );
        assert_eq!(g.data_bytes().unwrap(), g_cv.data_bytes().unwrap());
    }

    #[test]
    fn percentiles_of_a_histogram() {
        let mut h = [0usize; 10];
        h[2] = 50;
        h[5] = 40;
        h[9] = 10;
        assert_eq!(histogram_percentile(&h, 50), Some(2));
        assert_eq!(histogram_percentile(&h, 90), Some(5));
        assert_eq!(histogram_percentile(&h, 91), Some(9));
        assert_eq!(histogram_percentile(&h, 100), Some(9));
        assert_eq!(histogram_percentile(&[0; 4], 90), None);
    }

    /// A thin green ring (an empty green pot's rim) vanishes; a leaf blob,
    /// thin parts included, stays whole.
    #[test]
    fn thin_rings_go_and_blobs_stay() {
        let mut m = Mat::new_rows_cols_with_default(80, 160, CV_8U, Scalar::all(0.0)).unwrap();
        let white = Scalar::all(255.0);
        imgproc::circle(&mut m, Point::new(40, 40), 25, white, 2, imgproc::LINE_8, 0).unwrap();
        imgproc::circle(
            &mut m,
            Point::new(115, 40),
            15,
            white,
            -1,
            imgproc::LINE_8,
            0,
        )
        .unwrap();
        // A thin stalk attached to the blob.
        imgproc::line(
            &mut m,
            Point::new(115, 40),
            Point::new(155, 75),
            white,
            1,
            imgproc::LINE_8,
            0,
        )
        .unwrap();
        let core = morph(&m, imgproc::MORPH_OPEN, 2).unwrap();
        let kept = keep_components_touching(&m, &core).unwrap();
        let px = |x: i32, y: i32| *kept.at_2d::<u8>(y, x).unwrap();
        assert_eq!(px(65, 40), 0, "ring pixel kept");
        assert_eq!(px(115, 40), 255, "blob lost");
        assert_eq!(px(155, 75), 255, "the blob's stalk lost");
    }
}
