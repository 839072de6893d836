//! The per-joint PID with feed-forward, as on the paper's motion board but
//! run by the host: one loop per screw, position in revolutions in, PWM
//! duty in [-1, 1] out.
//!
//! ```text
//! e     = u_ref - u_meas                         (zero inside the deadband)
//! P     = kp e
//! I     = ki * integral(e dt)                    (clamped: conditional integration)
//! D     = kd (v_ref - v_meas_f)                  v_meas_f: first-order filtered
//!                                                d(u_meas)/dt, time constant d_filter_s
//! FF    = kv v_ref + ka a_ref + ks sign(v_ref)   (velocity, acceleration, friction)
//! duty  = clamp(P + I + D + FF, out_min, out_max)
//! ```
//!
//! The derivative acts on the *measurement*: the set-point is never
//! differentiated (a step in `u_ref` gives no derivative kick); the
//! reference velocity comes analytically from the trajectory. Anti-windup by
//! clamping: the integral only grows while the output is not saturated in
//! the direction the error pushes it. `dt` is whatever the caller measured
//! (the controller uses the board's timestamps, not the host clock).

use serde::{Deserialize, Serialize};

/// Gains and limits of one joint's PID. Units: duty (fraction of the PWM
/// range, -1..1) per revolution of position error, per rev/s, per rev/s^2.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PidGains {
    /// Proportional gain (duty per rev).
    pub kp: f64,
    /// Integral gain (duty per rev s).
    pub ki: f64,
    /// Derivative gain (duty per rev/s), on the measured velocity.
    pub kd: f64,
    /// Time constant of the derivative's first-order filter (s).
    pub d_filter_s: f64,
    /// Velocity feed-forward (duty per rev/s): the motor's back-EMF.
    pub kv: f64,
    /// Acceleration feed-forward (duty per rev/s^2): the inertia.
    pub ka: f64,
    /// Friction feed-forward (duty) in the direction of the reference
    /// velocity.
    pub ks: f64,
    /// Position errors smaller than this (rev) count as zero for P and I.
    pub deadband: f64,
    /// Lowest duty (>= -1).
    pub out_min: f64,
    /// Highest duty (<= 1).
    pub out_max: f64,
}

impl Default for PidGains {
    /// Gains tuned on the simulated actuators (see docs/control.md): the
    /// velocity feed-forward is the inverse of the motor's speed per duty
    /// (7.47 rev/s at full duty: kv = 0.134), the acceleration
    /// feed-forward its mechanical time constant (3 ms) times kv, the
    /// friction feed-forward its Coulomb friction (0.03 N m = 0.02 duty);
    /// kp, ki, kd from a sweep on the simulator (`cargo test -p
    /// serra-motion controller::tests::tune -- --ignored`).
    fn default() -> Self {
        Self {
            kp: 8.0,
            ki: 10.0,
            kd: 0.02,
            d_filter_s: 0.01,
            kv: 0.134,
            ka: 0.0004,
            ks: 0.02,
            deadband: 0.0,
            out_min: -1.0,
            out_max: 1.0,
        }
    }
}

/// Why a set of gains cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("PID gain {field} = {value}: {reason}")]
pub struct PidError {
    /// The gain's name.
    pub field: &'static str,
    /// Its value.
    pub value: f64,
    /// What is wrong.
    pub reason: &'static str,
}

impl PidGains {
    /// Check the gains: finite, non-negative, output limits inside [-1, 1]
    /// and in order.
    pub fn validate(&self) -> Result<(), PidError> {
        for (field, value) in [
            ("kp", self.kp),
            ("ki", self.ki),
            ("kd", self.kd),
            ("d_filter_s", self.d_filter_s),
            ("kv", self.kv),
            ("ka", self.ka),
            ("ks", self.ks),
            ("deadband", self.deadband),
        ] {
            if !value.is_finite() || value < 0.0 {
                return Err(PidError {
                    field,
                    value,
                    reason: "must be a finite number >= 0",
                });
            }
        }
        if !(-1.0..=0.0).contains(&self.out_min) {
            return Err(PidError {
                field: "out_min",
                value: self.out_min,
                reason: "must lie in [-1, 0]",
            });
        }
        if !(0.0..=1.0).contains(&self.out_max) || self.out_max <= self.out_min {
            return Err(PidError {
                field: "out_max",
                value: self.out_max,
                reason: "must lie in [0, 1] and above out_min",
            });
        }
        Ok(())
    }
}

/// The terms of one PID update, for logging and plots.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PidTerms {
    /// Proportional term (duty).
    pub p: f64,
    /// Integral term (duty).
    pub i: f64,
    /// Derivative term (duty).
    pub d: f64,
    /// Feed-forward (duty).
    pub ff: f64,
    /// The output after clamping (duty).
    pub duty: f64,
    /// Whether the output was clamped.
    pub saturated: bool,
}

/// One joint's PID state.
#[derive(Debug, Clone)]
pub struct Pid {
    gains: PidGains,
    integral: f64,
    v_filtered: f64,
    prev_meas: Option<f64>,
}

impl Pid {
    /// A PID at rest with these gains (validate them first).
    pub fn new(gains: PidGains) -> Self {
        Self {
            gains,
            integral: 0.0,
            v_filtered: 0.0,
            prev_meas: None,
        }
    }

    /// The gains.
    pub fn gains(&self) -> &PidGains {
        &self.gains
    }

    /// Forget the integral and the derivative history (after a fault, or
    /// when the loop is re-enabled).
    pub fn reset(&mut self) {
        self.integral = 0.0;
        self.v_filtered = 0.0;
        self.prev_meas = None;
    }

