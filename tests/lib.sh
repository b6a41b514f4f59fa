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

# The tiny case of the campaign tests (test_campaign.sh, test_slurm.sh): PA, mu_1 0.2, a
# loose servo, shear at 10 /s for at most 4 cycles.  Usage: campaign_case FILE SEED COUNT
campaign_case() {
  cat > "$1" <<TOML
[case]
name = "s$2"
[sample]
count = $3
seed = $2
[engine]
dt = 1e-8
[preparation]
mu_1 = 0.2
stage1_wall_velocity = 0.5
[preparation.servo]
max_strain_rate = 20.0
tolerance = 0.1
quiet_ratio = 5e-2
hold_steps = 200
[output]
checkpoint_interval = 2000
[shear]
gamma_dot = 10.0
record_interval = 100
glue_thickness = 0.6
max_cycles = 4
TOML
}
