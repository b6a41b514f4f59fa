"""The quicksand Python module against the command line: the same bits, exact
restarts, errors as exceptions, views that are views. Run by ctest (label python):
  PYTHONPATH=build/python QS_BIN=build/quicksand /usr/bin/python3 -m pytest tests/python
"""
import csv
import os
import subprocess

import numpy as np
import pytest

import quicksand as qs

QS_BIN = os.environ.get("QS_BIN", os.path.join(os.path.dirname(__file__), "..", "..", "build", "quicksand"))

# 400 softened spheres, packed close and shaken, settling on a floor under a lid that moves down and stops (a
# wall motion program), with friction and rolling resistance: every model part works.
SCENE = """
[run]
dt = 2e-6
steps = 10000
skin = 2e-4
gravity = [0.0, 0.0, -300.0]  # a fast settling: contacts within the few steps of a test
[domain]
lo = [0.0, 0.0, 0.0]
hi = [0.012, 0.012, 0.03]
periodic = [true, true, false]
[[material]]
name = "sand"
density = 2650
youngs_modulus = 5e7
poisson_ratio = 0.25
[contact]
friction = 0.5
rolling_friction = 0.1
[[wall]]
name = "floor"
axis = "z"
side = "lower"
position = 0.0
[[wall]]
name = "lid"
axis = "z"
side = "upper"
position = 0.03
[[wall.motion]]
velocity = [0, 0, -0.05]
steps = 300
[[wall.motion]]
velocity = [0, 0, 0]
[[generate]]
count = 400
material = "sand"
radius_min = 0.0004
radius_max = 0.0007
region_lo = [0.0, 0.0, 0.0008]
region_hi = [0.012, 0.012, 0.012]
seed = 7
velocity_max = 0.3
[output]
directory = "OUT"
thermo_every = 100
"""


@pytest.fixture
def scene(tmp_path):
    path = tmp_path / "scene.toml"
    path.write_text(SCENE.replace("OUT", str(tmp_path / "cli")))
    return path


def by_id(system):
    """Particle state as (ids, x, v, w) sorted by id: copies of the views."""
    order = np.argsort(system.ids)
    pick = lambda t: np.column_stack([a[order] for a in t])
    return system.ids[order].copy(), pick(system.positions), pick(system.velocities), pick(system.spins)


def via_checkpoint(s, path, steps):
    """s written to a checkpoint at path, read back and advanced by steps."""
    s.write_checkpoint(str(path))
    b = qs.System.from_checkpoint(str(path))
    b.advance(steps)
    return b


def assert_same_particles(a, b):
    for x, y in zip(by_id(a), by_id(b)):
        assert np.array_equal(x, y)


def read_final(path):
    rows = list(csv.DictReader(open(path)))
    col = lambda *k: np.array([[float(r[c]) for c in k] for r in rows])
    ids = np.array([int(r["id"]) for r in rows])
    o = np.argsort(ids)
    return ids[o], col("x", "y", "z")[o], col("vx", "vy", "vz")[o], col("wx", "wy", "wz")[o]


def test_same_bits_as_the_command_line(scene, tmp_path):
    subprocess.run([QS_BIN, "run", str(scene), "-q", "-t", "1"], check=True)
    cli = read_final(tmp_path / "cli" / "final_particles.csv")
    qs.set_threads(1)
    s = qs.System.from_scene(str(scene))
    s.advance(10000)
    assert s.step == 10000
    assert s.contact_count > 100  # the spheres collide and settle: the contact model works
    py = by_id(s)
    for a, b in zip(cli, py):
        assert np.array_equal(a, b)  # %.17g in the CSV reads back to the same doubles
    lid = [w for w in s.walls if w["name"] == "lid"][0]
    assert lid["velocity"] == (0.0, 0.0, 0.0)  # the program's second segment
    assert lid["position"] == pytest.approx(0.03 - 300 * 2e-6 * 0.05, rel=1e-12)


def test_threads_and_restart_give_the_same_bits(scene, tmp_path):
    qs.set_threads(1)
    straight = qs.System.from_scene(str(scene))
    straight.advance(8000)
    qs.set_threads(2)
    a = qs.System.from_scene(str(scene))
    a.parallel_min = 0  # 400 spheres: below the default, every loop would stay on one thread
    a.advance(200)  # inside the lid's first segment: the program continues across the restart
    a.setup()  # a set-up that is not due does nothing (no set-up pass, the program keeps counting)
    qs.set_threads(1)  # two threads for the first part only: they crawl on a busy 2-core machine
    ck = str(tmp_path / "ck.h5")
    a.write_checkpoint(ck)
    b = qs.System.from_checkpoint(ck)
    assert b.step == 200 and b.stage == "python"
    b.parallel_min = 0
    b.advance(3800)
    ck2 = str(tmp_path / "ck2.h5")
    b.write_checkpoint(ck2)  # a checkpoint of a checkpoint reads back too
    b = qs.System.from_checkpoint(ck2)
    b.advance(4000)
    for x, y in zip(by_id(straight), by_id(b)):
        assert np.array_equal(x, y)
    assert [w["position"] for w in straight.walls] == [w["position"] for w in b.walls]
    qs.set_threads(1)


