//! One axis: a 12 V DC motor (with its gearbox) turning an endless screw
//! that drives a linear actuator.
//!
//! Model, per axis, on the screw shaft (angle in screw revolutions, speed
//! w in rad/s):
//!
//! ```text
//! i        = (V - Ke w) / R                    (armature; inductance neglected: L/R ~ 0.5 ms << 1 ms step)
//! J dw/dt  = Kt i - b w - sgn(w) (Tc + Ts)     (viscous b, Coulomb Tc, screw load torque Ts)
//! Ts       = |F| rm (mu +- tan(l)) / (1 -+ mu tan(l))    (+ when the load F opposes the motion)
//! ```
//!
//! with `tan(l) = lead / (pi dm)` the lead angle of a screw of mean
//! diameter dm and friction mu. With mu > tan(l) the screw is
//! self-locking: Ts stays positive even when the load helps the motion, so
//! a load alone can never turn the motor. The actuator length follows the
//! screw through a backlash dead band, and stops hard at the ends of its
//! travel (the box Omega plus an overtravel), where the motor stalls and
//! its current rises to V/R.
//!
//! Defaults give a no-load speed of 46.0 rad/s = 7.32 screw rev/s, which is
//! 29.3 mm/s of actuator stroke with a 4 mm/rev screw, a stall current of
//! 6 A and a stall thrust of about 980 N.

use std::f64::consts::PI;

use serde::{Deserialize, Serialize};

/// Physical parameters of one actuator.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ActuatorParams {
    /// Supply voltage at duty 1 (V).
    pub supply_v: f64,
    /// Armature resistance (ohm).
    pub resistance_ohm: f64,
    /// Back-EMF constant at the screw shaft (V s/rad), gearbox included.
    pub ke_v_s_per_rad: f64,
    /// Torque constant at the screw shaft (N m/A), gearbox included.
    pub kt_nm_per_a: f64,
    /// Inertia of rotor, gearbox and screw at the screw shaft (kg m^2).
    pub inertia_kg_m2: f64,
    /// Viscous friction (N m s/rad).
    pub viscous_nm_s_per_rad: f64,
    /// Coulomb friction of motor and gearbox (N m).
    pub coulomb_nm: f64,
    /// Screw lead: actuator stroke per screw revolution (mm/rev), = k of the robot model.
    pub lead_mm: f64,
    /// Screw mean diameter (mm).
    pub screw_mean_diameter_mm: f64,
    /// Screw-nut friction coefficient.
    pub screw_friction: f64,
    /// Constant axial load (N): positive opposes extension (u growing).
    pub load_n: f64,
    /// Backlash between screw and actuator (revolutions of the screw, full band).
    pub backlash_rev: f64,
    /// Lower end of the actuator's travel (revolutions): the hard stop.
    pub hard_min_rev: f64,
    /// Upper end of the actuator's travel (revolutions): the hard stop.
    pub hard_max_rev: f64,
}

impl ActuatorParams {
    /// The reference actuator for a screw of `lead_mm` and a command box
    /// `[u_min, u_max]`: hard stops 1 revolution beyond the box.
    pub fn reference(lead_mm: f64, u_min: f64, u_max: f64) -> Self {
        Self {
            supply_v: 12.0,
            resistance_ohm: 2.0,
            ke_v_s_per_rad: 0.255,
            kt_nm_per_a: 0.255,
            inertia_kg_m2: 1.0e-4,
            viscous_nm_s_per_rad: 1.0e-4,
            coulomb_nm: 0.03,
            lead_mm,
            screw_mean_diameter_mm: 12.0,
            screw_friction: 0.15,
            load_n: 0.0,
            backlash_rev: 0.02,
            hard_min_rev: u_min - 1.0,
            hard_max_rev: u_max + 1.0,
        }
    }

    /// tan of the screw's lead angle.
    pub fn tan_lead(&self) -> f64 {
        self.lead_mm / (PI * self.screw_mean_diameter_mm)
    }

    /// Whether the screw is self-locking (friction exceeds the lead angle).
    pub fn self_locking(&self) -> bool {
        self.screw_friction > self.tan_lead()
    }

