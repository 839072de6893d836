#!/usr/bin/env bash
# The main job on the built-in simulated cell (no hardware needed).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/bootstrap.sh
cargo build --release --locked --bin serra
exec target/release/serra demo --out out/demo "$@"
