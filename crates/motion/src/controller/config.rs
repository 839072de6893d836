//! The controller's configuration: the `[control]` table of a TOML file,
//! every field with a default tuned on the simulated cell.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::pid::PidGains;
use crate::trajectory::{CartesianLimits, MotionLimits};

/// Following-error rule (as LinuxCNC): the limit on axis i is
/// `max(floor_rev, per_speed_s * |v_cmd_i|)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FollowingErrorConfig {
    /// Limit at rest and at low speed (rev of the screw).
    pub floor_rev: f64,
    /// Growth with commanded speed (s): the limit at speed v is this times v.
    pub per_speed_s: f64,
}

impl Default for FollowingErrorConfig {
    /// 0.5 rev (2 mm of stroke) at rest, 0.15 s of travel at speed
    /// (0.75 rev at the default 5 rev/s).
    fn default() -> Self {
        Self {
            floor_rev: 0.5,
            per_speed_s: 0.15,
        }
    }
}

/// Homing of joint 1 (incremental encoder) against its home switch.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HomingConfig {
    /// Speed while seeking the switch, towards u_min (rev/s).
    pub seek_rev_s: f64,
    /// Speed while leaving the switch to latch its edge (rev/s).
    pub latch_rev_s: f64,
    /// Acceleration of the homing jog (rev/s^2).
    pub accel_rev_s2: f64,
    /// Give up after this long (s).
    pub timeout_s: f64,
}

impl Default for HomingConfig {
    /// Seek at 3 rev/s, latch at 0.25 rev/s, 20 rev/s^2, 60 s.
    fn default() -> Self {
        Self {
            seek_rev_s: 3.0,
            latch_rev_s: 0.25,
            accel_rev_s2: 20.0,
            timeout_s: 60.0,
        }
    }
}

/// Everything the controller needs to know, besides the robot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ControlConfig {
    /// Control rate (Hz), also the link's cycle rate.
    pub rate_hz: u16,
    /// PID gains of u1, u2, u3.
    pub pid: [PidGains; 3],
    /// Trajectory limits per axis (rev/s, rev/s^2, rev/s^3).
    pub limits: MotionLimits,
    /// Limits of straight Cartesian lines (mm/s, mm/s^2, mm/s^3).
    pub cartesian: CartesianLimits,
    /// Following-error fault rule.
    pub following_error: FollowingErrorConfig,
    /// Homing of joint 1.
    pub homing: HomingConfig,
    /// A move has arrived when every axis is within this of its target (rev).
    pub in_position_rev: f64,
    /// ... for this many consecutive cycles.
    pub in_position_cycles: u32,
    /// A move that has not arrived this long after its trajectory ended
    /// did not reach its target (s).
    pub settle_timeout_s: f64,
    /// Measured positions this far outside the command box fault (rev).
    pub soft_limit_margin_rev: f64,
    /// Cycles in a row without a valid status before the controller faults
    /// (the board's own watchdog stops the motors sooner).
    pub max_missed_status: u32,
    /// How long a tool may take to confirm a change (s).
    pub tool_confirm_timeout_s: f64,
    /// Real-time priority of the control thread (Linux SCHED_FIFO, 1..=99;
    /// 0 = an ordinary thread). Needs CAP_SYS_NICE; if refused, the loop
    /// runs as an ordinary thread and says so in the log.
    pub rt_priority: u8,
}

impl Default for ControlConfig {
    fn default() -> Self {
        // The same gains on the three screws (same motors); joint 3's tool
        // weight and joint 1's guide friction are left to the integral.
        let g = PidGains::default();
        Self {
            rate_hz: 250,
            pid: [g, g, g],
            limits: MotionLimits::default(),
            cartesian: CartesianLimits::default(),
            following_error: FollowingErrorConfig::default(),
            homing: HomingConfig::default(),
            in_position_rev: 0.05,
            in_position_cycles: 5,
            settle_timeout_s: 2.0,
            soft_limit_margin_rev: 0.4,
            max_missed_status: 25,
            tool_confirm_timeout_s: 0.5,
            rt_priority: 0,
        }
    }
}

/// Why a control configuration cannot be used; names the file and field.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read control file {path}: {source}")]
    Read {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// Not valid TOML, or an unknown or mistyped field (with line and column).
    #[error("control file {path}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// The parser's message.
        message: String,
    },
    /// A value out of range.
    #[error("control configuration {field}: {reason}")]
    Invalid {
        /// The field, e.g. `control.pid[1].kd`.
        field: String,
        /// What is wrong.
        reason: String,
    },
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ControlFile {
    #[serde(default)]
    control: ControlConfig,
}