def test_views_are_views_and_read_only(scene):
    s = qs.System.from_scene(str(scene))
    s.setup()
    x, ids, r = s.positions[2], s.ids, s.radii
    before = x.copy()
    s.advance(5000)  # the spheres fall far past the skin: many rebuilds, which re-sort them
    assert not np.array_equal(x, before)
    # The views held across the rebuilds are the engine's arrays now, not stale buffers.
    assert np.array_equal(x, s.positions[2]) and np.array_equal(ids, s.ids) and np.array_equal(r, s.radii)
    assert not np.array_equal(ids, np.sort(ids))  # re-sorted by cell: memory order is not id order
    with pytest.raises(ValueError):
        x[0] = 1.0
    assert len(s) == 400 and s.ids.dtype == np.int64


def test_setters_keep_the_invariants(scene):
    s = qs.System.from_scene(str(scene))
    s.setup()
    with pytest.raises(ValueError, match=r"shape \(400, 3\)"):
        s.set_velocities(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="not finite"):
        v = np.zeros((400, 3))
        v[5, 1] = np.nan
        s.set_velocities(v)
    with pytest.raises(ValueError, match="no wall named 'roof'"):
        s.set_wall("roof", velocity=(0, 0, 0))
    with pytest.raises(ValueError, match="above skin"):
        s.set_wall("lid", velocity=(0, 0, -1e3))
    with pytest.raises(ValueError, match="not periodic"):
        s.set_periodic_length("z", 0.05)
    with pytest.raises(ValueError, match="skin must be >= 0"):
        s.skin = -1e-6
    listed = lambda: next(p["count"] for p in s.memory_use() if p["item"] == "pair")
    wide = listed()
    s.skin = 2e-5  # new lists at the next set-up: fewer listed pairs, the same physics
    assert s.skin == 2e-5 and not s.skin_auto and listed() < wide
    assert sum(p["bytes"] for p in s.memory_use()) > 149 * len(s)
    # Moving every particle onto one point: the set-up before the next step refuses it.
    xyz = np.zeros((400, 3)) + 0.006
    s.set_positions(xyz)
    with pytest.raises(qs.Error, match="overlap"):
        s.advance(1)


def test_a_prepared_sample_round_trip(tmp_path):
    """A case's checkpoint (not a scene): read, advanced, written, read and advanced again
    equals the straight continuation; its case text does not load as a scene."""
    prepared = os.environ.get("QS_PREPARED")
    if not prepared:
        pytest.skip("QS_PREPARED (a prepared.h5) not set: tests/test_python.sh sets it")
    straight = qs.System.from_checkpoint(prepared)
    straight.advance(400)
    a = qs.System.from_checkpoint(prepared)
    a.advance(150)
    b = via_checkpoint(a, tmp_path / "p.h5", 250)
    assert_same_particles(straight, b)
    # The limit is half the largest skin the run may use (an adaptive skin's ceiling,
    # 0.5 r_min): a change of 0.3 r_min exceeds it.
    with pytest.raises(ValueError, match="above half the skin"):
        b.set_periodic_length("x", b.box["hi"][0] - b.box["lo"][0] + 0.3 * min(b.radii))


