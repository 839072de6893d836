//! The paper's auxiliary two-wire measuring system (section 6): two wires
//! run from two known anchor points A1, A2 in the horizontal (y, z) plane
//! of the measuring frame to the end-effector; their lengths L1, L2 fix the
//! point as an intersection of two circles. The circles meet in two points,
//! mirror images across the line A1-A2; the one on the workspace's side of
//! that line is the measurement.
//!
//! With `d = |A2 - A1|`, `a = (L1^2 - L2^2 + d^2) / (2 d)` is the distance
//! from A1 along the anchor line to the foot of the chord and
//! `h = sqrt(L1^2 - a^2)` the half-chord, so
//! `P = A1 + a t +- h n` with `t` the unit vector from A1 to A2 and `n` the
//! normal `(-t_z, t_y)`.

use serde::{Deserialize, Serialize};

/// Why wire lengths give no point.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TwoWireError {
    /// The anchors coincide or are not finite.
    #[error("two-wire anchors {0}")]
    Anchors(String),
    /// The two circles do not meet.
    #[error("wire lengths l1 = {l1:.3} mm, l2 = {l2:.3} mm cannot both reach one point (anchors {d:.3} mm apart: need |l1 - l2| <= d <= l1 + l2)")]
    NoIntersection {
        /// Wire 1 length (mm).
        l1: f64,
        /// Wire 2 length (mm).
        l2: f64,
        /// Anchor distance (mm).
        d: f64,
    },
}

/// Two anchors, (y, z) mm each.
pub type AnchorPair = ([f64; 2], [f64; 2]);

/// The two anchors (y, z) in mm, and which side of the anchor line the
/// workspace lies on.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TwoWire {
    /// Anchor of wire 1, (y, z) mm.
    pub anchor1: [f64; 2],
    /// Anchor of wire 2, (y, z) mm.
    pub anchor2: [f64; 2],
    /// +1 when the workspace lies to the left of A1 -> A2 (the side of the
    /// normal n = (-t_z, t_y)), -1 to the right.
    pub side: f64,
}

impl TwoWire {
    /// Anchors with the side taken from a reference point known to lie in
    /// the workspace (for instance the nominal robot at mid-box).
    pub fn new(
        anchor1: [f64; 2],
        anchor2: [f64; 2],
        workspace_point: [f64; 2],
    ) -> Result<Self, TwoWireError> {
        if !anchor1.iter().chain(anchor2.iter()).all(|v| v.is_finite()) {
            return Err(TwoWireError::Anchors("must be finite numbers".into()));
        }
        let d = (anchor2[0] - anchor1[0]).hypot(anchor2[1] - anchor1[1]);
        if d < 1e-6 {
            return Err(TwoWireError::Anchors(format!(
                "coincide ({}, {}): they must be apart",
                anchor1[0], anchor1[1]
            )));
        }
        let mut tw = Self {
            anchor1,
            anchor2,
            side: 1.0,
        };
        let s = tw.side_of(workspace_point);
        if s.abs() < 1e-9 {
            return Err(TwoWireError::Anchors(format!(
                "line passes through the workspace reference point ({:.1}, {:.1}): place both anchors on one side of the workspace",
                workspace_point[0], workspace_point[1]
            )));
        }
        tw.side = s.signum();
        Ok(tw)
    }

    /// Signed distance of a point from the anchor line (positive to the left).
    pub fn side_of(&self, p: [f64; 2]) -> f64 {
        let (t, _) = self.frame();
        let v = [p[0] - self.anchor1[0], p[1] - self.anchor1[1]];
        t[0] * v[1] - t[1] * v[0]
    }

    fn frame(&self) -> ([f64; 2], f64) {
        let dy = self.anchor2[0] - self.anchor1[0];
        let dz = self.anchor2[1] - self.anchor1[1];
        let d = dy.hypot(dz);
        ([dy / d, dz / d], d)
    }

