"""Shared Python of the peer comparisons (perf/vs-liggghts.sh, perf/vs-peers.sh).

Reading a LIGGGHTS or LAMMPS log, the machine's description, and the steps of
vs-peers.sh, run as subcommands from the project's top level:
  peers_lib.py plan WORK STEPS_TUNE SKIN...   writes the tuning inputs and WORK/tune.plan
  peers_lib.py choose WORK STEPS              picks the best configuration per peer and
                                              rank count; writes the timed inputs and
                                              WORK/time.plan
  peers_lib.py report WORK STEPS REPS STEPS_TUNE LAMMPS_VERSION LOAD_START
                                              writes perf/results/vs-peers.json, prints
                                              the table; exit status 1 if a check fails
WORK holds qs_bench export's in.lmp (LIGGGHTS), in.lammps (LAMMPS) and data.lmp. SI units.
"""
import json
import os
import platform
import re
import statistics
import sys


def parse_log(path):
    """One LIGGGHTS or LAMMPS run from its log: steps/s (from "Loop time"), the last
    thermo row's mean stress (trace of the virial pressure c_pv / 3, compression
    positive, Pa) and the neighbour-list builds it reports."""
    log = open(path).read()
    m = re.search(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps", log)
    if not m:
        raise ValueError(f"{path}: no 'Loop time' line (the run did not finish)")
    rows, names, hdr = [], None, None
    for line in log.splitlines():
        w = line.split()
        if w[:1] == ["Step"]:
            names = hdr = w
            continue
        if names and len(w) == len(names):
            try:
                rows.append([float(x) for x in w])
            except ValueError:
                pass
        if line.startswith("Loop time"):
            names = None
    last = {k.removeprefix("c_"): v for k, v in zip(hdr, rows[-1])}
    builds = re.search(r"Neighbor list builds = (\d+)", log)
    dangerous = re.search(r"Dangerous builds = (\d+)", log)
    # Warnings, each once (LIGGGHTS writes the text of some on the next line).
    lines = log.splitlines()
    warnings = [l.strip() if l.strip() != "WARNING:" or k + 1 == len(lines) else "WARNING: " + lines[k + 1].strip()
                for k, l in enumerate(lines) if l.startswith("WARNING")]
    return {"steps": int(m.group(3)), "steps_per_s": int(m.group(3)) / float(m.group(1)),
            "mean_stress_end": (last["pv[1]"] + last["pv[2]"] + last["pv[3]"]) / 3,
            "neighbor_list_builds": int(builds.group(1)) if builds else None,
            "dangerous_builds": int(dangerous.group(1)) if dangerous else None,
            "warnings": list(dict.fromkeys(warnings))}


def cpu_model():
    return next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")),
                platform.processor())


def load_average():
    """The 1, 5 and 15 minute load averages, as perf/lib.sh's load_average prints them."""
    return " ".join(open("/proc/loadavg").read().split()[:3])


# ---- vs-peers.sh -------------------------------------------------------------------

PEERS = {"liggghts": {"name": "LIGGGHTS 3.8.0", "code": "liggghts", "export": "in.lmp"},
         "lammps": {"name": "LAMMPS", "code": "lmp", "export": "in.lammps"}}
EXPORT_SKIN = 2.75e-5  # qs_bench export's skin (paper_system): the equal-skin reference
RANKS = (1, 2)
# The tuning options besides the skin, per peer: label -> (what it means, the input edit).
# An edit is (pattern, replacement) on one line of the export; "{cut}" stands for the
# neighbour cut-off, the largest contact distance (the largest diameter) plus the skin.
LIGGGHTS_EXPORT_SORT = r"^atom_modify map array sort 0 0\.0$"
LAMMPS_NEIGH_MODIFY = r"^neigh_modify delay 0 every 1 check yes$"
OPTIONS = {
    "liggghts": {
        "no-sort": ("atom_modify sort 0 0.0 (as exported: no spatial sort)", None),
        "sort-default": ("atom_modify default: sort every 1000 steps, bins of half the neighbour cut-off",
                         (LIGGGHTS_EXPORT_SORT, "atom_modify map array")),
        "sort-cutoff-bins": ("atom_modify sort 1000 <neighbour cut-off>: sort every 1000 steps, cut-off-sized bins",
                             (LIGGGHTS_EXPORT_SORT, "atom_modify map array sort 1000 {cut:.17g}")),
    },
    "lammps": {
        "bins-default": ("neighbour bins of half the neighbour cut-off (LAMMPS' default; atoms sorted every 1000 steps)",
                         None),
        "bins-cutoff": ("neigh_modify binsize <neighbour cut-off>: cut-off-sized neighbour bins",
                        (LAMMPS_NEIGH_MODIFY, "neigh_modify delay 0 every 1 check yes binsize {cut:.17g}")),
    },
}
REFERENCE_OPTION = {"liggghts": "no-sort", "lammps": "bins-default"}


