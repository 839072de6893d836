//! Splitting the canopy mask into one region per plant.
//!
//! The canopy mask blurred with a Gaussian of sigma about half a pot radius
//! is a density with one peak per plant: a plant's leaves radiate from its
//! stem, so its mass is centred there, while the saddle between two
//! touching canopies is lower than either peak. Local maxima (a dilation
//! test), thinned greedily by a minimum spacing, are the watershed markers;
//! the watershed runs on the inverted density, so boundaries follow the
//! saddles. Regions with too little canopy are dropped.

use std::collections::VecDeque;

use opencv::core::{self, Mat, Point, Scalar, Size, CV_32F, CV_32S};
use opencv::imgproc;
use opencv::prelude::*;

use super::masks::{disc, Masks};
use super::{DetectError, DetectParams};

/// One plant's seed point and region label.
#[derive(Debug, Clone)]
pub struct Seed {
    /// Watershed label (>= 2).
    pub label: i32,
    /// Density peak, working px (x, y).
    pub peak: (f64, f64),
    /// Density value at the peak (fraction of the Gaussian window covered).
    pub density: f64,
}

/// The segmentation of one frame.
pub struct Segmentation {
    /// Watershed labels (CV_32S): 1 background, >= 2 plants.
    pub labels: Mat,
    /// The canopy density (CV_32F, 0..1).
    pub density: Mat,
    /// The plants' seeds.
    pub seeds: Vec<Seed>,
}

/// Canopy density: the canopy mask (flowers weighted extra) blurred with
/// three box passes (about a Gaussian of sigma `sigma_frac` pot radii `r`),
/// mirrored at the frame's edges so that a canopy cut by the edge keeps its
/// peak near the edge.
fn density(m: &Masks, r: f64, sigma_frac: f64, p: &DetectParams) -> Result<Mat, DetectError> {
    let mut f = Mat::default();
    m.canopy.convert_to(&mut f, CV_32F, 1.0 / 255.0, 0.0)?;
    let sigma = (sigma_frac * r).max(1.5);
    // Three box passes of width b approximate a Gaussian of sigma
    // sqrt(3 (b^2 - 1) / 12) = sqrt((b^2 - 1) / 4).
    let b = (((4.0 * sigma * sigma + 1.0).sqrt().round() as i32) | 1).max(3);
    let mut fl = Mat::default();
    m.flower
        .convert_to(&mut fl, CV_32F, p.flower_weight / 255.0, 0.0)?;
    let mut density = Mat::default();
    core::add(&f, &fl, &mut density, &core::no_array(), -1)?;
    for _ in 0..3 {
        let mut next = Mat::default();
        imgproc::blur(
            &density,
            &mut next,
            Size::new(b, b),
            Point::new(-1, -1),
            core::BORDER_REFLECT,
        )?;
        density = next;
    }
    Ok(density)
}

/// Local maxima of the density above the floor that a plant of the
/// smallest canopy area would reach, thinned greedily (strongest first) to
/// a spacing of `spacing` px: `(density, x, y)`, strongest first.
fn peaks(
    density: &Mat,
    r: f64,
    sigma_frac: f64,
    spacing: f64,
    p: &DetectParams,
) -> Result<Vec<(f64, f64, f64)>, DetectError> {
    let (w, h) = (density.cols(), density.rows());
    let sigma = (sigma_frac * r).max(1.5);
    let half = (spacing * 0.5).max(1.0) as i32;
    let mut dil = Mat::default();
    imgproc::dilate(
        density,
        &mut dil,
        &Mat::ones(2 * half + 1, 2 * half + 1, core::CV_8U)?.to_mat()?,
        Point::new(-1, -1),
        1,
        core::BORDER_CONSTANT,
        Scalar::all(0.0),
    )?;
    let dens = density.data_typed::<f32>()?;
    let dmax = dil.data_typed::<f32>()?;
    // The density a disc of the smallest canopy area reaches at its centre.
    let min_area = p.min_canopy_fraction * std::f64::consts::PI * r * r;
    let a_min = min_area / std::f64::consts::PI;
    let floor = (1.0 - (-a_min / (2.0 * sigma * sigma)).exp()) * 0.5;
    let mut cands: Vec<(f64, f64, f64)> = Vec::new();
    for y in 0..h as usize {
        for x in 0..w as usize {
            let i = y * w as usize + x;
            let d = dens[i];
            if f64::from(d) >= floor && d >= dmax[i] && d > 0.0 {
                cands.push((f64::from(d), x as f64, y as f64));
            }
        }
    }
    cands.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mut out: Vec<(f64, f64, f64)> = Vec::new();
    for c in cands {
        if out.iter().all(|q| (q.1 - c.1).hypot(q.2 - c.2) >= spacing) {
            out.push(c);
        }
    }
    Ok(out)
}

