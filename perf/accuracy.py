#!/usr/bin/python3
"""Run time against error: one acceleration at a time, and some together.

Reference: cyclic simple shear at the paper's settings (dt = 2e-9 s, gamma_dot = 1 /s)
of a small loose PA sample at a CSR that liquefies within a few cycles. Every other
shear point starts from the same prepared checkpoint and changes only [shear] keys
(dt, gamma_dot, skin), so its error is the error of the acceleration alone. Samples of
other seeds, sheared at one accelerated setting, give the sample-to-sample scatter the
errors are compared with. Preparation points vary the mass (density) scaling with the
time step scaled by sqrt(scale) (the same fraction of the scaled Rayleigh limit) and
compare e0, z_m0, a_c0 of the prepared sample with density scale 1 at dt = 2e-9 s.

Resumable: every point has its folder under --work; a finished point holds
point.json and is not rerun; an interrupted shear test continues from its
checkpoint.h5 (`quicksand resume`), its wall-clock time summed over the attempts.
Writes perf/results/accuracy.json and perf/results/accuracy.png.

  /usr/bin/python3 perf/accuracy.py             # everything (about 1 h on 2 idle cores)
  /usr/bin/python3 perf/accuracy.py --only shear --jobs 2
  /usr/bin/python3 perf/accuracy.py --report    # JSON and plot from what is done

Cost is the CPU time (user + system) of each one-thread run, from wait4(): on a shared
machine it is far steadier than wall-clock time, which is recorded too.
(Debian's /usr/bin/python3: h5py and matplotlib come from its packages.)
"""
import argparse
import concurrent.futures as cf
import json
import math
import os
import platform
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
PAPER_DT = 2e-9

BASE = """# accuracy study sample (perf/accuracy.py): the demo's loose PA sample
[case]
name = "acc-s{seed}"

[sample]
count = {count}
seed = {seed}

[run]
dt = {prep_dt}
dt_fraction = 1.0

[preparation]
protocol = "PA"
mu_1 = 0.4
stage1_wall_velocity = 0.5
density_scale = {density}

[preparation.servo]
max_strain_rate = 20.0
gain = 10.0
tolerance = 0.02
quiet_ratio = 1e-3
hold_steps = 5000
{servo_extra}
[shear]
csr = {csr}
gamma_dot = {gamma_dot}
dt = {dt}
skin = {skin}
record_interval = {record}
control_interval = 10
cycles_after_liquefaction = 0
glue_thickness = 0.6
max_cycles = 20

[output]
directory = "unused"
checkpoint_minutes = 3
"""


def shear_points(args):
    """(name, seed, dt multiple of 2e-9, gamma_dot, skin factor of the default)."""
    pts = [("reference", 1, 1, 1.0, 1.0)]
    for m in (2, 4, 8, 16, 32):
        pts.append((f"dt{m}x", 1, m, 1.0, 1.0))
    for g in (3, 10, 30, 100):
        pts.append((f"rate{g}", 1, 1, float(g), 1.0))
    for m, g in ((4, 3), (8, 3), (16, 3), (4, 10), (8, 10), (16, 10), (8, 30), (16, 30), (16, 100), (32, 100)):
        pts.append((f"dt{m}x-rate{g}", 1, m, float(g), 1.0))
    for k in (0.5, 2.0):
        pts.append((f"dt8x-rate10-skin{k:g}", 1, 8, 10.0, k))
    # Other samples: the scatter at fixed settings, and the presets' error on each sample.
    for s in range(2, 2 + args.seeds - 1):
        pts.append((f"reference-seed{s}", s, 1, 1.0, 1.0))
        for m, g in ((8, 10), (4, 3), (8, 3), (16, 3)):
            pts.append((f"dt{m}x-rate{g}-seed{s}", s, m, float(g), 1.0))
        for m in (8, 16):
            pts.append((f"dt{m}x-seed{s}", s, m, 1.0, 1.0))
    return pts


