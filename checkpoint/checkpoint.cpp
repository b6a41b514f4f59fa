#include "checkpoint.hpp"

#include <fcntl.h>
#include <hdf5.h>
#include <unistd.h>

#include <cstdio>
#include <cstring>
#include <filesystem>
#include <utility>

#include "checkpoint/config.hpp"
#include "checkpoint/h5io.hpp"
#include "checkpoint/xdmf.hpp"
#include "state/error.hpp"
#include "state/models.hpp"

namespace qs {

std::function<void(const std::string&)> checkpoint_write_hook;

namespace {

// ---- HDF5 plumbing (checkpoint/h5io.hpp) ------------------------------------------

using Handle = h5::Id;
using h5::hdf5_message;
using h5::QuietErrors;
using h5::string_type;

// A group (or the file root) and its path, for messages.
struct Loc {
  hid_t id;
  std::string path;  // "/" or "/particles"
  std::string file;
  const WriteOptions* opt;  // writing: compression; nullptr when reading
  std::string child(const std::string& name) const { return (path == "/" ? "/" : path + "/") + name; }
  [[noreturn]] void fail(const std::string& what) const {
    const std::string h = hdf5_message();
    throw Error("checkpoint '" + file + "': " + what + (h.empty() ? "" : " (HDF5: " + h + ")"));
  }
};

// ---- whole-file checksum -------------------------------------------------------------
// The datasets carry Fletcher32 and the metadata HDF5's own checksums, but a flipped
// byte in free space or an unchecked structure could slip through. The file therefore
// starts with a 512-byte HDF5 user block (ignored by HDF5 readers) holding
//   "quicksand-checkpoint-hash fnv1a64=<16 hex> bytes=<file size>\n"
// over every byte after the user block.
constexpr std::size_t kUserBlock = 512;
constexpr const char* kHashTag = "quicksand-checkpoint-hash fnv1a64=";

std::uint64_t fnv1a(std::FILE* f, std::uint64_t& bytes) {
  std::uint64_t h = 0xcbf29ce484222325ull;
  std::vector<unsigned char> buf(1 << 20);
  bytes = 0;
  for (;;) {
    const std::size_t got = std::fread(buf.data(), 1, buf.size(), f);
    for (std::size_t k = 0; k < got; ++k) h = (h ^ buf[k]) * 0x100000001b3ull;
    bytes += got;
    if (got < buf.size()) break;
  }
  return h;
}

// Stamps the hash into the user block of a closed file.
void stamp_hash(const std::string& file) {
  std::FILE* f = std::fopen(file.c_str(), "r+b");
  if (!f) throw Error("checkpoint '" + file + "': cannot reopen to stamp the file checksum");
  std::uint64_t bytes = 0;
  std::fseek(f, static_cast<long>(kUserBlock), SEEK_SET);
  const std::uint64_t h = fnv1a(f, bytes);
  char line[kUserBlock] = {};
  std::snprintf(line, sizeof line, "%s%016llx bytes=%llu\n", kHashTag, static_cast<unsigned long long>(h),
                static_cast<unsigned long long>(bytes + kUserBlock));
  std::fseek(f, 0, SEEK_SET);
  const bool ok = std::fwrite(line, 1, kUserBlock, f) == kUserBlock;
  if (std::fclose(f) != 0 || !ok) throw Error("checkpoint '" + file + "': cannot stamp the file checksum");
}

constexpr const char* kNoHash = "no file checksum in the user block";

// "" if the file matches its stamped hash, else what is wrong (kNoHash if the user
// block holds no hash line at all).
std::string verify_hash(const std::string& file) {
  std::FILE* f = std::fopen(file.c_str(), "rb");
  if (!f) return "cannot open";
  char line[kUserBlock + 1] = {};
  const std::size_t got = std::fread(line, 1, kUserBlock, f);
  unsigned long long h = 0, size = 0;
  const std::size_t tag = std::strlen(kHashTag);
  if (got != kUserBlock || std::strncmp(line, kHashTag, tag) != 0 ||
      std::sscanf(line + tag, "%16llx bytes=%llu", &h, &size) != 2) {
    std::fclose(f);
    return kNoHash;
  }
  // The whole block must be exactly what stamp_hash writes (no flipped padding byte).
  char expect[kUserBlock] = {};
  std::snprintf(expect, sizeof expect, "%s%016llx bytes=%llu\n", kHashTag, h, size);
  if (std::memcmp(expect, line, kUserBlock) != 0) {
    std::fclose(f);
    return "user block damaged (flipped or modified bytes)";
  }
  std::uint64_t bytes = 0;
  const std::uint64_t actual = fnv1a(f, bytes);
  std::fclose(f);
  if (bytes + kUserBlock != size)
    return "file is " + std::to_string(bytes + kUserBlock) + " bytes, expected " + std::to_string(size) +
           " (truncated?)";
  if (actual != h) return "file checksum mismatch (flipped or modified bytes)";
  return "";
}

// ---- writing -------------------------------------------------------------------------

Loc make_group(const Loc& parent, const std::string& name) {
  // No modification times in object headers: the same state gives the same bytes
  // (and the same lineage hash), whenever and wherever it is written.
  Handle gcpl(H5Pcreate(H5P_GROUP_CREATE), H5Pclose);
  H5Pset_obj_track_times(gcpl.get(), false);
  const hid_t g = H5Gcreate2(parent.id, name.c_str(), H5P_DEFAULT, gcpl.get(), H5P_DEFAULT);
  if (g < 0) parent.fail("cannot create group " + parent.child(name));
  return Loc{g, parent.child(name), parent.file, parent.opt};
}

struct Group {
  Loc loc;
  Handle h;
  Group(const Loc& parent, const std::string& name) : loc(make_group(parent, name)), h(loc.id, H5Gclose) {}
};

// A 1-D (cols == 0) or rows x cols dataset, chunked, with the Fletcher32 checksum.
void write_raw(const Loc& loc, const std::string& name, hid_t mem_type, hid_t file_type, const void* data, hsize_t rows,
               hsize_t cols) {
  const int rank = cols ? 2 : 1;
  const hsize_t dims[2] = {rows, cols}, maxdims[2] = {H5S_UNLIMITED, cols};
  Handle space(H5Screate_simple(rank, dims, maxdims), H5Sclose);
  Handle dcpl(H5Pcreate(H5P_DATASET_CREATE), H5Pclose);
  const hsize_t chunk[2] = {std::max<hsize_t>(1, std::min<hsize_t>(rows, 1 << 15)), cols};
  if (!space.valid() || !dcpl.valid() || H5Pset_chunk(dcpl.get(), rank, chunk) < 0 ||
      H5Pset_obj_track_times(dcpl.get(), false) < 0)
    loc.fail("cannot set up dataset " + loc.child(name));
  // Filter order: shuffle, deflate, then the checksum over the stored (compressed) bytes.
  if (loc.opt && loc.opt->compress &&
      (H5Pset_shuffle(dcpl.get()) < 0 || H5Pset_deflate(dcpl.get(), static_cast<unsigned>(loc.opt->gzip_level)) < 0))
    loc.fail("cannot set up compression of dataset " + loc.child(name));
  if (H5Pset_fletcher32(dcpl.get()) < 0) loc.fail("cannot set up the checksum of dataset " + loc.child(name));
  Handle ds(H5Dcreate2(loc.id, name.c_str(), file_type, space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT), H5Dclose);
  if (!ds.valid()) loc.fail("cannot create dataset " + loc.child(name));
  if (rows > 0 && H5Dwrite(ds.get(), mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data) < 0)
    loc.fail("cannot write dataset " + loc.child(name));
  if (!ds.close()) loc.fail("cannot close dataset " + loc.child(name));
}

template <class T>
void write1(const Loc& loc, const std::string& name, const std::vector<T>& v) {
  write_raw(loc, name, h5::mem_type<T>(), h5::file_type<T>(), v.data(), v.size(), 0);
}

template <class T, std::size_t N>
void write_fixed(const Loc& loc, const std::string& name, const std::array<T, N>& v) {
  write_raw(loc, name, h5::mem_type<T>(), h5::file_type<T>(), v.data(), N, 0);
}

// Structure-of-arrays x/y/z as one N x 3 dataset.
template <class T>
void write3(const Loc& loc, const std::string& name, const std::array<std::vector<T>, 3>& v) {
  const std::size_t n = v[0].size();
  std::vector<T> buf(3 * n);
  for (std::size_t k = 0; k < n; ++k)
    for (int a = 0; a < 3; ++a) buf[3 * k + static_cast<std::size_t>(a)] = v[a][k];
  write_raw(loc, name, h5::mem_type<T>(), h5::file_type<T>(), buf.data(), n, 3);
}

void write_strings(const Loc& loc, const std::string& name, const std::vector<std::string>& s) {
  std::size_t width = 1;
  for (const auto& x : s) width = std::max(width, x.size() + 1);
  std::vector<char> buf(width * s.size(), '\0');
  for (std::size_t k = 0; k < s.size(); ++k) std::memcpy(&buf[k * width], s[k].data(), s[k].size());
  Handle t = string_type(width);
  write_raw(loc, name, t.get(), t.get(), buf.data(), s.size(), 0);
}

void write_attr_raw(const Loc& loc, const std::string& name, hid_t mem_type, hid_t file_type, const void* data,
                    hsize_t n) {
  Handle space(n == 0 ? H5Screate(H5S_SCALAR) : H5Screate_simple(1, &n, nullptr), H5Sclose);
  Handle a(H5Acreate2(loc.id, name.c_str(), file_type, space.get(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
  if (!a.valid() || H5Awrite(a.get(), mem_type, data) < 0)
    loc.fail("cannot write attribute " + name + " of " + loc.path);
}

template <class T>
void write_attr(const Loc& loc, const std::string& name, T v) {
  write_attr_raw(loc, name, h5::mem_type<T>(), h5::file_type<T>(), &v, 0);
}

void write_attr(const Loc& loc, const std::string& name, const Vec3& v) {
  const double d[3] = {v.x, v.y, v.z};
  write_attr_raw(loc, name, H5T_NATIVE_DOUBLE, H5T_IEEE_F64LE, d, 3);
}

void write_attr(const Loc& loc, const std::string& name, const std::string& s) {
  Handle t = string_type(s.size() + 1);
  write_attr_raw(loc, name, t.get(), t.get(), s.c_str(), 0);
}

// The SI unit of each numeric dataset of a group, as its string attribute "units" ("1":
// a count, an index, a flag or a dimensionless number). Text datasets have none.
void set_units(const Loc& loc, std::initializer_list<std::pair<const char*, const char*>> units) {
  for (const auto& [name, u] : units) {
    Handle ds(H5Dopen2(loc.id, name, H5P_DEFAULT), H5Dclose);
    if (!ds.valid()) loc.fail("missing dataset " + loc.child(name));
    write_attr(Loc{ds.get(), loc.child(name), loc.file, loc.opt}, "units", std::string(u));
  }
}

const char* kernel_name(KernelFlavour k) { return k == KernelFlavour::Scalar ? "scalar" : "simd"; }

void hook(const std::string& stage) {
  if (checkpoint_write_hook) checkpoint_write_hook(stage);
}

void write_file(const System& sys, const std::string& file, const CheckpointInfo& info, const WriteOptions& opt) {
  Handle fapl(H5Pcreate(H5P_FILE_ACCESS), H5Pclose);
  // Superblock v2 and v2 object headers: the metadata carries checksums too.
  H5Pset_libver_bounds(fapl.get(), H5F_LIBVER_V18, H5F_LIBVER_LATEST);
  Handle fcpl(H5Pcreate(H5P_FILE_CREATE), H5Pclose);
  H5Pset_userblock(fcpl.get(), kUserBlock);
  H5Pset_obj_track_times(fcpl.get(), false);  // the root group too
  Handle f(H5Fcreate(file.c_str(), H5F_ACC_TRUNC, fcpl.get(), fapl.get()), H5Fclose);
  const Loc root{f.get(), "/", file, &opt};
  if (!f.valid()) root.fail("cannot create the file");

  write_attr(root, "kind", std::string(kCheckpointKind));
  write_attr(root, "format_version", std::int32_t{kCheckpointFormatVersion});
  write_attr(root, "stage", info.stage);
  write_attr(root, "engine_version", info.engine_version);
  write_attr(root, "parent_hash", info.parent_hash);
  write_attr(root, "scene_hash", scene_hash(info.scene_text));
  write_attr(root, "step", std::int64_t{sys.step});
  write_attr(root, "time", sys.time);
  write_strings(root, "scene", {info.scene_text});
  hook("/");

  {
    Group g(root, "domain");
    write_fixed(g.loc, "lo", sys.domain.lo);
    write_fixed(g.loc, "hi", sys.domain.hi);
    std::array<std::uint8_t, 3> per{};
    for (int a = 0; a < 3; ++a) per[a] = sys.domain.periodic[a] ? 1 : 0;
    write_fixed(g.loc, "periodic", per);
    set_units(g.loc, {{"lo", "m"}, {"hi", "m"}, {"periodic", "1"}});
  }
  hook("/domain");
  {
    Group g(root, "settings");
    const Settings& s = sys.settings;
    write_attr(g.loc, "dt", s.dt);
    write_attr(g.loc, "skin", s.skin);
    write_attr(g.loc, "skin_auto", std::uint8_t{s.skin_auto});
    write_attr(g.loc, "gravity", s.gravity);
    write_attr(g.loc, "lifetime", std::string(describe(kHistoryLifetimes, s.lifetime).name));
    write_attr(g.loc, "rolling", std::string(describe(s.rolling).name));
    write_attr(g.loc, "rolling_stiffness", s.rolling_stiffness);
    write_attr(g.loc, "dt_fraction", s.dt_fraction);
    write_attr(g.loc, "impact_velocity", s.impact_velocity);
    write_attr(g.loc, "allow_large_dt", std::uint8_t{s.allow_large_dt});
    write_attr(g.loc, "kernel", std::string(kernel_name(s.kernel)));
    write_attr(g.loc, "light_kernels", std::uint8_t{s.light_kernels});
    write_attr(g.loc, "parallel_min", std::int64_t{s.parallel_min});
    write_attr(g.loc, "guard_every", std::int64_t{s.guard_every});
    write_attr(g.loc, "max_overlap_fraction", s.max_overlap_fraction);
    write_attr(g.loc, "energy_growth_limit", s.energy_growth_limit);
    // A new Settings field must be written here and read below (and listed in
    // docs/checkpoint-format.md); then update the size (tests/test_checkpoint.cpp checks
    // that every field round-trips).
    static_assert(sizeof(Settings) == 128, "Settings changed: store the new field in the checkpoint");
  }
  hook("/settings");
  {
    Group g(root, "materials");
    const MaterialTable& mt = sys.materials();
    const std::size_t nt = static_cast<std::size_t>(mt.ntypes());
    std::vector<std::string> names;
    std::vector<double> rho, E, nu, e(nt * nt), mu(nt * nt), mur(nt * nt), etar(nt * nt);
    for (const auto& m : mt.materials()) {
      names.push_back(m.name);
      rho.push_back(m.density);
      E.push_back(m.youngs_modulus);
      nu.push_back(m.poisson_ratio);
    }
    for (std::size_t a = 0; a < nt; ++a)
      for (std::size_t b = 0; b < nt; ++b) {
        const PairCoefficients& c = mt.pair(static_cast<int>(a), static_cast<int>(b));
        e[a * nt + b] = c.restitution;
        mu[a * nt + b] = c.friction;
        mur[a * nt + b] = c.rolling_friction;
        etar[a * nt + b] = c.rolling_damping;
      }
    write_strings(g.loc, "name", names);
    write1(g.loc, "density", rho);
    write1(g.loc, "youngs_modulus", E);
    write1(g.loc, "poisson_ratio", nu);
    auto mat = [&](const char* n, const std::vector<double>& v) {
      write_raw(g.loc, n, H5T_NATIVE_DOUBLE, H5T_IEEE_F64LE, v.data(), nt, nt);
    };
    mat("restitution", e);
    mat("friction", mu);
    mat("rolling_friction", mur);
    mat("rolling_damping", etar);
    set_units(g.loc, {{"density", "kg/m^3"},
                      {"youngs_modulus", "Pa"},
                      {"poisson_ratio", "1"},
                      {"restitution", "1"},
                      {"friction", "1"},
                      {"rolling_friction", "1"},
                      {"rolling_damping", "1"}});
  }
  hook("/materials");
  {
    Group g(root, "walls");
    std::vector<std::int32_t> axis, type;
    std::vector<std::uint8_t> upper;
    std::vector<double> pos;
    std::array<std::vector<double>, 3> vel, force;
    std::vector<std::string> names;
    for (const Wall& w : sys.walls) {
      axis.push_back(w.axis);
      upper.push_back(w.upper ? 1 : 0);
      pos.push_back(w.position);
      type.push_back(w.type);
      names.push_back(w.name);
      for (int a = 0; a < 3; ++a) {
        vel[a].push_back(w.velocity[a]);
        force[a].push_back(w.force[a]);
      }
    }
    write1(g.loc, "axis", axis);
    write1(g.loc, "upper", upper);
    write1(g.loc, "position", pos);
    write3(g.loc, "velocity", vel);
    write1(g.loc, "type", type);
    write_strings(g.loc, "name", names);
    write3(g.loc, "force", force);
    set_units(g.loc, {{"axis", "1"}, {"upper", "1"}, {"position", "m"}, {"velocity", "m/s"}, {"type", "1"}, {"force", "N"}});
  }
  hook("/walls");
  {
    Group g(root, "particles");
    const Particles& p = sys.particles;
    write1(g.loc, "id", p.id);
    write1(g.loc, "type", p.type);
    write1(g.loc, "radius", p.radius);
    write1(g.loc, "mass", p.mass);
    write1(g.loc, "glue", p.glue);
    write3(g.loc, "x", p.x);
    write3(g.loc, "v", p.v);
    write3(g.loc, "omega", p.omega);
    write3(g.loc, "force", p.force);
    write3(g.loc, "torque", p.torque);
    set_units(g.loc, {{"id", "1"},
                      {"type", "1"},
                      {"radius", "m"},
                      {"mass", "kg"},
                      {"glue", "1"},
                      {"x", "m"},
                      {"v", "m/s"},
                      {"omega", "rad/s"},
                      {"force", "N"},
                      {"torque", "N m"}});
  }
  hook("/particles");
  {
    // Not state: the vertex list of the XDMF Polyvertex topology (0 .. N-1), which
    // the Xdmf3 readers need to make one cell per particle.
    Group g(root, "view");
    std::vector<std::uint32_t> vertices(sys.particles.size());
    for (std::size_t k = 0; k < vertices.size(); ++k) vertices[k] = static_cast<std::uint32_t>(k);
    write1(g.loc, "vertices", vertices);
    set_units(g.loc, {{"vertices", "1"}});
  }
  {
    Group c(root, "contacts");
    {
      Group g(c.loc, "pairs");
      const PairList& pl = sys.pairs;
      write1(g.loc, "i", pl.i);
      write1(g.loc, "j", pl.j);
      write3(g.loc, "image", pl.image);
      write3(g.loc, "shear", pl.shear);
      write3(g.loc, "roll", pl.roll);
      write3(g.loc, "force", pl.force);
      write3(g.loc, "torque_i", pl.torque_i);
      // jslot (the identity) and force_j (= -force; neither is kept in memory) are
      // written for older builds, which read them, and for other readers of the file.
      std::vector<std::uint32_t> slot(pl.size());
      for (std::size_t k = 0; k < slot.size(); ++k) slot[k] = static_cast<std::uint32_t>(k);
      write1(g.loc, "jslot", slot);
      std::array<std::vector<double>, 3> fj;
      for (int a = 0; a < 3; ++a) {
        fj[a].resize(pl.size());
        for (std::size_t k = 0; k < pl.size(); ++k) fj[a][k] = pl.force_j(a, k);
      }
      write3(g.loc, "force_j", fj);
      write3(g.loc, "torque_j", pl.torque_j);
      write1(g.loc, "touching", pl.touching);
      // shear: the tangential spring's displacement; roll: the rolling torque history M_h.
      set_units(g.loc, {{"i", "1"},
                        {"j", "1"},
                        {"image", "1"},
                        {"shear", "m"},
                        {"roll", "N m"},
                        {"force", "N"},
                        {"torque_i", "N m"},
                        {"jslot", "1"},
                        {"force_j", "N"},
                        {"torque_j", "N m"},
                        {"touching", "1"}});
    }
    {
      Group g(c.loc, "walls");
      const WallContactList& wl = sys.wall_contacts;
      write1(g.loc, "wall", wl.wall);
      write1(g.loc, "i", wl.i);
      write3(g.loc, "shear", wl.shear);
      write3(g.loc, "roll", wl.roll);
      write3(g.loc, "force", wl.force);
      write3(g.loc, "torque", wl.torque);
      write1(g.loc, "touching", wl.touching);
      set_units(g.loc, {{"wall", "1"},
                        {"i", "1"},
                        {"shear", "m"},
                        {"roll", "N m"},
                        {"force", "N"},
                        {"torque", "N m"},
                        {"touching", "1"}});
    }
  }
  hook("/contacts");
  {
    Group g(root, "neighbor");
    const System::RestartState st = sys.restart_state();
    write3(g.loc, "x_at_build", st.x_at_build);
    write1(g.loc, "wall_at_build", st.wall_at_build);
    set_units(g.loc, {{"x_at_build", "m"}, {"wall_at_build", "m"}});
    write_attr(g.loc, "periodic_change", st.periodic_change);
    write_attr(g.loc, "time_origin", st.time_origin);
    write_attr(g.loc, "step_origin", st.step_origin);
    write_attr(g.loc, "build_step", sys.build_step());
    write_attr(g.loc, "builds", std::int64_t{sys.neighbor_stats.builds});
  }
  hook("/neighbor");
  {
    Group g(root, "protocol");
    std::vector<std::string> keys, values;
    for (const auto& [k, v] : info.protocol) {
      keys.push_back(k);
      values.push_back(v);
    }
    write_strings(g.loc, "keys", keys);
    write_strings(g.loc, "values", values);
  }
  hook("/protocol");

  if (H5Fflush(f.get(), H5F_SCOPE_GLOBAL) < 0) root.fail("cannot flush the file");
  if (!f.close()) root.fail("cannot close the file");
  stamp_hash(file);
}

// ---- reading -------------------------------------------------------------------------

struct Dataset {
  Handle h;
  std::vector<hsize_t> dims;
};

// Deflate shrinks data at most ~1032:1: a dataset whose rows need more bytes than
// this many times what it stores claims rows it does not hold (a forged extent).
constexpr double kMaxInflation = 1100.0;

Dataset open_dataset(const Loc& loc, const std::string& name, int rank, hsize_t rows, hsize_t cols) {
  const std::string full = loc.child(name);
  if (H5Lexists(loc.id, name.c_str(), H5P_DEFAULT) <= 0) loc.fail("missing dataset " + full);
  // The whole-file hash covers this file only: data held in another file (an external
  // link, external storage, a virtual dataset) could change under a valid hash.
  H5L_info_t link{};
  if (H5Lget_info(loc.id, name.c_str(), &link, H5P_DEFAULT) < 0 || link.type != H5L_TYPE_HARD)
    loc.fail("dataset " + full + " is a link out of the file; a checkpoint holds its own data");
  Dataset d{Handle(H5Dopen2(loc.id, name.c_str(), H5P_DEFAULT), H5Dclose), {}};
  if (!d.h.valid()) loc.fail("cannot open dataset " + full);
  {
    Handle dcpl(H5Dget_create_plist(d.h.get()), H5Pclose);
    if (!dcpl.valid() || H5Pget_layout(dcpl.get()) == H5D_VIRTUAL || H5Pget_external_count(dcpl.get()) != 0)
      loc.fail("dataset " + full + " keeps its data outside the file; a checkpoint holds its own data");
  }
  Handle space(H5Dget_space(d.h.get()), H5Sclose);
  const int r = space.valid() ? H5Sget_simple_extent_ndims(space.get()) : -1;
  if (r != rank) loc.fail("dataset " + full + " has rank " + std::to_string(r) + ", expected " + std::to_string(rank));
  d.dims.resize(static_cast<std::size_t>(rank));
  H5Sget_simple_extent_dims(space.get(), d.dims.data(), nullptr);
  {  // before anything is allocated for it
    Handle type(H5Dget_type(d.h.get()), H5Tclose);
    double bytes = type.valid() ? static_cast<double>(H5Tget_size(type.get())) : 1.0;
    for (hsize_t n : d.dims) bytes *= static_cast<double>(n);
    const double stored = static_cast<double>(H5Dget_storage_size(d.h.get()));
    if (bytes > kMaxInflation * stored + 1048576.0)
      loc.fail("dataset " + full + " claims " + std::to_string(d.dims[0]) + " rows (" + msg_num(bytes) +
               " bytes) but stores " + std::to_string(H5Dget_storage_size(d.h.get())) + " bytes");
  }
  if (rows != hsize_t(-1) && d.dims[0] != rows)
    loc.fail("dataset " + full + " has " + std::to_string(d.dims[0]) + " rows, expected " + std::to_string(rows));
  if (rank == 2 && d.dims[1] != cols)
    loc.fail("dataset " + full + " has " + std::to_string(d.dims[1]) + " columns, expected " + std::to_string(cols));
  return d;
}

void read_into(const Loc& loc, const std::string& name, Dataset& d, hid_t mem_type, void* buf) {
  if (d.dims[0] == 0) return;
  if (H5Dread(d.h.get(), mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf) < 0)
    loc.fail("cannot read dataset " + loc.child(name) + " (checksum mismatch or corrupt data)");
}

constexpr hsize_t kAny = hsize_t(-1);

template <class T>
std::vector<T> read1(const Loc& loc, const std::string& name, hsize_t rows = kAny) {
  Dataset d = open_dataset(loc, name, 1, rows, 0);
  std::vector<T> v(d.dims[0]);
  read_into(loc, name, d, h5::mem_type<T>(), v.data());
  return v;
}

template <class T, std::size_t N>
std::array<T, N> read_fixed(const Loc& loc, const std::string& name) {
  const std::vector<T> v = read1<T>(loc, name, N);
  std::array<T, N> a{};
  std::copy(v.begin(), v.end(), a.begin());
  return a;
}

template <class T>
std::array<std::vector<T>, 3> read3(const Loc& loc, const std::string& name, hsize_t rows) {
  Dataset d = open_dataset(loc, name, 2, rows, 3);
  std::vector<T> buf(3 * d.dims[0]);
  read_into(loc, name, d, h5::mem_type<T>(), buf.data());
  std::array<std::vector<T>, 3> v;
  for (int a = 0; a < 3; ++a) {
    v[a].resize(d.dims[0]);
    for (std::size_t k = 0; k < d.dims[0]; ++k) v[a][k] = buf[3 * k + static_cast<std::size_t>(a)];
  }
  return v;
}

std::vector<double> read_matrix(const Loc& loc, const std::string& name, hsize_t n) {
  Dataset d = open_dataset(loc, name, 2, n, n);
  std::vector<double> v(n * n);
  read_into(loc, name, d, H5T_NATIVE_DOUBLE, v.data());
  return v;
}

std::vector<std::string> read_strings(const Loc& loc, const std::string& name, hsize_t rows = kAny) {
  Dataset d = open_dataset(loc, name, 1, rows, 0);
  Handle t(H5Dget_type(d.h.get()), H5Tclose);
  if (!t.valid() || H5Tget_class(t.get()) != H5T_STRING || H5Tis_variable_str(t.get()) > 0)
    loc.fail("dataset " + loc.child(name) + " is not a fixed-length string dataset");
  const std::size_t width = H5Tget_size(t.get());
  std::vector<char> buf(width * d.dims[0] + 1, '\0');
  read_into(loc, name, d, t.get(), buf.data());
  std::vector<std::string> out(d.dims[0]);
  for (std::size_t k = 0; k < out.size(); ++k) out[k] = std::string(&buf[k * width], strnlen(&buf[k * width], width));
  return out;
}

Handle open_attr(const Loc& loc, const std::string& name) {
  if (H5Aexists(loc.id, name.c_str()) <= 0) loc.fail("missing attribute '" + name + "' of " + loc.path);
  Handle a(H5Aopen(loc.id, name.c_str(), H5P_DEFAULT), H5Aclose);
  if (!a.valid()) loc.fail("cannot open attribute '" + name + "' of " + loc.path);
  return a;
}

hssize_t attr_points(const Loc& loc, const std::string& name, const Handle& a) {
  Handle space(H5Aget_space(a.get()), H5Sclose);
  const hssize_t n = space.valid() ? H5Sget_simple_extent_npoints(space.get()) : -1;
  if (n < 0) loc.fail("bad attribute '" + name + "' of " + loc.path);
  return n;
}

template <class T>
T read_attr(const Loc& loc, const std::string& name) {
  Handle a = open_attr(loc, name);
  if (attr_points(loc, name, a) != 1) loc.fail("attribute '" + name + "' of " + loc.path + " is not a scalar");
  T v{};
  if (H5Aread(a.get(), h5::mem_type<T>(), &v) < 0) loc.fail("cannot read attribute '" + name + "' of " + loc.path);
  return v;
}

Vec3 read_attr_vec3(const Loc& loc, const std::string& name) {
  Handle a = open_attr(loc, name);
  if (attr_points(loc, name, a) != 3) loc.fail("attribute '" + name + "' of " + loc.path + " must have 3 values");
  double d[3];
  if (H5Aread(a.get(), H5T_NATIVE_DOUBLE, d) < 0) loc.fail("cannot read attribute '" + name + "' of " + loc.path);
  return {d[0], d[1], d[2]};
}

std::string read_attr_string(const Loc& loc, const std::string& name) {
  Handle a = open_attr(loc, name);
  Handle t(H5Aget_type(a.get()), H5Tclose);
  if (!t.valid() || H5Tget_class(t.get()) != H5T_STRING || H5Tis_variable_str(t.get()) > 0 ||
      attr_points(loc, name, a) != 1)
    loc.fail("attribute '" + name + "' of " + loc.path + " is not a fixed-length string");
  const std::size_t width = H5Tget_size(t.get());
  std::vector<char> buf(width + 1, '\0');
  if (H5Aread(a.get(), t.get(), buf.data()) < 0) loc.fail("cannot read attribute '" + name + "' of " + loc.path);
  return std::string(buf.data(), strnlen(buf.data(), width));
}

struct OpenGroup {
  Loc loc;
  Handle h;
};

OpenGroup open_group(const Loc& parent, const std::string& name) {
  const std::string full = parent.child(name);
  if (H5Lexists(parent.id, name.c_str(), H5P_DEFAULT) <= 0) parent.fail("missing group " + full);
  const hid_t g = H5Gopen2(parent.id, name.c_str(), H5P_DEFAULT);
  if (g < 0) parent.fail("cannot open group " + full);
  return OpenGroup{Loc{g, full, parent.file, nullptr}, Handle(g, H5Gclose)};
}

void read_file(const std::string& file, System& s, CheckpointInfo& info) {
  const Loc none{-1, "/", file, nullptr};
  std::error_code ec;
  if (!std::filesystem::exists(file, ec)) none.fail("no such file");
  if (!std::filesystem::is_regular_file(file, ec)) none.fail("not a regular file");
  const htri_t is = H5Fis_hdf5(file.c_str());
  if (is == 0) none.fail("not an HDF5 file");
  // The whole-file hash first: HDF5 never parses a damaged file (a corrupt object
  // header can leave the library holding the file open). Without any hash line the
  // file may be a foreign HDF5 file: its kind is reported first.
  const std::string bad = verify_hash(file);
  if (!bad.empty() && bad != kNoHash) none.fail(bad);
  Handle f(H5Fopen(file.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
  if (is < 0 || !f.valid()) none.fail("cannot open: not an HDF5 file, truncated or corrupt");
  const Loc root{f.get(), "/", file, nullptr};

  if (H5Aexists(root.id, "kind") <= 0) root.fail("not a quicksand checkpoint (no 'kind' attribute)");
  const std::string kind = read_attr_string(root, "kind");
  if (kind != kCheckpointKind) root.fail("kind is '" + kind + "', expected '" + std::string(kCheckpointKind) + "'");
  if (!bad.empty()) root.fail(bad);
  info.format_version = read_attr<std::int32_t>(root, "format_version");
  if (info.format_version > kCheckpointFormatVersion)
    root.fail("format version " + std::to_string(info.format_version) + " is newer than this build supports (" +
              std::to_string(kCheckpointFormatVersion) + ")");
  if (info.format_version < 1) root.fail("unknown format version " + std::to_string(info.format_version));
  info.stage = read_attr_string(root, "stage");
  info.engine_version = read_attr_string(root, "engine_version");
  info.parent_hash = read_attr_string(root, "parent_hash");
  info.scene_text = read_strings(root, "scene", 1)[0];
  if (info.format_version >= 2) {
    const std::string stored = read_attr_string(root, "scene_hash"), actual = scene_hash(info.scene_text);
    if (stored != actual) root.fail("scene_hash " + stored + " does not match the stored scene text (" + actual + ")");
  }
  s.step = read_attr<std::int64_t>(root, "step");
  s.time = read_attr<double>(root, "time");

  {
    OpenGroup g = open_group(root, "domain");
    s.domain.lo = read_fixed<double, 3>(g.loc, "lo");
    s.domain.hi = read_fixed<double, 3>(g.loc, "hi");
    const auto per = read_fixed<std::uint8_t, 3>(g.loc, "periodic");
    for (int a = 0; a < 3; ++a) s.domain.periodic[a] = per[a] != 0;
  }
  {
    OpenGroup g = open_group(root, "settings");
    Settings& st = s.settings;
    st.dt = read_attr<double>(g.loc, "dt");
    st.skin = read_attr<double>(g.loc, "skin");
    // Older files had a fixed skin only.
    st.skin_auto = H5Aexists(g.loc.id, "skin_auto") > 0 && read_attr<std::uint8_t>(g.loc, "skin_auto") != 0;
    st.gravity = read_attr_vec3(g.loc, "gravity");
    const std::string lt = read_attr_string(g.loc, "lifetime");
    const auto lifetime = value_named(kHistoryLifetimes, lt);
    if (!lifetime) g.loc.fail("unknown history lifetime '" + lt + "'");
    st.lifetime = *lifetime;
    const std::string rm = read_attr_string(g.loc, "rolling");
    const auto rolling = value_named(kRollingModels, rm);
    if (!rolling) g.loc.fail("unknown rolling model '" + rm + "'");
    st.rolling = *rolling;
    st.rolling_stiffness = read_attr<double>(g.loc, "rolling_stiffness");
    st.dt_fraction = read_attr<double>(g.loc, "dt_fraction");
    st.impact_velocity = read_attr<double>(g.loc, "impact_velocity");
    st.allow_large_dt = read_attr<std::uint8_t>(g.loc, "allow_large_dt") != 0;
    const std::string kn = read_attr_string(g.loc, "kernel");
    if (kn == "scalar")
      st.kernel = KernelFlavour::Scalar;
    else if (kn == "simd")
      st.kernel = KernelFlavour::Simd;
    else
      g.loc.fail("unknown kernel flavour '" + kn + "'");
    st.light_kernels = read_attr<std::uint8_t>(g.loc, "light_kernels") != 0;
    st.parallel_min = read_attr<std::int64_t>(g.loc, "parallel_min");
    // The stability guards' settings (added within format version 1): older files
    // have none and get the defaults.
    const Settings defaults;
    auto has = [&](const char* name) { return H5Aexists(g.loc.id, name) > 0; };
    st.guard_every = has("guard_every") ? read_attr<std::int64_t>(g.loc, "guard_every") : defaults.guard_every;
    st.max_overlap_fraction =
        has("max_overlap_fraction") ? read_attr<double>(g.loc, "max_overlap_fraction") : defaults.max_overlap_fraction;
    st.energy_growth_limit =
        has("energy_growth_limit") ? read_attr<double>(g.loc, "energy_growth_limit") : defaults.energy_growth_limit;
    // (stream_min_pairs, in files of engines that streamed the j-side outputs, is ignored.)
  }
  {
    OpenGroup g = open_group(root, "materials");
    const std::vector<std::string> names = read_strings(g.loc, "name");
    const hsize_t nt = names.size();
    const auto rho = read1<double>(g.loc, "density", nt);
    const auto E = read1<double>(g.loc, "youngs_modulus", nt);
    const auto nu = read1<double>(g.loc, "poisson_ratio", nt);
    const auto e = read_matrix(g.loc, "restitution", nt);
    const auto mu = read_matrix(g.loc, "friction", nt);
    const auto mur = read_matrix(g.loc, "rolling_friction", nt);
    const auto etar = read_matrix(g.loc, "rolling_damping", nt);
    std::vector<Material> mats(nt);
    for (std::size_t t = 0; t < nt; ++t) mats[t] = Material{names[t], rho[t], E[t], nu[t]};
    s.set_materials(MaterialTable(std::move(mats), PairCoefficients{}));
    for (std::size_t a = 0; a < nt; ++a)
      for (std::size_t b = a; b < nt; ++b) {
        const std::size_t k = a * nt + b;
        s.set_pair_coefficients(static_cast<int>(a), static_cast<int>(b),
                                PairCoefficients{e[k], mu[k], mur[k], etar[k]});
      }
  }
  {
    OpenGroup g = open_group(root, "walls");
    const auto axis = read1<std::int32_t>(g.loc, "axis");
    const hsize_t nw = axis.size();
    const auto upper = read1<std::uint8_t>(g.loc, "upper", nw);
    const auto pos = read1<double>(g.loc, "position", nw);
    const auto vel = read3<double>(g.loc, "velocity", nw);
    const auto type = read1<std::int32_t>(g.loc, "type", nw);
    const auto names = read_strings(g.loc, "name", nw);
    const auto force = read3<double>(g.loc, "force", nw);
    s.walls.assign(nw, Wall{});
    for (std::size_t w = 0; w < nw; ++w) {
      Wall& wl = s.walls[w];
      wl.axis = axis[w];
      wl.upper = upper[w] != 0;
      wl.position = pos[w];
      wl.velocity = {vel[0][w], vel[1][w], vel[2][w]};
      wl.type = type[w];
      wl.name = names[w];
      wl.force = {force[0][w], force[1][w], force[2][w]};
    }
  }
  hsize_t n = 0;
  {
    OpenGroup g = open_group(root, "particles");
    Particles& p = s.particles;
    p.id = read1<std::int64_t>(g.loc, "id");
    n = p.id.size();
    p.type = read1<std::int32_t>(g.loc, "type", n);
    p.radius = read1<double>(g.loc, "radius", n);
    p.mass = read1<double>(g.loc, "mass", n);
    p.glue = read1<std::int8_t>(g.loc, "glue", n);
    p.x = read3<double>(g.loc, "x", n);
    p.v = read3<double>(g.loc, "v", n);
    p.omega = read3<double>(g.loc, "omega", n);
    p.force = read3<double>(g.loc, "force", n);
    p.torque = read3<double>(g.loc, "torque", n);
  }
  {
    OpenGroup c = open_group(root, "contacts");
    {
      OpenGroup g = open_group(c.loc, "pairs");
      PairList& pl = s.pairs;
      pl.i = read1<std::uint32_t>(g.loc, "i");
      const hsize_t np = pl.i.size();
      pl.j = read1<std::uint32_t>(g.loc, "j", np);
      pl.image = read3<std::int8_t>(g.loc, "image", np);
      pl.shear = read3<double>(g.loc, "shear", np);
      pl.roll = read3<double>(g.loc, "roll", np);
      pl.force = read3<double>(g.loc, "force", np);
      pl.torque_i = read3<double>(g.loc, "torque_i", np);
      pl.torque_j = read3<double>(g.loc, "torque_j", np);
      // Files of engines that grouped the j-side outputs by particle hold torque_j at
      // slot jslot[k]; later files write jslot as the identity.
      if (H5Lexists(g.loc.id, "jslot", H5P_DEFAULT) > 0) {
        const auto slot = read1<std::uint32_t>(g.loc, "jslot", np);
        std::array<std::vector<double>, 3> moved = pl.torque_j;
        for (std::size_t k = 0; k < np; ++k) {
          if (slot[k] >= np) g.loc.fail("pair " + std::to_string(k) + ": jslot out of range");
          for (int a = 0; a < 3; ++a) moved[a][k] = pl.torque_j[a][slot[k]];
        }
        pl.torque_j = std::move(moved);
      }
      pl.touching = read1<std::uint8_t>(g.loc, "touching", np);
    }
    {
      OpenGroup g = open_group(c.loc, "walls");
      WallContactList& wl = s.wall_contacts;
      wl.wall = read1<std::uint8_t>(g.loc, "wall");
      const hsize_t nc = wl.wall.size();
      wl.i = read1<std::uint32_t>(g.loc, "i", nc);
      wl.shear = read3<double>(g.loc, "shear", nc);
      wl.roll = read3<double>(g.loc, "roll", nc);
      wl.force = read3<double>(g.loc, "force", nc);
      wl.torque = read3<double>(g.loc, "torque", nc);
      wl.touching = read1<std::uint8_t>(g.loc, "touching", nc);
    }
  }
  System::RestartState st;
  {
    OpenGroup g = open_group(root, "neighbor");
    st.x_at_build = read3<double>(g.loc, "x_at_build", n);
    st.wall_at_build = read1<double>(g.loc, "wall_at_build", s.walls.size());
    st.periodic_change = read_attr<double>(g.loc, "periodic_change");
    if (H5Aexists(g.loc.id, "time_origin") > 0) {  // older files: the clock's origin was step 0
      st.time_origin = read_attr<double>(g.loc, "time_origin");
      st.step_origin = read_attr<std::int64_t>(g.loc, "step_origin");
    }
    s.neighbor_stats.builds = read_attr<std::int64_t>(g.loc, "builds");
    if (H5Aexists(g.loc.id, "build_step") > 0) st.build_step = read_attr<std::int64_t>(g.loc, "build_step");
  }
  {
    OpenGroup g = open_group(root, "protocol");
    const auto keys = read_strings(g.loc, "keys");
    const auto values = read_strings(g.loc, "values", keys.size());
    for (std::size_t k = 0; k < keys.size(); ++k) info.protocol[keys[k]] = values[k];
  }
  try {
    s.restore_from_checkpoint(std::move(st));
  } catch (const Error& e) {
    throw Error("checkpoint '" + file + "': " + e.what());
  }
}

}  // namespace

void restamp_checkpoint_hash(const std::string& path) { stamp_hash(path); }

void write_checkpoint(const System& sys, const std::string& path, const CheckpointInfo& info, const WriteOptions& opt) {
  if (opt.compress && (opt.gzip_level < 1 || opt.gzip_level > 9))
    throw Error("checkpoint '" + path + "': gzip level " + std::to_string(opt.gzip_level) + " is not in 1..9");
  if (opt.compress && H5Zfilter_avail(H5Z_FILTER_DEFLATE) <= 0)
    throw Error("checkpoint '" + path + "': this HDF5 library has no deflate filter (write without compression)");
  // A state the stability guards reject never becomes a checkpoint (the last good one stays).
  sys.check_stability();
  const QuietErrors quiet;
  const std::string tmp = path + ".tmp";
  try {
    write_file(sys, tmp, info, opt);
    // The data must be on disk before the rename makes it the checkpoint.
    h5::commit_file(tmp, path, "checkpoint");
  } catch (...) {
    std::remove(tmp.c_str());
    throw;
  }
  // After the checkpoint: a crash in between leaves the previous XDMF, which names
  // the same file (the particle count is the only thing that could disagree).
  if (opt.xdmf) write_xdmf(sys, path);
}

void expect_checkpoint(const std::string& path, const CheckpointInfo& info, const CheckpointExpectation& want) {
  const std::string where = "checkpoint '" + path + "': ";
  if (info.stage.compare(0, want.stage_prefix.size(), want.stage_prefix) != 0)
    throw Error(where + "stage is '" + info.stage + "', but this command needs a '" + want.stage_prefix +
                "' checkpoint");
  if (!want.command.empty()) {
    const auto it = info.protocol.find("command");
    const std::string cmd = it == info.protocol.end() ? "" : it->second;
    if (cmd != want.command)
      throw Error(where + "written by " + (cmd.empty() ? "no command" : "'" + cmd + "'") +
                  ", but this command needs a checkpoint of '" + want.command + "'");
  }
  if (!want.check_scene) return;
  std::vector<std::string> diff;
  try {
    diff = config_differences(info.scene_text, want.scene_text, want.allowed_overrides);
  } catch (const Error& e) {
    throw Error(where + e.what());
  }
  if (diff.empty()) return;
  std::string msg =
      where + "its configuration differs from the requested one in " + std::to_string(diff.size()) + " setting(s): ";
  for (std::size_t k = 0; k < diff.size(); ++k) msg += (k ? "; " : "") + diff[k];
  if (!want.allowed_overrides.empty()) {
    msg += " (allowed to differ:";
    for (const auto& a : want.allowed_overrides) msg += " " + a;
    msg += ")";
  }
  throw Error(msg);
}

std::string checkpoint_hash(const std::string& path) {
  const std::string bad = verify_hash(path);
  if (!bad.empty()) throw Error("checkpoint '" + path + "': " + bad);
  std::FILE* f = std::fopen(path.c_str(), "rb");
  char line[kUserBlock + 1] = {};
  const std::size_t got = f ? std::fread(line, 1, kUserBlock, f) : 0;
  if (f) std::fclose(f);
  const std::size_t tag = std::strlen(kHashTag);
  if (got != kUserBlock) throw Error("checkpoint '" + path + "': cannot read the file checksum");
  return "fnv1a64:" + std::string(line + tag, 16);
}

void read_checkpoint(const std::string& path, System& out, CheckpointInfo* info) {
  const QuietErrors quiet;
  System s;
  CheckpointInfo local;
  read_file(path, s, local);
  out = std::move(s);
  if (info) *info = std::move(local);
}

}  // namespace qs
