//! Subcommands of the `serra` binary: argument parsing and output only; the
//! work itself lives in the library crates.
//!
//! Exit codes: 0 success, 1 a failure of the system (a move that could not
//! be made, a link that died), 2 bad input (a file, flag or value that is
//! wrong; the message names it).

pub mod calibrate;
pub mod demo;
pub mod detect;
pub mod fixtures;
pub mod kinematics;
pub mod map;
pub mod motion;
pub mod plan;
pub mod robot;
pub mod sim;
pub mod vision;

use std::fmt;

/// Bad input from the user: a file, a flag, a value. Exit code 2.
#[derive(Debug)]
pub struct InputError(pub String);

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for InputError {}

/// Wrap a message as bad input (exit code 2).
pub fn input_error(msg: impl Into<String>) -> anyhow::Error {
    anyhow::Error::new(InputError(msg.into()))
}

/// The process exit code for an error: 2 when any cause is bad input.
pub fn exit_code_for(err: &anyhow::Error) -> u8 {
    if err.chain().any(|e| e.is::<InputError>()) {
        2
    } else {
        1
    }
}
