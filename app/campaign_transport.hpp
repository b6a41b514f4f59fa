// Messages between the ranks of `mpirun -n K quicksand campaign FILE`: rank 0 keeps
// the manifest and hands out cases, every rank runs them. Only this interface is seen
// by app/campaign.cpp; app/campaign_mpi.cpp implements it with MPI when the build
// found OpenMPI (QS_HAVE_MPI), and without MPI the engine builds and runs as before.
#pragma once
#include <memory>
#include <string>

namespace qs::campaign {

class Transport {
 public:
  virtual ~Transport() = default;
  virtual int rank() const = 0;
  virtual int size() const = 0;
  virtual void send(int to, int tag, const std::string& payload) = 0;
  // Takes a waiting message if there is one; never blocks (idle ranks sleep).
  virtual bool receive(int& from, int& tag, std::string& payload) = 0;
  // Ends every rank (an error on one rank must not leave the others waiting).
  [[noreturn]] virtual void abort(int code) = 0;
};

bool built_with_mpi();
// True when this process was started by mpirun/srun with MPI (its environment says so),
// and the number of ranks the launcher announced (1 if it did not say).
bool launched_by_mpi(int* announced_size = nullptr);
// Ranks of this job on this machine (from the launcher's environment; 1 if unknown).
int local_ranks();
// MPI_Init and the world communicator; throws qs::Error in a build without MPI.
std::unique_ptr<Transport> start_mpi();

}  // namespace qs::campaign
