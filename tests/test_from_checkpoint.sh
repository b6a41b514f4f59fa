#!/usr/bin/env bash
# `quicksand run --from`: a run from a run's checkpoint under the same settings is
# bitwise the uninterrupted run (any thread count), `[run] from` in the scene does the
# same with a path relative to the scene, changed settings are listed, a from-run
# stopped by SIGTERM resumes to the same bits, a checkpoint made by `import` from a
# LIGGGHTS data file starts a run, and what would break the state is refused.
# Usage: test_from_checkpoint.sh QUICKSAND_BINARY SOURCE_DIR
set -u
source "$(dirname "$0")/lib.sh"
qs=$(realpath "$1"); src=$(realpath "$2")
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
cd "$tmp"

# The default scene (1500 spheres raining onto a floor): 30000 steps, then 2000 more.
"$qs" run "$src/examples/default.toml" --out a --steps 30000 -t 1 -q || bad "the first run failed"
"$qs" run "$src/examples/default.toml" --out straight --steps 32000 -t 1 -q || bad "the straight run failed"
cat > more.toml <<'TOML'
# Only [run] and [output]: the box, materials, contact model and walls are the checkpoint's.
[run]
dt = 1e-6
steps = 2000
skin = 2e-4
gravity = [0.0, 0.0, -9.81]
[output]
directory = "more"
thermo_every = 1000
TOML
expect same-settings 0 "the state continues exactly, without a set-up pass" -- "$qs" run more.toml --from a/checkpoint.h5 -t 1
cmp -s more/final_particles.csv straight/final_particles.csv && ok "run --from a run's checkpoint = the uninterrupted run, bitwise" ||
  bad "run --from differs from the uninterrupted run"
[ "$(tail -1 more/thermo.csv)" = "$(grep '^32000,' straight/thermo.csv)" ] && ok "thermo.csv ends on the straight run's row" ||
  bad "thermo rows differ: $(tail -1 more/thermo.csv | cut -c1-80)"
head -2 more/thermo.csv | tail -1 | grep -q "^30000," && ok "thermo.csv starts at the checkpoint's step" ||
  bad "thermo.csv starts at $(sed -n 2p more/thermo.csv | cut -d, -f1)"
"$qs" run more.toml --from a/checkpoint.h5 -t 2 -q --out more2
cmp -s more/final_particles.csv more2/final_particles.csv && ok "run --from: 2 threads = 1 thread, bitwise" ||
  bad "run --from differs between 1 and 2 threads"
"$qs" info more/checkpoint.h5 | grep -q "from=$tmp/a/checkpoint.h5" && ok "the run's checkpoint records where it started" ||
  bad "no from= in the run's checkpoint: $("$qs" info more/checkpoint.h5 | tail -1)"
parent=$("$qs" info more/checkpoint.h5 | sed -n 's/.*parent \(fnv1a64:[0-9a-f]*\).*/\1/p')
hash=$("$qs" info a/checkpoint.h5 | sed -n 's/^  hash \(fnv1a64:[0-9a-f]*\).*/\1/p')
[ -n "$hash" ] && [ "$parent" = "$hash" ] && ok "its parent is the starting checkpoint's hash" ||
  bad "the parent hash '$parent' is not the starting checkpoint's '$hash'"

# [run] from, relative to the scene's folder (the run starts elsewhere).
mkdir -p scenes && sed 's|^steps = 2000|steps = 2000\nfrom = "../a/checkpoint.h5"|; s|directory = "more"|directory = "keyed"|' more.toml > scenes/keyed.toml
expect run-from-key 0 "starting from .*a/checkpoint.h5" -- "$qs" run scenes/keyed.toml -t 1
cmp -s keyed/final_particles.csv straight/final_particles.csv && ok "[run] from = the same run, bitwise" ||
  bad "[run] from differs"
expect check-from-key 0 "valid; 1500 particles" -- "$qs" check scenes/keyed.toml

# Changed settings are listed, and the run goes on under them.
cat > changed.toml <<'TOML'
[run]
dt = 5e-7
steps = 4000
gravity = [0.0, 0.0, -9.81]
[[material]]
name = "sand"
density = 2650
youngs_modulus = 7e8
poisson_ratio = 0.25
[[material]]
name = "steel"
density = 7800
youngs_modulus = 2e9
poisson_ratio = 0.3
[contact]
friction = 0.3
rolling_friction = 0.1
[[wall]]
name = "floor"
axis = "z"
[[wall]]
name = "lid"
axis = "z"
side = "upper"
velocity = [0, 0, -0.2]
[[glued_layer]]
wall = "floor"
thickness = 0.0015
[output]
directory = "changed"
checkpoint_every = 1000
TOML
out=$("$qs" run changed.toml --from a/checkpoint.h5 -t 1 2>&1); rc=$?
[ $rc -eq 0 ] && ok "a run under changed settings" || bad "changed settings (rc=$rc): $out"
for line in "changed: contact\[sand-sand\].friction: 0.5 in the checkpoint, 0.3 in the scene" \
            "changed: wall\[lid\].velocity: \[0, 0, 0\] in the checkpoint, \[0, 0, -0.2\] in the scene" \
            "changed: run.dt: 1e-06 in the checkpoint, 5e-07 in the scene" \
            "changed: run.skin: 0.0002 in the checkpoint, adaptive in the scene" \
            "particles glued to wall 'floor'" "a set-up pass evaluates the forces"; do
  grep -q -- "$line" <<<"$out" && ok "listed: ${line//\\/}" || bad "not listed: $line"