def prep_points(args):
    """(name, density scale, dt). The samples (sample-s<k>: density 1, --prep-dt) are points too;
    prep-paper (density 1, dt = 2e-9 s) is the reference, run last (it costs about five samples);
    the density points scale --prep-dt by sqrt(scale): the same fraction of the scaled Rayleigh limit."""
    pts = [(f"prep-rho{r:g}", r, args.prep_dt * math.sqrt(r)) for r in (10.0, 100.0, 1000.0)]
    return pts + [("prep-paper", 1.0, PAPER_DT)]


def write_case(path, **kw):
    with open(path, "w") as f:
        f.write(BASE.format(**kw))


def run(cmd, log):
    """Runs cmd; returns (status, (wall seconds, CPU seconds of the child))."""
    t0 = time.monotonic()
    with open(log, "a") as f:
        f.write("$ " + " ".join(cmd) + "\n")
        f.flush()
        p = subprocess.Popen(cmd, stdout=f, stderr=subprocess.STDOUT)
        _, status, ru = os.wait4(p.pid, 0)
        p.returncode = os.waitstatus_to_exitcode(status)
    return p.returncode, (time.monotonic() - t0, ru.ru_utime + ru.ru_stime)


def add_elapsed(folder, times):
    """Sums wall and CPU seconds over the attempts of a point; returns (wall, cpu)."""
    p = os.path.join(folder, "elapsed.json")
    prev = json.load(open(p)) if os.path.exists(p) else {"wall": 0.0, "cpu": 0.0}
    now = {"wall": prev["wall"] + times[0], "cpu": prev["cpu"] + times[1]}
    json.dump(now, open(p, "w"))
    return now["wall"], now["cpu"]


def run_preparation(qs, case, folder):
    """Prepares `case` into folder/out, or resumes an interrupted preparation there; returns (status,
    wall seconds, CPU seconds, both summed over the attempts, log path)."""
    out = os.path.join(folder, "out")
    log = os.path.join(folder, "log.txt")
    if os.path.exists(os.path.join(out, "checkpoint.h5")) and not os.path.exists(os.path.join(out, "prepared.h5")):
        rc, el = run([qs, "resume", out, "--threads", "1"], log)
    else:
        rc, el = run([qs, "prepare", case, "--out", out, "--threads", "1", "--quiet"], log)
    wall, cpu = add_elapsed(folder, el)
    return rc, wall, cpu, log


def wait_points(futures):
    """Prints each point as it finishes; a failed point does not stop the others."""
    for f in cf.as_completed(futures):
        try:
            r = f.result()
            print(f"done: {r['name']} ({r['cpu_seconds']:.0f} s CPU, status {r.get('status', 0)})", flush=True)
        except Exception as e:
            print(f"point failed: {e}", flush=True)


def analyze(qs, target):
    out = subprocess.run([qs, "analyze", target, "--json"], capture_output=True, text=True)
    if out.returncode != 0:
        raise RuntimeError(out.stderr.strip())
    return json.loads(out.stdout)


def prepare(args, folder, seed, density, prep_dt):
    """Prepares (or resumes, or finds finished) a sample; returns its point record."""
    os.makedirs(folder, exist_ok=True)
    done = os.path.join(folder, "point.json")
    if os.path.exists(done):
        return json.load(open(done))
    case = os.path.join(folder, "case.toml")
    # Unscaled samples keep the servo's max_steps default (the samples' case is the shear points'
    # case); mass-scaled points stop a stage after --prep-max-steps (a heavy sample may never get quiet).
    extra = "" if density == 1.0 else f"max_steps = {args.prep_max_steps}\n"
    write_case(case, seed=seed, count=args.count, prep_dt=f"{prep_dt:.6g}", density=f"{density:g}", csr=args.csr,
               gamma_dot=1.0, dt=0, skin=0, record=500, servo_extra=extra)
    out = os.path.join(folder, "out")
    rc, wall, cpu, log = run_preparation(args.quicksand, case, folder)
    if rc != 0:
        last = open(log).read().strip().splitlines()[-1] if os.path.exists(log) else ""
        if os.path.basename(folder).startswith("sample-"):
            raise RuntimeError(f"prepare failed (status {rc}), see {log}: {last}")
        rec = {"name": os.path.basename(folder), "kind": "preparation", "seed": seed, "density_scale": density,
               "dt": prep_dt, "wall_seconds": wall, "cpu_seconds": cpu, "status": rc, "error": last}
        json.dump(rec, open(done, "w"), indent=1)
        return rec
    s = analyze(args.quicksand, os.path.join(out, "prepared.h5"))
    rec = {"name": os.path.basename(folder), "kind": "preparation", "seed": seed, "density_scale": density,
           "dt": prep_dt, "wall_seconds": wall, "cpu_seconds": cpu, "steps": s["step"], "steps_per_second": s["step"] / cpu,
           "status": 0, "e0": s["e"], "z_m0": s["z_m"], "a_c0": s["a_c"], "p0": s["p"], "checkpoint": os.path.join(out, "prepared.h5")}
    json.dump(rec, open(done, "w"), indent=1)
    return rec


