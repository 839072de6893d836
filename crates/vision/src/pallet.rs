//! The pallets the cell handles: how each holds its pots.
//!
//! Greenhouse pallets are made to a few patterns, and the cell is told
//! which it handles. Each pattern is a lattice of pot places in the base
//! frame's horizontal plane; seen from the camera at a known pose it is a
//! lattice in the image whose basis is known before any pot is seen (see
//! [`PotGrid::basis_px`]), so that under closed canopies, where few rims
//! show, a handful of stems placed from their canopies fix the frame's
//! grid by its origin alone. The renderer lays its pallets out from the
//! same patterns.

use nalgebra::{Matrix3, Vector3};
use serra_motion::kinematics::Position;

use crate::camera_model::CameraView;

/// A pallet's pot grid: places at `origin + i a + j b`, with the basis in
/// the base frame's horizontal plane (mm, along base y and base z).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PotGrid {
    /// The pattern's name.
    pub name: &'static str,
    /// First basis vector (y, z) mm.
    pub a_mm: [f64; 2],
    /// Second basis vector (y, z) mm.
    pub b_mm: [f64; 2],
}

/// Square places 180 mm apart (the usual pallet).
pub const SQUARE_180: PotGrid = PotGrid {
    name: "square-180",
    a_mm: [180.0, 0.0],
    b_mm: [0.0, 180.0],
};

/// Square places 176 mm apart (the pallet for large plants).
pub const SQUARE_176: PotGrid = PotGrid {
    name: "square-176",
    a_mm: [176.0, 0.0],
    b_mm: [0.0, 176.0],
};

/// Rows 140 mm apart, places 160 mm apart along a row, every other row
/// shifted by half a place.
pub const OFFSET_ROWS_140_160: PotGrid = PotGrid {
    name: "offset-rows-140x160",
    a_mm: [140.0, 80.0],
    b_mm: [0.0, 160.0],
};

/// The patterns the cell handles unless told otherwise.
pub const POT_GRIDS: [PotGrid; 3] = [SQUARE_180, SQUARE_176, OFFSET_ROWS_140_160];

/// A pallet pattern that cannot be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PalletError {
    /// Neither a known name nor a pattern.
    #[error(
        "pallet pattern {0:?}: expected one of square-180, square-176, offset-rows-140x160, \
         square:PITCH_MM, rows:ROW_MMxPLACE_MM or none"
    )]
    Unknown(String),
    /// A pattern with a spacing that is no spacing, or `none` beside
    /// other patterns.
    #[error("pallet pattern {spec:?}: {reason}")]
    Invalid {
        /// The pattern as given.
        spec: String,
        /// What is wrong.
        reason: String,
    },
}

/// Spacings a pallet pattern may have (mm): from pots touching at 20 mm to
/// two metres.
const SPACING_MM: std::ops::RangeInclusive<f64> = 20.0..=2000.0;

impl PotGrid {
    /// A square pattern of places `pitch` mm apart.
    pub fn square(pitch: f64) -> Self {
        PotGrid {
            name: "square",
            a_mm: [pitch, 0.0],
            b_mm: [0.0, pitch],
        }
    }

    /// Rows `row` mm apart, places `place` mm apart along a row, every
    /// other row shifted by half a place.
    pub fn offset_rows(row: f64, place: f64) -> Self {
        PotGrid {
            name: "offset-rows",
            a_mm: [row, 0.5 * place],
            b_mm: [0.0, place],
        }
    }

    /// The patterns named by `specs` (see [`PalletError::Unknown`] for the
    /// forms): the cell's usual ones ([`POT_GRIDS`]) when `specs` is empty,
    /// none for `none`.
    pub fn parse_all(specs: &[String]) -> Result<Vec<PotGrid>, PalletError> {
        if specs.is_empty() {
            return Ok(POT_GRIDS.to_vec());
        }
        let mut out = Vec::new();
        for spec in specs {
            let t = spec.trim();
            if t == "none" {
                if specs.len() > 1 {
                    return Err(PalletError::Invalid {
                        spec: spec.clone(),
                        reason: "none cannot be given with other patterns".into(),
                    });
                }
                return Ok(Vec::new());
            }
            out.push(Self::parse(t).map_err(|e| match e {
                PalletError::Unknown(_) => PalletError::Unknown(spec.clone()),
                other => other,
            })?);
        }
        Ok(out)
    }

