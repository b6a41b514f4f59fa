#!/usr/bin/env bash
# kill -9 and resume: a run killed at a random moment after its first checkpoint and
# resumed with `quicksand resume` ends with the same thermo.csv, final_particles.csv
# (%.17g: every double exact) and final checkpoint, byte for byte, as a run never
# interrupted. Also the refusals of resume, info and import.
# Usage: test_resume.sh QUICKSAND_BINARY SOURCE_DIR [STEPS]
# STEPS (default 40000, the scene's) shortens the run for slow (sanitizer) builds;
# checkpoints are then every STEPS/20 steps.
set -u
source "$(dirname "$0")/lib.sh"
qs="$1"; src="$2"; steps="${3:-40000}"
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
cd "$tmp" || exit 1
if ! "$qs" --help 2>&1 | grep -q "^  resume"; then
  echo "SKIPPED: this quicksand binary has no resume/info/import commands (app/checkpoint_cmd.hpp not wired into main)"
  exit 77
fi
sed "s/^steps = 40000/steps = $steps/; s/^checkpoint_every = 2000/checkpoint_every = $((steps / 20))/" \
  "$src/tests/scenes/resume.toml" > scene.toml
same() {  # same NAME FILE_A FILE_B
  if cmp -s "$2" "$3"; then ok "$1"; else bad "$1: $2 and $3 differ"; diff <(head -c 2000 "$2") <(head -c 2000 "$3") | head -5; fi
}
now() { date +%s.%N; }

t0=$(now)
"$qs" run scene.toml --out ref --threads 1 -q || { echo "FAIL the reference run"; exit 1; }
t_ref=$(echo "$(now) - $t0" | bc)
echo "reference run: ${t_ref} s"

# Kill at a random moment between the first checkpoint and ~80% of the reference time
# (retried with a shorter delay if the run finished first).
seed=${QS_RESUME_SEED:-$RANDOM}
RANDOM=$seed
killed=0
for attempt in 1 2 3; do
  rm -rf cut
  t1=$(now)
  "$qs" run scene.toml --out cut --threads 2 -q & pid=$!
  while [ ! -f cut/checkpoint.h5 ] && kill -0 $pid 2>/dev/null; do sleep 0.01; done
  left=$(echo "0.8 * $t_ref - ($(now) - $t1)" | bc)
  delay=$(echo "scale=3; if ($left < 0) 0 else $left * $RANDOM / 32768 / $attempt" | bc)
  sleep "$delay"
  kill -9 $pid 2>/dev/null
  wait $pid; rc=$?
  if [ $rc -eq 137 ]; then killed=1; break; fi
  echo "attempt $attempt: the run ended (rc $rc) before the kill after ${delay} s; again, sooner"
done
if [ $killed = 1 ]; then
  at=$("$qs" info cut/checkpoint.h5 | sed -n "s/.*step \([0-9]*\),.*/\1/p")
  ok "killed with -9 after ${delay} s (seed $seed); last checkpoint at step $at; tmp file left: $(ls cut/*.tmp 2>/dev/null | wc -l)"
  [ "$at" -gt 0 ] && [ "$at" -lt "$steps" ] || bad "checkpoint step $at not inside the run"
else
  bad "could not kill the run before it ended (seed $seed)"
fi
if [ $killed = 1 ]; then
  kept=$("$qs" info cut/checkpoint.h5 | sed -n "s/.*thermo_bytes=\([0-9]*\).*/\1/p")
  echo "thermo.csv at the kill: $(stat -c %s cut/thermo.csv) bytes, $kept at the checkpoint (the rest is cut back)"
fi
expect resume 0 "done: resumed at step" -- "$qs" resume cut --threads 1
same "thermo.csv bitwise" ref/thermo.csv cut/thermo.csv
same "final_particles.csv bitwise" ref/final_particles.csv cut/final_particles.csv
same "final checkpoint bitwise" ref/checkpoint.h5 cut/checkpoint.h5
# Every real number in the final outputs is printed as %.17g, which reads back to the
# same double: a 1-ulp difference shows in the text.
python3 - ref/final_particles.csv ref/thermo.csv <<'PY' && ok "final outputs round-trip every double (%.17g)" || bad "final outputs lose digits"
import sys
n = 0
for path in sys.argv[1:]:
    rows = open(path).read().split("\n")[1:]
    for row in rows:
        for v in row.split(",") if row else []:
            if any(c in v for c in ".e") or "inf" in v or "nan" in v:
                if "%.17g" % float(v) != v:
                    sys.exit("%s: %s is not %%.17g" % (path, v))
                n += 1
print("%d real numbers checked" % n)
sys.exit(0 if n > 1000 else "too few numbers")
PY

# A finished run resumes to the same outputs (nothing left to do).
expect resume-finished 0 "done: resumed at step $steps, 0 steps" -- "$qs" resume cut
same "thermo.csv after resuming a finished run" ref/thermo.csv cut/thermo.csv
same "final_particles.csv after resuming a finished run" ref/final_particles.csv cut/final_particles.csv

# info describes the checkpoint.
expect info 0 "stage 'run', step $steps" -- "$qs" info ref/checkpoint.h5
expect info-protocol 0 "protocol: command=run" -- "$qs" info ref/checkpoint.h5
[ -s ref/checkpoint.xdmf ] && ok "XDMF beside the run checkpoint" || bad "no ref/checkpoint.xdmf"