def shear(args, folder, sample, seed, mult, gamma_dot, skin_factor):
    os.makedirs(folder, exist_ok=True)
    done = os.path.join(folder, "point.json")
    if os.path.exists(done):
        return json.load(open(done))
    dt = PAPER_DT * mult
    # Rows every 2e-5 of strain (at least every 10 steps), so every point samples its curve alike.
    record = max(10, int(round(2e-5 / (gamma_dot * dt) / 10)) * 10)
    r_min = 0.5 * (0.11e-3 + 0.33e-3 * 0.5 / args.classes)  # smallest F65 class midpoint radius
    skin = skin_factor * 0.5 * r_min if skin_factor != 1.0 else 0
    case = os.path.join(folder, "case.toml")
    # The case must equal the sample's except in [shear] and [output]; only the sample's case text is reused.
    write_case(case, seed=seed, count=args.count, prep_dt=f"{args.prep_dt:.6g}", density="1", csr=args.csr,
               gamma_dot=gamma_dot, dt=f"{dt:.6g}", skin=f"{skin:.6g}", record=record, servo_extra="")
    out = os.path.join(folder, "out")
    log = os.path.join(folder, "log.txt")
    if os.path.exists(os.path.join(out, "checkpoint.h5")) and not os.path.exists(os.path.join(out, "series.h5")):
        rc, el = run([args.quicksand, "resume", out, "--threads", "1"], log)
    else:
        rc, el = run([args.quicksand, "shear", case, "--from", sample, "--out", out, "--threads", "1", "--quiet"], log)
    wall, cpu = add_elapsed(folder, el)
    rec = {"name": os.path.basename(folder), "kind": "shear", "seed": seed, "dt": dt, "dt_multiple": mult,
           "gamma_dot": gamma_dot, "skin_factor": skin_factor, "wall_seconds": wall, "cpu_seconds": cpu, "status": rc}
    if rc != 0:
        rec["error"] = open(log).read().strip().splitlines()[-1] if os.path.exists(log) else "failed"
        json.dump(rec, open(done, "w"), indent=1)
        return rec
    a = analyze(args.quicksand, out)
    import h5py  # only here: the study's runs need no Python modules
    with h5py.File(os.path.join(out, "series.h5"), "r") as f:
        g = f["series"]
        steps = int(g["step"][-1] - g["step"][0])
        rec["curve_cycle"] = [float(x) for x in g["cycle"][:]]
        rec["curve_ru"] = [float(x) for x in g["r_u"][:]]
        rec["curve_gamma"] = [float(x) for x in g["gamma"][:]]
    rec["p0"] = a["p0"]
    rec.update({"steps": steps, "steps_per_second": steps / cpu, "n_il": a["initial_liquefaction"]["n_il"],
                "liquefied": a["initial_liquefaction"]["reached"], "peaks": a["peaks"],
                "instability": a["instability"]["found"]})
    # Inertial number at the reference stress: I = gamma_dot d50 sqrt(rho / p0).
    rec["inertial_number"] = gamma_dot * 0.2144e-3 * math.sqrt(2650.0 / rec["p0"])
    json.dump(rec, open(done, "w"), indent=1)
    return rec


def interp(x, xs, ys):
    if x <= xs[0]:
        return ys[0]
    for k in range(1, len(xs)):
        if xs[k] >= x:
            t = (x - xs[k - 1]) / (xs[k] - xs[k - 1]) if xs[k] > xs[k - 1] else 0.0
            return ys[k - 1] + t * (ys[k] - ys[k - 1])
    return ys[-1]


