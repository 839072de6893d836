//! Forward and inverse kinematics of the paper's chain, and its Jacobian.
//!
//! Forward (Eqs. 6-20, with the tool offset of Eq. 5 and the base offsets
//! y0, z0 of section 6):
//!
//! ```text
//! c = c0 + k1 u1        rho   = acos((e^2 + b^2 - c^2) / (2 e b)) - beta0     d1 = 2 r sin(rho)
//! f = f0 + k2 u2        phi   = acos((g^2 + h^2 - f^2) / (2 g h))
//!                       delta = phi + lambda + gamma                         theta2 = delta - pi/2
//! d3 = k3 u3
//! x = -z3 - d3
//! y = -x3 sin(theta2) + (y3 + a2) cos(theta2) + y0
//! z =  x3 cos(theta2) + (y3 + a2) sin(theta2) + d1 + z0
//! ```
//!
//! Inverse, derived here (the printed Eqs. 21, 24 and 26 are wrong: Eq. 26
//! drops the cosine and the 1/k1 in u1 and has the sign of u3 reversed, and
//! Eq. 24's `delta = asin(y/a2)` is the wrong branch, since the linkage
//! keeps delta in about [132, 232] deg where asin would fold it into
//! [-90, 90]). Write `A = a2 + y3`, `R = hypot(x3, A)`, `psi = atan2(x3, A)`;
//! then `y - y0 = R cos(theta2 + psi)` and `z - z0 - d1 = R sin(theta2 + psi)`:
//!
//! ```text
//! d3     = -x - z3
//! theta2 = +-acos((y - y0) / R) - psi     (the branch inside the joint-2 range)
//! d1     = z - z0 - R sin(theta2 + psi)
//! rho    = asin(d1 / (2 r))               (the pantograph keeps |rho| < 90 deg)
//! c      = sqrt(e^2 + b^2 - 2 e b cos(beta0 + rho))      u1 = (c - c0) / k1
//! phi    = theta2 + pi/2 - lambda - gamma                 (must lie in [0, pi])
//! f      = sqrt(g^2 + h^2 - 2 g h cos(phi))               u2 = (f - f0) / k2
//!                                                          u3 = d3 / k3
//! ```
//!
//! Each step inverts one step of the forward chain on the branch the
//! linkage uses (acos on [0, pi] for beta and phi, asin on (-90, 90) deg for
//! rho), so FK(IK(p)) = p wherever IK succeeds, and IK(FK(u)) = u over the
//! whole box; the property tests check both.

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::robot::{RobotModel, ToolOffset};

/// Commands (u1, u2, u3): screw revolutions of the three actuators.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Commands(pub [f64; 3]);

/// Actuator lengths: c and f of the two linear actuators (mm), and d3 (mm).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Actuators {
    /// Actuator-1 length (mm), Eq. (12).
    pub c: f64,
    /// Actuator-2 length (mm), Eq. (18).
    pub f: f64,
    /// Joint-3 stroke (mm), Eq. (20).
    pub d3: f64,
}

/// Joint values: d1 (mm), theta2 (rad), d3 (mm).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Joints {
    /// Equivalent longitudinal displacement of joint 1 (mm), Eq. (9).
    pub d1: f64,
    /// Rotation of joint 2 (rad), Eq. (13).
    pub theta2: f64,
    /// Vertical stroke of joint 3 (mm), Eq. (20).
    pub d3: f64,
}

/// A point in the base frame (mm): x up, y along the belt, z across it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Position {
    /// Vertical, up (mm).
    pub x: f64,
    /// Along the belt (mm).
    pub y: f64,
    /// Across the belt (mm).
    pub z: f64,
}

impl Position {
    /// A position from its coordinates.
    pub fn new(x: f64, y: f64, z: f64) -> Self {
        Self { x, y, z }
    }

    /// As a nalgebra vector (x, y, z).
    pub fn to_vector(self) -> Vector3<f64> {
        Vector3::new(self.x, self.y, self.z)
    }

    /// From a nalgebra vector (x, y, z).
    pub fn from_vector(v: Vector3<f64>) -> Self {
        Self::new(v.x, v.y, v.z)
    }

