"""Plots and report of the DEM calibration runs (paper Section 4.1).

Usage: calibration.py RUN_DIR DOCS_DIR

RUN_DIR holds, per run NAME (uniaxial, uniaxial_half, brazilian, brazilian_half), NAME.json (the
`porefrac run --json` summary) and NAME/ (the `--export` directory: particles.csv, bonds.csv,
stress_strain.csv). Writes DOCS_DIR/calibration.md (the measured numbers, then the hand-written
discussion in scripts/calibration_notes.md) and PNGs under DOCS_DIR/calibration/.
"""

import json
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import EllipseCollection, LineCollection  # noqa: E402

PAPER = {"uniaxial": (47e6, 0.01), "brazilian": (8e6, None)}


def load(run_dir, name):
    js = os.path.join(run_dir, name + ".json")
    if not os.path.exists(js):
        return None
    with open(js) as f:
        summary = json.load(f)
    d = os.path.join(run_dir, name)
    curve = np.genfromtxt(os.path.join(d, "stress_strain.csv"), delimiter=",", names=True)
    parts = np.genfromtxt(os.path.join(d, "particles.csv"), delimiter=",", names=True)
    bonds = np.genfromtxt(
        os.path.join(d, "bonds.csv"), delimiter=",", names=True, dtype=None, encoding="utf-8"
    )
    return {"summary": summary, "curve": curve, "particles": parts, "bonds": bonds}


def plot_curves(runs, test, path):
    fig, ax = plt.subplots(figsize=(6, 4))
    for name, style in [(test, "-"), (test + "_half", "--")]:
        r = runs.get(name)
        if r is None:
            continue
        c = r["curve"]
        label = "rate as in scene" if name == test else "half rate"
        x = c["strain"] * 100 if test == "uniaxial" else c["displacement_m"] * 1e3
        ax.plot(x, c["stress_pa"] / 1e6, style, label=label)
    p, e = PAPER[test]
    if test == "uniaxial":
        ax.plot([e * 100], [p / 1e6], "k*", ms=12, label="paper: 47 MPa near 1 %")
        ax.set_xlabel("vertical strain [%]")
        ax.set_ylabel("platen stress F/(W t) [MPa]")
    else:
        ax.plot([0.5], [p / 1e6], "k*", ms=12, label="paper: 8 MPa at u = 0.5 mm")
        ax.set_xlabel("platen approach u [mm]")
        ax.set_ylabel("splitting stress 2F/(pi D t) [MPa]")
    ax.grid(alpha=0.3)
    ax.legend()
    ax.set_title(test + " test")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def plot_bonds(run, test, path):
    p = run["particles"]
    b = run["bonds"]
    s = run["summary"]
    fig, ax = plt.subplots(figsize=(7, 7))
    xy = np.column_stack([p["x"], p["y"]]) * 1e3
    d = 2 * p["radius"] * 1e3
    ax.add_collection(
        EllipseCollection(
            d, d, np.zeros_like(d), units="xy", offsets=xy, offset_transform=ax.transData,
            facecolors="0.85", edgecolors="0.6", linewidths=0.2,
        )
    )
    broken = b["broken"] == 1
    # Bonds broken before the peak (diffuse damage) and after it (the macro-cracks).
    t_peak = None
    if s.get("strain_at_peak") is not None:
        c = run["curve"]
        k = int(np.argmax(c["stress_pa"]))
        t_peak = c["step"][k] * s["dt_s"]
    for mode, colour in [("tension", "tab:red"), ("shear", "tab:blue")]:
        sel = broken & (b["failure"] == mode)
        if t_peak is not None:
            pre = sel & (b["break_time_s"] <= t_peak)
            post = sel & (b["break_time_s"] > t_peak)
        else:
            pre, post = sel, np.zeros_like(sel)
        for mask, alpha, tag in [(pre, 0.45, "before peak"), (post, 1.0, "after peak")]:
            if not mask.any():
                continue
            i = b["i"][mask].astype(int)
            j = b["j"][mask].astype(int)
            # Draw each crack as a segment across the bond (perpendicular to the branch
            # vector, at its midpoint, length = the smaller diameter): that is the crack face.
            # Pairs that have flown apart (fragments) are not drawn, only counted.
            dxy = xy[j] - xy[i]
            dist = np.hypot(dxy[:, 0], dxy[:, 1])
            rsum = 0.5 * (d[i] + d[j])
            near = dist <= 1.5 * rsum
            nrm = dxy[near] / dist[near, None]
            tan = np.column_stack([-nrm[:, 1], nrm[:, 0]])
            half = 0.5 * np.minimum(d[i], d[j])[near, None]
            mid = 0.5 * (xy[i] + xy[j])[near]
            segs = np.stack([mid - tan * half, mid + tan * half], axis=1)
            ax.add_collection(
                LineCollection(segs, colors=colour, linewidths=1.4, alpha=alpha,
                               label=f"{mode}, {tag}: {mask.sum()} ({(~near).sum()} apart)")
            )
    # Fragments of a brittle, unconfined failure fly off at the free faces; frame the specimen
    # body (1st-99th percentile of the grain centres) rather than the far-flung grains.
    lo = np.percentile(xy, 1, axis=0)
    hi = np.percentile(xy, 99, axis=0)
    pad = 0.08 * (hi - lo).max()
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title(f"{test}: broken bonds at the end ({broken.sum()} of {len(b)})")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def peak(run):
    s = run["summary"]
    return s["peak_stress_pa"], s["strain_at_peak"], s["displacement_at_peak_m"]


