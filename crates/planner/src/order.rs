//! The visit order: a closed tour from home through every plant and back,
//! minimising the sum of edge costs, where an edge's cost is the move time
//! between the two stops (rise, traverse at the clearance height, descent;
//! the slowest axis sets each move's duration).
//!
//! - Construction: nearest neighbour (through neighbour lists, with a
//!   geometric fall-back when every neighbour is taken) and the serpentine
//!   order; the cheaper one starts the search.
//! - Local search: 2-opt and Or-opt (segments of 1 to 3 stops, both
//!   orientations) over neighbour lists with don't-look bits. Home stays at
//!   position 0 of the array, so every move is a contiguous range.
//! - Iterated local search: local double-bridge kicks (two adjacent
//!   segments of a random window swapped), re-optimised from their
//!   endpoints, kept only if the tour gets cheaper.
//!
//! Determinism: the kicks come from a ChaCha8 generator seeded with
//! `order.seed`, and the search is bounded by `order.max_kicks`; the time
//! budget `order.time_budget_ms` is only a safety cap. Under the cap the
//! result depends on the inputs and the seed alone; if the cap stops the
//! search, [`SearchStats::stopped_by_time_budget`] says so (and the plan
//! reports it), since the result then depends on the machine's speed.

use std::collections::VecDeque;
use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::clearance::Yz;

/// Edge costs over nodes `0..len()`, node 0 being home.
pub trait Costs {
    /// Number of nodes, home included.
    fn len(&self) -> usize;
    /// Whether there are no nodes.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Cost of the edge a-b (s); symmetric.
    fn cost(&self, a: usize, b: usize) -> f64;
    /// The nearest nodes of `a` by cost, ascending.
    fn neighbours(&self, a: usize) -> &[u32];
    /// The costs from `a` to its [`Costs::neighbours`], in the same order.
    fn neighbour_costs(&self, a: usize) -> &[f64];
    /// `Ok(cost(a, b))` when that is cheap, else `Err` of a lower bound of
    /// it that is: the search skips a move the bound rules out before
    /// pricing it, so the result is the same as with exact costs. By
    /// default the cost itself.
    fn cost_or_floor(&self, a: usize, b: usize) -> Result<f64, f64> {
        Ok(self.cost(a, b))
    }
    /// Where node `a` stands (for the geometric fall-back and the serpentine).
    fn point(&self, a: usize) -> Yz;
}

/// A small dense cost matrix with full neighbour lists (tests, Held-Karp).
#[derive(Debug, Clone)]
pub struct DenseCosts {
    /// Row-major matrix.
    pub m: Vec<Vec<f64>>,
    /// Node positions.
    pub points: Vec<Yz>,
    nb: Vec<Vec<u32>>,
    nbc: Vec<Vec<f64>>,
}

impl DenseCosts {
    /// From a matrix and node positions; neighbour lists of length `k`.
    pub fn new(m: Vec<Vec<f64>>, points: Vec<Yz>, k: usize) -> Self {
        let n = m.len();
        let nb = (0..n)
            .map(|a| {
                let mut v: Vec<u32> = (0..n as u32).filter(|&b| b as usize != a).collect();
                v.sort_by(|&x, &y| m[a][x as usize].total_cmp(&m[a][y as usize]));
                v.truncate(k);
                v
            })
            .collect::<Vec<Vec<u32>>>();
        let nbc = nb
            .iter()
            .enumerate()
            .map(|(a, v)| v.iter().map(|&b| m[a][b as usize]).collect())
            .collect();
        Self { m, points, nb, nbc }
    }
}

impl Costs for DenseCosts {
    fn len(&self) -> usize {
        self.m.len()
    }
    fn cost(&self, a: usize, b: usize) -> f64 {
        self.m[a][b]
    }
    fn neighbours(&self, a: usize) -> &[u32] {
        &self.nb[a]
    }
    fn neighbour_costs(&self, a: usize) -> &[f64] {
        &self.nbc[a]
    }
    fn point(&self, a: usize) -> Yz {
        self.points[a]
    }
}

