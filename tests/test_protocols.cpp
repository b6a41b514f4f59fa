// The study's protocols on small samples: gradation, servo targets, PB's expansion,
// PC's velocity injections, cyclic shear reversals and constant volume, exact
// resume, and case-file validation.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "measures/measures.hpp"
#include "app/case.hpp"
#include "app/protocol_cmd.hpp"
#include "checkpoint/checkpoint.hpp"
#include "state/error.hpp"
#include "protocols/measure.hpp"
#include "protocols/preparation.hpp"
#include "protocols/psd.hpp"
#include "protocols/sample.hpp"
#include "protocols/shear.hpp"

namespace fs = std::filesystem;
namespace pr = qs::protocols;

namespace {

// 216 spheres of the F65 gradation at 5x the paper's time step (0.17 of the limit).
const std::string kSmall = R"(
[case]
name = "small"
[sample]
count = 216
seed = 3
[engine]
dt = 1e-8
[preparation]
protocol = "PA"
mu_1 = 0.1
stage1_wall_velocity = 0.5
[preparation.servo]
max_strain_rate = 20.0
quiet_ratio = 1e-3
hold_steps = 2000
[shear]
csr = 0.3
gamma_dot = 10.0
record_interval = 200
glue_thickness = 0.6
max_cycles = 3
)";

std::string tmpdir(const std::string& name) {
  const fs::path p = fs::temp_directory_path() / ("qs_protocols_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(p);
  fs::create_directories(p);
  return p.string();
}

pr::CaseConfig small_case(const std::string& extra = "") { return qs::parse_case(kSmall + extra, "small.toml"); }

pr::RunControl control(const std::string& dir) {
  pr::RunControl rc;
  rc.directory = dir;
  rc.checkpoint_minutes = 0;
  rc.engine_version = "test";
  return rc;
}

// A prepared sample shared by the tests below (prepared once per process).
const std::string& prepared_path() {
  static std::string path = [] {
    const std::string dir = tmpdir("prepared");
    pr::CaseConfig c = small_case();
    pr::Preparation prep(c);
    qs::System s = prep.initial_state();
    return prep.run(s, control(dir));
  }();
  return path;
}

void expect_same_state(const qs::System& a, const qs::System& b) {
  ASSERT_EQ(a.particles.size(), b.particles.size());
  EXPECT_EQ(a.step, b.step);
  for (int d = 0; d < 3; ++d) {
    EXPECT_EQ(0, std::memcmp(a.particles.x[d].data(), b.particles.x[d].data(), a.particles.size() * sizeof(double)));
    EXPECT_EQ(0, std::memcmp(a.particles.v[d].data(), b.particles.v[d].data(), a.particles.size() * sizeof(double)));
    EXPECT_EQ(
        0, std::memcmp(a.particles.omega[d].data(), b.particles.omega[d].data(), a.particles.size() * sizeof(double)));
    EXPECT_EQ(a.domain.lo[d], b.domain.lo[d]);
    EXPECT_EQ(a.domain.hi[d], b.domain.hi[d]);
  }
  ASSERT_EQ(a.walls.size(), b.walls.size());
  for (std::size_t w = 0; w < a.walls.size(); ++w) EXPECT_EQ(a.walls[w].position, b.walls[w].position);
}

}  // namespace

TEST(Protocols, F65GradationMatchesTheStudy) {
  const pr::Gradation g = pr::f65_gradation(15625, 0.11e-3, 0.44e-3, 10);
  std::int64_t n = 0;
  for (const auto& k : g.classes) n += k.count;
  EXPECT_EQ(n, 15625);
  std::printf("%s", g.describe().c_str());
  // The group's continuous CVD gives D10 0.147, D50 0.214, D60 0.230 mm, Cu 1.57;
  // ten classes of width 0.033 mm move them by less than a quarter class width.
  EXPECT_NEAR(g.d10 * 1e3, 0.147, 0.008);
  EXPECT_NEAR(g.d50 * 1e3, 0.214, 0.008);
  EXPECT_NEAR(g.d60 * 1e3, 0.230, 0.008);
  EXPECT_NEAR(g.cu, 1.57, 0.08);
  EXPECT_DOUBLE_EQ(pr::f65_cvd(0.0), 0.0);
  EXPECT_DOUBLE_EQ(pr::f65_cvd(1.0), 1.0);
  EXPECT_THROW(pr::f65_gradation(100, 0.4e-3, 0.1e-3, 10), qs::Error);
}