    /// Euclidean distance (mm).
    pub fn distance(&self, other: &Position) -> f64 {
        (self.to_vector() - other.to_vector()).norm()
    }

    /// Whether all three coordinates are finite.
    pub fn is_finite(&self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.z.is_finite()
    }
}

/// The whole forward chain for one set of commands.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Commands (revolutions).
    pub commands: Commands,
    /// Actuator lengths (mm).
    pub actuators: Actuators,
    /// Joint values.
    pub joints: Joints,
    /// Tool-centre point in the base frame (mm).
    pub position: Position,
}

/// The JSON shape of a pose in the CLI contracts: mm and degrees.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PoseReport {
    /// [u1, u2, u3] (revolutions).
    pub commands: [f64; 3],
    /// c, f, d3 (mm).
    pub actuators: Actuators,
    /// d1, theta2_deg, d3.
    pub joints: JointsReport,
    /// x, y, z (mm).
    pub position: Position,
}

/// Joint values with theta2 in degrees, for reports.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct JointsReport {
    /// d1 (mm).
    pub d1: f64,
    /// theta2 (deg).
    pub theta2_deg: f64,
    /// d3 (mm).
    pub d3: f64,
}

impl Pose {
    /// The pose in the CLI's JSON shape (degrees for theta2).
    pub fn report(&self) -> PoseReport {
        PoseReport {
            commands: self.commands.0,
            actuators: self.actuators,
            joints: JointsReport {
                d1: self.joints.d1,
                theta2_deg: self.joints.theta2.to_degrees(),
                d3: self.joints.d3,
            },
            position: self.position,
        }
    }
}

/// Why a pose cannot be computed or reached. Each variant names the limit.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum KinematicsError {
    /// A command is outside the box Omega.
    #[error("u{joint} = {value:.6} is outside the command box [{min}, {max}] ({meaning})")]
    OutOfBox {
        /// Joint number, 1-based.
        joint: usize,
        /// The command.
        value: f64,
        /// Lower bound.
        min: f64,
        /// Upper bound.
        max: f64,
        /// What the bound limits, in words.
        meaning: &'static str,
    },
    /// A linkage cannot close for this actuator length or angle.
    #[error("{0}")]
    Linkage(String),
    /// The point is geometrically out of reach of a link.
    #[error("{0}")]
    OutOfReach(String),
    /// An input was NaN or infinite.
    #[error("{0} is not a finite number")]
    NotFinite(&'static str),
}

const BOX_TOL: f64 = 1e-9;

fn box_meaning(joint: usize, above: bool) -> &'static str {
    match (joint, above) {
        (1, false) => "d1 below its stroke: z too small for this y",
        (1, true) => "d1 beyond its stroke: z too large for this y",
        (2, false) => "theta2 below its swing",
        (2, true) => "theta2 beyond its swing",
        (3, false) => "d3 above the top of the tool axis: x too high",
        _ => "d3 beyond the bottom of the tool axis: x too low",
    }
}

impl RobotModel {
    /// Check commands against the box, naming the first violated bound.
    pub fn check_box(&self, u: [f64; 3]) -> Result<(), KinematicsError> {
        for i in 0..3 {
            if !u[i].is_finite() {
                return Err(KinematicsError::NotFinite(["u1", "u2", "u3"][i]));
            }
            if u[i] < self.u_min[i] - BOX_TOL || u[i] > self.u_max[i] + BOX_TOL {
                return Err(KinematicsError::OutOfBox {
                    joint: i + 1,
                    value: u[i],
                    min: self.u_min[i],
                    max: self.u_max[i],
                    meaning: box_meaning(i + 1, u[i] > self.u_max[i]),
                });
            }
        }
        Ok(())
    }

    /// Commands to actuator lengths (Eqs. 12, 18, 20). No box check.
    pub fn actuators(&self, u: [f64; 3]) -> Actuators {
        Actuators {
            c: self.c0 + self.k1 * u[0],
            f: self.f0 + self.k2 * u[1],
            d3: self.k3 * u[2],
        }
    }

