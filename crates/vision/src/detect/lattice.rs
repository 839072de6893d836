//! The pot grid of a pallet, fitted to the stems whose rims were found.
//!
//! Pallets hold their pots on a grid: square (180 mm, 176 mm where
//! canopies are dense) or in offset rows (140 mm by 160 mm, rows shifted by
//! half a pitch), which is a lattice too, with two basis vectors of about
//! one length at 60 degrees. Seen from the camera on link 2, looking down at
//! the bench, the rims lie near one plane and the lattice maps to an affine
//! lattice in the image: `origin + i a + j b` for integers `i`, `j`. Pots
//! stand within a few millimetres of their nodes (the jitter of placing
//! them by hand), and rim heights differ by a few percent of the depth, so
//! a node predicts a stem to about a tenth of the pitch where the canopy
//! alone leaves up to a pot radius.
//!
//! [`Lattice::fit`] takes the rim-fitted stems (1-3 px from the truth) as
//! anchors: every triple of them proposes a basis (two differences), the
//! anchors near the lattice's nodes vote for it, and the best is refined by
//! least squares over its inliers. Three anchors fit any lattice exactly,
//! so a fit needs [`MIN_INLIERS`] of them to be believed.

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// Anchors near the nodes needed to believe a lattice: three fit any one.
pub const MIN_INLIERS: usize = 4;
/// An anchor is on the lattice within this fraction of the shorter basis
/// vector (the jitter of hand-placed pots plus rim-height parallax).
const INLIER_TOL: f64 = 0.22;
/// A basis proposed by three jittered anchors is off by up to a tenth of
/// the pitch, which grows with every pitch away from them; its refinement
/// gathers the anchors within this fraction of the pitch of a node (below
/// half a pitch, the node is still unambiguous; 0.3 did a little better
/// than 0.35 on the fixtures and ten other seeds).
pub(crate) const GATHER_TOL: f64 = 0.3;
/// Shortest and longest basis vector of the lattice, in pot radii: pots
/// cannot overlap (two radii) and pallets space them at most about four
/// radii apart (the layouts rendered span 2.25-3.75).
const MIN_PITCH_RADII: f64 = 2.0;
const MAX_PITCH_RADII: f64 = 4.2;
/// The longest difference between anchors that proposes a basis (pot
/// radii): two pitches, when the pot between them has no anchor.
const MAX_SPAN_RADII: f64 = 8.4;
/// The longer basis vector of a reduced basis over the shorter: pallets
/// space rows and columns alike (square grids, and offset rows whose
/// basis is two near-equal vectors at 60 degrees); some trays are
/// rectangular. A bound here keeps chance lattices out.
const MAX_ASPECT: f64 = 1.3;
/// Two differences closer to parallel than this (|sin| of their angle)
/// propose no lattice: they fix only one direction.
const MIN_SIN: f64 = 0.3;
/// At most this many anchors are tried (the search is cubic in them: 12
/// make 660 proposals, each refined over the anchors; a frame sees about
/// 15 pots, half of them with a fitted rim).
pub const MAX_ANCHORS: usize = 12;

/// An affine lattice in the image: nodes at `origin + i a + j b` (px).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Lattice {
    /// One node (u, v) px.
    pub origin: [f64; 2],
    /// First basis vector (px), the shorter of a reduced basis.
    pub a: [f64; 2],
    /// Second basis vector (px).
    pub b: [f64; 2],
    /// Anchors on the lattice.
    pub inliers: usize,
}

fn sub(p: [f64; 2], q: [f64; 2]) -> [f64; 2] {
    [p[0] - q[0], p[1] - q[1]]
}

fn norm(v: [f64; 2]) -> f64 {
    v[0].hypot(v[1])
}

fn dot(v: [f64; 2], w: [f64; 2]) -> f64 {
    v[0] * w[0] + v[1] * w[1]
}

/// The signed area of the parallelogram on `v` and `w`.
pub(super) fn cross(v: [f64; 2], w: [f64; 2]) -> f64 {
    v[0] * w[1] - v[1] * w[0]
}

impl Lattice {
    /// The node `origin + i a + j b`.
    pub fn node(&self, i: f64, j: f64) -> [f64; 2] {
        [
            self.origin[0] + i * self.a[0] + j * self.b[0],
            self.origin[1] + i * self.a[1] + j * self.b[1],
        ]
    }

