//! Pot and canopy detection in one top-down frame.
//!
//! The pipeline (each step one submodule):
//!
//! 1. [`masks`]: at a reduced working resolution, a leaf mask from the
//!    excess-green chromaticity `(2G - R - B) / (R + G + B)` with an Otsu
//!    threshold clamped to a sane band (robust to colour casts and
//!    brightness), a flower mask from hue/saturation (pink, magenta, red)
//!    and low-saturation highlights (white) next to leaves, and the canopy
//!    mask (leaves and flowers, closed).
//! 2. [`segment`]: the canopy density (the canopy mask blurred at a scale
//!    set by the expected pot radius) has one peak per plant even where
//!    canopies touch; the peaks, thinned by a minimum spacing, are the
//!    markers of a watershed that splits touching canopies along the
//!    density saddles.
//! 3. [`pot`]: the pot centre (the stem point) refined at full resolution
//!    from the rim edges visible between the leaves (a robust circle fit),
//!    and empty pots (rims with soil and no leaves inside).
//! 4. [`measure`]: per plant the canopy area, centre, outline, radius from
//!    the stem point (the mean over 72 sectors of the farthest canopy
//!    point, as the ground truth defines it), the flower count, the free
//!    directions at the rim and a confidence.
//!
//! Angles in image space: 0 deg is +u (right), 90 deg is +v (down).
//! Pixel coordinates put the origin at the top-left corner of the top-left
//! pixel (pixel centres at +0.5), as the camera model and ground truth do.

pub mod baseline;
pub mod extent;
pub mod grid_prior;
pub mod hidden;
pub mod lab;
pub mod lattice;
pub mod masks;
pub mod measure;
pub mod mesh;
pub mod overlay;
pub mod parallax;
pub mod pot;
pub mod segment;
pub mod synthetic;
pub mod white_balance;

use opencv::core::{Mat, Size};
use opencv::prelude::*;
use opencv::{imgcodecs, imgproc};
use serde::{Deserialize, Serialize};

use crate::laser::{self, LaserSpot};

/// Why a frame could not be processed.
#[derive(Debug, thiserror::Error)]
pub enum DetectError {
    /// The image file could not be read or decoded.
    #[error("cannot read image {path}: {reason}")]
    Read {
        /// The file.
        path: String,
        /// Why.
        reason: String,
    },
    /// The frame is not an 8-bit colour image of a usable size.
    #[error("unusable frame: {0}")]
    Frame(String),
    /// A parameter is out of range.
    #[error("detection parameter {field}: {reason}")]
    Param {
        /// The parameter.
        field: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// An OpenCV call failed.
    #[error("opencv: {0}")]
    OpenCv(#[from] opencv::Error),
}

/// [`DetectParams::free_rim_support`]'s default. On the committed
/// fixtures, five standard and five held-out sets (2026-12-22, with the
/// stem margins of `measure::stem_margin`, by the surest rule of
/// `measure::free_directions` alone; `serra vision eval`), plants given a
/// blocked free direction 3.6 / 2.9 / 3.1 % at 0.35, 2.9 / 2.5 /
/// 2.1 % at 0.5 and 1.4 / 1.5 / 1.8 % at 0.65; plants with a free gap
/// given one and none blocked 44.3 / 50.5 / 69.3 %, 45.3 / 49.8 / 68.5 %
/// and 41.5 / 49.1 / 67.8 %.
fn default_free_rim_support() -> f64 {
    0.5
}

/// Tunable parameters of the detector. Lengths in full-resolution pixels.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct DetectParams {
    /// Expected pot rim radius (px); `None` estimates it from the frame.
    pub pot_radius_px: Option<f64>,
    /// Without a pot radius, read the frame at a ladder of radii and keep
    /// the radius with the best rim evidence (true by default); else
    /// estimate it once from the canopy blobs.
    pub probe_radius: bool,
    /// Smallest excess green of a leaf pixel (chromaticity units); CIELAB
    /// a* decides above it (see [`masks`]).
    pub exg_floor: f64,
    /// Smallest plant canopy area as a fraction of the expected pot area.
    /// 0.035 by default: at 0.05 a seedling of the real brassica tray was
    /// lost once the given pot diameter passed 59.8 mm (of the 60 mm cells),
    /// and 0.035 found one more rosette on the arabidopsis trays; on the
    /// fixtures, five standard and five held-out seeds recall rose by
    /// 0.003, 0.001 and 0.004, precision changed by 0, -0.002 and -0.001.
    pub min_canopy_fraction: f64,
    /// Minimum marker spacing as a multiple of the expected pot radius.
    pub marker_spacing: f64,
    /// Extra weight of flower pixels in the canopy density (flowers rise
    /// from the stem).
    pub flower_weight: f64,
    /// Weight of canopy lightness in the density (see [`segment`]): the
    /// crown is higher and less shaded than where canopies meet.
    #[serde(default)]
    pub crown_weight: f64,
    /// Leaf occupancy below which a rim sector is free for a nozzle.
    pub free_occupancy: f64,
    /// Share of a rim sector's arc whose edge must show for the sector to
    /// be free (see `measure::free_directions`): where no rim shows, the
    /// stem is seldom where it was put, and the leaves are over the rim.
    #[serde(default = "default_free_rim_support")]
    pub free_rim_support: f64,
    /// Smallest free gap reported (deg).
    pub min_free_gap_deg: f64,
    /// Look for the laser spot in every frame.
    pub laser: bool,
    /// The image of the laser beam over the heights it can hit (two end
    /// points, px), from the camera model; the spot is searched near it.
    #[serde(default)]
    pub laser_beam_px: Option<([f64; 2], [f64; 2])>,
    /// Half-width of the band around the beam's image (px).
    pub laser_band_px: f64,
    /// The principal point (u, v) px, origin at the top-left corner of the
    /// frame; `None` takes the frame centre.
    #[serde(default)]
    pub principal_point_px: Option<[f64; 2]>,
    /// The camera whose lens imaged the frame, when known (see
    /// `pot::RimEdges::lens`): the rims are fitted as the circles they are
    /// before the lens's distortion.
    #[serde(default)]
    pub lens: Option<crate::camera_model::CameraModel>,
    /// Prior canopy parallax `k` (see [`parallax`]): the canopy's image
    /// centre lies `(1 + k)` times as far from the principal point as the
    /// stem. About `h / (Z - h)` for leaves at mean height `h` over a rim
    /// at depth `Z` (65 mm over 660 mm: 0.11); 0 (none assumed) by default,
    /// set from the camera model when it is known.
    pub canopy_parallax: f64,
    /// Estimate `k` per frame from the plants whose rim is fitted (at least
    /// three), falling back to `canopy_parallax`.
    pub estimate_parallax: bool,
    /// The image bases (px, at the rim plane) of the pot grids of the
    /// pallets the cell handles (see [`crate::pallet`]), from the camera
    /// model; empty when unknown. Where too few rims show for a grid of
    /// their own, the frame's grid is fitted from these by its origin.
    #[serde(default)]
    pub pot_grid_bases_px: Vec<[[f64; 2]; 2]>,
    /// Gains (red, green, blue) that undo the colour of the cell's light,
    /// measured from a grey reference (see [`white_balance`]); applied to
    /// the working-resolution frame before the colour tests. `None` (the
    /// default) leaves the colours as the camera gives them.
    #[serde(default)]
    pub white_balance_rgb: Option<[f64; 3]>,
}

impl Default for DetectParams {
    fn default() -> Self {
        Self {
            pot_radius_px: None,
            probe_radius: true,
            exg_floor: 0.05,
            min_canopy_fraction: 0.035,
            marker_spacing: 1.0,
            flower_weight: 0.5,
            crown_weight: 3.0,
            free_occupancy: 0.25,
            free_rim_support: default_free_rim_support(),
            min_free_gap_deg: 15.0,
            laser: true,
            laser_beam_px: None,
            laser_band_px: 8.0,
            principal_point_px: None,
            lens: None,
            canopy_parallax: 0.0,
            estimate_parallax: true,
            pot_grid_bases_px: Vec::new(),
            white_balance_rgb: None,
        }
    }
}

/// Pot rim diameter (mm) the detector expects unless told: a 13 cm
/// cyclamen pot.
pub const DEFAULT_POT_DIAMETER_MM: f64 = 130.0;

impl DetectParams {
    /// These parameters set up for a frame seen through `view`, the pots'
    /// rims in the plane `x = rim_x` (base frame, mm), as `serra detect
    /// --camera` and `serra vision eval` set them: the pot radius of rims
    /// `pot_diameter_mm` across at that plane (unless one is given), the
    /// image of the laser beam between the planes `x = beam_x.0` and
    /// `x = beam_x.1`, the parallax prior and its centre, and the image
    /// bases of the pallets' `patterns`.
    pub fn for_view(
        mut self,
        view: &crate::camera_model::CameraView,
        rim_x: f64,
        pot_diameter_mm: f64,
        beam_x: (f64, f64),
        patterns: &[crate::pallet::PotGrid],
    ) -> Self {
        if self.pot_radius_px.is_none() {
            self.pot_radius_px = view.px_for_mm(0.5 * pot_diameter_mm, rim_x);
        }
        self.laser_beam_px = view.beam_segment(beam_x.0, beam_x.1);
        self.lens = Some(view.model);
        parallax::apply_view(&mut self, view, rim_x, patterns);
        self
    }

