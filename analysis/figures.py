#!/usr/bin/env python3
"""Figures 4-7 and Table 2 of a quicksand campaign (docs/analysis.md).

Usage: figures.py CAMPAIGN_SUMMARY.h5 [--out DIR] [--quiet]

Reads campaign_summary.h5 (written by `quicksand figures`, which runs this script) and
the series.h5 files it names. Every measure (cycle counts, N_IL, instability, fits,
CRR, e, D_r, z_m, a_c) was computed by quicksand in C++; this script only draws them
and evaluates the fitted curves it draws. Needs Debian's python3-matplotlib,
python3-h5py and python3-numpy.
"""
import argparse
import csv
import math
import os
import re
import sys

import h5py
import numpy as np
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402

LIGHT, DARK = "#9ecae1", "#08306b"  # pre- and post-liquefaction (paper Fig. 4)
MARKERS = {"PA": "o", "PB": "s", "PC": "^"}


def text(v):
    return v.decode() if isinstance(v, bytes) else str(v)


def safe(name):
    return re.sub(r"[^A-Za-z0-9_.-]", "_", name)


def read_summary(path):
    with h5py.File(path, "r") as f:
        if text(f.attrs.get("kind", "")) != "quicksand-campaign-summary":
            sys.exit(f"figures.py: '{path}' is not a quicksand campaign summary")
        root = {k: f.attrs[k] for k in f.attrs}
        samples = []
        for name in sorted(f["samples"]):
            g = f["samples"][name]
            s = {k: (text(v) if isinstance(v, (bytes, str)) else float(v)) for k, v in g.attrs.items()}
            s["name"] = name
            s["cases"] = []
            for cname in sorted(g["cases"]):
                c = g["cases"][cname]
                case = {k: (text(v) if isinstance(v, (bytes, str)) else float(v)) for k, v in c.attrs.items()}
                case["name"] = cname
                case["cycle"] = c["cycle"][()]
                case["peak_cycle"] = c["peak_cycle"][()]
                case["peak_gamma_max"] = c["peak_gamma_max"][()]
                case["peak_gamma_min"] = c["peak_gamma_min"][()]
                s["cases"].append(case)
            samples.append(s)
        protocols = {}
        for name in sorted(f["protocols"]):
            g = f["protocols"][name]
            p = {k: (text(v) if isinstance(v, (bytes, str)) else float(v)) for k, v in g.attrs.items()}
            p["samples"] = [text(x) for x in g["samples"][()]]
            protocols[name] = p
    return root, samples, protocols


def read_series(path):
    with h5py.File(path, "r") as f:
        g = f["series"]
        return {k: g[k][()] for k in ("time", "gamma", "tau", "p", "r_u", "direction")}, dict(f.attrs)


def finite(x):
    return x is not None and isinstance(x, float) and math.isfinite(x)


def fit_points(s):
    """The (N_IL, CSR) of a sample's tests that reached initial liquefaction."""
    return [(c["n_il"], c["csr"]) for c in s["cases"] if c["reached"] > 0 and c["n_il"] > 0]


def flags(s, n_ref):
    """What a reader must not miss about a sample's row: impossible densities, fits that
    are exact or extrapolated."""
    out = []
    d_r = core_or_box(s, "d_r")
    if finite(d_r) and d_r < 0:
        out.append("D_r < 0: e above e_max")
    if finite(d_r) and d_r > 1:
        out.append("D_r > 100%: e below e_min")
    pts = fit_points(s)
    if finite(s.get("fit_a")):
        if len(pts) < 3:
            out.append(f"fit through {len(pts)} points (exact, no R2)")
        n = [x for x, _ in pts]
        if n and not (min(n) <= n_ref <= max(n)):
            out.append(f"CRR extrapolated (N_IL {min(n):.3g}-{max(n):.3g})")
    return out


