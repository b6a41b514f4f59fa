#!/usr/bin/env bash
# Live logs: a command's progress reaches a redirected stdout and <out>/log.txt while it
# runs (not when it ends), a kill -9 leaves the lines written so far, every preparation
# stage ends with a summary line, and SIGTERM stops `run` with a checkpoint that
# `resume` continues to the same end as an uninterrupted run.
# Usage: test_live_log.sh QUICKSAND_BINARY SOURCE_DIR
set -u
source "$(dirname "$0")/lib.sh"
qs="$1"; src="$2"
tmp=$(mktemp -d); trap 'kill -9 $(jobs -p) 2>/dev/null; rm -rf "$tmp"' EXIT

# wait_for FILE PATTERN PID SECONDS: true when FILE matches PATTERN while PID still runs.
wait_for() {
  local file="$1" pat="$2" pid="$3" t=0
  while [ $t -lt $(($4 * 10)) ]; do
    if grep -q -- "$pat" "$file" 2>/dev/null; then kill -0 "$pid" 2>/dev/null && return 0; return 1; fi
    kill -0 "$pid" 2>/dev/null || return 1
    sleep 0.1; t=$((t + 1))
  done
  return 1
}

# 1. run, stdout redirected to a file: progress lines appear there and in log.txt as it goes.
"$qs" run "$src/examples/default.toml" --out "$tmp/r" --steps 200000 -t 1 --progress-every 0.2 > "$tmp/r.out" 2>&1 &
pid=$!
wait_for "$tmp/r.out" "^run | step [0-9]*/200000" $pid 60 && ok "run: a progress line reached the redirected stdout while running" ||
  bad "run: no progress line in the redirected stdout while running: $(cat "$tmp/r.out")"
wait_for "$tmp/r/log.txt" "^run | step" $pid 60 && ok "run: log.txt has progress lines while running" ||
  bad "run: no progress line in log.txt while running"
# 2. SIGTERM: a checkpoint at the current step, exit 128 + 15, and resume finishes the run.
kill -TERM $pid; wait $pid; rc=$?
[ $rc -eq 143 ] && ok "run: SIGTERM exits with 143" || bad "run: SIGTERM gave exit status $rc"
grep -q "interrupted: stopped by signal 15 at step" "$tmp/r.out" && ok "run: SIGTERM says where it stopped" ||
  bad "run: no interruption message: $(tail -3 "$tmp/r.out")"
grep -q "interrupted: stopped by signal 15" "$tmp/r/log.txt" && ok "run: the interruption is in log.txt" ||
  bad "run: log.txt lacks the interruption"
head -1 "$tmp/r/log.txt" | grep -q "^# quicksand .* run " && ok "run: log.txt starts with the command line" ||
  bad "run: log.txt header: $(head -1 "$tmp/r/log.txt")"
expect run-resume 0 "done: resumed at step" -- "$qs" resume "$tmp/r" -t 1
grep -c "^# quicksand .* resume " "$tmp/r/log.txt" | grep -q "^1$" && ok "resume appended its part to log.txt" ||
  bad "resume did not append to log.txt"
"$qs" run "$src/examples/default.toml" --out "$tmp/s" --steps 200000 -t 1 -q --progress-every 0.2 > "$tmp/s.out" 2>&1 ||
  bad "the straight run failed: $(tail -3 "$tmp/s.out")"
cmp -s "$tmp/r/final_particles.csv" "$tmp/s/final_particles.csv" && cmp -s "$tmp/r/thermo.csv" "$tmp/s/thermo.csv" &&
  ok "run stopped by SIGTERM and resumed = the straight run, bitwise" || bad "the SIGTERM-resumed run differs from the straight run"
[ ! -s "$tmp/s.out" ] && ok "run -q: nothing on stdout" || bad "run -q printed: $(head -3 "$tmp/s.out")"
grep -q '^run | ' "$tmp/s/log.txt" && grep -q '^done: 200000 steps' "$tmp/s/log.txt" &&
  ok "run -q: progress and the end still in log.txt" || bad "run -q: log.txt lacks progress or the end"

# 3. prepare: stage summaries, and kill -9 leaves what was written.
tiny_case "$tmp/tiny.toml" tiny 5 216 0.05 1e-2 500 "" ""
"$qs" prepare "$tmp/tiny.toml" --out "$tmp/p" -t 1 --progress-every 0.2 > "$tmp/p.out" 2>&1 &
pid=$!
wait_for "$tmp/p/log.txt" "^done: PA stage 1: .* steps, .* s simulated, .* wall; sigma_x .* kPa.*; e = .*, z = .*, z_m = " $pid 120 &&
  ok "prepare: stage 1 summary line in log.txt while running" || bad "prepare: no stage 1 summary: $(tail -3 "$tmp/p/log.txt")"
wait_for "$tmp/p/log.txt" "^PA stage 2: .* | sigma_x [-0-9.]* / 10 kPa, sigma_y [-0-9.]* / 10 kPa, sigma_z [-0-9.]* / 10 kPa | .*Ek/Ee" $pid 120 &&
  ok "prepare: labelled stresses against their targets" || bad "prepare: no labelled stage 2 progress: $(tail -2 "$tmp/p/log.txt")"
kill -9 $pid; wait $pid 2>/dev/null
lines=$(grep -c '^PA stage' "$tmp/p/log.txt")
[ "$lines" -ge 2 ] && ok "prepare: kill -9 left $lines progress lines in log.txt" || bad "prepare: log.txt after kill -9: $(cat "$tmp/p/log.txt")"
grep -q "^PA stage" "$tmp/p.out" && ok "prepare: progress lines in the redirected stdout" || bad "prepare: no progress in stdout"
finish