    /// Check the values.
    pub fn validate(&self) -> Result<(), DetectError> {
        for (field, v) in [
            ("free_occupancy", self.free_occupancy),
            ("free_rim_support", self.free_rim_support),
        ] {
            if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
                return Err(DetectError::Param {
                    field,
                    reason: format!("{v} is not a share in [0, 1]"),
                });
            }
        }
        if let Some(g) = self.white_balance_rgb {
            white_balance::WhiteBalance::new(g)?;
        }
        if let Some(r) = self.pot_radius_px {
            if !r.is_finite() || !(2.0..=5000.0).contains(&r) {
                return Err(DetectError::Param {
                    field: "pot_radius_px",
                    reason: format!("{r} is not a pot radius in pixels (2..5000)"),
                });
            }
        }
        if !(self.exg_floor.is_finite() && self.exg_floor > -0.5 && self.exg_floor < 1.0) {
            return Err(DetectError::Param {
                field: "exg_floor",
                reason: format!("{} is outside (-0.5, 1)", self.exg_floor),
            });
        }
        if !(self.marker_spacing > 0.3 && self.marker_spacing < 5.0) {
            return Err(DetectError::Param {
                field: "marker_spacing",
                reason: format!("{} is outside (0.3, 5)", self.marker_spacing),
            });
        }
        if !(self.canopy_parallax.is_finite() && (0.0..1.0).contains(&self.canopy_parallax)) {
            return Err(DetectError::Param {
                field: "canopy_parallax",
                reason: format!("{} is outside [0, 1)", self.canopy_parallax),
            });
        }
        if let Some(b) = self
            .pot_grid_bases_px
            .iter()
            .find(|b| !b.iter().flatten().all(|v| v.is_finite()))
        {
            return Err(DetectError::Param {
                field: "pot_grid_bases_px",
                reason: format!("{b:?} is not a finite basis"),
            });
        }
        if let Some(q) = self.principal_point_px {
            if !(q[0].is_finite() && q[1].is_finite()) {
                return Err(DetectError::Param {
                    field: "principal_point_px",
                    reason: format!("{q:?} is not a finite point"),
                });
            }
        }
        Ok(())
    }
}

/// One detected plant, in full-resolution pixel coordinates.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlantDetection {
    /// Pot centre, the stem point (u, v) px.
    pub center_px: [f64; 2],
    /// Pot rim radius (px) when the rim was measured, else `None`.
    pub pot_radius_px: Option<f64>,
    /// Centre of the canopy's area (u, v) px.
    pub canopy_center_px: [f64; 2],
    /// Canopy radius from the stem point (px).
    pub canopy_radius_px: f64,
    /// Canopy area (px^2).
    pub canopy_area_px: f64,
    /// Canopy outline, a closed polygon (u, v) px.
    pub outline: Vec<[f64; 2]>,
    /// Flowers counted.
    pub flowers: u32,
    /// Image-space azimuths (deg, 0 = +u, 90 = +v) of free gaps at the rim.
    pub free_directions_deg: Vec<f64>,
    /// Whether the rim's edge shows at the free directions (surer), else
    /// only the leaves' absence says they are free.
    #[serde(default)]
    pub free_directions_rim_seen: bool,
    /// Confidence in [0, 1].
    pub confidence: f64,
    /// The canopy touches the image border (radius and area may be short).
    pub clipped: bool,
}

/// A pot without a plant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EmptyPot {
    /// Pot centre (u, v) px.
    pub center_px: [f64; 2],
    /// Rim radius (px).
    pub radius_px: f64,
    /// Confidence in [0, 1].
    pub confidence: f64,
}

