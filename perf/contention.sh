#!/usr/bin/env bash
# Two threads on a shared machine: perf/contention.sh [STEPS=2000] [REPS=3]
#
# On the 15625-sphere benchmark state (perf/results/dense15625.lmp, made once by
# `qs_bench prepare`), in REPS interleaved rounds of STEPS steps, times
#   quicksand (`qs_bench time ... skin=auto adapt`, its command line's defaults: the
#   adaptive skin and the adaptive team size; QS_FIXED_THREADS=1 fixes the team) at 1 thread and at 2
#   threads on the quiet machine, and at 2 threads with one busy process beside it
#   (`setsid nice -n 19`, a shell loop that never sleeps, in a session of its own);
#   LIGGGHTS 3.8.0 at its best settings of perf/vs-peers.sh (skin 2 um, its default atom
#   sort) at 1 rank and 2 ranks quiet, and 2 ranks with the same busy process.
# Writes perf/results/contention.json (every run, the medians, the ratios, the machine,
# the scheduler's autogroup setting, which decides how much CPU a niced process in
# another session takes) and prints a table. The target of the engine: quicksand's
# loaded 2-thread speed at least its quiet 1-thread speed.
# Run it on an otherwise idle machine: pause any campaign first (SIGSTOP/SIGCONT).
set -euo pipefail
cd "$(dirname "$0")/.."
source perf/lib.sh
steps=${1:-2000}
reps=${2:-3}
# The adaptive team size, as the command line runs (QS_FIXED_THREADS=1: the fixed team).
adapt=adapt
[ "${QS_FIXED_THREADS:-0}" = 1 ] && adapt=""

bench_build_and_sample 15625
work=$(mktemp -d)
busy_pid=""
cleanup() {
  [ -n "$busy_pid" ] && kill "$busy_pid" 2>/dev/null || true
  rm -rf "$work"
}
trap cleanup EXIT
build/qs_bench export "$state" "$work" "$steps" > "$work/export.txt"
/usr/bin/python3 - "$work" "$steps" <<'PY'
import sys
sys.path.insert(0, "perf")
import peers_lib
peers_lib.write_input(sys.argv[1], "liggghts", 2e-6, "sort-default", int(sys.argv[2]), "best.liggghts")
PY

# The busy process runs in a session of its own (setsid), as a compile in another
# terminal would: with the scheduler's autogroups on, it is then a group of its own.
busy_start() {
  setsid nice -n 19 bash -c 'while :; do :; done' &
  busy_pid=$!
  sleep 0.5
}
busy_stop() {
  kill "$busy_pid" 2>/dev/null || true
  wait "$busy_pid" 2>/dev/null || true
  busy_pid=""
}

for k in $(seq "$reps"); do
  for c in q1 q2 q2L l1 l2 l2L; do
    echo "round $k of $reps: $c..."
    case $c in *L) busy_start ;; esac
    case $c in
      q1) build/qs_bench time "$state" "$steps" 1 1 skin=auto $adapt > "$work/$c.$k.json" ;;
      q2 | q2L) build/qs_bench time "$state" "$steps" 2 1 skin=auto $adapt > "$work/$c.$k.json" ;;
      l1) run_mpi "$work" liggghts best.liggghts.in 1 "$c.$k.log" ;;
      l2 | l2L) run_mpi "$work" liggghts best.liggghts.in 2 "$c.$k.log" ;;
    esac
    case $c in *L) busy_stop ;; esac
  done
done

/usr/bin/python3 - "$work" "$reps" "$steps" <<'PY'
import json, os, statistics, sys
sys.path.insert(0, "perf")
import peers_lib
work, reps, steps = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
adaptive = json.load(open(os.path.join(work, "q2.1.json"))).get("adaptive_threads", False)
runs = {}
for c in ("q1", "q2", "q2L", "l1", "l2", "l2L"):
    if c.startswith("q"):
        runs[c] = [json.load(open(os.path.join(work, f"{c}.{k}.json")))["steps_per_s"] for k in range(1, reps + 1)]
    else:
        runs[c] = [peers_lib.parse_log(os.path.join(work, f"{c}.{k}.log"))["steps_per_s"] for k in range(1, reps + 1)]
med = {c: statistics.median(v) for c, v in runs.items()}
autogroup = open("/proc/sys/kernel/sched_autogroup_enabled").read().strip() \
    if os.path.exists("/proc/sys/kernel/sched_autogroup_enabled") else "absent"
kernel = json.load(open(os.path.join(work, "q1.1.json")))["kernel"]
res = {
    "steps": steps, "repetitions": reps, "cpu_model": peers_lib.cpu_model(), "simd_architecture": kernel,
    "sched_autogroup_enabled": autogroup,
    "busy_process": "setsid nice -n 19 bash -c 'while :; do :; done' (a session of its own), started before and "
                    "killed after each loaded run",
    "quicksand": "qs_bench time perf/results/dense15625.lmp STEPS T 1 skin=auto" + (" adapt" if adaptive else ""),
    "quicksand_team_switches_loaded": [json.load(open(os.path.join(work, f"q2L.{k}.json"))).get("team_switches")
                                       for k in range(1, reps + 1)],
    "liggghts": "LIGGGHTS 3.8.0, skin 2 um, its default atom sort (perf/vs-peers.sh's best), mpirun -np R",
    "runs_steps_per_s": runs, "median_steps_per_s": med,
    "quicksand_loaded_2t_over_quiet_1t": med["q2L"] / med["q1"],
    "quicksand_quiet_2t_over_quiet_1t": med["q2"] / med["q1"],
    "liggghts_loaded_2r_over_quiet_1r": med["l2L"] / med["l1"],
    "liggghts_quiet_2r_over_quiet_1r": med["l2"] / med["l1"],
    "target_met": med["q2L"] >= med["q1"],
}
os.makedirs("perf/results", exist_ok=True)
json.dump(res, open("perf/results/contention.json", "w"), indent=1)
print(f"\n{steps} steps, medians of {reps} interleaved rounds, steps/s (autogroup {autogroup}, {res['cpu_model']}, "
      f"quicksand {kernel}):")
print(f"{'':28}{'1 quiet':>10}{'2 quiet':>10}{'2 loaded':>10}{'2L / 1':>9}")
for name, a, b, c in (("quicksand (threads)", "q1", "q2", "q2L"), ("LIGGGHTS 3.8.0 (ranks)", "l1", "l2", "l2L")):
    print(f"{name:28}{med[a]:>10.1f}{med[b]:>10.1f}{med[c]:>10.1f}{med[c] / med[a]:>9.2f}")
print("rounds:", {c: [round(x) for x in v] for c, v in runs.items()})
print(f"target (quicksand loaded 2 threads >= quiet 1 thread): {'met' if res['target_met'] else 'not met'}")
print("wrote perf/results/contention.json")
PY
