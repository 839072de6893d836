//! The robot model: the paper's parameters (Figs. 4 and 5, Eqs. 6-20), the
//! base offsets identified by the calibration, the command box Omega
//! (Eq. 23) and the tools the arm can carry.
//!
//! Units: lengths in mm, angles in degrees in the file (fields ending in
//! `_deg`), commands `u` in revolutions of the endless screw, mechanical
//! gains `k1`, `k2`, `k3` in mm of actuator stroke per revolution (the
//! screw lead after any gearing). A robot file is TOML with the same names
//! as `serra robot --json`.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::tool::Tool;

/// Why a robot model cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum RobotError {
    /// The robot file could not be read.
    #[error("cannot read robot file {path}: {source}")]
    Read {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The robot file is not valid TOML or misses a field.
    #[error("robot file {path}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// What the parser said, with line and column.
        message: String,
    },
    /// A parameter has an impossible value.
    #[error("robot parameter {field}: {reason}")]
    Invalid {
        /// The parameter's name as in the file.
        field: String,
        /// What is wrong with it.
        reason: String,
    },
}

/// A tool-centre-point offset (x3, y3, z3) in the frame of joint 3 (Eq. 5).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct ToolOffset {
    /// Offset along x3 (mm).
    pub x3: f64,
    /// Offset along y3 (mm).
    pub y3: f64,
    /// Offset along z3, which points down (mm): a tool hanging 150 mm
    /// below the flange has z3 = 150.
    pub z3: f64,
}

/// The paper's robot: every dimension of the joint-1 and joint-2 linkages,
/// link 2, the mechanical gains, the base offsets and the command box.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotModel {
    /// Link-2 length (mm), Fig. 5.
    pub a2: f64,
    /// Joint-1 linkage side (mm), Fig. 4.
    pub b: f64,
    /// Actuator-1 length fully contracted (mm), Eq. (7a).
    pub c0: f64,
    /// Joint-1 linkage side (mm), Fig. 4.
    pub e: f64,
    /// Pantograph arm (mm): d1 = 2 r sin(rho), Eq. (9).
    pub r: f64,
    /// Angle beta with actuator 1 fully contracted (deg), Eq. (10); kept as
    /// its own constant, not derived from c0 through Eq. (7a).
    pub beta0_deg: f64,
    /// Actuator-2 length fully contracted (mm), Eq. (18).
    pub f0: f64,
    /// Joint-2 linkage side (mm), Fig. 5.
    pub g: f64,
    /// Joint-2 linkage side (mm), Fig. 5.
    pub h: f64,
    /// Joint-2 linkage angle (deg), Eq. (14).
    pub lambda_deg: f64,
    /// Joint-2 linkage angle (deg), Eq. (14).
    pub gamma_deg: f64,
    /// Mechanical gain of actuator 1 (mm per screw revolution), Eq. (12).
    pub k1: f64,
    /// Mechanical gain of actuator 2 (mm per screw revolution), Eq. (18).
    pub k2: f64,
    /// Mechanical gain of joint 3 (mm per screw revolution), Eq. (20).
    pub k3: f64,
    /// Base offset along y (mm), added to the chain's y (section 6).
    pub y0: f64,
    /// Base offset along z (mm), added to the chain's z (section 6).
    pub z0: f64,
    /// Lower bounds of the command box Omega (revolutions), Eq. (23).
    pub u_min: [f64; 3],
    /// Upper bounds of the command box Omega (revolutions), Eq. (23).
    pub u_max: [f64; 3],
    /// Tools the arm can carry, by name; `flange` (all zero) always exists.
    #[serde(default = "default_tools")]
    pub tools: BTreeMap<String, ToolOffset>,
}

/// The built-in tools: the bare flange, the sprayer head (nozzle 180 mm
/// below the flange, camera side) and the fertiliser dispenser's spout.
pub fn default_tools() -> BTreeMap<String, ToolOffset> {
    let mut t = BTreeMap::new();
    t.insert(
        "sprayer".to_string(),
        ToolOffset {
            x3: 0.0,
            y3: 0.0,
            z3: 180.0,
        },
    );
    t.insert(
        "dispenser".to_string(),
        ToolOffset {
            x3: 0.0,
            y3: 40.0,
            z3: 160.0,
        },
    );
    t
}

impl Default for RobotModel {
    fn default() -> Self {
        Self::nominal()
    }
}

