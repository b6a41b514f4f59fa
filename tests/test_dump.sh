#!/usr/bin/env bash
# Trajectory dumps ([output] dump_every, dump_contacts): the frames are at the right
# steps; the frame at step k holds the engine's state at step k bit for bit (the final
# frame = final_particles.csv, a middle frame = the final state of a run stopped
# there); contacts are consistent (positive overlaps, the touching count of thermo.csv,
# force split into normal and tangential parts along the branch); a run stopped by
# SIGTERM and resumed writes the same frames as a straight run; ParaView (pvpython)
# opens dump.xdmf as a time series and reads frame k's values. Usage:
# test_dump.sh QUICKSAND_BINARY SOURCE_DIR
set -u
source "$(dirname "$0")/lib.sh"
qs="$1"; src="$2"
tmp=$(mktemp -d); trap 'kill -9 $(jobs -p) 2>/dev/null; rm -rf "$tmp"' EXIT
cd "$tmp" || exit 1
# [output] is the scene's last table.
{ cat "$src/tests/scenes/resume.toml"; echo "dump_every = 2000"; echo "dump_contacts = true"; echo "checkpoint_every = 0"; } |
  grep -v "^checkpoint_every = 2000" > dump.toml
expect dump-run 0 "dump.xdmf with 6 frames in dump/" -- "$qs" run dump.toml --out a --steps 10000 -t 1
expect half-run 0 "done: 4000 steps" -- "$qs" run dump.toml --out h --steps 4000 -t 1
/usr/bin/python3 - <<'PY' && ok "frames at 0, 2000, ..., 10000 hold the engine's state bitwise; contacts consistent" || bad "frame contents"
import csv, h5py, numpy as np
def frame(d, step):
    return h5py.File("%s/dump/frame_%012d.h5" % (d, step), "r")
def final(d):
    rows = list(csv.DictReader(open(d + "/final_particles.csv")))
    return {int(r["id"]): r for r in rows}
steps = [int(r["step"]) for r in csv.DictReader(open("a/dump/index.csv"))]
assert steps == [0, 2000, 4000, 6000, 8000, 10000], steps
for d, step in (("a", 10000), ("h", 4000), ("a", 4000)):
    f = frame(d, step)
    assert f.attrs["step"] == step and f["particles/x"].attrs["units"] == b"m" or f["particles/x"].attrs["units"] == "m"
    ref = final("a" if step == 10000 else "h")
    ids = f["particles/id"][:]
    x, v, w, r = f["particles/x"][:], f["particles/v"][:], f["particles/omega"][:], f["particles/radius"][:]
    assert len(ids) == len(ref) == 950, (len(ids), len(ref))
    for k, pid in enumerate(ids):
        q = ref[int(pid)]
        got = [x[k, 0], x[k, 1], x[k, 2], v[k, 0], v[k, 1], v[k, 2], w[k, 0], w[k, 1], w[k, 2], r[k]]
        want = [float(q[c]) for c in ("x", "y", "z", "vx", "vy", "vz", "wx", "wy", "wz", "radius")]
        assert got == want, (d, step, pid, got, want)
    print("ok   frame %s/%d = the engine's state at step %d (950 particles, bitwise)" % (d, step, step))
# Contacts: count = thermo's touching contacts at that step; overlap > 0; fn along the branch.
thermo = {int(r["step"]): r for r in csv.DictReader(open("a/thermo.csv"))}
for step in (4000, 10000):
    c = frame("a", step)["contacts"]
    m = len(c["id_i"])
    assert m == int(thermo[step]["contacts"]), (step, m, thermo[step]["contacts"])
    assert m > 0, m
    assert (c["overlap"][:] > 0).all()
    b, fn, ft = c["branch"][:], c["normal_force"][:], c["tangential_force"][:]
    n = b / np.linalg.norm(b, axis=1)[:, None]
    assert np.allclose(np.cross(fn, n), 0, atol=1e-12 * np.abs(fn).max())
    assert np.abs((ft * n).sum(axis=1)).max() <= 1e-9 * np.abs(fn).max()
    print("ok   frame a/%d: %d contacts, overlaps > 0, normal force along the branch" % (step, m))
PY
# Self-describing files: every numeric dataset of a checkpoint and of a frame has its units.
/usr/bin/python3 - a/checkpoint.h5 a/dump/frame_000000004000.h5 <<'PY' && ok "every numeric dataset of checkpoint.h5 and the frames carries units" || bad "datasets without units"
import sys, h5py
missing, seen = [], 0
def visit(name, obj):
    global seen
    if isinstance(obj, h5py.Dataset) and obj.dtype.kind in "iufb":
        seen += 1
        if "units" not in obj.attrs: missing.append(name)
