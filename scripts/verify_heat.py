#!/usr/bin/env python3
"""Heat verification plots for docs/verification.md (heat section).

Runs `cargo run --release -p porefrac-thermo --example verify_heat` (the bonded granular bar
against the analytical series solution), which writes CSV files, then plots them:

- docs/verification/heat_bar_profiles.png: grain temperatures vs the analytical solution;
- docs/verification/heat_bar_error.png: max error against time, and against resolution
  (grains along the bar, triangles per grain).

Usage: /work/main/.venv/bin/python scripts/verify_heat.py [--no-run]
"""

import csv
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "docs" / "verification" / "heat"
OUT = ROOT / "docs" / "verification"


def read(name):
    with open(DATA / name, newline="") as f:
        return list(csv.DictReader(f))


def main():
    if "--no-run" not in sys.argv:
        subprocess.run(
            ["cargo", "run", "--release", "-q", "-p", "porefrac-thermo", "--example",
             "verify_heat", "--", str(DATA)],
            cwd=ROOT, check=True)

    # Profiles.
    prof = read("bar_profiles.csv")
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    colours = {"0.02": "C0", "0.1": "C1", "0.5": "C2"}
    for tau, c in colours.items():
        rows = [r for r in prof if r["n_grains"] == "20" and r["tau"] == tau]
        x = [float(r["x_over_l"]) for r in rows]
        ax.plot(x, [float(r["t_analytical"]) for r in rows], "-", color=c,
                label=f"analytical, τ = {tau}")
        ax.plot(x, [float(r["t_grain"]) for r in rows], "o", color=c, mfc="none",
                label=f"20 grains, τ = {tau}")
    ax.set_xlabel("x / ℓ")
    ax.set_ylabel("grain mean temperature [K]")
    ax.set_title("Bonded granular bar: 1D conduction, T(0) = 277.15 K, rock 343.15 K")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(OUT / "heat_bar_profiles.png", dpi=130)

    # Errors.
    et = read("bar_error_time.csv")
    er = read("bar_error_resolution.csv")
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    by_n = defaultdict(list)
    for r in et:
        by_n[int(r["n_grains"])].append((float(r["tau"]), float(r["max_error"])))
    for n, pts in sorted(by_n.items()):
        pts.sort()
        a1.loglog([p[0] for p in pts], [p[1] for p in pts], "o-", label=f"{n} grains")
    a1.set_xlabel("τ = D t / ℓ²")
    a1.set_ylabel("max |T_grain − T_analytical| / ΔT")
    a1.set_title("error against time")
    a1.legend(fontsize=8)
    grains = [(int(r["n_grains"]), float(r["max_error_tau0.1"])) for r in er if r["n_arc"] == "6"]
    grains.sort()
    a2.loglog([g[0] for g in grains], [g[1] for g in grains], "o-", label="grains along the bar")
    n0, e0 = grains[0]
    a2.loglog([g[0] for g in grains], [e0 * (n0 / g[0]) ** 2 for g in grains], "k--",
              label="slope −2")
    arcs = [(int(r["n_arc"]), float(r["max_error_tau0.1"])) for r in er if r["n_grains"] == "20"]
    arcs.sort()
    a2.loglog([2 + 2 * a[0] for a in arcs], [a[1] for a in arcs], "s-",
              label="triangles per grain (20 grains)")
    a2.set_xlabel("grains along the bar  /  triangles per grain")
    a2.set_ylabel("max error / ΔT at τ = 0.1")
    a2.set_title("error against resolution")
    a2.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(OUT / "heat_bar_error.png", dpi=130)
    print("wrote", OUT / "heat_bar_profiles.png", "and", OUT / "heat_bar_error.png")


if __name__ == "__main__":
    main()
