#include "app/campaign_transport.hpp"

#include <cstdlib>

#include "state/error.hpp"

#ifdef QS_HAVE_MPI
#include <mpi.h>
#endif

namespace qs::campaign {

namespace {
int env_int(const char* name) {
  const char* v = std::getenv(name);
  return v && *v ? std::atoi(v) : 0;
}
}  // namespace

bool built_with_mpi() {
#ifdef QS_HAVE_MPI
  return true;
#else
  return false;
#endif
}

bool launched_by_mpi(int* announced_size) {
  int n = 0;
  for (const char* name : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_SIZE", "MPI_LOCALNRANKS"})
    if (const int v = env_int(name); v > 0) {
      n = v;
      break;
    }
  const bool launched = n > 0 || std::getenv("PMIX_RANK") != nullptr || std::getenv("PMI_RANK") != nullptr;
  if (announced_size) *announced_size = n > 0 ? n : 1;
  return launched;
}

int local_ranks() {
  for (const char* name : {"OMPI_COMM_WORLD_LOCAL_SIZE", "MPI_LOCALNRANKS", "SLURM_NTASKS_PER_NODE"})
    if (const int v = env_int(name); v > 0) return v;
  return 1;
}

#ifdef QS_HAVE_MPI
namespace {
class MpiTransport final : public Transport {
 public:
  MpiTransport() {
    int inited = 0;
    MPI_Initialized(&inited);
    if (!inited) MPI_Init(nullptr, nullptr);
    MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
    MPI_Comm_size(MPI_COMM_WORLD, &size_);
  }
  ~MpiTransport() override {
    int finalized = 0;
    MPI_Finalized(&finalized);
    if (!finalized) MPI_Finalize();
  }
  int rank() const override { return rank_; }
  int size() const override { return size_; }
  void send(int to, int tag, const std::string& payload) override {
    MPI_Send(payload.data(), static_cast<int>(payload.size()), MPI_CHAR, to, tag, MPI_COMM_WORLD);
  }
  bool receive(int& from, int& tag, std::string& payload) override {
    int flag = 0;
    MPI_Status st;
    MPI_Iprobe(MPI_ANY_SOURCE, MPI_ANY_TAG, MPI_COMM_WORLD, &flag, &st);
    if (!flag) return false;
    int count = 0;
    MPI_Get_count(&st, MPI_CHAR, &count);
    payload.assign(static_cast<std::size_t>(count), '\0');
    MPI_Recv(payload.data(), count, MPI_CHAR, st.MPI_SOURCE, st.MPI_TAG, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
    from = st.MPI_SOURCE;
    tag = st.MPI_TAG;
    return true;
  }
  [[noreturn]] void abort(int code) override {
    MPI_Abort(MPI_COMM_WORLD, code);
    std::_Exit(code);
  }

 private:
  int rank_ = 0, size_ = 1;
};
}  // namespace

std::unique_ptr<Transport> start_mpi() { return std::make_unique<MpiTransport>(); }
#else
std::unique_ptr<Transport> start_mpi() {
  throw Error(
      "this quicksand was built without MPI, so `mpirun -n K quicksand campaign` would run the whole campaign K "
      "times; install libopenmpi-dev and rebuild (cmake finds it), or run the campaign without mpirun");
}
#endif

}  // namespace qs::campaign
