//! Mesh benches: a wire or plastic mesh under the pots.
//!
//! Seen from above, the dark ground through a mesh's cells is as green in
//! chromaticity as a shaded leaf, and the mesh's light strands blur into
//! it at working resolution: the leaf mask took whole benches for canopy
//! (plants three pot radii across, and false plants between the pots).
//! What no canopy has is the mesh's lattice: a strand spacing repeated
//! over the frame along two crossing directions.
//!
//! The frame's spectrum finds it: the strongest spatial frequency `k1` in
//! the band of mesh periods (3 px to [`MAX_PERIOD`] pot radii), and the
//! crossing frequency `k2`, `k1` turned by 90 degrees (a square mesh, as
//! benches have; a rhombic one is not looked for). Each must stand
//! [`MIN_STRENGTH`] times over the spectrum's median at its radius; planks
//! and tray ribs that run one way have no `k2`. Where both are found, the
//! local amplitude of each (a complex demodulation: the frame, high-passed,
//! times `exp(-2 pi i k.x)`, smoothed over [`WINDOW`] periods) tells the
//! mesh from the leaves lying on it: the lower of the two must reach
//! [`REL_AMPLITUDE`] of its 99th percentile over the frame.

use opencv::core::{self, Mat, Size, CV_32F};
use opencv::imgproc;
use opencv::prelude::*;

use super::masks::{morph, Masks};
use super::DetectError;

/// Longest mesh period, in pot radii.
const MAX_PERIOD: f64 = 0.6;
/// Shortest mesh period (px of the searched image).
const MIN_PERIOD: f64 = 3.0;
/// The pot radius (px) in the image the mesh is searched in.
const SEARCH_RADIUS_PX: f64 = 14.0;
/// How far each lattice frequency must stand over the spectrum's median
/// at its radius.
const MIN_STRENGTH: f64 = 5.0;
/// The smoothing of the demodulated frame (Gaussian sigma), in periods.
const WINDOW: f64 = 0.8;
/// The share of the amplitude's 99th percentile that marks the mesh.
const REL_AMPLITUDE: f64 = 0.4;
/// How far the canopy grows back into the mesh (working px, see
/// [`clear_canopy`]).
const REGROW_PX: usize = 3;

/// A lattice's two frequencies (cycles per px, u and v) and their
/// strengths.
type Lattice2 = ([[f64; 2]; 2], [f64; 2]);

/// A mesh found in a frame.
#[derive(Debug, Clone)]
pub struct Mesh {
    /// The lattice's two frequencies (cycles per working px, u and v).
    pub k: [[f64; 2]; 2],
    /// Each frequency's strength over the spectrum's median at its radius.
    pub strength: [f64; 2],
    /// Where the mesh shows (working resolution, 0 or 255).
    pub mask: Mat,
}

impl Mesh {
    /// The lattice's period (working px) along its first frequency.
    pub fn period_px(&self) -> f64 {
        1.0 / self.k[0][0].hypot(self.k[0][1])
    }

    /// The mesh as reported with a frame's detections, for a working frame
    /// `s` full-resolution px per px, once `canopy` (the canopy without the
    /// mesh) is known.
    pub fn summary(&self, canopy: &Mat, s: f64) -> Result<MeshSummary, DetectError> {
        let px = self.mask.rows() * self.mask.cols();
        let mut bare = Mat::default();
        let mut not_canopy = Mat::default();
        core::bitwise_not(canopy, &mut not_canopy, &core::no_array())?;
        core::bitwise_and(&self.mask, &not_canopy, &mut bare, &core::no_array())?;
        Ok(MeshSummary {
            period_px: self.period_px() * s,
            strength: self.strength,
            share: f64::from(core::count_non_zero(&bare)?) / f64::from(px.max(1)),
        })
    }
}