    /// Lattice coordinates of `p` (fractional), or `None` when the basis
    /// is degenerate.
    fn coords(&self, p: [f64; 2]) -> Option<[f64; 2]> {
        let det = cross(self.a, self.b);
        if det.abs() < 1e-9 {
            return None;
        }
        let d = sub(p, self.origin);
        Some([
            (d[0] * self.b[1] - d[1] * self.b[0]) / det,
            (self.a[0] * d[1] - self.a[1] * d[0]) / det,
        ])
    }

    /// The node nearest `p` (px).
    pub fn nearest_node(&self, p: [f64; 2]) -> [f64; 2] {
        let Some(f) = self.coords(p) else {
            return self.origin;
        };
        // With a reduced basis the nearest node is among the neighbours of
        // the rounded coordinates.
        let (i0, j0) = (f[0].round(), f[1].round());
        let mut best = (f64::INFINITY, self.origin);
        for di in -1..=1 {
            for dj in -1..=1 {
                let q = self.node(i0 + f64::from(di), j0 + f64::from(dj));
                let d = norm(sub(q, p));
                if d < best.0 {
                    best = (d, q);
                }
            }
        }
        best.1
    }

    /// The nodes inside a `width` x `height` px frame.
    pub fn nodes_in(&self, width: f64, height: f64) -> Vec<[f64; 2]> {
        self.nodes_within(width, height, 0.0)
    }

    /// The nodes inside a `width` x `height` px frame or less than
    /// `margin` px outside it.
    pub fn nodes_within(&self, width: f64, height: f64, margin: f64) -> Vec<[f64; 2]> {
        let (lo_u, hi_u) = (-margin, width + margin);
        let (lo_v, hi_v) = (-margin, height + margin);
        let corners = [[lo_u, lo_v], [hi_u, lo_v], [lo_u, hi_v], [hi_u, hi_v]];
        let Some(fs) = corners
            .iter()
            .map(|&c| self.coords(c))
            .collect::<Option<Vec<_>>>()
        else {
            return Vec::new();
        };
        let lo = |k: usize| {
            fs.iter()
                .map(|f| f[k])
                .fold(f64::INFINITY, f64::min)
                .floor()
        };
        let hi = |k: usize| {
            fs.iter()
                .map(|f| f[k])
                .fold(f64::NEG_INFINITY, f64::max)
                .ceil()
        };
        let mut out = Vec::new();
        // A plausible basis is at least two pot radii: few nodes per frame.
        let (i0, i1, j0, j1) = (lo(0), hi(0), lo(1), hi(1));
        if (i1 - i0) * (j1 - j0) > 4096.0 {
            return out;
        }
        let mut i = i0;
        while i <= i1 {
            let mut j = j0;
            while j <= j1 {
                let q = self.node(i, j);
                if (lo_u..hi_u).contains(&q[0]) && (lo_v..hi_v).contains(&q[1]) {
                    out.push(q);
                }
                j += 1.0;
            }
            i += 1.0;
        }
        out
    }

    /// The shorter basis vector's length (px).
    pub fn pitch(&self) -> f64 {
        norm(self.a).min(norm(self.b))
    }

    /// A reduced basis a pallet could have, for pots of radius `r` px.
    fn plausible(&self, r: f64) -> bool {
        let (la, lb) = (norm(self.a), norm(self.b));
        let (lo, hi) = (la.min(lb), la.max(lb));
        lo >= MIN_PITCH_RADII * r && hi <= MAX_PITCH_RADII * r && hi <= MAX_ASPECT * lo
    }

    /// Lagrange-Gauss reduction: the same lattice with the shortest basis.
    fn reduced(mut self) -> Self {
        for _ in 0..32 {
            if norm(self.a) > norm(self.b) {
                std::mem::swap(&mut self.a, &mut self.b);
            }
            let aa = dot(self.a, self.a);
            if aa < 1e-12 {
                break;
            }
            let m = (dot(self.a, self.b) / aa).round();
            if m == 0.0 {
                break;
            }
            self.b = [self.b[0] - m * self.a[0], self.b[1] - m * self.a[1]];
        }
        self
    }

    /// Which anchors lie on the lattice, with their integer coordinates.
    fn on_lattice(&self, anchors: &[[f64; 2]]) -> Vec<Option<[f64; 2]>> {
        self.within(anchors, INLIER_TOL)
    }

