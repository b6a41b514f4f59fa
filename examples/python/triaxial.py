#!/usr/bin/python3
"""Drained triaxial compression of a prepared sample, driven from Python.

The upper z wall moves down at a constant axial strain rate; the lateral stress
sigma_3 is held on the two periodic axes by a servo written here, in Python, that
stretches or shrinks each periodic length in proportion to its stress error. Nothing
of this test exists in quicksand's C++: it is a protocol of its own on the engine.

  PYTHONPATH=build/python /usr/bin/python3 examples/python/triaxial.py \\
      --sample out/paper/PA-D/prepared.h5 --out out/triaxial

Writes OUT/triaxial.csv (axial strain, volumetric strain, p, q, q/p, the principal
stresses sigma_1..3, the lateral sigma_xx, sigma_yy and the servo's target) and
OUT/triaxial.png (q/p and the volumetric strain against the axial strain). Strains
are compression positive; stresses in Pa, compression positive.
"""
import argparse
import csv
import os
import sys

import numpy as np

import quicksand as qs


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sample", required=True, help="a prepared checkpoint (z walls, periodic x and y)")
    ap.add_argument("--out", default="out/triaxial", help="output folder (default %(default)s)")
    ap.add_argument("--strain", type=float, default=0.10, help="axial strain to reach (default %(default)s)")
    ap.add_argument("--rate", type=float, default=1.0, help="axial strain rate, 1/s (default %(default)s)")
    ap.add_argument("--sigma3", type=float, default=0.0,
                    help="lateral stress held, Pa (default: the sample's mean lateral stress at the start)")
    ap.add_argument("--gain", type=float, default=10.0,
                    help="servo: lateral strain rate per unit relative stress error, in units of the axial "
                         "strain rate (default %(default)s)")
    ap.add_argument("--every", type=int, default=100, help="steps between servo updates (default %(default)s)")
    ap.add_argument("--rows", type=int, default=200, help="rows in the CSV (default %(default)s)")
    ap.add_argument("--threads", type=int, default=1, help="OpenMP threads (default %(default)s)")
    a = ap.parse_args()
    if not (0 < a.strain < 0.5) or a.rate <= 0 or a.gain < 0 or a.every < 1 or a.rows < 1:
        sys.exit("triaxial.py: need 0 < --strain < 0.5, --rate > 0, --gain >= 0, --every >= 1, --rows >= 1")

    qs.set_threads(a.threads)
    s = qs.System.from_checkpoint(a.sample)
    walls = {w["name"]: w for w in s.walls}
    if set(walls) != {"lower_z", "upper_z"} or s.box["periodic"] != (True, True, False):
        sys.exit(f"triaxial.py: {a.sample}: expected the z walls lower_z, upper_z and periodic x and y")

    def height():
        w = {x["name"]: x["position"] for x in s.walls}
        return w["upper_z"] - w["lower_z"]

    def lengths():
        b = s.box
        return [b["hi"][k] - b["lo"][k] for k in (0, 1)]

    h0, (lx0, ly0) = height(), lengths()
    v0 = h0 * lx0 * ly0
    sigma = s.stress()
    sigma3 = a.sigma3 if a.sigma3 > 0 else 0.5 * (sigma[0, 0] + sigma[1, 1])
    speed = a.rate * h0
    s.set_wall("upper_z", velocity=(0.0, 0.0, -speed))
    total = int(round(a.strain * h0 / (speed * s.dt)))
    chunks = max(1, total // a.every)
    record = max(1, chunks // a.rows)
    max_rate = 10.0 * a.rate  # the servo's lateral strain rate stays within 10x the axial one
    print(f"triaxial: {len(s)} spheres, H0 = {h0:.5g} m, sigma_3 = {sigma3:.4g} Pa, axial rate {a.rate:g} /s, "
          f"{chunks * a.every} steps of {s.dt:g} s")

    os.makedirs(a.out, exist_ok=True)
    rows = []
    for c in range(chunks + 1):
        sigma = s.stress()
        if c % record == 0 or c == chunks:
            lx, ly = lengths()
            h = height()
            ev = (v0 - h * lx * ly) / v0
            ea = (h0 - h) / h0
            principal = np.sort(np.linalg.eigvalsh(0.5 * (sigma + sigma.T)))[::-1]
            p = np.trace(sigma) / 3
            dev = sigma - p * np.eye(3)
            q = np.sqrt(1.5 * np.sum(0.5 * (dev + dev.T) ** 2))
            rows.append([s.step, ea, ev, p, q, q / p, *principal, sigma[0, 0], sigma[1, 1], sigma3])
        if c == chunks:
            break
        # The servo: each periodic axis strains at gain x the axial rate x its relative
        # stress error (an error of 1/gain strains it as fast as the axial axis).
        dt_chunk = a.every * s.dt
        for k, axis in ((0, "x"), (1, "y")):
            rate = float(np.clip(a.gain * a.rate * (sigma[k, k] - sigma3) / sigma3, -max_rate, max_rate))
            s.set_periodic_length(axis, lengths()[k] * (1.0 + rate * dt_chunk))
        s.advance(a.every)

    path = os.path.join(a.out, "triaxial.csv")
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["step", "axial_strain", "volumetric_strain", "p", "q", "q_over_p", "sigma_1", "sigma_2", "sigma_3",
                    "sigma_xx", "sigma_yy", "sigma_3_target"])
        for r in rows:
            w.writerow([r[0]] + [f"{x:.10g}" for x in r[1:]])
    last = rows[-1]
    print(f"triaxial: axial strain {last[1]:.4f}, volumetric strain {last[2]:.4f}, q/p {last[5]:.4f}, "
          f"lateral stresses {last[9]:.4g}, {last[10]:.4g} Pa (target {sigma3:.4g}); wrote {path}")

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    r = np.array(rows)
    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(5, 6))
    ax1.plot(100 * r[:, 1], r[:, 5])
    ax1.set_ylabel("q / p")
    ax2.plot(100 * r[:, 1], 100 * r[:, 2])
    ax2.set_ylabel("volumetric strain % (compression +)")
    ax2.set_xlabel("axial strain %")
    ax1.set_title(f"drained triaxial, sigma_3 = {sigma3 / 1e3:.1f} kPa")
    fig.tight_layout()
    png = os.path.join(a.out, "triaxial.png")
    fig.savefig(png, dpi=120)
    print(f"triaxial: wrote {png}")


if __name__ == "__main__":
    try:
        main()
    except qs.Error as e:
        sys.exit(f"triaxial.py: {e}")
