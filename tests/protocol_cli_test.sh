#!/usr/bin/env bash
# The study's commands end to end on a tiny sample: prepare, a sweep of two CSRs equal
# bit for bit to single shear runs, a shear test killed with -9 and resumed equal to an
# uninterrupted one, and refusals that name the culprit.
# Usage: protocol_cli_test.sh QUICKSAND_BINARY
set -u
source "$(dirname "$0")/lib.sh"
qs="$1"
src="$(cd "$(dirname "$0")/.." && pwd)"
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
tiny_case "$tmp/tiny.toml" tiny 5 216 0.05 1e-2 500 "" "csr = 0.3"
expect prepare 0 "prepared: $tmp/prep/prepared.h5" -- "$qs" prepare "$tmp/tiny.toml" --out "$tmp/prep" --threads 1
for k in 1 2 3 4; do [ -s "$tmp/prep/PA_stage$k.h5" ] || bad "PA_stage$k.h5 missing"; done
expect gradation 0 "D50" -- cat "$tmp/prep/gradation.txt"
# A scene of one's own on the prepared sample: the upper wall moves down for 500 steps.
cat > "$tmp/onprep.toml" <<TOML
[run]
dt = 1e-8
steps = 500
[[wall]]
name = "upper_z"
axis = "z"
side = "upper"
velocity = [0, 0, -0.001]
[[wall]]
name = "lower_z"
axis = "z"
[output]
directory = "$tmp/onprep"
TOML
expect run-from-prepared 0 "changed: wall\[upper_z\].velocity: \[0, 0, 0\] in the checkpoint, \[0, 0, -0.001\]" -- \
  "$qs" run "$tmp/onprep.toml" --from "$tmp/prep/prepared.h5" -t 1
[ "$(wc -l < "$tmp/onprep/final_particles.csv")" = 217 ] && ok "run --from prepared.h5 ran the sample's 216 spheres" ||
  bad "run --from prepared.h5: $(ls "$tmp/onprep")"
# Scene files and case files: each command names the kind it was given.
expect check-case 0 "valid; dt = .* 4 stages" -- "$qs" check "$tmp/tiny.toml"
expect prepare-scene nonzero "is a scene file (it has scene tables such as \[domain\] and no \[case\]): .quicksand run. runs it" -- \
  "$qs" prepare "$src/examples/default.toml" --out "$tmp/never"
expect run-case nonzero "is a case file (it has \[case\]): .quicksand prepare. runs it" -- \
  "$qs" run "$tmp/tiny.toml" --out "$tmp/never"
[ ! -e "$tmp/never" ] && ok "a refused kind of file creates no folder" || bad "a refused file created $tmp/never"
# The old name of [output] checkpoint_every still works, with a warning; both at once are refused.
sed 's/^\[shear\]/[output]\ncheckpoint_interval = 500\n[shear]/' "$tmp/tiny.toml" > "$tmp/old.toml"
expect old-key-warns 0 "WARNING: .*checkpoint_interval is deprecated; call it checkpoint_every" -- "$qs" check "$tmp/old.toml"
sed 's/^\[shear\]/[output]\ncheckpoint_interval = 500\ncheckpoint_every = 500\n[shear]/' "$tmp/tiny.toml" > "$tmp/both.toml"
expect both-keys-refused nonzero "checkpoint_interval.*is the old name of checkpoint_every" -- "$qs" check "$tmp/both.toml"
# [engine], the old name of [run] in case files: a warning, and the same case as with [run].
grep -q "^\[run\]" "$tmp/tiny.toml" || bad "tiny.toml has no [run] table"
sed 's/^\[run\]/[engine]/' "$tmp/tiny.toml" > "$tmp/eng.toml"
expect old-table-warns 0 "WARNING: .*\[engine\] is deprecated; call the table \[run\]" -- "$qs" check "$tmp/eng.toml"
expect old-table-same-case nonzero "prepared.h5 there comes from this same case" -- "$qs" prepare "$tmp/eng.toml" --out "$tmp/prep"
expect info-decimal 0 "prep.stage=5, .*status=done" -- "$qs" info "$tmp/prep/prepared.h5"
expect info-exact 0 "prep.rng=[0-9 ]\{80,\}" -- "$qs" info --exact "$tmp/prep/prepared.h5"
# Redirected to a file, a run shows its progress while it runs (--progress-every).
"$qs" prepare "$tmp/tiny.toml" --out "$tmp/prog" --threads 1 --progress-every 0.2 > "$tmp/prog.log" 2>&1 &
pid=$!; seen=0
for _ in $(seq 1 300); do
  if grep -q "steps/s" "$tmp/prog.log" 2>/dev/null; then kill -0 "$pid" 2>/dev/null && seen=1; break; fi
  sleep 0.1
