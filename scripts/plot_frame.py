"""Plot one frame of a porefrac run: grains (grey), VPs coloured by pressure, broken bonds (red).

usage: python scripts/plot_frame.py OUT.h5 [FRAME_INDEX|-1] [-o frame.png] [--summary S.json]
Reads the layout of docs/output.md (frames/NNNNNN/{grains,bonds,vps,mesh_vertices}). With
--summary (the `--json` summary, or OUT.summary.json), the breakthrough path
(`breakthrough_path_xy`: grain centres or VP centroids) is drawn as a white dashed line.
"""

import argparse
import json
import os

os.environ.setdefault("HDF5_USE_FILE_LOCKING", "FALSE")

import h5py  # noqa: E402
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection, PatchCollection, PolyCollection  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("h5")
    ap.add_argument("frame", nargs="?", type=int, default=-1)
    ap.add_argument("-o", "--output", default="frame.png")
    ap.add_argument("--summary", help="run summary JSON: draw its breakthrough path")
    a = ap.parse_args()
    with h5py.File(a.h5, "r") as f:
        names = sorted(f["frames"].keys())
        g = f["frames"][names[a.frame]]
        t = float(g.attrs["time_s"])
        xy = g["grains/xy"][:] * 1e3
        r = g["grains/radius"][:] * 1e3
        pairs = g["bonds/pairs"][:]
        broken = g["bonds/broken"][:].astype(bool)
        fig, ax = plt.subplots(figsize=(7, 6.2))
        ax.add_collection(
            PatchCollection([Circle(c, rr) for c, rr in zip(xy, r)], fc="0.85", ec="0.6", lw=0.3)
        )
        if "vps" in g:
            v = g["mesh_vertices/xy"][:] * 1e3
            tri = g["vps/triangles"][:]
            p = g["vps/P"][:] / 1e6
            pc = PolyCollection(v[tri], array=p, cmap="viridis", ec="none")
            pc.set_clim(0, max(90.0, p.max()))
            ax.add_collection(pc)
            fig.colorbar(pc, ax=ax, label="P [MPa]")
        seg = np.stack([xy[pairs[broken, 0]], xy[pairs[broken, 1]]], axis=1)
        ax.add_collection(LineCollection(seg, colors="red", lw=1.5))
        if a.summary:
            with open(a.summary) as fs:
                path = json.load(fs).get("breakthrough_path_xy")
            if path:
                pxy = np.asarray(path) * 1e3
                ax.plot(pxy[:, 0], pxy[:, 1], "w--", lw=2.0, label="breakthrough path")
                ax.legend(loc="upper right", fontsize=8)
        ax.set_aspect("equal")
        ax.autoscale_view()
        ax.set_xlabel("x [mm]")
        ax.set_ylabel("y [mm]")
        ax.set_title(f"t = {t * 1e3:.3f} ms, {broken.sum()} broken bonds (red)")
        fig.savefig(a.output, dpi=130, bbox_inches="tight")


if __name__ == "__main__":
    main()
