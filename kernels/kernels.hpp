// Scalar reference kernels: particle-pair and particle-wall contact forces over the
// contact lists. They write per-contact forces and torques into the lists; the
// engine then gathers them onto particles in a fixed order. These kernels are the
// reference that vectorised ones are tested against. No I/O, no allocation.
#pragma once
#include <vector>

#include "../engine/contacts.hpp"
#include "../engine/domain.hpp"
#include "../engine/materials.hpp"
#include "../engine/particles.hpp"
#include "../engine/walls.hpp"

namespace qs {

struct KernelParams {
  double dt = 0;
  bool update_history = true;  // false for a set-up re-evaluation (nothing stored)
  HistoryLifetime lifetime = HistoryLifetime::Contact;
  RollingModel rolling = RollingModel::Epsd3;
  double rolling_stiffness = 2.25;  // K_r (EPSD3)
};

void pair_forces(const Particles& p, const Domain& dom, const MaterialTable& mt,
                 const KernelParams& kp, PairList& pl);

void wall_forces(const Particles& p, const std::vector<Wall>& walls, const MaterialTable& mt,
                 const KernelParams& kp, WallContactList& wl);

}  // namespace qs
