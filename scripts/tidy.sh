#!/usr/bin/env bash
# clang-tidy with the tree's .clang-tidy over every source of the layers and the
# front end (not tests or benchmarks), from an existing build's compile_commands.json.
# Compiler warnings are the compiler's job (GCC, -Werror in CI; clang reads -Wconversion
# more widely), so clang's own diagnostics are off here: only the checks count.
#   usage: scripts/tidy.sh [BUILD_DIR]      (default build; exit 1 on any finding)
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build}
[[ -f $build/compile_commands.json ]] || { echo "no $build/compile_commands.json: configure first"; exit 2; }
command -v clang-tidy > /dev/null || { echo "clang-tidy not found (apt-get install clang-tidy): skipped"; exit 77; }
git ls-files 'state/*.cpp' 'kernels/*.cpp' 'engine/*.cpp' 'measures/*.cpp' 'checkpoint/*.cpp' 'protocols/*.cpp' \
  'analysis/*.cpp' 'app/*.cpp' |
  xargs -P "$(nproc)" -n 4 clang-tidy -p "$build" --quiet --extra-arg=-Wno-everything 2>/dev/null | tee /tmp/qs-tidy.$$ || true
if grep -q 'error:\|warning:' /tmp/qs-tidy.$$; then rm -f /tmp/qs-tidy.$$; echo "tidy: findings above"; exit 1; fi
rm -f /tmp/qs-tidy.$$
echo "tidy: no findings"
