//! CIELAB of 8-bit BGR pixels, the same bytes as OpenCV's
//! `cvtColor(COLOR_BGR2Lab)`, without that call's one-time set-up.
//!
//! OpenCV converts 8-bit pixels in fixed point from two small tables (the
//! sRGB gamma at 256 levels and the cube root at 3072), but the first call
//! also builds, in software floating point, the tables of every other
//! Lab and Luv conversion (a 33^3 interpolation grid, 256 x 256 Luv
//! tables): about 145 ms of a `serra detect` run, longer than a whole
//! 1280 x 960 frame's detection ten times over. This module builds only
//! the two tables it needs (microseconds) and runs the same integer
//! arithmetic, so its output is byte for byte OpenCV's (a test compares
//! every one of the 2^24 colours).
//!
//! The tables are computed as OpenCV computes them: the gamma and the cube
//! root in single precision, rounded half to even, but for the one entry
//! where OpenCV's software cube root falls a unit in the last place short
//! of the nearest value ([`CBRT_SOFT_ENTRY`]).

use std::sync::OnceLock;

/// Fixed-point bits of the colour matrix (OpenCV's `xyz_shift`).
const LAB_SHIFT: u32 = 12;
/// Extra bits of the gamma table (OpenCV's `gamma_shift`).
const GAMMA_SHIFT: u32 = 3;
/// Bits of the cube-root table's values (`lab_shift + gamma_shift`).
const LAB_SHIFT2: u32 = LAB_SHIFT + GAMMA_SHIFT;
/// Entries of the cube-root table: X, Y and Z reach 1.5 of white.
const CBRT_TAB_SIZE: usize = 256 * 3 / 2 * (1 << GAMMA_SHIFT);

/// The entry of the cube-root table where OpenCV's value is one below the
/// correctly rounded cube root's (see [`Tables::build`]).
const CBRT_SOFT_ENTRY: usize = 324;

/// The two tables and the colour matrix in fixed point.
struct Tables {
    /// sRGB to linear, times `255 * 2^GAMMA_SHIFT`.
    gamma: [u16; 256],
    /// CIELAB's `f(t)`, times `2^LAB_SHIFT2`, at `t = i / (255 * 2^GAMMA_SHIFT)`.
    cbrt: [u16; CBRT_TAB_SIZE],
    /// Rows X, Y, Z over (B, G, R), divided by the D65 white, times
    /// `2^LAB_SHIFT`.
    coeffs: [i32; 9],
}

/// sRGB to XYZ (rows X, Y, Z over R, G, B): OpenCV's `sRGB2XYZ_D65`.
const SRGB_TO_XYZ: [f64; 9] = [
    0.412453, 0.357580, 0.180423, 0.212671, 0.715160, 0.072169, 0.019334, 0.119193, 0.950227,
];
/// The D65 white point: OpenCV's `D65`.
const D65: [f64; 3] = [0.950456, 1.0, 1.088754];

/// Round half to even, as OpenCV's `cvRound`.
fn round_even(x: f64) -> i32 {
    x.round_ties_even() as i32
}

/// The sRGB transfer function from display to linear light, in double
/// precision as OpenCV's `applyGamma`, returned in single precision.
fn apply_gamma(x: f32) -> f32 {
    let xd = f64::from(x);
    let threshold = 809.0 / 20000.0;
    let low_scale = 323.0 / 25.0;
    let shift = 11.0 / 200.0;
    let power = 12.0 / 5.0;
    (if xd <= threshold {
        xd / low_scale
    } else {
        ((xd + shift) / (1.0 + shift)).powf(power)
    }) as f32
}

/// CIELAB's `f(t)` in single precision: the cube root above `(6/29)^3`, the
/// linear segment below.
fn lab_f(x: f32) -> f32 {
    let lthresh = 216.0f32 / 24389.0;
    let lscale = 841.0f32 / 108.0;
    let lbias = 16.0f32 / 116.0;
    if x < lthresh {
        x.mul_add(lscale, lbias)
    } else {
        // Through double precision: the nearest single-precision cube
        // root whatever the platform's `cbrtf`.
        f64::from(x).cbrt() as f32
    }
}

impl Tables {
    fn build() -> Self {
        let mut gamma = [0u16; 256];
        let int_scale = (255 * (1 << GAMMA_SHIFT)) as f32;
        for (i, g) in gamma.iter_mut().enumerate() {
            let x = i as f32 / 255.0;
            *g = round_even(f64::from(int_scale * apply_gamma(x))) as u16;
        }
        let mut cbrt = [0u16; CBRT_TAB_SIZE];
        let tab_scale = 1.0f32 / (255.0 * (1 << GAMMA_SHIFT) as f32);
        let shift2 = (1 << LAB_SHIFT2) as f32;
        for (i, c) in cbrt.iter_mut().enumerate() {
            let x = tab_scale * i as f32;
            *c = round_even(f64::from(shift2 * lab_f(x))) as u16;
        }
        let lshift = f64::from(1 << LAB_SHIFT);
        let mut coeffs = [0i32; 9];
        for i in 0..3 {
            let row = &SRGB_TO_XYZ[3 * i..3 * i + 3];
            // Over B, G, R: the blue coefficient first.
            coeffs[3 * i + 2] = round_even(lshift * row[0] / D65[i]);
            coeffs[3 * i + 1] = round_even(lshift * row[1] / D65[i]);
            coeffs[3 * i] = round_even(lshift * row[2] / D65[i]);
        }
        // OpenCV's software cube root is one unit in the last place below
        // the nearest single-precision value at this entry, where that
        // value times 2^15 is 17745.5 exactly; rounded half to even it is
        // one more than OpenCV's (the only entry that differs; the test
        // over every colour checks the whole table).
        cbrt[CBRT_SOFT_ENTRY] -= 1;
        Tables {
            gamma,
            cbrt,
            coeffs,
        }
    }
}

