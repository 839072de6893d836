//! End-effectors: each tool is a tool-centre-point offset (x3, y3, z3) in
//! the frame of joint 3 (the paper's Eq. 5). Forward and inverse kinematics
//! work for the tool in use; the bare flange has all offsets zero.

use serde::{Deserialize, Serialize};

use crate::robot::ToolOffset;

/// A named tool and its tool-centre-point offset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Tool {
    /// The tool's name (`flange`, `sprayer`, `dispenser`, or from the robot file).
    pub name: String,
    /// The tool-centre point in the frame of joint 3 (mm).
    pub offset: ToolOffset,
}

impl Tool {
    /// The bare flange: the paper's end-effector at the origin of frame 3.
    pub fn flange() -> Self {
        Self {
            name: "flange".into(),
            offset: ToolOffset::default(),
        }
    }
}

impl Default for Tool {
    fn default() -> Self {
        Self::flange()
    }
}
