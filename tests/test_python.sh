#!/usr/bin/env bash
# The Python module (label python): its pytest suite (tests/python) and the examples of
# docs/python.md on a tiny prepared sample.
# Usage: test_python.sh QUICKSAND_BINARY MODULE_DIR SOURCE_DIR
set -u
source "$(dirname "$0")/lib.sh"
qs="$1"; module_dir="$2"; src="$3"
py=/usr/bin/python3
[ -x $py ] && $py -c "import pytest, numpy, matplotlib" 2>/dev/null ||
  { echo "SKIP: /usr/bin/python3 with pytest, numpy and matplotlib (python3-pytest ...) not found"; exit 77; }
export PYTHONPATH="$module_dir${PYTHONPATH:+:$PYTHONPATH}" QS_BIN="$qs"
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT

expect import 0 "quicksand 0" -- $py -c "import quicksand; print(quicksand.__version__)"

# The examples on a 216-sphere sample prepared by the CLI.
tiny_case "$tmp/tiny.toml" tiny 5 216 0.05 1e-2 500 "" ""
"$qs" prepare "$tmp/tiny.toml" --out "$tmp/prep" --threads 1 -q > "$tmp/prep.out" 2>&1 || { bad "prepare: $(tail -3 "$tmp/prep.out")"; finish; exit; }
export QS_PREPARED="$tmp/prep/prepared.h5"
if $py -m pytest -q -p no:cacheprovider "$src/tests/python" > "$tmp/pytest.out" 2>&1; then
  ok "pytest tests/python: $(tail -n 1 "$tmp/pytest.out")"
else
  bad "pytest tests/python:"; cat "$tmp/pytest.out"
fi
# The preparation as a Python call: the CLI's bits, with a callback at its control points.
$py - "$tmp/tiny.toml" "$tmp/prep_py" "$tmp/prep/prepared.h5" <<'PY' > "$tmp/prep_py.out" 2>&1 && ok "quicksand.prepare: the CLI's prepared.h5 bit for bit, $(tail -1 "$tmp/prep_py.out")" || bad "quicksand.prepare: $(tail -5 "$tmp/prep_py.out")"
import sys
import numpy as np
import quicksand as qs
case, out, cli = sys.argv[1:4]
seen = []
def cb(state):
    seen.append((state.step, state.measures()["p"]))
path = qs.prepare(case, out=out, threads=1, quiet=True, callback=cb, every=5000)
a, b = qs.System.from_checkpoint(path), qs.System.from_checkpoint(cli)
assert a.step == b.step, (a.step, b.step)
oa, ob = np.argsort(a.ids), np.argsort(b.ids)
for u, v in zip(a.positions + a.velocities + a.spins, b.positions + b.velocities + b.spins):
    assert np.array_equal(u[oa], v[ob])
steps = [s for s, _ in seen]
assert len(steps) > 10 and all(t - s >= 5000 for s, t in zip(steps, steps[1:])), steps[:5]
try:
    keep = None
    def grab(state):
        global keep
        keep = state
        raise StopIteration("stop here")
    qs.prepare(case, out=out + "-cb", threads=1, quiet=True, callback=grab)
    raise AssertionError("the callback's exception did not reach the caller")
except StopIteration:
    pass
try:
    keep.step
    raise AssertionError("a State used after its callback did not raise")
except qs.Error as e:
    assert "after its callback" in str(e)
print(f"{len(steps)} callbacks, steps {steps[0]}..{steps[-1]}")
PY
expect triaxial 0 "wrote .*triaxial.png" -- $py "$src/examples/python/triaxial.py" --sample "$tmp/prep/prepared.h5" \
  --out "$tmp/tx" --rate 200 --strain 0.1 --every 10
if [ -s "$tmp/tx/triaxial.csv" ]; then
  # 10% axial strain reached, the Python servo held the lateral stresses near their
  # target (within 20% at this fast rate on 216 spheres), q grew from the start.
  $py - "$tmp/tx/triaxial.csv" <<'PY' && ok "triaxial: 10% axial strain reached, sigma_3 held" || bad "triaxial: $(tail -2 "$tmp/tx/triaxial.csv")"
import csv, sys
rows = list(csv.DictReader(open(sys.argv[1])))
first, last = rows[0], rows[-1]
assert abs(float(last["axial_strain"]) - 0.1) < 2e-3, last["axial_strain"]
target = float(last["sigma_3_target"])
for k in ("sigma_xx", "sigma_yy"):
    assert abs(float(last[k]) - target) < 0.2 * target, (k, last[k], target)
assert float(last["q"]) > float(first["q"]) > 0
PY
fi
expect force_chains 0 "strong (f_n > 1 x mean" -- $py "$src/examples/python/force_chains.py" \
  --checkpoint "$tmp/prep/prepared.h5" --out "$tmp/fc"
[ -s "$tmp/fc/force_chains.png" ] && [ "$(wc -l < "$tmp/fc/strong_contacts.csv")" -gt 10 ] &&
  ok "force_chains: the figure and the strong contacts' CSV" || bad "force_chains: $(ls "$tmp/fc")"
# The strain-controlled variant: two cycles of +-0.1% that end back at gamma = 0.
expect custom_shear 0 "custom_shear: 2 cycles" -- $py "$src/examples/python/custom_shear.py" \
  --sample "$tmp/prep/prepared.h5" --out "$tmp/cs" --gamma-amp 0.001 --gamma-dot 20 --cycles 2 --every 20
if [ -s "$tmp/cs/custom_shear.csv" ]; then
  $py - "$tmp/cs/custom_shear.csv" <<'PY' && ok "custom_shear: reversals at +-gamma_amp, 2 cycles" || bad "custom_shear: $(tail -2 "$tmp/cs/custom_shear.csv")"
import csv, sys
g = [float(r["gamma"]) for r in csv.DictReader(open(sys.argv[1]))]
assert max(g) <= 1e-3 + 1e-12 and min(g) >= -1e-3 - 1e-12, (max(g), min(g))
assert max(g) > 0.95e-3 and min(g) < -0.95e-3
assert abs(g[-1]) < 1e-5
PY
fi
finish
