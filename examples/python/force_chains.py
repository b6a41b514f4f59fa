#!/usr/bin/python3
"""The strong force network of a checkpoint, drawn from the live contact list.

Reads any checkpoint (a prepared sample, a shear test's, a run's), takes its touching
contacts (quicksand's System.contacts(): branch vectors and forces), keeps the strong
ones (normal force above the mean, the network that carries the load in granular
packings) and draws each as a segment between the two centres, its width and colour
growing with the force. Also writes the strong contacts as CSV (ids, the two
centres, normal force) for ParaView or other tools, and prints the fabric of the
strong and the weak networks.

  PYTHONPATH=build/python /usr/bin/python3 examples/python/force_chains.py \\
      --checkpoint out/paper/PA-D/prepared.h5 --out out/chains
"""
import argparse
import csv
import os
import sys

import numpy as np

import quicksand as qs


def anisotropy(normals):
    """a_c of a set of branch directions (paper eqs. 2-4): sqrt(3/2 a:a), a = 15/2 (phi - I/3)."""
    n = normals / np.linalg.norm(normals, axis=1)[:, None]
    phi = n.T @ n / len(n)
    a = 7.5 * (phi - np.eye(3) / 3)
    return float(np.sqrt(1.5 * np.sum(a * a)))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--out", default="out/chains", help="output folder (default %(default)s)")
    ap.add_argument("--threshold", type=float, default=1.0,
                    help="strong: normal force above this multiple of the mean (default %(default)s)")
    a = ap.parse_args()
    if a.threshold <= 0:
        sys.exit("force_chains.py: --threshold must be > 0")

    s = qs.System.from_checkpoint(a.checkpoint)
    c = s.contacts()
    if len(c["overlap"]) == 0:
        sys.exit(f"force_chains.py: {a.checkpoint} has no touching contacts")
    fn = np.linalg.norm(c["normal_force"], axis=1)
    strong = fn > a.threshold * fn.mean()
    x = np.column_stack(s.positions)  # memory order, as the contacts' indices i
    xi = x[c["i"]]
    xj = xi - c["branch"]  # j's image next to i across a periodic side
    print(f"force_chains: {len(fn)} contacts, {strong.sum()} strong (f_n > {a.threshold:g} x mean "
          f"{fn.mean():.4g} N), carrying {fn[strong].sum() / fn.sum():.1%} of the normal force")
    print(f"force_chains: a_c strong {anisotropy(c['branch'][strong]):.3f}, weak {anisotropy(c['branch'][~strong]):.3f}, "
          f"all {s.measures()['a_c']:.3f}")

    os.makedirs(a.out, exist_ok=True)
    path = os.path.join(a.out, "strong_contacts.csv")
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["id_i", "id_j", "xi", "yi", "zi", "xj", "yj", "zj", "normal_force"])
        for k in np.flatnonzero(strong):
            w.writerow([c["id_i"][k], c["id_j"][k], *(f"{v:.9g}" for v in xi[k]), *(f"{v:.9g}" for v in xj[k]),
                        f"{fn[k]:.9g}"])
    print(f"force_chains: wrote {path}")

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Line3DCollection
    fig = plt.figure(figsize=(6, 6))
    ax = fig.add_subplot(projection="3d")
    k = np.flatnonzero(strong)
    rel = fn[k] / fn[k].max()
    segs = np.stack([xi[k], xj[k]], axis=1) * 1e3  # mm
    lc = Line3DCollection(segs, linewidths=0.3 + 2.5 * rel, colors=plt.cm.viridis(rel))
    ax.add_collection3d(lc)
    lo, hi = segs.reshape(-1, 3).min(axis=0), segs.reshape(-1, 3).max(axis=0)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_xlabel("x mm")
    ax.set_ylabel("y mm")
    ax.set_zlabel("z mm")
    ax.set_title(f"strong force network, {len(k)} contacts (step {s.step})")
    png = os.path.join(a.out, "force_chains.png")
    fig.savefig(png, dpi=120)
    print(f"force_chains: wrote {png}")


if __name__ == "__main__":
    try:
        main()
    except qs.Error as e:
        sys.exit(f"force_chains.py: {e}")
