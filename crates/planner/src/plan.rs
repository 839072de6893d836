//! The plan document and the planner's entry point, [`plan`].
//!
//! ```json
//! {"task":"spray","tool":"sprayer",
//!  "visits":[{"plant_id":"P1-07","order":1,"entry_direction_deg":45.0,
//!    "waypoints":[{"position":{"x":-420.0,"y":10.0,"z":830.0},"commands":[u1,u2,u3],
//!                  "action":"move","phase":"approach"}, ...,
//!                 {"position":{..},"commands":[..],"action":"spray","phase":"work","pulse_ms":400.0}, ...],
//!    "dose_g":0.0,"steps":0,"expected_s":7.9, ...}],
//!  "skipped":[{"plant_id":"P1-03","reason":"..."}],
//!  "total_s":118.2,"plants_per_hour":425.0,"baseline_serpentine_s":131.0, ...}
//! ```
//!
//! See `docs/planner.md` for every field.

use serde::{Deserialize, Serialize};
use serra_motion::kinematics::Position;
use serra_motion::robot::RobotModel;
use serra_motion::Tool;
use serra_vision::camera_model::CameraModel;
use serra_vision::plant_map::PlantMap;

use crate::clearance::{Clearance, Yz};
use crate::estimate::{choose_directions, plants_per_hour};
use crate::fertilise::{self, Dose};
use crate::order::{self, Costs, SearchOptions, SearchStats};
use crate::params::{PlanParams, Task};
use crate::spray;
use crate::survey::{plan_survey, SurveyPlan};
use crate::timer::{MoveTimer, TrajectoryTimer};
use crate::visit::{Action, Candidate, Cell, Column, Phase, Waypoint};

/// Why no plan can be made at all (single plants are skipped, not errors).
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    /// The robot has no tool for the task.
    #[error("robot: {0}")]
    Tool(String),
    /// The home pose cannot be reached.
    #[error("params field home: {0}")]
    Home(String),
}

/// One plant's visit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Visit {
    /// Plant id from the map.
    pub plant_id: String,
    /// 1-based place in the tour.
    pub order: usize,
    /// Azimuth of the entry (deg, 0 = +z, 90 = +y); for a dose at the centre, 0.
    pub entry_direction_deg: f64,
    /// Waypoints in the tool-centre point of the tool in use.
    pub waypoints: Vec<Waypoint>,
    /// Grams dispensed (cells x grams per cell); 0 when spraying.
    pub dose_g: f64,
    /// Dispenser stepper steps; 0 when spraying.
    pub steps: u64,
    /// Time from leaving the previous stop to leaving this plant (s).
    pub expected_s: f64,
    /// Dwell at the plant (s): pulses or dose.
    pub dwell_s: f64,
    /// Spray volume (ml); 0 when dosing.
    pub spray_ml: f64,
    /// Fertiliser details (requested grams, cells, rounding error, rule).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dose: Option<Dose>,
    /// Where the dose goes: `rim_gap` or `centre`; absent when spraying.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dose_site: Option<String>,
    /// Whether the entry is one of the map's free directions.
    pub from_free_direction: bool,
}

/// A plant that gets no visit, and why.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Skipped {
    /// Plant id from the map.
    pub plant_id: String,
    /// Why.
    pub reason: String,
}

/// The whole plan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    /// `spray` or `fertilise`.
    pub task: Task,
    /// Tool whose tool-centre point the waypoints are in.
    pub tool: String,
    /// Home/park position, start and end of the tour.
    pub home: Waypoint,
    /// Visits in tour order.
    pub visits: Vec<Visit>,
    /// Plants with no visit, with reasons.
    pub skipped: Vec<Skipped>,
    /// Time of the tour from home back to home (s).
    pub total_s: f64,
    /// Plants treated per hour at that tour time.
    pub plants_per_hour: f64,
    /// Tour time of the serpentine order, same cost model (s).
    pub baseline_serpentine_s: f64,
    /// Plants per hour of the serpentine order.
    pub baseline_plants_per_hour: f64,
    /// Whether the serpentine order was kept because the search did not beat it.
    pub used_serpentine: bool,
    /// Survey poses for the pallet.
    pub survey: SurveyPlan,
    /// Survey plus tour (s).
    pub cycle_with_survey_s: f64,
    /// What the order search did.
    pub search: SearchStats,
}

