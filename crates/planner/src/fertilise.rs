//! Granular fertiliser, per plant: a dose in grams from the dose rule (or
//! the plant's override), turned into whole cells of the rotary vane
//! dispenser and into stepper steps from its calibration, and dispensed
//! over the soil, not the leaves.
//!
//! - `fixed`: `grams` per plant; `canopy_area`: `grams_per_dm2` x pi r^2 of
//!   the canopy; `pot_volume`: `grams_per_litre` x `pot_fill` x pi r^2 h of
//!   the pot, h from the bench (`pallet.bench_x`) to the rim.
//! - cells = round(grams / grams_per_cell); steps = round(cells x
//!   steps_per_turn / cells_per_turn); the dispensed mass is cells x
//!   grams_per_cell and its difference from the request is reported.
//! - Where: through a free direction near the rim (the dose point
//!   `rim_inset_mm` plus `position_sigmas` times the map's
//!   `position_sigma_mm` inside the rim on that azimuth), if a free direction
//!   leaves room clear of every neighbour; otherwise with the spout lowered
//!   at the centre. Either way the spout stops `dose_height_mm` above the
//!   rim and comes straight down and back up.

use serde::{Deserialize, Serialize};
use serra_motion::kinematics::Position;
use serra_vision::plant_map::MappedPlant;

use crate::clearance::Yz;
use crate::params::{DispenserParams, DoseRule, FertiliseParams};
use crate::visit::{wrap_deg, Action, Candidate, Cell, Phase};

/// The dose of one plant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Dose {
    /// Requested grams (rule or override).
    pub requested_g: f64,
    /// Whole dispenser cells.
    pub cells: u64,
    /// Stepper steps.
    pub steps: u64,
    /// Grams actually dispensed (cells x grams per cell).
    pub dose_g: f64,
    /// dose_g - requested_g (g).
    pub rounding_error_g: f64,
    /// Where the rule came from: `fixed`, `canopy_area`, `pot_volume` or `override`.
    pub rule: String,
    /// Time to dispense (s): steps at the step rate plus settling.
    pub dose_s: f64,
}

/// The requested grams for a plant and the rule's name.
pub fn requested_grams(plant: &MappedPlant, f: &FertiliseParams, bench_x: f64) -> (f64, String) {
    if let Some(g) = f.overrides.get(&plant.id) {
        return (*g, "override".into());
    }
    match f.rule {
        DoseRule::Fixed => (f.grams, "fixed".into()),
        DoseRule::CanopyArea => {
            let dm = plant.canopy_radius_mm / 100.0;
            (
                f.grams_per_dm2 * std::f64::consts::PI * dm * dm,
                "canopy_area".into(),
            )
        }
        DoseRule::PotVolume => {
            let r_dm = plant.pot_radius_mm / 100.0;
            let h_dm = ((plant.position.x - bench_x) / 100.0).max(0.0);
            let litres = f.pot_fill * std::f64::consts::PI * r_dm * r_dm * h_dm;
            (f.grams_per_litre * litres, "pot_volume".into())
        }
    }
}

/// Grams to cells and steps through the dispenser calibration.
pub fn dose(requested_g: f64, rule: String, d: &DispenserParams) -> Dose {
    let cells = (requested_g / d.grams_per_cell).round().max(0.0) as u64;
    let steps = ((cells as f64) * d.steps_per_turn as f64 / d.cells_per_turn as f64).round() as u64;
    let dose_g = cells as f64 * d.grams_per_cell;
    let dose_s = if steps > 0 {
        steps as f64 / d.step_rate_hz + d.settle_ms / 1000.0
    } else {
        0.0
    };
    Dose {
        requested_g,
        cells,
        steps,
        dose_g,
        rounding_error_g: dose_g - requested_g,
        rule,
        dose_s,
    }
}

/// Where a dose goes: through a canopy gap near the rim, or at the centre.
pub const SITE_GAP: &str = "rim_gap";
/// The spout lowered at the centre.
pub const SITE_CENTRE: &str = "centre";

