#!/usr/bin/env bash
# Command-line checks: exit codes and messages of the quicksand binary on good and
# bad input. Usage: cli_test.sh QUICKSAND_BINARY SOURCE_DIR
set -u
qs="$1"; src="$2"
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
fail=0; pass=0
expect() {  # expect NAME WANT_RC(0|nonzero) PATTERN -- command...
  local name="$1" want="$2" pat="$3"; shift 4
  local out rc
  out=$("$@" 2>&1); rc=$?
  if { [ "$want" = 0 ] && [ $rc -ne 0 ]; } || { [ "$want" != 0 ] && [ $rc -eq 0 ]; } || ! grep -q -- "$pat" <<<"$out"; then
    echo "FAIL $name (rc=$rc): $out"; fail=$((fail + 1))
  else
    echo "ok   $name"; pass=$((pass + 1))
  fi
}
expect help 0 "Subcommands" -- "$qs" --help
expect version 0 "0\." -- "$qs" --version
expect missing-file nonzero "does not exist" -- "$qs" run "$tmp/none.toml"
sed 's/^skin = /skim = /' "$src/examples/default.toml" > "$tmp/bad_key.toml"
expect unknown-key nonzero "unknown key 'run.skim'" -- "$qs" run "$tmp/bad_key.toml"
sed 's/^restitution = 0.8/restitution = 0.01/' "$src/examples/default.toml" > "$tmp/bad_e.toml"
expect restitution nonzero "'contact.restitution' must be in (0.05, 1]" -- "$qs" check "$tmp/bad_e.toml"
sed 's/^dt = 1e-6/dt = 1e-5/' "$src/examples/default.toml" > "$tmp/big_dt.toml"
expect large-dt nonzero "exceeds 0.2 x min(Rayleigh" -- "$qs" check "$tmp/big_dt.toml"
expect short-run 0 "done: 500 steps" -- "$qs" run "$src/examples/default.toml" --steps 500 --out "$tmp/out"
[ -s "$tmp/out/thermo.csv" ] && [ -s "$tmp/out/final_particles.csv" ] || { echo "FAIL outputs missing"; fail=$((fail + 1)); }
expect export 0 "done: 10 steps" -- "$qs" run "$src/examples/default.toml" --steps 10 --out "$tmp/out2" --liggghts
grep -q "pair_style gran model hertz tangential history rolling_friction epsd3" "$tmp/out2/liggghts/in.lmp" || { echo "FAIL LIGGGHTS input missing"; fail=$((fail + 1)); }
# Every shipped case and campaign file is valid (what a new user runs first).
for f in "$src"/examples/demo.toml "$src"/examples/paper/P?-?.toml; do
  expect "case $(basename "$f")" 0 ": valid; dt = " -- "$qs" prepare "$f" --dry-run --out "$tmp/dry"
done
for f in "$src"/examples/demo-campaign.toml "$src"/examples/paper/prepare.toml "$src"/examples/paper/campaign.toml; do
  expect "campaign $(basename "$f")" 0 "prepare" -- "$qs" campaign "$f" --dry-run --out "$tmp/dry-campaign"
done
echo "$pass passed, $fail failed"
[ $fail -eq 0 ]