/// Cost of the closed tour (s).
pub fn tour_cost(c: &dyn Costs, tour: &[usize]) -> f64 {
    let m = tour.len();
    if m < 2 {
        return 0.0;
    }
    (0..m).map(|i| c.cost(tour[i], tour[(i + 1) % m])).sum()
}

/// Nearest-neighbour tour from home (node 0).
pub fn nearest_neighbour(c: &dyn Costs) -> Vec<usize> {
    let n = c.len();
    let mut used = vec![false; n];
    let mut tour = Vec::with_capacity(n);
    if n == 0 {
        return tour;
    }
    let mut cur = 0;
    used[0] = true;
    tour.push(0);
    // Unvisited nodes on a coarse grid for the fall-back search.
    let mut remaining = n - 1;
    while remaining > 0 {
        let next = c
            .neighbours(cur)
            .iter()
            .zip(c.neighbour_costs(cur))
            .filter(|(&b, _)| !used[b as usize])
            .min_by(|x, y| x.1.total_cmp(y.1))
            .map(|(&b, _)| b as usize);
        let next = match next {
            Some(b) => b,
            None => {
                let p = c.point(cur);
                let mut best = usize::MAX;
                let mut bd = f64::INFINITY;
                for (b, u) in used.iter().enumerate() {
                    if !u {
                        let d = c.point(b).dist(p);
                        if d < bd {
                            bd = d;
                            best = b;
                        }
                    }
                }
                best
            }
        };
        used[next] = true;
        tour.push(next);
        cur = next;
        remaining -= 1;
    }
    tour
}

/// The serpentine (boustrophedon) order of the plant nodes `1..len()`:
/// rows along the belt (y) `row_pitch_mm` apart, alternately across the
/// belt (z) up and down; home first.
pub fn serpentine(c: &dyn Costs, row_pitch_mm: f64) -> Vec<usize> {
    let n = c.len();
    let mut nodes: Vec<usize> = (1..n).collect();
    nodes.sort_by(|&a, &b| {
        let (pa, pb) = (c.point(a), c.point(b));
        pa.y.total_cmp(&pb.y).then(pa.z.total_cmp(&pb.z))
    });
    let mut rows: Vec<Vec<usize>> = Vec::new();
    let mut row_start = f64::NEG_INFINITY;
    for a in nodes {
        let y = c.point(a).y;
        if rows.is_empty() || y - row_start > row_pitch_mm * 0.5 {
            rows.push(Vec::new());
            row_start = y;
        }
        if let Some(r) = rows.last_mut() {
            r.push(a);
        }
    }
    let mut tour = vec![0];
    for (i, mut r) in rows.into_iter().enumerate() {
        r.sort_by(|&a, &b| c.point(a).z.total_cmp(&c.point(b).z));
        if i % 2 == 1 {
            r.reverse();
        }
        tour.extend(r);
    }
    tour
}

/// What the search did.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SearchStats {
    /// Cost of the construction tour (s).
    pub construction_s: f64,
    /// Which construction started the search.
    pub construction: String,
    /// Cost after the first local search (s).
    pub local_search_s: f64,
    /// Cost at the end (s).
    pub final_s: f64,
    /// Kicks tried.
    pub kicks: usize,
    /// Kicks that improved the tour.
    pub improving_kicks: usize,
    /// Whether the wall-clock cap stopped the search before `max_kicks`.
    pub stopped_by_time_budget: bool,
}

/// A tour under local search: home fixed at index 0.
struct Tour<'a> {
    c: &'a dyn Costs,
    t: Vec<usize>,
    pos: Vec<usize>,
    /// Edge costs by position: `e[i]` is the cost of `t[i]`-`t[i + 1]`
    /// (the last one closes the tour), kept up to date by every move, so
    /// the search looks tour edges up in an array.
    e: Vec<f64>,
    /// Running cost of the tour, updated by every move.
    cost: f64,
    /// The moves since [`Tour::begin`], to take back a rejected kick.
    journal: Vec<Move>,
    journaling: bool,
}

/// One change of the tour array, as recorded for undoing.
#[derive(Debug, Clone, Copy)]
enum Move {
    /// [`Tour::reverse`]`(i, j)`.
    Reverse(usize, usize),
    /// [`Tour::move_segment`]`(s, e, q, rev)`.
    Segment(usize, usize, usize, bool),
}