# Refusals, each with a message naming the item and exit code 2.
expect resume-no-dir nonzero "no such directory" -- "$qs" resume "$tmp/none"
mkdir empty
expect resume-no-checkpoint nonzero "there is no empty/checkpoint.h5 (the work stopped before its first checkpoint" -- "$qs" resume empty
cp -r ref short && head -c 100 ref/thermo.csv > short/thermo.csv
expect resume-short-thermo nonzero "thermo.csv has 100 bytes, fewer than" -- "$qs" resume short
cp -r ref nothermo && rm nothermo/thermo.csv
expect resume-missing-thermo nonzero "thermo.csv is missing" -- "$qs" resume nothermo
cp -r ref trunc && truncate -s 5000 trunc/checkpoint.h5
expect resume-truncated nonzero "trunc/checkpoint.h5" -- "$qs" resume trunc
expect info-truncated nonzero "truncated" -- "$qs" info trunc/checkpoint.h5
expect info-not-hdf5 nonzero "not an HDF5 file" -- "$qs" info scene.toml
expect resume-file nonzero "not the file" -- "$qs" resume scene.toml

# import: a LIGGGHTS data file (exported by run --liggghts) as a starting state.
# (LIGGGHTS walls cannot move along their normal: the export is of the scene with resting walls.)
sed 's/^velocity = \[0.0, 0.0, 0.1\]/velocity = [0.0, 0.0, 0.0]/; s/^velocity = \[0.1, 0.0, -0.1\]/velocity = [0.1, 0.0, 0.0]/' scene.toml > resting.toml
"$qs" run resting.toml --out exp --steps 0 --liggghts -q || bad "export run"
mkdir imp
expect import 0 "950 particles" -- "$qs" import exp/liggghts/data.lmp --scene scene.toml --out imp/checkpoint.h5
expect import-info 0 "stage 'imported', step 0" -- "$qs" info imp/checkpoint.h5
[ -s imp/checkpoint.xdmf ] && ok "XDMF beside the imported checkpoint" || bad "no imp/checkpoint.xdmf"
expect resume-import nonzero "resume of 'import' checkpoints is not supported by this build" -- "$qs" resume imp
expect import-missing nonzero "data file '.*none.lmp' does not exist" -- "$qs" import none.lmp --scene scene.toml --out x.h5
sed 's/^1 1 /1 7 /' exp/liggghts/data.lmp > badtype.lmp
expect import-bad-type nonzero "badtype.lmp:.*atom type 7 has no material" -- "$qs" import badtype.lmp --scene scene.toml --out x.h5
# Numbers must be numbers as a whole, and masses positive.
sed 's/^1 1 \([^ ]*\) /1 1 \1abc /' exp/liggghts/data.lmp > garbage.lmp
expect import-trailing-garbage nonzero "garbage.lmp:.*abc' is not a finite number" -- "$qs" import garbage.lmp --scene scene.toml --out x.h5
sed 's/^1 1 \([^ ]*\) /1 1 +\1 /' exp/liggghts/data.lmp > plus.lmp
expect import-leading-plus 0 "950 particles" -- "$qs" import plus.lmp --scene scene.toml --out plus.h5
sed 's/^950 atoms/9.5e2 atoms/' exp/liggghts/data.lmp > count.lmp
expect import-count-not-integer nonzero "'9.5e2' is not an integer" -- "$qs" import count.lmp --scene scene.toml --out x.h5
sed 's/^1 1 \([^ ]*\) [^ ]* /1 1 \1 0 /' exp/liggghts/data.lmp > zero_density.lmp
expect import-zero-density nonzero "zero_density.lmp:.*density must be > 0" -- "$qs" import zero_density.lmp --scene scene.toml --out x.h5
expect import-no-scene nonzero "scene is required" -- "$qs" import exp/liggghts/data.lmp --out x.h5
# A scene with materials and settings only (no particles of its own) is enough.
grep -v "^\[\[generate\]\]" scene.toml | sed '/^count = \|^material = "sand"\|^radius_m\|^region_\|^spacing\|^seed\|^velocity_max\|^angular_velocity_max/d' > materials_only.toml
expect import-materials-only 0 "950 particles" -- "$qs" import exp/liggghts/data.lmp --scene materials_only.toml --out imp2.h5

# Scene keys: refusals, and wall-clock checkpoints.
sed "s/^checkpoint_every = .*/checkpoint_every = -5/" scene.toml > neg_every.toml
expect scene-negative-every nonzero "key 'output.checkpoint_every' must be >= 0" -- "$qs" check neg_every.toml
{ cat scene.toml; echo "checkpoint_minutes = -1"; } > neg_minutes.toml
expect scene-negative-minutes nonzero "key 'output.checkpoint_minutes' must be >= 0" -- "$qs" check neg_minutes.toml
{ cat scene.toml; echo "checkpoint_compress = 1"; } > bad_compress.toml
expect scene-compress-type nonzero "key 'output.checkpoint_compress' must be true or false" -- "$qs" check bad_compress.toml
sed 's/^checkpoint_every = .*/checkpoint_every = 0\ncheckpoint_minutes = 0.0005/' scene.toml > by_time.toml
expect checkpoint-minutes 0 "checkpoint.h5 written [1-9][0-9]* times before the end" -- "$qs" run by_time.toml --out by_time --steps $((steps / 10))
sed 's/^checkpoint_every = .*/checkpoint_every = 0/' scene.toml > at_end.toml
expect checkpoint-at-end-only 0 "checkpoint.h5)" -- "$qs" run at_end.toml --out at_end --steps 300
expect checkpoint-at-end-info 0 "step 300," -- "$qs" info at_end/checkpoint.h5

finish