    /// Steady no-load speed at full duty (rad/s of the screw), from the model.
    pub fn no_load_speed_rad_s(&self) -> f64 {
        let (kt, ke, r) = (self.kt_nm_per_a, self.ke_v_s_per_rad, self.resistance_ohm);
        ((kt * self.supply_v / r - self.coulomb_nm) / (kt * ke / r + self.viscous_nm_s_per_rad))
            .max(0.0)
    }

    /// Steady no-load actuator speed at full duty (mm/s).
    pub fn no_load_speed_mm_s(&self) -> f64 {
        self.no_load_speed_rad_s() / (2.0 * PI) * self.lead_mm
    }

    /// Screw load torque (N m) when moving in direction `s` (+1 extends).
    fn screw_torque(&self, s: f64) -> f64 {
        let f = self.load_n;
        if f == 0.0 {
            return 0.0;
        }
        let rm = self.screw_mean_diameter_mm / 2000.0;
        let (mu, tl) = (self.screw_friction, self.tan_lead());
        let t = if f * s > 0.0 {
            // Load opposes the motion: raising.
            f.abs() * rm * (mu + tl) / (1.0 - mu * tl)
        } else {
            // Load helps the motion: lowering.
            f.abs() * rm * (mu - tl) / (1.0 + mu * tl)
        };
        t.max(0.0)
    }

    /// Check the parameters: finite, positive where physical, self-locking, stops in order.
    pub fn validate(&self) -> Result<(), String> {
        let pos = [
            ("supply_v", self.supply_v),
            ("resistance_ohm", self.resistance_ohm),
            ("ke_v_s_per_rad", self.ke_v_s_per_rad),
            ("kt_nm_per_a", self.kt_nm_per_a),
            ("inertia_kg_m2", self.inertia_kg_m2),
            ("lead_mm", self.lead_mm),
            ("screw_mean_diameter_mm", self.screw_mean_diameter_mm),
        ];
        for (f, v) in pos {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("{f} must be > 0, got {v}"));
            }
        }
        for (f, v) in [
            ("viscous_nm_s_per_rad", self.viscous_nm_s_per_rad),
            ("coulomb_nm", self.coulomb_nm),
            ("screw_friction", self.screw_friction),
            ("backlash_rev", self.backlash_rev),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("{f} must be >= 0, got {v}"));
            }
        }
        if !self.load_n.is_finite() {
            return Err("load_n must be finite".into());
        }
        if !self.self_locking() {
            return Err(format!(
                "screw_friction {} does not exceed tan(lead angle) {:.4}: the screw would back-drive",
                self.screw_friction,
                self.tan_lead()
            ));
        }
        if self.hard_min_rev >= self.hard_max_rev || self.hard_min_rev.is_nan() {
            return Err("hard_min_rev must be below hard_max_rev".into());
        }
        Ok(())
    }
}

/// The state of one actuator.
#[derive(Debug, Clone, PartialEq)]
pub struct Actuator {
    /// Parameters.
    pub params: ActuatorParams,
    /// Screw angle (revolutions); the encoder of joint 1 reads this.
    pub screw_rev: f64,
    /// Screw speed (rad/s).
    pub omega: f64,
    /// Actuator position (revolutions-equivalent of stroke: length = base + lead * pos);
    /// the potentiometers read this.
    pub pos_rev: f64,
    /// Armature current (A).
    pub current_a: f64,
    /// Mechanically jammed (fault injection): nothing moves, the motor stalls.
    pub jammed: bool,
}

/// Internal sub-steps per call of [`Actuator::step`].
const SUBSTEPS: usize = 4;
/// Below this speed (rad/s) the axis counts as at rest (static friction applies).
const REST: f64 = 1e-6;

impl Actuator {
    /// An actuator at rest at position `u` (revolutions).
    pub fn new(params: ActuatorParams, u: f64) -> Self {
        let u = u.clamp(params.hard_min_rev, params.hard_max_rev);
        Self {
            params,
            screw_rev: u,
            omega: 0.0,
            pos_rev: u,
            current_a: 0.0,
            jammed: false,
        }
    }