const EPS: f64 = 1e-9;

impl<'a> Tour<'a> {
    fn new(c: &'a dyn Costs, t: Vec<usize>) -> Self {
        let mut pos = vec![0; c.len()];
        for (i, &a) in t.iter().enumerate() {
            pos[a] = i;
        }
        let m = t.len();
        let e: Vec<f64> = (0..m).map(|i| c.cost(t[i], t[(i + 1) % m])).collect();
        let cost = e.iter().sum();
        Self {
            c,
            t,
            pos,
            e,
            cost,
            journal: Vec::new(),
            journaling: false,
        }
    }
    fn m(&self) -> usize {
        self.t.len()
    }
    fn at(&self, i: usize) -> usize {
        self.t[i % self.m()]
    }
    fn succ(&self, a: usize) -> usize {
        self.at(self.pos[a] + 1)
    }
    fn pred(&self, a: usize) -> usize {
        self.t[(self.pos[a] + self.m() - 1) % self.m()]
    }
    /// Cost of the edge from position `i` to the next one.
    fn edge(&self, i: usize) -> f64 {
        self.e[i % self.m()]
    }
    /// Recompute the edge from position `i`.
    fn set_edge(&mut self, i: usize) {
        let i = i % self.m();
        self.e[i] = self.c.cost(self.t[i], self.at(i + 1));
    }
    fn reindex(&mut self, lo: usize, hi: usize) {
        for i in lo..=hi {
            self.pos[self.t[i]] = i;
        }
    }
    /// Reverse positions i..=j (1 <= i <= j < m).
    fn reverse(&mut self, i: usize, j: usize) {
        self.t[i..=j].reverse();
        self.e[i..j].reverse();
        self.set_edge(i - 1);
        self.set_edge(j);
        self.reindex(i, j);
        if self.journaling {
            self.journal.push(Move::Reverse(i, j));
        }
    }

    /// Start recording moves (for [`Tour::undo`]).
    fn begin(&mut self) {
        self.journal.clear();
        self.journaling = true;
    }

    /// Take back every move since [`Tour::begin`] and stop recording.
    fn undo(&mut self) {
        self.journaling = false;
        while let Some(mv) = self.journal.pop() {
            match mv {
                Move::Reverse(i, j) => self.reverse(i, j),
                Move::Segment(s, e, q, rev) => {
                    let len = e - s + 1;
                    if q > e {
                        self.move_segment(q + 1 - len, q, s - 1, rev);
                    } else {
                        self.move_segment(q + 1, q + len, e, rev);
                    }
                }
            }
        }
    }

