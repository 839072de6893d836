//! Planning parameters: a TOML file where every field has a default, so an
//! empty file (or none) is a valid plan configuration. Unknown fields are
//! refused, and every value is checked, naming the field.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};
use serra_motion::kinematics::Position;

use crate::timer::LimitsParams;

/// Why a params file cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ParamsError {
    /// The file could not be read.
    #[error("cannot read params file {path}: {source}")]
    Read {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The file is not valid TOML or has a mistyped/unknown field.
    #[error("params file {path}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// What the parser said (line, column, field).
        message: String,
    },
    /// A value is impossible.
    #[error("params file {path}: field {field}: {reason}")]
    Invalid {
        /// The file.
        path: String,
        /// The field, as a dotted path (`spray.azimuths`).
        field: String,
        /// What is wrong.
        reason: String,
    },
}

/// What the visits do.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Task {
    /// Spray under the leaves with the `sprayer` tool.
    Spray,
    /// Dose granular fertiliser with the `dispenser` tool.
    Fertilise,
}

impl Task {
    /// The robot tool this task uses.
    pub fn tool_name(self) -> &'static str {
        match self {
            Task::Spray => "sprayer",
            Task::Fertilise => "dispenser",
        }
    }
}

/// Clearance against the other plants.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ClearanceParams {
    /// Inflation of every canopy footprint and margin above every canopy top (mm).
    pub margin_mm: f64,
    /// Margin around every pot cylinder (mm).
    pub pot_margin_mm: f64,
}

impl Default for ClearanceParams {
    fn default() -> Self {
        Self {
            margin_mm: 10.0,
            pot_margin_mm: 5.0,
        }
    }
}

/// Spraying under the leaves.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SprayParams {
    /// K: number of spray azimuths around the stem.
    pub azimuths: usize,
    /// Valve-open time of one pulse (ms).
    pub pulse_ms: f64,
    /// Nozzle flow while the valve is open (ml/s).
    pub flow_ml_s: f64,
    /// Valve response added to each pulse (ms).
    pub valve_ms: f64,
    /// Under-leaf height above the rim (mm); when absent it is
    /// `under_leaf_frac` of the canopy height.
    pub under_leaf_mm: Option<f64>,
    /// Under-leaf height as a fraction of the canopy height.
    pub under_leaf_frac: f64,
    /// Lowest under-leaf height above the rim (mm).
    pub min_above_rim_mm: f64,
    /// Entry point distance outside the plant's own canopy edge (mm).
    pub entry_margin_mm: f64,
    /// Radius of the spray ring around the stem, as a fraction of the pot radius.
    pub ring_frac: f64,
    /// Smallest ring radius allowed when a neighbour's canopy forces it in (mm).
    pub min_ring_mm: f64,
    /// Number of candidate entry azimuths tried per plant (evenly spaced).
    pub directions: usize,
    /// Candidate entry directions kept per plant for the tour's direction DP.
    pub candidates: usize,
}

impl Default for SprayParams {
    fn default() -> Self {
        Self {
            azimuths: 4,
            pulse_ms: 400.0,
            flow_ml_s: 2.0,
            valve_ms: 50.0,
            under_leaf_mm: None,
            under_leaf_frac: 0.3,
            min_above_rim_mm: 15.0,
            entry_margin_mm: 15.0,
            ring_frac: 0.6,
            min_ring_mm: 15.0,
            directions: 24,
            candidates: 3,
        }
    }
}

/// How the dose in grams is chosen per plant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DoseRule {
    /// `grams` per plant.
    Fixed,
    /// `grams_per_dm2` of canopy area seen from above.
    CanopyArea,
    /// `grams_per_litre` of pot volume (pot height from the bench).
    PotVolume,
}

/// Fertiliser dosing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FertiliseParams {
    /// The dose rule.
    pub rule: DoseRule,
    /// Grams per plant for `fixed`.
    pub grams: f64,
    /// Grams per dm^2 of canopy for `canopy_area`.
    pub grams_per_dm2: f64,
    /// Grams per litre of pot for `pot_volume`.
    pub grams_per_litre: f64,
    /// Fraction of the cylinder (rim radius x height) that is soil.
    pub pot_fill: f64,
    /// Per-plant doses (grams) that replace the rule, by plant id.
    pub overrides: BTreeMap<String, f64>,
    /// Spout height above the rim when dosing (mm).
    pub dose_height_mm: f64,
    /// Distance of the dose point inside the rim when dosing through a gap (mm).
    pub rim_inset_mm: f64,
    /// The dose point keeps this many times the map's position error
    /// (`position_sigma_mm`) farther inside the rim, so that a plant placed
    /// from its canopy alone is not dosed on the bench.
    pub position_sigmas: f64,
    /// Width a free direction must leave (deg) for the spout to go through it.
    pub gap_halfwidth_deg: f64,
}

