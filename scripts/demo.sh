#!/usr/bin/env bash
# The main job on the built-in simulated cell (no hardware needed): the
# arm homes, surveys the pallet with the simulated camera, maps the plants,
# plans the spray visits, treats plant by plant through the controller and
# the simulated I/O board, and checks the simulator's truth file.
# Extra arguments go to `serra demo` (e.g. --task fertilise, --json).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/bootstrap.sh
# Where rustup puts cargo, if the bootstrap just installed it.
export PATH="$HOME/.cargo/bin:$PATH"
# The dev profile builds dependencies optimised (opt-level 2) and is much
# quicker to build than --release with the OpenCV bindings.
cargo build --locked --bin serra
exec target/debug/serra demo --out out/demo "$@"