def core_or_box(s, key):
    """Table 2's e0 and D_r: the core's where quicksand measured one (a prepared sample
    between z walls), else the box's (analysis::table2_void_ratio in C++)."""
    v = s.get(key + "_core")
    return v if finite(v) else s[key]


def fig4(campaign, sample, case, out):
    s, attrs = read_series(os.path.join(campaign, case["series"]))
    n = case["cycle"]
    il = int(case["il_row"])  # first post-liquefaction row (= rows if not reached)
    pre = slice(0, min(il + 1, len(n)))  # the two parts share the crossing row
    post = slice(max(il, 0), len(n))
    p_kpa, tau_kpa, g_pct = s["p"] / 1e3, s["tau"] / 1e3, 100 * s["gamma"]
    fig, ax = plt.subplots(2, 2, figsize=(10, 8))
    panels = [
        (ax[0, 0], p_kpa, tau_kpa, "p (kPa)", "tau (kPa)", "stress path"),
        (ax[0, 1], g_pct, tau_kpa, "gamma (%)", "tau (kPa)", "stress-strain"),
        (ax[1, 0], n, s["r_u"], "N (cycles)", "r_u", "excess pore pressure"),
        (ax[1, 1], n, g_pct, "N (cycles)", "gamma (%)", "shear strain"),
    ]
    for a, x, y, xl, yl, title in panels:
        a.plot(x[pre], y[pre], color=LIGHT, lw=1.0, label="before initial liquefaction")
        if case["reached"] > 0:
            a.plot(x[post], y[post], color=DARK, lw=1.0, label="after initial liquefaction")
        a.set_xlabel(xl)
        a.set_ylabel(yl)
        a.set_title(title, fontsize=10)
        a.grid(alpha=0.3)
    ax[1, 0].axhline(float(campaign_root["ru_threshold"]), color="grey", ls=":", lw=0.8)
    if case["reached"] > 0:
        for a in (ax[1, 0], ax[1, 1]):
            a.axvline(case["n_il"], color="k", ls="--", lw=0.8)
    ax[0, 0].legend(fontsize=8, loc="best")
    nil = f"N_IL = {case['n_il']:.2f}" if case["reached"] > 0 else "N_IL not reached"
    inst = ""
    if case["instability"] > 0:
        inst = f", instability at N = {case['instability_cycle']:.2f} ({case['instability_kind']})"
    fig.suptitle(f"{sample['name']} / {case['name']}: CSR = {case['csr']:.3f}, {nil}{inst}", fontsize=11)
    return save(fig, out, f"fig4_{safe(sample['name'])}_{safe(case['name'])}.png")


def fig5(samples, out, n_ref):
    if not any(fit_points(s) for s in samples):
        return skipped("fig5_csr_vs_nil.png", "no test reached initial liquefaction")
    fig, ax = plt.subplots(figsize=(7, 5))
    for k, s in enumerate(samples):
        color = f"C{k % 10}"
        pts = fit_points(s)
        marker = MARKERS.get(s["protocol"], "D")
        if pts:
            x, y = zip(*pts)
            ax.scatter(x, y, color=color, marker=marker, zorder=3)
        label = s["name"]
        if finite(s["fit_a"]):
            lo, hi = min(min(x), n_ref) / 1.5, max(max(x), n_ref) * 1.5
            nn = np.geomspace(lo, hi, 100)
            ax.plot(nn, s["fit_a"] * nn ** (-s["fit_b"]), color=color, lw=1)
            r2 = f", R2 {s['fit_r2']:.3f}" if len(pts) >= 3 else f" ({len(pts)}-point fit)"
            label += f": {s['fit_a']:.3f} N^-{s['fit_b']:.3f}{r2}, CRR {s['crr']:.3f}"
            if not (min(x) <= n_ref <= max(x)):
                label += " (extrapolated)"
        else:
            label += f": no fit ({s['fit_note']})"
        ax.plot([], [], color=color, marker=marker, label=label)
    ax.axvline(n_ref, color="grey", ls=":", lw=0.8)
    ax.set_xscale("log")
    lo, hi = ax.get_xlim()
    ax.set_xticks([t for t in (1, 2, 3, 5, 10, 20, 30, 50, 100, 200, 500, 1000) if lo <= t <= hi])
    ax.xaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
    ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    ax.set_xlabel("N_IL (cycles to initial liquefaction)")
    ax.set_ylabel("CSR")
    ax.set_title("Liquefaction strength curves, CSR = a N_IL^-b")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    return save(fig, out, "fig5_csr_vs_nil.png")