done
grep -q "changed: contact" changed/log.txt && ok "the changes are in log.txt" || bad "log.txt lacks the changes"
lid0=$("$qs" info a/checkpoint.h5 | sed -n "s/.*wall 'lid': z upper, position \([^ ]*\) m.*/\1/p")
lid1=$("$qs" info changed/checkpoint.h5 | sed -n "s/.*wall 'lid': z upper, position \([^ ]*\) m.*/\1/p")
/usr/bin/python3 -c "import sys; a,b=float('$lid0'),float('$lid1'); sys.exit(0 if abs(a-b-0.2*4000*5e-7) < 1e-9 else 1)" &&
  ok "the lid moved 0.4 mm at the scene's velocity ($lid0 -> $lid1 m)" || bad "the lid: $lid0 -> $lid1 m"

# SIGTERM stops a from-run with a checkpoint; resume reads its scene on its own state
# and ends with the uninterrupted run's bits.
sed 's/steps = 4000/steps = 40000/; s/directory = "changed"/directory = "long"/' changed.toml > long.toml
"$qs" run long.toml --from a/checkpoint.h5 -t 1 -q --out long_straight
"$qs" run long.toml --from a/checkpoint.h5 -t 1 -q --progress-every 0.2 > long.out 2>&1 &
pid=$!
for _ in $(seq 100); do grep -q "^run | step" long/log.txt 2>/dev/null && break; sleep 0.1; done
kill -TERM $pid; wait $pid; rc=$?
[ $rc -eq 143 ] && ok "a from-run stops on SIGTERM (143)" || bad "SIGTERM gave $rc (finished before the signal?)"
expect resume-from-run 0 "done: resumed at step" -- "$qs" resume long -t 1
cmp -s long/final_particles.csv long_straight/final_particles.csv && ok "resumed from-run = uninterrupted, bitwise" ||
  bad "the resumed from-run differs from the uninterrupted one"
cmp -s long/thermo.csv long_straight/thermo.csv && ok "and so does its thermo.csv" || bad "thermo.csv differs after resume"

# A LIGGGHTS data file: import, then run from the imported state.
"$qs" run "$src/examples/default.toml" --out lmp --steps 0 --liggghts -t 1 -q
expect import 0 "1500 particles" -- "$qs" import lmp/liggghts/data.lmp --scene "$src/examples/default.toml" --out imported.h5
sed 's/directory = "more"/directory = "fromlmp"/' more.toml > fromlmp.toml
expect run-from-import 0 "starting from imported.h5 (stage 'imported', step 0" -- "$qs" run fromlmp.toml --from imported.h5 -t 1
[ "$(wc -l < fromlmp/final_particles.csv)" = 1501 ] && ok "the imported particles ran" || bad "final particles: $(wc -l < fromlmp/final_particles.csv)"

# Refusals: each names the item, exits 2, writes nothing.
(cat more.toml; printf '[[generate]]\ncount = 5\nradius = 1e-4\nmaterial = "sand"\n') > gen.toml
expect refuse-particles nonzero "gen.toml:.*\[\[generate\]\] is not allowed here" -- "$qs" run gen.toml --from a/checkpoint.h5
sed 's/name = "steel"/name = "iron"/' changed.toml > iron.toml
expect refuse-material nonzero "materials (sand, iron) are not the checkpoint's (sand, steel)" -- "$qs" run iron.toml --from a/checkpoint.h5
sed 's/name = "lid"/name = "top"\nposition = 0.05\nmaterial = "steel"/' changed.toml > top.toml
expect refuse-wall nonzero "the checkpoint's wall 'lid' is not among the scene's walls (floor, top)" -- "$qs" run top.toml --from a/checkpoint.h5
expect refuse-not-checkpoint nonzero "checkpoint '.*default.toml': not an HDF5 file" -- "$qs" run more.toml --from "$src/examples/default.toml"
expect refuse-no-state nonzero "missing table \[domain\] (only a scene that starts from a checkpoint" -- "$qs" run more.toml
expect run-help 0 "\-\-from" -- "$qs" run --help
expect run-help-dumps 0 "dump_every" -- "$qs" run --help
finish