TEST(Protocols, ServoReachesTheAnisotropicTarget) {
  qs::System s;
  qs::CheckpointInfo info;
  qs::read_checkpoint(prepared_path(), s, &info);
  EXPECT_EQ(info.protocol.at("status"), "done");
  const auto st = pr::axis_stresses(s);
  std::printf("prepared: sigma_xx %.1f sigma_yy %.1f sigma_zz %.1f Pa, e = %.4f\n", st[0], st[1], st[2],
              qs::analysis::void_ratio(s));
  // Tolerance 1% (servo.tolerance default), held for hold_steps.
  EXPECT_NEAR(st[0], 75e3, 750.0);
  EXPECT_NEAR(st[1], 75e3, 750.0);
  EXPECT_NEAR(st[2], 150e3, 1500.0);
  EXPECT_TRUE(s.domain.periodic[0] && s.domain.periodic[1] && !s.domain.periodic[2]);
  for (int k = 1; k <= 4; ++k)
    EXPECT_TRUE(fs::exists(fs::path(prepared_path()).parent_path() / ("PA_stage" + std::to_string(k) + ".h5")));
}

TEST(Protocols, ExpansionScalesCoordinatesByExactlyLambda) {
  qs::System s;
  qs::read_checkpoint(prepared_path(), s);
  const qs::System before = s;
  pr::expand(s, 1.0005);
  for (std::size_t i = 0; i < s.particles.size(); ++i)
    for (int a = 0; a < 3; ++a) ASSERT_EQ(s.particles.x[a][i], before.particles.x[a][i] * 1.0005);
  for (int a = 0; a < 3; ++a) {
    EXPECT_EQ(s.domain.lo[a], before.domain.lo[a] * 1.0005);
    EXPECT_EQ(s.domain.hi[a], before.domain.hi[a] * 1.0005);
  }
  EXPECT_EQ(s.walls[1].position, before.walls[1].position * 1.0005);
}

TEST(Protocols, PcInjectsVelocitiesOnItsPeriod) {
  // Stop PC in stage 2 at several control points: the number of injections equals the
  // completed periods of n_stage steps since the stage began.
  pr::CaseConfig c = small_case();
  c.preparation.protocol = "PC";
  c.preparation.pc_n_stage = 3000;
  c.preparation.pc_kicks = 100;
  c.preparation.pc_v1 = 0.05;
  const std::string dir = tmpdir("pc");
  pr::Preparation prep(c);
  qs::System s = prep.initial_state();
  std::int64_t stage2_start = -1, checked = 0;
  pr::RunControl rc = control(dir);
  rc.stop_after = [&](std::int64_t step) {
    const auto m = prep.save_state();
    if (prep.current_stage() != 2) return false;
    if (stage2_start < 0) stage2_start = std::stoll(m.at("prep.stage_start"));
    const std::int64_t rel = step - stage2_start;
    EXPECT_EQ(std::stoll(m.at("prep.kicks")), rel / 3000) << "at step " << step;
    if (rel > 0 && rel % 3000 == 0) {
      // Just injected: every free particle's components within [-v1, v1], not all zero.
      double vmax = 0;
      for (int a = 0; a < 3; ++a)
        for (double v : s.particles.v[a]) vmax = std::max(vmax, std::abs(v));
      EXPECT_LE(vmax, 0.05);
      EXPECT_GT(vmax, 0.04);
    }
    ++checked;
    return rel >= 4 * 3000;
  };
  EXPECT_EQ(prep.run(s, rc), "");
  EXPECT_GT(checked, 1000);
}