def edit_once(text, pattern, replacement):
    """text with the one line matching pattern replaced; fails if it is not exactly one
    (the export changed)."""
    new, n = re.subn(pattern, lambda _: replacement, text, flags=re.M)
    if n != 1:
        raise SystemExit(f"vs-peers: expected one line matching {pattern!r} in the export, found {n}")
    return new


def largest_diameter(data_file):
    """Largest diameter (m) in a LIGGGHTS/LAMMPS data file (Atoms rows: id type diameter density x y z)."""
    text = open(data_file).read()
    atoms = text.split("\nAtoms", 1)[1].split("\nVelocities", 1)[0]
    return max(float(w[2]) for w in (l.split() for l in atoms.splitlines()) if len(w) >= 7)


def write_input(work, peer, skin, option, steps, name):
    """The export's input for peer with the skin, the option and the number of steps
    changed; written to WORK/NAME.in (beside the data file). Returns the option's line."""
    text = open(os.path.join(work, PEERS[peer]["export"])).read()
    text = edit_once(text, r"^neighbor \S+ bin$", f"neighbor {skin:.17g} bin")
    text = edit_once(text, r"^thermo \d+$", f"thermo {steps}")
    text = edit_once(text, r"^run \d+$", f"run {steps}")
    edit = OPTIONS[peer][option][1]
    line = None
    if edit:
        line = edit[1].format(cut=largest_diameter(os.path.join(work, "data.lmp")) + skin)
        text = edit_once(text, edit[0], line)
    open(os.path.join(work, name + ".in"), "w").write(text)
    return line


def config_name(peer, ranks, skin, option):
    return f"{peer}.r{ranks}.skin{skin * 1e6:g}um.{option}"


def plan(work, steps_tune, skins):
    """Every tuning configuration: its input, and a line `name code ranks` in WORK/tune.plan."""
    skins = sorted(set(skins) | {EXPORT_SKIN})
    configs, lines = [], []
    for peer in PEERS:
        for ranks in RANKS:
            for skin in skins:
                for option, (meaning, _) in OPTIONS[peer].items():
                    name = config_name(peer, ranks, skin, option)
                    line = write_input(work, peer, skin, option, steps_tune, name)
                    configs.append({"name": name, "engine": peer, "ranks": ranks, "skin_m": skin,
                                    "option": option, "option_meaning": meaning, "option_line": line})
                    lines.append(f"{name} {PEERS[peer]['code']} {ranks}")
    json.dump({"skins_m": skins, "configurations": configs}, open(os.path.join(work, "tune.json"), "w"), indent=1)
    open(os.path.join(work, "tune.plan"), "w").write("\n".join(lines) + "\n")


def tuned(work):
    """The tuning configurations with their results (a failed run: status and the last
    line of its screen output)."""
    t = json.load(open(os.path.join(work, "tune.json")))
    for c in t["configurations"]:
        try:
            c.update(parse_log(os.path.join(work, c["name"] + ".log")), status="ok")
        except (OSError, ValueError, IndexError) as e:
            screen = os.path.join(work, "screen." + c["name"] + ".log")
            lines = [l.strip() for l in open(screen).read().splitlines() if l.strip()] if os.path.exists(screen) else []
            # The code's own complaint (ERROR lines), else the end of what it printed.
            c.update(status="failed", error=str(e),
                     code_said=list(dict.fromkeys(l for l in lines if l.startswith("ERROR"))) or lines[-3:])
    return t


