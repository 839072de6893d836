//! The simulated cell: three axes, the conveyor with the scenario's
//! pallets, the tools, and the truth of what the tools applied.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::actuator::Actuator;
use super::sensors::{PositionSensors, RawSensors};
use super::truth::Truth;
use super::SimConfig;
use crate::kinematics::Position;
use crate::link::protocol::{switch_bit, ToolOutputs};
use crate::robot::ToolOffset;

/// Tool parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ToolParams {
    /// Spray flow with the valve open (ml/s).
    pub spray_flow_ml_s: f64,
    /// Fertiliser per vane-wheel cell (g).
    pub dispenser_g_per_cell: f64,
    /// Cells of the rotary vane wheel per turn.
    pub dispenser_cells_per_turn: u32,
    /// Stepper steps per vane-wheel turn.
    pub dispenser_steps_per_turn: u32,
    /// Stepper rate (steps/s).
    pub dispenser_step_hz: f64,
}

impl Default for ToolParams {
    /// 5 ml/s spray; a vane wheel of 8 cells of 0.5 g turned by a
    /// 200-step stepper at 400 steps/s (0.02 g per step, 8 g/s).
    fn default() -> Self {
        Self {
            spray_flow_ml_s: 5.0,
            dispenser_g_per_cell: 0.5,
            dispenser_cells_per_turn: 8,
            dispenser_steps_per_turn: 200,
            dispenser_step_hz: 400.0,
        }
    }
}

impl ToolParams {
    /// Fertiliser per stepper step (g).
    pub fn grams_per_step(&self) -> f64 {
        self.dispenser_g_per_cell * f64::from(self.dispenser_cells_per_turn)
            / f64::from(self.dispenser_steps_per_turn.max(1))
    }

    /// Check the parameters.
    pub fn validate(&self) -> Result<(), String> {
        for (f, v) in [
            ("spray_flow_ml_s", self.spray_flow_ml_s),
            ("dispenser_g_per_cell", self.dispenser_g_per_cell),
            ("dispenser_step_hz", self.dispenser_step_hz),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("{f} must be > 0, got {v}"));
            }
        }
        if self.dispenser_cells_per_turn == 0 || self.dispenser_steps_per_turn == 0 {
            return Err("dispenser cells and steps per turn must be > 0".into());
        }
        Ok(())
    }
}

/// Per-plant visit state (a visit: a contiguous stay of the tool at that plant).
#[derive(Debug, Clone, Copy, Default)]
struct Visit {
    under_canopy: bool,
    sprayed: bool,
    over_pot: bool,
    dosed: bool,
}

/// The physical cell.
pub struct Cell {
    cfg: SimConfig,
    /// The three axes.
    pub axes: [Actuator; 3],
    /// Position sensors.
    pub sensors: PositionSensors,
    rng: ChaCha8Rng,
    /// Simulated time (s).
    pub time_s: f64,
    /// Belt travel since start (mm).
    pub belt_mm: f64,
    /// Actual tool states (after the board's protection).
    pub tools: ToolOutputs,
    /// The truth of what was applied.
    pub truth: Truth,
    visits: Vec<Visit>,
    truth_changed: bool,
    count_changed: bool,
    faults_started: bool,
    sprayer: ToolOffset,
    spout: ToolOffset,
}

impl Cell {
    /// A cell at rest at the configuration's start position, truth fresh
    /// for the scenario (merge an earlier file with [`Cell::continue_truth`]).
    pub fn new(cfg: SimConfig) -> Self {
        let axes = [0, 1, 2].map(|i| Actuator::new(cfg.actuators[i], cfg.start_u[i]));
        let sensors = PositionSensors::new(
            cfg.scale,
            cfg.sensors,
            cfg.dt(),
            axes[0].screw_rev,
            [axes[1].pos_rev, axes[2].pos_rev],
        );
        let truth = Truth::for_scenario(&cfg.scenario);
        let sprayer = cfg
            .robot
            .tool("sprayer")
            .map(|t| t.offset)
            .unwrap_or_default();
        let spout = cfg
            .robot
            .tool("dispenser")
            .map(|t| t.offset)
            .unwrap_or_default();
        Self {
            rng: ChaCha8Rng::seed_from_u64(cfg.seed),
            belt_mm: if cfg.first_pallet_in_place {
                cfg.scenario.conveyor.pitch_mm
            } else {
                0.0
            },
            visits: vec![Visit::default(); truth.plants.len()],
            axes,
            sensors,
            time_s: 0.0,
            tools: ToolOutputs::default(),
            truth,
            truth_changed: false,
            count_changed: false,
            faults_started: false,
            sprayer,
            spout,
            cfg,
        }
    }

