//! Ground truth written beside every rendered image (same stem, `.json`).
//!
//! ```json
//! {
//!   "format": "serra-ground-truth/1",
//!   "image": "img_0003.jpg", "width": 1024, "height": 768,
//!   "seed": 7, "index": 3, "laser_on": true, "pair": "img_0003_laser_off.jpg",
//!   "camera": { ...CameraModel... },
//!   "pose": { "commands": [u1, u2, u3], "joints": {...}, "camera_centre": {...}, ... },
//!   "bench_x": -620.0, "pallet": "G3-1", "layout": "dense",
//!   "plants": [ { "id": "G3-1-04", "empty": false, "position": {"x":..,"y":..,"z":..},
//!                 "pot_centre_px": [u, v], "pot_radius_px": 110.2, "pot_radius_mm": 65.0,
//!                 "canopy_radius_mm": 112.0, "canopy_radius_px": 220.5, "canopy_centre_px": [u, v],
//!                 "canopy_outline_px": [[u, v], ...], "flowers": 4, ... } ],
//!   "laser": { "on": true, "pixel": [u, v], "hit": {"x":..,"y":..,"z":..},
//!              "surface": "canopy", "plant": "G3-1-04", "visible": true },
//!   "conditions": { "light": 1.05, "blur_sigma_px": 0.8, "noise_sigma": 3.0,
//!                   "jpeg_quality": 82, "colour_cast": [1.02, 1.0, 0.95], ... }
//! }
//! ```
//!
//! Pixel coordinates are (u, v) = (column, row) with the origin at the
//! top-left corner of the top-left pixel (pixel centres at +0.5); they are
//! the projection of the 3D point through the full camera model, distortion
//! included. Positions are base-frame millimetres (x up).

use std::path::Path;

use serde::{Deserialize, Serialize};
use serra_motion::kinematics::Position;
use serra_motion::scenario::{FlowerColour, PotColour};

use crate::camera_model::CameraModel;

/// The format tag of this schema.
pub const FORMAT: &str = "serra-ground-truth/1";

/// Why a ground-truth file cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum GroundTruthError {
    /// The file could not be read or written.
    #[error("ground truth {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The file does not parse as ground truth.
    #[error("ground truth {path}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// The parser's message (line and column).
        message: String,
    },
}

/// Ground truth of one image.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GroundTruth {
    /// Always [`FORMAT`].
    pub format: String,
    /// The image file name (no directory).
    pub image: String,
    /// Image width (px).
    pub width: u32,
    /// Image height (px).
    pub height: u32,
    /// The seed of the set.
    pub seed: u64,
    /// Index of the image in the set.
    pub index: u64,
    /// Whether the laser pointer was on in this image.
    pub laser_on: bool,
    /// The other image of a laser on/off pair, if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pair: Option<String>,
    /// The camera model used (intrinsics match `width` x `height`).
    pub camera: CameraModel,
    /// The robot pose at capture.
    pub pose: PoseTruth,
    /// Height of the pallet surface (base frame x, mm).
    pub bench_x: f64,
    /// The pallet's id.
    pub pallet: String,
    /// How the pallet's pots are laid out (`grid`, `dense`, `sparse`, ...).
    pub layout: String,
    /// Every pot of the pallet (also those outside the image: see `in_view`).
    pub plants: Vec<PlantTruth>,
    /// The laser spot (present when the laser is on).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub laser: Option<LaserTruth>,
    /// The imaging conditions used.
    pub conditions: Conditions,
}

/// The robot pose at capture.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PoseTruth {
    /// Commands [u1, u2, u3] (revolutions).
    pub commands: [f64; 3],
    /// Joint values (d1 mm, theta2 deg, d3 mm).
    pub joints: JointsTruth,
    /// Optical centre of the camera in the base frame (mm).
    pub camera_centre: Position,
    /// Origin of the link-2 frame in the base frame (mm).
    pub link2_origin: Position,
}

/// Joint values with theta2 in degrees.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct JointsTruth {
    /// d1 (mm).
    pub d1: f64,
    /// theta2 (deg).
    pub theta2_deg: f64,
    /// d3 (mm).
    pub d3: f64,
}

/// What the laser beam hit first.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SurfaceKind {
    /// The pallet surface (or the bench/belt beyond it).
    Bench,
    /// The outer wall of a pot.
    PotWall,
    /// The top of a pot's rim.
    Rim,
    /// The soil inside a pot (or the inner wall).
    Soil,
    /// A leaf of the canopy.
    Canopy,
    /// A flower.
    Flower,
}

/// The laser spot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LaserTruth {
    /// Whether the laser was on.
    pub on: bool,
    /// Sub-pixel centre of the spot (u, v), or `None` if it falls outside the image.
    pub pixel: Option<[f64; 2]>,
    /// The 3D hit point (base frame, mm).
    pub hit: Position,
    /// The surface hit.
    pub surface: SurfaceKind,
    /// The plant whose pot or canopy was hit, if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plant: Option<String>,
    /// Whether the spot is inside the image.
    pub visible: bool,
}

