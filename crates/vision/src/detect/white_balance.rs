//! The cell's light colour, measured once from a grey reference and divided
//! out of every frame before the colour tests.
//!
//! Greenhouse light is seldom white: LED grow lights (red and blue) turn
//! the camera's frames magenta, sodium lamps orange, and the leaf test
//! (excess green and CIELAB a*) then loses leaves. On the fixtures relit
//! with `serra vision eval --relight cast=1.1:0.9:1.16` recall falls from
//! 0.997 to 0.934, at `cast=1.2:0.85:1.25` to 0.741. The cast cannot be
//! estimated from a frame of plants alone: under magenta light the green
//! leaves are what looks grey, and grey-point estimates took them for the
//! reference (see docs/vision.md, fifth session). It is fixed by the
//! lamps, though, so it is measured once from a grey card, a white label
//! or the bench under the working light ([`WhiteBalance::from_region`],
//! `serra vision white-balance`) and given to the detector
//! ([`super::DetectParams::white_balance_rgb`], `--white-balance`).

use opencv::core::Mat;
use opencv::prelude::*;

use super::DetectError;

/// The range a channel gain may take.
pub const GAIN_RANGE: (f64, f64) = (0.25, 4.0);

/// Pixels with a channel at or above this are clipped and say nothing of
/// the light's colour.
const CLIP: u8 = 250;

/// Pixels whose channels sum to less than this are too dark to measure.
const MIN_SUM: u32 = 30;

/// The fewest usable pixels a reference region needs.
const MIN_PIXELS: usize = 16;

/// Per-channel gains (red, green, blue) that make the light's grey grey.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WhiteBalance {
    /// Gains for red, green and blue, their mean 1 (the frame's brightness
    /// is kept).
    pub gains_rgb: [f64; 3],
}

impl WhiteBalance {
    /// Gains as given (red, green, blue), scaled to a mean of 1; an error
    /// unless each is a finite number in [`GAIN_RANGE`].
    pub fn new(gains_rgb: [f64; 3]) -> Result<Self, DetectError> {
        for (g, name) in gains_rgb.iter().zip(["red", "green", "blue"]) {
            if !(g.is_finite() && (GAIN_RANGE.0..=GAIN_RANGE.1).contains(g)) {
                return Err(DetectError::Param {
                    field: "white_balance_rgb",
                    reason: format!(
                        "the {name} gain {g} is not in {}..{}",
                        GAIN_RANGE.0, GAIN_RANGE.1
                    ),
                });
            }
        }
        let m = (gains_rgb[0] + gains_rgb[1] + gains_rgb[2]) / 3.0;
        Ok(Self {
            gains_rgb: gains_rgb.map(|g| g / m),
        })
    }

    /// The gains that make the mean colour of the pixels of `bgr` (8-bit
    /// BGR) in the rectangle `(x, y, width, height)` grey: the region is a
    /// grey or white reference under the cell's light. Clipped and very
    /// dark pixels are left out. An error when the region is not in the
    /// frame, holds too few usable pixels, or needs a gain out of range.
    pub fn from_region(bgr: &Mat, (x, y, w, h): (i32, i32, i32, i32)) -> Result<Self, DetectError> {
        if bgr.typ() != opencv::core::CV_8UC3 {
            return Err(DetectError::Frame(format!(
                "expected 8-bit 3-channel BGR, got type {}",
                bgr.typ()
            )));
        }
        let (fw, fh) = (bgr.cols(), bgr.rows());
        let fits = |at: i32, len: i32, frame: i32| at.checked_add(len).is_some_and(|e| e <= frame);
        let inside = x >= 0 && y >= 0 && w > 0 && h > 0 && fits(x, w, fw) && fits(y, h, fh);
        if !inside {
            return Err(DetectError::Frame(format!(
                "region {x},{y},{w},{h} is not inside the {fw}x{fh} frame"
            )));
        }
        let data = bgr.data_bytes()?;
        let (mut sum, mut n) = ([0.0f64; 3], 0usize);
        for row in y..y + h {
            let start = (row as usize * fw as usize + x as usize) * 3;
            for px in data[start..start + 3 * w as usize].chunks_exact(3) {
                let total = u32::from(px[0]) + u32::from(px[1]) + u32::from(px[2]);
                if total < MIN_SUM || px.iter().any(|&c| c >= CLIP) {
                    continue;
                }
                // BGR in, RGB sums.
                sum[0] += f64::from(px[2]);
                sum[1] += f64::from(px[1]);
                sum[2] += f64::from(px[0]);
                n += 1;
            }
        }
        if n < MIN_PIXELS {
            return Err(DetectError::Frame(format!(
                "region {x},{y},{w},{h} has {n} usable pixels (neither clipped nor black); \
                 {MIN_PIXELS} are needed"
            )));
        }
        let mean = (sum[0] + sum[1] + sum[2]) / 3.0;
        Self::new(sum.map(|s| mean / s))
    }

