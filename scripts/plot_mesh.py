#!/usr/bin/env python3
"""Plot a pore mesh exported by `cargo run -p porefrac-porenet --release --example export_mesh`.

Grains' solid cells grey, VPs coloured by pore region, T2T channels (centroid to centroid) in
black, S2S channels (contact lines) in red. Left: whole specimen; right: a zoom.

usage: plot_mesh.py MESH_DIR OUT.png [zoom_x_mm zoom_y_mm zoom_size_mm]
"""
import json
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection, PolyCollection  # noqa: E402


def load(d, name):
    return np.loadtxt(f"{d}/{name}", delimiter=",", skiprows=1, ndmin=2)


def main():
    d, out = sys.argv[1], sys.argv[2]
    summ = json.load(open(f"{d}/summary.json"))
    xy = load(d, "vertices.csv") * 1e3  # mm
    vp = load(d, "vp.csv").astype(int)
    solid = load(d, "solid.csv").astype(int)
    t2t = load(d, "t2t.csv")
    s2s = load(d, "s2s.csv")
    box = np.array(summ["box"]) * 1e3
    zoom = [float(v) for v in sys.argv[3:6]] if len(sys.argv) >= 6 else None
    if zoom is None:
        zoom = [box[0] + 0.4 * (box[2] - box[0]), box[1], 5.0]

    vp_poly = xy[vp[:, :3]]
    solid_poly = xy[solid[:, :3]]
    cen = vp_poly.mean(axis=1)
    rng = np.random.default_rng(0)
    n_reg = int(vp[:, 3].max()) + 1 if len(vp) else 1
    # Random region colours, so neighbouring regions differ.
    palette = plt.cm.tab20(rng.permutation(n_reg) % 20)
    t2t_seg = np.stack([cen[t2t[:, 0].astype(int)], cen[t2t[:, 1].astype(int)]], axis=1)
    s2s_seg = np.stack([xy[s2s[:, 0].astype(int)], xy[s2s[:, 1].astype(int)]], axis=1)

    fig, axes = plt.subplots(1, 2, figsize=(16, 8))
    for ax, full in zip(axes, [True, False]):
        ax.add_collection(PolyCollection(solid_poly, facecolor="0.75", edgecolor="0.6", linewidth=0.1 if full else 0.3))
        ax.add_collection(PolyCollection(vp_poly, facecolor=palette[vp[:, 3]], edgecolor="0.3", linewidth=0.05 if full else 0.3))
        ax.add_collection(LineCollection(t2t_seg, colors="k", linewidths=0.15 if full else 0.6))
        ax.add_collection(LineCollection(s2s_seg, colors="red", linewidths=0.3 if full else 1.2))
        ax.set_aspect("equal")
        if full:
            ax.set_xlim(box[0], box[2])
            ax.set_ylim(box[1], box[3])
            zx, zy, zs = zoom
            ax.add_patch(plt.Rectangle((zx, zy), zs, zs, fill=False, edgecolor="blue", linewidth=1.0))
            ax.set_title(
                f"{summ['grains']} grains, n_seg = {summ['n_seg']}: {summ['vps']} VPs in {summ['regions']} pore regions, "
                f"{summ['t2t']} T2T, {summ['s2s']} S2S",
                fontsize=10,
            )
        else:
            zx, zy, zs = zoom
            ax.set_xlim(zx, zx + zs)
            ax.set_ylim(zy, zy + zs)
            ax.set_title("zoom: grey = solid cells, colours = pore regions, black = T2T, red = S2S (contact lines)", fontsize=10)
        ax.set_xlabel("x [mm]")
        ax.set_ylabel("y [mm]")
    fig.tight_layout()
    fig.savefig(out, dpi=110)


if __name__ == "__main__":
    main()
