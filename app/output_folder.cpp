#include "output_folder.hpp"

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fcntl.h>
#include <fmt/format.h>
#include <sys/file.h>
#include <unistd.h>

#include "app/console.hpp"
#include "state/error.hpp"

namespace qs {

namespace fs = std::filesystem;

FolderLock::FolderLock(const std::string& dir, const std::string& file, const std::string& holder) {
  const std::string path = (fs::path(dir) / file).string();
  fd_ = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd_ < 0) throw Error("cannot open the lock file " + path);
  if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
    const int err = errno;
    ::close(fd_);
    fd_ = -1;
    if (err == EWOULDBLOCK) throw Error("folder '" + dir + "' is in use: " + holder + " holds " + path);
    // A filesystem without flock (some NFS and Lustre mounts): run, unguarded, and say so.
    console::warn(fmt::format("WARNING: cannot lock {} ({}); running without the folder lock", path,
                              std::strerror(err)));
  }
}

FolderLock::~FolderLock() {
  if (fd_ >= 0) ::close(fd_);
}

namespace {

bool is_result(const fs::directory_entry& e) {
  const std::string name = e.path().filename().string();
  if (e.is_directory()) return name.rfind("csr-", 0) == 0 || name == "liggghts" || name == "dump";
  const std::string ext = e.path().extension().string();
  return ext == ".h5" || ext == ".xdmf" || ext == ".csv";
}

}  // namespace

std::vector<std::string> earlier_results(const std::string& dir) {
  std::vector<std::string> found;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return found;
  for (const auto& e : fs::directory_iterator(dir, ec))
    if (is_result(e)) found.push_back(e.path().filename().string());
  std::sort(found.begin(), found.end());
  return found;
}

std::string claim_folder(const std::string& dir, bool overwrite, const std::string& why) {
  if (fs::exists(dir) && !fs::is_directory(dir)) throw Error("output '" + dir + "' exists and is not a folder");
  fs::create_directories(dir);
  const std::vector<std::string> found = earlier_results(dir);
  if (found.empty()) return "";
  std::string list;
  for (std::size_t k = 0; k < found.size() && k < 8; ++k) list += (k ? ", " : "") + found[k];
  if (found.size() > 8) list += fmt::format(" and {} more", found.size() - 8);
  if (!overwrite)
    throw Error("output folder '" + dir + "' holds another run's results (" + list + ")" +
                (why.empty() ? "" : "; " + why) + ". Pass --overwrite to move them into " + dir +
                "/replaced-<k>/ and start again, `quicksand resume " + dir +
                "` to continue a run stopped there, or choose another --out");
  int k = 1;
  while (fs::exists(fs::path(dir) / fmt::format("replaced-{}", k))) ++k;
  const fs::path aside = fs::path(dir) / fmt::format("replaced-{}", k);
  fs::create_directory(aside);
  for (const std::string& name : found) fs::rename(fs::path(dir) / name, aside / name);
  // The earlier run's CPU account goes with its results (it is not a result itself).
  if (fs::exists(fs::path(dir) / "cpu.toml")) fs::rename(fs::path(dir) / "cpu.toml", aside / "cpu.toml");
  console::print("--overwrite: moved the earlier results of {} ({}) into {}\n", dir, list, aside.string());
  return aside.string();
}

}  // namespace qs