def test_engine_errors_are_python_exceptions(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(SCENE.replace("dt = 2e-6", "dt = -1.0"))
    with pytest.raises(qs.Error, match=r"dt"):
        qs.System.from_scene(str(bad))
    trunc = tmp_path / "trunc.h5"
    trunc.write_bytes(b"\x89HDF\r\n\x1a\n" + b"\0" * 100)
    with pytest.raises(qs.Error, match="trunc.h5"):
        qs.System.from_checkpoint(str(trunc))
    assert issubclass(qs.InstabilityError, qs.Error)
    big = tmp_path / "big.toml"
    big.write_text(SCENE.replace("dt = 2e-6", "dt = 2e-3"))
    with pytest.raises(qs.Error, match="time step|dt"):
        qs.System.from_scene(str(big)).advance(1)


def test_contacts_and_measures(scene, tmp_path):
    s = qs.System.from_scene(str(scene))
    s.advance(10000)
    c = s.contacts()
    n = len(c["overlap"])
    assert n == s.contact_count > 0
    assert (c["overlap"] > 0).all()
    unit = c["branch"] / np.linalg.norm(c["branch"], axis=1)[:, None]
    assert np.abs(np.sum(c["tangential_force"] * unit, axis=1)).max() <= 1e-9 * np.abs(c["normal_force"]).max()
    assert np.array_equal(s.ids[c["i"]], c["id_i"])
    # The measures are `quicksand analyze`'s, on the same state.
    ck = str(tmp_path / "m.h5")
    s.write_checkpoint(ck)
    out = subprocess.run([QS_BIN, "analyze", ck, "--json"], check=True, capture_output=True, text=True).stdout
    import json
    cli = json.loads(out.strip().splitlines()[-1])
    m = s.measures()
    for k in ("p", "q", "e", "z_m", "a_c"):
        assert cli[k] is not None and np.isfinite(m[k]), k
        assert m[k] == pytest.approx(cli[k], rel=1e-12, abs=1e-300), k
    sigma = s.stress()
    assert np.trace(sigma) / 3 == pytest.approx(m["p"], rel=1e-12)


def scene_tables(out):
    """SCENE's tables as System.build's arguments (without its particles)."""
    return dict(
        run={"dt": 2e-6, "steps": 10000, "skin": 2e-4, "gravity": [0.0, 0.0, -300.0]},
        domain={"lo": [0.0, 0.0, 0.0], "hi": [0.012, 0.012, 0.03], "periodic": [True, True, False]},
        materials=[{"name": "sand", "density": 2650, "youngs_modulus": 5e7, "poisson_ratio": 0.25}],
        contact={"friction": 0.5, "rolling_friction": 0.1},
        walls=[{"name": "floor", "axis": "z", "side": "lower", "position": 0.0},
               {"name": "lid", "axis": "z", "side": "upper", "position": 0.03,
                "motion": [{"velocity": [0, 0, -0.05], "steps": 300}, {"velocity": [0, 0, 0]}]}],
        output={"directory": str(out), "thermo_every": 100})


def test_built_from_python_values(scene, tmp_path):
    """A System built from dicts and arrays (the particles of SCENE's [[generate]], given
    one by one) runs as the scene file does, and its scene text runs on the command line
    to the same bits."""
    qs.set_threads(1)
    ref = qs.System.from_scene(str(scene))  # not set up yet: memory order = id order
    p = {"id": ref.ids.copy(), "position": np.column_stack(ref.positions), "radius": ref.radii.copy(),
         "velocity": np.column_stack(ref.velocities), "material": "sand"}
    s = qs.System.build(particles=p, **scene_tables(tmp_path / "built"))
    assert np.array_equal(np.column_stack(s.positions), p["position"]) and np.array_equal(s.masses, ref.masses)
    assert [m["name"] for m in s.materials] == ["sand"]
    assert s.contact_coefficients("sand", "sand")["friction"] == 0.5
    ref.advance(4000)
    s.advance(4000)
    assert_same_particles(ref, s)
    text = tmp_path / "built.toml"
    text.write_text(s.scene_text.replace("steps = 10000", "steps = 4000"))
    subprocess.run([QS_BIN, "run", str(text), "-q", "-t", "1"], check=True)
    for x, y in zip(read_final(tmp_path / "built" / "final_particles.csv"), by_id(s)[:4]):
        assert np.array_equal(x, y)
    # Bad values are refused as a scene file's are, naming the key.
    with pytest.raises(qs.Error, match="unknown key .run.dtt."):
        qs.System.build(run={"dt": 1e-6, "dtt": 1e-6}, materials=scene_tables(tmp_path)["materials"])
    with pytest.raises(ValueError, match=r"particles\['radius'\]"):
        qs.System.build(particles={"position": np.zeros((3, 3)), "radius": [1e-4, 2e-4]}, **scene_tables(tmp_path))
    with pytest.raises(TypeError, match="run.dt"):
        qs.System.build(run={"dt": object()})


def test_material_setters_keep_the_bits_across_a_restart(scene, tmp_path):
    """Coefficients and moduli changed mid-run: checked before they apply, the masses
    follow the density, and a checkpoint keeps them (the resumed run equals the straight one)."""
    qs.set_threads(1)

    def change(s):
        s.set_contact(friction=0.3, restitution=0.6)
        s.set_contact(("sand", "sand"), rolling_damping=0.5)
        s.set_material("sand", density=3000.0, youngs_modulus=6e7)

    straight = qs.System.from_scene(str(scene))
    straight.advance(3000)
    change(straight)
    r = straight.radii
    assert np.array_equal(straight.masses, 4.0 * np.pi / 3.0 * r * r * r * 3000.0)  # LIGGGHTS' order, as at load
    assert straight.contact_coefficients("sand", "sand") == {
        "friction": 0.3, "rolling_friction": 0.1, "restitution": 0.6, "rolling_damping": 0.5}
    straight.advance(3000)
    a = qs.System.from_scene(str(scene))
    a.advance(3000)
    change(a)
    a.advance(1000)
    b = via_checkpoint(a, tmp_path / "m.h5", 2000)
    assert_same_particles(straight, b)
    # Refused values change nothing; a stiffer material meets the time-step check.
    for call, msg in ((lambda: b.set_contact(friction=-1.0), "friction must be >= 0"),
                      (lambda: b.set_contact(("sand", "steel"), friction=0.1), "no material named 'steel'"),
                      (lambda: b.set_material("sand", poisson_ratio=0.6), "poisson_ratio")):
        with pytest.raises(ValueError, match=msg):
            call()
    assert b.contact_coefficients("sand", "sand")["friction"] == 0.3 and b.materials[0]["poisson_ratio"] == 0.25
    b.set_material("sand", youngs_modulus=5e13)
    with pytest.raises(qs.Error, match="time step|dt"):
        b.advance(1)
