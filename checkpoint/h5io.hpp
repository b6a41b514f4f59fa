// Small HDF5 helpers for the result files (series.h5, sample.h5,
// campaign_summary.h5): attributes and plain datasets, atomic writes, and errors that
// name the file and the missing or malformed item. Used by checkpoint/results.cpp and
// the analysis library; the checkpoint format itself has its own (checkpoint.cpp).
#pragma once
#include <hdf5.h>

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace qs::h5 {

// Owns one HDF5 identifier.
class Id {
 public:
  Id() = default;
  Id(hid_t id, herr_t (*close)(hid_t)) : id_(id), close_(close) {}
  Id(const Id&) = delete;
  Id& operator=(const Id&) = delete;
  Id(Id&& o) noexcept : id_(o.id_), close_(o.close_) { o.id_ = -1; }
  Id& operator=(Id&& o) noexcept;
  ~Id() { reset(); }
  hid_t get() const { return id_; }
  bool valid() const { return id_ >= 0; }
  void reset();

 private:
  hid_t id_ = -1;
  herr_t (*close_)(hid_t) = nullptr;
};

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
  // Reads a dataset of any numeric type converted to T; dims_out receives its shape.
  std::vector<double> read_doubles(const std::string& name, std::vector<hsize_t>* dims_out = nullptr) const;
  std::vector<std::int64_t> read_ints(const std::string& name) const;
  std::vector<std::string> read_strings(const std::string& name) const;

 private:
  Id id_;
  std::string file_, path_, what_;
};

// Creates `path` through `fill(root)` atomically: written to path + ".tmp", synced,
// renamed over path. On error the tmp file is removed and path is untouched.
void write_atomic(const std::string& path, const std::string& what, const std::function<void(const Node&)>& fill);

// Opens an existing file read-only; fails naming the file if missing or not HDF5.
Node open_file(const std::string& path, const std::string& what);

// The root attribute "kind" of an HDF5 file, "" if it has none or is not HDF5.
std::string file_kind(const std::string& path);

}  // namespace qs::h5
