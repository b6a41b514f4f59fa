// HDF5 checkpoints: exact restart in the same bits, refusal of
// corrupt, truncated and foreign files, and writes that never destroy the previous
// checkpoint.
#include <gtest/gtest.h>
#include <hdf5.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <random>
#include <set>
#include <string>

#include <omp.h>
#include <unistd.h>

#include <regex>

#include "checkpoint/checkpoint.hpp"
#include "checkpoint/config.hpp"
#include "state/error.hpp"
#include "engine/system.hpp"
#include "scenes.hpp"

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
  s.set_materials(qs::MaterialTable({{"grain", 2650, 5e8, 0.25}, {"steel", 7800, 2e9, 0.28}},
                                    qs::PairCoefficients{0.6, 0.5, 0.1, 0.3}));
  s.set_pair_coefficients(0, 1, qs::PairCoefficients{0.7, 0.4, 0.05, 0.3});
  s.settings.dt = 5e-7;
  s.settings.skin = 2e-4;
  s.settings.gravity = {0, 0, -9.81};
  s.settings.lifetime = lifetime;
  s.settings.rolling = qs::RollingModel::Epsd3;
  std::mt19937_64 rng(5);
  qs_test::Lattice l;
  l.nx = l.ny = l.nz = kN;
  l.rmin = 0.7e-3;
  l.rmax = kRmax;
  l.spacing = kSpacing;
  l.spin_scale = 100;
  qs_test::fill_lattice(s, l, rng);
  // The lower wall moves along its normal, the upper one shears (and closes in).
  qs_test::add_z_walls(s, 1, {0, 0, 0.5}, {0.05, 0, -0.25});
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

// The scene with the contact history lifetime, set up and advanced to step `until`.
qs::System scene_at(std::int64_t until) {
  qs::System s = scene(qs::HistoryLifetime::Contact);
  s.setup();
  run_to(s, until);
  return s;
}

