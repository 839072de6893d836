//! What the optics and the sensor do to the scene: exposure, lighting
//! gradient, vignetting, colour cast, the laser spot, blur, sensor noise,
//! quantisation and JPEG compression.

use image::{ImageEncoder, RgbImage};

use super::noise::{gauss_from_hash, mix64};
use crate::ground_truth::Conditions;

/// Exposure, gradient, vignetting and colour cast, in place.
pub fn apply_light(col: &mut [[f32; 3]], w: usize, h: usize, c: &Conditions) {
    let (cx, cy) = (w as f32 / 2.0, h as f32 / 2.0);
    let diag = (cx * cx + cy * cy).sqrt();
    let (ga, gb) = {
        let a = (c.light_gradient_deg as f32).to_radians();
        (a.cos(), a.sin())
    };
    let g = c.light_gradient as f32;
    let v = c.vignetting as f32;
    let cast = [
        c.colour_cast[0] as f32,
        c.colour_cast[1] as f32,
        c.colour_cast[2] as f32,
    ];
    let light = c.light as f32;
    // Soft bars of shade from the greenhouse structure (gutters, trusses).
    let bar = c.structure_shadow.clamp(0.0, 1.0) as f32;
    let (ba, bb) = {
        let a = (c.structure_shadow_deg as f32).to_radians();
        (-a.sin(), a.cos())
    };
    let period = 0.55 * w as f32;
    let phase = (c.structure_shadow_deg as f32 * 7.31).fract() * period;
    for y in 0..h {
        for x in 0..w {
            let dx = x as f32 + 0.5 - cx;
            let dy = y as f32 + 0.5 - cy;
            let r2 = (dx * dx + dy * dy) / (diag * diag);
            let grad = 1.0 + g * (dx * ga + dy * gb) / diag;
            let vig = 1.0 - v * r2 * (1.0 + 0.5 * r2) / 1.5;
            let mut gain = light * grad * vig;
            if bar > 0.0 {
                let s = ((dx * ba + dy * bb + phase) / period).rem_euclid(1.0);
                let d = (s - 0.5).abs() * period; // px from the bar's centre line
                let half = 0.05 * period;
                let t = ((d - half) / (0.4 * half)).clamp(0.0, 1.0);
                gain *= 1.0 - bar * (1.0 - t * t * (3.0 - 2.0 * t));
            }
            let p = &mut col[y * w + x];
            for ch in 0..3 {
                p[ch] *= gain * cast[ch];
            }
        }
    }
}

/// Add a red laser spot centred at sub-pixel `at` (u, v), Gaussian with
/// `sigma` px, bright enough to saturate its core, with a faint halo.
pub fn laser_spot(col: &mut [[f32; 3]], w: usize, h: usize, at: [f64; 2], sigma: f64, seed: u64) {
    let r = (sigma * 5.0).ceil() as i64 + 2;
    let (u, v) = (at[0], at[1]);
    let x0 = ((u - r as f64).floor() as i64).max(0);
    let x1 = ((u + r as f64).ceil() as i64).min(w as i64 - 1);
    let y0 = ((v - r as f64).floor() as i64).max(0);
    let y1 = ((v + r as f64).ceil() as i64).min(h as i64 - 1);
    for y in y0..=y1 {
        for x in x0..=x1 {
            let dx = x as f64 + 0.5 - u;
            let dy = y as f64 + 0.5 - v;
            let d2 = dx * dx + dy * dy;
            let core = (-d2 / (2.0 * sigma * sigma)).exp();
            let halo = (-d2 / (2.0 * (2.5 * sigma).powi(2))).exp();
            // Speckle: a few percent of grain.
            let sp = 0.9
                + 0.2
                    * ((mix64(seed ^ ((y as u64) << 32 | x as u64)) >> 40) as f64
                        / (1u64 << 24) as f64);
            let e = (3.2 * core * sp + 0.18 * halo) as f32;
            let p = &mut col[y as usize * w + x as usize];
            p[0] += e;
            p[1] += e * 0.16 * core as f32;
            p[2] += e * 0.12 * core as f32;
        }
    }
}