impl Default for FertiliseParams {
    fn default() -> Self {
        Self {
            rule: DoseRule::Fixed,
            grams: 5.0,
            grams_per_dm2: 1.5,
            grams_per_litre: 4.0,
            pot_fill: 0.75,
            overrides: BTreeMap::new(),
            dose_height_mm: 20.0,
            rim_inset_mm: 15.0,
            position_sigmas: 2.0,
            gap_halfwidth_deg: 15.0,
        }
    }
}

/// The rotary vane dispenser and its stepper.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DispenserParams {
    /// Grams of granules per vane cell (calibration).
    pub grams_per_cell: f64,
    /// Cells per turn of the vane.
    pub cells_per_turn: u32,
    /// Stepper steps per turn of the vane.
    pub steps_per_turn: u32,
    /// Stepper rate (steps/s).
    pub step_rate_hz: f64,
    /// Settling time after the last step, for the granules to fall (ms).
    pub settle_ms: f64,
}

impl Default for DispenserParams {
    fn default() -> Self {
        Self {
            grams_per_cell: 0.8,
            cells_per_turn: 8,
            steps_per_turn: 200,
            step_rate_hz: 400.0,
            settle_ms: 400.0,
        }
    }
}

/// The visit-order search.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OrderParams {
    /// Seed of the random kicks.
    pub seed: u64,
    /// Iterated-local-search kicks per plant: the kick count grows with the
    /// pallet, between `min_kicks` and `max_kicks` (see [`OrderParams::kicks`]).
    pub kicks_per_plant: f64,
    /// Fewest kicks, however small the pallet.
    pub min_kicks: usize,
    /// Most kicks (the bound that makes results repeatable, with the seed).
    pub max_kicks: usize,
    /// Wall-clock cap (ms): a safety cap only; if hit, the plan says so.
    pub time_budget_ms: u64,
    /// Neighbour-list length for 2-opt and Or-opt.
    pub neighbours: usize,
}

impl Default for OrderParams {
    fn default() -> Self {
        Self {
            seed: 1,
            kicks_per_plant: 1.0,
            min_kicks: 2000,
            max_kicks: 20_000,
            time_budget_ms: 1500,
            neighbours: 10,
        }
    }
}

impl OrderParams {
    /// The kicks for a pallet of `plants` plants: `kicks_per_plant` each,
    /// at least `min_kicks`, at most `max_kicks` (the cap wins). A count,
    /// never a clock, so the tour depends on the inputs and the seed alone.
    pub fn kicks(&self, plants: usize) -> usize {
        let scaled = (self.kicks_per_plant * plants as f64).round();
        let scaled = if scaled.is_finite() && scaled > 0.0 {
            scaled.min(usize::MAX as f64) as usize
        } else {
            0
        };
        scaled.max(self.min_kicks).min(self.max_kicks)
    }
}

/// Where the pallet stands when in place on the conveyor (base frame).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PalletParams {
    /// Height of the pallet surface (x, mm).
    pub bench_x: f64,
    /// Pallet centre along the belt (y, mm).
    pub centre_y: f64,
    /// Pallet centre across the belt (z, mm).
    pub centre_z: f64,
    /// Extent along the belt (mm).
    pub length_y_mm: f64,
    /// Extent across the belt (mm).
    pub width_z_mm: f64,
}

impl Default for PalletParams {
    fn default() -> Self {
        Self {
            bench_x: -620.0,
            centre_y: 0.0,
            centre_z: 1000.0,
            length_y_mm: 600.0,
            width_z_mm: 1000.0,
        }
    }
}

/// How survey views overlap (the camera is `serra_vision`'s camera model).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SurveyParams {
    /// Overlap between neighbouring views, as a fraction of the view.
    pub overlap_frac: f64,
    /// A view's core also keeps this far (mm at the bench) from the image
    /// border, so that every stem inside some core has its whole canopy in
    /// that view: the canopy radius of the largest plants, plus a margin.
    /// A plant seen only cut by the borders is placed from part of its
    /// canopy, and 20-40 mm off. 0 keeps only `overlap_frac`.
    pub whole_plant_mm: f64,
    /// Dwell per view to grab a frame (ms).
    pub grab_ms: f64,
}

impl Default for SurveyParams {
    fn default() -> Self {
        Self {
            overlap_frac: 0.2,
            whole_plant_mm: 130.0,
            grab_ms: 100.0,
        }
    }
}