template <class T, class A>
bool same(const std::vector<T, A>& a, const std::vector<T, A>& b) {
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
  EXPECT_TRUE(same(l.torque_j, m.torque_j)) << "j side";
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

// Sets the OpenMP thread count for a scope and restores it.
class Threads {
 public:
  explicit Threads(int n) : saved_(omp_get_max_threads()) { omp_set_num_threads(n); }
  ~Threads() { omp_set_num_threads(saved_); }
  Threads(const Threads&) = delete;
  Threads& operator=(const Threads&) = delete;

 private:
  int saved_;
};

// The straight reference on one thread, the first half on `threads_first` threads,
// the restored second half on `threads_second`. parallel_min = 0 forks a team for
// every loop, so that the threaded paths run even for 216 particles. Threaded cases
// start from the dense state at step 4000 (reached on one thread) and run N = 1000
// steps a half: on a busy 2-core machine every forked loop can wait for a descheduled
// thread (3000-step halves from step 0 took minutes there).
void check_exact_restart(qs::HistoryLifetime lifetime, const char* tag, int threads_first = 1, int threads_second = 1,
                         bool skin_auto = false) {
  const bool threaded = threads_first != 1 || threads_second != 1;
  const std::int64_t N = threaded ? 1000 : 3000, start = threaded ? 4000 : 0;
  qs::System init = scene(lifetime);
  init.settings.parallel_min = 0;
  init.settings.skin_auto = skin_auto;
  {
    const Threads t(1);
    init.setup();
    run_to(init, start);
  }

  qs::System straight = init;
  qs::System first = init;
  {
    const Threads t(1);
    run_to(straight, start + 2 * N);
  }
  const Threads t1(threads_first);
  const std::int64_t b0 = first.neighbor_stats.builds;
  run_to(first, start + N);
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
  EXPECT_EQ(back.format_version, qs::kCheckpointFormatVersion);
  EXPECT_EQ(back.stage, "half");
  EXPECT_EQ(back.engine_version, "test");
  EXPECT_EQ(back.scene_text, info.scene_text);
  EXPECT_EQ(back.parent_hash, "abc123");
  EXPECT_EQ(back.protocol, info.protocol);
  EXPECT_EQ(qs::checkpoint_hash(path).rfind("fnv1a64:", 0), 0u);
  EXPECT_EQ(qs::checkpoint_hash(path).size(), 8u + 16u);
  expect_identical(first, second);  // the round trip itself
  EXPECT_EQ(second.settings.parallel_min, 0);
  EXPECT_EQ(second.settings.skin_auto, skin_auto);
  EXPECT_EQ(second.settings.skin, first.settings.skin);
  EXPECT_EQ(second.build_step(), first.build_step());
  const double skin_at_half = first.settings.skin;
  {
    const Threads t2(threads_second);
    run_to(second, start + 2 * N);
  }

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
  EXPECT_EQ(straight.settings.skin, second.settings.skin);
  if (skin_auto) {
    // The adaptive skin has followed the motion: another skin than at the half.
    EXPECT_NE(second.settings.skin, skin_at_half) << "the adaptive skin never changed";
    std::printf("%s: adaptive skin %.4g m at the half, %.4g m at the end\n", tag, skin_at_half, second.settings.skin);
  }
  fs::remove(path);
  fs::remove(qs::xdmf_path(path));
}

TEST(Checkpoint, ExactRestartContactLifetime) { check_exact_restart(qs::HistoryLifetime::Contact, "contact"); }
TEST(Checkpoint, ExactRestartLiggghtsLifetime) { check_exact_restart(qs::HistoryLifetime::Liggghts, "liggghts"); }
TEST(Checkpoint, ExactRestartTwoThreads) {
  check_exact_restart(qs::HistoryLifetime::Contact, "contact_2t", 2, 2);
  check_exact_restart(qs::HistoryLifetime::Liggghts, "liggghts_2t", 2, 2);
}
TEST(Checkpoint, ExactRestartAdaptiveSkin) {
  // The adaptive skin is state: its value and the step of the last build (its rate of
  // motion) come back from the file, so the next builds pick the same skins.
  check_exact_restart(qs::HistoryLifetime::Contact, "contact_auto", 1, 1, true);
}
TEST(Checkpoint, ExactRestartWrittenOnTwoThreadsRestoredOnOne) {
  check_exact_restart(qs::HistoryLifetime::Contact, "contact_2to1", 2, 1);
  check_exact_restart(qs::HistoryLifetime::Liggghts, "liggghts_1to2", 1, 2);
}

// A small written checkpoint for the refusal tests.
std::string good_checkpoint(const std::string& name) {
  qs::System s = scene_at(200);
  const std::string path = tmp_path(name);
  qs::write_checkpoint(s, path, qs::CheckpointInfo{1, "prep", "test", "", "", {}}, {false, 4, false});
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

std::string file_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

// Re-stamps the whole-file hash of a file edited behind the writer's back (HDF5
// tools, a simulated bit flip), so that the checks behind it are reached: the user
// block line "quicksand-checkpoint-hash fnv1a64=<hex> bytes=<size>" over bytes 512...
void restamp(const std::string& path) {
  const std::string bytes = file_bytes(path);
  std::uint64_t h = 0xcbf29ce484222325ull;
  for (std::size_t k = 512; k < bytes.size(); ++k) h = (h ^ static_cast<unsigned char>(bytes[k])) * 0x100000001b3ull;
  char line[512] = {};
  std::snprintf(line, sizeof line, "quicksand-checkpoint-hash fnv1a64=%016llx bytes=%llu\n",
                static_cast<unsigned long long>(h), static_cast<unsigned long long>(bytes.size()));
  std::fstream f(path, std::ios::in | std::ios::out | std::ios::binary);
  f.write(line, sizeof line);
}

// Calls f(attribute, its type) on the root attribute `name` of the HDF5 file at path,
// opened with `flags` (H5F_ACC_RDONLY, H5F_ACC_RDWR), and closes them all.
template <class F>
void with_root_attribute(const std::string& path, const char* name, unsigned flags, F&& f) {
  const hid_t file = H5Fopen(path.c_str(), flags, H5P_DEFAULT);
  const hid_t a = H5Aopen(file, name, H5P_DEFAULT);
  const hid_t t = H5Aget_type(a);
  f(a, t);
  H5Tclose(t);
  H5Aclose(a);
  H5Fclose(file);
}

std::string copy_of(const std::string& src, const std::string& name) {
  const std::string dst = tmp_path(name);
  fs::copy_file(src, dst, fs::copy_options::overwrite_existing);
  return dst;
}

TEST(Checkpoint, TimeIsTheSumOfTheStepsAcrossADtChangeAndARestart) {
  // A shear test runs at another dt than the preparation it starts from: the clock
  // continues from the time reached, and a checkpoint carries its origin.
  qs::System s = scene_at(200);
  const double t1 = s.time;
  EXPECT_TRUE(same_bits(t1, 200 * 5e-7));  // from step 0: step * dt, as before
  s.settings.dt = 2.5e-7;
  run_to(s, 300);
  EXPECT_NEAR(s.time, t1 + 100 * 2.5e-7, 1e-15);
  const std::string path = tmp_path("clock.h5");
  qs::CheckpointInfo info;
  info.stage = "clock";
  qs::write_checkpoint(s, path, info);
  qs::System back;
  qs::read_checkpoint(path, back);
  run_to(s, 400);
  run_to(back, 400);
  EXPECT_NEAR(back.time, t1 + 200 * 2.5e-7, 1e-15);
  EXPECT_TRUE(same_bits(s.time, back.time));
  fs::remove(path);
  fs::remove(qs::xdmf_path(path));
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
  with_root_attribute(newer, "format_version", H5F_ACC_RDWR, [](hid_t a, hid_t) {
    const int v = 99;
    H5Awrite(a, H5T_NATIVE_INT, &v);
  });
  expect_refused(newer, "file checksum mismatch");  // edited: the whole-file hash catches it first
  restamp(newer);
  expect_refused(newer, "format version 99 is newer");

  const std::string missing = copy_of(good, "missing.h5");
  {
    const hid_t f = H5Fopen(missing.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
    H5Ldelete(f, "/particles/radius", H5P_DEFAULT);
    H5Fclose(f);
  }
  restamp(missing);
  expect_refused(missing, "missing dataset /particles/radius");

  // The stored scene_hash must match the stored scene text (same length, other digits).
  const std::string rehashed = copy_of(good, "rehashed.h5");
  with_root_attribute(rehashed, "scene_hash", H5F_ACC_RDWR, [](hid_t a, hid_t t) {
    std::string forged = qs::scene_hash("[run]\ndt = 1\n");
    forged.resize(H5Tget_size(t), '\0');
    H5Awrite(a, t, forged.data());
  });
  restamp(rehashed);
  expect_refused(rehashed, "does not match the stored scene text");
  fs::remove(rehashed);

  for (const auto& p : {good, trunc, flipped, text, foreign, newer, missing}) fs::remove(p);
}

// Flips a byte inside the particle positions: the whole-file hash refuses it; with
// the hash re-stamped (damage the hash cannot see, e.g. before it was computed) the
// Fletcher32 checksum catches it and the message names the dataset.
// A file with a valid whole-file hash may still hold a state no scene could give (a
// buggy writer, another tool, an edited file): restore holds it to what set-up checks,
// through the same System::validate, and names the item. Each of these reached the
// kernels out of bounds, or ran on silently with no neighbour rebuilds, before.
TEST(Checkpoint, RefusesAValidHashWithAnInconsistentState) {
  const qs::System base = scene_at(50);
  ASSERT_FALSE(base.walls.empty());
  struct Mutant {
    const char* name;
    std::function<void(qs::System&)> apply;
    const char* message;
  };
  const std::vector<Mutant> mutants = {
      {"glue_beyond_walls", [](qs::System& s) { s.particles.glue[0] = static_cast<std::int8_t>(s.walls.size() + 2); },
       "glued to a wall that does not exist"},
      {"wall_material_beyond_table", [](qs::System& s) { s.walls[0].type = 7; }, "unknown material"},
      {"material_table_shrunk",
       [](qs::System& s) { s.set_materials(qs::MaterialTable({s.materials().material(0)}, s.materials().pair(0, 0))); },
       "unknown material"},
      {"wall_axis_outside_0_2", [](qs::System& s) { s.walls[0].axis = 3; }, "axis must be x, y or z"},
      {"nan_skin", [](qs::System& s) { s.settings.skin = std::nan(""); }, "skin"},
      {"zero_dt", [](qs::System& s) { s.settings.dt = 0.0; }, "dt must be > 0"},
      {"negative_guard_every", [](qs::System& s) { s.settings.guard_every = -1; }, "guard_every"},
      {"negative_radius", [](qs::System& s) { s.particles.radius[3] = -1e-3; }, "radius must be > 0"},
      {"duplicate_id", [](qs::System& s) { s.particles.id[1] = s.particles.id[0]; }, "appears twice"},
      {"box_lo_above_hi", [](qs::System& s) { std::swap(s.domain.lo[0], s.domain.hi[0]); }, "domain"},
      {"nan_wall_position", [](qs::System& s) { s.walls[1].position = std::nan(""); }, "non-finite position"},
  };
  for (const Mutant& m : mutants) {
    qs::System s = base;
    m.apply(s);
    const std::string path = tmp_path(std::string("inconsistent_") + m.name + ".h5");
    qs::WriteOptions opt;
    opt.xdmf = false;
    qs::write_checkpoint(s, path, {}, opt);
    EXPECT_NO_THROW(qs::checkpoint_hash(path)) << m.name << ": the hash must be valid for the test to mean anything";
    expect_refused(path, m.message);
  }
}

// Glued and frozen particles have no wall contacts, so a wall moving with a set
// velocity may pass them during a run: such a state is what the run wrote, and restore
// accepts it (set-up, starting a run from it, would refuse the layout).
TEST(Checkpoint, RestoresGluedParticlesThatAMovingWallPassed) {
  qs::System s = scene_at(50);
  ASSERT_EQ(s.walls.size(), 2u);
  s.particles.glue[0] = 0;                           // glued to the lower wall,
  s.particles.x[2][0] = s.walls[1].position + 1e-4;  // beyond the upper one
  const std::string path = tmp_path("glued_past_wall.h5");
  qs::write_checkpoint(s, path, {});
  qs::System r;
  EXPECT_NO_THROW(qs::read_checkpoint(path, r));
  qs::System fresh = r;
  EXPECT_THROW(fresh.setup(), qs::Error);  // as a starting layout it is refused
}

// A forged dataset behind a re-stamped (valid) hash: rows it does not hold are refused
// before anything is allocated, and data held in another file (an external link) is
// refused, since the hash cannot cover it.
TEST(Checkpoint, RefusesForgedExtentsAndLinksOutOfTheFile) {
  const std::string good = good_checkpoint("forge_base.h5");
  auto edit = [](const std::string& path, const std::function<void(hid_t)>& change) {
    const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
    ASSERT_GE(f, 0);
    change(f);
    H5Fclose(f);
    qs::restamp_checkpoint_hash(path);
    EXPECT_NO_THROW(qs::checkpoint_hash(path));
  };
  const std::string huge = copy_of(good, "forged_rows.h5");
  edit(huge, [](hid_t f) {
    const hid_t d = H5Dopen2(f, "/particles/id", H5P_DEFAULT);
    ASSERT_GE(d, 0);
    const hsize_t rows[1] = {hsize_t{1} << 33};  // 64 GiB of ids
    EXPECT_GE(H5Dset_extent(d, rows), 0);
    H5Dclose(d);
  });
  expect_refused(huge, "/particles/id claims 8589934592 rows");

  const std::string other = copy_of(good, "link_target.h5");
  const std::string linked = copy_of(good, "forged_link.h5");
  edit(linked, [&](hid_t f) {
    EXPECT_GE(H5Ldelete(f, "/particles/radius", H5P_DEFAULT), 0);
    EXPECT_GE(H5Lcreate_external(other.c_str(), "/particles/radius", f, "/particles/radius", H5P_DEFAULT, H5P_DEFAULT),
              0);
  });
  expect_refused(linked, "/particles/radius is a link out of the file");
}

// Files of engines that kept the pairs' j-side outputs in per-particle slots hold
// torque_j at slot jslot[k]: the reader moves each back to its pair (here a rotation
// by one, as such an engine could have written; not its own inverse, so a reader
// moving the wrong way fails too), and refuses a slot past the list. Files written
// now hold jslot as the identity, for older builds.
TEST(Checkpoint, ReadsTheJSlotsOfOlderFiles) {
  const qs::System s = scene_at(kSqueeze);
  const std::string path = tmp_path("jslot.h5");
  qs::write_checkpoint(s, path, qs::CheckpointInfo{1, "prep", "test", "", "", {}}, {false, 4, false});
  const std::size_t np = s.pairs.size();
  ASSERT_GT(np, 10u);
  std::size_t torqued = 0;
  for (std::size_t k = 0; k < np; ++k) torqued += s.pairs.torque_j[0][k] != 0.0;
  ASSERT_GT(torqued, 10u) << "no j-side torques to move";
  auto forge = [&](const std::string& name, std::uint32_t first_slot) {
    const std::string file = copy_of(path, name);
    const hid_t f = H5Fopen(file.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
    const hid_t ds = H5Dopen2(f, "/contacts/pairs/jslot", H5P_DEFAULT);
    std::vector<std::uint32_t> slot(np);
    EXPECT_GE(H5Dread(ds, H5T_NATIVE_UINT32, H5S_ALL, H5S_ALL, H5P_DEFAULT, slot.data()), 0);
    for (std::size_t k = 0; k < np; ++k) EXPECT_EQ(slot[k], k) << "a new file's jslot is the identity";
    std::vector<double> tj(3 * np);  // P x 3, row-major
    for (std::size_t k = 0; k < np; ++k) {
      slot[k] = static_cast<std::uint32_t>((k + 1) % np);
      for (std::size_t a = 0; a < 3; ++a) tj[3 * slot[k] + a] = s.pairs.torque_j[a][k];
    }
    slot[0] = first_slot;
    EXPECT_GE(H5Dwrite(ds, H5T_NATIVE_UINT32, H5S_ALL, H5S_ALL, H5P_DEFAULT, slot.data()), 0);
    H5Dclose(ds);
    const hid_t t = H5Dopen2(f, "/contacts/pairs/torque_j", H5P_DEFAULT);
    EXPECT_GE(H5Dwrite(t, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, tj.data()), 0);
    H5Dclose(t);
    H5Fclose(f);
    restamp(file);
    return file;
  };
  const std::string older = forge("jslot-older.h5", 1);
  qs::System r;
  qs::read_checkpoint(older, r);
  expect_identical(s, r);
  const std::string broken = forge("jslot-broken.h5", static_cast<std::uint32_t>(np));
  expect_refused(broken, "pair 0: jslot out of range");
  for (const auto& p : {path, older, broken}) fs::remove(p), fs::remove(qs::xdmf_path(p));
}

TEST(Checkpoint, ChecksumNamesTheDataset) {
  const std::string good = good_checkpoint("good2.h5");
  const std::string bad = copy_of(good, "bad_data.h5");
  std::size_t offset = 0;
  {
    qs::System s;
    qs::read_checkpoint(good, s);
    // First row of x (three doubles, interleaved) as written.
    const double row[3] = {s.particles.x[0][0], s.particles.x[1][0], s.particles.x[2][0]};
    const std::string bytes = file_bytes(bad);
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
  expect_refused(bad, "file checksum mismatch");
  restamp(bad);
  expect_refused(bad, "/particles/x");
  fs::remove(good);
  fs::remove(bad);
}

TEST(Checkpoint, InterruptedWriteKeepsThePreviousCheckpoint) {
  const std::string path = good_checkpoint("interrupted.h5");
  qs::System s = scene_at(300);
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

const char* kSceneForSame = "[run]\ndt = 1e-6\n";

// Every truncation and every flipped byte (any position, user block included) is
// refused with a qs::Error naming the file, never accepted and never a crash.
TEST(Checkpoint, RefusesEveryTruncationAndFlippedByte) {
  const std::string good = good_checkpoint("sweep.h5");
  const auto size = static_cast<std::size_t>(fs::file_size(good));
  const std::string bytes = file_bytes(good);
  ASSERT_EQ(bytes.size(), size);
  const std::string bad = tmp_path("sweep_bad.h5");
  auto refused = [&](const std::string& content, const std::string& what) {
    std::ofstream(bad, std::ios::binary | std::ios::trunc) << content;
    qs::System s;
    try {
      qs::read_checkpoint(bad, s);
      ADD_FAILURE() << what << " was accepted";
    } catch (const qs::Error& e) {
      EXPECT_NE(std::string(e.what()).find(bad), std::string::npos) << e.what();
    }
    EXPECT_EQ(H5Fget_obj_count(H5F_OBJ_ALL, H5F_OBJ_ALL), 0) << "HDF5 objects left open after " << what;
  };
  for (const std::size_t cut : {std::size_t{0}, std::size_t{1}, std::size_t{100}, std::size_t{511}, std::size_t{512},
                                std::size_t{600}, size / 4, size / 2, size - 4096, size - 100, size - 1})
    refused(bytes.substr(0, cut), "truncation at " + std::to_string(cut));
  std::mt19937_64 rng(2024);
  std::vector<std::size_t> positions = {0, 3, 40, 70, 100, 511, 512, 513, 600, 1000, size - 1};
  for (int k = 0; k < 150; ++k) positions.push_back(static_cast<std::size_t>(rng() % size));
  for (const std::size_t pos : positions) {
    std::string flipped = bytes;
    flipped[pos] = static_cast<char>(flipped[pos] ^ static_cast<char>(1 + rng() % 255));
    refused(flipped, "flipped byte at " + std::to_string(pos));
  }
  fs::remove(good);
  fs::remove(bad);
}

// Compression: the same state back, a smaller file, three filters on a dataset
// (shuffle, deflate, Fletcher32), and a damaged compressed chunk still refused.
TEST(Checkpoint, CompressedRoundTrip) {
  qs::System s = scene_at(500);
  const std::string plain = tmp_path("plain.h5"), packed = tmp_path("packed.h5");
  qs::write_checkpoint(s, plain, qs::CheckpointInfo{}, {false, 4, false});
  qs::write_checkpoint(s, packed, qs::CheckpointInfo{}, {true, 6, false});
  EXPECT_LT(fs::file_size(packed), fs::file_size(plain));
  std::printf("216 particles: %ju bytes plain, %ju compressed\n", static_cast<std::uintmax_t>(fs::file_size(plain)),
              static_cast<std::uintmax_t>(fs::file_size(packed)));
  qs::System back;
  ASSERT_NO_THROW(qs::read_checkpoint(packed, back));
  expect_identical(s, back);
  {
    const hid_t f = H5Fopen(packed.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
    const hid_t d = H5Dopen2(f, "/particles/x", H5P_DEFAULT);
    const hid_t p = H5Dget_create_plist(d);
    ASSERT_EQ(H5Pget_nfilters(p), 3);
    unsigned flags = 0, cd[4];
    std::size_t ncd = 4;
    EXPECT_EQ(H5Pget_filter2(p, 0, &flags, &ncd, cd, 0, nullptr, nullptr), H5Z_FILTER_SHUFFLE);
    ncd = 4;
    EXPECT_EQ(H5Pget_filter2(p, 1, &flags, &ncd, cd, 0, nullptr, nullptr), H5Z_FILTER_DEFLATE);
    ncd = 4;
    EXPECT_EQ(H5Pget_filter2(p, 2, &flags, &ncd, cd, 0, nullptr, nullptr), H5Z_FILTER_FLETCHER32);
    H5Pclose(p);
    H5Dclose(d);
    H5Fclose(f);
  }
  {
    std::fstream f(packed, std::ios::in | std::ios::out | std::ios::binary);
    const auto mid = static_cast<std::streamoff>(fs::file_size(packed) / 2);
    f.seekp(mid);
    const char c = 0x55;
    f.write(&c, 1);
  }
  expect_refused(packed, "");
  try {
    qs::write_checkpoint(s, packed, qs::CheckpointInfo{}, {true, 12, false});
    ADD_FAILURE() << "gzip level 12 accepted";
  } catch (const qs::Error& e) {
    EXPECT_NE(std::string(e.what()).find("gzip level 12"), std::string::npos) << e.what();
  }
  fs::remove(plain);
  fs::remove(packed);
}

// The XDMF beside a checkpoint references only datasets that exist, with the shapes
// it states; it is written atomically (no tmp left) and only when asked.
TEST(Checkpoint, XdmfReferencesExistingDatasets) {
  qs::System s = scene_at(100);
  const std::string h5 = tmp_path("view.h5");
  qs::write_checkpoint(s, h5, qs::CheckpointInfo{}, {true, 4, true});
  const std::string xdmf = qs::xdmf_path(h5);
  EXPECT_EQ(fs::path(xdmf).extension(), ".xdmf");
  ASSERT_TRUE(fs::exists(xdmf));
  EXPECT_FALSE(fs::exists(xdmf + ".tmp"));
  const std::string text = file_bytes(xdmf);
  const std::regex item(
      R"re(<DataItem Dimensions="([0-9 ]+)" NumberType="(\w+)" Precision="(\d)" Format="HDF">([^:<]+):([^<]+)</DataItem>)re");
  const hid_t f = H5Fopen(h5.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  ASSERT_GE(f, 0);
  std::set<std::string> seen;
  for (auto it = std::sregex_iterator(text.begin(), text.end(), item); it != std::sregex_iterator(); ++it) {
    const std::smatch& m = *it;
    EXPECT_EQ(m[4].str(), fs::path(h5).filename().string()) << "relative file name";
    const std::string ds = m[5].str();
    seen.insert(ds);
    const hid_t d = H5Dopen2(f, ds.c_str(), H5P_DEFAULT);
    ASSERT_GE(d, 0) << ds << " does not exist";
    const hid_t sp = H5Dget_space(d);
    hsize_t dims[2] = {0, 0};
    const int rank = H5Sget_simple_extent_dims(sp, dims, nullptr);
    std::string want = std::to_string(dims[0]) + (rank == 2 ? " " + std::to_string(dims[1]) : "");
    EXPECT_EQ(m[1].str(), want) << ds;
    const hid_t t = H5Dget_type(d);
    EXPECT_EQ(std::to_string(H5Tget_size(t)), m[3].str()) << ds << " precision";
    EXPECT_EQ(H5Tget_class(t) == H5T_FLOAT, m[2].str() == "Float") << ds;
    H5Tclose(t);
    H5Sclose(sp);
    H5Dclose(d);
  }
  H5Fclose(f);
  for (const char* ds : {"/particles/x", "/particles/radius", "/particles/v", "/particles/omega", "/particles/id",
                         "/particles/type", "/particles/glue", "/view/vertices"})
    EXPECT_TRUE(seen.count(ds)) << ds << " not in the XDMF";
  EXPECT_NE(text.find("TopologyType=\"Polyvertex\" NumberOfElements=\"216\""), std::string::npos) << text;
  {
    qs::System back;
    qs::read_checkpoint(h5, back);  // the view group does not disturb reading
    expect_identical(s, back);
  }
  fs::remove(xdmf);
  qs::write_checkpoint(s, h5, qs::CheckpointInfo{}, {false, 4, false});
  EXPECT_FALSE(fs::exists(xdmf)) << "XDMF written although xdmf = false";
  EXPECT_EQ(qs::xdmf_path("/a/b/name.h5"), "/a/b/name.xdmf");
  EXPECT_EQ(qs::xdmf_path("/a/b/name.ckpt"), "/a/b/name.ckpt.xdmf");
  fs::remove(h5);
}

// No timestamps in the file: the same state written twice, a second apart, gives the
// same bytes and so the same lineage hash.
TEST(Checkpoint, EverySettingsFieldRoundTrips) {
  // Every field set away from its default survives a write and a read. A field added to
  // Settings without a checkpoint entry fails to compile (static_assert in
  // checkpoint.cpp) until it is stored and listed here.
  qs::System s = scene(qs::HistoryLifetime::Contact);
  qs::Settings& st = s.settings;
  const qs::Settings def;
  st.dt = 4e-7;
  st.skin = 3e-4;  // with skin_auto the set-up replaces it: the value read back is the set-up's
  st.skin_auto = true;
  st.gravity = {0.5, -0.25, -9.75};
  st.lifetime = qs::HistoryLifetime::Liggghts;
  st.rolling = qs::RollingModel::Epsd2;
  st.rolling_stiffness = 3.5;
  st.dt_fraction = 0.45;
  st.impact_velocity = 2.5;
  st.allow_large_dt = true;
  st.guard_every = 7;
  st.max_overlap_fraction = 0.3;
  st.energy_growth_limit = 55.0;
  st.kernel = qs::KernelFlavour::Scalar;
  st.light_kernels = false;
  st.parallel_min = 3;
  s.setup();
  const std::string path = tmp_path("settings.h5");
  qs::write_checkpoint(s, path, qs::CheckpointInfo{});
  qs::System back;
  qs::read_checkpoint(path, back);
  const qs::Settings& b = back.settings;
  EXPECT_EQ(b.dt, st.dt);
  EXPECT_EQ(b.skin, st.skin);
  EXPECT_EQ(b.skin_auto, st.skin_auto);
  for (int a = 0; a < 3; ++a) EXPECT_EQ(b.gravity[a], st.gravity[a]);
  EXPECT_EQ(b.lifetime, st.lifetime);
  EXPECT_EQ(b.rolling, st.rolling);
  EXPECT_EQ(b.rolling_stiffness, st.rolling_stiffness);
  EXPECT_EQ(b.dt_fraction, st.dt_fraction);
  EXPECT_EQ(b.impact_velocity, st.impact_velocity);
  EXPECT_EQ(b.allow_large_dt, st.allow_large_dt);
  EXPECT_EQ(b.guard_every, st.guard_every);
  EXPECT_EQ(b.max_overlap_fraction, st.max_overlap_fraction);
  EXPECT_EQ(b.energy_growth_limit, st.energy_growth_limit);
  EXPECT_EQ(b.kernel, st.kernel);
  EXPECT_EQ(b.light_kernels, st.light_kernels);
  EXPECT_EQ(b.parallel_min, st.parallel_min);
  // and every value above differs from its default, so a field read back as the
  // default would fail
  EXPECT_NE(st.guard_every, def.guard_every);
  EXPECT_NE(st.parallel_min, def.parallel_min);
  fs::remove(path);
  fs::remove(qs::xdmf_path(path));
}

TEST(Checkpoint, SameStateSameBytes) {
  qs::System s = scene_at(50);
  const std::string a = tmp_path("same_a.h5"), b = tmp_path("same_b.h5");
  qs::CheckpointInfo info;
  info.stage = "x";
  info.scene_text = kSceneForSame;
  qs::write_checkpoint(s, a, info, {true, 4, false});
  ::usleep(1100000);
  qs::write_checkpoint(s, b, info, {true, 4, false});
  EXPECT_TRUE(file_bytes(a) == file_bytes(b)) << "the files differ";
  EXPECT_EQ(qs::checkpoint_hash(a), qs::checkpoint_hash(b));
  fs::remove(a);
  fs::remove(b);
}

const char* kSceneA = R"(# a scene
[run]
dt = 1e-6
steps = 1000
gravity = [0.0, 0.0, -9.81]

[[material]]
name = "sand"
density = 2650

[[wall]]
name = "floor"
position = 0.0
)";

// The same configuration, spelled differently: comments, order, number spelling.
const char* kSceneA2 = R"([[material]]
density = 2650.0   # kg/m^3
name = "sand"
[run]
steps = 1000
gravity = [0, 0.0, -9.81e0]
dt = 0.000001
[[wall]]
position = 0
name = "floor"
)";

// text with its first `from` replaced by `to` (a failure if `from` is not in it).
std::string replaced(std::string text, const std::string& from, const std::string& to) {
  const std::size_t at = text.find(from);
  if (at == std::string::npos) {
    ADD_FAILURE() << "'" << from << "' not in " << text;
    return text;
  }
  return text.replace(at, from.size(), to);
}

TEST(Checkpoint, SceneHashIgnoresSpellingButNotValues) {
  EXPECT_EQ(qs::scene_hash(kSceneA), qs::scene_hash(kSceneA2));
  EXPECT_EQ(qs::normalized_config(kSceneA), qs::normalized_config(kSceneA2));
  const std::string changed = replaced(kSceneA, "steps = 1000", "steps = 1001");
  EXPECT_NE(qs::scene_hash(kSceneA), qs::scene_hash(changed));
  EXPECT_EQ(qs::scene_hash(kSceneA).rfind("fnv1a64:", 0), 0u);
  EXPECT_EQ(qs::scene_hash(kSceneA).size(), 8u + 16u);
  EXPECT_NE(qs::scene_hash("not = [toml"), qs::scene_hash("not = [toml "));  // raw text, hashed as is
  EXPECT_THROW(qs::normalized_config("not = [toml"), qs::Error);

  // Written as a root attribute and checked on read.
  qs::System s = scene(qs::HistoryLifetime::Contact);
  s.setup();
  const std::string path = tmp_path("hashed.h5");
  qs::CheckpointInfo info;
  info.scene_text = kSceneA;
  qs::write_checkpoint(s, path, info, {false, 4, false});
  std::string stored;
  with_root_attribute(path, "scene_hash", H5F_ACC_RDONLY, [&](hid_t a, hid_t t) {
    stored.assign(H5Tget_size(t), '\0');
    H5Aread(a, t, stored.data());
    stored.resize(std::strlen(stored.c_str()));
  });
  EXPECT_EQ(stored, qs::scene_hash(kSceneA2));
  fs::remove(path);
}

TEST(Checkpoint, ConfigDifferencesListAddedRemovedChanged) {
  EXPECT_TRUE(qs::config_differences(kSceneA, kSceneA2).empty());
  // Old key names compare as their new ones.
  EXPECT_TRUE(qs::config_differences("[engine]\ndt = 1e-8\n[output]\ncheckpoint_interval = 5\n",
                                     "[run]\ndt = 1e-8\n[output]\ncheckpoint_every = 5\n")
                  .empty());
  EXPECT_EQ(qs::config_differences("[engine]\ndt = 1e-8\n", "[run]\ndt = 2e-8\n"),
            std::vector<std::string>{"run.dt changed (checkpoint 1e-08, requested 2e-08)"});
  EXPECT_TRUE(qs::config_differences("[engine]\nthreads = 1\n", "[run]\nthreads = 2\n", {"run.threads"}).empty());
  // kSceneA with dt and steps changed, a second wall and a [shear] table.
  const std::string req = replaced(replaced(kSceneA, "dt = 1e-6", "dt = 2e-6"), "steps = 1000", "steps = 5000") +
                          "[[wall]]\nname = \"lid\"\nposition = 0.05\n[shear]\nrate = 0.1\n";
  const auto d = qs::config_differences(kSceneA, req);
  const std::vector<std::string> want = {"run.dt changed (checkpoint 1e-06, requested 2e-06)",
                                         "run.steps changed (checkpoint 1000, requested 5000)",
                                         "shear.rate added (requested 0.1)", "wall[1].name added (requested \"lid\")",
                                         "wall[1].position added (requested 0.05)"};
  EXPECT_EQ(d, want);
  const auto back = qs::config_differences(req, kSceneA);
  ASSERT_EQ(back.size(), 5u);
  EXPECT_EQ(back[2], "shear.rate removed (checkpoint 0.1)");
  // Allowed overrides: a table, an array of tables, one key; "run" must not cover "runs".
  EXPECT_EQ(qs::config_differences(kSceneA, req, {"shear", "wall", "run.steps"}),
            std::vector<std::string>{"run.dt changed (checkpoint 1e-06, requested 2e-06)"});
  EXPECT_TRUE(qs::config_differences("[runs]\nx = 1\n", "[runs]\nx = 2\n", {"run"}).size() == 1);
  try {
    qs::config_differences(kSceneA, "dt = = 1");
    ADD_FAILURE() << "bad TOML accepted";
  } catch (const qs::Error& e) {
    EXPECT_NE(std::string(e.what()).find("requested configuration is not valid TOML"), std::string::npos) << e.what();
  }
}

TEST(Checkpoint, ExpectCheckpointRefusesOtherStageCommandOrConfiguration) {
  qs::CheckpointInfo info;
  info.stage = "shear:csr0.2";
  info.scene_text = kSceneA;
  info.protocol = {{"command", "shear"}};
  auto refused = [&](const qs::CheckpointExpectation& want, const std::string& what) {
    try {
      qs::expect_checkpoint("ck.h5", info, want);
      ADD_FAILURE() << "accepted: " << what;
    } catch (const qs::Error& e) {
      const std::string msg = e.what();
      EXPECT_NE(msg.find("checkpoint 'ck.h5'"), std::string::npos) << msg;
      EXPECT_NE(msg.find(what), std::string::npos) << msg;
      std::printf("refused: %s\n", msg.c_str());
    }
  };
  qs::CheckpointExpectation want;
  want.stage_prefix = "prepared";
  refused(want, "stage is 'shear:csr0.2', but this command needs a 'prepared' checkpoint");
  want.stage_prefix = "shear";
  EXPECT_NO_THROW(qs::expect_checkpoint("ck.h5", info, want));
  want.command = "run";
  refused(want, "written by 'shear', but this command needs a checkpoint of 'run'");
  want.command = "shear";
  want.check_scene = true;
  want.scene_text = kSceneA2;
  EXPECT_NO_THROW(qs::expect_checkpoint("ck.h5", info, want));
  want.scene_text = replaced(kSceneA, "density = 2650", "density = 2700");
  refused(want,
          "differs from the requested one in 1 setting(s): material[0].density changed (checkpoint 2650, "
          "requested 2700)");
  want.allowed_overrides = {"material"};
  EXPECT_NO_THROW(qs::expect_checkpoint("ck.h5", info, want));
  info.protocol.clear();
  refused(want, "written by no command");
}

}  // namespace
