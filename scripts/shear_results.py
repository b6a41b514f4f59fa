#!/usr/bin/python3
"""The shear campaign's results for results/paper/: shear.csv (one row per test),
crr.csv (one row per sample: the fit CSR = a N_IL^-b and the CRR at N = 20), the
figures (fig4_*.png, fig5-fig7) and each finished test's series.h5 under 2 MB
(series/<sample>_<test>.h5), from a campaign root. It also prints, per sample whose
tests do not yet bracket N_IL = 20 (one below 10 cycles, one above 20), the CSRs that
would (at N = 5 and 35, from the fit through its liquefied tests, or from one test with
b = 0.25): the next entries of the campaign file's `csr` list.

    /usr/bin/python3 scripts/shear_results.py ROOT [ROOT...] [--out results/paper] [--quicksand build/quicksand] [--replace]

Results written before are kept: a test of OUT/shear.csv that no ROOT holds (a campaign
root of an earlier machine, since gone) keeps its row, and, when its series is in
OUT/series/ and its sample's measures in OUT/samples/<sample>.h5, it enters the fits and
the figures beside the ROOTs' tests (a ROOT's test or sample replaces the kept one of the
same name). Only finished tests are kept as tests; an unfinished one that no ROOT holds
keeps its row as status "lost" with its CPU time, and when a ROOT runs it again, that time
moves to the new row's cpu_seconds_lost. So does the time of an unfinished row that a ROOT
already runs again from the start, before that row was marked lost (the ROOT's account of
the test is below the row's: a root's account never falls), and a kept row keeps its
cpu_seconds_lost. --replace keeps none. Each ROOT sample's
sample.h5 is copied to OUT/samples/ (as scripts/table2.py --copy-samples does).

Every number comes from `quicksand figures ROOT` (its campaign_summary.h5: N_IL, the
instability, the fits; docs/analysis.md), from each test's series.h5 (CSR, tau_amp, p0,
the case's preset, the engine) and from ROOT/manifest.toml (CPU seconds per test, the
larger of the reaped processes' time and the case's own account; for a test dropped from
the campaign file, its folder's cpu.toml; for a test still running, the larger of the
manifest's and its cpu.toml's, which counts up to its last checkpoint). Tests still running or
never run have no series.h5 with a result and are listed as status "running"/"pending"
with empty measures, so the table says how far the campaign got. The Table 2 files in
OUT (table2.csv, table2.md: scripts/table2.py) are not touched.
"""
import argparse
import csv
import glob
import math
import os
import shutil
import subprocess
import sys
import tempfile
import tomllib

import h5py

HERE = os.path.dirname(os.path.abspath(__file__))
SERIES_MAX_BYTES = 2 * 1024 * 1024  # larger series stay in the campaign root
N_REF = 20.0   # CRR = CSR at N_IL = 20
B_GUESS = 0.25  # slope b of CSR = a N^-b assumed from a single test (typical of the paper's curves)


def next_csrs(tests):
    """CSRs that would complete a bracket of N_IL = 20 (one test below 10 cycles, one
    above 20): from the fit through the liquefied tests, or from one test and b = 0.25.
    tests: (csr, n_il or None if not liquefied, done). Returns (proposals, why)."""
    liq = [(c, n) for c, n, d in tests if d and n is not None and n > 0]
    high = [c for c, n, d in tests if d and n is None]  # ran to max_cycles: below the CRR
    below = any(n < 10 for _, n in liq)
    above = any(n > N_REF for _, n in liq) or bool(high)
    if below and above:
        return [], "bracketed"
    if not liq:
        return [], "no test has liquefied yet" if not high else "none liquefied: try a higher CSR"
    if len(liq) >= 2:
        lc = [math.log(c) for c, _ in liq]
        ln = [math.log(n) for _, n in liq]
        mc, mn = sum(lc) / len(lc), sum(ln) / len(ln)
        sxx = sum((x - mn) ** 2 for x in ln)
        b = -sum((x - mn) * (y - mc) for x, y in zip(ln, lc)) / sxx if sxx > 0 else B_GUESS
        b = b if b > 0 else B_GUESS
        loga = mc + b * mn
        basis = f"fit b = {b:.3g}"
    else:
        (c0, n0), b = liq[0], B_GUESS
        loga = math.log(c0) + b * math.log(n0)
        basis = f"one test and b = {b}"
    csr_at = lambda n: math.exp(loga - b * math.log(n))
    out = []
    if not below:
        out.append(csr_at(5))
    if not above:
        out.append(csr_at(35))
    done = {round(c, 6) for c, _, _ in tests}
    out = sorted({float(f"{min(max(c, 0.001), 2.0):.3g}") for c in out} - done)
    return out, basis


def text(v):
    return v.decode() if isinstance(v, bytes) else str(v)


