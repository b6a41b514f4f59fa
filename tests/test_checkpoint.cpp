// HDF5 checkpoints (issue 4, first part): exact restart in the same bits, refusal of
// corrupt, truncated and foreign files, and writes that never destroy the previous
// checkpoint.
#include <gtest/gtest.h>
#include <hdf5.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>

#include <unistd.h>

#include "checkpoint/checkpoint.hpp"
#include "engine/error.hpp"
#include "engine/system.hpp"

namespace fs = std::filesystem;

namespace {

constexpr int kN = 6;
constexpr double kRmax = 1e-3, kSpacing = 2.02 * kRmax;
constexpr double kL0 = kN * kSpacing;
constexpr std::int64_t kSqueeze = 5000;  // steps over which the periodic cell shrinks

// 216 polydisperse spheres in a box periodic in x and y between two z walls: the
// lower one moves along its normal, the upper one shears (and closes in), gravity,
// friction and EPSD3 rolling resistance.
qs::System scene(qs::HistoryLifetime lifetime) {
  qs::System s;
  s.domain.lo = {0, 0, 0};
  s.domain.hi = {kL0, kL0, kN * kSpacing + 2 * kRmax};
  s.domain.periodic = {true, true, false};
  s.materials = qs::MaterialTable({{"grain", 2650, 5e8, 0.25}, {"steel", 7800, 2e9, 0.28}},
                                  qs::PairCoefficients{0.6, 0.5, 0.1, 0.3});
  s.materials.set_pair(0, 1, qs::PairCoefficients{0.7, 0.4, 0.05, 0.3});
  s.settings.dt = 5e-7;
  s.settings.skin = 2e-4;
  s.settings.gravity = {0, 0, -9.81};
  s.settings.lifetime = lifetime;
  s.settings.rolling = qs::RollingModel::Epsd3;
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> ur(0.7e-3, 1e-3), uv(-0.05, 0.05);
  std::int64_t id = 1;
  for (int k = 0; k < kN; ++k)
    for (int j = 0; j < kN; ++j)
      for (int i = 0; i < kN; ++i)
        s.particles.add(id++, 0, ur(rng), 2650,
                        {(i + 0.5) * kSpacing, (j + 0.5) * kSpacing, kRmax + (k + 0.5) * kSpacing},
                        {uv(rng), uv(rng), uv(rng)}, {uv(rng) * 100, uv(rng) * 100, uv(rng) * 100});
  qs::Wall lo, hi;
  lo.axis = hi.axis = 2;
  hi.upper = true;
  lo.position = 0.0;
  hi.position = s.domain.hi[2];
  lo.type = hi.type = 1;
  lo.name = "bottom";
  hi.name = "top";
  lo.velocity = {0, 0, 0.5};       // along its normal
  hi.velocity = {0.05, 0, -0.25};  // shearing (and closing in)
  s.walls = {lo, hi};
  return s;
}

// Advances to step `until`, shrinking the periodic cell on a schedule of the step
// number only, so that a restored run applies the same one.
void run_to(qs::System& s, std::int64_t until) {
  while (s.step < until) {
    if (s.step < kSqueeze) {
      const double L = kL0 * (1.0 - 0.3 * static_cast<double>(s.step + 1) / static_cast<double>(kSqueeze));
      s.set_periodic_length(0, L);
      s.set_periodic_length(1, L);
    }
    s.advance();
  }
}

template <class T>
bool same(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0);
}
template <class T>
bool same(const std::array<std::vector<T>, 3>& a, const std::array<std::vector<T>, 3>& b) {
  return same(a[0], b[0]) && same(a[1], b[1]) && same(a[2], b[2]);
}
bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

