//! Spraying under the leaves, per plant (the paper's cyclamen task): pests
//! live under the leaves, so the nozzle goes in below them.
//!
//! For each candidate entry azimuth phi (the map's free directions first,
//! then `spray.directions` evenly spaced ones):
//!
//! 1. the entry point E sits `entry_margin_mm` outside the plant's own
//!    canopy edge, in direction phi; it must lie outside every other
//!    plant's inflated canopy footprint and pot, so that the straight
//!    vertical descent at E is outside every canopy;
//! 2. the under-leaf height is `under_leaf_mm` (or `under_leaf_frac` of the
//!    canopy height) above the rim, at least `min_above_rim_mm`, and below
//!    the canopy top;
//! 3. a straight horizontal insertion from E to the spray ring (radius
//!    `ring_frac` of the pot radius, pulled in where a neighbour's canopy
//!    overhangs, never below `min_ring_mm`), clear of every other plant;
//! 4. K spray points (`spray.azimuths`) around the stem starting at phi,
//!    visited around the ring (arc steps of at most 90 deg), each a `spray`
//!    waypoint where the valve opens for `pulse_ms`;
//! 5. the retreat closes the ring back to the first spray point and leaves
//!    along the entry path to E.
//!
//! Every waypoint goes through the inverse kinematics (inside the command
//! box); E is also checked at the plant's canopy top plus margin, so the
//! whole column up to the transit height is reachable (u3 is linear in x).
//! The approach and exit column tops are added by the tour (their height
//! depends on the neighbours in the tour).

use serra_motion::kinematics::Position;
use serra_vision::plant_map::MappedPlant;

use crate::clearance::Yz;
use crate::params::SprayParams;
use crate::visit::{angle_between, wrap_deg, Action, Candidate, Cell, Phase, Waypoint};

/// Candidate spray visits of plant `index`, best first, or why there is none.
pub fn candidates(
    cell: &Cell<'_>,
    plant: &MappedPlant,
    index: usize,
    sp: &SprayParams,
) -> Result<Vec<Candidate>, String> {
    let c = Yz::new(plant.position.y, plant.position.z);
    let rim_x = plant.position.x;
    let margin = cell.clearance.margin;
    let top_x = rim_x + plant.canopy_height_mm;
    if top_x + margin > cell.top_reach_x() {
        return Err(format!(
            "canopy top x = {top_x:.1} mm plus margin is above the tool's highest reach x = {:.1} mm",
            cell.top_reach_x()
        ));
    }
    let above_rim = sp
        .under_leaf_mm
        .unwrap_or(sp.under_leaf_frac * plant.canopy_height_mm)
        .max(sp.min_above_rim_mm);
    if above_rim >= plant.canopy_height_mm - 1.0 {
        return Err(format!(
            "canopy {:.1} mm high leaves no room under the leaves at {above_rim:.1} mm above the rim",
            plant.canopy_height_mm
        ));
    }
    let x_ul = rim_x + above_rim;
    let ring0 = (sp.ring_frac * plant.pot_radius_mm).min(plant.canopy_radius_mm - 1.0);
    if ring0 < sp.min_ring_mm {
        return Err(format!(
            "spray ring {ring0:.1} mm is below spray.min_ring_mm = {} mm",
            sp.min_ring_mm
        ));
    }
    // The map's free directions are where the leaves leave room: use them
    // when any works; the even ring of `spray.directions` only as a fall-back.
    let free: Vec<f64> = plant
        .free_directions_deg
        .iter()
        .map(|d| wrap_deg(*d))
        .collect();
    let ring: Vec<f64> = (0..sp.directions)
        .map(|k| k as f64 * 360.0 / sp.directions as f64)
        .collect();
    let mut out = Vec::new();
    let mut first_err: Option<String> = None;
    for (dirs, is_free) in [(free, true), (ring, false)] {
        // Spread the tries around the stem and stop once there is a fair
        // choice (twice `spray.candidates`) for the tour's direction DP.
        let n = dirs.len();
        let stride = if n > 4 { (n / 4) | 1 } else { 1 };
        let stride = if n % stride == 0 && stride > 1 {
            stride + 2
        } else {
            stride
        };
        let mut tried = vec![false; n];
        let mut order = Vec::with_capacity(n);
        let mut k = 0;
        for _ in 0..n {
            while tried[k % n] {
                k += 1;
            }
            tried[k % n] = true;
            order.push(dirs[k % n]);
            k += stride;
        }
        for phi in order {
            if out.len() >= 2 * sp.candidates {
                break;
            }
            match candidate(cell, plant, index, sp, c, x_ul, top_x, ring0, phi, is_free) {
                Ok(cand) => out.push(cand),
                Err(e) => {
                    first_err.get_or_insert(e);
                }
            }
        }
        if !out.is_empty() {
            break;
        }
    }
    if out.is_empty() {
        return Err(format!(
            "no clear, reachable entry among {} directions (e.g. {})",
            sp.directions + plant.free_directions_deg.len(),
            first_err.unwrap_or_default()
        ));
    }
    Ok(select(out, sp.candidates))
}

