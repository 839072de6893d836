//! The scenario of the simulated cell: the bench, the conveyor and the
//! pallets of potted plants it brings. `serra sim` moves these pallets and
//! records what its tools apply to each plant; the simulated camera renders
//! the same plants from the pose of link 2. One file, one truth.
//!
//! Frames: the base frame of the robot (x up, y along the belt, z across
//! it, mm). A pallet's pots are given in the pallet frame: `dy` along the
//! belt and `dz` across it, from the pallet centre; when the pallet is in
//! place its centre stands at (y = `conveyor.work_y`, z = `pallet.centre_z`).

use std::path::Path;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::kinematics::Position;

/// Round to 0.1 mm, so generated scenarios read well.
fn mm(v: f64) -> f64 {
    (v * 10.0).round() / 10.0
}

/// Why a scenario cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("cannot read scenario {path}: {source}")]
    Read {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The file does not parse.
    #[error("scenario {path}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// The parser's message.
        message: String,
    },
    /// A value is impossible.
    #[error("scenario field {field}: {reason}")]
    Invalid {
        /// The field, as a path (`pallets[0].pots[3].rim_radius_mm`).
        field: String,
        /// What is wrong.
        reason: String,
    },
}

/// Colour of a pot, for the renderer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PotColour {
    /// Black plastic.
    Black,
    /// Terracotta.
    Terracotta,
    /// Green plastic.
    Green,
    /// White plastic.
    White,
    /// Light grey plastic.
    Grey,
    /// Blue plastic.
    Blue,
}

/// How a plant's leaves look, for the renderer.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LeafLook {
    /// Heart-shaped leaves with a deep basal sinus, dark green with silver
    /// marbling: the usual cyclamen.
    #[default]
    Marbled,
    /// Rounder leaves with a shallow sinus, plain yellow-green with little
    /// marbling: other cultivars, and a look the detector was not tuned on.
    Plain,
}

/// Colour of the flowers, for the renderer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FlowerColour {
    /// Pink.
    Pink,
    /// Magenta.
    Magenta,
    /// Red.
    Red,
    /// White.
    White,
}

/// A cyclamen in its pot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Plant {
    /// Radius of the leaf canopy seen from above (mm), from the stem point.
    pub canopy_radius_mm: f64,
    /// Height of the canopy top above the pot rim (mm).
    pub canopy_height_mm: f64,
    /// Number of leaves.
    pub leaves: u32,
    /// Number of open flowers standing above the leaves.
    pub flowers: u32,
    /// Flower colour.
    pub flower_colour: FlowerColour,
    /// Seed of this plant's appearance (leaf angles, marbling) for the renderer.
    pub seed: u64,
    /// How the leaves look (renderer only).
    #[serde(default)]
    pub leaf_look: LeafLook,
}

/// A pot on a pallet, with or without a plant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Pot {
    /// Plant id, unique in the scenario (e.g. `P1-07`).
    pub id: String,
    /// Offset along the belt from the pallet centre (mm).
    pub dy: f64,
    /// Offset across the belt from the pallet centre (mm).
    pub dz: f64,
    /// Rim radius (mm).
    pub rim_radius_mm: f64,
    /// Pot height from the pallet surface to the rim (mm).
    pub height_mm: f64,
    /// Pot colour.
    pub colour: PotColour,
    /// The plant, or `None` for an empty pot.
    pub plant: Option<Plant>,
}

/// A pallet of pots.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Pallet {
    /// Pallet id.
    pub id: String,
    /// Extent along the belt (mm).
    pub length_y_mm: f64,
    /// Extent across the belt (mm).
    pub width_z_mm: f64,
    /// Position of the pallet centre across the belt (mm, base frame).
    pub centre_z: f64,
    /// The pots.
    pub pots: Vec<Pot>,
}

/// The belt conveyor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Conveyor {
    /// Belt speed (mm/s) when running.
    pub speed_mm_s: f64,
    /// Where a pallet centre stands when in place (y, mm).
    pub work_y: f64,
    /// Distance between consecutive pallets on the belt (mm), centre to centre.
    pub pitch_mm: f64,
    /// Half-width of the pallet-in-place sensor's window (mm).
    pub in_place_window_mm: f64,
}

