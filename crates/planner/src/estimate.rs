//! Cycle-time estimate with the same cost model as the order search: every
//! move is a synchronised rest-to-rest S-curve move (the slowest axis sets
//! it), plus dwell at the plant (spray pulses with valve response, or the
//! dispenser's steps and settling).
//!
//! For a fixed order, each plant's entry direction is chosen by a dynamic
//! programme over the tour ([`choose_directions`]): state = the candidate
//! used at a plant, cost = transit from the previous plant's candidate plus
//! the candidate's own inner time; exact for the given order and candidates.

use crate::visit::{Candidate, Cell, Column};

/// Choose one candidate per stop of `order` (indices into `plants`) to
/// minimise the route time from `home` through them and back. Returns the
/// time (s) and the chosen candidate per stop.
pub fn choose_directions(
    cell: &Cell<'_>,
    home: &Column,
    plants: &[&[Candidate]],
    order: &[usize],
) -> (f64, Vec<usize>) {
    if order.is_empty() {
        return (0.0, Vec::new());
    }
    let mut best: Vec<f64> = plants[order[0]]
        .iter()
        .map(|c| cell.transit_s(home, &c.column()) + c.inner_s())
        .collect();
    let mut back: Vec<Vec<usize>> = vec![vec![0; best.len()]];
    for w in order.windows(2) {
        let (prev, cur) = (plants[w[0]], plants[w[1]]);
        let mut nb = Vec::with_capacity(cur.len());
        let mut nback = Vec::with_capacity(cur.len());
        for c in cur {
            let col = c.column();
            let (mut bv, mut bi) = (f64::INFINITY, 0);
            for (pi, p) in prev.iter().enumerate() {
                let v = best[pi] + cell.transit_s(&p.column(), &col);
                if v < bv {
                    bv = v;
                    bi = pi;
                }
            }
            nb.push(bv + c.inner_s());
            nback.push(bi);
        }
        best = nb;
        back.push(nback);
    }
    let last = plants[order[order.len() - 1]];
    let (mut bv, mut bi) = (f64::INFINITY, 0);
    for (i, c) in last.iter().enumerate() {
        let v = best[i] + cell.transit_s(&c.column(), home);
        if v < bv {
            bv = v;
            bi = i;
        }
    }
    let mut choice = vec![0; order.len()];
    let mut cur = bi;
    for k in (0..order.len()).rev() {
        choice[k] = cur;
        cur = back[k][cur];
    }
    (bv, choice)
}

/// Plants per hour for `plants` visits in `seconds`.
pub fn plants_per_hour(plants: usize, seconds: f64) -> f64 {
    if seconds > 0.0 {
        plants as f64 * 3600.0 / seconds
    } else {
        0.0
    }
}
