#!/usr/bin/env python3
"""Mutation fuzzing of every input quicksand reads.

Usage: fuzz.py QUICKSAND [--cases N] [--seed S] [--timeout SEC] [--work DIR] [--keep]

Makes small valid seeds (a scene, a case, a campaign file, a checkpoint written by
`quicksand run`, a LIGGGHTS data file written by `run --liggghts`), then N mutants of
them, and runs the command that reads each one:

  scene      `check`                 TOML mutations (values, lines, nesting, truncation)
  case       `prepare --dry-run`     the same
  campaign   `campaign --dry-run`    the same
  checkpoint `info`, `analyze`, `resume`
                                     byte flips and truncations (the whole-file hash
                                     must refuse them), and well-formed files with a
                                     re-stamped, valid hash but hostile content
                                     (h5py edits: NaN, inf, negative, huge, out-of-range
                                     values in datasets and protocol keys)
  data file  `import`                token mutations

Every run must end as a clear refusal or a valid run: an exit status below 128, within
the timeout, and none of the marks of a crash in its output (a sanitizer report,
std::bad_alloc, an uncaught exception). A failing mutant is kept under WORK/failures/
with the command and output, and the script exits 1. Reproducible: the same seed gives
the same mutants. ctest runs a bounded number (label fuzz); scripts/fuzz.sh runs for
hours.
"""
import argparse
import os
import random
import shutil
import struct
import subprocess
import sys
import tempfile

import h5py
import numpy as np

USER_BLOCK = 512
HASH_TAG = "quicksand-checkpoint-hash fnv1a64="
CRASH_MARKS = ("AddressSanitizer", "LeakSanitizer", "runtime error:", "std::bad_alloc", "terminate called",
               "Segmentation fault", "Aborted", "core dumped", "stack-overflow", "HDF5-DIAG")

SCENE = """\
[run]
dt = 1e-6
steps = 40
skin = 2e-4
gravity = [0.0, 0.0, -9.81]

[domain]
lo = [0.0, 0.0, 0.0]
hi = [0.01, 0.01, 0.02]
periodic = [true, true, false]

[[material]]
name = "sand"
density = 2650
youngs_modulus = 7e8
poisson_ratio = 0.25

[contact]
rolling = "epsd3"
restitution = 0.8
friction = 0.5
rolling_friction = 0.1
rolling_damping = 0.3

[[wall]]
name = "floor"
axis = "z"
side = "lower"
position = 0.0
material = "sand"

[[generate]]
count = 60
material = "sand"
radius_min = 0.0005
radius_max = 0.0008
region_lo = [0.0, 0.0, 0.001]
region_hi = [0.01, 0.01, 0.019]
seed = 3
velocity_max = 0.05

[output]
directory = "out"
thermo_every = 10
checkpoint_every = 20
"""

CASE = """\
[case]
name = "fz"
[sample]
count = 64
seed = 5
d_min = 0.11e-3
d_max = 0.3e-3
[run]
dt = 1e-8
[preparation]
protocol = "PA"
mu_1 = 0.2
[preparation.servo]
tolerance = 0.05
hold_steps = 200
[shear]
csr = 0.3
gamma_dot = 10.0
max_cycles = 4
"""

CAMPAIGN = """\
[campaign]
name = "fz"
csr = [0.3, 0.45]

[[sample]]
name = "A"
case = "case.toml"
"""

HOSTILE_NUMBERS = ["nan", "inf", "-inf", "-1", "0", "-0.0", "1e308", "1e-308", "1e400", "9223372036854775807",
                   "9223372036854775808", "-9223372036854775808", "4294967297", "2.5", "1e12", "\"x\"", "true",
                   "[]", "{}", "[1, 2]"]


def fnv1a(data):
    h = 0xcbf29ce484222325
    for b in data:
        h ^= b
        h = (h * 0x100000001b3) & 0xFFFFFFFFFFFFFFFF
    return h