/// Rank candidates (free directions first, then by margin to the nearest
/// other canopy, capped at 40 mm, then by inner time) and keep `n`
/// that are at least 30 deg apart.
pub fn select(mut all: Vec<Candidate>, n: usize) -> Vec<Candidate> {
    let score = |c: &Candidate| {
        (if c.from_free_direction { 1000.0 } else { 0.0 }) + c.margin_mm.min(40.0) - c.inner_s()
    };
    all.sort_by(|a, b| score(b).total_cmp(&score(a)));
    let mut kept: Vec<Candidate> = Vec::new();
    for c in all {
        if kept.len() >= n {
            break;
        }
        if kept
            .iter()
            .all(|k| angle_between(k.direction_deg, c.direction_deg) >= 30.0)
        {
            kept.push(c);
        }
    }
    kept
}

#[allow(clippy::too_many_arguments)]
fn candidate(
    cell: &Cell<'_>,
    plant: &MappedPlant,
    index: usize,
    sp: &SprayParams,
    c: Yz,
    x_ul: f64,
    top_x: f64,
    ring0: f64,
    phi: f64,
    free: bool,
) -> Result<Candidate, String> {
    let cl = cell.clearance;
    let name = |i: usize| format!("plant #{i}");
    let e = c.offset(
        Yz::azimuth(phi),
        plant.canopy_radius_mm + sp.entry_margin_mm,
    );
    if let Some(j) = cl.point_conflict(e, x_ul, Some(index)) {
        return Err(format!(
            "entry at {phi:.0} deg is inside the canopy of {}",
            name(j)
        ));
    }
    let at = |p: Yz, x: f64| Position::new(x, p.y, p.z);
    // The column must be reachable from the bottom to above the canopy.
    // One IK for the bottom; the top shares its u1, u2 (the column check
    // reports first, as when both went through the IK).
    let bottom = cell.waypoint(at(e, x_ul), Action::Move, Phase::Descend);
    let top = match &bottom {
        Ok(b) => cell.waypoint_on_column(b, top_x + cl.margin, Action::Move, Phase::Approach),
        Err(_) => cell.waypoint(at(e, top_x + cl.margin), Action::Move, Phase::Approach),
    };
    top.map_err(|err| format!("entry column at {phi:.0} deg unreachable: {err}"))?;
    let mut inner =
        vec![bottom.map_err(|err| format!("entry at {phi:.0} deg unreachable: {err}"))?];
    // Spray ring points, each pulled in to clear overhanging neighbours.
    let k = sp.azimuths;
    let mut ring_pts = Vec::with_capacity(k);
    for m in 0..k {
        let psi = phi + m as f64 * 360.0 / k as f64;
        let d = Yz::azimuth(psi);
        let mut rho = ring0;
        while cl
            .point_conflict(c.offset(d, rho), x_ul, Some(index))
            .is_some()
        {
            rho -= 2.0;
            if rho < sp.min_ring_mm {
                return Err(format!(
                    "spray point at {:.0} deg lies under a neighbour's canopy even at {} mm from the stem",
                    wrap_deg(psi),
                    sp.min_ring_mm
                ));
            }
        }
        ring_pts.push((psi, c.offset(d, rho)));
    }
    // Insertion: E to the first spray point.
    if let Some(j) = cl.segment_conflict(e, ring_pts[0].1, x_ul, Some(index)) {
        return Err(format!("insertion at {phi:.0} deg runs into {}", name(j)));
    }
    let mut path: Vec<(Yz, Action)> = Vec::new();
    let step_deg = 360.0 / k as f64;
    let sub = (step_deg / 90.0).ceil().max(1.0) as usize;
    for m in 0..k {
        path.push((ring_pts[m].1, Action::Spray));
        if k > 1 {
            // Arc to the next spray point (closing the ring after the last).
            let (psi0, p0) = ring_pts[m];
            let (_, p1) = ring_pts[(m + 1) % k];
            let (r0, r1) = (p0.dist(c), p1.dist(c));
            for s in 1..sub {
                let t = s as f64 / sub as f64;
                let psi = psi0 + t * step_deg;
                let mut rho = r0 + t * (r1 - r0);
                while cl
                    .point_conflict(c.offset(Yz::azimuth(psi), rho), x_ul, Some(index))
                    .is_some()
                {
                    rho -= 2.0;
                    if rho < sp.min_ring_mm {
                        return Err(format!(
                            "ring arc at {psi:.0} deg under a neighbour's canopy"
                        ));
                    }
                }
                path.push((c.offset(Yz::azimuth(psi), rho), Action::Move));
            }
        }
    }
    if k > 1 {
        path.push((ring_pts[0].1, Action::Move));
    }
    for w in path.windows(2) {
        if let Some(j) = cl.segment_conflict(w[0].0, w[1].0, x_ul, Some(index)) {
            return Err(format!("spray ring at {phi:.0} deg runs into {}", name(j)));
        }
    }
    let n_path = path.len();
    for (i, (p, action)) in path.into_iter().enumerate() {
        let phase = if i + 1 == n_path && n_path > 1 && action == Action::Move {
            Phase::Retreat
        } else {
            Phase::Work
        };
        // The ring closes on its first point: same place, same commands.
        let mut w = match inner.get(1).filter(|f| i > 0 && f.position == at(p, x_ul)) {
            Some(f) => Waypoint {
                action,
                phase,
                pulse_ms: None,
                ..f.clone()
            },
            None => cell
                .waypoint(at(p, x_ul), action, phase)
                .map_err(|err| format!("spray point unreachable: {err}"))?,
        };
        if action == Action::Spray {
            w.pulse_ms = Some(sp.pulse_ms);
        }
        inner.push(w);
    }
    let mut back: Waypoint = inner[0].clone();
    back.phase = Phase::Retreat;
    inner.push(back);
    let inner_move_s = cell.path_s(&inner);
    let dwell_s = k as f64 * (sp.pulse_ms + sp.valve_ms) / 1000.0;
    // Margin of E to the nearest other canopy footprint.
    let margin_mm = cl
        .near(e, 2.0 * plant.canopy_radius_mm + 40.0)
        .into_iter()
        .filter(|&j| j != index)
        .map(|j| {
            let o = &cl.obstacles[j];
            e.dist(o.centre) - o.inflated_r
        })
        .fold(40.0, f64::min);
    let column_u = [inner[0].commands[0], inner[0].commands[1]];
    Ok(Candidate {
        direction_deg: wrap_deg(phi),
        column: e,
        column_u,
        low_x: x_ul,
        inner,
        inner_move_s,
        dwell_s,
        margin_mm,
        from_free_direction: free,
    })
}

/// Spray volume of one visit (ml): K pulses at the nozzle flow.
pub fn volume_ml(sp: &SprayParams) -> f64 {
    sp.azimuths as f64 * sp.pulse_ms / 1000.0 * sp.flow_ml_s
}
