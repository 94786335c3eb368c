#!/usr/bin/env bash
# Long validation (not part of `cargo test`): the DEM calibration tests of the paper's
# Section 4.1 with the release binary — uniaxial compression of a 100 x 100 mm box and Brazilian
# splitting of a D = 100 mm disc, each at the scene's loading rate and at half of it (to show the
# runs are quasi-static) — then plots and docs/calibration.md.
# Takes tens of minutes on two cores. Run artefacts go to target/calibration/.
# Usage: bash scripts/calibration.sh [--no-half]
set -euo pipefail
cd "$(dirname "$0")/.."
half=1
[ "${1:-}" = "--no-half" ] && half=0

if [ -n "${PYTHON:-}" ]; then
  PY=$PYTHON
elif [ -x .venv/bin/python ]; then
  PY=.venv/bin/python
else
  bash scripts/setup.sh
  PY=.venv/bin/python
fi
cargo build --release -q -p porefrac-hf --bin porefrac
OUT=target/calibration
mkdir -p "$OUT"
# A private copy, so rebuilding while the long runs go on does not change the binary under them.
cp target/release/porefrac "$OUT/porefrac"
BIN=$OUT/porefrac

rates=()
run() { # name scene
  local name=$1 scene=$2
  echo "calibration: $name ($scene)" >&2
  "$BIN" run "$scene" --json --export "$OUT/$name" > "$OUT/$name.json"
  rates+=("$name=$(sed -n 's/^strain_rate *= *\([0-9.eE+-]*\).*/\1/p' "$scene")")
}
halve() { # scene -> copy with half the strain rate
  local scene=$1 out=$2
  awk '/^strain_rate *=/ { split($0, a, "="); v = a[2] + 0; printf "strain_rate = %.10g\n", v / 2; next } { print }' \
    "$scene" > "$out"
}

for test in uniaxial brazilian; do
  run "$test" "examples/calibration/$test.toml"
  if [ "$half" = 1 ]; then
    halve "examples/calibration/$test.toml" "$OUT/${test}_half.toml"
    run "${test}_half" "$OUT/${test}_half.toml"
  fi
done

CALIBRATION_RATES=$(IFS=,; echo "${rates[*]}") "$PY" scripts/calibration.py "$OUT" docs
echo "calibration: wrote docs/calibration.md" >&2