def strain_path(p):
    """Accumulated |d gamma| from the start to initial liquefaction (the run stops there; a row is
    written at every reversal, so the sum is exact). Unlike N_IL it does not saturate in the last,
    unfinished quarter (whose amplitude is unknown: the counter clamps N there at the quarter mark)."""
    g = p["curve_gamma"]
    return sum(abs(g[k] - g[k - 1]) for k in range(1, len(g)))


def errors(ref, p):
    """Errors of point p against the reference: N_IL (relative), r_u(N) (RMS over N in [0, min N_IL]),
    peak |gamma| per completed cycle before liquefaction (largest relative difference)."""
    if p.get("status", 0) != 0 or not p.get("liquefied") or not ref.get("liquefied"):
        return {}
    e = {"n_il_rel": (p["n_il"] - ref["n_il"]) / ref["n_il"],
         "strain_path_rel": (strain_path(p) - strain_path(ref)) / strain_path(ref)}
    top = min(p["n_il"], ref["n_il"])
    grid = [top * k / 200 for k in range(201)]
    d = [interp(n, p["curve_cycle"], p["curve_ru"]) - interp(n, ref["curve_cycle"], ref["curve_ru"]) for n in grid]
    e["ru_rms"] = math.sqrt(sum(x * x for x in d) / len(d))
    rp = {q["cycle"]: max(abs(q["gamma_max"]), abs(q["gamma_min"])) for q in ref["peaks"]}
    worst = 0.0
    for q in p["peaks"]:
        c = q["cycle"]
        if c in rp and c + 1 <= top and rp[c] > 0:
            worst = max(worst, abs(max(abs(q["gamma_max"]), abs(q["gamma_min"])) - rp[c]) / rp[c])
    e["peak_gamma_rel"] = worst
    return e