    /// Actuator lengths to commands.
    pub fn commands_from_actuators(&self, a: &Actuators) -> [f64; 3] {
        [
            (a.c - self.c0) / self.k1,
            (a.f - self.f0) / self.k2,
            a.d3 / self.k3,
        ]
    }

    /// Actuator lengths to joint values (Eqs. 8-10, 13-16). Fails when a
    /// linkage cannot close (Eqs. 11, 17).
    pub fn joints_from_actuators(&self, a: &Actuators) -> Result<Joints, KinematicsError> {
        if !a.c.is_finite() || !a.f.is_finite() || !a.d3.is_finite() {
            return Err(KinematicsError::NotFinite("actuator length"));
        }
        let cos_beta = (self.e * self.e + self.b * self.b - a.c * a.c) / (2.0 * self.e * self.b);
        if !(-1.0..=1.0).contains(&cos_beta) {
            return Err(KinematicsError::Linkage(format!(
                "joint-1 linkage cannot close with c = {:.3} mm (Eq. 11 needs |e-b| <= c <= e+b)",
                a.c
            )));
        }
        let rho = cos_beta.acos() - self.beta0();
        let cos_phi = (self.g * self.g + self.h * self.h - a.f * a.f) / (2.0 * self.g * self.h);
        if !(-1.0..=1.0).contains(&cos_phi) {
            return Err(KinematicsError::Linkage(format!(
                "joint-2 linkage cannot close with f = {:.3} mm (Eq. 17 needs |g-h| <= f <= g+h)",
                a.f
            )));
        }
        let phi = cos_phi.acos();
        let delta = phi + self.lambda() + self.gamma();
        Ok(Joints {
            d1: 2.0 * self.r * rho.sin(),
            theta2: delta - std::f64::consts::FRAC_PI_2,
            d3: a.d3,
        })
    }

    /// Joint values to actuator lengths, on the linkages' branches.
    pub fn actuators_from_joints(&self, j: &Joints) -> Result<Actuators, KinematicsError> {
        let s = j.d1 / (2.0 * self.r);
        if !(-1.0..=1.0).contains(&s) {
            return Err(KinematicsError::OutOfReach(format!(
                "d1 = {:.3} mm exceeds the pantograph's 2r = {:.3} mm",
                j.d1,
                2.0 * self.r
            )));
        }
        let rho = s.asin();
        let beta = self.beta0() + rho;
        if !(0.0..=std::f64::consts::PI).contains(&beta) {
            return Err(KinematicsError::Linkage(format!(
                "joint-1 angle beta = {:.3} deg outside [0, 180] deg",
                beta.to_degrees()
            )));
        }
        let c = (self.e * self.e + self.b * self.b - 2.0 * self.e * self.b * beta.cos()).sqrt();
        let phi = j.theta2 + std::f64::consts::FRAC_PI_2 - self.lambda() - self.gamma();
        if !(0.0..=std::f64::consts::PI).contains(&phi) {
            return Err(KinematicsError::Linkage(format!(
                "joint-2 angle phi = {:.3} deg outside [0, 180] deg",
                phi.to_degrees()
            )));
        }
        let f = (self.g * self.g + self.h * self.h - 2.0 * self.g * self.h * phi.cos()).sqrt();
        Ok(Actuators { c, f, d3: j.d3 })
    }

    /// Joint values to the tool-centre point in the base frame (Eq. 5 plus
    /// the base offsets).
    pub fn position(&self, j: &Joints, tool: &ToolOffset) -> Position {
        let (s, c) = j.theta2.sin_cos();
        let a = self.a2 + tool.y3;
        Position {
            x: -tool.z3 - j.d3,
            y: -tool.x3 * s + a * c + self.y0,
            z: tool.x3 * c + a * s + j.d1 + self.z0,
        }
    }

    /// The forward chain without the box check (the linkages must close).
    pub fn fk_unchecked(&self, u: [f64; 3], tool: &ToolOffset) -> Result<Pose, KinematicsError> {
        for (i, v) in u.iter().enumerate() {
            if !v.is_finite() {
                return Err(KinematicsError::NotFinite(["u1", "u2", "u3"][i]));
            }
        }
        let actuators = self.actuators(u);
        let joints = self.joints_from_actuators(&actuators)?;
        Ok(Pose {
            commands: Commands(u),
            actuators,
            joints,
            position: self.position(&joints, tool),
        })
    }

