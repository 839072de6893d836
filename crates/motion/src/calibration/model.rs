//! The identified parameters and the measurement model with its analytic
//! Jacobian.
//!
//! The model of a measurement with commands u and approach directions
//! s = (s1, s2, s3) (each +1 when the actuator last moved to lengthen,
//! -1 to shorten, 0 unknown) is the paper's chain with a dead band
//! (backlash) beta_i per actuator: the nut lags behind the screw by half
//! the band, against the direction of motion,
//!
//! ```text
//! c  = c0 + k1 u1 - s1 beta1 / 2
//! f  = f0 + k2 u2 - s2 beta2 / 2
//! d3 = k3 u3 - s3 beta3 / 2
//! ```
//!
//! then Eqs. (8)-(20) and the base offsets y0, z0. The paper's calibration
//! identifies (a2, y0, z0, c0, k1, k2, f0); k3 joins when heights x are
//! measured, and beta_i when the approach directions are known.

use serde::{Deserialize, Serialize};

use crate::kinematics::KinematicsError;
use crate::robot::{RobotModel, ToolOffset};

/// A parameter the calibration can identify.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Param {
    /// Link-2 length (mm).
    A2,
    /// Base offset along y (mm).
    Y0,
    /// Base offset along z (mm).
    Z0,
    /// Actuator-1 length fully contracted (mm).
    C0,
    /// Actuator-1 gain (mm/rev).
    K1,
    /// Actuator-2 gain (mm/rev).
    K2,
    /// Actuator-2 length fully contracted (mm).
    F0,
    /// Joint-3 gain (mm/rev), identified only when heights x are measured.
    K3,
    /// Dead band of actuator 1 (mm of actuator length).
    Backlash1,
    /// Dead band of actuator 2 (mm of actuator length).
    Backlash2,
    /// Dead band of joint 3 (mm).
    Backlash3,
}

impl Param {
    /// The paper's seven: (a2, y0, z0, c0, k1, k2, f0).
    pub const PAPER: [Param; 7] = [
        Param::A2,
        Param::Y0,
        Param::Z0,
        Param::C0,
        Param::K1,
        Param::K2,
        Param::F0,
    ];

    /// The name used in files and reports.
    pub fn name(self) -> &'static str {
        match self {
            Param::A2 => "a2",
            Param::Y0 => "y0",
            Param::Z0 => "z0",
            Param::C0 => "c0",
            Param::K1 => "k1",
            Param::K2 => "k2",
            Param::F0 => "f0",
            Param::K3 => "k3",
            Param::Backlash1 => "backlash1",
            Param::Backlash2 => "backlash2",
            Param::Backlash3 => "backlash3",
        }
    }

    /// The unit, for reports.
    pub fn unit(self) -> &'static str {
        match self {
            Param::K1 | Param::K2 | Param::K3 => "mm/rev",
            _ => "mm",
        }
    }
}

/// A robot plus the backlash of each actuator: everything the measurement
/// model needs.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibModel {
    /// The robot's parameters.
    pub robot: RobotModel,
    /// Dead band per actuator (mm of actuator length).
    pub backlash: [f64; 3],
}

impl CalibModel {
    /// A robot without backlash.
    pub fn new(robot: RobotModel) -> Self {
        Self {
            robot,
            backlash: [0.0; 3],
        }
    }

    /// A parameter's value.
    pub fn get(&self, p: Param) -> f64 {
        let r = &self.robot;
        match p {
            Param::A2 => r.a2,
            Param::Y0 => r.y0,
            Param::Z0 => r.z0,
            Param::C0 => r.c0,
            Param::K1 => r.k1,
            Param::K2 => r.k2,
            Param::F0 => r.f0,
            Param::K3 => r.k3,
            Param::Backlash1 => self.backlash[0],
            Param::Backlash2 => self.backlash[1],
            Param::Backlash3 => self.backlash[2],
        }
    }

    /// Set a parameter.
    pub fn set(&mut self, p: Param, v: f64) {
        let r = &mut self.robot;
        match p {
            Param::A2 => r.a2 = v,
            Param::Y0 => r.y0 = v,
            Param::Z0 => r.z0 = v,
            Param::C0 => r.c0 = v,
            Param::K1 => r.k1 = v,
            Param::K2 => r.k2 = v,
            Param::F0 => r.f0 = v,
            Param::K3 => r.k3 = v,
            Param::Backlash1 => self.backlash[0] = v,
            Param::Backlash2 => self.backlash[1] = v,
            Param::Backlash3 => self.backlash[2] = v,
        }
    }

    /// The actuator lengths (c, f, d3) reached with commands u approached
    /// from directions s.
    pub fn actuator_lengths(&self, u: [f64; 3], s: [f64; 3]) -> [f64; 3] {
        let r = &self.robot;
        [
            r.c0 + r.k1 * u[0] - 0.5 * s[0] * self.backlash[0],
            r.f0 + r.k2 * u[1] - 0.5 * s[1] * self.backlash[1],
            r.k3 * u[2] - 0.5 * s[2] * self.backlash[2],
        ]
    }

