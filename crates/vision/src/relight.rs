//! Relighting a frame: a different exposure, gamma, colour cast or
//! saturation applied to recorded images, so that the detector can be
//! scored under light the fixtures were not rendered with
//! (`serra vision eval --relight ...`).
//!
//! The specification is a comma-separated list of `key=value`:
//! `gain=F` (exposure, multiplies every channel), `gamma=F` (applied to
//! values scaled to 0..1), `cast=R:G:B` (per-channel multipliers) and
//! `desat=F` (mix toward the pixel's grey: 0 keeps the colours, 1 leaves
//! grey). They apply in that order: cast, gain, gamma, desaturation.

use opencv::core::{self, Mat, Scalar, Vector, CV_32F, CV_8U};
use opencv::imgproc;
use opencv::prelude::*;
use serde::{Deserialize, Serialize};

use crate::detect::DetectError;

/// A relighting of 8-bit BGR frames.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Relight {
    /// Exposure gain (> 0).
    pub gain: f64,
    /// Gamma (> 0): values v in 0..1 become v^gamma.
    pub gamma: f64,
    /// Channel multipliers, red, green, blue (each >= 0).
    pub cast_rgb: [f64; 3],
    /// Desaturation in [0, 1].
    pub desat: f64,
}

impl Default for Relight {
    fn default() -> Self {
        Self {
            gain: 1.0,
            gamma: 1.0,
            cast_rgb: [1.0; 3],
            desat: 0.0,
        }
    }
}

/// A relighting specification that cannot be read.
#[derive(Debug, thiserror::Error)]
#[error("relight {key}: {reason}")]
pub struct RelightError {
    /// The key (or item) at fault.
    pub key: String,
    /// What is wrong.
    pub reason: String,
}

fn bad(key: &str, reason: impl Into<String>) -> RelightError {
    RelightError {
        key: key.to_string(),
        reason: reason.into(),
    }
}

fn number(key: &str, v: &str) -> Result<f64, RelightError> {
    let x: f64 = v
        .trim()
        .parse()
        .map_err(|_| bad(key, format!("{v:?} is not a number")))?;
    if !x.is_finite() {
        return Err(bad(key, format!("{v:?} is not finite")));
    }
    Ok(x)
}