    /// Try 2-opt and Or-opt moves at node `a`; apply the first improving
    /// one and return the nodes whose edges changed.
    fn improve(&mut self, a: usize) -> Option<[usize; 6]> {
        let c = self.c;
        let m = self.m();
        if m < 4 {
            return None;
        }
        let (nbs, nbc) = (c.neighbours(a), c.neighbour_costs(a));
        let pa = self.pos[a];
        // 2-opt, successor side: edges (a, succ a), (b, succ b) -> (a, b), (succ a, succ b).
        let sa = self.succ(a);
        let d_a = self.edge(pa);
        for (&b, &g) in nbs.iter().zip(nbc) {
            let b = b as usize;
            if g >= d_a {
                break;
            }
            let sb = self.succ(b);
            if b == sa || sb == a {
                continue;
            }
            let e_b = self.edge(self.pos[b]);
            let new_e = match c.cost_or_floor(sa, sb) {
                Ok(v) => v,
                Err(floor) if g + floor - d_a - e_b >= -EPS => continue,
                Err(_) => c.cost(sa, sb),
            };
            let delta = g + new_e - d_a - e_b;
            if delta < -EPS {
                let pb = self.pos[b];
                if pa < pb {
                    self.reverse(pa + 1, pb);
                } else {
                    self.reverse(pb + 1, pa);
                }
                self.cost += delta;
                return Some([a, sa, b, sb, a, a]);
            }
        }
        // 2-opt, predecessor side: edges (pred a, a), (pred b, b) -> (a, b), (pred a, pred b).
        let pa_n = self.pred(a);
        let d_p = self.edge(pa + m - 1);
        for (&b, &g) in nbs.iter().zip(nbc) {
            let b = b as usize;
            if g >= d_p {
                break;
            }
            let pb_n = self.pred(b);
            if b == pa_n || pb_n == a {
                continue;
            }
            let pb = self.pos[b];
            let e_b = self.edge(pb + m - 1);
            let new_e = match c.cost_or_floor(pa_n, pb_n) {
                Ok(v) => v,
                Err(floor) if g + floor - d_p - e_b >= -EPS => continue,
                Err(_) => c.cost(pa_n, pb_n),
            };
            let delta = g + new_e - d_p - e_b;
            if delta < -EPS {
                // Reverse [a .. pred b] or [b .. pred a], whichever is a range without home wrap.
                // Home stays at 0: reverse the complement when the range holds it.
                if pa < pb {
                    if pa == 0 {
                        self.reverse(pb, m - 1);
                    } else {
                        self.reverse(pa, pb - 1);
                    }
                } else if pb == 0 {
                    self.reverse(pa, m - 1);
                } else {
                    self.reverse(pb, pa - 1);
                }
                self.cost += delta;
                return Some([a, pa_n, b, pb_n, a, a]);
            }
        }
        // Or-opt: move a segment of 1..=3 stops containing `a` at one end
        // next to one of a's neighbours.
        if pa == 0 {
            return None;
        }
        let nearest = nbc.first().copied().unwrap_or(f64::INFINITY);
        for len in 1..=3usize {
            for forward in [true, false] {
                let (s, e) = if forward {
                    (pa, pa + len - 1)
                } else {
                    if pa < len {
                        continue;
                    }
                    (pa + 1 - len, pa)
                };
                if s < 1 || e >= m {
                    continue;
                }
                // The gain is at most the two edges removed (costs are not
                // negative): when even the nearest neighbour costs that
                // much, no insertion can pay, so skip pricing p-nx.
                let removed = self.edge(s - 1) + self.edge(e);
                if nearest >= removed {
                    continue;
                }
                let p = self.t[s - 1];
                let nx = self.at(e + 1);
                let (sa_, ea_) = (self.t[s], self.t[e]);
                let bridge = match c.cost_or_floor(p, nx) {
                    Ok(v) => v,
                    Err(floor) if nearest >= removed - floor => continue,
                    Err(_) => c.cost(p, nx),
                };
                let gain = removed - bridge;
                if gain <= EPS {
                    continue;
                }
                for (&b, &g) in nbs.iter().zip(nbc) {
                    let b = b as usize;
                    if g >= gain {
                        break;
                    }
                    let pb = self.pos[b];
                    if pb >= s && pb <= e {
                        continue;
                    }
                    // Two slots with b next to a: (b, succ b) and (pred b, b).
                    for q in [pb, (pb + m - 1) % m] {
                        if q + 1 >= s && q <= e {
                            continue; // slot touches the segment
                        }
                        let u = self.t[q];
                        let v = self.at(q + 1);
                        for rev in [false, true] {
                            let (first, last) = if rev { (ea_, sa_) } else { (sa_, ea_) };
                            // a must end up next to b: one new edge is a-b itself.
                            let (x, y) = if u == b && first == a {
                                (last, v)
                            } else if v == b && last == a {
                                (u, first)
                            } else {
                                continue;
                            };
                            let with = |w: f64| g + w - self.edge(q);
                            let add = match c.cost_or_floor(x, y) {
                                Ok(v) => with(v),
                                Err(floor) if with(floor) - gain >= -EPS => continue,
                                Err(_) => with(c.cost(x, y)),
                            };
                            if add - gain < -EPS {
                                self.move_segment(s, e, q, rev);
                                self.cost += add - gain;
                                return Some([p, nx, u, v, sa_, ea_]);
                            }
                        }
                    }
                }
            }
        }
        None
    }

