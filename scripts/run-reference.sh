#!/usr/bin/env bash
# The main job: build the porefrac binary and run the reference scene (examples/reference.toml,
# the 30 x 30 mm THM injection run; breakthrough at 1.645 ms after ~72 min in session 7 and at
# 1.749 ms in session 9, none by 2.4 ms with session 10's code: see README) until breakthrough
# or its step limit (20 ms), with a progress bar, writing out/reference.h5
# (+ .xmf for ParaView, .ckpt, .summary.json).
# A killed run continues with: target/release/porefrac resume out/reference.h5
# Extra arguments go to `porefrac run` (e.g. --steps 1000 --json).
set -euo pipefail
cd "$(dirname "$0")/.."
POREFRAC_SKIP_VENV=1 bash scripts/setup.sh
cargo build --release -q -p porefrac-hf --bin porefrac
mkdir -p out
exec target/release/porefrac run examples/reference.toml -o out/reference.h5 --output-every 20000 "$@"