/// Everything found in one frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameDetections {
    /// Frame width (px).
    pub width: u32,
    /// Frame height (px).
    pub height: u32,
    /// The pot radius the detector worked with (px), given or estimated.
    pub pot_radius_px_used: f64,
    /// Plants, sorted by row then column (v, then u).
    pub plants: Vec<PlantDetection>,
    /// Empty pots.
    pub empty_pots: Vec<EmptyPot>,
    /// The laser spot, when one was found.
    pub laser_spot: Option<LaserSpot>,
    /// The pot grid fitted to the rim-fitted stems, when one was (see
    /// [`lattice`]).
    #[serde(default)]
    pub pot_grid: Option<lattice::Lattice>,
    /// The mesh bench under the pots, when the frame shows one (see
    /// [`mesh`]): its pixels were taken out of the canopy.
    #[serde(default)]
    pub mesh: Option<mesh::MeshSummary>,
}

/// Read an image file as 8-bit BGR.
pub fn read_image(path: &std::path::Path) -> Result<Mat, DetectError> {
    let shown = path.display().to_string();
    if !path.is_file() {
        return Err(DetectError::Read {
            path: shown,
            reason: "no such file".into(),
        });
    }
    let m = imgcodecs::imread(&shown, imgcodecs::IMREAD_COLOR).map_err(|e| DetectError::Read {
        path: shown.clone(),
        reason: e.to_string(),
    })?;
    if m.empty() {
        return Err(DetectError::Read {
            path: shown,
            reason: "not a decodable image (PNG/JPEG expected)".into(),
        });
    }
    Ok(m)
}

/// Set the number of OpenCV worker threads (1 for a single-thread pipeline).
pub fn set_opencv_threads(n: i32) -> Result<(), DetectError> {
    opencv::core::set_num_threads(n)?;
    Ok(())
}

/// Width and height of a frame (px).
pub fn frame_size(m: &Mat) -> (u32, u32) {
    (m.cols().max(0) as u32, m.rows().max(0) as u32)
}

/// Wall time (ms) of each stage of the last frame a [`Detector`] processed.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StageTimes {
    /// Reduction to working resolution (with the frame's grey image for
    /// the rim edges, when the reduction by hand does both).
    pub resize_ms: f64,
    /// Leaf, flower and canopy masks (and the pot radius estimate).
    pub masks_ms: f64,
    /// Canopy density, seeds and watershed.
    pub split_ms: f64,
    /// The rim edge image.
    pub rim_edges_ms: f64,
    /// Per-plant measures and rim fits.
    pub measure_ms: f64,
    /// Empty pots.
    pub empty_pots_ms: f64,
    /// The laser spot.
    pub laser_ms: f64,
}

impl StageTimes {
    /// The stages' names and times, in pipeline order.
    pub fn named(&self) -> [(&'static str, f64); 7] {
        [
            ("resize", self.resize_ms),
            ("masks", self.masks_ms),
            ("split", self.split_ms),
            ("rim_edges", self.rim_edges_ms),
            ("measure", self.measure_ms),
            ("empty_pots", self.empty_pots_ms),
            ("laser", self.laser_ms),
        ]
    }
}

/// The detector: parameters and reusable buffers. One per thread.
pub struct Detector {
    params: DetectParams,
    small: Mat,
    /// The frame's grey image, when [`area_downscale`] made it.
    grey: Mat,
    edges: pot::RimEdges,
    stages: StageTimes,
}

impl Detector {
    /// A detector with these parameters.
    pub fn new(params: DetectParams) -> Result<Self, DetectError> {
        params.validate()?;
        Ok(Self {
            params,
            small: Mat::default(),
            grey: Mat::default(),
            edges: pot::RimEdges::default(),
            stages: StageTimes::default(),
        })
    }

    /// The frame at half resolution.
    fn half(&self, bgr: &Mat) -> Result<Mat, DetectError> {
        let mut out = Mat::default();
        imgproc::resize(
            bgr,
            &mut out,
            Size::new(bgr.cols() / 2, bgr.rows() / 2),
            0.0,
            0.0,
            imgproc::INTER_AREA,
        )?;
        Ok(out)
    }

    /// The parameters.
    pub fn params(&self) -> &DetectParams {
        &self.params
    }

    /// New parameters for the frames to come (another image's pose, say),
    /// keeping the buffers sized by the frames before: over a folder whose
    /// images each have their own pose, a new detector per image allocated
    /// and faulted in its frame buffers afresh every time. On invalid
    /// parameters nothing changes.
    pub fn set_params(&mut self, params: DetectParams) -> Result<(), DetectError> {
        params.validate()?;
        self.params = params;
        Ok(())
    }

    /// The detector in `slot` with `params` set (see
    /// [`Detector::set_params`]), or a new one there when it is empty: one
    /// detector kept over a run of images.
    pub fn reuse(
        slot: &mut Option<Detector>,
        params: DetectParams,
    ) -> Result<&mut Detector, DetectError> {
        match slot {
            Some(d) => {
                d.set_params(params)?;
                Ok(d)
            }
            None => Ok(slot.insert(Detector::new(params)?)),
        }
    }

    /// The stage times of the last frame.
    pub fn stage_times(&self) -> StageTimes {
        self.stages
    }

    /// Detect plants, empty pots and the laser spot in one BGR frame.
    pub fn detect(&mut self, bgr: &Mat) -> Result<FrameDetections, DetectError> {
        self.detect_with_reference(bgr, None)
    }

