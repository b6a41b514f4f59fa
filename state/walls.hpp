// Planar rigid walls, axis-aligned, at most six. A wall's normal points into the
// granular domain: a "lower" wall at position P on axis a touches particles with
// x_a - P < r; an "upper" one those with P - x_a < r.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "vec3.hpp"

namespace qs {

struct Wall {
  int axis = 2;           // 0, 1, 2 = x, y, z
  bool upper = false;     // false: normal +e_axis; true: normal -e_axis
  double position = 0;    // along axis
  Vec3 velocity{};        // full velocity; the normal component moves the wall
  std::int32_t type = 0;  // material index
  std::string name;
  // Accumulated at every force evaluation: the force the particles exert on the
  // wall (minus the sum of wall forces on particles), so a servo can read it.
  Vec3 force{};

  double normal_sign() const { return upper ? -1.0 : 1.0; }
  // Signed distance of a point coordinate from the wall, positive inside.
  double distance(double xa) const { return upper ? position - xa : xa - position; }
};

inline constexpr std::size_t kMaxWalls = 6;

}  // namespace qs
