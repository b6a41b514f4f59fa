#include "neighbor.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "state/error.hpp"

namespace qs {

// The cell grid of one build: the box on periodic axes, the particles' extent
// (clamped into cells) on bounded ones; cells of at least 2 r_min + skin, and at most
// a few per particle (sparse scenes).
NeighborBuilder::Grid NeighborBuilder::size_grid(const Particles& p, const Domain& dom, double skin) {
  const std::size_t n = p.size();
  // A non-finite position would become a cell index by an undefined cast: stop here,
  // naming the particle (the run-time guards may not have looked since it went bad).
  for (int a = 0; a < 3; ++a)
    for (std::size_t i = 0; i < n; ++i)
      if (!std::isfinite(p.x[a][i]))
        throw InstabilityError("non-finite position of particle id " + std::to_string(p.id[i]) +
                               " at a neighbour-list build (the integration has blown up: a smaller dt?)");
  if (!std::isfinite(skin)) throw Error("skin must be finite, got " + std::to_string(skin));
  double rmin = p.radius[0], rmax = p.radius[0];
  for (double r : p.radius) {
    rmin = std::min(rmin, r);
    rmax = std::max(rmax, r);
  }
  const double cut_max = 2.0 * rmax + skin;
  Grid g;
  double ghi[3];
  double cell = 2.0 * rmin + skin;
  for (int a = 0; a < 3; ++a) {
    if (dom.periodic[a]) {
      if (dom.length(a) <= 2.0 * cut_max)
        throw Error("periodic length along " + std::string(1, "xyz"[a]) + " (" + std::to_string(dom.length(a)) +
                    " m) must exceed twice the largest cut-off 2(2 r_max + skin) = " + std::to_string(2.0 * cut_max) +
                    " m");
      g.lo[a] = dom.lo[a];
      ghi[a] = dom.hi[a];
    } else {
      const auto [mn, mx] = std::minmax_element(p.x[a].begin(), p.x[a].end());
      g.lo[a] = std::min(*mn, dom.lo[a]);
      ghi[a] = std::max(*mx, dom.hi[a]);
    }
  }
  const double vol = (ghi[0] - g.lo[0]) * (ghi[1] - g.lo[1]) * (ghi[2] - g.lo[2]);
  cell = std::max(cell, std::cbrt(vol / (4.0 * static_cast<double>(n))));
  for (int a = 0; a < 3; ++a) {
    const double len = ghi[a] - g.lo[a];
    g.nc[a] = std::max(1, static_cast<int>(std::floor(len / cell)));
    g.nc[a] = std::min(g.nc[a], 1 << 10);
    g.h[a] = len / g.nc[a];
  }
  g.ncell = static_cast<std::size_t>(g.nc[0]) * static_cast<std::size_t>(g.nc[1]) * static_cast<std::size_t>(g.nc[2]);
  return g;
}

// Cells are numbered along a Morton (Z-order) curve, so that particles near in space
// stay near in memory at every scale (row-major order puts the cells above a particle
// a whole layer away: cache misses for large N). The ranks depend only on the grid
// shape and are kept while it does not change.
void NeighborBuilder::rank_cells(const Grid& g) {
  const auto& nc = g.nc;
  if (rank_dims_ == std::array<int, 3>{nc[0], nc[1], nc[2]}) return;
  auto spread = [](std::uint64_t v) {  // 21 bits -> every third bit
    v &= 0x1fffff;
    v = (v | v << 32) & 0x1f00000000ffffULL;
    v = (v | v << 16) & 0x1f0000ff0000ffULL;
    v = (v | v << 8) & 0x100f00f00f00f00fULL;
    v = (v | v << 4) & 0x10c30c30c30c30c3ULL;
    v = (v | v << 2) & 0x1249249249249249ULL;
    return v;
  };
  std::vector<std::pair<std::uint64_t, std::uint32_t>> code(g.ncell);
  for (int cz = 0; cz < nc[2]; ++cz)
    for (int cy = 0; cy < nc[1]; ++cy)
      for (int cx = 0; cx < nc[0]; ++cx) {
        const std::size_t c = g.row_major(cx, cy, cz);
        code[c] = {spread(static_cast<std::uint64_t>(cx)) | spread(static_cast<std::uint64_t>(cy)) << 1 |
                       spread(static_cast<std::uint64_t>(cz)) << 2,
                   static_cast<std::uint32_t>(c)};
      }
  std::sort(code.begin(), code.end());
  rank_.resize(g.ncell);
  for (std::size_t r = 0; r < g.ncell; ++r) rank_[code[r].second] = static_cast<std::uint32_t>(r);
  rank_dims_ = {nc[0], nc[1], nc[2]};
}

// Counting sort of particles by cell rank (stable: ties keep their order); leaves
// cell_start_ as the first particle of each ranked cell.
void NeighborBuilder::sort_by_cell(Particles& p, const Grid& g) {
  const std::size_t n = p.size();
  cell_of_.resize(n);
  cell_start_.assign(g.ncell + 1, 0);
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t c = g.row_major(g.coord(0, p.x[0][i]), g.coord(1, p.x[1][i]), g.coord(2, p.x[2][i]));
    cell_of_[i] = rank_[c];
    ++cell_start_[rank_[c] + 1];
  }
  for (std::size_t c = 0; c < g.ncell; ++c) cell_start_[c + 1] += cell_start_[c];
  order_.resize(n);
  {
    std::vector<std::uint32_t> fill(cell_start_.begin(), cell_start_.end() - 1);
    for (std::size_t i = 0; i < n; ++i) order_[fill[cell_of_[i]]++] = static_cast<std::uint32_t>(i);
  }
  p.permute(order_);
}