/// Tour costs over the plants' representative candidates, with cached
/// costs to each node's nearest neighbours (no dense matrix).
struct CellCosts<'a> {
    cell: &'a Cell<'a>,
    cols: Vec<Column>,
    /// Neighbours per node (`k` each, `nb[a * k..(a + 1) * k]`), nearest by cost first.
    k: usize,
    nb: Vec<u32>,
    nb_cost: Vec<f64>,
    /// Per node, the lowest height of any transit from it ([`Cell::floor_x`]).
    floor_x: Vec<f64>,
    /// Every cost priced so far (the neighbour pairs' first), and the
    /// floors of pairs ruled out without pricing.
    memo: std::cell::RefCell<crate::clearance::FastMap<u64, Priced>>,
}

impl<'a> CellCosts<'a> {
    fn new(cell: &'a Cell<'a>, cols: Vec<Column>, k: usize) -> Self {
        let pts: Vec<Yz> = cols.iter().map(|c| c.at).collect();
        let knn = knn(&pts, k);
        let k = knn.first().map_or(0, |l| l.len());
        let mut nb = Vec::with_capacity(cols.len() * k);
        let mut nb_cost: Vec<f64> = Vec::with_capacity(cols.len() * k);
        for (a, list) in knn.iter().enumerate() {
            let mut v: Vec<(u32, f64)> = list
                .iter()
                .map(|&b| {
                    let bu = b as usize;
                    // A pair in both lists is priced once: b's list, if b
                    // comes first, already holds it.
                    let earlier = if bu < a {
                        nb[bu * k..(bu + 1) * k]
                            .iter()
                            .position(|&x| x as usize == a)
                            .map(|i| nb_cost[bu * k + i])
                    } else {
                        None
                    };
                    (b, earlier.unwrap_or_else(|| transit(cell, &cols, a, bu)))
                })
                .collect();
            v.sort_by(|x, y| x.1.total_cmp(&y.1).then(x.0.cmp(&y.0)));
            nb.extend(v.iter().map(|x| x.0));
            nb_cost.extend(v.iter().map(|x| x.1));
        }
        let mut memo = crate::clearance::FastMap::default();
        memo.reserve(nb.len());
        for a in 0..cols.len() {
            for i in a * k..(a + 1) * k {
                memo.insert(pair_key(a, nb[i] as usize), Priced::Cost(nb_cost[i]));
            }
        }
        let floor_x = cols.iter().map(|c| cell.floor_x(c)).collect();
        Self {
            cell,
            cols,
            k,
            nb,
            nb_cost,
            floor_x,
            memo: std::cell::RefCell::new(memo),
        }
    }
}

/// What the memo holds for a pair: its cost, or only a floor of it.
#[derive(Debug, Clone, Copy)]
enum Priced {
    Cost(f64),
    Floor(f64),
}

impl CellCosts<'_> {
    /// The cost if it has been priced (the neighbour pairs are priced up
    /// front), else the floor if one has been worked out.
    fn known(&self, a: usize, b: usize) -> Option<Priced> {
        if a == b {
            return Some(Priced::Cost(0.0));
        }
        self.memo.borrow().get(&pair_key(a, b)).copied()
    }
}

fn pair_key(a: usize, b: usize) -> u64 {
    (a.min(b) as u64) << 32 | a.max(b) as u64
}

/// The transit time between columns `a` and `b`, always priced from the
/// lower index, so that the tour cost is exactly symmetric.
fn transit(cell: &Cell<'_>, cols: &[Column], a: usize, b: usize) -> f64 {
    let (lo, hi) = (a.min(b), a.max(b));
    cell.transit_s(&cols[lo], &cols[hi])
}

