#!/usr/bin/env bash
# The XDMF beside a checkpoint: well-formed XML whose every HDF DataItem names a
# dataset of the checkpoint with the stated dimensions (checked with h5dump, i.e. no
# project code), and ParaView (pvpython, Debian package python3-paraview) reads it with its
# default reader and the legacy XDMF reader, getting the particle count, one cell per
# particle and the radius of the first particle exactly. Exit 77 (skipped) without
# pvpython. Usage: test_xdmf.sh QUICKSAND_BINARY SOURCE_DIR
set -u
qs="$1"; src="$2"
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
cd "$tmp" || exit 1
# o: plain datasets; oc: shuffle + deflate ([output] is the scene's last table).
cp "$src/tests/scenes/resume.toml" plain.toml
{ cat plain.toml; echo "checkpoint_compress = true"; } > packed.toml
"$qs" run plain.toml --out o --steps 200 -q && "$qs" run packed.toml --out oc --steps 200 -q || { echo "FAIL run"; exit 1; }
[ -s o/checkpoint.xdmf ] && [ -s oc/checkpoint.xdmf ] || { echo "FAIL no checkpoint.xdmf"; exit 1; }
command -v h5dump >/dev/null || { echo "FAIL h5dump (hdf5-tools) is needed"; exit 1; }
h5dump -p -H -d /particles/x oc/checkpoint.h5 | grep -q DEFLATE || { echo "FAIL oc/checkpoint.h5 is not compressed"; exit 1; }

for dir in o oc; do
python3 - $dir/checkpoint.xdmf <<'PY' || exit 1
import os, re, subprocess, sys, xml.etree.ElementTree as ET
path = sys.argv[1]
root = ET.parse(path).getroot()  # raises on malformed XML
assert root.tag == "Xdmf", root.tag
grid = root.find("Domain/Grid")
topo = grid.find("Topology")
n = int(topo.get("NumberOfElements"))
assert topo.get("TopologyType") == "Polyvertex" and topo.get("NodesPerElement") == "1"
names = []
for item in root.iter("DataItem"):
    assert item.get("Format") == "HDF", item.attrib
    fname, ds = item.text.strip().split(":", 1)
    assert "/" not in fname, "file name must be relative to the XDMF: " + fname
    h5 = os.path.join(os.path.dirname(path), fname)
    out = subprocess.run(["h5dump", "-H", "-d", ds, h5], capture_output=True, text=True)
    m = re.search(r"DATASPACE\s+SIMPLE \{ \( ([0-9, ]+) \)", out.stdout)
    assert out.returncode == 0 and m, "%s: no dataset %s\n%s" % (h5, ds, out.stdout + out.stderr)
    dims = [int(x) for x in m.group(1).split(",")]
    stated = [int(x) for x in item.get("Dimensions").split()]
    assert dims == stated, "%s: %s in the file, %s in the XDMF" % (ds, dims, stated)
    assert dims[0] == n, "%s has %d rows, the topology %d elements" % (ds, dims[0], n)
    t = re.search(r"DATATYPE\s+H5T_(\w+)", out.stdout).group(1)
    size = {"IEEE_F64LE": 8, "STD_I64LE": 8, "STD_I32LE": 4, "STD_U32LE": 4, "STD_I8LE": 1}[t]
    assert int(item.get("Precision")) == size, "%s: precision %s, file type %s" % (ds, item.get("Precision"), t)
    names.append(ds)
for want in ("/particles/x", "/particles/radius", "/particles/v", "/particles/omega", "/particles/id",
             "/particles/type", "/particles/glue"):
    assert want in names, want + " not referenced"
print("ok   %s: %d particles, %d datasets referenced, all present with the stated shapes" % (path, n, len(names)))
PY
done

if ! command -v pvpython >/dev/null; then
  echo "SKIPPED: pvpython (Debian package python3-paraview) is not installed; the ParaView read is not tested"
  exit 77
fi
cat > read.py <<'PY'
import sys
from paraview.simple import OpenDataFile, XDMFReader
from paraview import servermanager
path, want_n, want_r0 = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
for name, reader in (("default", OpenDataFile(path)), ("XDMFReader", XDMFReader(FileNames=[path]))):
    reader.UpdatePipeline()
    d = servermanager.Fetch(reader)
    pd = d.GetPointData()
    r0, glue = pd.GetArray("radius").GetValue(0), pd.GetArray("glue").GetValue(0)
    print("%s (%s): %d points, %d cells, radius[0] = %r, glue[0] = %r, arrays %s" % (
        name, reader.GetXMLName(), d.GetNumberOfPoints(), d.GetNumberOfCells(), r0, glue,
        [pd.GetArrayName(i) for i in range(pd.GetNumberOfArrays())]))
    assert d.GetNumberOfPoints() == want_n and d.GetNumberOfCells() == want_n, name
    assert r0 == want_r0, "%s: radius %r, the file has %r" % (name, r0, want_r0)
    assert glue == -1, name
    for a in ("velocity", "angular_velocity", "id", "type"):
        assert pd.GetArray(a) is not None, a
print("ok   ParaView reads " + path)
PY
for dir in o oc; do
  r0=$(h5dump -m %.17g -d /particles/radius -s 0 -c 1 $dir/checkpoint.h5 | sed -n 's/^ *(0): *//p' | head -1)
  timeout 120 pvpython read.py $dir/checkpoint.xdmf 950 "$r0" 2>&1 | grep -v "^\s*$"
  [ "${PIPESTATUS[0]}" = 0 ] || { echo "FAIL ParaView on $dir/checkpoint.xdmf"; exit 1; }
done