def post_peak_drop(run):
    c = run["curve"]
    k = int(np.argmax(c["stress_pa"]))
    return 1 - c["stress_pa"][-1] / c["stress_pa"][k], c["strain"][-1]


def measured_modulus(run):
    """Slope of stress against strain between 0.1 % and 0.5 % strain (before any bond breaks)."""
    c = run["curve"]
    m = (c["strain"] >= 1e-3) & (c["strain"] <= 5e-3)
    if m.sum() < 3:
        return float("nan")
    return np.polyfit(c["strain"][m], c["stress_pa"][m], 1)[0]


def voigt_modulus(run, area, ec, nu_c):
    """Uniform-strain (Voigt) estimate of the vertical Young's modulus of the bonded packing,
    laterally free: C_ijkl = 1/(A t) sum_bonds l^2 [kn n_i n_j n_k n_l + ks t_i n_j t_k n_l]
    with the bonds' own branch lengths, orientations and Kn = Ec 2RaRb/(Ra+Rb), Ks = nu_c Kn
    (Eq. 3); E_y = 1 / S_yyyy. Uses the final positions of pairs still overlapping, which in
    the specimen's body differ from the initial ones by the ~2 % strain only."""
    p, b = run["particles"], run["bonds"]
    t = run["summary"]["thickness_m"]
    i, j = b["i"].astype(int), b["j"].astype(int)
    ri, rj = p["radius"][i], p["radius"][j]
    d = np.column_stack([p["x"][j] - p["x"][i], p["y"][j] - p["y"][i]])
    ln = np.hypot(d[:, 0], d[:, 1])
    keep = ln < ri + rj
    d, ln, ri, rj = d[keep], ln[keep], ri[keep], rj[keep]
    n = d / ln[:, None]
    tv = np.column_stack([-n[:, 1], n[:, 0]])
    kn = ec * 2 * ri * rj / (ri + rj)
    ks = nu_c * kn
    # Voigt 3x3 stiffness on (e_xx, e_yy, gamma_xy): stress from each unit strain.
    strains = [np.array([[1, 0], [0, 0]]), np.array([[0, 0], [0, 1]]), np.array([[0, 0.5], [0.5, 0]])]
    cmat = np.zeros((3, 3))
    for k, e in enumerate(strains):
        delta = ln[:, None] * (n @ e.T)  # relative displacement l * (eps . n)
        fn = kn * np.sum(delta * n, axis=1)
        fs = ks * np.sum(delta * tv, axis=1)
        f = fn[:, None] * n + fs[:, None] * tv
        sig = np.einsum("ci,cj->ij", f, ln[:, None] * n) / (area * t)
        sig = 0.5 * (sig + sig.T)
        cmat[:, k] = [sig[0, 0], sig[1, 1], sig[0, 1]]
    return 1.0 / np.linalg.inv(cmat)[1, 1], int(keep.sum())