def by_protocol(samples):
    groups = {}
    for s in samples:
        groups.setdefault(s["protocol"], []).append(s)
    return groups


def fig6(samples, protocols, out, n_ref):
    if not any(finite(s["crr"]) for s in samples):
        return skipped("fig6_crr_vs_dr.png", "no sample has a CRR (a fit needs tests that reached initial liquefaction)")
    fig, ax = plt.subplots(figsize=(7, 5))
    for k, (name, group) in enumerate(sorted(by_protocol(samples).items())):
        color = f"C{k % 10}"
        pts = [(100 * core_or_box(s, "d_r"), s["crr"], s["name"]) for s in group if finite(s["crr"])]
        for (x, y, lab), s in zip(pts, [s for s in group if finite(s["crr"])]):
            ax.scatter([x], [y], color=color, marker=MARKERS.get(name, "D"), zorder=3)
            why = flags(s, n_ref)
            ax.annotate(lab + ("".join(f"\n! {w}" for w in why)), (x, y), fontsize=7, xytext=(3, 3),
                        textcoords="offset points", color="red" if why else "black")
        label = name or "unknown"
        p = protocols.get(name or "unknown", {})
        if pts and finite(p.get("fit_c")):
            drs = [x for x, _, _ in pts]
            dr = np.linspace(min(drs) - 5, max(drs) + 5, 100) / 100
            ax.plot(100 * dr, p["fit_c"] * np.exp(p["fit_m"] * dr), color=color, lw=1)
            label += f": {p['fit_c']:.3f} exp({p['fit_m']:.2f} D_r), R2 {p['fit_r2']:.3f}"
        elif p:
            label += f": no fit ({p.get('fit_note', '')})"
        ax.plot([], [], color=color, marker=MARKERS.get(name, "D"), label=label)
    ax.set_xlabel("D_r (%)")
    ax.set_ylabel("CRR (CSR at N_IL = 20)")
    ax.set_title("CRR vs relative density, CRR = c exp(m D_r)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return save(fig, out, "fig6_crr_vs_dr.png")


def fig7(samples, out):
    if not any(finite(s["crr"]) for s in samples):
        return skipped("fig7_crr_vs_fabric.png", "no sample has a CRR (a fit needs tests that reached initial liquefaction)")
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.5))
    for k, (name, group) in enumerate(sorted(by_protocol(samples).items())):
        color = f"C{k % 10}"
        for s in group:
            if not finite(s["crr"]):
                continue
            for a, key in ((ax[0], "z_m"), (ax[1], "a_c")):
                a.scatter([s[key]], [s["crr"]], color=color, marker=MARKERS.get(name, "D"), zorder=3)
                a.annotate(s["name"], (s[key], s["crr"]), fontsize=7, xytext=(3, 3), textcoords="offset points")
        ax[0].plot([], [], color=color, marker=MARKERS.get(name, "D"), ls="", label=name or "unknown")
    ax[0].set_xlabel("z_m0 (mechanical coordination number)")
    ax[1].set_xlabel("a_c0 (deviatoric fabric invariant)")
    for a in ax:
        a.set_ylabel("CRR")
        a.grid(alpha=0.3)
    ax[0].legend(fontsize=8)
    fig.suptitle("CRR vs initial fabric")
    return save(fig, out, "fig7_crr_vs_fabric.png")


