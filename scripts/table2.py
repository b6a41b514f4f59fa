#!/usr/bin/python3
"""Table 2 of the paper from a campaign's prepared samples, next to the paper's values.

Usage: scripts/table2.py ROOT [--out results/paper] [--copy-samples]

ROOT is a campaign root (`quicksand campaign`): every <ROOT>/<sample>/ with a sample.h5
and a prepared.h5 is one row. Rows of an existing OUT/table2.csv for samples that ROOT
does not hold are kept (samples prepared by an earlier campaign root); --replace drops them. Writes OUT/table2.csv and OUT/table2.md; with
--copy-samples also OUT/samples/<sample>.h5 (each sample.h5, a few kB). table2.md ends
with the closeness targets (e0 within 0.01, z_m0 within 0.2, a_c0 within 0.05 of the
paper) and the paper's orderings, each marked met or missed with its numbers. CPU seconds come
from <ROOT>/manifest.toml (the preparation case's cpu_seconds, summed over its attempts).

Every measure was computed by quicksand (`quicksand analyze`, written as sample.h5 at
the end of `prepare`); this script only collects them. e0 and D_r are over the core
that leaves 2 mean diameters at each z wall (the definition docs/reproduction.md argues
the paper's numbers use); the box values (the whole wall gap) are the e0_box and D_r_box
columns, and z_m0, a_c0 are over the whole specimen as the paper's eqs. 1-4 define them
(their core values are in the z_m0_core, a_c0_core columns).
(Debian's /usr/bin/python3: h5py from its packages; tomllib is in Python 3.11.)
"""
import argparse
import csv
import os
import shutil
import sys
import tomllib

import h5py

# The paper's Table 2 (p0 = 100 kPa; e_max ~ 0.669, e_min ~ 0.510): mu_1, e0, D_r %, z_m0, a_c0.
PAPER = {
    "PA-D": (0.1, 0.586, 52.2, 5.45, 0.06), "PA-M": (0.2, 0.620, 30.8, 4.67, 0.17),
    "PA-L": (0.4, 0.653, 10.1, 4.33, 0.37), "PB-D": (0.1, 0.585, 52.8, 4.66, 0.18),
    "PB-M": (0.2, 0.614, 34.6, 4.39, 0.26), "PB-L": (0.4, 0.630, 24.5, 4.29, 0.34),
    "PC-D": (0.4, 0.589, 50.3, 4.59, 0.28), "PC-M": (0.4, 0.622, 29.6, 4.45, 0.29),
    "PC-L": (0.45, 0.648, 13.2, 4.34, 0.34),
}
COLUMNS = ["sample", "particles", "e0", "D_r", "z_m0", "a_c0", "p", "q", "sigma_h/sigma_v", "paper_e0", "paper_D_r",
           "paper_z_m0", "paper_a_c0", "preset", "engine commit", "CPU seconds", "e0_box", "D_r_box", "z_m0_core",
           "a_c0_core", "core_margin", "steps", "protocol", "mu_1"]


def text(v):
    return v.decode() if isinstance(v, bytes) else str(v)


def preset_of(case_text):
    try:
        return tomllib.loads(case_text).get("case", {}).get("preset", "reference")
    except tomllib.TOMLDecodeError:
        return "?"


def cpu_seconds(root):
    path = os.path.join(root, "manifest.toml")
    if not os.path.exists(path):
        return {}
    with open(path, "rb") as f:
        m = tomllib.load(f)
    return {c["sample"]: c.get("cpu_seconds", float("nan")) for c in m.get("case", []) if c.get("kind") == "prepare"}


def row(root, name, cpu):
    folder = os.path.join(root, name)
    with h5py.File(os.path.join(folder, "sample.h5"), "r") as s, h5py.File(os.path.join(folder, "prepared.h5"), "r") as c:
        a = {k: s.attrs[k] for k in s.attrs}
        sig = a["sigma"].reshape(3, 3)
        version = text(c.attrs["engine_version"])
        case_text = text(c["scene"][0]) if "scene" in c else ""
    commit = version.split("rev ")[-1].rstrip(")") if "rev " in version else version
    paper = PAPER.get(name, (float("nan"),) * 5)
    f = lambda v, spec: format(float(v), spec)
    return {
        "sample": name, "particles": int(a["n_particles"]), "e0": f(a["e_core"], ".4f"),
        "D_r": f(100 * a["d_r_core"], ".1f"), "z_m0": f(a["z_m"], ".3f"), "a_c0": f(a["a_c"], ".3f"),
        "p": f(a["p"] / 1e3, ".2f"), "q": f(a["q"] / 1e3, ".2f"),
        "sigma_h/sigma_v": f(0.5 * (sig[0, 0] + sig[1, 1]) / sig[2, 2], ".4f"),
        "paper_e0": paper[1], "paper_D_r": paper[2], "paper_z_m0": paper[3], "paper_a_c0": paper[4],
        "preset": preset_of(case_text), "engine commit": commit,
        "CPU seconds": f(cpu.get(name, float("nan")), ".0f"), "e0_box": f(a["e"], ".4f"),
        "D_r_box": f(100 * a["d_r"], ".1f"), "z_m0_core": f(a["z_m_core"], ".3f"), "a_c0_core": f(a["a_c_core"], ".3f"),
        "core_margin": f(a["core_margin"], "g"), "steps": int(a["step"]), "protocol": text(a["protocol"]),
        "mu_1": f(a["mu_1"], "g"),
    }