    /// Move positions s..=e to between q and q+1 (q outside s-1..=e), reversed if `rev`.
    fn move_segment(&mut self, s: usize, e: usize, q: usize, rev: bool) {
        let len = e - s + 1;
        // The edges move with their stops; the three new ones are priced.
        let (lo, hi, new_s) = if q > e {
            self.t[s..=q].rotate_left(len);
            self.e[s - 1..q].rotate_left(len);
            (s, q, q + 1 - len)
        } else {
            self.t[q + 1..=e].rotate_right(len);
            self.e[q..e].rotate_right(len);
            (q + 1, e, q + 1)
        };
        if rev {
            self.t[new_s..new_s + len].reverse();
            self.e[new_s..new_s + len - 1].reverse();
        }
        self.set_edge(new_s - 1);
        self.set_edge(new_s + len - 1);
        self.set_edge(if q > e { s - 1 } else { e });
        self.reindex(lo, hi);
        if self.journaling {
            self.journal.push(Move::Segment(s, e, q, rev));
        }
    }

    /// Local search from the queued nodes until no move improves.
    fn local_search(&mut self, queue: &mut VecDeque<usize>, queued: &mut [bool]) {
        while let Some(a) = queue.pop_front() {
            queued[a] = false;
            if let Some(changed) = self.improve(a) {
                for x in changed {
                    if !queued[x] {
                        queued[x] = true;
                        queue.push_back(x);
                    }
                }
            }
        }
    }

    /// Whether the edge array and the positions match the tour (tests).
    #[cfg(test)]
    fn consistent(&self) -> bool {
        let m = self.m();
        (0..m).all(|i| {
            self.pos[self.t[i]] == i && self.e[i] == self.c.cost(self.t[i], self.t[(i + 1) % m])
        })
    }
}

/// Options of [`optimise`].
#[derive(Debug, Clone, Copy)]
pub struct SearchOptions {
    /// Seed of the kicks.
    pub seed: u64,
    /// Number of kicks.
    pub max_kicks: usize,
    /// Wall-clock cap (ms).
    pub time_budget_ms: u64,
}

/// 2-opt + Or-opt from `start`, then iterated local search. Returns a tour
/// with home (node 0) first, never costlier than `start`.
pub fn optimise(c: &dyn Costs, start: Vec<usize>, opt: SearchOptions) -> (Vec<usize>, SearchStats) {
    let t0 = Instant::now();
    let mut stats = SearchStats {
        construction_s: tour_cost(c, &start),
        ..Default::default()
    };
    let n = c.len();
    let mut tour = Tour::new(c, start);
    let mut queued = vec![true; n];
    let mut queue: VecDeque<usize> = (0..n).collect();
    tour.local_search(&mut queue, &mut queued);
    let mut cost = tour.cost;
    stats.local_search_s = cost;
    let m = tour.m();
    if m >= 5 {
        let mut rng = ChaCha8Rng::seed_from_u64(opt.seed);
        for k in 0..opt.max_kicks {
            if k % 16 == 0 && t0.elapsed().as_millis() as u64 > opt.time_budget_ms {
                stats.stopped_by_time_budget = true;
                break;
            }
            stats.kicks += 1;
            // Local double bridge: swap adjacent segments B, C in a window.
            let w = (m - 1).min(30);
            let p = rng.gen_range(0..m - w);
            let mut cuts = [
                rng.gen_range(1..=w),
                rng.gen_range(1..=w),
                rng.gen_range(1..=w),
            ];
            cuts.sort_unstable();
            let (i, j, kk) = (p + cuts[0], p + cuts[1], p + cuts[2]);
            if i == j || j == kk || kk >= m {
                continue;
            }
            // Positions: A ends at i, B = i+1..=j, C = j+1..=kk.
            let (a_end, b0, b1, c0, c1) = (
                tour.t[i],
                tour.t[i + 1],
                tour.t[j],
                tour.t[j + 1],
                tour.t[kk],
            );
            let after = tour.at(kk + 1);
            let delta = c.cost(a_end, c0) + c.cost(c1, b0) + c.cost(b1, after)
                - tour.edge(i)
                - tour.edge(j)
                - tour.edge(kk);
            tour.begin();
            tour.move_segment(i + 1, j, kk, false);
            tour.cost += delta;
            for x in [a_end, b0, b1, c0, c1, after] {
                if !queued[x] {
                    queued[x] = true;
                    queue.push_back(x);
                }
            }
            tour.local_search(&mut queue, &mut queued);
            let new_cost = tour.cost;
            if new_cost <= cost {
                // Not worse: keep (sideways moves help on plateaus).
                if new_cost < cost - EPS {
                    stats.improving_kicks += 1;
                }
                cost = new_cost;
                tour.journaling = false;
            } else {
                tour.undo();
                tour.cost = cost;
            }
        }
    }
    stats.final_s = tour_cost(c, &tour.t);
    // The running cost must not drift from the tour's (checked once: a
    // check per kick would cost O(N) each in debug builds).
    debug_assert!(
        (tour.cost - stats.final_s).abs() < 1e-6 * (1.0 + stats.final_s.abs()),
        "cost drift {} vs {}",
        tour.cost,
        stats.final_s
    );
    let mut t = tour.t;
    if let Some(h) = t.iter().position(|&x| x == 0) {
        t.rotate_left(h);
    }
    (t, stats)
}