/// All planning parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct PlanParams {
    /// Clearance margins.
    pub clearance: ClearanceParams,
    /// Spraying.
    pub spray: SprayParams,
    /// Fertiliser dose rules.
    pub fertilise: FertiliseParams,
    /// Dispenser calibration.
    pub dispenser: DispenserParams,
    /// Order search.
    pub order: OrderParams,
    /// Per-axis limits of the move-time model, in command space.
    pub limits: LimitsParams,
    /// Home/park position of the tool-centre point (mm); default: straight
    /// up over the near edge of the pallet.
    pub home: Option<Position>,
    /// The pallet's place on the conveyor.
    pub pallet: PalletParams,
    /// The survey camera.
    pub survey: SurveyParams,
}

impl PlanParams {
    /// Read and validate a params file.
    pub fn from_file(path: &Path) -> Result<Self, ParamsError> {
        let shown = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ParamsError::Read {
            path: shown.clone(),
            source,
        })?;
        Self::from_toml_str(&text, &shown)
    }

    /// Parse and validate params; `path` names the source in errors.
    pub fn from_toml_str(text: &str, path: &str) -> Result<Self, ParamsError> {
        let p: PlanParams = toml::from_str(text).map_err(|e| ParamsError::Parse {
            path: path.to_string(),
            message: e.to_string(),
        })?;
        p.validate(path)?;
        Ok(p)
    }

    /// Check every value, naming the field.
    pub fn validate(&self, path: &str) -> Result<(), ParamsError> {
        let bad = |field: &str, reason: String| ParamsError::Invalid {
            path: path.to_string(),
            field: field.to_string(),
            reason,
        };
        let nonneg = |field: &str, v: f64| -> Result<(), ParamsError> {
            if !v.is_finite() || v < 0.0 {
                return Err(bad(field, format!("must be a finite number >= 0, got {v}")));
            }
            Ok(())
        };
        let pos = |field: &str, v: f64| -> Result<(), ParamsError> {
            if !v.is_finite() || v <= 0.0 {
                return Err(bad(field, format!("must be a finite number > 0, got {v}")));
            }
            Ok(())
        };
        nonneg("clearance.margin_mm", self.clearance.margin_mm)?;
        nonneg("clearance.pot_margin_mm", self.clearance.pot_margin_mm)?;
        let s = &self.spray;
        if s.azimuths == 0 || s.azimuths > 64 {
            return Err(bad(
                "spray.azimuths",
                format!("must be 1..=64, got {}", s.azimuths),
            ));
        }
        nonneg("spray.pulse_ms", s.pulse_ms)?;
        nonneg("spray.flow_ml_s", s.flow_ml_s)?;
        nonneg("spray.valve_ms", s.valve_ms)?;
        if let Some(h) = s.under_leaf_mm {
            pos("spray.under_leaf_mm", h)?;
        }
        if !(s.under_leaf_frac > 0.0 && s.under_leaf_frac < 1.0) {
            return Err(bad(
                "spray.under_leaf_frac",
                format!("must lie in (0, 1), got {}", s.under_leaf_frac),
            ));
        }
        pos("spray.min_above_rim_mm", s.min_above_rim_mm)?;
        pos("spray.entry_margin_mm", s.entry_margin_mm)?;
        if !(s.ring_frac > 0.0 && s.ring_frac <= 1.5) {
            return Err(bad(
                "spray.ring_frac",
                format!("must lie in (0, 1.5], got {}", s.ring_frac),
            ));
        }
        pos("spray.min_ring_mm", s.min_ring_mm)?;
        if s.directions < 4 || s.directions > 360 {
            return Err(bad(
                "spray.directions",
                format!("must be 4..=360, got {}", s.directions),
            ));
        }
        if s.candidates == 0 || s.candidates > 8 {
            return Err(bad(
                "spray.candidates",
                format!("must be 1..=8, got {}", s.candidates),
            ));
        }
        let f = &self.fertilise;
        nonneg("fertilise.grams", f.grams)?;
        nonneg("fertilise.grams_per_dm2", f.grams_per_dm2)?;
        nonneg("fertilise.grams_per_litre", f.grams_per_litre)?;
        if !(f.pot_fill > 0.0 && f.pot_fill <= 1.0) {
            return Err(bad(
                "fertilise.pot_fill",
                format!("must lie in (0, 1], got {}", f.pot_fill),
            ));
        }
        for (id, g) in &f.overrides {
            nonneg(&format!("fertilise.overrides.{id}"), *g)?;
        }
        pos("fertilise.dose_height_mm", f.dose_height_mm)?;
        nonneg("fertilise.rim_inset_mm", f.rim_inset_mm)?;
        nonneg("fertilise.position_sigmas", f.position_sigmas)?;
        nonneg("fertilise.gap_halfwidth_deg", f.gap_halfwidth_deg)?;
        let d = &self.dispenser;
        pos("dispenser.grams_per_cell", d.grams_per_cell)?;
        if d.cells_per_turn == 0 {
            return Err(bad("dispenser.cells_per_turn", "must be >= 1".into()));
        }
        if d.steps_per_turn == 0 {
            return Err(bad("dispenser.steps_per_turn", "must be >= 1".into()));
        }
        pos("dispenser.step_rate_hz", d.step_rate_hz)?;
        nonneg("dispenser.settle_ms", d.settle_ms)?;
        nonneg("order.kicks_per_plant", self.order.kicks_per_plant)?;
        if self.order.neighbours < 2 {
            return Err(bad("order.neighbours", "must be >= 2".into()));
        }
        for (name, arr) in [
            ("limits.v_max", self.limits.v_max),
            ("limits.a_max", self.limits.a_max),
            ("limits.j_max", self.limits.j_max),
        ] {
            for (i, v) in arr.iter().enumerate() {
                pos(&format!("{name}[{i}]"), *v)?;
            }
        }
        if let Some(h) = &self.home {
            if !h.is_finite() {
                return Err(bad("home", "not finite".into()));
            }
        }
        let p = &self.pallet;
        for (n, v) in [
            ("pallet.bench_x", p.bench_x),
            ("pallet.centre_y", p.centre_y),
            ("pallet.centre_z", p.centre_z),
        ] {
            if !v.is_finite() {
                return Err(bad(n, format!("{v} is not finite")));
            }
        }
        pos("pallet.length_y_mm", p.length_y_mm)?;
        pos("pallet.width_z_mm", p.width_z_mm)?;
        let v = &self.survey;
        if !(0.0..0.9).contains(&v.overlap_frac) {
            return Err(bad(
                "survey.overlap_frac",
                format!("must lie in [0, 0.9), got {}", v.overlap_frac),
            ));
        }
        nonneg("survey.whole_plant_mm", v.whole_plant_mm)?;
        nonneg("survey.grab_ms", v.grab_ms)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn kicks_grow_with_the_pallet_between_the_bounds() {
        let o = OrderParams::default();
        assert_eq!(o.kicks(0), 2000);
        assert_eq!(o.kicks(12), 2000);
        assert_eq!(o.kicks(1000), 2000);
        assert_eq!(o.kicks(3000), 3000);
        assert_eq!(o.kicks(10_000), 10_000);
        assert_eq!(o.kicks(1_000_000), 20_000);
        // The cap wins over the floor.
        let capped = OrderParams {
            max_kicks: 200,
            ..o.clone()
        };
        assert_eq!(capped.kicks(5000), 200);
        let none = OrderParams {
            kicks_per_plant: 0.0,
            ..o
        };
        assert_eq!(none.kicks(5000), 2000);
    }

    use super::*;

    #[test]
    fn empty_file_is_the_defaults() {
        let p = PlanParams::from_toml_str("", "p.toml").unwrap();
        assert_eq!(p, PlanParams::default());
    }

    #[test]
    fn unknown_field_is_named() {
        let err = PlanParams::from_toml_str("[spray]\nazimuth = 3\n", "p.toml")
            .unwrap_err()
            .to_string();
        assert!(err.contains("p.toml") && err.contains("azimuth"), "{err}");
    }

    #[test]
    fn bad_value_is_named() {
        let err = PlanParams::from_toml_str("[spray]\nazimuths = 0\n", "p.toml")
            .unwrap_err()
            .to_string();
        assert!(err.contains("spray.azimuths"), "{err}");
        let err = PlanParams::from_toml_str("[dispenser]\ngrams_per_cell = -1.0\n", "p.toml")
            .unwrap_err()
            .to_string();
        assert!(err.contains("dispenser.grams_per_cell"), "{err}");
    }

    #[test]
    fn dose_rules_and_overrides_parse() {
        let p = PlanParams::from_toml_str(
            "[fertilise]\nrule = \"pot_volume\"\ngrams_per_litre = 3.0\n[fertilise.overrides]\n\"P1-02\" = 7.5\n",
            "p.toml",
        )
        .unwrap();
        assert_eq!(p.fertilise.rule, DoseRule::PotVolume);
        assert_eq!(p.fertilise.overrides.get("P1-02"), Some(&7.5));
    }
}
