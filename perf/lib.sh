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