/// A mesh bench as reported with a frame's detections.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MeshSummary {
    /// The lattice's period along its strongest frequency (full-resolution
    /// px).
    pub period_px: f64,
    /// Its two frequencies' strengths over the spectrum's median.
    pub strength: [f64; 2],
    /// The share of the frame where the mesh shows bare.
    pub share: f64,
}

/// The mesh in the working-resolution BGR frame `small` for pot radius `r`
/// (working px), or `None` where the frame shows no lattice.
pub fn find(small: &Mat, r: f64) -> Result<Option<Mesh>, DetectError> {
    let (w, h) = (small.cols(), small.rows());
    if w < 32 || h < 32 || MAX_PERIOD * r < 2.0 * MIN_PERIOD {
        return Ok(None);
    }
    let mut grey8 = Mat::default();
    imgproc::cvt_color(small, &mut grey8, imgproc::COLOR_BGR2GRAY, 0)?;
    // Reduced so that the pot radius is about SEARCH_RADIUS_PX: the mesh's
    // period is then some 5 px, and the transform of a 1280 x 960 frame's
    // working image a quarter of its size.
    let f = (r / SEARCH_RADIUS_PX).floor().clamp(1.0, 4.0) as i32;
    let (gw, gh) = (w / f, h / f);
    if gw < 32 || gh < 32 {
        return Ok(None);
    }
    let mut reduced = Mat::default();
    let grey8 = if f > 1 {
        imgproc::resize(
            &grey8,
            &mut reduced,
            Size::new(gw, gh),
            0.0,
            0.0,
            imgproc::INTER_AREA,
        )?;
        &reduced
    } else {
        &grey8
    };
    let mut grey = Mat::default();
    grey8.convert_to(&mut grey, CV_32F, 1.0, 0.0)?;
    let rr = r * f64::from(gw) / f64::from(w);
    let Some((k, strength)) = lattice_frequencies(&grey, rr)? else {
        return Ok(None);
    };
    let period = 1.0 / k[0][0].hypot(k[0][1]);
    // High-passed: the frame less its blur at one period.
    let mut low = Mat::default();
    imgproc::gaussian_blur(
        &grey,
        &mut low,
        Size::new(0, 0),
        period,
        period,
        core::BORDER_REFLECT,
    )?;
    let mut hp = Mat::default();
    core::subtract(&grey, &low, &mut hp, &core::no_array(), CV_32F)?;
    let hp = hp.data_typed::<f32>()?.to_vec();
    let (wu, hu) = (gw as usize, gh as usize);
    let mut amp = vec![f32::INFINITY; wu * hu];
    for kk in &k {
        let a = amplitude(&hp, wu, hu, *kk, WINDOW * period)?;
        for (m, v) in amp.iter_mut().zip(a) {
            *m = m.min(v);
        }
    }
    let mut sorted: Vec<f32> = amp.iter().copied().filter(|v| v.is_finite()).collect();
    if sorted.is_empty() {
        return Ok(None);
    }
    let i99 = (sorted.len() - 1) * 99 / 100;
    let (_, p99, _) = sorted.select_nth_unstable_by(i99, f32::total_cmp);
    let thr = REL_AMPLITUDE as f32 * *p99;
    let mut mask = Mat::new_rows_cols_with_default(gh, gw, core::CV_8U, core::Scalar::all(0.0))?;
    for (m, a) in mask.data_bytes_mut()?.iter_mut().zip(&amp) {
        if *a >= thr && thr > 0.0 {
            *m = 255;
        }
    }
    if f > 1 {
        let mut full = Mat::default();
        imgproc::resize(
            &mask,
            &mut full,
            Size::new(w, h),
            0.0,
            0.0,
            imgproc::INTER_NEAREST,
        )?;
        mask = full;
    }
    // Frequencies per working px.
    let sc = f64::from(gw) / f64::from(w);
    let k = k.map(|q| [q[0] * sc, q[1] * sc]);
    Ok(Some(Mesh { k, strength, mask }))
}