void expect_identical(const qs::System& a, const qs::System& b) {
  EXPECT_EQ(a.step, b.step);
  EXPECT_TRUE(same_bits(a.time, b.time));
  const qs::Particles &p = a.particles, &q = b.particles;
  EXPECT_TRUE(same(p.id, q.id)) << "memory order";
  EXPECT_TRUE(same(p.type, q.type));
  EXPECT_TRUE(same(p.radius, q.radius));
  EXPECT_TRUE(same(p.mass, q.mass));
  EXPECT_TRUE(same(p.glue, q.glue));
  EXPECT_TRUE(same(p.x, q.x)) << "positions";
  EXPECT_TRUE(same(p.v, q.v)) << "velocities";
  EXPECT_TRUE(same(p.omega, q.omega)) << "spins";
  EXPECT_TRUE(same(p.force, q.force)) << "forces";
  EXPECT_TRUE(same(p.torque, q.torque)) << "torques";
  const qs::PairList &l = a.pairs, &m = b.pairs;
  EXPECT_TRUE(same(l.i, m.i) && same(l.j, m.j) && same(l.image, m.image)) << "pair list";
  EXPECT_TRUE(same(l.shear, m.shear)) << "tangential history";
  EXPECT_TRUE(same(l.roll, m.roll)) << "rolling history";
  EXPECT_TRUE(same(l.force, m.force) && same(l.torque_i, m.torque_i)) << "pair forces";
  EXPECT_TRUE(same(l.jslot, m.jslot) && same(l.force_j, m.force_j) && same(l.torque_j, m.torque_j)) << "j side";
  EXPECT_TRUE(same(l.touching, m.touching));
  const qs::WallContactList &u = a.wall_contacts, &w = b.wall_contacts;
  EXPECT_TRUE(same(u.wall, w.wall) && same(u.i, w.i)) << "wall contact list";
  EXPECT_TRUE(same(u.shear, w.shear) && same(u.roll, w.roll)) << "wall history";
  EXPECT_TRUE(same(u.force, w.force) && same(u.torque, w.torque) && same(u.touching, w.touching));
  ASSERT_EQ(a.walls.size(), b.walls.size());
  for (std::size_t k = 0; k < a.walls.size(); ++k) {
    EXPECT_TRUE(same_bits(a.walls[k].position, b.walls[k].position)) << "wall " << k;
    for (int c = 0; c < 3; ++c) {
      EXPECT_TRUE(same_bits(a.walls[k].velocity[c], b.walls[k].velocity[c])) << "wall " << k;
      EXPECT_TRUE(same_bits(a.walls[k].force[c], b.walls[k].force[c])) << "wall " << k;
    }
  }
  for (int c = 0; c < 3; ++c) {
    EXPECT_TRUE(same_bits(a.domain.lo[c], b.domain.lo[c]));
    EXPECT_TRUE(same_bits(a.domain.hi[c], b.domain.hi[c]));
  }
  EXPECT_EQ(a.neighbor_stats.builds, b.neighbor_stats.builds);
}

std::string tmp_path(const std::string& name) {
  return (fs::path(testing::TempDir()) / ("qs_ckpt_" + std::to_string(::getpid()) + "_" + name)).string();
}

