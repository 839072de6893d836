//! Helpers shared by the end-to-end tests that run the `serra` binary (not
//! a test itself; each test binary uses what it needs).
#![allow(dead_code)]

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Output, Stdio};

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
            .stderr(Stdio::null())
            .spawn()
            .expect("spawn serra sim");
        let stdout = child.stdout.take().expect("stdout");
        let mut line = String::new();
        let read = BufReader::new(stdout).read_line(&mut line);
        let addr = match (read, line.trim().strip_prefix("listening on ")) {
            (Ok(_), Some(a)) => a.to_string(),
            _ => {
                let _ = child.kill();
                let _ = child.wait();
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

/// Run `serra ARGS...` and collect its output.
pub fn serra(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_serra"))
        .args(args)
        .output()
        .expect("run serra")
}

/// Run `serra ARGS...`, which must succeed (panics with its stderr if not).
pub fn serra_ok(args: &[&str]) -> Output {
    let out = serra(args);
    assert!(
        out.status.success(),
        "serra {}: {}\n{}",
        args.join(" "),
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// stdout as JSON (panics with both streams if it is not).
pub fn json(out: &Output) -> serde_json::Value {
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "stdout is not JSON ({e}):\n{}\nstderr:\n{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        )
    })
}