/// The local amplitude of the frequency `k` (cycles per px) in the
/// high-passed frame `hp` (`w` x `h`): twice the length of the frame
/// times `exp(-2 pi i k.x)`, each part smoothed with a Gaussian of `sigma`
/// px.
fn amplitude(
    hp: &[f32],
    w: usize,
    h: usize,
    k: [f64; 2],
    sigma: f64,
) -> Result<Vec<f32>, DetectError> {
    let mut re =
        Mat::new_rows_cols_with_default(h as i32, w as i32, CV_32F, core::Scalar::all(0.0))?;
    let mut im = re.clone();
    {
        let (r, i) = (re.data_typed_mut::<f32>()?, im.data_typed_mut::<f32>()?);
        let tau = std::f64::consts::TAU;
        // The phase along a row by rotation (one complex product per pixel).
        let (cu, su) = ((tau * k[0]).cos(), (tau * k[0]).sin());
        for y in 0..h {
            let ph = tau * k[1] * y as f64;
            let (mut c, mut s) = (ph.cos(), ph.sin());
            for x in 0..w {
                let j = y * w + x;
                r[j] = (f64::from(hp[j]) * c) as f32;
                i[j] = (-f64::from(hp[j]) * s) as f32;
                (c, s) = (c * cu - s * su, s * cu + c * su);
            }
        }
    }
    let blur = |m: &Mat| -> Result<Mat, DetectError> {
        let mut out = Mat::default();
        imgproc::gaussian_blur(
            m,
            &mut out,
            Size::new(0, 0),
            sigma,
            sigma,
            core::BORDER_REFLECT,
        )?;
        Ok(out)
    };
    let (re, im) = (blur(&re)?, blur(&im)?);
    Ok(re
        .data_typed::<f32>()?
        .iter()
        .zip(im.data_typed::<f32>()?)
        .map(|(a, b)| 2.0 * a.hypot(*b))
        .collect())
}

