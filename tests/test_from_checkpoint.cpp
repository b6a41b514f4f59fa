// Runs from any state (app/from_checkpoint.hpp): a scene read on a checkpoint takes
// the state from it and its settings from the scene; the same settings continue the
// state bit for bit; omitted tables are the checkpoint's; changes are listed and
// applied (a density re-derives the masses); what would break the state is refused,
// naming the item.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <string>
#include <unistd.h>

#include "app/from_checkpoint.hpp"
#include "app/scene.hpp"
#include "checkpoint/checkpoint.hpp"
#include "state/error.hpp"

namespace {

namespace fs = std::filesystem;

// Settings and walls of the scene; the particles come after it.
const char* kSettings = R"(
[run]
dt = 1e-6
steps = 100
skin = 1e-4
gravity = [0, 0, -9.81]

[domain]
lo = [0, 0, 0]
hi = [0.01, 0.01, 0.01]
periodic = [true, true, false]

[[material]]
name = "sand"
density = 2650
youngs_modulus = 1e8
poisson_ratio = 0.25

[[material]]
name = "steel"
density = 7800
youngs_modulus = 2e8
poisson_ratio = 0.3

[contact]
friction = 0.4

[[wall]]
name = "bottom"
axis = "z"
position = 0.0
material = "steel"

[[wall]]
name = "top"
axis = "z"
side = "upper"
position = 0.01
material = "steel"
)";

// Three spheres falling onto each other and the floor: contacts with histories
// within a hundred steps.
const char* kParticles = R"(
[[particle]]
position = [0.005, 0.005, 0.00051]
radius = 0.0005
material = "sand"

[[particle]]
position = [0.005, 0.0054, 0.00145]
radius = 0.0005
velocity = [0.02, 0, -0.3]
angular_velocity = [1, 2, 3]
material = "sand"

[[particle]]
position = [0.0055, 0.005, 0.0024]
radius = 0.0004
velocity = [0, 0.01, -0.5]
material = "sand"
)";

std::string replaced(std::string t, const std::string& from, const std::string& to) {
  const auto k = t.find(from);
  EXPECT_NE(k, std::string::npos) << from;
  if (k != std::string::npos) t.replace(k, from.size(), to);
  return t;
}

class FromCheckpoint : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("qs_from_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
    qs::Scene sc = qs::parse_scene(std::string(kSettings) + kParticles, "scene.toml");
    sc.system.setup();
    sc.system.run(150);
    ck_ = (dir_ / "ck.h5").string();
    qs::CheckpointInfo info;
    info.stage = "run";
    qs::write_checkpoint(sc.system, ck_, info);
    sc.system.run(100);
    straight_ = std::move(sc.system);
  }
  void TearDown() override { fs::remove_all(dir_); }

  qs::Scene on_checkpoint(const std::string& text, qs::StartState* st = nullptr) {
    return qs::scene_on_checkpoint(text, "scene2.toml", ck_, st);
  }
  void expect_refused(const std::string& text, std::initializer_list<const char*> fragments) {
    try {
      on_checkpoint(text);
      FAIL() << "accepted; expected: " << *fragments.begin();
    } catch (const qs::Error& e) {
      const std::string msg = e.what();
      for (const char* f : fragments) EXPECT_NE(msg.find(f), std::string::npos) << "message: " << msg;
    }
  }

  fs::path dir_;
  std::string ck_;
  qs::System straight_;  // 150 steps, checkpoint, 100 steps
};

TEST_F(FromCheckpoint, SameSettingsContinueBitForBit) {
  qs::StartState st;
  qs::Scene sc = on_checkpoint(kSettings, &st);
  EXPECT_TRUE(st.continues());
  EXPECT_TRUE(st.changed.empty());
  EXPECT_FALSE(st.hash.empty());
  qs::System& s = sc.system;
  EXPECT_EQ(s.step, 150);
  ASSERT_GT(s.contact_count() + s.wall_contact_count(), 0u) << "the test needs contacts with histories";
  s.run(100);  // restored as set up: no set-up pass
  ASSERT_EQ(s.particles.size(), straight_.particles.size());
  for (std::size_t i = 0; i < s.particles.size(); ++i)
    for (int a = 0; a < 3; ++a) {
      EXPECT_EQ(s.particles.x[a][i], straight_.particles.x[a][i]);
      EXPECT_EQ(s.particles.v[a][i], straight_.particles.v[a][i]);
      EXPECT_EQ(s.particles.omega[a][i], straight_.particles.omega[a][i]);
    }
  EXPECT_EQ(s.step, straight_.step);
  EXPECT_EQ(s.time, straight_.time);
}

TEST_F(FromCheckpoint, OmittedTablesAreTheCheckpoints) {
  qs::StartState st;
  qs::Scene sc = on_checkpoint("[run]\ndt = 1e-6\nsteps = 5\nskin = 1e-4\ngravity = [0, 0, -9.81]\n", &st);
  EXPECT_TRUE(st.continues()) << (st.changed.empty() ? "" : st.changed[0]);
  const qs::System& s = sc.system;
  ASSERT_EQ(s.walls.size(), 2u);
  EXPECT_EQ(s.walls[1].name, "top");
  ASSERT_EQ(s.materials().ntypes(), 2);
  EXPECT_EQ(s.materials().material(1).name, "steel");
  EXPECT_EQ(s.materials().pair(0, 1).friction, 0.4);
  EXPECT_TRUE(s.domain.periodic[0] && s.domain.periodic[1] && !s.domain.periodic[2]);
  EXPECT_EQ(sc.steps, 5);
}

