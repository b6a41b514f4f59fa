// Scene files: a valid scene loads into the expected System; bad ones are refused
// with a message naming the key (and line) -- unknown key, wrong type, negative
// radius, restitution outside (0.05, 1], overlapping glued layout, missing file,
// a time step above the stable limit.
#include <gtest/gtest.h>

#include <string>

#include <sys/stat.h>
#include <unistd.h>

#include "app/scene.hpp"
#include "checkpoint/config.hpp"
#include "state/error.hpp"

namespace {

const char* kBase = R"(
[run]
dt = 1e-6
steps = 10
skin = 1e-4

[domain]
lo = [0, 0, 0]
hi = [0.01, 0.01, 0.01]
periodic = [true, true, false]

[[material]]
name = "sand"
density = 2650
youngs_modulus = 1e8
poisson_ratio = 0.25

[contact]
restitution = 0.8

[[wall]]
name = "bottom"
axis = "z"
side = "lower"
position = 0.0
material = "sand"

[[wall]]
name = "top"
axis = "z"
side = "upper"
position = 0.01
material = "sand"
)";

std::string with(const std::string& extra) { return std::string(kBase) + extra; }

const char* kTwo = R"(
[[particle]]
position = [0.005, 0.005, 0.002]
radius = 0.0005

[[particle]]
position = [0.005, 0.005, 0.0035]
radius = 0.0005
velocity = [0, 0, -0.1]
)";

// Expects parse + setup to fail with a message containing every fragment.
void expect_refused(const std::string& text, std::initializer_list<const char*> fragments) {
  try {
    qs::Scene sc = qs::parse_scene(text, "scene.toml");
    sc.system.setup();
    FAIL() << "accepted a bad scene; expected: " << *fragments.begin();
  } catch (const qs::Error& e) {
    const std::string msg = e.what();
    for (const char* f : fragments) EXPECT_NE(msg.find(f), std::string::npos) << "message: " << msg;
  }
}

TEST(Scene, ValidSceneLoads) {
  qs::Scene sc = qs::parse_scene(with(kTwo), "scene.toml");
  EXPECT_EQ(sc.steps, 10);
  EXPECT_EQ(sc.system.particles.size(), 2u);
  EXPECT_EQ(sc.system.walls.size(), 2u);
  EXPECT_DOUBLE_EQ(sc.system.materials().pair(0, 0).restitution, 0.8);
  EXPECT_DOUBLE_EQ(sc.system.materials().pair(0, 0).friction, 0.5);  // default
  sc.system.setup();
  sc.system.run(sc.steps);
  EXPECT_EQ(sc.system.step, 10);
}

TEST(Scene, UnknownKeyNamesKeyAndLine) {
  expect_refused(with(kTwo) + "\n[output]\ndirectroy = \"x\"\n", {"unknown key 'output.directroy'", "scene.toml:"});
  std::string t = with(kTwo);
  t.replace(t.find("skin = 1e-4"), 11, "skim = 1e-4");
  expect_refused(t, {"unknown key 'run.skim'", "scene.toml:5"});
}

TEST(Scene, WrongTypeNamesKey) {
  std::string t = with(kTwo);
  t.replace(t.find("dt = 1e-6"), 9, "dt = \"small\"");
  expect_refused(t, {"'run.dt' must be a number"});
  expect_refused(with(kTwo) + "\n[[generate]]\ncount = 2.5\nmaterial = \"sand\"\nradius = 1e-4\n",
                 {"'generate[0].count' must be an integer"});
}

TEST(Scene, NegativeRadiusRefused) {
  expect_refused(with("\n[[particle]]\nposition = [0.005, 0.005, 0.002]\nradius = -0.001\n"),
                 {"'particle[0].radius' must be > 0"});
}

// nan and inf are TOML numbers: refused for every key, naming it (a wall at nan let
// the particles fall through the floor; an infinite box listed no pair).
TEST(Scene, NonFiniteNumbersRefused) {
  for (const char* v : {"nan", "inf", "-inf"}) {
    std::string t = with(kTwo);
    t.replace(t.find("position = 0.01"), 15, std::string("position = ") + v);
    expect_refused(t, {"'wall[1].position' must be a finite number"});
  }
  std::string t = with(kTwo);
  t.replace(t.find("dt = 1e-6"), 9, "dt = inf");
  expect_refused(t, {"'run.dt' must be a finite number, got inf"});
}