/// The mesh's two lattice frequencies in the float frame `grey` and their
/// strengths, or `None` where either is weak.
fn lattice_frequencies(grey: &Mat, r: f64) -> Result<Option<Lattice2>, DetectError> {
    let (w, h) = (grey.cols(), grey.rows());
    let (wu, hu) = (w as usize, h as usize);
    let mean = core::mean(grey, &core::no_array())?[0] as f32;
    // Mean removed, under a Hann window (no leakage from the frame's edge),
    // zero-padded to a fast transform size.
    let (pw, ph) = (
        core::get_optimal_dft_size(w)?,
        core::get_optimal_dft_size(h)?,
    );
    let mut pad = Mat::new_rows_cols_with_default(ph, pw, CV_32F, core::Scalar::all(0.0))?;
    {
        let g = grey.data_typed::<f32>()?;
        let p = pad.data_typed_mut::<f32>()?;
        let hann = |i: usize, n: usize| {
            (0.5 - 0.5 * (std::f64::consts::TAU * i as f64 / (n - 1).max(1) as f64).cos()) as f32
        };
        let hx: Vec<f32> = (0..wu).map(|x| hann(x, wu)).collect();
        for y in 0..hu {
            let hy = hann(y, hu);
            for x in 0..wu {
                p[y * pw as usize + x] = (g[y * wu + x] - mean) * hy * hx[x];
            }
        }
    }
    let mut spec = Mat::default();
    core::dft(&pad, &mut spec, core::DFT_COMPLEX_OUTPUT, 0)?;
    let (pwu, phu) = (pw as usize, ph as usize);
    let s = spec.data_typed::<core::Vec2f>()?;
    // Power at bin (u, v), u in 0..=pw/2, v in -ph/2..ph/2 (the spectrum
    // of a real frame is symmetric).
    let power_of =
        |c: &core::Vec2f| f64::from(c[0]) * f64::from(c[0]) + f64::from(c[1]) * f64::from(c[1]);
    let power = |u: i64, v: i64| -> f64 {
        let (iu, iv) = (
            u.rem_euclid(pwu as i64) as usize,
            v.rem_euclid(phu as i64) as usize,
        );
        power_of(&s[iv * pwu + iu])
    };
    let freq = |u: i64, v: i64| [u as f64 / f64::from(pw), v as f64 / f64::from(ph)];
    let (umax, vmax) = (i64::from(pw / 2), i64::from(ph / 2));
    // Every bin whose squared frequency lies in [lo2, hi2], row by row.
    let each_in = |lo2: f64, hi2: f64, f: &mut dyn FnMut(i64, i64, f64)| {
        for v in -vmax..vmax {
            let fy = v as f64 / f64::from(ph);
            if fy * fy > hi2 {
                continue;
            }
            let row = &s[v.rem_euclid(phu as i64) as usize * pwu..][..=umax as usize];
            for (u, c) in row.iter().enumerate() {
                let fx = u as f64 / f64::from(pw);
                let f2 = fx * fx + fy * fy;
                if f2 >= lo2 && f2 <= hi2 {
                    f(u as i64, v, power_of(c));
                }
            }
        }
    };
    let (f_lo, f_hi) = (1.0 / (MAX_PERIOD * r), 1.0 / MIN_PERIOD);
    let mut best: Option<(f64, i64, i64)> = None;
    each_in(f_lo * f_lo, f_hi * f_hi, &mut |u, v, p| {
        if best.is_none_or(|b| p > b.0) {
            best = Some((p, u, v));
        }
    });
    let Some((p1, u1, v1)) = best else {
        return Ok(None);
    };
    let k1 = freq(u1, v1);
    let k1r = k1[0].hypot(k1[1]);
    // The spectrum's median over the ring at k1's radius.
    let bin = 1.5 / f64::from(pw.max(ph));
    let mut ring = Vec::new();
    let lo = (k1r - bin).max(0.0);
    each_in(lo * lo, (k1r + bin) * (k1r + bin), &mut |_, _, p| {
        ring.push(p)
    });
    if ring.len() < 8 {
        return Ok(None);
    }
    let mid = ring.len() / 2;
    let (_, med, _) = ring.select_nth_unstable_by(mid, f64::total_cmp);
    let med = med.max(1e-18);
    // The crossing frequency: k1 turned by 90 degrees, the strongest bin
    // next to it.
    let k2 = [-k1[1], k1[0]];
    let (cu, cv) = (
        (k2[0] * f64::from(pw)).round() as i64,
        (k2[1] * f64::from(ph)).round() as i64,
    );
    let mut m2 = (0.0, cu, cv);
    for dv in -1..=1 {
        for du in -1..=1 {
            let p = power(cu + du, cv + dv);
            if p > m2.0 {
                m2 = (p, cu + du, cv + dv);
            }
        }
    }
    // Strengths in amplitude (the square root of the power ratio).
    let strength = [(p1 / med).sqrt(), (m2.0 / med).sqrt()];
    tracing::trace!(?k1, ?strength, "mesh lattice candidate");
    if strength[0] < MIN_STRENGTH || strength[1] < MIN_STRENGTH {
        return Ok(None);
    }
    Ok(Some(([k1, freq(m2.1, m2.2)], strength)))
}