/// One pot (with its plant, if any).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlantTruth {
    /// Plant id.
    pub id: String,
    /// True for an empty pot (no plant).
    pub empty: bool,
    /// Pot centre at rim height, base frame (mm): the plant-map position.
    pub position: Position,
    /// Projection of `position` (u, v).
    pub pot_centre_px: [f64; 2],
    /// Rim radius (mm).
    pub pot_radius_mm: f64,
    /// Rim radius in the image (px, mean over the projected rim circle).
    pub pot_radius_px: f64,
    /// Pot height from the pallet surface to the rim (mm).
    pub pot_height_mm: f64,
    /// Pot colour.
    pub pot_colour: PotColour,
    /// Whether the pot centre projects inside the image.
    pub in_view: bool,
    /// Fraction of the rim circle (sampled) that projects inside the image.
    pub rim_in_view: f64,
    /// Fraction of the rim circle hidden by leaves of any plant (0..1).
    pub rim_occluded: f64,
    /// Per 5 deg image sector about `pot_centre_px` (sector k covers image
    /// azimuths 5k..5k+5 deg, `atan2(dv, du)`), the percentage of the
    /// annulus 0.9-1.3 `pot_radius_px` covered by leaves, flowers, stalks
    /// or labels of any plant (what a nozzle lowered there would meet);
    /// `null` where part of the sector's annulus is off the image. Empty in
    /// ground truth written before it existed.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub rim_cover_pct: Vec<Option<u8>>,
    /// Canopy radius from the stem point (mm, horizontal), 0 for empty pots.
    pub canopy_radius_mm: f64,
    /// Canopy top above the rim (mm), 0 for empty pots.
    pub canopy_height_mm: f64,
    /// Mean canopy radius in the image (px) about `canopy_centre_px`.
    pub canopy_radius_px: f64,
    /// Centroid of the canopy outline (u, v).
    pub canopy_centre_px: [f64; 2],
    /// Outline of the canopy seen from the camera (closed polygon, px).
    pub canopy_outline_px: Vec<[f64; 2]>,
    /// Number of leaves.
    pub leaves: u32,
    /// Number of open flowers.
    pub flowers: u32,
    /// Flower colour.
    pub flower_colour: Option<FlowerColour>,
}

/// The imaging conditions of one image.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Conditions {
    /// Overall exposure gain (1 = nominal).
    pub light: f64,
    /// Strength of the linear lighting gradient across the image (0..1).
    pub light_gradient: f64,
    /// Direction of the gradient in the image (deg from +u).
    pub light_gradient_deg: f64,
    /// Vignetting strength at the image corners (0 = none).
    pub vignetting: f64,
    /// Direction the light comes from, azimuth in the base y-z plane (deg
    /// from +z towards +y), and its elevation (deg): sets the shadows.
    pub sun_azimuth_deg: f64,
    /// Elevation of the light (deg above the horizontal).
    pub sun_elevation_deg: f64,
    /// Shadow darkness (0 = none, 1 = black).
    pub shadow_strength: f64,
    /// Gaussian blur sigma (px), 0 = sharp.
    pub blur_sigma_px: f64,
    /// Sensor noise sigma (8-bit levels).
    pub noise_sigma: f64,
    /// JPEG quality of the saved image (`None`: lossless PNG).
    pub jpeg_quality: Option<u8>,
    /// Per-channel gains (R, G, B): a colour cast.
    pub colour_cast: [f64; 3],
    /// Background kind (`wood_pallet`, `plastic_tray`, `bench_mesh`, `cloth`).
    pub background: String,
    /// Darkness of the shadows of the greenhouse structure, bars across
    /// the image (0 = none).
    #[serde(default)]
    pub structure_shadow: f64,
    /// Direction of those bars in the image (deg from +u).
    #[serde(default)]
    pub structure_shadow_deg: f64,
}

impl GroundTruth {
    /// Read a ground-truth file.
    pub fn from_file(path: &Path) -> Result<Self, GroundTruthError> {
        let text = std::fs::read_to_string(path).map_err(|source| GroundTruthError::Io {
            path: path.display().to_string(),
            source,
        })?;
        serde_json::from_str(&text).map_err(|e| GroundTruthError::Parse {
            path: path.display().to_string(),
            message: e.to_string(),
        })
    }

    /// Write as JSON (one line; outlines rounded to 0.01 px).
    pub fn write(&self, path: &Path) -> Result<(), GroundTruthError> {
        let mut gt = self.clone();
        for p in &mut gt.plants {
            for q in &mut p.canopy_outline_px {
                q[0] = (q[0] * 100.0).round() / 100.0;
                q[1] = (q[1] * 100.0).round() / 100.0;
            }
        }
        let text = serde_json::to_string(&gt).map_err(|e| GroundTruthError::Parse {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        std::fs::write(path, text + "\n").map_err(|source| GroundTruthError::Io {
            path: path.display().to_string(),
            source,
        })
    }

    /// The plants with a plant (not empty pots) whose centre is in view.
    pub fn visible_plants(&self) -> impl Iterator<Item = &PlantTruth> {
        self.plants.iter().filter(|p| p.in_view && !p.empty)
    }
}
