# Helpers shared by the shell tests (source it): counters, one line per check, and
# `expect`, which runs a command and checks its exit status and output.
fail=0; pass=0
ok() { echo "ok   $1"; pass=$((pass + 1)); }
bad() { echo "FAIL $1"; fail=$((fail + 1)); }
expect() {  # expect NAME WANT_RC(0|nonzero: an error exit, not a signal) PATTERN -- command...
  local name="$1" want="$2" pat="$3"; shift 4
  local out rc
  out=$("$@" 2>&1); rc=$?
  if { [ "$want" = 0 ] && [ $rc -ne 0 ]; } || { [ "$want" != 0 ] && { [ $rc -eq 0 ] || [ $rc -ge 128 ]; }; } ||
     ! grep -q -- "$pat" <<<"$out"; then
    bad "$name (rc=$rc): $out"
  else
    ok "$name"
  fi
}
# The summary line and the exit status of the test.
finish() {
  echo "$pass passed, $fail failed"
  [ $fail -eq 0 ]
}
