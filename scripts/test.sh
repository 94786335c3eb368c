#!/usr/bin/env bash
# Every test: formatting, clippy, the Rust workspace tests, then the Python package built into
# the venv and its pytest suite.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh

# One build per fresh machine: incremental caches would add ~0.9 GB to a target directory that
# already needs ~3 GB, and a CI linker once died of a full disk (SIGBUS). Say how much is free.
export CARGO_INCREMENTAL="${CARGO_INCREMENTAL:-0}"
df -h . | sed 's/^/test.sh: disk: /' >&2

cargo fmt --all -- --check
cargo clippy --workspace --all-targets -- -D warnings
# Rustdoc with broken or private intra-doc links as errors (units in doc comments are written
# `\[Pa\]`, escaped, so that rustdoc does not read them as links).
RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --document-private-items -q
cargo test --workspace --exclude porefrac-pyhf

# Build the extension into the venv and test it through Python.
VIRTUAL_ENV="$PWD/.venv" PATH="$PWD/.venv/bin:$PATH" .venv/bin/maturin develop --profile pyext -q
.venv/bin/python -m pytest -q python/tests
