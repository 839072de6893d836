#!/usr/bin/env bash
# The whole test suite: formatting, lints, unit, property, golden-fixture
# and end-to-end tests. Installs missing system packages first.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/bootstrap.sh
# Where rustup puts cargo, if the bootstrap just installed it.
export PATH="$HOME/.cargo/bin:$PATH"
cargo fmt --all --check
cargo clippy --workspace --all-targets --locked -- -D warnings
cargo test --workspace --locked
