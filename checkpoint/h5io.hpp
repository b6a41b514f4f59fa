// The one HDF5 helper layer of quicksand. Plumbing shared by every file it writes (owned
// identifiers, quiet error stacks, type mapping), used by the checkpoint format
// (checkpoint.cpp), and small helpers for the result files (series.h5, sample.h5,
// campaign_summary.h5): attributes and plain datasets, atomic writes, and errors that
// name the file and the missing or malformed item (checkpoint/results.cpp, analysis).
#pragma once
#include <hdf5.h>

#include <cstdint>
#include <functional>
#include <type_traits>
#include <string>
#include <vector>

namespace qs::h5 {

// Owns one HDF5 identifier.
class Id {
 public:
  Id() = default;
  Id(hid_t id, herr_t (*closer)(hid_t)) : id_(id), close_(closer) {}
  Id(const Id&) = delete;
  Id& operator=(const Id&) = delete;
  Id(Id&& o) noexcept : id_(o.id_), close_(o.close_) { o.id_ = -1; }
  Id& operator=(Id&& o) noexcept;
  ~Id() { reset(); }
  hid_t get() const { return id_; }
  bool valid() const { return id_ >= 0; }
  void reset();
  // Closes now and reports whether HDF5 accepted it (a dataset's close flushes it).
  bool close();

 private:
  hid_t id_ = -1;
  herr_t (*close_)(hid_t) = nullptr;
};

// HDF5 prints its error stack by default; while one of these lives, the messages go
// into qs::Error instead (hdf5_message()).
class QuietErrors {
 public:
  QuietErrors();
  ~QuietErrors();
  QuietErrors(const QuietErrors&) = delete;
  QuietErrors& operator=(const QuietErrors&) = delete;

 private:
  H5E_auto2_t func_ = nullptr;
  void* data_ = nullptr;
};

// The most specific message on the current HDF5 error stack ("" if none); clears it.
std::string hdf5_message();

// A fixed-size (or H5T_VARIABLE), NUL-terminated C string type.
Id string_type(std::size_t size);

// The memory and (little-endian) file types of a C++ scalar type.
struct ScalarTypes {
  hid_t mem, file;
};
template <class T>
ScalarTypes scalar_types() {
  if constexpr (std::is_same_v<T, double>)
    return {H5T_NATIVE_DOUBLE, H5T_IEEE_F64LE};
  else if constexpr (std::is_same_v<T, std::int64_t>)
    return {H5T_NATIVE_INT64, H5T_STD_I64LE};
  else if constexpr (std::is_same_v<T, std::int32_t>)
    return {H5T_NATIVE_INT32, H5T_STD_I32LE};
  else if constexpr (std::is_same_v<T, std::uint32_t>)
    return {H5T_NATIVE_UINT32, H5T_STD_U32LE};
  else if constexpr (std::is_same_v<T, std::int8_t>)
    return {H5T_NATIVE_INT8, H5T_STD_I8LE};
  else {
    static_assert(std::is_same_v<T, std::uint8_t>, "no HDF5 type for this scalar");
    return {H5T_NATIVE_UINT8, H5T_STD_U8LE};
  }
}
template <class T>
hid_t mem_type() {
  return scalar_types<T>().mem;
}
template <class T>
hid_t file_type() {
  return scalar_types<T>().file;
}

// A file or group with the names used in messages: "<what> '<file>': <problem>".
class Node {
 public:
  Node(Id id, std::string file, std::string path, std::string what)
      : id_(std::move(id)), file_(std::move(file)), path_(std::move(path)), what_(std::move(what)) {}
  hid_t get() const { return id_.get(); }
  const std::string& file() const { return file_; }
  std::string child(const std::string& name) const { return (path_ == "/" ? "/" : path_ + "/") + name; }
  [[noreturn]] void fail(const std::string& problem) const;

  Node create_group(const std::string& name) const;
  Node open_group(const std::string& name) const;  // fails if missing
  bool has(const std::string& name) const;         // link (group or dataset) exists
  std::vector<std::string> children() const;       // names of links, sorted

  // Attributes: scalars, strings and small double arrays (dims, row-major).
  void attr(const std::string& name, double v) const;
  void attr(const std::string& name, std::int64_t v) const;
  void attr(const std::string& name, const std::string& v) const;
  void attr(const std::string& name, const std::vector<double>& v, const std::vector<hsize_t>& dims) const;
  bool has_attr(const std::string& name) const;
  double attr_double(const std::string& name) const;
  std::int64_t attr_int(const std::string& name) const;
  std::string attr_string(const std::string& name) const;
  std::vector<double> attr_doubles(const std::string& name, std::size_t expected) const;

  // Datasets, row-major, with dims (1-D: {n}).
  void write(const std::string& name, const std::vector<double>& v, const std::vector<hsize_t>& dims) const;
  void write(const std::string& name, const std::vector<std::int64_t>& v) const;
  void write(const std::string& name, const std::vector<std::int8_t>& v) const;
  void write_strings(const std::string& name, const std::vector<std::string>& v) const;
  // The string attribute "units" of the dataset `name` (SI: "m", "m/s", "N", "1").
  void units(const std::string& name, const std::string& u) const;
  // Reads a dataset of any numeric type converted to T; dims_out receives its shape.
  std::vector<double> read_doubles(const std::string& name, std::vector<hsize_t>* dims_out = nullptr) const;
  std::vector<std::int64_t> read_ints(const std::string& name) const;
  std::vector<std::string> read_strings(const std::string& name) const;

 private:
  Id id_;
  std::string file_, path_, what_;
};

// Makes a fully written tmp file the file at path: fsync, rename, fsync the directory.
// `what` names the file in the errors ("checkpoint", "XDMF file"). Not `durable`: the
// rename alone (atomic against a killed process, not against a power cut; for dumps).
void commit_file(const std::string& tmp, const std::string& path, const std::string& what, bool durable = true);

// Creates `path` through `fill(root)` atomically: written to path + ".tmp", synced,
// renamed over path. On error the tmp file is removed and path is untouched.
void write_atomic(const std::string& path, const std::string& what, const std::function<void(const Node&)>& fill,
                  bool durable = true);

// Opens an existing file read-only; fails naming the file if missing or not HDF5.
Node open_file(const std::string& path, const std::string& what);

// Opens a file written by quicksand as `kind` (its root attribute) in a format version
// up to `max_version`; `what` names it in the errors ("not a <what> ...").
Node open_file_of_kind(const std::string& path, const std::string& what, const std::string& kind,
                       std::int64_t max_version);

// The root attribute "kind" of an HDF5 file, "" if it has none or is not HDF5.
std::string file_kind(const std::string& path);

}  // namespace qs::h5