def restamp(path):
    """The user block's hash line for the bytes as they now are (see the checkpoint format)."""
    with open(path, "r+b") as f:
        f.seek(USER_BLOCK)
        body = f.read()
        line = f"{HASH_TAG}{fnv1a(body):016x} bytes={len(body) + USER_BLOCK}\n".encode()
        f.seek(0)
        f.write(line + b"\0" * (USER_BLOCK - len(line)))


def mutate_toml(text, rng):
    lines = text.splitlines()
    kind = rng.randrange(8)
    if kind == 0:  # a value replaced by a hostile one
        idx = [i for i, l in enumerate(lines) if "=" in l and not l.lstrip().startswith("#")]
        i = rng.choice(idx)
        key = lines[i].split("=", 1)[0]
        lines[i] = f"{key}= {rng.choice(HOSTILE_NUMBERS)}"
    elif kind == 1:  # a line deleted
        del lines[rng.randrange(len(lines))]
    elif kind == 2:  # a line duplicated
        i = rng.randrange(len(lines))
        lines.insert(i, lines[i])
    elif kind == 3:  # deep nesting
        d = rng.choice([70, 1000, 10000])
        br = rng.choice(["[", "{a = "])
        close = "]" if br == "[" else "}"
        lines.append(f"deep = {br * d}1{close * d}")
    elif kind == 4:  # truncated
        return text[: rng.randrange(len(text))]
    elif kind == 5:  # a number scaled (a unit slip)
        idx = [i for i, l in enumerate(lines) if "=" in l and any(c.isdigit() for c in l.split("=", 1)[1])]
        i = rng.choice(idx)
        key, val = lines[i].split("=", 1)
        scale = rng.choice(["1e3", "1e-3", "1e6", "-1"])
        lines[i] = f"{key}= {val.strip()} * {scale}" if rng.random() < 0.2 else f"{key}= {scale}"
    elif kind == 6:  # a random byte
        b = bytearray(text.encode())
        b[rng.randrange(len(b))] = rng.randrange(256)
        return b.decode("utf-8", errors="replace")
    else:  # an unknown key or a table twice
        lines.insert(rng.randrange(len(lines) + 1), rng.choice(["bogus = 1", "[run]", "[[wall]]", "[domain]"]))
    return "\n".join(lines) + "\n"


DATASET_PICKS = [
    ("/particles/glue", [7, 100, -7, 127]), ("/particles/type", [5, -1, 100]),
    ("/particles/radius", [float("nan"), -1e-3, 0.0, float("inf"), 1e3]),
    ("/particles/mass", [float("nan"), -1.0, 0.0]), ("/particles/id", [-1, 2**40, 0]),
    ("/walls/axis", [3, -1, 100]), ("/walls/type", [9, -1]), ("/walls/position", [float("nan"), float("inf")]),
]


def forge_checkpoint(src, dst, rng):
    """A copy of src with one hostile edit and a valid, re-stamped hash."""
    shutil.copyfile(src, dst)
    with h5py.File(dst, "r+") as f:
        names = []
        f.visititems(lambda n, o: names.append(n) if isinstance(o, h5py.Dataset) else None)
        if rng.random() < 0.5:
            path, values = rng.choice(DATASET_PICKS)
            if path.lstrip("/") not in names:
                path = "/" + rng.choice(names)
                values = [float("nan"), -1, 2**31, 1e300]
        else:
            path = "/" + rng.choice(names)
            values = [float("nan"), float("inf"), -1, 0, 2**31, 1e300, -1e300]
        d = f[path]
        if d.size == 0 or d.dtype.kind not in "iuf":
            d.attrs["fuzz"] = 1  # a harmless edit: the file must still load
        else:
            a = d[()]
            flat = a.reshape(-1)
            v = rng.choice(values)
            with np.errstate(all="ignore"):
                try:
                    flat[rng.randrange(flat.size)] = np.array(v).astype(a.dtype)
                except (OverflowError, ValueError):
                    flat[rng.randrange(flat.size)] = 0
            d[...] = flat.reshape(a.shape)
    restamp(dst)
    return f"{path} edited"