    /// As [`Detector::detect`], with a laser-off frame of the same view for
    /// the laser-spot difference method.
    ///
    /// Without a pot radius (no scale known), the frame is read at a ladder
    /// of pot radii, and once more at the radius of the rims of the reading
    /// with the best rim evidence (see [`rim_evidence`]), unless the
    /// canopy-blob estimate's reading has evidence as good. Without a scale,
    /// over the fixtures and three standard and three held-out sets (recall
    /// / precision): dense 0.59 / 0.16, grid 0.88 / 0.79, mixed 0.90 / 0.61,
    /// sparse 0.98 / 0.89, staggered 0.98 / 0.93, where the blob estimate
    /// alone gave 0.09 / 0.08, 0.53 / 0.23, 0.76 / 0.79, 0.99 / 0.50 and 0.95
    /// / 0.96 (with the camera's scale: 0.74 / 0.89, 0.96 / 0.97, 0.92 /
    /// 0.90, 0.99 / 0.92, 0.96 / 0.97). The real trays keep 18 and 17
    /// plants. It costs 12-13 readings of the frame.
    pub fn detect_with_reference(
        &mut self,
        bgr: &Mat,
        laser_off: Option<&Mat>,
    ) -> Result<FrameDetections, DetectError> {
        if self.params.pot_radius_px.is_some() || !self.params.probe_radius {
            return self.detect_frame(bgr, laser_off);
        }
        // The ladder's readings need no laser spot: it does not depend on
        // the pot radius, and the reading kept searches it.
        let laser = std::mem::replace(&mut self.params.laser, false);
        let read = self.probe_ladder(bgr, laser_off);
        self.params.laser = laser;
        let read = read?;
        // The largest radius whose evidence is within PROBE_MARGIN of the
        // best: too small a radius splits plants, too large merges them, and
        // the detector recovers from the second (the rims are refitted at
        // the frame's own radius) better than from the first.
        let top = read.iter().map(|x| x.0).fold(f64::NEG_INFINITY, f64::max);
        let best = read
            .iter()
            .rev()
            .find(|x| x.0 >= top - PROBE_MARGIN)
            .copied();
        // The canopy-blob estimate stands where its reading's rim evidence
        // is as good.
        let blob = self.detect_frame(bgr, laser_off)?;
        let blob_score = rim_evidence(&blob, blob.pot_radius_px_used).map(|x| x.0);
        match best {
            // Read once more at the pot radius of the rims fitted.
            Some((_, fitted)) if blob_score.is_none_or(|b| b < top - PROBE_BLOB_MARGIN) => {
                self.detect_at(bgr, laser_off, fitted)
            }
            _ => Ok(blob),
        }
    }

    /// The rim evidence and fitted radius of each reading of the frame at
    /// the probe's ladder of pot radii that has rim evidence.
    fn probe_ladder(
        &mut self,
        bgr: &Mat,
        laser_off: Option<&Mat>,
    ) -> Result<Vec<(f64, f64)>, DetectError> {
        let side = f64::from(bgr.cols().min(bgr.rows()));
        let mut read = Vec::new();
        let mut r = side * PROBE_MIN;
        while r <= side * PROBE_MAX && side >= 16.0 {
            let d = self.detect_at(bgr, laser_off, r)?;
            if let Some((score, fitted)) = rim_evidence(&d, r) {
                tracing::debug!(r, score, fitted, "pot radius probe");
                read.push((score, fitted));
            }
            r *= PROBE_STEP;
        }
        Ok(read)
    }

    /// The frame read at pot radius `r` px.
    fn detect_at(
        &mut self,
        bgr: &Mat,
        laser_off: Option<&Mat>,
        r: f64,
    ) -> Result<FrameDetections, DetectError> {
        let given = self.params.pot_radius_px.replace(r);
        let d = self.detect_frame(bgr, laser_off);
        self.params.pot_radius_px = given;
        d
    }