/// Take the mesh out of the frame's leaf and canopy masks, and the
/// slivers it leaves (an opening of 1 px); then let what is left grow back
/// [`REGROW_PX`] px into the masks as they were: the amplitude's window
/// bites into canopy margins that lie on the mesh (on the fixtures and ten
/// other sets, 3 px kept every figure at least as good as before the mesh
/// was found, where 0 px lost canopy radius on the held-out look).
pub fn clear_canopy(m: &mut Masks, mesh: &Mesh) -> Result<(), DetectError> {
    let mut not_mesh = Mat::default();
    core::bitwise_not(&mesh.mask, &mut not_mesh, &core::no_array())?;
    for mask in [&mut m.leaf, &mut m.canopy] {
        let mut kept = Mat::default();
        core::bitwise_and(&*mask, &not_mesh, &mut kept, &core::no_array())?;
        let mut kept = morph(&kept, imgproc::MORPH_OPEN, 1)?;
        for _ in 0..REGROW_PX {
            let grown = morph(&kept, imgproc::MORPH_DILATE, 1)?;
            core::bitwise_and(&grown, &*mask, &mut kept, &core::no_array())?;
        }
        *mask = kept;
    }
    m.canopy_interior = m.canopy.clone();
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use opencv::core::{Scalar, CV_8UC3};
    use proptest::prelude::*;

    /// Working px of the frames below, and their pot radius.
    const W: i32 = 240;
    const H: i32 = 180;
    const R: f64 = 17.0;
    /// Plants: centre and radius (px).
    const PLANTS: [(f64, f64, f64); 3] = [
        (60.0, 60.0, 26.0),
        (170.0, 70.0, 22.0),
        (110.0, 135.0, 24.0),
    ];

    fn in_plant(x: f64, y: f64, grow: f64) -> bool {
        PLANTS
            .iter()
            .any(|&(cx, cy, r)| (x - cx).hypot(y - cy) < r + grow)
    }

    /// A frame of dark green ground under light strands of period `p` px
    /// turned by `deg` (both directions, or one with `stripes`), with
    /// leafy discs on it.
    fn frame(p: f64, deg: f64, stripes: bool, strands: bool) -> Mat {
        let mut m = Mat::new_rows_cols_with_default(H, W, CV_8UC3, Scalar::all(0.0)).unwrap();
        let (c, s) = (deg.to_radians().cos(), deg.to_radians().sin());
        let data = m.data_bytes_mut().unwrap();
        for y in 0..H as usize {
            for x in 0..W as usize {
                let (fx, fy) = (x as f64, y as f64);
                let (a, b) = (fx * c + fy * s, -fx * s + fy * c);
                // Strands a fifth of the period wide, and at least a pixel:
                // thinner ones fall between the pixels along whole runs of
                // the frame (at 4.06 px along the axes, a quarter of the
                // ground showed no strand at all).
                let on = |t: f64| t.rem_euclid(p) < (0.2 * p).max(1.0);
                let noise = ((x * 7 + y * 13) % 11) as u8;
                let px = if in_plant(fx, fy, 0.0) {
                    let vein = ((fx * 0.9).sin() * (fy * 1.3).cos() * 20.0) as i32;
                    [40 + noise, (140 + vein) as u8, 50]
                } else if strands && (on(a) || (!stripes && on(b))) {
                    [150 + noise, 155, 150]
                } else {
                    [20, 45 + noise, 15]
                };
                data[3 * (y * W as usize + x)..3 * (y * W as usize + x) + 3].copy_from_slice(&px);
            }
        }
        m
    }

    /// Shares of the mesh mask over the bare ground (away from the plants
    /// and the frame's edge) and over the plants' interiors.
    fn shares(mask: &Mat) -> (f64, f64) {
        let d = mask.data_bytes().unwrap();
        let (mut g, mut gn, mut p, mut pn) = (0, 0, 0, 0);
        for y in 8..H as usize - 8 {
            for x in 8..W as usize - 8 {
                let on = d[y * W as usize + x] != 0;
                if !in_plant(x as f64, y as f64, 8.0) {
                    gn += 1;
                    g += usize::from(on);
                } else if in_plant(x as f64, y as f64, -6.0) {
                    pn += 1;
                    p += usize::from(on);
                }
            }
        }
        (g as f64 / gn as f64, p as f64 / pn as f64)
    }

    #[test]
    fn a_mesh_is_found_around_the_plants_and_not_on_them() {
        let mesh = find(&frame(6.0, 30.0, false, true), R)
            .unwrap()
            .expect("a mesh");
        let (ground, plants) = shares(&mesh.mask);
        assert!(ground > 0.9, "mesh on {ground} of the ground");
        assert!(plants < 0.02, "mesh on {plants} of the plants");
        assert!(mesh.strength.iter().all(|s| *s >= MIN_STRENGTH));
    }

    #[test]
    fn strands_one_way_or_none_are_no_mesh() {
        assert!(find(&frame(6.0, 30.0, true, true), R).unwrap().is_none());
        assert!(find(&frame(6.0, 30.0, false, false), R).unwrap().is_none());
    }

    #[test]
    fn tiny_frames_and_pots_give_no_mesh() {
        let small = Mat::new_rows_cols_with_default(20, 20, CV_8UC3, Scalar::all(9.0)).unwrap();
        assert!(find(&small, R).unwrap().is_none());
        assert!(find(&frame(6.0, 30.0, false, true), 4.0).unwrap().is_none());
    }

    #[test]
    fn clearing_keeps_canopy_margins_on_the_mesh() {
        // A plant disc on a meshed ground marked as canopy too; the mesh
        // mask bites 2 px into the disc.
        let disc = |grow: f64| {
            let mut m =
                Mat::new_rows_cols_with_default(H, W, core::CV_8U, Scalar::all(0.0)).unwrap();
            for (i, v) in m.data_bytes_mut().unwrap().iter_mut().enumerate() {
                let (x, y) = ((i % W as usize) as f64, (i / W as usize) as f64);
                if (x - 120.0).hypot(y - 90.0) < 30.0 + grow {
                    *v = 255;
                }
            }
            m
        };
        let mut all =
            Mat::new_rows_cols_with_default(H, W, core::CV_8U, Scalar::all(255.0)).unwrap();
        let mut not_disc = Mat::default();
        core::bitwise_not(&disc(-2.0), &mut not_disc, &core::no_array()).unwrap();
        let mut masks = Masks {
            leaf: all.clone(),
            flower: Mat::new_rows_cols_with_default(H, W, core::CV_8U, Scalar::all(0.0)).unwrap(),
            canopy: all.clone(),
            canopy_interior: all.clone(),
            lightness: all.clone(),
        };
        let mesh = Mesh {
            k: [[0.1, 0.0], [0.0, 0.1]],
            strength: [9.0, 9.0],
            mask: not_disc,
        };
        clear_canopy(&mut masks, &mesh).unwrap();
        let mut diff = Mat::default();
        core::bitwise_xor(&masks.canopy, &disc(0.0), &mut diff, &core::no_array()).unwrap();
        let off = core::count_non_zero(&diff).unwrap();
        // The disc's area is 2800 px; its ring of 1 px about 190.
        assert!(off < 400, "{off} px differ from the plant");
        assert_eq!(
            core::count_non_zero(&masks.leaf).unwrap(),
            core::count_non_zero(&masks.canopy).unwrap()
        );
        all.set_to(&Scalar::all(0.0), &core::no_array()).unwrap();
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]
        #[test]
        fn any_turn_and_period_of_mesh_is_found(deg in 0.0f64..90.0, p in 4.0f64..9.0) {
            let mesh = find(&frame(p, deg, false, true), R).unwrap();
            let mesh = mesh.expect("a mesh");
            let (ground, _) = shares(&mesh.mask);
            prop_assert!(ground > 0.8, "mesh on {ground} of the ground");
            // The strongest frequency is the lattice's, its diagonal
            // harmonic's or its second harmonic's (thin strands: the saved
            // case `035bcc83`, period 8.27 px at 32 deg, read as 4.12 px
            // with the whole ground masked).
            let q = mesh.period_px();
            let near = |k: f64| (q * k / p - 1.0).abs() < 0.12;
            prop_assert!(near(1.0) || near(2f64.sqrt()) || near(2.0), "period {q} for {p}");
        }
    }
}