def main():
    run_dir, docs = sys.argv[1], sys.argv[2]
    pics = os.path.join(docs, "calibration")
    os.makedirs(pics, exist_ok=True)
    runs = {}
    for name in ["uniaxial", "uniaxial_half", "brazilian", "brazilian_half"]:
        r = load(run_dir, name)
        if r is not None:
            runs[name] = r
    for test in ["uniaxial", "brazilian"]:
        if test in runs:
            plot_curves(runs, test, os.path.join(pics, f"{test}_stress_strain.png"))
            plot_bonds(runs[test], test, os.path.join(pics, f"{test}_broken_bonds.png"))
    commits = set()
    for name in runs:
        try:
            with open(os.path.join(run_dir, name + ".commit")) as f:
                commits.add(f.read().strip())
        except OSError:
            commits.add("unknown")
    commit = ", ".join(sorted(commits))
    lines = []
    w = lines.append
    w("# DEM calibration (paper Section 4.1)")
    w("")
    w("Written by `bash scripts/calibration.sh` (release build, commit " + commit + "); the")
    w("numbers below come from that run. Material: Table 1, not retuned (Ec 3.36 GPa, νc 0.35,")
    w("C 170 MPa, T 34 MPa, μc 18°, ρ 2600 kg/m³, α_d 0.08); grains 0.7–1.3 mm, 5 % porosity.")
    w("")
    w("| test | grains | bonds | t = 2R_max [mm] | dt [s] | rate [1/s] | peak [MPa] | strain at peak [%] | u at peak [mm] | paper | broken bonds | wall time [s] |")
    w("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for name in ["uniaxial", "uniaxial_half", "brazilian", "brazilian_half"]:
        if name not in runs:
            continue
        s = runs[name]["summary"]
        pk, e, u = peak(runs[name])
        test = name.split("_")[0]
        rate = scene_rate(run_dir, name)
        paper = "47 MPa near 1 %" if test == "uniaxial" else "8 MPa at u = 0.5 mm"
        w(
            f"| {name} | {s['grains']} | {len(runs[name]['bonds'])} | {s['thickness_m'] * 1e3:.3f} | {s['dt_s']:.3g} "
            f"| {rate:g} | {pk / 1e6:.2f} | {e * 100:.3f} | {u * 1e3:.3f} | {paper} | {s['broken_bonds']} "
            f"| {s['wall_time_s']:.0f} |"
        )
    w("")
    for test in ["uniaxial", "brazilian"]:
        if test not in runs:
            continue
        pk, e, u = peak(runs[test])
        ref_p, ref_e = PAPER[test]
        w(f"## {test.capitalize()}")
        w("")
        w(f"![stress-strain](calibration/{test}_stress_strain.png)")
        w(f"![broken bonds](calibration/{test}_broken_bonds.png)")
        w("")
        w(f"- Peak {pk / 1e6:.2f} MPa vs the paper's {ref_p / 1e6:.0f} MPa: "
          f"{(pk / ref_p - 1) * 100:+.0f} %.")
        if ref_e is not None:
            w(f"- Strain at peak {e * 100:.3f} % vs the paper's ≈ 1 %: {(e / ref_e - 1) * 100:+.0f} %.")
        else:
            w(f"- Platen approach at peak {u * 1e3:.3f} mm vs the paper's 0.5 mm: "
              f"{(u / 0.5e-3 - 1) * 100:+.0f} %.")
        drop, e_end = post_peak_drop(runs[test])
        w(f"- Post-peak: the stress fell by {drop * 100:.0f} % of the peak by strain {e_end * 100:.3f} % "
          f"(runs stop below `loading.stop_below_peak_fraction` of the peak).")
        if test == "uniaxial":
            s = runs[test]["summary"]
            em = measured_modulus(runs[test])
            ev, nb = voigt_modulus(runs[test], 0.1 * 0.1, 3.36e9, 0.35)
            w(f"- Initial modulus (slope over 0.1–0.5 % strain) {em / 1e9:.2f} GPa; the paper's "
              f"47 MPa at 1 % implies a secant modulus of at least 4.7 GPa. The uniform-strain (Voigt) "
              f"estimate from our {nb} bonds (their branch lengths and orientations, Eq. 3 stiffnesses, "
              f"t = {s['thickness_m'] * 1e3:.2f} mm) is {ev / 1e9:.2f} GPa.")
        half = runs.get(test + "_half")
        if half is not None:
            hp, he, _ = peak(half)
            w(f"- Halving the loading rate changes the peak by {(hp / pk - 1) * 100:+.2f} % "
              f"({hp / 1e6:.2f} MPa) and the strain at peak by {(he / e - 1) * 100:+.2f} %.")
        w("")
    notes = os.path.join(os.path.dirname(os.path.abspath(__file__)), "calibration_notes.md")
    if os.path.exists(notes):
        with open(notes) as f:
            lines.append(f.read())
    with open(os.path.join(docs, "calibration.md"), "w") as f:
        f.write("\n".join(lines) + "\n")


def scene_rate(run_dir, name):
    """`loading.strain_rate` of the scene copy the run used."""
    path = os.path.join(run_dir, name + ".scene.toml")
    try:
        import tomllib
    except ImportError:  # Python < 3.11: the rate only labels the table
        return float("nan")
    try:
        with open(path, "rb") as f:
            return float(tomllib.load(f)["loading"]["strain_rate"])
    except (OSError, KeyError):
        return float("nan")


if __name__ == "__main__":
    main()