    /// The anchors within `tol` pitches of a node, with the node's integer
    /// coordinates.
    fn within(&self, anchors: &[[f64; 2]], tol: f64) -> Vec<Option<[f64; 2]>> {
        let tol = tol * self.pitch();
        anchors
            .iter()
            .map(|&p| {
                let f = self.coords(p)?;
                let k = [f[0].round(), f[1].round()];
                (norm(sub(self.node(k[0], k[1]), p)) < tol).then_some(k)
            })
            .collect()
    }

    /// The lattice best supported by `anchors` (px), for pots of radius
    /// `r` px; `None` when fewer than [`MIN_INLIERS`] anchors agree on one.
    pub fn fit(anchors: &[[f64; 2]], r: f64) -> Option<Lattice> {
        let pts = &anchors[..anchors.len().min(MAX_ANCHORS)];
        let n = pts.len();
        if n < MIN_INLIERS || !(r.is_finite() && r > 0.0) {
            return None;
        }
        let span_ok = |v: [f64; 2]| {
            let l = norm(v);
            (MIN_PITCH_RADII * r..=MAX_SPAN_RADII * r).contains(&l)
        };
        // (inliers, -cell area): most anchors, then the finest lattice.
        let mut best: Option<((usize, f64), Lattice)> = None;
        for i0 in 0..n {
            for i1 in 0..n {
                for i2 in i1 + 1..n {
                    if i1 == i0 || i2 == i0 {
                        continue;
                    }
                    let (a, b) = (sub(pts[i1], pts[i0]), sub(pts[i2], pts[i0]));
                    if !span_ok(a) || !span_ok(b) {
                        continue;
                    }
                    if cross(a, b).abs() < MIN_SIN * norm(a) * norm(b) {
                        continue;
                    }
                    // Reduced, a skewed pair of differences is the lattice
                    // it spans (any unimodular pair proposes it).
                    let cand = Lattice {
                        origin: pts[i0],
                        a,
                        b,
                        inliers: 0,
                    }
                    .reduced();
                    if !cand.plausible(r) {
                        continue;
                    }
                    // Least-squares steps over the anchors it holds (while
                    // they grow), so that far anchors are judged by the
                    // refined basis, not by the jitter of the three that
                    // proposed it.
                    let (mut cand, mut inl) = (cand, 0);
                    for _ in 0..3 {
                        let Some(next) = cand.refine(pts).filter(|l| l.plausible(r)) else {
                            break;
                        };
                        let n_next = next.on_lattice(pts).iter().flatten().count();
                        if n_next <= inl {
                            break;
                        }
                        (cand, inl) = (next, n_next);
                    }
                    if inl == 0 {
                        continue;
                    }
                    let score = (inl, -cross(cand.a, cand.b).abs());
                    if best.is_none_or(|(s, _)| score.0 > s.0 || (score.0 == s.0 && score.1 > s.1))
                    {
                        best = Some((score, cand));
                    }
                }
            }
        }
        // One more least-squares step over the winner, kept even when its
        // inliers stay the same (without it the fixtures' centre median was
        // 7.37 mm, not 7.23).
        let (_, cand) = best?;
        let refined = cand.refine(pts).filter(|l| l.plausible(r)).unwrap_or(cand);
        let inliers = refined.on_lattice(pts).iter().flatten().count();
        (inliers >= MIN_INLIERS).then_some(Lattice { inliers, ..refined })
    }

    /// The lattice of a known basis `(a, b)` (px, from the pallet's pot
    /// grid in millimetres and the camera, see [`crate::pallet`]) best
    /// supported by `pts` (px): every point proposes the origin, moved by
    /// the mean offset of the points within [`GATHER_TOL`] of a node; the
    /// count of those points scores it, and the best is moved so once more.
    /// `inliers` counts the points within [`GATHER_TOL`] of a node of the
    /// result (a known basis has no freedom for a chance fit to use: the
    /// tolerance of the refinement, not the tighter one of
    /// [`Lattice::fit`]); `None` for a degenerate basis or no points.
    pub fn fit_to_basis(pts: &[[f64; 2]], (a, b): ([f64; 2], [f64; 2])) -> Option<Lattice> {
        let prior = Lattice {
            origin: [0.0, 0.0],
            a,
            b,
            inliers: 0,
        }
        .reduced();
        let finite = |v: [f64; 2]| v[0].is_finite() && v[1].is_finite();
        let area = cross(prior.a, prior.b).abs();
        if !(finite(prior.a) && finite(prior.b))
            || area < 1e-9
            || area < MIN_SIN * norm(prior.a) * norm(prior.b)
        {
            return None;
        }
        let support = |l: &Lattice| l.within(pts, GATHER_TOL).iter().flatten().count();
        let mut best: Option<(usize, Lattice)> = None;
        for &o in pts.iter().filter(|p| finite(**p)) {
            let cand = Lattice { origin: o, ..prior };
            let cand = cand.refine_origin(pts).unwrap_or(cand);
            let score = support(&cand);
            if best.is_none_or(|(s, _)| score > s) {
                best = Some((score, cand));
            }
        }
        let (_, lat) = best?;
        let lat = lat.refine_origin(pts).unwrap_or(lat);
        let inliers = support(&lat);
        Some(Lattice { inliers, ..lat })
    }