def report(args, prep, shear_recs):
    ref = next((r for r in shear_recs if r["name"] == "reference"), None)
    pref = next((r for r in prep if r["name"] == "prep-paper" and r.get("status", 0) == 0), None) or \
        next((r for r in prep if r["name"] == "sample-s1"), None)
    points = []
    for r in shear_recs:
        q = {k: v for k, v in r.items() if not k.startswith("curve_")}
        if r.get("status") == 0 and r.get("liquefied"):
            q["strain_path_il"] = strain_path(r)
        # Against the reference of the same sample (seed): the acceleration's error alone.
        own = ref if r["seed"] == 1 else next((x for x in shear_recs if x["name"] == f"reference-seed{r['seed']}"), None)
        if own and own.get("status") == 0 and r.get("status") == 0:
            q["speedup"] = own["cpu_seconds"] / r["cpu_seconds"]
            q["step_ratio"] = own["steps"] / r["steps"]
            q["errors"] = errors(own, r)
            q["errors_against"] = own["name"]
        points.append(q)
    for r in prep:
        q = dict(r)
        if pref and r.get("status", 0) == 0:
            q["speedup"] = pref["cpu_seconds"] / r["cpu_seconds"]
            q["errors"] = {k: r[k] - pref[k] for k in ("e0", "z_m0", "a_c0")}
            q["errors_against"] = pref["name"]
        points.append(q)
    # Sample-to-sample scatter at the same settings (the seed points and seed 1).
    scatter = {}
    for setting in ("reference", "dt8x", "dt16x", "dt8x-rate10", "dt4x-rate3", "dt8x-rate3", "dt16x-rate3"):
        vals = [r["n_il"] for r in shear_recs if r.get("liquefied") and
                (r["name"] == setting or r["name"].startswith(setting + "-seed"))]
        if len(vals) >= 2:
            m = sum(vals) / len(vals)
            sd = math.sqrt(sum((v - m) ** 2 for v in vals) / (len(vals) - 1))
            scatter[setting] = {"n_il": vals, "mean": m, "sd": sd, "cv": sd / m}
    samples = [r for r in prep if r["name"].startswith("sample-") and r.get("status", 0) == 0]
    if len(samples) >= 2:
        for k in ("e0", "z_m0", "a_c0"):
            vals = [r[k] for r in samples]
            m = sum(vals) / len(vals)
            scatter[f"sample_{k}"] = {"values": vals, "mean": m,
                                      "sd": math.sqrt(sum((v - m) ** 2 for v in vals) / (len(vals) - 1))}
    cpu = ""
    try:
        cpu = next(l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name"))
    except (OSError, StopIteration):
        pass
    res = {"what": "quicksand accuracy vs cost, perf/accuracy.py", "count": args.count, "csr": args.csr,
           "paper_dt": PAPER_DT, "reference": {k: v for k, v in (ref or {}).items() if not k.startswith("curve_")},
           "scatter": scatter, "points": points, "cpu": cpu, "host": platform.node(),
           "date": time.strftime("%Y-%m-%d %H:%M")}
    os.makedirs(os.path.dirname(args.json), exist_ok=True)
    json.dump(res, open(args.json, "w"), indent=1)
    print(f"wrote {args.json}")
    print(f"{'point':28s} {'cpu s':>8s} {'steps/s':>9s} {'speed-up':>8s} {'N_IL':>7s} {'dN_IL %':>8s} {'dS_IL %':>8s} {'r_u rms':>8s} {'peak g %':>8s} {'I':>8s}")
    for q in points:
        if q["kind"] != "shear":
            continue
        e = q.get("errors", {})
        f = lambda v, s: (s % v) if isinstance(v, (int, float)) else "-"
        print(f"{q['name']:28s} {q['cpu_seconds']:8.1f} {q.get('steps_per_second', 0):9.0f} {f(q.get('speedup'), '%8.2f'):>8s} "
              f"{f(q.get('n_il'), '%7.3f'):>7s} {f(100 * e['n_il_rel'] if 'n_il_rel' in e else None, '%8.1f'):>8s} "
              f"{f(100 * e['strain_path_rel'] if 'strain_path_rel' in e else None, '%8.1f'):>8s} "
              f"{f(e.get('ru_rms'), '%8.4f'):>8s} {f(100 * e['peak_gamma_rel'] if 'peak_gamma_rel' in e else None, '%8.1f'):>8s} "
              f"{f(q.get('inertial_number'), '%8.1e'):>8s}" + (f"  FAILED: {q.get('error', '')}" if q.get("status") else ""))
    for q in points:
        if q["kind"] == "preparation":
            e = q.get("errors", {})
            if q.get("status", 0) != 0:
                print(f"{q['name']:28s} {q['cpu_seconds']:8.1f}  FAILED: {q.get('error', '')}")
                continue
            print(f"{q['name']:28s} {q['cpu_seconds']:8.1f} {q['steps_per_second']:9.0f} {q.get('speedup', 0):8.2f} "
                  f"e0 {q['e0']:.4f} z_m0 {q['z_m0']:.3f} a_c0 {q['a_c0']:.4f}" +
                  (f"  (d: {e['e0']:+.4f} {e['z_m0']:+.3f} {e['a_c0']:+.4f})" if e else ""))
    for k, v in scatter.items():
        print(f"scatter {k}: " + json.dumps(v))
    plot(args, res)


def plot(args, res):
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib missing: no plot")
        return
    sh = [q for q in res["points"] if q["kind"] == "shear" and q.get("errors") and not q["name"].startswith("reference")]
    if not sh:
        return
    fig, ax = plt.subplots(1, 2, figsize=(12, 5))
    colour = {1: "C0", 2: "C1", 3: "C2"}
    for q in sh:
        x, y = q["speedup"], max(100 * abs(q["errors"]["n_il_rel"]), 0.05)
        mk = "o" if q["gamma_dot"] == 1 else ("s" if q["dt_multiple"] == 1 else "^")
        c = colour.get(q["seed"], "k")
        ax[0].scatter(x, y, marker=mk, c=c)
        if q["seed"] == 1:
            ax[0].annotate(q["name"].replace("-", " "), (x, y), fontsize=6, xytext=(3, 2), textcoords="offset points",
                           rotation=30)
        ax[1].scatter(x, max(q["errors"]["ru_rms"], 1e-4), marker=mk, c=c)
    sc = res["scatter"].get("reference")
    if sc:
        ax[0].axhline(100 * sc["cv"], ls="--", c="gray", lw=1, label=f"sample-to-sample CV of N_IL ({100 * sc['cv']:.0f}%)")
    ax[0].axhline(10, ls=":", c="r", lw=1, label="10% bar")
    ax[0].axvline(5, ls=":", c="r", lw=1)
    for a in ax:
        a.set_xscale("log")
        a.set_yscale("log")
        a.set_xlabel("speed-up over the paper settings (CPU time)")
    ax[0].set_ylabel("|N_IL error| (%)")
    ax[1].set_ylabel("RMS error of r_u(N)")
    ax[0].legend(fontsize=8)
    ax[0].set_title("o dt only, s rate only, ^ both; seed 1 blue, 2 orange, 3 green", fontsize=9)
    ax[1].set_title("0.05% / 1e-4 plotted = exact", fontsize=9)
    fig.suptitle(f"accuracy vs cost: {res['count']} spheres, CSR {res['csr']} (reference dt 2e-9 s, 1 /s)")
    fig.tight_layout()
    fig.savefig(args.png, dpi=120)
    print(f"wrote {args.png}")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quicksand", default=os.path.join(ROOT, "build", "quicksand"))
    ap.add_argument("--work", default=os.path.join(HERE, "results", "accuracy-work"))
    ap.add_argument("--json", default=os.path.join(HERE, "results", "accuracy.json"))
    ap.add_argument("--png", default=os.path.join(HERE, "results", "accuracy.png"))
    ap.add_argument("--count", type=int, default=1000)
    ap.add_argument("--classes", type=int, default=10)
    ap.add_argument("--csr", type=float, default=0.12)
    ap.add_argument("--prep-dt", type=float, default=1e-8, help="time step of the shear samples' preparation")
    ap.add_argument("--prep-max-steps", type=int, default=2000000,
                    help="mass-scaled preparation points: steps per stage before the stage gives up")
    ap.add_argument("--seeds", type=int, default=3, help="samples for the scatter (seed 1 is the reference's)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--only", choices=["shear", "prep"], default=None)
    ap.add_argument("--points", default="", help="comma-separated point names to run (default: all)")
    ap.add_argument("--report", action="store_true", help="only collect the finished points")
    args = ap.parse_args()
    os.makedirs(args.work, exist_ok=True)
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

    def collect(kind):
        out = []
        for d in sorted(os.listdir(args.work)):
            p = os.path.join(args.work, d, "point.json")
            if os.path.exists(p):
                r = json.load(open(p))
                if r["kind"] == kind:
                    out.append(r)
        return out

    if not args.report:
        with cf.ThreadPoolExecutor(max_workers=args.jobs) as pool:
            futs = []
            samples = {}
            if args.only != "prep":
                for s in range(1, args.seeds + 1):
                    samples[s] = pool.submit(prepare, args, os.path.join(args.work, f"sample-s{s}"), s, 1.0, args.prep_dt)
            # The long shear points first (the pool takes them in order), the preparation study after.
            pts = shear_points(args) if args.only != "prep" else []
            pts.sort(key=lambda p: p[2] * p[3])
            if args.points:
                keep = set(args.points.split(","))
                pts = [p for p in pts if p[0] in keep]

            def shear_after(p):
                name, seed, mult, g, k = p
                rec = samples[seed].result()
                return shear(args, os.path.join(args.work, name), rec["checkpoint"], seed, mult, g, k)

            preps = prep_points(args) if args.only != "shear" else []
            if args.points:
                preps = [p for p in preps if p[0] in keep]
            # The preparation at dt = 2e-9 s costs about 5 samples: it goes right after the two longest shears.
            for k, p in enumerate(pts):
                futs.append(pool.submit(shear_after, p))
                if k == 1:  # the cheap density points early, beside the longest shears
                    for name, rho, dt in preps[:-1]:
                        futs.append(pool.submit(prepare, args, os.path.join(args.work, name), 1, rho, dt))
                    preps = preps[-1:]
            for name, rho, dt in preps:
                futs.append(pool.submit(prepare, args, os.path.join(args.work, name), 1, rho, dt))
            wait_points(futs)
    report(args, collect("preparation"), collect("shear"))


if __name__ == "__main__":
    main()
