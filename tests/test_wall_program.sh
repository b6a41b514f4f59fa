#!/usr/bin/env bash
# Wall motion programs from the command line: a lid that moves down and stops is where
# the program puts it at every thermo row; the set-up pass sees a programmed wall at
# rest (its step-0 forces equal a static wall's, unlike a constant `velocity`'s); a
# run stopped by SIGTERM resumes to the same bits; a run from a checkpoint counts the
# program from its first step; too fast a program is refused; --liggghts exports a
# programmed wall as a moving mesh.
# Usage: test_wall_program.sh QUICKSAND_BINARY SOURCE_DIR
set -u
source "$(dirname "$0")/lib.sh"
qs=$(realpath "$1"); src=$(realpath "$2")
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
cd "$tmp"

# scene FILE LID_LINES: two spheres, the upper one pressed 10 um into the lid at z = 10 mm.
scene() {
  cat > "$1" <<TOML
[run]
dt = 1e-6
steps = 3000
skin = 1e-4
[domain]
lo = [0, 0, 0]
hi = [0.01, 0.01, 0.01]
[[material]]
name = "sand"
density = 2650
youngs_modulus = 1e8
poisson_ratio = 0.25
[[particle]]
position = [0.005, 0.005, 0.00951]
radius = 0.0005
[[particle]]
position = [0.005, 0.005, 0.0085]
radius = 0.0005
[[wall]]
name = "floor"
axis = "z"
position = 0.0
[[wall]]
name = "lid"
axis = "z"
side = "upper"
position = 0.01
$2
[output]
directory = "${1%.toml}"
thermo_every = 500
TOML
}
scene static.toml ""
scene const.toml "velocity = [0, 0, -0.01]"
scene prog.toml $'[[wall.motion]]\nvelocity = [0, 0, -0.01]\nsteps = 1500\n[[wall.motion]]\nvelocity = [0, 0, 0]'
expect check-program 0 "wall 'lid' moves by its program: 2 segments: \[0, 0, -0.01\] m/s for 1500 steps; at rest to the end" -- "$qs" check prog.toml
for s in static const prog; do "$qs" run $s.toml -t 1 -q || bad "run $s.toml failed"; done
col() { awk -F, -v name="$2" -v step="$3" 'NR==1{for(i=1;i<=NF;i++) if($i==name) c=i} NR>1 && $1==step {print $c}' "$1"; }
[ "$(col prog/thermo.csv lid_fz 0)" = "$(col static/thermo.csv lid_fz 0)" ] &&
  ok "set-up: a programmed wall is at rest (step-0 lid force = a static lid's, $(col prog/thermo.csv lid_fz 0) N)" ||
  bad "set-up: programmed lid force $(col prog/thermo.csv lid_fz 0) N, static $(col static/thermo.csv lid_fz 0) N"
[ "$(col const/thermo.csv lid_fz 0)" != "$(col static/thermo.csv lid_fz 0)" ] &&
  ok "set-up: a constant velocity moves the step-0 force ($(col const/thermo.csv lid_fz 0) N): the test can tell" ||
  bad "a constant-velocity lid gives the static force at step 0: the set-up check above proves nothing"
for step in 500 1000 1500 2000 3000; do
  got=$(col prog/thermo.csv lid_pos $step)
  /usr/bin/python3 -c "import sys; want = 0.01 - 0.01 * 1e-6 * min($step, 1500); sys.exit(0 if abs($got - want) < 1e-15 else 1)" &&
    ok "step $step: the lid is where the program puts it ($got m)" || bad "step $step: lid at $got m"
done