// Deep nesting overflowed toml11's recursive parser (a crash, 20 KB of text): refused
// before parsing, naming the line; brackets in strings and comments do not count.
TEST(Scene, DeepNestingRefusedBeforeParsing) {
  const std::string deep = "x = " + std::string(10000, '[') + std::string(10000, ']') + "\n";
  expect_refused(with(kTwo) + "\n[output]\n" + deep, {"scene.toml:", "nest deeper than 64 levels"});
  const std::string tables = "x = " + [] {
    std::string t;
    for (int k = 0; k < 5000; ++k) t += "{a = ";
    return t + "1" + std::string(5000, '}');
  }() + "\n";
  expect_refused(with(kTwo) + "\n[output]\n" + tables, {"nest deeper than 64 levels"});
  // 200 brackets inside a string, a literal string and a comment are text, not nesting.
  const std::string b(200, '[');
  EXPECT_NO_THROW(qs::check_toml_nesting(
      "a = \"" + b + "\"\nb = '" + b + "'\n# " + b + "\nc = \"\"\"\n" + b + "\"\"\"\n", "t.toml"));
  // A multi-line string may close with 4 or 5 quotes: the nesting after it still counts.
  for (const std::string close : {"\"\"\"\"", "\"\"\"\"\"", "''''", "'''''"}) {
    const std::string str = close.substr(0, 3) + "x" + close;  // """x"""" and the like
    std::string deep_after = "a = [";
    deep_after.append(str).append(", ").append(100, '[').append(100, ']').append("]\n");
    EXPECT_THROW(qs::check_toml_nesting(deep_after, "t.toml"), qs::Error) << close;
    std::string fine;
    for (int k = 0; k < 100; ++k) fine.append("a").append(std::to_string(k)).append(" = [").append(str).append("]\n");
    EXPECT_NO_THROW(qs::check_toml_nesting(fine, "t.toml")) << close;
  }
  // The scene hash of a checkpoint's stored text does not crash on it either.
  EXPECT_EQ(qs::scene_hash(deep).rfind("fnv1a64:", 0), 0u);
}

// A FIFO would block the read and /dev/zero never end it: only regular files are read.
TEST(Scene, OnlyRegularFilesAreRead) {
  const std::string fifo = ::testing::TempDir() + "qs_scene_fifo_" + std::to_string(::getpid());
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  for (const std::string& path : {fifo, std::string("/dev/zero"), ::testing::TempDir()}) {
    try {
      qs::load_scene(path);
      ADD_FAILURE() << path << " was read";
    } catch (const qs::Error& e) {
      EXPECT_NE(std::string(e.what()).find("is not a regular file"), std::string::npos) << e.what();
    }
  }
  ::unlink(fifo.c_str());
}

// id = INT64_MAX overflowed the next id (UBSan); ids beyond the engine's range are
// refused where they are written.
TEST(Scene, IdOutOfRangeRefused) {
  expect_refused(with("\n[[particle]]\nid = 9223372036854775807\nposition = [0.005, 0.005, 0.002]\nradius = 0.0005\n"),
                 {"particle[0].id", "[1, 2^31)"});
}

// A radius in mm where metres were meant made [[generate]] list ~1e14 lattice sites.
TEST(Scene, HugeLatticeRefusedBeforeAllocating) {
  expect_refused(with("\n[[generate]]\ncount = 10\nmaterial = \"sand\"\nradius = 1e-7\n"),
                 {"generate[0].spacing", "more than 1e8", "metres"});
}

TEST(Scene, RestitutionRangeRefused) {
  std::string t = with(kTwo);
  t.replace(t.find("restitution = 0.8"), 17, "restitution = 0.01");
  expect_refused(t, {"'contact.restitution' must be in (0.05, 1]"});
  t = with(kTwo);
  t.replace(t.find("restitution = 0.8"), 17, "restitution = 1.2");
  expect_refused(t, {"'contact.restitution'"});
  t = with(kTwo) + "\n[[contact.pair]]\nmaterials = [\"sand\", \"sand\"]\nrestitution = 0.05\n";
  expect_refused(t, {"'contact.pair[0].restitution' must be in (0.05, 1]"});
}