impl Costs for CellCosts<'_> {
    fn len(&self) -> usize {
        self.cols.len()
    }
    fn cost(&self, a: usize, b: usize) -> f64 {
        if let Some(Priced::Cost(v)) = self.known(a, b) {
            return v;
        }
        let v = transit(self.cell, &self.cols, a, b);
        self.memo
            .borrow_mut()
            .insert(pair_key(a, b), Priced::Cost(v));
        v
    }
    fn cost_or_floor(&self, a: usize, b: usize) -> Result<f64, f64> {
        match self.known(a, b) {
            Some(Priced::Cost(v)) => return Ok(v),
            Some(Priced::Floor(f)) => return Err(f),
            None => {}
        }
        if !self.cell.timer.monotone() {
            return Ok(self.cost(a, b));
        }
        let (lo, hi) = (a.min(b), a.max(b));
        let (fl, fh) = (self.floor_x[lo], self.floor_x[hi]);
        // A hair below, so that rounding never lifts it above the cost.
        let f = self
            .cell
            .transit_floor_s(&self.cols[lo], &self.cols[hi], fl, fh)
            * (1.0 - 1e-9);
        // Kept, as pairs ruled out once tend to come up again.
        self.memo
            .borrow_mut()
            .insert(pair_key(a, b), Priced::Floor(f));
        Err(f)
    }
    fn neighbours(&self, a: usize) -> &[u32] {
        &self.nb[a * self.k..(a + 1) * self.k]
    }
    fn neighbour_costs(&self, a: usize) -> &[f64] {
        &self.nb_cost[a * self.k..(a + 1) * self.k]
    }
    fn point(&self, a: usize) -> Yz {
        self.cols[a].at
    }
}

/// The k nearest points of every point (Euclidean, a uniform grid).
fn knn(pts: &[Yz], k: usize) -> Vec<Vec<u32>> {
    let n = pts.len();
    let k = k.min(n.saturating_sub(1));
    if n == 0 {
        return Vec::new();
    }
    let (mut y0, mut y1, mut z0, mut z1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for p in pts {
        y0 = y0.min(p.y);
        y1 = y1.max(p.y);
        z0 = z0.min(p.z);
        z1 = z1.max(p.z);
    }
    let area = ((y1 - y0) * (z1 - z0)).max(1.0);
    let cell = (area / n as f64).sqrt().max(1.0) * 1.5;
    let gy = ((y1 - y0) / cell) as usize + 1;
    let gz = ((z1 - z0) / cell) as usize + 1;
    let mut grid: Vec<Vec<u32>> = vec![Vec::new(); gy * gz];
    let key = |p: Yz| {
        (((p.y - y0) / cell) as usize).min(gy - 1) * gz + (((p.z - z0) / cell) as usize).min(gz - 1)
    };
    for (i, p) in pts.iter().enumerate() {
        grid[key(*p)].push(i as u32);
    }
    let mut out = Vec::with_capacity(n);
    let mut cand: Vec<(f64, u32)> = Vec::new();
    let by_dist = |a: &(f64, u32), b: &(f64, u32)| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1));
    for (i, p) in pts.iter().enumerate() {
        let cy = (((p.y - y0) / cell) as isize).min(gy as isize - 1);
        let cz = (((p.z - z0) / cell) as isize).min(gz as isize - 1);
        let mut ring = 0isize;
        cand.clear();
        loop {
            for dy in -ring..=ring {
                for dz in -ring..=ring {
                    if dy.abs() != ring && dz.abs() != ring {
                        continue;
                    }
                    let (yy, zz) = (cy + dy, cz + dz);
                    if yy < 0 || zz < 0 || yy >= gy as isize || zz >= gz as isize {
                        continue;
                    }
                    for &j in &grid[yy as usize * gz + zz as usize] {
                        if j as usize != i {
                            cand.push((pts[j as usize].dist(*p), j));
                        }
                    }
                }
            }
            // Everything within `ring * cell` has been seen.
            let enough = k == 0
                || cand.len() >= k && {
                    cand.select_nth_unstable_by(k - 1, by_dist);
                    cand[k - 1].0 <= ring as f64 * cell
                };
            if enough || (ring as usize > gy.max(gz)) {
                break;
            }
            ring += 1;
        }
        // The k nearest (ties by index), in order.
        if cand.len() > k && k > 0 {
            cand.select_nth_unstable_by(k - 1, by_dist);
        }
        cand.truncate(k);
        cand.sort_unstable_by(by_dist);
        out.push(cand.iter().map(|x| x.1).collect());
    }
    out
}

/// Everything [`plan`] needs.
pub struct PlanInput<'a> {
    /// The plant map.
    pub map: &'a PlantMap,
    /// Spray or fertilise.
    pub task: Task,
    /// Parameters.
    pub params: &'a PlanParams,
    /// The robot.
    pub robot: &'a RobotModel,
    /// The move-time model; `None` for the motion layer's S-curve timer with `params.limits`.
    pub timer: Option<&'a dyn MoveTimer>,
    /// The survey camera; `None` for `CameraModel::nominal()`.
    pub camera: Option<&'a CameraModel>,
}