    /// Apply the gains to an 8-bit BGR buffer in place, each channel
    /// rounded and saturated.
    pub fn apply(&self, bgr: &mut [u8]) {
        // BGR order of the buffer.
        let gains = [self.gains_rgb[2], self.gains_rgb[1], self.gains_rgb[0]];
        let tables = gains.map(|g| {
            let mut t = [0u8; 256];
            for (v, o) in t.iter_mut().enumerate() {
                *o = (v as f64 * g).round().clamp(0.0, 255.0) as u8;
            }
            t
        });
        for px in bgr.chunks_exact_mut(3) {
            for (c, t) in px.iter_mut().zip(&tables) {
                *c = t[usize::from(*c)];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use opencv::core::{Scalar, CV_8UC3};
    use proptest::prelude::*;

    /// A 40 x 30 frame: a grey card (left half) and leaves (right half)
    /// under the light `cast` (red, green, blue multipliers).
    fn frame(cast: [f64; 3]) -> Mat {
        let mut m = Mat::new_rows_cols_with_default(30, 40, CV_8UC3, Scalar::all(0.0)).unwrap();
        let bytes = m.data_bytes_mut().unwrap();
        for (i, px) in bytes.chunks_exact_mut(3).enumerate() {
            let (x, y) = (i % 40, i / 40);
            // RGB before the light.
            let rgb = if x < 20 {
                [150.0, 150.0, 150.0]
            } else {
                [60.0, 140.0, 50.0]
            };
            let n = ((x * 7 + y * 3) % 5) as f64 - 2.0;
            let lit = [0, 1, 2].map(|c| ((rgb[c] + n) * cast[c]).round().clamp(0.0, 255.0) as u8);
            px.copy_from_slice(&[lit[2], lit[1], lit[0]]);
        }
        m
    }

    proptest! {
        #[test]
        fn a_grey_card_under_a_cast_gives_the_gains_that_undo_it(
            r in 0.6f64..1.5, g in 0.7f64..1.3, b in 0.6f64..1.5,
        ) {
            let mut img = frame([r, g, b]);
            let wb = WhiteBalance::from_region(&img, (2, 2, 16, 26)).unwrap();
            // The gains are the cast's reciprocal, up to brightness.
            let undone = [wb.gains_rgb[0] * r, wb.gains_rgb[1] * g, wb.gains_rgb[2] * b];
            let m = (undone[0] + undone[1] + undone[2]) / 3.0;
            for u in undone {
                prop_assert!((u / m - 1.0).abs() < 0.02, "{:?}", wb);
            }
            // Applied, the card is grey again and the leaves green.
            wb.apply(img.data_bytes_mut().unwrap());
            let px = |x: usize, y: usize| {
                let i = 3 * (y * 40 + x);
                let d = img.data_bytes().unwrap();
                [d[i + 2], d[i + 1], d[i]].map(f64::from)
            };
            let card = px(5, 5);
            let y = (card[0] + card[1] + card[2]) / 3.0;
            for c in card {
                prop_assert!((c - y).abs() <= 0.03 * y + 2.0, "{:?}", card);
            }
            let leaf = px(30, 15);
            prop_assert!(leaf[1] > leaf[0] + 40.0 && leaf[1] > leaf[2] + 40.0, "{:?}", leaf);
        }
    }

    #[test]
    fn unit_gains_leave_a_frame_as_it_is() {
        let img = frame([1.0, 1.0, 1.0]);
        let mut out = img.clone();
        let wb = WhiteBalance::new([1.0, 1.0, 1.0]).unwrap();
        wb.apply(out.data_bytes_mut().unwrap());
        assert_eq!(img.data_bytes().unwrap(), out.data_bytes().unwrap());
    }

    #[test]
    fn bad_gains_and_regions_are_refused_with_what_is_wrong() {
        for g in [[0.0, 1.0, 1.0], [1.0, f64::NAN, 1.0], [1.0, 1.0, 9.0]] {
            let e = WhiteBalance::new(g).unwrap_err().to_string();
            assert!(e.contains("white_balance_rgb") && e.contains("gain"), "{e}");
        }
        let img = frame([1.0, 1.0, 1.0]);
        let e = WhiteBalance::from_region(&img, (30, 0, 20, 10))
            .unwrap_err()
            .to_string();
        assert!(e.contains("not inside the 40x30 frame"), "{e}");
        // Corners past i32's range are outside too, not an overflow.
        let e = WhiteBalance::from_region(&img, (i32::MAX - 5, 0, 10, 10))
            .unwrap_err()
            .to_string();
        assert!(e.contains("not inside"), "{e}");
        // A clipped (white) or black region says nothing of the light.
        let white = Mat::new_rows_cols_with_default(10, 10, CV_8UC3, Scalar::all(255.0)).unwrap();
        let e = WhiteBalance::from_region(&white, (0, 0, 10, 10))
            .unwrap_err()
            .to_string();
        assert!(e.contains("usable pixels"), "{e}");
    }
}