/// Exact optimum by the Held-Karp dynamic programme (node 0 = home), for
/// up to 16 nodes. Returns the cost and a tour from home.
pub fn held_karp(c: &dyn Costs) -> (f64, Vec<usize>) {
    let n = c.len();
    if n <= 1 {
        return (0.0, (0..n).collect());
    }
    assert!(n <= 16, "held_karp is for small instances");
    let k = n - 1; // nodes 1..n as bits 0..k
    let full = 1usize << k;
    let mut dp = vec![f64::INFINITY; full * k];
    let mut parent = vec![usize::MAX; full * k];
    for j in 0..k {
        dp[(1 << j) * k + j] = c.cost(0, j + 1);
    }
    for s in 1..full {
        for j in 0..k {
            if s & (1 << j) == 0 {
                continue;
            }
            let cur = dp[s * k + j];
            if !cur.is_finite() {
                continue;
            }
            for nx in 0..k {
                if s & (1 << nx) != 0 {
                    continue;
                }
                let ns = s | (1 << nx);
                let v = cur + c.cost(j + 1, nx + 1);
                if v < dp[ns * k + nx] {
                    dp[ns * k + nx] = v;
                    parent[ns * k + nx] = j;
                }
            }
        }
    }
    let s = full - 1;
    let (mut best, mut last) = (f64::INFINITY, 0);
    for j in 0..k {
        let v = dp[s * k + j] + c.cost(j + 1, 0);
        if v < best {
            best = v;
            last = j;
        }
    }
    let mut order = Vec::with_capacity(n);
    let mut s = s;
    let mut j = last;
    while j != usize::MAX {
        order.push(j + 1);
        let p = parent[s * k + j];
        s &= !(1 << j);
        j = p;
    }
    order.push(0);
    order.reverse();
    (best, order)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::{prop, prop_assert, prop_assert_eq, proptest, ProptestConfig};

    fn euclid(points: &[Yz]) -> DenseCosts {
        let m = points
            .iter()
            .map(|a| points.iter().map(|b| a.dist(*b)).collect())
            .collect();
        DenseCosts::new(m, points.to_vec(), 8)
    }

    fn opts() -> SearchOptions {
        SearchOptions {
            seed: 3,
            max_kicks: 2000,
            time_budget_ms: 60_000,
        }
    }

    fn is_perm(t: &[usize], n: usize) -> bool {
        let mut s = t.to_vec();
        s.sort_unstable();
        s == (0..n).collect::<Vec<_>>()
    }

    #[test]
    fn held_karp_on_a_square() {
        let pts = [
            Yz::new(0.0, 0.0),
            Yz::new(0.0, 1.0),
            Yz::new(1.0, 0.0),
            Yz::new(1.0, 1.0),
        ];
        let (cost, tour) = held_karp(&euclid(&pts));
        assert!((cost - 4.0).abs() < 1e-12);
        assert!(is_perm(&tour, 4));
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        /// The search never returns a costlier tour than its start, visits
        /// every node once, and on small instances is within 1 % of Held-Karp.
        #[test]
        fn search_is_sound_and_near_optimal(pts in prop::collection::vec((0.0f64..1000.0, 0.0f64..1000.0), 4..12), seed in 0u64..1000) {
            let pts: Vec<Yz> = pts.into_iter().map(|(y, z)| Yz::new(y, z)).collect();
            let c = euclid(&pts);
            let start = nearest_neighbour(&c);
            prop_assert!(is_perm(&start, pts.len()));
            let (t, st) = optimise(&c, start.clone(), SearchOptions { seed, ..opts() });
            prop_assert!(is_perm(&t, pts.len()));
            prop_assert_eq!(t[0], 0);
            let got = tour_cost(&c, &t);
            prop_assert!(got <= tour_cost(&c, &start) + 1e-9);
            prop_assert!((got - st.final_s).abs() < 1e-9);
            let (opt, _) = held_karp(&c);
            prop_assert!(got <= opt * 1.01 + 1e-9, "got {} optimum {}", got, opt);
        }

        /// 2-opt/Or-opt alone (no kicks) never worsens any start tour.
        #[test]
        fn local_search_never_worsens(pts in prop::collection::vec((0.0f64..1000.0, 0.0f64..1000.0), 3..40), seed in 0u64..1000) {
            let pts: Vec<Yz> = pts.into_iter().map(|(y, z)| Yz::new(y, z)).collect();
            let c = euclid(&pts);
            let mut start: Vec<usize> = (0..pts.len()).collect();
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            for i in (2..start.len()).rev() {
                let j = rng.gen_range(1..=i);
                start.swap(i, j);
            }
            let (t, _) = optimise(&c, start.clone(), SearchOptions { max_kicks: 0, ..opts() });
            prop_assert!(is_perm(&t, pts.len()));
            prop_assert!(tour_cost(&c, &t) <= tour_cost(&c, &start) + 1e-9);
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        /// The edge array and positions follow every move, and undo
        /// restores the tour exactly.
        #[test]
        fn moves_keep_edges_and_undo_restores(pts in prop::collection::vec((0.0f64..1000.0, 0.0f64..1000.0), 5..30), ops in prop::collection::vec((0usize..1000, 0usize..1000, 0usize..1000, 0u8..4), 1..20)) {
            let pts: Vec<Yz> = pts.into_iter().map(|(y, z)| Yz::new(y, z)).collect();
            let c = euclid(&pts);
            let mut tour = Tour::new(&c, (0..pts.len()).collect());
            let m = tour.m();
            tour.begin();
            for (x, y, z, kind) in ops {
                if kind == 0 {
                    let (i, j) = (1 + x % (m - 1), 1 + y % (m - 1));
                    tour.reverse(i.min(j), i.max(j));
                } else {
                    // A segment s..=e and a slot q outside s-1..=e.
                    let s = 1 + x % (m - 1);
                    let e = (s + y % 3).min(m - 1);
                    let q = z % m;
                    if q + 1 >= s && q <= e {
                        continue;
                    }
                    tour.move_segment(s, e, q, kind == 1);
                }
                prop_assert!(tour.consistent());
                prop_assert_eq!(tour.t[0], 0);
            }
            tour.undo();
            prop_assert!(tour.consistent());
            prop_assert_eq!(tour.t, (0..pts.len()).collect::<Vec<_>>());
        }
    }

    #[test]
    fn same_seed_same_tour() {
        let pts: Vec<Yz> = (0..60)
            .map(|i| Yz::new(((i * 37) % 101) as f64 * 7.0, ((i * 53) % 97) as f64 * 9.0))
            .collect();
        let c = euclid(&pts);
        let a = optimise(&c, nearest_neighbour(&c), opts()).0;
        let b = optimise(&c, nearest_neighbour(&c), opts()).0;
        assert_eq!(a, b);
    }

    #[test]
    fn serpentine_visits_rows_alternately() {
        let mut pts = vec![Yz::new(-500.0, 0.0)];
        for r in 0..3 {
            for k in 0..4 {
                pts.push(Yz::new(r as f64 * 200.0, k as f64 * 200.0));
            }
        }
        let c = euclid(&pts);
        let s = serpentine(&c, 200.0);
        assert_eq!(s, vec![0, 1, 2, 3, 4, 8, 7, 6, 5, 9, 10, 11, 12]);
    }
}