void check_exact_restart(qs::HistoryLifetime lifetime, const char* tag) {
  constexpr std::int64_t N = 3000;
  const qs::System init = scene(lifetime);

  qs::System straight = init;
  straight.setup();
  run_to(straight, 2 * N);

  qs::System first = init;
  first.setup();
  const std::int64_t b0 = first.neighbor_stats.builds;
  run_to(first, N);
  const std::int64_t b1 = first.neighbor_stats.builds;
  const std::string path = tmp_path(std::string("restart_") + tag + ".h5");
  qs::CheckpointInfo info;
  info.stage = "half";
  info.engine_version = "test";
  info.scene_text = "[scene]\nname = \"restart\"\n";
  info.parent_hash = "abc123";
  info.protocol = {{"stage", "pa2"}, {"servo.integral", "0x1.8p-3"}, {"rng", "123 456 789"}};
  qs::write_checkpoint(first, path, info);
  EXPECT_FALSE(fs::exists(path + ".tmp"));

  qs::System second;
  qs::CheckpointInfo back;
  qs::read_checkpoint(path, second, &back);
  EXPECT_EQ(back.format_version, 1);
  EXPECT_EQ(back.stage, "half");
  EXPECT_EQ(back.engine_version, "test");
  EXPECT_EQ(back.scene_text, info.scene_text);
  EXPECT_EQ(back.parent_hash, "abc123");
  EXPECT_EQ(back.protocol, info.protocol);
  EXPECT_EQ(qs::checkpoint_hash(path).rfind("fnv1a64:", 0), 0u);
  EXPECT_EQ(qs::checkpoint_hash(path).size(), 8u + 16u);
  expect_identical(first, second);  // the round trip itself
  run_to(second, 2 * N);

  EXPECT_GT(b1 - b0, 0) << "no neighbour rebuild in the first half";
  EXPECT_GT(second.neighbor_stats.builds - b1, 0) << "no neighbour rebuild in the second half";
  EXPECT_GT(straight.contact_count(), straight.particles.size()) << "not a dense state";
  EXPECT_GT(straight.wall_contact_count(), 0u);
  auto nonzero = [](const std::array<std::vector<double>, 3>& h) {
    std::size_t c = 0;
    for (std::size_t k = 0; k < h[0].size(); ++k) c += (h[0][k] != 0.0 || h[1][k] != 0.0 || h[2][k] != 0.0);
    return c;
  };
  EXPECT_GT(nonzero(straight.pairs.shear), 0u) << "no tangential history to carry";
  EXPECT_GT(nonzero(straight.pairs.roll), 0u) << "no rolling history to carry";
  EXPECT_GT(nonzero(straight.wall_contacts.shear), 0u) << "no wall history to carry";
  std::printf("%s: %zu contacts, %zu wall contacts, builds %lld + %lld\n", tag, straight.contact_count(),
              straight.wall_contact_count(), static_cast<long long>(b1 - b0),
              static_cast<long long>(second.neighbor_stats.builds - b1));
  expect_identical(straight, second);
  fs::remove(path);
}

TEST(Checkpoint, ExactRestartContactLifetime) { check_exact_restart(qs::HistoryLifetime::Contact, "contact"); }
TEST(Checkpoint, ExactRestartLiggghtsLifetime) { check_exact_restart(qs::HistoryLifetime::Liggghts, "liggghts"); }

// A small written checkpoint for the refusal tests.
std::string good_checkpoint(const std::string& name) {
  qs::System s = scene(qs::HistoryLifetime::Contact);
  s.setup();
  run_to(s, 200);
  const std::string path = tmp_path(name);
  qs::write_checkpoint(s, path, qs::CheckpointInfo{1, "prep", "test", "", "", {}});
  return path;
}

// read_checkpoint must throw qs::Error whose message names the file and contains `what`.
void expect_refused(const std::string& path, const std::string& what) {
  qs::System s;
  try {
    qs::read_checkpoint(path, s);
    ADD_FAILURE() << path << " was accepted";
  } catch (const qs::Error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(path), std::string::npos) << msg;
    EXPECT_NE(msg.find(what), std::string::npos) << msg;
    std::printf("refused: %s\n", msg.c_str());
  }
}

std::string copy_of(const std::string& src, const std::string& name) {
  const std::string dst = tmp_path(name);
  fs::copy_file(src, dst, fs::copy_options::overwrite_existing);
  return dst;
}