TEST(Protocols, ShearReversesAtTauAmpAtConstantVolume) {
  pr::CaseConfig c = small_case();
  qs::System s;
  qs::read_checkpoint(prepared_path(), s);
  pr::Shear sh(c);
  sh.begin(s, c.preparation.p0);
  const double V0 = qs::analysis::specimen_volume(s);
  const auto lx = s.domain.length(0), ly = s.domain.length(1), h = sh.height();
  const std::string dir = tmpdir("shear");
  ASSERT_TRUE(sh.run(s, control(dir)));
  const auto& rows = sh.rows();
  ASSERT_GT(rows.size(), 10u);
  // The first quarter loads in +x with tau > 0.
  EXPECT_GT(rows[3].tau, 0.0);
  EXPECT_GT(rows[3].gamma, 0.0);
  int reversals = 0;
  for (std::size_t k = 1; k < rows.size(); ++k) {
    if (rows[k].direction == rows[k - 1].direction) {
      // No reversal: tau has not yet reached the amplitude in the loading direction.
      EXPECT_LT(rows[k - 1].direction * rows[k - 1].tau, sh.tau_amp()) << "row " << k - 1;
      continue;
    }
    ++reversals;
    EXPECT_GE(rows[k - 1].direction * rows[k].tau, sh.tau_amp()) << "reversal at row " << k;
  }
  EXPECT_GE(reversals, 4);
  EXPECT_EQ(sh.limit_reversals(), 0);
  // Constant volume: the cell lengths and the wall gap keep their bits.
  EXPECT_EQ(s.domain.length(0), lx);
  EXPECT_EQ(s.domain.length(1), ly);
  EXPECT_EQ(pr::specimen_length(s, 2), h);
  EXPECT_EQ(qs::analysis::specimen_volume(s), V0);
  EXPECT_TRUE(fs::exists(fs::path(dir) / "series.h5"));
}

TEST(Protocols, ShearStartsAtThePreparedStress) {
  // The free specimen's stress over the volume between the glued layers is the
  // prepared sample's; over the whole wall gap it reads low by the glued layers' share.
  pr::CaseConfig c = small_case();
  qs::System s;
  qs::read_checkpoint(prepared_path(), s);
  const double p_prepared = qs::analysis::stress_summary(qs::analysis::specimen_stress(s)).p;
  qs::System t = s, u = s;
  pr::Shear between(c);
  between.begin(s, c.preparation.p0);
  c.shear.stress_volume = "wall_gap";
  pr::Shear gap(c);
  gap.begin(t, c.preparation.p0);
  const qs::Mat3 sig_prepared = qs::analysis::specimen_stress(u),
                 sig_between = s.contact_stress(between.stress_volume());
  const double p_between = qs::analysis::stress_summary(sig_between).p;
  std::printf("sigma prepared %.1f %.1f %.1f, between %.1f %.1f %.1f Pa\n", sig_prepared[0][0], sig_prepared[1][1],
              sig_prepared[2][2], sig_between[0][0], sig_between[1][1], sig_between[2][2]);
  const double p_gap = qs::analysis::stress_summary(t.contact_stress(gap.stress_volume())).p;
  std::printf("p prepared %.1f Pa, between the layers %.1f Pa, over the wall gap %.1f Pa\n", p_prepared, p_between,
              p_gap);
  // sigma_zz is the force the layers carry over the cross-section (exact in equilibrium;
  // the prepared sample is quiet, so within 0.1%); the lateral stresses are the free
  // specimen's, which differ from the whole box's by the wall zones' share (5% on these
  // 216 spheres, 1% on 4096), hence p within 4%.
  EXPECT_NEAR(sig_between[2][2] / sig_prepared[2][2], 1.0, 1e-3);
  EXPECT_NEAR(p_between / p_prepared, 1.0, 0.04);
  EXPECT_LT(p_gap / p_prepared, 0.9);
  EXPECT_EQ(gap.stress_volume(), qs::analysis::specimen_volume(t));
  EXPECT_LT(between.stress_volume(), gap.stress_volume());
  EXPECT_EQ(between.p0(), c.preparation.p0);  // nominal p0: CSR = tau_amp / p0 as in the paper
}

