#!/usr/bin/env bash
# The default build is one portable x86-64 binary: no instruction beyond the x86-64
# baseline (SSE2) outside the SIMD kernels' AVX2 and AVX-512 levels (functions whose
# names carry the level: qs::simd_level::avx2/avx512 and xsimd's avx2/avx512 code),
# so it cannot die of an illegal instruction on an older CPU before the run-time
# dispatch has chosen. Then every SIMD level this CPU can run is forced in turn
# (QS_SIMD) and must give the scalar reference's bits (the SimdKernel tests), and a
# bad QS_SIMD is refused with a message naming it.
#   usage: test_portable.sh QUICKSAND QS_TESTS
set -uo pipefail
qs=${1:?usage: test_portable.sh QUICKSAND QS_TESTS}
tests=${2:?usage: test_portable.sh QUICKSAND QS_TESTS}
fail=0

if "$qs" --version | grep -q 'kernels: native'; then
  echo "QS_NATIVE build: the instruction check does not apply"
else
  offenders=$(objdump -d --no-show-raw-insn -C "$qs" | awk -F'\t' '
    /^[0-9a-f]+ <.*>:$/ { fn = $0; next }
    NF >= 2 { split($2, w, " "); m = w[1]
      if (m ~ /^v/ || m ~ /^(shlx|shrx|sarx|andn|bzhi|pdep|pext|tzcnt|lzcnt|popcnt|rorx|mulx|kmov.*|kand.*|kor.*)$/)
        if (fn !~ /avx512/ && fn !~ /avx2/) { bad[fn]++; ex[fn] = m } }
    END { for (f in bad) print bad[f], ex[f], f }' | sort -rn)
  if [[ -n $offenders ]]; then
    echo "instructions beyond x86-64 baseline outside the SIMD levels (count, example, function):"
    head -20 <<<"$offenders"
    fail=1
  else
    echo "ok: no AVX/BMI instruction outside the SIMD kernels' levels"
  fi
fi

for level in sse2 avx2 avx512; do
  if ! QS_SIMD=$level "$qs" --version > /dev/null 2>&1; then
    echo "skip: level $level ($(QS_SIMD=$level "$qs" --version 2>&1 | tail -1))"
    continue
  fi
  name=$(QS_SIMD=$level "$qs" --version | sed -n 's/^kernels: \([^ ]*\) .*/\1/p')
  out=$(QS_SIMD=$level "$tests" --gtest_filter='SimdKernel.*' 2>&1)
  if [[ $? -ne 0 ]] || ! grep -q "arch $name," <<<"$out"; then
    echo "FAILED: level $level ($name)"; tail -30 <<<"$out"; fail=1
  else
    echo "ok: level $level ($name): $(grep -c '^\[       OK \]' <<<"$out") SimdKernel tests give the scalar bits"
  fi
done

msg=$(QS_SIMD=avx1024 "$qs" --version 2>&1); rc=$?
if [[ $rc -ne 2 ]] || ! grep -q "QS_SIMD: SIMD level 'avx1024'" <<<"$msg"; then
  echo "FAILED: QS_SIMD=avx1024 gave exit $rc: $msg"; fail=1
else
  echo "ok: QS_SIMD=avx1024 refused: $msg"
fi
exit $fail