    /// The frame read with the detector's parameters as they are.
    fn detect_frame(
        &mut self,
        bgr: &Mat,
        laser_off: Option<&Mat>,
    ) -> Result<FrameDetections, DetectError> {
        if bgr.typ() != opencv::core::CV_8UC3 {
            return Err(DetectError::Frame(format!(
                "expected 8-bit 3-channel BGR, got type {}",
                bgr.typ()
            )));
        }
        let (w, h) = (bgr.cols(), bgr.rows());
        if w < 16 || h < 16 {
            return Err(DetectError::Frame(format!("{w}x{h} is too small")));
        }
        // Working scale: the pot radius at working resolution near 14 px.
        let r_guess = self
            .params
            .pot_radius_px
            .unwrap_or_else(|| f64::from(w.min(h)) / 10.0);
        let t0 = std::time::Instant::now();
        let scale = working_scale(r_guess, w, h);
        let have_grey = scale > 2 && area_downscale(bgr, scale, &mut self.small, &mut self.grey)?;
        if have_grey {
            // Done by hand, with the grey image (see `area_downscale`).
        } else if scale > 1 {
            imgproc::resize(
                bgr,
                &mut self.small,
                Size::new(w / scale, h / scale),
                0.0,
                0.0,
                imgproc::INTER_AREA,
            )?;
        } else {
            bgr.copy_to(&mut self.small)?;
        }
        if let Some(g) = self.params.white_balance_rgb {
            white_balance::WhiteBalance::new(g)?.apply(self.small.data_bytes_mut()?);
        }
        let sx = f64::from(w) / f64::from(self.small.cols());
        let sy = f64::from(h) / f64::from(self.small.rows());
        let s = 0.5 * (sx + sy);
        let t_resize = t0.elapsed();
        let mut masks = masks::compute(&self.small, &self.params)?;
        let t_masks = t0.elapsed();
        let r_work = match self.params.pot_radius_px {
            Some(r) => r / s,
            None => masks::estimate_pot_radius(&masks)?.unwrap_or(r_guess / s),
        };
        // A mesh bench is no canopy (see `mesh`).
        let mesh = match mesh::find(&self.small, r_work)? {
            Some(found) => {
                mesh::clear_canopy(&mut masks, &found)?;
                let summary = found.summary(&masks.canopy, s)?;
                tracing::debug!(?summary, "mesh bench");
                Some(summary)
            }
            None => None,
        };
        masks.set_pot_radius(r_work)?;
        let seg = segment::split(&masks, r_work, &self.params)?;
        let t_split = t0.elapsed();
        if have_grey {
            self.edges.update_from_grey(&self.grey, r_work * s)?;
        } else {
            self.edges.update(bgr, r_work * s)?;
        }
        self.edges.lens = self.params.lens;
        self.edges.mark_off_canopy(&masks, (sx, sy))?;
        let edges = &self.edges;
        let t_edges = t0.elapsed();
        let circles = pot::rim_candidates(&self.small, r_work)?;
        let (mut plants, pot_grid, pattern_grid) = measure::measure_all(
            edges,
            &masks,
            &seg,
            (&circles, &self.small),
            r_work,
            (sx, sy),
            &self.params,
        )?;
        let t_measure = t0.elapsed();
        // A rim fitted around bare soil is an empty pot, whatever canopy
        // region proposed it (a neighbour's leaves beside it; see
        // `pot::BARE_CANOPY_MAX`); so is a stem placed without a rim on the
        // bare middle of a pot wholly in view (see `BARE_STEM_CONFIDENCE`).
        let mut bare: Vec<EmptyPot> = Vec::new();
        {
            let canopy = masks.canopy.data_bytes()?;
            let small = self.small.data_bytes()?;
            let size = (masks.canopy.cols() as usize, masks.canopy.rows() as usize);
            let frame = [f64::from(w), f64::from(h)];
            plants.retain(|p| {
                let (radius, confidence) = match p.pot_radius_px {
                    Some(rr) => (rr, p.confidence),
                    None if measure::beyond_frame(p.center_px, frame) <= -0.5 * r_work * s => {
                        (r_work * s, BARE_STEM_CONFIDENCE * p.confidence)
                    }
                    None => return true,
                };
                let c = measure::full_to_work((sx, sy), p.center_px);
                if !pot::is_bare_pot(canopy, small, size, c, radius / s) {
                    return true;
                }
                bare.push(EmptyPot {
                    center_px: p.center_px,
                    radius_px: radius,
                    confidence,
                });
                false
            });
        }
        // Taken for the empty-pot searches: the plants and the bare pots.
        let centres: Vec<[f64; 2]> = plants
            .iter()
            .map(|p| p.center_px)
            .chain(bare.iter().map(|e| e.center_px))
            .collect();
        let mut empty_pots = pot::empty_pots(
            edges,
            &self.small,
            &masks,
            (&circles, pot::EMPTY_POT_OCTANTS),
            &centres,
            r_work,
            (sx, sy),
        )?;
        // Where the grid is a pallet's pattern, its nodes are pots too:
        // those the circles missed, with a rim over 7 octants (over 5, as
        // a circle needs, found 21 more empty pots over the fixtures and
        // sixteen sets for 12 more false ones; over 7, 18 more for 1).
        if let Some(g) = pot_grid.as_ref().filter(|_| pattern_grid) {
            let nodes: Vec<(f64, f64, f64)> = g
                .nodes_in(f64::from(w), f64::from(h))
                .into_iter()
                .map(|q| {
                    let (x, y) = measure::full_to_work((sx, sy), q);
                    (x, y, r_work)
                })
                .collect();
            let mut taken = centres.clone();
            taken.extend(empty_pots.iter().map(|e| e.center_px));
            let at_nodes = pot::empty_pots(
                edges,
                &self.small,
                &masks,
                (&nodes, NODE_EMPTY_POT_OCTANTS),
                &taken,
                r_work,
                (sx, sy),
            )?;
            empty_pots.extend(at_nodes);
        }
        empty_pots.extend(bare);
        plants.sort_by(|a, b| {
            let row = |p: &PlantDetection| (p.center_px[1] / (2.0 * r_work * s)).round();
            row(a)
                .total_cmp(&row(b))
                .then(a.center_px[0].total_cmp(&b.center_px[0]))
        });
        let t_empty = t0.elapsed();
        let laser_spot = if self.params.laser {
            match laser_off {
                Some(off) => laser::find_spot_difference(bgr, off)?,
                // The core's centroid in the band (the search), and its
                // refined centre too (as before the search was narrowed).
                None => match laser::find_spot_near(
                    bgr,
                    self.params.laser_beam_px,
                    self.params.laser_band_px,
                )?
                .filter(|s| {
                    self.params.laser_beam_px.is_none_or(|(a, b)| {
                        laser::dist_to_segment(s.center_px, a, b) <= self.params.laser_band_px
                    })
                }) {
                    Some(s) => Some(s),
                    None => {
                        let beam = self.params.laser_beam_px;
                        match beam {
                            Some(_) => {
                                laser::find_spot_tophat(bgr, beam, self.params.laser_band_px)?
                                    .filter(|s| s.score >= 2.0)
                            }
                            // No beam known: search the half-resolution
                            // frame, then refine at full resolution.
                            None => laser::find_spot_tophat_sized(&self.half(bgr)?, None, 4.0, 4)?
                                .filter(|s| s.score >= 3.0)
                                .map(|s| {
                                    let c =
                                        [2.0 * s.center_px[0] + 0.5, 2.0 * s.center_px[1] + 0.5];
                                    laser::find_spot_tophat(bgr, Some((c, c)), 6.0)
                                })
                                .transpose()?
                                .flatten(),
                        }
                    }
                },
            }
        } else {
            None
        };
        let ms = |d: std::time::Duration| d.as_secs_f64() * 1e3;
        self.stages = StageTimes {
            resize_ms: ms(t_resize),
            masks_ms: ms(t_masks - t_resize),
            split_ms: ms(t_split - t_masks),
            rim_edges_ms: ms(t_edges - t_split),
            measure_ms: ms(t_measure - t_edges),
            empty_pots_ms: ms(t_empty - t_measure),
            laser_ms: ms(t0.elapsed() - t_empty),
        };
        tracing::debug!(stages = ?self.stages, "detect stages");
        // Report in the ground-truth convention: the origin at the top-left
        // corner of the top-left pixel (pixel centres at +0.5).
        let shift = |p: &mut [f64; 2]| {
            p[0] += 0.5;
            p[1] += 0.5;
        };
        for p in &mut plants {
            shift(&mut p.center_px);
            shift(&mut p.canopy_center_px);
            p.outline.iter_mut().for_each(shift);
        }
        for e in &mut empty_pots {
            shift(&mut e.center_px);
        }
        let mut pot_grid = pot_grid;
        if let Some(g) = &mut pot_grid {
            shift(&mut g.origin);
        }
        let mut laser_spot = laser_spot;
        if let Some(s) = &mut laser_spot {
            shift(&mut s.center_px);
        }
        Ok(FrameDetections {
            width: w as u32,
            height: h as u32,
            pot_radius_px_used: r_work * s,
            plants,
            empty_pots,
            laser_spot,
            pot_grid,
            mesh,
        })
    }
}

/// The rim octants an empty pot at a node of a pallet pattern's grid needs
/// (see `detect_frame`).
const NODE_EMPTY_POT_OCTANTS: u32 = 7;

/// A plant's stem placed without a rim (from its canopy or at a grid node)
/// where the disc of half a pot radius about it, wholly in the frame, is
/// bare soil (see `pot::BARE_CANOPY_MAX`) stands on an empty pot: its
/// canopy is a neighbour's leaves beside the pot. It is reported as an
/// empty pot of the expected radius at this share of the plant's
/// confidence. Against keeping such plants, on the fixtures and seventeen
/// other sets (2026-12-22): false plants 2 -> 1 on the fixtures, 32 -> 31
/// on five standard seeds, 18 -> 17 on the unseen standard ones; empty
/// pots found 31 -> 32 and 137 -> 138 on the first two, and one false
/// empty pot more on the third; every plant found kept. With the stem's
/// disc partly out of the frame judged too, a plant on the fixtures'
/// bottom edge was lost.
const BARE_STEM_CONFIDENCE: f64 = 0.5;

/// `imgproc::resize` with `INTER_AREA` by the integer factor `f` (3..=16) of
/// an 8-bit BGR frame whose sides `f` divides: each output pixel the mean
/// of its `f` x `f` block, as OpenCV computes it (the sum times `1 / f^2`
/// in single precision, rounded half to even). OpenCV vectorises only the
/// factor 2; its loop for other factors took 1.3 ms on a 1280 x 960 frame,
/// this one a fraction of that. `false` (nothing done) for other frames.
///
/// With it, strip by strip while the strip is in cache, the frame's grey
/// image into `grey` (OpenCV's `COLOR_BGR2GRAY`, for the rim edges): the
/// frame is read from memory once, not twice.
fn area_downscale(src: &Mat, f: i32, dst: &mut Mat, grey: &mut Mat) -> Result<bool, DetectError> {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2.
        return unsafe { area_downscale_avx2(src, f, dst, grey) };
    }
    area_downscale_with(src, f, dst, grey)
}

