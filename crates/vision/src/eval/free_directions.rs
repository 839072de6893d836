//! The free directions around a rim (where a nozzle can pass under the
//! leaves) scored against the ground truth's rim cover.
//!
//! The truth records, per 5 deg image sector about the true pot centre, how
//! much of the annulus 0.9-1.3 rim radii (the one the detector reads) the
//! rendered leaves, flowers, stalks and labels cover
//! ([`PlantTruth::rim_cover_pct`]). A sector is free when it is in view and
//! less than [`FREE_COVER_PCT`] covered, the detector's own rule
//! (`DetectParams::free_occupancy`). A reported direction is **blocked**
//! when its sector is not free (a nozzle lowered there would meet leaves):
//! the share not blocked is the precision that matters for spraying. The
//! truth's free runs are the runs of free sectors at least the detector's
//! smallest gap long; a run is **found** when a reported direction falls in
//! it.
//!
//! Per plant, what the planner meets: a plant is **served** when it is
//! given at least one direction and none blocked (the spray planner takes
//! any of them), **misled** when any is blocked. A plant given none falls
//! back to the planner's even ring of directions.

use crate::ground_truth::PlantTruth;

/// Cover (%) from which a sector is not free.
pub const FREE_COVER_PCT: u8 = 25;

/// One plant's free directions against its truth.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct FreeScore {
    /// Directions reported.
    pub reported: usize,
    /// Of them, in sectors that are not free.
    pub blocked: usize,
    /// The truth's free runs.
    pub true_runs: usize,
    /// Of them, holding a reported direction.
    pub runs_found: usize,
    /// Plants scored.
    pub plants: usize,
    /// Of them, with at least one true free run.
    pub plants_with_gap: usize,
    /// Of them, given at least one direction and none blocked.
    pub plants_served: usize,
    /// Of them, given a blocked direction.
    pub plants_misled: usize,
    /// Directions reported where the detector saw the rim.
    pub rim_seen_reported: usize,
    /// Of them, in sectors that are not free.
    pub rim_seen_blocked: usize,
}

impl FreeScore {
    /// This score with its directions counted as seen with the rim, when
    /// the detector says it saw it (`free_directions_rim_seen`).
    pub fn with_rim_seen(mut self, seen: bool) -> Self {
        if seen {
            self.rim_seen_reported = self.reported;
            self.rim_seen_blocked = self.blocked;
        }
        self
    }
}

impl std::ops::AddAssign for FreeScore {
    fn add_assign(&mut self, o: Self) {
        self.reported += o.reported;
        self.blocked += o.blocked;
        self.true_runs += o.true_runs;
        self.runs_found += o.runs_found;
        self.plants += o.plants;
        self.plants_with_gap += o.plants_with_gap;
        self.plants_served += o.plants_served;
        self.plants_misled += o.plants_misled;
        self.rim_seen_reported += o.rim_seen_reported;
        self.rim_seen_blocked += o.rim_seen_blocked;
    }
}

/// Whether a sector of this cover is free: in view and under
/// [`FREE_COVER_PCT`] covered.
fn is_free(cover: Option<u8>) -> bool {
    cover.is_some_and(|c| c < FREE_COVER_PCT)
}

/// The sector of image azimuth `deg` among `n`.
fn sector(deg: f64, n: usize) -> usize {
    ((deg.rem_euclid(360.0) / 360.0 * n as f64) as usize).min(n - 1)
}

/// The runs of free sectors as (first, last) indices (inclusive, may wrap),
/// each at least `min_gap_deg` long.
pub fn free_runs(cover: &[Option<u8>], min_gap_deg: f64) -> Vec<(usize, usize)> {
    let n = cover.len();
    if n == 0 {
        return Vec::new();
    }
    let free: Vec<bool> = cover.iter().map(|c| is_free(*c)).collect();
    let min_run = (min_gap_deg / (360.0 / n as f64)).ceil().max(1.0) as usize;
    crate::detect::measure::circular_runs(&free, min_run)
}

/// Whether sector `s` lies in the run `(first, last)`.
fn in_run(s: usize, (first, last): (usize, usize)) -> bool {
    if first <= last {
        (first..=last).contains(&s)
    } else {
        s >= first || s <= last
    }
}