/// Everything the simulated cell and camera need.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scenario {
    /// Height of the pallet surface in the base frame (x, mm; negative: below the base).
    pub bench_x: f64,
    /// The conveyor.
    pub conveyor: Conveyor,
    /// Pallets in the order they arrive.
    pub pallets: Vec<Pallet>,
}

/// A plant (or empty pot) placed in the base frame with its pallet in place.
#[derive(Debug, Clone, PartialEq)]
pub struct PlacedPot<'a> {
    /// The pallet's id.
    pub pallet: &'a str,
    /// The pot.
    pub pot: &'a Pot,
    /// Pot centre at rim height (base frame, mm).
    pub rim_centre: Position,
}

impl Scenario {
    /// Read and validate a scenario (JSON).
    pub fn from_file(path: &Path) -> Result<Self, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Read {
            path: path.display().to_string(),
            source,
        })?;
        let s: Scenario = serde_json::from_str(&text).map_err(|e| ScenarioError::Parse {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        s.validate()?;
        Ok(s)
    }

    /// The built-in scenario, used when `--scenario` is absent (the same as
    /// `fixtures/scenarios/default.json`).
    pub fn builtin() -> Self {
        Self::generate(7, 2)
    }

    /// A deterministic scenario of `pallets` pallets of 3 x 5 pots on a
    /// 180 mm grid, with varied pot sizes and colours, canopies that touch
    /// their neighbours, flowers, and an occasional empty pot.
    pub fn generate(seed: u64, pallets: usize) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut out = Vec::with_capacity(pallets);
        for p in 0..pallets {
            let mut pots = Vec::new();
            let mut k = 0;
            for row in 0..3 {
                for col in 0..5 {
                    k += 1;
                    let rim = mm(rng.gen_range(60.0..75.0));
                    let colour = match rng.gen_range(0..3) {
                        0 => PotColour::Black,
                        1 => PotColour::Terracotta,
                        _ => PotColour::Green,
                    };
                    let empty = rng.gen_bool(0.07);
                    let plant = (!empty).then(|| Plant {
                        canopy_radius_mm: mm(rng.gen_range(85.0..125.0)),
                        canopy_height_mm: mm(rng.gen_range(80.0..140.0)),
                        leaves: rng.gen_range(9..22),
                        flowers: rng.gen_range(0..8),
                        flower_colour: match rng.gen_range(0..4) {
                            0 => FlowerColour::Pink,
                            1 => FlowerColour::Magenta,
                            2 => FlowerColour::Red,
                            _ => FlowerColour::White,
                        },
                        seed: rng.gen(),
                        leaf_look: LeafLook::Marbled,
                    });
                    pots.push(Pot {
                        id: format!("P{}-{:02}", p + 1, k),
                        dy: mm((row as f64 - 1.0) * 180.0 + rng.gen_range(-8.0..8.0)),
                        dz: mm((col as f64 - 2.0) * 180.0 + rng.gen_range(-8.0..8.0)),
                        rim_radius_mm: rim,
                        height_mm: mm(rng.gen_range(100.0..120.0)),
                        colour,
                        plant,
                    });
                }
            }
            out.push(Pallet {
                id: format!("P{}", p + 1),
                length_y_mm: 600.0,
                width_z_mm: 1000.0,
                centre_z: 1000.0,
                pots,
            });
        }
        Scenario {
            bench_x: -620.0,
            conveyor: Conveyor {
                speed_mm_s: 150.0,
                work_y: 0.0,
                pitch_mm: 800.0,
                in_place_window_mm: 5.0,
            },
            pallets: out,
        }
    }

    /// Check every number and id.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        let bad = |field: String, reason: &str| ScenarioError::Invalid {
            field,
            reason: reason.to_string(),
        };
        if !self.bench_x.is_finite() {
            return Err(bad("bench_x".into(), "not a finite number"));
        }
        let c = &self.conveyor;
        for (f, v) in [
            ("conveyor.speed_mm_s", c.speed_mm_s),
            ("conveyor.pitch_mm", c.pitch_mm),
            ("conveyor.in_place_window_mm", c.in_place_window_mm),
        ] {
            if !v.is_finite() || v <= 0.0 {
                return Err(bad(f.into(), "must be a positive number"));
            }
        }
        if !c.work_y.is_finite() {
            return Err(bad("conveyor.work_y".into(), "not a finite number"));
        }
        let mut ids = std::collections::HashSet::new();
        for (i, pal) in self.pallets.iter().enumerate() {
            for (f, v) in [
                ("length_y_mm", pal.length_y_mm),
                ("width_z_mm", pal.width_z_mm),
            ] {
                if !v.is_finite() || v <= 0.0 {
                    return Err(bad(
                        format!("pallets[{i}].{f}"),
                        "must be a positive number",
                    ));
                }
            }
            if !pal.centre_z.is_finite() {
                return Err(bad(format!("pallets[{i}].centre_z"), "not a finite number"));
            }
            for (j, pot) in pal.pots.iter().enumerate() {
                let at = |f: &str| format!("pallets[{i}].pots[{j}].{f}");
                if !ids.insert(pot.id.clone()) {
                    return Err(bad(at("id"), &format!("duplicate plant id {:?}", pot.id)));
                }
                if !pot.dy.is_finite() || !pot.dz.is_finite() {
                    return Err(bad(at("dy/dz"), "not a finite number"));
                }
                for (f, v) in [
                    ("rim_radius_mm", pot.rim_radius_mm),
                    ("height_mm", pot.height_mm),
                ] {
                    if !v.is_finite() || v <= 0.0 {
                        return Err(bad(at(f), "must be a positive number"));
                    }
                }
                if let Some(pl) = &pot.plant {
                    for (f, v) in [
                        ("plant.canopy_radius_mm", pl.canopy_radius_mm),
                        ("plant.canopy_height_mm", pl.canopy_height_mm),
                    ] {
                        if !v.is_finite() || v <= 0.0 {
                            return Err(bad(at(f), "must be a positive number"));
                        }
                    }
                }
            }
        }
        Ok(())
    }

    /// The pots of pallet `index` in the base frame, with that pallet in place.
    pub fn placed(&self, index: usize) -> Vec<PlacedPot<'_>> {
        let Some(pal) = self.pallets.get(index) else {
            return Vec::new();
        };
        self.placed_at(index, self.conveyor.work_y)
            .into_iter()
            .map(|p| PlacedPot {
                pallet: &pal.id,
                ..p
            })
            .collect()
    }

    /// The pots of pallet `index` with its centre at belt position `y`.
    pub fn placed_at(&self, index: usize, y: f64) -> Vec<PlacedPot<'_>> {
        let Some(pal) = self.pallets.get(index) else {
            return Vec::new();
        };
        pal.pots
            .iter()
            .map(|pot| PlacedPot {
                pallet: &pal.id,
                pot,
                rim_centre: Position::new(
                    self.bench_x + pot.height_mm,
                    y + pot.dy,
                    pal.centre_z + pot.dz,
                ),
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtin_is_valid_deterministic_and_round_trips() {
        let a = Scenario::builtin();
        a.validate().unwrap();
        assert_eq!(a, Scenario::builtin());
        let text = serde_json::to_string_pretty(&a).unwrap();
        let b: Scenario = serde_json::from_str(&text).unwrap();
        assert_eq!(a, b);
        assert_eq!(a.placed(0).len(), 15);
    }

    #[test]
    fn duplicate_ids_are_named() {
        let mut s = Scenario::builtin();
        let id = s.pallets[0].pots[0].id.clone();
        s.pallets[0].pots[1].id = id;
        let err = s.validate().unwrap_err().to_string();
        assert!(err.contains("pallets[0].pots[1].id"), "{err}");
    }

    #[test]
    fn builtin_pots_are_reachable_by_the_nominal_robot() {
        let m = crate::RobotModel::nominal();
        let s = Scenario::builtin();
        for p in s.placed(0) {
            let mut target = p.rim_centre;
            target.x += 30.0;
            let tool = m.tool("sprayer").unwrap();
            m.ik(&target, &tool.offset).unwrap();
        }
    }
}