TEST(Protocols, PreparationResumesBitwise) {
  pr::CaseConfig c = small_case();
  c.shear.checkpoint_interval = 5000;
  const std::string b = tmpdir("resume_b");
  {
    // Killed mid-stage 3 (after a resume checkpoint), then resumed in-process the way
    // `quicksand resume` does it.
    pr::Preparation prep(c);
    qs::System s = prep.initial_state();
    pr::RunControl rc = control(b);
    rc.checkpoint_interval = 5000;
    rc.stop_after = [&](std::int64_t step) {
      // An arbitrary control point 7770 steps into stage 3.
      return prep.current_stage() == 3 && step - std::stoll(prep.save_state().at("prep.stage_start")) >= 7770;
    };
    const std::string done = prep.run(s, rc);
    ASSERT_EQ(done, "") << "the run was expected to stop in stage 3";
    qs::System probe;
    qs::CheckpointInfo info;
    qs::read_checkpoint((fs::path(b) / "checkpoint.h5").string(), probe, &info);
    EXPECT_EQ(qs::resume_prepare(b, info, 0), 0);
  }
  qs::System sa, sb;
  qs::read_checkpoint(prepared_path(), sa);  // the same case run straight through
  qs::read_checkpoint((fs::path(b) / "prepared.h5").string(), sb);
  expect_same_state(sa, sb);
}

TEST(Protocols, CaseFilesAreValidated) {
  auto refused = [](const std::string& text, const std::vector<std::string>& parts) {
    try {
      qs::parse_case(text, "bad.toml");
      ADD_FAILURE() << "accepted:\n" << text;
    } catch (const qs::Error& e) {
      for (const auto& p : parts) EXPECT_NE(std::string(e.what()).find(p), std::string::npos) << e.what();
    }
  };
  refused("[sample]\ncount = 100\ncolour = 3\n", {"bad.toml:3", "unknown key 'sample.colour'"});
  refused("[sample]\ncount = \"many\"\n", {"bad.toml:2", "'sample.count'", "integer"});
  refused("[preparation]\nprotocol = \"PD\"\n", {"'preparation.protocol'", "'PA', 'PB', 'PC'"});
  refused("[shear]\ncsr = -0.1\n", {"'shear.csr'"});
  refused("[shear]\ncontrol_interval = 10\nrecord_interval = 25\n", {"'shear.record_interval'", "multiple"});
  refused("[preparation]\nprotocol = \"PA\"\n[preparation.pb]\nlambda = 1.001\n", {"only for protocol = \"PB\""});
  refused("[sample]\nlattice_spacing = 0.9\n", {"'sample.lattice_spacing'"});
  refused("[material]\npoisson_ratio = 0.6\n", {"'material.poisson_ratio'"});
  refused("[sample]\ngradation = \"classes\"\ndiameters = [1e-4, 2e-4]\nfractions = [1.0]\n", {"'sample.fractions'"});
  refused("[sample\n", {"cannot parse bad.toml"});
  refused("[preparation.servo]\nloaded_gain = -1.0\n", {"'preparation.servo.loaded_gain'"});
  refused("[preparation.servo]\nfree_below = 1.5\n", {"'preparation.servo.free_below'"});
  refused("[preparation]\nmu_r_1 = -0.1\n", {"'preparation.mu_r_1'"});
  refused("[run]\ndt = nan\n", {"'run.dt' must be a finite number"});
  refused("[engine]\ndt = nan\n", {"'engine.dt' must be a finite number"});  // the old name reads the same keys
  refused("[engine]\ndt = 1e-8\n[run]\ndt = 1e-8\n", {"[engine] is the old name of [run]: give one of them"});
  refused("[sample]\ngradation = \"classes\"\ndiameters = [1e-4, 2e-4]\ncounts = [1e12, 1]\n",
          {"'sample.counts'", "more than 1e8"});
  refused("[sample]\ngradation = \"classes\"\ndiameters = [1e-4, 2e-4]\ncounts = [2.5, 3.9]\n",
          {"'sample.counts'", "whole numbers"});
  // 4294967297 = 2^32 + 1 became 1 when narrowed to int before the check.
  refused("[sample]\nclasses = 4294967297\n", {"'sample.classes'", "[1, 1000]"});
  refused("[engine]\nthreads = 4294967297\n", {"'engine.threads'"});
  refused("[sample]\nd_min = inf\n", {"'sample.d_min' must be a finite number"});
  // The key the time-step error suggests exists in case files too.
  EXPECT_TRUE(qs::parse_case("[engine]\nallow_large_dt = true\n", "ok.toml").engine.allow_large_dt);
  // A valid minimal case takes every default.
  const pr::CaseConfig c = qs::parse_case("[case]\nname = \"x\"\n", "ok.toml");
  EXPECT_EQ(c.sample.count, 15625);
  EXPECT_EQ(c.engine.dt, 2e-9);
  EXPECT_EQ(c.output, "out/x");
  EXPECT_EQ(c.preset, "reference");
}