TEST(Checkpoint, RefusesMissingTruncatedCorruptAndForeignFiles) {
  const std::string good = good_checkpoint("good.h5");
  {
    qs::System s;
    EXPECT_NO_THROW(qs::read_checkpoint(good, s));
    EXPECT_EQ(s.step, 200);
  }
  expect_refused(tmp_path("does_not_exist.h5"), "no such file");

  const std::string trunc = copy_of(good, "truncated.h5");
  fs::resize_file(trunc, fs::file_size(trunc) / 2);
  expect_refused(trunc, "");

  const std::string flipped = copy_of(good, "flipped.h5");
  {
    std::fstream f(flipped, std::ios::in | std::ios::out | std::ios::binary);
    const auto mid = static_cast<std::streamoff>(fs::file_size(flipped) / 2);
    f.seekg(mid);
    char c = 0;
    f.read(&c, 1);
    c = static_cast<char>(c ^ 0x5a);
    f.seekp(mid);
    f.write(&c, 1);
  }
  expect_refused(flipped, "");

  const std::string text = tmp_path("text.h5");
  std::ofstream(text) << "this is not an HDF5 file\n";
  expect_refused(text, "not an HDF5 file");

  const std::string foreign = tmp_path("foreign.h5");
  {
    const hid_t f = H5Fcreate(foreign.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
    const hid_t t = H5Tcopy(H5T_C_S1);
    H5Tset_size(t, 9);
    const hid_t sp = H5Screate(H5S_SCALAR);
    const hid_t a = H5Acreate2(f, "kind", t, sp, H5P_DEFAULT, H5P_DEFAULT);
    H5Awrite(a, t, "something");
    H5Aclose(a);
    H5Sclose(sp);
    H5Tclose(t);
    H5Fclose(f);
  }
  expect_refused(foreign, "kind is 'something'");

  const std::string newer = copy_of(good, "newer.h5");
  {
    const hid_t f = H5Fopen(newer.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
    const hid_t a = H5Aopen(f, "format_version", H5P_DEFAULT);
    const int v = 99;
    H5Awrite(a, H5T_NATIVE_INT, &v);
    H5Aclose(a);
    H5Fclose(f);
  }
  expect_refused(newer, "format version 99 is newer");

  const std::string missing = copy_of(good, "missing.h5");
  {
    const hid_t f = H5Fopen(missing.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
    H5Ldelete(f, "/particles/radius", H5P_DEFAULT);
    H5Fclose(f);
  }
  expect_refused(missing, "missing dataset /particles/radius");

  for (const auto& p : {good, trunc, flipped, text, foreign, newer, missing}) fs::remove(p);
}

// Flips a byte inside the particle positions: the Fletcher32 checksum catches it and
// the message names the dataset.
TEST(Checkpoint, ChecksumNamesTheDataset) {
  const std::string good = good_checkpoint("good2.h5");
  const std::string bad = copy_of(good, "bad_data.h5");
  std::size_t offset = 0;
  {
    qs::System s;
    qs::read_checkpoint(good, s);
    // First row of x (three doubles, interleaved) as written.
    const double row[3] = {s.particles.x[0][0], s.particles.x[1][0], s.particles.x[2][0]};
    std::ifstream in(bad, std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const auto pos = bytes.find(std::string(reinterpret_cast<const char*>(row), sizeof row));
    ASSERT_NE(pos, std::string::npos);
    offset = pos;
  }
  {
    std::fstream f(bad, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(static_cast<std::streamoff>(offset + 3));
    const char c = 0x7f;
    f.write(&c, 1);
  }
  expect_refused(bad, "/particles/x");
  fs::remove(good);
  fs::remove(bad);
}

TEST(Checkpoint, InterruptedWriteKeepsThePreviousCheckpoint) {
  const std::string path = good_checkpoint("interrupted.h5");
  qs::System s = scene(qs::HistoryLifetime::Contact);
  s.setup();
  run_to(s, 300);
  qs::checkpoint_write_hook = [](const std::string& stage) {
    if (stage == "/particles") throw qs::Error("simulated crash while writing");
  };
  EXPECT_THROW(qs::write_checkpoint(s, path, qs::CheckpointInfo{1, "later", "test", "", "", {}}), qs::Error);
  qs::checkpoint_write_hook = nullptr;
  EXPECT_FALSE(fs::exists(path + ".tmp")) << "the temporary file was left behind";
  qs::System back;
  qs::CheckpointInfo info;
  ASSERT_NO_THROW(qs::read_checkpoint(path, back, &info));
  EXPECT_EQ(back.step, 200);
  EXPECT_EQ(info.stage, "prep");

  // A tmp file that cannot be created (no such directory): a clear error.
  const std::string nowhere = tmp_path("no_such_dir") + "/x.h5";
  try {
    qs::write_checkpoint(s, nowhere, qs::CheckpointInfo{});
    ADD_FAILURE() << "write into a missing directory succeeded";
  } catch (const qs::Error& e) {
    EXPECT_NE(std::string(e.what()).find(nowhere), std::string::npos) << e.what();
  }
  fs::remove(path);
}

}  // namespace
