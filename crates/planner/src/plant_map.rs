//! Plant maps from a scenario's true plants (for the simulated cell, the
//! tests and the benches), with free directions worked out from the
//! neighbours: the azimuths where the nozzle fits at the canopy edge
//! between the neighbouring canopies.

use serra_motion::scenario::Scenario;
use serra_vision::plant_map::{MappedPlant, PlantMap};

use crate::clearance::{Clearance, Yz};

/// The plant map of pallet `index` of a scenario, in place on the conveyor.
/// Empty pots go to `empty_pots`. Free directions are every 15 deg azimuth
/// where a point 15 mm outside the canopy edge is outside every other
/// canopy inflated by `margin_mm`.
pub fn from_scenario(s: &Scenario, index: usize, margin_mm: f64) -> PlantMap {
    let mut plants = Vec::new();
    let mut empty = Vec::new();
    for p in s.placed(index) {
        match &p.pot.plant {
            Some(pl) => plants.push(MappedPlant {
                id: p.pot.id.clone(),
                position: p.rim_centre,
                pot_radius_mm: p.pot.rim_radius_mm,
                canopy_radius_mm: pl.canopy_radius_mm,
                canopy_height_mm: pl.canopy_height_mm,
                free_directions_deg: Vec::new(),
                pallet: Some(p.pallet.to_string()),
                canopy_center: None,
                flowers: Some(pl.flowers),
                confidence: Some(1.0),
                views: None,
                position_sigma_mm: None,
            }),
            None => empty.push(p.rim_centre),
        }
    }
    set_free_directions(&mut plants, margin_mm);
    PlantMap {
        plants,
        empty_pots: empty,
    }
}

/// Fill `free_directions_deg` of every plant from its neighbours (a
/// spatial grid, so it scales to thousands of plants).
pub fn set_free_directions(plants: &mut [MappedPlant], margin_mm: f64) {
    let cl = Clearance::new(plants, margin_mm, 0.0);
    let reach = cl.obstacles.iter().map(|o| o.canopy_r).fold(0.0, f64::max);
    for (i, p) in plants.iter_mut().enumerate() {
        let o = cl.obstacles[i];
        let near: Vec<usize> = cl
            .near(o.centre, 2.0 * reach + 15.0 + margin_mm)
            .into_iter()
            .filter(|&j| j != i)
            .collect();
        p.free_directions_deg = (0..24)
            .map(|k| k as f64 * 15.0)
            .filter(|&a| {
                let e = o.centre.offset(Yz::azimuth(a), o.canopy_r + 15.0);
                near.iter().all(|&j| {
                    let q = &cl.obstacles[j];
                    e.dist(q.centre) >= q.canopy_r + margin_mm
                })
            })
            .collect();
    }
}