/// Split the canopy mask at working resolution; `r` is the expected pot
/// radius (working px): density peaks at sigma 0.55 `r` spaced by
/// `marker_spacing` `r`, then the seeded watershed.
pub fn split(m: &Masks, r: f64, p: &DetectParams) -> Result<Segmentation, DetectError> {
    let density = density(m, r, 0.55, p)?;
    let peaks = peaks(&density, r, 0.55, p.marker_spacing * r, p)?;
    watershed(m, density, r, &peaks)
}

/// The seeded watershed of the canopy from the given seeds
/// `(density, x, y)` (working px): background is everything farther than
/// half a pot radius from the canopy.
fn watershed(
    m: &Masks,
    density: Mat,
    r: f64,
    peaks: &[(f64, f64, f64)],
) -> Result<Segmentation, DetectError> {
    let (w, h) = (m.canopy.cols(), m.canopy.rows());
    let mut markers = Mat::new_size_with_default(Size::new(w, h), CV_32S, Scalar::all(0.0))?;
    let mut far = Mat::default();
    imgproc::dilate(
        &m.canopy,
        &mut far,
        &disc((0.5 * r).max(2.0) as i32)?,
        Point::new(-1, -1),
        1,
        core::BORDER_CONSTANT,
        Scalar::all(0.0),
    )?;
    {
        let far = far.data_bytes()?.to_vec();
        let mk = markers.data_typed_mut::<i32>()?;
        for (i, v) in far.iter().enumerate() {
            if *v == 0 {
                mk[i] = 1;
            }
        }
    }
    let mut seeds = Vec::with_capacity(peaks.len());
    for (k, &(d, x, y)) in peaks.iter().enumerate() {
        let label = k as i32 + 2;
        imgproc::circle(
            &mut markers,
            Point::new(x as i32, y as i32),
            (0.15 * r).max(1.0) as i32,
            Scalar::all(f64::from(label)),
            -1,
            imgproc::LINE_8,
            0,
        )?;
        seeds.push(Seed {
            label,
            peak: (x, y),
            density: d,
        });
    }
    if !seeds.is_empty() {
        flood(&mut markers, &density, w as usize, h as usize)?;
    }
    Ok(Segmentation {
        labels: markers,
        density,
        seeds,
    })
}

/// Seeded watershed on the inverted density: labels grow from the markers
/// through unlabelled pixels (0) in order of decreasing density, so two
/// fronts meet at the saddle between their peaks. Background (1) stays.
fn flood(markers: &mut Mat, density: &Mat, w: usize, h: usize) -> Result<(), DetectError> {
    let dens = density.data_typed::<f32>()?;
    let lab = markers.data_typed_mut::<i32>()?;
    let mut queue = LevelQueue::new(FLOOD_LEVELS);
    let key = |i: usize| (dens[i].clamp(0.0, 1.0) * (FLOOD_LEVELS - 1) as f32) as usize;
    for (i, l) in lab.iter().enumerate().take(w * h) {
        if *l >= 2 {
            queue.push(key(i), i);
        }
    }
    while let Some(i) = queue.pop() {
        let l = lab[i];
        let (x, y) = (i % w, i / w);
        let mut visit = |j: usize| {
            if lab[j] == 0 {
                lab[j] = l;
                queue.push(key(j), j);
            }
        };
        if x > 0 {
            visit(i - 1);
        }
        if x + 1 < w {
            visit(i + 1);
        }
        if y > 0 {
            visit(i - w);
        }
        if y + 1 < h {
            visit(i + w);
        }
    }
    Ok(())
}

/// Density levels of the flood's priority queue.
const FLOOD_LEVELS: usize = 4096;

/// A priority queue over a fixed number of levels (a hierarchical queue,
/// as in Meyer's watershed): the highest level first, first in first out
/// within a level; O(1) per push and amortised O(1) per pop where a binary
/// heap pays O(log n).
struct LevelQueue {
    levels: Vec<VecDeque<usize>>,
    top: usize,
    len: usize,
}

impl LevelQueue {
    fn new(n: usize) -> Self {
        Self {
            levels: (0..n.max(1)).map(|_| VecDeque::new()).collect(),
            top: 0,
            len: 0,
        }
    }

    fn push(&mut self, level: usize, item: usize) {
        let level = level.min(self.levels.len() - 1);
        self.levels[level].push_back(item);
        self.top = self.top.max(level);
        self.len += 1;
    }

    fn pop(&mut self) -> Option<usize> {
        if self.len == 0 {
            return None;
        }
        loop {
            if let Some(i) = self.levels[self.top].pop_front() {
                self.len -= 1;
                return Some(i);
            }
            self.top = self.top.checked_sub(1)?;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::LevelQueue;

    #[test]
    fn the_level_queue_pops_highest_first_and_fifo_within_a_level() {
        let mut q = LevelQueue::new(8);
        for (lvl, item) in [(2, 20), (5, 50), (2, 21), (7, 70), (5, 51), (0, 0)] {
            q.push(lvl, item);
        }
        q.push(99, 990); // clamped to the top level
        let order: Vec<usize> = std::iter::from_fn(|| q.pop()).collect();
        assert_eq!(order, vec![70, 990, 50, 51, 20, 21, 0]);
        assert_eq!(q.pop(), None);
    }
}