    /// The wire lengths to a point (y, z).
    pub fn lengths(&self, p: [f64; 2]) -> [f64; 2] {
        [
            (p[0] - self.anchor1[0]).hypot(p[1] - self.anchor1[1]),
            (p[0] - self.anchor2[0]).hypot(p[1] - self.anchor2[1]),
        ]
    }

    /// The point (y, z) from the wire lengths, on the workspace's side.
    pub fn point(&self, l1: f64, l2: f64) -> Result<[f64; 2], TwoWireError> {
        let (t, d) = self.frame();
        if !(l1.is_finite() && l2.is_finite()) || l1 < 0.0 || l2 < 0.0 {
            return Err(TwoWireError::NoIntersection { l1, l2, d });
        }
        let a = (l1 * l1 - l2 * l2 + d * d) / (2.0 * d);
        let h2 = l1 * l1 - a * a;
        // Allow round-off at tangency.
        if h2 < -1e-9 * l1.max(1.0) * l1.max(1.0) {
            return Err(TwoWireError::NoIntersection { l1, l2, d });
        }
        let h = h2.max(0.0).sqrt() * self.side;
        let n = [-t[1], t[0]];
        Ok([
            self.anchor1[0] + a * t[0] + h * n[0],
            self.anchor1[1] + a * t[1] + h * n[1],
        ])
    }

    /// d(y, z)/d(l1, l2) at a point: how wire-length noise maps into the
    /// measured position (rows y, z; columns l1, l2).
    pub fn sensitivity(&self, p: [f64; 2]) -> Option<[[f64; 2]; 2]> {
        // Inverse of d(l1, l2)/d(y, z) = rows of unit vectors from anchors.
        let l = self.lengths(p);
        if l[0] < 1e-9 || l[1] < 1e-9 {
            return None;
        }
        let r1 = [
            (p[0] - self.anchor1[0]) / l[0],
            (p[1] - self.anchor1[1]) / l[0],
        ];
        let r2 = [
            (p[0] - self.anchor2[0]) / l[1],
            (p[1] - self.anchor2[1]) / l[1],
        ];
        let det = r1[0] * r2[1] - r1[1] * r2[0];
        if det.abs() < 1e-12 {
            return None;
        }
        Some([[r2[1] / det, -r1[1] / det], [-r2[0] / det, r1[0] / det]])
    }

    /// Parse the anchors from a CSV comment `anchors: Y1,Z1 Y2,Z2`.
    pub fn parse_anchor_comment(comment: &str) -> Option<Result<AnchorPair, String>> {
        let rest = comment.trim().strip_prefix("anchors:")?;
        let parts: Vec<&str> = rest.split_whitespace().collect();
        if parts.len() != 2 {
            return Some(Err(format!(
                "anchors comment {comment:?}: expected `anchors: Y1,Z1 Y2,Z2`"
            )));
        }
        let mut out = [[0.0; 2]; 2];
        for (k, p) in parts.iter().enumerate() {
            match parse_pair(p) {
                Some(v) => out[k] = v,
                None => {
                    return Some(Err(format!(
                        "anchors comment: anchor {} {p:?} is not Y,Z",
                        k + 1
                    )))
                }
            }
        }
        Some(Ok((out[0], out[1])))
    }

    /// The CSV comment that documents these anchors.
    pub fn anchor_comment(&self) -> String {
        format!(
            "anchors: {},{} {},{}",
            self.anchor1[0], self.anchor1[1], self.anchor2[0], self.anchor2[1]
        )
    }
}

