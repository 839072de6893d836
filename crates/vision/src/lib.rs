//! # serra-vision
//!
//! The camera side of the cell: cameras behind one trait ([`camera`]), the
//! top-down scene renderer that makes the fixtures and serves the simulated
//! camera ([`render`]), the camera model and its calibration with the laser
//! pointer ([`camera_model`], [`calibration`]), pot and canopy detection
//! ([`detect`]), the laser spot ([`laser`]), the merge of overlapping views
//! into one plant map ([`plant_map`]) and the evaluation against ground
//! truth ([`eval`]).

pub mod calibration;
pub mod camera;
pub mod camera_model;
pub mod detect;
pub mod eval;
pub mod ground_truth;
pub mod intrinsics;
pub mod laser;
pub mod merge;
pub mod pallet;
pub mod plant_map;
pub mod relight;
pub mod render;