# SIGTERM and resume: the program continues from the step it stopped at, same bits.
python3_scene() {
  /usr/bin/python3 - "$src/examples/default.toml" "$1" "$2" <<'PY'
import sys
s = open(sys.argv[1]).read().replace('steps = 200000', 'steps = 40000')
s = s.replace('position = 0.05\nmaterial = "steel"', 'position = 0.05\nmaterial = "steel"\n' + sys.argv[3])
s = s.replace('directory = "out/default"', 'directory = "long"')
open(sys.argv[2], 'w').write(s)
PY
}
python3_scene long.toml $'[[wall.motion]]\nvelocity = [0, 0, -0.05]\nsteps = 20000\n[[wall.motion]]\namplitude = [0, 0, 2e-4]\nperiod = 0.01'
"$qs" run long.toml -t 1 -q --out long_straight
"$qs" run long.toml -t 1 -q --progress-every 0.2 > long.out 2>&1 &
pid=$!
for _ in $(seq 100); do grep -q "^run | step" long/log.txt 2>/dev/null && break; sleep 0.1; done
kill -TERM $pid; wait $pid; rc=$?
[ $rc -eq 143 ] && ok "a programmed run stops on SIGTERM (143)" || bad "SIGTERM gave $rc (finished before the signal?)"
expect resume-program 0 "done: resumed at step" -- "$qs" resume long -t 1
cmp -s long/final_particles.csv long_straight/final_particles.csv && cmp -s long/thermo.csv long_straight/thermo.csv &&
  ok "resumed programmed run = uninterrupted, bitwise" || bad "the resumed programmed run differs"

# From a checkpoint: the program counts from the checkpoint's step.
"$qs" run static.toml -t 1 -q --out base
cat > onbase.toml <<'TOML'
[run]
dt = 1e-6
steps = 1000
skin = 1e-4
[[wall]]
name = "lid"
axis = "z"
side = "upper"
[[wall.motion]]
velocity = [0, 0, -0.01]
steps = 600
[[wall]]
name = "floor"
axis = "z"
[output]
directory = "onbase"
thermo_every = 1000
TOML
expect from-program 0 "changed: wall\[lid\].motion: 1 segment: \[0, 0, -0.01\] m/s for 600 steps; then at rest" -- "$qs" run onbase.toml --from base/checkpoint.h5 -t 1
got=$(col onbase/thermo.csv lid_pos 4000)
/usr/bin/python3 -c "import sys; sys.exit(0 if abs($got - (0.01 - 0.01 * 1e-6 * 600)) < 1e-15 else 1)" &&
  ok "from a checkpoint at step 3000: the lid moved 600 steps ($got m)" || bad "from a checkpoint: lid at $got m"

# Refusals.
scene fast.toml $'[[wall.motion]]\nvelocity = [0, 0, -60]\nsteps = 10'
expect too-fast nonzero "wall 'lid': its motion program reaches 60 m/s along its normal, above the limit" -- "$qs" run fast.toml
[ ! -e fast/thermo.csv ] && ok "a refused run writes no results" || bad "a refused run wrote thermo.csv"

# The LIGGGHTS twin: the programmed lid is a mesh moved by fix move/mesh (its parity with
# LIGGGHTS is tests/test_liggghts_parity.cpp, LiggghtsWallProgram).
"$qs" run prog.toml --liggghts --out twin -t 1 -q
grep -q "^fix move1 all move/mesh mesh mesh1 linear/variable v_wall1_vx v_wall1_vy v_wall1_vz" twin/liggghts/in.lmp &&
  grep -q '^variable wall1_vz equal "(step>0)\*(step<=1500)\*(-0.01)"' twin/liggghts/in.lmp &&
  grep -q "^fix wall0 all wall/gran .* primitive type 1 zplane 0" twin/liggghts/in.lmp &&
  ok "--liggghts: the programmed lid is a moving mesh, the floor a primitive wall" ||
  bad "--liggghts export: $(grep -E 'wall|mesh' twin/liggghts/in.lmp)"
[ "$(grep -c vertex twin/liggghts/wall_lid.stl)" = 6 ] && ok "--liggghts: wall_lid.stl is one quad" || bad "wall_lid.stl: $(cat twin/liggghts/wall_lid.stl)"
scene moving.toml "velocity = [0, 0, -0.01]"
expect no-primitive-motion nonzero "give it a motion program" -- "$qs" run moving.toml --liggghts --out never
finish
