# Shared steps of the perf/ scripts (sourced after `cd` to the project's top level).

# Installs what is missing (scripts/install-deps.sh: LIGGGHTS among it), builds qs_bench
# (Release) and makes the dense periodic N-sphere sample perf/results/denseN.lmp once
# (cached; `qs_bench prepare`); sets $state to its path.
bench_build_and_sample() {
  local n=$1
  bash scripts/install-deps.sh >/dev/null
  cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
  cmake --build build --target qs_bench >/dev/null
  mkdir -p perf/results
  state=perf/results/dense$n.lmp
  if [ ! -f "$state" ]; then
    echo "preparing the dense $n-sphere sample (once; cached in perf/results/)..."
    build/qs_bench prepare "$n" "$state" | tail -n 1
  fi
}

# LAMMPS for the peer comparisons: installs the Debian package lammps if `lmp` is
# missing, checks that it has pair_style granular (GRANULAR package: the hertz/material
# + mindlin + sds model of qs_bench's in.lammps) and sets $lammps_version.
ensure_lammps() {
  if ! command -v lmp >/dev/null; then
    echo "installing LAMMPS (Debian package lammps)..."
    local sudo=""
    [ "$(id -u)" -ne 0 ] && sudo="sudo"
    $sudo apt-get update >/dev/null
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y lammps >/dev/null
  fi
  local help
  help=$(lmp -h 2>&1 || true)
  if ! grep -qE '(^|[[:space:]])granular([[:space:]]|$)' <<< "$help"; then
    echo "this lmp has no pair_style granular (GRANULAR package); cannot time LAMMPS on the same model" >&2
    exit 1
  fi
  lammps_version=$(sed -n 's/^Large-scale Atomic\/Molecular Massively Parallel Simulator - //p' <<< "$help")
}

# One MPI run of CODE (liggghts or lmp) on INPUT with R ranks, in DIR (where the input
# and its data file are), with further ARGS for the code (e.g. -var NAME VALUE): log
# DIR/LOG, screen output DIR/screen.LOG; no standard input (mpirun would read a loop's
# input). Returns the run's exit status.
run_mpi() {
  local dir=$1 code=$2 input=$3 r=$4 log=$5
  shift 5
  (cd "$dir" && mpirun --allow-run-as-root --oversubscribe -np "$r" "$code" -in "$input" -log "$log" "$@" < /dev/null > "screen.$log" 2>&1)
}

# The 1, 5 and 15 minute load averages.
load_average() { cut -d' ' -f1-3 /proc/loadavg; }

# The common start of the peer comparisons (vs-liggghts.sh, vs-peers.sh): LAMMPS, the
# build, the dense 15625-sphere sample, and a work directory (removed on exit) holding
# `qs_bench export`'s LIGGGHTS and LAMMPS inputs for STEPS steps. Sets $lammps_version,
# $state, $work and $load_start (the load average now).
peers_setup() {
  local steps=$1
  ensure_lammps
  bench_build_and_sample 15625
  work=$(mktemp -d)
  trap 'rm -rf "$work"' EXIT
  build/qs_bench export "$state" "$work" "$steps" > "$work/export.txt"
  load_start=$(load_average)
}

# quicksand's part of timing round K of REPS: `qs_bench time` (its defaults) for STEPS
# steps with 1 and then 2 threads; the JSON lines in $work/qs_T.K.json.
# time_quicksand_round K REPS STEPS [qs_bench time options, e.g. skin=auto]
time_quicksand_round() {
  local k=$1 reps=$2 steps=$3
  shift 3
  for t in 1 2; do
    echo "round $k of $reps: quicksand, $t thread(s), $steps steps $*..."
    build/qs_bench time "$state" "$steps" "$t" 1 "$@" > "$work/qs_$t.$k.json"
  done
}