/// Per-plant candidates and what else the plan needs to know about them.
struct Feasible {
    index: usize,
    candidates: Vec<Candidate>,
    sites: Vec<&'static str>,
    dose: Option<Dose>,
}

/// What both [`plan`] and [`with_tour_costs`] set up before the search:
/// the tool, the move timer, the obstacles, and from them the cell.
struct Setup<'a> {
    input: &'a PlanInput<'a>,
    tool: Tool,
    own_timer: TrajectoryTimer,
    clearance: Clearance,
}

impl<'a> Setup<'a> {
    fn new(input: &'a PlanInput<'a>) -> Result<Self, PlanError> {
        let p = input.params;
        let tool = input
            .robot
            .tool(input.task.tool_name())
            .map_err(|e| PlanError::Tool(e.to_string()))?;
        Ok(Self {
            input,
            tool,
            own_timer: TrajectoryTimer {
                limits: p.limits.motion_limits(),
            },
            clearance: Clearance::new(
                &input.map.plants,
                p.clearance.margin_mm,
                p.clearance.pot_margin_mm,
            ),
        })
    }

    fn timer(&self) -> &dyn MoveTimer {
        self.input.timer.unwrap_or(&self.own_timer)
    }

    fn cell(&self) -> Cell<'_> {
        Cell {
            robot: self.input.robot,
            tool: self.tool.offset,
            timer: self.timer(),
            clearance: &self.clearance,
        }
    }
}

/// The start of the search: home's waypoint and column, the feasible
/// plants and the skipped ones, the tour costs over home + the plants'
/// best candidates, the serpentine, and the construction the search starts
/// from (the cheaper of nearest neighbour and serpentine) with its name.
struct Start<'c> {
    home: Waypoint,
    home_col: Column,
    feasible: Vec<Feasible>,
    skipped: Vec<Skipped>,
    costs: CellCosts<'c>,
    serp: Vec<usize>,
    start: Vec<usize>,
    name: &'static str,
}

fn start<'c>(cell: &'c Cell<'c>, input: &PlanInput<'_>) -> Result<Start<'c>, PlanError> {
    let p = input.params;
    let home = home_waypoint(cell, p)?;
    let home_col = Column {
        at: Yz::new(home.position.y, home.position.z),
        u: [home.commands[0], home.commands[1]],
        low_x: home.position.x,
    };
    let t0 = std::time::Instant::now();
    let (feasible, skipped) = candidates_for(cell, input);
    tracing::debug!(ms = t0.elapsed().as_millis() as u64, "candidates");
    // Tour over home + plants, on each plant's best candidate.
    let mut cols = vec![home_col];
    cols.extend(feasible.iter().map(|f| f.candidates[0].column()));
    let costs = CellCosts::new(cell, cols, p.order.neighbours);
    let serp = order::serpentine(&costs, row_pitch(input.map, &feasible));
    let nn = order::nearest_neighbour(&costs);
    let (start, name) = if order::tour_cost(&costs, &nn) <= order::tour_cost(&costs, &serp) {
        (nn, "nearest_neighbour")
    } else {
        (serp.clone(), "serpentine")
    };
    tracing::debug!(ms = t0.elapsed().as_millis() as u64, "construction");
    Ok(Start {
        home,
        home_col,
        feasible,
        skipped,
        costs,
        serp,
        start,
        name,
    })
}

