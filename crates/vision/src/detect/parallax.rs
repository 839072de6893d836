//! Canopy parallax: from the canopy's image centre back to the stem point.
//!
//! The camera looks straight down from a finite height, so everything
//! above the rim plane is imaged farther from the principal point than the
//! rim itself. A canopy whose leaves sit at a mean height `h` above a rim at
//! depth `Z` is magnified about the principal point `pp` by `Z / (Z - h)`:
//!
//! ```text
//! c - pp = (1 + k) (s - pp),   k = h / (Z - h)
//! ```
//!
//! where `c` is the canopy's image centre and `s` the stem (pot centre) in
//! the image. On the fixtures this is the largest single error of a
//! canopy-based centre (about 11 % of the distance to the principal point,
//! 22 px median), far larger than the canopy's own lean.
//!
//! `k` is estimated per frame from the plants whose rim was fitted (their
//! stem is known, so each gives one `k`), with a prior for frames with too
//! few rims.

use crate::camera_model::CameraView;

/// Mean height of a cyclamen's leaves above its rim (mm), for the parallax
/// prior: about two thirds of a 100 mm canopy (fitted on the rendered
/// fixtures: k = 0.109 at a rim depth of about 660 mm).
pub const CANOPY_MEAN_HEIGHT_MM: f64 = 65.0;

/// The parallax `k` of leaves at a mean `h_mm` above a rim plane at
/// base-frame height `rim_x`, seen from `view`, and the nadir pixel (below
/// the optical centre) it is centred on; `None` when the camera is not
/// above the leaves.
pub fn prior_for_view(view: &CameraView, rim_x: f64, h_mm: f64) -> Option<(f64, [f64; 2])> {
    let c = view.centre();
    let z = c.x - rim_x;
    if !(h_mm.is_finite() && h_mm >= 0.0 && z > h_mm + 1.0) {
        return None;
    }
    let below = serra_motion::kinematics::Position { x: rim_x, ..c };
    let nadir = view.project_vec(&below.to_vector())?;
    Some((h_mm / (z - h_mm), nadir))
}

/// Set a detector's parallax prior and principal point from its view, and
/// the image bases of the `patterns` of the pallets the cell handles (see
/// [`crate::pallet`]; [`crate::pallet::POT_GRIDS`] unless told otherwise).
pub fn apply_view(
    p: &mut super::DetectParams,
    view: &CameraView,
    rim_x: f64,
    patterns: &[crate::pallet::PotGrid],
) {
    if let Some((k, nadir)) = prior_for_view(view, rim_x, CANOPY_MEAN_HEIGHT_MM) {
        p.canopy_parallax = k.clamp(0.0, 0.6);
        p.principal_point_px = Some(nadir);
    }
    p.pot_grid_bases_px = patterns
        .iter()
        .filter_map(|g| g.basis_px(view, rim_x))
        .collect();
}

/// The stem point of a canopy centred at `c`, for parallax `k` about `pp`.
pub fn toward_stem(c: [f64; 2], pp: [f64; 2], k: f64) -> [f64; 2] {
    let f = 1.0 / (1.0 + k);
    [pp[0] + (c[0] - pp[0]) * f, pp[1] + (c[1] - pp[1]) * f]
}

/// Where a point above stem `s` at parallax `k` about `pp` is imaged: the
/// inverse of [`toward_stem`].
pub fn from_stem(s: [f64; 2], pp: [f64; 2], k: f64) -> [f64; 2] {
    let f = 1.0 + k;
    [pp[0] + (s[0] - pp[0]) * f, pp[1] + (s[1] - pp[1]) * f]
}

/// One plant's parallax from its canopy centre `c` and its fitted stem `s`:
/// the least-squares `k` of `c - s = k (s - pp)`, or `None` when the stem is
/// too close to the principal point (`min_radial` px) for `k` to be seen.
pub fn sample(c: [f64; 2], s: [f64; 2], pp: [f64; 2], min_radial: f64) -> Option<f64> {
    let (rx, ry) = (s[0] - pp[0], s[1] - pp[1]);
    let r2 = rx * rx + ry * ry;
    if !(r2.is_finite() && r2 >= min_radial * min_radial && r2 > 0.0) {
        return None;
    }
    let k = ((c[0] - s[0]) * rx + (c[1] - s[1]) * ry) / r2;
    k.is_finite().then_some(k)
}

/// The frame's parallax: the median of the samples, clamped to `[0, 0.6]`;
/// `None` with fewer than `min_samples`.
pub fn estimate(samples: &[f64], min_samples: usize) -> Option<f64> {
    let mut v: Vec<f64> = samples.iter().copied().filter(|k| k.is_finite()).collect();
    if v.len() < min_samples.max(1) {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    let med = if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    };
    Some(med.clamp(0.0, 0.6))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn no_parallax_is_the_identity() {
        assert_eq!(toward_stem([10.0, 20.0], [400.0, 300.0], 0.0), [10.0, 20.0]);
    }

    #[test]
    fn the_principal_point_does_not_move() {
        assert_eq!(
            toward_stem([400.0, 300.0], [400.0, 300.0], 0.3),
            [400.0, 300.0]
        );
    }

    #[test]
    fn too_few_samples_give_no_estimate() {
        assert_eq!(estimate(&[0.1, 0.2], 3), None);
        assert_eq!(estimate(&[0.1, 0.2, 0.15], 3), Some(0.15));
        // Outliers do not move the median; the clamp bounds it.
        assert_eq!(estimate(&[0.1, 0.1, 9.0], 3), Some(0.1));
        assert_eq!(estimate(&[-1.0, -1.0, -1.0], 3), Some(0.0));
    }

    #[test]
    fn a_stem_at_the_principal_point_gives_no_sample() {
        assert_eq!(
            sample([410.0, 300.0], [401.0, 300.0], [400.0, 300.0], 50.0),
            None
        );
    }

    proptest! {
        /// Magnifying a stem by (1 + k) about pp ([`from_stem`]) and
        /// correcting returns it, and the sample recovers k.
        #[test]
        fn round_trip(sx in -500.0f64..1500.0, sy in -500.0f64..1500.0,
                      px in 0.0f64..1000.0, py in 0.0f64..1000.0, k in 0.0f64..0.5) {
            let (s, pp) = ([sx, sy], [px, py]);
            let c = [pp[0] + (1.0 + k) * (s[0] - pp[0]), pp[1] + (1.0 + k) * (s[1] - pp[1])];
            let up = from_stem(s, pp, k);
            prop_assert!((up[0] - c[0]).abs() < 1e-9 && (up[1] - c[1]).abs() < 1e-9);
            let back = toward_stem(c, pp, k);
            prop_assert!((back[0] - s[0]).abs() < 1e-6 && (back[1] - s[1]).abs() < 1e-6);
            if let Some(kk) = sample(c, s, pp, 20.0) {
                prop_assert!((kk - k).abs() < 1e-9);
            } else {
                prop_assert!((sx - px).hypot(sy - py) < 20.0);
            }
        }
    }
}