/// [`area_downscale`] in AVX2's wider vectors (integer sums: the same).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn area_downscale_avx2(
    src: &Mat,
    f: i32,
    dst: &mut Mat,
    grey: &mut Mat,
) -> Result<bool, DetectError> {
    area_downscale_with(src, f, dst, grey)
}

#[inline(always)]
fn area_downscale_with(
    src: &Mat,
    f: i32,
    dst: &mut Mat,
    grey: &mut Mat,
) -> Result<bool, DetectError> {
    let (w, h) = (src.cols(), src.rows());
    if !(3..=16).contains(&f)
        || src.typ() != opencv::core::CV_8UC3
        || !src.is_continuous()
        || w % f != 0
        || h % f != 0
    {
        return Ok(false);
    }
    let (ow, oh) = (w / f, h / f);
    if dst.cols() != ow || dst.rows() != oh || dst.typ() != opencv::core::CV_8UC3 {
        *dst = Mat::new_rows_cols_with_default(oh, ow, opencv::core::CV_8UC3, 0.0.into())?;
    }
    if grey.cols() != w || grey.rows() != h || grey.typ() != opencv::core::CV_8UC1 {
        *grey = Mat::new_rows_cols_with_default(h, w, opencv::core::CV_8UC1, 0.0.into())?;
    }
    // Output rows per strip: about 16 frame rows (60 kB at 1280 px).
    let strip = (16 / f).max(1) as usize;
    let (f, ow, w) = (f as usize, ow as usize, w as usize);
    let data = src.data_bytes()?;
    let out = dst.data_bytes_mut()?;
    // Each block sum's mean, as OpenCV rounds it (the sum times `1 / f^2`
    // in single precision, rounded half to even), looked up: the sums are
    // at most `255 f^2`, and the rounding per output value cost more than
    // the sums.
    let scale = 1.0f32 / (f * f) as f32;
    let mean: Vec<u8> = (0..=255 * f * f)
        .map(|s| (s as f32 * scale).round_ties_even() as u8)
        .collect();
    // Column sums over the block's rows first (contiguous, vectorised),
    // then the sums over each block's columns.
    let mut cols = vec![0u16; 3 * w];
    for (dy, orow) in out.chunks_exact_mut(3 * ow).enumerate() {
        if dy % strip == 0 {
            // The grey strip of the frame rows this strip of output reads.
            let rows = (strip * f).min(h as usize - dy * f) as i32;
            let rect = opencv::core::Rect::new(0, (dy * f) as i32, w as i32, rows);
            imgproc::cvt_color(
                &src.roi(rect)?,
                &mut grey.roi_mut(rect)?,
                imgproc::COLOR_BGR2GRAY,
                0,
            )?;
        }
        cols.fill(0);
        for row in data[dy * f * 3 * w..(dy + 1) * f * 3 * w].chunks_exact(3 * w) {
            for (c, p) in cols.iter_mut().zip(row) {
                // At most 16 x 255: no overflow (wrapping, so that the loop
                // vectorises with overflow checks on).
                *c = c.wrapping_add(u16::from(*p));
            }
        }
        for (o, block) in orow.chunks_exact_mut(3).zip(cols.chunks_exact(3 * f)) {
            let mut sum = [0usize; 3];
            for px in block.chunks_exact(3) {
                sum[0] += usize::from(px[0]);
                sum[1] += usize::from(px[1]);
                sum[2] += usize::from(px[2]);
            }
            for (o, s) in o.iter_mut().zip(sum) {
                // `s` is at most `255 f^2`, the table's last index.
                *o = mean[s];
            }
        }
    }
    Ok(true)
}

/// The pot radii the probe reads a frame at, as shares of its shorter
/// side: from `PROBE_MIN`, by factors of `PROBE_STEP`, to `PROBE_MAX`.
const PROBE_MIN: f64 = 1.0 / 40.0;
const PROBE_MAX: f64 = 1.0 / 4.0;
const PROBE_STEP: f64 = 1.25;

/// A reading's rim evidence at pot radius `r`: the share of its plants
/// with a fitted rim (one pot fitted twice is one plant already, see
/// `measure`), less [`PROBE_OFF_WEIGHT`] times how far (log ratio) the
/// rims' median radius is from `r`, and that median; `None` with fewer
/// than three rims.
fn rim_evidence(d: &FrameDetections, r: f64) -> Option<(f64, f64)> {
    let mut radii: Vec<f64> = d.plants.iter().filter_map(|p| p.pot_radius_px).collect();
    if radii.len() < 3 {
        return None;
    }
    let share = radii.len() as f64 / d.plants.len() as f64;
    let med = measure::upper_median(&mut radii);
    Some((
        share - PROBE_OFF_WEIGHT * (med / r).ln().abs().min(1.0),
        med,
    ))
}

/// How far below the best rim evidence a larger radius may be and still
/// be taken.
const PROBE_MARGIN: f64 = 0.1;

/// The weight of the fitted radius's distance from the probed one.
const PROBE_OFF_WEIGHT: f64 = 1.5;

/// How far below the best probed evidence the canopy-blob estimate's may
/// be and still stand.
const PROBE_BLOB_MARGIN: f64 = 0.2;

/// Integer downscale so that the pot radius is about 12-16 px at working
/// resolution, at most 4, and the working frame stays at least 160 px.
fn working_scale(pot_radius_px: f64, w: i32, h: i32) -> i32 {
    let mut s = (pot_radius_px / 14.0).floor().clamp(1.0, 4.0) as i32;
    while s > 1 && w.min(h) / s < 160 {
        s -= 1;
    }
    s
}