/// Make the plan.
pub fn plan(input: &PlanInput<'_>) -> Result<Plan, PlanError> {
    let p = input.params;
    let setup = Setup::new(input)?;
    let tool = &setup.tool;
    let timer = setup.timer();
    let cell = setup.cell();
    let t0 = std::time::Instant::now();
    let Start {
        home,
        home_col,
        feasible,
        skipped,
        costs,
        serp,
        start,
        name,
    } = start(&cell, input)?;
    let (tour, mut stats) = order::optimise(
        &costs,
        start,
        SearchOptions {
            seed: p.order.seed,
            max_kicks: p.order.kicks(feasible.len()),
            time_budget_ms: p.order.time_budget_ms,
        },
    );
    stats.construction = name.into();
    tracing::debug!(
        ms = t0.elapsed().as_millis() as u64,
        kicks = stats.kicks,
        "search"
    );
    let plants: Vec<&[Candidate]> = feasible.iter().map(|f| f.candidates.as_slice()).collect();
    let to_order =
        |t: &[usize]| -> Vec<usize> { t.iter().filter(|&&x| x != 0).map(|&x| x - 1).collect() };
    let serp_order = to_order(&serp);
    let (serp_s, serp_choice) = choose_directions(&cell, &home_col, &plants, &serp_order);
    let plan_order = to_order(&tour);
    let (plan_s, plan_choice) = choose_directions(&cell, &home_col, &plants, &plan_order);
    let (ord, choice, used_serpentine) = if plan_s <= serp_s {
        (plan_order, plan_choice, false)
    } else {
        (serp_order, serp_choice, true)
    };
    // Assemble the visits with approach and exit tops.
    let mut visits = Vec::with_capacity(ord.len());
    let mut prev_col = home_col;
    let mut prev_last = home.clone();
    let mut total = 0.0;
    for (k, (&fi, &ci)) in ord.iter().zip(choice.iter()).enumerate() {
        let f = &feasible[fi];
        let cand = &f.candidates[ci];
        let col = cand.column();
        let next_col = match ord.get(k + 1) {
            Some(&nf) => feasible[nf].candidates[choice[k + 1]].column(),
            None => home_col,
        };
        let h_in = cell.transit_height(&prev_col, &col);
        let h_out = cell.transit_height(&col, &next_col);
        let top = |h: f64, phase| Waypoint {
            position: Position::new(h, col.at.y, col.at.z),
            commands: [col.u[0], col.u[1], cell.u3_at(h)],
            action: Action::Move,
            phase,
            pulse_ms: None,
        };
        // The previous stop rises to h_in before the traverse.
        let prev_top = Waypoint {
            position: Position::new(h_in, prev_col.at.y, prev_col.at.z),
            commands: [prev_col.u[0], prev_col.u[1], cell.u3_at(h_in)],
            action: Action::Move,
            phase: Phase::Retreat,
            pulse_ms: None,
        };
        let mut wps = vec![top(h_in, Phase::Approach)];
        wps.extend(cand.inner.iter().cloned());
        wps.push(top(h_out, Phase::Retreat));
        let mut seq = vec![prev_last.clone(), prev_top];
        seq.extend(wps.iter().cloned());
        let expected = cell.path_s(&seq) + cand.dwell_s;
        total += expected;
        let plant = &input.map.plants[f.index];
        let (dose_g, steps) = f.dose.as_ref().map_or((0.0, 0), |d| (d.dose_g, d.steps));
        let site = f
            .sites
            .get(ci)
            .copied()
            .filter(|s| !s.is_empty())
            .map(String::from);
        visits.push(Visit {
            plant_id: plant.id.clone(),
            order: k + 1,
            entry_direction_deg: cand.direction_deg,
            expected_s: expected,
            dwell_s: cand.dwell_s,
            spray_ml: if input.task == Task::Spray {
                spray::volume_ml(&p.spray)
            } else {
                0.0
            },
            waypoints: wps.clone(),
            dose_g,
            steps,
            dose: f.dose.clone(),
            dose_site: site,
            from_free_direction: cand.from_free_direction,
        });
        prev_last = wps.last().cloned().unwrap_or_else(|| home.clone());
        prev_col = Column {
            low_x: h_out,
            ..col
        };
    }
    // Back home: traverse at the last exit height, then down to home.
    let h_home = cell.transit_height(&prev_col, &home_col);
    let home_top = Waypoint {
        position: Position::new(h_home, home_col.at.y, home_col.at.z),
        commands: [home_col.u[0], home_col.u[1], cell.u3_at(h_home)],
        action: Action::Move,
        phase: Phase::Retreat,
        pulse_ms: None,
    };
    total += cell.path_s(&[prev_last, home_top, home.clone()]);
    let camera = input.camera.copied().unwrap_or_else(CameraModel::nominal);
    tracing::debug!(
        ms = t0.elapsed().as_millis() as u64,
        "directions and visits"
    );
    let survey = plan_survey(input.robot, &camera, &p.survey, &p.pallet, timer);
    let n = visits.len();
    Ok(Plan {
        task: input.task,
        tool: tool.name.clone(),
        home,
        visits,
        skipped,
        total_s: total,
        plants_per_hour: plants_per_hour(n, total),
        baseline_serpentine_s: serp_s,
        baseline_plants_per_hour: plants_per_hour(n, serp_s),
        used_serpentine,
        cycle_with_survey_s: total + survey.time_s,
        survey,
        search: stats,
    })
}