/// Score the directions `found` (image azimuths, deg) of a plant against
/// its truth's rim `cover` (per sector, as [`PlantTruth::rim_cover_pct`]);
/// `None` without a cover (ground truth from before it was recorded, or a
/// rim wholly off the image).
pub fn score(cover: &[Option<u8>], found: &[f64], min_gap_deg: f64) -> Option<FreeScore> {
    if cover.is_empty() {
        return None;
    }
    let n = cover.len();
    let runs = free_runs(cover, min_gap_deg);
    let blocked = cover_at(cover, found)
        .iter()
        .filter(|c| !is_free(**c))
        .count();
    Some(FreeScore {
        reported: found.len(),
        blocked,
        true_runs: runs.len(),
        runs_found: runs
            .iter()
            .filter(|r| found.iter().any(|d| in_run(sector(*d, n), **r)))
            .count(),
        plants: 1,
        plants_with_gap: usize::from(!runs.is_empty()),
        plants_served: usize::from(!runs.is_empty() && !found.is_empty() && blocked == 0),
        plants_misled: usize::from(blocked > 0),
        ..Default::default()
    })
}

/// The truth's cover (%) at each of the directions `found` (`None` off the
/// image or without a recorded cover).
pub fn cover_at(cover: &[Option<u8>], found: &[f64]) -> Vec<Option<u8>> {
    if cover.is_empty() {
        return vec![None; found.len()];
    }
    found
        .iter()
        .map(|d| cover[sector(*d, cover.len())])
        .collect()
}

/// [`score`] for a true plant (`None` for an empty pot).
pub fn score_plant(t: &PlantTruth, found: &[f64], min_gap_deg: f64) -> Option<FreeScore> {
    if t.empty {
        return None;
    }
    score(&t.rim_cover_pct, found, min_gap_deg)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 72 sectors, covered 100 % from `from` to `to` deg (sector centres)
    /// and 0 % elsewhere, unknown over `unknown` deg.
    fn cover(from: f64, to: f64, unknown: Option<(f64, f64)>) -> Vec<Option<u8>> {
        (0..72)
            .map(|k| {
                let deg = (f64::from(k) + 0.5) * 5.0;
                if unknown.is_some_and(|(a, b)| deg >= a && deg <= b) {
                    None
                } else if deg >= from && deg <= to {
                    Some(100)
                } else {
                    Some(0)
                }
            })
            .collect()
    }

    #[test]
    fn a_direction_into_the_leaves_is_blocked_and_the_free_run_found() {
        let c = cover(0.0, 180.0, None);
        assert_eq!(free_runs(&c, 15.0), vec![(36, 71)]);
        let s = score(&c, &[270.0, 45.0], 15.0).unwrap();
        assert_eq!(
            s,
            FreeScore {
                reported: 2,
                blocked: 1,
                true_runs: 1,
                runs_found: 1,
                plants: 1,
                plants_with_gap: 1,
                plants_served: 0,
                plants_misled: 1,
                ..Default::default()
            }
        );
        let seen = s.with_rim_seen(true);
        assert_eq!((seen.rim_seen_reported, seen.rim_seen_blocked), (2, 1));
        assert_eq!(s.with_rim_seen(false).rim_seen_reported, 0);
        // The free direction alone serves the plant; none leaves it to the
        // planner's ring.
        let one = score(&c, &[270.0], 15.0).unwrap();
        assert_eq!((one.plants_served, one.plants_misled), (1, 0));
        let none = score(&c, &[], 15.0).unwrap();
        assert_eq!(
            (none.plants_with_gap, none.plants_served, none.plants_misled),
            (1, 0, 0)
        );
    }

    #[test]
    fn a_run_that_wraps_through_zero_is_one_run_and_short_gaps_are_none() {
        let c = cover(90.0, 270.0, None);
        let runs = free_runs(&c, 15.0);
        assert_eq!(runs.len(), 1, "{runs:?}");
        assert!(in_run(0, runs[0]) && in_run(71, runs[0]) && !in_run(36, runs[0]));
        assert_eq!(score(&c, &[5.0], 15.0).unwrap().blocked, 0);
        // A 10 deg gap is under the smallest gap.
        let narrow = cover(0.0, 349.0, None);
        assert!(free_runs(&narrow, 15.0).is_empty());
        assert_eq!(free_runs(&narrow, 10.0).len(), 1);
    }

    #[test]
    fn sectors_off_the_image_are_not_free() {
        let c = cover(0.0, 180.0, Some((180.0, 360.0)));
        assert!(free_runs(&c, 15.0).is_empty());
        assert_eq!(score(&c, &[270.0], 15.0).unwrap().blocked, 1);
        // All free: one run round the rim.
        assert_eq!(free_runs(&cover(-1.0, -1.0, None), 15.0), vec![(0, 71)]);
    }

    #[test]
    fn without_a_cover_nothing_is_scored() {
        assert_eq!(score(&[], &[0.0], 15.0), None);
        assert_eq!(cover_at(&[], &[0.0]), vec![None]);
    }

    #[test]
    fn the_cover_at_a_direction_is_its_sectors() {
        let c = cover(0.0, 180.0, None);
        assert_eq!(
            cover_at(&c, &[45.0, 270.0, 359.9]),
            vec![Some(100), Some(0), Some(0)]
        );
    }
}
