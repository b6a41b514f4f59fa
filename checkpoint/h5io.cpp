#include "h5io.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <filesystem>

#include "state/error.hpp"

namespace qs::h5 {

QuietErrors::QuietErrors() {
  H5Eget_auto2(H5E_DEFAULT, &func_, &data_);
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
}
QuietErrors::~QuietErrors() { H5Eset_auto2(H5E_DEFAULT, func_, data_); }

std::string hdf5_message() {
  std::string msg;
  H5Ewalk2(
      H5E_DEFAULT, H5E_WALK_UPWARD,
      [](unsigned n, const H5E_error2_t* e, void* out) -> herr_t {
        if (n == 0 && e->desc) *static_cast<std::string*>(out) = e->desc;
        return 0;
      },
      &msg);
  H5Eclear2(H5E_DEFAULT);
  return msg;
}

Id string_type(std::size_t size) {
  Id t(H5Tcopy(H5T_C_S1), H5Tclose);
  H5Tset_size(t.get(), size);
  H5Tset_strpad(t.get(), H5T_STR_NULLTERM);
  return t;
}

Id& Id::operator=(Id&& o) noexcept {
  if (this != &o) {
    reset();
    id_ = o.id_;
    close_ = o.close_;
    o.id_ = -1;
  }
  return *this;
}

void Id::reset() {
  if (id_ >= 0 && close_) close_(id_);
  id_ = -1;
}

bool Id::close() {
  if (id_ < 0) return true;
  const herr_t r = close_ ? close_(id_) : 0;
  id_ = -1;
  return r >= 0;
}

void Node::fail(const std::string& problem) const {
  const std::string h = hdf5_message();
  throw Error(what_ + " '" + file_ + "': " + problem + (h.empty() ? "" : " (HDF5: " + h + ")"));
}

Node Node::create_group(const std::string& name) const {
  const QuietErrors q;
  Id gcpl(H5Pcreate(H5P_GROUP_CREATE), H5Pclose);
  H5Pset_obj_track_times(gcpl.get(), false);  // no times: the same results give the same bytes
  Id g(H5Gcreate2(get(), name.c_str(), H5P_DEFAULT, gcpl.get(), H5P_DEFAULT), H5Gclose);
  if (!g.valid()) fail("cannot create group " + child(name));
  return Node(std::move(g), file_, child(name), what_);
}

bool Node::has(const std::string& name) const {
  const QuietErrors q;
  return H5Lexists(get(), name.c_str(), H5P_DEFAULT) > 0;
}

Node Node::open_group(const std::string& name) const {
  if (!has(name)) fail("missing group " + child(name));
  const QuietErrors q;
  Id g(H5Gopen2(get(), name.c_str(), H5P_DEFAULT), H5Gclose);
  if (!g.valid()) fail(child(name) + " is not a group");
  return Node(std::move(g), file_, child(name), what_);
}

std::vector<std::string> Node::children() const {
  const QuietErrors q;
  std::vector<std::string> names;
  H5Literate(
      get(), H5_INDEX_NAME, H5_ITER_INC, nullptr,
      [](hid_t, const char* name, const H5L_info_t*, void* out) -> herr_t {
        static_cast<std::vector<std::string>*>(out)->push_back(name);
        return 0;
      },
      &names);
  std::sort(names.begin(), names.end());
  return names;
}

// ---- attributes ------------------------------------------------------------------

namespace {
void write_attr_raw(const Node& n, const std::string& name, hid_t type, const void* data, int rank,
                    const hsize_t* dims) {
  const QuietErrors q;
  Id space(rank == 0 ? H5Screate(H5S_SCALAR) : H5Screate_simple(rank, dims, nullptr), H5Sclose);
  if (H5Aexists(n.get(), name.c_str()) > 0) H5Adelete(n.get(), name.c_str());
  Id a(H5Acreate2(n.get(), name.c_str(), type, space.get(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
  if (!a.valid() || H5Awrite(a.get(), type, data) < 0) n.fail("cannot write attribute '" + name + "'");
}

Id open_attr(const Node& n, const std::string& name) {
  if (!n.has_attr(name)) n.fail("missing attribute '" + name + "'");
  const QuietErrors q;
  Id a(H5Aopen(n.get(), name.c_str(), H5P_DEFAULT), H5Aclose);
  if (!a.valid()) n.fail("cannot open attribute '" + name + "'");
  return a;
}

hssize_t attr_points(const Node& n, const Id& a, const std::string& name) {
  Id space(H5Aget_space(a.get()), H5Sclose);
  const hssize_t np = H5Sget_simple_extent_npoints(space.get());
  if (np < 0) n.fail("cannot read the shape of attribute '" + name + "'");
  return np;
}
}  // namespace

void Node::attr(const std::string& name, double v) const {
  write_attr_raw(*this, name, H5T_NATIVE_DOUBLE, &v, 0, nullptr);
}
void Node::attr(const std::string& name, std::int64_t v) const {
  write_attr_raw(*this, name, H5T_NATIVE_INT64, &v, 0, nullptr);
}
void Node::attr(const std::string& name, const std::string& v) const {
  Id t = string_type(v.size() + 1);
  write_attr_raw(*this, name, t.get(), v.c_str(), 0, nullptr);
}
void Node::attr(const std::string& name, const std::vector<double>& v, const std::vector<hsize_t>& dims) const {
  write_attr_raw(*this, name, H5T_NATIVE_DOUBLE, v.data(), static_cast<int>(dims.size()), dims.data());
}

bool Node::has_attr(const std::string& name) const {
  const QuietErrors q;
  return H5Aexists(get(), name.c_str()) > 0;
}

namespace {
// A scalar attribute read as T; integer_only refuses a floating-point one.
template <class T>
T scalar_attr(const Node& n, const std::string& name, bool integer_only) {
  Id a = open_attr(n, name);
  const QuietErrors q;
  Id t(H5Aget_type(a.get()), H5Tclose);
  const H5T_class_t c = H5Tget_class(t.get());
  if (c != H5T_INTEGER && (integer_only || c != H5T_FLOAT))
    n.fail("attribute '" + name + "' is not " + (integer_only ? "an integer" : "a number"));
  if (attr_points(n, a, name) != 1) n.fail("attribute '" + name + "' is not a scalar");
  T v = 0;
  if (H5Aread(a.get(), mem_type<T>(), &v) < 0) n.fail("cannot read attribute '" + name + "'");
  return v;
}
}  // namespace

double Node::attr_double(const std::string& name) const { return scalar_attr<double>(*this, name, false); }

std::int64_t Node::attr_int(const std::string& name) const { return scalar_attr<std::int64_t>(*this, name, true); }

std::string Node::attr_string(const std::string& name) const {
  Id a = open_attr(*this, name);
  const QuietErrors q;
  Id t(H5Aget_type(a.get()), H5Tclose);
  if (H5Tget_class(t.get()) != H5T_STRING) fail("attribute '" + name + "' is not a string");
  if (H5Tis_variable_str(t.get()) > 0) {  // as h5py writes str attributes
    char* s = nullptr;
    Id mt = string_type(H5T_VARIABLE);
    if (H5Aread(a.get(), mt.get(), &s) < 0) fail("cannot read attribute '" + name + "'");
    std::string out = s ? s : "";
    H5free_memory(s);
    return out;
  }
  const std::size_t size = H5Tget_size(t.get());
  std::vector<char> buf(size + 1, '\0');
  Id mt = string_type(size);
  if (H5Aread(a.get(), mt.get(), buf.data()) < 0) fail("cannot read attribute '" + name + "'");
  return std::string(buf.data());
}

std::vector<double> Node::attr_doubles(const std::string& name, std::size_t expected) const {
  Id a = open_attr(*this, name);
  const QuietErrors q;
  const hssize_t np = attr_points(*this, a, name);
  if (static_cast<std::size_t>(np) != expected)
    fail("attribute '" + name + "' has " + std::to_string(np) + " values, expected " + std::to_string(expected));
  std::vector<double> v(expected);
  if (H5Aread(a.get(), H5T_NATIVE_DOUBLE, v.data()) < 0) fail("cannot read attribute '" + name + "'");
  return v;
}

// ---- datasets --------------------------------------------------------------------

namespace {
// Chunked with the Fletcher32 checksum (verified by HDF5 on every read).
void write_raw(const Node& n, const std::string& name, hid_t mem_type, hid_t file_type, const void* data,
               const std::vector<hsize_t>& dims) {
  const QuietErrors q;
  const int rank = static_cast<int>(dims.size());
  Id space(H5Screate_simple(rank, dims.data(), nullptr), H5Sclose);
  Id dcpl(H5Pcreate(H5P_DATASET_CREATE), H5Pclose);
  std::vector<hsize_t> chunk = dims;
  chunk[0] = std::max<hsize_t>(1, std::min<hsize_t>(dims[0], 1 << 14));
  for (auto& c : chunk) c = std::max<hsize_t>(c, 1);
  if (!space.valid() || H5Pset_chunk(dcpl.get(), rank, chunk.data()) < 0 || H5Pset_fletcher32(dcpl.get()) < 0 ||
      H5Pset_obj_track_times(dcpl.get(), false) < 0)
    n.fail("cannot set up dataset " + n.child(name));
  Id ds(H5Dcreate2(n.get(), name.c_str(), file_type, space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT), H5Dclose);
  if (!ds.valid()) n.fail("cannot create dataset " + n.child(name));
  if (dims[0] > 0 && H5Dwrite(ds.get(), mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data) < 0)
    n.fail("cannot write dataset " + n.child(name));
}

Id open_dataset(const Node& n, const std::string& name, std::vector<hsize_t>& dims) {
  if (!n.has(name)) n.fail("missing dataset " + n.child(name));
  const QuietErrors q;
  Id ds(H5Dopen2(n.get(), name.c_str(), H5P_DEFAULT), H5Dclose);
  if (!ds.valid()) n.fail(n.child(name) + " is not a dataset");
  Id space(H5Dget_space(ds.get()), H5Sclose);
  const int rank = H5Sget_simple_extent_ndims(space.get());
  if (rank < 1) n.fail("dataset " + n.child(name) + " is not an array");
  dims.resize(static_cast<std::size_t>(rank));
  H5Sget_simple_extent_dims(space.get(), dims.data(), nullptr);
  return ds;
}

std::size_t count(const std::vector<hsize_t>& dims) {
  std::size_t c = 1;
  for (auto d : dims) c *= d;
  return c;
}
}  // namespace

void Node::write(const std::string& name, const std::vector<double>& v, const std::vector<hsize_t>& dims) const {
  if (count(dims) != v.size()) fail("internal: " + child(name) + " size does not match its shape");
  write_raw(*this, name, H5T_NATIVE_DOUBLE, H5T_IEEE_F64LE, v.data(), dims);
}
void Node::write(const std::string& name, const std::vector<std::int64_t>& v) const {
  write_raw(*this, name, H5T_NATIVE_INT64, H5T_STD_I64LE, v.data(), {v.size()});
}
void Node::write(const std::string& name, const std::vector<std::int8_t>& v) const {
  write_raw(*this, name, H5T_NATIVE_INT8, H5T_STD_I8LE, v.data(), {v.size()});
}
void Node::write_strings(const std::string& name, const std::vector<std::string>& v) const {
  std::size_t width = 1;
  for (const auto& s : v) width = std::max(width, s.size() + 1);
  std::vector<char> buf(width * v.size(), '\0');
  for (std::size_t k = 0; k < v.size(); ++k) std::memcpy(&buf[k * width], v[k].data(), v[k].size());
  Id t = string_type(width);
  write_raw(*this, name, t.get(), t.get(), buf.data(), {v.size()});
}

void Node::units(const std::string& name, const std::string& u) const {
  const QuietErrors q;
  Id ds(H5Dopen2(get(), name.c_str(), H5P_DEFAULT), H5Dclose);
  if (!ds.valid()) fail("missing dataset " + child(name));
  Node(std::move(ds), file_, child(name), what_).attr("units", u);
}

std::vector<double> Node::read_doubles(const std::string& name, std::vector<hsize_t>* dims_out) const {
  std::vector<hsize_t> dims;
  Id ds = open_dataset(*this, name, dims);
  const QuietErrors q;
  std::vector<double> v(count(dims));
  if (!v.empty() && H5Dread(ds.get(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()) < 0)
    fail("cannot read dataset " + child(name) + " as numbers (checksum mismatch or wrong type?)");
  if (dims_out) *dims_out = dims;
  return v;
}

std::vector<std::int64_t> Node::read_ints(const std::string& name) const {
  std::vector<hsize_t> dims;
  Id ds = open_dataset(*this, name, dims);
  const QuietErrors q;
  if (dims.size() != 1) fail("dataset " + child(name) + " is not 1-D");
  std::vector<std::int64_t> v(dims[0]);
  if (!v.empty() && H5Dread(ds.get(), H5T_NATIVE_INT64, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()) < 0)
    fail("cannot read dataset " + child(name) + " as integers (checksum mismatch or wrong type?)");
  return v;
}

std::vector<std::string> Node::read_strings(const std::string& name) const {
  std::vector<hsize_t> dims;
  Id ds = open_dataset(*this, name, dims);
  const QuietErrors q;
  Id t(H5Dget_type(ds.get()), H5Tclose);
  if (dims.size() != 1 || H5Tget_class(t.get()) != H5T_STRING || H5Tis_variable_str(t.get()) > 0)
    fail("dataset " + child(name) + " is not a 1-D fixed-length string array");
  const std::size_t width = H5Tget_size(t.get());
  std::vector<char> buf(width * dims[0] + 1, '\0');
  if (dims[0] > 0 && H5Dread(ds.get(), t.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, buf.data()) < 0)
    fail("cannot read dataset " + child(name));
  std::vector<std::string> out;
  for (std::size_t k = 0; k < dims[0]; ++k) out.emplace_back(&buf[k * width], strnlen(&buf[k * width], width));
  return out;
}

// ---- files -----------------------------------------------------------------------

// Makes a fully written tmp file the file at path: fsync, rename, fsync the directory.
void commit_file(const std::string& tmp, const std::string& path, const std::string& what, bool durable) {
  if (!durable) {
    std::error_code ec;
    std::filesystem::rename(tmp, path, ec);
    if (ec) throw Error(what + " '" + path + "': cannot rename " + tmp + ": " + ec.message());
    return;
  }
  const int fd = ::open(tmp.c_str(), O_RDONLY);
  if (fd < 0 || ::fsync(fd) != 0) {
    if (fd >= 0) ::close(fd);
    throw Error(what + " '" + path + "': cannot sync " + tmp);
  }
  ::close(fd);
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) throw Error(what + " '" + path + "': cannot rename " + tmp + ": " + ec.message());
  // Persist the rename itself.
  const std::filesystem::path dir = std::filesystem::absolute(path).parent_path();
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY);
  if (dfd >= 0) {
    ::fsync(dfd);
    ::close(dfd);
  }
}

void write_atomic(const std::string& path, const std::string& what, const std::function<void(const Node&)>& fill,
                  bool durable) {
  const std::string tmp = path + ".tmp";
  try {
    {
      const QuietErrors q;
      Id fcpl(H5Pcreate(H5P_FILE_CREATE), H5Pclose);
      H5Pset_obj_track_times(fcpl.get(), false);  // the root group too
      Id f(H5Fcreate(tmp.c_str(), H5F_ACC_TRUNC, fcpl.get(), H5P_DEFAULT), H5Fclose);
      if (!f.valid()) {
        const std::string h = hdf5_message();
        throw Error(what + " '" + path + "': cannot create " + tmp + (h.empty() ? "" : " (HDF5: " + h + ")"));
      }
      const hid_t fid = f.get();
      Node root(std::move(f), path, "/", what);
      fill(root);
      if (H5Fflush(fid, H5F_SCOPE_GLOBAL) < 0) root.fail("cannot flush " + tmp);
    }  // closed here
    commit_file(tmp, path, what, durable);
  } catch (...) {
    std::remove(tmp.c_str());
    throw;
  }
}

Node open_file(const std::string& path, const std::string& what) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) throw Error(what + " '" + path + "': no such file");
  const QuietErrors q;
  if (H5Fis_hdf5(path.c_str()) <= 0)
    throw Error(what + " '" + path + "': not an HDF5 file (truncated or another format?)");
  Id f(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
  if (!f.valid()) {
    const std::string h = hdf5_message();
    throw Error(what + " '" + path + "': cannot open" + (h.empty() ? "" : " (HDF5: " + h + ")"));
  }
  return Node(std::move(f), path, "/", what);
}

Node open_file_of_kind(const std::string& path, const std::string& what, const std::string& kind,
                       std::int64_t max_version) {
  Node root = open_file(path, what);
  if (!root.has_attr("kind") || root.attr_string("kind") != kind)
    root.fail("not a " + what + " (root attribute kind is not '" + kind + "')");
  const std::int64_t version = root.attr_int("format_version");
  if (version > max_version)
    root.fail("format_version " + std::to_string(version) + " is newer than this quicksand reads (" +
              std::to_string(max_version) + ")");
  return root;
}

std::string file_kind(const std::string& path) {
  try {
    Node root = open_file(path, "file");
    return root.has_attr("kind") ? root.attr_string("kind") : "";
  } catch (const Error&) {
    return "";
  }
}

}  // namespace qs::h5