    /// Continue from an earlier truth (loaded from the truth file).
    pub fn continue_truth(&mut self, earlier: Truth) {
        self.truth.merge_earlier(earlier);
        self.visits = vec![Visit::default(); self.truth.plants.len()];
    }

    /// The configuration.
    pub fn config(&self) -> &SimConfig {
        &self.cfg
    }

    /// True actuator positions (u1, u2, u3, revolutions of stroke).
    pub fn true_u(&self) -> [f64; 3] {
        [
            self.axes[0].pos_rev,
            self.axes[1].pos_rev,
            self.axes[2].pos_rev,
        ]
    }

    /// Tool-centre point of a tool offset at the true positions (None if a linkage cannot close).
    pub fn tcp(&self, tool: &ToolOffset) -> Option<Position> {
        self.cfg
            .robot
            .fk_unchecked(self.true_u(), tool)
            .ok()
            .map(|p| p.position)
    }

    /// The sprayer's tool-centre point.
    pub fn sprayer_tcp(&self) -> Option<Position> {
        self.tcp(&self.sprayer)
    }

    /// The dispenser spout.
    pub fn spout_tcp(&self) -> Option<Position> {
        self.tcp(&self.spout)
    }

    /// Centre y (mm) of pallet `i` on the belt now (pallets travel towards +y).
    pub fn pallet_y(&self, i: usize) -> f64 {
        let c = &self.cfg.scenario.conveyor;
        c.work_y + self.belt_mm - (i as f64 + 1.0) * c.pitch_mm
    }

    /// Index of the pallet in place, if any.
    pub fn pallet_in_place(&self) -> Option<usize> {
        let c = &self.cfg.scenario.conveyor;
        (0..self.cfg.scenario.pallets.len())
            .find(|&i| (self.pallet_y(i) - c.work_y).abs() <= c.in_place_window_mm)
    }

    /// Switch bits: limits, home, pallet in place, e-stop input.
    pub fn switches(&self) -> u16 {
        let mut s = 0;
        for (i, a) in self.axes.iter().enumerate() {
            let lo = self.cfg.robot.u_min[i] - self.cfg.limit_beyond_rev;
            let hi = self.cfg.robot.u_max[i] + self.cfg.limit_beyond_rev;
            if a.pos_rev <= lo {
                s |= switch_bit::limit_min(i);
            }
            if a.pos_rev >= hi {
                s |= switch_bit::limit_max(i);
            }
        }
        if self.axes[0].pos_rev < self.cfg.scale.home_u1 {
            s |= switch_bit::HOME1;
        }
        if self.pallet_in_place().is_some() {
            s |= switch_bit::PALLET_IN_PLACE;
        }
        if self.estop_pressed() {
            s |= switch_bit::ESTOP;
        }
        s
    }

    /// Whether the e-stop input is pressed.
    pub fn estop_pressed(&self) -> bool {
        self.cfg.faults.estop_at_s.is_some_and(|t| self.time_s >= t)
    }

    /// The latest raw sensor readings.
    pub fn raw(&self) -> RawSensors {
        self.sensors.raw
    }

    /// Motor currents (A).
    pub fn currents(&self) -> [f64; 3] {
        [
            self.axes[0].current_a,
            self.axes[1].current_a,
            self.axes[2].current_a,
        ]
    }

    /// One physics step with the board's outputs: PWM duty per axis, tool
    /// states, and the dispenser steps made during this step.
    pub fn step(&mut self, duty: [f64; 3], tools: ToolOutputs, dispenser_steps: u32) {
        let dt = self.cfg.dt();
        self.time_s += dt;
        let f = self.cfg.faults;
        if !self.faults_started && self.time_s >= f.fault_after_s {
            self.faults_started = true;
            if let Some(a) = f.stall_axis {
                self.axes[a].jammed = true;
            }
            if let Some(a) = f.stuck_sensor {
                self.sensors.stick(a);
            }
        }
        for (a, d) in self.axes.iter_mut().zip(duty) {
            a.step(dt, d);
        }
        let (s1, p) = (
            self.axes[0].screw_rev,
            [self.axes[1].pos_rev, self.axes[2].pos_rev],
        );
        self.sensors.sample(s1, p, &mut self.rng);
        self.tools = tools;
        if tools.conveyor_run {
            self.belt_mm += self.cfg.scenario.conveyor.speed_mm_s * dt;
        }
        self.apply_tools(dt, dispenser_steps);
    }