/// Separable Gaussian blur, in place (sigma in px; <= 0.05 does nothing).
pub fn gaussian_blur(col: &mut [[f32; 3]], w: usize, h: usize, sigma: f64) {
    if sigma <= 0.05 {
        return;
    }
    let r = (sigma * 3.0).ceil() as usize;
    let mut k: Vec<f32> = (0..=2 * r)
        .map(|i| {
            let d = i as f64 - r as f64;
            (-d * d / (2.0 * sigma * sigma)).exp() as f32
        })
        .collect();
    let s: f32 = k.iter().sum();
    k.iter_mut().for_each(|v| *v /= s);
    // Rows: a clamped, padded copy of each row, then the taps.
    let mut tmp = vec![[0.0f32; 3]; w * h];
    let mut pad = vec![[0.0f32; 3]; w + 2 * r];
    for y in 0..h {
        let row = &col[y * w..(y + 1) * w];
        for (i, p) in pad.iter_mut().enumerate() {
            *p = row[(i as isize - r as isize).clamp(0, w as isize - 1) as usize];
        }
        let out = &mut tmp[y * w..(y + 1) * w];
        for (x, o) in out.iter_mut().enumerate() {
            let mut acc = [0.0f32; 3];
            for (kv, p) in k.iter().zip(&pad[x..x + 2 * r + 1]) {
                acc[0] += kv * p[0];
                acc[1] += kv * p[1];
                acc[2] += kv * p[2];
            }
            *o = acc;
        }
    }
    // Columns, a whole row at a time (sequential memory).
    for y in 0..h {
        let out = &mut col[y * w..(y + 1) * w];
        out.iter_mut().for_each(|p| *p = [0.0; 3]);
        for (i, kv) in k.iter().enumerate() {
            let yy = (y as isize + i as isize - r as isize).clamp(0, h as isize - 1) as usize;
            let src = &tmp[yy * w..(yy + 1) * w];
            for (o, p) in out.iter_mut().zip(src) {
                o[0] += kv * p[0];
                o[1] += kv * p[1];
                o[2] += kv * p[2];
            }
        }
    }
}

/// Sensor noise (read noise plus a shot-noise part growing with the level)
/// and quantisation to 8 bits, with a mild gamma-like tone curve.
pub fn to_image(col: &[[f32; 3]], w: usize, h: usize, noise_sigma: f64, seed: u64) -> RgbImage {
    let mut img = RgbImage::new(w as u32, h as u32);
    let sig = noise_sigma as f32;
    for (k, (p, out)) in col.iter().zip(img.pixels_mut()).enumerate() {
        let hsh = mix64(seed ^ (k as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
        for (ch, &v) in p.iter().enumerate() {
            let lin = v.max(0.0);
            // Tone curve: linear-ish shading to display values.
            let level = 255.0 * (lin / (1.0 + 0.25 * lin)) * 1.25;
            let n = gauss_from_hash(mix64(hsh.wrapping_add(ch as u64)));
            let s = sig * (0.6 + 0.4 * (level.max(0.0) / 128.0).sqrt());
            out.0[ch] = ((level + n * s).clamp(0.0, 255.0) + 0.5) as u8;
        }
    }
    img
}

/// Encode as JPEG at `quality` (1..=100).
pub fn encode_jpeg(img: &RgbImage, quality: u8) -> Result<Vec<u8>, image::ImageError> {
    let mut buf = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut buf, quality.clamp(1, 100))
        .write_image(
            img.as_raw(),
            img.width(),
            img.height(),
            image::ExtendedColorType::Rgb8,
        )?;
    Ok(buf)
}

/// Encode as PNG.
pub fn encode_png(img: &RgbImage) -> Result<Vec<u8>, image::ImageError> {
    let mut buf = Vec::new();
    image::codecs::png::PngEncoder::new(&mut buf).write_image(
        img.as_raw(),
        img.width(),
        img.height(),
        image::ExtendedColorType::Rgb8,
    )?;
    Ok(buf)
}

/// The image after a JPEG round trip (the artefacts of a compressed stream).
pub fn jpeg_round_trip(img: &RgbImage, quality: u8) -> Result<RgbImage, image::ImageError> {
    let buf = encode_jpeg(img, quality)?;
    Ok(image::load_from_memory_with_format(&buf, image::ImageFormat::Jpeg)?.to_rgb8())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blur_keeps_flat_fields_and_energy() {
        let (w, h) = (31, 23);
        let mut flat = vec![[0.4f32, 0.5, 0.6]; w * h];
        gaussian_blur(&mut flat, w, h, 1.7);
        assert!(flat
            .iter()
            .all(|p| (p[0] - 0.4).abs() < 1e-5 && (p[2] - 0.6).abs() < 1e-5));
        let mut dot = vec![[0.0f32; 3]; w * h];
        dot[11 * w + 15] = [1.0, 0.0, 0.0];
        gaussian_blur(&mut dot, w, h, 1.2);
        let sum: f32 = dot.iter().map(|p| p[0]).sum();
        assert!((sum - 1.0).abs() < 1e-4, "{sum}");
        let peak = dot[11 * w + 15][0];
        assert!(dot.iter().all(|p| p[0] <= peak) && dot[11 * w + 16][0] > 0.0);
        assert!((dot[11 * w + 16][0] - dot[11 * w + 14][0]).abs() < 1e-6);
    }
}