impl Relight {
    /// Read a specification such as `gain=0.6,cast=1.2:1:0.8`.
    pub fn parse(spec: &str) -> Result<Self, RelightError> {
        let mut r = Relight::default();
        for item in spec.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            let (key, value) = item
                .split_once('=')
                .ok_or_else(|| bad(item, "expected key=value (gain, gamma, cast, desat)"))?;
            match key.trim() {
                "gain" => r.gain = number("gain", value)?,
                "gamma" => r.gamma = number("gamma", value)?,
                "desat" => r.desat = number("desat", value)?,
                "cast" => {
                    let parts: Vec<&str> = value.split(':').collect();
                    if parts.len() != 3 {
                        return Err(bad("cast", format!("{value:?} is not R:G:B")));
                    }
                    for (k, p) in parts.iter().enumerate() {
                        r.cast_rgb[k] = number("cast", p)?;
                    }
                }
                other => {
                    return Err(bad(
                        other,
                        "unknown key (expected gain, gamma, cast or desat)",
                    ))
                }
            }
        }
        r.validate()?;
        Ok(r)
    }

    /// Check the values.
    pub fn validate(&self) -> Result<(), RelightError> {
        if !(self.gain > 0.0 && self.gain <= 10.0) {
            return Err(bad("gain", format!("{} is outside (0, 10]", self.gain)));
        }
        if !(self.gamma > 0.0 && self.gamma <= 10.0) {
            return Err(bad("gamma", format!("{} is outside (0, 10]", self.gamma)));
        }
        if self.cast_rgb.iter().any(|c| !(0.0..=10.0).contains(c)) {
            return Err(bad(
                "cast",
                format!("{:?} has a factor outside [0, 10]", self.cast_rgb),
            ));
        }
        if !(0.0..=1.0).contains(&self.desat) {
            return Err(bad("desat", format!("{} is outside [0, 1]", self.desat)));
        }
        Ok(())
    }

    /// Whether this changes nothing.
    pub fn is_identity(&self) -> bool {
        *self == Relight::default()
    }

    /// The relit copy of an 8-bit BGR frame.
    pub fn apply(&self, bgr: &Mat) -> Result<Mat, DetectError> {
        if bgr.typ() != core::CV_8UC3 {
            return Err(DetectError::Frame(format!(
                "relight expects 8-bit 3-channel BGR, got type {}",
                bgr.typ()
            )));
        }
        let mut f = Mat::default();
        bgr.convert_to(&mut f, CV_32F, 1.0 / 255.0, 0.0)?;
        let [r, g, b] = self.cast_rgb;
        let mut cast = Mat::default();
        core::multiply(
            &f,
            &Scalar::new(b * self.gain, g * self.gain, r * self.gain, 0.0),
            &mut cast,
            1.0,
            -1,
        )?;
        let mut clipped = Mat::default();
        core::min(&cast, &Scalar::all(1.0), &mut clipped)?;
        let mut lit = Mat::default();
        if (self.gamma - 1.0).abs() > 1e-12 {
            core::pow(&clipped, self.gamma, &mut lit)?;
        } else {
            lit = clipped;
        }
        if self.desat > 0.0 {
            let mut grey = Mat::default();
            imgproc::cvt_color(&lit, &mut grey, imgproc::COLOR_BGR2GRAY, 0)?;
            let mut planes = Vector::<Mat>::new();
            for _ in 0..3 {
                planes.push(grey.clone());
            }
            let mut grey3 = Mat::default();
            core::merge(&planes, &mut grey3)?;
            let mut mixed = Mat::default();
            core::add_weighted(
                &lit,
                1.0 - self.desat,
                &grey3,
                self.desat,
                0.0,
                &mut mixed,
                -1,
            )?;
            lit = mixed;
        }
        let mut out = Mat::default();
        lit.convert_to(&mut out, CV_8U, 255.0, 0.0)?;
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn patch(b: u8, g: u8, r: u8) -> Mat {
        Mat::new_rows_cols_with_default(
            4,
            4,
            core::CV_8UC3,
            Scalar::new(f64::from(b), f64::from(g), f64::from(r), 0.0),
        )
        .unwrap()
    }

    fn px(m: &Mat) -> [u8; 3] {
        let d = m.data_bytes().unwrap();
        [d[0], d[1], d[2]]
    }

    #[test]
    fn parses_every_key_and_names_the_bad_one() {
        let r = Relight::parse("gain=0.6, gamma=1.4,cast=1.2:1:0.8,desat=0.3").unwrap();
        assert_eq!(r.gain, 0.6);
        assert_eq!(r.gamma, 1.4);
        assert_eq!(r.cast_rgb, [1.2, 1.0, 0.8]);
        assert_eq!(r.desat, 0.3);
        for (spec, key) in [
            ("gain=abc", "gain"),
            ("gain=0", "gain"),
            ("gamma=-1", "gamma"),
            ("cast=1:2", "cast"),
            ("desat=2", "desat"),
            ("hue=3", "hue"),
            ("gain", "gain"),
        ] {
            let e = Relight::parse(spec).unwrap_err();
            assert_eq!(e.key, key, "{spec}: {e}");
        }
        assert!(Relight::parse("").unwrap().is_identity());
    }

    #[test]
    fn identity_keeps_pixels_and_each_key_does_its_job() {
        let m = patch(40, 120, 200);
        assert_eq!(px(&Relight::default().apply(&m).unwrap()), [40, 120, 200]);
        let half = Relight::parse("gain=0.5").unwrap().apply(&m).unwrap();
        assert_eq!(px(&half), [20, 60, 100]);
        // Saturates rather than wrapping.
        let bright = Relight::parse("gain=2").unwrap().apply(&m).unwrap();
        assert_eq!(px(&bright), [80, 240, 255]);
        let warm = Relight::parse("cast=1.2:1:0.5").unwrap().apply(&m).unwrap();
        assert_eq!(px(&warm), [20, 120, 240]);
        let grey = Relight::parse("desat=1").unwrap().apply(&m).unwrap();
        let g = px(&grey);
        assert!(g[0] == g[1] && g[1] == g[2], "{g:?}");
        let dark = Relight::parse("gamma=2").unwrap().apply(&m).unwrap();
        // (120/255)^2 * 255 = 56.5
        assert!((i32::from(px(&dark)[1]) - 56).abs() <= 1, "{:?}", px(&dark));
    }
}