/// Candidate dose visits of plant `index`, best first, or why there is none.
pub fn candidates(
    cell: &Cell<'_>,
    plant: &MappedPlant,
    index: usize,
    f: &FertiliseParams,
    dose: &Dose,
) -> Result<Vec<(Candidate, &'static str)>, String> {
    let cl = cell.clearance;
    let c = Yz::new(plant.position.y, plant.position.z);
    let top_x = plant.position.x + plant.canopy_height_mm;
    if top_x + cl.margin > cell.top_reach_x() {
        return Err(format!(
            "canopy top x = {top_x:.1} mm plus margin is above the tool's highest reach x = {:.1} mm",
            cell.top_reach_x()
        ));
    }
    let x_d = plant.position.x + f.dose_height_mm;
    // Over the soil whatever the map's error: `rim_inset_mm` plus
    // `position_sigmas` sigmas inside the rim, and no gap site at all when
    // that leaves less than a third of the radius (the centre then).
    let sigma = plant.position_sigma_mm.unwrap_or(0.0).max(0.0);
    let inset = plant.pot_radius_mm - f.rim_inset_mm - f.position_sigmas * sigma;
    let mut sites: Vec<(f64, Yz, &'static str)> = if inset >= plant.pot_radius_mm / 3.0 {
        plant
            .free_directions_deg
            .iter()
            .map(|d| (wrap_deg(*d), c.offset(Yz::azimuth(*d), inset), SITE_GAP))
            .collect()
    } else {
        Vec::new()
    };
    sites.push((0.0, c, SITE_CENTRE));
    let mut out = Vec::new();
    let mut last_err = String::new();
    for (phi, p, site) in sites {
        if let Some(j) = cl.point_conflict(p, x_d, Some(index)) {
            last_err = format!("dose point at {phi:.0} deg lies under the canopy of plant #{j}");
            continue;
        }
        if let Err(e) = cell.ik(&Position::new(top_x + cl.margin, p.y, p.z)) {
            last_err = format!("dose column unreachable: {e}");
            continue;
        }
        let w = match cell.waypoint(Position::new(x_d, p.y, p.z), Action::Dose, Phase::Work) {
            Ok(w) => w,
            Err(e) => {
                last_err = format!("dose point unreachable: {e}");
                continue;
            }
        };
        let column_u = [w.commands[0], w.commands[1]];
        out.push((
            Candidate {
                direction_deg: phi,
                column: p,
                column_u,
                low_x: x_d,
                inner: vec![w],
                inner_move_s: 0.0,
                dwell_s: dose.dose_s,
                margin_mm: 0.0,
                from_free_direction: site == SITE_GAP,
            },
            site,
        ));
        if out.len() >= 3 {
            break;
        }
    }
    if out.is_empty() {
        return Err(format!("no place to dose over the soil: {last_err}"));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grams_to_cells_to_steps() {
        let d = DispenserParams::default(); // 0.8 g/cell, 8 cells/turn, 200 steps/turn
        let x = dose(5.0, "fixed".into(), &d);
        assert_eq!(x.cells, 6);
        assert_eq!(x.steps, 150);
        assert!((x.dose_g - 4.8).abs() < 1e-12);
        assert!((x.rounding_error_g + 0.2).abs() < 1e-12);
        let z = dose(0.3, "fixed".into(), &d);
        assert_eq!((z.cells, z.steps), (0, 0));
        assert!((z.rounding_error_g + 0.3).abs() < 1e-12);
    }

    #[test]
    fn rules() {
        let mut p = serra_vision::plant_map::MappedPlant {
            id: "a".into(),
            position: Position::new(-500.0, 0.0, 900.0),
            pot_radius_mm: 100.0,
            canopy_radius_mm: 100.0,
            canopy_height_mm: 90.0,
            free_directions_deg: vec![],
            pallet: None,
            canopy_center: None,
            flowers: None,
            confidence: None,
            views: None,
            position_sigma_mm: None,
        };
        let mut f = FertiliseParams {
            rule: DoseRule::CanopyArea,
            grams_per_dm2: 2.0,
            ..Default::default()
        };
        let (g, _) = requested_grams(&p, &f, -600.0);
        assert!((g - 2.0 * std::f64::consts::PI).abs() < 1e-9);
        f.rule = DoseRule::PotVolume;
        f.pot_fill = 1.0;
        f.grams_per_litre = 1.0;
        let (g, _) = requested_grams(&p, &f, -600.0); // 1 dm radius, 1 dm high
        assert!((g - std::f64::consts::PI).abs() < 1e-9);
        f.overrides.insert("a".into(), 9.0);
        assert_eq!(requested_grams(&p, &f, -600.0), (9.0, "override".into()));
        p.id = "b".into();
        assert_eq!(requested_grams(&p, &f, -600.0).1, "pot_volume");
    }
}
