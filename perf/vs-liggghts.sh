#!/usr/bin/env bash
# Side-by-side speed of quicksand and LIGGGHTS 3.8.0 on the same dense sample.
#   perf/vs-liggghts.sh [STEPS=5000] [REPS=3]
# Builds Release, makes (once; cached in perf/results/) a dense 15625-particle periodic
# sample at p ~ 100 kPa with the paper's materials and dt = 2e-9 s, exports the same
# state to LIGGGHTS, then times quicksand with 1 and 2 threads and LIGGGHTS with 1 and
# 2 MPI ranks on the same steps, REPS runs each, and prints medians and ratios. Writes
# perf/results/vs-liggghts.json. Both codes must end at the same mean stress (1e-6
# relative), so the speed is for the same work. Run it on a quiet machine.
# Note: the Debian LIGGGHTS build runs this model combination (hertz + history +
# epsd3) in its generic, non-whitelisted path (it says so in a warning; its authors
# quote up to 20% slower than the specialised path).
set -euo pipefail
cd "$(dirname "$0")/.."
steps=${1:-5000}
reps=${2:-3}
bash scripts/install-deps.sh >/dev/null
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build --target qs_bench >/dev/null
mkdir -p perf/results
state=perf/results/dense15625.lmp
if [ ! -f "$state" ]; then
  echo "preparing the dense sample (once; a few minutes)..."
  build/qs_bench prepare 15625 "$state"
fi
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
build/qs_bench export "$state" "$work" "$steps" >/dev/null

for t in 1 2; do
  echo "quicksand, $t thread(s), $reps runs of $steps steps..."
  build/qs_bench time "$state" "$steps" "$t" "$reps" > "$work/qs_$t.json"
done
for r in 1 2; do
  for k in $(seq "$reps"); do
    echo "LIGGGHTS, $r rank(s), run $k of $reps..."
    (cd "$work" && mpirun --allow-run-as-root --oversubscribe -np "$r" liggghts -in in.lmp -log "log.$r.$k" > "screen.$r.$k" 2>&1)
  done
done

/usr/bin/python3 - "$work" "$steps" "$reps" <<'PY'
import json, re, statistics, sys, platform, os
work, steps, reps = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
qs = {t: json.load(open(f"{work}/qs_{t}.json")) for t in (1, 2)}
lig, lig_p = {}, {}
for r in (1, 2):
    rates = []
    for k in range(1, reps + 1):
        log = open(f"{work}/log.{r}.{k}").read()
        m = re.search(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps", log)
        rates.append(int(m.group(3)) / float(m.group(1)))
        rows, names = [], None
        for line in log.splitlines():
            w = line.split()
            if w[:1] == ["Step"]: names = w; continue
            if names and len(w) == len(names):
                try: rows.append([float(x) for x in w])
                except ValueError: pass
            if line.startswith("Loop time"): names = None
        hdr = [l for l in log.splitlines() if l.split()[:1] == ["Step"]][0].split()
        last = dict(zip(hdr, rows[-1]))
        lig_p[r] = (last["pv[1]"] + last["pv[2]"] + last["pv[3]"]) / 3
    lig[r] = statistics.median(rates)
cpu = next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")), platform.processor())
p_qs = qs[1]["p_end"]
dev = max(abs(p_qs - lig_p[1]) / abs(lig_p[1]), abs(qs[2]["p_end"] - lig_p[1]) / abs(lig_p[1]))
res = {
  "particles": qs[1]["particles"], "steps": steps, "repetitions": reps,
  "quicksand_1t_steps_per_s": qs[1]["steps_per_s"], "quicksand_2t_steps_per_s": qs[2]["steps_per_s"],
  "liggghts_1r_steps_per_s": lig[1], "liggghts_2r_steps_per_s": lig[2],
  "ratio_1t_vs_1r": qs[1]["steps_per_s"] / lig[1], "ratio_2t_vs_2r": qs[2]["steps_per_s"] / lig[2],
  "contacts_per_particle": qs[1]["contacts_per_particle"], "ns_per_contact_1t": qs[1]["ns_per_contact"],
  "pair_kernel_ns_per_contact_1t": qs[1]["pair_kernel_ns_per_contact"],
  "cpu_model": cpu, "simd_architecture": qs[1]["kernel"],
  "mean_stress_end_quicksand": p_qs, "mean_stress_end_liggghts": lig_p[1],
  "mean_stress_relative_deviation": dev, "same_end_state_within_1e-6": dev < 1e-6,
  "quicksand_runs_steps_per_s": {1: qs[1]["runs"], 2: qs[2]["runs"]},
  "note": "Debian liggghts 3.8.0 runs hertz/history/epsd3 in its generic (non-whitelisted) path; medians of the runs",
}
os.makedirs("perf/results", exist_ok=True)
json.dump(res, open("perf/results/vs-liggghts.json", "w"), indent=2)
print(f"{'':24}{'1 core':>14}{'2 cores':>14}")
print(f"{'quicksand steps/s':24}{res['quicksand_1t_steps_per_s']:>14.1f}{res['quicksand_2t_steps_per_s']:>14.1f}")
print(f"{'LIGGGHTS steps/s':24}{lig[1]:>14.1f}{lig[2]:>14.1f}")
print(f"{'ratio':24}{res['ratio_1t_vs_1r']:>14.2f}{res['ratio_2t_vs_2r']:>14.2f}")
print(f"contacts/particle {res['contacts_per_particle']:.3f}, {res['ns_per_contact_1t']:.1f} ns per contact-step (1 thread), SIMD {res['simd_architecture']}")
print(f"end mean stress: quicksand {p_qs:.10g} Pa, LIGGGHTS {lig_p[1]:.10g} Pa, relative deviation {dev:.2e}")
print("wrote perf/results/vs-liggghts.json")
sys.exit(0 if dev < 1e-6 else 1)
PY