for path in sys.argv[1:]:
    h5py.File(path, "r").visititems(visit)
assert seen > 40 and not missing, (seen, missing)
f = h5py.File(sys.argv[1], "r")
u = lambda n: f[n].attrs["units"].decode() if isinstance(f[n].attrs["units"], bytes) else f[n].attrs["units"]
assert (u("particles/omega"), u("contacts/pairs/shear"), u("materials/youngs_modulus")) == ("rad/s", "m", "Pa")
PY
# SIGTERM mid-run, resume: the same frames (files compared byte for byte).
"$qs" run dump.toml --out b --steps 10000 -t 2 --progress-every 0.1 > b.out 2>&1 &
pid=$!
for _ in $(seq 1 300); do grep -q "frame_000000004000" b/dump/index.csv 2>/dev/null || [ -s b/dump/frame_000000004000.h5 ] && break; sleep 0.05; done
kill -TERM $pid; wait $pid; rc=$?
[ $rc -eq 143 ] || [ $rc -eq 0 ] && ok "SIGTERM during a dumping run (status $rc)" || bad "SIGTERM gave status $rc: $(tail -2 b.out)"
expect dump-resume 0 "dump.xdmf with 6 frames" -- "$qs" resume b -t 1
same=1
for f in a/dump/*.h5; do cmp -s "$f" "b/dump/$(basename "$f")" || { same=0; echo "differs: $f"; }; done
[ $same = 1 ] && [ "$(ls b/dump | wc -l)" = "$(ls a/dump | wc -l)" ] && cmp -s a/dump/index.csv b/dump/index.csv &&
  ok "stopped, resumed (2 then 1 threads): the same frame files as the straight run" || bad "resumed dumps differ"

if ! command -v pvpython >/dev/null; then
  echo "SKIPPED: pvpython (Debian package python3-paraview) is not installed; the ParaView read is not tested"
  finish; exit $?
fi
cat > read.py <<'PY'
import sys, h5py
from paraview.simple import OpenDataFile, ForceTime
from paraview import servermanager
path = sys.argv[1]
reader = OpenDataFile(path)
reader.UpdatePipelineInformation()
times = list(reader.TimestepValues)
assert len(times) == 6, times
for k in (2, 5):
    ft = ForceTime(Input=reader, ForcedTime=times[k], IgnorePipelineTime=1)
    d = servermanager.Fetch(ft)
    def leaves(o):
        if o is None:
            return []
        if o.IsA("vtkMultiPieceDataSet"):
            return [x for i in range(o.GetNumberOfPieces()) for x in leaves(o.GetPiece(i))]
        if o.IsA("vtkMultiBlockDataSet"):
            return [x for i in range(o.GetNumberOfBlocks()) for x in leaves(o.GetBlock(i))]
        return [o]
    blocks = leaves(d)
    part = [b for b in blocks if b is not None and b.GetPointData().GetArray("radius") is not None][0]
    f = h5py.File("a/dump/frame_%012d.h5" % (2000 * k), "r")
    x = f["particles/x"][:]
    assert part.GetNumberOfPoints() == len(x), (part.GetNumberOfPoints(), len(x))
    for i in (0, len(x) - 1):
        p = part.GetPoint(i)
        assert tuple(p) == tuple(x[i]), (k, i, p, x[i])
    vel = part.GetPointData().GetArray("velocity").GetTuple3(0)
    assert tuple(vel) == tuple(f["particles/v"][0]), (vel, f["particles/v"][0])
    cont = [b for b in blocks if b is not None and b.GetCellData().GetArray("normal_force") is not None]
    assert cont and cont[0].GetNumberOfCells() == len(f["contacts/id_i"]), "contacts block"
    print("ok   ParaView frame %d (t = %g s): %d particles, %d contacts, positions and velocities exact" % (
        k, times[k], part.GetNumberOfPoints(), cont[0].GetNumberOfCells()))
PY
out=$(timeout 300 pvpython read.py a/dump.xdmf 2>&1); rc=$?
[ $rc -eq 0 ] && ok "pvpython reads dump.xdmf frames 2 and 5 exactly: $(grep -c '^ok' <<<"$out") checks" ||
  bad "pvpython read (rc=$rc): $(tail -5 <<<"$out")"
finish
