#!/usr/bin/env bash
# Fresh Debian 12 machine -> installed dependencies, a Release build with the whole
# test suite run under ctest (including LIGGGHTS 3.8.0 parity), then an
# AddressSanitizer + UndefinedBehaviorSanitizer build running the unit tests and the
# input fuzzing (label fuzz).
# Set QS_SKIP_SANITIZE=1 to skip the sanitizer pass.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
jobs=$(nproc)
# Tests run side by side (ctest -j) on a shared machine: OpenMP threads that sleep
# when idle, one thread unless a test sets its own count (the determinism tests do).
export OMP_WAIT_POLICY=PASSIVE OMP_NUM_THREADS=1

cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DQS_WERROR=ON
cmake --build build -j "$jobs"
(cd build && ctest --output-on-failure -j "$jobs")

if [ "${QS_SKIP_SANITIZE:-0}" != 1 ]; then
  cmake -S . -B build-asan -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DQS_SANITIZE=ON -DQS_PYTHON=OFF
  cmake --build build-asan -j "$jobs"
  (cd build-asan && ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1 \
     ctest --output-on-failure -j "$jobs" -L "unit|fuzz")
fi