    /// The predicted tool-centre point (x, y, z) and its derivatives with
    /// respect to `params` (rows x, y, z; one column per parameter).
    pub fn predict(
        &self,
        u: [f64; 3],
        s: [f64; 3],
        tool: &ToolOffset,
        params: &[Param],
    ) -> Result<([f64; 3], Vec<[f64; 3]>), KinematicsError> {
        let r = &self.robot;
        let [c, f, d3] = self.actuator_lengths(u, s);
        let joints = r.joints_from_actuators(&crate::kinematics::Actuators { c, f, d3 })?;
        let pos = r.position(&joints, tool);
        // d d1 / d c: d1 = 2 r sin(rho), rho = beta - beta0,
        // cos(beta) = (e^2 + b^2 - c^2) / (2 e b)  =>  d beta / d c = c / (e b sin beta).
        let rho = (joints.d1 / (2.0 * r.r)).clamp(-1.0, 1.0).asin();
        let beta = rho + r.beta0();
        let phi = joints.theta2 + std::f64::consts::FRAC_PI_2 - r.lambda() - r.gamma();
        let (sb, sp) = (beta.sin(), phi.sin());
        if sb.abs() < 1e-12 || sp.abs() < 1e-12 {
            return Err(KinematicsError::Linkage(
                "a linkage is at a dead point: the calibration Jacobian is singular".into(),
            ));
        }
        let dd1_dc = 2.0 * r.r * rho.cos() * c / (r.e * r.b * sb);
        let dth_df = f / (r.g * r.h * sp);
        let (sn, cs) = joints.theta2.sin_cos();
        let arm = r.a2 + tool.y3;
        let dy_dth = -tool.x3 * cs - arm * sn;
        let dz_dth = -tool.x3 * sn + arm * cs;
        let via_c = |k: f64| [0.0, 0.0, dd1_dc * k];
        let via_f = |k: f64| [0.0, dy_dth * dth_df * k, dz_dth * dth_df * k];
        let cols = params
            .iter()
            .map(|p| match p {
                Param::A2 => [0.0, cs, sn],
                Param::Y0 => [0.0, 1.0, 0.0],
                Param::Z0 => [0.0, 0.0, 1.0],
                Param::C0 => via_c(1.0),
                Param::K1 => via_c(u[0]),
                Param::Backlash1 => via_c(-0.5 * s[0]),
                Param::F0 => via_f(1.0),
                Param::K2 => via_f(u[1]),
                Param::Backlash2 => via_f(-0.5 * s[1]),
                Param::K3 => [-u[2], 0.0, 0.0],
                Param::Backlash3 => [0.5 * s[2], 0.0, 0.0],
            })
            .collect();
        Ok(([pos.x, pos.y, pos.z], cols))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const ALL: [Param; 11] = [
        Param::A2,
        Param::Y0,
        Param::Z0,
        Param::C0,
        Param::K1,
        Param::K2,
        Param::F0,
        Param::K3,
        Param::Backlash1,
        Param::Backlash2,
        Param::Backlash3,
    ];

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(500))]

        #[test]
        fn jacobian_matches_finite_differences(
            u1 in 1.0f64..73.0, u2 in 1.0f64..74.0, u3 in 0.0f64..100.0,
            s1 in -1i32..=1, s2 in -1i32..=1, s3 in -1i32..=1,
            bl in 0.0f64..1.0, tool_i in 0usize..3,
        ) {
            let mut m = CalibModel::new(RobotModel::nominal());
            m.backlash = [bl, 0.7 * bl, 0.3];
            m.robot.a2 = 393.0;
            m.robot.z0 = -5.0;
            let tool = [ToolOffset::default(), ToolOffset { x3: 30.0, y3: -15.0, z3: 120.0 },
                        ToolOffset { x3: 0.0, y3: 40.0, z3: 160.0 }][tool_i];
            let u = [u1, u2, u3];
            let s = [s1 as f64, s2 as f64, s3 as f64];
            let (_, cols) = m.predict(u, s, &tool, &ALL).unwrap();
            for (k, p) in ALL.iter().enumerate() {
                let h = 1e-5 * (1.0 + m.get(*p).abs());
                let mut up = m.clone();
                up.set(*p, m.get(*p) + h);
                let mut dn = m.clone();
                dn.set(*p, m.get(*p) - h);
                let (pu, _) = up.predict(u, s, &tool, &[]).unwrap();
                let (pd, _) = dn.predict(u, s, &tool, &[]).unwrap();
                for r in 0..3 {
                    let num = (pu[r] - pd[r]) / (2.0 * h);
                    let ana = cols[k][r];
                    prop_assert!((num - ana).abs() < 1e-5 * (1.0 + ana.abs()),
                        "d{}/d{}: analytic {} numeric {}", ["x", "y", "z"][r], p.name(), ana, num);
                }
            }
        }

        #[test]
        fn without_backlash_the_model_is_the_robots_fk(
            u1 in 0.0f64..74.0, u2 in 0.0f64..75.0, u3 in 0.0f64..100.0,
        ) {
            let m = CalibModel::new(RobotModel::nominal());
            let tool = ToolOffset { x3: 10.0, y3: 5.0, z3: 50.0 };
            let (p, _) = m.predict([u1, u2, u3], [1.0, -1.0, 1.0], &tool, &[]).unwrap();
            let q = m.robot.fk([u1, u2, u3], &tool).unwrap().position;
            prop_assert!((p[0] - q.x).abs() < 1e-9 && (p[1] - q.y).abs() < 1e-9 && (p[2] - q.z).abs() < 1e-9);
        }
    }
}
