#!/usr/bin/env bash
# Long validation (not part of `cargo test`): the DEM calibration tests of the paper's
# Section 4.1 with the release binary — uniaxial compression of a 100 x 100 mm box and Brazilian
# splitting of a D = 100 mm disc, each at the scene's loading rate and at half of it (to show the
# runs are quasi-static) — then plots and docs/calibration.md.
# Takes tens of minutes on two cores. Run artefacts go to target/calibration/.
# Usage: bash scripts/calibration.sh [RUN...]   RUN in uniaxial, uniaxial_half, brazilian,
# brazilian_half (default: all four). The report uses every run found in target/calibration/,
# so runs can be redone one at a time.
set -euo pipefail
cd "$(dirname "$0")/.."
names=("$@")
[ ${#names[@]} -eq 0 ] && names=(uniaxial uniaxial_half brazilian brazilian_half)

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
BIN=$OUT/porefrac.$$
cp target/release/porefrac "$BIN"
trap 'rm -f "$BIN"' EXIT
commit=$(git rev-parse --short HEAD 2>/dev/null || echo unknown)
git diff --quiet HEAD -- crates 2>/dev/null || commit="$commit+uncommitted"

run() { # name scene
  local name=$1 scene=$2
  echo "calibration: $name ($scene)" >&2
  cp "$scene" "$OUT/$name.scene.toml"
  echo "$commit" > "$OUT/$name.commit"
  "$BIN" run "$scene" --json --export "$OUT/$name" > "$OUT/$name.json.part"
  mv "$OUT/$name.json.part" "$OUT/$name.json"
}
halve() { # scene -> copy with half the strain rate
  local scene=$1 out=$2
  awk '/^strain_rate *=/ { split($0, a, "="); v = a[2] + 0; printf "strain_rate = %.10g\n", v / 2; next } { print }' \
    "$scene" > "$out"
}

for name in "${names[@]}"; do
  case $name in
    uniaxial | brazilian) run "$name" "examples/calibration/$name.toml" ;;
    uniaxial_half | brazilian_half)
      test=${name%_half}
      halve "examples/calibration/$test.toml" "$OUT/$name.toml"
      run "$name" "$OUT/$name.toml"
      ;;
    *) echo "calibration: unknown run $name" >&2; exit 2 ;;
  esac
done

"$PY" scripts/calibration.py "$OUT" docs
echo "calibration: wrote docs/calibration.md" >&2