#[cfg(test)]
mod tests {
    use super::synthetic::*;
    use super::*;

    fn grid(rows: i32, cols: i32, pitch: i32, canopy_r: i32) -> Vec<Drawn> {
        let mut v = Vec::new();
        for r in 0..rows {
            for c in 0..cols {
                v.push(Drawn {
                    c: (pitch / 2 + 20 + c * pitch, pitch / 2 + 20 + r * pitch),
                    pot_r: 40,
                    canopy_r,
                    leaves: 9 + (r * cols + c) % 5,
                    flowers: (r * cols + c) % 4,
                    phase: f64::from(r * 7 + c),
                });
            }
        }
        v
    }

    #[test]
    fn finds_every_plant_of_a_touching_grid() {
        let plants = grid(3, 4, 130, 72);
        let img = frame(600, 450, &plants, &[]).unwrap();
        let mut d = Detector::new(DetectParams {
            pot_radius_px: Some(40.0),
            ..Default::default()
        })
        .unwrap();
        let out = d.detect(&img).unwrap();
        assert_eq!(out.plants.len(), plants.len(), "{:?}", out.plants);
        for p in &plants {
            let best = out
                .plants
                .iter()
                .map(|q| {
                    // Drawn at pixel index c: its centre is c + 0.5.
                    (q.center_px[0] - f64::from(p.c.0) - 0.5)
                        .hypot(q.center_px[1] - f64::from(p.c.1) - 0.5)
                })
                .fold(f64::INFINITY, f64::min);
            assert!(
                best < 8.0,
                "plant at {:?}: nearest detection {best} px",
                p.c
            );
        }
    }

    #[test]
    fn canopy_radius_is_measured_from_the_stem() {
        let plants = grid(2, 3, 170, 70);
        let img = frame(600, 420, &plants, &[]).unwrap();
        let mut d = Detector::new(DetectParams {
            pot_radius_px: Some(40.0),
            ..Default::default()
        })
        .unwrap();
        let out = d.detect(&img).unwrap();
        assert_eq!(out.plants.len(), 6);
        for q in &out.plants {
            let err = (q.canopy_radius_px - 70.0).abs() / 70.0;
            assert!(err < 0.12, "radius {} vs 70", q.canopy_radius_px);
        }
    }

    #[test]
    fn an_empty_bench_has_no_plants() {
        let img = frame(400, 300, &[], &[]).unwrap();
        let mut d = Detector::new(DetectParams::default()).unwrap();
        let out = d.detect(&img).unwrap();
        assert!(out.plants.is_empty(), "{:?}", out.plants);
    }

    #[test]
    fn empty_pots_are_pots_without_plants() {
        let mut plants = grid(1, 2, 160, 70);
        plants.truncate(2);
        let img = frame(620, 260, &plants, &[(500, 100, 40)]).unwrap();
        let mut d = Detector::new(DetectParams {
            pot_radius_px: Some(40.0),
            ..Default::default()
        })
        .unwrap();
        let out = d.detect(&img).unwrap();
        assert_eq!(out.plants.len(), 2, "{:?}", out.plants);
        assert_eq!(out.empty_pots.len(), 1, "{:?}", out.empty_pots);
        let e = &out.empty_pots[0];
        assert!((e.center_px[0] - 500.0).abs() < 5.0 && (e.center_px[1] - 100.0).abs() < 5.0);
    }

    #[test]
    fn area_downscale_matches_opencv() {
        use opencv::core::{Scalar, CV_8UC3};
        for (w, h, f) in [(1280, 960, 4), (801, 600, 3), (640, 480, 5), (96, 64, 4)] {
            let mut img = Mat::new_rows_cols_with_default(h, w, CV_8UC3, Scalar::all(0.0)).unwrap();
            opencv::core::randu(&mut img, &Scalar::all(0.0), &Scalar::all(256.0)).unwrap();
            let (mut ours, mut grey) = (Mat::default(), Mat::default());
            if !area_downscale(&img, f, &mut ours, &mut grey).unwrap() {
                assert!(w % f != 0, "{w}x{h}/{f} refused");
                continue;
            }
            let mut cv = Mat::default();
            imgproc::resize(
                &img,
                &mut cv,
                Size::new(w / f, h / f),
                0.0,
                0.0,
                imgproc::INTER_AREA,
            )
            .unwrap();
            assert_eq!(
                ours.data_bytes().unwrap(),
                cv.data_bytes().unwrap(),
                "{w}x{h}/{f}"
            );
            let mut cv_grey = Mat::default();
            imgproc::cvt_color(&img, &mut cv_grey, imgproc::COLOR_BGR2GRAY, 0).unwrap();
            assert_eq!(
                grey.data_bytes().unwrap(),
                cv_grey.data_bytes().unwrap(),
                "grey {w}x{h}/{f}"
            );
        }
    }

    #[test]
    fn without_a_scale_the_probe_reads_rendered_pallets() {
        // Committed fixtures of two layouts (staggered, grid) on four
        // backgrounds, read with no pot radius, against the canopy-blob
        // estimate alone.
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/images");
        let robot = serra_motion::RobotModel::nominal();
        let score = |probe: bool| {
            let (mut tp, mut fp, mut miss) = (0, 0, 0);
            for name in ["img_0000", "img_0015", "img_0025", "img_0030"] {
                let img = read_image(&dir.join(format!("{name}.jpg"))).unwrap();
                let gt =
                    crate::ground_truth::GroundTruth::from_file(&dir.join(format!("{name}.json")))
                        .unwrap();
                let mut det = Detector::new(DetectParams {
                    probe_radius: probe,
                    ..Default::default()
                })
                .unwrap();
                let e = crate::eval::evaluate_frame(&det.detect(&img).unwrap(), &gt, &robot);
                (tp, fp, miss) = (
                    tp + e.true_positives,
                    fp + e.false_positives,
                    miss + e.misses,
                );
            }
            (tp as f64 / (tp + miss) as f64, tp as f64 / (tp + fp) as f64)
        };
        let (probed, blob) = (score(true), score(false));
        // Measured: recall 0.84 and precision 1.0 probed, 0.43 and 0.89
        // from the blob estimate (2026-12-22).
        assert!(
            probed.0 >= 0.75 && probed.1 >= 0.9,
            "probed: recall, precision {probed:?}"
        );
        assert!(
            probed.0 > blob.0 + 0.15,
            "probed {probed:?} against the blob estimate {blob:?}"
        );
    }