def fmt(x, spec="{:.6g}"):
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return ""
    return spec.format(x)


def manifest_cases(root):
    path = os.path.join(root, "manifest.toml")
    if not os.path.exists(path):
        sys.exit(f"shear_results.py: {path} not found: is {root} a campaign root?")
    with open(path, "rb") as f:
        m = tomllib.load(f)
    return {c["folder"]: dict(c, root=root) for c in m.get("case", []) if c.get("kind") == "shear"}


def series_attrs(path):
    with h5py.File(path, "r") as f:
        a = {k: f.attrs[k] for k in f.attrs}
    out = {k: float(a[k]) for k in ("csr", "tau_amp", "p0", "dt", "gamma_dot") if k in a}
    out["engine"] = text(a.get("engine_version", ""))
    preset = ""
    try:
        case = tomllib.loads(text(a.get("case_text", "")))
        preset = case.get("case", {}).get("preset", "")
    except tomllib.TOMLDecodeError:
        pass
    out["preset"] = preset or "none"
    return out


def folder_cpu_seconds(folder):
    """A test's own CPU account (its cpu.toml) when the manifest has none: a test dropped
    from the campaign file keeps its folder, and its CPU time still counts."""
    try:
        with open(os.path.join(folder, "cpu.toml"), "rb") as f:
            return float(tomllib.load(f)["cpu_seconds"])
    except (OSError, KeyError, ValueError, tomllib.TOMLDecodeError):
        return None


def earlier_rows(out):
    """The rows of OUT/shear.csv (written before), by case id ("<sample>/csr-<CSR>")."""
    path = os.path.join(out, "shear.csv")
    if not os.path.exists(path):
        return {}
    with open(path, newline="") as f:
        return {r["case"]: r for r in csv.DictReader(f) if r.get("case")}


def cpu_of(row, key="cpu_seconds"):
    """A CSV row's (or a manifest case's) CPU seconds under key; 0 when empty."""
    try:
        return float(row.get(key) or 0.0)
    except ValueError:
        return 0.0


def lost_cpu(row, account=None):
    """The CPU seconds a row carries of attempts lost with an earlier root: what it carried
    already, plus its own time when it is a "lost" row, or when a ROOT's account of the same
    test (account) is below it: a root's account of a test never falls, so that time was
    spent on a root since gone, and the ROOT runs the test again. (Rows hold whole seconds:
    an account within a second of the row's is the same attempt.)"""
    gone = row.get("status") == "lost" or (account is not None and account < cpu_of(row) - 1.0)
    return cpu_of(row, "cpu_seconds_lost") + (cpu_of(row) if gone else 0.0)


def case_account(case):
    """A manifest case's CPU seconds, or its folder's cpu.toml when that is ahead (a running
    test counts up to its last checkpoint there)."""
    own = folder_cpu_seconds(os.path.join(case["root"], case.get("folder", "")))
    return max(cpu_of(case), own or 0.0)