impl RobotModel {
    /// The paper's nominal robot (Figs. 4 and 5), with screw leads of 4 mm
    /// per revolution and strokes chosen for the stated ranges: u1 in
    /// [0, 74.14] gives d1 over 1680 mm (from -82.6 to 1597.4 mm); u2 in
    /// [0, 75.25] swings theta2 over 100 deg (42.3 to 142.3 deg, the
    /// "+-50 deg" about the middle position); u3 in [0, 100] gives d3 over
    /// 400 mm.
    pub fn nominal() -> Self {
        Self {
            a2: 390.0,
            b: 300.0,
            c0: 460.0,
            e: 740.0,
            r: 900.0,
            beta0_deg: 19.0,
            f0: 460.0,
            g: 600.0,
            h: 200.0,
            lambda_deg: 20.0,
            gamma_deg: 74.0,
            k1: 4.0,
            k2: 4.0,
            k3: 4.0,
            y0: 0.0,
            z0: 0.0,
            u_min: [0.0, 0.0, 0.0],
            u_max: [74.14, 75.25, 100.0],
            tools: default_tools(),
        }
    }

    /// beta0 in radians.
    pub fn beta0(&self) -> f64 {
        self.beta0_deg.to_radians()
    }

    /// lambda in radians.
    pub fn lambda(&self) -> f64 {
        self.lambda_deg.to_radians()
    }

    /// gamma in radians.
    pub fn gamma(&self) -> f64 {
        self.gamma_deg.to_radians()
    }

