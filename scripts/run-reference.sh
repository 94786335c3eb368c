#!/usr/bin/env bash
# The main job: build the porefrac binary and run the reference scene on its embedded defaults.
# Extra arguments go to `porefrac run` (e.g. --steps 1000 --json).
set -euo pipefail
cd "$(dirname "$0")/.."
POREFRAC_SKIP_VENV=1 bash scripts/setup.sh
cargo build --release -q -p porefrac-hf --bin porefrac
exec target/release/porefrac run examples/reference.toml "$@"