done
wait "$pid"
[ "$seen" = 1 ] && ok "a redirected prepare writes progress lines while it runs" ||
  bad "no progress line in the redirected output while it ran: $(head -c 300 "$tmp/prog.log")"

expect single 0 "shear: " -- "$qs" shear "$tmp/tiny.toml" --from "$tmp/prep/prepared.h5" --csr 0.25 --out "$tmp/single" -t 1
# series.h5 is self-describing: provenance, units, the CSV's columns.
hash=$("$qs" info "$tmp/prep/prepared.h5" | sed -n 's/^  hash \([^,]*\),.*/\1/p')
/usr/bin/python3 - "$tmp/single" "$hash" "$tmp/tiny.toml" <<'PY' && ok "series.h5: provenance, units and the CSV's columns" || bad "series.h5 provenance/units"
import csv, sys, h5py, numpy as np
d, want_hash, case = sys.argv[1], sys.argv[2], sys.argv[3]
f = h5py.File(d + "/series.h5", "r")
a = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in f.attrs.items()}
assert a["sample_hash"] == want_hash, (a["sample_hash"], want_hash)
assert a["engine_version"].startswith("0.") or "rev" in a["engine_version"], a["engine_version"]
assert a["dt"] > 0 and a["case_hash"].startswith("fnv1a64:")
assert "[shear]" in a["case_text"]
g = f["series"]
for name, unit in (("p", "Pa"), ("time", "s"), ("sigma", "Pa"), ("gamma", "1")):
    u = g[name].attrs["units"]
    assert (u.decode() if isinstance(u, bytes) else u) == unit, (name, u)
rows = list(csv.DictReader(open(d + "/series.csv")))
assert [int(r["quarters"]) for r in rows] == list(g["quarters"][:])
assert [float(r["cycle"]) for r in rows] == list(g["cycle"][:])
assert [float(r["s_xy"]) for r in rows] == list(g["sigma"][:, 0, 1])
PY
# Trajectory dumps at the shear test's control points change nothing of the test, and
# end with the final state.
tiny_case "$tmp/tinyd.toml" tiny 5 216 0.05 1e-2 500 $'[output]\ndump_every = 20000\ndump_contacts = true' "csr = 0.3"
expect shear-dump 0 "shear: " -- "$qs" shear "$tmp/tinyd.toml" --from "$tmp/prep/prepared.h5" --csr 0.25 --out "$tmp/sdump" -t 1
cmp -s "$tmp/single/series.csv" "$tmp/sdump/series.csv" && ok "a dumping shear test gives the same series" ||
  bad "dumps changed the shear series"
end_step=$("$qs" info "$tmp/sdump/shear_end.h5" | sed -n "s/.*', step \([0-9]*\),.*/\1/p")
frames=$(($(wc -l < "$tmp/sdump/dump/index.csv") - 1))
last=$(tail -1 "$tmp/sdump/dump/index.csv" | cut -d, -f1)
[ "$frames" -ge 3 ] && [ "$last" = "$end_step" ] && [ -s "$tmp/sdump/dump.xdmf" ] &&
  ok "shear dumps: $frames frames, the last at the end step $end_step" ||
  bad "shear dumps: $frames frames, last at $last, end step $end_step"
expect sweep 0 "2 of 2 cases finished, 0 failed" -- "$qs" sweep "$tmp/tiny.toml" --from "$tmp/prep/prepared.h5" --csr 0.25,0.35 --out "$tmp/sweep" -j 2
if cmp -s "$tmp/single/series.csv" "$tmp/sweep/csr-0.25/series.csv"; then ok "sweep case equals the single run bit for bit"; else bad "sweep csr-0.25 differs from the single run"; fi
[ -s "$tmp/sweep/csr-0.35/series.h5" ] && ok "second sweep case has its series" || bad "sweep csr-0.35 has no series.h5"
# The shear test starts at the prepared p over the volume between the glued layers, and
# `analyze` of its end state measures the stress as the test did (its last row's p).
grep -q "p at the start .* kPa (stress volume: between the glued layers)" <<<"$("$qs" shear "$tmp/tiny.toml" --from "$tmp/prep/prepared.h5" --csr 0.25 --out "$tmp/single2" -t 1)" &&
  ok "shear names its stress volume and p at the start" || bad "shear's start line"
