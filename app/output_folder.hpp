// Who owns an output folder. A command that writes a folder takes its lock for as long
// as it runs, and refuses a folder that already holds another run's results unless
// told to replace them (--overwrite moves them aside, nothing is deleted) or to
// continue them (`quicksand resume`).
#pragma once
#include <string>
#include <vector>

namespace qs {

// An exclusive advisory lock (flock) on <dir>/<file>, held until destruction. A second
// holder, in this or another process, gets qs::Error naming the folder and `holder`.
// Where the filesystem has no flock (ENOLCK, ENOSYS), it warns and holds nothing.
class FolderLock {
 public:
  explicit FolderLock(const std::string& dir, const std::string& file = ".quicksand.lock",
                      const std::string& holder = "another quicksand command");
  ~FolderLock();
  FolderLock(const FolderLock&) = delete;
  FolderLock& operator=(const FolderLock&) = delete;

 private:
  int fd_ = -1;
};

// The results of an earlier run in dir, sorted: HDF5, XDMF and CSV files, dump/, the csr-*
// folders of shear tests and a liggghts/ export. Logs and gradation.txt (rewritten by
// every start) and folders moved aside before (replaced-*) do not count.
std::vector<std::string> earlier_results(const std::string& dir);

// Makes dir ready for a new run: creates it, or, when it holds earlier results,
// refuses them (qs::Error naming the folder, what is there and `why`) unless
// `overwrite`, when they are moved into dir/replaced-<k>/ (k the first free number) and
// the move is printed. Returns the folder they went to ("" if none).
std::string claim_folder(const std::string& dir, bool overwrite, const std::string& why = "");

}  // namespace qs