TEST(Scene, OverlappingGluedLayoutRefused) {
  // One particle glued to each wall, overlapping each other: imposed motion would
  // press them together forever.
  const char* g = R"(
[[particle]]
position = [0.005, 0.005, 0.0049]
radius = 0.0006
glued = "bottom"

[[particle]]
position = [0.005, 0.005, 0.0055]
radius = 0.0006
glued = "top"

[[particle]]
position = [0.002, 0.002, 0.005]
radius = 0.0005
)";
  expect_refused(with(g), {"overlapping glued layout", "particles 1 and 2"});
  // A glued particle cutting into another wall (touching its own is allowed).
  expect_refused(with("\n[[particle]]\nposition = [0.005, 0.005, 0.0003]\nradius = 0.0005\nglued = \"top\"\n"
                      "[[particle]]\nposition = [0.005, 0.005, 0.005]\nradius = 0.0005\n"),
                 {"glued particle overlaps wall 'bottom'"});
  expect_refused(with("\n[[particle]]\nposition = [0.005, 0.005, 0.005]\nradius = 0.0005\nglued = \"middle\"\n"),
                 {"'particle[0].glued'", "'middle'"});
}

TEST(Scene, GluedLayerSelectsByThickness) {
  qs::Scene sc = qs::parse_scene(with(kTwo) + "\n[[glued_layer]]\nwall = \"bottom\"\nthickness = 0.0025\n", "s.toml");
  EXPECT_EQ(sc.system.particles.glue[0], 0);          // z = 2 mm: within 2.5 mm of the floor
  EXPECT_EQ(sc.system.particles.glue[1], qs::kFree);  // z = 3.5 mm
}

TEST(Scene, MissingFileRefused) {
  EXPECT_THROW(qs::load_scene("/nonexistent/scene.toml"), qs::Error);
  try {
    qs::load_scene("/nonexistent/scene.toml");
  } catch (const qs::Error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/scene.toml"), std::string::npos);
  }
}

TEST(Scene, MalformedTomlRefused) { expect_refused("[run\ndt = 1\n", {"cannot parse scene.toml"}); }

TEST(Scene, TimeStepAboveLimitRefusedWithBothEstimates) {
  std::string t = with(kTwo);
  t.replace(t.find("dt = 1e-6"), 9, "dt = 1e-4");
  expect_refused(t, {"time step dt = 0.0001 s exceeds", "Rayleigh", "Hertz", "allow_large_dt"});
  // The explicit override lets it through, loudly.
  t.replace(t.find("skin = 1e-4"), 11, "skin = 1e-4\nallow_large_dt = true");
  qs::Scene sc = qs::parse_scene(t, "scene.toml");
  sc.system.setup();
  EXPECT_NE(sc.system.dt_warning().find("WARNING"), std::string::npos);
}

TEST(Scene, ParticleOutsideWallRefused) {
  expect_refused(with("\n[[particle]]\nposition = [0.005, 0.005, 0.02]\nradius = 0.0005\n"), {"outside wall 'top'"});
}

TEST(Scene, GenerateIsSeededAndNonOverlapping) {
  const std::string g =
      "\n[[generate]]\ncount = 50\nmaterial = \"sand\"\nradius_min = 2e-4\nradius_max = 4e-4\n"
      "region_lo = [0, 0, 0.0005]\nregion_hi = [0.01, 0.01, 0.0095]\nseed = 3\n";
  qs::Scene a = qs::parse_scene(with(g), "a.toml");
  qs::Scene b = qs::parse_scene(with(g), "b.toml");
  ASSERT_EQ(a.system.particles.size(), 50u);
  EXPECT_EQ(a.system.particles.x[0], b.system.particles.x[0]);
  EXPECT_EQ(a.system.particles.radius, b.system.particles.radius);
  a.system.setup();
  EXPECT_EQ(a.system.contact_count(), 0u);
  expect_refused(with("\n[[generate]]\ncount = 100000\nmaterial = \"sand\"\nradius = 4e-4\n"),
                 {"'generate[0].count'", "lattice sites"});
}

}  // namespace