last_p=$(tail -n 1 "$tmp/single/series.csv" | cut -d, -f5)
an_p=$("$qs" analyze "$tmp/single/shear_end.h5" --json | sed -n 's/.*"p":\([^,]*\),.*/\1/p')
awk -v a="$last_p" -v b="$an_p" 'BEGIN { exit !(a > 0 && (a - b) * (a - b) <= 1e-18 * a * a) }' &&
  ok "analyze of shear_end.h5: p = the series' last p ($an_p)" || bad "analyze p $an_p, series' last p $last_p"

# kill -9 mid-run, then resume: the series equals the uninterrupted run's.
sed -i 's/^\[shear\]/[output]\ncheckpoint_every = 2000\n[shear]/' "$tmp/tiny.toml"
"$qs" shear "$tmp/tiny.toml" --from "$tmp/prep/prepared.h5" --csr 0.25 --out "$tmp/killed" -t 1 -q &
pid=$!
for _ in $(seq 1 600); do [ -s "$tmp/killed/checkpoint.h5" ] && [ -s "$tmp/killed/cpu.toml" ] && break; sleep 0.05; done
sleep 0.$((RANDOM % 5))
kill -9 $pid 2>/dev/null; wait $pid 2>/dev/null
if [ -s "$tmp/killed/shear_end.h5" ]; then echo "note: the run finished before the kill"; fi
cpu_killed=$(sed -n 's/^cpu_seconds = //p' "$tmp/killed/cpu.toml" 2>/dev/null)
[ -n "$cpu_killed" ] && ok "a checkpoint writes the case's CPU account ($cpu_killed s)" || bad "no cpu.toml beside the checkpoint"
expect resume 0 "" -- "$qs" resume "$tmp/killed" -t 1
cpu_end=$(sed -n 's/^cpu_seconds = //p' "$tmp/killed/cpu.toml" 2>/dev/null)
awk -v a="${cpu_killed:-x}" -v b="${cpu_end:-0}" 'BEGIN { exit !(a + 0 == a && b > a) }' &&
  ok "the resumed attempt adds its CPU to the killed one's ($cpu_killed -> $cpu_end s)" ||
  bad "CPU account after the resume: $cpu_end s, at the kill: $cpu_killed s"
if cmp -s "$tmp/single/series.csv" "$tmp/killed/series.csv"; then ok "resumed shear equals the uninterrupted run bit for bit"; else bad "resumed shear differs"; fi
h5dump -d /particles/x "$tmp/single/shear_end.h5" > "$tmp/a.txt" 2>/dev/null
h5dump -d /particles/x "$tmp/killed/shear_end.h5" > "$tmp/b.txt" 2>/dev/null
if [ -s "$tmp/a.txt" ] && diff -q <(tail -n +3 "$tmp/a.txt") <(tail -n +3 "$tmp/b.txt") >/dev/null; then ok "final positions equal"; else bad "final positions differ"; fi

# Refusals naming the culprit.
expect shear-from-stage nonzero "is not a prepared sample" -- "$qs" shear "$tmp/tiny.toml" --from "$tmp/prep/PA_stage2.h5" --out "$tmp/x"
expect shear-from-shear nonzero "is not a prepared sample" -- "$qs" shear "$tmp/tiny.toml" --from "$tmp/single/shear_end.h5" --out "$tmp/x"
sed 's/^mu_1 = 0.2$/mu_1 = 0.3/' "$tmp/tiny.toml" > "$tmp/other.toml"
expect other-case nonzero "preparation.mu_1 changed" -- "$qs" shear "$tmp/other.toml" --from "$tmp/prep/prepared.h5" --out "$tmp/x"
expect bad-csr nonzero "--csr" -- "$qs" sweep "$tmp/tiny.toml" --from "$tmp/prep/prepared.h5" --csr 0.2,abc
expect csr-range nonzero "csr" -- "$qs" shear "$tmp/tiny.toml" --from "$tmp/prep/prepared.h5" --csr 5
printf '[shear]\ncsr = 0.2\nspeed = 3\n' > "$tmp/bad.toml"
expect unknown-key nonzero "unknown key 'shear.speed'" -- "$qs" prepare "$tmp/bad.toml"
expect resume-nothing nonzero "checkpoint.h5" -- "$qs" resume "$tmp"
finish
