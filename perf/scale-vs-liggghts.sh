#!/usr/bin/env bash
# Cost per particle-step against N for quicksand and LIGGGHTS 3.8.0, 1 thread / 1 rank.
#   perf/scale-vs-liggghts.sh [STEPS=100] [REPS=3]
# The scene of `qs_bench scale`: K x K x K periodic copies of a dense 2197-sphere sample
# (prepared once into perf/results/dense2197.lmp), K = 1, 2, 4, 8 (2197 to 1124864
# spheres). quicksand's column is `qs_bench scale` (the same 20-step window of each size,
# repeated). LIGGGHTS runs STEPS steps of the same exported state, REPS times per size
# (median of its "Loop time"), with its default spatial sort (atom_modify sort every
# 1000 steps, applied at set-up) instead of the parity exports' `sort 0 0.0`: this is a
# speed comparison, and LIGGGHTS without sorting would be slower at large N. It shows how
# much of the growth with N is the machine's (caches, memory) rather than one engine's.
# Writes perf/results/scaling-vs-liggghts.json and prints a table. A few minutes.
set -euo pipefail
cd "$(dirname "$0")/.."
source perf/lib.sh
steps=${1:-100}
reps=${2:-3}
bench_build_and_sample 2197  # sets $state
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

for k in 1 2 4 8; do
  mkdir -p "$work/k$k"
  build/qs_bench export "$state" "$work/k$k" "$steps" "$k" > /dev/null
  sed -i 's/^atom_modify map array sort 0 0.0$/atom_modify map array/' "$work/k$k/in.lmp"
  grep -q '^atom_modify map array$' "$work/k$k/in.lmp" || { echo "export changed: no atom_modify line to edit" >&2; exit 1; }
done
# Interleaved rounds, as in vs-liggghts.sh: in each round every size runs once in each
# code, one after the other, so both sample the same spells of load on a shared host.
for r in $(seq "$reps"); do
  for k in 1 2 4 8; do
    echo "round $r of $reps, K = $k: quicksand (qs_bench scale), LIGGGHTS ($steps steps)..."
    OMP_NUM_THREADS=1 build/qs_bench scale "$state" 1 "$k" > "$work/k$k/qs.$r"
    (cd "$work/k$k" && mpirun --allow-run-as-root -np 1 liggghts -in in.lmp -log "log.$r" > "screen.$r" 2>&1)
  done
done

/usr/bin/python3 - "$work" "$steps" "$reps" <<'PY'
import json, re, statistics, sys, platform
work, steps, reps = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
rows = []
for k in (1, 2, 4, 8):
    ns, qns, n, mem, qrows = [], [], None, None, []
    for r in range(1, reps + 1):
        log = open(f"{work}/k{k}/log.{r}").read()
        m = re.search(r"Loop time of ([0-9.eE+-]+) on 1 procs for (\d+) steps with (\d+) atoms", log)
        n = int(m.group(3))
        ns.append(1e9 * float(m.group(1)) / (int(m.group(2)) * n))
        mm = re.search(r"Memory usage per processor = ([0-9.eE+-]+) Mbytes", log)
        mem = float(mm.group(1)) * 2**20 / n if mm else None
        q = json.loads(next(l for l in open(f"{work}/k{k}/qs.{r}") if l.startswith("JSON "))[5:])[0]
        assert q["particles"] == n, (q["particles"], n)
        qns.append(q["ns_per_particle_step"])
        qrows.append(q)
    rows.append({"particles": n, "liggghts_ns_per_particle_step": statistics.median(ns), "liggghts_runs": ns,
                 "liggghts_bytes_per_particle": mem, "quicksand_ns_per_particle_step": statistics.median(qns),
                 "quicksand_runs": qns, "quicksand_scale_rows": qrows})
l0, q0 = rows[0]["liggghts_ns_per_particle_step"], rows[0]["quicksand_ns_per_particle_step"]
print("| N | quicksand ns per particle-step | relative | LIGGGHTS ns per particle-step | relative | LIGGGHTS / quicksand |")
print("|---|---|---|---|---|---|")
for r in rows:
    q, l = r["quicksand_ns_per_particle_step"], r["liggghts_ns_per_particle_step"]
    r["quicksand_relative"], r["liggghts_relative"], r["speed_ratio"] = q / q0, l / l0, l / q
    print(f"| {r['particles']} | {q:.1f} | {q / q0:.2f} | {l:.1f} | {l / l0:.2f} | {l / q:.2f} |")
out = {"steps_liggghts": steps, "rounds": reps, "window_quicksand": rows[0]["quicksand_scale_rows"][0]["steps"],
       "cpu": next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")), platform.processor()),
       "note": "1 thread / 1 rank; K^3 periodic copies of perf/results/dense2197.lmp; LIGGGHTS with its default atom sort",
       "load_end": " ".join(open("/proc/loadavg").read().split()[:3]), "rows": rows}
json.dump(out, open("perf/results/scaling-vs-liggghts.json", "w"), indent=1)
print("wrote perf/results/scaling-vs-liggghts.json")
PY