    /// Actuator speed (revolutions of stroke per second, = screw rev/s when engaged).
    pub fn speed_rev_s(&self) -> f64 {
        self.omega / (2.0 * PI)
    }

    /// Advance by `dt` seconds with PWM duty `duty` in [-1, 1].
    pub fn step(&mut self, dt: f64, duty: f64) {
        let p = self.params;
        let duty = if duty.is_finite() {
            duty.clamp(-1.0, 1.0)
        } else {
            0.0
        };
        let v = duty * p.supply_v;
        if self.jammed {
            self.omega = 0.0;
            self.current_a = v / p.resistance_ohm;
            return;
        }
        let h = dt / SUBSTEPS as f64;
        let (kt, ke, r, j) = (
            p.kt_nm_per_a,
            p.ke_v_s_per_rad,
            p.resistance_ohm,
            p.inertia_kg_m2,
        );
        let damping = kt * ke / r + p.viscous_nm_s_per_rad;
        for _ in 0..SUBSTEPS {
            let drive = kt * (v - ke * self.omega) / r - p.viscous_nm_s_per_rad * self.omega;
            if self.omega.abs() < REST {
                let s = drive.signum();
                let hold = p.coulomb_nm + p.screw_torque(s);
                if drive.abs() <= hold {
                    self.omega = 0.0;
                    self.current_a = v / r;
                    continue;
                }
            }
            let s = if self.omega.abs() >= REST {
                self.omega.signum()
            } else {
                drive.signum()
            };
            let fric = p.coulomb_nm + p.screw_torque(s);
            // Implicit in the linear damping (stable for any step).
            let w = (j * self.omega + h * (kt * v / r - s * fric)) / (j + h * damping);
            self.omega = if w * s < 0.0 { 0.0 } else { w };
            self.screw_rev += self.omega * h / (2.0 * PI);
            // Backlash: the actuator follows the screw outside the dead band.
            let half = p.backlash_rev / 2.0;
            if self.screw_rev - self.pos_rev > half {
                self.pos_rev = self.screw_rev - half;
            } else if self.pos_rev - self.screw_rev > half {
                self.pos_rev = self.screw_rev + half;
            }
            // Hard stops.
            if self.pos_rev >= p.hard_max_rev {
                self.pos_rev = p.hard_max_rev;
                self.screw_rev = self.screw_rev.min(p.hard_max_rev + half);
                if self.omega > 0.0 && self.screw_rev >= p.hard_max_rev + half - 1e-12 {
                    self.omega = 0.0;
                }
            } else if self.pos_rev <= p.hard_min_rev {
                self.pos_rev = p.hard_min_rev;
                self.screw_rev = self.screw_rev.max(p.hard_min_rev - half);
                if self.omega < 0.0 && self.screw_rev <= p.hard_min_rev - half + 1e-12 {
                    self.omega = 0.0;
                }
            }
            self.current_a = (v - ke * self.omega) / r;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(a: &mut Actuator, seconds: f64, duty: f64) {
        let n = (seconds * 1000.0).round() as usize;
        for _ in 0..n {
            a.step(1e-3, duty);
        }
    }

    #[test]
    fn no_load_speed_matches_the_documented_figure() {
        let p = ActuatorParams::reference(4.0, 0.0, 75.0);
        // The documented figure: 29.3 mm/s with a 4 mm/rev screw.
        assert!(
            (p.no_load_speed_mm_s() - 29.3).abs() < 0.1,
            "{}",
            p.no_load_speed_mm_s()
        );
        let mut a = Actuator::new(p, 10.0);
        run(&mut a, 0.5, 1.0);
        let u0 = a.pos_rev;
        run(&mut a, 1.0, 1.0);
        let mm_s = (a.pos_rev - u0) * p.lead_mm;
        assert!((mm_s - 29.3).abs() / 29.3 < 0.02, "measured {mm_s} mm/s");
        // Reverse at full duty: the same speed the other way.
        run(&mut a, 0.5, -1.0);
        let u1 = a.pos_rev;
        run(&mut a, 1.0, -1.0);
        let mm_s = (u1 - a.pos_rev) * p.lead_mm;
        assert!((mm_s - 29.3).abs() / 29.3 < 0.02, "measured {mm_s} mm/s");
        // And half duty gives about half speed (less friction's share).
        let mut a = Actuator::new(p, 10.0);
        run(&mut a, 0.5, 0.5);
        let u0 = a.pos_rev;
        run(&mut a, 1.0, 0.5);
        let half = (a.pos_rev - u0) * p.lead_mm;
        assert!(half > 13.0 && half < 14.7, "{half}");
    }

    #[test]
    fn self_locking_screw_holds_any_load_with_the_motor_off() {
        for load in [-2000.0, -300.0, 300.0, 2000.0] {
            let mut p = ActuatorParams::reference(4.0, 0.0, 100.0);
            p.load_n = load;
            assert!(p.self_locking());
            let mut a = Actuator::new(p, 50.0);
            run(&mut a, 2.0, 0.0);
            assert_eq!(a.pos_rev, 50.0, "load {load} N moved the axis");
            assert_eq!(a.omega, 0.0);
        }
    }

    #[test]
    fn load_slows_raising_more_than_lowering() {
        let mut p = ActuatorParams::reference(4.0, 0.0, 100.0);
        p.load_n = 400.0; // opposes extension
        let mut a = Actuator::new(p, 50.0);
        run(&mut a, 1.0, 1.0);
        let up = a.pos_rev - 50.0;
        let mut b = Actuator::new(p, 50.0);
        run(&mut b, 1.0, -1.0);
        let down = 50.0 - b.pos_rev;
        assert!(up > 0.0 && down > up, "up {up} down {down}");
        // Lowering still needs the motor: the screw does not run away.
        let free = Actuator::new(ActuatorParams::reference(4.0, 0.0, 100.0), 50.0);
        let mut c = free.clone();
        run(&mut c, 1.0, -1.0);
        assert!(
            down < 50.0 - c.pos_rev,
            "assisting load must not speed the axis up"
        );
    }

    #[test]
    fn a_back_driving_screw_is_refused() {
        let mut p = ActuatorParams::reference(20.0, 0.0, 10.0);
        p.screw_friction = 0.1;
        assert!(p.validate().unwrap_err().contains("back-drive"));
    }

    #[test]
    fn hard_stop_holds_and_the_motor_stalls() {
        let p = ActuatorParams::reference(4.0, 0.0, 10.0);
        let mut a = Actuator::new(p, 10.5);
        run(&mut a, 1.0, 1.0);
        assert_eq!(a.pos_rev, p.hard_max_rev);
        assert!(
            (a.current_a - 6.0).abs() < 0.05,
            "stall current {}",
            a.current_a
        );
        run(&mut a, 1.0, -1.0);
        assert!(a.pos_rev < 8.0, "leaves the stop again");
        let mut a = Actuator::new(p, 0.0);
        run(&mut a, 1.0, -1.0);
        assert_eq!(a.pos_rev, p.hard_min_rev);
    }

    #[test]
    fn backlash_is_a_dead_band_on_reversal() {
        let p = ActuatorParams::reference(4.0, 0.0, 100.0);
        let mut a = Actuator::new(p, 50.0);
        run(&mut a, 0.3, 0.6);
        let pos = a.pos_rev;
        let screw = a.screw_rev;
        assert!((screw - pos - p.backlash_rev / 2.0).abs() < 1e-9);
        // Reverse very briefly: the screw turns back, the actuator does not yet.
        a.omega = 0.0;
        for _ in 0..3 {
            a.step(1e-3, -0.3);
        }
        assert!(a.screw_rev < screw);
        if screw - a.screw_rev < p.backlash_rev {
            assert_eq!(a.pos_rev, pos);
        }
    }

    #[test]
    fn jammed_axis_does_not_move_and_draws_stall_current() {
        let mut a = Actuator::new(ActuatorParams::reference(4.0, 0.0, 100.0), 20.0);
        a.jammed = true;
        run(&mut a, 0.5, 1.0);
        assert_eq!(a.pos_rev, 20.0);
        assert!((a.current_a - 6.0).abs() < 1e-9);
    }
}