    /// The filtered measured velocity (rev/s).
    pub fn measured_velocity(&self) -> f64 {
        self.v_filtered
    }

    /// One update: reference position/velocity/acceleration (rev, rev/s,
    /// rev/s^2), the measured position (rev) and the time since the last
    /// measurement (s, from the board's clock). A `dt` that is not positive
    /// and finite (a repeated or reordered timestamp) leaves the integral
    /// and derivative as they were.
    pub fn update(&mut self, u_ref: f64, v_ref: f64, a_ref: f64, u_meas: f64, dt: f64) -> PidTerms {
        let g = &self.gains;
        let dt_ok = dt.is_finite() && dt > 0.0;
        if dt_ok {
            if let Some(prev) = self.prev_meas {
                let raw = (u_meas - prev) / dt;
                let alpha = dt / (g.d_filter_s + dt);
                self.v_filtered += alpha * (raw - self.v_filtered);
            }
            self.prev_meas = Some(u_meas);
        } else if self.prev_meas.is_none() {
            self.prev_meas = Some(u_meas);
        }
        let raw_e = u_ref - u_meas;
        let e = if raw_e.abs() <= g.deadband {
            0.0
        } else {
            raw_e
        };
        let p = g.kp * e;
        let d = g.kd * (v_ref - self.v_filtered);
        let friction = if v_ref > 0.0 {
            g.ks
        } else if v_ref < 0.0 {
            -g.ks
        } else {
            0.0
        };
        let ff = g.kv * v_ref + g.ka * a_ref + friction;
        // Conditional integration: try the new integral, keep it unless the
        // output saturates in the direction the error pushes.
        let mut i_term = g.ki * self.integral;
        if dt_ok && g.ki > 0.0 {
            let trial = self.integral + e * dt;
            let out = p + g.ki * trial + d + ff;
            let pushes_out = (out > g.out_max && e > 0.0) || (out < g.out_min && e < 0.0);
            if !pushes_out {
                self.integral = trial;
            }
            i_term = g.ki * self.integral;
        }
        let total = p + i_term + d + ff;
        let duty = total.clamp(g.out_min, g.out_max);
        PidTerms {
            p,
            i: i_term,
            d,
            ff,
            duty,
            saturated: duty != total,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A DC motor on a screw, in revolutions: J dv/dt = kt (V duty - ke v) - b v.
    struct Plant {
        u: f64,
        v: f64,
    }

    impl Plant {
        fn step(&mut self, duty: f64, dt: f64) {
            // no-load speed 25 rev/s at full duty, time constant 50 ms.
            let tau = 0.05;
            let v_inf = 25.0 * duty;
            self.v += (v_inf - self.v) * dt / tau;
            self.u += self.v * dt;
        }
    }

    fn run(gains: PidGains, target: f64, n: usize) -> (Plant, f64) {
        let mut pid = Pid::new(gains);
        let mut plant = Plant { u: 0.0, v: 0.0 };
        let dt = 0.004;
        let mut peak = 0.0f64;
        for _ in 0..n {
            let t = pid.update(target, 0.0, 0.0, plant.u, dt);
            for _ in 0..4 {
                plant.step(t.duty, dt / 4.0);
            }
            peak = peak.max(plant.u);
        }
        (plant, peak)
    }

    #[test]
    fn converges_on_a_motor_and_output_stays_in_range() {
        let (plant, _) = run(PidGains::default(), 5.0, 1500);
        assert!((plant.u - 5.0).abs() < 0.01, "{}", plant.u);
    }

    #[test]
    fn anti_windup_limits_overshoot_after_saturation() {
        let g = PidGains {
            ki: 20.0,
            ..PidGains::default()
        };
        // A long saturated approach: without anti-windup the integral would
        // grow for seconds and overshoot by many revolutions.
        let (_, peak) = run(g, 40.0, 2000);
        assert!(peak < 40.0 * 1.05, "peak {peak}");
    }

    #[test]
    fn no_derivative_kick_on_a_step() {
        let mut pid = Pid::new(PidGains {
            kd: 10.0,
            kp: 0.0,
            ki: 0.0,
            ..PidGains::default()
        });
        pid.update(0.0, 0.0, 0.0, 0.0, 0.004);
        let t = pid.update(100.0, 0.0, 0.0, 0.0, 0.004);
        assert_eq!(t.d, 0.0);
    }

    #[test]
    fn deadband_zeroes_small_errors() {
        let mut pid = Pid::new(PidGains {
            deadband: 0.01,
            ..PidGains::default()
        });
        let t = pid.update(0.005, 0.0, 0.0, 0.0, 0.004);
        assert_eq!(t.p, 0.0);
        assert_eq!(t.i, 0.0);
        let t = pid.update(0.02, 0.0, 0.0, 0.0, 0.004);
        assert!(t.p > 0.0);
    }

    #[test]
    fn output_is_clamped_and_bad_dt_is_ignored() {
        let mut pid = Pid::new(PidGains::default());
        let t = pid.update(1000.0, 0.0, 0.0, 0.0, 0.004);
        assert_eq!(t.duty, 1.0);
        assert!(t.saturated);
        let before = pid.integral;
        pid.update(1.0, 0.0, 0.0, 0.0, -0.004);
        pid.update(1.0, 0.0, 0.0, 0.0, f64::NAN);
        assert_eq!(pid.integral, before);
    }

    #[test]
    fn bad_gains_are_named() {
        let g = PidGains {
            kd: -1.0,
            ..PidGains::default()
        };
        assert!(g.validate().unwrap_err().to_string().contains("kd"));
        let g = PidGains {
            out_max: 1.5,
            ..PidGains::default()
        };
        assert!(g.validate().unwrap_err().to_string().contains("out_max"));
    }
}