    /// Forward kinematics: commands inside the box to the full pose.
    pub fn fk(&self, u: [f64; 3], tool: &ToolOffset) -> Result<Pose, KinematicsError> {
        self.check_box(u)?;
        self.fk_unchecked(u, tool)
    }

    /// Forward kinematics from actuator lengths (checked against the box).
    pub fn fk_actuators(&self, a: &Actuators, tool: &ToolOffset) -> Result<Pose, KinematicsError> {
        self.fk(self.commands_from_actuators(a), tool)
    }

    /// The joint-2 swing [theta2 at u_min[1], theta2 at u_max[1]] (rad);
    /// theta2 grows with f on the linkage's branch.
    pub fn theta2_range(&self) -> Result<(f64, f64), KinematicsError> {
        let lo =
            self.joints_from_actuators(&self.actuators([self.u_min[0], self.u_min[1], 0.0]))?;
        let hi =
            self.joints_from_actuators(&self.actuators([self.u_min[0], self.u_max[1], 0.0]))?;
        Ok((lo.theta2, hi.theta2))
    }

    /// Tool-centre point to joint values, on the branch inside the joint-2
    /// swing (no box check).
    pub fn joints_from_position(
        &self,
        p: &Position,
        tool: &ToolOffset,
    ) -> Result<Joints, KinematicsError> {
        if !p.is_finite() {
            return Err(KinematicsError::NotFinite("position"));
        }
        let a = self.a2 + tool.y3;
        let radius = tool.x3.hypot(a);
        let psi = tool.x3.atan2(a);
        let yr = p.y - self.y0;
        let cos_arg = yr / radius;
        if !(-1.0..=1.0).contains(&cos_arg) {
            return Err(KinematicsError::OutOfReach(format!(
                "y = {:.3} mm is beyond link 2's reach of {:.3} mm from the base (y0 = {:.3})",
                p.y, radius, self.y0
            )));
        }
        let ang = cos_arg.acos();
        let (lo, hi) = self.theta2_range()?;
        let mid = 0.5 * (lo + hi);
        // Two branches: theta2 + psi = +-acos(...) (mod 2 pi). Take the one
        // inside the swing, else the nearer to it.
        let candidates = [ang - psi, -ang - psi];
        let mut best = candidates[0];
        let mut best_dist = f64::INFINITY;
        for cand in candidates {
            let wrapped = wrap_near(cand, mid);
            let dist = if wrapped < lo {
                lo - wrapped
            } else if wrapped > hi {
                wrapped - hi
            } else {
                0.0
            };
            if dist < best_dist {
                best_dist = dist;
                best = wrapped;
            }
        }
        let theta2 = best;
        let d1 = p.z - self.z0 - radius * (theta2 + psi).sin();
        Ok(Joints {
            d1,
            theta2,
            d3: -p.x - tool.z3,
        })
    }

    /// Inverse kinematics: a tool-centre point to the full pose, or the
    /// limit that stops it.
    pub fn ik(&self, p: &Position, tool: &ToolOffset) -> Result<Pose, KinematicsError> {
        let joints = self.joints_from_position(p, tool)?;
        let actuators = self.actuators_from_joints(&joints)?;
        let mut u = self.commands_from_actuators(&actuators);
        self.check_box(u)?;
        for (i, ui) in u.iter_mut().enumerate() {
            *ui = ui.clamp(self.u_min[i], self.u_max[i]);
        }
        Ok(Pose {
            commands: Commands(u),
            actuators,
            joints,
            position: *p,
        })
    }

