#!/usr/bin/python3
"""Strain-controlled cyclic simple shear at constant volume, a protocol written in Python.

quicksand's `shear` command reverses the top wall when the shear stress reaches
+-tau_amp (the paper's stress-controlled test). This script reverses it at a shear
strain of +-gamma_amp instead: the protocol variant needs no C++. The specimen is a
prepared sample with a layer of particles glued to each z wall (a scene read on the
checkpoint, as `quicksand run --from` reads it); the walls keep their gap (constant
volume) and the upper one moves along x at gamma_dot x the gap.

  PYTHONPATH=build/python /usr/bin/python3 examples/python/custom_shear.py \\
      --sample out/paper/PA-D/prepared.h5 --gamma-amp 0.001 --cycles 5 --out out/custom_shear

Writes OUT/custom_shear.csv (step, cycle = strain path / (4 gamma_amp), gamma, tau, p,
r_u) and OUT/custom_shear.png
(tau against gamma, r_u against the cycles). Stresses are over the whole wall gap
(the glued layers included) and r_u = 1 - p / p_start is against the same measure at
the start; compression positive, tau = -sigma_xz.
"""
import argparse
import csv
import os
import sys

import numpy as np

import quicksand as qs

SCENE = """# custom_shear.py: the prepared sample with glued layers
[run]
dt = {dt!r}
steps = 0
[[glued_layer]]
wall = "lower_z"
thickness = {glue!r}
[[glued_layer]]
wall = "upper_z"
thickness = {glue!r}
"""


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sample", required=True, help="a prepared checkpoint (z walls, periodic x and y)")
    ap.add_argument("--out", default="out/custom_shear", help="output folder (default %(default)s)")
    ap.add_argument("--gamma-amp", type=float, default=1e-3, help="shear strain amplitude (default %(default)s)")
    ap.add_argument("--gamma-dot", type=float, default=1.0, help="shear strain rate, 1/s (default %(default)s)")
    ap.add_argument("--cycles", type=int, default=5, help="cycles to run (default %(default)s)")
    ap.add_argument("--glue", type=float, default=1.0, help="glued layer thickness, in d_max (default %(default)s)")
    ap.add_argument("--every", type=int, default=100, help="steps between reversal checks and rows (default %(default)s)")
    ap.add_argument("--threads", type=int, default=1, help="OpenMP threads (default %(default)s)")
    a = ap.parse_args()
    if a.gamma_amp <= 0 or a.gamma_dot <= 0 or a.cycles < 1 or a.glue <= 0 or a.every < 1:
        sys.exit("custom_shear.py: --gamma-amp, --gamma-dot, --glue must be > 0, --cycles, --every >= 1")

    qs.set_threads(a.threads)
    probe = qs.System.from_checkpoint(a.sample)  # its dt and d_max
    dmax = 2.0 * float(probe.radii.max())
    text = SCENE.format(dt=probe.dt, glue=a.glue * dmax)
    s = qs.System.from_scene_text(text, name="custom_shear.py", from_checkpoint=a.sample)
    s.setup()
    walls = {w["name"]: w for w in s.walls}
    if set(walls) != {"lower_z", "upper_z"}:
        sys.exit(f"custom_shear.py: {a.sample}: expected the z walls lower_z and upper_z")
    h = walls["upper_z"]["position"] - walls["lower_z"]["position"]
    speed = a.gamma_dot * h
    glued = int(np.count_nonzero(s.glue >= 0))
    sigma = s.stress()
    p_start = np.trace(sigma) / 3
    print(f"custom_shear: {len(s)} spheres ({glued} glued), gap {h:.5g} m, p = {p_start:.4g} Pa, "
          f"gamma_amp {a.gamma_amp:g}, gamma_dot {a.gamma_dot:g} /s, dt {s.dt:g} s")

    direction, gamma, path, reversals = 1.0, 0.0, 0.0, 0
    s.set_wall("upper_z", velocity=(speed, 0.0, 0.0))
    rows = []
    while True:
        sigma = s.stress()
        p = np.trace(sigma) / 3
        rows.append([s.step, path / (4.0 * a.gamma_amp), gamma, -sigma[0, 2], p, 1.0 - p / p_start])
        if reversals >= 2 * a.cycles and abs(gamma) < 0.5 * speed * a.every * s.dt / h:
            break  # back at gamma = 0 after the last cycle
        # Reverse where the next chunk would pass the amplitude (the strain rule).
        if direction * gamma + speed * a.every * s.dt / h > a.gamma_amp:
            direction = -direction
            reversals += 1
            s.set_wall("upper_z", velocity=(direction * speed, 0.0, 0.0))
        s.advance(a.every)
        gamma += direction * speed * a.every * s.dt / h
        path += speed * a.every * s.dt / h

    os.makedirs(a.out, exist_ok=True)
    path = os.path.join(a.out, "custom_shear.csv")
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["step", "cycle", "gamma", "tau", "p", "r_u"])
        for r in rows:
            w.writerow([r[0]] + [f"{x:.10g}" for x in r[1:]])
    print(f"custom_shear: {a.cycles} cycles, {s.step - rows[0][0]} steps, r_u at the end {rows[-1][5]:.4f}; wrote {path}")

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    r = np.array(rows)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9, 4))
    ax1.plot(100 * r[:, 2], r[:, 3] / 1e3)
    ax1.set_xlabel("gamma %")
    ax1.set_ylabel("tau kPa")
    ax2.plot(r[:, 1], r[:, 5])
    ax2.set_xlabel("cycles (strain path / 4 gamma_amp)")
    ax2.set_ylabel("r_u = 1 - p / p_start")
    fig.suptitle(f"strain-controlled cyclic shear, gamma_amp = {a.gamma_amp:g}")
    fig.tight_layout()
    png = os.path.join(a.out, "custom_shear.png")
    fig.savefig(png, dpi=120)
    print(f"custom_shear: wrote {png}")


if __name__ == "__main__":
    try:
        main()
    except qs.Error as e:
        sys.exit(f"custom_shear.py: {e}")
