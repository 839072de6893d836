//! Kinematic calibration (the paper's section 6): identify the parameters
//! (a2, y0, z0, c0, k1, k2, f0), optionally backlash per actuator, from
//! measured end-effector positions or from the raw wire lengths of the
//! two-wire measuring system.

pub mod measurements;
pub mod model;
pub mod report;
pub mod simulate;
pub mod solver;
pub mod table;
pub mod two_wire;

pub use measurements::{Measurement, MeasurementSet};
pub use model::{CalibModel, Param};
pub use report::{calibrate, robot_for_approach, Approach, BacklashMode, CalibrateOptions, Report};
pub use solver::{CalibrationError, FitOptions, Loss};