TEST_F(FromCheckpoint, ChangesAreListedAndApplied) {
  std::string t = replaced(kSettings, "friction = 0.4", "friction = 0.2");
  t = replaced(t, "side = \"upper\"\nposition = 0.01", "side = \"upper\"\nposition = 0.02\nvelocity = [0, 0, -0.01]");
  t = replaced(t, "density = 2650", "density = 5300");
  t = replaced(t, "dt = 1e-6", "dt = 5e-7");
  t += "\n[[glued_layer]]\nwall = \"bottom\"\nthickness = 0.0006\n";
  qs::StartState st;
  qs::Scene sc = on_checkpoint(t, &st);
  EXPECT_FALSE(st.continues());
  std::string all;
  for (const auto& c : st.changed) all += c + "\n";
  for (const char* key : {"contact[sand-sand].friction: 0.4 in the checkpoint, 0.2 in the scene",
                          "wall[top].velocity", "material[sand].density", "run.dt", "masses of the 3 particles"})
    EXPECT_NE(all.find(key), std::string::npos) << key << " not in:\n" << all;
  ASSERT_EQ(st.kept.size(), 1u);
  EXPECT_NE(st.kept[0].find("wall 'top' at z = 0.01 m (the scene says 0.02)"), std::string::npos) << st.kept[0];
  ASSERT_EQ(st.glued.size(), 1u);
  EXPECT_NE(st.glued[0].find("particles glued to wall 'bottom'"), std::string::npos);
  qs::System& s = sc.system;
  EXPECT_EQ(s.materials().pair(0, 0).friction, 0.2);
  EXPECT_EQ(s.walls[1].position, 0.01);  // the state's
  EXPECT_EQ(s.walls[1].velocity.z, -0.01);
  EXPECT_EQ(s.settings.dt, 5e-7);
  const double r = s.particles.radius[0];
  EXPECT_DOUBLE_EQ(s.particles.mass[0], 4.0 / 3.0 * 3.14159265358979323846 * r * r * r * 5300);
  EXPECT_NE(s.particles.glue[0] + s.particles.glue[1] + s.particles.glue[2], 3 * qs::kFree);
  s.setup();
  s.run(10);
  EXPECT_EQ(s.step, 160);
}

TEST_F(FromCheckpoint, WhatWouldBreakTheStateIsRefused) {
  expect_refused(std::string(kSettings) + kParticles, {"scene2.toml:", "[[particle]] is not allowed here"});
  expect_refused(std::string(kSettings) + "\n[[generate]]\ncount = 1\nradius = 1e-4\nmaterial = \"sand\"\n",
                 {"[[generate]] is not allowed here"});
  std::string iron = replaced(kSettings, "name = \"steel\"", "name = \"iron\"");
  for (int k = 0; k < 2; ++k) iron = replaced(iron, "material = \"steel\"", "material = \"iron\"");
  expect_refused(iron,
                 {"materials (sand, iron) are not the checkpoint's (sand, steel)"});
  expect_refused(replaced(kSettings, "name = \"top\"", "name = \"lid\""),
                 {"the checkpoint's wall 'top' is not among the scene's walls (bottom, lid)"});
  expect_refused(replaced(kSettings, "side = \"upper\"", "side = \"lower\""),
                 {"wall 'top' is the upper z wall in the checkpoint, the lower z wall in the scene"});
  expect_refused(replaced(kSettings, "periodic = [true, true, false]", "periodic = [true, false, false]"),
                 {"[domain] periodic axes x are not the checkpoint's (xy)"});
  expect_refused(std::string(kSettings) + "\n[[glued_layer]]\nwall = \"floor\"\nthickness = 1e-3\n",
                 {"names an unknown wall 'floor'"});
  expect_refused(std::string(kSettings) + "\n[[glued_layer]]\nwall = \"bottom\"\nthickness = 1\n",
                 {"glues every particle"});
  try {
    qs::scene_on_checkpoint(kSettings, "scene2.toml", (dir_ / "missing.h5").string(), nullptr);
    FAIL() << "a missing checkpoint was accepted";
  } catch (const qs::Error& e) {
    EXPECT_NE(std::string(e.what()).find("missing.h5"), std::string::npos) << e.what();
  }
}

TEST(FromCheckpointKey, RelativePathsAreTheScenesFolders) {
  EXPECT_EQ(qs::scene_from_key("[run]\nfrom = \"../p/ck.h5\"\n", "/a/b/scene.toml"), "/a/p/ck.h5");
  EXPECT_EQ(qs::scene_from_key("[run]\nfrom = \"/x/ck.h5\"\n", "b/scene.toml"), "/x/ck.h5");
  EXPECT_EQ(qs::scene_from_key("[run]\ndt = 1\n", "scene.toml"), "");
  // Without a base state a scene needs particles.
  EXPECT_THROW(qs::parse_scene(std::string(kSettings) + "\n", "s.toml"), qs::Error);
}

}  // namespace