    /// The Jacobian d(x, y, z)/d(u1, u2, u3) at commands u (analytic).
    pub fn jacobian(
        &self,
        u: [f64; 3],
        tool: &ToolOffset,
    ) -> Result<Matrix3<f64>, KinematicsError> {
        let a = self.actuators(u);
        let j = self.joints_from_actuators(&a)?;
        let beta = j.d1 / (2.0 * self.r);
        let rho = beta.asin();
        let beta = rho + self.beta0();
        let sin_beta = beta.sin();
        let phi = j.theta2 + std::f64::consts::FRAC_PI_2 - self.lambda() - self.gamma();
        let sin_phi = phi.sin();
        if sin_beta.abs() < 1e-12 || sin_phi.abs() < 1e-12 {
            return Err(KinematicsError::Linkage(
                "a linkage is at a dead point: the Jacobian is singular".into(),
            ));
        }
        let drho_du1 = self.k1 * a.c / (self.e * self.b * sin_beta);
        let dd1_du1 = 2.0 * self.r * rho.cos() * drho_du1;
        let dth_du2 = self.k2 * a.f / (self.g * self.h * sin_phi);
        let (s, c) = j.theta2.sin_cos();
        let arm = self.a2 + tool.y3;
        let dy_dth = -tool.x3 * c - arm * s;
        let dz_dth = -tool.x3 * s + arm * c;
        Ok(Matrix3::new(
            0.0,
            0.0,
            -self.k3,
            0.0,
            dy_dth * dth_du2,
            0.0,
            dd1_du1,
            dz_dth * dth_du2,
            0.0,
        ))
    }

    /// The frame of joint 3 (Eq. 4) in the base frame, with the base
    /// offsets: its z axis points down the tool axis, x3 and y3 turn with
    /// theta2. With `d3 = 0` it is a frame fixed to link 2, where the camera
    /// and laser pointer are mounted.
    pub fn frame3(&self, j: &Joints) -> Isometry3<f64> {
        let (s, c) = j.theta2.sin_cos();
        // Columns: x3, y3, z3 axes in the base frame (Eq. 4).
        let m = Matrix3::new(0.0, 0.0, -1.0, -s, c, 0.0, c, s, 0.0);
        let rot = Rotation3::from_matrix_unchecked(m);
        let t = Translation3::new(-j.d3, self.a2 * c + self.y0, self.a2 * s + j.d1 + self.z0);
        Isometry3::from_parts(t, UnitQuaternion::from_rotation_matrix(&rot))
    }

    /// The frame fixed to link 2 (frame 3 at d3 = 0): where the camera rides.
    pub fn link2_frame(&self, j: &Joints) -> Isometry3<f64> {
        self.frame3(&Joints { d3: 0.0, ..*j })
    }
}

