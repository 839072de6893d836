//! # serra-motion
//!
//! The robot of Belforte et al. (2006) in software: its parameters
//! ([`robot`]), the forward and inverse kinematics of the paper's chain
//! ([`kinematics`]), the tools it carries ([`tool`]), its workspace
//! ([`workspace`]), the least-squares kinematic calibration
//! ([`calibration`]), jerk-limited trajectories ([`trajectory`]), the
//! per-joint PID ([`pid`]), the fixed-rate controller ([`controller`]), the
//! hardware link to the I/O board ([`link`]) and the simulated cell that
//! answers it ([`sim`], [`scenario`]).
//!
//! Units throughout: millimetres, radians inside the maths (degrees at the
//! edges where named `_deg`), seconds, and commands `u` in screw revolutions.

pub mod calibration;
pub mod controller;
pub mod kinematics;
pub mod link;
pub mod pid;
pub mod robot;
pub mod scenario;
pub mod sim;
pub mod tool;
pub mod trajectory;
pub mod workspace;

pub use kinematics::{Actuators, Commands, Joints, Pose};
pub use robot::{RobotError, RobotModel};
pub use tool::Tool;