fn tables() -> &'static Tables {
    static TABLES: OnceLock<Tables> = OnceLock::new();
    TABLES.get_or_init(Tables::build)
}

/// `(x + 2^(n-1)) >> n`: OpenCV's `CV_DESCALE`.
#[inline]
fn descale(x: i32, n: u32) -> i32 {
    (x + (1 << (n - 1))) >> n
}

/// 8-bit L*, a*, b* (L* scaled to 0-255, a* and b* offset by 128) of the
/// 8-bit BGR pixels `bgr` into `lab` (three bytes a pixel each; the
/// shorter of the two decides how many pixels).
pub fn bgr_to_lab(bgr: &[u8], lab: &mut [u8]) {
    let t = tables();
    let c = t.coeffs;
    let l_scale = (116 * 255 + 50) / 100;
    let l_shift = -((16 * 255 * (1 << LAB_SHIFT2) + 50) / 100);
    let ab_shift = 128 * (1 << LAB_SHIFT2);
    let last = CBRT_TAB_SIZE - 1;
    for (px, out) in bgr.chunks_exact(3).zip(lab.chunks_exact_mut(3)) {
        let b = i32::from(t.gamma[px[0] as usize]);
        let g = i32::from(t.gamma[px[1] as usize]);
        let r = i32::from(t.gamma[px[2] as usize]);
        // Within the table for every colour (X, Y, Z at most 1.5 of white
        // after the division by it); the clamp only spares a bounds check.
        let f = |k: usize| {
            let v = descale(b * c[k] + g * c[k + 1] + r * c[k + 2], LAB_SHIFT);
            i32::from(t.cbrt[(v.max(0) as usize).min(last)])
        };
        let (fx, fy, fz) = (f(0), f(3), f(6));
        let l = descale(l_scale * fy + l_shift, LAB_SHIFT2);
        let a = descale(500 * (fx - fy) + ab_shift, LAB_SHIFT2);
        let bb = descale(200 * (fy - fz) + ab_shift, LAB_SHIFT2);
        out[0] = l.clamp(0, 255) as u8;
        out[1] = a.clamp(0, 255) as u8;
        out[2] = bb.clamp(0, 255) as u8;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use opencv::core::{self, Mat};
    use opencv::imgproc;
    use opencv::prelude::*;

    #[test]
    fn every_colour_converts_as_opencvs_cvt_color() {
        // All 2^24 BGR colours as one 4096 x 4096 image.
        let n = 1usize << 24;
        let mut img =
            Mat::new_rows_cols_with_default(4096, 4096, core::CV_8UC3, 0.0.into()).expect("image");
        {
            let d = img.data_bytes_mut().expect("bytes");
            for i in 0..n {
                d[3 * i] = (i & 0xff) as u8;
                d[3 * i + 1] = ((i >> 8) & 0xff) as u8;
                d[3 * i + 2] = (i >> 16) as u8;
            }
        }
        let mut want = Mat::default();
        imgproc::cvt_color(&img, &mut want, imgproc::COLOR_BGR2Lab, 0).expect("cvtColor");
        let mut got = vec![0u8; 3 * n];
        bgr_to_lab(img.data_bytes().expect("bytes"), &mut got);
        let want = want.data_bytes().expect("bytes");
        let differ = got
            .chunks_exact(3)
            .zip(want.chunks_exact(3))
            .enumerate()
            .filter(|(_, (a, b))| a != b)
            .map(|(i, (a, b))| (i, a.to_vec(), b.to_vec()))
            .take(5)
            .collect::<Vec<_>>();
        assert!(
            differ.is_empty(),
            "first differences (colour, ours, OpenCV's): {differ:?}"
        );
    }

    #[test]
    fn white_black_and_green_are_where_cielab_puts_them() {
        let mut out = [0u8; 9];
        bgr_to_lab(&[255, 255, 255, 0, 0, 0, 0, 255, 0], &mut out);
        // White: L* 100 (255), neutral; black: L* 0, neutral.
        assert_eq!(&out[..6], &[255, 128, 128, 0, 128, 128]);
        // sRGB green: L* 87.7, a* -86.2, b* 83.2.
        assert!((i32::from(out[6]) - 224).abs() <= 1, "{out:?}");
        assert!((i32::from(out[7]) - 42).abs() <= 1, "{out:?}");
        assert!((i32::from(out[8]) - 211).abs() <= 1, "{out:?}");
    }
}
