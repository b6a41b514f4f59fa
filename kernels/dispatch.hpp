// The model variant of a run, chosen once: maps the run-time KernelParams (rolling
// model, friction, damping) onto the compile-time template flags of a kernel, so no
// contact ever branches on them. `f` is a template lambda
// []<RollingModel R, bool Friction, bool Damping>() { ... }.
#pragma once
#include "kernels.hpp"

namespace qs::detail {

template <class F>
void dispatch_model(const KernelParams& kp, F&& f) {
  auto flags = [&]<RollingModel R>() {
    if (kp.friction) {
      if (kp.damping)
        f.template operator()<R, true, true>();
      else
        f.template operator()<R, true, false>();
    } else {
      if (kp.damping)
        f.template operator()<R, false, true>();
      else
        f.template operator()<R, false, false>();
    }
  };
  switch (kp.rolling) {
    case RollingModel::None:
      return flags.template operator()<RollingModel::None>();
    case RollingModel::Epsd:
      return flags.template operator()<RollingModel::Epsd>();
    case RollingModel::Epsd2:
      return flags.template operator()<RollingModel::Epsd2>();
    case RollingModel::Epsd3:
      return flags.template operator()<RollingModel::Epsd3>();
  }
}

}  // namespace qs::detail
