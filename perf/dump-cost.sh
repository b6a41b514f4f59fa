#!/usr/bin/env bash
# What a trajectory dump costs: bytes per particle (and per contact) per frame, and
# milliseconds per frame, on the 950-sphere scene of the resume test (40000 steps,
# about 2100 contacts at the end), from the "output (I/O)" row of profile.csv with
# and without dumps (medians of REPS runs, interleaved).
#   perf/dump-cost.sh [REPS=3]
set -euo pipefail
cd "$(dirname "$0")/.."
reps=${1:-3}
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build --target quicksand >/dev/null
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
base=$(grep -v "^checkpoint_every" tests/scenes/resume.toml)
for v in none:0:false particles:1000:false contacts:1000:true; do
  IFS=: read -r name every contacts <<<"$v"
  { echo "$base"; echo "dump_every = $every"; echo "dump_contacts = $contacts"; } > "$tmp/$name.toml"
done
declare -A io
for r in $(seq 1 "$reps"); do
  for name in none particles contacts; do
    build/quicksand run "$tmp/$name.toml" --out "$tmp/$name" --steps 40000 -t 1 -q
    io[$name]+="$(awk -F, '$1 == "output (I/O)" {print $2}' "$tmp/$name/profile.csv") "
  done
done
median() { tr ' ' '\n' <<<"$1" | grep . | sort -g | awk '{a[NR]=$1} END {print (NR % 2 ? a[(NR+1)/2] : (a[NR/2]+a[NR/2+1])/2)}'; }
frames=$(($(wc -l < "$tmp/particles/dump/index.csv") - 1))
last=$(tail -1 "$tmp/contacts/dump/index.csv")
contacts=$(cut -d, -f5 <<<"$last")
b_p=$(stat -c %s "$tmp/particles/dump/frame_000000040000.h5")
b_c=$(stat -c %s "$tmp/contacts/dump/frame_000000040000.h5")
m0=$(median "${io[none]}"); m1=$(median "${io[particles]}"); m2=$(median "${io[contacts]}")
awk -v f="$frames" -v bp="$b_p" -v bc="$b_c" -v m="$contacts" -v m0="$m0" -v m1="$m1" -v m2="$m2" 'BEGIN {
  printf "frames %d of 950 particles; I/O seconds (medians): no dumps %.3f, particles %.3f, with contacts %.3f\n", f, m0, m1, m2
  printf "bytes per particle per frame %.0f (frame %d B); per contact %.0f (%d contacts, frame %d B)\n", bp / 950, bp, (bc - bp) / m, m, bc
  printf "ms per frame: particles %.2f, with contacts %.2f\n", 1000 * (m1 - m0) / f, 1000 * (m2 - m0) / f
}'
