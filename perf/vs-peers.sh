#!/usr/bin/env bash
# Side-by-side speed of quicksand against its peers, each tuned as its users would tune it.
#   perf/vs-peers.sh [STEPS=2000] [REPS=3] [STEPS_TUNE=1000]
# The state of perf/vs-liggghts.sh: the dense 15625-sphere periodic sample (prepared once
# into perf/results/dense15625.lmp), exported by `qs_bench export` to LIGGGHTS 3.8.0
# (in.lmp) and LAMMPS pair granular (in.lammps, the same data file; the model mapping and
# where it differs are in perf/vs-liggghts.sh and docs/performance.md).
# 1. Tuning: every configuration runs once for STEPS_TUNE steps, at 1 and at 2 MPI ranks:
#    LIGGGHTS at each skin (the `neighbor` line; the export has quicksand's 27.5 um) with
#    no spatial sort (as exported: atom_modify sort 0 0.0), its default sort (every 1000
#    steps, bins of half the neighbour cut-off) and a sort every 1000 steps with
#    cut-off-sized bins; LAMMPS at each skin with its default neighbour bins (half the
#    cut-off) and `neigh_modify binsize` = the cut-off. The cut-off is the largest
#    diameter plus the skin. The fastest configuration per peer and rank count is kept.
# 2. Timing: quicksand (`qs_bench time ... skin=auto`: its default, the adaptive skin; 1 and
#    2 threads) and each peer's
#    best at 1 and 2 ranks, STEPS steps, in REPS interleaved rounds (every configuration
#    once per round, so all sample the same spells of load); medians; quicksand's ratio
#    against the fastest peer at each core count and against each peer.
# 3. Same end state: quicksand (at its adaptive skin) against LIGGGHTS as exported (27.5 um, no sort, 1 rank;
#    one untimed run of STEPS steps) within 1e-6 relative in end mean stress; and, over the
#    tuning runs, every configuration of a peer against that peer's reference (27.5 um,
#    its export's options, 1 rank): a skin, a sort or a bin size changes the lists and the
#    summation order, not the physics, so the deviations should be round-off sized; they
#    are recorded, and one above PEER_SKIN_BOUND (default 1e-6) fails. The exit status is
#    1 if a check fails. LAMMPS' deviation from quicksand (a slightly different model) only
#    warns above LAMMPS_STRESS_BOUND (default 0.02). Every log's "Neighbor list builds"
#    is recorded (a smaller skin rebuilds more often).
# Writes perf/results/vs-peers.json (every configuration tried, the best ones, the timed
# medians and rounds, the ratios, the checks, the CPU, quicksand's SIMD architecture, the
# load average at the start and end) and prints a table. Run it on a quiet machine: the
# tuning compares single short runs.
# PEER_SKINS restricts the skins (m; default "2e-6 5e-6 1e-5 2.75e-5"; 2.75e-5, the
# reference, is always added), e.g. a quick check of the script:
#   PEER_SKINS="5e-6 2.75e-5" perf/vs-peers.sh 30 1 20
set -euo pipefail
cd "$(dirname "$0")/.."
source perf/lib.sh
steps=${1:-2000}
reps=${2:-3}
steps_tune=${3:-1000}
read -r -a skins <<< "${PEER_SKINS:-2e-6 5e-6 1e-5 2.75e-5}"
peers_setup "$steps"  # sets $lammps_version, $state, $work, $load_start

/usr/bin/python3 perf/peers_lib.py plan "$work" "$steps_tune" "${skins[@]}"
n=$(wc -l < "$work/tune.plan")
k=0
while read -r name code r; do
  k=$((k + 1))
  echo "tuning $k of $n: $name ($steps_tune steps)..."
  # A configuration the code rejects is recorded as failed (the report shows why).
  run_mpi "$work" "$code" "$name.in" "$r" "$name.log" || echo "  $name failed (exit status $?)"
done < "$work/tune.plan"

/usr/bin/python3 perf/peers_lib.py choose "$work" "$steps"
for k in $(seq "$reps"); do
  time_quicksand_round "$k" "$reps" "$steps" skin=auto  # quicksand's default skin
  for r in 1 2; do
    while read -r peer code ranks; do
      [ "$ranks" = "$r" ] || continue
      echo "round $k of $reps: $peer, $r rank(s), best configuration..."
      run_mpi "$work" "$code" "time.$peer.r$r.in" "$r" "time.$peer.r$r.$k.log"
    done < "$work/time.plan"
  done
done
echo "LIGGGHTS as exported (skin 27.5 um, no sort, 1 rank), $steps steps, untimed: the equal-skin reference..."
run_mpi "$work" liggghts ref.liggghts.in 1 ref.liggghts.log

/usr/bin/python3 perf/peers_lib.py report "$work" "$steps" "$reps" "$steps_tune" "$lammps_version" "$load_start"