def mutate_bytes(src, dst, rng):
    b = bytearray(open(src, "rb").read())
    if rng.random() < 0.5:
        for _ in range(rng.randint(1, 4)):
            b[rng.randrange(len(b))] ^= 1 << rng.randrange(8)
        what = "byte flips"
    else:
        b = b[: rng.randrange(len(b))]
        what = "truncated"
    open(dst, "wb").write(bytes(b))
    return what


def mutate_data(text, rng):
    toks = text.split(" ")
    i = rng.randrange(len(toks))
    toks[i] = rng.choice(["nan", "inf", "-1", "0", "1e400", "0.0014abc", "1.9", "1e3", "", "9223372036854775808",
                          "-0", "1e-300"])
    out = " ".join(toks)
    if rng.random() < 0.2:
        out = out[: rng.randrange(len(out))]
    return out


class Runner:
    def __init__(self, qs, work, timeout):
        self.qs, self.work, self.timeout = qs, work, timeout
        self.failures = []
        self.counts = {}

    def run(self, label, args, cwd, keep):
        try:
            p = subprocess.run([self.qs] + args, cwd=cwd, capture_output=True, timeout=self.timeout,
                               env=dict(os.environ, OMP_NUM_THREADS="1"))
            out = (p.stdout + p.stderr).decode(errors="replace")
            rc = p.returncode
        except subprocess.TimeoutExpired as e:
            out = ((e.stdout or b"") + (e.stderr or b"")).decode(errors="replace") + "\n[timeout]"
            rc = "timeout"
        bad = rc == "timeout" or rc < 0 or rc >= 128 or any(m in out for m in CRASH_MARKS)
        c = self.counts.setdefault(label, [0, 0, 0])  # runs, valid runs, clear refusals
        c[0] += 1
        if not bad:
            c[1 if rc == 0 else 2] += 1
        if bad:
            k = len(self.failures)
            dest = os.path.join(self.work, "failures", f"{k:03d}_{label}")
            os.makedirs(dest, exist_ok=True)
            for f in keep:
                if os.path.exists(f):
                    shutil.copy(f, dest)
            with open(os.path.join(dest, "report.txt"), "w") as f:
                f.write(f"command: {self.qs} {' '.join(args)}\ncwd: {cwd}\nexit: {rc}\n\n{out}")
            self.failures.append((label, args, rc, out[-600:]))
            print(f"FAIL {label}: exit {rc}: {' '.join(args)}\n{out[-600:]}", flush=True)