/// Per-plant candidates, or a reason to skip.
fn candidates_for(cell: &Cell<'_>, input: &PlanInput<'_>) -> (Vec<Feasible>, Vec<Skipped>) {
    let p = input.params;
    let mut feasible: Vec<Feasible> = Vec::new();
    let mut skipped = Vec::new();
    for (i, plant) in input.map.plants.iter().enumerate() {
        let res = match input.task {
            Task::Spray => spray::candidates(cell, plant, i, &p.spray).map(|c| {
                let n = c.len();
                (c, vec![""; n], None)
            }),
            Task::Fertilise => {
                let (g, rule) = fertilise::requested_grams(plant, &p.fertilise, p.pallet.bench_x);
                let d = fertilise::dose(g, rule, &p.dispenser);
                if d.steps == 0 {
                    Err(format!(
                        "dose {:.3} g rounds to 0 cells of {} g",
                        d.requested_g, p.dispenser.grams_per_cell
                    ))
                } else {
                    fertilise::candidates(cell, plant, i, &p.fertilise, &d).map(|v| {
                        let (c, s): (Vec<_>, Vec<_>) = v.into_iter().unzip();
                        (c, s, Some(d))
                    })
                }
            }
        };
        match res {
            Ok((candidates, sites, dose)) => feasible.push(Feasible {
                index: i,
                candidates,
                sites,
                dose,
            }),
            Err(reason) => skipped.push(Skipped {
                plant_id: plant.id.clone(),
                reason,
            }),
        }
    }
    (feasible, skipped)
}

/// Run `f` on the tour costs the planner searches (home = node 0, then the
/// feasible plants' best candidates in map order) and the construction
/// tour it starts from: for the benches and tests that compare the search
/// with an exact optimum or a long reference run on the same costs.
pub fn with_tour_costs<R>(
    input: &PlanInput<'_>,
    f: impl FnOnce(&dyn Costs, Vec<usize>) -> R,
) -> Result<R, PlanError> {
    let setup = Setup::new(input)?;
    let cell = setup.cell();
    let s = start(&cell, input)?;
    Ok(f(&s.costs, s.start))
}

/// The serpentine's row pitch: the median stem spacing along the belt, or
/// the mean canopy diameter.
fn row_pitch(map: &PlantMap, feasible: &[Feasible]) -> f64 {
    let d: Vec<f64> = feasible
        .iter()
        .map(|f| 2.0 * map.plants[f.index].canopy_radius_mm)
        .collect();
    if d.is_empty() {
        200.0
    } else {
        d.iter().sum::<f64>() / d.len() as f64
    }
}

/// Home: `params.home` or the top of the tool axis over the near edge of
/// the pallet, with its commands.
fn home_waypoint(cell: &Cell<'_>, p: &PlanParams) -> Result<Waypoint, PlanError> {
    let pos = p.home.unwrap_or(Position::new(
        cell.top_reach_x(),
        p.pallet.centre_y,
        p.pallet.centre_z - p.pallet.width_z_mm / 2.0 - 100.0,
    ));
    cell.waypoint(pos, Action::Move, Phase::Approach)
        .map_err(|e| PlanError::Home(format!("home {pos:?} unreachable: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::{prop, prop_assert_eq, proptest, ProptestConfig};

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(128))]

        /// The grid's k nearest are exactly a full sort's (ties by index),
        /// for clustered, spread-out and duplicate points alike.
        #[test]
        fn knn_equals_brute_force(pts in prop::collection::vec((0.0f64..3000.0, 0.0f64..300.0, 0u8..8), 1..80), k in 0usize..14) {
            let pts: Vec<Yz> = pts
                .into_iter()
                .map(|(y, z, s)| match s {
                    0 => Yz::new(y * 50.0, z),           // far out
                    1 => Yz::new(100.0, 100.0),          // duplicates
                    _ => Yz::new(y, z),
                })
                .collect();
            let got = knn(&pts, k);
            for (i, p) in pts.iter().enumerate() {
                let mut all: Vec<(f64, u32)> = (0..pts.len() as u32)
                    .filter(|&j| j as usize != i)
                    .map(|j| (pts[j as usize].dist(*p), j))
                    .collect();
                all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
                let want: Vec<u32> = all.iter().take(k).map(|x| x.1).collect();
                prop_assert_eq!(&got[i], &want, "point {}", i);
            }
        }
    }
}
