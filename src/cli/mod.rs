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

/// Why a list of numbers did not parse (see [`numbers`]).
#[derive(Debug, PartialEq)]
pub enum NumbersError {
    /// Not the expected count of parts.
    Count,
    /// The part at this index (0-based), as given, is not a finite number.
    NotANumber(usize, String),
}

/// `text` split at `sep` (parts trimmed) into exactly `N` finite numbers.
/// The flags that take such lists (`--pose`, `--start`, `--white-balance`,
/// the kinematics' points) word their own errors from the reason.
pub fn numbers<const N: usize>(text: &str, sep: char) -> Result<[f64; N], NumbersError> {
    let parts: Vec<&str> = text.split(sep).map(str::trim).collect();
    if parts.len() != N {
        return Err(NumbersError::Count);
    }
    let mut out = [0.0; N];
    for (i, (o, p)) in out.iter_mut().zip(&parts).enumerate() {
        *o = p
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| NumbersError::NotANumber(i, (*p).to_string()))?;
    }
    Ok(out)
}

/// The process exit code for an error: 2 when any cause is bad input.
pub fn exit_code_for(err: &anyhow::Error) -> u8 {
    if err.chain().any(|e| e.is::<InputError>()) {
        2
    } else {
        1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_exactly_n_finite_parts() {
        assert_eq!(numbers::<3>(" 1, 2.5 ,-3", ','), Ok([1.0, 2.5, -3.0]));
        assert_eq!(numbers::<3>("1:2:3", ':'), Ok([1.0, 2.0, 3.0]));
        assert_eq!(numbers::<3>("1,2", ','), Err(NumbersError::Count));
        assert_eq!(numbers::<2>("1,2,3", ','), Err(NumbersError::Count));
        assert_eq!(
            numbers::<3>("1,x,3", ','),
            Err(NumbersError::NotANumber(1, "x".into()))
        );
        assert_eq!(
            numbers::<3>("1,2,inf", ','),
            Err(NumbersError::NotANumber(2, "inf".into()))
        );
    }
}