    /// Read and validate a TOML robot file. Fields absent from the file
    /// are an error (a robot file is complete), except `tools`.
    pub fn from_toml_file(path: &Path) -> Result<Self, RobotError> {
        let text = std::fs::read_to_string(path).map_err(|source| RobotError::Read {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_toml_str(&text).map_err(|e| match e {
            RobotError::Parse { message, .. } => RobotError::Parse {
                path: path.display().to_string(),
                message,
            },
            RobotError::Invalid { field, reason } => RobotError::Parse {
                path: path.display().to_string(),
                message: format!("field {field}: {reason}"),
            },
            other => other,
        })
    }

    /// Parse and validate a robot from TOML text.
    pub fn from_toml_str(text: &str) -> Result<Self, RobotError> {
        let model: RobotModel = toml::from_str(text).map_err(|e| RobotError::Parse {
            path: "<text>".to_string(),
            message: e.to_string(),
        })?;
        model.validate()?;
        Ok(model)
    }

    /// The model as TOML, a complete robot file.
    pub fn to_toml_string(&self) -> String {
        // Serialising plain numbers and maps cannot fail.
        toml::to_string_pretty(self).unwrap_or_default()
    }

    /// Look up a tool by name: `flange` (or an empty name) is the bare
    /// flange; others come from `tools`.
    pub fn tool(&self, name: &str) -> Result<Tool, RobotError> {
        if name.is_empty() || name == "flange" {
            return Ok(Tool::flange());
        }
        self.tools
            .get(name)
            .map(|o| Tool {
                name: name.to_string(),
                offset: *o,
            })
            .ok_or_else(|| RobotError::Invalid {
                field: "tool".into(),
                reason: format!(
                    "no tool named {name:?}; known: flange, {}",
                    self.tools.keys().cloned().collect::<Vec<_>>().join(", ")
                ),
            })
    }

    /// Check every parameter: finite, positive where a length, bounds in
    /// order, and both linkages able to close over the whole command box.
    pub fn validate(&self) -> Result<(), RobotError> {
        let named = [
            ("a2", self.a2),
            ("b", self.b),
            ("c0", self.c0),
            ("e", self.e),
            ("r", self.r),
            ("beta0_deg", self.beta0_deg),
            ("f0", self.f0),
            ("g", self.g),
            ("h", self.h),
            ("lambda_deg", self.lambda_deg),
            ("gamma_deg", self.gamma_deg),
            ("k1", self.k1),
            ("k2", self.k2),
            ("k3", self.k3),
            ("y0", self.y0),
            ("z0", self.z0),
        ];
        for (field, v) in named {
            if !v.is_finite() {
                return Err(invalid(field, format!("{v} is not a finite number")));
            }
        }
        for (field, v) in [
            ("a2", self.a2),
            ("b", self.b),
            ("c0", self.c0),
            ("e", self.e),
            ("r", self.r),
            ("f0", self.f0),
            ("g", self.g),
            ("h", self.h),
        ] {
            if v <= 0.0 {
                return Err(invalid(field, format!("a length must be > 0 mm, got {v}")));
            }
        }
        for (field, v) in [("k1", self.k1), ("k2", self.k2), ("k3", self.k3)] {
            if v <= 0.0 {
                return Err(invalid(
                    field,
                    format!("a mechanical gain must be > 0 mm/rev, got {v}"),
                ));
            }
        }
        if !(0.0..180.0).contains(&self.beta0_deg) {
            return Err(invalid(
                "beta0_deg",
                format!("must lie in [0, 180) deg, got {}", self.beta0_deg),
            ));
        }
        for i in 0..3 {
            let (lo, hi) = (self.u_min[i], self.u_max[i]);
            if !lo.is_finite() || !hi.is_finite() {
                return Err(invalid(
                    &format!("u_min[{i}]/u_max[{i}]"),
                    "bounds must be finite numbers".into(),
                ));
            }
            if lo >= hi {
                return Err(invalid(
                    &format!("u_min[{i}]"),
                    format!("lower bound {lo} is not below upper bound u_max[{i}] = {hi}"),
                ));
            }
        }
        // Joint-1 linkage: c over the box must satisfy Eq. (11), and beta
        // must stay on the side where rho + beta0 is a valid angle.
        for (which, u1) in [("u_min[0]", self.u_min[0]), ("u_max[0]", self.u_max[0])] {
            let c = self.c0 + self.k1 * u1;
            if c <= 0.0 {
                return Err(invalid(
                    which,
                    format!("actuator-1 length c = {c:.3} mm is not positive"),
                ));
            }
            let cos_beta = (self.e * self.e + self.b * self.b - c * c) / (2.0 * self.e * self.b);
            if !(-1.0..=1.0).contains(&cos_beta) {
                return Err(invalid(
                    which,
                    format!(
                        "joint-1 linkage cannot close: c = {c:.3} mm outside [|e-b|, e+b] = [{:.3}, {:.3}] (Eq. 11)",
                        (self.e - self.b).abs(),
                        self.e + self.b
                    ),
                ));
            }
            let rho = cos_beta.acos() - self.beta0();
            if rho.abs() >= std::f64::consts::FRAC_PI_2 {
                return Err(invalid(
                    which,
                    format!(
                        "pantograph angle rho = {:.3} deg leaves (-90, 90) deg",
                        rho.to_degrees()
                    ),
                ));
            }
        }
        for (which, u2) in [("u_min[1]", self.u_min[1]), ("u_max[1]", self.u_max[1])] {
            let f = self.f0 + self.k2 * u2;
            if f <= 0.0 {
                return Err(invalid(
                    which,
                    format!("actuator-2 length f = {f:.3} mm is not positive"),
                ));
            }
            let cos_phi = (self.g * self.g + self.h * self.h - f * f) / (2.0 * self.g * self.h);
            if !(-1.0..=1.0).contains(&cos_phi) {
                return Err(invalid(
                    which,
                    format!(
                        "joint-2 linkage cannot close: f = {f:.3} mm outside [|g-h|, g+h] = [{:.3}, {:.3}] (Eq. 17)",
                        (self.g - self.h).abs(),
                        self.g + self.h
                    ),
                ));
            }
        }
        for (name, o) in &self.tools {
            for (f, v) in [("x3", o.x3), ("y3", o.y3), ("z3", o.z3)] {
                if !v.is_finite() {
                    return Err(invalid(
                        &format!("tools.{name}.{f}"),
                        format!("{v} is not finite"),
                    ));
                }
            }
        }
        Ok(())
    }

    /// Whether commands lie inside the box Omega (with a tolerance, in
    /// revolutions, for round-off).
    pub fn in_box(&self, u: [f64; 3], tol: f64) -> bool {
        (0..3).all(|i| u[i] >= self.u_min[i] - tol && u[i] <= self.u_max[i] + tol)
    }
}

fn invalid(field: &str, reason: String) -> RobotError {
    RobotError::Invalid {
        field: field.to_string(),
        reason,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nominal_is_valid_and_round_trips_toml() {
        let m = RobotModel::nominal();
        m.validate().unwrap();
        let text = m.to_toml_string();
        let back = RobotModel::from_toml_str(&text).unwrap();
        assert_eq!(m, back);
    }

    #[test]
    fn missing_field_is_named() {
        let text = RobotModel::nominal()
            .to_toml_string()
            .replace("a2 = 390.0\n", "");
        let err = RobotModel::from_toml_str(&text).unwrap_err().to_string();
        assert!(err.contains("a2"), "{err}");
    }

    #[test]
    fn bounds_wrong_way_round_are_refused() {
        let mut m = RobotModel::nominal();
        m.u_min[1] = 80.0;
        let err = m.validate().unwrap_err().to_string();
        assert!(err.contains("u_min[1]"), "{err}");
    }

    #[test]
    fn nan_is_refused() {
        let mut m = RobotModel::nominal();
        m.k2 = f64::NAN;
        let err = m.validate().unwrap_err().to_string();
        assert!(err.contains("k2"), "{err}");
    }

    #[test]
    fn linkage_that_cannot_close_is_refused() {
        let mut m = RobotModel::nominal();
        m.u_max[1] = 200.0; // f = 1260 mm > g + h = 800 mm
        let err = m.validate().unwrap_err().to_string();
        assert!(err.contains("cannot close"), "{err}");
    }

    #[test]
    fn unknown_tool_names_the_known_ones() {
        let err = RobotModel::nominal()
            .tool("welder")
            .unwrap_err()
            .to_string();
        assert!(err.contains("sprayer"), "{err}");
    }
}