def merged_root(tmp, roots, out, kept):
    """A folder that `quicksand figures` reads as one campaign: OUT's kept samples and
    series first, then every ROOT's (replacing those of the same name), as symlinks.
    Returns (folder, the kept case ids it holds, {sample folder: a ROOT's sample.h5})."""
    merged = os.path.join(tmp, "merged")
    os.makedirs(merged)
    entered, root_samples = set(), {}

    def link(src, sample, case=None):
        d = os.path.join(merged, sample, case) if case else os.path.join(merged, sample)
        os.makedirs(d, exist_ok=True)
        dst = os.path.join(d, "series.h5" if case else "sample.h5")
        if os.path.lexists(dst):
            os.remove(dst)
        os.symlink(os.path.abspath(src), dst)

    for cid, row in kept.items():
        sample, case = cid.split("/", 1)  # the sample's folder; series are named by its sample name
        series = os.path.join(out, "series", f"{row.get('sample') or sample}_{case}.h5")
        sample_h5 = os.path.join(out, "samples", f"{sample}.h5")
        if os.path.isfile(series) and os.path.isfile(sample_h5):
            link(sample_h5, sample)
            link(series, sample, case)
            entered.add(cid)
    for root in roots:
        for sample in sorted(os.listdir(root)):
            sdir = os.path.join(root, sample)
            if not os.path.isfile(os.path.join(sdir, "sample.h5")):
                continue
            root_samples[sample] = os.path.join(sdir, "sample.h5")
            link(root_samples[sample], sample)
            for case in sorted(os.listdir(sdir)):
                if os.path.isfile(os.path.join(sdir, case, "series.h5")):
                    link(os.path.join(sdir, case, "series.h5"), sample, case)
    return merged, entered, root_samples


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("roots", nargs="+", metavar="root", help="campaign root (holds manifest.toml); several may be given")
    ap.add_argument("--out", default=os.path.join(HERE, "..", "results", "paper"))
    ap.add_argument("--quicksand", default=os.path.join(HERE, "..", "build", "quicksand"))
    ap.add_argument("--replace", action="store_true", help="keep none of OUT/shear.csv's tests that no ROOT holds")
    args = ap.parse_args()
    roots = [os.path.abspath(r) for r in args.roots]
    if not (os.path.isfile(args.quicksand) and os.access(args.quicksand, os.X_OK)):
        sys.exit(f"shear_results.py: no quicksand binary at {args.quicksand}: build it "
                 "(cmake --build build --target quicksand) or give one with --quicksand")
    os.makedirs(args.out, exist_ok=True)
    cases = {}
    for root in roots:
        cases.update(manifest_cases(root))
    earlier = {} if args.replace else earlier_rows(args.out)
    kept = {cid: r for cid, r in earlier.items() if cid not in cases and r.get("status") == "done"}
    # Unfinished tests of a root since gone, which no ROOT holds: their rows stay, as "lost",
    # so that their CPU time still counts. One that a ROOT runs again carries that time in
    # its cpu_seconds_lost.
    gone = (dict(r, status="lost") for cid, r in earlier.items() if cid not in cases and r.get("status") != "done")
    lost = {r["case"]: r for r in gone if lost_cpu(r) > 0}
    # The CPU time of earlier attempts: carried by every row a ROOT holds or that is kept.
    carried = {cid: lost_cpu(r, case_account(cases[cid])) for cid, r in earlier.items() if cid in cases}
    carried.update({cid: lost_cpu(r) for cid, r in kept.items()})
    carried = {cid: t for cid, t in carried.items() if t > 0}

    with tempfile.TemporaryDirectory() as tmp:
        root, entered, root_samples = merged_root(tmp, roots, args.out, kept)
        for cid in kept:
            if cid not in entered:
                print(f"  {cid}: kept from {args.out}/shear.csv without its series or sample there: "
                      f"its row stays, the fits and figures leave it out")
        r = subprocess.run([args.quicksand, "figures", root, "--out", os.path.join(tmp, "report")],
                           capture_output=True, text=True)
        if r.returncode != 0:
            sys.exit(f"shear_results.py: quicksand figures failed ({r.returncode}):\n{r.stdout}{r.stderr}")
        pngs = sorted(glob.glob(os.path.join(tmp, "report", "fig*.png")))
        for p in pngs:
            shutil.copy(p, args.out)
        os.makedirs(os.path.join(args.out, "samples"), exist_ok=True)
        for sample, src in root_samples.items():
            shutil.copy(src, os.path.join(args.out, "samples", f"{sample}.h5"))
        summary = h5py.File(os.path.join(tmp, "report", "campaign_summary.h5"), "r")

        shear_rows, crr_rows, seen = [], [], set()
        for name in sorted(summary["samples"]):
            s = summary["samples"][name]
            sa = {k: s.attrs[k] for k in s.attrs}
            folder = text(sa.get("folder", name))
            for cname in sorted(s["cases"]) if "cases" in s else []:
                c = s["cases"][cname]
                ca = {k: c.attrs[k] for k in c.attrs}
                cid = f"{folder}/{cname}"
                seen.add(cid)
                series = os.path.realpath(os.path.join(root, text(ca["series"])))
                if cid in cases:  # a running test's own account (cpu.toml) is ahead of the manifest's
                    m = dict(cases[cid])
                    own = folder_cpu_seconds(os.path.dirname(series))
                    if own is not None and own > cpu_of(m):
                        m["cpu_seconds"] = own
                elif cid in kept:  # a finished test of an earlier root: its status and CPU time as recorded
                    cpu = kept[cid].get("cpu_seconds")
                    m = {"status": kept[cid].get("status"), "cpu_seconds": float(cpu) if cpu else None}
                else:  # in a root's folder but no longer in its campaign file
                    m = {"cpu_seconds": folder_cpu_seconds(os.path.dirname(series))}
                sr = series_attrs(series)
                # A finished test's series (CSR, p, tau, gamma per row) if small.
                dst = os.path.join(args.out, "series", f"{name}_{cname}.h5")
                if m.get("status") == "done" and os.path.getsize(series) < SERIES_MAX_BYTES and \
                        os.path.realpath(dst) != series:
                    os.makedirs(os.path.join(args.out, "series"), exist_ok=True)
                    shutil.copy(series, dst)
                reached = bool(ca.get("reached", False))
                kind = text(ca.get("instability_kind", ""))
                inst = bool(ca.get("instability", False))
                shear_rows.append({
                    "sample": name, "csr": fmt(sr.get("csr", float(ca.get("csr", math.nan)))),
                    "tau_amp_kPa": fmt(sr.get("tau_amp", math.nan) / 1e3), "p0_kPa": fmt(sr.get("p0", math.nan) / 1e3),
                    "status": m.get("status", "unknown"),
                    "n_il": fmt(float(ca["n_il"])) if reached else "",
                    "liquefied": int(reached),
                    "instability": int(inst),
                    "instability_n": fmt(float(ca.get("instability_cycle", math.nan))) if inst else "",
                    "instability_kind": kind if inst else "",
                    "cycles_run": fmt(float(ca.get("cycles_run", math.nan))),
                    "cpu_seconds": fmt(m.get("cpu_seconds"), "{:.0f}"),
                    "preset": sr["preset"], "dt": fmt(sr.get("dt")), "gamma_dot": fmt(sr.get("gamma_dot")),
                    "engine": sr["engine"], "case": cid,
                })
            crr, se = float(sa.get("crr", math.nan)), float(sa.get("se_log_crr", math.nan))
            crr_rows.append({
                "sample": name, "tests": len(s["cases"]) if "cases" in s else 0,
                "fit_n": int(sa.get("fit_n", 0)), "a": fmt(float(sa.get("fit_a", math.nan))),
                "b": fmt(float(sa.get("fit_b", math.nan))), "se_b": fmt(float(sa.get("fit_se_b", math.nan))),
                "crr": fmt(crr), "crr_low": fmt(crr * math.exp(-se)) if se == se else "",
                "crr_high": fmt(crr * math.exp(se)) if se == se else "",
                "D_r_percent": fmt(100 * float(sa.get("d_r_core", math.nan)), "{:.1f}"),
                "e0": fmt(float(sa.get("e_core", math.nan)), "{:.4f}"),
                "z_m0": fmt(float(sa.get("z_m", math.nan)), "{:.3f}"),
                "a_c0": fmt(float(sa.get("a_c", math.nan)), "{:.3f}"),
                "fit_note": text(sa.get("fit_note", "")),
            })
        summary.close()
    # Kept tests that could not be analysed again (no series or sample in OUT), and the lost
    # ones: their rows as they were.
    for cid, r in sorted(list(kept.items()) + list(lost.items())):
        if cid not in seen:
            shear_rows.append(dict(r))
            seen.add(cid)
    # Tests of the manifest without a series yet (pending, or running before its first row).
    for cid, m in sorted(cases.items()):
        if cid in seen:
            continue
        shear_rows.append({"sample": m.get("sample", ""), "csr": fmt(m.get("csr")), "status": m.get("status", ""),
                           "cpu_seconds": fmt(m.get("cpu_seconds"), "{:.0f}"), "case": cid})

    for r in shear_rows:
        if r.get("case") in carried:
            r["cpu_seconds_lost"] = fmt(carried[r["case"]], "{:.0f}")
    shear_rows.sort(key=lambda r: (r.get("sample", ""), float(r["csr"]) if r.get("csr") else 0.0))
    for name in sorted({r["sample"] for r in shear_rows}):
        mine = [r for r in shear_rows if r["sample"] == name and r.get("csr")]
        queued = [r["csr"] for r in mine if r.get("status") not in ("done", "lost")]
        tests = [(float(r["csr"]), float(r["n_il"]) if r.get("n_il") else None, r.get("status") == "done") for r in mine]
        props, why = next_csrs(tests)
        if queued:
            print(f"  {name}: CSR {', '.join(queued)} not finished yet" + (f" (then perhaps {', '.join(map(str, props))}: {why})" if props else ""))
        elif props or why != "bracketed":
            print(f"  {name}: " + (f"next CSR {', '.join(map(str, props))} ({why})" if props else why))

    def write(path, rows):
        # The first full row's column order (every row of the summary has every key).
        full = max(rows, key=len) if rows else {"sample": ""}
        keys = list(full) + [k for k in dict.fromkeys(k for r in rows for k in r) if k not in full]
        with open(path, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=keys, restval="")
            w.writeheader()
            w.writerows(rows)

    write(os.path.join(args.out, "shear.csv"), shear_rows)
    write(os.path.join(args.out, "crr.csv"), crr_rows)
    done = sum(1 for r in shear_rows if r.get("status") == "done")
    cpu_all = sum(cpu_of(r) + cpu_of(r, "cpu_seconds_lost") for r in shear_rows)
    cpu_done = sum(cpu_of(r) for r in shear_rows if r.get("status") == "done")
    print(f"shear_results.py: {len(shear_rows)} tests ({done} done in {cpu_done / 3600:.2f} CPU hours, "
          f"{cpu_all / 3600:.2f} with the unfinished ones that have a CPU time), {len(crr_rows)} samples, "
          f"{len(pngs)} figures -> {os.path.abspath(args.out)}")


if __name__ == "__main__":
    main()
