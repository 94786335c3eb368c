#!/usr/bin/env bash
# Every test: formatting, clippy, the Rust workspace tests, then the Python package built into
# the venv and its pytest suite.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh

cargo fmt --all -- --check
cargo clippy --workspace --all-targets -- -D warnings
cargo test --workspace --exclude porefrac-pyhf

# Build the extension into the venv and test it through Python.
VIRTUAL_ENV="$PWD/.venv" PATH="$PWD/.venv/bin:$PATH" .venv/bin/maturin develop --release -q
.venv/bin/python -m pytest -q python/tests
