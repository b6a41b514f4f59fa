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

# A tiny case: PA, mu_1 0.2, a servo, shear at 10 /s for at most 4 cycles.
#   Usage: tiny_case FILE NAME SEED COUNT TOLERANCE QUIET_RATIO HOLD_STEPS OUTPUT_TABLE SHEAR_LINES
# OUTPUT_TABLE (lines before [shear], e.g. an [output] table) and SHEAR_LINES (the first
# lines of [shear]) may be empty.
tiny_case() {
  local file="$1" name="$2" seed="$3" count="$4" tolerance="$5" quiet_ratio="$6" hold_steps="$7"
  local output_table="$8" shear_lines="$9"
  {
    cat <<TOML
[case]
name = "$name"
[sample]
count = $count
seed = $seed
[run]
dt = 1e-8
[preparation]
mu_1 = 0.2
stage1_wall_velocity = 0.5
[preparation.servo]
max_strain_rate = 20.0
tolerance = $tolerance
quiet_ratio = $quiet_ratio
hold_steps = $hold_steps
TOML
    if [ -n "$output_table" ]; then printf '%s\n' "$output_table"; fi
    echo "[shear]"
    if [ -n "$shear_lines" ]; then printf '%s\n' "$shear_lines"; fi
    cat <<TOML
gamma_dot = 10.0
record_interval = 100
glue_thickness = 0.6
max_cycles = 4
TOML
  } > "$file"
}

# The case of the campaign tests (test_campaign.sh, test_slurm.sh): a loose servo and
# checkpoints every 2000 steps.  Usage: campaign_case FILE SEED COUNT
campaign_case() {
  tiny_case "$1" "s$2" "$2" "$3" 0.1 5e-2 200 $'[output]\ncheckpoint_every = 2000' ""
}

# The campaign of those tests in the current folder: samples A and B (s5.toml and
# s6.toml, COUNT spheres each) x CSRs 0.3 and 0.45.  Usage: campaign_matrix NAME COUNT
campaign_matrix() {
  local seed
  for seed in 5 6; do campaign_case "s$seed.toml" "$seed" "$2"; done
  cat > camp.toml <<TOML
[campaign]
name = "$1"
csr = [0.3, 0.45]

[[sample]]
name = "A"
case = "s5.toml"

[[sample]]
name = "B"
case = "s6.toml"
TOML
}

# Every result file of campaign A equals campaign B's (logs, manifest, lock, CPU accounts,
# report aside).
same_outputs() {  # same_outputs NAME DIR_A DIR_B
  local n=0 diffs=0 f
  while IFS= read -r f; do
    n=$((n + 1))
    if ! cmp -s "$2/$f" "$3/$f"; then diffs=$((diffs + 1)); echo "  differs: $f"; fi
  done < <(cd "$2" && find . -type f ! -name log.txt ! -name manifest.toml ! -name cpu.toml ! -name .campaign.lock ! -path './report/*' | sort)
  local m
  m=$(cd "$3" && find . -type f ! -name log.txt ! -name manifest.toml ! -name cpu.toml ! -name .campaign.lock ! -path './report/*' | wc -l)
  if [ "$diffs" -eq 0 ] && [ "$n" -gt 20 ] && [ "$n" -eq "$m" ]; then ok "$1 ($n files bitwise equal)"
  else bad "$1: $diffs of $n files differ ($m files in $3)"; fi
}