/// Parse "Y,Z" into two finite numbers.
pub fn parse_pair(text: &str) -> Option<[f64; 2]> {
    let v: Vec<f64> = text
        .split(',')
        .map(|s| s.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .ok()?;
    (v.len() == 2 && v.iter().all(|x| x.is_finite())).then(|| [v[0], v[1]])
}

/// The default anchors: on a line along z at y = -700 mm, outside the
/// footprint (y from about -310 to 290 mm), 1900 mm apart, so that both
/// wires meet every point of the footprint at a reasonable angle.
pub const DEFAULT_ANCHORS: ([f64; 2], [f64; 2]) = ([-700.0, 0.0], [-700.0, 1900.0]);

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn tw() -> TwoWire {
        TwoWire::new(DEFAULT_ANCHORS.0, DEFAULT_ANCHORS.1, [0.0, 1000.0]).unwrap()
    }

    #[test]
    fn side_is_the_workspace_side() {
        let t = tw();
        let p = t.point((700.0f64).hypot(1000.0), (700.0f64).hypot(900.0));
        let p = p.unwrap();
        assert!(
            (p[0] - 0.0).abs() < 1e-9 && (p[1] - 1000.0).abs() < 1e-9,
            "{p:?}"
        );
        // The mirror image is what the other side gives.
        let mut m = t;
        m.side = -m.side;
        let q = m
            .point((700.0f64).hypot(1000.0), (700.0f64).hypot(900.0))
            .unwrap();
        assert!((q[0] + 1400.0).abs() < 1e-9);
    }

    #[test]
    fn impossible_lengths_and_anchors_are_refused() {
        let t = tw();
        assert!(matches!(
            t.point(100.0, 100.0),
            Err(TwoWireError::NoIntersection { .. })
        ));
        assert!(t.point(f64::NAN, 100.0).is_err());
        assert!(TwoWire::new([0.0, 0.0], [0.0, 0.0], [1.0, 1.0]).is_err());
        assert!(TwoWire::new([0.0, 0.0], [0.0, 10.0], [0.0, 5.0]).is_err());
    }

    #[test]
    fn anchor_comment_round_trips() {
        let t = tw();
        let (a, b) = TwoWire::parse_anchor_comment(&t.anchor_comment())
            .unwrap()
            .unwrap();
        assert_eq!((a, b), (t.anchor1, t.anchor2));
        assert!(TwoWire::parse_anchor_comment("seed 3").is_none());
        assert!(TwoWire::parse_anchor_comment("anchors: 1,2")
            .unwrap()
            .is_err());
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(1000))]

        #[test]
        fn point_of_lengths_round_trips(
            y in -400.0f64..400.0, z in -200.0f64..2200.0,
            a1y in -1500.0f64..-600.0, a1z in -600.0f64..600.0,
            a2y in -1500.0f64..-600.0, a2z in 1300.0f64..2600.0,
        ) {
            let t = TwoWire::new([a1y, a1z], [a2y, a2z], [0.0, 1000.0]).unwrap();
            // Only points on the workspace side are expected back, and only
            // where the two wires cross at a usable angle: with the wires
            // nearly in line (a point 2.4 mm off the anchors' line, found by
            // a random case) the lengths hardly fix the point and finite
            // differences of step 1e-4 mm no longer follow the sensitivity.
            prop_assume!(t.side_of([y, z]) * t.side > 1.0);
            let (u, v) = ([y - a1y, z - a1z], [y - a2y, z - a2z]);
            let sin = (u[0] * v[1] - u[1] * v[0]).abs() / (u[0].hypot(u[1]) * v[0].hypot(v[1]));
            prop_assume!(sin > 0.05);
            let l = t.lengths([y, z]);
            let p = t.point(l[0], l[1]).unwrap();
            prop_assert!((p[0] - y).abs() < 1e-6 && (p[1] - z).abs() < 1e-6,
                "({}, {}) -> {:?} -> {:?}", y, z, l, p);
            // The sensitivity matches finite differences.
            if let Some(s) = t.sensitivity([y, z]) {
                let h = 1e-4;
                let p1 = t.point(l[0] + h, l[1]).unwrap();
                let p2 = t.point(l[0], l[1] + h).unwrap();
                for r in 0..2 {
                    let n1 = (p1[r] - p[r]) / h;
                    let n2 = (p2[r] - p[r]) / h;
                    prop_assert!((n1 - s[r][0]).abs() < 1e-2 * (1.0 + s[r][0].abs()));
                    prop_assert!((n2 - s[r][1]).abs() < 1e-2 * (1.0 + s[r][1].abs()));
                }
            }
        }
    }
}