def make_seeds(r, work):
    seeds = os.path.join(work, "seeds")
    os.makedirs(seeds)
    open(os.path.join(seeds, "scene.toml"), "w").write(SCENE)
    open(os.path.join(seeds, "case.toml"), "w").write(CASE)
    open(os.path.join(seeds, "campaign.toml"), "w").write(CAMPAIGN)
    p = subprocess.run([r.qs, "run", "scene.toml", "--out", "run", "--liggghts", "-q"], cwd=seeds,
                       capture_output=True, timeout=300)
    if p.returncode != 0:
        sys.exit(f"fuzz.py: the seed run failed: {(p.stdout + p.stderr).decode()}")
    ck = os.path.join(seeds, "run", "checkpoint.h5")
    # A resumable seed: the same checkpoint with the run's last step moved on, re-stamped.
    resumable = os.path.join(seeds, "resumable.h5")
    shutil.copyfile(ck, resumable)
    with h5py.File(resumable, "r+") as f:
        keys = [k.decode() for k in f["protocol/keys"][()]]
        vals = [v.decode() for v in f["protocol/values"][()]]
        step = int(f.attrs["step"]) if "step" in f.attrs else 40
        vals[keys.index("steps")] = str(step + 30)
        dt = f["protocol/values"].dtype
        f["protocol/values"][...] = np.array([v.encode() for v in vals], dtype=dt)
    restamp(resumable)
    data = [os.path.join(seeds, "run", "liggghts", n) for n in os.listdir(os.path.join(seeds, "run", "liggghts"))
            if n.endswith(".data") or n.startswith("data")]
    if not data:
        sys.exit("fuzz.py: the seed run wrote no LIGGGHTS data file")
    return seeds, ck, resumable, data[0]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("quicksand")
    ap.add_argument("--cases", type=int, default=120)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--timeout", type=float, default=60)
    ap.add_argument("--work", default=None)
    ap.add_argument("--keep", action="store_true", help="keep the work folder")
    args = ap.parse_args()
    qs = os.path.abspath(args.quicksand)
    work = args.work or tempfile.mkdtemp(prefix="qs_fuzz_")
    os.makedirs(work, exist_ok=True)
    r = Runner(qs, work, args.timeout)
    seeds, ck, resumable, data = make_seeds(r, work)
    scene_text, case_text, camp_text = SCENE, CASE, CAMPAIGN
    data_text = open(data).read()
    rng = random.Random(args.seed)
    kinds = ["scene", "case", "campaign", "ck_bytes", "ck_forged", "resume_forged", "data"]
    for n in range(args.cases):
        kind = kinds[n % len(kinds)]
        d = os.path.join(work, f"m{n:05d}")
        os.makedirs(d)
        if kind == "scene":
            f = os.path.join(d, "scene.toml")
            open(f, "w").write(mutate_toml(scene_text, rng))
            r.run(kind, ["check", f], d, [f])
        elif kind == "case":
            f = os.path.join(d, "case.toml")
            open(f, "w").write(mutate_toml(case_text, rng))
            r.run(kind, ["prepare", f, "--dry-run", "--out", os.path.join(d, "out")], d, [f])
        elif kind == "campaign":
            open(os.path.join(d, "case.toml"), "w").write(case_text)
            f = os.path.join(d, "campaign.toml")
            open(f, "w").write(mutate_toml(camp_text, rng))
            r.run(kind, ["campaign", f, "--dry-run", "--out", os.path.join(d, "root")], d, [f])
        elif kind == "ck_bytes":
            f = os.path.join(d, "checkpoint.h5")
            mutate_bytes(ck, f, rng)
            r.run(kind, ["info", f], d, [f])
        elif kind == "ck_forged":
            f = os.path.join(d, "checkpoint.h5")
            forge_checkpoint(ck, f, rng)
            r.run(kind, ["info", f], d, [f])
            r.run(kind, ["analyze", f], d, [f])
        elif kind == "resume_forged":
            f = os.path.join(d, "checkpoint.h5")
            forge_checkpoint(resumable, f, rng)
            shutil.copy(os.path.join(seeds, "run", "thermo.csv"), d)
            r.run(kind, ["resume", d], d, [f])
        else:
            f = os.path.join(d, "in.data")
            open(f, "w").write(mutate_data(data_text, rng))
            r.run(kind, ["import", f, "--scene", os.path.join(seeds, "scene.toml"), "--out",
                         os.path.join(d, "imported.h5")], d, [f])
        if not r.failures and not args.keep:
            shutil.rmtree(d, ignore_errors=True)
    for k in kinds:
        c = r.counts.get(k, [0, 0, 0])
        print(f"{k:14s} {c[0]:5d} runs: {c[1]:5d} valid runs, {c[2]:5d} clear refusals")
    print(f"{len(r.failures)} failure(s) in {sum(c[0] for c in r.counts.values())} runs (seed {args.seed}); "
          f"work folder {work}")
    if not r.failures and not args.keep:
        shutil.rmtree(work, ignore_errors=True)
    return 1 if r.failures else 0


if __name__ == "__main__":
    sys.exit(main())
