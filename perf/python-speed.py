#!/usr/bin/python3
"""A Python loop of advance(K) against `quicksand run`, on the same state and steps.

Both start from one checkpoint (a 15625-sphere prepared sample, say) under the same
scene (`[run] from = CHECKPOINT`, the checkpoint's settings, thermo rows only at the
first and last step, no checkpoints), so both do the same steps; the CLI's time is its
wall time minus nothing (its start-up, thermo rows and final files are in it, which
favours Python slightly), Python's the wall time of the advance() loop alone plus
System.from_scene_text. Interleaved rounds (CLI, then each K), medians, and the ratio
Python / CLI per K. Run it on a quiet machine (pause campaigns first).

  PYTHONPATH=build/python /usr/bin/python3 perf/python-speed.py CHECKPOINT [--steps 2000] [--rounds 3]

Writes perf/results/python-speed.json.
"""
import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(ROOT, "build", "python"))
import quicksand as qs  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("checkpoint")
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--k", default="100,1000", help="comma-separated K of advance(K) (default %(default)s)")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--dt-fraction", type=float, default=0.5,
                    help="[run] dt_fraction of the scene: the checkpoint's (default %(default)s, the fast preset's)")
    ap.add_argument("--quicksand", default=os.path.join(ROOT, "build", "quicksand"))
    ap.add_argument("--json", default=os.path.join(HERE, "results", "python-speed.json"))
    a = ap.parse_args()
    ks = [int(k) for k in a.k.split(",")]
    if a.steps < 1 or a.rounds < 1 or any(k < 1 or a.steps % k for k in ks):
        sys.exit("python-speed.py: --steps, --rounds >= 1, and every K must divide --steps")
    ck = os.path.abspath(a.checkpoint)
    work = tempfile.mkdtemp(prefix="qs-python-speed-")
    scene = os.path.join(work, "scene.toml")
    probe = qs.System.from_checkpoint(ck)  # its dt and skin, so that the scene changes nothing
    text = (f'[run]\nfrom = "{ck}"\nsteps = {a.steps}\ndt = {probe.dt!r}\nskin = {probe.skin!r}\n'
            f'dt_fraction = {a.dt_fraction!r}\n'
            f'[output]\ndirectory = "{work}/cli"\nthermo_every = 0\ncheckpoint_minutes = 0\n')
    open(scene, "w").write(text)
    qs.set_threads(a.threads)
    times = {"cli": [], **{f"python_k{k}": [] for k in ks}}
    for r in range(a.rounds):
        t0 = time.perf_counter()
        subprocess.run([a.quicksand, "run", scene, "-q", "-t", str(a.threads)], check=True)
        times["cli"].append(time.perf_counter() - t0)
        subprocess.run(["rm", "-rf", os.path.join(work, "cli")], check=True)
        for k in ks:
            t0 = time.perf_counter()
            s = qs.System.from_scene_text(text, name=scene)
            for _ in range(a.steps // k):
                s.advance(k)
            times[f"python_k{k}"].append(time.perf_counter() - t0)
            del s
        print(f"round {r + 1}/{a.rounds}: " + ", ".join(f"{n} {v[-1]:.2f} s" for n, v in times.items()), flush=True)
    med = {n: statistics.median(v) for n, v in times.items()}
    res = {"what": "wall seconds of `quicksand run` and of a Python advance(K) loop over the same steps from the "
                   "same checkpoint; medians of interleaved rounds; ratio = Python / CLI",
           "machine": platform.processor() or platform.machine(),
           "version": subprocess.run([a.quicksand, "--version"], capture_output=True, text=True).stdout.strip(),
           "checkpoint": ck, "particles": len(probe), "steps": a.steps,
           "threads": a.threads, "rounds": a.rounds, "times": times, "median": med,
           "ratio": {n: med[n] / med["cli"] for n in med if n != "cli"}}
    os.makedirs(os.path.dirname(a.json), exist_ok=True)
    json.dump(res, open(a.json, "w"), indent=1)
    for n, v in res["ratio"].items():
        print(f"{n}: {med[n]:.3f} s against the CLI's {med['cli']:.3f} s: ratio {v:.3f}")
    print(f"wrote {a.json}")


if __name__ == "__main__":
    main()