def best_of(configs):
    """{peer: {ranks: the fastest configuration that ran}}."""
    best = {}
    for peer in PEERS:
        for ranks in RANKS:
            ok = [c for c in configs if c["engine"] == peer and c["ranks"] == ranks and c["status"] == "ok"]
            if not ok:
                raise SystemExit(f"vs-peers: no {peer} configuration with {ranks} rank(s) ran")
            best.setdefault(peer, {})[ranks] = max(ok, key=lambda c: c["steps_per_s"])
    return best


def choose(work, steps):
    """The timed inputs: each peer's best configuration per rank count at STEPS steps
    (WORK/time.plan: `peer code ranks`), and the untimed equal-skin reference, the export's
    LIGGGHTS input at STEPS steps (ref.liggghts.in)."""
    best = best_of(tuned(work)["configurations"])
    lines = []
    for peer, per in best.items():
        for ranks, c in per.items():
            write_input(work, peer, c["skin_m"], c["option"], steps, f"time.{peer}.r{ranks}")
            lines.append(f"{peer} {PEERS[peer]['code']} {ranks}")
            print(f"best {PEERS[peer]['name']}, {ranks} rank(s): skin {c['skin_m'] * 1e6:g} um, {c['option']} "
                  f"({c['steps_per_s']:.1f} steps/s in the tuning run)")
    write_input(work, "liggghts", EXPORT_SKIN, REFERENCE_OPTION["liggghts"], steps, "ref.liggghts")
    open(os.path.join(work, "time.plan"), "w").write("\n".join(lines) + "\n")


def relative(a, b):
    return (a - b) / abs(b)