# The closeness targets against the paper (e0 within 0.01, z_m0 within 0.2, a_c0 within
# 0.05) and the paper's orderings, each marked met or missed with its numbers.
TARGETS = (("e0", 0.01, ".4f"), ("z_m0", 0.2, ".3f"), ("a_c0", 0.05, ".3f"))
ORDERINGS = (("z_m0", ">", "PA-D", "PB-D"), ("z_m0", ">", "PA-D", "PC-D"), ("a_c0", "<", "PA-D", "PB-D"),
             ("a_c0", "<", "PB-D", "PC-D")) + tuple(
    (k, "<", f"{p}-{a}", f"{p}-{b}") for p in ("PA", "PB", "PC") for a, b in (("D", "M"), ("M", "L")) for k in ("e0",))


def checks(rows):
    by = {r["sample"]: r for r in rows}
    missing = [n for n in PAPER if n not in by]
    out = ["## Against the paper's targets", ""]
    if missing:
        out += [f"{len(by)} of the 9 samples are prepared; not yet: {', '.join(missing)}.", ""]
    for k, tol, spec in TARGETS:
        done = [(n, float(r[k]), r["paper_" + k]) for n, r in by.items() if r["paper_" + k] == r["paper_" + k]]
        miss = [f"{n} {v:{spec}} vs {pv} ({v - pv:+{spec}})" for n, v, pv in done if abs(v - pv) > tol]
        out.append(f"- {k} within {tol} of the paper: {len(done) - len(miss)} of {len(done)} met"
                   + (f"; missed: {'; '.join(miss)}" if miss else ""))
    for k, op, a, b in ORDERINGS:
        if a in by and b in by:
            va, vb = float(by[a][k]), float(by[b][k])
            held = va > vb if op == ">" else va < vb
            what = "e0 (and D_r)" if k == "e0" else k
            out.append(f"- {what} {a} {op} {b}: {'holds' if held else 'does not hold'} ({va:g} vs {vb:g})")
        else:
            out.append(f"- {'e0 (and D_r)' if k == 'e0' else k} {a} {op} {b}: not yet (a sample is missing)")
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("root", help="campaign root")
    ap.add_argument("--out", default=os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "results", "paper")))
    ap.add_argument("--copy-samples", action="store_true", help="copy each sample.h5 to OUT/samples/<sample>.h5")
    ap.add_argument("--replace", action="store_true", help="drop the rows of OUT/table2.csv that ROOT does not hold")
    args = ap.parse_args()
    cpu = cpu_seconds(args.root)
    names = sorted(d for d in os.listdir(args.root)
                   if os.path.isfile(os.path.join(args.root, d, "sample.h5"))
                   and os.path.isfile(os.path.join(args.root, d, "prepared.h5")))
    if not names:
        sys.exit(f"table2.py: no <sample>/sample.h5 with a prepared.h5 under {args.root}")
    rows = [row(args.root, n, cpu) for n in names]
    kept = []
    old = os.path.join(args.out, "table2.csv")
    if not args.replace and os.path.exists(old):
        with open(old, newline="") as f:
            for r in csv.DictReader(f):
                if r["sample"] not in names:
                    for k in ("paper_e0", "paper_D_r", "paper_z_m0", "paper_a_c0"):
                        r[k] = float(r[k])
                    kept.append(r)
    rows += kept
    order = {k: i for i, k in enumerate(PAPER)}
    rows.sort(key=lambda r: (order.get(r["sample"], len(order)), r["sample"]))
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, "table2.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS)
        w.writeheader()
        w.writerows(rows)
    with open(os.path.join(args.out, "table2.md"), "w") as f:
        f.write("# Table 2: the prepared samples next to the paper's\n\n")
        f.write("Each cell: ours / the paper's. e0 and D_r over the core leaving 2 mean diameters at each z wall "
                "(e_max 0.669, e_min 0.510 as in the paper); e0 box over the whole wall gap; z_m0 and a_c0 over the "
                "whole specimen (paper eqs. 1-4). Made by `scripts/table2.py` from the campaign's sample.h5 files; "
                "docs/reproduction.md discusses every row.\n\n")
        f.write("| sample | N | e0 | D_r % | z_m0 | a_c0 | e0 box | z_m0 core | a_c0 core | p kPa | q kPa | "
                "sigma_h/sigma_v | preset | CPU s |\n|" + "---|" * 14 + "\n")
        for r in rows:
            pair = lambda k, spec: f"{r[k]} / {format(r['paper_' + k], spec)}" if r["paper_" + k] == r["paper_" + k] else r[k]
            for k in ("D_r", "D_r_box"):  # outside the material's [e_min, e_max]: flagged in the cell
                if not 0.0 <= float(r[k]) <= 100.0:
                    r[k] = f"{r[k]} (outside 0-100)"
            f.write(f"| {r['sample']} | {r['particles']} | {pair('e0', '.3f')} | {pair('D_r', '.1f')} | "
                    f"{pair('z_m0', '.2f')} | {pair('a_c0', '.2f')} | {r['e0_box']} | {r['z_m0_core']} | "
                    f"{r['a_c0_core']} | {r['p']} | {r['q']} | {r['sigma_h/sigma_v']} | {r['preset']} | "
                    f"{r['CPU seconds']} |\n")
        commits = sorted({r["engine commit"] for r in rows})
        f.write(f"\nEngine commit(s): {', '.join(commits)}. A D_r outside 0-100% lies outside the material's "
                "[e_min, e_max] and is flagged in its cell.\n")
        f.write("\n" + "\n".join(checks(rows)) + "\n")
    if args.copy_samples:
        os.makedirs(os.path.join(args.out, "samples"), exist_ok=True)
        for n in names:
            shutil.copyfile(os.path.join(args.root, n, "sample.h5"), os.path.join(args.out, "samples", f"{n}.h5"))
    print(f"table2.py: {len(rows)} samples ({len(names)} from {args.root}, {len(kept)} kept from the earlier "
          f"table2.csv) -> {args.out}/table2.csv, table2.md")


if __name__ == "__main__":
    main()
