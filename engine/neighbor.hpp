// Neighbour search: particles sorted by cell (so neighbours are near in memory),
// then a Verlet list of candidate pairs within r_i + r_j + skin and of
// particle-wall candidates within r_i + skin.
//
// Polydispersity: cells are sized for the smallest particles, and each pair is found
// by its larger member (ties broken by id), which searches only 2 r_i + skin around
// itself. The search volume then scales with each particle's own size, so a size
// ratio of 4 (or 10) costs little more than a monodisperse packing.
#pragma once
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <vector>

#include "state/contacts.hpp"
#include "state/domain.hpp"
#include "state/particles.hpp"
#include "state/walls.hpp"

namespace qs {

struct NeighborStats {
  std::int64_t builds = 0;
  std::size_t candidates_checked = 0;  // distance tests at the last build
  std::array<int, 3> cells{0, 0, 0};
};

class NeighborBuilder {
 public:
  // Sorts particles by cell (permuting every particle array), then fills the pair
  // and wall candidate lists (their histories zeroed). Throws qs::Error if a periodic
  // length is too short for the cut-off.
  void build(Particles& p, const Domain& dom, const std::vector<Wall>& walls, double skin, PairList& pairs,
             WallContactList& wall_list, NeighborStats& stats);
  // Bytes of its work arrays (cell of each particle, sort order, cell ranges, ranks).
  std::size_t bytes() const;

 private:
  // The cell grid of one build, row-major cell index (x fastest).
  struct Grid {
    double lo[3] = {0, 0, 0}, h[3] = {0, 0, 0};
    int nc[3] = {1, 1, 1};
    std::size_t ncell = 1;
    int coord(int a, double xa) const {
      return std::clamp(static_cast<int>(std::floor((xa - lo[a]) / h[a])), 0, nc[a] - 1);
    }
    std::size_t row_major(int cx, int cy, int cz) const {
      return (static_cast<std::size_t>(cz) * static_cast<std::size_t>(nc[1]) + static_cast<std::size_t>(cy)) *
                 static_cast<std::size_t>(nc[0]) +
             static_cast<std::size_t>(cx);
    }
  };
  static Grid size_grid(const Particles& p, const Domain& dom, double skin);
  void rank_cells(const Grid& g);
  void sort_by_cell(Particles& p, const Grid& g);
  void search_pairs(const Particles& p, const Domain& dom, const Grid& g, double skin, PairList& pairs,
                    NeighborStats& stats);
  static void search_walls(const Particles& p, const std::vector<Wall>& walls, double skin, WallContactList& wall_list);

  std::vector<std::uint32_t> cell_of_, order_, cell_start_;
  std::vector<std::uint32_t> rank_;  // Morton rank of each row-major cell index
  std::array<int, 3> rank_dims_{0, 0, 0};
  std::vector<std::uint32_t> range_[3];
};

}  // namespace qs
