#!/usr/bin/env bash
# A stability guard tripping in `quicksand run`: two spheres approach with a time step
# 50x above the limit (allow_large_dt = true) and checkpoints every 10 steps. The run
# must exit non-zero with the guard's message, and the checkpoint written before the
# trip must be untouched and readable (`quicksand info`).
# Usage: test_guard_cli.sh QUICKSAND_BINARY
set -u
qs="$1"
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
fail=0
cat > "$tmp/blowup.toml" <<TOML
[run]
dt = 1e-4
steps = 1000
allow_large_dt = true
guard_every = 1

[domain]
lo = [0.0, 0.0, 0.0]
hi = [0.01, 0.01, 0.01]

[[material]]
name = "sand"
density = 2650
youngs_modulus = 7e8
poisson_ratio = 0.25

[[particle]]
id = 1
position = [0.002, 0.005, 0.005]
radius = 0.001
velocity = [0.1, 0.0, 0.0]

[[particle]]
id = 2
position = [0.005, 0.005, 0.005]
radius = 0.001
velocity = [-0.1, 0.0, 0.0]

[output]
directory = "$tmp/out"
thermo_every = 1
checkpoint_every = 10
TOML
out=$("$qs" run "$tmp/blowup.toml" 2>&1); rc=$?
echo "$out" | tail -3
if [ $rc -eq 0 ]; then echo "FAIL the run exited 0"; fail=1; fi
grep -q "quicksand: error: instability at step 5[0-9]: " <<<"$out" || { echo "FAIL no guard message"; fail=1; }
grep -q "likely cause: the time step is too large" <<<"$out" || { echo "FAIL no likely cause"; fail=1; }
grep -qi "nan" <<<"$out" && { echo "FAIL NaN in the output"; fail=1; }
info=$("$qs" info "$tmp/out/checkpoint.h5" 2>&1); irc=$?
echo "$info" | head -5
[ $irc -eq 0 ] || { echo "FAIL info on the last checkpoint (rc=$irc): $info"; fail=1; }
grep -q "step 50\b\|step: 50\b\|step *= *50\b" <<<"$info" || { echo "FAIL the checkpoint is not the one of step 50"; fail=1; }
# No thermo row of the tripped step: the last row is the step before it, and no NaN.
trip=$(sed -n 's/.*instability at step \([0-9]*\):.*/\1/p' <<<"$out" | head -1)
last=$(tail -1 "$tmp/out/thermo.csv" | cut -d, -f1)
[ -n "$trip" ] && [ "$last" = "$((trip - 1))" ] || { echo "FAIL last thermo row is step $last, trip at step $trip"; fail=1; }
grep -qi "nan" "$tmp/out/thermo.csv" && { echo "FAIL NaN in thermo.csv"; fail=1; }
# The default cadence (guards every 100 steps): the check before each checkpoint write
# catches the state first, at the step-60 checkpoint; the step-50 one stays.
sed -i '/^guard_every = 1$/d' "$tmp/blowup.toml"
rm -rf "$tmp/out"
out=$("$qs" run "$tmp/blowup.toml" 2>&1); rc=$?
echo "$out" | tail -1
[ $rc -ne 0 ] || { echo "FAIL default cadence: the run exited 0"; fail=1; }
grep -q "quicksand: error: instability at step 60: " <<<"$out" || { echo "FAIL default cadence: not caught at the step-60 checkpoint"; fail=1; }
info=$("$qs" info "$tmp/out/checkpoint.h5" 2>&1) || { echo "FAIL default cadence: last checkpoint unreadable: $info"; fail=1; }
grep -q "step 50\b" <<<"$info" || { echo "FAIL default cadence: the checkpoint is not the one of step 50"; fail=1; }
[ $fail -eq 0 ] && echo "ok guard_cli"
exit $fail
