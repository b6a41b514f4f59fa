#!/usr/bin/python3
"""Preparation cost against its error: variants of the preparation, each on several seeds.

Every point prepares one sample (a case of the study, by default PA-D of Table 2 at
--count spheres) with one variant of the open choices and accelerations (time step,
stage-1 wall speed, servo law and gains, stage-end criteria, rolling resistance in the
low-friction stages) and records its CPU time and the measures of the prepared sample:
e0 over the box between the walls and in a core away from the wall zones, z_m0, a_c0, p.
The seeds of one variant give the sample-to-sample scatter; a variant's error is the
difference of its seed means from the reference variant's, compared with that scatter.

Resumable: every point has its folder under --work; a finished point holds point.json and
is not rerun; an interrupted preparation continues from its checkpoint.h5.
Writes perf/results/preparation.json.

  /usr/bin/python3 perf/preparation.py --variants fast,default --seeds 1,2,3 --jobs 2
  /usr/bin/python3 perf/preparation.py --report        # JSON and table from what is done
  /usr/bin/python3 perf/preparation.py --list          # the variants and what they set

Cost is the CPU time (user + system) of each one-thread run, from wait4().
"""
import argparse
import concurrent.futures as cf
import json
import math
import os
import platform
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
from accuracy import analyze, run_preparation, wait_points  # noqa: E402  (one copy of the run helpers)

# Variants: lines per section of the case file. Every key a variant depends on is
# written out (no preset), so a later change of a preset's values does not change what
# a variant measures; the case text of every point is in its point.json.


def variant(dt, stage1_velocity, gain, loaded_gain=0.0, free_rate=0.0, preparation=(), servo=(), material=(), pc=()):
    return {"material": list(material), "run": [f"dt = {dt:g}", "dt_fraction = 0.5"], "pc": list(pc),
            "preparation": [f"stage1_wall_velocity = {stage1_velocity:g}"] + list(preparation),
            "servo": [f"gain = {gain:g}", f"loaded_gain = {loaded_gain:g}", f"free_rate = {free_rate:g}"] + list(servo)}


VARIANTS = {
    # The fast preset's preparation before this study: dt 1e-8 s and the servo defaults.
    "fast": variant(1e-8, 0.25, 1.0),
    "dt32": variant(3.2e-8, 0.25, 1.0),
    "dt32-v1": variant(3.2e-8, 1.0, 1.0),
    "dt32-v1-g3": variant(3.2e-8, 1.0, 3.0),
    "dt32-v1-g3-f50": variant(3.2e-8, 1.0, 3.0, free_rate=50.0),
    # Stage 2 as before (gain 1, no gas rate), the loaded stages 3-5 at gain 3: the fast
    # and fastest presets' preparation since this study.
    "dt32-v1-lg3": variant(3.2e-8, 1.0, 1.0, loaded_gain=3.0),
    # Open choices of the paper (fidelity, not speed), on the fast presets' preparation:
    "lg3-mur0": variant(3.2e-8, 1.0, 1.0, loaded_gain=3.0, preparation=["mu_r_1 = 0.0"]),
    "lg3-kr5": variant(3.2e-8, 1.0, 1.0, loaded_gain=3.0, material=["rolling_stiffness = 5.0"]),
    "lg3-eta0": variant(3.2e-8, 1.0, 1.0, loaded_gain=3.0, material=["rolling_damping = 0.0"]),
    # A frictionless packing (PA-mu0, the paper's e_min) creeps under the servo and keeps
    # Ek/Ee near 5e-3 at 10 kPa: quiet at 1e-2 instead of 1e-4.
    "lg3-quiet2": variant(3.2e-8, 1.0, 1.0, loaded_gain=3.0, servo=["quiet_ratio = 1e-2"]),
    # ... and on dt32-v1-g3-f50:
    "cand-mur0": variant(3.2e-8, 1.0, 3.0, free_rate=50.0, preparation=["mu_r_1 = 0.0"]),
    "cand-r3": variant(3.2e-8, 1.0, 3.0, free_rate=50.0, servo=["max_strain_rate = 3.0"]),
    # PC's velocity injections: stage 2 may end only after `kicks` of them (10 by default;
    # the paper gives v1 and the interval, not how many). PC cases only.
    "lg3-pc-k30": variant(3.2e-8, 1.0, 1.0, loaded_gain=3.0, pc=["kicks = 30"]),
    "lg3-pc-k100": variant(3.2e-8, 1.0, 1.0, loaded_gain=3.0, pc=["kicks = 100"]),
    "lg3-pc-k300": variant(3.2e-8, 1.0, 1.0, loaded_gain=3.0, pc=["kicks = 300"]),
}