    fn parse(t: &str) -> Result<PotGrid, PalletError> {
        if let Some(g) = POT_GRIDS.iter().find(|g| g.name == t) {
            return Ok(*g);
        }
        let spacing = |v: &str| -> Result<f64, PalletError> {
            let x: f64 = v.trim().parse().map_err(|_| PalletError::Invalid {
                spec: t.to_string(),
                reason: format!("{v:?} is not a number of millimetres"),
            })?;
            if !SPACING_MM.contains(&x) {
                return Err(PalletError::Invalid {
                    spec: t.to_string(),
                    reason: format!(
                        "{x} mm is outside {}-{} mm",
                        SPACING_MM.start(),
                        SPACING_MM.end()
                    ),
                });
            }
            Ok(x)
        };
        if let Some(p) = t.strip_prefix("square:") {
            return Ok(PotGrid::square(spacing(p)?));
        }
        if let Some(rp) = t.strip_prefix("rows:") {
            let (r, p) = rp
                .split_once('x')
                .ok_or_else(|| PalletError::Unknown(t.to_string()))?;
            return Ok(PotGrid::offset_rows(spacing(r)?, spacing(p)?));
        }
        Err(PalletError::Unknown(t.to_string()))
    }

    /// The grid's basis in the image of `view` (px), for places on the
    /// horizontal plane `x = plane_x`: the least-squares affine lattice
    /// through the images of the places about the one under the image
    /// centre that fall in the frame (lens distortion and perspective make
    /// the image of a grid only nearly a lattice; at the centre alone the
    /// basis came out 2-3 % longer than the lattice through a frame's pots).
    /// `None` when too few places are imaged.
    pub fn basis_px(&self, view: &CameraView, plane_x: f64) -> Option<[[f64; 2]; 2]> {
        let i = &view.model.intrinsics;
        let (w, h) = (f64::from(i.width), f64::from(i.height));
        let c = view.pixel_to_plane([i.cx, i.cy], plane_x)?;
        let mut ata = Matrix3::<f64>::zeros();
        let (mut atu, mut atv) = (Vector3::<f64>::zeros(), Vector3::<f64>::zeros());
        let mut n = 0;
        for gi in -PLACES..=PLACES {
            for gj in -PLACES..=PLACES {
                let (fi, fj) = (f64::from(gi), f64::from(gj));
                let d = [
                    fi * self.a_mm[0] + fj * self.b_mm[0],
                    fi * self.a_mm[1] + fj * self.b_mm[1],
                ];
                let Some(q) = view.project(&Position::new(c.x, c.y + d[0], c.z + d[1])) else {
                    continue;
                };
                if !((0.0..w).contains(&q[0]) && (0.0..h).contains(&q[1])) {
                    continue;
                }
                let row = Vector3::new(1.0, fi, fj);
                ata += row * row.transpose();
                atu += row * q[0];
                atv += row * q[1];
                n += 1;
            }
        }
        if n < 4 {
            return None;
        }
        let inv = ata.try_inverse()?;
        let (su, sv) = (inv * atu, inv * atv);
        Some([[su[1], sv[1]], [su[2], sv[2]]])
    }
}

/// Places each way from the centre's that [`PotGrid::basis_px`] projects.
const PLACES: i32 = 6;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera_model::CameraModel;
    use serra_motion::RobotModel;

    #[test]
    fn patterns_are_read_by_name_and_by_spacing_and_bad_ones_are_named() {
        assert_eq!(PotGrid::parse_all(&[]).unwrap(), POT_GRIDS.to_vec());
        let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
        assert!(PotGrid::parse_all(&s(&["none"])).unwrap().is_empty());
        let got = PotGrid::parse_all(&s(&["square-176", "square:200", "rows:140x160"])).unwrap();
        assert_eq!(got[0], SQUARE_176);
        assert_eq!(got[1].a_mm, [200.0, 0.0]);
        assert_eq!(got[2].a_mm, OFFSET_ROWS_140_160.a_mm);
        assert_eq!(got[2].b_mm, OFFSET_ROWS_140_160.b_mm);
        for bad in [
            "hexagonal",
            "square:",
            "square:abc",
            "square:5",
            "rows:140",
            "rows:140xNaN",
        ] {
            let e = PotGrid::parse_all(&s(&[bad])).unwrap_err().to_string();
            assert!(e.contains(bad), "{bad}: {e}");
        }
        assert!(PotGrid::parse_all(&s(&["none", "square-180"])).is_err());
    }

    #[test]
    fn a_square_grid_seen_from_above_is_a_square_of_its_pitch_in_pixels() {
        let robot = RobotModel::nominal();
        let cam = CameraModel::nominal();
        let view = cam
            .view_for_commands(&robot, [20.0, 19.0, 0.0])
            .expect("a view");
        let rim_x = -510.0;
        let [a, b] = SQUARE_180.basis_px(&view, rim_x).expect("a basis");
        // Shorter than at the centre (barrel distortion), by a few percent.
        let px = 180.0 / view.mm_per_px(rim_x);
        let (la, lb) = (a[0].hypot(a[1]), b[0].hypot(b[1]));
        assert!((0.95..1.0).contains(&(la / px)), "{la} vs {px}");
        assert!((lb / la - 1.0).abs() < 0.01, "{lb} vs {la}");
        let cos = (a[0] * b[0] + a[1] * b[1]) / (la * lb);
        assert!(cos.abs() < 0.01, "cos {cos}");
    }
}
