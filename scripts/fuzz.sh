#!/usr/bin/env bash
# Long input fuzzing: tests/fuzz/fuzz.py for hours, one seed after another, against a
# build's quicksand (the sanitizer build finds more: build-asan/quicksand).
#   scripts/fuzz.sh [BINARY] [HOURS] [FIRST_SEED]
# Failing mutants are kept in /var/tmp/quicksand-fuzz/seed-<S>/failures/ with their
# command and output; the script stops at the first seed that finds one.
set -euo pipefail
cd "$(dirname "$0")/.."
bin="${1:-build-asan/quicksand}"; hours="${2:-4}"; seed="${3:-1000}"
end=$(( $(date +%s) + ${hours%.*} * 3600 ))
root=/var/tmp/quicksand-fuzz; mkdir -p "$root"
export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:allocator_may_return_null=0}" UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1}"
while [ "$(date +%s)" -lt "$end" ]; do
  if ! /usr/bin/python3 tests/fuzz/fuzz.py "$bin" --cases 2000 --seed "$seed" --work "$root/seed-$seed"; then
    echo "fuzz.sh: seed $seed found failures: $root/seed-$seed/failures"; exit 1
  fi
  seed=$((seed + 1))
done
echo "fuzz.sh: no failure up to seed $((seed - 1))"