TEMPLATE = """# perf/preparation.py point {name}: case {case} at {count} spheres, seed {seed}
[case]
name = "{name}"
{case_lines}
[material]
{material_lines}
[sample]
count = {count}
seed = {seed}

[run]
{engine_lines}
[preparation]
protocol = "{protocol}"
mu_1 = {mu_1}
{preparation_lines}
[preparation.servo]
{servo_lines}
[output]
directory = "unused"
checkpoint_minutes = 5
"""

CASES = {  # protocol, mu_1 and protocol keys of the Table 2 cases (examples/paper/)
    "PA-D": ("PA", 0.1, []), "PA-M": ("PA", 0.2, []), "PA-L": ("PA", 0.4, []),
    "PB-D": ("PB", 0.1, []), "PB-M": ("PB", 0.2, []), "PB-L": ("PB", 0.4, []),
    "PC-D": ("PC", 0.4, ["[preparation.pc]", "v1 = 0.13"]),
    "PC-M": ("PC", 0.4, ["[preparation.pc]", "v1 = 0.07"]),
    "PC-L": ("PC", 0.45, ["[preparation.pc]", "v1 = 0.03"]),
    "PA-mu0": ("PA", 0.0, []), "PA-mu05": ("PA", 0.5, []),  # e_min, e_max of the material
}


def case_text(variant, case, count, seed, name):
    v = VARIANTS[variant]
    protocol, mu_1, pkeys = CASES[case]
    lines = lambda k: "".join(x + "\n" for x in v.get(k, []))
    text = TEMPLATE.format(name=name, case=case, count=count, seed=seed, protocol=protocol, mu_1=mu_1,
                           case_lines=lines("case"), material_lines=lines("material"), engine_lines=lines("run"),
                           preparation_lines=lines("preparation"), servo_lines=lines("servo"))
    if pkeys:  # a protocol subtable goes after [preparation.servo], before [output]
        text = text.replace("[output]", "\n".join(pkeys + v.get("pc", [])) + "\n\n[output]")
    return text


def measures(qs, checkpoint):
    s = analyze(qs, checkpoint)
    keep = {"step": s["step"], "e0": s["e"], "z_m0": s["z_m"], "a_c0": s["a_c"], "p0": s["p"]}
    for k in ("e_core", "z_m_core", "a_c_core", "q", "sigma_ratio"):
        if k in s:
            keep[k + ("0" if not k.endswith("0") else "")] = s[k]
    return keep


def prepare(args, variant, case, seed):
    name = f"{case}-{variant}-s{seed}"
    folder = os.path.join(args.work, name)
    os.makedirs(folder, exist_ok=True)
    done = os.path.join(folder, "point.json")
    if os.path.exists(done):
        return json.load(open(done))
    text = case_text(variant, case, args.count, seed, name)
    cpath = os.path.join(folder, "case.toml")
    open(cpath, "w").write(text)
    out = os.path.join(folder, "out")
    rc, wall, cpu, log = run_preparation(args.quicksand, cpath, folder)
    rec = {"name": name, "variant": variant, "case": case, "seed": seed, "count": args.count,
           "wall_seconds": wall, "cpu_seconds": cpu, "status": rc, "case_text": text}
    if rc != 0:
        rec["error"] = open(log).read().strip().splitlines()[-1] if os.path.exists(log) else ""
        if rc < 0 or rc >= 128:  # stopped by a signal: not a result, run again next time
            return rec
    else:
        rec["checkpoint"] = os.path.join(out, "prepared.h5")
        rec.update(measures(args.quicksand, rec["checkpoint"]))
    json.dump(rec, open(done, "w"), indent=1)
    return rec


def stats(vals):
    m = sum(vals) / len(vals)
    sd = math.sqrt(sum((v - m) ** 2 for v in vals) / (len(vals) - 1)) if len(vals) > 1 else float("nan")
    return m, sd


KEYS = ("e0", "e_core0", "z_m0", "z_m_core0", "a_c0", "p0")


