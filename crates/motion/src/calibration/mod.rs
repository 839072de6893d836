//! Kinematic calibration (the paper's section 6): identify the parameters
//! (a2, y0, z0, c0, k1, k2, f0), optionally backlash per actuator, from
//! measured end-effector positions or from the raw wire lengths of the
//! two-wire measuring system.

pub mod table;
