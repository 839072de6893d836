//! Shared helpers of the `serra sim` end-to-end tests (not a test itself).
#![allow(dead_code)]

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};

/// A running `serra sim`, killed when dropped (also when a test fails).
pub struct Sim {
    child: Child,
    /// The address it listens on.
    pub addr: String,
}

impl Sim {
    /// Start `serra sim --listen 127.0.0.1:0 --truth TRUTH EXTRA...` and
    /// wait for its `listening on` line.
    pub fn start(truth: &Path, extra: &[&str]) -> Sim {
        let mut child = Command::new(env!("CARGO_BIN_EXE_serra"))
            .args(["sim", "--listen", "127.0.0.1:0", "--truth"])
            .arg(truth)
            .args(extra)
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("spawn serra sim");
        let stdout = child.stdout.take().expect("stdout");
        let mut line = String::new();
        BufReader::new(stdout)
            .read_line(&mut line)
            .expect("read the listening line");
        let addr = match line.trim().strip_prefix("listening on ") {
            Some(a) => a.to_string(),
            None => {
                let _ = child.kill();
                panic!("unexpected first line from serra sim: {line:?}");
            }
        };
        Sim { child, addr }
    }

    /// The link URI.
    pub fn uri(&self) -> String {
        format!("tcp://{}", self.addr)
    }
}

impl Drop for Sim {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