def report(args):
    recs = []
    for d in sorted(os.listdir(args.work)) if os.path.isdir(args.work) else []:
        p = os.path.join(args.work, d, "point.json")
        if os.path.exists(p):
            r = json.load(open(p))
            if args.reanalyze and r.get("status") == 0 and os.path.exists(r["checkpoint"]):
                r.update(measures(args.quicksand, r["checkpoint"]))
                json.dump(r, open(p, "w"), indent=1)
            recs.append(r)
    groups = {}
    for r in recs:
        if r.get("status") == 0:
            groups.setdefault((r["case"], r["variant"], r["count"]), []).append(r)
    summary = []
    for (case, variant, count), rs in sorted(groups.items()):
        g = {"case": case, "variant": variant, "count": count, "seeds": [r["seed"] for r in rs],
             "cpu_seconds": [r["cpu_seconds"] for r in rs], "steps": [r["step"] for r in rs]}
        g["cpu_mean"] = stats(g["cpu_seconds"])[0]
        for k in KEYS:
            if all(k in r for r in rs):
                g[k] = [r[k] for r in rs]
                g[k + "_mean"], g[k + "_sd"] = stats(g[k])
        summary.append(g)
    # Against the reference variant of the same case and size, on the seeds both have.
    for g in summary:
        ref = next((x for x in summary if x["case"] == g["case"] and x["count"] == g["count"]
                    and x["variant"] == args.reference), None)
        if not ref or ref is g:
            continue
        common = sorted(set(g["seeds"]) & set(ref["seeds"]))
        if not common:
            continue
        pick = lambda x, k: [x[k][x["seeds"].index(s)] for s in common]
        g["against"] = args.reference
        g["speedup"] = sum(pick(ref, "cpu_seconds")) / sum(pick(g, "cpu_seconds"))
        g["differences"] = {}
        for k in KEYS:
            if k in g and k in ref:
                d = (sum(pick(g, k)) - sum(pick(ref, k))) / len(common)
                sd = ref.get(k + "_sd", float("nan"))
                # Welch's t of the two seed means: is the difference larger than both
                # variants' seed scatter explains? |t| < ~4.3 (two-sided 5%, ~2 degrees of
                # freedom with three seeds each) is not a detectable difference.
                se = math.sqrt(ref.get(k + "_sd", float("nan")) ** 2 / len(ref["seeds"]) +
                               g.get(k + "_sd", float("nan")) ** 2 / len(g["seeds"]))
                g["differences"][k] = {"mean_difference": d, "reference_sd": sd,
                                       "within_scatter": bool(abs(d) <= sd) if sd == sd else None,
                                       "welch_t": d / se if se == se and se > 0 else None}
    res = {"what": "perf/preparation.py: CPU seconds (one thread) and the prepared sample's measures per "
                   "variant and seed; differences are of seed means against the reference variant, "
                   "compared with the reference's sample-to-sample standard deviation (within_scatter: "
                   "|difference| <= that SD) and with both variants' seed scatter (welch_t)",
           "machine": platform.processor() or platform.machine(), "reference": args.reference,
           "variants": {k: v for k, v in VARIANTS.items()}, "groups": summary,
           "points": [{k: v for k, v in r.items() if k != "case_text"} for r in recs]}
    os.makedirs(os.path.dirname(args.json), exist_ok=True)
    json.dump(res, open(args.json, "w"), indent=1)
    print(f"{'case':7s} {'variant':14s} {'N':>6s} {'seeds':>6s} {'CPU s':>8s} {'speed-up':>8s} "
          f"{'e0':>14s} {'e_core':>14s} {'z_m0':>14s} {'a_c0':>14s}")
    for g in summary:
        f = lambda k: f"{g[k + '_mean']:.4f}+-{g[k + '_sd']:.4f}" if k + "_mean" in g else "-"
        print(f"{g['case']:7s} {g['variant']:14s} {g['count']:6d} {len(g['seeds']):6d} {g['cpu_mean']:8.0f} "
              f"{g.get('speedup', float('nan')):8.2f} {f('e0'):>14s} {f('e_core0'):>14s} {f('z_m0'):>14s} "
              f"{f('a_c0'):>14s}")
    print(f"wrote {args.json}")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quicksand", default=os.path.join(ROOT, "build", "quicksand"))
    ap.add_argument("--work", default="/var/tmp/quicksand-prep-study")
    ap.add_argument("--json", default=os.path.join(HERE, "results", "preparation.json"))
    ap.add_argument("--count", type=int, default=4096)
    ap.add_argument("--cases", default="PA-D", help="comma-separated cases: " + ", ".join(CASES))
    ap.add_argument("--variants", default="fast", help="comma-separated variants (--list)")
    ap.add_argument("--seeds", default="1,2,3")
    ap.add_argument("--reference", default="fast", help="variant the others are compared with")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--report", action="store_true", help="only collect the finished points")
    ap.add_argument("--reanalyze", action="store_true", help="measure the finished points' samples again")
    ap.add_argument("--list", action="store_true", help="print the variants")
    args = ap.parse_args()
    if args.list:
        for k, v in VARIANTS.items():
            print(k, json.dumps(v))
        return
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    if not args.report:
        bad = [v for v in args.variants.split(",") if v not in VARIANTS] + \
              [c for c in args.cases.split(",") if c not in CASES]
        if bad:
            sys.exit(f"unknown variant or case: {', '.join(bad)} (--list shows the variants)")
        pts = [(v, c, int(s)) for s in args.seeds.split(",") for c in args.cases.split(",")
               for v in args.variants.split(",")]
        with cf.ThreadPoolExecutor(max_workers=args.jobs) as pool:
            wait_points([pool.submit(prepare, args, v, c, s) for v, c, s in pts])
    report(args)


if __name__ == "__main__":
    main()