def report(work, steps, reps, steps_tune, lammps_version, load_start):
    t = tuned(work)
    configs = t["configurations"]
    best = best_of(configs)
    skin_bound = float(os.environ.get("PEER_SKIN_BOUND", "1e-6"))
    lammps_bound = float(os.environ.get("LAMMPS_STRESS_BOUND", "0.02"))
    # Tuning checks: every configuration of a peer against that peer's reference (the
    # export's skin and options, 1 rank); a skin, a sort or a bin size changes only the
    # lists and the summation order, not the physics.
    refs = {peer: next(c for c in configs if c["name"] == config_name(peer, 1, EXPORT_SKIN, REFERENCE_OPTION[peer]))
            for peer in PEERS}
    for peer, ref in refs.items():
        if ref["status"] != "ok":
            raise SystemExit(f"vs-peers: the reference configuration {ref['name']} failed")
    for c in configs:
        if c["status"] == "ok":
            c["mean_stress_relative_deviation_vs_reference"] = relative(c["mean_stress_end"],
                                                                        refs[c["engine"]]["mean_stress_end"])
    variants = {}
    for peer, ref in refs.items():
        ok = [c for c in configs if c["engine"] == peer and c["status"] == "ok"]
        dev = lambda cs: max((abs(c["mean_stress_relative_deviation_vs_reference"]) for c in cs), default=None)
        variants[peer] = {"reference": ref["name"], "steps": steps_tune, "max_abs_relative_deviation": dev(ok),
                          "max_abs_relative_deviation_by_skin": {f"{skin:g}": dev(c for c in ok if c["skin_m"] == skin)
                                                                 for skin in t["skins_m"]},
                          "bound": skin_bound, "pass": dev(ok) <= skin_bound}
    # Timing phase.
    qs, timed = {}, {}
    for th in RANKS:
        runs = [json.load(open(os.path.join(work, f"qs_{th}.{k}.json"))) for k in range(1, reps + 1)]
        qs[th] = {"threads": th, "median_steps_per_s": statistics.median(r["steps_per_s"] for r in runs),
                  "runs_steps_per_s": [r["steps_per_s"] for r in runs],
                  "mean_stress_end": [r["p_end"] for r in runs], "kernel": runs[0]["kernel"],
                  "particles": runs[0]["particles"], "contacts_per_particle": runs[0]["contacts_per_particle"],
                  "skin_m": runs[0]["skin"], "skin_auto": runs[0].get("skin_auto", False),
                  "listed_pairs_per_particle": runs[0].get("listed_pairs_per_particle")}
    for peer, per in best.items():
        for ranks, c in per.items():
            runs = [parse_log(os.path.join(work, f"time.{peer}.r{ranks}.{k}.log")) for k in range(1, reps + 1)]
            timed.setdefault(peer, {})[ranks] = {
                "configuration": c["name"], "skin_m": c["skin_m"], "option": c["option"],
                "option_line": c["option_line"],
                "median_steps_per_s": statistics.median(r["steps_per_s"] for r in runs),
                "runs_steps_per_s": [r["steps_per_s"] for r in runs],
                "neighbor_list_builds": [r["neighbor_list_builds"] for r in runs],
                "mean_stress_end": [r["mean_stress_end"] for r in runs]}
    fastest = {r: max(PEERS, key=lambda p: timed[p][r]["median_steps_per_s"]) for r in RANKS}
    ratio_fastest = {r: qs[r]["median_steps_per_s"] / timed[fastest[r]][r]["median_steps_per_s"] for r in RANKS}
    ratio_fastest_rounds = {r: [q / p for q, p in zip(qs[r]["runs_steps_per_s"],
                                                      timed[fastest[r]][r]["runs_steps_per_s"])] for r in RANKS}
    ratio_peer = {p: {r: qs[r]["median_steps_per_s"] / timed[p][r]["median_steps_per_s"] for r in RANKS}
                  for p in PEERS}
    # Same end state: quicksand (every timed run) against LIGGGHTS as exported (equal
    # skin, no sort, 1 rank) over the same STEPS steps, within 1e-6 as vs-liggghts.sh.
    ref = parse_log(os.path.join(work, "ref.liggghts.log"))
    p_qs = [p for r in RANKS for p in qs[r]["mean_stress_end"]]
    dev_qs = max(abs(relative(p, ref["mean_stress_end"])) for p in p_qs)
    dev_timed = {p: {r: max(abs(relative(x, ref["mean_stress_end"])) for x in timed[p][r]["mean_stress_end"])
                     for r in RANKS} for p in PEERS}
    dev_lammps = relative(timed["lammps"][1]["mean_stress_end"][-1], qs[1]["mean_stress_end"][-1])
    checks = {
        "quicksand_vs_liggghts_equal_skin": {
            "reference": f"LIGGGHTS as exported (skin {EXPORT_SKIN * 1e6:g} um, atom_modify sort 0 0.0, 1 rank), "
                         f"{steps} steps, untimed",
            "mean_stress_end_liggghts": ref["mean_stress_end"], "mean_stress_end_quicksand": p_qs,
            "neighbor_list_builds_liggghts": ref["neighbor_list_builds"],
            "max_abs_relative_deviation": dev_qs, "bound": 1e-6, "pass": dev_qs < 1e-6},
        "variants_vs_reference_tuning_runs": variants,
        "timed_best_vs_liggghts_reference_max_abs_relative_deviation": dev_timed,
        "lammps_vs_quicksand": {
            "relative_deviation": dev_lammps, "bound": lammps_bound, "within_bound": abs(dev_lammps) <= lammps_bound,
            "note": "LAMMPS' pair granular mapping differs slightly from LIGGGHTS' model (perf/vs-liggghts.sh, "
                    "docs/performance.md): only warned about"},
    }
    res = {
        "particles": qs[1]["particles"], "steps": steps, "repetitions": reps, "steps_tune": steps_tune,
        "skins_m": t["skins_m"], "cpu_model": cpu_model(), "simd_architecture": qs[1]["kernel"],
        "contacts_per_particle": qs[1]["contacts_per_particle"],
        "load_average_1_5_15_min": {"start": load_start, "end": load_average()},
        "liggghts_version": "3.8.0", "lammps_version": lammps_version,
        "configurations": configs,
        "best": {p: {r: c["name"] for r, c in per.items()} for p, per in best.items()},
        "timed": {"quicksand": qs, **timed},
        "fastest_peer": fastest, "ratio_vs_fastest_peer": ratio_fastest,
        "ratio_vs_fastest_peer_per_round": ratio_fastest_rounds, "ratio_vs_peer": ratio_peer,
        "checks": checks,
        "tuning": f"every configuration once, {steps_tune} steps; the fastest per peer and rank count is timed",
        "timing_order": "interleaved rounds: quicksand 1t, 2t, then each peer's best at 1 rank, then at 2 ranks, "
                        "repeated; medians",
    }
    os.makedirs("perf/results", exist_ok=True)
    json.dump(res, open("perf/results/vs-peers.json", "w"), indent=1)
    print_table(res, configs, skin_bound)
    ok = checks["quicksand_vs_liggghts_equal_skin"]["pass"] and all(v["pass"] for v in variants.values())
    return 0 if ok else 1