impl ControlConfig {
    /// Read the `[control]` table of a TOML file (other tables are an
    /// error, so typos do not pass silently) and validate it.
    pub fn from_toml_file(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_toml_str(&text).map_err(|e| match e {
            ConfigError::Parse { message, .. } => ConfigError::Parse {
                path: path.display().to_string(),
                message,
            },
            other => other,
        })
    }

    /// Parse the `[control]` table from TOML text and validate it.
    pub fn from_toml_str(text: &str) -> Result<Self, ConfigError> {
        let f: ControlFile = toml::from_str(text).map_err(|e| ConfigError::Parse {
            path: "<text>".into(),
            message: e.to_string(),
        })?;
        f.control.validate()?;
        Ok(f.control)
    }

    /// The configuration as a TOML `[control]` table.
    pub fn to_toml_string(&self) -> String {
        #[derive(Serialize)]
        struct Out<'a> {
            control: &'a ControlConfig,
        }
        toml::to_string_pretty(&Out { control: self }).unwrap_or_default()
    }

    /// The control period (s).
    pub fn period_s(&self) -> f64 {
        1.0 / f64::from(self.rate_hz.max(1))
    }

    /// Check every value, naming the first bad one.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |field: String, reason: String| ConfigError::Invalid { field, reason };
        if !(10..=2000).contains(&self.rate_hz) {
            return Err(bad(
                "control.rate_hz".into(),
                format!("{} Hz is outside 10..=2000", self.rate_hz),
            ));
        }
        for (i, g) in self.pid.iter().enumerate() {
            g.validate()
                .map_err(|e| bad(format!("control.pid[{i}].{}", e.field), e.to_string()))?;
        }
        self.limits.validate().map_err(|e| {
            bad(
                "control.limits".into(),
                e.to_string().replace("limits[", "control.limits["),
            )
        })?;
        let c = &self.cartesian;
        for (f, v) in [
            ("control.cartesian.v_max", c.v_max),
            ("control.cartesian.a_max", c.a_max),
            ("control.cartesian.j_max", c.j_max),
            (
                "control.following_error.floor_rev",
                self.following_error.floor_rev,
            ),
            ("control.homing.seek_rev_s", self.homing.seek_rev_s),
            ("control.homing.latch_rev_s", self.homing.latch_rev_s),
            ("control.homing.accel_rev_s2", self.homing.accel_rev_s2),
            ("control.homing.timeout_s", self.homing.timeout_s),
            ("control.in_position_rev", self.in_position_rev),
            ("control.settle_timeout_s", self.settle_timeout_s),
            (
                "control.tool_confirm_timeout_s",
                self.tool_confirm_timeout_s,
            ),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(bad(f.into(), format!("{v} must be a finite number > 0")));
            }
        }
        for (f, v) in [
            (
                "control.following_error.per_speed_s",
                self.following_error.per_speed_s,
            ),
            ("control.soft_limit_margin_rev", self.soft_limit_margin_rev),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(bad(f.into(), format!("{v} must be a finite number >= 0")));
            }
        }
        if self.rt_priority > 99 {
            return Err(bad(
                "control.rt_priority".into(),
                format!("{} is outside 0..=99", self.rt_priority),
            ));
        }
        if self.in_position_cycles == 0 {
            return Err(bad(
                "control.in_position_cycles".into(),
                "must be at least 1".into(),
            ));
        }
        if self.max_missed_status == 0 {
            return Err(bad(
                "control.max_missed_status".into(),
                "must be at least 1".into(),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_round_trip_through_toml() {
        let c = ControlConfig::default();
        c.validate().unwrap();
        let back = ControlConfig::from_toml_str(&c.to_toml_string()).unwrap();
        assert_eq!(c, back);
    }

    #[test]
    fn partial_file_keeps_defaults_and_bad_field_is_named() {
        let c = ControlConfig::from_toml_str("[control]\nrate_hz = 500\n").unwrap();
        assert_eq!(c.rate_hz, 500);
        assert_eq!(c.pid, ControlConfig::default().pid);
        let err = ControlConfig::from_toml_str("[control]\nrate_hz = 5\n")
            .unwrap_err()
            .to_string();
        assert!(err.contains("control.rate_hz"), "{err}");
        let err = ControlConfig::from_toml_str("[control]\nrate_hx = 5\n")
            .unwrap_err()
            .to_string();
        assert!(err.contains("rate_hx"), "{err}");
        let text = ControlConfig::default()
            .to_toml_string()
            .replacen("kd = 0.", "kd = -0.", 1);
        let err = ControlConfig::from_toml_str(&text).unwrap_err().to_string();
        assert!(err.contains("kd"), "{err}");
    }
}
