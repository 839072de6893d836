//! The plant map: every plant of a pallet in the robot's base frame, as
//! written by `serra map` and read by the planner.
//!
//! ```json
//! {"plants":[{"id":"P1-01","position":{"x":-510.0,"y":-180.0,"z":640.0},
//!   "pot_radius_mm":65.0,"canopy_radius_mm":110.0,"canopy_height_mm":95.0,
//!   "free_directions_deg":[30.0,210.0]}]}
//! ```
//!
//! - `position` is the pot centre (the stem point) at rim height, base frame
//!   (x up, y along the belt, z across it), mm.
//! - `canopy_height_mm` is the canopy top above the rim.
//! - `free_directions_deg` are azimuths in the horizontal plane of the base
//!   frame where the leaves leave room for a nozzle at the rim: 0 deg is +z
//!   (across the belt), 90 deg is +y (along the belt); each in [0, 360).
//!
//! Optional fields (`pallet`, `canopy_center`, `flowers`, `confidence`,
//! `views`, `position_sigma_mm`) may be absent in maps made elsewhere.

use std::collections::HashSet;
use std::path::Path;

use serde::{Deserialize, Serialize};
use serra_motion::kinematics::Position;

/// Why a plant map cannot be used. Each variant names the file and field.
#[derive(Debug, thiserror::Error)]
pub enum PlantMapError {
    /// The file could not be read.
    #[error("cannot read plant map {path}: {source}")]
    Read {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The file is not a plant map (JSON syntax, a missing or mistyped field).
    #[error("plant map {path}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// The parser's message with line and column.
        message: String,
    },
    /// A field has an impossible value.
    #[error("plant map {path}: plants[{index}].{field}: {reason}")]
    Invalid {
        /// The file.
        path: String,
        /// Index of the plant in `plants`.
        index: usize,
        /// The field.
        field: String,
        /// What is wrong.
        reason: String,
    },
}

/// One plant in the base frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MappedPlant {
    /// Plant id, unique in the map.
    pub id: String,
    /// Pot centre at rim height, base frame (mm).
    pub position: Position,
    /// Pot rim radius (mm).
    pub pot_radius_mm: f64,
    /// Canopy radius from the stem point (mm).
    pub canopy_radius_mm: f64,
    /// Canopy top above the rim (mm).
    pub canopy_height_mm: f64,
    /// Azimuths (deg, 0 = +z, 90 = +y) where a nozzle fits under the leaves.
    #[serde(default)]
    pub free_directions_deg: Vec<f64>,
    /// The pallet the plant stands on, when known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pallet: Option<String>,
    /// Canopy centre (may differ from the pot centre), base frame.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub canopy_center: Option<Position>,
    /// Flowers counted.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub flowers: Option<u32>,
    /// Detection confidence in [0, 1].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub confidence: Option<f64>,
    /// Number of views the plant was seen in.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub views: Option<u32>,
    /// The position's expected error across the rim plane (1 sigma, mm):
    /// small where a view fitted the pot rim, larger where only the canopy
    /// placed the stem. Work points near the rim keep this far inside it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub position_sigma_mm: Option<f64>,
}

/// A plant map: the planner's input.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct PlantMap {
    /// The plants.
    pub plants: Vec<MappedPlant>,
    /// Empty pots (pot centre at rim height), when known.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub empty_pots: Vec<Position>,
}