    /// The origin moved by the mean offset of the points within
    /// [`GATHER_TOL`] of a node.
    fn refine_origin(&self, pts: &[[f64; 2]]) -> Option<Lattice> {
        let on = self.within(pts, GATHER_TOL);
        let (mut du, mut dv, mut n) = (0.0, 0.0, 0.0);
        for (p, k) in pts.iter().zip(&on) {
            let Some(k) = k else { continue };
            let q = self.node(k[0], k[1]);
            du += p[0] - q[0];
            dv += p[1] - q[1];
            n += 1.0;
        }
        (n > 0.0).then(|| Lattice {
            origin: [self.origin[0] + du / n, self.origin[1] + dv / n],
            ..*self
        })
    }

    /// Least squares for origin, a and b over the anchors within
    /// [`GATHER_TOL`] of a node.
    fn refine(&self, pts: &[[f64; 2]]) -> Option<Lattice> {
        let on = self.within(pts, GATHER_TOL);
        let mut ata = Matrix3::<f64>::zeros();
        let mut atu = Vector3::<f64>::zeros();
        let mut atv = Vector3::<f64>::zeros();
        for (p, k) in pts.iter().zip(&on) {
            let Some(k) = k else { continue };
            let row = Vector3::new(1.0, k[0], k[1]);
            ata += row * row.transpose();
            atu += row * p[0];
            atv += row * p[1];
        }
        let inv = ata.try_inverse()?;
        let (su, sv) = (inv * atu, inv * atv);
        let out = Lattice {
            origin: [su[0], sv[0]],
            a: [su[1], sv[1]],
            b: [su[2], sv[2]],
            inliers: 0,
        }
        .reduced();
        (cross(out.a, out.b).abs() >= 1e-9).then_some(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn grid(o: [f64; 2], a: [f64; 2], b: [f64; 2], rows: i32, cols: i32) -> Vec<[f64; 2]> {
        let mut v = Vec::new();
        for i in 0..rows {
            for j in 0..cols {
                let (fi, fj) = (f64::from(i), f64::from(j));
                v.push([o[0] + fi * a[0] + fj * b[0], o[1] + fi * a[1] + fj * b[1]]);
            }
        }
        v
    }

    #[test]
    fn square_grid_recovered_from_some_nodes() {
        let nodes = grid([100.0, 80.0], [170.0, 8.0], [-8.0, 170.0], 3, 4);
        // An irregular subset (a regular one is a coarser lattice).
        let anchors: Vec<[f64; 2]> = [0, 1, 2, 5, 7, 8, 11].iter().map(|&k| nodes[k]).collect();
        let lat = Lattice::fit(&anchors, 60.0).expect("a lattice");
        for p in &nodes {
            let q = lat.nearest_node([p[0] + 30.0, p[1] - 25.0]);
            assert!(norm(sub(q, *p)) < 1e-6, "{q:?} vs {p:?}");
        }
        assert!((lat.pitch() - 170.19).abs() < 0.1);
    }

    #[test]
    fn nodes_in_a_frame() {
        let lat = Lattice {
            origin: [50.0, 40.0],
            a: [180.0, 0.0],
            b: [0.0, 180.0],
            inliers: 4,
        };
        let nodes = lat.nodes_in(800.0, 600.0);
        // u = 50, 230, 410, 590, 770; v = 40, 220, 400, 580.
        assert_eq!(nodes.len(), 20);
        assert!(nodes.contains(&[770.0, 580.0]));
    }

    #[test]
    fn offset_rows_are_a_lattice() {
        // 140 mm rows, 160 mm along a row, odd rows shifted by 80 mm.
        let mut anchors = Vec::new();
        for row in 0..3 {
            for col in 0..4 {
                let off = if row % 2 == 1 { 80.0 } else { 0.0 };
                anchors.push([f64::from(col) * 160.0 + off, f64::from(row) * 140.0]);
            }
        }
        let lat = Lattice::fit(&anchors, 50.0).expect("a lattice");
        assert_eq!(lat.inliers, 12);
        let q = lat.nearest_node([80.0 + 160.0 * 4.0 - 10.0, 140.0 + 12.0]);
        assert!(norm(sub(q, [80.0 + 640.0, 140.0])) < 1e-6, "{q:?}");
    }

    #[test]
    fn three_anchors_or_off_grid_ones_give_no_lattice() {
        assert!(Lattice::fit(&[[0.0, 0.0], [180.0, 0.0], [0.0, 180.0]], 60.0).is_none());
        // A fourth pot at the centre of a cell is on no lattice a pallet of
        // 80 px pots could have (the finer one through it is 1.6 radii).
        let centred = [[0.0, 0.0], [180.0, 0.0], [0.0, 180.0], [90.0, 90.0]];
        let l = Lattice::fit(&centred, 80.0);
        assert!(l.is_none(), "{l:?}");
        // Pots in one row fix only one direction.
        let row: Vec<[f64; 2]> = (0..5).map(|k| [f64::from(k) * 180.0, 0.0]).collect();
        assert!(Lattice::fit(&row, 60.0).is_none());
        assert!(Lattice::fit(&row, f64::NAN).is_none());
    }

    #[test]
    fn a_known_basis_is_placed_by_noisy_stems_and_a_stray_one() {
        // A 185 px square grid turned 24 degrees; seven stems off their
        // nodes by up to 30 px (canopy-placed), one between nodes.
        let (c, s) = (24f64.to_radians().cos(), 24f64.to_radians().sin());
        let (a, b) = ([185.0 * c, 185.0 * s], [-185.0 * s, 185.0 * c]);
        let nodes = grid([120.0, 90.0], a, b, 3, 4);
        let offs = [
            [20.0, -12.0],
            [-25.0, 9.0],
            [8.0, 28.0],
            [-14.0, -22.0],
            [27.0, 3.0],
            [-6.0, -26.0],
            [15.0, 18.0],
        ];
        let mut pts: Vec<[f64; 2]> = [0, 2, 3, 5, 6, 9, 11]
            .iter()
            .zip(offs)
            .map(|(&k, o)| [nodes[k][0] + o[0], nodes[k][1] + o[1]])
            .collect();
        let half = [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])];
        pts.push([nodes[5][0] + half[0], nodes[5][1] + half[1]]);
        let lat = Lattice::fit_to_basis(&pts, (a, b)).expect("a lattice");
        assert_eq!(lat.inliers, 7);
        // The stems' mean error, not any one stem's: every node, seen or
        // not, within 12 px.
        for p in &nodes {
            let q = lat.nearest_node(*p);
            assert!(norm(sub(q, *p)) < 12.0, "{q:?} vs {p:?}");
        }
        // A basis that fixes one direction only, or a non-finite one, fits
        // nothing; nor do no points.
        assert!(Lattice::fit_to_basis(&pts, (a, [2.0 * a[0], 2.0 * a[1]])).is_none());
        assert!(Lattice::fit_to_basis(&pts, ([f64::NAN, 0.0], b)).is_none());
        assert!(Lattice::fit_to_basis(&[], (a, b)).is_none());
    }

