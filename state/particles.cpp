#include "particles.hpp"

#include <algorithm>

namespace qs {

void Particles::add(std::int64_t pid, std::int32_t ptype, double r, double density, Vec3 pos, Vec3 vel, Vec3 w,
                    std::int8_t glued) {
  id.push_back(pid);
  type.push_back(ptype);
  radius.push_back(r);
  mass.push_back(sphere_mass(r, density));
  for (int a = 0; a < 3; ++a) {
    x[a].push_back(pos[a]);
    v[a].push_back(vel[a]);
    omega[a].push_back(w[a]);
    force[a].push_back(0.0);
    torque[a].push_back(0.0);
  }
  glue.push_back(glued);
}

namespace {
// Copied back rather than swapped: every array keeps its buffer for the life of the
// particle store, so views over it (the Python interface's numpy arrays) stay valid
// across neighbour rebuilds; the copy costs one pass per rebuild.
template <class T>
void apply(std::vector<T>& a, const std::vector<std::uint32_t>& order, std::vector<T>& tmp) {
  tmp.resize(a.size());
  for (std::size_t k = 0; k < order.size(); ++k) tmp[k] = a[order[k]];
  std::copy(tmp.begin(), tmp.end(), a.begin());
}
}  // namespace

void Particles::permute(const std::vector<std::uint32_t>& order) {
  std::vector<double> td;
  std::vector<std::int64_t> ti;
  std::vector<std::int32_t> tt;
  std::vector<std::int8_t> tg;
  apply(id, order, ti);
  apply(type, order, tt);
  apply(radius, order, td);
  apply(mass, order, td);
  for (int a = 0; a < 3; ++a) {
    apply(x[a], order, td);
    apply(v[a], order, td);
    apply(omega[a], order, td);
    apply(force[a], order, td);
    apply(torque[a], order, td);
  }
  apply(glue, order, tg);
}

std::vector<std::int64_t> Particles::index_of_ids() const {
  std::int64_t maxid = 0;
  for (auto i : id) maxid = std::max(maxid, i);
  std::vector<std::int64_t> idx(static_cast<std::size_t>(maxid) + 1, -1);
  for (std::size_t k = 0; k < id.size(); ++k) idx[static_cast<std::size_t>(id[k])] = static_cast<std::int64_t>(k);
  return idx;
}

}  // namespace qs
