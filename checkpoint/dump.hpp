// Trajectory dumps for ParaView (docs/checkpoint-format.md, "Dumps"). Every frame is
// one small HDF5 file, <dir>/dump/frame_<step>.h5, written atomically (tmp + rename):
// particles (id, type, radius, glue, position, velocity, angular velocity, force,
// torque), the walls as quadrilaterals across the box, the periodic cell's outline
// and, on request, the touching contacts (ids, branch vector, normal and tangential
// force, overlap) as line segments. <dir>/dump.xdmf, an XDMF temporal collection of
// the frames, is rewritten (atomically) after each one, so ParaView opens the series
// as an animation at any time; <dir>/dump/index.csv lists the frames.
//
// One file per frame rather than one growing file: a kill at any moment leaves every
// frame written before intact (an HDF5 file open for writing may be unreadable after
// a crash), and a resume drops the frames after its checkpoint by deleting files.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "engine/system.hpp"

namespace qs {

struct DumpSettings {
  std::int64_t every = 0;  // steps between frames; 0 = off
  bool contacts = false;   // also the touching particle-particle contacts
};

class DumpSeries {
 public:
  // A series in dir. `fresh`: a new run, whose earlier frames there are removed;
  // else a resumed one at `step`, which keeps the frames up to step and drops later ones.
  DumpSeries(std::string dir, DumpSettings settings, bool fresh, std::int64_t step);

  bool enabled() const { return settings_.every > 0; }
  // Writes a frame when one is due: at the first call at or after each multiple of
  // `every` steps (every step of a run is a call; a protocol calls at its control
  // points), and at the first call of a fresh series. Returns whether it wrote.
  bool maybe_write(const System& s);
  void write(const System& s);  // a frame now
  std::size_t frames() const { return index_.size(); }

 private:
  struct Frame {
    std::int64_t step;
    double time;
    std::size_t particles, walls, contacts;
  };
  void write_index() const;
  void write_xdmf() const;

  std::string dir_;
  DumpSettings settings_;
  std::vector<Frame> index_;
  std::int64_t next_ = 0;  // the step from which the next frame is due
};

// The file of the frame at `step` (relative to the run folder): "dump/frame_000000001000.h5".
std::string dump_frame_name(std::int64_t step);

}  // namespace qs