// Pair search: each particle i looks for partners j it "owns" (r_j < r_i, or equal
// radii and id_j > id_i) within 2 r_i + skin.
void NeighborBuilder::search_pairs(const Particles& p, const Domain& dom, const Grid& g, double skin, PairList& pairs,
                                   NeighborStats& stats) {
  const std::size_t n = p.size();
  const auto& nc = g.nc;
  for (std::size_t i = 0; i < n; ++i) {
    const double ri = p.radius[i];
    const double reach = 2.0 * ri + skin;
    const bool free_i = p.glue[i] == kFree;
    int ci[3];
    for (int a = 0; a < 3; ++a) {
      ci[a] = g.coord(a, p.x[a][i]);
      const int k = static_cast<int>(std::ceil(reach / g.h[a]));
      auto& rg = range_[a];
      rg.clear();
      if (dom.periodic[a] && 2 * k + 1 >= nc[a]) {
        for (int c = 0; c < nc[a]; ++c) rg.push_back(static_cast<std::uint32_t>(c));
      } else {
        for (int c = ci[a] - k; c <= ci[a] + k; ++c) {
          if (dom.periodic[a])
            rg.push_back(static_cast<std::uint32_t>((c % nc[a] + nc[a]) % nc[a]));
          else if (c >= 0 && c < nc[a])
            rg.push_back(static_cast<std::uint32_t>(c));
        }
      }
    }
    for (std::uint32_t cz : range_[2])
      for (std::uint32_t cy : range_[1])
        for (std::uint32_t cx : range_[0]) {
          const std::size_t c = rank_[g.row_major(static_cast<int>(cx), static_cast<int>(cy), static_cast<int>(cz))];
          for (std::uint32_t jj = cell_start_[c]; jj < cell_start_[c + 1]; ++jj) {
            const std::size_t j = jj;
            if (j == i) continue;
            const double rj = p.radius[j];
            if (!(rj < ri || (rj == ri && p.id[j] > p.id[i]))) continue;
            if (!free_i && p.glue[j] != kFree) continue;  // both move rigidly: no contact work
            ++stats.candidates_checked;
            std::array<std::int8_t, 3> img{};
            double dsq = 0.0;
            for (int a = 0; a < 3; ++a) {
              const int im = dom.image(a, p.x[a][i], p.x[a][j]);
              img[static_cast<std::size_t>(a)] = static_cast<std::int8_t>(im);
              const double da = p.x[a][i] - (p.x[a][j] + im * dom.length(a));
              dsq += da * da;
            }
            const double cut = ri + rj + skin;
            if (dsq <= cut * cut) pairs.push(static_cast<std::uint32_t>(i), static_cast<std::uint32_t>(j), img);
          }
        }
  }
}

// Wall candidates: free particles within r_i + skin of a wall.
void NeighborBuilder::search_walls(const Particles& p, const std::vector<Wall>& walls, double skin,
                                   WallContactList& wall_list) {
  const std::size_t n = p.size();
  for (std::size_t w = 0; w < walls.size(); ++w)
    for (std::size_t i = 0; i < n; ++i) {
      if (p.glue[i] != kFree) continue;
      if (walls[w].distance(p.x[static_cast<std::size_t>(walls[w].axis)][i]) <= p.radius[i] + skin)
        wall_list.push(static_cast<std::uint8_t>(w), static_cast<std::uint32_t>(i));
    }
}

void NeighborBuilder::build(Particles& p, const Domain& dom, const std::vector<Wall>& walls, double skin,
                            PairList& pairs, WallContactList& wall_list, NeighborStats& stats) {
  pairs.clear();
  wall_list.clear();
  ++stats.builds;
  stats.candidates_checked = 0;
  if (p.size() == 0) return;
  const Grid g = size_grid(p, dom, skin);
  for (std::size_t a = 0; a < 3; ++a) stats.cells[a] = g.nc[a];
  rank_cells(g);
  sort_by_cell(p, g);
  search_pairs(p, dom, g, skin, pairs, stats);
  search_walls(p, walls, skin, wall_list);
}

std::size_t NeighborBuilder::bytes() const {
  std::size_t b = (cell_of_.capacity() + order_.capacity() + cell_start_.capacity() + rank_.capacity()) *
                  sizeof(std::uint32_t);
  for (const auto& r : range_) b += r.capacity() * sizeof(std::uint32_t);
  return b;
}

}  // namespace qs