impl PlantMap {
    /// Read and validate a plant map file.
    pub fn from_file(path: &Path) -> Result<Self, PlantMapError> {
        let shown = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| PlantMapError::Read {
            path: shown.clone(),
            source,
        })?;
        Self::from_json_str(&text, &shown)
    }

    /// Parse and validate a plant map; `path` names the source in errors.
    pub fn from_json_str(text: &str, path: &str) -> Result<Self, PlantMapError> {
        let map: PlantMap = serde_json::from_str(text).map_err(|e| PlantMapError::Parse {
            path: path.to_string(),
            message: e.to_string(),
        })?;
        map.validate(path)?;
        Ok(map)
    }

    /// Check every plant: finite positions, positive radii, a canopy height
    /// that is not negative, directions in range, unique ids.
    pub fn validate(&self, path: &str) -> Result<(), PlantMapError> {
        let mut seen = HashSet::new();
        for (index, p) in self.plants.iter().enumerate() {
            let bad = |field: &str, reason: String| PlantMapError::Invalid {
                path: path.to_string(),
                index,
                field: field.to_string(),
                reason,
            };
            if p.id.trim().is_empty() {
                return Err(bad("id", "empty id".into()));
            }
            if !seen.insert(p.id.as_str()) {
                return Err(bad("id", format!("duplicate id {:?}", p.id)));
            }
            for (f, v) in [
                ("position.x", p.position.x),
                ("position.y", p.position.y),
                ("position.z", p.position.z),
            ] {
                if !v.is_finite() {
                    return Err(bad(f, format!("{v} is not a finite number")));
                }
            }
            for (f, v) in [
                ("pot_radius_mm", p.pot_radius_mm),
                ("canopy_radius_mm", p.canopy_radius_mm),
            ] {
                if !v.is_finite() || v <= 0.0 {
                    return Err(bad(f, format!("must be a positive number of mm, got {v}")));
                }
            }
            if !p.canopy_height_mm.is_finite() || p.canopy_height_mm < 0.0 {
                return Err(bad(
                    "canopy_height_mm",
                    format!(
                        "must be a non-negative number of mm, got {}",
                        p.canopy_height_mm
                    ),
                ));
            }
            for (k, d) in p.free_directions_deg.iter().enumerate() {
                if !d.is_finite() || *d < -360.0 || *d > 720.0 {
                    return Err(bad(
                        &format!("free_directions_deg[{k}]"),
                        format!("{d} is not an angle in degrees"),
                    ));
                }
            }
            if let Some(c) = p.confidence {
                if !(0.0..=1.0).contains(&c) {
                    return Err(bad("confidence", format!("{c} is outside [0, 1]")));
                }
            }
            if let Some(e) = p.position_sigma_mm {
                if !(e.is_finite() && e >= 0.0) {
                    return Err(bad(
                        "position_sigma_mm",
                        format!("{e} is not a length in mm (>= 0)"),
                    ));
                }
            }
            if let Some(c) = &p.canopy_center {
                if !c.is_finite() {
                    return Err(bad("canopy_center", "not finite".into()));
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"{"plants":[{"id":"a","position":{"x":-500,"y":0,"z":900},
        "pot_radius_mm":65,"canopy_radius_mm":110,"canopy_height_mm":95,"free_directions_deg":[10]}]}"#;

    #[test]
    fn parses_the_contract_shape() {
        let m = PlantMap::from_json_str(GOOD, "t.json").unwrap();
        assert_eq!(m.plants.len(), 1);
        assert_eq!(m.plants[0].free_directions_deg, vec![10.0]);
    }

    #[test]
    fn negative_radius_names_the_field() {
        let text = GOOD.replace("\"pot_radius_mm\":65", "\"pot_radius_mm\":-65");
        let err = PlantMap::from_json_str(&text, "t.json")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("t.json") && err.contains("plants[0].pot_radius_mm"),
            "{err}"
        );
    }

    #[test]
    fn duplicate_ids_are_refused() {
        let v: serde_json::Value = serde_json::from_str(GOOD).unwrap();
        let p = v["plants"][0].clone();
        let text = serde_json::json!({"plants": [p.clone(), p]}).to_string();
        let err = PlantMap::from_json_str(&text, "t.json")
            .unwrap_err()
            .to_string();
        assert!(err.contains("plants[1].id"), "{err}");
    }

    #[test]
    fn missing_field_is_a_parse_error_naming_it() {
        let text = GOOD.replace("\"canopy_height_mm\":95,", "");
        let err = PlantMap::from_json_str(&text, "t.json")
            .unwrap_err()
            .to_string();
        assert!(err.contains("canopy_height_mm"), "{err}");
    }
}
