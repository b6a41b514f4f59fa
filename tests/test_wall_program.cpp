// Wall motion programs (engine/wall_program.hpp): piecewise-constant velocities by
// steps or durations, sinusoids whose positions follow the displacement exactly at the
// steps, rest after the last segment, and the scene's [[wall.motion]] tables with their
// refusals.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <string>

#include "app/scene.hpp"
#include "engine/wall_program.hpp"
#include "state/error.hpp"

namespace {

qs::WallSegment constant(double vz, std::int64_t steps = -1, double duration = -1) {
  qs::WallSegment s;
  s.velocity = qs::Vec3{0, 0, vz};
  s.steps = steps;
  s.duration = duration;
  return s;
}

TEST(WallProgram, PiecewiseVelocitiesThenRest) {
  qs::WallProgram p;
  p.wall = "lid";
  p.segments = {constant(-0.01, 3), constant(0.02, -1, 2e-6), constant(0.0, 1)};
  const double dt = 1e-6;
  EXPECT_EQ(p.lengths(dt), (std::vector<std::int64_t>{3, 2, 1}));
  const double want[] = {-0.01, -0.01, -0.01, 0.02, 0.02, 0.0, 0.0, 0.0};
  for (int n = 0; n < 8; ++n) EXPECT_EQ(p.velocity(n, dt).z, want[n]) << "step " << n;
  EXPECT_EQ(p.max_speed(2), 0.02);
  EXPECT_EQ(p.describe(), "3 segments: [0, 0, -0.01] m/s for 3 steps; [0, 0, 0.02] m/s for 2e-06 s; at rest for 1 "
                          "steps; then at rest");
  p.segments.back().steps = -1;  // open-ended: holds to the end
  EXPECT_EQ(p.velocity(1000000, dt).z, 0.0);
  p.segments = {constant(-0.01, 2), constant(0.5)};
  EXPECT_EQ(p.velocity(1000000, dt).z, 0.5);
}

TEST(WallProgram, DurationOfNoStepIsRefused) {
  qs::WallProgram p;
  p.wall = "lid";
  p.segments = {constant(-0.01, -1, 4e-7), constant(0.0)};
  try {
    p.lengths(1e-6);
    FAIL() << "a segment of 0 steps was accepted";
  } catch (const qs::Error& e) {
    EXPECT_NE(std::string(e.what()).find("wall 'lid': motion segment 1 lasts no step"), std::string::npos) << e.what();
  }
}

TEST(WallProgram, SinusoidPositionsFollowTheDisplacement) {
  qs::WallProgram p;
  p.wall = "w";
  qs::WallSegment s;
  s.sinusoid = true;
  s.amplitude = qs::Vec3{0, 1e-4, 2e-5};
  s.period = 1e-3;
  s.phase = 0.3;
  s.steps = 2000;
  p.segments = {s};
  const double dt = 1e-6, w = 2 * std::numbers::pi / s.period;
  double z = 0.05;  // integrated as the engine moves a wall: z += dt v_z
  for (int n = 0; n < 2000; ++n) {
    z += dt * p.velocity(n, dt).z;
    const double want = 0.05 + 2e-5 * (std::sin(w * (n + 1) * dt + 0.3) - std::sin(0.3));
    ASSERT_NEAR(z, want, 1e-15) << "step " << n + 1;  // rounding of z += dt v only: no drift
  }
  EXPECT_NEAR(z, 0.05, 1e-15);  // two whole periods
  EXPECT_EQ(p.velocity(2000, dt).z, 0.0);
  EXPECT_DOUBLE_EQ(p.max_speed(1), 1e-4 * w);
}

const char* kScene = R"(
[run]
dt = 1e-6
steps = 10
[domain]
lo = [0, 0, 0]
hi = [0.01, 0.01, 0.01]
[[material]]
name = "sand"
density = 2650
youngs_modulus = 1e8
poisson_ratio = 0.25
[[particle]]
position = [0.005, 0.005, 0.005]
radius = 0.0005
[[wall]]
name = "lid"
axis = "z"
side = "upper"
position = 0.01
)";

std::string with(const std::string& motion) { return std::string(kScene) + motion; }

void expect_refused(const std::string& text, const char* fragment) {
  try {
    qs::parse_scene(text, "scene.toml");
    FAIL() << "accepted; expected: " << fragment;
  } catch (const qs::Error& e) {
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << "message: " << e.what();
  }
}

TEST(WallProgram, SceneReadsMotionTables) {
  const qs::Scene sc = qs::parse_scene(with(R"(
[[wall.motion]]
velocity = [0, 0, -0.01]
steps = 1500
[[wall.motion]]
amplitude = [0, 0, 1e-5]
period = 1e-3
duration = 2e-3
[[wall.motion]]
velocity = [0, 0, 0]
)"),
                                       "scene.toml");
  ASSERT_EQ(sc.programs.size(), 1u);
  const qs::WallProgram& p = sc.programs[0];
  EXPECT_EQ(p.wall, "lid");
  ASSERT_EQ(p.segments.size(), 3u);
  EXPECT_EQ(p.segments[0].steps, 1500);
  EXPECT_TRUE(p.segments[1].sinusoid);
  EXPECT_EQ(p.segments[1].duration, 2e-3);
  EXPECT_EQ(p.segments[2].steps, -1);
  EXPECT_EQ(sc.system.walls[0].velocity.z, 0.0);  // at rest at set-up
}

TEST(WallProgram, SceneRefusesBadPrograms) {
  expect_refused(with("velocity = [0, 0, -1]\n[[wall.motion]]\nvelocity = [0, 0, 1]\n"),
                 "'wall[0].motion' cannot be combined with 'velocity'");
  expect_refused(with("[[wall.motion]]\nvelocity = [0, 0, 1]\namplitude = [0, 0, 1]\nperiod = 1\n"),
                 "either 'velocity' (constant) or 'amplitude' and 'period'");
  expect_refused(with("[[wall.motion]]\nsteps = 10\n"), "either 'velocity' (constant)");
  expect_refused(with("[[wall.motion]]\nvelocity = [0, 0, 1]\n[[wall.motion]]\nvelocity = [0, 0, 0]\nsteps = 3\n"),
                 "'wall[0].motion[0].steps' is missing: only the last segment may be open-ended");
  expect_refused(with("[[wall.motion]]\nvelocity = [0, 0, 1]\nsteps = 0\n"), "'wall[0].motion[0].steps' must be >= 1");
  expect_refused(with("[[wall.motion]]\nvelocity = [0, 0, 1]\nsteps = 2\nduration = 1e-3\n"),
                 "'wall[0].motion[0].duration' cannot be combined with 'steps'");
  expect_refused(with("[[wall.motion]]\namplitude = [0, 0, 1e-5]\nperiod = -1\n"), "'wall[0].motion[0].period' must be > 0");
  expect_refused(with("[[wall.motion]]\nvelocity = [0, 0, 1]\nspeed = 2\n"), "unknown key 'wall[0].motion[0].speed'");
  expect_refused(with("motion = 3\n"), "motion");
}

}  // namespace
