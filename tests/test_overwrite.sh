#!/usr/bin/env bash
# Output ownership: a command refuses a folder that holds another run's results, naming
# them (and, for prepare, how the case there differs), unless --overwrite, which moves
# them into replaced-<k>/; a folder in use by another command is refused.
# Usage: test_overwrite.sh QUICKSAND_BINARY
set -u
source "$(dirname "$0")/lib.sh"
qs="$1"
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
tiny_case "$tmp/tiny.toml" tiny 5 216 0.05 1e-2 500 "" "csr = 0.3"
expect prepare 0 "prepared:" -- "$qs" prepare "$tmp/tiny.toml" --out "$tmp/p" -t 1
sum_p=$(sha256sum "$tmp/p/prepared.h5" | cut -c1-64)
expect prepare-again-refused nonzero "comes from this same case" -- "$qs" prepare "$tmp/tiny.toml" --out "$tmp/p" -t 1
sed 's/^mu_1 = 0.2$/mu_1 = 0.3/' "$tmp/tiny.toml" > "$tmp/other.toml"
expect prepare-other-case-lists-keys nonzero "preparation.mu_1 changed" -- "$qs" prepare "$tmp/other.toml" --out "$tmp/p" -t 1
[ "$(sha256sum "$tmp/p/prepared.h5" | cut -c1-64)" = "$sum_p" ] && ok "the refused prepares left prepared.h5 as it was" ||
  bad "prepared.h5 changed under a refused prepare"

# shear twice into one folder: the second is refused, the first result stays.
expect shear-first 0 "shear: " -- "$qs" shear "$tmp/tiny.toml" --from "$tmp/p/prepared.h5" --csr 0.35 --out "$tmp/x" -t 1
sum_x=$(sha256sum "$tmp/x/series.csv" | cut -c1-64)
expect shear-twice-refused nonzero "holds another run's results (.*series.h5" -- \
  "$qs" shear "$tmp/tiny.toml" --from "$tmp/p/prepared.h5" --csr 0.4 --out "$tmp/x" -t 1
[ "$(sha256sum "$tmp/x/series.csv" | cut -c1-64)" = "$sum_x" ] && ok "the refused shear left the CSR 0.35 result" ||
  bad "series.csv changed under a refused shear"
# --overwrite: the old result moves to replaced-1/, the new one takes its place.
expect shear-overwrite 0 "moved the earlier results" -- \
  "$qs" shear "$tmp/tiny.toml" --from "$tmp/p/prepared.h5" --csr 0.4 --out "$tmp/x" -t 1 --overwrite
[ "$(sha256sum "$tmp/x/replaced-1/series.csv" | cut -c1-64)" = "$sum_x" ] && ok "--overwrite kept the old series in replaced-1/" ||
  bad "replaced-1/series.csv is not the old series"
[ -s "$tmp/x/series.csv" ] && [ "$(sha256sum "$tmp/x/series.csv" | cut -c1-64)" != "$sum_x" ] &&
  ok "--overwrite wrote the new series" || bad "no new series after --overwrite"
expect overwrite-again 0 "replaced-2" -- \
  "$qs" shear "$tmp/tiny.toml" --from "$tmp/p/prepared.h5" --csr 0.4 --out "$tmp/x" -t 1 --overwrite
# A shear test into its sample's own folder is refused (with --overwrite it would move the sample).
expect shear-into-sample-folder nonzero "is the folder of the sample" -- \
  "$qs" shear "$tmp/tiny.toml" --from "$tmp/p/prepared.h5" --out "$tmp/p" -t 1 --overwrite
[ -s "$tmp/p/prepared.h5" ] && ok "the sample stayed in place" || bad "the sample was moved"
# prepare --overwrite moves the sample, its stage files and its shear folders aside.
"$qs" shear "$tmp/tiny.toml" --from "$tmp/p/prepared.h5" --csr 0.3 -t 1 -q --out "$tmp/p/csr-0.3" || bad "shear into the sample folder"
expect prepare-overwrite 0 "prepared:" -- "$qs" prepare "$tmp/other.toml" --out "$tmp/p" -t 1 --overwrite
[ -s "$tmp/p/replaced-1/prepared.h5" ] && [ -d "$tmp/p/replaced-1/csr-0.3" ] && [ ! -e "$tmp/p/csr-0.3" ] &&
  ok "prepare --overwrite moved the old sample and its shear folder into replaced-1/" ||
  bad "prepare --overwrite: $(ls "$tmp/p" "$tmp/p/replaced-1" 2>&1 | tr '\n' ' ')"

# (The sample in p/ is now other.toml's.)
# A folder whose lock another process holds is refused by every command that writes it.
mkdir -p "$tmp/busy"
flock "$tmp/busy/.quicksand.lock" sleep 30 &
holder=$!
for _ in $(seq 1 50); do flock -n "$tmp/busy/.quicksand.lock" true 2>/dev/null || break; sleep 0.1; done
expect concurrent-shear-refused nonzero "folder '$tmp/busy' is in use" -- \
  "$qs" shear "$tmp/other.toml" --from "$tmp/p/prepared.h5" --out "$tmp/busy" -t 1
expect concurrent-prepare-refused nonzero "is in use" -- "$qs" prepare "$tmp/other.toml" --out "$tmp/busy" -t 1
cp "$tmp/x/shear_end.h5" "$tmp/busy/checkpoint.h5"
expect concurrent-resume-refused nonzero "is in use" -- "$qs" resume "$tmp/busy" -t 1
kill "$holder" 2>/dev/null; wait "$holder" 2>/dev/null
[ ! -e "$tmp/busy/series.h5" ] && ok "nothing was written into the busy folder" || bad "a refused command wrote into the busy folder"
# Two real commands at once on one folder: exactly one runs.
"$qs" shear "$tmp/other.toml" --from "$tmp/p/prepared.h5" --out "$tmp/both" -t 1 -q > "$tmp/a.log" 2>&1 & a=$!
"$qs" shear "$tmp/other.toml" --from "$tmp/p/prepared.h5" --out "$tmp/both" -t 1 -q > "$tmp/b.log" 2>&1 & b=$!
wait $a; ra=$?; wait $b; rb=$?
if { [ $ra -eq 0 ] && [ $rb -ne 0 ] && [ $rb -lt 128 ]; } || { [ $rb -eq 0 ] && [ $ra -ne 0 ] && [ $ra -lt 128 ]; }; then
  ok "two shears at once into one folder: one ran, the other was refused ($(cat "$tmp/a.log" "$tmp/b.log" | grep -o "is in use\|holds another run's results" | head -1))"
else bad "two shears at once: exit codes $ra and $rb: $(cat "$tmp/a.log" "$tmp/b.log")"; fi
finish