    /// The plant (truth index) and its canopy geometry for each plant on the belt now.
    fn plants_now(&self) -> Vec<(usize, Position, f64, f64, f64)> {
        let s = &self.cfg.scenario;
        let mut out = Vec::new();
        for i in 0..s.pallets.len() {
            let y = self.pallet_y(i);
            // Only pallets near the cell matter.
            if (y - s.conveyor.work_y).abs() > s.conveyor.pitch_mm {
                continue;
            }
            for p in s.placed_at(i, y) {
                let Some(idx) = self.truth.plants.iter().position(|t| t.id == p.pot.id) else {
                    continue;
                };
                let (cr, ch) = p
                    .pot
                    .plant
                    .as_ref()
                    .map(|pl| (pl.canopy_radius_mm, pl.canopy_height_mm))
                    .unwrap_or((0.0, 0.0));
                out.push((idx, p.rim_centre, p.pot.rim_radius_mm, cr, ch));
            }
        }
        out
    }

    fn apply_tools(&mut self, dt: f64, steps: u32) {
        let plants = self.plants_now();
        // Spray: nearest canopy containing the nozzle.
        let nozzle = self.sprayer_tcp();
        let under = nozzle.and_then(|n| {
            plants
                .iter()
                .filter_map(|&(idx, rim, _, cr, ch)| {
                    let d = (n.y - rim.y).hypot(n.z - rim.z);
                    (cr > 0.0 && d <= cr && n.x >= rim.x && n.x <= rim.x + ch).then_some((idx, d))
                })
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map(|(i, _)| i)
        });
        // Dispenser: the pot whose rim circle contains the spout.
        let spout = self.spout_tcp();
        let pot = spout.and_then(|s| {
            plants.iter().find_map(|&(idx, rim, rr, _, _)| {
                ((s.y - rim.y).hypot(s.z - rim.z) <= rr && s.x >= rim.x).then_some(idx)
            })
        });
        for (k, v) in self.visits.iter_mut().enumerate() {
            let now_under = under == Some(k);
            if !now_under && v.under_canopy {
                v.sprayed = false;
                self.truth_changed = true;
            }
            v.under_canopy = now_under;
            let now_over = pot == Some(k);
            if !now_over && v.over_pot {
                v.dosed = false;
                self.truth_changed = true;
            }
            v.over_pot = now_over;
        }
        if self.tools.spray_valve {
            match under {
                Some(k) => {
                    let p = &mut self.truth.plants[k];
                    p.spray_ms_under_canopy += dt * 1000.0;
                    p.spray_ml += self.cfg.tools.spray_flow_ml_s * dt;
                    if !self.visits[k].sprayed {
                        self.visits[k].sprayed = true;
                        p.treatments.spray += 1;
                        self.count_changed = true;
                    }
                }
                None => self.truth.spray_ms_off_target += dt * 1000.0,
            }
            self.truth_changed = true;
        }
        if steps > 0 {
            let g = f64::from(steps) * self.cfg.tools.grams_per_step();
            match pot {
                Some(k) => {
                    let p = &mut self.truth.plants[k];
                    p.fertiliser_g += g;
                    if !self.visits[k].dosed {
                        self.visits[k].dosed = true;
                        p.treatments.fertilise += 1;
                        self.count_changed = true;
                    }
                }
                None => self.truth.fertiliser_spilled_g += g,
            }
            self.truth_changed = true;
        }
    }

    /// Whether the truth changed since the last take (and whether a count changed).
    pub fn truth_change(&self) -> (bool, bool) {
        (self.truth_changed, self.count_changed)
    }

    /// Whether the truth changed since the last call (and whether a count changed).
    pub fn take_truth_change(&mut self) -> (bool, bool) {
        let r = (self.truth_changed, self.count_changed);
        self.truth_changed = false;
        self.count_changed = false;
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn conveyor_brings_the_next_pallet_and_the_sensor_sees_it() {
        let mut cfg = SimConfig::reference();
        cfg.first_pallet_in_place = false;
        let mut c = Cell::new(cfg);
        assert_eq!(c.pallet_in_place(), None);
        let run = ToolOutputs {
            conveyor_run: true,
            ..ToolOutputs::default()
        };
        let mut t = 0;
        while c.switches() & switch_bit::PALLET_IN_PLACE == 0 && t < 20_000 {
            c.step([0.0; 3], run, 0);
            t += 1;
        }
        assert_eq!(c.pallet_in_place(), Some(0));
        // 800 mm at 150 mm/s less the 5 mm window: about 5.3 s.
        assert!((5200..5400).contains(&t), "{t} ms");
    }

    #[test]
    fn limit_and_home_switches_follow_the_axis() {
        let mut cfg = SimConfig::reference();
        cfg.start_u = [0.2, 75.25 + 0.6, 50.0];
        let c = Cell::new(cfg);
        let s = c.switches();
        assert!(s & switch_bit::HOME1 != 0);
        assert!(s & switch_bit::limit_max(1) != 0);
        assert!(s & switch_bit::limit_min(0) == 0);
    }
}