    proptest! {
        /// Any points at all (scattered, repeated, non-finite) and any
        /// basis give a lattice of that basis or none, without panicking.
        #[test]
        fn any_points_fit_a_known_basis_or_none(
            pts in proptest::collection::vec(
                (prop_oneof![-2000.0f64..2000.0, Just(f64::NAN), Just(0.0)],
                 prop_oneof![-2000.0f64..2000.0, Just(f64::INFINITY), Just(0.0)]),
                0..14),
            a in (prop_oneof![-300.0f64..300.0, Just(f64::NAN)], -300.0f64..300.0),
            b in (-300.0f64..300.0, -300.0f64..300.0),
        ) {
            let points: Vec<[f64; 2]> = pts.iter().map(|&(u, v)| [u, v]).collect();
            if let Some(lat) = Lattice::fit_to_basis(&points, ([a.0, a.1], [b.0, b.1])) {
                prop_assert!(lat.origin[0].is_finite() && lat.origin[1].is_finite());
                prop_assert!(lat.inliers <= points.len());
                let area = cross([a.0, a.1], [b.0, b.1]).abs();
                prop_assert!((cross(lat.a, lat.b).abs() - area).abs() <= 1e-6 * area.max(1.0));
            }
        }

        /// Any rotation, pitch and skew of a pallet grid, seen through at
        /// least half its nodes with the anchors' jitter, is recovered:
        /// every node (seen or not) is predicted within 12 % of the pitch.
        /// The jitter is up to 2.5 % of the pitch on each axis (3.3 px at
        /// the smallest pitch, the rim-fitted stems' 1-3 px). At 4 %, with
        /// exactly half the nodes, two neighbouring anchors jittered apart
        /// make every proposed basis 15-20 % off, and no lattice is found
        /// (the saved case `95a1367f`); a wider first gather (0.4 pitches)
        /// recovers it but cost the standard renders 7 plants.
        #[test]
        fn recovers_jittered_grids(
            angle in 0.0f64..std::f64::consts::TAU,
            pitch in 130.0f64..220.0,
            hex in any::<bool>(),
            ou in 0.0f64..400.0,
            ov in 0.0f64..300.0,
            keep in proptest::collection::vec(any::<bool>(), 12),
            jitter in proptest::collection::vec((-1.0f64..1.0, -1.0f64..1.0), 12),
        ) {
            let (c, s) = (angle.cos(), angle.sin());
            let a = [pitch * c, pitch * s];
            let t = if hex { std::f64::consts::FRAC_PI_3 } else { std::f64::consts::FRAC_PI_2 };
            let b = [pitch * (angle + t).cos(), pitch * (angle + t).sin()];
            let nodes = grid([ou, ov], a, b, 3, 4);
            let mut anchors = Vec::new();
            for (k, p) in nodes.iter().enumerate() {
                if keep[k] || k % 3 == 0 {
                    let (ju, jv) = jitter[k];
                    anchors.push([p[0] + 0.025 * pitch * ju, p[1] + 0.025 * pitch * jv]);
                }
            }
            prop_assume!(anchors.len() >= 6);
            let lat = Lattice::fit(&anchors, pitch / 2.8).expect("a lattice");
            for p in &nodes {
                let q = lat.nearest_node(*p);
                prop_assert!(norm(sub(q, *p)) < 0.12 * pitch, "{q:?} vs {p:?}");
            }
        }

        /// Any anchors at all (scattered, repeated, non-finite) give a
        /// lattice or none without panicking, and a frame holds a bounded
        /// number of its nodes.
        #[test]
        fn any_anchors_are_handled(
            pts in proptest::collection::vec(
                (prop_oneof![-2000.0f64..2000.0, Just(f64::NAN), Just(f64::INFINITY), Just(0.0)],
                 prop_oneof![-2000.0f64..2000.0, Just(f64::NAN), Just(0.0)]),
                0..14),
            r in prop_oneof![1.0f64..200.0, Just(f64::NAN), Just(0.0)],
        ) {
            let anchors: Vec<[f64; 2]> = pts.iter().map(|&(u, v)| [u, v]).collect();
            if let Some(lat) = Lattice::fit(&anchors, r) {
                prop_assert!(lat.inliers >= MIN_INLIERS);
                prop_assert!(lat.pitch().is_finite() && lat.pitch() > 0.0);
                prop_assert!(lat.nodes_in(1280.0, 960.0).len() <= 4096);
            }
        }

        /// The nearest node is a node, and no node of the neighbourhood is
        /// nearer.
        #[test]
        fn nearest_node_is_nearest(
            a in (100.0f64..200.0, -60.0f64..60.0),
            b in (-60.0f64..60.0, 100.0f64..200.0),
            p in (-500.0f64..500.0, -500.0f64..500.0),
        ) {
            let lat = Lattice { origin: [3.0, -7.0], a: [a.0, a.1], b: [b.0, b.1], inliers: 0 }.reduced();
            let p = [p.0, p.1];
            let q = lat.nearest_node(p);
            let f = lat.coords(q).expect("basis");
            prop_assert!((f[0] - f[0].round()).abs() < 1e-6 && (f[1] - f[1].round()).abs() < 1e-6);
            let fp = lat.coords(p).expect("basis");
            for di in -3..=3 {
                for dj in -3..=3 {
                    let n = lat.node(fp[0].floor() + f64::from(di), fp[1].floor() + f64::from(dj));
                    prop_assert!(norm(sub(q, p)) <= norm(sub(n, p)) + 1e-9);
                }
            }
        }
    }
}