def skipped(name, why):
    """A figure without the data it needs is not drawn: says so instead."""
    if not QUIET:
        print(f"skipped {name}: {why}")
    return None


def save(fig, out, name):
    """Lays out, writes out/name as PNG, closes the figure; returns the path."""
    fig.tight_layout()
    path = os.path.join(out, name)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def fmt(v, spec):
    return format(v, spec) if finite(v) else ""


def table2(samples, protocols, out, n_ref):
    cols = ["sample", "protocol", "mu_1", "e0", "D_r_percent", "z_m0", "a_c0", "tests", "liquefied", "a", "b",
            "R2", "CRR", "flags"]
    rows = []
    for s in samples:
        rows.append([s["name"], s["protocol"], fmt(s["mu_1"], ".3g"), fmt(core_or_box(s, "e"), ".3f"),
                     fmt(100 * core_or_box(s, "d_r"), ".1f"),
                     fmt(s["z_m"], ".2f"), fmt(s["a_c"], ".2f"), str(len(s["cases"])),
                     str(sum(1 for c in s["cases"] if c["reached"] > 0)), fmt(s["fit_a"], ".4f"),
                     fmt(s["fit_b"], ".4f"), fmt(s["fit_r2"], ".3f") if len(fit_points(s)) >= 3 else "",
                     fmt(s["crr"], ".4f"), "; ".join(flags(s, n_ref))])
    csv_path = os.path.join(out, "table2.csv")
    with open(csv_path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        w.writerows(rows)
    md_path = os.path.join(out, "table2.md")
    with open(md_path, "w") as f:
        f.write("# Table 2: prepared samples and liquefaction resistance\n\n")
        f.write("e0, D_r, z_m0, a_c0 at the end of preparation (e0 and D_r in the core leaving 2 mean diameters at "
                "each z wall where measured, docs/analysis.md); CSR = a N_IL^-b fitted per sample over the tests "
                "that reached initial liquefaction; CRR = CSR at N_IL = 20. R2 is left out for fits through fewer than 3 "
                "points (they are exact); flags name impossible densities and extrapolated CRRs.\n\n")
        f.write("| " + " | ".join(cols) + " |\n|" + "---|" * len(cols) + "\n")
        for r in rows:
            f.write("| " + " | ".join(r) + " |\n")
        f.write("\n## CRR = c exp(m D_r) per protocol (D_r as a fraction)\n\n| protocol | samples | c | m | R2 | note |\n"
                "|---|---|---|---|---|---|\n")
        for name, p in sorted(protocols.items()):
            f.write(f"| {name} | {', '.join(p['samples'])} | {fmt(p['fit_c'], '.4f')} | {fmt(p['fit_m'], '.3f')} | "
                    f"{fmt(p['fit_r2'], '.3f')} | {p['fit_note']} |\n")
    return [md_path, csv_path]


def main():
    global campaign_root, QUIET
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("summary", help="campaign_summary.h5 written by `quicksand figures`")
    ap.add_argument("--out", default=None, help="output folder (default: the summary's folder)")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args()
    QUIET = args.quiet
    out = args.out or os.path.dirname(os.path.abspath(args.summary))
    os.makedirs(out, exist_ok=True)
    campaign_root, samples, protocols = read_summary(args.summary)
    campaign = text(campaign_root["campaign"])
    written = []
    for s in samples:
        for c in s["cases"]:
            written.append(fig4(campaign, s, c, out))
    n_ref = float(campaign_root["n_ref"])
    written.append(fig5(samples, out, n_ref))
    written.append(fig6(samples, protocols, out, n_ref))
    written.append(fig7(samples, out))
    written += table2(samples, protocols, out, n_ref)
    if not args.quiet:
        for w in written:
            if w:
                print(f"wrote {w}")


campaign_root = {}
QUIET = False

if __name__ == "__main__":
    main()
