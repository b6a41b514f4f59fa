#include "contacts.hpp"

namespace qs {

void PairList::release_slack() {
  qs::release_slack(i), qs::release_slack(j), qs::release_slack(touching);
  for (int a = 0; a < 3; ++a)
    qs::release_slack(image[a]), qs::release_slack(shear[a]), qs::release_slack(roll[a]), qs::release_slack(force[a]),
        qs::release_slack(torque_i[a]), qs::release_slack(torque_j[a]);
}

void WallContactList::release_slack() {
  qs::release_slack(wall), qs::release_slack(i), qs::release_slack(touching);
  for (int a = 0; a < 3; ++a)
    qs::release_slack(shear[a]), qs::release_slack(roll[a]), qs::release_slack(force[a]), qs::release_slack(torque[a]);
}

void PairList::clear() {
  i.clear();
  j.clear();
  touching.clear();
  for (int a = 0; a < 3; ++a) {
    image[a].clear();
    shear[a].clear();
    roll[a].clear();
    force[a].clear();
    torque_i[a].clear();
    torque_j[a].clear();
  }
}

void PairList::push(std::uint32_t a, std::uint32_t b, std::array<std::int8_t, 3> img) {
  i.push_back(a);
  j.push_back(b);
  touching.push_back(0);
  for (int c = 0; c < 3; ++c) {
    image[c].push_back(img[static_cast<std::size_t>(c)]);
    shear[c].push_back(0.0);
    roll[c].push_back(0.0);
    force[c].push_back(0.0);
    torque_i[c].push_back(0.0);
    torque_j[c].push_back(0.0);
  }
}

void WallContactList::clear() {
  wall.clear();
  i.clear();
  touching.clear();
  for (int a = 0; a < 3; ++a) {
    shear[a].clear();
    roll[a].clear();
    force[a].clear();
    torque[a].clear();
  }
}

void WallContactList::push(std::uint8_t w, std::uint32_t p) {
  wall.push_back(w);
  i.push_back(p);
  touching.push_back(0);
  for (int c = 0; c < 3; ++c) {
    shear[c].push_back(0.0);
    roll[c].push_back(0.0);
    force[c].push_back(0.0);
    torque[c].push_back(0.0);
  }
}

}  // namespace qs