def print_table(res, configs, skin_bound):
    print(f"\ntuning ({res['steps_tune']} steps each; deviation = end mean stress relative to the peer's reference):")
    print(f"{'configuration':44}{'steps/s':>10}{'builds':>8}{'end mean stress':>20}{'deviation':>11}")
    for c in configs:
        if c["status"] != "ok":
            print(f"{c['name']:44}{'failed':>10}  {' | '.join(c['code_said'])[:120]}")
            continue
        print(f"{c['name']:44}{c['steps_per_s']:>10.1f}{c['neighbor_list_builds'] or 0:>8}"
              f"{c['mean_stress_end']:>20.10g}{c['mean_stress_relative_deviation_vs_reference']:>11.1e}")
    tm, w = res["timed"], 16
    print(f"\ntimed ({res['steps']} steps, medians of {res['repetitions']} interleaved rounds):")
    print(f"{'':36}{'1 core':>{w}}{'2 cores':>{w}}")
    row = lambda label, f: print(f"{label:36}" + "".join(f"{f(r):>{w}}" for r in RANKS))
    row("quicksand steps/s", lambda r: f"{tm['quicksand'][r]['median_steps_per_s']:.1f}")
    for p in PEERS:
        row(PEERS[p]["name"] + " steps/s (best)", lambda r: f"{tm[p][r]['median_steps_per_s']:.1f}")
    row("fastest peer", lambda r: PEERS[res["fastest_peer"][r]]["name"])
    row("ratio vs the fastest peer", lambda r: f"{res['ratio_vs_fastest_peer'][r]:.2f}")
    for p in PEERS:
        row("ratio vs " + PEERS[p]["name"], lambda r: f"{res['ratio_vs_peer'][p][r]:.2f}")
    for r in RANKS:
        print(f"ratio vs the fastest peer round by round, {r} core(s): "
              + " ".join(f"{x:.2f}" for x in res["ratio_vs_fastest_peer_per_round"][r]))
    for p in PEERS:
        for r in RANKS:
            print(f"best {PEERS[p]['name']}, {r} rank(s): {tm[p][r]['configuration']}")
    ch = res["checks"]
    q = ch["quicksand_vs_liggghts_equal_skin"]
    print(f"end mean stress: quicksand vs LIGGGHTS at equal skin {q['max_abs_relative_deviation']:.2e} relative "
          f"(bound 1e-6: {'pass' if q['pass'] else 'FAIL'})")
    for p, v in ch["variants_vs_reference_tuning_runs"].items():
        print(f"end mean stress: {PEERS[p]['name']} configurations vs {v['reference']}: at most "
              f"{v['max_abs_relative_deviation']:.2e} relative (bound {skin_bound:g}: {'pass' if v['pass'] else 'FAIL'}); "
              "by skin " + ", ".join(f"{float(k) * 1e6:g} um " + ("-" if d is None else f"{d:.1e}")
                                     for k, d in v["max_abs_relative_deviation_by_skin"].items()))
    lm = ch["lammps_vs_quicksand"]
    print(f"end mean stress: LAMMPS {lm['relative_deviation']:+.2e} relative to quicksand"
          + ("" if lm["within_bound"] else f" (warning: above the {lm['bound']:.0%} sanity bound)"))
    print(f"CPU {res['cpu_model']}, quicksand SIMD {res['simd_architecture']}; load average (1, 5, 15 min): "
          f"{res['load_average_1_5_15_min']['start']} at the start, {res['load_average_1_5_15_min']['end']} at the end")
    print("wrote perf/results/vs-peers.json")


def main(argv):
    cmd, work = argv[1], argv[2]
    if cmd == "plan":
        plan(work, int(argv[3]), [float(s) for s in argv[4:]])
    elif cmd == "choose":
        choose(work, int(argv[3]))
    elif cmd == "report":
        return report(work, int(argv[3]), int(argv[4]), int(argv[5]), argv[6], argv[7])
    else:
        raise SystemExit(f"peers_lib.py: unknown command {cmd!r}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