TEST(Protocols, PcInjectsAsOftenInTimeAsThePaperAtAnyTimeStep) {
  // The paper: n_stage = 1e5 steps of 2e-9 s. Without n_stage a PC case injects every
  // 0.2 ms in steps of its own dt (a multiple of the servo interval); n_stage wins.
  auto n_stage = [](const std::string& extra) {
    return qs::parse_case("[preparation]\nprotocol = \"PC\"\n" + extra, "pc.toml").preparation.pc_n_stage;
  };
  EXPECT_EQ(n_stage(""), 100000);
  EXPECT_EQ(qs::parse_case("[run]\ndt = 1e-8\n[preparation]\nprotocol = \"PC\"\n", "pc.toml").preparation.pc_n_stage,
            20000);
  EXPECT_EQ(qs::parse_case("[run]\ndt = 3.2e-8\ndt_fraction = 0.5\n[preparation]\nprotocol = \"PC\"\n", "pc.toml")
                .preparation.pc_n_stage,
            6250);
  EXPECT_EQ(n_stage("[preparation.pc]\nn_stage = 3000\n"), 3000);
  EXPECT_EQ(n_stage("[preparation.servo]\ninterval = 7\n"), 100002);  // 1e5 / 7 rounded, times 7
}

TEST(Protocols, LowFrictionStagesMayDropRollingResistance) {
  // mu_r_1 (rolling friction of stages 1-3) defaults to the material's mu_r; stage 4
  // restores both coefficients of the material.
  std::string text = kSmall;
  text.replace(text.find("mu_1 = 0.1\n"), 11, "mu_1 = 0.1\nmu_r_1 = 0.0\n");
  pr::CaseConfig c = qs::parse_case(text, "small.toml");
  ASSERT_EQ(c.preparation.mu_r_1, 0.0);
  EXPECT_LT(small_case().preparation.mu_r_1, 0.0);
  pr::Preparation prep(c);
  qs::System s = prep.initial_state();
  pr::RunControl rc = control(tmpdir("mur1"));
  rc.stop_after = [](std::int64_t step) { return step >= 20; };
  prep.run(s, rc);
  EXPECT_EQ(s.materials().pair(pr::kGrain, pr::kGrain).rolling_friction, 0.0);
  EXPECT_EQ(s.materials().pair(pr::kGrain, pr::kGrain).friction, 0.1);
  fs::remove_all(rc.directory);
}

TEST(Protocols, PresetsSetDefaultsThatKeysOverride) {
  const pr::CaseConfig f = qs::parse_case("[case]\npreset = \"fast\"\n", "fast.toml");
  EXPECT_EQ(f.preset, "fast");
  EXPECT_EQ(f.engine.dt, 3.2e-8);
  EXPECT_EQ(f.shear.dt, 1.6e-8);
  EXPECT_EQ(f.preparation.stage1_wall_velocity, 1.0);
  EXPECT_EQ(f.preparation.servo.free_rate, 0.0);
  EXPECT_EQ(f.preparation.servo.gain, 1.0);
  EXPECT_EQ(f.preparation.servo.loaded_gain, 3.0);
  EXPECT_EQ(f.shear.gamma_dot, 1.0);
  EXPECT_EQ(f.engine.dt_fraction, 0.5);
  // The case's own keys win over the preset, wherever they stand in the file.
  const pr::CaseConfig o = qs::parse_case("[shear]\ndt = 4e-9\n[case]\npreset = \"fastest\"\n", "o.toml");
  EXPECT_EQ(o.shear.dt, 4e-9);
  EXPECT_EQ(o.engine.dt, 3.2e-8);
  try {
    qs::parse_case("[case]\npreset = \"ludicrous\"\n", "bad.toml");
    ADD_FAILURE() << "unknown preset accepted";
  } catch (const qs::Error& e) {
    EXPECT_NE(std::string(e.what()).find("'case.preset'"), std::string::npos) << e.what();
  }
}
