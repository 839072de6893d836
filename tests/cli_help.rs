//! The foundation's promise: `serra --help`, `serra --version`, and `--help`
//! on every subcommand, all through the real binary.

use std::process::Command;

fn serra(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_serra"))
        .args(args)
        .output()
        .expect("the serra binary runs")
}

#[test]
fn version_prints_the_package_version() {
    let out = serra(&["--version"]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains(env!("CARGO_PKG_VERSION")), "{text}");
}

#[test]
fn help_lists_every_subcommand() {
    let out = serra(&["--help"]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    for sub in [
        "robot",
        "kinematics",
        "calibrate",
        "sim",
        "motion",
        "fixtures",
        "detect",
        "map",
        "vision",
        "plan",
    ] {
        assert!(text.contains(sub), "--help does not list {sub}:\n{text}");
    }
}

/// Every subcommand, and every sub-subcommand listed by its help, answers
/// `--help` with a usage text and exit code 0.
#[test]
fn every_subcommand_has_help() {
    let top = String::from_utf8_lossy(&serra(&["--help"]).stdout).to_string();
    let subs = commands_in(&top);
    assert!(subs.len() >= 10, "too few subcommands found in:\n{top}");
    for sub in &subs {
        let out = serra(&[sub, "--help"]);
        assert!(out.status.success(), "serra {sub} --help failed");
        let text = String::from_utf8_lossy(&out.stdout).to_string();
        assert!(text.contains("Usage:"), "serra {sub} --help:\n{text}");
        for inner in commands_in(&text) {
            let out = serra(&[sub, &inner, "--help"]);
            assert!(out.status.success(), "serra {sub} {inner} --help failed");
            assert!(String::from_utf8_lossy(&out.stdout).contains("Usage:"));
        }
    }
}

#[test]
fn unknown_subcommand_is_a_usage_error() {
    let out = serra(&["fly"]);
    assert_eq!(out.status.code(), Some(2));
}

/// The names in the "Commands:" section of a clap help text.
fn commands_in(help: &str) -> Vec<String> {
    let mut names = Vec::new();
    let mut inside = false;
    for line in help.lines() {
        if line.starts_with("Commands:") {
            inside = true;
            continue;
        }
        if inside {
            if !line.starts_with("  ") {
                break;
            }
            // A command starts two spaces in; wrapped help text further in.
            if line
                .as_bytes()
                .get(2)
                .is_some_and(|b| b.is_ascii_whitespace())
            {
                continue;
            }
            if let Some(name) = line.split_whitespace().next() {
                if name != "help" {
                    names.push(name.to_string());
                }
            }
        }
    }
    names
}