/// `a` shifted by whole turns to lie within pi of `centre`.
fn wrap_near(a: f64, centre: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    a - ((a - centre) / two_pi).round() * two_pi
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn model() -> RobotModel {
        RobotModel::nominal()
    }

    fn tools() -> Vec<ToolOffset> {
        let m = model();
        let mut v = vec![ToolOffset::default()];
        v.extend(m.tools.values().copied());
        v.push(ToolOffset {
            x3: 35.0,
            y3: -20.0,
            z3: 90.0,
        });
        v
    }

    #[test]
    fn nominal_ranges_match_the_paper() {
        let m = model();
        let lo = m.fk(m.u_min, &ToolOffset::default()).unwrap();
        let hi = m.fk(m.u_max, &ToolOffset::default()).unwrap();
        let stroke = hi.joints.d1 - lo.joints.d1;
        assert!((stroke - 1680.0).abs() < 1.0, "d1 stroke {stroke}");
        let swing = (hi.joints.theta2 - lo.joints.theta2).to_degrees();
        assert!((swing - 100.0).abs() < 0.1, "theta2 swing {swing}");
        assert!((hi.joints.d3 - 400.0).abs() < 1e-9);
        // theta2 starts near 42.3 deg as the notes predict.
        assert!((lo.joints.theta2.to_degrees() - 42.28).abs() < 0.05);
    }

    #[test]
    fn printed_eq_19_matches_eq_6() {
        // y = a2 sin(delta) and z = d1 - a2 cos(delta), the paper's Eq. 19.
        let m = model();
        let p = m.fk([30.0, 40.0, 10.0], &ToolOffset::default()).unwrap();
        let delta = p.joints.theta2 + std::f64::consts::FRAC_PI_2;
        assert!((p.position.y - m.a2 * delta.sin()).abs() < 1e-9);
        assert!((p.position.z - (p.joints.d1 - m.a2 * delta.cos())).abs() < 1e-9);
        assert!((p.position.x + p.joints.d3).abs() < 1e-12);
    }

    #[test]
    fn out_of_box_names_the_joint() {
        let m = model();
        let err = m.fk([0.0, 80.0, 0.0], &ToolOffset::default()).unwrap_err();
        assert!(
            matches!(err, KinematicsError::OutOfBox { joint: 2, .. }),
            "{err}"
        );
        let err = m
            .ik(&Position::new(-100.0, 0.0, 2150.0), &ToolOffset::default())
            .unwrap_err();
        assert!(err.to_string().contains("u1"), "{err}");
        let err = m
            .ik(&Position::new(-100.0, 800.0, 500.0), &ToolOffset::default())
            .unwrap_err();
        assert!(err.to_string().contains("reach"), "{err}");
    }

    #[test]
    fn frame3_agrees_with_position() {
        let m = model();
        for tool in tools() {
            let p = m.fk([20.0, 50.0, 33.0], &tool).unwrap();
            let f = m.frame3(&p.joints);
            let q = f * nalgebra::Point3::new(tool.x3, tool.y3, tool.z3);
            assert!((q.coords - p.position.to_vector()).norm() < 1e-9);
        }
    }

    fn u_strategy() -> impl Strategy<Value = [f64; 3]> {
        let m = model();
        (
            m.u_min[0]..=m.u_max[0],
            m.u_min[1]..=m.u_max[1],
            m.u_min[2]..=m.u_max[2],
        )
            .prop_map(|(a, b, c)| [a, b, c])
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]

        #[test]
        fn fk_then_ik_returns_the_commands(u in u_strategy(), t in 0usize..4) {
            let m = model();
            let tool = tools()[t];
            let p = m.fk(u, &tool).unwrap();
            let back = m.ik(&p.position, &tool).unwrap();
            for (i, (got, want)) in back.commands.0.iter().zip(u.iter()).enumerate() {
                prop_assert!((got - want).abs() < 1e-6, "u{} {} -> {}", i + 1, want, got);
            }
        }

        #[test]
        fn ik_then_fk_returns_the_point(u in u_strategy(), t in 0usize..4) {
            // Points drawn from W itself (the image of the box), then IK, then FK.
            let m = model();
            let tool = tools()[t];
            let target = m.fk(u, &tool).unwrap().position;
            let pose = m.ik(&target, &tool).unwrap();
            let again = m.fk(pose.commands.0, &tool).unwrap().position;
            prop_assert!(again.distance(&target) < 1e-6);
        }

        #[test]
        fn jacobian_matches_finite_differences(u in u_strategy(), t in 0usize..4) {
            let m = model();
            let tool = tools()[t];
            let jac = m.jacobian(u, &tool).unwrap();
            let h = 1e-5;
            for k in 0..3 {
                let mut up = u; up[k] += h;
                let mut dn = u; dn[k] -= h;
                let pu = m.fk_unchecked(up, &tool).unwrap().position.to_vector();
                let pd = m.fk_unchecked(dn, &tool).unwrap().position.to_vector();
                let col = (pu - pd) / (2.0 * h);
                for r in 0..3 {
                    let scale = 1.0 + jac[(r, k)].abs();
                    prop_assert!((col[r] - jac[(r, k)]).abs() < 1e-5 * scale,
                        "J[{},{}] analytic {} numeric {}", r, k, jac[(r, k)], col[r]);
                }
            }
        }

        #[test]
        fn ik_never_panics_on_any_point(x in -2000.0f64..2000.0, y in -2000.0f64..2000.0, z in -3000.0f64..3000.0) {
            let m = model();
            if let Ok(pose) = m.ik(&Position::new(x, y, z), &ToolOffset::default()) {
                prop_assert!(m.in_box(pose.commands.0, 1e-9));
                let back = m.fk(pose.commands.0, &ToolOffset::default()).unwrap();
                prop_assert!(back.position.distance(&Position::new(x, y, z)) < 1e-6);
            }
        }
    }
}