    #[test]
    fn a_detector_given_new_parameters_reads_as_a_new_one_and_refuses_bad_ones() {
        // Frames of two sizes, read by one detector whose parameters change
        // between them (as over a folder of images with their own poses),
        // and by a new detector each: the same plants.
        let small = frame(600, 420, &grid(2, 3, 170, 70), &[]).unwrap();
        let large = frame(800, 600, &grid(3, 4, 180, 75), &[]).unwrap();
        let at = |r: f64| DetectParams {
            pot_radius_px: Some(r),
            ..Default::default()
        };
        let centres =
            |d: &FrameDetections| d.plants.iter().map(|p| p.center_px).collect::<Vec<_>>();
        let mut slot = None;
        for (img, r) in [(&large, 42.0), (&small, 40.0), (&large, 42.0)] {
            let got = Detector::reuse(&mut slot, at(r))
                .unwrap()
                .detect(img)
                .unwrap();
            let fresh = Detector::new(at(r)).unwrap().detect(img).unwrap();
            assert!(!got.plants.is_empty());
            assert_eq!(centres(&got), centres(&fresh));
            assert_eq!(got.pot_radius_px_used, fresh.pot_radius_px_used);
        }
        // Bad parameters: refused by name, the detector's own unchanged.
        let kept = slot.as_mut().unwrap();
        let err = kept.set_params(at(-3.0)).unwrap_err().to_string();
        assert!(err.contains("pot_radius_px"), "{err}");
        assert_eq!(kept.params().pot_radius_px, Some(42.0));
    }

    #[test]
    fn bad_parameters_are_refused_by_name() {
        let err = Detector::new(DetectParams {
            pot_radius_px: Some(-3.0),
            ..Default::default()
        })
        .err()
        .unwrap()
        .to_string();
        assert!(err.contains("pot_radius_px"), "{err}");
        for (field, p) in [
            (
                "free_rim_support",
                DetectParams {
                    free_rim_support: 1.5,
                    ..Default::default()
                },
            ),
            (
                "free_occupancy",
                DetectParams {
                    free_occupancy: f64::NAN,
                    ..Default::default()
                },
            ),
        ] {
            let err = p.validate().unwrap_err().to_string();
            assert!(err.contains(field), "{err}");
        }
        // A parameters file from before the rim support was asked for
        // reads with its default.
        let mut v = serde_json::to_value(DetectParams::default()).unwrap();
        v.as_object_mut().unwrap().remove("free_rim_support");
        let old: DetectParams = serde_json::from_value(v).unwrap();
        assert_eq!(old.free_rim_support, default_free_rim_support());
    }

    #[test]
    fn a_missing_file_is_a_read_error_naming_it() {
        let err = read_image(std::path::Path::new("/nonexistent/x.png"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("/nonexistent/x.png"), "{err}");
    }
}

#[cfg(test)]
mod real_images {
    //! The real photos in `../shared/real-images/` (see its README): counts
    //! per tray, one plant per cell, none in the empty cell.
    use super::*;
    use std::path::PathBuf;

    fn photo(name: &str) -> Option<Mat> {
        let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../../../shared/real-images")
            .join(name);
        if !p.is_file() {
            eprintln!("skipping: {} is absent", p.display());
            return None;
        }
        Some(read_image(&p).unwrap())
    }

    /// Detections per cell of a grid given by its cell centres.
    fn per_cell(d: &FrameDetections, xs: &[f64], ys: &[f64]) -> Vec<Vec<usize>> {
        let mut cells = vec![vec![0usize; xs.len()]; ys.len()];
        for p in &d.plants {
            let (u, v) = (p.center_px[0], p.center_px[1]);
            let cx = (0..xs.len())
                .min_by(|&a, &b| (xs[a] - u).abs().total_cmp(&(xs[b] - u).abs()))
                .unwrap();
            let cy = (0..ys.len())
                .min_by(|&a, &b| (ys[a] - v).abs().total_cmp(&(ys[b] - v).abs()))
                .unwrap();
            cells[cy][cx] += 1;
        }
        cells
    }

    fn check_brassica(params: DetectParams) {
        let Some(img) = photo("brassica_multi_rgb_img.jpg") else {
            return;
        };
        let d = Detector::new(params).unwrap().detect(&img).unwrap();
        let xs = [27.0, 92.0, 169.0, 233.0, 307.0, 379.0];
        let ys = [117.0, 184.0, 255.0];
        assert_eq!(
            d.plants.len(),
            18,
            "{:?}",
            d.plants.iter().map(|p| p.center_px).collect::<Vec<_>>()
        );
        for p in &d.plants {
            let near = xs.iter().any(|x| (x - p.center_px[0]).abs() < 25.0)
                && ys.iter().any(|y| (y - p.center_px[1]).abs() < 25.0);
            assert!(near, "plant at {:?} is not in a cell", p.center_px);
        }
        assert!(per_cell(&d, &xs, &ys).iter().flatten().all(|n| *n == 1));
    }

    #[test]
    fn brassica_tray_has_18_plants_one_per_cell_with_a_scale() {
        // 60 mm cells at about 0.9 mm/px: a pot radius of 33 px; the count
        // holds for a scale a few percent either way.
        for r in [30.0, 33.0, 60.0 / 0.9 / 2.0, 35.0] {
            check_brassica(DetectParams {
                pot_radius_px: Some(r),
                ..Default::default()
            });
        }
    }

    #[test]
    fn brassica_tray_has_18_plants_without_a_scale() {
        check_brassica(DetectParams::default());
    }

    fn check_arabidopsis(params: DetectParams) {
        let Some(img) = photo("original_multi_image.jpg") else {
            return;
        };
        let d = Detector::new(params).unwrap().detect(&img).unwrap();
        let xs = [60.0, 129.0, 200.0, 271.0, 342.0];
        let ys = [35.0, 115.0, 185.0, 255.0];
        let cells = per_cell(&d, &xs, &ys);
        assert!(d.plants.len() >= 15, "{} plants", d.plants.len());
        assert_eq!(cells[0][3], 0, "a plant in the empty cell: {cells:?}");
        assert!(
            cells.iter().flatten().all(|n| *n <= 1),
            "two in a cell: {cells:?}"
        );
    }

    #[test]
    fn arabidopsis_trays_have_at_least_15_plants_none_in_the_empty_cell() {
        check_arabidopsis(DetectParams::default());
        check_arabidopsis(DetectParams {
            pot_radius_px: Some(33.0),
            ..Default::default()
        });
    }
}
