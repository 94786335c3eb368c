#!/usr/bin/env bash
# The speed targets of issues 2–5, measured the way docs/performance.md quotes them: each
# target's criterion benchmark, ROUNDS times (default 3) with the default rayon pool and with
# one thread, rounds interleaved so a slow spell of a shared machine hits both settings. Prints
# one table: criterion's median of each round, the median of the rounds, the target, and in how
# many rounds the median met it. Speed targets live here, never in tests.
#
#   bash scripts/bench_targets.sh            # ROUNDS=3, ~10 min on 2 cores (the reference-network row prepares the main job's scene, 12 s, per run)
#   ROUNDS=5 bash scripts/bench_targets.sh
#
# The machines this project runs on are VMs whose speed can swing by 3× within minutes
# (docs/performance.md, "Session 11"), so one round proves little; quote the table.
# On a bimodal machine (docs/performance.md, "Session 23") separate runs cannot vouch for each
# other: `cargo bench -p porefrac-benches --bench porenet_paired` reads issue 3's rows beside
# the DEM step in one process, round by round; `--bench flow_paired` does the same for issue 4's
# flow rows, the reference network's included.
set -euo pipefail
cd "$(dirname "$0")/.."
ROUNDS=${ROUNDS:-3}
export PORENET_BENCH_SKIP_LARGE=1
cargo bench -p porefrac-benches --no-run >/dev/null 2>&1 || cargo bench -p porefrac-benches --no-run
out=$(mktemp)
trap 'rm -f "$out"' EXIT
# name | bench binary | criterion filter | estimates path under target/criterion | target [µs]
rows=(
  "DEM confined step|dem|dem_reference/step_1_thread|dem_reference/step_1_thread|40"
  "pore mesh build, n_seg 16|porenet|porenet/reference/build/n_seg16|porenet_reference_build_n_seg16|5000"
  "pore mesh motion update|porenet|porenet/reference/move/n_seg16|porenet_reference_move_n_seg16|20"
  "pore mesh remesh + transfer|porenet|porenet/reference/remesh_transfer/n_seg16|porenet_reference_remesh_transfer_n_seg16|10000"
  "flow explicit two-phase sub-step (7 056 VPs)|flow|explicit_substep_two_phase|explicit_substep_two_phase|423.36"
  "flow implicit 1e-7 s step, liquid|flow|implicit_step_1e-7_one_phase_pcg|implicit_step_1e-7_one_phase_pcg|1000"
  "flow implicit 1e-7 s step, two-phase|flow|implicit_step_1e-7_two_phase_pcg|implicit_step_1e-7_two_phase_pcg|1000"
  "flow implicit 1e-8 s step, reference network|flow_reference|flow_reference/implicit_step_1e-8|flow_reference/implicit_step_1e-8|1000"
  "heat explicit step|thermo|thermo_reference/explicit_step\$|thermo_reference/explicit_step|100"
)
for round in $(seq 1 "$ROUNDS"); do
  for threads in default 1; do
    for row in "${rows[@]}"; do
      IFS='|' read -r name bench filter dir target <<<"$row"
      if [ "$threads" = 1 ]; then
        RAYON_NUM_THREADS=1 cargo bench -q -p porefrac-benches --bench "$bench" -- "$filter" >/dev/null 2>&1
      else
        cargo bench -q -p porefrac-benches --bench "$bench" -- "$filter" >/dev/null 2>&1
      fi
      med=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['median']['point_estimate']/1e3)" \
        "target/criterion/$dir/new/estimates.json")
      echo "$name|$threads|$round|$med|$target" >>"$out"
    done
  done
  echo "round $round of $ROUNDS done ($(date +%T), load $(cut -d' ' -f1 /proc/loadavg))" >&2
done
python3 - "$out" <<'EOF'
import sys, statistics
rows = {}
for line in open(sys.argv[1]):
    name, threads, rnd, med, target = line.strip().split("|")
    rows.setdefault((name, threads), (float(target), []))[1].append(float(med))
print(f"{'benchmark':46} {'threads':8} {'medians per round [µs]':34} {'median':>10} {'target':>9}  met")
for (name, threads), (target, meds) in rows.items():
    m = statistics.median(meds)
    per = " ".join(f"{x:.1f}" for x in meds)
    met = sum(x <= target for x in meds)
    print(f"{name:46} {threads:8} {per:34} {m:10.1f} {target:9.1f}  {met}/{len(meds)}")
EOF
